// lasernet-view's page in a real browser (Debian's chromium, headless, driven by puppeteer-core from
// tools/view/node_modules): no console errors, one drawn box per detection of lasernet-detect's
// JSON, the class colour at a known box's centre in the top-down view, the next sweep on a key,
// selection from the side list, and a screenshot. Exits 0 when every check holds, 1 otherwise.
// Then lasernet-eval --plots's page for its first sweep, opened the same way.
//   node viewer_test.mjs --view BIN --detect BIN --sim BIN --eval BIN --model M.lnw --work DIR [--chromium PATH]
import {execFileSync} from 'node:child_process';
import fs from 'node:fs';
import path from 'node:path';
import {fileURLToPath, pathToFileURL} from 'node:url';

const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '..', '..');
const args = {chromium: '/usr/bin/chromium'};
for (let i = 2; i < process.argv.length; i += 2) args[process.argv[i].replace(/^--/, '')] = process.argv[i + 1];
for (const required of ['view', 'detect', 'sim', 'eval', 'model', 'work'])
  if (!args[required]) throw new Error(`--${required} is required`);

const {default: puppeteer} =
    await import(pathToFileURL(path.join(root, 'tools/view/node_modules/puppeteer-core/lib/esm/puppeteer/puppeteer-core.js')));

let passed = 0;
const failures = [];
function check(name, condition, detail = '') {
  if (condition) {
    passed += 1;
    console.log(`ok    ${name}`);
  } else {
    failures.push(name);
    console.log(`FAIL  ${name} ${detail}`);
  }
}

// Two sweeps: the shipped sample and a simulator sweep, with their simulator labels.
const work = args.work;
fs.rmSync(work, {recursive: true, force: true});
const sweeps = path.join(work, 'sweeps'), labels = path.join(work, 'labels'), dets = path.join(work, 'dets');
fs.mkdirSync(sweeps, {recursive: true});
fs.mkdirSync(labels, {recursive: true});
fs.copyFileSync(path.join(root, 'models/sample/000000.bin'), path.join(sweeps, '000000.bin'));
fs.copyFileSync(path.join(root, 'models/sample/000000.json'), path.join(labels, '000000.json'));
execFileSync(args.sim, ['--out', path.join(work, 'sim'), '--sweeps', '4', '--seed', '4900']);
fs.copyFileSync(path.join(work, 'sim/sweeps/000003.bin'), path.join(sweeps, '000001.bin'));
fs.copyFileSync(path.join(work, 'sim/labels/000003.json'), path.join(labels, '000001.json'));
execFileSync(args.detect, ['--model', args.model, '--input', sweeps, '--output', dets], {stdio: 'pipe'});
const expected = ['000000', '000001'].map((n) => JSON.parse(fs.readFileSync(path.join(dets, `${n}.json`))).detections);
const truthCounts = ['000000', '000001'].map((n) => JSON.parse(fs.readFileSync(path.join(labels, `${n}.json`))).objects.length);

const fromJson = path.join(work, 'from-json.html'), onTheFly = path.join(work, 'on-the-fly.html');
const simDets = path.join(work, 'sim-dets'), plots = path.join(work, 'plots');
execFileSync(args.detect, ['--model', args.model, '--input', path.join(work, 'sim/sweeps'), '--output', simDets],
             {stdio: 'pipe'});
const evalOutput = execFileSync(args.eval, ['--labels', path.join(work, 'sim'), '--detections', simDets, '--plots', plots],
                                {encoding: 'utf8'});
check('lasernet-eval --plots names its viewer page', evalOutput.includes('sweep_000000.html (the browser viewer)'));
const simFirst = JSON.parse(fs.readFileSync(path.join(simDets, '000000.json'))).detections.length;
execFileSync(args.view, ['--input', sweeps, '--detections', dets, '--labels', labels, '--output', fromJson]);
execFileSync(args.view, ['--input', sweeps, '--model', args.model, '--labels', labels, '--output', onTheFly]);

const browser = await puppeteer.launch({
  executablePath: args.chromium, headless: true,
  // Root in a container has no user namespace for chromium's sandbox; SwiftShader is WebGL on the CPU.
  args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
});
try {
  for (const [label, file] of [['from the JSON', fromJson], ['run on the fly', onTheFly]]) {
    const page = await browser.newPage();
    await page.setViewport({width: 1280, height: 800});
    const errors = [];
    page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
    page.on('pageerror', (e) => errors.push(e.message));
    page.on('requestfailed', (r) => errors.push(`request failed: ${r.url()}`));
    const requests = [];
    page.on('request', (r) => requests.push(r.url()));
    await page.goto(pathToFileURL(file).href, {waitUntil: 'load'});
    await page.waitForFunction(() => window.lasernetViewer !== undefined, {timeout: 30000});

    check(`${label}: the page loads nothing but itself`, requests.length === 1, JSON.stringify(requests.slice(0, 3)));
    check(`${label}: one drawn box per detection`,
          await page.evaluate(() => window.lasernetViewer.boxCount()) === expected[0].length,
          `${await page.evaluate(() => window.lasernetViewer.boxCount())} vs ${expected[0].length}`);
    check(`${label}: the side list has a row per detection`,
          await page.$$eval('#detections li', (rows) => rows.length) === expected[0].length);

    // The best-scoring detection's centre, in the top-down view, shows its class's colour: read the
    // WebGL canvas's pixel through a 2-D canvas (the browser's own readback, not the viewer's).
    const best = expected[0].reduce((a, b) => (b.score > a.score ? b : a));
    const pixel = await page.evaluate(([x, y]) => {
      const v = window.lasernetViewer;
      const at = v.screenOf(x, y);
      const gl = document.querySelector('#view canvas');
      const rect = gl.getBoundingClientRect();
      const copy = document.createElement('canvas');
      copy.width = gl.width; copy.height = gl.height;
      const context = copy.getContext('2d');
      context.drawImage(gl, 0, 0);
      const px = Math.round((at.x - rect.left) * gl.width / rect.width), py = Math.round((at.y - rect.top) * gl.height / rect.height);
      return {rgb: Array.from(context.getImageData(px, py, 1, 1).data.slice(0, 3)), mode: v.mode};
    }, best.center);
    const colour = await page.evaluate((cls) => window.LASERNET_VIEW.classes[cls], best.class);
    const want = [1, 3, 5].map((i) => parseInt(colour.slice(i, i + 2), 16));
    check(`${label}: the top-down view shows ${best.class}'s colour ${colour} at the best box's centre`,
          pixel.mode === 'top' && pixel.rgb.every((c, i) => Math.abs(c - want[i]) <= 2),
          `${JSON.stringify(pixel)} vs ${JSON.stringify(want)}`);

    const before = await page.evaluate(() => document.querySelector('#view canvas').toDataURL());
    await page.keyboard.press('n');
    const after = await page.evaluate(() => ({sweep: window.lasernetViewer.sweep, boxes: window.lasernetViewer.boxCount(),
                                              image: document.querySelector('#view canvas').toDataURL(),
                                              title: document.getElementById('sweep-name').textContent,
                                              truth: window.LASERNET_VIEW.sweeps[1].truth.length}));
    check(`${label}: n steps to the next sweep, its boxes and its name`,
          after.sweep === 1 && after.boxes === expected[1].length && after.title.startsWith('000001'),
          JSON.stringify({sweep: after.sweep, boxes: after.boxes, title: after.title}));
    check(`${label}: the scene changed`, after.image !== before);
    check(`${label}: the true boxes are the labels file's`, after.truth === truthCounts[1]);
    await page.keyboard.press('p');
    check(`${label}: p steps back`, await page.evaluate(() => window.lasernetViewer.sweep) === 0);

    await page.click('#detections li:nth-child(2)');
    check(`${label}: a click on a row selects that detection and shows its score and scales`,
          await page.evaluate(() => window.lasernetViewer.selected) === 1 &&
              await page.$eval('#detections li:nth-child(2)', (row) => row.className) === 'selected' &&
              (await page.$eval('#details', (d) => d.textContent)).includes(`score ${expected[0][1].score.toFixed(3)}`));
    await page.click('#detections li:nth-child(2)');
    await page.keyboard.press('t');
    check(`${label}: t switches to the orbit camera`, await page.evaluate(() => window.lasernetViewer.mode) === 'orbit');
    await page.keyboard.press('t');
    await page.screenshot({path: path.join(work, label === 'from the JSON' ? 'viewer.png' : 'viewer-on-the-fly.png')});
    check(`${label}: no console errors`, errors.length === 0, JSON.stringify(errors.slice(0, 3)));
    await page.close();
  }
  const page = await browser.newPage();
  const errors = [];
  page.on('pageerror', (e) => errors.push(e.message));
  page.on('console', (m) => { if (m.type() === 'error') errors.push(m.text()); });
  await page.goto(pathToFileURL(path.join(plots, 'sweep_000000.html')).href, {waitUntil: 'load'});
  await page.waitForFunction(() => window.lasernetViewer !== undefined, {timeout: 30000});
  check('lasernet-eval\'s page draws the first sweep\'s detections, without errors',
        await page.evaluate(() => window.lasernetViewer.boxCount()) === simFirst && errors.length === 0,
        JSON.stringify(errors.slice(0, 3)));
} finally {
  await browser.close();
}
console.log(`${passed} passed, ${failures.length} failed`);
if (failures.length) console.log('failed: ' + failures.join('; '));
process.exit(failures.length ? 1 : 0);
