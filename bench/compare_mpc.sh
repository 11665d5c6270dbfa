#!/usr/bin/env bash
# MPC solve time per drone per step: aeroswarm (condensed, per axis, warm-started active set
# with Clarabel, built once, as fallback; and Clarabel alone) vs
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
read -r rs worst frac rc cworst _ < <(target/release/examples/mpc_bench bench/work/mpc_cases.json)
printf 'cvxpy (seed) %.3f ms/solve\n' "$(python3 -c "print($py * 1e3)")"
printf 'aeroswarm, active-set warm start + Clarabel fallback: %.2f µs/solve, ratio %.0fx, max |Δu0| %s m/s², %.1f %% of axes by the active set\n' \
  "$(python3 -c "print($rs * 1e6)")" "$(python3 -c "print($py / $rs)")" "$worst" "$(python3 -c "print($frac * 100)")"
printf 'aeroswarm, Clarabel alone:                           %.1f µs/solve, ratio %.0fx, max |Δu0| %s m/s²\n' \
  "$(python3 -c "print($rc * 1e6)")" "$(python3 -c "print($py / $rc)")" "$cworst"
