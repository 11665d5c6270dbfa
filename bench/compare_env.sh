#!/usr/bin/env bash
# Environment steps per second of the Python package's FormationVectorEnv (built with
# maturin in release) against a vectorised numpy environment of the same task, side by side
# in one run (bench/python_env.py). Usage: bench/compare_env.sh [ENVS:DRONES ...]
set -euo pipefail
cd "$(dirname "$0")/.."
venv=bench/.venv-py
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -c "import maturin, numpy, gymnasium, pettingzoo" 2>/dev/null ||
  "$venv/bin/pip" install -q "maturin==1.13.1" "numpy==2.4.6" "gymnasium==1.2.3" "pettingzoo==1.25.0"
VIRTUAL_ENV="$PWD/$venv" PATH="$PWD/$venv/bin:$PATH" \
  "$venv/bin/maturin" develop --release --locked --manifest-path crates/py/Cargo.toml -q >/dev/null 2>&1
"$venv/bin/python" bench/python_env.py "$@"
