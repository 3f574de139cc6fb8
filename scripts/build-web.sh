#!/usr/bin/env bash
# Build the browser demo into www/: the wasm (profile web-release, +simd128), its JS bindings
# (wasm-bindgen-cli at the version pinned in Cargo.toml), the committed model, pre-generated
# sample scenes (MCAP logs from `gazepick generate --wearer`, with the wearer's whole video; the
# page generates others itself) and precompressed copies of the large files. Serve www/ with
# scripts/serve-web.py (the .br / .gz copies with Content-Encoding), or any static server, e.g.
#   python3 -m http.server -d www 8000   (then open http://127.0.0.1:8000/)
# Env: SCENE_SEEDS (default "11 12 13"), FRAME_STEP (default 3).
set -euo pipefail
cd "$(dirname "$0")/.."
SCENE_SEEDS=${SCENE_SEEDS:-"11 12 13"}
FRAME_STEP=${FRAME_STEP:-3}
want=$(grep -o 'wasm-bindgen = "=[0-9.]*"' Cargo.toml | grep -o '[0-9][0-9.]*')
if ! wasm-bindgen --version 2>/dev/null | grep -q "$want"; then
  echo "wasm-bindgen-cli $want is needed: cargo install wasm-bindgen-cli --version $want --no-default-features" >&2
  exit 1
fi
cargo build -p gazepick-web --profile web-release --target wasm32-unknown-unknown
rm -rf www/pkg
wasm-bindgen --target web --no-typescript --out-dir www/pkg target/wasm32-unknown-unknown/web-release/gazepick_web.wasm
mkdir -p www/models www/scenes
cp models/siamese-mobilenetv2.onnx models/siamese-mobilenetv2.json www/models/
cargo build --release -q
for seed in $SCENE_SEEDS; do
  out=target/www-scenes/$seed
  if [ ! -f "$out/scene_00000.mcap" ]; then
    rm -rf "$out"
    ./target/release/gazepick generate --wearer --seed "$seed" --count 1 --frame-step "$FRAME_STEP" --out "$out"
  fi
  cp "$out/scene_00000.mcap" "www/scenes/scene_$seed.mcap"
done
# The page's scene list (seeds as given: the generator's own 64-bit scene seeds do not fit a JS number).
node -e '
  const fs = require("fs");
  const list = process.argv.slice(1).map((seed) => {
    const s = JSON.parse(fs.readFileSync(`target/www-scenes/${seed}/index.json`, "utf8")).scenes[0];
    return { seed: Number(seed), file: `scene_${seed}.mcap`, objects: s.objects.length,
      target: s.trial ? s.trial.target_name : null, pose_hash: s.pose_hash, attempts: s.attempts,
      spec: "default", index: 0 };
  });
  fs.writeFileSync("www/scenes/index.json", JSON.stringify(list, null, 1) + "\n");
' $SCENE_SEEDS
# Precompressed copies beside the wasm, its bindings and the model (X.br, X.gz), for a static
# server that serves them with Content-Encoding (scripts/serve-web.py does). BROTLI_QUALITY
# (default 9; 11 is ~13 % smaller and ~5x slower).
node -e '
  const fs = require("fs"), zlib = require("zlib");
  const q = Number(process.env.BROTLI_QUALITY ?? 9);
  for (const f of process.argv.slice(1)) {
    const raw = fs.readFileSync(f);
    const br = zlib.brotliCompressSync(raw, { params: { [zlib.constants.BROTLI_PARAM_QUALITY]: q,
      [zlib.constants.BROTLI_PARAM_SIZE_HINT]: raw.length } });
    fs.writeFileSync(`${f}.br`, br);
    fs.writeFileSync(`${f}.gz`, zlib.gzipSync(raw, { level: 9 }));
    console.log(`  ${f}: ${raw.length} bytes, brotli ${br.length}, gzip ${fs.statSync(`${f}.gz`).size}`);
  }
' www/pkg/gazepick_web_bg.wasm www/pkg/gazepick_web.js www/models/siamese-mobilenetv2.onnx
ls -la www/pkg www/scenes | sed 's/^/  /'
