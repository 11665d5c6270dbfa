"""The ROS 2 interface package ros/aeroswarm against what the nodes send, with rosbags (an
independent parser of .msg files and CDR): each .msg file parses as ROS IDL; every message of an
`aeroswarm/msg/*` type in the recordings decodes with the package's definition (not the schema
the recording carries) and encodes back to the very bytes recorded. Every channel of every
recording carries offered_qos_profiles that rosbags parses (what `ros2 bag play` restores).

usage: check_interfaces.py PACKAGE_DIR MCAP...
"""
import sys
from pathlib import Path

from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from ros_types import check, passed  # noqa: E402


def main():
    pkg, mcaps = Path(sys.argv[1]), [Path(p) for p in sys.argv[2:]]
    store = get_typestore(Stores.ROS2_JAZZY)
    own = {}
    for f in sorted((pkg / "msg").glob("*.msg")):
        name = f"aeroswarm/msg/{f.stem}"
        own.update(get_types_from_msg(f.read_text(), name))
    check(own, f"{len(own)} message files of {pkg} parse as ROS 2 .msg ({sorted(own)})")
    store.register(own)
    decoded = {}
    for path in mcaps:
        with Reader(path) as r:
            bad_qos = [c.topic for c in r.connections if not c.ext.offered_qos_profiles]
            check(not bad_qos, f"{path.name}: every channel carries offered_qos_profiles ({len(r.connections)} channels; without: {bad_qos})")
            conns = [c for c in r.connections if c.msgtype in own]
            for c, _, raw in r.messages(connections=conns):
                msg = store.deserialize_cdr(raw, c.msgtype)
                back = store.serialize_cdr(msg, c.msgtype)
                same = bytes(back) == bytes(raw)
                n, ok = decoded.get(c.msgtype, (0, True))
                decoded[c.msgtype] = (n + 1, ok and same)
    for ty in sorted(own):
        n, ok = decoded.get(ty, (0, False))
        # A type only ever sent inside another (RelativeMeasurement) is decoded with it.
        inside = [c for c in own if c != ty and ty.replace("/msg/", "/") in (pkg / "msg" / f"{c.split('/')[-1]}.msg").read_text()]
        if n == 0 and inside:
            n2, ok2 = decoded.get(inside[0], (0, False))
            check(n2 > 0 and ok2, f"{ty}: decoded inside {n2} recorded {inside[0]} messages, encoding back to the same bytes")
            continue
        check(n > 0 and ok, f"{ty}: {n} recorded messages decode with the package's .msg and encode back to the same bytes")
    print(f"ros2 interface package: {passed()} checks passed", flush=True)


main()
