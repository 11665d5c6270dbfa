"""Checks a show flown over DDS (aeroswarm ros2 control + aeroswarm ros2 sim, two processes)
against its certified plan and against the in-process simulation of the same show.

usage: check_show.py PLAN_DIR DDS_DIR CONTROL_LOG INPROC_DIR [MCAP...]

- PLAN_DIR/trajectories.csv: the certified plan (10 Hz samples); certificate.json its closest pair;
- DDS_DIR/states.csv: what the simulator node flew (50 Hz), stamped in its own (sim) time;
- CONTROL_LOG: the controller's status lines (JSON), `show_started` gives the show's start;
- INPROC_DIR/report.json: `aeroswarm sim` of the same show (point mass, same plan).
Each MCAP given is read back with mcap_ros2 (an independent reader) and its topics, types and
counts compared with the counts the node printed (`recorded: {...}` in its log, next to it).
Prints one line per check; exits 1 on the first failure.
"""
import bisect
import collections
import csv
import json
import math
import sys

from ros_types import check, passed  # noqa: E402


def rows(path):
    with open(path) as f:
        yield from csv.DictReader(f)


def main():
    plan_dir, dds_dir, control_log, inproc_dir = sys.argv[1:5]
    mcaps = sys.argv[5:]
    events = [json.loads(l) for l in open(control_log) if l.startswith("{")]
    started = [e for e in events if e.get("event") == "show_started"]
    check(len(started) == 1, f"the controller started the show once ({len(started)})")
    t0 = started[0]["at_s"]
    finished = [e for e in events if e.get("event") == "show_finished"]
    check(len(finished) == 1 and finished[0]["drones"] == 20, f"the show finished with every drone ({finished})")
    cert = json.load(open(f"{plan_dir}/certificate.json"))
    check(cert["certified"], "the plan is certified")
    sep = cert["separation"]["horizontal_m"]
    planned_closest = cert["min_separation_m"]

    plan = collections.defaultdict(dict)
    for r in rows(f"{plan_dir}/trajectories.csv"):
        plan[round(float(r["t"]), 1)][int(r["drone"])] = (float(r["x"]), float(r["y"]), float(r["z"]))
    flown = collections.defaultdict(dict)
    for r in rows(f"{dds_dir}/states.csv"):
        flown[round(float(r["t"]), 2)][int(r["drone"])] = (float(r["x"]), float(r["y"]), float(r["z"]))
    times = sorted(flown)
    worst = (0.0, None, None)
    closest = (math.inf, None)
    compared = 0
    for t in sorted(plan):
        k = bisect.bisect_left(times, t0 + t - 1e-9)
        if k >= len(times):
            break
        here = flown[times[k]]
        compared += 1
        for d, p in plan[t].items():
            e = math.dist(p, here[d])
            if e > worst[0]:
                worst = (e, d, t)
        pts = list(here.values())
        c = min(math.dist(pts[i], pts[j]) for i in range(len(pts)) for j in range(i + 1, len(pts)))
        if c < closest[0]:
            closest = (c, t)
    duration = max(plan)
    check(compared >= 10 * duration, f"{compared} plan samples compared with the flight over {duration:.0f} s")
    check(worst[0] < 0.15, f"every drone followed its certified trajectory within 0.15 m over DDS "
                           f"(worst {worst[0]:.3f} m, drone {worst[1]} at t = {worst[2]} s)")
    check(closest[0] >= sep, f"separation kept in flight: closest {closest[0]:.3f} m at t = {closest[1]} s (limit {sep} m)")
    check(abs(closest[0] - planned_closest) < 0.05,
          f"closest approach flown over DDS {closest[0]:.3f} m vs certified {planned_closest:.3f} m (within 0.05 m)")
    inproc = json.load(open(f"{inproc_dir}/report.json"))
    ic = inproc["closest"]["distance_m"]
    check(abs(closest[0] - ic) < 0.1,
          f"closest approach over DDS {closest[0]:.3f} m vs the in-process simulation {ic:.3f} m (within 0.1 m)")
    # Where the show ends: the DDS flight, the in-process flight and the plan agree.
    last = flown[times[-1]]
    end = plan[duration]
    e = max(math.dist(end[d], last[d]) for d in end)
    check(e < 0.05, f"every drone ends where the plan ends (worst {e:.3f} m)")
    inproc_end = {}
    for r in rows(f"{inproc_dir}/states.csv"):
        inproc_end[int(r["drone"])] = (float(r["x"]), float(r["y"]), float(r["z"]))
    e = max(math.dist(inproc_end[d], last[d]) for d in end)
    check(e < 0.1, f"the DDS flight ends where the in-process simulation ends (worst {e:.3f} m)")

    from mcap.reader import make_reader
    from mcap_ros2.reader import read_ros2_messages
    for path in mcaps:
        said = None
        for line in open(path + ".log"):
            if line.startswith("recorded: "):
                said = json.loads(line[len("recorded: "):])
        check(said, f"{path}: the node reported what it recorded")
        counts, types = collections.Counter(), {}
        with open(path, "rb") as f:
            for schema, channel, _ in make_reader(f).iter_messages():
                counts[channel.topic] += 1
                types[channel.topic] = schema.name
        check(dict(counts) == said, f"{path}: {len(counts)} topics, {sum(counts.values())} messages, counts equal the node's")
        # Per-drone topics, or the swarm-topic mode's one array each way.
        swarm = "/swarm/poses" in counts
        if swarm:
            want = {"/swarm/poses": "geometry_msgs/msg/PoseArray", "/swarm/cmd_vel": "aeroswarm/msg/TwistArray",
                    "/swarm/vehicles": "std_msgs/msg/String"}
            check(not any(t.startswith("/drone_") for t in counts), f"{path}: no per-drone topics in the swarm-topic mode")
        else:
            want = {"/drone_0/pose": "geometry_msgs/msg/PoseStamped",
                    "/drone_0/cmd_vel": "geometry_msgs/msg/TwistStamped", "/swarm/vehicles": "std_msgs/msg/String"}
        for topic, ty in want.items():
            check(types.get(topic) == ty, f"{path}: {topic} is {types.get(topic)}")
        # Decoded with the schemas by mcap_ros2: three drones' topics (or the arrays) in full.
        if swarm:
            topics = list(want)
        else:
            topics = [t for t in counts if t.startswith(("/drone_0/", "/drone_7/", "/drone_19/")) or t == "/swarm/vehicles"]
        n = 0
        for m in read_ros2_messages(path, topics=topics):
            n += 1
            if m.channel.topic.endswith("/pose"):
                p = m.ros_msg.pose.position
                assert all(math.isfinite(v) for v in (p.x, p.y, p.z))
            elif m.channel.topic == "/swarm/poses":
                assert len(m.ros_msg.poses) == 20 and all(math.isfinite(q.position.z) for q in m.ros_msg.poses)
            elif m.channel.topic == "/swarm/cmd_vel":
                assert len(m.ros_msg.twists) == 20 and all(math.isfinite(w.linear.x) for w in m.ros_msg.twists)
        check(n == sum(counts[t] for t in topics), f"{path}: {n} messages of {len(topics)} topics decoded with their schemas")
    print(f"ros2 show: {passed()} checks passed", flush=True)


if __name__ == "__main__":
    main()
