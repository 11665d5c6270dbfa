#!/usr/bin/env bash
# MPC solve time per drone per step: aeroswarm (condensed, per axis, Clarabel built once) vs
# the seed's cvxpy + OSQP formulation, on the same seeded states, side by side in one run;
# also checks that the first inputs agree within 1e-3. Usage: bench/compare_mpc.sh [CASES]
set -euo pipefail
cd "$(dirname "$0")/.."
cases=${1:-50}
if ! bench/.venv/bin/python -c "import cvxpy" 2>/dev/null; then
  python3 -m venv bench/.venv
  bench/.venv/bin/pip install -q numpy scipy cvxpy
fi
mkdir -p bench/work
py=$(bench/.venv/bin/python bench/mpc_cvxpy.py "$cases" bench/work/mpc_cases.json)
cargo build --release -q -p aeroswarm-control --example mpc_bench
read -r rs worst < <(target/release/examples/mpc_bench bench/work/mpc_cases.json)
printf 'cvxpy (seed) %.3f ms/solve, aeroswarm %.1f µs/solve, ratio %.0fx, max |Δu0| %s m/s²\n' \
  "$(python3 -c "print($py * 1e3)")" "$(python3 -c "print($rs * 1e6)")" "$(python3 -c "print($py / $rs)")" "$worst"
