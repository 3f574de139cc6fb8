#!/usr/bin/env bash
# The browser demo end to end in headless Chromium: build www/ (scripts/build-web.sh, two scenes),
# install playwright-core from web/package-lock.json, run web/tests/browser_demo.mjs.
# Needs Debian's chromium (/usr/bin/chromium or $CHROMIUM), node >= 18 and wasm-bindgen-cli.
set -euo pipefail
cd "$(dirname "$0")/.."
SCENE_SEEDS="11 12" bash scripts/build-web.sh
(cd web && npm ci --no-audit --no-fund --silent)
SEED=11 DROP_SEED=12 node web/tests/browser_demo.mjs
