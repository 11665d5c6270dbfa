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
    # participant -> {endpoint key: topic}
    by_participant = collections.defaultdict(dict)
    end = time.time() + 40

    def agent(i):
        """The endpoints of the participant that announces drone i's pose."""
        for endpoints in by_participant.values():
            if f"rt/drone_{i}/pose" in endpoints.values():
                return endpoints
        return {}

    def complete():
        fat, lean = set(agent(0).values()), set(agent(1).values())
        return (all(t.format(i=0) in fat for t in OWN) and all(t.format(i=1) in lean for t in OWN)
                and all(f"rr/drone_0_agent/{s}Reply" in fat for s in SERVICES))

    stable_since = None
    while time.time() < end:
        for s in pubs.take(N=500) + subs.take(N=500):
            if hasattr(s, "topic_name"):
                by_participant[str(s.participant_key)][str(s.key)] = s.topic_name
        counts = (len(agent(0)), len(agent(1)))
        if complete():
            # Both complete and unchanged for 3 s: nothing announced late is missed.
            if stable_since is None or stable_since[1] != counts:
                stable_since = (time.time(), counts)
            elif time.time() - stable_since[0] >= 3.0:
                break
        time.sleep(0.1)
    fat, lean = agent(0), agent(1)
    fat_topics, lean_topics = set(fat.values()), set(lean.values())
    for i, topics in ((0, fat_topics), (1, lean_topics)):
        check(all(t.format(i=i) in topics for t in OWN),
              f"agent {i} announces its pose, cmd_vel and /swarm/vehicles endpoints")
    check(all(f"rq/drone_0_agent/{s}Request" in fat_topics and f"rr/drone_0_agent/{s}Reply" in fat_topics
              for s in SERVICES) and "rt/rosout" in fat_topics,
          "a default agent announces the six parameter services and /rosout")
    check(not any(t.startswith(("rq/", "rr/")) for t in lean_topics) and "rt/rosout" not in lean_topics,
          "an agent with --no-parameter-services --disable-rosout-logs announces neither "
          f"({', '.join(sorted(lean_topics))})")
    check(len(fat) == 20 and len(lean) == 7,
          f"endpoints announced: {len(fat)} by the default agent (20), {len(lean)} by the lean one (7)")
    print(f"ros2 lean agents: {passed()} checks passed")


if __name__ == "__main__":
    main()
