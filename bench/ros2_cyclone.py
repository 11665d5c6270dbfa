"""Cyclone DDS against itself on aeroswarm's per-drone interface: the figures of
bench/ros2_latency.sh for the strongest DDS peer a ROS 2 user runs (Cyclone is the DDS of Jazzy's
rmw_cyclonedds_cpp), so the two print side by side.

  fleet N:           N drones' /drone_i/pose (PoseStamped, reliable keep-last-10, 50 Hz, stamped
                     with the wall time) and /drone_i/cmd_vel readers (TwistStamped, best effort)
                     until SIGTERM (a background job of a script ignores SIGINT); then prints the pose -> cmd_vel round trip (p50, p99), the
                     delivered ratio of commands and the pose rate it kept.
  control N SECONDS: N pose readers (best effort) and cmd_vel writers (reliable); every 0.1 s
                     answers each drone's latest pose with a TwistStamped carrying its stamp;
                     prints when it had heard every drone and when every writer was matched,
                     timed from joining the domain, and runs SECONDS more.

The same topics, QoS and rates as `aeroswarm ros2 sim --stamped` and `ros2 control --stamped`.
One Python process a side: where the loop cannot keep 50 Hz for all N it says so (the pose
rate printed), which bounds what this peer measures at large N.
"""
import json
import signal
import sys
import time

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

sys.path.insert(0, __file__.rsplit("/", 2)[0] + "/crates/ros2/tests")
from ros_types import Header, Point, Pose, PoseStamped, Quaternion, Time, Twist, TwistStamped, Vector3  # noqa: E402

RELIABLE = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.Volatile,
               Policy.History.KeepLast(10))
SENSOR = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(5))


def stamp(t):
    return Time(int(t), int((t % 1) * 1e9))


def percentile(sorted_values, q):
    if not sorted_values:
        return float("nan")
    return 1e3 * sorted_values[min(len(sorted_values) - 1, int(q * len(sorted_values)))]


def stop(*_):
    raise KeyboardInterrupt


def fleet(n):
    signal.signal(signal.SIGTERM, stop)
    dp = DomainParticipant()
    poses = [DataWriter(dp, Topic(dp, f"rt/drone_{i}/pose", PoseStamped), qos=RELIABLE) for i in range(n)]
    cmds = [DataReader(dp, Topic(dp, f"rt/drone_{i}/cmd_vel", TwistStamped), qos=SENSOR) for i in range(n)]
    lat, got = [], [0] * n
    t0, tick, first = time.time(), 0, None
    try:
        while True:
            now = time.time()
            for i, w in enumerate(poses):
                w.write(PoseStamped(Header(stamp(now), "map"),
                                    Pose(Point(3.0 * i, 0.0, 5.0), Quaternion(0.0, 0.0, 0.0, 1.0))))
            for i, r in enumerate(cmds):
                for m in r.take(N=20):
                    if hasattr(m, "header"):
                        got[i] += 1
                        lat.append(time.time() - (m.header.stamp.sec + m.header.stamp.nanosec * 1e-9))
                        first = first or time.time()
            tick += 1
            time.sleep(max(0.0, t0 + tick * 0.02 - time.time()))
    except KeyboardInterrupt:
        pass
    wall = time.time() - t0
    lat.sort()
    deliv = sum(got) / (n * 10.0 * (time.time() - first)) if first else 0.0
    print("fleet: " + json.dumps({"drones": n, "pose_rate_hz": tick / wall, "p50_ms": percentile(lat, 0.5),
                                   "p99_ms": percentile(lat, 0.99), "samples": len(lat), "cmd_deliv": deliv}),
          flush=True)


def control(n, seconds):
    t0 = time.time()
    dp = DomainParticipant()
    poses = [DataReader(dp, Topic(dp, f"rt/drone_{i}/pose", PoseStamped), qos=SENSOR) for i in range(n)]
    cmds = [DataWriter(dp, Topic(dp, f"rt/drone_{i}/cmd_vel", TwistStamped), qos=RELIABLE) for i in range(n)]
    latest, heard_at, matched_at, end, tick = [None] * n, None, None, None, 0
    while (end is None and time.time() - t0 < 900) or (end is not None and time.time() < end):
        for i, r in enumerate(poses):
            for m in r.take(N=20):
                if hasattr(m, "header"):
                    latest[i] = m.header.stamp
        if heard_at is None and all(latest):
            heard_at = time.time() - t0
        if matched_at is None and all(w.get_matched_subscriptions() for w in cmds):
            matched_at = time.time() - t0
        if end is None and heard_at is not None and matched_at is not None:
            end = time.time() + seconds
        zero = Twist(Vector3(0.0, 0.0, 0.0), Vector3(0.0, 0.0, 0.0))
        for i, w in enumerate(cmds):
            if latest[i] is not None:
                w.write(TwistStamped(Header(latest[i], "map"), zero))
        tick += 1
        time.sleep(max(0.0, t0 + tick * 0.1 - time.time()))
    print("control: " + json.dumps({"drones": n, "heard_s": heard_at, "matched_s": matched_at}), flush=True)


if __name__ == "__main__":
    if sys.argv[1] == "fleet":
        fleet(int(sys.argv[2]))
    else:
        control(int(sys.argv[2]), float(sys.argv[3]))
