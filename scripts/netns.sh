# Sourced by the DDS tests and benchmarks: `make_netns NAME NET` creates network namespace NAME
# holding only loopback and a veth pair whose both ends are inside it (NET.1 on dds0, NET.2 on
# dds1, multicast routed on dds0) — RustDDS will not discover over loopback, and nothing in the
# namespace connects to anything else, so no DDS traffic leaves the machine. Needs root.
make_netns() {
  local ns=$1 net=$2
  ip netns add "$ns"
  ip netns exec "$ns" ip link set lo up
  ip netns exec "$ns" ip link add dds0 type veth peer name dds1
  ip netns exec "$ns" ip addr add "$net.1/24" dev dds0
  ip netns exec "$ns" ip addr add "$net.2/24" dev dds1
  ip netns exec "$ns" ip link set dds0 multicast on up
  ip netns exec "$ns" ip link set dds1 multicast on up
  ip netns exec "$ns" ip route add 224.0.0.0/4 dev dds0
}
