// The one way the browser tests start Debian's Chromium (headless, as root, on a closed network:
// no background networking, no component updates, no QUIC) and open a 1400×900 page that
// records the page's uncaught errors.
import { chromium } from 'playwright-core';

export async function launch() {
  const browser = await chromium.launch({
    executablePath: process.env.CHROMIUM ?? '/usr/bin/chromium',
    headless: true,
    args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking', '--disable-component-update', '--disable-sync'],
  });
  const page = await browser.newPage({ viewport: { width: 1400, height: 900 } });
  const pageErrors = [];
  page.on('pageerror', (e) => pageErrors.push(String(e)));
  return { browser, page, pageErrors };
}

// Opens the dashboard at `base` on `page`, waits for the live WebSocket and the robots, selects the
// first robot (so its charts draw too) and lets it settle for 3 s: perf.mjs and trace.mjs start so.
export async function openDashboard(page, base) {
  await page.goto(base);
  await page.waitForSelector('#ws-status[data-state="open"]', { timeout: 20000 });
  await page.waitForFunction(() => skimmerDebug.robots().length > 0);
  await page.evaluate(() => skimmerDebug.selectRobot(skimmerDebug.robots()[0].robot_id));
  await page.waitForTimeout(3000);
}
