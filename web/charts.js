// Fixed-size ring buffers of per-robot telemetry and small Canvas 2D time-series charts.

export const HISTORY_S = 60;
const CAP = 1280; // ≥ 60 s at 20 Hz; samples closer than MIN_DT are skipped so faster streams still cover 60 s
const MIN_DT = HISTORY_S / (CAP - 80);

// Columns kept per sample.
export const COLS = ['speed', 'v_ref', 'omega', 'omega_ref', 'u_left', 'u_right'];

export class History {
  constructor() {
    this.t = new Float64Array(CAP);
    this.v = COLS.map(() => new Float32Array(CAP));
    this.head = 0; // next write index
    this.len = 0;
    this.version = 0;
  }
  push(t, r) {
    if (this.len) {
      const last = this.t[(this.head - 1 + CAP) % CAP];
      if (t < last - 1) this.len = 0; // time went back (a restarted worker): start over
      else if (t - last < MIN_DT) return;
    }
    const i = this.head;
    this.t[i] = t;
    this.v[0][i] = Math.hypot(r.v_x, r.v_y);
    this.v[1][i] = r.v_ref;
    this.v[2][i] = r.omega;
    this.v[3][i] = r.omega_ref;
    this.v[4][i] = r.u_left;
    this.v[5][i] = r.u_right;
    this.head = (i + 1) % CAP;
    if (this.len < CAP) this.len++;
    this.version++;
  }
  lastT() {
    return this.len ? this.t[(this.head - 1 + CAP) % CAP] : 0;
  }
}

function fit(canvas) {
  const dpr = window.devicePixelRatio || 1;
  const w = Math.max(1, Math.round(canvas.clientWidth * dpr));
  const h = Math.max(1, Math.round(canvas.clientHeight * dpr));
  if (canvas.width !== w || canvas.height !== h) {
    canvas.width = w;
    canvas.height = h;
  }
  return dpr;
}

// Draws columns `cols` (indices into COLS) of `hist` over the last 60 s.
// range: [lo, hi] fixed, or 'auto0' (0…max) or 'sym' (±max).
export function drawChart(canvas, hist, cols, colors, range) {
  const dpr = fit(canvas);
  const ctx = canvas.getContext('2d');
  const W = canvas.width, H = canvas.height;
  ctx.setTransform(1, 0, 0, 1, 0, 0);
  ctx.clearRect(0, 0, W, H);
  if (!hist || hist.len < 2) return;
  const tEnd = hist.lastT(), tStart = tEnd - HISTORY_S;
  const n = hist.len, start = (hist.head - n + CAP) % CAP;
  let lo, hi;
  if (Array.isArray(range)) [lo, hi] = range;
  else {
    let m = 0;
    for (const c of cols) {
      const a = hist.v[c];
      for (let k = 0; k < n; k++) {
        const i = (start + k) % CAP;
        if (hist.t[i] < tStart) continue;
        const x = Math.abs(a[i]);
        if (x > m) m = x;
      }
    }
    m = m > 0 ? m * 1.15 : 1;
    [lo, hi] = range === 'sym' ? [-m, m] : [0, m];
  }
  const padL = 34 * dpr, padR = 4 * dpr, padT = 4 * dpr, padB = 4 * dpr;
  const sx = (W - padL - padR) / HISTORY_S, sy = (H - padT - padB) / (hi - lo);
  const X = (t) => padL + (t - tStart) * sx;
  const Y = (v) => H - padB - (v - lo) * sy;
  // grid: zero line and 10 s ticks
  ctx.strokeStyle = '#1e3b49';
  ctx.lineWidth = 1;
  ctx.beginPath();
  for (let s = Math.ceil(tStart / 10) * 10; s <= tEnd; s += 10) {
    ctx.moveTo(X(s), padT);
    ctx.lineTo(X(s), H - padB);
  }
  if (lo < 0 && hi > 0) {
    ctx.moveTo(padL, Y(0));
    ctx.lineTo(W - padR, Y(0));
  }
  ctx.stroke();
  ctx.fillStyle = '#86a0ad';
  ctx.font = `${10 * dpr}px system-ui, sans-serif`;
  ctx.textBaseline = 'top';
  ctx.fillText(fmt(hi), 2 * dpr, padT);
  ctx.textBaseline = 'bottom';
  ctx.fillText(fmt(lo), 2 * dpr, H - padB);
  ctx.lineWidth = 1.5 * dpr;
  ctx.lineJoin = 'round';
  cols.forEach((c, ci) => {
    const a = hist.v[c];
    ctx.strokeStyle = colors[ci];
    ctx.beginPath();
    let first = true;
    for (let k = 0; k < n; k++) {
      const i = (start + k) % CAP;
      const t = hist.t[i];
      if (t < tStart) continue;
      const x = X(t), y = Y(Math.max(lo, Math.min(hi, a[i])));
      if (first) {
        ctx.moveTo(x, y);
        first = false;
      } else ctx.lineTo(x, y);
    }
    ctx.stroke();
  });
}

function fmt(v) {
  const a = Math.abs(v);
  return a >= 100 ? v.toFixed(0) : a >= 10 ? v.toFixed(1) : v.toFixed(2);
}
