"""Ground robots (the second seed) over DDS: `aeroswarm ros2 sim --ground` drives unicycles,
`aeroswarm ros2 control --ground` holds them in a formation about /formation_center, and this
independent peer (Cyclone DDS, Python) moves the centre and watches /robot_i/odom
(nav_msgs/Odometry). Checks: the odometry decodes in Cyclone (36-element covariances), the robots
gather about the moving centre (their centroid tracks it) at the formation's spacing, and a
shape command reshapes them into a line.

usage: ground_peer.py DOMAIN ROBOTS SPACING
"""
import json
import math
import sys
import time

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from ros_types import *  # noqa: F401,F403 (the message types and check)



def main():
    domain, n, spacing = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
    qos = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.Volatile,
              Policy.History.KeepLast(10))
    be = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(5))
    dp = DomainParticipant(domain)
    centre_w = DataWriter(dp, Topic(dp, "rt/formation_center", PoseStamped), qos=qos)
    command = DataWriter(dp, Topic(dp, "rt/formation_command", String), qos=qos)
    status = DataReader(dp, Topic(dp, "rt/swarm/status", String), qos=qos)
    odom = [DataReader(dp, Topic(dp, f"rt/robot_{i}/odom", Odometry), qos=be) for i in range(n)]
    latest = [None] * n
    got_status = []
    t0 = time.time()
    speed = 0.3

    def centre_at(t):  # a straight drive east at 0.3 m/s, heading east
        return (2.0 + speed * t, 1.0)

    def step():
        t = time.time() - t0
        cx, cy = centre_at(t)
        centre_w.write(PoseStamped(Header(Time(int(t), int((t % 1) * 1e9)), "map"),
                                   Pose(Point(cx, cy, 0.0), Quaternion(0.0, 0.0, 0.0, 1.0))))
        for i in range(n):
            for m in odom[i].take(N=20):
                latest[i] = m
        for s in status.take(N=20):
            got_status.append(json.loads(s.data))

    def run(seconds, until=None):
        end = time.time() + seconds
        while time.time() < end:
            step()
            if until and until():
                return True
            time.sleep(0.05)
        return until() if until else True

    check(run(40.0, until=lambda: all(latest) and centre_w.get_matched_subscriptions()
                                    and command.get_matched_subscriptions()),
          f"Cyclone decodes nav_msgs/Odometry from all {n} robots and the controller hears the centre")
    o = latest[0]
    check(len(o.pose.covariance) == 36 and o.child_frame_id == "robot_0/base_link" and o.header.frame_id == "map",
          f"odometry frames and covariance ({o.child_frame_id} in {o.header.frame_id})")

    def formation_error():
        t = time.time() - t0
        cx, cy = centre_at(t)
        ps = [(m.pose.pose.position.x, m.pose.pose.position.y) for m in latest]
        mx, my = sum(p[0] for p in ps) / n, sum(p[1] for p in ps) / n
        near = min(math.dist(ps[i], ps[j]) for i in range(n) for j in range(i + 1, n))
        return math.dist((mx, my), (cx, cy)), near, ps

    run(25.0)
    off, near, ps = formation_error()
    check(off < 0.35, f"the robots' centroid tracks the moving centre ({off:.3f} m off)")
    check(abs(near - spacing) < 0.25, f"neighbours are {near:.2f} m apart (spacing {spacing} m)")
    seen = len(got_status)
    command.write(String(json.dumps({"shape": "line"})))
    check(run(5.0, until=lambda: any(s.get("event") == "formation" for s in got_status[seen:])),
          "the controller takes the shape command")
    run(25.0)
    off, near, ps = formation_error()
    # A line behind the first robot, heading east: all robots on y = centre's y.
    spread_y = max(abs(p[1] - 1.0) for p in ps)
    check(off < 0.35 and spread_y < 0.3, f"they re-formed a line along the heading (centroid {off:.3f} m off, "
                                         f"{spread_y:.3f} m across)")
    print(f"ros2 ground: {passed()} checks passed", flush=True)


if __name__ == "__main__":
    main()
