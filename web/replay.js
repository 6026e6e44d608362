// Replay of a done (or cancelled) mission from GET /missions/{id}/tracks: the replay bar (play /
// pause, time slider, speed, "Back to live"). The replay's time, poses and trails are in state.js.
import { get } from './api.js';
import { state, startReplay, stopReplay, seekReplay, setReplaySpeed, stepReplay, toggleReplay } from './state.js';
import { $, fmtTime, toast, showError } from './ui.js';

// Accepts {robots:[{robot_id, samples:[{t,x,y,theta}] | [[t,x,y,theta]]}]}, {tracks:{id:[...]}} or [{robot_id,t,x,y,theta}];
// returns Map(robot id -> {t: Float64Array (s), x, y, th: Float32Array}) in time order.
function normaliseTracks(body) {
  const out = new Map();
  // the clock: the robot's sim time (t_sim_s) when the samples carry it, so that a headless
  // mission replays as a real-time one does; a restarted worker's clock starts again from 0, so
  // in recorded order a step back continues from where the clock was
  const simClock = (samples) => {
    let offset = 0, last = -Infinity;
    return samples.map((p) => {
      let t = p.t_sim_s + offset;
      if (t < last) {
        offset += last - t;
        t = last;
      }
      last = t;
      return { t, x: p.x, y: p.y, theta: p.theta ?? 0 };
    });
  };
  const add = (id, samples) => {
    const sim = samples.length && !Array.isArray(samples[0]) && Number.isFinite(samples[0].t_sim_s);
    const s = (sim ? simClock(samples) : samples
      .map((p) => (Array.isArray(p) ? { t: p[0], x: p[1], y: p[2], theta: p[3] } : { t: p.t_unix_ms != null ? p.t_unix_ms / 1000 : p.t, x: p.x, y: p.y, theta: p.theta ?? 0 })))
      .filter((p) => Number.isFinite(p.t))
      .sort((a, b) => a.t - b.t);
    if (!s.length) return;
    out.set(String(id), { t: Float64Array.from(s, (p) => p.t), x: Float32Array.from(s, (p) => p.x), y: Float32Array.from(s, (p) => p.y), th: Float32Array.from(s, (p) => p.theta) });
  };
  // the API: {mission_id, tracks: [{robot_id, mission_id, t_unix_ms, t_sim_s, x, y, theta, mode, ...}, ...]}
  // in recorded order
  if (Array.isArray(body?.tracks) && (body.tracks.length === 0 || body.tracks[0].x !== undefined)) body = body.tracks;
  const robotsArr = Array.isArray(body) ? null : body?.robots || body?.tracks;
  if (Array.isArray(robotsArr)) for (const r of robotsArr) add(r.robot_id, r.samples || r.poses || r.track || []);
  else if (robotsArr && typeof robotsArr === 'object') for (const [id, s] of Object.entries(robotsArr)) add(id, s);
  else if (Array.isArray(body)) {
    const by = new Map();
    for (const p of body) (by.get(p.robot_id) || by.set(p.robot_id, []).get(p.robot_id)).push(p);
    for (const [id, s] of by) add(id, s);
  }
  return out;
}

// Wires the replay bar; returns tick(dtS) (once per frame, before drawing: advances the replay by
// dtS seconds of wall time, null: not at all) and updateUi(now) (the slider and time, at 10 Hz).
export function initReplay() {
  const ui = { last: 0 }; // when the slider was last updated

  async function start() {
    const id = state.selectedMission;
    if (!id) return;
    try {
      const tracks = normaliseTracks(await get(`/api/v1/missions/${encodeURIComponent(id)}/tracks`));
      if (!tracks.size) return toast('this mission has no stored tracks');
      startReplay(id, tracks, Number($('replay-speed').value));
      const r = state.replay;
      const sl = $('replay-slider');
      sl.min = String(r.t0);
      sl.max = String(r.t1);
      sl.step = String(Math.max(0.05, (r.t1 - r.t0) / 2000));
      $('replay-bar').hidden = false;
      $('replay-play').textContent = 'Pause';
    } catch (e) {
      showError(e);
    }
  }

  function tick(dtS) {
    const wasPlaying = state.replay?.playing;
    stepReplay(dtS);
    if (wasPlaying && !state.replay.playing) $('replay-play').textContent = 'Play';
  }

  function updateUi(now) {
    const r = state.replay;
    if (!r || now - ui.last <= 100) return;
    ui.last = now;
    $('replay-slider').value = String(r.t);
    $('replay-time').textContent = `${fmtTime(r.t - r.t0)} / ${fmtTime(r.t1 - r.t0)}`;
  }

  $('replay-btn').onclick = start;
  $('replay-slider').addEventListener('input', (e) => state.replay && seekReplay(Number(e.target.value)));
  $('replay-speed').addEventListener('change', (e) => setReplaySpeed(Number(e.target.value)));
  $('replay-play').onclick = () => {
    if (!state.replay) return;
    toggleReplay();
    $('replay-play').textContent = state.replay.playing ? 'Pause' : 'Play';
  };
  $('replay-exit').onclick = () => {
    stopReplay();
    $('replay-bar').hidden = true;
  };
  return { tick, updateUi };
}
