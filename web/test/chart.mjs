#!/usr/bin/env node
// The chart under the fleet (issue 15), against a real mothership started with
// `--tiles FILE.mbtiles` of scripts/make-test-tiles.py (water (40, 120, 170) / (48, 130, 180) in a
// 32 px checker, a magenta buoy of 6 m radius at lon 129.0380, lat 35.0825) and idle robots:
// - GET /basemap stubbed to "none" ({"tiles": null}, Playwright's page.route): a GeoJSON mission
//   (examples/maps/busan-harbour.geojson, POST /missions with the token) selected, nothing drawn
//   under it, no request for a tile, no console error;
// - the real answer, the page reloaded and the mission selected again: tiles drawn
//   (skimmerDebug.basemapStats()), the canvas in the tiles' water colour at spots away from the
//   robots, lanes and trash, the buoy where this test's own WGS 84 → tangent-plane projection (the
//   planner's, server/src/plan/geojson.rs) puts it, the attribution shown; chart.png in OUT_DIR.
// The mission is cancelled at the end if it still runs. Exits 1 on a failure or a page error.
//
//   node web/test/chart.mjs BASE_URL TOKEN OUT_DIR
import { launch } from './browser.mjs';
import fs from 'node:fs';
import path from 'node:path';

const [base, token, outDir] = process.argv.slice(2);
if (!base || !token || !outDir) {
  console.error('usage: node chart.mjs BASE_URL TOKEN OUT_DIR');
  process.exit(2);
}
fs.mkdirSync(outDir, { recursive: true });
const log = (...a) => console.log(`[chart ${new Date().toISOString().slice(11, 19)}]`, ...a);
const expect = (ok, what) => {
  if (!ok) throw new Error(what);
};
const api = (p, init = {}) => fetch(new URL(p, base), { ...init, headers: { authorization: `Bearer ${token}`, 'content-type': 'application/json', ...(init.headers || {}) } });

// the colours of scripts/make-test-tiles.py, and the dashboard's sea
const WATER = [[40, 120, 170], [48, 130, 180]];
const BUOY = [230, 40, 200], BUOY_LON = 129.038, BUOY_LAT = 35.0825;
const SEA = [15, 42, 58];
const ORIGIN = [129.04, 35.08]; // the map's mothership: the local frame's origin

// WGS 84 (lon, lat) → [east, north] m on the tangent plane at ORIGIN: geojson.rs's Enu, again
function enu([lon0, lat0], lon, lat) {
  const a = 6378137, f = 1 / 298.257223563, e2 = f * (2 - f), r = Math.PI / 180;
  const ecef = (lo, la) => {
    const n = a / Math.sqrt(1 - e2 * Math.sin(la * r) ** 2);
    return [n * Math.cos(la * r) * Math.cos(lo * r), n * Math.cos(la * r) * Math.sin(lo * r), n * (1 - e2) * Math.sin(la * r)];
  };
  const p = ecef(lon, lat), o = ecef(lon0, lat0), d = p.map((v, i) => v - o[i]);
  const [sl, cl, sp, cp] = [Math.sin(lon0 * r), Math.cos(lon0 * r), Math.sin(lat0 * r), Math.cos(lat0 * r)];
  return [-sl * d[0] + cl * d[1], -sp * cl * d[0] - sp * sl * d[1] + cp * d[2]];
}
const dist = (c, d) => Math.abs(c[0] - d[0]) + Math.abs(c[1] - d[1]) + Math.abs(c[2] - d[2]);
const over = (c, alpha) => c.map((v, i) => alpha * v + (1 - alpha) * SEA[i]); // c drawn at alpha over the sea

const { browser, page, pageErrors } = await launch();
const consoleErrors = [];
page.on('console', (m) => m.type() === 'error' && consoleErrors.push(m.text()));
const tileRequests = [];
page.on('request', (r) => /\/api\/v1\/tiles\//.test(r.url()) && tileRequests.push(r.url()));
let stubNone = true;
await page.route('**/api/v1/basemap', (route) =>
  stubNone ? route.fulfill({ status: 200, json: { tiles: null, source: null, min_zoom: null, max_zoom: null, attribution: null, bounds: null } }) : route.continue(),
);

// the colour of the map around page point (x, y): the mean of 3 × 3 pixels (of both of its layers
// where the page composes them, skimmerDebug.mapPixels; else of its canvas)
const pixelAt = ([x, y]) =>
  page.evaluate(([x, y]) => {
    const c = document.getElementById('map');
    const b = c.getBoundingClientRect();
    const k = c.width / b.width;
    const X = Math.round((x - b.left) * k) - 1, Y = Math.round((y - b.top) * k) - 1;
    const d = (skimmerDebug.mapPixels ? skimmerDebug.mapPixels(X, Y, 3, 3) : c.getContext('2d').getImageData(X, Y, 3, 3)).data;
    const m = [0, 0, 0];
    for (let i = 0; i < d.length; i += 4) for (let j = 0; j < 3; j++) m[j] += d[i + j] / 9;
    return m.map(Math.round);
  }, [x, y]);
const onPage = (x, y) => page.evaluate(([x, y]) => skimmerDebug.worldToPage(x, y), [x, y]);
const stats = () => page.evaluate(() => skimmerDebug.basemapStats());
const ready = async () => {
  await page.waitForSelector('#ws-status[data-state="open"]', { timeout: 20000 });
  await page.waitForFunction(() => skimmerDebug.robots().length > 0, null, { timeout: 20000 });
};
// the view the checks are made in [x0, y0, x1, y1] m: every spot below and the buoy
const VIEW = [-300, -200, 300, 350];
// spots of open water in the local frame: off the regions, their lanes and transits, the robots,
// the grid's lines (multiples of 10 m), and the edges and labels of the zoom 15-17 tiles
const WATER_SPOTS = [[-235, 285], [185, -135], [-115, 215]];

let missionId = null;
let failed = false;
try {
  await page.goto(base, { waitUntil: 'load' });
  await ready();
  const robots = await page.evaluate(() => skimmerDebug.robots().map((r) => r.robot_id));

  // ---- a mission over Busan harbour, planned from GeoJSON
  const map = JSON.parse(fs.readFileSync(new URL('../../examples/maps/busan-harbour.geojson', import.meta.url), 'utf8'));
  const res = await api('/api/v1/missions', { method: 'POST', body: JSON.stringify({ map, fleet: robots }) });
  const created = await res.json();
  expect(res.status === 201, `POST /missions: ${res.status} ${JSON.stringify(created).slice(0, 300)}`);
  missionId = String(created.id);
  const detail = await (await api(`/api/v1/missions/${missionId}`)).json();
  expect(JSON.stringify(detail.geo_origin) === JSON.stringify(ORIGIN), `geo_origin ${JSON.stringify(detail.geo_origin)}`);
  log(`mission ${missionId} over Busan harbour, ${robots.length} robots, geo_origin ${JSON.stringify(detail.geo_origin)}`);
  const select = async () => {
    const row = `#mission-list .mission-row[data-mission-id="${missionId}"]`;
    await page.waitForSelector(row, { timeout: 10000 });
    await page.click(row);
    await page.waitForFunction((id) => skimmerDebug.basemapStats().origin !== null && document.getElementById('mv-title').textContent.startsWith(`Mission ${id}`), missionId, { timeout: 10000 });
    // then a view of our own, so that no later fit (the first robots', the selection's) moves the
    // map between a spot's page position and the read of its pixels
    await page.evaluate((b) => skimmerDebug.fit(b), VIEW);
  };

  // ---- no basemap configured: nothing under the mission, no tile asked for, no console error
  await select();
  await page.waitForTimeout(1500);
  const none = await stats();
  expect(!none.configured && none.tiles_drawn_last_frame === 0 && none.cached === 0, `without a basemap: ${JSON.stringify(none)}`);
  expect(!tileRequests.length, `tiles requested without a basemap: ${tileRequests.slice(0, 3)}`);
  for (const [x, y] of WATER_SPOTS) {
    const c = await pixelAt(await onPage(x, y));
    expect(dist(c, SEA) < 30, `without a basemap (${x}, ${y}) is ${c}, not the sea ${SEA}`);
  }
  expect(await page.$('#basemap-attribution[hidden]'), 'an attribution without a basemap');
  expect(!consoleErrors.length, `console errors without a basemap: ${consoleErrors.join(' | ')}`);
  log(`no basemap: ${JSON.stringify(none)}; the sea is plain`);

  // ---- the mothership's basemap: the page reloaded, the mission selected again
  stubNone = false;
  await page.reload({ waitUntil: 'load' });
  await ready();
  await page.waitForFunction(() => skimmerDebug.basemapStats().configured, null, { timeout: 10000 });
  await select();
  await page.waitForFunction(() => {
    const s = skimmerDebug.basemapStats();
    return s.tiles_drawn_last_frame > 0 && s.in_flight === 0 && s.tiles_loaded >= s.tiles_drawn_last_frame;
  }, null, { timeout: 20000 });
  await page.waitForTimeout(500);
  const st = await stats();
  expect(st.source === 'mbtiles' && JSON.stringify(st.origin) === JSON.stringify(ORIGIN), `basemap: ${JSON.stringify(st)}`);
  expect(st.tiles_failed === 0, `${st.tiles_failed} tiles failed`);
  const view = await page.evaluate(() => skimmerDebug.view());
  log(`basemap: ${JSON.stringify(st)}; view ${view.scale_px_per_m.toFixed(3)} px/m`);

  // the page projects as the planner does
  const want = enu(ORIGIN, BUOY_LON, BUOY_LAT);
  const got = await page.evaluate(([lo, la]) => skimmerDebug.basemapProject(lo, la), [BUOY_LON, BUOY_LAT]);
  expect(Math.hypot(got[0] - want[0], got[1] - want[1]) < 1e-6, `the page projects the buoy to ${got}, the planner's projection to ${want}`);

  // open water is the tiles' water, drawn at the module's opacity over the sea
  const water = WATER.map((c) => over(c, st.opacity));
  for (const [x, y] of WATER_SPOTS) {
    const c = await pixelAt(await onPage(x, y));
    const d = Math.min(...water.map((w) => dist(c, w)));
    expect(d < 30, `(${x}, ${y}) is ${c}, not the chart's water ${water.map((w) => w.map(Math.round)).join(' or ')}`);
    log(`(${x}, ${y}) m: ${c} (chart water, off by ${d.toFixed(0)}; the sea is ${SEA})`);
  }
  // the buoy where the planner's projection puts it, and open water 15 m east of it
  const buoy = await pixelAt(await onPage(want[0], want[1]));
  const buoyWant = over(BUOY, st.opacity);
  expect(dist(buoy, buoyWant) < 60, `at the buoy (${want.map((v) => v.toFixed(1))}) m the map is ${buoy}, not ${buoyWant.map(Math.round)}`);
  const beside = await pixelAt(await onPage(want[0] + 15, want[1]));
  expect(Math.min(...water.map((w) => dist(beside, w))) < 30, `15 m east of the buoy the map is ${beside}`);
  log(`buoy at (${want.map((v) => v.toFixed(1))}) m: ${buoy}; 15 m east: ${beside}`);

  await page.waitForSelector('#basemap-attribution:not([hidden])', { timeout: 3000 });
  const attribution = (await page.textContent('#basemap-attribution')).trim();
  expect(/test chart/.test(attribution), `attribution: ${attribution}`);
  await page.screenshot({ path: path.join(outDir, 'chart.png') });
  log(`attribution "${attribution}"; ${tileRequests.length} tile requests; chart.png`);

  expect(!consoleErrors.length, `console errors: ${consoleErrors.join(' | ')}`);
  if (pageErrors.length) throw new Error(`page errors: ${pageErrors.join(' | ')}`);
  log('PASS');
} catch (e) {
  failed = true;
  log('FAIL:', e.message);
  await page.screenshot({ path: path.join(outDir, 'chart-fail.png') }).catch(() => {});
} finally {
  await browser.close();
  if (missionId != null) {
    const r = await api(`/api/v1/missions/${missionId}/cancel`, { method: 'POST' }).catch(() => null);
    log(`mission ${missionId} cancelled: ${r ? r.status : 'no answer'}`);
  }
}
process.exit(failed ? 1 : 0);
