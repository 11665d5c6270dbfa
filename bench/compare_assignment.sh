#!/usr/bin/env bash
# Exact assignment, aeroswarm vs scipy.optimize.linear_sum_assignment, on identical instances
# from real formation pairs, side by side in one run. Prints both times, the ratio, and checks
# that the optimal costs agree to 1e-9 relative. Usage: bench/compare_assignment.sh [N ...]
set -euo pipefail
cd "$(dirname "$0")/.."
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(1000 2000 5000 10000)

if [ ! -x bench/.venv/bin/python ]; then
  python3 -m venv bench/.venv
  bench/.venv/bin/pip install -q numpy scipy
fi
cargo build --release -q -p aeroswarm --bin aeroswarm
cargo build --release -q -p aeroswarm-plan --example assign_files
bin=target/release/aeroswarm
solver=target/release/examples/assign_files
work=bench/work
mkdir -p "$work"

printf '%-16s %7s %12s %12s %9s %s\n' pair n scipy_s aeroswarm_s ratio costs
for n in "${sizes[@]}"; do
  r=$(python3 -c "import math; print(f'{math.sqrt($n * 6 / (4 * math.pi)):.3f}')")
  h=$(python3 -c "import math; print(f'{math.sqrt($n) * 0.9:.3f}')")
  "$bin" pattern grid -n "$n" --set spacing=2 --out "$work/grid-$n.csv" 2>/dev/null
  "$bin" pattern sphere -n "$n" --set "radius=$r" --set 'translate=[0,0,80]' --out "$work/sphere-$n.csv" 2>/dev/null
  "$bin" pattern text -n "$n" --set 'text="SWARM"' --set "height=$h" --set 'translate=[0,0,60]' --set roll_deg=90 --out "$work/text-$n.csv" 2>/dev/null
  "$bin" pattern heart -n "$n" --set "size=$h" --set 'translate=[0,0,60]' --set roll_deg=90 --out "$work/heart-$n.csv" 2>/dev/null
  for pair in "grid sphere" "text heart"; do
    set -- $pair
    read -r pc pt < <(bench/.venv/bin/python bench/assign_scipy.py "$work/$1-$n.csv" "$work/$2-$n.csv")
    read -r ac at ao < <("$solver" "$work/$1-$n.csv" "$work/$2-$n.csv")
    agree=$(python3 -c "print('same' if abs($ac - $pc) <= 1e-9 * abs($pc) and '$ao' == 'true' else 'DIFFERENT')")
    ratio=$(python3 -c "print(f'{$pt / $at:.1f}x')")
    printf '%-16s %7d %12.3f %12.3f %9s %s\n' "$1->$2" "$n" "$pt" "$at" "$ratio" "$agree"
  done
done
