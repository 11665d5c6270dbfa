#!/usr/bin/env bash
# The whole transition pipeline (assignment, trajectories, separation check), aeroswarm vs a
# faithful Python port of the seed's transition code, on identical instances, side by side in
# one run: drones rising from a ground grid (3 m pitch) to a sphere 40 m up, 10 s transition,
# 1.5 m safety distance (the seed's). Prints both times and the ratio, and checks that both
# report the same minimum distance over the seed's samples or closer (aeroswarm's is over
# continuous time, so it can only be smaller or equal). Usage: bench/compare_pipeline.sh [N ...]
set -euo pipefail
cd "$(dirname "$0")/.."
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(100 500)

if [ ! -x bench/.venv/bin/python ]; then
  python3 -m venv bench/.venv
  bench/.venv/bin/pip install -q numpy scipy
fi
cargo build --release -q -p aeroswarm --bin aeroswarm
cargo build --release -q -p aeroswarm-plan --example pipeline
bin=target/release/aeroswarm
work=bench/work
mkdir -p "$work"

printf '%7s %12s %14s %9s %s\n' n seed_py_s aeroswarm_s ratio min_distance_m
for n in "${sizes[@]}"; do
  r=$(python3 -c "import math; print(f'{math.sqrt($n * 9 / (4 * math.pi)):.3f}')")
  "$bin" pattern grid -n "$n" --set spacing=3 --out "$work/pipe-grid-$n.csv" 2>/dev/null
  "$bin" pattern sphere -n "$n" --set "radius=$r" --set 'translate=[0,0,40]' --out "$work/pipe-sphere-$n.csv" 2>/dev/null
  read -r pt ps pd < <(bench/.venv/bin/python bench/pipeline_seed.py "$work/pipe-grid-$n.csv" "$work/pipe-sphere-$n.csv" 10 1.5)
  # Like for like: the seed's objective (sum of distances), so both fly the same paths.
  read -r at ac ad < <(target/release/examples/pipeline "$work/pipe-grid-$n.csv" "$work/pipe-sphere-$n.csv" 10 1.5 sum_distance)
  # aeroswarm's default (sum of squares, CAPT) for the record.
  read -r ct cc cd < <(target/release/examples/pipeline "$work/pipe-grid-$n.csv" "$work/pipe-sphere-$n.csv" 10 1.5 sum_squared)
  ratio=$(python3 -c "print(f'{$pt / $at:.0f}x')")
  agree=$(python3 -c "print('consistent' if $ad <= $pd + 1e-6 and $ad >= $pd - 0.05 else 'INCONSISTENT')")
  printf '%7d %12.3f %14.4f %9s seed %.3f (samples), aeroswarm %.3f (continuous) %s; CAPT objective %.4f s, min %.3f m\n' "$n" "$pt" "$at" "$ratio" "$pd" "$ad" "$agree" "$ct" "$cd"
done
