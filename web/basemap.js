// The basemap: a chart drawn under the fleet for missions planned in WGS 84 (a GeoJSON map: its
// detail's geo_origin [lon, lat] is where the local frame's origin is on the earth). GET
// /api/v1/basemap once at start says where the tiles are (mothership --tiles: an XYZ template the
// browser fetches, or /api/v1/tiles/{z}/{x}/{y} from an MBTiles file); without one (tiles: null)
// nothing is drawn. Whenever the map draws its background (MapView's basemap hook), right after it,
// the web-mercator tiles covering the view at the zoom whose tile pixels best match the screen's are drawn, each stretched over the
// screen rectangle of its corners projected into the local frame as the planner projects a map
// (server/src/plan/geojson.rs: WGS 84 → ECEF → the tangent plane at the origin; exact, the same
// formulas). A tile still loading is stood in for by a loaded ancestor's part.
import { get } from './api.js';
import { state, setBasemap } from './state.js';
import { $ } from './ui.js';

const TILE = 256; // px
const CACHE_MAX = 256; // tiles kept (least recently drawn evicted)
const MAX_IN_FLIGHT = 6; // tile requests at once
const RETRY_FAILED_MS = 30000; // a failed tile is asked again after this long, not every frame
const MAX_TILES = 96; // drawn per frame at most (far zoomed out: none)
const OPACITY = 0.8; // over the dark sea, so that the lanes and the trash stay readable
const ANCESTORS = 4; // zoom levels up to look for a stand-in

// WGS 84 (as server/src/plan/geojson.rs)
const WGS84_A = 6378137.0, WGS84_F = 1 / 298.257223563, E2 = WGS84_F * (2 - WGS84_F);
const RAD = Math.PI / 180;

function ecef(lonDeg, latDeg, out) {
  const lat = latDeg * RAD, lon = lonDeg * RAD;
  const sl = Math.sin(lat), cl = Math.cos(lat);
  const n = WGS84_A / Math.sqrt(1 - E2 * sl * sl);
  out[0] = n * cl * Math.cos(lon);
  out[1] = n * cl * Math.sin(lon);
  out[2] = n * (1 - E2) * sl;
  return out;
}

// The local tangent plane at (lon0, lat0) [deg]: project(lon, lat) → [east, north] m, as the
// planner's Enu; unproject its inverse (to well under a millimetre within tens of km).
export class LocalFrame {
  constructor(lon0, lat0) {
    this.lon0 = lon0;
    this.lat0 = lat0;
    const sl = Math.sin(lon0 * RAD), cl = Math.cos(lon0 * RAD), sp = Math.sin(lat0 * RAD), cp = Math.cos(lat0 * RAD);
    this.e = [-sl, cl, 0];
    this.n = [-sp * cl, -sp * sl, cp];
    this.o = ecef(lon0, lat0, [0, 0, 0]);
    const w = Math.sqrt(1 - E2 * sp * sp);
    this.mPerDegLat = ((WGS84_A * (1 - E2)) / (w * w * w)) * RAD; // meridional radius of curvature
    this.mPerDegLon = (WGS84_A / w) * cp * RAD; // prime vertical × cos(lat0)
    this._p = [0, 0, 0];
  }
  project(lon, lat, out = [0, 0]) {
    const p = ecef(lon, lat, this._p), o = this.o, e = this.e, n = this.n;
    const d0 = p[0] - o[0], d1 = p[1] - o[1], d2 = p[2] - o[2];
    out[0] = e[0] * d0 + e[1] * d1;
    out[1] = n[0] * d0 + n[1] * d1 + n[2] * d2;
    return out;
  }
  unproject(x, y) {
    let lon = this.lon0 + x / this.mPerDegLon, lat = this.lat0 + y / this.mPerDegLat;
    const q = [0, 0];
    for (let k = 0; k < 3; k++) {
      this.project(lon, lat, q);
      lon += (x - q[0]) / this.mPerDegLon;
      lat += (y - q[1]) / this.mPerDegLat;
    }
    return [lon, lat];
  }
}

// web mercator: tile coordinates (fractional) of a longitude / latitude at zoom z, and back
const tileX = (lon, z) => ((lon + 180) / 360) * 2 ** z;
const tileY = (lat, z) => {
  const phi = Math.max(-85.05113, Math.min(85.05113, lat)) * RAD;
  return ((1 - Math.log(Math.tan(phi) + 1 / Math.cos(phi)) / Math.PI) / 2) * 2 ** z;
};
const lonOf = (x, z) => (x / 2 ** z) * 360 - 180;
const latOf = (y, z) => Math.atan(Math.sinh(Math.PI * (1 - (2 * y) / 2 ** z))) / RAD;

// The geo origin the map is drawn in: the selected mission's, else the newest loaded mission's
// that has one (a GeoJSON mission), else null (local missions only: no basemap).
export function geoOrigin() {
  const valid = (g) => Array.isArray(g) && g.length === 2 && Number.isFinite(g[0]) && Number.isFinite(g[1]);
  const sel = state.selectedMission != null ? state.missionDetails.get(state.selectedMission) : null;
  if (valid(sel?.geo_origin)) return sel.geo_origin;
  let best = null, bestId = -Infinity;
  for (const [id, d] of state.missionDetails) {
    const n = Number(id);
    if (valid(d?.geo_origin) && n > bestId) {
      best = d.geo_origin;
      bestId = n;
    }
  }
  return best;
}

// Wires the basemap; returns refresh() (GET /basemap, once at start), draw(ctx, view) (MapView's
// basemap hook) and stats(). The tiles (Image elements) are this module's, like DOM handles.
export function initBasemap() {
  const tiles = new Map(); // 'z/x/y' -> { img, status: 'loading' | 'loaded' | 'failed', t }, least recently drawn first
  const load = { inFlight: 0, frame: null, attribution: null };
  const attributionEl = $('basemap-attribution');

  async function refresh() {
    try {
      const b = await get('/api/v1/basemap');
      const ok = b && typeof b.tiles === 'string' && /\{z\}/.test(b.tiles) && /\{x\}/.test(b.tiles) && /\{y\}/.test(b.tiles);
      setBasemap({ config: ok ? b : null });
    } catch (e) {
      setBasemap({ config: null }); // an older mothership without /basemap (404), or it is down
      if (!(e instanceof TypeError) && e.status !== 404) console.warn('basemap', e);
    }
  }

  const urlOf = (tpl, z, x, y) => tpl.replace('{z}', z).replace('{x}', x).replace('{y}', y);

  function request(key, url) {
    const img = new Image();
    img.decoding = 'async';
    const e = { img, status: 'loading', t: performance.now() };
    tiles.delete(key);
    tiles.set(key, e);
    load.inFlight++;
    img.onload = () => {
      load.inFlight--;
      e.status = 'loaded';
      setBasemap({ loaded: state.basemap.loaded + 1 });
    };
    img.onerror = () => {
      load.inFlight--;
      e.status = 'failed';
      e.t = performance.now();
      setBasemap({ failed: state.basemap.failed + 1 });
    };
    img.src = url;
    evict();
  }
  function evict() {
    if (tiles.size <= CACHE_MAX) return;
    for (const [k, e] of tiles) {
      if (tiles.size <= CACHE_MAX) break;
      if (e.status !== 'loading') tiles.delete(k);
    }
  }
  // a loaded tile, marked as just used
  function loaded(key) {
    const e = tiles.get(key);
    if (!e || e.status !== 'loaded') return null;
    tiles.delete(key);
    tiles.set(key, e);
    return e.img;
  }

  // Draws the tiles under the view; called by MapView right after it fills the background.
  function draw(ctx, view) {
    const cfg = state.basemap.config;
    const origin = cfg ? geoOrigin() : null;
    let drawn = 0, zoom = null;
    if (origin) {
      if (!load.frame || load.frame.lon0 !== origin[0] || load.frame.lat0 !== origin[1]) load.frame = new LocalFrame(origin[0], origin[1]);
      const f = load.frame;
      // tile pixels per screen pixel ≈ 1: metres per tile pixel at zoom z = 2π N cos(lat0) / (256·2^z)
      const zf = Math.log2((view.s * f.mPerDegLon * 360) / TILE);
      const minZ = cfg.min_zoom ?? 0, maxZ = cfg.max_zoom ?? 19;
      zoom = Math.max(minZ, Math.min(maxZ, Math.round(zf)));
      if (zf > minZ - 3) drawn = drawTiles(ctx, view, f, cfg, zoom);
    }
    const s = state.basemap;
    if (s.zoom !== zoom || s.drawn !== drawn) setBasemap({ zoom, drawn });
    const text = drawn > 0 ? cfg.attribution || '' : '';
    if (attributionEl && text !== load.attribution) {
      load.attribution = text;
      attributionEl.textContent = text.replace(/<[^>]*>/g, '');
      attributionEl.hidden = !text;
    }
  }

  function drawTiles(ctx, view, f, cfg, z) {
    const n = 2 ** z;
    // the view's corners on the earth, and the tiles over them (within the basemap's bounds)
    let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
    for (const [sx, sy] of [[0, 0], [view.W, 0], [0, view.H], [view.W, view.H]]) {
      const [lon, lat] = f.unproject(...view.toWorld(sx, sy));
      const tx = tileX(lon, z), ty = tileY(lat, z);
      x0 = Math.min(x0, tx);
      x1 = Math.max(x1, tx);
      y0 = Math.min(y0, ty);
      y1 = Math.max(y1, ty);
    }
    const b = Array.isArray(cfg.bounds) && cfg.bounds.length === 4 ? cfg.bounds : null;
    if (b) {
      x0 = Math.max(x0, tileX(b[0], z));
      x1 = Math.min(x1, tileX(b[2], z));
      y0 = Math.max(y0, tileY(b[3], z));
      y1 = Math.min(y1, tileY(b[1], z));
    }
    const X0 = Math.max(0, Math.floor(x0)), X1 = Math.min(n - 1, Math.floor(x1));
    const Y0 = Math.max(0, Math.floor(y0)), Y1 = Math.min(n - 1, Math.floor(y1));
    if (X1 < X0 || Y1 < Y0 || (X1 - X0 + 1) * (Y1 - Y0 + 1) > MAX_TILES) return 0;

    const now = performance.now();
    const want = []; // [distance² from the view's centre, key, url] of tiles to ask for
    const cx = (x0 + x1) / 2, cy = (y0 + y1) / 2;
    const nw = [0, 0], se = [0, 0];
    let drawn = 0;
    ctx.save();
    ctx.globalAlpha = OPACITY;
    ctx.imageSmoothingEnabled = true;
    for (let y = Y0; y <= Y1; y++) {
      for (let x = X0; x <= X1; x++) {
        const key = `${z}/${x}/${y}`;
        // the screen rectangle of the tile's corners (north-west, south-east) in the local frame
        f.project(lonOf(x, z), latOf(y, z), nw);
        f.project(lonOf(x + 1, z), latOf(y + 1, z), se);
        const [ax, ay] = view.toScreen(nw[0], nw[1]), [bx, by] = view.toScreen(se[0], se[1]);
        const L = Math.floor(ax), T = Math.floor(ay), w = Math.ceil(bx) - L, h = Math.ceil(by) - T;
        let img = loaded(key);
        if (img) {
          ctx.drawImage(img, L, T, w, h);
          drawn++;
          continue;
        }
        const e = tiles.get(key);
        if (!e || (e.status === 'failed' && now - e.t > RETRY_FAILED_MS)) want.push([(x + 0.5 - cx) ** 2 + (y + 0.5 - cy) ** 2, key, urlOf(cfg.tiles, z, x, y)]);
        // meanwhile, the part of a loaded ancestor
        for (let k = 1; k <= ANCESTORS && z - k >= 0; k++) {
          const m = 2 ** k;
          img = loaded(`${z - k}/${Math.floor(x / m)}/${Math.floor(y / m)}`);
          if (!img) continue;
          const part = TILE / m;
          ctx.drawImage(img, (x % m) * part, (y % m) * part, part, part, L, T, w, h);
          drawn++;
          break;
        }
      }
    }
    ctx.restore();
    want.sort((a, b) => a[0] - b[0]);
    for (const [, key, url] of want) {
      if (load.inFlight >= MAX_IN_FLIGHT) break;
      request(key, url);
    }
    return drawn;
  }

  // what skimmerDebug.basemapStats() reports
  function stats() {
    const s = state.basemap;
    return {
      configured: !!s.config,
      source: s.config?.source ?? null,
      origin: geoOrigin(), // the frame the map is drawn in ([lon, lat]; null: none)
      zoom: s.zoom,
      tiles_drawn_last_frame: s.drawn,
      tiles_loaded: s.loaded,
      tiles_failed: s.failed,
      in_flight: load.inFlight,
      cached: tiles.size,
      opacity: OPACITY,
    };
  }

  // [lon, lat] → [x, y] of the local frame the map is drawn in (null: no geo origin)
  function project(lon, lat) {
    const g = geoOrigin();
    return g ? new LocalFrame(g[0], g[1]).project(lon, lat) : null;
  }

  return { refresh, draw, stats, project };
}
