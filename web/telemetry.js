// The telemetry WebSocket's handlers: state frames into the state, the event log, and the
// connection status in the header and the red banner while the socket is lost.
import { state, applyStateFrame, applyBinaryFrame, noteBadFrame, noteNearMiss, setWsStatus, takeFirstFit } from './state.js';
import { decodeFrame } from './frame.js';
import { $ } from './ui.js';

const EVENT_REFRESH = new Set(['run_started', 'run_finished', 'aborted', 'hopper_full', 'robot_lost', 'run_status', 'run_requeued', 'mission_status']);

// Returns the handlers for connectTelemetry ({onState, onEvent, onStatus}) and updateBanner() (the
// countdown, called at 4 Hz). onFirstRobots(): the first robots arrived; onMissionEvent(): an event
// that changes missions.
export function initTelemetry({ onFirstRobots, onMissionEvent }) {
  function onState(frame, bytes, t0) {
    applyStateFrame(frame, bytes, t0);
    if (takeFirstFit()) onFirstRobots();
  }

  // a binary state frame (format=binary); one that does not decode is dropped and counted
  function onBinaryState(buf, t0) {
    const f = decodeFrame(buf);
    if (!f) {
      noteBadFrame();
      return;
    }
    applyBinaryFrame(f, buf.byteLength, t0);
    if (takeFirstFit()) onFirstRobots();
  }

  function onEvent(ev) {
    const kind = ev.kind || ev.type || 'event';
    const { kind: _k, type: _t, robot_id, ...rest } = ev;
    const li = document.createElement('li');
    const when = new Date().toLocaleTimeString();
    li.textContent = `${when} ${kind}${robot_id ? ' ' + robot_id : ''} ${Object.entries(rest)
      .map(([k, v]) => `${k}=${typeof v === 'number' ? +v.toFixed(2) : JSON.stringify(v)}`)
      .join(' ')}`;
    li.dataset.kind = kind;
    const log = $('event-log');
    log.prepend(li);
    while (log.childElementCount > 200) log.lastElementChild.remove();
    if (kind === 'near_miss') noteNearMiss(ev);
    if (EVENT_REFRESH.has(kind) || kind.startsWith('mission')) onMissionEvent();
  }

  function onStatus(s) {
    setWsStatus(s);
    const el = $('ws-status');
    el.dataset.state = s.state;
    el.textContent = s.state === 'open' ? 'live' : s.state === 'connecting' ? 'connecting…' : 'reconnecting…';
    $('ws-banner').hidden = s.state === 'open' || (s.state === 'connecting' && !s.everOpen);
    updateBanner();
  }

  function updateBanner() {
    const ws = state.ws;
    if (ws.state === 'open') return;
    const left = ws.retryAt ? Math.max(0, (ws.retryAt - performance.now()) / 1000) : 0;
    $('ws-banner-text').textContent =
      ws.state === 'reconnecting' && left > 0 ? `reconnecting… (attempt ${ws.attempt}, next try in ${left.toFixed(1)} s)` : `reconnecting… (attempt ${ws.attempt})`;
  }

  return { onState, onBinaryState, onEvent, onStatus, updateBanner };
}
