//! QoS profiles, set explicitly on both sides. They are ros2-client's backend-neutral
//! [`QosProfile`]s (what its `create_*` calls take); raw DDS endpoints convert them with
//! [`dds_policies`].

use std::time::Duration;

use ros2_client::QosProfile;
use ros2_client::dds::rustdds::QosPolicies;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};

/// ROS 2's default: reliable, volatile, keep last 10.
pub fn ros_default() -> QosProfile {
    reliable_keep_last(10)
}

/// Reliable and volatile, keeping the last `depth` samples (a writer that sends bursts).
pub fn reliable_keep_last(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .durability(Durability::Volatile)
        .reliability(Reliability::Reliable {
            when_full: WhenFull::Wait(Duration::from_millis(100)),
        })
        .history(History::KeepLast { depth })
}

/// ROS 2's sensor-data profile: best effort, volatile, keep last 5.
pub fn sensor_data() -> QosProfile {
    QosProfile::subscription_default()
        .durability(Durability::Volatile)
        .reliability(Reliability::BestEffort)
        .history(History::KeepLast { depth: 5 })
}

/// `/clock`: best effort, keep last 1 (as ROS 2 publishes it).
pub fn clock() -> QosProfile {
    QosProfile::subscription_default()
        .durability(Durability::Volatile)
        .reliability(Reliability::BestEffort)
        .history(History::KeepLast { depth: 1 })
}

/// Maps (`/swarm/map`, `/robot_i/map`): reliable, transient local, keep last 1 — as
/// `map_server` and `multirobot_map_merge` publish them, so a subscriber that joins late (RViz,
/// a planner) still gets the latest map at once. Subscribers must ask for transient local too.
pub fn map() -> QosProfile {
    latched_keep_last(1)
}

/// Reliable and transient local, keeping the last `depth` samples: a set of messages a late
/// subscriber must get whole (`/swarm/tasks`, every task offered).
pub fn latched_keep_last(depth: usize) -> QosProfile {
    reliable_keep_last(depth).durability(Durability::TransientLocal)
}

/// `profile` as RustDDS policies, for raw endpoints made on the participant itself.
pub fn dds_policies(profile: &QosProfile) -> QosPolicies {
    profile.into()
}

/// What a writer offers, as `ros2 bag` records it in an MCAP channel's `offered_qos_profiles`
/// so that `ros2 bag play` publishes with the same reliability and durability. A remote
/// writer's history is unknown: DDS discovery (SEDP) does not carry it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Offered {
    /// The writer's history, when it is ours.
    pub history: Option<History>,
    /// Reliable or best effort.
    pub reliable: bool,
    /// Transient local (late joiners get the last samples) or volatile.
    pub transient_local: bool,
}

impl Offered {
    /// What one of our writers with `profile` offers.
    pub fn of(profile: &QosProfile) -> Offered {
        Offered {
            history: Some(profile.history),
            reliable: matches!(profile.reliability, Reliability::Reliable { .. }),
            transient_local: profile.durability == Durability::TransientLocal,
        }
    }

    /// What the writers discovered on `topic` (`/drone_0/pose`) offer, one each.
    pub fn discovered(
        participant: &ros2_client::dds::rustdds::DomainParticipant,
        topic: &str,
    ) -> Vec<Offered> {
        use ros2_client::dds::rustdds::policy;
        let dds_name = format!("rt{topic}");
        participant
            .discovered_writers()
            .iter()
            .map(|w| &w.publication_topic_data)
            .filter(|p| p.topic_name == dds_name)
            .map(|p| Offered {
                history: None,
                // DDS defaults when the writer did not say: a writer is reliable, volatile.
                reliable: !matches!(p.reliability, Some(policy::Reliability::BestEffort)),
                transient_local: matches!(
                    p.durability,
                    Some(
                        policy::Durability::TransientLocal
                            | policy::Durability::Transient
                            | policy::Durability::Persistent
                    )
                ),
            })
            .collect()
    }
}

/// `offered` in the YAML of ROS 2 Jazzy's rosbag2 (bag format 9: policy names as strings, keys in
/// `rosbag2_storage/qos.cpp`'s order, infinite durations as RMW_DURATION_INFINITE).
pub fn offered_qos_yaml(offered: &[Offered]) -> String {
    const INFINITE: &str = "\n    sec: 9223372036\n    nsec: 854775807";
    offered
        .iter()
        .map(|o| {
            let (history, depth) = match o.history {
                Some(History::KeepLast { depth }) => ("keep_last", depth),
                Some(History::KeepAll) => ("keep_all", 0),
                None => ("unknown", 0),
            };
            format!(
                "- history: {history}\n  depth: {depth}\n  reliability: {}\n  durability: {}\n  \
                 deadline:{INFINITE}\n  lifespan:{INFINITE}\n  liveliness: automatic\n  \
                 liveliness_lease_duration:{INFINITE}\n  avoid_ros_namespace_conventions: false",
                if o.reliable {
                    "reliable"
                } else {
                    "best_effort"
                },
                if o.transient_local {
                    "transient_local"
                } else {
                    "volatile"
                },
            )
        })
        .collect::<Vec<_>>()
        .join("\n")
}
