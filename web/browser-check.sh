#!/usr/bin/env bash
# The browser demo end to end in headless Chromium: build www/ (scripts/build-web.sh, two scenes),
# a stacked.toml log for the Stacks button, install playwright-core from web/package-lock.json,
# run web/tests/browser_demo.mjs.
# Needs Debian's chromium (/usr/bin/chromium or $CHROMIUM), node >= 18 and wasm-bindgen-cli.
set -euo pipefail
cd "$(dirname "$0")/.."
SCENE_SEEDS="11 12" bash scripts/build-web.sh
(cd web && npm ci --no-audit --no-fund --silent)
# A stacked.toml log for the Stacks button (seed 4242, as tests/page.rs uses).
stacked=target/www-scenes/stacked-4242
if [ ! -f "$stacked/scene_00000.mcap" ]; then
  rm -rf "$stacked"
  ./target/release/gazepick generate --spec scenes/stacked.toml --seed 4242 --count 1 --wearer --frame-step 3 --out "$stacked"
fi
SEED=11 DROP_SEED=12 STACK_LOG="$stacked/scene_00000.mcap" node web/tests/browser_demo.mjs
