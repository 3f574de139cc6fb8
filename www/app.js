// gazepick browser demo: the page around `WebDemo` (web/src/lib.rs). All computing is in wasm;
// this file draws, feeds the pointer to the dwell trigger and reports errors. `window.gazepick`
// exposes the state for the end-to-end test (web/tests/browser_demo.mjs).
import init, { WebDemo } from './pkg/gazepick_web.js';

const t0 = performance.now();
const $ = (id) => document.getElementById(id);
const PALETTE = ['#e6194b', '#3cb44b', '#ffe119', '#0082c8', '#f58230', '#911eb4', '#46f0f0', '#f032e6'];
// The pointer is sampled like a gaze stream, at a fixed rate, so a resting pointer keeps the
// fixation going (pointermove alone fires only on motion).
const POINTER_HZ = 60;

const state = {
  demo: null,
  summary: null,
  masks: true,
  answer: null,
  pointer: null,
  error: null,
  ready: false,
  loading: null,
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

function putImage(canvas, img) {
  canvas.width = img.width;
  canvas.height = img.height;
  const ctx = canvas.getContext('2d');
  ctx.putImageData(new ImageData(new Uint8ClampedArray(img.data), img.width, img.height), 0, 0);
  return ctx;
}

function chosenId() {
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
    ctx.fillText(hit ? `${o.id} ← gazed` : `${o.id}`, u0 + 2, Math.max(14, v0 - 3));
  });
}

function drawWearer() {
  if (!state.summary) return;
  const ctx = putImage($('wearer'), state.demo.glassesImage());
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

function describe(a) {
  const o = a.outcome;
  if (o.kind === 'no_objects') return 'The robot sees no object on the table.';
  const best = o.best;
  const obj = state.summary.objects.find((x) => x.id === best.id);
  const shape = obj
    ? ` at (${obj.center_m.map((c) => c.toFixed(3)).join(', ')}) m in ${state.summary.estimate.frame}, ` +
      `size ${obj.size_m.map((c) => (2 * c).toFixed(3)).join(' × ')} m, yaw ${obj.yaw_deg.toFixed(0)}°`
    : '';
  const head = o.unsure == null ? `Object ${best.id}` : `Unsure; best object ${best.id}`;
  return `${head}${shape}. Confidence ${o.confidence.toFixed(2)}, distance ${best.distance.toFixed(3)}.`;
}

function showAnswer(a) {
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
    list.innerHTML = '<li>No trigger fired on the recorded gaze.</li>';
  }
  for (const a of r.answers) {
    const li = document.createElement('li');
    const o = a.outcome;
    const what = o.kind === 'identified' ? (o.unsure == null ? `object ${o.best.id}` : `unsure (best ${o.best.id})`) : 'no objects';
    li.textContent = `trigger ${a.trigger.id} at (${a.trigger.x_px.toFixed(0)}, ${a.trigger.y_px.toFixed(0)}) px: ${what}, ` +
      `confidence ${o.confidence?.toFixed(2) ?? '-'}, ${a.compute_ms.toFixed(1)} ms`;
    li.dataset.object = o.kind === 'identified' && o.unsure == null ? String(o.best.id) : '';
    list.append(li);
  }
  for (const s of r.skipped) {
    const li = document.createElement('li');
    li.textContent = `trigger ${s.trigger.id}: no answer (${s.reason})`;
    list.append(li);
  }
}

function showSummary() {
  const s = state.summary;
  const [read, est, embed, replay] = s.timings_ms;
  state.timings.load = { read_ms: read, estimate_ms: est, embed_ms: embed, replay_ms: replay };
  const truth = s.truth ? ` Ground truth: the wearer looked at ${s.truth.target_name}.` : '';
  $('status').textContent = `${s.log}: ${s.objects.length} objects; robot estimate ${est.toFixed(0)} ms, ` +
    `robot crops embedded in ${embed.toFixed(0)} ms (${state.demo.embedder()}).${truth}`;
  const f = $('frame');
  f.max = String(s.glasses_frames - 1);
  f.value = String(state.demo.frame());
  $('frame-no').textContent = f.value;
  state.answer = null;
  $('answer').dataset.state = 'none';
  $('answer').dataset.object = '';
  $('answer').textContent = 'Rest the pointer on an object in the wearer\'s view.';
  drawRobot();
  drawDepth();
  drawWearer();
  drawCrops();
  showReplay();
}

async function loadBytes(bytes, name) {
  clearError();
  $('status').textContent = `Running the pipeline on ${name}…`;
  // Let the status paint before the (synchronous) wasm call.
  await new Promise((r) => setTimeout(r, 0));
  try {
    state.summary = JSON.parse(state.demo.load(bytes, name));
    showSummary();
    return state.summary;
  } catch (e) {
    showError(e.message ?? e);
    return null;
  }
}

async function loadFile(file) {
  const bytes = new Uint8Array(await file.arrayBuffer());
  const head = new TextDecoder().decode(bytes.slice(0, 64));
  if (/^# \.PCD|^VERSION/m.test(head)) {
    showError(`${file.name}: a PCD point cloud. The browser demo runs whole logs (robot RGB-D + glasses video + gaze) ` +
      'from MCAP; estimate a PCD with the CLI: gazepick estimate FILE.pcd');
    return null;
  }
  return loadBytes(bytes, file.name);
}

async function loadScene(entry) {
  const r = await fetch(`scenes/${entry.file}`);
  if (!r.ok) {
    showError(`scenes/${entry.file}: HTTP ${r.status}`);
    return null;
  }
  return loadBytes(new Uint8Array(await r.arrayBuffer()), entry.file);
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
  $('masks').addEventListener('click', () => {
    state.masks = !state.masks;
    $('masks').textContent = `Masks: ${state.masks ? 'on' : 'off'}`;
    $('masks').setAttribute('aria-pressed', String(state.masks));
    drawRobot();
    drawCrops();
  });
  $('embedder').addEventListener('click', () => {
    const next = state.demo.embedder() === 'network' ? 'baseline' : 'network';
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
  $('frame').addEventListener('input', (ev) => {
    try {
      state.demo.showFrame(Number(ev.target.value));
      $('frame-no').textContent = ev.target.value;
      drawWearer();
    } catch (e) {
      showError(e.message ?? e);
    }
  });
  $('file').addEventListener('change', (ev) => {
    if (ev.target.files[0]) state.loading = loadFile(ev.target.files[0]);
  });
  document.addEventListener('dragover', (ev) => ev.preventDefault());
  document.addEventListener('drop', (ev) => {
    ev.preventDefault();
    const f = ev.dataTransfer?.files?.[0];
    if (f) state.loading = loadFile(f);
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
    if (!state.summary) return;
    const p = toImage(ev);
    try {
      showAnswer(JSON.parse(state.demo.gazeAt(p.x, p.y)));
    } catch (e) {
      showError(e.message ?? e);
    }
  });
  setInterval(() => {
    if (!state.summary || !state.pointer) return;
    try {
      const a = state.demo.pointer(performance.now(), state.pointer.x, state.pointer.y);
      if (a) showAnswer(JSON.parse(a));
      else drawWearer();
    } catch (e) {
      // A gaze outside the frame, say: show it, keep sampling.
      showError(e.message ?? e);
    }
  }, 1000 / POINTER_HZ);
}

async function main() {
  await init();
  const [onnx, card, scenes] = await Promise.all([
    fetch('models/siamese-mobilenetv2.onnx').then((r) => r.arrayBuffer()),
    fetch('models/siamese-mobilenetv2.json').then((r) => r.text()),
    fetch('scenes/index.json').then((r) => r.json()),
  ]);
  state.demo = new WebDemo(new Uint8Array(onnx), card);
  state.scenes = scenes;
  wire(scenes);
  const seed = new URL(location.href).searchParams.get('seed');
  const entry = scenes.find((s) => String(s.seed) === seed) ?? scenes[0];
  if (entry) {
    $('scene').value = String(entry.seed);
    await loadScene(entry);
  }
  state.timings.first_scene_ms = performance.now() - t0;
  $('timings').textContent = `Page load to first scene: ${state.timings.first_scene_ms.toFixed(0)} ms.`;
  state.ready = true;
}

main().catch((e) => showError(`the demo did not start: ${e.message ?? e}`));
