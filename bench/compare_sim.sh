#!/usr/bin/env bash
# Simulator throughput, aeroswarm vs a faithful Python port of the seed's simulator, side by
# side in one run, on the same scenario (point mass, PID, drones holding grid slots):
# drone-steps per second and their ratio. Then aeroswarm with everything on (quadrotors,
# safety filter, wind, GPS noise, communication graph and metrics at 10 Hz) as a real-time
# factor at dt = 0.01 s. Usage: bench/compare_sim.sh [N ...]
set -euo pipefail
cd "$(dirname "$0")/.."
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(20 100 1000)
if [ ! -x bench/.venv/bin/python ]; then
  python3 -m venv bench/.venv
  bench/.venv/bin/pip install -q numpy scipy
fi
cargo build --release -q -p aeroswarm-sim --example sim_bench
bin=target/release/examples/sim_bench
# The median of the first field of a command's output over `reps` runs, the two sides
# interleaved (a run takes a fraction of a second, and the shared machine's speed drifts).
median() { sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }
reps=5
printf '%7s %16s %18s %9s   (medians of %d interleaved runs)\n' n seed_py_steps_s aeroswarm_steps_s ratio "$reps"
for n in "${sizes[@]}"; do
  # The Python side runs fewer steps at large N to finish in reasonable time; both are rates.
  py_steps=$(( n >= 1000 ? 100 : 1000 ))
  pys=() ; ours=()
  for _ in $(seq "$reps"); do
    pys+=("$(bench/.venv/bin/python bench/sim_seed.py "$n" "$py_steps")")
    ours+=("$("$bin" "$n" 3000 seed | awk '{print $1}')")
  done
  py=$(printf '%s\n' "${pys[@]}" | median)
  rs=$(printf '%s\n' "${ours[@]}" | median)
  printf '%7d %16.0f %18.0f %8.0fx\n' "$n" "$py" "$rs" "$(python3 -c "print($rs / $py)")"
done
echo
printf '%7s %18s %15s   (quadrotor + safety filter + wind + comm graph, dt = 0.01 s)\n' n drone_steps_s realtime_x
for n in 1000 5000 20000; do
  # The median of five runs (the real-time factor is the rate over 100 steps per second).
  rs=$(for _ in 1 2 3 4 5; do "$bin" "$n" 500 full | awk '{print $1}'; done | median)
  printf '%7d %18.0f %15.2f\n' "$n" "$rs" "$(python3 -c "print($rs / ($n * 100))")"
done
echo
printf '%7s %18s %15s   (point mass flown by the seed MPC at 10 Hz, dt = 0.01 s)\n' n drone_steps_s realtime_x
read -r rs rt < <("$bin" 1000 1000 mpc)
printf '%7d %18.0f %15.2f\n' 1000 "$rs" "$rt"
