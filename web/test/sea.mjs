#!/usr/bin/env node
// The sea state on the dashboard (issue 12), against a real mothership whose robots are idle, with
// the API's new fields stubbed over it in the browser (Playwright's page.route and routeWebSocket),
// so that it runs the same whether the mothership already sends them or not, with known numbers:
// - GET /environment: answered 404 first (an older server: no compass, no Sea state form), then,
//   the page reloaded, with a stub sea state: the compass shows its numbers and arrows, and follows
//   a change within one poll; the Sea state form PUTs the edited values with the token (and keeps
//   the wind's seed);
// - current_estimate added to every robot of the telemetry frames: the robot detail shows it (and
//   hides the line while there is none), the compass the fleet's mean;
// - drift_m added to a mission's detail (GET /missions/{id}): a mission dispatched from a map file,
//   with the robots paused so that it stays running, glides with a drift that grows with time (the
//   drawn offset moves between polls), then, cancelled and with a fixed drift, its lanes, region and
//   trash raster are drawn at the drifted place and no longer at the planned one (pixels of the map
//   canvas), and each run's first and last waypoint (home) stays.
// Exits 1 on a failure or a page error. Screenshots: sea-*.png in OUT_DIR.
//
//   node web/test/sea.mjs BASE_URL TOKEN OUT_DIR
import { decodeFrame, fillRobot } from '../frame.js';
import { launch } from './browser.mjs';
import fs from 'node:fs';
import path from 'node:path';

const [base, token, outDir] = process.argv.slice(2);
if (!base || !token || !outDir) {
  console.error('usage: node sea.mjs BASE_URL TOKEN OUT_DIR');
  process.exit(2);
}
fs.mkdirSync(outDir, { recursive: true });
const log = (...a) => console.log(`[sea ${new Date().toISOString().slice(11, 19)}]`, ...a);
const expect = (ok, what) => {
  if (!ok) throw new Error(what);
};
const api = (p, init = {}) => fetch(new URL(p, base), { ...init, headers: { authorization: `Bearer ${token}`, ...(init.headers || {}) } });

// what the stubs answer; the test changes these as it goes
const robots = [];
let missionId = null; // the test's mission, cancelled at the end if it still runs
const stub = {
  env: null, // null: GET /environment is a 404
  puts: [], // [{auth, body}] of PUT /environment
  estimate: null, // current_estimate added to every robot, or none
  drift: new Map(), // mission id -> [dx, dy] or () => [dx, dy]
  realHad: { environment: null, drift_m: null, current_estimate: null }, // what the mothership sent itself
};

const { browser, page, pageErrors } = await launch();
page.on('console', (m) => m.type() === 'error' && !/404/.test(m.text()) && log('console error:', m.text()));
const text = (sel) => page.textContent(sel).then((t) => t.trim());

await page.route('**/api/v1/environment', async (route) => {
  const req = route.request();
  if (stub.realHad.environment == null) {
    const real = await route.fetch().catch(() => null);
    stub.realHad.environment = real ? real.status() : 'error';
  }
  if (req.method() === 'PUT') {
    const body = JSON.parse(req.postData() || 'null');
    stub.puts.push({ auth: req.headers().authorization, body });
    stub.env = body;
    return route.fulfill({ status: 200, json: body });
  }
  if (!stub.env) return route.fulfill({ status: 404, json: { error: { code: 'not_found', message: 'no such route (stub)' } } });
  return route.fulfill({ status: 200, json: stub.env });
});
// drift_m of a mission (its detail, or an entry of the list) as the stub says: set, or removed
const stubDrift = (m) => {
  if (!m || typeof m !== 'object' || m.id == null) return;
  if (stub.realHad.drift_m == null) stub.realHad.drift_m = 'drift_m' in m;
  const d = stub.drift.get(String(m.id));
  if (d) m.drift_m = typeof d === 'function' ? d() : d;
  else delete m.drift_m;
};
await page.route((url) => /^\/api\/v1\/missions(\/[^/]+)?$/.test(url.pathname), async (route) => {
  if (route.request().method() !== 'GET') return route.continue();
  const res = await route.fetch();
  let json;
  try {
    json = await res.json();
  } catch {
    return route.fulfill({ response: res });
  }
  if (Array.isArray(json)) json.forEach(stubDrift);
  else if (Array.isArray(json?.missions)) json.missions.forEach(stubDrift);
  else stubDrift(json);
  return route.fulfill({ response: res, json });
});
await page.routeWebSocket(/\/api\/v1\/telemetry/, (ws) => {
  const server = ws.connectToServer();
  ws.onMessage((m) => server.send(m));
  server.onMessage((m) => {
    // the page asks for binary state frames: read them with the page's own reader and hand it
    // the JSON frame instead (which it takes too), with the stubbed field
    let msg;
    if (typeof m !== 'string') {
      const f = decodeFrame(m.buffer.slice(m.byteOffset, m.byteOffset + m.byteLength));
      if (!f) return ws.send(m);
      const robots = [];
      for (let k = 0; k < f.n; k++) fillRobot((robots[k] = {}), f, k);
      msg = { type: 'state', t: f.t, seq: f.seq, robots };
    } else msg = JSON.parse(m);
    if (msg.type === 'state')
      for (const r of msg.robots || []) {
        if (stub.realHad.current_estimate == null) stub.realHad.current_estimate = 'current_estimate' in r;
        if (stub.estimate) r.current_estimate = stub.estimate;
        else delete r.current_estimate;
      }
    ws.send(JSON.stringify(msg));
  });
  server.onClose(() => ws.close());
  ws.onClose(() => server.close());
});

// Counts the map's pixels (both layers) in a page rectangle that differ clearly from the sea's colour
// (#0f2a3a): lanes, outlines, trash; not the faint grid.
const inkIn = (r) =>
  page.evaluate(([x0, y0, x1, y1]) => {
    const c = document.getElementById('map');
    const b = c.getBoundingClientRect();
    const k = c.width / b.width;
    const X0 = Math.max(0, Math.round((x0 - b.left) * k)), Y0 = Math.max(0, Math.round((y0 - b.top) * k));
    const w = Math.min(c.width, Math.round((x1 - b.left) * k)) - X0, h = Math.min(c.height, Math.round((y1 - b.top) * k)) - Y0;
    if (w <= 0 || h <= 0) return -1;
    const d = skimmerDebug.mapPixels(X0, Y0, w, h).data;
    let n = 0;
    for (let i = 0; i < d.length; i += 4) if (Math.abs(d[i] - 15) + Math.abs(d[i + 1] - 42) + Math.abs(d[i + 2] - 58) > 60) n++;
    return n;
  }, r);
// the page rectangle around the interior (drifting) waypoints of a mission's runs as drawn, with a margin
const interiorBox = (runs, m = 6) => {
  let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
  for (const r of runs)
    r.points.slice(1, -1).forEach(([x, y]) => {
      x0 = Math.min(x0, x);
      y0 = Math.min(y0, y);
      x1 = Math.max(x1, x);
      y1 = Math.max(y1, y);
    });
  return [x0 - m, y0 - m, x1 + m, y1 + m];
};

let failed = false;
try {
  await page.goto(base, { waitUntil: 'load' });
  await page.waitForSelector('#ws-status[data-state="open"]', { timeout: 20000 });
  await page.waitForFunction(() => skimmerDebug.robots().length > 0, null, { timeout: 20000 });
  robots.push(...(await page.evaluate(() => skimmerDebug.robots().map((r) => r.robot_id))));
  const busy = (await page.evaluate(() => skimmerDebug.missions())).filter((m) => m.status === 'running' || m.status === 'queued');
  expect(!busy.length, `missions ${busy.map((m) => m.id)} are running: the test needs idle robots`);

  // ---- an older server: no /environment, no current_estimate
  await page.waitForTimeout(1500);
  expect(await page.$('#env-overlay[hidden]'), 'the compass shows without /environment');
  expect(await page.$('#sea-panel[hidden]'), 'the Sea state form shows without /environment');
  await page.click(`#robot-list .robot-row[data-robot-id="${robots[0]}"]`);
  await page.waitForSelector('#robot-detail:not([hidden])', { timeout: 5000 });
  await page.waitForTimeout(600);
  expect(await page.$('#rd-current[hidden]'), 'a current estimate shows for a robot that sends none');
  log(`without the new fields: no compass, no form, no estimate line (the mothership itself: /environment ${stub.realHad.environment})`);

  // ---- the mothership now has /environment (upgraded): the page, reloaded, shows the compass
  stub.env = {
    current: { speed_mps: 0.3, to_deg: 60, tidal_amplitude_mps: 0, tidal_period_s: 0 },
    wind: { speed_mps: 6, from_deg: 200, gust_std_mps: 0, gust_tau_s: 0, seed: 1 },
    leeway: 0.03,
  };
  await page.reload({ waitUntil: 'load' });
  await page.waitForSelector('#ws-status[data-state="open"]', { timeout: 20000 });
  await page.waitForSelector('#env-overlay:not([hidden])', { timeout: 5000 });
  expect(await page.$('#sea-panel:not([hidden])'), 'no Sea state form with /environment');
  expect((await text('#env-current')) === 'current 0.30 m/s → 60°', `current: ${await text('#env-current')}`);
  expect((await text('#env-wind')) === 'wind 6.0 m/s from 200°', `wind: ${await text('#env-wind')}`);
  // 0.3 m/s to 60° + 3 % of 6 m/s blowing to 20°: (0.321, 0.319) m/s east, north
  expect((await text('#env-trash')) === 'trash drifts 0.45 m/s → 45° (leeway 3.0 %)', `trash: ${await text('#env-trash')}`);
  const rot = (id) => page.getAttribute(id, 'transform');
  expect((await rot('#env-current-arrow')) === 'rotate(60)', `current arrow: ${await rot('#env-current-arrow')}`);
  expect((await rot('#env-wind-arrow')) === 'rotate(20)', `wind arrow (blowing to 20°): ${await rot('#env-wind-arrow')}`);
  expect((await rot('#env-trash-arrow')) === 'rotate(45)', `trash arrow: ${await rot('#env-trash-arrow')}`);
  expect(await page.$('#env-tide[hidden]'), 'a tide line for a current without tide');
  log(`compass: ${await text('#env-current')} | ${await text('#env-wind')} | ${await text('#env-trash')}`);

  // ... and follows a change within one poll (5 s), tide and gusts too
  stub.env = {
    current: { speed_mps: 0.5, to_deg: 90, tidal_amplitude_mps: 0.1, tidal_period_s: 44712 },
    wind: { speed_mps: 4, from_deg: 350, gust_std_mps: 1.5, gust_tau_s: 8, seed: 7 },
    leeway: 0.02,
  };
  await page.waitForFunction(() => document.getElementById('env-current').textContent === 'current 0.50 m/s → 90°', null, { timeout: 7000 });
  expect((await rot('#env-current-arrow')) === 'rotate(90)', `current arrow after the change: ${await rot('#env-current-arrow')}`);
  expect((await text('#env-tide')) === 'tide ±0.10 m/s, period 12.4 h', `tide: ${await text('#env-tide')}`);
  expect((await text('#env-gusts')) === 'gusts σ 1.5 m/s, τ 8 s', `gusts: ${await text('#env-gusts')}`);
  expect((await text('#env-wind')) === 'wind 4.0 m/s from 350°', `wind: ${await text('#env-wind')}`);

  // ---- each robot's current estimate, and the fleet's mean in the compass
  stub.estimate = { east_mps: 0.26, north_mps: 0.15, speed_mps: 0.3, to_deg: 60 };
  await page.click(`#robot-list .robot-row[data-robot-id="${robots[0]}"]`);
  await page.waitForSelector('#robot-detail:not([hidden])', { timeout: 5000 });
  await page.waitForFunction(() => document.getElementById('rd-current').textContent === 'current est. 0.30 m/s → 60°' && !document.getElementById('rd-current').hidden, null, { timeout: 5000 });
  await page.waitForFunction(() => /^robots est\. 0\.30 m\/s → 60° \(\d+\)$/.test(document.getElementById('env-fleet').textContent), null, { timeout: 5000 });
  log(`robot ${robots[0]}: ${await text('#rd-current')}; compass: ${await text('#env-fleet')}`);
  await page.screenshot({ path: path.join(outDir, 'sea-compass.png') });
  await page.click(`#robot-list .robot-row[data-robot-id="${robots[0]}"]`); // unselect

  // ---- the Sea state form: PUT with the token, the seed kept
  await page.click('#sea-panel > summary');
  await page.fill('#env-cur-speed', '0.4');
  await page.fill('#env-wind-from', '210');
  const answer = setInterval(async () => {
    if (await page.$('#token-dialog[open]').catch(() => null)) {
      await page.fill('#token-input', token).catch(() => {});
      await page.click('#token-ok', { timeout: 1000 }).catch(() => {});
    }
  }, 200);
  await page.click('#env-apply');
  await page.waitForFunction(() => document.getElementById('toast').textContent === 'sea state sent', null, { timeout: 15000 });
  clearInterval(answer);
  expect(stub.puts.length === 1, `${stub.puts.length} PUTs`);
  const put = stub.puts[0];
  expect(put.auth === `Bearer ${token}`, `PUT authorization: ${put.auth}`);
  const b = put.body;
  expect(b.current.speed_mps === 0.4 && b.current.to_deg === 90 && b.current.tidal_amplitude_mps === 0.1 && b.current.tidal_period_s === 44712, `PUT current: ${JSON.stringify(b.current)}`);
  expect(b.wind.from_deg === 210 && b.wind.speed_mps === 4 && b.wind.gust_std_mps === 1.5 && b.wind.seed === 7 && b.leeway === 0.02, `PUT wind: ${JSON.stringify(b.wind)}, leeway ${b.leeway}`);
  await page.waitForFunction(() => document.getElementById('env-current').textContent === 'current 0.40 m/s → 90°', null, { timeout: 3000 });
  log(`PUT /environment: ${JSON.stringify(b)}`);
  await page.click('#sea-panel > summary');

  // ---- a drifting mission: dispatched from a map file, the robots paused so that it keeps running
  await page.uncheck('#show-trails');
  await page.uncheck('#show-lookahead');
  const map = { frame: 'local', mothership: [0, 0], regions: [{ polygon: [[60, 30], [90, 30], [90, 46], [60, 46]], holes: [], density_kg_per_m2: 0.05 }] };
  const before = new Set((await page.evaluate(() => skimmerDebug.missions())).map((m) => m.id));
  await page.evaluate((m) => skimmerDebug.loadMapFile(m, 'drift.json'), map);
  await page.click('#plan-btn');
  await page.waitForFunction(() => document.getElementById('plan-summary').textContent.startsWith('plan:'), null, { timeout: 30000 });
  await page.click('#dispatch-btn');
  const mission = await page.waitForFunction((b) => skimmerDebug.missions().find((m) => !b.includes(m.id)), [...before], { timeout: 20000 });
  const mid = (await mission.jsonValue()).id;
  missionId = mid;
  for (const r of robots) await api(`/api/v1/robots/${r}/pause`, { method: 'POST' });
  await page.waitForSelector(`#mission-list .mission-row[data-mission-id="${mid}"][data-status="running"]`, { timeout: 10000 });
  // a drift that grows at 2 m/s of wall time eastward (fast, as at a high time scale)
  const t0 = Date.now();
  stub.drift.set(mid, () => [2 * ((Date.now() - t0) / 1000), 0]);
  await page.waitForTimeout(3500);
  const d1 = await page.evaluate((m) => skimmerDebug.drift(m), mid);
  const e1 = 2 * ((Date.now() - t0) / 1000);
  await page.waitForTimeout(400);
  const d2 = await page.evaluate((m) => skimmerDebug.drift(m), mid);
  const e2 = 2 * ((Date.now() - t0) / 1000);
  expect(d1 && d2 && Math.abs(d1[0] - e1) < 2 && Math.abs(d2[0] - e2) < 2, `drawn drift ${JSON.stringify(d1)} ${JSON.stringify(d2)}, drift ${e1.toFixed(2)} ${e2.toFixed(2)}`);
  expect(d2[0] - d1[0] > 0.3, `the drawn drift did not move in 0.4 s: ${d1[0].toFixed(2)} → ${d2[0].toFixed(2)} m`);
  expect(/trash drifted [\d.]+ m → 90°/.test(await text('#mv-summary')), `mission summary: ${await text('#mv-summary')}`);
  log(`running mission ${mid}: drawn drift ${d1[0].toFixed(2)} → ${d2[0].toFixed(2)} m in 0.4 s (the server's ${e1.toFixed(2)} → ${e2.toFixed(2)}); ${await text('#mv-summary')}`);

  // ---- cancelled, robots home: the lanes where the trash has drifted to, home fixed
  await page.click('#mission-cancel');
  await page.waitForSelector(`#mission-list .mission-row[data-mission-id="${mid}"][data-status="cancelled"]`, { timeout: 15000 });
  for (const r of robots) await api(`/api/v1/robots/${r}/resume`, { method: 'POST' });
  // home: each robot parks where it started, 10 m × (k + 1) east of the mothership (the dock)
  await page.waitForFunction(() => skimmerDebug.robots().every((r) => r.mode === 'idle' && Math.hypot(r.x, r.y) < 40), null, { timeout: 60000 });
  await page.evaluate(() => skimmerDebug.fit([-10, -10, 100, 100]));

  stub.drift.set(mid, [0, 0]);
  await page.waitForFunction((m) => { const d = skimmerDebug.drift(m); return d && d[0] === 0 && d[1] === 0; }, mid, { timeout: 5000 });
  await page.waitForTimeout(200);
  const planned = await page.evaluate((m) => skimmerDebug.planOnPage(m), mid);
  expect(planned.length > 0 && planned.every((r) => r.points.length > 2), `plan on page: ${JSON.stringify(planned).slice(0, 200)}`);
  const boxP = interiorBox(planned);
  const drift = [-25, 45];
  const s = (await page.evaluate(() => skimmerDebug.view())).scale_px_per_m;
  const boxD = [boxP[0] + drift[0] * s, boxP[1] - drift[1] * s, boxP[2] + drift[0] * s, boxP[3] - drift[1] * s];
  const p0 = await inkIn(boxP), q0 = await inkIn(boxD);
  await page.screenshot({ path: path.join(outDir, 'sea-drift-0.png') });

  stub.drift.set(mid, drift);
  await page.waitForFunction(([m, dx, dy]) => { const d = skimmerDebug.drift(m); return d && Math.abs(d[0] - dx) < 1e-6 && Math.abs(d[1] - dy) < 1e-6; }, [mid, ...drift], { timeout: 5000 });
  await page.waitForTimeout(200);
  const p1 = await inkIn(boxP), q1 = await inkIn(boxD);
  await page.screenshot({ path: path.join(outDir, 'sea-drift.png') });
  log(`ink in the planned box ${p0} → ${p1} px, in the drifted box ${q0} → ${q1} px (drift ${drift} m, ${s.toFixed(2)} px/m)`);
  expect(p0 > 200 && q0 < p0 / 20, `drift 0: planned box ${p0}, drifted box ${q0}`);
  expect(q1 > 200 && p1 < q1 / 20, `drift ${drift}: planned box ${p1}, drifted box ${q1}`);

  const moved = await page.evaluate((m) => skimmerDebug.planOnPage(m), mid);
  for (let r = 0; r < planned.length; r++) {
    const a = planned[r].points, b = moved[r].points, n = a.length;
    for (let i = 0; i < n; i++) {
      const want = i === 0 || i === n - 1 ? [a[i][0], a[i][1]] : [a[i][0] + drift[0] * s, a[i][1] - drift[1] * s];
      expect(Math.hypot(b[i][0] - want[0], b[i][1] - want[1]) < 0.5, `run ${r} waypoint ${i}/${n}: drawn at ${b[i]}, expected ${want}`);
    }
  }
  log(`${moved.length} runs: interior waypoints moved by (${(drift[0] * s).toFixed(1)}, ${(-drift[1] * s).toFixed(1)}) px, first and last (home) fixed`);

  // the mission's detail without drift_m again (an older server): back where it was planned
  stub.drift.delete(mid);
  await page.waitForFunction((m) => skimmerDebug.drift(m) === null, mid, { timeout: 5000 });
  await page.waitForTimeout(200);
  const p2 = await inkIn(boxP);
  expect(p2 > 200, `without drift_m the lanes are not at the planned place: ${p2}`);
  log(`without drift_m: ink in the planned box ${p2} px`);

  if (pageErrors.length) throw new Error(`page errors: ${pageErrors.join(' | ')}`);
  log(`the mothership itself sent: /environment ${stub.realHad.environment}, drift_m ${stub.realHad.drift_m}, current_estimate ${stub.realHad.current_estimate}`);
  log('PASS');
} catch (e) {
  failed = true;
  log('FAIL:', e.message);
  await page.screenshot({ path: path.join(outDir, 'sea-fail.png') }).catch(() => {});
} finally {
  await browser.close();
  // leave the robots as they were: the mission cancelled, the robots resumed
  if (missionId != null) await api(`/api/v1/missions/${missionId}/cancel`, { method: 'POST' }).catch(() => {});
  for (const r of robots) await api(`/api/v1/robots/${r}/resume`, { method: 'POST' }).catch(() => {});
}
process.exit(failed ? 1 : 0);
