#!/usr/bin/env bash
# The Python package: the native module built into a virtual environment with maturin (the
# workspace's dev profile, so the crates `cargo test` built are reused), then its pytest suite
# (bindings, and the Gymnasium and PettingZoo environments through their own checkers).
# Usage: scripts/python-test.sh   (prints "python: N passed" at the end)
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/py-venv
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
if ! "$venv/bin/python" -c "import maturin, numpy, pytest, gymnasium, pettingzoo" 2>/dev/null; then
  echo "installing maturin, numpy, pytest, gymnasium and pettingzoo into $venv"
  "$venv/bin/pip" install -q "maturin==1.13.1" "numpy==2.4.6" "pytest==9.0.2" \
    "gymnasium==1.2.3" "pettingzoo==1.25.0"
fi
# The tests compare with the CLI's own files (test.sh's `cargo test` has built it already).
[ -x target/debug/aeroswarm ] || cargo build -q --locked -p aeroswarm
VIRTUAL_ENV="$PWD/$venv" PATH="$PWD/$venv/bin:$PATH" \
  "$venv/bin/maturin" develop --locked --manifest-path crates/py/Cargo.toml -q 2>&1 | grep -v '^📦\|^🔗\|^🐍' || true
"$venv/bin/python" -c "import aeroswarm" # fails loudly when the build did not install
"$venv/bin/python" -m pytest -q -p no:cacheprovider crates/py/tests 2>&1 | tee target/py-test.log
grep -Eq '^[0-9]+ passed' target/py-test.log || { echo "FAIL: pytest"; exit 1; }
echo "python: $(grep -Eo '^[0-9]+ passed' target/py-test.log | tail -1)"
