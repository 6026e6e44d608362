#!/usr/bin/env node
// Frame-time measurement: opens the dashboard, selects a robot (so its charts draw too), lets it run
// for SECONDS and prints skimmerDebug.frameStats() as JSON.
//
//   node web/test/perf.mjs BASE_URL [SECONDS=20] [SCREENSHOT.png]
import { launch, openDashboard } from './browser.mjs';

const [base, secs = '20', png] = process.argv.slice(2);
const { browser, page } = await launch();
await openDashboard(page, base);
await page.evaluate(() => skimmerDebug.resetFrameStats());
await page.waitForTimeout(1000 * Number(secs));
const s = await page.evaluate(() => ({ ...skimmerDebug.frameStats(), seconds: 0 }));
s.seconds = Number(secs);
s.ws_state_frames_per_s = s.ws_state_frames / s.seconds;
console.log(JSON.stringify(s, null, 1));
if (png) await page.screenshot({ path: png });
await browser.close();
