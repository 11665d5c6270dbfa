#!/usr/bin/env bash
# The viewer in a real browser: headless Debian Chromium driven by Playwright (Python), both
# installed here when missing. Usage: scripts/browser-test.sh WORKDIR
# Screenshots go to target/test-artifacts/viewer/. The page is opened from a file:// URL and
# the test asserts it makes no network request; Chromium runs with its background networking off.
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:?usage: browser-test.sh WORKDIR}

if [ ! -x /usr/bin/chromium ]; then
  echo "installing Debian's chromium"
  sudo=""; [ "$(id -u)" -ne 0 ] && sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq chromium >/dev/null
fi
venv=target/test-venv
if ! "$venv/bin/python" -c "import playwright" 2>/dev/null; then
  echo "installing playwright (Python) into $venv"
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q "playwright==1.66.0"
fi

bin=target/release/aeroswarm
art=target/test-artifacts/viewer
mkdir -p "$art"
# A show whose closest approach falls mid-show (t ≈ 27 s), flown so both sources are tested.
"$bin" sim examples/spares.toml --out "$work/spares" >/dev/null
for src in plan flown; do
  "$bin" view "$work/spares" --source "$src" --out "$work/spares/viewer-$src.html" >/dev/null
  "$venv/bin/python" crates/viz/tests/browser/test_viewer.py \
    "$work/spares/viewer-$src.html" "$work/spares" "$src" "$art"
done
# Light programs: the page's colours checked against lights.json at times inside the fades
# and the effects.
"$bin" plan examples/lights.toml --out "$work/lights" >/dev/null 2>&1
"$bin" view "$work/lights" --source plan --out "$work/lights/viewer-plan.html" >/dev/null
"$venv/bin/python" crates/viz/tests/browser/test_viewer.py \
  "$work/lights/viewer-plan.html" "$work/lights" plan "$art"
# Headings, no-fly volumes and moving holds: the heading ticks against trajectories.json's yaw
# blends, the volumes' wire frames, the positions through finale.toml's turns, a mixed fleet's
# types (sizes, legend, colours by type).
for ex in heading no-fly finale mixed; do
  "$bin" plan "examples/$ex.toml" --out "$work/$ex" >/dev/null 2>&1
  "$bin" view "$work/$ex" --source plan --out "$work/$ex/viewer-plan.html" >/dev/null
  "$venv/bin/python" crates/viz/tests/browser/test_viewer.py \
    "$work/$ex/viewer-plan.html" "$work/$ex" plan "$art"
done
# Downwash: the flight rewritten so that drone 1 hangs 2 m above drone 0 for a second, inside
# the 3 m ellipsoid though farther than 1.5 m: the closest pair by clearance, drawn red.
"$bin" sim examples/downwash.toml --out "$work/downwash" >/dev/null
"$venv/bin/python" - "$work/downwash/states.csv" <<'PY'
import sys
path = sys.argv[1]
lines = open(path).read().splitlines()
rows = [l.split(",") for l in lines[1:]]
zero = {r[1]: r for r in rows if r[0] == "0"}
for r in rows:
    if r[0] == "1" and 24.8 <= float(r[1]) < 25.8:
        z = zero[r[1]]
        r[2], r[3], r[4] = z[2], z[3], f"{float(z[4]) + 2.0:.4f}"
open(path, "w").write("\n".join([lines[0]] + [",".join(r) for r in rows]) + "\n")
PY
"$bin" view "$work/downwash" --source flown --out "$work/downwash/viewer.html" >/dev/null
"$venv/bin/python" crates/viz/tests/browser/test_viewer.py \
  "$work/downwash/viewer.html" "$work/downwash" flown "$art"
