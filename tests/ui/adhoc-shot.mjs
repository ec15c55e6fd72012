import { chromium } from 'playwright-core';
const HTTP = process.env.MM_HTTP;
const browser = await chromium.launch({ executablePath: '/usr/bin/chromium', args: ['--headless','--no-sandbox','--disable-gpu','--disable-quic','--no-first-run','--disable-background-networking','--disable-component-update','--disable-sync'] });
const page = await browser.newPage({ viewport: { width: 1440, height: 1000 } });
page.on('console', (m) => console.log('console', m.type(), m.text()));
page.on('pageerror', (e) => console.log('pageerror', e.message));
await page.goto(HTTP);
await page.waitForSelector('#map[data-ready="1"]');
const icons = await page.$$eval('img.icon', (els) => els.map((e) => Number(e.dataset.node)));
console.log('icons', icons.length);
const m = await page.$eval('#map', (el) => ({ ...el.dataset }));
const box = await page.locator('#map').boundingBox();
for (const k of process.env.MM_KEYS.split(',').map(Number)) {
  await page.mouse.click(box.x + ((k % m.nx) + 0.5) * m.cell, box.y + (Math.floor(k / m.nx) + 0.5) * m.cell);
  await page.waitForTimeout(200);
}
await page.waitForSelector('#results[data-state="ready"]');
for (let i = 0; i < Number(process.env.MM_WIDEN || 0); i++) { await page.click('#widen'); await page.waitForTimeout(300); }
await page.waitForSelector('#results[data-state="ready"]');
await page.fill('#file-filter', 'walk');
await page.waitForTimeout(500);
await page.click('#file-list .file-item >> nth=0');
await page.waitForTimeout(1500);
await page.screenshot({ path: '/tmp/mmui/shots/real.png', fullPage: false });
console.log(await page.textContent('#results-summary'));
await browser.close();
