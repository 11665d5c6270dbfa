//! QoS profiles, set explicitly on both sides.

use ros2_client::rustdds::policy::{Durability, History, Reliability};
use ros2_client::rustdds::{QosPolicies, QosPolicyBuilder};

/// ROS 2's default: reliable, volatile, keep last 10.
pub fn ros_default() -> QosPolicies {
    QosPolicyBuilder::new()
        .durability(Durability::Volatile)
        .reliability(Reliability::Reliable {
            max_blocking_time: ros2_client::rustdds::Duration::from_millis(100),
        })
        .history(History::KeepLast { depth: 10 })
        .build()
}

/// ROS 2's sensor-data profile: best effort, volatile, keep last 5.
pub fn sensor_data() -> QosPolicies {
    QosPolicyBuilder::new()
        .durability(Durability::Volatile)
        .reliability(Reliability::BestEffort)
        .history(History::KeepLast { depth: 5 })
        .build()
}

/// `/clock`: best effort, keep last 1 (as ROS 2 publishes it).
pub fn clock() -> QosPolicies {
    QosPolicyBuilder::new()
        .durability(Durability::Volatile)
        .reliability(Reliability::BestEffort)
        .history(History::KeepLast { depth: 1 })
        .build()
}
