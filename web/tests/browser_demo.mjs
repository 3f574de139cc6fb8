// End-to-end test of the browser demo in a real headless Chromium (Debian's, driven by
// playwright-core; no browser download). Run by web/browser-check.sh after scripts/build-web.sh.
//
// 1. Loads www/ from a local server on 127.0.0.1 with scene seed SEED, waits for the pipeline.
// 2. Dwells the pointer on the wearer's view at the true gaze pixel of the trial's target (from
//    the log's ground truth) and checks that the robot view highlights the object matched to the
//    target's true centre.
// 3. Drops another generated MCAP on the page and checks its replay of the recorded gaze against
//    `gazepick run --json` on the same file (same objects, same answers).
// 4. Drops a text file and a truncated MCAP: a readable error names the file; the log stays.
// 5. Drops the real PCL tabletop cloud (../shared/data/pcl): the robot side runs on it, with the
//    same objects as `gazepick estimate --json`; a click on an object's centre picks it.
// 6. Drops the real Neon recording's files (../shared/data/neon-demo): gaze trace, the core's
//    dwell triggers and its fixations against the device's (as core/tests/neon_demo.rs).
// 6b. With STACK_LOG: drops a stacked.toml log, presses Stacks, and checks the objects (and
//    those standing on others) merged and split against `gazepick run [--split-stacks]`.
// 7. The scene list loads another sample seed and puts it in the URL; "New random scene"
//    generates a random 64-bit seed in the page (URL ?gen=SEED).
// 8. Generates a seed no build rendered in the page (rapier3d, wgpu on WebGL2, sensor model,
//    robot side) and checks it against `gazepick generate --clean-renders` on the same spec
//    text: pose hash, id image, clean depth and RGB, the estimated objects, the wearer's frame
//    (ids, RGB); a dwell on the wearer's target's true pixel picks it, the object `gazepick run`
//    picks on the native log's recorded gaze; the slider moves the wearer; another object count
//    changes the scene; a spec the parser refuses shows its error and the scene stays.
// 9. Step 8 again in a Chromium with WebGPU (SwiftShader through Dawn): the renderer's WebGPU
//    path, against the same native run.
// Prints the timings as JSON (docs/BENCHMARKS.md) and saves screenshots to SCREENSHOTS.
import { chromium } from 'playwright-core';
import { createServer } from 'node:http';
import { execFileSync } from 'node:child_process';
import { mkdtempSync, mkdirSync, readFileSync, readdirSync, existsSync, writeFileSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { extname, join, normalize, resolve } from 'node:path';
import assert from 'node:assert/strict';

const root = resolve(new URL('../..', import.meta.url).pathname);
const www = join(root, 'www');
const seed = process.env.SEED ?? '11';
const dropLog = process.env.DROP_LOG ?? join(www, 'scenes', `scene_${process.env.DROP_SEED ?? '12'}.mcap`);
const shots = process.env.SCREENSHOTS ?? join(root, 'web', 'screenshots');
const gazepick = process.env.GAZEPICK ?? join(root, 'target', 'release', 'gazepick');
const shared = process.env.GAZEPICK_SHARED_DATA ?? join(root, '..', 'shared', 'data');
mkdirSync(shots, { recursive: true });

const types = {
  '.html': 'text/html', '.js': 'text/javascript', '.css': 'text/css', '.wasm': 'application/wasm',
  '.json': 'application/json', '.onnx': 'application/octet-stream', '.mcap': 'application/octet-stream',
};
// Bytes sent per path (the last request of each), for the transferred-bytes figure.
const sent = {};
const server = createServer((req, res) => {
  const path = normalize(decodeURIComponent(new URL(req.url, 'http://x').pathname)).replace(/^(\.\.[/\\])+/, '');
  const file = join(www, path.endsWith('/') ? `${path}index.html` : path);
  if (!file.startsWith(www) || !existsSync(file)) {
    res.writeHead(404).end('not found');
    return;
  }
  // The precompressed copies (scripts/build-web.sh), as scripts/serve-web.py serves them.
  const accepts = String(req.headers['accept-encoding'] ?? '').split(',').map((e) => e.split(';')[0].trim());
  const encoded = [['br', '.br'], ['gzip', '.gz']].find(([e, x]) => accepts.includes(e) && existsSync(file + x));
  const body = readFileSync(encoded ? file + encoded[1] : file);
  const headers = { 'content-type': types[extname(file)] ?? 'application/octet-stream' };
  if (encoded) Object.assign(headers, { 'content-encoding': encoded[0], vary: 'Accept-Encoding' });
  sent[path] = { bytes: body.length, encoding: encoded?.[0] ?? 'identity' };
  res.writeHead(200, headers);
  res.end(body);
});
await new Promise((r) => server.listen(0, '127.0.0.1', r));
const base = `http://127.0.0.1:${server.address().port}`;

// `webgpu`: Chromium's WebGPU on SwiftShader (Dawn's Vulkan backend on the CPU); otherwise no GPU
// process features: WebGL2 on SwiftShader, the page's fallback.
const launch = (webgpu) => chromium.launchPersistentContext(mkdtempSync(join(tmpdir(), 'gazepick-chromium-')), {
  executablePath: process.env.CHROMIUM ?? '/usr/bin/chromium',
  headless: true,
  args: ['--no-sandbox', '--disable-quic', '--no-first-run', '--disable-background-networking',
    '--disable-component-update', '--disable-sync',
    ...(webgpu ? ['--enable-unsafe-webgpu', '--enable-features=Vulkan', '--use-webgpu-adapter=swiftshader'] : ['--disable-gpu'])],
  viewport: { width: 1400, height: 1100 },
});
const consoleErrors = [];
const watch = (p) => {
  p.on('console', (m) => m.type() === 'error' && consoleErrors.push(m.text()));
  p.on('pageerror', (e) => consoleErrors.push(String(e)));
  return p;
};
let context = await launch(false);
let page = watch(context.pages()[0] ?? (await context.newPage()));

const results = { seed: Number(seed), chromium: context.browser()?.version() ?? 'persistent context' };

// Step 8: generate `genSeed` of the default spec in the page and compare with the native
// generator on the page's own spec text. Returns the figures for docs/BENCHMARKS.md.
// Move the pointer onto (x, y) and hold it there until the dwell trigger answers.
async function dwell(x, y) {
  await page.mouse.move(x - 40, y - 30);
  await page.mouse.move(x, y, { steps: 8 });
  const t0 = Date.now();
  // Hold still (the page samples the pointer at 60 Hz); a tremor of a pixel, as an eye has.
  while (Date.now() - t0 < 1500) {
    const state = await page.locator('#answer').getAttribute('data-state');
    if (state === 'sure' || state === 'unsure') break;
    await page.mouse.move(x + ((Date.now() / 50) % 2), y);
    await page.waitForTimeout(50);
  }
  await page.waitForSelector('#answer[data-state="sure"], #answer[data-state="unsure"]', { timeout: 30_000 });
}

async function generatedScene(genSeed, shot) {
  const genState = () => page.evaluate(() => ({ g: window.gazepick.generated && { summary: window.gazepick.generated.summary,
    timings: window.gazepick.generated.timings, wearer: window.gazepick.generated.wearerSummary },
    s: window.gazepick.summary, error: window.gazepick.error,
    toml: document.getElementById('gen-toml').value, url: location.href }));
  const generate = async () => {
    await page.click('#generate');
    await page.evaluate(() => window.gazepick.loading);
    return genState();
  };
  await page.selectOption('#gen-spec', 'default');
  await page.fill('#gen-seed', genSeed);
  await page.fill('#gen-count', '');
  await page.fill('#gen-occluded', '');
  const first = await generate();
  assert.equal(first.error, null, `generating seed ${genSeed}: ${first.error}`);
  assert.equal(first.s.input, 'generated');
  assert.equal(new URL(first.url).searchParams.get('gen'), genSeed, 'the URL keeps the generated seed');
  const listed = await page.evaluate(() => document.getElementById('scene').selectedOptions[0]?.textContent ?? '');
  assert.ok(listed.includes('generated here'), `the scene list shows "${listed}" while a generated scene is shown`);
  // The native generator on the same text.
  const dir = mkdtempSync(join(tmpdir(), 'gazepick-generated-'));
  writeFileSync(join(dir, 'panel.toml'), first.toml);
  const out = join(dir, 'native');
  execFileSync(gazepick, ['generate', '--spec', join(dir, 'panel.toml'), '--seed', genSeed, '--count', '1', '--clean-renders', '--wearer',
    '--out', out], { stdio: ['ignore', 'ignore', 'inherit'] });
  const native = JSON.parse(readFileSync(join(out, 'index.json'), 'utf8')).scenes[0];
  assert.equal(first.g.summary.pose_hash, native.pose_hash, 'generated scene: layout in the browser vs native');
  // The page's clean renders, base64 (a JSON array of 300 000 numbers is slow to pass).
  const raw = await page.evaluate(() => {
    const sc = window.gazepick.generated.scene;
    const b64 = (u8) => {
      let t = '';
      for (let i = 0; i < u8.length; i += 0x8000) t += String.fromCharCode.apply(null, u8.subarray(i, i + 0x8000));
      return btoa(t);
    };
    return { ids: b64(new Uint8Array(sc.ids().buffer)), depth: b64(new Uint8Array(sc.depthM().buffer)), rgb: b64(sc.rgb()) };
  });
  const bytes = (b) => new Uint8Array(Buffer.from(b, 'base64'));
  const file = (name) => new Uint8Array(readFileSync(join(out, `scene_00000_${name}`)));
  const [ids, nIds] = [new Uint32Array(bytes(raw.ids).buffer), new Uint32Array(file('ids.u32').buffer)];
  const [depth, nDepth] = [new Float32Array(bytes(raw.depth).buffer), new Float32Array(file('depth.f32').buffer)];
  const [rgb, nRgb] = [bytes(raw.rgb), file('rgb.u8')];
  assert.equal(ids.length, nIds.length);
  let sameIds = 0;
  let valid = 0;
  let near = 0;
  let rgbDiff = 0;
  for (let i = 0; i < ids.length; i++) {
    sameIds += ids[i] === nIds[i] ? 1 : 0;
    if (depth[i] > 0 && nDepth[i] > 0) {
      valid += 1;
      near += Math.abs(depth[i] - nDepth[i]) <= 0.001 ? 1 : 0;
    }
  }
  for (let i = 0; i < rgb.length; i++) rgbDiff += Math.abs(rgb[i] - nRgb[i]);
  const agreement = { ids: sameIds / ids.length, depth_within_1mm: near / Math.max(1, valid), rgb_mad: rgbDiff / rgb.length };
  assert.ok(agreement.ids >= 0.99, `ids agree on ${agreement.ids}`);
  assert.ok(agreement.depth_within_1mm >= 0.99, `depth within 1 mm on ${agreement.depth_within_1mm}`);
  assert.ok(agreement.rgb_mad <= 2, `RGB mean absolute difference ${agreement.rgb_mad}`);
  // The robot side on the page's sensor images against `gazepick estimate` on the native log.
  const est = JSON.parse(execFileSync(gazepick, ['estimate', join(out, 'scene_00000.mcap'), '--json'], { encoding: 'utf8',
    stdio: ['ignore', 'pipe', 'ignore'] }));
  const nativeCentres = est.objects.map((o) => o.center_m);
  const pageCentres = first.s.estimate.objects.map((o) => o.superquadric.center_m);
  assert.equal(pageCentres.length, nativeCentres.length, 'generated scene: objects, browser vs native');
  const offsets = pageCentres.map((c) => Math.min(...nativeCentres.map((n) => Math.hypot(...c.map((x, k) => x - n[k])))));
  assert.ok(Math.max(...offsets) < 0.01, `estimated centres off by ${offsets.map((d) => (d * 1e3).toFixed(1))} mm`);
  // The wearer's view: a click (the gaze) on the true pixel of the object the wearer's trial
  // looks at (the frame's id pixel of it nearest its pixels' centroid) is answered and scored.
  assert.ok(first.g.wearer, `no wearer's view: ${await page.locator('#layout').textContent()}`);
  const wearerIds = await page.evaluate(() => Array.from(window.gazepick.generated.wearer.ids()));
  const [ww] = first.g.wearer.size_px;
  // Its frame against the native one (the same trial's frame, before the log's JPEG coding).
  const wearerRgb = bytes(await page.evaluate(() => {
    const u8 = window.gazepick.generated.wearer.rgb();
    let t = '';
    for (let i = 0; i < u8.length; i += 0x8000) t += String.fromCharCode.apply(null, u8.subarray(i, i + 0x8000));
    return btoa(t);
  }));
  const [nwIds, nwRgb] = [new Uint32Array(file('wearer_ids.u32').buffer), file('wearer_rgb.u8')];
  assert.equal(wearerIds.length, nwIds.length, 'wearer frame size, browser vs native');
  let [wSame, wRgbDiff] = [0, 0];
  wearerIds.forEach((id, i) => { wSame += id === nwIds[i] ? 1 : 0; });
  for (let i = 0; i < wearerRgb.length; i++) wRgbDiff += Math.abs(wearerRgb[i] - nwRgb[i]);
  agreement.wearer_ids = wSame / wearerIds.length;
  agreement.wearer_rgb_mad = wRgbDiff / wearerRgb.length;
  assert.ok(agreement.wearer_ids >= 0.99, `wearer ids agree on ${agreement.wearer_ids}`);
  assert.ok(agreement.wearer_rgb_mad <= 2, `wearer RGB mean absolute difference ${agreement.wearer_rgb_mad}`);
  const targetId = first.g.wearer.target + 1;
  let [su, sv, n] = [0, 0, 0];
  wearerIds.forEach((id, i) => { if (id === targetId) { su += i % ww; sv += Math.floor(i / ww); n += 1; } });
  assert.ok(n > 0, `the wearer's target ${first.g.wearer.target_name} is not in the frame`);
  let pixel = null;
  wearerIds.forEach((id, i) => {
    const d = Math.hypot((i % ww) - su / n, Math.floor(i / ww) - sv / n);
    if (id === targetId && (!pixel || d < pixel.d)) pixel = { u: i % ww, v: Math.floor(i / ww), d };
  });
  const wbox = await page.locator('#wearer').boundingBox();
  const wsize = await page.evaluate(() => [document.getElementById('wearer').width, document.getElementById('wearer').height]);
  await dwell(wbox.x + ((pixel.u + 0.5) * wbox.width) / wsize[0], wbox.y + ((pixel.v + 0.5) * wbox.height) / wsize[1]);
  const picked = await page.evaluate(() => ({ text: document.getElementById('answer').textContent,
    score: window.gazepick.generated.score, best: window.gazepick.answer?.outcome?.best?.id }));
  assert.equal(picked.score.picks, 1, `a gaze on ${first.g.wearer.target_name}: ${picked.text}`);
  assert.match(picked.text, new RegExp(`Truth: ${first.g.wearer.target_name}: right`), 'a dwell on the target picks it');
  // `gazepick run` on the native log (the trial's recorded gaze at the same target) picks the
  // same object: its estimated centre is the page's answer's.
  const ran = JSON.parse(execFileSync(gazepick, ['run', join(out, 'scene_00000.mcap'), '--json'], { encoding: 'utf8',
    stdio: ['ignore', 'pipe', 'ignore'] }));
  const nativeBest = ran.answers[0]?.outcome?.best?.id;
  const nativeAt = ran.estimates[0].objects.find((o) => o.id === nativeBest)?.superquadric.center_m;
  const pageAt = first.s.estimate.objects.find((o) => o.id === picked.best)?.superquadric.center_m;
  assert.ok(nativeAt && pageAt, `answers: native ${nativeBest}, page ${picked.best}`);
  const answerOffset = Math.hypot(...pageAt.map((x, k) => x - nativeAt[k]));
  assert.ok(answerOffset < 0.01, `the page answered another object than gazepick run (${(answerOffset * 1e3).toFixed(1)} mm apart)`);
  await page.screenshot({ path: join(shots, `${shot}.png`), fullPage: true });
  // The wearer moved round the table: the frame rendered again from there.
  // Facing the robot (0 deg) or beside that; the robot stands at 180 deg.
  const az = Math.abs(((first.g.wearer.azimuth_deg + 540) % 360) - 180) > 30 ? 0 : 60;
  await page.fill('#gen-azimuth', String(az));
  await page.dispatchEvent('#gen-azimuth', 'change');
  await page.evaluate(() => window.gazepick.loading);
  const moved = await genState();
  assert.equal(moved.error, null, `the wearer moved to ${az} deg: ${moved.error}`);
  assert.equal(Math.round(moved.g.wearer.azimuth_deg), az, 'the wearer stands where the slider says');
  // Three objects: another scene.
  await page.fill('#gen-count', '3');
  const three = await generate();
  assert.equal(three.error, null, `three objects: ${three.error}`);
  assert.equal(three.g.summary.objects.length, 3, 'the object count of the panel');
  assert.notEqual(three.g.summary.pose_hash, first.g.summary.pose_hash);
  // A spec the parser refuses: its error, and the last scene stays.
  await page.fill('#gen-occluded', '9');
  const refused = await generate();
  assert.match(refused.error ?? '', /objects\.min_occluded/, `an impossible spec: ${refused.error}`);
  assert.equal(refused.s.log, three.s.log, 'the last scene stays');
  await page.fill('#gen-occluded', '');
  await page.fill('#gen-count', '');
  return { seed: genSeed, pose_hash: native.pose_hash, agreement, centre_offsets_mm: offsets.map((d) => d * 1e3),
    timings_ms: first.g.timings, moved_wearer_ms: moved.g.timings, three_objects_ms: three.g.timings,
    adapter: first.g.summary.adapter,
    gazed: { object: first.g.wearer.target_name, pixel, answer: picked.text, native_answer_offset_mm: answerOffset * 1e3 },
    wearer: first.g.wearer };
}
try {
  // 1. Page load to first scene.
  await page.goto(`${base}/?seed=${seed}`);
  await page.waitForFunction(() => window.gazepick?.ready || window.gazepick?.error, null, { timeout: 300_000 });
  const started = await page.evaluate(() => ({ error: window.gazepick.error, timings: window.gazepick.timings }));
  assert.equal(started.error, null, `the page reported: ${started.error}`);
  const summary = await page.evaluate(() => window.gazepick.summary);
  assert.ok(summary.objects.length >= 2, `${summary.objects.length} objects estimated`);
  const truth = summary.truth;
  assert.ok(truth && truth.pixel && truth.expected_object != null, `truth: ${JSON.stringify(truth)}`);
  results.first_scene_ms = started.timings.first_scene_ms;
  results.startup_ms = started.timings.startup;
  results.transferred = Object.fromEntries(Object.entries(sent).filter(([p]) => /\.(wasm|onnx|js)$/.test(p)));
  assert.notEqual(results.transferred['/pkg/gazepick_web_bg.wasm']?.encoding, 'identity', 'the wasm went uncompressed');
  // Issue 26's budget: the wasm and the model, as sent, <= 12 MB together.
  const heavy = ['/pkg/gazepick_web_bg.wasm', '/models/siamese-mobilenetv2.onnx'].map((p) => results.transferred[p]?.bytes ?? 0);
  results.transferred_wasm_model_bytes = heavy[0] + heavy[1];
  assert.ok(heavy.every((b) => b > 0), `wasm and model sent: ${JSON.stringify(results.transferred)}`);
  assert.ok(results.transferred_wasm_model_bytes <= 12e6, `wasm + model sent as ${results.transferred_wasm_model_bytes} bytes (> 12 MB)`);
  results.first_scene_ready_ms = started.timings.first_scene_ready_ms;
  results.load_ms = started.timings.load;
  results.objects = summary.objects.length;
  results.target = truth.target_name;
  results.pose_hash = await page.evaluate(() => window.gazepick.poseHash);
  assert.equal(truth.pose_hash, results.pose_hash.native, 'the log and the scene list disagree');
  assert.equal(results.pose_hash.browser, results.pose_hash.native, 'layout in the browser vs native');
  await page.screenshot({ path: join(shots, 'loaded.png'), fullPage: true });

  // 2. Dwell on the target's true gaze pixel in the wearer's view.
  assert.equal(await page.evaluate(() => window.gazepick.demo.frame()), truth.frame);
  const box = await page.locator('#wearer').boundingBox();
  const size = await page.evaluate(() => [document.getElementById('wearer').width, document.getElementById('wearer').height]);
  const x = box.x + (truth.pixel[0] * box.width) / size[0];
  const y = box.y + (truth.pixel[1] * box.height) / size[1];
  await dwell(x, y);
  const answer = await page.evaluate(() => window.gazepick.answer);
  const highlighted = await page.locator('#answer').getAttribute('data-object');
  results.dwell = {
    pixel: truth.pixel,
    expected_object: truth.expected_object,
    highlighted: highlighted === '' ? null : Number(highlighted),
    best: answer.outcome.best?.id,
    confidence: answer.outcome.confidence,
    probability: answer.probability,
    action: answer.action,
    trigger_to_answer_ms: answer.compute_ms,
    embedder: answer.embedder,
  };
  await page.screenshot({ path: join(shots, 'dwell.png'), fullPage: true });
  assert.equal(Number(highlighted), truth.expected_object,
    `gazed at ${truth.target_name} (object ${truth.expected_object}); the page highlighted ${highlighted}: ${await page.locator('#answer').textContent()}`);
  // The network's answers carry the committed calibrated probability and say pick or ask.
  assert.ok(answer.probability > 0 && answer.probability < 1, `probability ${answer.probability}`);
  assert.ok(['pick', 'ask'].includes(answer.action.kind), JSON.stringify(answer.action));
  assert.match(await page.locator('#answer').textContent(), /The robot (picks|asks)/);

  // The baseline, same dwell by click (the embedder switch works; its answer is reported, not asserted).
  await page.click('#embedder');
  await page.mouse.click(x, y);
  const baseline = await page.evaluate(() => window.gazepick.answer);
  results.baseline_click = { embedder: baseline.embedder, best: baseline.outcome.best?.id, ms: baseline.compute_ms };
  assert.equal(baseline.embedder, 'colour-texture');
  await page.click('#embedder');

  // 3. Drop a generated MCAP; its replay must agree with the CLI on the same file.
  // Drop files (name, bytes) on the page as a real drag and drop does.
  const dropMany = async (files) => {
    await page.evaluate(async (files) => {
      const dt = new DataTransfer();
      for (const { name, b64 } of files) dt.items.add(new File([Uint8Array.from(atob(b64), (c) => c.charCodeAt(0))], name));
      document.dispatchEvent(new DragEvent('drop', { dataTransfer: dt, bubbles: true, cancelable: true }));
      await window.gazepick.loading;
    }, files.map(([name, bytes]) => ({ name, b64: Buffer.from(bytes).toString('base64') })));
  };
  const drop = (name, bytes) => dropMany([[name, bytes]]);
  const dropped = readFileSync(dropLog);
  const dropName = dropLog.split('/').pop();
  const t1 = Date.now();
  await drop(dropName, dropped);
  results.drop_ms = Date.now() - t1;
  const after = await page.evaluate(() => ({ s: window.gazepick.summary, error: window.gazepick.error }));
  assert.equal(after.error, null, `dropping ${dropName}: ${after.error}`);
  assert.equal(after.s.log, dropName);
  const native = JSON.parse(execFileSync(gazepick, ['run', dropLog, '--json', '--robot-period-s', '1000000'],
    { encoding: 'utf8', stdio: ['ignore', 'pipe', 'ignore'] }));
  // Per trigger: the best object and whether it was sure.
  const chosen = (answers) => answers.map((a) => (a.outcome.kind === 'identified' ? [a.outcome.best.id, a.outcome.unsure == null] : null));
  results.drop = {
    objects_browser: after.s.objects.length,
    objects_native: native.estimates[0].objects.length,
    answers_browser: chosen(after.s.replay.answers),
    answers_native: chosen(native.answers),
  };
  assert.equal(results.drop.objects_browser, results.drop.objects_native, 'objects: browser vs native');
  assert.ok(results.drop.answers_native.length > 0, 'the native run answered no trigger');
  assert.deepEqual(results.drop.answers_browser, results.drop.answers_native, 'answers: browser vs native');
  await page.screenshot({ path: join(shots, 'dropped.png'), fullPage: true });

  // 4. Bad input: readable errors, and the dropped log stays loaded.
  await drop('notes.txt', Buffer.from('these are not the bytes you are looking for\n'));
  const textError = await page.locator('#error').textContent();
  assert.ok(await page.locator('#error').isVisible(), 'no error shown for a text file');
  assert.match(textError, /notes\.txt/);
  await drop('truncated.mcap', dropped.subarray(0, Math.floor(dropped.length / 3)));
  const truncError = await page.locator('#error').textContent();
  assert.match(truncError, /truncated\.mcap/);
  assert.equal(await page.evaluate(() => window.gazepick.summary.log), dropName, 'a bad drop replaced the good log');
  results.errors = { text: textError, truncated: truncError };
  await page.screenshot({ path: join(shots, 'error.png'), fullPage: true });

  // 5 and 6: the real data. Absent data fails under CI and is reported loudly elsewhere.
  if (!existsSync(join(shared, 'pcl', 'milk_cartoon_all_small_clorox.pcd'))) {
    const msg = `real-data steps NOT RUN: ${shared} is missing (set GAZEPICK_SHARED_DATA)`;
    assert.ok(!process.env.CI, msg);
    console.error(`\n*** ${msg} ***\n`);
  } else {
    const pcdPath = join(shared, 'pcl', 'milk_cartoon_all_small_clorox.pcd');
    const t2 = Date.now();
    await drop('milk_cartoon_all_small_clorox.pcd', readFileSync(pcdPath));
    results.pcd_drop_ms = Date.now() - t2;
    const cloud = await page.evaluate(() => ({ s: window.gazepick.summary, error: window.gazepick.error }));
    assert.equal(cloud.error, null, `dropping the PCD: ${cloud.error}`);
    assert.equal(cloud.s.input, 'cloud');
    const est = JSON.parse(execFileSync(gazepick, ['estimate', pcdPath, '--json'], { encoding: 'utf8', stdio: ['ignore', 'pipe', 'ignore'] }));
    const centres = (objs) => objs.map((o) => o.center_m);
    results.pcd = {
      objects_browser: cloud.s.objects.length,
      objects_native: est.objects.length,
      timings_ms: cloud.s.timings_ms,
    };
    assert.equal(results.pcd.objects_browser, results.pcd.objects_native, 'PCD objects: browser vs gazepick estimate');
    // Each object where the CLI put it (the page goes through depth + fitted intrinsics; 5 mm).
    for (const c of centres(cloud.s.objects)) {
      const d = Math.min(...centres(est.objects).map((n) => Math.hypot(n[0] - c[0], n[1] - c[1], n[2] - c[2])));
      assert.ok(d < 0.005, `PCD object at ${c} is ${d} m from the nearest of gazepick estimate's`);
    }
    // Click the biggest object's visible centre: it is picked.
    const big = cloud.s.objects.reduce((a, b) => (b.size_m[0] * b.size_m[1] * b.size_m[2] > a.size_m[0] * a.size_m[1] * a.size_m[2] ? b : a));
    const [u0, v0, u1, v1] = big.box_px;
    const rbox = await page.locator('#robot').boundingBox();
    await page.mouse.click(rbox.x + (((u0 + u1) / 2) * rbox.width) / cloud.s.robot_px[0],
      rbox.y + (((v0 + v1) / 2) * rbox.height) / cloud.s.robot_px[1]);
    assert.equal(await page.locator('#answer').getAttribute('data-state'), 'picked');
    assert.equal(Number(await page.locator('#answer').getAttribute('data-object')), big.id, 'clicked the biggest object');
    await page.screenshot({ path: join(shots, 'pcd.png'), fullPage: true });

    const neon = join(shared, 'neon-demo');
    const files = readdirSync(neon).filter((n) => n !== 'LICENSE').map((n) => [n, readFileSync(join(neon, n))]);
    await dropMany(files);
    const rec = await page.evaluate(() => ({ r: window.gazepick.recording, error: window.gazepick.error, log: window.gazepick.summary.log }));
    assert.equal(rec.error, null, `dropping the Neon recording: ${rec.error}`);
    assert.equal(rec.r.source, 'neon-native');
    assert.equal(rec.log, 'milk_cartoon_all_small_clorox.pcd', 'a recording replaced the loaded input');
    assert.ok(rec.r.samples > 1000 && rec.r.triggers.length > 0, `${rec.r.samples} samples, ${rec.r.triggers.length} triggers`);
    // As core/tests/neon_demo.rs: the core's I-VT against Pupil Labs' 23 fixations.
    assert.equal(rec.r.fixations.reference, 23);
    assert.ok(rec.r.fixations.f1 >= 0.8, `fixation F1 ${rec.r.fixations.f1}`);
    results.neon = { samples: rec.r.samples, duration_s: rec.r.duration_s, triggers: rec.r.triggers.length,
      fixation_f1: rec.r.fixations.f1, ms: await page.evaluate(() => window.gazepick.timings.recording_ms) };
    await page.locator('#rec').scrollIntoViewIfNeeded();
    await page.screenshot({ path: join(shots, 'neon.png'), fullPage: true });
  }
  // 6b. Stacks: a stacked.toml log (STACK_LOG), merged as `run` gives it, then split with the
  // Stacks button as `run --split-stacks` does (the page runs the dropped log again).
  if (process.env.STACK_LOG) {
    const stackLog = process.env.STACK_LOG;
    const stood = (objects) => objects.filter((o) => o.supported_by != null).length;
    const runStacks = (flags) => JSON.parse(execFileSync(gazepick, ['run', stackLog, '--json', '--robot-period-s', '1000000', ...flags],
      { encoding: 'utf8', stdio: ['ignore', 'pipe', 'ignore'] })).estimates[0].objects;
    await drop('stacked.mcap', readFileSync(stackLog));
    const merged = await page.evaluate(() => ({ s: window.gazepick.summary, error: window.gazepick.error }));
    assert.equal(merged.error, null, `dropping the stacked log: ${merged.error}`);
    await page.click('#stacks');
    await page.evaluate(() => window.gazepick.loading);
    const split = await page.evaluate(() => ({ s: window.gazepick.summary, error: window.gazepick.error,
      button: document.getElementById('stacks').textContent }));
    assert.equal(split.error, null, `splitting stacks: ${split.error}`);
    assert.equal(split.button, 'Stacks: split');
    const [nativeMerged, nativeSplit] = [runStacks([]), runStacks(['--split-stacks'])];
    results.stacks = {
      merged: [merged.s.estimate.objects.length, stood(merged.s.estimate.objects)],
      split: [split.s.estimate.objects.length, stood(split.s.estimate.objects)],
      native: [[nativeMerged.length, stood(nativeMerged)], [nativeSplit.length, stood(nativeSplit)]],
    };
    assert.deepEqual([results.stacks.merged, results.stacks.split], results.stacks.native, 'stacks: browser vs native');
    assert.ok(results.stacks.split[1] > 0, 'nothing split');
    await page.screenshot({ path: join(shots, 'stacks.png'), fullPage: true });
    await page.click('#stacks');
  }
  // 7. Another sample from the list: in the URL, loaded, its layout replayed to the same hash.
  const before = await page.evaluate(() => document.getElementById('scene').value);
  const other = await page.evaluate((b) => [...document.getElementById('scene').options].map((o) => o.value)
    .find((v) => v !== b && v !== 'generated'), before);
  assert.ok(other, 'the page lists another sample scene');
  await page.selectOption('#scene', other);
  await page.evaluate(() => window.gazepick.loading);
  const after7 = await page.evaluate(() => ({ url: location.href, s: window.gazepick.summary, p: window.gazepick.poseHash, error: window.gazepick.error }));
  const newSeed = new URL(after7.url).searchParams.get('seed');
  assert.equal(newSeed, other, 'the URL keeps the chosen sample');
  assert.equal(after7.s.log, `scene_${newSeed}.mcap`, 'the URL seed and the loaded scene');
  assert.equal(after7.p.browser, after7.p.native, 'another sample: layout in the browser vs native');
  results.other_sample = { seed: Number(newSeed), pose_hash: after7.p.browser };
  // "New random scene": any 64-bit seed, generated here.
  await page.click('#random');
  await page.evaluate(() => window.gazepick.loading);
  const random = await page.evaluate(() => ({ url: location.href, s: window.gazepick.summary, error: window.gazepick.error,
    seed: document.getElementById('gen-seed').value, listed: document.getElementById('scene').selectedOptions[0]?.textContent }));
  assert.equal(random.error, null, `a random scene: ${random.error}`);
  assert.equal(random.s.input, 'generated', 'a random scene is generated in the page');
  assert.match(random.seed, /^\d+$/, 'a decimal u64 seed');
  assert.ok(BigInt(random.seed) < 2n ** 64n);
  assert.equal(new URL(random.url).searchParams.get('gen'), random.seed, 'the URL keeps the random seed');
  assert.ok(random.listed?.includes('generated here'), `the scene list shows ${random.listed}`);
  results.random_scene = { seed: random.seed, objects: random.s.objects.length };
  // 8. A scene generated in the page, against the native generator on the same spec text.
  results.generated = await generatedScene(process.env.GEN_SEED ?? '4711', 'generated');
  assert.match(results.generated.adapter, /\(Gl,/, 'WebGL2 without the GPU process');
  // 9. The same on WebGPU (SwiftShader through Dawn): the same checks against the native run.
  await context.close();
  context = await launch(true);
  page = watch(context.pages()[0] ?? (await context.newPage()));
  await page.goto(base);
  await page.waitForFunction(() => window.gazepick?.ready || window.gazepick?.error, null, { timeout: 300_000 });
  const gpu = await page.evaluate(async () => (await navigator.gpu?.requestAdapter()) ? 'adapter' : 'none');
  assert.equal(gpu, 'adapter', 'Chromium gave no WebGPU adapter with --enable-unsafe-webgpu --use-webgpu-adapter=swiftshader');
  results.generated_webgpu = await generatedScene(process.env.GEN_SEED ?? '4711', 'generated-webgpu');
  assert.match(results.generated_webgpu.adapter, /BrowserWebGpu/, 'the page rendered on WebGPU');
  assert.deepEqual(consoleErrors, [], 'console errors');
  console.log(JSON.stringify(results, null, 1));
  console.log('browser demo: ok');
} catch (e) {
  await page.screenshot({ path: join(shots, 'failure.png'), fullPage: true }).catch(() => {});
  console.log(JSON.stringify(results, null, 1));
  console.error('console:', consoleErrors.join('\n'));
  throw e;
} finally {
  await context.close();
  server.close();
}
