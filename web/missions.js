// The missions panel: the list (status, coverage, trash, runs, ETA), the selected mission's view
// (runs per robot, Cancel), and the REST polling behind them (GET /missions every 2 s and on
// mission events, the details of the running and the selected missions, the selected one's trash;
// while the missions on the map drift, their drift_m once more in between).
import { get, post } from './api.js';
import { bboxOf } from './map.js';
import { state, missionIdOf, robotPoints, setMissions, setMissionDetail, setSelectedMission, setTrashGrid, noteDrift, forgetDrift, driftNow } from './state.js';
import { $, esc, fmt, fmtTime, fmtDir, toast, showError } from './ui.js';

// ETA: the server's eta_s when it gives one, else the plan's makespan counted from the acceptance
// time (an estimate: the detail's plan is needed, so it shows for the missions whose detail is loaded).
export function progressOf(m) {
  const cov = m.covered_fraction;
  const kg = m.trash_collected_kg;
  let eta = m.eta_s ?? null;
  const d = state.missionDetails.get(missionIdOf(m));
  if (eta == null && m.status === 'running' && d?.plan?.totals && m.created_unix_ms)
    eta = Math.max(0, d.plan.totals.makespan_s - (Date.now() - m.created_unix_ms) / 1000);
  return { cov, kg, eta, runs_finished: m.runs_finished, run_count: m.run_count };
}

// Accepts GET /missions/{id}/trash: {origin:[x0,y0], cell_m, nx, ny, cells_kg:[row-major, row 0 south]}
// (and a few spellings of the grid fields). `prev`: the grid shown so far (for the shading scale).
function normaliseTrash(t, id, prev) {
  if (!t) return null;
  const origin = t.origin ?? (t.x0 != null ? [t.x0, t.y0] : null);
  const cell = t.cell_m ?? t.cell_size_m ?? t.cell;
  const cols = t.cols ?? t.nx ?? t.width, rows = t.rows ?? t.ny ?? t.height;
  const kg = t.cells_kg;
  if (!origin || !cell || !cols || !rows || !Array.isArray(kg) || kg.length < cols * rows) return null;
  // shading scale: the densest cell seen for this mission (the first raster is the fullest)
  let maxKg = prev && prev.missionId === id ? prev.maxKg : 0;
  for (const v of kg) if (v > maxKg) maxKg = v;
  return { origin, cell_m: cell, cols, rows, kg, missionId: id, maxKg, maxDensity: maxKg / (cell * cell) };
}

const driftText = (e) => `${fmt(Math.hypot(e.x, e.y), 1)} m → ${fmtDir((Math.atan2(e.x, e.y) * 180) / Math.PI)}`;

// Wires the panel; returns refresh() (now), refreshSoon() (in 200 ms) and select(id, {fit}).
export function initMissions({ view }) {
  const poll = { timer: 0, driftTimer: 0 };

  function refreshSoon() {
    clearTimeout(poll.timer);
    clearTimeout(poll.driftTimer);
    poll.timer = setTimeout(refresh, 200);
  }
  async function refresh() {
    clearTimeout(poll.timer);
    clearTimeout(poll.driftTimer);
    try {
      const body = await get('/api/v1/missions');
      setMissions(Array.isArray(body) ? body : body?.missions || []);
      noteListDrift();
      // details of the running ones (for run waypoints → target markers) and of the selected one
      const sel = state.selectedMission;
      const want = state.missions.filter((m) => m.status === 'running' || m.status === 'queued').map(missionIdOf);
      if (sel && !want.includes(sel)) want.push(sel);
      await Promise.all(want.slice(0, 8).map(loadDetail));
      // a mission whose list entry and detail have no drift_m (any more) is drawn where it was planned
      for (const m of state.missions) {
        const id = missionIdOf(m);
        if (!m.drift_m && !state.missionDetails.get(id)?.drift_m) forgetDrift(id);
      }
      if (state.selectedMission) {
        await loadTrash(state.selectedMission);
        await loadReport(state.selectedMission);
      }
      render();
    } catch (e) {
      if (!(e instanceof TypeError)) console.warn('missions', e);
    }
    poll.timer = setTimeout(refresh, 2000);
    if (shownDrifting().length) poll.driftTimer = setTimeout(refreshDrift, 1000);
  }

  // drift_m of the list's entries, when the list carries it (the details carry it too)
  function noteListDrift() {
    for (const m of state.missions) if (m.drift_m) noteDrift(missionIdOf(m), m.drift_m);
  }
  // the missions on the map (the running ones and the selected one) whose drift_m the server sends
  const shownDrifting = () =>
    state.missions.map(missionIdOf).filter((id, i) => (state.missions[i].status === 'running' || id === state.selectedMission) && state.drift.has(id));
  // Between two refreshes: only the drift_m of the missions on the map, from the list when it
  // carries it, else from their details (so it is sampled at 1 Hz while they drift).
  async function refreshDrift() {
    const ids = shownDrifting();
    try {
      if (state.missions.some((m) => m.drift_m)) {
        const body = await get('/api/v1/missions');
        for (const m of Array.isArray(body) ? body : body?.missions || []) if (m.drift_m) noteDrift(missionIdOf(m), m.drift_m);
      } else await Promise.all(ids.slice(0, 8).map(loadDetail));
    } catch (e) {
      if (!(e instanceof TypeError)) console.warn('drift', e);
    }
  }
  async function loadDetail(id) {
    return setMissionDetail(id, await get(`/api/v1/missions/${encodeURIComponent(id)}`));
  }
  async function loadTrash(id) {
    const m = state.missions.find((x) => missionIdOf(x) === id);
    const g = state.trashGrid;
    if (g && g.missionId === id && m && m.status !== 'running') return;
    try {
      setTrashGrid(normaliseTrash(await get(`/api/v1/missions/${encodeURIComponent(id)}/trash`), id, state.trashGrid));
    } catch {
      setTrashGrid(null);
    }
  }

  // The report of a finished mission, measured in the world (GET /missions/{id}/report).
  const reports = new Map();
  async function loadReport(id) {
    const m = state.missions.find((x) => missionIdOf(x) === id);
    if (!m || (m.status !== 'done' && m.status !== 'cancelled') || reports.has(id)) return;
    try {
      reports.set(id, await get(`/api/v1/missions/${encodeURIComponent(id)}/report`));
    } catch (e) {
      if (!(e instanceof TypeError)) console.warn('report', e);
    }
  }
  function renderReport(sel) {
    const box = $('mv-report');
    const r = reports.get(sel);
    box.hidden = !r;
    if (!r) return;
    const pct = (v) => (v * 100).toFixed(1) + '%';
    $('mv-report-summary').textContent =
      `collected ${fmt(r.collected_kg)} of ${fmt(r.initial_kg)} kg · missed ${fmt(r.remaining_kg)} kg in ${r.unswept_cells} cells · ` +
      `covered ${pct(r.covered_fraction)} by mass, ${pct(r.covered_area_fraction)} by area · ` +
      `overlap ${pct(r.achieved_overlap_fraction)} (planned ${pct(r.planned_overlap_fraction)}) · ` +
      `${fmt(r.total.distance_m / 1000, 2)} km · ${fmtTime(r.total.sim_time_s)} · ${fmt(r.total.energy_j / 1e6, 2)} MJ`;
    $('mv-report-robots').tBodies[0].innerHTML = r.robots
      .map((b) => `<tr data-robot-id="${esc(b.robot_id)}"><td>${esc(b.robot_id)}</td><td>${fmt(b.collected_kg, 1)}</td>` +
        `<td>${fmt(b.distance_m, 0)} m</td><td>${fmtTime(b.sim_time_s)}</td><td>${fmt(b.energy_j / 1e3, 0)} kJ</td></tr>`)
      .join('');
    const a = $('mv-report-geojson');
    a.href = `/api/v1/missions/${encodeURIComponent(sel)}/report.geojson`;
    a.download = `mission-${sel}-report.geojson`;
  }

  function render() {
    const list = $('mission-list');
    if (!state.missions.length) list.innerHTML = '<div class="muted">no missions yet</div>';
    else
      list.innerHTML = state.missions
        .slice()
        .reverse()
        .map((m) => {
          const id = missionIdOf(m);
          const { cov, kg, eta } = progressOf(m);
          return `<div class="mission-row${id === state.selectedMission ? ' selected' : ''}" data-mission-id="${esc(id)}" data-status="${esc(m.status)}" data-testid="mission-row">
          <strong>${esc(id)}</strong><span class="status" data-status="${esc(m.status)}">${esc(m.status)}</span>
          <span>${cov != null ? (cov * 100).toFixed(0) + '% covered' : ''} · ${fmt(kg, 0)} kg${m.run_count != null ? ` · runs ${m.runs_finished ?? 0}/${m.run_count}` : ''}${eta != null && m.status === 'running' ? ` · ETA ≈${fmtTime(eta)}` : ''}</span>
          <div class="progress"><div style="width:${((cov ?? 0) * 100).toFixed(1)}%"></div></div></div>`;
        })
        .join('');
    renderView();
  }

  function renderView() {
    const box = $('mission-view');
    const sel = state.selectedMission;
    const m = state.missions.find((x) => missionIdOf(x) === sel);
    box.hidden = !m;
    if (!m) return;
    const d = state.missionDetails.get(sel) || m;
    const { cov, kg, eta } = progressOf(d);
    $('mv-title').textContent = `Mission ${sel} · ${d.status}`;
    const tot = d.plan?.totals;
    $('mv-summary').textContent =
      `covered ${cov != null ? (cov * 100).toFixed(1) + '%' : '–'} · collected ${fmt(kg)} kg` +
      (tot ? ` of ${fmt(tot.planned_trash_kg)} planned · ${tot.run_count} runs · ${tot.lane_count} lanes · makespan ${fmtTime(tot.makespan_s)}` : '') +
      (eta != null && d.status === 'running' ? ` · ETA ≈${fmtTime(eta)}` : '') +
      (state.drift.has(sel) ? ` · trash drifted ${driftText(state.drift.get(sel))}` : '');
    $('mission-cancel').disabled = !(d.status === 'running' || d.status === 'queued');
    $('replay-btn').disabled = d.status !== 'done' && d.status !== 'cancelled';
    const rows = [];
    const runsStatus = Array.isArray(d.runs) ? d.runs : [];
    const row = (robot, label, st, run) => {
      const color = state.robots.get(robot)?.color || '#aaa';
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
    renderReport(sel);
  }

  // Selects mission `id` (null: none), loads its detail and trash; with fit, frames it.
  async function select(id, { fit = false } = {}) {
    setSelectedMission(id);
    render();
    if (id) {
      try {
        await loadDetail(id);
        await loadTrash(id);
        await loadReport(id);
        render();
        const d = state.missionDetails.get(id);
        if (fit && d) view.fit(bboxOf({ regions: d.map?.regions || [], plan: d.plan, ms: d.mothership, points: robotPoints(), drift: driftNow(id, performance.now()) }), 60);
      } catch (e) {
        showError(e);
      }
    }
  }

  $('mission-list').addEventListener('click', (e) => {
    const row = e.target.closest('.mission-row');
    if (!row) return;
    select(row.dataset.missionId === state.selectedMission ? null : row.dataset.missionId, { fit: true });
  });
  $('mission-close').onclick = () => select(null);
  $('mission-cancel').onclick = async () => {
    const id = state.selectedMission;
    if (!id) return;
    try {
      await post(`/api/v1/missions/${encodeURIComponent(id)}/cancel`);
      toast(`mission ${id} cancelled`, 'info');
      refreshSoon();
    } catch (e) {
      showError(e);
    }
  };
  return { refresh, refreshSoon, select };
}
