// The sea state: GET /environment every 5 s into the compass on the map (current, wind, the
// trash's drift, the robots' mean estimate of the current) and the Sea state form that PUTs it.
import { get, put } from './api.js';
import { state, setEnvironment } from './state.js';
import { $, fmt, fmtDir, toast, showError } from './ui.js';

const ENV_POLL_MS = 5000;
const ENV_ABSENT_POLL_MS = 30000; // after a 404: a mothership without /environment
const rad = (deg) => (deg * Math.PI) / 180;
const num = (v, d = 0) => (Number.isFinite(v) ? v : d);

// What an environment ({current: {speed_mps, to_deg, ...}, wind: {speed_mps, from_deg, ...},
// leeway}) means on the map: the current and wind as [east, north] m/s (the wind where it blows
// to), and the drift of floating trash (current + leeway × wind), or null without a current.
export function seaVectors(env) {
  const c = env?.current, w = env?.wind;
  if (!c || !Number.isFinite(c.speed_mps) || !Number.isFinite(c.to_deg)) return null;
  const cur = [c.speed_mps * Math.sin(rad(c.to_deg)), c.speed_mps * Math.cos(rad(c.to_deg))];
  const ws = num(w?.speed_mps), wf = num(w?.from_deg);
  const wind = [-ws * Math.sin(rad(wf)), -ws * Math.cos(rad(wf))];
  const lw = Number.isFinite(env.leeway) ? env.leeway : null;
  const trash = lw != null ? [cur[0] + lw * wind[0], cur[1] + lw * wind[1]] : null;
  return { cur, wind, windKnown: !!w && Number.isFinite(w.speed_mps), leeway: lw, trash };
}

const degOf = ([e, n]) => (Math.atan2(e, n) * 180) / Math.PI;
// "0.30 m/s → 60°" (`dir` is the arrow or "from"); no direction for a speed that rounds to 0
const speedDir = (speed, digits, dir, deg) => `${fmt(speed, digits)} m/s${Math.abs(speed) * 10 ** digits >= 0.5 ? ` ${dir} ${fmtDir(deg)}` : ''}`;

// The compass on the map (#env-overlay) from GET /environment every 5 s, the robots' mean current
// estimate in it (updateEstimate, at 4 Hz), and the Sea state form (PUT /environment, with the
// token). On a server without /environment (a 404, then asked every 30 s) both stay hidden and the
// map is as before.
export function initSea() {
  const form = { dirty: false, timer: 0, estimate: '' };
  const fields = {
    'env-cur-speed': ['current', 'speed_mps'],
    'env-cur-to': ['current', 'to_deg'],
    'env-tide-amp': ['current', 'tidal_amplitude_mps'],
    'env-tide-period': ['current', 'tidal_period_s'],
    'env-wind-speed': ['wind', 'speed_mps'],
    'env-wind-from': ['wind', 'from_deg'],
    'env-gust-std': ['wind', 'gust_std_mps'],
    'env-gust-tau': ['wind', 'gust_tau_s'],
    'env-leeway': [null, 'leeway'],
  };

  async function refresh() {
    clearTimeout(form.timer);
    let wait = ENV_POLL_MS;
    try {
      setEnvironment(await get('/api/v1/environment'));
    } catch (e) {
      setEnvironment(null); // an older server (404: asked again only every 30 s), or the mothership is down
      if (e.status === 404) wait = ENV_ABSENT_POLL_MS;
    }
    render();
    form.timer = setTimeout(refresh, wait);
  }

  function arrow(id, vec, deg) {
    const g = $(id);
    const on = !!vec && Math.hypot(vec[0], vec[1]) > 1e-3;
    g.toggleAttribute('hidden', !on);
    if (on) {
      const r = Math.round(((deg % 360) + 360) % 360);
      g.setAttribute('transform', `rotate(${r})`);
      g.dataset.deg = String(r);
    }
  }
  function line(id, text) {
    const el = $(id);
    el.hidden = !text;
    if (text) el.textContent = text;
  }

  function render() {
    const env = state.environment;
    const v = seaVectors(env);
    $('env-overlay').hidden = !v;
    $('sea-panel').hidden = !v;
    if (!v) return;
    const c = env.current, w = env.wind || {};
    line('env-current', `current ${speedDir(c.speed_mps, 2, '→', c.to_deg)}`);
    line('env-tide', num(c.tidal_amplitude_mps) > 0 ? `tide ±${fmt(c.tidal_amplitude_mps, 2)} m/s, period ${c.tidal_period_s >= 3600 ? `${fmt(c.tidal_period_s / 3600, 1)} h` : `${fmt(c.tidal_period_s, 0)} s`}` : '');
    line('env-wind', v.windKnown ? `wind ${speedDir(w.speed_mps, 1, 'from', w.from_deg)}` : '');
    line('env-gusts', num(w.gust_std_mps) > 0 ? `gusts σ ${fmt(w.gust_std_mps, 1)} m/s, τ ${fmt(w.gust_tau_s, 0)} s` : '');
    line('env-trash', v.trash ? `trash drifts ${speedDir(Math.hypot(...v.trash), 2, '→', degOf(v.trash))} (leeway ${fmt(v.leeway * 100, 1)} %)` : '');
    arrow('env-current-arrow', v.cur, c.to_deg);
    arrow('env-wind-arrow', v.windKnown ? v.wind : null, num(w.from_deg) + 180);
    arrow('env-trash-arrow', v.trash, v.trash ? degOf(v.trash) : 0);
    if (!form.dirty) fill(env);
  }

  // The fleet's mean estimate of the current (robots that are up and send one), at 4 Hz; the DOM
  // only when the text changes.
  function updateEstimate() {
    if (!state.environment) return;
    let e = 0, n = 0, k = 0;
    for (const r of state.robots.values()) {
      const ce = r.d?.current_estimate;
      if (r.d?.health !== 'up' || !ce || !Number.isFinite(ce.east_mps) || !Number.isFinite(ce.north_mps)) continue;
      e += ce.east_mps;
      n += ce.north_mps;
      k++;
    }
    const text = k ? `robots est. ${speedDir(Math.hypot(e / k, n / k), 2, '→', degOf([e, n]))} (${k})` : '';
    if (text !== form.estimate) {
      form.estimate = text;
      line('env-fleet', text);
    }
  }

  function fill(env) {
    for (const [id, [group, key]] of Object.entries(fields)) {
      const v = group ? env[group]?.[key] : env[key];
      $(id).value = Number.isFinite(v) ? String(v) : '';
    }
    $('env-form-state').textContent = '';
  }

  // The last environment with the form's values: what PUT sends (fields the form has no input for,
  // such as the wind's seed, as the mothership gave them).
  function body() {
    const env = state.environment || {};
    const out = { ...env, current: { ...env.current }, wind: { ...env.wind } };
    for (const [id, [group, key]] of Object.entries(fields)) {
      const raw = $(id).value.trim();
      if (raw === '') continue;
      const v = Number(raw);
      if (!Number.isFinite(v)) throw new Error(`${id.replace('env-', '')}: not a number`);
      if (group) out[group][key] = v;
      else out[key] = v;
    }
    return out;
  }

  $('sea-form').addEventListener('input', () => {
    form.dirty = true;
    $('env-form-state').textContent = 'edited';
  });
  $('env-reset').onclick = () => {
    form.dirty = false;
    if (state.environment) fill(state.environment);
  };
  $('env-apply').onclick = async () => {
    try {
      const answer = await put('/api/v1/environment', body());
      form.dirty = false;
      toast('sea state sent', 'info');
      if (answer?.current) {
        setEnvironment(answer);
        render();
      }
      refresh();
    } catch (e) {
      showError(e);
    }
  };
  return { refresh, updateEstimate };
}
