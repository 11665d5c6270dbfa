#!/usr/bin/env bash
# The project's test command: everything CI checks beyond formatting and lints.
# Later issues extend it with the peers their tests need (installed here, never assumed).
set -euo pipefail
cd "$(dirname "$0")/.."

log=$(mktemp)
out=$(mktemp -d)
trap 'rm -rf "$out" "$log" "$log.browser"' EXIT

echo "== cargo test (workspace, unit + integration + doc tests)"
cargo test --workspace --locked 2>&1 | tee "$log"

echo "== the core without the adapters (features viz, mavlink, ros2 off)"
# Type-checked, not built: other features give the shared dependencies other fingerprints, so a
# build here recompiled half the tree (5 minutes of a clean CI run) to run tests whose code is
# the same with the adapters on. What can break without them is what `cfg` leaves out.
cargo check -p aeroswarm --no-default-features --locked 2>&1 | tail -1
cargo check -p aeroswarm-vehicles --no-default-features --tests --locked 2>&1 | tail -1

echo "== Python: the aeroswarm package built with maturin, pytest with Gymnasium's and PettingZoo's checkers"
scripts/python-test.sh 2>&1 | tee -a "$log.browser"

echo "== end-to-end: the README's main command"
cargo run --release --locked -q -- demo --out "$out/demo" >/dev/null
for f in trajectories.csv plan.json certificate.json states.csv metrics.csv report.json; do
  test -s "$out/demo/$f"
done
echo "main command: ok"

echo "== pictures of the demo (render, view)"
cargo run --release --locked -q -- render "$out/demo" --svg >/dev/null
cargo run --release --locked -q -- view "$out/demo" >/dev/null
for f in swarm.gif metrics.png metrics.svg viewer.html; do
  test -s "$out/demo/$f"
done
echo "pictures: ok"

echo "== the viewer in headless Chromium (Playwright)"
scripts/browser-test.sh "$out" 2>&1 | tee -a "$log.browser"

echo "== MAVLink: aeroswarm fly against a fake pymavlink fleet (loopback)"
scripts/mavlink-test.sh "$out" 2>&1 | tee -a "$log.browser"

echo "== ROS 2: the nodes over DDS, against Cyclone DDS (isolated network namespace)"
scripts/ros2-test.sh 2>&1 | tee -a "$log.browser"

# One closing line over every test binary (cargo prints one per binary).
passed=$(grep -Eo 'test result: [a-zA-Z]+\. [0-9]+ passed' "$log" | grep -Eo '[0-9]+ passed' | awk '{s+=$1} END {print s+0}')
failed=$(grep -Eo '[0-9]+ failed;' "$log" | awk '{s+=$1} END {print s+0}')
browser=$(grep -E '^viewer' "$log.browser" | grep -Eo '[0-9]+ checks passed' | awk '{s+=$1} END {print s+0}')
mav=$(grep -E '^mavlink' "$log.browser" | grep -Eo '[0-9]+ checks passed' | awk '{s+=$1} END {print s+0}')
ros=$(grep -E '^ros2 total:' "$log.browser" | grep -Eo '[0-9]+ checks passed' | awk '{s+=$1} END {print s+0}')
py=$(grep -E '^python:' "$log.browser" | grep -Eo '[0-9]+ passed' | awk '{s+=$1} END {print s+0}')
echo "tests: $passed passed, $failed failed; Python tests: $py passed; viewer browser checks: $browser passed; MAVLink checks: $mav passed; ROS 2 checks: $ros passed"
