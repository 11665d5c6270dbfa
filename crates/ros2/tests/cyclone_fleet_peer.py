"""Per-drone control of a fleet by aeroswarm's controller, the drones played by an independent
DDS (Cyclone DDS, Python): N drones on the seed's per-drone topics (/drone_i/pose out at 20 Hz,
/drone_i/cmd_vel in, each integrated as a point that follows its command), one process.

usage: cyclone_fleet_peer.py DOMAIN N
Checks: every pose writer and cmd_vel reader matched the controller's, and /swarm/status says
all_heard and all_matched for N (times printed, from the controller's start); a circle command
for all N is planned and certified; driven by cmd_vel alone, every drone reaches the circle and
no two drones come closer than the certified separation (less 0.1 m of tracking error) at any
20 Hz sample on the way.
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

RELIABLE = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.Volatile,
               Policy.History.KeepLast(10))
SEPARATION = 1.5


def closest(pos):
    """The smallest pairwise distance (a sweep along x: pairs more than the separation apart
    in x cannot be the closest below it)."""
    order = sorted(range(len(pos)), key=lambda i: pos[i][0])
    best = float("inf")
    for a in range(len(order)):
        pa = pos[order[a]]
        for b in range(a + 1, len(order)):
            pb = pos[order[b]]
            if pb[0] - pa[0] > min(best, 3 * SEPARATION):
                break
            best = min(best, math.dist(pa, pb))
    return best


def main():
    domain, n = int(sys.argv[1]), int(sys.argv[2])
    dp = DomainParticipant(domain)
    status = DataReader(dp, Topic(dp, "rt/swarm/status", String), qos=RELIABLE)
    command = DataWriter(dp, Topic(dp, "rt/formation_command", String), qos=RELIABLE)
    poses = [DataWriter(dp, Topic(dp, f"rt/drone_{i}/pose", PoseStamped), qos=RELIABLE) for i in range(n)]
    cmd_vel = [DataReader(dp, Topic(dp, f"rt/drone_{i}/cmd_vel", Twist), qos=RELIABLE) for i in range(n)]
    side = math.ceil(math.sqrt(n))
    pos = [[3.0 * (i % side), 3.0 * (i // side), 5.0] for i in range(n)]
    vel = [[0.0, 0.0, 0.0] for _ in range(n)]
    events, twists = [], 0
    low = {"m": float("inf")}

    def step(dt, track=False):
        nonlocal twists
        now = time.time()
        for i in range(n):
            for t in cmd_vel[i].take(N=20):
                if hasattr(t, "linear"):
                    vel[i] = [t.linear.x, t.linear.y, t.linear.z]
                    twists += 1
            pos[i] = [p + v * dt for p, v in zip(pos[i], vel[i])]
            poses[i].write(PoseStamped(Header(Time(int(now), int((now % 1) * 1e9)), "map"),
                                       Pose(Point(*pos[i]), Quaternion(0.0, 0.0, 0.0, 1.0))))
        for s in status.take(N=50):
            if hasattr(s, "data"):
                events.append(json.loads(s.data))
        if track:
            low["m"] = min(low["m"], closest(pos))

    def run(seconds, until=None, track=False):
        end, last = time.time() + seconds, time.time()
        while time.time() < end:
            now = time.time()
            step(now - last, track)
            last = now
            if until and until():
                return True
            time.sleep(max(0.0, 0.05 - (time.time() - now)))
        return until() if until else True

    def event(name):
        return next((e for e in events if e.get("event") == name), None)

    t0 = time.time()
    ok = run(120.0, until=lambda: event("all_heard") and event("all_matched"))
    heard, matched = event("all_heard"), event("all_matched")
    check(ok, f"the controller heard all {n} Cyclone drones and matched all {n} cmd_vel readers "
              f"(all_heard {heard and round(heard['since_start_s'], 2)} s, all_matched "
              f"{matched and round(matched['since_start_s'], 2)} s after it started; {time.time() - t0:.1f} s here)")
    # DDS matches the two ends of a topic separately: the controller's side being matched says
    # nothing of this side's yet, so wait for it (bounded) rather than look at once.
    def mine():
        return (sum(1 for r in cmd_vel if r.get_matched_publications())
                + sum(1 for w in poses if w.get_matched_subscriptions()))
    t1 = time.time()
    run(30.0, until=lambda: mine() == 2 * n)
    check(mine() == 2 * n, f"every pose writer and cmd_vel reader of the peer matched ({mine()} of {2 * n}, "
                           f"{time.time() - t1:.1f} s after the controller said so)")
    run(1.2)
    radius = max(10.0, 1.2 * n * SEPARATION / (2 * math.pi))
    centre = [15.0, 15.0, 10.0]
    command.write(String(json.dumps({"pattern_type": "circle", "scale": radius, "center": centre, "transition_s": 12.0})))
    check(run(15.0, until=lambda: event("planned") or event("rejected")) and event("planned"),
          f"the circle for {n} drones is planned ({event('planned') or event('rejected')})")
    planned = event("planned")
    check(planned["certified"] and planned["min_separation_m"] >= SEPARATION,
          f"certified over continuous time, closest {planned['min_separation_m']:.3f} m")
    run(planned["duration_s"] + 6.0, until=lambda: event("arrived"), track=True)
    run(1.0, track=True)
    off = max(abs(math.dist(p[:2], centre[:2]) - radius) + abs(p[2] - centre[2]) for p in pos)
    check(twists > 10 * n, f"{twists} geometry_msgs/Twist received")
    check(off < 0.3, f"driven by cmd_vel alone, every drone is on the {radius:.1f} m circle (worst {off:.3f} m off)")
    check(low["m"] >= SEPARATION - 0.1,
          f"no two drones closer than {SEPARATION - 0.1:.1f} m at any 20 Hz sample on the way (closest {low['m']:.3f} m)")
    print(f"figures: fleet n={n} all_heard_s={heard['since_start_s']:.2f} all_matched_s={matched['since_start_s']:.2f} closest_m={low['m']:.3f}", flush=True)
    print(f"ros2 fleet: {passed()} checks passed", flush=True)


if __name__ == "__main__":
    main()
