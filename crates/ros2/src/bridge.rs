//! `aeroswarm ros2 bridge --from A --to B --topics ...`: forwards chosen topics from DDS domain
//! A to domain B, with one real participant in each (the second seed's `DomainBridge` had one
//! participant, which can only ever see its own domain). Samples travel as raw CDR, so any
//! type can be bridged by naming it; nothing is decoded or re-encoded.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use ros2_client::dds::rustdds::{DomainParticipant, TopicKind};

use crate::bus::{Bus, Ros2Error, Stop, dds, split_topic, stopped};
use crate::qos;
use crate::raw::{RawAdapter, RawCdr};

/// One bridged topic.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BridgedTopic {
    /// ROS name (`/chatter`).
    pub name: String,
    /// ROS type (`std_msgs/msg/String`).
    pub type_name: String,
}

impl BridgedTopic {
    /// Parses `NAME:TYPE` (`/drone_0/pose:geometry_msgs/msg/PoseStamped`).
    pub fn parse(s: &str) -> Result<BridgedTopic, String> {
        let (name, ty) = s
            .split_once(':')
            .ok_or_else(|| format!("`{s}`: give NAME:TYPE, as /chatter:std_msgs/msg/String"))?;
        split_topic(name).map_err(|e| e.to_string())?;
        let parts: Vec<&str> = ty.split('/').collect();
        if parts.len() != 3 || parts[1] != "msg" || parts.iter().any(|p| p.is_empty()) {
            return Err(format!("`{ty}`: a type is pkg/msg/Name"));
        }
        Ok(BridgedTopic {
            name: name.into(),
            type_name: ty.into(),
        })
    }
    /// The DDS topic (`rt/chatter`).
    pub fn dds_name(&self) -> String {
        format!("rt{}", self.name)
    }
    /// The DDS type (`std_msgs::msg::dds_::String_`).
    pub fn dds_type(&self) -> String {
        let p: Vec<&str> = self.type_name.split('/').collect();
        format!("{}::msg::dds_::{}_", p[0], p[2])
    }
}

/// Settings of a bridge.
#[derive(Debug, Clone)]
pub struct BridgeConfig {
    /// Source domain.
    pub from: u16,
    /// Destination domain.
    pub to: u16,
    /// Topics.
    pub topics: Vec<BridgedTopic>,
    /// Stop after this long (s).
    pub run_for_s: Option<f64>,
    /// Set to stop.
    pub stop: Option<Stop>,
    /// Record what is forwarded (schemas are empty: the bridge does not know them).
    pub record: Option<PathBuf>,
}

/// Samples forwarded per topic, and those skipped (big-endian).
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct BridgeReport {
    /// Forwarded, per topic, in the order given.
    pub forwarded: Vec<u64>,
    /// Not forwarded (big-endian CDR).
    pub skipped: u64,
}

/// Runs the bridge; `log` gets a line per second while traffic flows.
pub fn run(cfg: &BridgeConfig, log: &mut dyn FnMut(&str)) -> Result<BridgeReport, Ros2Error> {
    if cfg.from == cfg.to {
        return Err(Ros2Error::Config(format!(
            "--from and --to are both domain {}: a bridge joins two domains",
            cfg.from
        )));
    }
    // The source side is a `Bus` too, for its recording.
    let none = crate::rosargs::RosArgs::default();
    let src = Bus::new("swarm_bridge_in", &none, cfg.from, cfg.record.as_deref())?;
    let dst = Bus::new("swarm_bridge_out", &none, cfg.to, None)?;
    let q = qos::dds_policies(&qos::ros_default());
    let (pa, pb): (DomainParticipant, DomainParticipant) = (
        src.context().domain_participant(),
        dst.context().domain_participant(),
    );
    let sub = pa.create_subscriber(&q).map_err(dds)?;
    let publ = pb.create_publisher(&q).map_err(dds)?;
    let mut pairs = Vec::new();
    for t in &cfg.topics {
        let ta = pa
            .create_topic(t.dds_name(), t.dds_type(), &q, TopicKind::NoKey)
            .map_err(dds)?;
        let tb = pb
            .create_topic(t.dds_name(), t.dds_type(), &q, TopicKind::NoKey)
            .map_err(dds)?;
        let r = sub
            .create_datareader_no_key::<RawCdr, RawAdapter>(&ta, Some(q.clone()))
            .map_err(dds)?;
        let w = publ
            .create_datawriter_no_key::<RawCdr, RawAdapter>(&tb, Some(q.clone()))
            .map_err(dds)?;
        pairs.push((r, w));
    }
    log(&format!(
        "bridge: domain {} → {}: {}",
        cfg.from,
        cfg.to,
        cfg.topics
            .iter()
            .map(|t| t.name.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    ));
    let mut report = BridgeReport {
        forwarded: vec![0; cfg.topics.len()],
        skipped: 0,
    };
    let t0 = Instant::now();
    let mut last_log = 0.0;
    let mut last_total = 0;
    loop {
        let now = t0.elapsed().as_secs_f64();
        if stopped(&cfg.stop) || cfg.run_for_s.is_some_and(|r| now > r) {
            break;
        }
        let mut moved = false;
        for (k, (r, w)) in pairs.iter_mut().enumerate() {
            while let Ok(Some(s)) = r.take_next_sample() {
                let raw = s.into_value();
                if !raw.little_endian {
                    report.skipped += 1;
                    continue;
                }
                src.record_raw(
                    &cfg.topics[k].name,
                    &cfg.topics[k].type_name,
                    "",
                    &raw.payload,
                );
                if w.write(raw, None).is_ok() {
                    report.forwarded[k] += 1;
                }
                moved = true;
            }
        }
        let total: u64 = report.forwarded.iter().sum();
        if now - last_log >= 1.0 && total != last_total {
            log(&format!("bridge: {total} forwarded"));
            last_log = now;
            last_total = total;
        }
        if !moved {
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    src.finish()?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bridged_topics_parse_and_name_their_dds_side() {
        let t = BridgedTopic::parse("/drone_0/pose:geometry_msgs/msg/PoseStamped").unwrap();
        assert_eq!(t.dds_name(), "rt/drone_0/pose");
        assert_eq!(t.dds_type(), "geometry_msgs::msg::dds_::PoseStamped_");
        for bad in [
            "/chatter",
            "chatter:std_msgs/msg/String",
            "/chatter:std_msgs/String",
            "/chatter:std_msgs/srv/String",
            "/chatter:/msg/String",
        ] {
            assert!(BridgedTopic::parse(bad).is_err(), "{bad}");
        }
    }
}
