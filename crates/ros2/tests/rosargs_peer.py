"""A controller and a simulator started with ROS 2 arguments, as a stock `ros2 launch` starts
nodes (`--ros-args -r __ns:=/team_a -r __node:=... --params-file ... -r from:=to`), checked by an
independent DDS (Cyclone): the topics moved into the namespace (and none is left at the root),
the remapped command topic is the one served, and the parameter from the file took effect
(cmd_vel at its `rate` of 20 Hz, not the default 10).

usage: rosargs_peer.py DOMAIN CONTROL_LOG
"""
import json
import sys
import time

from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from ros_types import String, Twist, check, passed  # noqa: E402


def main():
    domain, log = int(sys.argv[1]), sys.argv[2]
    dp = DomainParticipant(domain)
    qos = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.Volatile,
              Policy.History.KeepLast(10))
    be = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(50))
    pubs = BuiltinDataReader(dp, BuiltinTopicDcpsPublication)
    cmd_vel = DataReader(dp, Topic(dp, "rt/team_a/drone_0/cmd_vel", Twist), qos=be)
    status = DataReader(dp, Topic(dp, "rt/team_a/swarm/status", String), qos=qos)
    command = DataWriter(dp, Topic(dp, "rt/team_a/cmd", String), qos=qos)
    names, end = set(), time.time() + 60
    while time.time() < end and not (command.get_matched_subscriptions() and status.get_matched_publications()
                                      and any('"all_heard"' in line for line in open(log))):
        names |= {p.topic_name for p in pubs.take(N=500) if hasattr(p, "topic_name")}
        time.sleep(0.1)
    check(any('"all_heard"' in line for line in open(log)),
          "the namespaced controller heard all three namespaced drones (all_heard)")
    # Discovery's publication records arrive on their own schedule: read them until the
    # expected ones are in (or 20 s pass), then a little longer for strays.
    want = {"rt/team_a/drone_0/pose", "rt/team_a/drone_2/cmd_vel", "rt/team_a/swarm/status", "rt/clock"}
    end = time.time() + 20
    while time.time() < end and not want <= names:
        names |= {p.topic_name for p in pubs.take(N=500) if hasattr(p, "topic_name")}
        time.sleep(0.1)
    time.sleep(1.0)
    names |= {p.topic_name for p in pubs.take(N=500) if hasattr(p, "topic_name")}
    check(want <= names, f"topics are in /team_a, /clock stays absolute ({sorted(want - names)} missing)")
    stray = sorted(n for n in names if n.startswith("rt/drone_") or n == "rt/swarm/status")
    check(not stray, f"no topic is left at the root ({stray[:3]})")
    for _ in cmd_vel.take(N=500):
        pass
    t0 = time.time()
    n = 0
    while time.time() - t0 < 4.0:
        n += len([m for m in cmd_vel.take(N=50) if hasattr(m, "linear")])
        time.sleep(0.02)
    hz = n / (time.time() - t0)
    check(16.0 < hz < 24.0, f"cmd_vel at the parameters file's rate of 20 Hz ({hz:.1f} Hz)")
    got = []
    command.write(String("not json"))
    end = time.time() + 10
    while time.time() < end and not any(s.get("event") == "rejected" for s in got):
        got += [json.loads(s.data) for s in status.take(N=20) if hasattr(s, "data")]
        time.sleep(0.05)
    check(any(s.get("event") == "rejected" for s in got),
          "a command on the remapped /team_a/cmd is answered (rejected) on /team_a/swarm/status")
    print(f"ros2 ros-args: {passed()} checks passed", flush=True)


main()
