// Load time and frame time of a lasernet-view page in headless Chromium (20 frames per camera,
// each finished on the GPU before the next): node bench/viewer_frame_time.mjs PAGE.html
import path from 'node:path';
import {fileURLToPath, pathToFileURL} from 'node:url';

const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..');
const {default: puppeteer} = await import(
    pathToFileURL(path.join(root, 'tools/view/node_modules/puppeteer-core/lib/esm/puppeteer/puppeteer-core.js')));
const browser = await puppeteer.launch({executablePath: '/usr/bin/chromium', headless: true,
  args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader']});
const page = await browser.newPage();
await page.setViewport({width: 1280, height: 800});
const t0 = Date.now();
await page.goto(pathToFileURL(path.resolve(process.argv[2])).href, {waitUntil: 'load'});
await page.waitForFunction(() => window.lasernetViewer !== undefined);
const load = Date.now() - t0;
const r = await page.evaluate(() => {
  const v = window.lasernetViewer; const out = {};
  for (const mode of ['top', 'orbit']) {
    if (v.mode !== mode) window.dispatchEvent(new KeyboardEvent('keydown', {key: 't'}));
    v.render(true);
    const t = performance.now();
    for (let i = 0; i < 20; ++i) v.render(true);
    out[mode] = (performance.now() - t) / 20;
  }
  return out;
});
console.log(JSON.stringify({load_ms: load, frame_ms: r, points: await page.evaluate(() => window.LASERNET_VIEW.sweeps[0].points.count)}));
await browser.close();
