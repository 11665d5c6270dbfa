"""Checks a show flown by separate agent processes (aeroswarm launch) in which one agent was
killed mid-show: the controller dropped it, the planner's gap-fill replanned the others
(certified), they finished the show without it, and separation was kept throughout — the last
judged independently from the poses the controller received, read back from its MCAP recording.

usage: check_gapfill.py LAUNCH_LOG CONTROL_MCAP KILLED_ID DRONES PLANNED FLOWN

PLANNED is the plan's separation, HORIZONTAL[,VERTICAL]: a downwash ellipsoid when VERTICAL
differs (HORIZONTAL across, VERTICAL above and below); a pair keeps it when
(dx² + dy²)/H² + dz²/V² ≥ 1. FLOWN (< 1) is the share of it the flight must keep, for the
tracking error of two drones (the fifty-drone show: 2.0 m planned, 0.75 of it, 1.5 m, flown).
Each drone's tracking of the path it was sent is measured and printed, and must stay within
TRACKING_GROSS (a drone flying some other path, or none, fails it).
"""
import bisect
import collections
import json
import math
import sys

from ros_types import check, passed  # noqa: E402


# Farther than this from its path, a drone is not flying it. The tracking error itself is
# printed: after the gap-fill it reaches 0.1-0.36 m at the end of the ring leg (two cores),
# 0.03 m in the other transits.
TRACKING_GROSS = 1.0
# The final leg of the show: from 2 m above the ground down to it (the planner's landing).
landing_s = 2.0


def secs(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


class Track:
    """Positions at increasing times, linearly interpolated between samples at most 0.5 s apart."""

    def __init__(self, times, points):
        self.times, self.points = times, points

    def at(self, t):
        k = bisect.bisect_left(self.times, t)
        if k < len(self.times) and self.times[k] == t:
            return self.points[k]
        if k == 0 or k == len(self.times) or self.times[k] - self.times[k - 1] > 0.5:
            return None
        w = (t - self.times[k - 1]) / (self.times[k] - self.times[k - 1])
        a, b = self.points[k - 1], self.points[k]
        return tuple(a[i] + w * (b[i] - a[i]) for i in range(3))


def pair(arg):
    sep = [float(x) for x in arg.split(",")]
    return sep[0], sep[-1]


def main():
    log, mcap, killed, n = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    (h, v), flown = pair(sys.argv[5]), float(sys.argv[6])
    track_tol = TRACKING_GROSS
    check(0.0 < flown < 1.0, f"the flight keeps {flown:.3f} of the plan's separation "
          f"({h * flown:.2f} m across, {v * flown:.2f} m vertically)")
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
    poses = collections.defaultdict(list)  # drone -> [(stamp, received, position)]
    for m in read_ros2_messages(mcap, topics=[f"/drone_{i}/pose" for i in range(n)]):
        d = int(m.channel.topic.split("/")[1].split("_")[1])
        p = m.ros_msg.pose.position
        poses[d].append((secs(m.ros_msg.header.stamp), m.log_time_ns * 1e-9, (p.x, p.y, p.z)))
    check(len(poses) == n, f"poses of all {n} drones were recorded")
    # Each agent stamps its poses on its own clock (its simulation, started with its process);
    # the recording's receive times put them on one clock, but a pose can arrive tens of
    # milliseconds after it was measured, and differently for each drone. Measurement times are
    # recovered as one-way clock synchronisation does: the smallest receive-minus-stamp of a
    # drone is its clock offset plus the shortest delivery.
    tracks = {}
    for d, got in poses.items():
        offset = min(r - s for s, r, _ in got)
        tracks[d] = Track([s + offset for s, _, _ in got], [p for _, _, p in got])
    end = max(t.times[-1] for t in tracks.values())
    silent = end - tracks[killed].times[-1]
    check(silent > 5.0, f"the killed drone went silent {silent:.1f} s before the end")

    # What the drones were told to fly: the paths the controller published (once a second, the
    # gap-filled ones after the replan), stamped on its clock, recorded by it as it sent them.
    # Republished unchanged once a second: only the first of each distinct path is decoded (the
    # Path's own stamp, the bytes before its poses, changes each time).
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    published, seen, decoders = [], set(), {}
    with open(mcap, "rb") as f:
        topics = [f"/drone_{i}/planned_path" for i in range(n)]
        for schema, channel, m in make_reader(f).iter_messages(topics=topics):
            key = (channel.topic, bytes(m.data[12:]))
            if key in seen:
                continue
            seen.add(key)
            if channel.id not in decoders:
                decoders[channel.id] = DecoderFactory().decoder_for(channel.message_encoding, schema)
            path = decoders[channel.id](m.data)
            d = int(channel.topic.split("/")[1].split("_")[1])
            published.append((d, secs(path.header.stamp), m.log_time * 1e-9,
                              [(secs(q.header.stamp), q.pose.position) for q in path.poses]))
    check(published, "the controller's planned paths were recorded")
    c_off = min(r - s for _, s, r, _ in published)
    paths = collections.defaultdict(list)  # drone -> [(sent, Track)]
    for d, s, _, pts in published:
        paths[d].append((s + c_off, Track([t + c_off for t, _ in pts], [(q.x, q.y, q.z) for _, q in pts])))
    # Tracking, airborne (the last leg sets the drones down: a drone slows as it meets the
    # ground, 3 m from any other), each pose against the path in force when it was measured.
    worst = (0.0, None, None)
    compared = collections.Counter()
    for d, tr in tracks.items():
        if d == killed:
            continue
        sent = [s for s, _ in paths[d]]
        for t, p in zip(tr.times, tr.points):
            k = bisect.bisect_right(sent, t)
            if k == 0:
                continue
            path = paths[d][k - 1][1]
            if not path.times[0] <= t <= path.times[-1] - landing_s:
                continue
            e = math.dist(p, path.at(t))
            compared[d] += 1
            if e > worst[0]:
                worst = (e, d, t - path.times[0])
    fewest = min((compared[d], d) for d in tracks if d != killed)
    check(fewest[0] >= 300, f"{sum(compared.values())} poses compared with the paths in force, at least "
          f"{fewest[0]} of each live drone (drone {fewest[1]}; at least 10 a second for 30 s)")
    check(worst[0] <= track_tol, f"every live drone followed its published path within {track_tol} m "
          f"(worst {worst[0]:.3f} m, drone {worst[1]} at t = {worst[2] or 0:.1f} s of its path)")

    def clearance(a, b):
        dx, dy, dz = (a[k] - b[k] for k in range(3))
        return math.sqrt((dx * dx + dy * dy) / (h * h) + dz * dz / (v * v))

    # Separation in flight, every 20 ms, between the drones' positions at the same instant.
    t0 = min(t.times[0] for t in tracks.values())
    closest = (math.inf, None)
    for k in range(int((end - t0) / 0.02)):
        t = t0 + 0.02 * k
        live = [p for p in (tr.at(t) for tr in tracks.values()) if p is not None]
        for i in range(len(live)):
            for j in range(i + 1, len(live)):
                c = clearance(live[i], live[j])
                if c < closest[0]:
                    closest = (c, t - t0)
    check(closest[0] >= flown, f"separation kept in flight: smallest clearance {closest[0]:.3f} of the plan's "
          f"({closest[0] * h:.2f} m across) at {closest[1] or 0:.1f} s, at least {flown:.3f} ({flown * h:.2f} m) needed")
    print(f"ros2 gap-fill: {passed()} checks passed", flush=True)


if __name__ == "__main__":
    main()
