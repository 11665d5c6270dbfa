#!/usr/bin/env bash
# aeroswarm's ROS 2 node against an independent DDS (Cyclone DDS, Python), both inside a network
# namespace with no link to the outside, so discovery multicast never leaves the machine. Creates
# and removes the namespace itself (needs root, as in CI). Inside it: loopback, and a veth pair
# with both ends in the namespace (RustDDS will not use loopback for discovery); nothing in the
# namespace is connected to any other. Usage: scripts/ros2-test.sh
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/test-venv
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
if ! "$venv/bin/python" -c "import cyclonedds" 2>/dev/null; then
  echo "installing cyclonedds (Python, with its C library) into $venv"
  "$venv/bin/pip" install -q "cyclonedds==11.0.1"
fi
ns="aeroswarm-ros2-$$"
node_pid=""
cleanup() {
  [ -n "$node_pid" ] && kill "$node_pid" 2>/dev/null || true
  ip netns del "$ns" 2>/dev/null || true
}
trap cleanup EXIT
ip netns add "$ns"
ip netns exec "$ns" ip link set lo up
ip netns exec "$ns" ip link add dds0 type veth peer name dds1
ip netns exec "$ns" ip addr add 10.213.0.1/24 dev dds0
ip netns exec "$ns" ip addr add 10.213.0.2/24 dev dds1
ip netns exec "$ns" ip link set dds0 multicast on up
ip netns exec "$ns" ip link set dds1 multicast on up
ip netns exec "$ns" ip route add 224.0.0.0/4 dev dds0
export CYCLONEDDS_URI='<CycloneDDS><Domain><General><Interfaces><NetworkInterface name="dds0" multicast="true"/></Interfaces></General></Domain></CycloneDDS>'
domain=17
ip netns exec "$ns" env ROS_DOMAIN_ID=$domain target/release/aeroswarm ros2 control --drones 4 --run-for 60 \
  > target/ros2-node.log 2>&1 &
node_pid=$!
ip netns exec "$ns" "$venv/bin/python" crates/ros2/tests/cyclone_peer.py $domain
