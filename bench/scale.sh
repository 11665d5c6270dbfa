#!/usr/bin/env bash
# Wall time and peak memory of plan (load + patterns, assignment, per-transition checks,
# whole-show certificate, writing) for a five-formation show with takeoff and landing at
# several fleet sizes (the show comes from bench/scale_show.py), with where the time went.
# Usage: bench/scale.sh [N ...]
set -euo pipefail
cd "$(dirname "$0")/.."
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(1000 2000 5000 10000 20000)
cargo build --release -q -p aeroswarm --bin aeroswarm
mkdir -p bench/work
printf '%7s %8s %8s %8s %8s %8s %8s %9s %s\n' n load_s assign_s checks_s cert_s write_s total_s peak_MB certified
for n in "${sizes[@]}"; do
  show=bench/work/scale-$n.toml
  python3 bench/scale_show.py "$n" > "$show"
  mem=$(mktemp)
  err=$(mktemp)
  /usr/bin/env time -f '%M' -o "$mem" target/release/aeroswarm plan "$show" --out "bench/work/scale-$n" --rate 0.1 --timings >/dev/null 2>"$err" || true
  line=$(grep '^timings:' "$err" || echo "timings: failed")
  nums=$(echo "$line" | grep -oE '[0-9]+\.[0-9]+ s' | tr -d ' s' | tr '\n' ' ')
  read -r load assign checks _traj cert write total <<<"$nums"
  cert_ok=$(python3 -c "import json; print(json.load(open('bench/work/scale-$n/certificate.json'))['certified'])")
  printf '%7d %8s %8s %8s %8s %8s %8s %9.0f %s\n' "$n" "$load" "$assign" "$checks" "$cert" "$write" "$total" "$(echo "$(tail -1 "$mem") / 1024" | bc)" "$cert_ok"
  rm -f "$mem" "$err"
done
