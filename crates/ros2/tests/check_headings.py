"""Checks the headings of a show flown over DDS (aeroswarm ros2 control + aeroswarm ros2 sim)
against the plan's yaw tracks: the controller turns each drone with `angular.z` (REP 103:
counter-clockwise about up), the simulator node turns it, and the heading it flew must follow
the planned one.

usage: check_headings.py PLAN_DIR DDS_DIR CONTROL_LOG

- PLAN_DIR/trajectories.json: per drone `yaw`, rest-to-rest blends (docs/trajectory-format.md),
  evaluated here independently;
- DDS_DIR/states.csv: what the simulator node flew (`yaw` in rad), in its own (sim) time;
- CONTROL_LOG: the controller's status lines (JSON), `show_started` gives the show's start.
"""
import bisect
import collections
import csv
import json
import math
import sys

from ros_types import check, passed  # noqa: E402


def yaw_at(track, t):
    s = track[-1]
    for p in track:
        if t <= p["t0"] + p["duration_s"]:
            s = p
            break
    u = min(max((t - s["t0"]) / s["duration_s"], 0.0), 1.0)
    return s["y0"] + (s["y1"] - s["y0"]) * u**3 * (10 - 15 * u + 6 * u * u)


def wrapped(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def main():
    plan_dir, dds_dir, control_log = sys.argv[1:4]
    events = [json.loads(l) for l in open(control_log) if l.startswith("{")]
    started = [e for e in events if e.get("event") == "show_started"]
    check(len(started) == 1, f"the controller started the show once ({len(started)})")
    t0 = started[0]["at_s"]
    traj = json.load(open(f"{plan_dir}/trajectories.json"))
    tracks = [d["yaw"] for d in traj["drones"]]
    check(all(tracks), f"the plan has a heading track for each of its {len(tracks)} drones")
    flown = collections.defaultdict(dict)
    with open(f"{dds_dir}/states.csv") as f:
        for r in csv.DictReader(f):
            flown[float(r["t"])][int(r["drone"])] = float(r["yaw"])
    times = sorted(flown)
    worst, turned, compared = (0.0, None, None), 0.0, 0
    t = 0.0
    while t <= traj["duration_s"]:
        k = bisect.bisect_left(times, t0 + t - 1e-9)
        if k >= len(times):
            break
        here = flown[times[k]]
        for d, track in enumerate(tracks):
            want = yaw_at(track, t)
            turned = max(turned, abs(want - yaw_at(track, 0.0)))
            e = abs(wrapped(here[d] - want))
            compared += 1
            if e > worst[0]:
                worst = (e, d, t)
        t += 0.5
    check(turned > 1.0, f"the plan turns its drones (up to {math.degrees(turned):.0f}° from the start)")
    check(compared >= 50 * len(tracks), f"{compared} planned headings compared with the flight")
    check(worst[0] < math.radians(5.0),
          f"every drone followed its planned heading within 5° over DDS "
          f"(worst {math.degrees(worst[0]):.2f}°, drone {worst[1]} at t = {worst[2]} s)")
    print(f"ros2 headings: {passed()} checks passed", flush=True)


if __name__ == "__main__":
    main()
