"""What two `ros2 agent` processes announce in DDS discovery, read by a Cyclone DDS participant
from the built-in DCPSPublication and DCPSSubscription topics: a default agent offers the six
`rcl_interfaces` parameter services and a /rosout writer; one started with
`--no-parameter-services --ros-args --disable-rosout-logs` (as examples/ros2/fifty.launch.toml
starts fifty of them) announces neither and keeps its own topics.

Usage: endpoints_peer.py DOMAIN  (two agents on DOMAIN: node names drone_0_agent and
drone_1_agent, the second one lean)."""
import collections
import sys
import time

from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication, BuiltinTopicDcpsSubscription
from cyclonedds.domain import DomainParticipant

from ros_types import check, passed

SERVICES = ["describe_parameters", "get_parameter_types", "get_parameters", "list_parameters",
            "set_parameters", "set_parameters_atomically"]
OWN = ["rt/drone_{i}/pose", "rt/drone_{i}/cmd_vel", "rt/swarm/vehicles"]


def main():
    dp = DomainParticipant(int(sys.argv[1]))
    pubs = BuiltinDataReader(dp, BuiltinTopicDcpsPublication)
    subs = BuiltinDataReader(dp, BuiltinTopicDcpsSubscription)
    by_participant = collections.defaultdict(set)
    end = time.time() + 30

    def agent(i):
        """The topics of the participant that announces drone i's pose."""
        for topics in by_participant.values():
            if f"rt/drone_{i}/pose" in topics:
                return topics
        return set()

    while time.time() < end:
        for s in pubs.take(N=500) + subs.take(N=500):
            if hasattr(s, "topic_name"):
                by_participant[str(s.participant_key)].add(s.topic_name)
        fat, lean = agent(0), agent(1)
        # Both complete: every own topic, and the default agent's last service.
        if all(t.format(i=0) in fat for t in OWN) and all(t.format(i=1) in lean for t in OWN) \
                and "rr/drone_0_agent/set_parameters_atomicallyReply" in fat and time.time() > end - 25:
            break
        time.sleep(0.1)
    fat, lean = agent(0), agent(1)
    for i, topics in ((0, fat), (1, lean)):
        check(all(t.format(i=i) in topics for t in OWN),
              f"agent {i} announces its pose, cmd_vel and /swarm/vehicles endpoints")
    check(all(f"rq/drone_0_agent/{s}Request" in fat and f"rr/drone_0_agent/{s}Reply" in fat for s in SERVICES)
          and "rt/rosout" in fat,
          f"a default agent announces the six parameter services and /rosout ({len(fat)} endpoint topics)")
    check(not any(t.startswith(("rq/", "rr/")) for t in lean) and "rt/rosout" not in lean,
          "an agent with --no-parameter-services --disable-rosout-logs announces neither "
          f"({len(lean)} endpoint topics: {', '.join(sorted(lean))})")
    print(f"ros2 lean agents: {passed()} checks passed")


if __name__ == "__main__":
    main()
