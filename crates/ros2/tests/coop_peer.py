"""The coordination scenarios on ROS 2 (`aeroswarm ros2 coop ...`), read by an independent DDS
(Cyclone DDS, Python): every topic decodes, and what arrives matches what the scenario computed.

usage: coop_peer.py DOMAIN map|allocate|localize NODE_LOG [REPORT_JSON of `aeroswarm coop KIND`]
  map:      /swarm/map's known cells equal the report's `known_cells`; every robot's scans
            (720 beams) and map arrive; values are -1 or 0..100.
  allocate: every task arrives on /swarm/task with the winner of the node's CBBA routes;
            the failed robot wins nothing; routes and bids equal `aeroswarm coop allocate`'s.
  localize: /robot_i/odom and /robot_i/swarm_pose from every robot, covariances positive.
"""
import json
import math
import sys
import time

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from ros_types import *  # noqa: F401,F403 (the message types and check)



def collect(readers, seconds, done):
    end = time.time() + seconds
    got = {k: [] for k in readers}
    while time.time() < end:
        for k, r in readers.items():
            # (InvalidSample: instance state changes, e.g. a writer leaving)
            got[k] += [m for m in r.take(N=200) if hasattr(m, "header")]
        if done(got):
            break
        time.sleep(0.05)
    return got


def main():
    domain, kind, node_log = int(sys.argv[1]), sys.argv[2], sys.argv[3]
    qos = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.Volatile,
              Policy.History.KeepLast(10))
    be = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(10))
    dp = DomainParticipant(domain)
    if kind == "map":
        report = json.load(open(sys.argv[4]))
        # Maps are latched as map_server and map_merge publish them: a reader asking for
        # transient local (keep last 1) matches only a transient-local writer (DDS 2.2.3.4).
        latched = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.TransientLocal,
                      Policy.History.KeepLast(1))
        readers = {"merged": DataReader(dp, Topic(dp, "rt/swarm/map", OccupancyGrid), qos=latched)}
        for i in range(2):
            readers[f"map{i}"] = DataReader(dp, Topic(dp, f"rt/robot_{i}/map", OccupancyGrid), qos=latched)
            readers[f"scan{i}"] = DataReader(dp, Topic(dp, f"rt/robot_{i}/scan", LaserScan), qos=be)
        got = collect(readers, 90, lambda g: all(g.values()))
        check(all(got.values()), f"/swarm/map and both robots' maps (read transient local, keep last 1) and scans arrived ({ {k: len(v) for k, v in got.items()} })")
        # A reader that joins late gets the last map at once (the writer keeps it for late
        # joiners), not at the next once-a-second publish.
        t = time.time()
        late = DataReader(dp, Topic(dp, "rt/swarm/map", OccupancyGrid), qos=latched)
        first = None
        while time.time() - t < 5 and first is None:
            if [m for m in late.take(N=1) if hasattr(m, "header")]:
                first = time.time() - t
            time.sleep(0.005)
        check(first is not None, f"a late /swarm/map reader got the latched map ({first if first is None else round(first, 3)} s after joining)")
        m = got["merged"][-1]
        check(len(m.data) == m.info.width * m.info.height and abs(m.info.resolution - 0.1) < 1e-6,
              f"the merged grid is {m.info.width}×{m.info.height} at {m.info.resolution:.2f} m")
        check(all(v == -1 or 0 <= v <= 100 for v in m.data), "cells are -1 (unknown) or 0–100")
        known = sum(1 for v in m.data if v >= 0)
        check(known == report["known_cells"], f"known cells of /swarm/map equal the scenario's ({known} vs {report['known_cells']})")
        s = got["scan0"][-1]
        check(len(s.ranges) == 720 and abs(s.angle_increment - 2 * math.pi / 720) < 1e-6 and s.header.frame_id == "robot_0/laser",
              f"robot 0's LaserScan: {len(s.ranges)} beams, increment {s.angle_increment:.5f} rad")
    elif kind == "allocate":
        routes = None
        for line in open(node_log):
            if line.startswith("cbba routes: "):
                routes = json.loads(line[len("cbba routes: "):])
        check(routes is not None, "the node printed its CBBA routes")
        n_tasks = 65
        readers = {"task": DataReader(dp, Topic(dp, "rt/swarm/task", SwarmTask), qos=qos)}
        got = collect(readers, 90, lambda g: len({t.task_id for t in g["task"]}) >= n_tasks)
        tasks = {t.task_id: t for t in got["task"]}
        check(sorted(tasks) == list(range(n_tasks)), f"all {n_tasks} tasks arrived on /swarm/task ({len(tasks)})")
        winner = {t: r for r, route in enumerate(routes) for t in route}
        check(all(tasks[t].winner == winner.get(t, -1) for t in tasks), "every task's winner is its CBBA route's robot")
        check(all(tasks[t].winner != 3 for t in tasks), "the failed robot 3 wins nothing")
        report = json.load(open(sys.argv[4]))
        check(report["cbba_routes"] == routes, "the node's CBBA routes equal `aeroswarm coop allocate`'s (same seed)")
        worst = max(abs(tasks[t].bid - report["cbba_bids"][t]) for t in tasks)
        check(worst < 1e-9, f"every bid is the task's marginal score in its route, as the scenario computed (worst {worst:.1e})")
        check(all(tasks[t].bid == 0 for t in tasks if tasks[t].winner < 0), "open tasks carry no bid")
    else:
        readers = {}
        for i in range(10):
            readers[f"odom{i}"] = DataReader(dp, Topic(dp, f"rt/robot_{i}/odom", Odometry), qos=qos)
            readers[f"est{i}"] = DataReader(dp, Topic(dp, f"rt/robot_{i}/swarm_pose", PoseWithCovarianceStamped), qos=qos)
        got = collect(readers, 90, lambda g: all(len(v) >= 5 for v in g.values()))
        check(all(len(v) >= 5 for v in got.values()), f"odom and swarm_pose from all 10 robots ({min(len(v) for v in got.values())}+ each)")
        e = got["est0"][-1].pose.covariance
        check(e[0] > 0 and e[7] > 0 and abs(e[1] - e[6]) < 1e-12 and e[0] * e[7] >= e[1] ** 2,
              f"robot 0's cooperative covariance is symmetric positive definite (σx² {e[0]:.4f}, σy² {e[7]:.4f})")
    print(f"ros2 coop {kind}: {passed()} checks passed", flush=True)


if __name__ == "__main__":
    main()
