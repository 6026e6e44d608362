// The robots panel: one row per robot (mode, hold fill), the fleet summary in the header, the
// selected robot's detail (with the current as the robot estimates it) with its three charts, and
// Pause / Resume / Return.
import { post } from './api.js';
import { drawChart } from './charts.js';
import { state, subscribe, selectRobot } from './state.js';
import { $, fmt, fmtDir, currentEstimateOf, toast, showError } from './ui.js';

export function modeOf(d) {
  if (!d) return 'unknown';
  if (d.health === 'lost') return 'lost';
  return d.mode || 'unknown';
}

// Wires the panel; returns update(force) (the rows and the detail, at 4 Hz; only where a value
// changed unless forced) and drawCharts() (the selected robot's charts, when it has new samples).
export function initRobotsPanel() {
  const rows = new Map(); // robot id -> { el, mode, bar, kg, last }: the list's DOM
  const charts = { version: -1, robot: null }; // what the charts show now

  function buildRows() {
    const list = $('robot-list');
    for (const id of state.robotOrder) {
      let row = rows.get(id);
      if (!row) {
        const el = document.createElement('div');
        el.className = 'robot-row';
        el.dataset.robotId = id;
        el.innerHTML = `<span class="swatch"></span><span class="rid"></span><span class="mode"></span><span class="mini-bar"><div></div></span><span class="kg muted"></span>`;
        el.querySelector('.rid').textContent = id;
        el.addEventListener('click', () => selectRobot(id));
        row = { el, mode: el.querySelector('.mode'), bar: el.querySelector('.mini-bar > div'), kg: el.querySelector('.kg'), last: '' };
        rows.set(id, row);
      }
      row.el.querySelector('.swatch').style.background = state.robots.get(id).color;
    }
    list.replaceChildren(...state.robotOrder.map((id) => rows.get(id).el));
    $('robot-count').textContent = `(${state.robots.size})`;
  }

  function selectionChanged() {
    const sel = state.selectedRobot;
    for (const [k, row] of rows) row.el.classList.toggle('selected', k === sel);
    $('robot-detail').hidden = !sel;
    if (sel) rows.get(sel)?.el.scrollIntoView({ block: 'nearest' });
    update(true);
  }

  function update(force = false) {
    let up = 0, sweeping = 0, lost = 0;
    const fleet = state.robots;
    for (const id of state.robotOrder) {
      const d = fleet.get(id).d;
      const row = rows.get(id);
      const mode = modeOf(d);
      if (d?.health === 'up') up++;
      if (mode === 'lost' || mode === 'link_lost') lost++;
      if (mode === 'sweeping') sweeping++;
      if (!d || !row) continue;
      const key = `${mode}|${Math.round(d.trash_on_board_kg)}`;
      if (key !== row.last || force) {
        row.last = key;
        row.mode.textContent = mode;
        row.mode.dataset.mode = mode;
        row.el.dataset.mode = mode;
        row.bar.style.transform = `scaleX(${Math.min(1, d.trash_on_board_kg / (d.capacity_kg || 1)).toFixed(3)})`;
        row.kg.textContent = `${Math.round(d.trash_on_board_kg)} kg`;
      }
    }
    $('fleet-summary').textContent = `${state.robots.size} robots · ${up} up · ${sweeping} sweeping${lost ? ` · ${lost} lost` : ''}`;
    const r = state.selectedRobot && state.robots.get(state.selectedRobot);
    if (r && r.d) {
      const d = r.d;
      const mode = modeOf(d);
      $('rd-id').textContent = d.robot_id;
      $('rd-mode').textContent = mode;
      $('rd-mode').dataset.mode = mode;
      $('rd-health').textContent = `health ${d.health} · ${d.worker_id ?? '–'}${d.link === 'remote' ? ' · remote (another host)' : ''}`;
      const speed = Math.hypot(d.v_x, d.v_y);
      $('rd-info').textContent =
        `x ${fmt(d.x)} y ${fmt(d.y)} θ ${fmt((d.theta * 180) / Math.PI, 0)}° · |v| ${fmt(speed, 2)} / ${fmt(d.v_ref, 2)} m/s · ω ${fmt(d.omega, 2)} / ${fmt(d.omega_ref, 2)} · ` +
        `l_d ${fmt(d.l_d)} m · run ${d.run_id ?? '–'} wp ${d.waypoint_count ? `${d.waypoint_index}/${d.waypoint_count}` : '–'} · t ${fmt(d.sim_time_s, 0)} s`;
      const f = Math.min(1, d.trash_on_board_kg / (d.capacity_kg || 1));
      $('rd-trash-bar').style.transform = `scaleX(${f.toFixed(3)})`;
      $('rd-trash-bar').style.transformOrigin = 'left';
      $('rd-trash-bar').style.width = '100%';
      $('rd-trash-text').textContent = `${fmt(d.trash_on_board_kg)} / ${fmt(d.capacity_kg, 0)} kg on board`;
      // the current as this robot estimates it from its own motion (none from an older server)
      const ce = currentEstimateOf(d.current_estimate);
      const ceEl = $('rd-current');
      ceEl.hidden = !ce;
      if (ce) ceEl.textContent = `current est. ${fmt(ce.speed, 2)} m/s${ce.speed >= 0.005 ? ` → ${fmtDir(ce.to)}` : ''}`;
      $('robot-pause').disabled = mode === 'paused' || mode === 'lost';
      $('robot-resume').disabled = mode !== 'paused';
      $('robot-return').disabled = mode === 'lost' || d.run_id == null;
    }
  }

  function drawCharts() {
    const id = state.selectedRobot;
    const r = id && state.robots.get(id);
    if (!r) return;
    if (r.hist.version === charts.version && charts.robot === id) return;
    charts.version = r.hist.version;
    charts.robot = id;
    drawChart($('chart-speed'), r.hist, [0, 1], ['#3fb6d9', '#f0b429'], 'auto0');
    drawChart($('chart-omega'), r.hist, [2, 3], ['#3fb6d9', '#f0b429'], 'sym');
    drawChart($('chart-thrust'), r.hist, [4, 5], ['#5fcf80', '#e57373'], [-100, 100]);
  }

  async function command(cmd) {
    const id = state.selectedRobot;
    if (!id) return;
    try {
      await post(`/api/v1/robots/${encodeURIComponent(id)}/${cmd}`);
      toast(`${cmd} sent to ${id}`, 'info');
    } catch (e) {
      showError(e);
    }
  }

  subscribe('robots', buildRows);
  subscribe('selectedRobot', selectionChanged);
  $('robot-pause').onclick = () => command('pause');
  $('robot-resume').onclick = () => command('resume');
  $('robot-return').onclick = () => command('return');
  return { update, drawCharts };
}
