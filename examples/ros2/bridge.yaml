# A bridge between DDS domains 21 and 22, in the format of ROS 2's domain_bridge:
#   aeroswarm ros2 bridge examples/ros2/bridge.yaml
# Each topic crosses A→B unless `reversed` (B→A) or `bidirectional`; `remap` names it on the
# far side; `qos` fixes reliability, durability and depth, otherwise the bridge takes what the
# source's writers offer once discovery has seen one (so best-effort /clock crosses).
# scripts/ros2-test.sh runs this file with Cyclone DDS peers in both domains.
name: team_bridge
from_domain: 21
to_domain: 22
topics:
  clock:
    type: rosgraph_msgs/msg/Clock
  back:
    type: std_msgs/msg/String
    reversed: true
  both:
    type: std_msgs/msg/String
    bidirectional: true
    remap: /both_b
