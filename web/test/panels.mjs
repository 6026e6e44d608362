#!/usr/bin/env node
// The panels' interactions that e2e.mjs does not reach, against a real mothership whose robots are
// idle: selecting a robot (detail, charts), Pause (accepted; an idle robot stays idle, so Resume
// stays disabled), loading a local TrashMap and a GeoJSON map as the draft and clearing it,
// dispatching a map file and cancelling the mission, and, when there is a done mission, its replay
// (seek, play / pause, back to live). Exits 1 on a failure or a page error.
//
//   node web/test/panels.mjs BASE_URL TOKEN OUT_DIR
import { launch } from './browser.mjs';
import fs from 'node:fs';
import path from 'node:path';

const [base, token, outDir] = process.argv.slice(2);
if (!base || !token || !outDir) {
  console.error('usage: node panels.mjs BASE_URL TOKEN OUT_DIR');
  process.exit(2);
}
fs.mkdirSync(outDir, { recursive: true });
const log = (...a) => console.log(`[panels ${new Date().toISOString().slice(11, 19)}]`, ...a);
const { browser, page, pageErrors } = await launch();
const text = (sel) => page.textContent(sel).then((t) => t.trim());
const expect = (ok, what) => {
  if (!ok) throw new Error(what);
};

let failed = false;
try {
  await page.goto(base, { waitUntil: 'load' });
  await page.waitForSelector('#ws-status[data-state="open"]', { timeout: 20000 });
  await page.waitForFunction(() => skimmerDebug.robots().length > 0, null, { timeout: 20000 });
  // a robot that is up (under load a worker can be lost for a while)
  const up = await page.waitForFunction(() => document.querySelector('#robot-list .robot-row:not([data-mode="lost"]):not([data-mode="link_lost"]):not([data-mode="unknown"])[data-mode]'), null, { timeout: 20000 });
  const id = await up.evaluate((el) => el.dataset.robotId);

  // select a robot from the list: its row is marked, the detail and its charts show
  await page.click(`#robot-list .robot-row[data-robot-id="${id}"]`);
  await page.waitForSelector('#robot-detail:not([hidden])', { timeout: 5000 });
  await page.waitForFunction((r) => document.getElementById('rd-id').textContent === r, id, { timeout: 5000 });
  expect(await page.$(`#robot-list .robot-row.selected[data-robot-id="${id}"]`), 'the selected row is not marked');
  expect((await text('#rd-info')).startsWith('x '), 'no robot state in the detail');
  const chartW = await page.evaluate(() => document.getElementById('chart-speed').width);
  expect(chartW > 1, 'the speed chart was not drawn');
  log(`selected ${id}: ${await text('#rd-mode')}, ${await text('#rd-trash-text')}`);

  // Pause (the token dialog comes with this first write)
  const answer = setInterval(async () => {
    if (await page.$('#token-dialog[open]').catch(() => null)) {
      await page.fill('#token-input', token).catch(() => {});
      await page.click('#token-ok', { timeout: 1000 }).catch(() => {});
    }
  }, 200);
  await page.click('#robot-pause');
  await page.waitForFunction((r) => document.getElementById('toast').textContent === `pause sent to ${r}`, id, { timeout: 15000 });
  log(`pause: ${await text('#toast')}`);
  clearInterval(answer);
  // Resume is enabled exactly while the robot shows as paused, read together (an idle robot
  // refuses the pause, but one the fleet gave a run meanwhile is paused, and its mode may come
  // before this check)
  const resume = await page.evaluate(() => ({
    mode: document.getElementById('rd-mode').textContent,
    disabled: document.getElementById('robot-resume').disabled,
  }));
  expect(resume.disabled === !resume.mode.startsWith('paused'), `Resume ${resume.disabled ? 'disabled' : 'enabled'} for a robot shown as ${resume.mode}`);

  // unselect by clicking the row again
  await page.click(`#robot-list .robot-row[data-robot-id="${id}"]`);
  await page.waitForSelector('#robot-detail', { state: 'hidden', timeout: 5000 });

  // a local TrashMap as the draft, then Clear
  const local = { frame: 'local', mothership: [0, 0], regions: [{ polygon: [[20, -10], [60, -10], [60, 10], [20, 10]], holes: [], density_kg_per_m2: 0.05 }] };
  await page.evaluate((m) => skimmerDebug.loadMapFile(m, 'square.json'), local);
  expect((await text('#draft-info')) === 'to plan: square.json (1 regions)', `draft info: ${await text('#draft-info')}`);
  await page.waitForSelector('#plan-btn:not([disabled])', { timeout: 5000 });
  await page.screenshot({ path: path.join(outDir, 'panels-draft.png') });
  await page.click('#clear-draft');
  await page.waitForSelector('#plan-btn[disabled]', { timeout: 5000 });
  expect((await text('#draft-info')).startsWith('Draw a polygon'), `draft info after Clear: ${await text('#draft-info')}`);

  // a GeoJSON map as the draft
  const geo = {
    type: 'FeatureCollection',
    features: [
      { type: 'Feature', properties: { role: 'mothership' }, geometry: { type: 'Point', coordinates: [10, 50] } },
      { type: 'Feature', properties: { density_kg_per_m2: 0.02 }, geometry: { type: 'Polygon', coordinates: [[[10.0003, 50], [10.0008, 50], [10.0008, 50.0003], [10.0003, 50.0003], [10.0003, 50]]] } },
    ],
  };
  await page.evaluate((m) => skimmerDebug.loadMapFile(m, 'bay.geojson'), geo);
  expect((await text('#draft-info')) === 'to plan: bay.geojson (GeoJSON, 1 regions)', `draft info: ${await text('#draft-info')}`);
  await page.click('#clear-draft');

  // dispatch a map file, then cancel the mission from its view
  const before = new Set((await page.evaluate(() => skimmerDebug.missions())).map((m) => m.id));
  await page.evaluate((m) => skimmerDebug.loadMapFile(m, 'square.json'), local);
  await page.click('#plan-btn');
  await page.waitForFunction(() => document.getElementById('plan-summary').textContent.startsWith('plan:'), null, { timeout: 30000 });
  await page.click('#dispatch-btn');
  const mission = await page.waitForFunction((b) => skimmerDebug.missions().find((m) => !b.includes(m.id)), [...before], { timeout: 20000 });
  const mid = (await mission.jsonValue()).id;
  await page.waitForFunction((m) => document.getElementById('mv-title').textContent.startsWith(`Mission ${m} `), mid, { timeout: 10000 });
  await page.waitForSelector('#mission-cancel:not([disabled])', { timeout: 10000 });
  await page.click('#mission-cancel');
  await page.waitForSelector(`#mission-list .mission-row[data-mission-id="${mid}"][data-status="cancelled"]`, { timeout: 15000 });
  log(`mission ${mid} dispatched from square.json and cancelled: ${await text('#mv-title')}`);
  await page.click('#mission-close');
  await page.waitForSelector('#mission-view', { state: 'hidden', timeout: 5000 });

  // replay of a done mission, when there is one
  const done = (await page.evaluate(() => skimmerDebug.missions())).find((m) => m.status === 'done');
  if (done) {
    await page.click(`#mission-list .mission-row[data-mission-id="${done.id}"]`);
    await page.waitForSelector('#mission-view:not([hidden])', { timeout: 5000 });
    await page.waitForSelector('#replay-btn:not([disabled])', { timeout: 5000 });
    await page.click('#replay-btn');
    await page.waitForSelector('#replay-bar:not([hidden])', { timeout: 5000 });
    await page.click('#replay-play'); // pause
    expect((await text('#replay-play')) === 'Play', 'the replay did not pause');
    const [lo, hi] = await page.evaluate(() => [Number(document.getElementById('replay-slider').min), Number(document.getElementById('replay-slider').max)]);
    await page.evaluate((t) => {
      const sl = document.getElementById('replay-slider');
      sl.value = String(t);
      sl.dispatchEvent(new Event('input'));
    }, (lo + hi) / 2);
    await page.waitForTimeout(300);
    const mid = await text('#replay-time');
    const drawn = await page.evaluate(() => skimmerDebug.robots().length);
    expect(drawn > 0, 'no robots drawn in the replay');
    await page.screenshot({ path: path.join(outDir, 'panels-replay-seek.png') });
    await page.click('#replay-play'); // play again
    expect((await text('#replay-play')) === 'Pause', 'the replay did not play again');
    await page.click('#replay-exit');
    await page.waitForSelector('#replay-bar', { state: 'hidden', timeout: 5000 });
    log(`replay of mission ${done.id}: seek to the middle → ${mid}, ${drawn} robots drawn, back to live`);
  } else log('no done mission: replay not tried');

  const events = await page.evaluate(() => document.getElementById('event-log').childElementCount);
  log(`${events} entries in the event log`);
  if (pageErrors.length) throw new Error(`page errors: ${pageErrors.join(' | ')}`);
  log('PASS');
} catch (e) {
  failed = true;
  log('FAIL:', e.message);
  await page.screenshot({ path: path.join(outDir, 'panels-fail.png') }).catch(() => {});
} finally {
  await browser.close();
}
process.exit(failed ? 1 : 0);
