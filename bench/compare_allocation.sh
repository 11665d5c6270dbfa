#!/usr/bin/env bash
# The seed's auction (bench/auction_seed.py, faithful, fixed costs) beside aeroswarm's on the same
# instance, in one run; prints both times, the ratio and both net rewards (which must match).
# Usage: bench/compare_allocation.sh [ROBOTS] [TASKS]   (default 100 1000)
set -euo pipefail
cd "$(dirname "$0")/.."
robots=${1:-100}; tasks=${2:-1000}
mkdir -p bench/work
if [ ! -x bench/.venv/bin/python ]; then python3 -m venv bench/.venv; fi
bench/.venv/bin/python -c "import numpy" 2>/dev/null || bench/.venv/bin/pip install -q numpy
inst=bench/work/alloc-$robots-$tasks.json
bench/.venv/bin/python - "$robots" "$tasks" "$inst" <<'PY'
import json, sys
import numpy as np
r, t, path = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
rng = np.random.default_rng(42)
robots = (rng.uniform(0, 100, (r, 2))).tolist()
tasks = [{"position": p, "reward": float(w)} for p, w in zip(rng.uniform(0, 100, (t, 2)).tolist(), rng.uniform(20, 80, t))]
json.dump({"robots": robots, "tasks": tasks}, open(path, "w"))
PY
cargo build --release -q -p aeroswarm-coop --example allocate_bench
py=$(bench/.venv/bin/python bench/auction_seed.py "$inst")
rs=$(target/release/examples/allocate_bench "$inst" 20)
python3 - "$py" "$rs" <<'PY'
import json, sys
py, rs = json.loads(sys.argv[1]), json.loads(sys.argv[2])
a = rs["auction_capped"]
same = py["routes"] == a["routes"]
print(f"{rs['robots']} robots x {rs['tasks']} tasks, 100 rounds as the seed")
print(f"  seed Python {py['seconds']:.3f} s, aeroswarm {a['seconds']*1e3:.3f} ms: {py['seconds']/a['seconds']:.0f}x")
print(f"  net reward: seed {py['net_reward']:.3f}, aeroswarm {a['net_reward']:.3f}; same routes: {same}")
f = rs["auction_full"]
print(f"  uncapped auction: {f['rounds']} tasks awarded, net reward {f['net_reward']:.1f}, {f['seconds']*1e3:.2f} ms")
o = rs["optimum_one_each"]
print(f"  one task each: optimum {o['net_reward']:.1f} in {o['seconds']*1e3:.1f} ms")
c = rs["cbba_one_each"]
print(f"  CBBA one task each (time-discounted): {c['ratio']*100:.1f}% of optimum, {c['rounds']} rounds, {c['messages']} messages, diameter {c['diameter']}, {c['seconds']*1e3:.1f} ms")
PY
