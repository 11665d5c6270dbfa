#!/usr/bin/env bash
# aeroswarm on ROS 2 over real DDS, every process inside a network namespace with no link to the
# outside, so discovery multicast never leaves the machine. Creates and removes the namespace
# itself (needs root, as in CI). Inside it: loopback, and a veth pair with both ends in the
# namespace (RustDDS will not use loopback for discovery); nothing in it connects to any other.
#
#  1. the controller against an independent DDS (Cyclone DDS, Python): commands, bad commands,
#     paths, cmd_vel, convergence; its MCAP recording read back with mcap_ros2; 1b. 100 drones
#     on per-drone topics played by Cyclone, flown to a circle by the controller;
#  2. controller and simulator as two aeroswarm processes: the 20-drone demo show flown over
#     DDS, compared with its certificate and with the in-process simulation; 2b. the same on
#     swarm topics (one PoseArray, one TwistArray), its recordings decoded by mcap_ros2; 2c.
#     headings: the controller's angular.z against the plan's yaw tracks;
#  3. `aeroswarm launch`: fifty agent processes and the controller; one killed mid-show, the
#     rest gap-filled and separation kept (judged from the recording);
#  3b. what a default and a lean agent (--no-parameter-services, --disable-rosout-logs) announce;
#  4. the domain bridge between domains, checked by Cyclone participants in three domains, then
#     from a domain_bridge file (QoS from the source, reversed, bidirectional, remapped);
#  5. ground robots (unicycles) about a moving /formation_center, watched by a Cyclone peer;
#  6. live coordination: `ros2 play` publishes a scenario's sensor streams, the `ros2 coop`
#     nodes (localize in two processes, map, allocate with one robot killed) consume them,
#     and Cyclone compares what they publish with the truth and the offline `aeroswarm coop`;
#     a node's settings read back as ROS 2 parameters (rcl_interfaces services);
#  6b. a stock launch file (ros/aeroswarm/launch/team.launch.xml) run as launch_ros runs it;
#  7. the interface package ros/aeroswarm against the recordings (rosbags).
# Usage: scripts/ros2-test.sh   (prints "ros2 total: N checks passed" at the end)
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/test-venv
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
if ! "$venv/bin/python" -c "import cyclonedds, mcap_ros2, rosbags" 2>/dev/null; then
  echo "installing cyclonedds (Python, with its C library), mcap-ros2-support and rosbags into $venv"
  "$venv/bin/pip" install -q "cyclonedds==11.0.1" "mcap-ros2-support==0.5.5" "rosbags==0.11.9"
fi
B=target/release/aeroswarm
work=target/ros2-test
rm -rf "$work"; mkdir -p "$work"
ns="aeroswarm-ros2-$$"
pids=(); team=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  ip netns del "$ns" 2>/dev/null || true
}
trap cleanup EXIT
. scripts/netns.sh
make_netns "$ns" 10.213.0
export CYCLONEDDS_URI='<CycloneDDS><Domain><General><Interfaces><NetworkInterface name="dds0" multicast="true"/></Interfaces></General></Domain></CycloneDDS>'
# (Background jobs start `ip netns exec` directly, not through a function, so that `$!` is the
# node itself, which then gets the SIGINT.)
inns() { ip netns exec "$ns" "$@"; }
total=0
count() { # adds the "N checks passed" of a log to the total
  local n; n=$(grep -Eo '[0-9]+ checks passed' "$1" | awk '{s += $1} END {print s + 0}')
  total=$((total + n))
}

echo "== 1. controller vs Cyclone DDS"
ip netns exec "$ns" env ROS_DOMAIN_ID=17 $B ros2 control --drones 4 --run-for 200 --record "$work/control-peer.mcap" \
  > "$work/control-peer.mcap.log" 2>&1 &
node=$!; pids+=("$node")
inns "$venv/bin/python" crates/ros2/tests/cyclone_peer.py 17 | tee "$work/peer.log"
kill -INT "$node"; wait "$node"
inns "$venv/bin/python" crates/ros2/tests/check_recording.py "$work/control-peer.mcap" | tee -a "$work/peer.log"
count "$work/peer.log"
echo "== 1b. per-drone control of 100 drones played by Cyclone: all heard, circle reached, separation kept"
ip netns exec "$ns" env ROS_DOMAIN_ID=18 $B ros2 control --drones 100 --run-for 200 > "$work/control-fleet.log" 2>&1 &
node=$!; pids+=("$node")
inns "$venv/bin/python" crates/ros2/tests/cyclone_fleet_peer.py 18 100 | tee "$work/fleet.log"
kill -INT "$node"; wait "$node"
count "$work/fleet.log"

echo "== 2. the demo show over DDS: controller and simulator as two processes"
$B plan examples/seed-demo.toml --out "$work/plan" > /dev/null
$B sim examples/seed-demo.toml --out "$work/inproc" --dynamics point-mass --no-safety > /dev/null
ip netns exec "$ns" env ROS_DOMAIN_ID=18 $B ros2 sim --plan "$work/plan" --speed 2 --stamped --out "$work/dds" \
  --record "$work/sim.mcap" > "$work/sim.mcap.log" 2>&1 &
sim=$!; pids+=("$sim")
rc=0
inns env ROS_DOMAIN_ID=18 timeout 240 $B ros2 control --plan "$work/plan" --use-sim-time --stamped \
  --record "$work/control.mcap" > "$work/control.mcap.log" 2>&1 || rc=$?
kill -INT "$sim"; wait "$sim" || true
[ "$rc" = 0 ] || { echo "FAIL: the controller exited with $rc"; exit 1; }
"$venv/bin/python" crates/ros2/tests/check_show.py "$work/plan" "$work/dds" "$work/control.mcap.log" \
  "$work/inproc" "$work/sim.mcap" "$work/control.mcap" | tee "$work/show.log"
count "$work/show.log"

echo "== 2b. the same show on swarm topics (one PoseArray and one TwistArray for the fleet)"
ip netns exec "$ns" env ROS_DOMAIN_ID=19 $B ros2 sim --plan "$work/plan" --speed 2 --swarm-topics --out "$work/dds-swarm" \
  --record "$work/sim-swarm.mcap" > "$work/sim-swarm.mcap.log" 2>&1 &
sim=$!; pids+=("$sim")
inns env ROS_DOMAIN_ID=19 timeout 300 $B ros2 control --plan "$work/plan" --use-sim-time --swarm-topics \
  --record "$work/control-swarm.mcap" > "$work/control-swarm.mcap.log" 2>&1
kill -INT "$sim"; wait "$sim"
"$venv/bin/python" crates/ros2/tests/check_show.py "$work/plan" "$work/dds-swarm" "$work/control-swarm.mcap.log" \
  "$work/inproc" "$work/sim-swarm.mcap" "$work/control-swarm.mcap" | tee "$work/show-swarm.log"
count "$work/show-swarm.log"

echo "== 2c. headings over DDS: the controller's angular.z turns the simulated drones with the plan"
$B plan examples/heading.toml --out "$work/heading" > /dev/null 2>&1
ip netns exec "$ns" env ROS_DOMAIN_ID=20 $B ros2 sim --plan "$work/heading" --speed 2 --out "$work/dds-heading" \
  > "$work/sim-heading.log" 2>&1 &
sim=$!; pids+=("$sim")
rc=0
inns env ROS_DOMAIN_ID=20 timeout 240 $B ros2 control --plan "$work/heading" --use-sim-time \
  > "$work/control-heading.log" 2>&1 || rc=$?
kill -INT "$sim"; wait "$sim" || true
[ "$rc" = 0 ] || { echo "FAIL: the controller exited with $rc"; tail -5 "$work/control-heading.log"; exit 1; }
"$venv/bin/python" crates/ros2/tests/check_headings.py "$work/heading" "$work/dds-heading" \
  "$work/control-heading.log" | tee "$work/headings.log"
count "$work/headings.log"

echo "== 3. aeroswarm launch: fifty agent processes and the controller; one agent killed mid-show"
$B plan examples/ros2/fifty.toml --out "$work/fifty" > /dev/null
sed -e "s|out/fifty-plan/control.mcap|$work/gapfill.mcap|; s|out/fifty-plan|$work/fifty|g; s|domain = 43|domain = 19|" \
  examples/ros2/fifty.launch.toml > "$work/fifty.launch.toml"
# The controller gives up after --start-timeout (in the launch file); `timeout` bounds the rest.
ip netns exec "$ns" timeout 600 $B launch "$work/fifty.launch.toml" > "$work/launch.log" 2>&1 &
launch=$!; pids+=("$launch")
started=
for _ in $(seq 1 700); do
  if grep -q '"show_started"' "$work/launch.log"; then started=1; break; fi
  kill -0 "$launch" 2>/dev/null || break
  sleep 0.5
done
if [ -z "$started" ]; then
  echo "FAIL: the fifty-agent show did not start; the end of the launch log:"; tail -n 30 "$work/launch.log"; exit 1
fi
sleep 10
victim=$(grep -Eo 'started agent_3 \(pid [0-9]+' "$work/launch.log" | grep -Eo '[0-9]+$')
echo "killing agent_3 (pid $victim) 10 s into the show"
kill -9 "$victim"
wait "$launch"
"$venv/bin/python" crates/ros2/tests/check_gapfill.py "$work/launch.log" "$work/gapfill.mcap" 3 50 2.0 0.75 \
  | tee "$work/gapfill.log"
count "$work/gapfill.log"
# The same plan folder with its trajectories written out again (other bytes): the controller
# refuses it (exit 4, certificate not bound) before it creates a DDS participant.
cp -r "$work/fifty" "$work/fifty-tampered"
"$venv/bin/python" -c 'import json, sys; p = sys.argv[1]; json.dump(json.load(open(p)), open(p, "w"), indent=1)' \
  "$work/fifty-tampered/trajectories.json"
set +e
inns env ROS_DOMAIN_ID=23 $B ros2 control --plan "$work/fifty-tampered" --run-for 5 > "$work/tampered.log" 2>&1
rc=$?
set -e
if [ "$rc" -eq 4 ] && grep -q "certificate.json is not the certificate of this trajectories.json" "$work/tampered.log"; then
  echo "ok: ros2 control --plan refuses a folder whose certificate is of other trajectories (exit 4)"
  echo "ros2 tampered plan: 1 checks passed" > "$work/tampered.count"
  count "$work/tampered.count"
else
  echo "FAIL: ros2 control --plan on a tampered folder: exit $rc"; cat "$work/tampered.log"; exit 1
fi
# With nobody flying it, the show cannot start: --start-timeout ends the controller (exit 5)
# with what it waited for.
set +e
inns env ROS_DOMAIN_ID=23 timeout 60 $B ros2 control --plan "$work/fifty" --start-timeout 3 > "$work/no-fleet.log" 2>&1
rc=$?
set -e
if [ "$rc" -eq 5 ] && grep -q '"event":"start_timed_out","reason":"no pose from /drone_0 yet (0 publisher(s) of /drone_0/pose discovered)"' "$work/no-fleet.log" \
  && grep -q "did not start within --start-timeout: no pose from /drone_0 yet" "$work/no-fleet.log"; then
  echo "ok: ros2 control --start-timeout 3 without a fleet ends with exit 5, saying it had no pose from /drone_0 and discovered no publisher of it"
  echo "ros2 start timeout: 1 checks passed" > "$work/no-fleet.count"
  count "$work/no-fleet.count"
else
  echo "FAIL: ros2 control --start-timeout without a fleet: exit $rc"; cat "$work/no-fleet.log"; exit 1
fi

echo "== 3b. lean agents: no parameter services, no /rosout (how the fifty-agent launch runs them)"
ip netns exec "$ns" env ROS_DOMAIN_ID=27 $B ros2 agent --id 0 --start 0,0,1 --run-for 60 \
  > "$work/agent-default.log" 2>&1 &
fat=$!; pids+=("$fat")
ip netns exec "$ns" env ROS_DOMAIN_ID=27 $B ros2 agent --id 1 --start 3,0,1 --run-for 60 \
  --no-parameter-services --ros-args --disable-rosout-logs > "$work/agent-lean.log" 2>&1 &
lean=$!; pids+=("$lean")
inns "$venv/bin/python" crates/ros2/tests/endpoints_peer.py 27 | tee "$work/endpoints.log"
kill -INT "$fat" "$lean"; wait "$fat" "$lean"
count "$work/endpoints.log"

echo "== 4. the domain bridge"
ip netns exec "$ns" $B ros2 bridge --from 21 --to 22 --topics /chatter:std_msgs/msg/String --run-for 90 \
  > "$work/bridge.log" 2>&1 &
bridge=$!; pids+=("$bridge")
inns "$venv/bin/python" crates/ros2/tests/bridge_peer.py 21 22 23 | tee "$work/bridge-peer.log"
kill -INT "$bridge"; wait "$bridge"
fwd=$(grep -Eo 'bridge: forwarded \[[0-9]+\]' "$work/bridge.log" | grep -Eo '[0-9]+')
probes=$(grep -Eo 'after [0-9]+\)' "$work/bridge-peer.log" | grep -Eo '[0-9]+')
[ "$fwd" -ge 50 ] && [ "$fwd" -le $((50 + probes)) ] || { echo "FAIL: the bridge forwarded $fwd (50 + at most $probes probes)"; exit 1; }
echo "ok: the bridge reports $fwd forwarded (50 messages and probes)"
total=$((total + 1))
count "$work/bridge-peer.log"
echo "== 4b. the bridge from a domain_bridge file: QoS from the source, reversed, both ways, remapped"
ip netns exec "$ns" $B ros2 bridge examples/ros2/bridge.yaml --run-for 120 > "$work/bridge-file.log" 2>&1 &
fbridge=$!; pids+=("$fbridge")
inns "$venv/bin/python" crates/ros2/tests/bridge_file_peer.py 21 22 "$work/bridge-file.log" | tee "$work/bridge-file-peer.log"
kill -INT "$fbridge"; wait "$fbridge"
grep -q "of its own not sent back" "$work/bridge-file.log" || { echo "FAIL: the bridge did not report"; exit 1; }
count "$work/bridge-file-peer.log"
echo "== 5. ground robots about a moving centre (simulator, controller, Cyclone peer)"
ip netns exec "$ns" env ROS_DOMAIN_ID=24 $B ros2 sim --ground --drones 5 --spacing 2 --height 0 \
  > "$work/ground-sim.log" 2>&1 &
gsim=$!; pids+=("$gsim")
ip netns exec "$ns" env ROS_DOMAIN_ID=24 $B ros2 control --ground --drones 5 --spacing 2 \
  > "$work/ground-control.log" 2>&1 &
gctl=$!; pids+=("$gctl")
inns "$venv/bin/python" crates/ros2/tests/ground_peer.py 24 5 2.0 | tee "$work/ground.log"
kill -INT "$gsim" "$gctl"; wait "$gsim" "$gctl"
count "$work/ground.log"
echo "== 6. live coordination: the scenario player's topics into the coop nodes, judged by Cyclone"
# Offline figures first (same seeds); then player -> topics -> coop nodes -> topics -> Cyclone.
$B coop localize examples/coop/localize.toml --out "$work/coop-localize" > /dev/null
$B coop map examples/coop/map.toml --out "$work/coop-map" > /dev/null
$B coop allocate examples/coop/allocate-ros2.toml --out "$work/coop-allocate" > /dev/null
# localize: the ten robots' filters in two nodes of five, talking over /robot_i/swarm_pose.
ip netns exec "$ns" env ROS_DOMAIN_ID=26 $B ros2 coop localize --robots 10 --host 0-4 --run-for 300 \
  > "$work/coop-localize-a.log" 2>&1 &
la=$!; pids+=("$la")
ip netns exec "$ns" env ROS_DOMAIN_ID=26 $B ros2 coop localize --robots 10 --host 5-9 --run-for 300 \
  --ros-args -r __node:=coop_localize_b > "$work/coop-localize-b.log" 2>&1 &
lb=$!; pids+=("$lb")
inns "$venv/bin/python" crates/ros2/tests/coop_live_peer.py 26 localize "$work/coop-localize/report.json" 10 1200 \
  > "$work/coop-localize-peer.log" 2>&1 &
peer=$!; pids+=("$peer")
sleep 3
ip netns exec "$ns" env ROS_DOMAIN_ID=26 $B ros2 play localize examples/coop/localize.toml --speed 10 \
  --run-for 300 --record "$work/play-localize.mcap" > "$work/play-localize.log" 2>&1 &
pl=$!; pids+=("$pl")
wait "$peer" || { cat "$work/coop-localize-peer.log"; exit 1; }
cat "$work/coop-localize-peer.log"
# The node's settings as ROS 2 parameters, through the rcl_interfaces services.
inns "$venv/bin/python" crates/ros2/tests/params_peer.py 26 coop_localize robots=10 "host=['0-4']" \
  run_for=300.0 kind="'localize'" | tee "$work/params.log"
count "$work/params.log"
kill -INT "$la" "$lb" "$pl"; wait "$la" "$lb" "$pl"
grep -h "steps," "$work/coop-localize-a.log" "$work/coop-localize-b.log"
count "$work/coop-localize-peer.log"
# map: both robots' scans into one mapper, merged with the known start poses, then with robot
# 1's estimated from the maps.
d=27
for mode in known estimated; do
  d=$((d + 1))
  if [ "$mode" = known ]; then poses=(--init-pose=-6,-6,0 --init-pose=5,3,0.7); else poses=(--init-pose=-6,-6,0); fi
  ip netns exec "$ns" env ROS_DOMAIN_ID=$d $B ros2 coop map --robots 2 "${poses[@]}" --run-for 300 \
    > "$work/coop-map-$mode.log" 2>&1 &
  cm=$!; pids+=("$cm")
  inns "$venv/bin/python" crates/ros2/tests/coop_live_peer.py $d map "$work/coop-map/report.json" 2 $mode \
    > "$work/coop-map-$mode-peer.log" 2>&1 &
  peer=$!; pids+=("$peer")
  sleep 2
  ip netns exec "$ns" env ROS_DOMAIN_ID=$d $B ros2 play map examples/coop/map.toml --speed 4 --run-for 300 \
    > "$work/play-map-$mode.log" 2>&1 &
  pm=$!; pids+=("$pm")
  wait "$peer" || { cat "$work/coop-map-$mode-peer.log"; exit 1; }
  cat "$work/coop-map-$mode-peer.log"
  kill -INT "$cm" "$pm"; wait "$cm" "$pm"
  count "$work/coop-map-$mode-peer.log"
done
# allocate: CBBA over DDS, robot 3 in a node of its own that the peer kills (no goodbye) once
# the first allocation settles; 5 tasks arrive 25 s after the first 60.
ip netns exec "$ns" env ROS_DOMAIN_ID=30 $B ros2 coop allocate --robots 12 --host 0-2,4-11 --run-for 300 \
  --record "$work/coop-allocate.mcap" > "$work/coop-allocate-a.log" 2>&1 &
aa=$!; pids+=("$aa")
ip netns exec "$ns" env ROS_DOMAIN_ID=30 $B ros2 coop allocate --robots 12 --host 3 --run-for 300 \
  --ros-args -r __node:=coop_allocate_3 > "$work/coop-allocate-3.log" 2>&1 &
a3=$!; pids+=("$a3")
ip netns exec "$ns" env ROS_DOMAIN_ID=30 $B ros2 play allocate examples/coop/allocate-ros2.toml \
  --arrive-after 25 --run-for 300 > "$work/play-allocate.log" 2>&1 &
pa=$!; pids+=("$pa")
inns "$venv/bin/python" crates/ros2/tests/coop_live_peer.py 30 allocate "$work/coop-allocate/report.json" 12 "$a3" 3 \
  | tee "$work/coop-allocate-peer.log"
kill -INT "$aa" "$pa"; wait "$aa" "$pa"; wait "$a3" || true
grep -h "stable for" "$work/coop-allocate-a.log" | tail -1
count "$work/coop-allocate-peer.log"
echo "== 6b. a stock ros2 launch file: ros/aeroswarm/launch/team.launch.xml, as launch_ros runs it"
# The nodes get what launch_ros appends: --ros-args with __node, __ns, a parameters file and a
# remap; a Cyclone peer checks the namespace, the remap and the parameter took effect.
"$venv/bin/python" crates/ros2/tests/launch_ros_argv.py ros/aeroswarm/launch/team.launch.xml ros/aeroswarm "$work" \
  > "$work/team.argv"
cat "$work/team.argv"
k=0
while read -r line; do
  k=$((k + 1))
  mapfile -t argv < <("$venv/bin/python" -c 'import json, sys; print("\n".join(json.loads(sys.argv[1])))' "$line")
  ip netns exec "$ns" env ROS_DOMAIN_ID=31 AEROSWARM="$B" "${argv[@]}" > "$work/team-$k.log" 2>&1 &
  pids+=("$!"); team+=("$!")
done < "$work/team.argv"
inns "$venv/bin/python" crates/ros2/tests/rosargs_peer.py 31 "$work/team-2.log" | tee "$work/rosargs.log"
kill -INT "${team[@]}"; wait "${team[@]}" || true
count "$work/rosargs.log"
echo "== 7. the interface package ros/aeroswarm against the recordings (rosbags)"
"$venv/bin/python" crates/ros2/tests/check_interfaces.py ros/aeroswarm "$work/control-swarm.mcap" \
  "$work/coop-allocate.mcap" "$work/play-localize.mcap" "$work/control.mcap" | tee "$work/interfaces.log"
count "$work/interfaces.log"
echo "ros2 total: $total checks passed"
