"""Reads an MCAP recording of the controller (aeroswarm ros2 control --record) with mcap_ros2,
an independent reader: every message decodes with its schema, topics and types are the ROS
ones, and the counts per topic equal what the node said it recorded (PATH.log, `recorded: `).

usage: check_recording.py PATH
"""
import collections
import json
import sys

from mcap_ros2.reader import read_ros2_messages

from ros_types import check, passed  # noqa: E402


path = sys.argv[1]
said = None
for line in open(path + ".log"):
    if line.startswith("recorded: "):
        said = json.loads(line[len("recorded: "):])
check(said, f"{path}: the node reported what it recorded")
counts, types, status = collections.Counter(), {}, []
for m in read_ros2_messages(path):
    counts[m.channel.topic] += 1
    types[m.channel.topic] = m.schema.name
    if m.channel.topic == "/swarm/status":
        status.append(json.loads(m.ros_msg.data))
check(dict(counts) == said, f"{sum(counts.values())} messages on {len(counts)} topics decoded, counts equal the node's")
want = {"/formation_command": "std_msgs/msg/String", "/swarm/status": "std_msgs/msg/String",
        "/drone_0/pose": "geometry_msgs/msg/PoseStamped", "/drone_3/cmd_vel": "geometry_msgs/msg/Twist",
        "/drone_2/planned_path": "nav_msgs/msg/Path"}
for topic, ty in want.items():
    check(types.get(topic) == ty, f"{topic} recorded as {ty} ({types.get(topic)})")
check(any(s.get("event") == "rejected" for s in status) and any(s.get("event") == "planned" for s in status),
      "the recorded /swarm/status holds the rejected and the planned commands")
# QoS as `ros2 bag play` reads it (rosbags parses the channels' offered_qos_profiles): the
# node's own writers with their history, the peer's (discovered) writers without it.
from pathlib import Path  # noqa: E402

from rosbags.interfaces import QosDurability, QosHistory, QosReliability  # noqa: E402
from rosbags.rosbag2 import Reader  # noqa: E402

with Reader(Path(path)) as bag:
    qos = {c.topic: c.ext.offered_qos_profiles for c in bag.connections}
own = qos.get("/swarm/status", [])
check(len(own) == 1 and own[0].history == QosHistory.KEEP_LAST and own[0].depth == 10
      and own[0].reliability == QosReliability.RELIABLE and own[0].durability == QosDurability.VOLATILE,
      f"/swarm/status offers what the node's writer does: reliable, volatile, keep last 10 ({own})")
peer = qos.get("/drone_0/pose", [])
check(len(peer) == 1 and peer[0].history == QosHistory.UNKNOWN and peer[0].reliability == QosReliability.RELIABLE,
      f"/drone_0/pose offers what the Cyclone peer's writer does: reliable, history unknown to discovery ({peer})")
print(f"ros2 recording: {passed()} checks passed", flush=True)
