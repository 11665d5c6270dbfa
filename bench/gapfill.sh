#!/usr/bin/env bash
# Wall time of a certified gap-fill (`aeroswarm replan`) against the plan it repairs: for each
# size the five-formation show of bench/scale_show.py is planned, then replanned after losing a
# drone halfway through the second formation's hold and halfway through the third formation's
# transition; both replans must certify. Prints, per case, the whole command's wall time and
# the part a flying fleet waits for (gap-fill + certificate of the whole new plan, which the
# ROS 2 controller, `fly` and the simulator run in memory), from `replan --timings`.
# Usage: bench/gapfill.sh [N ...]   (default: 500 5000 20000)
set -euo pipefail
cd "$(dirname "$0")/.."
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(500 5000 20000)
cargo build --release -q -p aeroswarm --bin aeroswarm
mkdir -p bench/work
B=target/release/aeroswarm
secs() { /usr/bin/env time -f '%e' -o "$1" "${@:2}" > /dev/null 2> "$1.err"; cat "$1"; }
# gap-fill + certificate seconds from the `--timings` line.
live() { python3 -c "import re,sys; t=open(sys.argv[1]).read(); m=re.search(r'gap-fill ([0-9.]+) s, certificate ([0-9.]+) s', t); print(f'{float(m[1])+float(m[2]):.3f}')" "$1.err"; }
printf '%7s %8s | %9s %8s %7s | %14s %8s %7s | %s\n' n plan_s hold_at_s wall_s live_s transition_at_s wall_s live_s "certified (hold, transition)"
for n in "${sizes[@]}"; do
  show=bench/work/gapfill-$n.toml
  python3 bench/scale_show.py "$n" > "$show"
  t=$(mktemp)
  plan_s=$(secs "$t" "$B" plan "$show" --out "bench/work/gapfill-$n" --rate 0.1)
  read -r hold_at move_at < <(python3 - "bench/work/gapfill-$n/plan.json" <<'PY'
import json, sys
ph = [p for p in json.load(open(sys.argv[1]))["phases"] if p["name"] not in ("takeoff", "landing")]
a, b = ph[1], ph[2]
print(round(a["start_s"] + a["transition_s"] + a["hold_s"] / 2, 3), round(b["start_s"] + b["transition_s"] / 2, 3))
PY
)
  hold_s=$(secs "$t" "$B" replan "bench/work/gapfill-$n" --lost 17 --at "$hold_at" --out "bench/work/gapfill-$n-hold" --rate 0.1 --timings)
  hold_live=$(live "$t")
  move_s=$(secs "$t" "$B" replan "bench/work/gapfill-$n" --lost 17 --at "$move_at" --out "bench/work/gapfill-$n-move" --rate 0.1 --timings)
  move_live=$(live "$t")
  ok=$(python3 -c "import json,sys; print(*[json.load(open(f'bench/work/gapfill-$n-{k}/certificate.json'))['certified'] for k in ('hold','move')])")
  printf '%7d %8s | %9s %8s %7s | %14s %8s %7s | %s\n' "$n" "$plan_s" "$hold_at" "$hold_s" "$hold_live" "$move_at" "$move_s" "$move_live" "$ok"
  rm -f "$t" "$t.err"
done
