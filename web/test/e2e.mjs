#!/usr/bin/env node
// End-to-end test of the dashboard in Debian's headless Chromium, through playwright-core.
//
//   node web/test/e2e.mjs BASE_URL TOKEN OUT_DIR [DONE_TIMEOUT_S=300]
//
// Opens the page, draws a polygon next to the robots, plans (entering the token in the dialog),
// dispatches, checks that the robots' drawn positions change between two screenshots, waits for the
// mission to reach "done", tries a replay, and saves screenshots into OUT_DIR. Exits 1 on failure.
import { launch } from './browser.mjs';
import fs from 'node:fs';
import path from 'node:path';

const [base, token, outDir, doneTimeoutArg] = process.argv.slice(2);
if (!base || !token || !outDir) {
  console.error('usage: node e2e.mjs BASE_URL TOKEN OUT_DIR [DONE_TIMEOUT_S=300]');
  process.exit(2);
}
const doneTimeoutMs = 1000 * Number(doneTimeoutArg ?? 300);
fs.mkdirSync(outDir, { recursive: true });
const shot = (page, name) => page.screenshot({ path: path.join(outDir, name) });
const log = (...a) => console.log(`[e2e ${new Date().toISOString().slice(11, 19)}]`, ...a);

const { browser, page, pageErrors } = await launch();
page.on('console', (m) => m.type() === 'error' && log('console error:', m.text()));

let failed = false;
try {
  await page.goto(base, { waitUntil: 'load' });
  await page.waitForFunction(() => window.skimmerDebug && skimmerDebug.robots().length > 0, null, { timeout: 20000 });
  await page.waitForSelector('#ws-status[data-state="open"]', { timeout: 20000 });
  const robots0 = await page.evaluate(() => skimmerDebug.robots());
  log(`page up, ${robots0.length} robots, WebSocket open`);

  // a 36 m × 16 m rectangle 15 m east of the robots
  const xs = robots0.map((r) => r.x), ys = robots0.map((r) => r.y);
  const x0 = Math.max(...xs) + 15, cy = (Math.min(...ys) + Math.max(...ys)) / 2;
  const poly = [[x0, cy - 8], [x0 + 36, cy - 8], [x0 + 36, cy + 8], [x0, cy + 8]];
  await page.evaluate((b) => skimmerDebug.fit(b), [Math.min(...xs, 0) - 10, Math.min(...ys, cy - 8) - 10, x0 + 46, Math.max(...ys, cy + 8) + 10]);
  await page.click('#draw-polygon');
  for (let i = 0; i < poly.length; i++) {
    const [px, py] = await page.evaluate(([x, y]) => skimmerDebug.worldToPage(x, y), poly[i]);
    if (i < poly.length - 1) await page.mouse.click(px, py);
    else await page.mouse.dblclick(px, py); // the last vertex closes the polygon
  }
  await page.fill('#density', '0.05');
  await page.waitForSelector('#plan-btn:not([disabled])', { timeout: 5000 });
  const before = new Set((await page.evaluate(() => skimmerDebug.missions())).map((m) => String(m.id)));

  // the token dialog comes with the first write that needs it (the mothership's /plan is open,
  // /missions is not): answer it whenever it opens
  let tokenAsked = 0;
  const answerToken = async () => {
    if (await page.$('#token-dialog[open]')) {
      tokenAsked++;
      await page.fill('#token-input', token);
      await page.click('#token-ok');
    }
  };
  const tokenTimer = setInterval(() => answerToken().catch(() => {}), 200);
  await page.click('#plan-btn');
  await page.waitForFunction(() => document.getElementById('plan-summary').textContent.startsWith('plan:'), null, { timeout: 30000 });
  log('planned:', await page.textContent('#plan-summary'));
  await shot(page, '01-plan.png');

  await page.click('#dispatch-btn');
  const mission = await page.waitForFunction(
    (b) => skimmerDebug.missions().find((m) => !b.includes(String(m.id))),
    [...before],
    { timeout: 20000 },
  );
  const mid = String((await mission.jsonValue()).id);
  clearInterval(tokenTimer);
  if (!tokenAsked) throw new Error('the token dialog never opened');
  log(`dispatched mission ${mid} (token dialog answered ${tokenAsked}×)`);
  await page.waitForSelector(`#mission-list .mission-row[data-mission-id="${mid}"]`, { timeout: 10000 });
  const viewA = await page.evaluate(() => skimmerDebug.view());
  const drawnA = await page.evaluate(() => skimmerDebug.robots());
  await shot(page, '02-dispatched.png');

  // the robots' drawn positions must change
  await page.waitForFunction(
    (a) => {
      const now = skimmerDebug.robots();
      return a.some((r) => {
        const n = now.find((x) => x.robot_id === r.robot_id);
        return n && Math.hypot(n.screenX - r.screenX, n.screenY - r.screenY) > 5;
      });
    },
    drawnA,
    { timeout: 60000, polling: 250 },
  );
  const drawnB = await page.evaluate(() => skimmerDebug.robots());
  const viewB = await page.evaluate(() => skimmerDebug.view());
  if (JSON.stringify(viewA) !== JSON.stringify(viewB)) throw new Error(`the view changed between the two screenshots (${JSON.stringify(viewA)} → ${JSON.stringify(viewB)}): the moved positions would prove nothing`);
  await shot(page, '03-moving.png');
  const moved = drawnB
    .map((b) => {
      const a = drawnA.find((x) => x.robot_id === b.robot_id);
      return a ? `${b.robot_id} ${Math.hypot(b.screenX - a.screenX, b.screenY - a.screenY).toFixed(0)} px` : null;
    })
    .filter(Boolean);
  log('drawn positions moved between screenshots 02 and 03:', moved.join(', '));

  // the mission reaches done
  await page.waitForSelector(`#mission-list .mission-row[data-mission-id="${mid}"][data-status="done"]`, { timeout: doneTimeoutMs });
  const m = (await page.evaluate(() => skimmerDebug.missions())).find((x) => String(x.id) === mid);
  log(`mission ${mid} done: covered ${m.cov ?? '?'}, collected ${m.kg ?? '?'} kg`);
  await shot(page, '04-done.png');

  // the finished mission's report and its missed-trash heatmap
  if (!(await page.$(`#mission-list .mission-row.selected[data-mission-id="${mid}"]`)))
    await page.click(`#mission-list .mission-row[data-mission-id="${mid}"]`);
  await page.waitForSelector('#mv-report:not([hidden])', { timeout: 10000 });
  const report = await page.textContent('#mv-report-summary');
  if (!/collected [\d.,]+ of [\d.,]+ kg/.test(report)) throw new Error(`report: ${report}`);
  const reportRows = await page.$$eval('#mv-report-robots tbody tr', (r) => r.length);
  if (reportRows < 1) throw new Error('the report has no robot rows');
  const grid = await page.evaluate(() => skimmerDebug.trashGrid());
  if (!grid || String(grid.missionId) !== mid || !(grid.nx > 0)) throw new Error(`no trash heatmap for mission ${mid}: ${JSON.stringify(grid)}`);
  log(`report: ${report} (${reportRows} robots); heatmap ${grid.nx}×${grid.ny} cells`);
  await shot(page, '05-report.png');

  // replay (a soft check: reported, not fatal)
  try {
    const selected = await page.$(`#mission-list .mission-row.selected[data-mission-id="${mid}"]`);
    if (!selected) await page.click(`#mission-list .mission-row[data-mission-id="${mid}"]`);
    await page.waitForSelector('#replay-btn:not([disabled])', { timeout: 5000 });
    await page.click('#replay-btn');
    await page.waitForSelector('#replay-bar:not([hidden])', { timeout: 5000 });
    await page.selectOption('#replay-speed', '60');
    await page.waitForTimeout(1500);
    await shot(page, '06-replay.png');
    log('replay:', await page.textContent('#replay-time'));
  } catch (e) {
    log('replay check failed (not fatal):', e.message.split('\n')[0]);
  }
  if (pageErrors.length) throw new Error(`page errors: ${pageErrors.join(' | ')}`);
  log('PASS');
} catch (e) {
  failed = true;
  log('FAIL:', e.message);
  await shot(page, 'fail.png').catch(() => {});
} finally {
  await browser.close();
}
process.exit(failed ? 1 : 0);
