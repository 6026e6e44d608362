// The dashboard's wiring: the map, the panels, the telemetry WebSocket, the rAF loop and the test
// hooks. The state is in state.js; the panels, drafting and replay in modules of their own.
import { get, connectTelemetry } from './api.js';
import { MapView } from './map.js';
import { state, selectRobot, recordFrame, frameStats, resetFrameStats, missionIdOf, driftNow } from './state.js';
import { $ } from './ui.js';
import { initRobotsPanel } from './robots.js';
import { initMissions, progressOf } from './missions.js';
import { initSea } from './sea.js';
import { initDrafting } from './drafting.js';
import { initReplay } from './replay.js';
import { initTelemetry } from './telemetry.js';
import { buildScene, fitAll } from './scene.js';
import { initBasemap } from './basemap.js';
import { drifts } from './map.js';
import { DASHBOARD_FIELDS } from './frame.js';

const canvas = $('map');
const basemap = initBasemap();
const view = new MapView(canvas, {
  basemap: basemap.draw,
  onDraftChange: () => drafting.changed(),
  onCursor: ([x, y]) => ($('cursor-pos').textContent = `x ${x.toFixed(1)} m, y ${y.toFixed(1)} m`),
  onSelectRobot: selectRobot,
});
const robotsPanel = initRobotsPanel();
const missions = initMissions({ view });
const sea = initSea();
const drafting = initDrafting({ view, missions });
const replay = initReplay();
const telemetry = initTelemetry({ onFirstRobots: () => fitAll(view), onMissionEvent: missions.refreshSoon });
$('fit-view').onclick = () => fitAll(view);

// One requestAnimationFrame loop draws the latest state; the panels follow at 4 Hz.
function startLoop() {
  let lastPanel = 0;
  function frame(now) {
    requestAnimationFrame(frame);
    const t0 = performance.now();
    const last = state.frames.last;
    replay.tick(last ? (now - last) / 1000 : null);
    view.draw(buildScene(view));
    if (!$('robot-detail').hidden) robotsPanel.drawCharts();
    if (now - lastPanel > 250) {
      lastPanel = now;
      robotsPanel.update();
      sea.updateEstimate();
      telemetry.updateBanner();
    }
    replay.updateUi(now);
    recordFrame(performance.now() - t0, now);
    if (state.frames.n % 30 === 0) {
      const f = frameStats();
      $('frame-stats').textContent = `draw ${f.draw_ms_mean.toFixed(2)} / ${f.draw_ms_p95.toFixed(2)} ms · frame ${f.interval_ms_mean.toFixed(1)} ms`;
    }
  }
  requestAnimationFrame(frame);
}

// ------------------------------------------------------------------ debug hooks for tests
window.skimmerDebug = {
  robots() {
    const rect = canvas.getBoundingClientRect();
    const out = [];
    for (const id of state.robotOrder) {
      const d = state.replay ? null : state.robots.get(id).d;
      const sp = view.screenPos.get(id);
      if (!sp) continue;
      const p = state.replay?.poses.get(id);
      out.push({ robot_id: id, x: d?.x ?? p?.[0], y: d?.y ?? p?.[1], mode: d?.mode, screenX: rect.left + sp[0], screenY: rect.top + sp[1] });
    }
    return out;
  },
  missions() {
    return state.missions.map((m) => ({ id: missionIdOf(m), status: m.status, ...progressOf(m) }));
  },
  // the trash raster drawn under the fleet (the selected mission's; for a finished one, what it
  // missed)
  trashGrid() {
    const g = state.trashGrid;
    return g ? { missionId: g.missionId, nx: g.cols, ny: g.rows } : null;
  },
  // the sea state as last read from GET /environment (null: none)
  environment: () => state.environment,
  // the offset mission `id` is drawn with now ([dx, dy] m; null: no drift_m)
  drift(id) {
    const d = driftNow(String(id), performance.now());
    return d ? [d[0], d[1]] : null;
  },
  // mission `id`'s planned runs as the map draws them: [{robot_id, run, points: [[pageX, pageY]]}]
  // (every waypoint moved by the drift but each run's first and last)
  planOnPage(id) {
    const d = state.missionDetails.get(String(id));
    const [dx, dy] = driftNow(String(id), performance.now()) || [0, 0];
    const rect = canvas.getBoundingClientRect();
    const out = [];
    for (const rp of d?.plan?.robots || [])
      (rp.runs || []).forEach((run, k) => {
        const w = run.waypoints || [];
        const points = w.map(([x, y], i) => {
          const [sx, sy] = drifts(i, w.length) ? view.toScreen(x + dx, y + dy) : view.toScreen(x, y);
          return [rect.left + sx, rect.top + sy];
        });
        out.push({ robot_id: rp.robot_id, run: k, lanes: run.lanes || [], points });
      });
    return out;
  },
  // the map's pixels as the eye sees them (its two layers composited), in canvas pixels: ImageData
  mapPixels(x, y, w, h) {
    const c = document.createElement('canvas');
    c.width = w;
    c.height = h;
    const g = c.getContext('2d');
    g.drawImage(view.under, -x, -y);
    g.drawImage(canvas, -x, -y);
    return g.getImageData(0, 0, w, h);
  },
  frameStats,
  resetFrameStats,
  ws: () => ({ ...state.ws }),
  worldToPage(x, y) {
    const rect = canvas.getBoundingClientRect();
    const [sx, sy] = view.toScreen(x, y);
    return [rect.left + sx, rect.top + sy];
  },
  fit(bbox) {
    view.fit(bbox, 40);
  },
  view: () => ({ cx: view.cx, cy: view.cy, scale_px_per_m: view.s }),
  loadMapFile: (obj, name) => drafting.loadMapFile(obj, name),
  selectMission: (id, opts) => missions.select(id, opts),
  // the chart under the map: {configured, source, origin, zoom, tiles_drawn_last_frame, tiles_loaded, tiles_failed, ...}
  basemapStats: basemap.stats,
  basemapProject: basemap.project, // [lon, lat] → [x, y] m in the frame the map is drawn in
  selectRobot,
};

// ------------------------------------------------------------------ start
async function start() {
  try {
    // [{id, spec, health, link, state: RobotTelemetry | null, assignment}] (current_estimate in the
    // state or beside it; link, local or remote, beside it: the state frames never carry it, and
    // binary frames update the state in place, so it stays)
    const list = await get('/api/v1/robots');
    const withLink = (st, i) => (st && i.link ? { ...st, link: i.link } : st);
    const stateOf = (i) => withLink(i.state ? (i.current_estimate && !i.state.current_estimate ? { ...i.state, current_estimate: i.current_estimate } : i.state) : i.x !== undefined ? i : null, i);
    telemetry.onState({ robots: (Array.isArray(list) ? list : []).map(stateOf).filter(Boolean) });
  } catch (e) {
    console.warn('robots', e);
  }
  // compact binary state frames of the fields the dashboard shows (README: 1000 robots)
  connectTelemetry(telemetry, { hz: 20, query: `format=binary&fields=${DASHBOARD_FIELDS.join(',')}` });
  missions.refresh();
  sea.refresh();
  basemap.refresh();
  drafting.changed();
  startLoop();
}
start();
