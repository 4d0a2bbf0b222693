// The report's 3D view, tested in a real browser: Debian's Chromium, headless, WebGL
// through SwiftShader (docs/report-viewer.md). For each report.html given:
//   - every viewer on the page reaches data-viewer="ready" within 15 s;
//   - the page logs no console error and throws nothing;
//   - a screenshot of each viewer's canvas is not blank (over 2 % of its pixels differ
//     from the white background, decoded by the browser itself);
//   - pointing at a marker shows exactly its own muscle, role and predicted error as the
//     scene data embedded in the report gives them (a finite one, never "n/a");
//   - the report, one self-contained file, is under 5 MB.
// Usage: node view_reports.mjs [--screenshot FILE] REPORT.html...
// (FILE: the first view of the first report, with its controls, its caption and a
// marker's tooltip, as the README shows it.)

import { chromium } from 'playwright-core';
import path from 'node:path';
import { statSync } from 'node:fs';

// The tooltips of the viewer's markers, in its order, from the scene data the report
// embeds: the attachments grouped by role (origin, insertion, via) in order of each
// group's first appearance, then the landmarks. An attachment's names its muscle and role
// and gives its predicted error to 0.1 mm; a landmark's, its residual.
function expectedTooltips(scene) {
  const mm = (value) => (Number.isFinite(value) ? `${value.toFixed(1)} mm` : 'n/a');
  const group = (role) => (role.startsWith('via') ? 'via' : role);
  const groups = new Map();
  for (const a of scene.attachments) {
    if (!groups.has(group(a.role))) groups.set(group(a.role), []);
    groups.get(group(a.role)).push(`${a.muscle} ${a.role}: predicted error ${mm(a.predicted_error_mm)}`);
  }
  return [...[...groups.values()].flat(), ...scene.landmarks.map((l) => `landmark ${l.name}: residual ${mm(l.residual_mm)}`)];
}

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
      // Point at each marker in turn where the viewer projects it, until one shows its own
      // tooltip (a marker in front of another one takes the pointer): the text must be
      // exactly what the scene data gives for it, a finite predicted error, never "n/a".
      const scene = JSON.parse(await container.locator('script[type="application/json"]').textContent());
      const expected = expectedTooltips(scene);
      let tooltip = '';
      let shown = -1;
      const box = await canvas.boundingBox();
      for (let m = 0; m < Math.min(expected.length, 30) && shown < 0; ++m) {
        const target = await container.evaluate((element, i) => element.osteoscaleViewer.screenPositionOfMarker(i), m);
        if (!target) break;
        await page.mouse.move(box.x + target[0], box.y + target[1]);
        tooltip = (await container.locator('.viewer-tooltip').innerText()).trim();
        if (tooltip === expected[m]) shown = m;
        else if (!expected.includes(tooltip)) break;  // a text that is no marker's
      }
      if (expected.length === 0) {
        fail(`view ${v + 1} has no marker to point at`);
      } else if (shown < 0) {
        fail(`view ${v + 1}: pointing at a marker shows "${tooltip}", which is not the tooltip of any marker pointed at`);
      } else if (tooltip.includes('n/a')) {
        fail(`view ${v + 1}: "${tooltip}" gives no number`);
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
