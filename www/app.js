// gazepick browser demo: the page around `WebDemo` (web/src/lib.rs). All computing is in wasm;
// this file draws, feeds the pointer to the dwell trigger and reports errors. `window.gazepick`
// exposes the state for the end-to-end test (web/tests/browser_demo.mjs). The JSON it reads has
// the shapes gazepick.d.ts declares (checked against the Rust output by tests/page.rs).
/** @typedef {import('./gazepick').Summary} Summary */
/** @typedef {import('./gazepick').GazeAnswer} GazeAnswer */
/** @typedef {import('./gazepick').RecordingSummary} RecordingSummary */
import init, { WebDemo, layoutPoseHash, palette } from './pkg/gazepick_web.js';
import { droppedFiles, loadFiles, wireDrops } from './drops.js';
import { generateHere, generatedTruth, loadGenerated, randomScene, refreshSpec, wearerTruth, wireGenerator } from './generator.js';

const t0 = performance.now();
const $ = (id) => document.getElementById(id);
// The object colours, from the core (set once the wasm module is up).
let PALETTE = [];
// The pointer is sampled like a gaze stream, at a fixed rate, so a resting pointer keeps the
// fixation going (pointermove alone fires only on motion).
const POINTER_HZ = 60;

const state = {
  demo: null,
  summary: null,
  // The last log or cloud loaded (bytes and name): run again when an option changes the estimate.
  input: null,
  masks: true,
  answer: null,
  pointer: null,
  // The shown glasses frame as ImageData: copied out of wasm once per frame, not per pointer tick.
  wearerFrame: null,
  error: null,
  ready: false,
  loading: null,
  picked: null,
  recording: null,
  timings: {},
};
window.gazepick = state;

function showError(msg) {
  state.error = String(msg);
  $('error').textContent = state.error;
  $('error').hidden = false;
  $('status').textContent = 'Error (the last good log stays loaded).';
}

function clearError() {
  state.error = null;
  $('error').hidden = true;
}

// An `Rgba` from wasm as ImageData; the wasm object is freed.
function imageData(img) {
  const data = new ImageData(new Uint8ClampedArray(img.data), img.width, img.height);
  img.free();
  return data;
}

function putData(canvas, data) {
  if (canvas.width !== data.width || canvas.height !== data.height) {
    canvas.width = data.width;
    canvas.height = data.height;
  }
  const ctx = canvas.getContext('2d');
  ctx.putImageData(data, 0, 0);
  return ctx;
}

function putImage(canvas, img) {
  return putData(canvas, imageData(img));
}

function hasWearer() {
  const s = state.summary;
  return s?.input === 'log' || (s?.input === 'generated' && s.glasses_frames > 0);
}

function chosenId() {
  if (!hasWearer()) return state.picked;
  const a = state.answer;
  return a && a.outcome && a.outcome.kind === 'identified' && a.outcome.unsure == null ? a.outcome.best.id : null;
}

function drawRobot() {
  const s = state.summary;
  if (!s) return;
  const ctx = putImage($('robot'), state.demo.robotImage(state.masks));
  const chosen = chosenId();
  s.objects.forEach((o, k) => {
    const colour = PALETTE[k % PALETTE.length];
    const hit = o.id === chosen;
    if (o.outline.length > 2) {
      ctx.beginPath();
      o.outline.forEach(([u, v], i) => (i ? ctx.lineTo(u, v) : ctx.moveTo(u, v)));
      ctx.closePath();
      ctx.lineWidth = hit ? 5 : 2;
      ctx.strokeStyle = hit ? '#fff' : colour;
      ctx.stroke();
      if (hit) {
        ctx.lineWidth = 2;
        ctx.strokeStyle = colour;
        ctx.stroke();
      }
    }
    const [u0, v0, u1, v1] = o.box_px;
    ctx.setLineDash([4, 3]);
    ctx.lineWidth = 1;
    ctx.strokeStyle = colour;
    ctx.strokeRect(u0, v0, u1 - u0, v1 - v0);
    ctx.setLineDash([]);
    ctx.font = 'bold 14px system-ui';
    ctx.fillStyle = hit ? '#fff' : colour;
    const mark = hasWearer() ? '← gazed' : '← picked';
    ctx.fillText(hit ? `${o.id} ${mark}` : `${o.id}`, u0 + 2, Math.max(14, v0 - 3));
  });
}

function drawWearer() {
  if (!state.summary) return;
  if (!hasWearer()) {
    const c = $('wearer');
    c.width = 640;
    c.height = 480;
    const ctx = c.getContext('2d');
    ctx.fillStyle = '#333';
    ctx.fillRect(0, 0, c.width, c.height);
    ctx.fillStyle = '#ddd';
    ctx.font = '20px system-ui';
    ctx.fillText(`${state.summary.log}: robot side only, no wearer's view.`, 20, 40);
    ctx.fillText('Click an object on the robot\'s view to pick it.', 20, 70);
    return;
  }
  state.wearerFrame ??= imageData(state.demo.glassesImage());
  const ctx = putData($('wearer'), state.wearerFrame);
  const a = state.answer;
  if (a && a.crop_box_px) {
    const [u0, v0, u1, v1] = a.crop_box_px;
    ctx.strokeStyle = '#fff';
    ctx.lineWidth = 2;
    ctx.strokeRect(u0, v0, u1 - u0, v1 - v0);
  }
  if (state.pointer) {
    const { x, y } = state.pointer;
    ctx.beginPath();
    ctx.arc(x, y, 9, 0, 2 * Math.PI);
    ctx.strokeStyle = '#ff0';
    ctx.lineWidth = 3;
    ctx.stroke();
  }
}

function drawDepth() {
  if (state.summary) putImage($('depth'), state.demo.depthImage());
}

function drawCrops() {
  const box = $('crops');
  box.textContent = '';
  if (!state.summary) return;
  const chosen = chosenId();
  state.demo.cropIds().forEach((id, i) => {
    const fig = document.createElement('figure');
    const c = document.createElement('canvas');
    putImage(c, state.demo.cropImage(i, state.masks));
    if (id === chosen) c.classList.add('chosen');
    const cap = document.createElement('figcaption');
    cap.textContent = `object ${id}`;
    fig.append(c, cap);
    box.append(fig);
  });
}

function describeObject(obj) {
  return ` at (${obj.center_m.map((c) => c.toFixed(3)).join(', ')}) m in ${state.summary.estimate.frame}, ` +
    `size ${obj.size_m.map((c) => (2 * c).toFixed(3)).join(' × ')} m, shape ε = (${obj.shape.map((e) => e.toFixed(2)).join(', ')}), ` +
    `yaw ${obj.yaw_deg.toFixed(0)}°, ${(100 * obj.visible).toFixed(0)} % visible`;
}

function describe(a) {
  const o = a.outcome;
  if (o.kind === 'no_objects') return 'The robot sees no object on the table.';
  const best = o.best;
  const obj = state.summary.objects.find((x) => x.id === best.id);
  const shape = obj ? describeObject(obj) : '';
  const head = o.unsure == null ? `Object ${best.id}` : `Unsure; best object ${best.id}`;
  return `${head}${shape}. ${describeAction(a)}; margin ${o.confidence.toFixed(2)}, distance ${best.distance.toFixed(3)}.`;
}

/** What the robot would do: pick, or ask between the best two (with the calibrated probability). */
function describeAction(a) {
  const p = a.probability == null ? '' : ` (p right ${a.probability.toFixed(2)})`;
  if (a.action.kind === 'pick') return `The robot picks object ${a.action.id}${p}`;
  if (a.action.kind === 'ask') return `The robot asks: object ${a.action.candidates.join(' or ')}?${p}`;
  return 'Nothing to pick';
}

function showAnswer(a, pixel) {
  state.answer = a;
  const el = $('answer');
  const chosen = chosenId();
  el.dataset.state = chosen == null ? 'unsure' : 'sure';
  el.dataset.object = chosen == null ? '' : String(chosen);
  el.dataset.ms = a.compute_ms.toFixed(1);
  let truth = '';
  const t = state.summary.truth;
  if (t) {
    const gazed = t.objects.findIndex(([, id]) => id === (chosen ?? a.outcome.best?.id));
    truth = gazed >= 0 ? ` That is ${t.objects[gazed][0]} in the ground truth.` : '';
  }
  if (state.summary.input === 'generated' && pixel) truth = ` ${wearerTruth(pixel, chosen ?? a.outcome.best?.id)}`;
  el.textContent = `${describe(a)} ${a.compute_ms.toFixed(1)} ms from trigger to answer (${a.embedder}).${truth}`;
  drawRobot();
  drawWearer();
  drawCrops();
}

function showReplay() {
  const r = state.summary.replay;
  const list = $('replay');
  list.textContent = '';
  if (!r.answers.length && !r.skipped.length) {
    list.innerHTML = hasWearer() ? '<li>No trigger fired on the recorded gaze.</li>' : '<li>No recorded gaze in this input.</li>';
  }
  for (const a of r.answers) {
    const li = document.createElement('li');
    const o = a.outcome;
    const what = o.kind === 'identified' ? (o.unsure == null ? `object ${o.best.id}` : `unsure (best ${o.best.id})`) : 'no objects';
    li.textContent = `trigger ${a.trigger.id} at (${a.trigger.x_px.toFixed(0)}, ${a.trigger.y_px.toFixed(0)}) px: ${what}, ` +
      `${describeAction(a).toLowerCase()}, ${a.compute_ms.toFixed(1)} ms`;
    li.dataset.object = o.kind === 'identified' && o.unsure == null ? String(o.best.id) : '';
    list.append(li);
  }
  for (const s of r.skipped) {
    const li = document.createElement('li');
    li.textContent = `trigger ${s.trigger.id}: no answer (${s.reason})`;
    list.append(li);
  }
  const g = r.gaze_offset;
  if (g && r.answers.length) {
    const li = document.createElement('li');
    li.className = 'offset';
    li.textContent = `wearer's gaze offset learned: ${g.offset_deg.map((d) => d.toFixed(1)).join(', ')}° (right, up) from ${g.picks} picks` +
      (g.picks === 0 ? ' (it is learned from sure picks with the glasses localised; the page answers by appearance)' : '');
    list.append(li);
  }
}

function pickAt(u, v) {
  const id = state.demo.pick(u, v);
  state.picked = id ?? null;
  const el = $('answer');
  const obj = state.summary.objects.find((x) => x.id === state.picked);
  el.dataset.state = obj ? 'picked' : 'none';
  el.dataset.object = obj ? String(obj.id) : '';
  el.textContent = obj ? `Picked object ${obj.id}${describeObject(obj)}.` : 'No object there.';
  const truth = generatedTruth(u, v, obj);
  if (truth) el.textContent += ` ${truth}`;
  drawRobot();
  drawCrops();
}

// What fusing the moving robot's views changed, in words ('' for one view).
function refined(r) {
  if (!r) return '';
  const span = ((r.stamps_ns[1] - r.stamps_ns[0]) * 1e-9).toFixed(1);
  const moved = r.moved_mm.filter((m) => m !== null);
  const mean = moved.length ? moved.reduce((a, b) => a + b, 0) / moved.length : 0;
  const t = r.truth
    ? ` Centre error against the truth (${r.truth.objects} objects): ${r.truth.first_view_mm.toFixed(1)} mm in the first view, ` +
      `${r.truth.fused_mm.toFixed(1)} mm fused.`
    : '';
  return ` Robot views fused: ${r.views} over ${span} s (the camera moved); object centres moved ${mean.toFixed(1)} mm ` +
    `on average from the first view's estimate.${t}`;
}

function showStatus() {
  const s = state.summary;
  const { estimate_ms: est, embed_ms: embed } = s.timings_ms;
  state.timings.load = { ...s.timings_ms };
  const truth = s.truth ? ` Ground truth: the wearer looked at ${s.truth.target_name}.` : '';
  const embedded = !hasWearer()
    ? 'robot side only'
    : s.replay_pending
      ? 'robot crops to embed once the network is loaded'
      : `robot crops embedded in ${embed.toFixed(0)} ms (${state.demo.embedder()})`;
  const warn = s.warnings.length ? ` ${s.warnings.join(' ')}` : '';
  $('status').textContent = `${s.log}: ${s.objects.length} objects; robot estimate ${est.toFixed(0)} ms, ` +
    `${embedded}.${refined(s.refinement)}${truth}${warn}`;
}

function showSummary() {
  const s = state.summary;
  // Page load to the first scene on screen (the frame it is painted in; the network's load and
  // the recorded gaze's replay come after).
  if (state.timings.first_scene_ms === undefined) {
    state.timings.first_scene_ms = null;
    requestAnimationFrame(() => { state.timings.first_scene_ms = performance.now() - t0; });
  }
  showStatus();
  state.picked = null;
  state.wearerFrame = null;
  $('robot').classList.toggle('pickable', !hasWearer());
  const f = $('frame');
  f.disabled = !hasWearer();
  f.max = String(Math.max(0, s.glasses_frames - 1));
  f.value = String(state.demo.frame());
  $('frame-no').textContent = f.value;
  state.answer = null;
  $('answer').dataset.state = 'none';
  $('answer').dataset.object = '';
  $('answer').textContent = hasWearer()
    ? 'Rest the pointer on an object in the wearer\'s view.'
    : 'Click an object on the robot\'s view.';
  drawRobot();
  drawDepth();
  drawWearer();
  drawCrops();
  showReplay();
}

// A frame painted: what was drawn is on screen before the next long wasm call.
const painted = () => new Promise((r) => requestAnimationFrame(() => setTimeout(r, 0)));

// The network, loaded once, after the first scene is drawn (its download ran beside the wasm's
// compile; tract's optimisation of it is the page's longest start-up step).
function attachNetwork() {
  state.network ??= (async () => {
    const [onnx, card] = await state.modelFetched;
    state.timings.startup.model_fetch_ms = state.modelFetchedMs;
    await painted();
    const t1 = performance.now();
    state.demo.setNetwork(new Uint8Array(onnx), card);
    state.timings.startup.model_load_ms = performance.now() - t1;
  })();
  return state.network;
}

// A deferred load finished: the robot view embedded and the log's recorded gaze replayed, after
// the scene is drawn (WebDemo.setDeferReplay).
async function replayRecorded() {
  if (!state.summary?.replay_pending) return;
  $('replay').innerHTML = hasWearer() ? '<li>Loading the network, then replaying the recorded gaze…</li>' : '';
  await painted();
  await attachNetwork();
  state.summary = JSON.parse(state.demo.replayRecorded());
  showStatus();
  showReplay();
}

async function loadBytes(bytes, name) {
  clearError();
  $('status').textContent = `Running the pipeline on ${name}…`;
  // Let the status paint before the (synchronous) wasm call.
  await new Promise((r) => setTimeout(r, 0));
  try {
    state.summary = JSON.parse(state.demo.load(bytes, name));
    state.input = { bytes, name };
    showSummary();
    await replayRecorded();
    return state.summary;
  } catch (e) {
    showError(e.message ?? e);
    return null;
  }
}

// The scene's layout, replayed by rapier3d in wasm, against the native generator's pose hash.
function checkLayout(entry) {
  const t = performance.now();
  try {
    const browser = layoutPoseHash(entry.spec, entry.seed, entry.index, entry.attempts);
    state.poseHash = { browser, native: entry.pose_hash, ms: performance.now() - t };
  } catch (e) {
    state.poseHash = { browser: null, native: entry.pose_hash, error: String(e.message ?? e) };
  }
  const p = state.poseHash;
  $('layout').textContent = p.browser === p.native
    ? `Layout replayed here by rapier3d in ${p.ms.toFixed(0)} ms: pose hash ${p.browser}, the same as the native generator's.`
    : `Layout replayed here: pose hash ${p.browser ?? p.error}, native ${p.native}: they differ.`;
}

// A sample scene's log (`fetched`: its response when already asked for).
async function loadScene(entry, fetched = null) {
  const r = await (fetched ?? fetch(`scenes/${entry.file}`));
  if (!r.ok) {
    showError(`scenes/${entry.file}: HTTP ${r.status}`);
    return null;
  }
  const s = await loadBytes(new Uint8Array(await r.arrayBuffer()), entry.file);
  checkLayout(entry);
  return s;
}

function toImage(ev) {
  const c = $('wearer');
  const r = c.getBoundingClientRect();
  return { x: ((ev.clientX - r.left) * c.width) / r.width, y: ((ev.clientY - r.top) * c.height) / r.height };
}

function wire(scenes) {
  const sel = $('scene');
  for (const s of scenes) {
    const o = document.createElement('option');
    o.value = String(s.seed);
    o.textContent = `seed ${s.seed} (${s.objects} objects)`;
    sel.append(o);
  }
  sel.addEventListener('change', () => {
    const entry = scenes.find((s) => String(s.seed) === sel.value);
    const url = new URL(location.href);
    url.searchParams.set('seed', sel.value);
    history.replaceState(null, '', url);
    if (entry) state.loading = loadScene(entry);
  });
  // Any 64-bit seed of the Generate panel's spec, laid out, rendered and sensed here (the
  // pre-rendered samples stay in the list).
  $('random').addEventListener('click', () => {
    state.loading = randomScene();
  });
  $('masks').addEventListener('click', () => {
    state.masks = !state.masks;
    $('masks').textContent = `Masks: ${state.masks ? 'on' : 'off'}`;
    $('masks').setAttribute('aria-pressed', String(state.masks));
    drawRobot();
    drawCrops();
  });
  $('embedder').addEventListener('click', () => {
    const next = state.demo.embedder() === 'onnx' ? 'colour-texture' : 'onnx';
    try {
      state.demo.setEmbedder(next);
      $('embedder').textContent = `Embedder: ${next}`;
      if (state.summary) {
        state.summary = JSON.parse(state.demo.summary());
        showSummary();
      }
    } catch (e) {
      showError(e.message ?? e);
    }
  });
  // Splitting stacks changes the robot's estimate: the loaded log or cloud is run again.
  $('stacks').addEventListener('click', async () => {
    const on = !state.demo.splitStacks();
    state.demo.setSplitStacks(on);
    $('stacks').textContent = `Stacks: ${on ? 'split' : 'merged'}`;
    $('stacks').setAttribute('aria-pressed', String(on));
    if (state.input?.generated) state.loading = loadGenerated(state.input.generated, state.input.wearer, state.input.name);
    else if (state.input) state.loading = loadBytes(state.input.bytes, state.input.name);
  });
  $('frame').addEventListener('input', (ev) => {
    try {
      state.demo.showFrame(Number(ev.target.value));
      state.wearerFrame = null;
      $('frame-no').textContent = ev.target.value;
      drawWearer();
    } catch (e) {
      showError(e.message ?? e);
    }
  });
  $('file').addEventListener('change', (ev) => {
    state.loading = loadFiles([...ev.target.files]);
  });
  document.addEventListener('dragover', (ev) => ev.preventDefault());
  document.addEventListener('drop', (ev) => {
    ev.preventDefault();
    if (ev.dataTransfer) state.loading = droppedFiles(ev.dataTransfer).then(loadFiles);
  });
  $('robot').addEventListener('click', (ev) => {
    if (!state.summary || hasWearer()) return;
    const c = $('robot');
    const r = c.getBoundingClientRect();
    try {
      pickAt(((ev.clientX - r.left) * c.width) / r.width, ((ev.clientY - r.top) * c.height) / r.height);
    } catch (e) {
      showError(e.message ?? e);
    }
  });
  const wearer = $('wearer');
  wearer.addEventListener('pointermove', (ev) => {
    state.pointer = toImage(ev);
  });
  wearer.addEventListener('pointerleave', () => {
    state.pointer = null;
    drawWearer();
  });
  wearer.addEventListener('click', (ev) => {
    if (!hasWearer()) return;
    const p = toImage(ev);
    try {
      showAnswer(JSON.parse(state.demo.gazeAt(p.x, p.y)), p);
    } catch (e) {
      showError(e.message ?? e);
    }
  });
  setInterval(() => {
    // Not before the robot view is embedded (a deferred load, the network still loading).
    if (!hasWearer() || !state.pointer || state.summary?.replay_pending) return;
    try {
      const a = state.demo.pointer(performance.now(), state.pointer.x, state.pointer.y);
      if (a) showAnswer(JSON.parse(a), state.pointer);
      else drawWearer();
    } catch (e) {
      // A gaze outside the frame, say: show it, keep sampling.
      showError(e.message ?? e);
    }
  }, 1000 / POINTER_HZ);
}

async function main() {
  // The model's download runs beside the wasm's compile; it is loaded after the first scene.
  state.modelFetched = Promise.all([
    fetch('models/siamese-mobilenetv2.onnx').then((r) => r.arrayBuffer()),
    fetch('models/siamese-mobilenetv2.json').then((r) => r.text()),
  ]).then((model) => {
    state.modelFetchedMs = performance.now() - t0;
    return model;
  });
  const index = fetch('scenes/index.json').then((r) => r.json());
  const params = new URL(location.href).searchParams;
  // The first sample's log downloads beside the wasm's compile too (none for ?gen=).
  const firstEntry = index.then((scenes) => scenes.find((s) => String(s.seed) === params.get('seed')) ?? scenes[0]);
  const firstLog = params.has('gen') ? null : firstEntry.then((e) => (e ? fetch(`scenes/${e.file}`) : null));
  await init();
  const tInit = performance.now();
  PALETTE = palette();
  const scenes = await index;
  state.demo = WebDemo.awaitingNetwork();
  state.timings.startup = { wasm_ms: tInit - t0 };
  state.scenes = scenes;
  wire(scenes);
  wireGenerator({ state, $, showError, clearError, showSummary, replayRecorded });
  wireDrops({ state, $, showError, clearError, loadBytes });
  const entry = await firstEntry;
  if (params.has('gen')) {
    $('gen-seed').value = params.get('gen');
    if (params.has('spec')) $('gen-spec').value = params.get('spec');
    refreshSpec();
    await generateHere();
  } else if (entry) {
    $('scene').value = String(entry.seed);
    await loadScene(entry, firstLog);
  }
  await attachNetwork();
  state.timings.first_scene_ready_ms = performance.now() - t0;
  $('timings').textContent = `Page load to first scene: ${(state.timings.first_scene_ms ?? 0).toFixed(0)} ms ` +
    `(the network loaded and its recorded gaze replayed by ${state.timings.first_scene_ready_ms.toFixed(0)} ms).`;
  state.ready = true;
}

main().catch((e) => showError(`the demo did not start: ${e.message ?? e}`));
