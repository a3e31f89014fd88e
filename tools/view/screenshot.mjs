// A PNG of a lasernet-view page, rendered by Debian's chromium without a display:
//   node tools/view/screenshot.mjs PAGE.html OUT.png [WIDTHxHEIGHT] [--orbit]
import path from 'node:path';
import {fileURLToPath, pathToFileURL} from 'node:url';

const here = path.dirname(fileURLToPath(import.meta.url));
const {default: puppeteer} =
    await import(pathToFileURL(path.join(here, 'node_modules/puppeteer-core/lib/esm/puppeteer/puppeteer-core.js')));
const [pageFile, out, size = '1280x800'] = process.argv.slice(2).filter((a) => !a.startsWith('--'));
if (!pageFile || !out) {
  console.error('usage: node screenshot.mjs PAGE.html OUT.png [WIDTHxHEIGHT] [--orbit]');
  process.exit(2);
}
const [width, height] = size.split('x').map(Number);
const browser = await puppeteer.launch({
  executablePath: process.env.CHROMIUM || '/usr/bin/chromium', headless: true,
  args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
});
try {
  const page = await browser.newPage();
  await page.setViewport({width, height});
  await page.goto(pathToFileURL(path.resolve(pageFile)).href, {waitUntil: 'load'});
  await page.waitForFunction(() => window.lasernetViewer !== undefined, {timeout: 60000});
  if (process.argv.includes('--orbit') && (await page.evaluate(() => window.lasernetViewer.mode)) !== 'orbit')
    await page.keyboard.press('t');
  await page.screenshot({path: out});
  console.log(`wrote ${out}`);
} finally {
  await browser.close();
}
