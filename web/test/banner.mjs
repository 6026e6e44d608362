#!/usr/bin/env node
// Mock server only: drops the telemetry WebSocket (POST /dev/drop-ws?secs=N), checks that the banner
// shows "reconnecting…" and that the page reconnects by itself, and saves a screenshot of the banner.
//
//   node web/test/banner.mjs BASE_URL OUT.png [SECS=4]
import { chromium } from 'playwright-core';

const [base, png, secs = '4'] = process.argv.slice(2);
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM ?? '/usr/bin/chromium',
  headless: true,
  args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking', '--disable-component-update', '--disable-sync'],
});
let ok = false;
try {
  const page = await browser.newPage({ viewport: { width: 1400, height: 900 } });
  await page.goto(base);
  await page.waitForSelector('#ws-status[data-state="open"]', { timeout: 20000 });
  const t0 = Date.now();
  await page.evaluate((s) => fetch(`/dev/drop-ws?secs=${s}`, { method: 'POST' }), secs);
  await page.waitForSelector('#ws-banner:not([hidden])', { timeout: 5000 });
  const shown = Date.now() - t0;
  await page.waitForTimeout(1500);
  const text = await page.textContent('#ws-banner');
  await page.screenshot({ path: png });
  await page.waitForSelector('#ws-status[data-state="open"]', { timeout: 30000 });
  await page.waitForSelector('#ws-banner', { state: 'hidden', timeout: 1000 });
  console.log(JSON.stringify({ banner_shown_after_ms: shown, banner_text: text.trim(), reconnected_after_ms: Date.now() - t0, refused_for_s: Number(secs) }));
  ok = /reconnecting/.test(text);
} finally {
  await browser.close();
}
process.exit(ok ? 0 : 1);
