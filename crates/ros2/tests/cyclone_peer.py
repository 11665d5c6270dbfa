"""An independent DDS peer (Eclipse Cyclone DDS, Python binding) for aeroswarm's ROS 2 node.

Run inside a network namespace with only loopback (scripts/ros2-test.sh does it). It plays four
drones: publishes /drone_i/pose from its own integration of the /drone_i/cmd_vel it receives,
sends /formation_command (a bad one, then the seed's circle), and checks what the node answers
on /swarm/status and /drone_i/planned_path, and that the drones, driven only by cmd_vel, reach the
certified circle. Prints one line per check; exits 1 on the first failure.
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

N = 4


def main():
    domain = int(sys.argv[1]) if len(sys.argv) > 1 else 0
    qos = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.Volatile,
              Policy.History.KeepLast(10))
    dp = DomainParticipant(domain)
    status = DataReader(dp, Topic(dp, "rt/swarm/status", String), qos=qos)
    command = DataWriter(dp, Topic(dp, "rt/formation_command", String), qos=qos)
    poses = [DataWriter(dp, Topic(dp, f"rt/drone_{i}/pose", PoseStamped), qos=qos) for i in range(N)]
    cmd_vel = [DataReader(dp, Topic(dp, f"rt/drone_{i}/cmd_vel", Twist), qos=qos) for i in range(N)]
    paths = [DataReader(dp, Topic(dp, f"rt/drone_{i}/planned_path", Path), qos=qos) for i in range(N)]

    pos = [[3.0 * i, 0.0, 5.0] for i in range(N)]
    vel = [[0.0, 0.0, 0.0] for _ in range(N)]
    got_status, got_paths, twists = [], [None] * N, 0

    def step(dt):
        nonlocal twists
        for i in range(N):
            for t in cmd_vel[i].take(N=50):
                vel[i] = [t.linear.x, t.linear.y, t.linear.z]
                twists += 1
            pos[i] = [p + v * dt for p, v in zip(pos[i], vel[i])]
            now = time.time()
            poses[i].write(PoseStamped(Header(Time(int(now), int((now % 1) * 1e9)), "map"),
                                       Pose(Point(*pos[i]), Quaternion(0.0, 0.0, 0.0, 1.0))))
            for p in paths[i].take(N=10):
                got_paths[i] = p
        for s in status.take(N=20):
            got_status.append(json.loads(s.data))

    def run(seconds, until=None):
        end = time.time() + seconds
        while time.time() < end:
            step(0.05)
            if until and until():
                return True
            time.sleep(0.05)
        return until() if until else True

    # Discovery: wait until the node hears us (it needs a pose from everyone) and we hear it.
    def matched():
        return (command.get_matched_subscriptions() and status.get_matched_publications()
                and all(w.get_matched_subscriptions() for w in poses)
                and all(r.get_matched_publications() for r in cmd_vel + paths))
    # Discovery takes a while: Cyclone was seen to match the node's nav_msgs/Path writers one
    # every 2–3 s (nested types), so allow 30 s.
    run(30.0, until=matched)
    detail = {"command": len(command.get_matched_subscriptions()), "status": len(status.get_matched_publications()),
              "poses": [len(w.get_matched_subscriptions()) for w in poses],
              "cmd_vel": [len(r.get_matched_publications()) for r in cmd_vel],
              "paths": [len(r.get_matched_publications()) for r in paths]}
    check(bool(matched()), f"every topic matched the node's (reliable, keep last 10): discovery both ways {detail}")
    run(1.0)
    command.write(String("{not json"))
    check(run(5.0, until=lambda: any(s.get("event") == "rejected" for s in got_status)),
          f"a bad command is rejected on /swarm/status and the node keeps serving ({got_status[-1:]})")
    run(1.2)  # the node takes one command a second
    centre = [4.5, 0.0, 8.0]
    command.write(String(json.dumps({"pattern_type": "circle", "scale": 5.0, "center": centre, "transition_s": 6.0})))
    check(run(8.0, until=lambda: any(s.get("event") == "planned" for s in got_status)),
          f"the seed's circle command is planned and certified ({[s for s in got_status if s.get('event') == 'planned'][:1]})")
    planned = [s for s in got_status if s.get("event") == "planned"][0]
    check(planned["certified"] and planned["min_separation_m"] >= 1.5, f"certified, closest {planned['min_separation_m']:.2f} m")
    check(run(6.0, until=lambda: all(got_paths)), f"every drone got its nav_msgs/Path ({sum(1 for p in got_paths if p)} of {N}; {twists} twists so far)")
    ends = []
    for i, p in enumerate(got_paths):
        e = p.poses[-1].pose.position
        ends.append([e.x, e.y, e.z])
        r = math.dist([e.x, e.y, e.z], centre)
        check(len(p.poses) > 5 and abs(r - 5.0) < 0.05 and p.header.frame_id == "map",
              f"drone {i}: path of {len(p.poses)} poses ends on the 5 m circle about the centre ({r:.3f} m)")
    sep = min(math.dist(ends[i], ends[j]) for i in range(N) for j in range(i + 1, N))
    check(sep >= 1.5, f"path ends are {sep:.2f} m apart at least")
    # Fly it: the drones move only by the cmd_vel they receive.
    run(9.0)
    worst = max(math.dist(pos[i], ends[i]) for i in range(N))
    check(twists > 100, f"{twists} geometry_msgs/Twist received")
    check(worst < 0.3, f"driven by cmd_vel alone, every drone reached its slot (worst {worst:.3f} m)")
    # Bad commands while the drones hold the circle: each answered with its error, nobody moves.
    bad = [
        ("{not json", "not JSON"),
        ('{"pattern_type": "no_such_shape"}', "no_such_shape"),
        (json.dumps({"pattern_type": "circle", "scale": float("nan")}), "not JSON"),
        ('{"pattern_type": "circle", "scale": 0.4, "center": [4.5, 0, 8]}', "inside the separation"),
        ('{"pattern_type": "circle", "scale": 5, "center": [500, 0, 8]}', "outside the geofence"),
        ('{"pattern_type": "circle", "scale": 150, "center": [0, 0, 8]}', "does not fit the geofence"),
        ('{"pattern_type": "circle", "scale": 5, "center": [4.5, 0, 0.2]}', "below the altitude floor"),
        ('{"pattern_type": "circle", "transition_s": -2}', "`transition_s` must be a positive"),
    ]
    for text, want in bad:
        seen = len(got_status)
        run(1.2)
        command.write(String(text))
        answered = run(5.0, until=lambda: any(s.get("event") == "rejected" for s in got_status[seen:]))
        reply = [s for s in got_status[seen:] if s.get("event") == "rejected"][:1]
        check(answered and want in reply[0]["reason"], f"{text[:60]!r} rejected: {reply[0]['reason'] if reply else None}")
    seen = len(got_status)
    run(1.2)
    command.write(String("{not json"))
    command.write(String(json.dumps({"pattern_type": "grid", "center": [0, 0, 8]})))
    run(3.0, until=lambda: sum(s.get("event") == "rejected" for s in got_status[seen:]) >= 2)
    replies = [s["reason"] for s in got_status[seen:] if s.get("event") == "rejected"]
    check(len(replies) == 2 and replies[1].startswith("rate-limited"),
          f"a second command within a second is rate-limited ({replies})")
    run(2.0)
    worst = max(math.dist(pos[i], ends[i]) for i in range(N))
    check(worst < 0.3, f"the drones held the circle through the bad commands (worst {worst:.3f} m)")
    print(f"ros2: {passed()} checks passed", flush=True)


if __name__ == "__main__":
    main()
