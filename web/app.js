// The dashboard: live fleet state from the telemetry WebSocket, missions from REST, one rAF loop.
import { get, post, connectTelemetry, ApiError } from './api.js';
import { MapView, Trail, robotColor } from './map.js';
import { History, drawChart } from './charts.js';

const $ = (id) => document.getElementById(id);
const fmt = (v, d = 1) => (v == null || !Number.isFinite(v) ? '–' : v.toFixed(d));
const fmtTime = (s) => {
  if (s == null || !Number.isFinite(s)) return '–';
  s = Math.max(0, Math.round(s));
  const h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60), ss = s % 60;
  return h ? `${h}:${String(m).padStart(2, '0')}:${String(ss).padStart(2, '0')}` : `${m}:${String(ss).padStart(2, '0')}`;
};
const esc = (s) => String(s).replace(/[&<>"']/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' })[c]);

// ------------------------------------------------------------------ state
const robots = new Map(); // id -> { d: telemetry, trail, hist, color, row }
let robotOrder = [];
let selectedRobot = null;
let missions = []; // list entries
const missionDetails = new Map(); // id -> detail (GET /missions/{id})
const runWaypoints = new Map(); // run_id -> waypoints (from mission details)
let selectedMission = null;
let trashGrid = null; // normalised trash of the selected mission
let draft = null; // { map, label } — the map that Plan/Dispatch would send
let draftPlan = null;
let replay = null; // { missionId, tracks: Map(id -> {t,x,y,th}), t, t1, speed, playing, trails }
let wsInfo = { state: 'connecting' };
let wsFrames = 0, wsMsgs = 0, wsHandlerMs = 0;
let fitted = false;

const stats = { draw: new Float32Array(600), interval: new Float32Array(600), n: 0, last: 0 };

// ------------------------------------------------------------------ map
const canvas = $('map');
const view = new MapView(canvas, {
  onDraftChange: draftChanged,
  onCursor: ([x, y]) => ($('cursor-pos').textContent = `x ${x.toFixed(1)} m, y ${y.toFixed(1)} m`),
  onSelectRobot: selectRobot,
});

function toast(msg, kind = 'error') {
  const t = $('toast');
  t.textContent = msg;
  t.className = kind === 'info' ? 'info' : '';
  t.hidden = false;
  clearTimeout(toast.timer);
  toast.timer = setTimeout(() => (t.hidden = true), kind === 'info' ? 2500 : 6000);
}
function showError(e) {
  if (e instanceof ApiError && e.code === 'cancelled') return;
  toast(e instanceof ApiError ? `${e.message} (${e.status} ${e.code})` : String(e.message || e));
}

// ------------------------------------------------------------------ telemetry
function robotEntry(id) {
  let r = robots.get(id);
  if (!r) {
    r = { d: null, trail: new Trail(), hist: new History(), color: '#fff', row: null };
    robots.set(id, r);
    robotOrder = [...robots.keys()].sort((a, b) => a.localeCompare(b, undefined, { numeric: true }));
    robotOrder.forEach((k, i) => (robots.get(k).color = robotColor(i)));
    buildRobotRows();
  }
  return r;
}

function onState(frame) {
  const t0 = performance.now();
  wsFrames++;
  for (const d of frame.robots || []) {
    const r = robotEntry(d.robot_id);
    r.d = d;
    if (!replay) r.trail.push(d.x, d.y);
    r.hist.push(d.sim_time_s ?? frame.t ?? performance.now() / 1000, d);
  }
  if (!fitted && robots.size) {
    fitted = true;
    fitAll();
  }
  wsHandlerMs += performance.now() - t0;
}

const EVENT_REFRESH = new Set(['run_started', 'run_finished', 'aborted', 'hopper_full', 'robot_lost', 'run_status', 'run_requeued', 'mission_status']);
function onEvent(ev) {
  wsMsgs++;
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
  if (EVENT_REFRESH.has(kind) || kind.startsWith('mission')) refreshMissionsSoon();
}

function onWsStatus(s) {
  wsInfo = s;
  const el = $('ws-status');
  el.dataset.state = s.state;
  el.textContent = s.state === 'open' ? 'live' : s.state === 'connecting' ? 'connecting…' : 'reconnecting…';
  const banner = $('ws-banner');
  banner.hidden = s.state === 'open' || (s.state === 'connecting' && !s.everOpen);
  updateBannerText();
}
function updateBannerText() {
  if (wsInfo.state === 'open') return;
  const left = wsInfo.retryAt ? Math.max(0, (wsInfo.retryAt - performance.now()) / 1000) : 0;
  $('ws-banner-text').textContent =
    wsInfo.state === 'reconnecting' && left > 0
      ? `reconnecting… (attempt ${wsInfo.attempt}, next try in ${left.toFixed(1)} s)`
      : `reconnecting… (attempt ${wsInfo.attempt})`;
}

// ------------------------------------------------------------------ robot list and detail
function buildRobotRows() {
  const list = $('robot-list');
  for (const id of robotOrder) {
    const r = robots.get(id);
    if (!r.row) {
      const row = document.createElement('div');
      row.className = 'robot-row';
      row.dataset.robotId = id;
      row.innerHTML = `<span class="swatch"></span><span class="rid"></span><span class="mode"></span><span class="mini-bar"><div></div></span><span class="kg muted"></span>`;
      row.querySelector('.rid').textContent = id;
      row.addEventListener('click', () => selectRobot(id));
      r.row = { el: row, mode: row.querySelector('.mode'), bar: row.querySelector('.mini-bar > div'), kg: row.querySelector('.kg'), last: '' };
    }
    r.row.el.querySelector('.swatch').style.background = r.color;
  }
  list.replaceChildren(...robotOrder.map((id) => robots.get(id).row.el));
  $('robot-count').textContent = `(${robots.size})`;
}

function modeOf(d) {
  if (!d) return 'unknown';
  if (d.health === 'lost') return 'lost';
  return d.mode || 'unknown';
}

function selectRobot(id) {
  selectedRobot = selectedRobot === id ? null : id;
  for (const [k, r] of robots) r.row?.el.classList.toggle('selected', k === selectedRobot);
  $('robot-detail').hidden = !selectedRobot;
  if (selectedRobot) robots.get(selectedRobot).row?.el.scrollIntoView({ block: 'nearest' });
  updatePanels(true);
}

function updatePanels(force = false) {
  // robot rows: only touch the DOM where the text changed
  let up = 0, sweeping = 0, lost = 0;
  for (const id of robotOrder) {
    const r = robots.get(id);
    const d = r.d;
    const mode = modeOf(d);
    if (d?.health === 'up') up++;
    if (mode === 'lost' || mode === 'link_lost') lost++;
    if (mode === 'sweeping') sweeping++;
    if (!d || !r.row) continue;
    const key = `${mode}|${Math.round(d.trash_on_board_kg)}`;
    if (key !== r.row.last || force) {
      r.row.last = key;
      r.row.mode.textContent = mode;
      r.row.mode.dataset.mode = mode;
      r.row.el.dataset.mode = mode;
      r.row.bar.style.transform = `scaleX(${Math.min(1, d.trash_on_board_kg / (d.capacity_kg || 1)).toFixed(3)})`;
      r.row.kg.textContent = `${Math.round(d.trash_on_board_kg)} kg`;
    }
  }
  $('fleet-summary').textContent = `${robots.size} robots · ${up} up · ${sweeping} sweeping${lost ? ` · ${lost} lost` : ''}`;
  const r = selectedRobot && robots.get(selectedRobot);
  if (r && r.d) {
    const d = r.d;
    const mode = modeOf(d);
    $('rd-id').textContent = d.robot_id;
    $('rd-mode').textContent = mode;
    $('rd-mode').dataset.mode = mode;
    $('rd-health').textContent = `health ${d.health} · ${d.worker_id}`;
    const speed = Math.hypot(d.v_x, d.v_y);
    $('rd-info').textContent =
      `x ${fmt(d.x)} y ${fmt(d.y)} θ ${fmt((d.theta * 180) / Math.PI, 0)}° · |v| ${fmt(speed, 2)} / ${fmt(d.v_ref, 2)} m/s · ω ${fmt(d.omega, 2)} / ${fmt(d.omega_ref, 2)} · ` +
      `l_d ${fmt(d.l_d)} m · run ${d.run_id ?? '–'} wp ${d.waypoint_count ? `${d.waypoint_index}/${d.waypoint_count}` : '–'} · t ${fmt(d.sim_time_s, 0)} s`;
    const f = Math.min(1, d.trash_on_board_kg / (d.capacity_kg || 1));
    $('rd-trash-bar').style.transform = `scaleX(${f.toFixed(3)})`;
    $('rd-trash-bar').style.transformOrigin = 'left';
    $('rd-trash-bar').style.width = '100%';
    $('rd-trash-text').textContent = `${fmt(d.trash_on_board_kg)} / ${fmt(d.capacity_kg, 0)} kg on board`;
    $('robot-pause').disabled = mode === 'paused' || mode === 'lost';
    $('robot-resume').disabled = mode !== 'paused';
    $('robot-return').disabled = mode === 'lost' || d.run_id == null;
  }
  if (wsInfo.state !== 'open') updateBannerText();
}

let chartVersion = -1, chartRobot = null;
function drawCharts() {
  const r = selectedRobot && robots.get(selectedRobot);
  if (!r) return;
  if (r.hist.version === chartVersion && chartRobot === selectedRobot) return;
  chartVersion = r.hist.version;
  chartRobot = selectedRobot;
  drawChart($('chart-speed'), r.hist, [0, 1], ['#3fb6d9', '#f0b429'], 'auto0');
  drawChart($('chart-omega'), r.hist, [2, 3], ['#3fb6d9', '#f0b429'], 'sym');
  drawChart($('chart-thrust'), r.hist, [4, 5], ['#5fcf80', '#e57373'], [-100, 100]);
}

async function robotCommand(cmd) {
  if (!selectedRobot) return;
  try {
    await post(`/api/v1/robots/${encodeURIComponent(selectedRobot)}/${cmd}`);
    toast(`${cmd} sent to ${selectedRobot}`, 'info');
  } catch (e) {
    showError(e);
  }
}
$('robot-pause').onclick = () => robotCommand('pause');
$('robot-resume').onclick = () => robotCommand('resume');
$('robot-return').onclick = () => robotCommand('return');

// ------------------------------------------------------------------ missions
const missionId = (m) => String(m.id ?? m.mission_id);
// The detail has no map: the maps this tab dispatched are kept (sessionStorage) to outline regions.
const missionMaps = new Map(Object.entries(JSON.parse(sessionStorage.getItem('skimmer.maps') || '{}')));
function rememberMap(id, map) {
  if (!map || map.type === 'FeatureCollection') return; // a GeoJSON map's local outline is only a preview
  missionMaps.set(String(id), map);
  try {
    sessionStorage.setItem('skimmer.maps', JSON.stringify(Object.fromEntries(missionMaps)));
  } catch {
    /* full: outlines are a nicety */
  }
}
function mothershipOfPlan(plan) {
  for (const rp of plan?.robots || []) for (const run of rp.runs || []) if (run.waypoints?.length) return run.waypoints[0];
  return null;
}
let missionTimer = 0;
function refreshMissionsSoon() {
  clearTimeout(missionTimer);
  missionTimer = setTimeout(refreshMissions, 200);
}
async function refreshMissions() {
  clearTimeout(missionTimer);
  try {
    const body = await get('/api/v1/missions');
    missions = Array.isArray(body) ? body : body?.missions || [];
    // details of the running ones (for run waypoints → target markers) and of the selected one
    const want = missions.filter((m) => m.status === 'running' || m.status === 'queued').map(missionId);
    if (selectedMission && !want.includes(selectedMission)) want.push(selectedMission);
    await Promise.all(want.slice(0, 8).map(loadMissionDetail));
    if (selectedMission) await loadTrash(selectedMission);
    renderMissions();
  } catch (e) {
    if (!(e instanceof TypeError)) console.warn('missions', e);
  }
  missionTimer = setTimeout(refreshMissions, 2000);
}
async function loadMissionDetail(id) {
  const d = await get(`/api/v1/missions/${encodeURIComponent(id)}`);
  missionDetails.set(id, d);
  const plan = d.plan;
  if (plan && Array.isArray(d.runs)) {
    // RunView {id, planned_robot, robot_id, index, parent_run, status, waypoint_count, last_waypoint, trash_kg}:
    // index is into the planned robot's runs; a remainder of a lost run (parent_run) has other waypoints
    for (const rs of d.runs) {
      if (rs.parent_run != null) continue;
      const run = plan.robots?.find((x) => x.robot_id === rs.planned_robot)?.runs?.[rs.index];
      if (run && run.waypoints.length === rs.waypoint_count) runWaypoints.set(rs.id, run.waypoints);
    }
  }
  d.map = missionMaps.get(String(id)) || null;
  d.mothership = d.map?.mothership || mothershipOfPlan(plan);
  return d;
}
async function loadTrash(id) {
  const m = missions.find((x) => missionId(x) === id);
  if (trashGrid && trashGrid.missionId === id && m && m.status !== 'running') return;
  try {
    trashGrid = normaliseTrash(await get(`/api/v1/missions/${encodeURIComponent(id)}/trash`), id);
  } catch {
    trashGrid = null;
  }
}
// Accepts GET /missions/{id}/trash: {origin:[x0,y0], cell_m, nx, ny, cells_kg:[row-major, row 0 south]} (and a few spellings of the grid fields).
function normaliseTrash(t, id) {
  if (!t) return null;
  const origin = t.origin ?? (t.x0 != null ? [t.x0, t.y0] : null);
  const cell = t.cell_m ?? t.cell_size_m ?? t.cell;
  const cols = t.cols ?? t.nx ?? t.width, rows = t.rows ?? t.ny ?? t.height;
  const kg = t.cells_kg;
  if (!origin || !cell || !cols || !rows || !Array.isArray(kg) || kg.length < cols * rows) return null;
  // shading scale: the densest cell seen for this mission (the first raster is the fullest)
  let maxKg = trashGrid && trashGrid.missionId === id ? trashGrid.maxKg : 0;
  for (const v of kg) if (v > maxKg) maxKg = v;
  return { origin, cell_m: cell, cols, rows, kg, missionId: id, maxKg, maxDensity: maxKg / (cell * cell) };
}

// ETA: the server's eta_s when it gives one, else the plan's makespan counted from the acceptance
// time (an estimate: the detail's plan is needed, so it shows for the missions whose detail is loaded).
function progressOf(m) {
  const cov = m.covered_fraction;
  const kg = m.trash_collected_kg;
  let eta = m.eta_s ?? null;
  const d = missionDetails.get(missionId(m));
  if (eta == null && m.status === 'running' && d?.plan?.totals && m.created_unix_ms)
    eta = Math.max(0, d.plan.totals.makespan_s - (Date.now() - m.created_unix_ms) / 1000);
  return { cov, kg, eta, runs_finished: m.runs_finished, run_count: m.run_count };
}
function renderMissions() {
  const list = $('mission-list');
  if (!missions.length) list.innerHTML = '<div class="muted">no missions yet</div>';
  else
    list.innerHTML = missions
      .slice()
      .reverse()
      .map((m) => {
        const id = missionId(m);
        const { cov, kg, eta } = progressOf(m);
        return `<div class="mission-row${id === selectedMission ? ' selected' : ''}" data-mission-id="${esc(id)}" data-status="${esc(m.status)}" data-testid="mission-row">
          <strong>${esc(id)}</strong><span class="status" data-status="${esc(m.status)}">${esc(m.status)}</span>
          <span>${cov != null ? (cov * 100).toFixed(0) + '% covered' : ''} · ${fmt(kg, 0)} kg${m.run_count != null ? ` · runs ${m.runs_finished ?? 0}/${m.run_count}` : ''}${eta != null && m.status === 'running' ? ` · ETA ≈${fmtTime(eta)}` : ''}</span>
          <div class="progress"><div style="width:${((cov ?? 0) * 100).toFixed(1)}%"></div></div></div>`;
      })
      .join('');
  renderMissionView();
}
$('mission-list').addEventListener('click', (e) => {
  const row = e.target.closest('.mission-row');
  if (!row) return;
  selectMission(row.dataset.missionId === selectedMission ? null : row.dataset.missionId, { fit: true });
});
async function selectMission(id, { fit = false } = {}) {
  selectedMission = id;
  trashGrid = null;
  renderMissions();
  if (id) {
    try {
      await loadMissionDetail(id);
      await loadTrash(id);
      renderMissions();
      const d = missionDetails.get(id);
      if (fit && d) view.fit(bboxOf({ regions: d.map?.regions || [], plan: d.plan, ms: d.mothership, withRobots: true }), 60);
    } catch (e) {
      showError(e);
    }
  }
}
function renderMissionView() {
  const box = $('mission-view');
  const m = missions.find((x) => missionId(x) === selectedMission);
  box.hidden = !m;
  if (!m) return;
  const d = missionDetails.get(selectedMission) || m;
  const { cov, kg, eta } = progressOf(d);
  $('mv-title').textContent = `Mission ${selectedMission} · ${d.status}`;
  const tot = d.plan?.totals;
  $('mv-summary').textContent =
    `covered ${cov != null ? (cov * 100).toFixed(1) + '%' : '–'} · collected ${fmt(kg)} kg` +
    (tot ? ` of ${fmt(tot.planned_trash_kg)} planned · ${tot.run_count} runs · ${tot.lane_count} lanes · makespan ${fmtTime(tot.makespan_s)}` : '') +
    (eta != null && d.status === 'running' ? ` · ETA ≈${fmtTime(eta)}` : '');
  $('mission-cancel').disabled = !(d.status === 'running' || d.status === 'queued');
  $('replay-btn').disabled = d.status !== 'done' && d.status !== 'cancelled';
  const rows = [];
  const runsStatus = Array.isArray(d.runs) ? d.runs : [];
  const row = (robot, label, st, run) => {
    const color = robots.get(robot)?.color || '#aaa';
    const flown = st.robot_id && st.robot_id !== robot ? ` → ${esc(st.robot_id)}` : '';
    return (
      `<tr data-robot-id="${esc(robot)}" data-run-status="${esc(st.status ?? '')}"><td><span class="swatch" style="display:inline-block;background:${color}"></span> ${esc(robot)}${flown}</td>` +
      `<td>${label}${st.id != null ? ` <span class="muted">#${st.id}</span>` : ''}</td><td>${esc(st.status ?? '–')}</td>` +
      `<td>${st.last_waypoint != null ? `${st.last_waypoint}/${st.waypoint_count}` : '–'}</td>` +
      `<td>${fmt(st.trash_kg, 0)}${run ? ` / ${fmt(run.trash_kg, 0)}` : ''}</td><td>${run ? fmtTime(run.est_time_s) : ''}</td></tr>`
    );
  };
  for (const rp of d.plan?.robots || []) {
    (rp.runs || []).forEach((run, k) => {
      const st = runsStatus.find((x) => x.planned_robot === rp.robot_id && x.index === k && x.parent_run == null) || {};
      rows.push(row(rp.robot_id, k + 1, st, run));
      for (const rem of runsStatus.filter((x) => x.parent_run != null && x.planned_robot === rp.robot_id && x.index === k))
        rows.push(row(rp.robot_id, `${k + 1} (rest of #${rem.parent_run})`, rem, null));
    });
  }
  $('mv-runs').tBodies[0].innerHTML = rows.join('') || '<tr><td colspan="6" class="muted">no runs</td></tr>';
}
$('mission-close').onclick = () => selectMission(null);
$('mission-cancel').onclick = async () => {
  if (!selectedMission) return;
  try {
    await post(`/api/v1/missions/${encodeURIComponent(selectedMission)}/cancel`);
    toast(`mission ${selectedMission} cancelled`, 'info');
    refreshMissionsSoon();
  } catch (e) {
    showError(e);
  }
};

// ------------------------------------------------------------------ drafting, planning, dispatching
$('draw-polygon').onclick = () => {
  if (view.drawing) view.closeDraft();
  else {
    draft = null;
    draftPlan = null;
    view.setDrawing(true);
  }
};
$('clear-draft').onclick = () => {
  view.cancelDraft();
  draft = null;
  draftPlan = null;
  draftChanged();
};
for (const id of ['density', 'ms-x', 'ms-y', 'intake-width', 'capacity', 'v-d', 'l-min', 'l-max', 'use-live-fleet'])
  $(id).addEventListener('input', () => {
    draftPlan = null;
    draftChanged();
  });

function mothershipInput() {
  return [Number($('ms-x').value) || 0, Number($('ms-y').value) || 0];
}
function draftChanged() {
  $('draw-polygon').classList.toggle('active', view.drawing);
  $('draw-polygon').textContent = view.drawing ? 'Close polygon' : 'Draw polygon';
  $('draw-hint').hidden = !view.drawing;
  if (view.draft && view.draftClosed) {
    draft = {
      fromPolygon: true,
      label: `polygon, ${view.draft.length} vertices`,
      map: {
        frame: 'local',
        mothership: mothershipInput(),
        regions: [{ polygon: view.draft.map(([x, y]) => [+x.toFixed(2), +y.toFixed(2)]), holes: [], density_kg_per_m2: Number($('density').value) }],
      },
    };
  } else if (view.drawing) draft = null;
  if (view.drawing) $('draft-info').textContent = `drawing: ${view.draft.length} vertices`;
  else if (draft) $('draft-info').textContent = `to plan: ${draft.label}`;
  else $('draft-info').textContent = 'Draw a polygon on the map or drop a GeoJSON / JSON map file.';
  $('plan-btn').disabled = !draft;
  $('dispatch-btn').disabled = !draft || !draftPlan;
  if (!draftPlan) $('plan-summary').textContent = '';
}

function requestBody() {
  const body = { map: draft.map };
  if ($('use-live-fleet').checked) {
    // fleet: an array of robot ids or RobotSpecs (the ids must be the mothership's robots)
    const up = robotOrder.map((id) => robots.get(id).d).filter((d) => d && d.health !== 'lost');
    if (up.length)
      body.fleet = up.map((d) => ({ id: d.robot_id, capacity_kg: Number($('capacity').value), intake_width_m: Number($('intake-width').value), v_d: Number($('v-d').value) }));
  }
  body.params = { l_min_m: Number($('l-min').value), l_max_m: Number($('l-max').value) };
  return body;
}
$('plan-btn').onclick = async () => {
  if (!draft) return;
  $('plan-btn').disabled = true;
  try {
    draftPlan = await post('/api/v1/plan', requestBody(), { auth: false });
    const t = draftPlan.totals || {};
    $('plan-summary').textContent =
      `plan: ${t.run_count} runs · ${t.lane_count} lanes · ${fmt(t.planned_trash_kg)} of ${fmt(t.trash_kg)} kg · area ${fmt(t.area_m2, 0)} m² · ` +
      `covered ${fmt((t.covered_fraction ?? 0) * 100)}% · length ${fmt(t.total_length_m, 0)} m · makespan ${fmtTime(t.makespan_s)}`;
  } catch (e) {
    draftPlan = null;
    showError(e);
  }
  $('plan-btn').disabled = !draft;
  $('dispatch-btn').disabled = !draft || !draftPlan;
};
$('dispatch-btn').onclick = async () => {
  if (!draft || !draftPlan) return;
  $('dispatch-btn').disabled = true;
  try {
    const res = await post('/api/v1/missions', requestBody());
    const id = res?.id ?? res?.mission_id;
    if (id != null) rememberMap(id, draft.map);
    toast(`mission ${id} dispatched`, 'info');
    view.cancelDraft();
    draft = null;
    draftPlan = null;
    draftChanged();
    await refreshMissions();
    if (id != null) selectMission(String(id));
  } catch (e) {
    showError(e);
    $('dispatch-btn').disabled = false;
  }
};

// file drop: GeoJSON FeatureCollection is sent as is; a local TrashMap too
const pane = $('map-pane');
pane.addEventListener('dragover', (e) => {
  e.preventDefault();
  $('drop-hint').hidden = false;
});
pane.addEventListener('dragleave', () => ($('drop-hint').hidden = true));
pane.addEventListener('drop', async (e) => {
  e.preventDefault();
  $('drop-hint').hidden = true;
  const f = e.dataTransfer?.files?.[0];
  if (!f) return;
  try {
    loadMapFile(JSON.parse(await f.text()), f.name);
  } catch (err) {
    toast(`${f.name}: ${err.message}`);
  }
});
function loadMapFile(obj, name = 'file') {
  view.cancelDraft();
  draftPlan = null;
  if (obj?.type === 'FeatureCollection') {
    const preview = previewGeoJson(obj);
    draft = { label: `${name} (GeoJSON, ${preview.regions.length} regions)`, map: obj, preview, fromPolygon: false };
  } else if (obj?.frame === 'local' && Array.isArray(obj.regions)) {
    draft = { label: `${name} (${obj.regions.length} regions)`, map: obj, preview: obj, fromPolygon: false };
  } else throw new Error('neither a GeoJSON FeatureCollection nor a local TrashMap');
  draftChanged();
  view.fit(bboxOf({ regions: draft.preview.regions, ms: draft.preview.mothership }), 60);
}
// Display-only projection of a GeoJSON map around its mothership point (the server does the exact one).
function previewGeoJson(fc) {
  const feats = fc.features || [];
  const ms = feats.find((f) => f.geometry?.type === 'Point' && f.properties?.role === 'mothership') || feats.find((f) => f.geometry?.type === 'Point');
  const first = feats.find((f) => f.geometry?.type === 'Polygon');
  const [lon0, lat0] = ms ? ms.geometry.coordinates : first.geometry.coordinates[0][0];
  const R = 6378137, k = Math.PI / 180, c = Math.cos(lat0 * k);
  const p = ([lon, lat]) => [(lon - lon0) * k * R * c, (lat - lat0) * k * R];
  const regions = [];
  for (const f of feats) {
    const g = f.geometry;
    const polys = g?.type === 'Polygon' ? [g.coordinates] : g?.type === 'MultiPolygon' ? g.coordinates : [];
    for (const poly of polys) regions.push({ polygon: poly[0].map(p), holes: poly.slice(1).map((h) => h.map(p)), density_kg_per_m2: f.properties?.density_kg_per_m2 ?? 0 });
  }
  return { frame: 'local', mothership: [0, 0], regions };
}

// ------------------------------------------------------------------ replay
$('replay-btn').onclick = startReplay;
async function startReplay() {
  if (!selectedMission) return;
  try {
    const body = await get(`/api/v1/missions/${encodeURIComponent(selectedMission)}/tracks`);
    const tracks = normaliseTracks(body);
    if (!tracks.size) return toast('this mission has no stored tracks');
    let t0 = Infinity, t1 = -Infinity;
    for (const tr of tracks.values()) {
      t0 = Math.min(t0, tr.t[0]);
      t1 = Math.max(t1, tr.t[tr.t.length - 1]);
    }
    replay = { missionId: selectedMission, tracks, t0, t1, t: t0, speed: Number($('replay-speed').value), playing: true, trails: new Map(), cursor: new Map() };
    for (const id of tracks.keys()) replay.trails.set(id, new Trail());
    const sl = $('replay-slider');
    sl.min = String(t0);
    sl.max = String(t1);
    sl.step = String(Math.max(0.05, (t1 - t0) / 2000));
    $('replay-bar').hidden = false;
    $('replay-play').textContent = 'Pause';
  } catch (e) {
    showError(e);
  }
}
// Accepts {robots:[{robot_id, samples:[{t,x,y,theta}] | [[t,x,y,theta]]}]}, {tracks:{id:[...]}} or [{robot_id,t,x,y,theta}].
function normaliseTracks(body) {
  const out = new Map();
  const add = (id, samples) => {
    const s = samples
      .map((p) => (Array.isArray(p) ? { t: p[0], x: p[1], y: p[2], theta: p[3] } : { t: p.t_unix_ms != null ? p.t_unix_ms / 1000 : p.t, x: p.x, y: p.y, theta: p.theta ?? 0 }))
      .filter((p) => Number.isFinite(p.t))
      .sort((a, b) => a.t - b.t);
    if (!s.length) return;
    out.set(String(id), { t: Float64Array.from(s, (p) => p.t), x: Float32Array.from(s, (p) => p.x), y: Float32Array.from(s, (p) => p.y), th: Float32Array.from(s, (p) => p.theta) });
  };
  // the API: {mission_id, tracks: [{robot_id, mission_id, t_unix_ms, x, y, theta, mode}, ...]} in time order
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
function seekReplayTrails() {
  // refill the trails with the last 30 s of samples before the replay time
  for (const [id, tr] of replay.tracks) {
    const trail = replay.trails.get(id);
    trail.clear();
    let k = 0;
    while (k < tr.t.length && tr.t[k] < replay.t - 30) k++;
    for (; k < tr.t.length && tr.t[k] <= replay.t; k++) trail.push(tr.x[k], tr.y[k]);
    replay.cursor.set(id, k);
  }
}
$('replay-slider').addEventListener('input', (e) => {
  if (!replay) return;
  replay.t = Number(e.target.value);
  seekReplayTrails();
});
$('replay-speed').addEventListener('change', (e) => replay && (replay.speed = Number(e.target.value)));
$('replay-play').onclick = () => {
  if (!replay) return;
  if (!replay.playing && replay.t >= replay.t1) {
    replay.t = replay.t0;
    seekReplayTrails();
  }
  replay.playing = !replay.playing;
  $('replay-play').textContent = replay.playing ? 'Pause' : 'Play';
};
$('replay-exit').onclick = () => {
  replay = null;
  $('replay-bar').hidden = true;
};

// ------------------------------------------------------------------ scene
function bboxOf({ regions = [], plan = null, ms = null, withRobots = false }) {
  let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
  const add = (x, y) => {
    if (!Number.isFinite(x) || !Number.isFinite(y)) return;
    x0 = Math.min(x0, x);
    y0 = Math.min(y0, y);
    x1 = Math.max(x1, x);
    y1 = Math.max(y1, y);
  };
  for (const r of regions) for (const [x, y] of r.polygon) add(x, y);
  for (const rp of plan?.robots || []) for (const run of rp.runs || []) for (const [x, y] of run.waypoints) add(x, y);
  if (ms) add(ms[0], ms[1]);
  if (withRobots) for (const r of robots.values()) if (r.d) add(r.d.x, r.d.y);
  return x0 <= x1 ? [x0, y0, x1, y1] : null;
}
function fitAll() {
  const regions = [], plans = [];
  for (const d of missionDetails.values()) if (d.status === 'running' || d.missionId === selectedMission) regions.push(...(d.map?.regions || []));
  if (draft?.preview) regions.push(...draft.preview.regions);
  view.fit(bboxOf({ regions, plan: draftPlan, withRobots: true, ms: mothershipInput() }), 50);
  void plans;
}
$('fit-view').onclick = fitAll;

function colorOf(id) {
  return robots.get(id)?.color || '#bbb';
}

const sceneRobots = [];
function buildScene() {
  sceneRobots.length = 0;
  if (replay) {
    for (const [id, tr] of replay.tracks) {
      const [x, y, th, k] = replayPose(tr, replay.t);
      const trail = replay.trails.get(id);
      let c = replay.cursor.get(id) ?? 0;
      for (; c <= k && c < tr.t.length; c++) trail.push(tr.x[c], tr.y[c]);
      replay.cursor.set(id, c);
      trail.push(x, y);
      sceneRobots.push({ robot_id: id, x, y, theta: th, color: colorOf(id), trail, lost: false, lookahead: null, target: null, l_d: 0 });
    }
  } else {
    for (const id of robotOrder) {
      const r = robots.get(id);
      const d = r.d;
      if (!d) continue;
      const wps = d.run_id != null ? runWaypoints.get(d.run_id) : null;
      const target = wps && d.waypoint_index < wps.length && d.waypoint_count ? wps[d.waypoint_index] : null;
      sceneRobots.push({
        robot_id: id, x: d.x, y: d.y, theta: d.theta, l_d: d.l_d, lookahead: d.mode === 'idle' ? null : d.lookahead, target,
        color: r.color, trail: r.trail, lost: d.health === 'lost' || d.mode === 'link_lost', mode: d.mode,
      });
    }
  }
  const scene = {
    robots: sceneRobots, selected: selectedRobot, showTrails: $('show-trails').checked, showLookahead: $('show-lookahead').checked,
    plans: [], regions: [], trashGrid: null, mothership: null, maxDensity: 0,
  };
  const sel = selectedMission && missionDetails.get(replay ? replay.missionId : selectedMission);
  if (sel) {
    scene.regions = sel.map?.regions || [];
    scene.mothership = sel.mothership;
    if (sel.plan) scene.plans.push({ plan: sel.plan, colorOf });
    if (!replay && trashGrid && trashGrid.missionId === selectedMission) scene.trashGrid = trashGrid;
  } else if (!draft) {
    for (const m of missions) {
      if (m.status !== 'running') continue;
      const d = missionDetails.get(missionId(m));
      if (!d) continue;
      scene.regions.push(...(d.map?.regions || []));
      if (d.plan) scene.plans.push({ plan: d.plan, colorOf });
      scene.mothership ||= d.mothership;
    }
  }
  if (draft) {
    const pm = draft.preview || draft.map;
    if (!draft.fromPolygon) scene.regions = [...scene.regions, ...pm.regions];
    if (draftPlan) scene.plans.push({ plan: draftPlan, colorOf, draft: true });
    scene.mothership = pm.mothership;
  }
  if (view.draft && view.draftClosed) scene.regions = [...scene.regions, { polygon: view.draft, holes: [], density_kg_per_m2: Number($('density').value) }];
  scene.mothership ||= mothershipInput();
  for (const r of scene.regions) scene.maxDensity = Math.max(scene.maxDensity, r.density_kg_per_m2 || 0);
  if (scene.trashGrid) scene.maxDensity = Math.max(scene.maxDensity, scene.trashGrid.maxDensity);
  return scene;
}

// ------------------------------------------------------------------ the loop
let lastPanel = 0, lastReplayUi = 0;
function frame(now) {
  requestAnimationFrame(frame);
  const t0 = performance.now();
  if (replay && replay.playing && stats.last) {
    replay.t = Math.min(replay.t1, replay.t + ((now - stats.last) / 1000) * replay.speed);
    if (replay.t >= replay.t1) {
      replay.playing = false;
      $('replay-play').textContent = 'Play';
    }
  }
  view.draw(buildScene());
  if (!$('robot-detail').hidden) drawCharts();
  if (now - lastPanel > 250) {
    lastPanel = now;
    updatePanels();
  }
  if (replay && now - lastReplayUi > 100) {
    lastReplayUi = now;
    $('replay-slider').value = String(replay.t);
    $('replay-time').textContent = `${fmtTime(replay.t - replay.t0)} / ${fmtTime(replay.t1 - replay.t0)}`;
  }
  const t1 = performance.now();
  const i = stats.n % 600;
  stats.draw[i] = t1 - t0;
  stats.interval[i] = stats.last ? now - stats.last : 0;
  stats.last = now;
  stats.n++;
  if (stats.n % 30 === 0) {
    const f = frameStats();
    $('frame-stats').textContent = `draw ${f.draw_ms_mean.toFixed(2)} / ${f.draw_ms_p95.toFixed(2)} ms · frame ${f.interval_ms_mean.toFixed(1)} ms`;
  }
}

function pct(arr, n, p) {
  const a = Array.from(arr.subarray(0, n)).sort((x, y) => x - y);
  return a.length ? a[Math.min(a.length - 1, Math.floor(p * a.length))] : 0;
}
function frameStats() {
  const n = Math.min(stats.n, 600);
  const iv = stats.n > 600 ? stats.interval : stats.interval.subarray(1, n);
  const m = iv.length;
  const mean = (a) => (a.length ? a.reduce((s, v) => s + v, 0) / a.length : 0);
  return {
    frames: stats.n,
    window: n,
    draw_ms_mean: mean(stats.draw.subarray(0, n)),
    draw_ms_p95: pct(stats.draw, n, 0.95),
    draw_ms_max: n ? Math.max(...stats.draw.subarray(0, n)) : 0,
    interval_ms_mean: mean(iv),
    interval_ms_p95: pct(iv, m, 0.95),
    interval_ms_max: m ? Math.max(...iv) : 0,
    ws_state_frames: wsFrames,
    ws_handler_ms_total: wsHandlerMs,
    robots: robots.size,
  };
}

// ------------------------------------------------------------------ debug hooks for tests
window.skimmerDebug = {
  robots() {
    const rect = canvas.getBoundingClientRect();
    const out = [];
    for (const id of robotOrder) {
      const d = replay ? null : robots.get(id).d;
      const sp = view.screenPos.get(id);
      if (!sp) continue;
      const sr = sceneRobots.find((r) => r.robot_id === id);
      out.push({ robot_id: id, x: d?.x ?? sr?.x, y: d?.y ?? sr?.y, mode: d?.mode, screenX: rect.left + sp[0], screenY: rect.top + sp[1] });
    }
    return out;
  },
  missions() {
    return missions.map((m) => ({ id: missionId(m), status: m.status, ...progressOf(m) }));
  },
  frameStats,
  resetFrameStats() {
    stats.n = 0;
    stats.last = 0;
    wsFrames = 0;
    wsHandlerMs = 0;
  },
  ws: () => ({ ...wsInfo }),
  worldToPage(x, y) {
    const rect = canvas.getBoundingClientRect();
    const [sx, sy] = view.toScreen(x, y);
    return [rect.left + sx, rect.top + sy];
  },
  fit(bbox) {
    view.fit(bbox, 40);
  },
  view: () => ({ cx: view.cx, cy: view.cy, scale_px_per_m: view.s }),
  loadMapFile,
  selectMission,
  selectRobot,
};

// ------------------------------------------------------------------ start
async function start() {
  try {
    // [{id, spec, health, state: RobotTelemetry | null, assignment}]
    const list = await get('/api/v1/robots');
    onState({ robots: (Array.isArray(list) ? list : []).map((i) => i.state ?? (i.x !== undefined ? i : null)).filter(Boolean) });
  } catch (e) {
    console.warn('robots', e);
  }
  connectTelemetry({ onState, onEvent, onStatus: onWsStatus }, { hz: 20 });
  refreshMissions();
  draftChanged();
  requestAnimationFrame(frame);
}
start();
