#!/usr/bin/env bash
# Round-trip latency pose → cmd_vel over DDS and delivered ratios, for N simulated drones at
# 50 Hz pose and 10 Hz command, controller and simulator as two processes, inside a network
# namespace with only loopback and an internal veth pair (nothing leaves the machine; root).
#
# The simulator stamps each pose; the controller answers with TwistStamped carrying the stamp of
# the pose it used (--stamped); the simulator measures wall time from sending that pose to
# receiving the answer. Delivered ratios count messages between the first and the last received
# per drone, against the publishing rate (discovery time is excluded: it is reported apart).
# With --swarm-topics both nodes use one /swarm/poses and one /swarm/cmd_vel for the fleet
# instead of per-drone topics (then latency samples are per message, not per drone).
# Usage: bench/ros2_latency.sh [N ...] [--seconds S] [--swarm-topics]   (default: 10 100 500, 30 s)
set -euo pipefail
cd "$(dirname "$0")/.."
sizes=(); secs=30; mode=()
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) secs=$2; shift 2 ;;
    --swarm-topics) mode=(--swarm-topics); shift ;;
    *) sizes+=("$1"); shift ;;
  esac
done
[ ${#sizes[@]} -gt 0 ] || sizes=(10 100 500)
cargo build --release -q
B=target/release/aeroswarm
ns="aeroswarm-bench-$$"
trap 'ip netns del "$ns" 2>/dev/null || true' EXIT
. scripts/netns.sh
make_netns "$ns" 10.214.0
out=bench/work/ros2; mkdir -p "$out"
printf "%6s %10s %10s %10s %12s %12s %10s %10s\n" drones "p50 ms" "p99 ms" samples "cmd deliv." "pose deliv." "heard s" "matched s"
domain=40
for n in "${sizes[@]}"; do
  domain=$((domain + 1))
  # The controller runs until discovery has matched every drone and S more seconds have passed.
  ip netns exec "$ns" env ROS_DOMAIN_ID=$domain $B ros2 sim --drones "$n" --pose-rate 50 --stamped "${mode[@]}" \
    > "$out/sim-$n.log" 2>&1 &
  sim=$!
  ip netns exec "$ns" env ROS_DOMAIN_ID=$domain $B ros2 control --drones "$n" --stamped --fence 1000 "${mode[@]}" \
    > "$out/control-$n.log" 2>&1 &
  ctl=$!
  # Wait (up to 15 min) until the controller has heard every drone, then measure S seconds.
  # Both are timed from the controller joining the domain (its log's since_start_s).
  for _ in $(seq 1 450); do
    grep -q '"all_heard"' "$out/control-$n.log" && grep -q '"all_matched"' "$out/control-$n.log" && break
    sleep 2
  done
  sleep "$secs"
  kill -INT "$ctl"; wait "$ctl" || true
  kill -INT "$sim"; wait "$sim" || true
  python3 - "$n" "$out/sim-$n.log" "$out/control-$n.log" <<'PY'
import json, sys
n, simlog, ctllog = int(sys.argv[1]), sys.argv[2], sys.argv[3]
sim = [json.loads(l[5:]) for l in open(simlog) if l.startswith("sim: {")][-1]
ctl = [json.loads(l[len("control report: "):]) for l in open(ctllog) if l.startswith("control report: ")][-1]
lat = sim["loop_latency_ms"] or {"p50": float("nan"), "p99": float("nan"), "n": 0}
def ratio(counts, spans, hz):
    got = exp = 0
    for c, s in zip(counts, spans):
        if s:
            got += c; exp += (s[1] - s[0]) * hz + 1
    return got / exp if exp else float("nan")
cmd = ratio(sim["commands_per_vehicle"], sim["command_span_s"], 10.0)
pose = ratio(ctl["poses"], ctl["pose_span_s"], 50.0)
first = [s[0] for s in ctl["pose_span_s"] if s]
heard = len(first)
def since(event):
    e = [json.loads(l) for l in open(ctllog) if f'"{event}"' in l]
    return e[0]["since_start_s"] if e else float("nan")
print(f"{n:6d} {lat['p50']:10.2f} {lat['p99']:10.2f} {lat['n']:10d} {cmd:12.3f} {pose:12.3f} "
      f"{since('all_heard'):10.2f} {since('all_matched'):10.2f}  ({heard}/{n} drones heard)")
PY
done
