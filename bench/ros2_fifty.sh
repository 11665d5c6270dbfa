#!/usr/bin/env bash
# The fifty-agent launch (examples/ros2/fifty.launch.toml's agents, and the controller on the same
# plan) started in a private network namespace, measured: whether the show started, when the
# controller had heard every drone and matched every cmd_vel, and the UDP datagrams the
# namespace received per second in the first 30 s (the kernel's Udp InDatagrams). Nothing
# leaves the machine (scripts/netns.sh). The figures of docs/ros2.md's fifty-agent table.
# Usage: bench/ros2_fifty.sh [--runs N] [--one-core] [--fat]
#   --one-core  pin every process to CPU 0 (a stand-in for a slower or busier machine)
#   --fat       agents with their parameter services and /rosout (20 endpoints, not 7)
set -euo pipefail
cd "$(dirname "$0")/.."
runs=1; pin=(); fat=0
while [ $# -gt 0 ]; do
  case "$1" in
    --runs) runs=$2; shift 2 ;;
    --one-core) pin=(taskset -c 0); shift ;;
    --fat) fat=1; shift ;;
    *) echo "usage: bench/ros2_fifty.sh [--runs N] [--one-core] [--fat]" >&2; exit 2 ;;
  esac
done
cargo build --release -q
B=target/release/aeroswarm
out=bench/work/ros2-fifty; rm -rf "$out"; mkdir -p "$out"
$B plan examples/ros2/fifty.toml --out "$out/plan" > /dev/null
# The launch file's agents only (the controller runs beside them, timed from its start).
python3 - "$fat" "$out" > "$out/agents.launch.toml" <<'EOF'
import sys
fat, out = sys.argv[1] == "1", sys.argv[2]
t = open("examples/ros2/fifty.launch.toml").read().replace("out/fifty-plan", f"{out}/plan")
t = t[:t.index('[[node]]\nname = "control"')].replace("domain = 43", "domain = 44")
if fat:
    t = t.replace(', "--no-parameter-services",\n        "--ros-args", "--disable-rosout-logs"', "")
print(t)
EOF
if [ "$fat" = 0 ] && ! grep -q -- "--no-parameter-services" "$out/agents.launch.toml"; then
  echo "bench/ros2_fifty.sh: the launch file's agent arguments changed; update this script" >&2; exit 1
fi
. scripts/netns.sh
ns="aeroswarm-fifty-$$"
launch=; control=
cleanup() {
  for p in $control $launch; do kill -INT "$p" 2>/dev/null || true; done
  sleep 2; pkill -9 -f "$out/agents.launch.toml" 2>/dev/null || true
  ip netns del "$ns" 2>/dev/null || true
}
trap cleanup EXIT
udp() { ip netns exec "$ns" awk '/^Udp:/ && $2 ~ /^[0-9]+$/ {print $2}' /proc/net/snmp; }
for r in $(seq 1 "$runs"); do
  make_netns "$ns" 10.214.0
  ip netns exec "$ns" "${pin[@]}" $B launch "$out/agents.launch.toml" > "$out/launch-$r.log" 2>&1 &
  launch=$!
  sleep 1
  ip netns exec "$ns" env ROS_DOMAIN_ID=44 "${pin[@]}" $B ros2 control --plan "$out/plan" \
    --start-timeout 120 --run-for 200 > "$out/control-$r.log" 2>&1 &
  control=$!
  a=$(udp); sleep 30; b=$(udp)
  while kill -0 "$control" 2>/dev/null && ! grep -q '"show_started"' "$out/control-$r.log"; do sleep 1; done
  since() { grep "\"$1\"" "$out/control-$r.log" | grep -o '"since_start_s":[0-9.]*' | head -1 | cut -d: -f2; }
  if grep -q '"show_started"' "$out/control-$r.log"; then result="show started"
  else result="not started: $(grep -o '"start_timed_out","reason":"[^"]*"' "$out/control-$r.log" | cut -d'"' -f6)"; fi
  printf 'run %d: %s; all heard after %s s, all matched after %s s; %d datagrams/s received in the first 30 s\n' \
    "$r" "$result" "$(since all_heard)" "$(since all_matched)" $(((b - a) / 30))
  cleanup; launch=; control=
done
