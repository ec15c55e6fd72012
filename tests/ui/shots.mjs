// Screenshots of a running motionmapd's web page (issue 17), for looking at the map by eye:
//   MM_HTTP=http://127.0.0.1:50080 MM_SHOTS=dir MM_NAME=demo node tests/ui/shots.mjs
// Saves NAME-overview.png (the page as it opens, a region hovered), NAME-zoomed.png (zoomed
// into the largest overview region) and NAME-paper.png (the paper's level, whole map).
import { chromium } from 'playwright-core';
import path from 'node:path';
import fs from 'node:fs';

const HTTP = process.env.MM_HTTP || 'http://127.0.0.1:50080';
const SHOTS = process.env.MM_SHOTS || 'screenshots';
const NAME = process.env.MM_NAME || 'map';
fs.mkdirSync(SHOTS, { recursive: true });
const browser = await chromium.launch({ executablePath: process.env.MM_CHROMIUM || '/usr/bin/chromium', args: ['--headless', '--no-sandbox', '--disable-gpu'] });
try {
  const page = await (await browser.newContext({ viewport: { width: 1440, height: 1000 } })).newPage();
  page.setDefaultTimeout(60_000);
  await page.goto(HTTP);
  await page.waitForSelector('#map[data-ready="1"]');
  const allLoaded = () => page.waitForFunction(() => [...document.querySelectorAll('img.icon, #region-strip img')].every((i) => i.complete));
  const m = await page.$eval('#map', (el) => ({ ...el.dataset }));
  // Hover the largest overview region's icon.
  const big = await page.$$eval('img.icon', (els) => {
    const e = els.sort((a, b) => b.width - a.width)[0];
    const r = e.getBoundingClientRect();
    return { label: e.dataset.label, x: r.left + r.width / 2, y: r.top + r.height / 2 };
  });
  await page.mouse.move(big.x, big.y);
  await page.waitForSelector('#region-strip[data-level="0"]');
  await allLoaded();
  const shot = async (what) => {
    const file = path.join(SHOTS, `${NAME}-${what}.png`);
    await page.screenshot({ path: file, fullPage: false });
    console.log(file);
  };
  console.log(`${m.nx}x${m.ny}, levels ${m.levels}, overview ${m.clusters} clusters`);
  await shot('overview');
  await page.click(`.zoom[data-label="${big.label}"]`);
  await page.waitForSelector('#map[data-level="1"]');
  await allLoaded();
  await shot('zoomed');
  await page.click('#zoom-out');
  await page.click(`#levels .level[data-level="${Number(m.levels) - 2}"]`);
  await allLoaded();
  await shot('paper');
} finally {
  await browser.close();
}
