"""Checks `aeroswarm ros2 bridge --from A --to B` with independent DDS participants (Cyclone
DDS, Python): messages published on /chatter in domain A arrive in domain B, byte for byte and
in order, and nothing reaches domain C (not bridged) nor flows back from B to A.

usage: bridge_peer.py A B C   (run inside the test namespace while the bridge runs)
"""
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
    a, b, c = (int(x) for x in sys.argv[1:4])
    qos = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.Volatile,
              Policy.History.KeepLast(100))
    parts = {d: DomainParticipant(d) for d in (a, b, c)}
    topic = {d: Topic(p, "rt/chatter", String) for d, p in parts.items()}
    pub_a = DataWriter(parts[a], topic[a], qos=qos)
    pub_b = DataWriter(parts[b], topic[b], qos=qos)
    sub_a = DataReader(parts[a], topic[a], qos=qos)
    sub_b = DataReader(parts[b], topic[b], qos=qos)
    sub_c = DataReader(parts[c], topic[c], qos=qos)
    # Discovery: the bridge's reader in A and its writer in B.
    end = time.time() + 40
    while time.time() < end and not (pub_a.get_matched_subscriptions() and sub_b.get_matched_publications()):
        time.sleep(0.2)
    check(bool(pub_a.get_matched_subscriptions()) and bool(sub_b.get_matched_publications()),
          "the bridge has a participant in each domain (matched in A and in B)")
    # DDS matches each end separately: probe until the bridge's writer in B delivers.
    end = time.time() + 40
    probes, crossed = 0, False
    while time.time() < end and not crossed:
        pub_a.write(String("probe"))
        probes += 1
        time.sleep(0.2)
        crossed = any(m.data == "probe" for m in sub_b.take(N=100))
    check(crossed, f"a probe crossed the bridge within 40 s (after {probes})")
    time.sleep(1.0)
    for r in (sub_a, sub_b, sub_c):
        r.take(N=1000)
    sent = [f"hello {i} from domain {a}: " + "x" * (i % 7) for i in range(50)]
    for s in sent:
        pub_a.write(String(s))
        time.sleep(0.01)
    from_b_side = "from domain b, must stay in b"
    pub_b.write(String(from_b_side))
    got_b, got_a, got_c = [], [], []
    end = time.time() + 10
    while time.time() < end and len(got_b) < len(sent) + 1:
        got_b += [m.data for m in sub_b.take(N=100)]
        got_a += [m.data for m in sub_a.take(N=100)]
        got_c += [m.data for m in sub_c.take(N=100)]
        time.sleep(0.05)
    time.sleep(1.0)
    got_b += [m.data for m in sub_b.take(N=100)]
    got_a += [m.data for m in sub_a.take(N=100)]
    got_c += [m.data for m in sub_c.take(N=100)]
    bridged = [m for m in got_b if m not in (from_b_side, "probe")]
    got_a = [m for m in got_a if m != "probe"]
    check(bridged == sent, f"all {len(sent)} messages from domain {a} arrived in domain {b}, in order ({len(bridged)})")
    check(all(m != "probe" for m in got_c) and got_c == [], f"nothing leaked to domain {c} ({len(got_c)} messages)")
    check(from_b_side not in got_a, f"the bridge is one-way: nothing flowed from {b} back to {a}")
    check(got_a == sent, f"domain {a}'s own subscriber saw its messages once each (no echo from the bridge)")
    print(f"ros2 bridge: {passed()} checks passed", flush=True)


if __name__ == "__main__":
    main()
