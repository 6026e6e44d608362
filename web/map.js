// The map: a camera in metres (x east, y north), pan/zoom, and the Canvas 2D drawing of a scene
// (the robots in fleet.js).
import { drawFleet } from './fleet.js';


function niceStep(raw) {
  const p = 10 ** Math.floor(Math.log10(raw));
  const m = raw / p;
  return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
}

// Whether waypoint i of a run of n drifts with its mission's trash: all but the first and the last,
// which are the mothership (home) and stay where they are.
export const drifts = (i, n) => i > 0 && i < n - 1;

// The bounding box [x0, y0, x1, y1] of regions' outlines, a plan's waypoints, the point `ms` and
// `points` ([[x, y]]), or null when there is nothing. `drift` ([dx, dy] or null) moves the regions
// and the plan's waypoints (but its runs' first and last) as the map draws them.
export function bboxOf({ regions = [], plan = null, ms = null, points = [], drift = null }) {
  const dx = drift?.[0] || 0, dy = drift?.[1] || 0;
  let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
  const add = (x, y) => {
    if (!Number.isFinite(x) || !Number.isFinite(y)) return;
    x0 = Math.min(x0, x);
    y0 = Math.min(y0, y);
    x1 = Math.max(x1, x);
    y1 = Math.max(y1, y);
  };
  for (const r of regions) for (const [x, y] of r.polygon) add(x + dx, y + dy);
  for (const rp of plan?.robots || [])
    for (const run of rp.runs || []) run.waypoints.forEach(([x, y], i, w) => (drifts(i, w.length) ? add(x + dx, y + dy) : add(x, y)));
  if (ms) add(ms[0], ms[1]);
  for (const [x, y] of points) add(x, y);
  return x0 <= x1 ? [x0, y0, x1, y1] : null;
}

// A run's lane indices as a Set, made once per run object.
const laneSets = new WeakMap();
function laneSet(run) {
  let l = laneSets.get(run);
  if (!l) laneSets.set(run, (l = new Set(run.lanes || [])));
  return l;
}

export class MapView {
  constructor(canvas, hooks = {}) {
    this.canvas = canvas;
    this.ctx = canvas.getContext('2d');
    this.hooks = hooks; // onClickWorld(x,y,ev), onDraftChange(), onCursor(x,y), onSelectRobot(id), basemap(ctx, view)
    this.cx = 0;
    this.cy = 0;
    this.s = 4; // px per metre (CSS px)
    this.W = 1;
    this.H = 1;
    this.dpr = 1;
    this.drawing = false;
    this.draft = null; // [[x,y],...] while drawing or once closed
    this.draftClosed = false;
    this.cursor = null;
    this.trashCanvas = null;
    this.trashKey = null;
    this.screenPos = new Map(); // robot_id -> [sx, sy] of the last frame (CSS px, canvas-relative)
    // Two layers: what changes only with the view or the plan (background, chart, grid, trash,
    // regions, plans, mothership, scale bar) on a canvas under this one, redrawn when its key
    // changes (and at 4 Hz, for tiles that arrive); the robots and the draft on this one, every frame.
    this.under = document.createElement('canvas');
    this.under.className = 'map-under';
    this.under.setAttribute('aria-hidden', 'true');
    canvas.before(this.under);
    this.uctx = this.under.getContext('2d');
    this.underKey = '';
    this.underAt = 0;
    this.objIds = new WeakMap(); // a number for each object the under layer's key names
    this.nextObjId = 1;
    this.sprites = new Map(); // fleet.js's pre-drawn small hulls: colour -> atlas canvas
    this._wire();
  }

  // ---- camera
  toScreen(x, y) {
    return [(x - this.cx) * this.s + this.W / 2, this.H / 2 - (y - this.cy) * this.s];
  }
  toWorld(sx, sy) {
    return [(sx - this.W / 2) / this.s + this.cx, (this.H / 2 - sy) / this.s + this.cy];
  }
  fit(bbox, margin = 40) {
    if (!bbox) return;
    this.resize();
    const [x0, y0, x1, y1] = bbox;
    this.cx = (x0 + x1) / 2;
    this.cy = (y0 + y1) / 2;
    const w = Math.max(10, x1 - x0), h = Math.max(10, y1 - y0);
    this.s = Math.max(0.02, Math.min(80, Math.min((this.W - 2 * margin) / w, (this.H - 2 * margin) / h)));
  }
  resize() {
    const dpr = window.devicePixelRatio || 1;
    const w = this.canvas.clientWidth, h = this.canvas.clientHeight;
    if (w !== this.W || h !== this.H || dpr !== this.dpr) {
      this.W = w;
      this.H = h;
      this.dpr = dpr;
      this.canvas.width = this.under.width = Math.max(1, Math.round(w * dpr));
      this.canvas.height = this.under.height = Math.max(1, Math.round(h * dpr));
      this.underKey = '';
    }
  }

  // ---- input
  setDrawing(on) {
    this.drawing = on;
    if (on) {
      this.draft = [];
      this.draftClosed = false;
    }
    this.canvas.classList.toggle('drawing', on);
    this.hooks.onDraftChange?.();
  }
  closeDraft() {
    if (!this.drawing) return;
    if (this.draft.length >= 3) {
      this.draftClosed = true;
      this.drawing = false;
      this.canvas.classList.remove('drawing');
      this.hooks.onDraftChange?.();
    }
  }
  cancelDraft() {
    this.drawing = false;
    this.draft = null;
    this.draftClosed = false;
    this.canvas.classList.remove('drawing');
    this.hooks.onDraftChange?.();
  }
  _wire() {
    const c = this.canvas;
    let drag = null;
    let lastClick = { t: 0, x: 0, y: 0 };
    const local = (e) => {
      const r = c.getBoundingClientRect();
      return [e.clientX - r.left, e.clientY - r.top];
    };
    c.addEventListener('pointerdown', (e) => {
      if (e.button !== 0) return;
      const [x, y] = local(e);
      drag = { x, y, cx: this.cx, cy: this.cy, moved: false };
      c.setPointerCapture(e.pointerId);
    });
    c.addEventListener('pointermove', (e) => {
      const [x, y] = local(e);
      this.cursor = this.toWorld(x, y);
      this.hooks.onCursor?.(this.cursor);
      if (!drag) return;
      const dx = x - drag.x, dy = y - drag.y;
      if (!drag.moved && dx * dx + dy * dy < 16) return;
      drag.moved = true;
      c.classList.add('panning');
      this.cx = drag.cx - dx / this.s;
      this.cy = drag.cy + dy / this.s;
    });
    c.addEventListener('pointerup', (e) => {
      const d = drag;
      drag = null;
      c.classList.remove('panning');
      if (!d || d.moved) return;
      const [x, y] = local(e);
      const now = performance.now();
      const dbl = now - lastClick.t < 350 && Math.hypot(x - lastClick.x, y - lastClick.y) < 6;
      lastClick = { t: now, x, y };
      if (this.drawing) {
        if (!dbl) {
          this.draft.push(this.toWorld(x, y));
          this.hooks.onDraftChange?.();
        }
        return;
      }
      // select the nearest robot within 14 px
      let best = null, bd = 14 * 14;
      for (const [id, [sx, sy]] of this.screenPos) {
        const dd = (sx - x) ** 2 + (sy - y) ** 2;
        if (dd < bd) {
          bd = dd;
          best = id;
        }
      }
      if (best) this.hooks.onSelectRobot?.(best);
    });
    c.addEventListener('dblclick', (e) => {
      if (this.drawing) {
        e.preventDefault();
        this.closeDraft();
      }
    });
    c.addEventListener(
      'wheel',
      (e) => {
        e.preventDefault();
        const [x, y] = local(e);
        const [wx, wy] = this.toWorld(x, y);
        const k = Math.exp(-e.deltaY * (e.deltaMode === 1 ? 0.05 : 0.0015));
        this.s = Math.max(0.02, Math.min(200, this.s * k));
        // keep the world point under the cursor
        this.cx = wx - (x - this.W / 2) / this.s;
        this.cy = wy + (y - this.H / 2) / this.s;
      },
      { passive: false },
    );
    window.addEventListener('keydown', (e) => {
      if (!this.drawing) return;
      if (e.target instanceof HTMLInputElement) return;
      if (e.key === 'Enter') this.closeDraft();
      else if (e.key === 'Escape') this.cancelDraft();
      else if (e.key === 'Backspace' && this.draft.length) {
        this.draft.pop();
        this.hooks.onDraftChange?.();
      }
    });
  }

  // ---- trash grid as an offscreen image, one pixel per cell
  _trashImage(grid, maxDensity) {
    const key = grid;
    if (this.trashKey === key) return this.trashCanvas;
    const { cols, rows, kg, cell_m } = grid;
    const cv = this.trashCanvas && this.trashCanvas.width === cols && this.trashCanvas.height === rows ? this.trashCanvas : document.createElement('canvas');
    cv.width = cols;
    cv.height = rows;
    const g = cv.getContext('2d');
    const img = g.createImageData(cols, rows);
    const area = cell_m * cell_m;
    for (let j = 0; j < rows; j++) {
      for (let i = 0; i < cols; i++) {
        const v = kg[j * cols + i] / area / maxDensity;
        const p = ((rows - 1 - j) * cols + i) * 4; // row 0 is the southmost: flip
        img.data[p] = 214;
        img.data[p + 1] = 140;
        img.data[p + 2] = 60;
        img.data[p + 3] = v > 0 ? Math.round(40 + 180 * Math.min(1, v)) : 0;
      }
    }
    g.putImageData(img, 0, 0);
    this.trashCanvas = cv;
    this.trashKey = key;
    return cv;
  }

  // ---- drawing
  // What the under layer shows depends on: the view, and the identity and drawn offset of each
  // plan, region set and trash raster, and the mothership.
  _underKey(scene) {
    const px = (v) => Math.round((v || 0) * this.s * 4); // quarter pixels
    let k = `${this.cx},${this.cy},${this.s},${this.W},${this.H},${this.dpr},${scene.mothership},${scene.maxDensity}`;
    for (const p of scene.plans || []) k += `|p${this._objId(p.plan)},${px(p.dx)},${px(p.dy)},${p.draft ? 1 : 0}`;
    for (const r of scene.regionSets || []) k += `|r${this._objId(r.regions)},${r.regions.length},${px(r.dx)},${px(r.dy)}`;
    if (scene.trashGrid) k += `|t${this._objId(scene.trashGrid)},${px(scene.trashDx)},${px(scene.trashDy)}`;
    return k;
  }

  _objId(o) {
    if (!o) return 0;
    let id = this.objIds.get(o);
    if (!id) this.objIds.set(o, (id = this.nextObjId++));
    return id;
  }

  _drawUnder(scene) {
    const ctx = this.uctx, dpr = this.dpr, W = this.W, H = this.H, s = this.s;
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.fillStyle = '#0f2a3a';
    ctx.fillRect(0, 0, W, H);
    this.hooks.basemap?.(ctx, this); // the chart under everything (basemap.js), the grid over it
    this._grid(ctx);

    // world transform for geometry: screen = (x - cx)*s + W/2, (cy - y)*s + H/2
    const wx = (x) => (x - this.cx) * s + W / 2;
    const wy = (y) => H / 2 - (y - this.cy) * s;
    const ring = (pts) => {
      for (let i = 0; i < pts.length; i++) {
        const X = wx(pts[i][0]), Y = wy(pts[i][1]);
        i ? ctx.lineTo(X, Y) : ctx.moveTo(X, Y);
      }
      ctx.closePath();
    };

    // trash: remaining per cell when a mission is selected, else region density; both moved by
    // their mission's drift with a canvas translation (the raster's image is not rebuilt)
    const maxD = Math.max(1e-6, scene.maxDensity || 0.05);
    if (scene.trashGrid) {
      const g = scene.trashGrid;
      const img = this._trashImage(g, maxD);
      ctx.imageSmoothingEnabled = false;
      ctx.translate((scene.trashDx || 0) * s, -(scene.trashDy || 0) * s);
      ctx.drawImage(img, wx(g.origin[0]), wy(g.origin[1] + g.rows * g.cell_m), g.cols * g.cell_m * s, g.rows * g.cell_m * s);
      ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    }
    for (const set of scene.regionSets || []) {
      if (!set.regions.length) continue;
      ctx.translate((set.dx || 0) * s, -(set.dy || 0) * s);
      for (const r of set.regions) {
        ctx.beginPath();
        ring(r.polygon);
        for (const h of r.holes || []) ring(h);
        if (!scene.trashGrid) {
          const a = 0.15 + 0.6 * Math.min(1, r.density_kg_per_m2 / maxD);
          ctx.fillStyle = `rgba(214,140,60,${a.toFixed(3)})`;
          ctx.fill('evenodd');
        }
        ctx.strokeStyle = 'rgba(240,180,100,0.9)';
        ctx.lineWidth = 1;
        ctx.stroke();
      }
      ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    }

    // plans: lanes thick, transits/turns thin and dashed; all but each run's ends moved by the drift
    for (const p of scene.plans || []) this._plan(ctx, p, wx, wy);

    // mothership
    if (scene.mothership) {
      const [X, Y] = [wx(scene.mothership[0]), wy(scene.mothership[1])];
      ctx.fillStyle = '#e8eef2';
      ctx.strokeStyle = '#0f2a3a';
      ctx.lineWidth = 2;
      ctx.beginPath();
      ctx.rect(X - 7, Y - 7, 14, 14);
      ctx.fill();
      ctx.stroke();
      ctx.fillStyle = '#0f2a3a';
      ctx.font = 'bold 10px system-ui, sans-serif';
      ctx.textAlign = 'center';
      ctx.textBaseline = 'middle';
      ctx.fillText('M', X, Y + 0.5);
      ctx.textAlign = 'start';
    }

    this._scaleBar(ctx);
  }

  draw(scene) {
    this.resize();
    const now = performance.now();
    const key = this._underKey(scene);
    if (key !== this.underKey || now - this.underAt > 250) {
      this.underKey = key;
      this.underAt = now;
      this._drawUnder(scene);
    }
    const ctx = this.ctx, dpr = this.dpr, W = this.W, H = this.H, s = this.s;
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, W, H);
    const wx = (x) => (x - this.cx) * s + W / 2;
    const wy = (y) => H / 2 - (y - this.cy) * s;

    drawFleet(this, ctx, scene, wx, wy);
    drawNearMisses(ctx, scene.nearMisses || [], now, wx, wy);

    // draft polygon
    if (this.draft && this.draft.length) {
      ctx.strokeStyle = '#7fe3ff';
      ctx.fillStyle = 'rgba(127,227,255,0.15)';
      ctx.lineWidth = 2;
      ctx.beginPath();
      this.draft.forEach(([x, y], i) => (i ? ctx.lineTo(wx(x), wy(y)) : ctx.moveTo(wx(x), wy(y))));
      if (this.drawing && this.cursor) ctx.lineTo(wx(this.cursor[0]), wy(this.cursor[1]));
      if (this.draftClosed) ctx.closePath();
      ctx.fill();
      ctx.stroke();
      ctx.fillStyle = '#7fe3ff';
      for (const [x, y] of this.draft) ctx.fillRect(wx(x) - 3, wy(y) - 3, 6, 6);
    }
  }

  // p: {plan, colorOf, draft, dx, dy}: (dx, dy) is the mission's drift, which moves every waypoint
  // but each run's first and last (home). One dashed path (transits and turns) and one path of lanes
  // per robot colour.
  _plan(ctx, p, wx, wy) {
    const alpha = p.draft ? 0.95 : 0.6;
    const dx = p.dx || 0, dy = p.dy || 0;
    const runsByColor = new Map();
    for (const rp of p.plan.robots || []) {
      const color = p.colorOf(rp.robot_id);
      const l = runsByColor.get(color) || [];
      runsByColor.set(color, l);
      for (const run of rp.runs || []) if ((run.waypoints || []).length >= 2) l.push(run);
    }
    const seg = (w, n, i) => {
      const a = drifts(i, n) ? 1 : 0, b = drifts(i + 1, n) ? 1 : 0;
      ctx.moveTo(wx(w[i][0] + a * dx), wy(w[i][1] + a * dy));
      ctx.lineTo(wx(w[i + 1][0] + b * dx), wy(w[i + 1][1] + b * dy));
    };
    for (const [color, runs] of runsByColor) {
      if (!runs.length) continue;
      ctx.strokeStyle = color;
      // thin path (transits and turns)
      ctx.globalAlpha = alpha * 0.55;
      ctx.lineWidth = 1;
      ctx.setLineDash([4, 4]);
      ctx.beginPath();
      for (const run of runs) {
        const w = run.waypoints, n = w.length;
        const lanes = laneSet(run);
        for (let i = 0; i + 1 < n; i++) if (!lanes.has(i)) seg(w, n, i);
      }
      ctx.stroke();
      ctx.setLineDash([]);
      // swept lanes
      ctx.globalAlpha = alpha;
      ctx.lineWidth = Math.max(1.5, Math.min(6, 2 * this.s * 0.5));
      ctx.beginPath();
      for (const run of runs) {
        const w = run.waypoints, n = w.length;
        for (const i of run.lanes || []) if (i + 1 < n) seg(w, n, i);
      }
      ctx.stroke();
    }
    ctx.globalAlpha = 1;
  }

  _grid(ctx) {
    const step = niceStep(90 / this.s);
    const [x0, y1] = this.toWorld(0, 0), [x1, y0] = this.toWorld(this.W, this.H);
    ctx.strokeStyle = 'rgba(120,170,195,0.13)';
    ctx.lineWidth = 1;
    ctx.beginPath();
    for (let x = Math.ceil(x0 / step) * step; x <= x1; x += step) {
      const X = Math.round((x - this.cx) * this.s + this.W / 2) + 0.5;
      ctx.moveTo(X, 0);
      ctx.lineTo(X, this.H);
    }
    for (let y = Math.ceil(y0 / step) * step; y <= y1; y += step) {
      const Y = Math.round(this.H / 2 - (y - this.cy) * this.s) + 0.5;
      ctx.moveTo(0, Y);
      ctx.lineTo(this.W, Y);
    }
    ctx.stroke();
    // axis through the origin a little stronger
    ctx.strokeStyle = 'rgba(120,170,195,0.3)';
    ctx.beginPath();
    const [ox, oy] = this.toScreen(0, 0);
    ctx.moveTo(ox, 0);
    ctx.lineTo(ox, this.H);
    ctx.moveTo(0, oy);
    ctx.lineTo(this.W, oy);
    ctx.stroke();
    ctx.fillStyle = 'rgba(160,200,220,0.55)';
    ctx.font = '10px system-ui, sans-serif';
    ctx.textBaseline = 'top';
    for (let x = Math.ceil(x0 / step) * step; x <= x1; x += step) ctx.fillText(`${+x.toFixed(3)}`, (x - this.cx) * this.s + this.W / 2 + 2, this.H - 14);
    ctx.textBaseline = 'bottom';
    for (let y = Math.ceil(y0 / step) * step; y <= y1; y += step) ctx.fillText(`${+y.toFixed(3)}`, 2, this.H / 2 - (y - this.cy) * this.s - 1);
  }

  _scaleBar(ctx) {
    const m = niceStep(120 / this.s);
    const px = m * this.s;
    const x = 16, y = this.H - 28;
    ctx.fillStyle = 'rgba(13,27,36,0.75)';
    ctx.fillRect(x - 6, y - 16, px + 60, 26);
    ctx.strokeStyle = '#dce8ee';
    ctx.lineWidth = 2;
    ctx.beginPath();
    ctx.moveTo(x, y - 4);
    ctx.lineTo(x, y + 2);
    ctx.lineTo(x + px, y + 2);
    ctx.lineTo(x + px, y - 4);
    ctx.stroke();
    ctx.fillStyle = '#dce8ee';
    ctx.font = '11px system-ui, sans-serif';
    ctx.textBaseline = 'bottom';
    ctx.fillText(m >= 1000 ? `${m / 1000} km` : `${m} m`, x + px + 6, y + 5);
    ctx.fillText('N ↑', x, y - 4);
  }
}

// How long a near miss stays marked on the map [ms].
export const NEAR_MISS_SHOW_MS = 15000;

// The near misses (amber) and contacts (red) of the last NEAR_MISS_SHOW_MS: a ring where they
// happened, fading out.
function drawNearMisses(ctx, marks, now, wx, wy) {
  ctx.lineWidth = 2;
  for (const m of marks) {
    const age = now - m.at;
    if (age > NEAR_MISS_SHOW_MS) continue;
    ctx.globalAlpha = 1 - age / NEAR_MISS_SHOW_MS;
    ctx.strokeStyle = m.contact ? '#ff3030' : '#ffb000';
    ctx.beginPath();
    ctx.arc(wx(m.x), wy(m.y), 12, 0, 2 * Math.PI);
    ctx.stroke();
  }
  ctx.globalAlpha = 1;
}
