// Small DOM and formatting helpers shared by the panels, and the toast.
import { ApiError } from './api.js';

export const $ = (id) => document.getElementById(id);
export const fmt = (v, d = 1) => (v == null || !Number.isFinite(v) ? '–' : v.toFixed(d));
export const fmtTime = (s) => {
  if (s == null || !Number.isFinite(s)) return '–';
  s = Math.max(0, Math.round(s));
  const h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60), ss = s % 60;
  return h ? `${h}:${String(m).padStart(2, '0')}:${String(ss).padStart(2, '0')}` : `${m}:${String(ss).padStart(2, '0')}`;
};
// A direction in degrees clockwise from north, as 0°…359°.
export const fmtDir = (deg) => (deg == null || !Number.isFinite(deg) ? '–' : `${((Math.round(deg) % 360) + 360) % 360}°`);
// A robot's current_estimate ({east_mps, north_mps, speed_mps, to_deg}) as {speed, to} (speed in
// m/s, to: degrees clockwise from north it flows to), or null when it has none.
export function currentEstimateOf(ce) {
  if (!ce || typeof ce !== 'object') return null;
  const e = ce.east_mps, n = ce.north_mps;
  const speed = Number.isFinite(ce.speed_mps) ? ce.speed_mps : Number.isFinite(e) && Number.isFinite(n) ? Math.hypot(e, n) : null;
  const to = Number.isFinite(ce.to_deg) ? ce.to_deg : Number.isFinite(e) && Number.isFinite(n) ? (Math.atan2(e, n) * 180) / Math.PI : null;
  return speed == null ? null : { speed, to };
}
export const esc = (s) => String(s).replace(/[&<>"']/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' })[c]);

// A message in #toast: errors for 6 s, 'info' for 2.5 s.
export function toast(msg, kind = 'error') {
  const t = $('toast');
  t.textContent = msg;
  t.className = kind === 'info' ? 'info' : '';
  t.hidden = false;
  clearTimeout(Number(t.dataset.timer));
  t.dataset.timer = String(setTimeout(() => (t.hidden = true), kind === 'info' ? 2500 : 6000));
}
export function showError(e) {
  if (e instanceof ApiError && e.code === 'cancelled') return;
  toast(e instanceof ApiError ? `${e.message} (${e.status} ${e.code})` : String(e.message || e));
}
