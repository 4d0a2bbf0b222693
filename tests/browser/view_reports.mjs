// The report's 3D view, tested in a real browser: Debian's Chromium, headless, WebGL
// through SwiftShader (docs/report-viewer.md). For each report.html given:
//   - every viewer on the page reaches data-viewer="ready" within 15 s;
//   - the page logs no console error and throws nothing;
//   - a screenshot of each viewer's canvas is not blank (over 2 % of its pixels differ
//     from the white background, decoded by the browser itself);
//   - pointing at an attachment shows its muscle and predicted error;
//   - the report, one self-contained file, is under 5 MB.
// Usage: node view_reports.mjs [--screenshot FILE] REPORT.html...
// (FILE: the first view of the first report, with its controls, its caption and a
// marker's tooltip, as the README shows it.)

import { chromium } from 'playwright-core';
import path from 'node:path';
import { statSync } from 'node:fs';

const args = process.argv.slice(2);
let screenshotFile = null;
const reports = [];
for (let i = 0; i < args.length; ++i) {
  if (args[i] === '--screenshot') screenshotFile = args[++i];
  else reports.push(args[i]);
}
if (reports.length === 0) {
  console.error('usage: node view_reports.mjs [--screenshot FILE] REPORT.html...');
  process.exit(2);
}

const READY_TIMEOUT_MS = 15000;
const MIN_DRAWN_FRACTION = 0.02;
const MAX_REPORT_BYTES = 5 * 1024 * 1024;

const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium',
  headless: true,
  args: ['--use-gl=angle', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--no-sandbox',
         '--disable-background-networking', '--disable-component-update', '--disable-sync', '--no-first-run'],
});

const failures = [];
try {
  for (const report of reports) {
    const page = await browser.newPage({ viewport: { width: 1280, height: 1000 } });
    const errors = [];
    page.on('console', (message) => { if (message.type() === 'error') errors.push(`console: ${message.text()}`); });
    page.on('pageerror', (error) => errors.push(`uncaught: ${error.message}`));
    const name = path.basename(path.dirname(path.resolve(report)));
    const fail = (what) => failures.push(`${report}: ${what}`);
    const bytes = statSync(report).size;
    if (bytes > MAX_REPORT_BYTES) fail(`the report is ${(bytes / 1048576).toFixed(1)} MB, over 5 MB`);
    const started = Date.now();
    await page.goto(`file://${path.resolve(report)}`);
    const viewers = await page.locator('[data-viewer]').count();
    if (viewers === 0) {
      fail('no 3D view on the page');
      await page.close();
      continue;
    }
    try {
      await page.waitForFunction(
        () => [...document.querySelectorAll('[data-viewer]')].every((v) => v.dataset.viewer !== 'loading'),
        null, { timeout: READY_TIMEOUT_MS });
    } catch {
      fail(`the 3D view was not drawn within ${READY_TIMEOUT_MS / 1000} s`);
    }
    const seconds = (Date.now() - started) / 1000;
    for (let v = 0; v < viewers; ++v) {
      const container = page.locator('[data-viewer]').nth(v);
      const state = await container.getAttribute('data-viewer');
      if (state !== 'ready') {
        fail(`view ${v + 1} is "${state}": ${await container.innerText()}`);
        continue;
      }
      const canvas = container.locator('canvas');
      await canvas.scrollIntoViewIfNeeded();
      const png = await canvas.screenshot();
      const drawn = await page.evaluate(async (base64) => {
        const image = new Image();
        image.src = `data:image/png;base64,${base64}`;
        await image.decode();
        const c = document.createElement('canvas');
        c.width = image.width;
        c.height = image.height;
        const context = c.getContext('2d');
        context.drawImage(image, 0, 0);
        const pixels = context.getImageData(0, 0, c.width, c.height).data;
        let differing = 0;
        for (let i = 0; i < pixels.length; i += 4) {
          if (255 - Math.min(pixels[i], pixels[i + 1], pixels[i + 2]) > 30) ++differing;
        }
        return differing / (pixels.length / 4);
      }, png.toString('base64'));
      if (!(drawn > MIN_DRAWN_FRACTION)) {
        fail(`view ${v + 1}'s canvas is blank: ${(100 * drawn).toFixed(2)} % of it drawn`);
      }
      // Point at the first attachment (or landmark) where the viewer projects it.
      const target = await container.evaluate((element) => element.osteoscaleViewer.screenPositionOfMarker(0));
      let tooltip = '';
      if (target) {
        const box = await canvas.boundingBox();
        await page.mouse.move(box.x + target[0], box.y + target[1]);
        tooltip = await container.locator('.viewer-tooltip').innerText();
        if (!/(predicted error|residual) (\d+\.\d mm|n\/a)/.test(tooltip)) {
          fail(`view ${v + 1}: pointing at a marker shows "${tooltip}", not its muscle and predicted error`);
        }
      } else {
        fail(`view ${v + 1} has no marker to point at`);
      }
      if (screenshotFile && v === 0 && report === reports[0]) {
        // With its controls, caption, and the tooltip of the marker pointed at.
        await container.locator('xpath=..').screenshot({ path: screenshotFile });
      }
      console.log(`${name} (${(bytes / 1048576).toFixed(1)} MB): view ${v + 1} ready after ${seconds.toFixed(1)} s, ${(100 * drawn).toFixed(1)} % drawn; ` +
                  `pointing shows "${tooltip}"`);
    }
    for (const e of errors) fail(e);
    await page.close();
  }
} finally {
  await browser.close();
}
if (failures.length > 0) {
  for (const f of failures) console.error(`FAIL ${f}`);
  process.exit(1);
}
console.log(`all ${reports.length} reports: every 3D view drawn, no console errors`);
