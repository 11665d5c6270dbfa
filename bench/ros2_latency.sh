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
# Per-drone topics are also run Cyclone DDS against Cyclone (bench/ros2_cyclone.py, the same
# topics, QoS and rates), printed on the row below ours with the ratios ours/Cyclone.
# With --agents the fleet is N `ros2 agent` processes, one DDS participant per drone (latency:
# the median of the agents' p50 and the largest of their p99), run as
# examples/ros2/fifty.launch.toml runs them: without parameter services and /rosout.
# Usage: bench/ros2_latency.sh [N ...] [--seconds S] [--swarm-topics] [--agents] [--no-cyclone]
#        (default: 10 100 500 1000, 30 s)
set -euo pipefail
cd "$(dirname "$0")/.."
sizes=(); secs=30; mode=(); cyclone=1; agents=0
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) secs=$2; shift 2 ;;
    --swarm-topics) mode=(--swarm-topics); cyclone=0; shift ;;
    --no-cyclone) cyclone=0; shift ;;
    --agents) agents=1; cyclone=0; shift ;;
    *) sizes+=("$1"); shift ;;
  esac
done
[ ${#sizes[@]} -gt 0 ] || sizes=(10 100 500 1000)
cargo build --release -q
venv=target/test-venv
if [ "$cyclone" = 1 ] && ! "$venv/bin/python" -c "import cyclonedds" 2>/dev/null; then
  [ -x "$venv/bin/python" ] || python3 -m venv "$venv"
  "$venv/bin/pip" install -q "cyclonedds==11.0.1"
fi
export CYCLONEDDS_URI='<CycloneDDS><Domain><General><Interfaces><NetworkInterface name="dds0" multicast="true"/></Interfaces></General></Domain></CycloneDDS>'
B=target/release/aeroswarm
ns="aeroswarm-bench-$$"
trap 'ip netns del "$ns" 2>/dev/null || true' EXIT
. scripts/netns.sh
make_netns "$ns" 10.214.0
out=bench/work/ros2; mkdir -p "$out"
printf "%-9s %6s %9s %9s %9s %11s %11s %9s %9s\n" dds drones "p50 ms" "p99 ms" samples "cmd deliv." "pose deliv." "heard s" "matched s"
domain=40
for n in "${sizes[@]}"; do
  domain=$((domain + 1))
  # The controller runs until discovery has matched every drone and S more seconds have passed.
  fleet=()
  if [ "$agents" = 1 ]; then
    for i in $(seq 0 $((n - 1))); do
      ip netns exec "$ns" env ROS_DOMAIN_ID=$domain $B ros2 agent --id "$i" --start "$((3 * i)),0,5" --no-parameter-services \
        --pose-rate 50 --stamped --ros-args --disable-rosout-logs > "$out/agent-$n-$i.log" 2>&1 &
      fleet+=("$!")
    done
  else
    ip netns exec "$ns" env ROS_DOMAIN_ID=$domain $B ros2 sim --drones "$n" --pose-rate 50 --stamped "${mode[@]}" \
      > "$out/sim-$n.log" 2>&1 &
    fleet+=("$!")
  fi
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
  kill -INT "${fleet[@]}"; wait "${fleet[@]}" || true
  if [ "$agents" = 1 ]; then
    # One report for the fleet, in the simulator's shape, from the agents' own.
    python3 - "$n" "$out" <<'PY' > "$out/sim-$n.log"
import json, statistics, sys
n, out = int(sys.argv[1]), sys.argv[2]
reps = []
for i in range(n):
    r = [json.loads(l[5:]) for l in open(f"{out}/agent-{n}-{i}.log") if l.startswith("sim: {")]
    reps.append(r[-1] if r else {"commands_per_vehicle": [0], "command_span_s": [None], "loop_latency_ms": None})
lat = [r["loop_latency_ms"] for r in reps if r.get("loop_latency_ms")]
print("sim: " + json.dumps({
    "commands_per_vehicle": [c for r in reps for c in r["commands_per_vehicle"]],
    "command_span_s": [s for r in reps for s in r["command_span_s"]],
    "loop_latency_ms": {"p50": statistics.median(l["p50"] for l in lat), "p99": max(l["p99"] for l in lat),
                        "n": sum(l["n"] for l in lat)} if lat else None}))
PY
  fi
  python3 - "$n" "$out/sim-$n.log" "$out/control-$n.log" <<'PY' > "$out/ours-$n.json"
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
def since(event):
    e = [json.loads(l) for l in open(ctllog) if f'"{event}"' in l]
    return e[0]["since_start_s"] if e else float("nan")
print(json.dumps({"drones": n, "p50_ms": lat["p50"], "p99_ms": lat["p99"], "samples": lat["n"],
                  "cmd_deliv": ratio(sim["commands_per_vehicle"], sim["command_span_s"], 10.0),
                  "pose_deliv": ratio(ctl["poses"], ctl["pose_span_s"], 50.0),
                  "heard_s": since("all_heard"), "matched_s": since("all_matched"),
                  "heard": sum(1 for s in ctl["pose_span_s"] if s)}))
PY
  if [ "$cyclone" = 1 ]; then
    domain=$((domain + 1))
    ip netns exec "$ns" env ROS_DOMAIN_ID=$domain "$venv/bin/python" bench/ros2_cyclone.py fleet "$n" \
      > "$out/cyclone-fleet-$n.log" 2>&1 &
    fleet=$!
    ip netns exec "$ns" env ROS_DOMAIN_ID=$domain "$venv/bin/python" bench/ros2_cyclone.py control "$n" "$secs" \
      > "$out/cyclone-control-$n.log" 2>&1 || true
    kill -TERM "$fleet"; wait "$fleet" || true
  fi
  python3 - "$n" "$out" "$cyclone" <<'PY'
import json, sys
n, out, cyc = int(sys.argv[1]), sys.argv[2], sys.argv[3] == "1"
ours = json.loads(open(f"{out}/ours-{n}.json").read().strip().splitlines()[-1])
def row(name, r, note=""):
    f = lambda k, w, p: f"{r[k]:{w}.{p}f}" if r.get(k) is not None else f"{'-':>{w}}"
    print(f"{name:<9} {n:6d} {f('p50_ms', 9, 2)} {f('p99_ms', 9, 2)} {r.get('samples', 0):9d} "
          f"{f('cmd_deliv', 11, 3)} {f('pose_deliv', 11, 3)} {f('heard_s', 9, 2)} {f('matched_s', 9, 2)}  {note}")
row("aeroswarm", ours, f"({ours['heard']}/{n} drones heard)")
if cyc:
    fl = [json.loads(l[7:]) for l in open(f"{out}/cyclone-fleet-{n}.log") if l.startswith("fleet: ")]
    ct = [json.loads(l[9:]) for l in open(f"{out}/cyclone-control-{n}.log") if l.startswith("control: ")]
    c = {**(fl[-1] if fl else {}), **(ct[-1] if ct else {})}
    row("cyclone", c, f"(Python; poses kept at {c.get('pose_rate_hz', float('nan')):.1f} Hz of 50)")
    ratio = lambda k: ours[k] / c[k] if c.get(k) else float("nan")
    print(f"{'ratio':<9} {n:6d} {'':9} {ratio('p99_ms'):9.2f} {'':9} {'':11} {'':11} "
          f"{ratio('heard_s'):9.2f} {ratio('matched_s'):9.2f}  (aeroswarm / Cyclone; < 1 is faster)")
PY
done
