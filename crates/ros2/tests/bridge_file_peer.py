"""Checks `aeroswarm ros2 bridge FILE` (a ROS 2 domain_bridge configuration) with independent
DDS participants (Cyclone DDS, Python) in domains A and B:
  /clock    A→B, published best effort (as ROS publishes it): the bridge matches the source's
            QoS from discovery, so it crosses (a reliable-only bridge would never match it);
  /back     reversed: B→A only;
  /both     bidirectional, remapped to /both_b in B: each side's messages reach the other once,
            and neither side gets its own messages back (no loop through the bridge).

usage: bridge_file_peer.py A B BRIDGE_LOG
"""
import sys
import time
from dataclasses import dataclass

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from ros_types import String, Time, check, passed  # noqa: E402


@dataclass
class Clock(IdlStruct, typename="rosgraph_msgs::msg::dds_::Clock_"):
    clock: Time


def drain(readers, seconds, until=lambda got: False):
    got = {k: [] for k in readers}
    end = time.time() + seconds
    while time.time() < end and not until(got):
        for k, r in readers.items():
            got[k] += [m for m in r.take(N=200) if hasattr(m, "data") or hasattr(m, "clock")]
        time.sleep(0.02)
    return got


def main():
    a, b, log = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
    rel = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.Volatile,
              Policy.History.KeepLast(100))
    be = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(100))
    pa, pb = DomainParticipant(a), DomainParticipant(b)
    clock_a = DataWriter(pa, Topic(pa, "rt/clock", Clock), qos=be)
    clock_b = DataReader(pb, Topic(pb, "rt/clock", Clock), qos=be)
    back_b = DataWriter(pb, Topic(pb, "rt/back", String), qos=rel)
    back_a = DataReader(pa, Topic(pa, "rt/back", String), qos=rel)
    back_a_w = DataWriter(pa, Topic(pa, "rt/back", String), qos=rel)
    back_b_r = DataReader(pb, Topic(pb, "rt/back", String), qos=rel)
    both_a_w = DataWriter(pa, Topic(pa, "rt/both", String), qos=rel)
    both_a_r = DataReader(pa, Topic(pa, "rt/both", String), qos=rel)
    both_b_w = DataWriter(pb, Topic(pb, "rt/both_b", String), qos=rel)
    both_b_r = DataReader(pb, Topic(pb, "rt/both_b", String), qos=rel)
    # Every route opens once discovery shows a source writer (QoS matched from it).
    end = time.time() + 40
    while time.time() < end and open(log).read().count(" open") < 4:
        time.sleep(0.2)
    opened = open(log).read().count(" open")
    check(opened == 4, f"the bridge opened its four routes once it saw their sources ({opened})")
    # Each end matches separately: probe every route until it delivers.
    routes = {"clock": (lambda i: clock_a.write(Clock(Time(i, 0))), clock_b),
              "back": (lambda i: back_b.write(String(f"probe {i}")), back_a),
              "both A→B": (lambda i: both_a_w.write(String(f"probe {i}")), both_b_r),
              "both B→A": (lambda i: both_b_w.write(String(f"probe {i}")), both_a_r)}
    for name, (send, reader) in routes.items():
        crossed, i = False, 0
        end = time.time() + 30
        while time.time() < end and not crossed:
            send(i)
            i += 1
            time.sleep(0.1)
            crossed = any(True for m in reader.take(N=100) if hasattr(m, "data") or hasattr(m, "clock"))
        check(crossed, f"{name}: a probe crossed the bridge (after {i})")
    time.sleep(0.5)
    readers = {"clock_b": clock_b, "back_a": back_a, "back_b": back_b_r, "both_a": both_a_r, "both_b": both_b_r}
    drain(readers, 0.5)
    for i in range(50):
        clock_a.write(Clock(Time(1000 + i, 0)))
        time.sleep(0.005)
    back_b.write(String("from b on /back"))
    back_a_w.write(String("from a on /back"))
    both_a_w.write(String("from a on /both"))
    both_b_w.write(String("from b on /both_b"))
    got = drain(readers, 3.0)
    time.sleep(1.0)
    more = drain(readers, 0.3)
    got = {k: got[k] + more[k] for k in got}
    clocks = [m.clock.sec for m in got["clock_b"] if m.clock.sec >= 1000]
    check(len(clocks) >= 45 and clocks == sorted(clocks),
          f"best-effort /clock crossed A→B with its source's QoS ({len(clocks)} of 50, in order)")
    back_a_msgs = [m.data for m in got["back_a"]]
    back_b_msgs = [m.data for m in got["back_b"]]
    check(back_a_msgs.count("from b on /back") == 1, f"/back is reversed: B's message reached A once ({back_a_msgs})")
    check("from a on /back" not in back_b_msgs, f"/back does not cross A→B ({back_b_msgs})")
    in_a = [m.data for m in got["both_a"]]
    in_b = [m.data for m in got["both_b"]]
    check(in_b.count("from a on /both") == 1 and in_a.count("from b on /both_b") == 1,
          f"/both crossed both ways once each, remapped to /both_b in B (A saw {in_a}, B saw {in_b})")
    check(in_a.count("from a on /both") == 1 and in_b.count("from b on /both_b") == 1,
          "no loop: each side saw its own message once (its own, not an echo through the bridge)")
    print(f"ros2 bridge file: {passed()} checks passed", flush=True)


main()
