#!/usr/bin/env bash
# aeroswarm fly against a fake pymavlink fleet, UDP on 127.0.0.1 only.
# Usage: scripts/mavlink-test.sh WORKDIR   (pymavlink is installed into target/test-venv when missing)
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:?usage: mavlink-test.sh WORKDIR}
venv=target/test-venv
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
if ! "$venv/bin/python" -c "import pymavlink" 2>/dev/null; then
  echo "installing pymavlink into $venv"
  "$venv/bin/pip" install -q "pymavlink==2.4.50"
fi
bin=target/release/aeroswarm
"$venv/bin/python" crates/vehicles/tests/mavlink/test_fly.py "$bin" "$work/mavlink"
