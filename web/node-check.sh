#!/usr/bin/env bash
# Build gazepick-web for wasm32 (profile web-release, as the page gets it; +simd128 from
# .cargo/config.toml), bind it for node, and
# check the committed model's embeddings there against the golden outputs (prints the latency).
# Needs wasm-bindgen-cli at the version pinned in Cargo.toml (0.2.130) and node >= 18.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build -p gazepick-web --profile web-release --target wasm32-unknown-unknown
wasm-bindgen --target nodejs --out-dir target/wasm-node target/wasm32-unknown-unknown/web-release/gazepick_web.wasm
node web/tests/node_embedder.mjs
