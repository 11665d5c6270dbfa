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

/// `profile` as RustDDS policies, for raw endpoints made on the participant itself.
pub fn dds_policies(profile: &QosProfile) -> QosPolicies {
    profile.into()
}
