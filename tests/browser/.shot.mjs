import { chromium } from 'playwright-core';
const [,, file, out, scrollText] = process.argv;
const browser = await chromium.launch({ executablePath: '/usr/bin/chromium', args: ['--use-gl=swiftshader', '--enable-unsafe-swiftshader', '--no-sandbox'] });
const page = await browser.newPage({ viewport: { width: 1400, height: 1000 } });
await page.goto('file://' + file);
await page.waitForTimeout(2500);
if (scrollText) { await page.getByText(scrollText, { exact: false }).first().scrollIntoViewIfNeeded(); }
await page.screenshot({ path: out });
await browser.close();
