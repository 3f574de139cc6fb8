// The page's drops and the Open button: a log, bag or PCD goes to the demo (`loadBytes`); a
// glasses recording (several files, or one of a recording's names) is read on its own and drawn
// as its gaze trace and the core's dwell triggers. Wired by app.js (`wireDrops`).

// The page: { state, $, showError, clearError, loadBytes }.
let page = null;

export function wireDrops(p) {
  page = p;
}

// A glasses recording comes as many files (Neon's native folder, or a Pupil Cloud export).
const RECORDING_FILE = /^(gaze.*\.(raw|time|csv)|.*\.dtype|calibration\.bin|info\.json|world_timestamps\.csv|fixations\.csv|blinks\.csv|scene_camera\.json)$/;

function drawRecording() {
  const { state, $ } = page;
  const r = state.recording;
  const c = $('rec-canvas');
  const [w, h] = r.camera_px;
  c.width = w;
  c.height = h;
  const ctx = c.getContext('2d');
  ctx.fillStyle = '#222';
  ctx.fillRect(0, 0, w, h);
  ctx.strokeStyle = '#7ab';
  ctx.lineWidth = 3;
  ctx.beginPath();
  r.trace.forEach(([, x, y], i) => (i ? ctx.lineTo(x, y) : ctx.moveTo(x, y)));
  ctx.stroke();
  ctx.font = 'bold 28px system-ui';
  r.triggers.forEach((t, i) => {
    ctx.beginPath();
    ctx.arc(t.x_px, t.y_px, 22, 0, 2 * Math.PI);
    ctx.strokeStyle = '#ff0';
    ctx.lineWidth = 4;
    ctx.stroke();
    ctx.fillStyle = '#ff0';
    ctx.fillText(String(i + 1), t.x_px + 26, t.y_px - 10);
  });
}

async function loadRecording(files) {
  const { state, $ } = page;
  page.clearError();
  const names = files.map((f) => f.name);
  const blobs = await Promise.all(files.map(async (f) => new Uint8Array(await f.arrayBuffer())));
  const data = new Uint8Array(blobs.reduce((n, b) => n + b.length, 0));
  let at = 0;
  for (const b of blobs) {
    data.set(b, at);
    at += b.length;
  }
  const t = performance.now();
  try {
    state.recording = JSON.parse(state.demo.recording(names, blobs.map((b) => b.length), data));
  } catch (e) {
    page.showError(e.message ?? e);
    return null;
  }
  state.timings.recording_ms = performance.now() - t;
  const r = state.recording;
  const fx = r.fixations
    ? ` The core's fixations against the device's: ${r.fixations.matched} of ${r.fixations.reference} matched, F1 ${r.fixations.f1.toFixed(2)}.`
    : '';
  $('rec').hidden = false;
  $('rec-text').textContent = `${r.source}: ${r.samples} gaze samples over ${r.duration_s.toFixed(1)} s ` +
    `(${(100 * r.valid_share).toFixed(0)} % valid), scene camera ${r.camera_px.join('×')} px; the dwell trigger fires ` +
    `${r.triggers.length} times (yellow).${fx} Read in ${state.timings.recording_ms.toFixed(0)} ms. No robot side: the loaded log stays.`;
  drawRecording();
  return r;
}

export async function loadFiles(files) {
  if (!files.length) return null;
  if (files.length > 1 || RECORDING_FILE.test(files[0].name)) return loadRecording(files);
  const bytes = new Uint8Array(await files[0].arrayBuffer());
  return page.loadBytes(bytes, files[0].name);
}

// Files of a drop, folders walked (a Neon recording is dropped as its folder).
export async function droppedFiles(dt) {
  const entries = [...(dt.items ?? [])].map((i) => i.webkitGetAsEntry?.()).filter(Boolean);
  if (!entries.length) return [...(dt.files ?? [])];
  const out = [];
  const walk = async (e) => {
    if (e.isFile) out.push(await new Promise((ok, bad) => e.file(ok, bad)));
    else if (e.isDirectory) {
      const reader = e.createReader();
      for (;;) {
        const batch = await new Promise((ok, bad) => reader.readEntries(ok, bad));
        if (!batch.length) break;
        for (const b of batch) await walk(b);
      }
    }
  };
  for (const e of entries) await walk(e);
  return out;
}
