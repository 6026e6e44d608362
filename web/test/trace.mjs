#!/usr/bin/env node
// Where the page's time goes: records a Chromium trace of the dashboard for SECONDS (robot r1
// selected, as perf.mjs) and prints the 15 largest totals of trace events on the renderer's main
// thread, in ms and as a share of the recorded time (nested events count in their parents too).
//
//   node web/test/trace.mjs BASE_URL [SECONDS=5]
import { launch, openDashboard } from './browser.mjs';

const [base, secs = '5'] = process.argv.slice(2);
const { browser, page } = await launch();
await openDashboard(page, base);
const cdp = await page.context().newCDPSession(page);
const events = [];
cdp.on('Tracing.dataCollected', (d) => events.push(...d.value));
const done = new Promise((r) => cdp.once('Tracing.tracingComplete', r));
await cdp.send('Tracing.start', { categories: 'devtools.timeline,disabled-by-default-devtools.timeline,cc,blink', transferMode: 'ReportEvents' });
await page.waitForTimeout(1000 * Number(secs));
await cdp.send('Tracing.end');
await done;
const names = new Map();
for (const e of events) if (e.ph === 'M' && e.name === 'thread_name') names.set(`${e.pid}:${e.tid}`, e.args.name);
const total = new Map();
for (const e of events) {
  if (e.ph !== 'X' || !e.dur || names.get(`${e.pid}:${e.tid}`) !== 'CrRendererMain') continue;
  total.set(e.name, (total.get(e.name) || 0) + e.dur / 1000);
}
const wall = 1000 * Number(secs);
for (const [name, ms] of [...total].sort((a, b) => b[1] - a[1]).slice(0, 15))
  console.log(`${ms.toFixed(0).padStart(7)} ms ${((100 * ms) / wall).toFixed(1).padStart(5)} %  ${name}`);
await browser.close();
