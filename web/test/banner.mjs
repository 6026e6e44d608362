#!/usr/bin/env node
// The WebSocket banner against the real mothership: drops the page's telemetry WebSocket (closes it
// and, for SECS, points every new one at a closed port, so the reconnects are refused as they would
// be while the mothership is down), checks that the banner shows "reconnecting…" and that the page
// reconnects by itself, and saves a screenshot of the banner.
//
//   node web/test/banner.mjs BASE_URL OUT.png [SECS=4]
import { launch } from './browser.mjs';

const [base, png, secs = '4'] = process.argv.slice(2);
if (!base || !png) {
  console.error('usage: node banner.mjs BASE_URL OUT.png [SECS=4]');
  process.exit(2);
}
const { browser, page } = await launch();
let ok = false;
try {
  // window.__dropTelemetry(secs): closes the open WebSockets; new ones fail for secs
  await page.addInitScript(() => {
    const Real = window.WebSocket;
    const live = new Set();
    let refuseUntil = 0;
    window.WebSocket = class extends Real {
      constructor(url, protocols) {
        super(performance.now() < refuseUntil ? `ws://${location.hostname}:9/refused` : url, protocols);
        live.add(this);
        this.addEventListener('close', () => live.delete(this));
      }
    };
    window.__dropTelemetry = (s) => {
      refuseUntil = performance.now() + 1000 * s;
      for (const ws of live) ws.close();
    };
  });
  await page.goto(base);
  await page.waitForSelector('#ws-status[data-state="open"]', { timeout: 20000 });
  const t0 = Date.now();
  await page.evaluate((s) => window.__dropTelemetry(s), Number(secs));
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
