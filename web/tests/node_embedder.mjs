// The committed Siamese model in wasm32 (tract, +simd128) under node: its embeddings of the golden
// crops must match the golden outputs (models/README.md) to 1e-4, and the time to embed one glasses crop is printed.
// Run by web/node-check.sh (which builds the package first).
import { createRequire } from "node:module";
import { readFileSync } from "node:fs";
import { join } from "node:path";

const root = new URL("../..", import.meta.url).pathname;
const require = createRequire(import.meta.url);
const pkg = process.argv[2] ?? join(root, "target/wasm-node/gazepick_web.js");
const { WebEmbedder } = require(pkg);

const stem = join(root, "models/siamese-mobilenetv2");
const golden = JSON.parse(readFileSync(`${stem}-golden/golden.json`, "utf8"));
// A copy: node pools small files' Buffers, so `.buffer` may start elsewhere.
const f32 = (path) => new Float32Array(Uint8Array.from(readFileSync(path)).buffer);
const out = f32(`${stem}-golden/output.f32`);
const embedder = new WebEmbedder(readFileSync(`${stem}.onnx`), readFileSync(`${stem}.json`, "utf8"));
if (embedder.dim() !== golden.dim) throw new Error(`dim ${embedder.dim()} vs golden ${golden.dim}`);

let worst = 0;
const pngs = golden.crops.map((c) => readFileSync(`${stem}-golden/${c}`));
pngs.forEach((png, k) => {
  const e = embedder.embedPng(png);
  for (let i = 0; i < golden.dim; i++) worst = Math.max(worst, Math.abs(e[i] - out[k * golden.dim + i]));
});
if (!(worst <= 1e-4)) {
  console.error(`wasm embeddings differ from the golden outputs by ${worst}`);
  process.exit(1);
}

// Latency: one glasses crop (PNG decode + preprocessing + network), median of 20 after 3 warm-ups.
const glasses = pngs[golden.crops.findIndex((c) => c.includes("glasses"))];
const times = [];
for (let i = 0; i < 23; i++) {
  const t0 = performance.now();
  embedder.embedPng(glasses);
  if (i >= 3) times.push(performance.now() - t0);
}
times.sort((a, b) => a - b);
console.log(JSON.stringify({ node: process.version, max_abs_diff: worst, embed_one_glasses_crop_ms: times[10] }));
