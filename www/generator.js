// The page's scene generator (www/index.html's "Generate here" panel): scenes laid out,
// rendered and sensed in wasm (`WebWorld`), handed to the demo like a dropped log. app.js wires
// it with the page's state and helpers (`wireGenerator`); this module keeps nothing else.
import { WebWorld, specText } from './pkg/gazepick_web.js';

// The page: { state, $, showError, clearError, showSummary, replayRecorded }.
let page = null;
const $ = (id) => page.$(id);

// Scenes generated in the page: the spec panel's TOML (the parser `gazepick generate` uses), laid
// out by rapier3d, rendered by the sim's wgpu renderer (WebGPU, or WebGL2 where the browser has
// no WebGPU adapter), through the same sensor model, then the robot side, all in wasm.
function panelOverrides() {
  const num = (id) => ($(id).value.trim() === '' ? null : Number($(id).value));
  const o = {};
  if (num('gen-count') !== null) o['objects.count'] = num('gen-count');
  if (num('gen-occluded') !== null) o['objects.min_occluded'] = num('gen-occluded');
  if ($('gen-table').value) o['table.textures'] = [$('gen-table').value];
  if ($('gen-light').value) o['lighting.intensity'] = [Number($('gen-light').value), Number($('gen-light').value)];
  return o;
}

export function refreshSpec() {
  try {
    $('gen-toml').value = specText($('gen-spec').value, JSON.stringify(panelOverrides()));
  } catch (e) {
    page.showError(e.message ?? e);
  }
}

// Whether estimated object `id` is `truth` (its centre within 5 cm of the true one), counted in
// the generated scene's running score; the sentence saying so.
function scored(truth, id) {
  const g = page.state.generated;
  const obj = page.state.summary.objects.find((o) => o.id === id);
  const right = !!obj && Math.hypot(...obj.center_m.map((c, i) => c - truth.center_m[i])) < 0.05;
  g.score.picks += 1;
  g.score.right += right ? 1 : 0;
  return `Truth: ${truth.name}: ${right ? 'right' : 'wrong'} (${g.score.right} of ${g.score.picks} right).`;
}

// The true object under the wearer's gaze pixel of a generated scene, scored against the answer.
export function wearerTruth(pixel, id) {
  const g = page.state.generated;
  if (!g?.wearer) return '';
  g.wearerIds ??= g.wearer.ids();
  const [w, h] = g.wearerSummary.size_px;
  const [u, v] = [Math.round(pixel.x), Math.round(pixel.y)];
  const k = u >= 0 && v >= 0 && u < w && v < h ? g.wearerIds[v * w + u] : 0;
  const truth = g.summary.objects.find((o) => o.id === k);
  return truth ? scored(truth, id) : '(Truth: no object under the gaze.)';
}

// The true object under robot pixel (u, v) of a generated scene, and whether the pick `obj` is it
// (its estimated centre within 5 cm of the true one); '' for other inputs. Keeps a running score.
export function generatedTruth(u, v, obj) {
  const g = page.state.generated;
  if (!g || page.state.summary?.input !== 'generated') return '';
  g.ids ??= g.scene.ids();
  const [w] = g.summary.size_px;
  const id = g.ids[Math.round(v) * w + Math.round(u)];
  const truth = g.summary.objects.find((o) => o.id === id);
  if (!truth) return '(Truth: no object there.)';
  return scored(truth, obj?.id);
}

// The scene list says a generated scene is shown (not the sample it showed before).
function showInSceneList(name) {
  const sel = page.$('scene');
  let o = sel.querySelector('option[value="generated"]');
  if (!o) {
    o = new Option('', 'generated');
    sel.prepend(o);
  }
  o.textContent = name.includes('generated here') ? name : `${name} (generated here)`;
  sel.value = 'generated';
}

export async function loadGenerated(scene, wearer, name) {
  page.clearError();
  await new Promise((r) => setTimeout(r, 0));
  try {
    const t = performance.now();
    const json = wearer ? page.state.demo.loadGeneratedWithWearer(scene, wearer, name) : page.state.demo.loadGenerated(scene, name);
    page.state.summary = JSON.parse(json);
    page.state.input = { generated: scene, wearer, name };
    showInSceneList(name);
    page.showSummary();
    await page.replayRecorded();
    return performance.now() - t;
  } catch (e) {
    page.showError(e.message ?? e);
    return null;
  }
}

export async function generateHere() {
  page.clearError();
  const seed = $('gen-seed').value.trim();
  $('status').textContent = `Generating seed ${seed} here…`;
  await new Promise((r) => setTimeout(r, 0));
  let scene = null;
  try {
    const t0 = performance.now();
    page.state.world ??= await WebWorld.create();
    const t1 = performance.now();
    scene = await page.state.world.generate($('gen-toml').value, seed, 0);
    const t2 = performance.now();
    const summary = JSON.parse(scene.summary());
    const { wearer, ms: wearerMs, note } = await renderWearer(scene);
    const robotMs = await loadGenerated(scene, wearer, `${summary.spec} seed ${seed} (generated here)`);
    if (robotMs === null) {
      scene.free();
      wearer?.free();
      return null;
    }
    if (page.state.generated) {
      page.state.generated.scene.free();
      page.state.generated.wearer?.free();
    }
    const timings = { world_ms: t1 - t0, generate_ms: t2 - t1, wearer_ms: wearerMs, robot_side_ms: robotMs };
    page.state.generated = { scene, summary, seed, timings, score: { picks: 0, right: 0 }, wearer,
      wearerSummary: wearer && JSON.parse(wearer.summary()) };
    const url = new URL(location.href);
    url.searchParams.set('gen', seed);
    url.searchParams.set('spec', $('gen-spec').value);
    url.searchParams.delete('seed');
    history.replaceState(null, '', url);
    $('layout').textContent = `Generated here on ${summary.adapter}: layout, render and sensor model ` +
      `${timings.generate_ms.toFixed(0)} ms, robot side ${robotMs.toFixed(0)} ms (renderer set up in ` +
      `${timings.world_ms.toFixed(0)} ms); pose hash ${summary.pose_hash}. ${note}`;
    return summary;
  } catch (e) {
    if (scene) scene.free();
    page.showError(e.message ?? e);
    return null;
  }
}

// The wearer's view of a generated scene at the panel's standing point (the spec's draw when the
// slider is unset); a scene whose wearer cannot be placed is kept with its robot side only.
async function renderWearer(scene) {
  const t = performance.now();
  const az = $('gen-azimuth').dataset.set === 'yes' ? Number($('gen-azimuth').value) : undefined;
  try {
    const wearer = await page.state.world.wearerView(scene, $('gen-toml').value, az, undefined);
    const ms = performance.now() - t;
    const w = JSON.parse(wearer.summary());
    return { wearer, ms, note: `Wearer's view (${w.size_px[0]}x${w.size_px[1]}, from ${w.azimuth_deg.toFixed(0)} deg round the table, looking at ${w.target_name}) rendered in ${ms.toFixed(0)} ms.` };
  } catch (e) {
    return { wearer: null, ms: performance.now() - t, note: `No wearer's view: ${e.message ?? e}` };
  }
}

// The wearer moved (the slider): the same scene, its wearer's view rendered again.
async function moveWearer() {
  const g = page.state.generated;
  $('gen-azimuth').dataset.set = 'yes';
  $('gen-azimuth-deg').textContent = `${$('gen-azimuth').value} deg`;
  if (!g) return null;
  const { wearer, ms, note } = await renderWearer(g.scene);
  if (!wearer) {
    page.showError(note);
    return null;
  }
  const robotMs = await loadGenerated(g.scene, wearer, page.state.input.name);
  if (robotMs === null) {
    wearer.free();
    return null;
  }
  g.wearer?.free();
  Object.assign(g, { wearer, wearerIds: null, wearerSummary: JSON.parse(wearer.summary()) });
  g.timings = { ...g.timings, wearer_ms: ms, robot_side_ms: robotMs };
  $('layout').textContent = note;
  return g.wearerSummary;
}

// Slider moves while a frame renders: the last one wins (one render in flight, one more after it).
let wearerMove = null;
function requestWearerMove() {
  if (wearerMove) {
    wearerMove.again = true;
    return wearerMove.promise;
  }
  const job = { again: false };
  job.promise = (async () => {
    let r = null;
    do {
      job.again = false;
      r = await moveWearer();
    } while (job.again);
    wearerMove = null;
    return r;
  })();
  wearerMove = job;
  return job.promise;
}

// A random 64-bit seed of the panel's spec, generated here ("New random scene", "Random seed").
export function randomScene() {
  const words = crypto.getRandomValues(new Uint32Array(2));
  $('gen-seed').value = String((BigInt(words[0]) << 32n) | BigInt(words[1]));
  return generateHere();
}

export function wireGenerator(p) {
  page = p;
  $('gen-azimuth').addEventListener('change', () => {
    page.state.loading = requestWearerMove();
  });
  for (const id of ['gen-spec', 'gen-count', 'gen-occluded', 'gen-table', 'gen-light']) {
    $(id).addEventListener('change', refreshSpec);
    $(id).addEventListener('input', refreshSpec);
  }
  $('generate').addEventListener('click', () => {
    page.state.loading = generateHere();
  });
  $('gen-random').addEventListener('click', () => {
    page.state.loading = randomScene();
  });
  refreshSpec();
}

