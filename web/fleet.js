// The fleet on the map: trails, look-ahead circles, target markers, hulls and labels, drawn on the
// map's top layer every frame. Built for a thousand robots (web/README.md, "Performance"): one
// path per colour rather than one per robot, what lies off the canvas skipped, trails thinned to a
// point every TRAIL_PX, 1 px lines (Skia's hairlines), and the smallest hulls copied from
// pre-drawn ones at whole pixels.

export const HULL_L = 6, HULL_W = 2;
const TRAIL_CAP = 600; // points per robot (≥ 30 s at 20 Hz; only pushed when the robot moved)
const TRAIL_MIN_STEP = 0.15; // m
const TRAIL_PX = 1.5; // a trail is drawn through a point about every this many px
const HEADINGS = 64; // headings of the pre-drawn small hulls (5.6° apart)
const SPRITE_PX = 16; // their cell [CSS px]: a 12 px hull at any heading, with its outline
const LOST = 'lost'; // the sprites' key for a lost robot's hull


export class Trail {
  constructor() {
    this.xy = new Float32Array(TRAIL_CAP * 2);
    this.head = 0;
    this.len = 0;
  }
  push(x, y) {
    if (this.len) {
      const j = ((this.head - 1 + TRAIL_CAP) % TRAIL_CAP) * 2;
      const dx = x - this.xy[j], dy = y - this.xy[j + 1];
      if (dx * dx + dy * dy < TRAIL_MIN_STEP * TRAIL_MIN_STEP) return;
      if (dx * dx + dy * dy > 400) this.len = 0; // a jump (replay seek, reset): no line across it
    }
    this.xy[this.head * 2] = x;
    this.xy[this.head * 2 + 1] = y;
    this.head = (this.head + 1) % TRAIL_CAP;
    if (this.len < TRAIL_CAP) this.len++;
  }
  clear() {
    this.len = 0;
  }
}

// Robot i's colour (of n): golden-angle hues; past 64 robots rounded to 10° (36 colours), so that
// the map draws a large fleet in a few dozen batches (the hues of neighbours still differ).
export function robotColor(i, n = 0) {
  const h = (i * 137.508) % 360;
  return `hsl(${n > 64 ? (Math.round(h / 10) * 10) % 360 : h} 75% 62%)`;
}

// The robots by colour: Map(color -> [robot]).
function byColor(robots) {
  const m = new Map();
  for (const r of robots) {
    const l = m.get(r.color);
    l ? l.push(r) : m.set(r.color, [r]);
  }
  return m;
}

// The atlas of 12 px hulls of `color` (LOST: a lost robot's), one per heading, at `dpr`.
function sprites(view, color, dpr) {
  const key = `${color}@${dpr}`;
  let a = view.sprites.get(key);
  if (a) return a;
  const C = SPRITE_PX;
  a = document.createElement('canvas');
  a.width = HEADINGS * C * dpr;
  a.height = C * dpr;
  const g = a.getContext('2d');
  const k = 12 / HULL_L, L = HULL_L / 2, B = HULL_W / 2, bow = L - 1.2;
  for (let h = 0; h < HEADINGS; h++) {
    const th = (h / HEADINGS) * 2 * Math.PI, c = Math.cos(th) * k, sn = Math.sin(th) * k;
    g.setTransform(dpr, 0, 0, dpr, (h * C + C / 2) * dpr, (C / 2) * dpr);
    g.beginPath();
    g.moveTo(-L * c + B * sn, L * sn + B * c);
    g.lineTo(bow * c + B * sn, -bow * sn + B * c);
    g.lineTo(L * c, -L * sn);
    g.lineTo(bow * c - B * sn, -bow * sn - B * c);
    g.lineTo(-L * c - B * sn, L * sn - B * c);
    g.closePath();
    g.fillStyle = color === LOST ? '#777' : color;
    g.fill();
    g.lineWidth = 1;
    g.strokeStyle = color === LOST ? '#ef5350' : '#0b1920';
    g.stroke();
  }
  view.sprites.set(key, a);
  return a;
}


// Draws `scene.robots` on `ctx` (CSS px, the view's transform set); wx/wy: metres to screen.
// Records each robot's screen position in view.screenPos (clicks, tests).
export function drawFleet(view, ctx, scene, wx, wy) {
  const { W, H, s, dpr } = view;
  const robots = scene.robots || [];
  // Robots are drawn in batches: one path per colour (a large fleet has at most 36 colours, see
  // robotColor) for trails, target markers and hulls, not one per robot; what lies off the
  // canvas is skipped, and trails are thinned to a point every TRAIL_PX on screen.
  const groups = byColor(robots);
  const off = (X, Y, m) => X < -m || Y < -m || X > W + m || Y > H + m;

  // trails: 6 chunks of rising opacity along each trail, one path per colour and chunk
  // (1 px lines with mitred joins: Skia's hairlines, cheaper to rasterise than 1.5 px round-joined)
  if (scene.showTrails) {
    ctx.lineWidth = 1;
    ctx.lineJoin = 'miter';
    const CH = 6;
    const stride = Math.max(1, Math.floor(TRAIL_PX / (s * TRAIL_MIN_STEP)));
    const reach = TRAIL_CAP * 2 * s; // a trail's screen extent is at most this (≤ 2 m a point)
    for (const [color, list] of groups) {
      ctx.strokeStyle = color;
      for (let c = 0; c < CH; c++) {
        ctx.globalAlpha = 0.08 + (0.7 * (c + 1)) / CH;
        ctx.beginPath();
        for (const r of list) {
          const t = r.trail;
          if (!t || t.len < 2 || off(wx(r.x), wy(r.y), reach)) continue;
          const n = t.len, start = (t.head - n + TRAIL_CAP) % TRAIL_CAP;
          const a = Math.floor((c * (n - 1)) / CH), b = Math.floor(((c + 1) * (n - 1)) / CH);
          if (b <= a) continue;
          for (let k = a; k <= b; k += k === b ? 1 : Math.min(stride, b - k)) {
            const i = ((start + k) % TRAIL_CAP) * 2;
            const X = wx(t.xy[i]), Y = wy(t.xy[i + 1]);
            k === a ? ctx.moveTo(X, Y) : ctx.lineTo(X, Y);
          }
        }
        ctx.stroke();
      }
    }
    ctx.globalAlpha = 1;
  }

  // look-ahead circles and points (only where the circle is ≥ 4 px, or for the selected robot)
  if (scene.showLookahead) {
    ctx.lineWidth = 1;
    for (const r of robots) {
      if (r.lost || !r.lookahead) continue;
      const sel = r.robot_id === scene.selected;
      if (!sel && s * r.l_d < 4) continue;
      const X = wx(r.x), Y = wy(r.y);
      if (off(X, Y, r.l_d * s + 10)) continue;
      ctx.strokeStyle = sel ? 'rgba(255,255,255,0.8)' : 'rgba(255,255,255,0.25)';
      ctx.beginPath();
      ctx.arc(X, Y, Math.max(1, r.l_d * s), 0, 2 * Math.PI);
      ctx.stroke();
      ctx.fillStyle = r.color;
      ctx.beginPath();
      ctx.arc(wx(r.lookahead[0]), wy(r.lookahead[1]), sel ? 3.5 : 2.5, 0, 2 * Math.PI);
      ctx.fill();
    }
  }
  // target waypoints: a diamond each (1 px), one path per colour; the selected robot's bolder,
  // with a dashed line to it
  ctx.lineWidth = 1;
  let selTarget = null;
  const diamond = (X, Y) => {
    ctx.moveTo(X - 5, Y);
    ctx.lineTo(X, Y - 5);
    ctx.lineTo(X + 5, Y);
    ctx.lineTo(X, Y + 5);
    ctx.closePath();
  };
  for (const [color, list] of groups) {
    ctx.strokeStyle = color;
    ctx.beginPath();
    for (const r of list) {
      if (!r.target) continue;
      const X = wx(r.target[0] + (r.tdx || 0)), Y = wy(r.target[1] + (r.tdy || 0));
      if (r.robot_id === scene.selected) selTarget = [r, X, Y];
      if (off(X, Y, 6)) continue;
      diamond(X, Y);
    }
    ctx.stroke();
  }
  if (selTarget) {
    const [r, X, Y] = selTarget;
    ctx.strokeStyle = r.color;
    ctx.lineWidth = 2;
    ctx.beginPath();
    diamond(X, Y);
    ctx.stroke();
    ctx.setLineDash([3, 3]);
    ctx.beginPath();
    ctx.moveTo(wx(r.x), wy(r.y));
    ctx.lineTo(X, Y);
    ctx.stroke();
    ctx.setLineDash([]);
  }

  // hulls: 6 m × 2 m with a pointed bow; never smaller than ~12 px long so they stay visible.
  // One fill per colour (lost ones grey), then every outline in one stroke (lost ones red).
  const k = Math.max(s, 12 / HULL_L);
  const L = HULL_L / 2, B = HULL_W / 2, bow = L - 1.2;
  const hull = (r) => {
    const X = wx(r.x), Y = wy(r.y);
    const c = Math.cos(r.theta) * k, sn = Math.sin(r.theta) * k;
    // body (u, v) -> screen: X + u c - v sn, Y - (u sn + v c)
    ctx.moveTo(X - L * c + B * sn, Y + L * sn + B * c);
    ctx.lineTo(X + bow * c + B * sn, Y - bow * sn + B * c);
    ctx.lineTo(X + L * c, Y - L * sn);
    ctx.lineTo(X + bow * c - B * sn, Y - bow * sn - B * c);
    ctx.lineTo(X - L * c - B * sn, Y + L * sn - B * c);
    ctx.closePath();
  };
  const margin = HULL_L * k;
  let selected = null;
  for (const r of robots) {
    const X = wx(r.x), Y = wy(r.y);
    const p = view.screenPos.get(r.robot_id);
    if (p) {
      p[0] = X;
      p[1] = Y;
    } else view.screenPos.set(r.robot_id, [X, Y]);
    if (r.robot_id === scene.selected) selected = r;
  }
  const fillHulls = (list, lost, fill, stroke) => {
    ctx.beginPath();
    let any = false;
    for (const r of list) {
      if (r.lost !== lost || off(wx(r.x), wy(r.y), margin)) continue;
      hull(r);
      any = true;
    }
    if (!any) return;
    ctx.fillStyle = fill;
    ctx.fill();
    ctx.lineWidth = 1;
    ctx.strokeStyle = stroke;
    ctx.stroke();
  };
  if (k * HULL_L <= 12.001) {
    // the smallest hulls (12 px): copies of pre-drawn ones, HEADINGS headings a colour
    const C = SPRITE_PX;
    ctx.imageSmoothingEnabled = false;
    for (const r of robots) {
      const X = wx(r.x), Y = wy(r.y);
      if (off(X, Y, C)) continue;
      const atlas = sprites(view, r.lost ? LOST : r.color, dpr);
      const h = ((Math.round((r.theta / (2 * Math.PI)) * HEADINGS) % HEADINGS) + HEADINGS) % HEADINGS;
      // whole device pixels, unfiltered: a plain copy
      ctx.drawImage(atlas, h * C * dpr, 0, C * dpr, C * dpr, Math.round((X - C / 2) * dpr) / dpr, Math.round((Y - C / 2) * dpr) / dpr, C, C);
    }
  } else {
    for (const [color, list] of groups) fillHulls(list, false, color, '#0b1920');
    fillHulls(robots, true, '#777', '#ef5350');
  }
  if (selected) {
    ctx.beginPath();
    hull(selected);
    ctx.lineWidth = 2.5;
    ctx.strokeStyle = '#fff';
    ctx.stroke();
  }
  // labels when they fit
  ctx.font = '11px system-ui, sans-serif';
  ctx.textBaseline = 'bottom';
  for (const r of robots) {
    const sel = r.robot_id === scene.selected;
    if (!(sel || s > 3 || robots.length <= 12)) continue;
    const X = wx(r.x), Y = wy(r.y);
    if (off(X, Y, 50)) continue;
    ctx.fillStyle = r.lost ? '#ef9a9a' : '#dce8ee';
    ctx.fillText(r.robot_id, X + 8, Y - 6);
  }
}
