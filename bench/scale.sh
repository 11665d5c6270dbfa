#!/usr/bin/env bash
# Wall time and peak memory of validate + plan + certify for a five-formation show at several
# fleet sizes (the show comes from bench/scale_show.py). Usage: bench/scale.sh [N ...]
set -euo pipefail
cd "$(dirname "$0")/.."
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(1000 2000 5000 10000 20000)
cargo build --release -q -p aeroswarm --bin aeroswarm
mkdir -p bench/work
printf '%7s %10s %10s %9s %s\n' n validate_s plan_s peak_MB certified
for n in "${sizes[@]}"; do
  show=bench/work/scale-$n.toml
  python3 bench/scale_show.py "$n" > "$show"
  v0=$(date +%s.%N); target/release/aeroswarm validate "$show" >/dev/null; v1=$(date +%s.%N)
  log=$(mktemp)
  /usr/bin/env time -f '%M' -o "$log" target/release/aeroswarm plan "$show" --out "bench/work/scale-$n" --rate 0.1 >/dev/null || true
  p1=$(date +%s.%N)
  cert=$(python3 -c "import json; print(json.load(open('bench/work/scale-$n/certificate.json'))['certified'])")
  printf '%7d %10.2f %10.2f %9.0f %s\n' "$n" "$(echo "$v1 - $v0" | bc)" "$(echo "$p1 - $v1" | bc)" "$(echo "$(cat "$log") / 1024" | bc)" "$cert"
  rm -f "$log"
done
