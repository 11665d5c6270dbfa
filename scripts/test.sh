#!/usr/bin/env bash
# The project's test command: everything CI checks beyond formatting and lints.
# Later issues extend it with the peers their tests need (installed here, never assumed).
set -euo pipefail
cd "$(dirname "$0")/.."

echo "== cargo test (workspace, unit + integration + doc tests)"
cargo test --workspace --locked

echo "== end-to-end: the README's main command"
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
cargo run --release --locked -q -- plan examples/seed-demo.toml --out "$out/seed-demo" >/dev/null
test -s "$out/seed-demo/trajectories.csv"
test -s "$out/seed-demo/plan.json"
echo "main command: ok"
