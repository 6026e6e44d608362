// The dashboard's state, all of it: the fleet from telemetry, the missions from REST (with how far
// each one's trash has drifted), the sea state, the draft, the replay, the WebSocket's status and
// the frame statistics. Other modules read `state` and change it only through the update functions
// below (assigning a field of `state` throws). Two changes are announced to subscribers: 'robots'
// (a robot appeared: order and colours changed) and 'selectedRobot'.
import { Trail, robotColor } from './fleet.js';
import { History } from './charts.js';
import { fillRobot } from './frame.js';

const FRAME_WINDOW = 600; // frames kept for frameStats()
const MAPS_KEY = 'skimmer.maps';

const s = {
  robots: new Map(), // id -> { d: latest RobotTelemetry, trail: Trail, hist: History, color }
  robotOrder: [], // robot ids in natural order (r2 before r10)
  selectedRobot: null,
  missions: [], // GET /missions entries
  missionDetails: new Map(), // id -> GET /missions/{id}, plus .map and .mothership
  runWaypoints: new Map(), // run id -> planned waypoints (the target markers)
  runMission: new Map(), // run id -> mission id (whose drift moves the run's target markers)
  // mission id -> { x, y, vx, vy, t, now: [dx, dy] }: the mission's last drift_m [m] (a
  // point planned at p is now at p + drift), its rate [m per s of wall time] from the last two
  // samples, when it came (performance.now()), and the offset drawn this frame (see driftNow)
  drift: new Map(),
  // GET /environment ({current, wind, leeway}), or null: an older server without one, or not yet
  environment: null,
  // the basemap (basemap.js): config, GET /basemap when it has tiles (null: none, or not yet);
  // the zoom and tiles drawn in the last frame; tiles loaded and failed so far
  basemap: { config: null, zoom: null, drawn: 0, loaded: 0, failed: 0 },
  // The detail has no map: the maps this tab dispatched are kept (sessionStorage) to outline regions.
  missionMaps: new Map(Object.entries(JSON.parse(sessionStorage.getItem(MAPS_KEY) || '{}'))),
  selectedMission: null,
  trashGrid: null, // normalised trash raster of the selected mission
  draft: null, // { map, label, preview, fromPolygon }: the map that Plan/Dispatch would send
  draftPlan: null, // the last /plan answer for the draft
  // { missionId, tracks: Map(id -> {t,x,y,th}), t0, t1, t, speed, playing,
  //   trails: Map(id -> Trail), cursor: Map(id -> next sample), poses: Map(id -> [x, y, theta]) }
  replay: null,
  ws: { state: 'connecting' }, // the last status from connectTelemetry
  wsFrames: 0, // state frames handled (since the last resetFrameStats)
  wsHandlerMs: 0, // time spent handling them
  wsBytes: 0, // their bytes (a JSON frame's characters)
  wsBadFrames: 0, // binary state frames that did not decode
  fitted: false, // the view was fitted to the first robots
  // near misses and contacts the mothership told of (near_miss events), the last NEAR_MISS_KEEP
  // of them: { x, y, contact, d, at: performance.now() }; the map marks each for a while (map.js)
  nearMisses: [],
  frames: { draw: new Float32Array(FRAME_WINDOW), interval: new Float32Array(FRAME_WINDOW), n: 0, last: 0 },
};

export const state = new Proxy(s, {
  set(_, k) {
    throw new TypeError(`state.${String(k)} is changed through the functions of state.js only`);
  },
  deleteProperty(_, k) {
    throw new TypeError(`state.${String(k)} is changed through the functions of state.js only`);
  },
});

const listeners = new Map(); // topic -> [fn]
export function subscribe(topic, fn) {
  if (!listeners.has(topic)) listeners.set(topic, []);
  listeners.get(topic).push(fn);
}
function emit(topic) {
  for (const fn of listeners.get(topic) || []) fn();
}

// ------------------------------------------------------------------ robots

// A telemetry state frame ({robots: [RobotTelemetry]}), from the WebSocket or GET /robots.
// `bytes`: its size; `t0`: when it came (performance.now()), so that its parsing counts in the
// handler time.
export function applyStateFrame(frame, bytes = 0, t0 = performance.now()) {
  s.wsFrames++;
  s.wsBytes += bytes;
  let added = false;
  for (const d of frame.robots || []) {
    const r = s.robots.get(d.robot_id) || addRobot(d.robot_id);
    if (!r.d) added = true;
    r.d = d;
    noteSample(r, d, frame.t);
  }
  if (added) robotsAdded();
  s.wsHandlerMs += performance.now() - t0;
}

// A binary state frame (frame.js's decodeFrame): each robot's telemetry object is updated in place
// (the fields the frame does not carry, such as worker_id from GET /robots, stay).
export function applyBinaryFrame(f, bytes = 0, t0 = performance.now()) {
  s.wsFrames++;
  s.wsBytes += bytes;
  let added = false;
  for (let k = 0; k < f.n; k++) {
    const r = s.robots.get(f.ids[k]) || addRobot(f.ids[k]);
    if (!r.d) {
      r.d = {};
      added = true;
    }
    fillRobot(r.d, f, k);
    noteSample(r, r.d, f.t);
  }
  if (added) robotsAdded();
  s.wsHandlerMs += performance.now() - t0;
}

// A binary state frame that did not decode (counted in frameStats).
export function noteBadFrame() {
  s.wsBadFrames++;
}

function addRobot(id) {
  const r = { d: null, trail: new Trail(), hist: new History(), color: '#fff' };
  s.robots.set(id, r);
  return r;
}

function noteSample(r, d, t) {
  if (!s.replay) r.trail.push(d.x, d.y);
  r.hist.push(d.sim_time_s ?? t ?? performance.now() / 1000, d);
}

function robotsAdded() {
  s.robotOrder = [...s.robots.keys()].sort((a, b) => a.localeCompare(b, undefined, { numeric: true }));
  s.robotOrder.forEach((k, i) => (s.robots.get(k).color = robotColor(i, s.robotOrder.length)));
  emit('robots');
}

// True once, when there are robots and the view was not fitted to them yet.
export function takeFirstFit() {
  if (s.fitted || !s.robots.size) return false;
  s.fitted = true;
  return true;
}

// Selects robot `id`, or unselects it when it is the selected one.
export function selectRobot(id) {
  s.selectedRobot = s.selectedRobot === id ? null : id;
  emit('selectedRobot');
}

export const colorOf = (id) => s.robots.get(id)?.color || '#bbb';

// [x, y] of every robot with telemetry.
export function robotPoints() {
  const out = [];
  for (const r of s.robots.values()) if (r.d) out.push([r.d.x, r.d.y]);
  return out;
}

// ------------------------------------------------------------------ missions

export const missionIdOf = (m) => String(m.id ?? m.mission_id);

export function setMissions(list) {
  s.missions = list;
}

// Stores a mission detail, its runs' planned waypoints, and its map (when this tab dispatched it)
// and mothership on it; returns the detail.
export function setMissionDetail(id, d) {
  s.missionDetails.set(id, d);
  const plan = d.plan;
  if (plan && Array.isArray(d.runs)) {
    // RunView {id, planned_robot, robot_id, index, parent_run, status, waypoint_count, last_waypoint, trash_kg}:
    // index is into the planned robot's runs; a remainder of a lost run (parent_run) has other waypoints
    for (const rs of d.runs) {
      if (rs.parent_run != null) continue;
      const run = plan.robots?.find((x) => x.robot_id === rs.planned_robot)?.runs?.[rs.index];
      if (run && run.waypoints.length === rs.waypoint_count) s.runWaypoints.set(rs.id, run.waypoints);
      s.runMission.set(rs.id, id);
    }
  }
  d.map = s.missionMaps.get(String(id)) || null;
  d.mothership = d.map?.mothership || mothershipOfPlan(plan);
  if (d.drift_m) noteDrift(id, d.drift_m);
  return d;
}
function mothershipOfPlan(plan) {
  for (const rp of plan?.robots || []) for (const run of rp.runs || []) if (run.waypoints?.length) return run.waypoints[0];
  return null;
}

// Keeps the map a mission was dispatched with (a local TrashMap; a GeoJSON map's local outline is
// only a preview).
export function rememberMissionMap(id, map) {
  if (!map || map.type === 'FeatureCollection') return;
  s.missionMaps.set(String(id), map);
  try {
    sessionStorage.setItem(MAPS_KEY, JSON.stringify(Object.fromEntries(s.missionMaps)));
  } catch {
    /* full: outlines are a nicety */
  }
}

// A sample of mission `id`'s drift_m ([dx, dy] m, from its detail or the list entry). The rate
// between the last two samples extrapolates the drawn offset between polls (driftNow), so that the
// trash and lanes glide with the water instead of jumping once a poll (the trash of a finished
// mission drifts on, too).
export function noteDrift(id, driftM) {
  const dx = driftM?.[0], dy = driftM?.[1];
  if (!Number.isFinite(dx) || !Number.isFinite(dy)) return;
  const t = performance.now();
  let e = s.drift.get(id);
  if (!e) {
    e = { x: dx, y: dy, vx: 0, vy: 0, t, now: [dx, dy] };
    s.drift.set(id, e);
    return;
  }
  const dt = (t - e.t) / 1000;
  if (dt < 0.3 && e.x === dx && e.y === dy) return; // the same sample again (the list and the detail)
  if (dt >= 0.3 && dt <= 5) {
    e.vx = (dx - e.x) / dt;
    e.vy = (dy - e.y) / dt;
  } else if (dt > 5) {
    e.vx = 0;
    e.vy = 0;
  } // else: a second sample of the same poll (the list, then the detail): the rate stays
  e.x = dx;
  e.y = dy;
  e.t = t;
}

// Mission `id` has no drift_m (an older server): it is drawn where it was planned, as before.
export function forgetDrift(id) {
  s.drift.delete(id);
}

const DRIFT_AHEAD_S = 2.5; // extrapolate no further than this past the last sample

// The offset to draw mission `id` with at time `now` (performance.now()), as [dx, dy] (the same
// array every call: no allocation per frame), or null when the mission has no drift_m. A replay
// draws the mission at its latest drift, not the one of the replayed time.
export function driftNow(id, now) {
  const e = id != null && s.drift.get(id);
  if (!e) return null;
  const ahead = s.replay ? 0 : Math.min(DRIFT_AHEAD_S, Math.max(0, (now - e.t) / 1000));
  e.now[0] = e.x + e.vx * ahead;
  e.now[1] = e.y + e.vy * ahead;
  return e.now;
}

export function setEnvironment(env) {
  s.environment = env && typeof env === 'object' ? env : null;
}

// A change of the basemap's fields ({config}, {zoom, drawn}, {loaded}, {failed}).
export function setBasemap(patch) {
  Object.assign(s.basemap, patch);
}

export function setSelectedMission(id) {
  s.selectedMission = id;
  s.trashGrid = null;
}

export function setTrashGrid(grid) {
  s.trashGrid = grid;
}

// ------------------------------------------------------------------ the draft

export function setDraft(draft) {
  s.draft = draft;
}
export function setDraftPlan(plan) {
  s.draftPlan = plan;
}

// ------------------------------------------------------------------ replay

// Starts replaying `tracks` (Map id -> {t, x, y, th}, times in s) from their first sample.
export function startReplay(missionId, tracks, speed) {
  let t0 = Infinity, t1 = -Infinity;
  for (const tr of tracks.values()) {
    t0 = Math.min(t0, tr.t[0]);
    t1 = Math.max(t1, tr.t[tr.t.length - 1]);
  }
  s.replay = { missionId, tracks, t0, t1, t: t0, speed, playing: true, trails: new Map(), cursor: new Map(), poses: new Map() };
  for (const id of tracks.keys()) s.replay.trails.set(id, new Trail());
}

export function stopReplay() {
  s.replay = null;
}

export function setReplaySpeed(speed) {
  if (s.replay) s.replay.speed = speed;
}

// Play / pause; playing again at the end starts over.
export function toggleReplay() {
  const r = s.replay;
  if (!r) return;
  if (!r.playing && r.t >= r.t1) seekReplay(r.t0);
  r.playing = !r.playing;
}

// Jumps to replay time t: the trails are refilled with the last 30 s of samples before t.
export function seekReplay(t) {
  const r = s.replay;
  if (!r) return;
  r.t = t;
  for (const [id, tr] of r.tracks) {
    const trail = r.trails.get(id);
    trail.clear();
    let k = 0;
    while (k < tr.t.length && tr.t[k] < r.t - 30) k++;
    for (; k < tr.t.length && tr.t[k] <= r.t; k++) trail.push(tr.x[k], tr.y[k]);
    r.cursor.set(id, k);
  }
}

// Once per frame: advances the replay time by dtS seconds of wall time (null: not at all), stops at
// the end, and brings the poses and trails to the replay time.
export function stepReplay(dtS) {
  const r = s.replay;
  if (!r) return;
  if (r.playing && dtS != null) {
    r.t = Math.min(r.t1, r.t + dtS * r.speed);
    if (r.t >= r.t1) r.playing = false;
  }
  for (const [id, tr] of r.tracks) {
    const [x, y, th, k] = replayPose(tr, r.t);
    const trail = r.trails.get(id);
    let c = r.cursor.get(id) ?? 0;
    for (; c <= k && c < tr.t.length; c++) trail.push(tr.x[c], tr.y[c]);
    r.cursor.set(id, c);
    trail.push(x, y);
    r.poses.set(id, [x, y, th]);
  }
}

// The pose on track `tr` at time t (interpolated) and the index of the sample at or before t.
function replayPose(tr, t) {
  const T = tr.t;
  if (t <= T[0]) return [tr.x[0], tr.y[0], tr.th[0], 0];
  const n = T.length;
  if (t >= T[n - 1]) return [tr.x[n - 1], tr.y[n - 1], tr.th[n - 1], n - 1];
  let lo = 0, hi = n - 1;
  while (hi - lo > 1) {
    const m = (lo + hi) >> 1;
    T[m] <= t ? (lo = m) : (hi = m);
  }
  const f = (t - T[lo]) / (T[hi] - T[lo] || 1);
  let dth = tr.th[hi] - tr.th[lo];
  dth = Math.atan2(Math.sin(dth), Math.cos(dth));
  return [tr.x[lo] + (tr.x[hi] - tr.x[lo]) * f, tr.y[lo] + (tr.y[hi] - tr.y[lo]) * f, tr.th[lo] + dth * f, lo];
}

// ------------------------------------------------------------------ WebSocket and frame statistics

export function setWsStatus(status) {
  s.ws = status;
}

// One drawn frame: the time it took and its rAF timestamp.
export function recordFrame(drawMs, now) {
  const f = s.frames;
  const i = f.n % FRAME_WINDOW;
  f.draw[i] = drawMs;
  f.interval[i] = f.last ? now - f.last : 0;
  f.last = now;
  f.n++;
}

export function resetFrameStats() {
  s.frames.n = 0;
  s.frames.last = 0;
  s.wsFrames = 0;
  s.wsHandlerMs = 0;
  s.wsBytes = 0;
  s.wsBadFrames = 0;
}

function pct(arr, n, p) {
  const a = Array.from(arr.subarray(0, n)).sort((x, y) => x - y);
  return a.length ? a[Math.min(a.length - 1, Math.floor(p * a.length))] : 0;
}
export function frameStats() {
  const st = s.frames;
  const n = Math.min(st.n, FRAME_WINDOW);
  const iv = st.n > FRAME_WINDOW ? st.interval : st.interval.subarray(1, n);
  const m = iv.length;
  const mean = (a) => (a.length ? a.reduce((acc, v) => acc + v, 0) / a.length : 0);
  return {
    frames: st.n,
    window: n,
    draw_ms_mean: mean(st.draw.subarray(0, n)),
    draw_ms_p95: pct(st.draw, n, 0.95),
    draw_ms_max: n ? Math.max(...st.draw.subarray(0, n)) : 0,
    interval_ms_mean: mean(iv),
    interval_ms_p95: pct(iv, m, 0.95),
    interval_ms_max: m ? Math.max(...iv) : 0,
    ws_state_frames: s.wsFrames,
    ws_handler_ms_total: s.wsHandlerMs,
    ws_state_bytes_mean: s.wsFrames ? s.wsBytes / s.wsFrames : 0,
    ws_bad_frames: s.wsBadFrames,
    robots: s.robots.size,
  };
}

const NEAR_MISS_KEEP = 50;

// A near_miss event: marked on the map where it happened.
export function noteNearMiss(ev) {
  if (!Number.isFinite(ev.x) || !Number.isFinite(ev.y)) return;
  s.nearMisses.push({ x: ev.x, y: ev.y, contact: !!ev.contact, d: ev.distance_m, at: performance.now() });
  if (s.nearMisses.length > NEAR_MISS_KEEP) s.nearMisses.shift();
}
