"""Checks a show flown by separate agent processes (aeroswarm launch) in which one agent was
killed mid-show: the controller dropped it, the planner's gap-fill replanned the others
(certified), they finished the show without it, and separation was kept throughout — the last
judged independently from the poses the controller received, read back from its MCAP recording.

usage: check_gapfill.py LAUNCH_LOG CONTROL_MCAP KILLED_ID DRONES HORIZONTAL[,VERTICAL]

The separation is a downwash ellipsoid when VERTICAL differs (HORIZONTAL across, VERTICAL
above and below): a pair keeps it when (dx² + dy²)/H² + dz²/V² ≥ 1.
"""
import collections
import json
import math
import sys

from ros_types import check, passed  # noqa: E402


def main():
    log, mcap, killed, n = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    sep = [float(x) for x in sys.argv[5].split(",")]
    h, v = sep[0], sep[-1]
    events = []
    for line in open(log):
        if line.startswith("[control] {"):
            events.append(json.loads(line[len("[control] "):]))
    kinds = [e["event"] for e in events]
    ready = [e for e in events if e["event"] == "ready"]
    check(len(ready) == 1 and ready[0]["separation"] == {"horizontal_m": h, "vertical_m": v},
          f"the controller took the plan's separation, {h} m across and {v} m vertically ({ready})")
    check("show_started" in kinds, "the show started once every agent was up")
    start = kinds.index("show_started") if "show_started" in kinds else len(kinds)
    # Before the start a drone silenced by the discovery burst is dropped and rejoins when heard
    # again (nothing was planned for it yet); the show starts only with every drone in.
    before = collections.Counter()
    for e in events[:start]:
        if e["event"] in ("dropped", "rejoined"):
            before[e["drone"]] += 1 if e["event"] == "dropped" else -1
    check(all(c == 0 for c in before.values()),
          f"every drone dropped before the start rejoined before it ({dict(before)})")
    dropped = [e for e in events[start:] if e["event"] == "dropped"]
    check([e["drone"] for e in dropped] == [killed], f"the killed agent (drone {killed}) and only it was dropped in the show ({dropped})")
    replanned = [e for e in events if e["event"] == "replanned"]
    check(len(replanned) == 1 and replanned[0]["certified"] and replanned[0]["fly_on"] == n - 1,
          f"the gap-fill replan was certified for the {n - 1} others ({replanned})")
    fin = [e for e in events if e["event"] == "show_finished"]
    check(len(fin) == 1 and fin[0]["drones"] == n - 1, f"the show finished with {n - 1} drones ({fin})")
    check(fin[0]["max_error_m"] < 0.2, f"the others ended on the gap-filled formation (worst {fin[0]['max_error_m']:.3f} m)")
    check("launch: stopped (control ended)" in open(log).read(), "the launch stopped every node when the controller ended")

    from mcap_ros2.reader import read_ros2_messages
    # Poses as the controller received them, binned at 20 ms of its own (receive) clock.
    bins = collections.defaultdict(dict)
    last_seen = {}
    for m in read_ros2_messages(mcap, topics=[f"/drone_{i}/pose" for i in range(n)]):
        d = int(m.channel.topic.split("/")[1].split("_")[1])
        p = m.ros_msg.pose.position
        b = m.log_time_ns // 20_000_000
        bins[b][d] = (p.x, p.y, p.z)
        last_seen[d] = b
    check(len(last_seen) == n, f"poses of all {n} drones were recorded")
    end = max(last_seen.values())
    check(end - last_seen[killed] > 250, f"the killed drone went silent {0.02 * (end - last_seen[killed]):.1f} s before the end")
    def clearance(a, b):
        dx, dy, dz = (a[k] - b[k] for k in range(3))
        return math.sqrt((dx * dx + dy * dy) / (h * h) + dz * dz / (v * v))

    closest = (math.inf, None)
    for b, pts in bins.items():
        live = [p for d, p in pts.items() if d != killed or b <= last_seen[killed]]
        for i in range(len(live)):
            for j in range(i + 1, len(live)):
                c = clearance(live[i], live[j])
                if c < closest[0]:
                    closest = (c, b)
    check(closest[0] >= 1.0, f"separation kept among the live drones throughout: smallest clearance {closest[0]:.3f} "
          f"({h} m across, {v} m vertically)")
    print(f"ros2 gap-fill: {passed()} checks passed", flush=True)


if __name__ == "__main__":
    main()
