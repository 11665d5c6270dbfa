#!/usr/bin/env bash
# Regenerates the README's pictures from the seed demo: docs/img/demo-swarm.gif and
# docs/img/demo-metrics.png (small on purpose: 480x360 at 5 fps, fixed camera).
set -euo pipefail
cd "$(dirname "$0")/.."
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
cargo run --release --locked -q -- demo --out "$out/demo" >/dev/null
cargo run --release --locked -q -- render "$out/demo" --size 480x360 --fps 5
mkdir -p docs/img
cp "$out/demo/swarm.gif" docs/img/demo-swarm.gif
cp "$out/demo/metrics.png" docs/img/demo-metrics.png
ls -l docs/img
