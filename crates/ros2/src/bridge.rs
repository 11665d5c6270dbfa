//! `aeroswarm ros2 bridge`: forwards chosen topics between DDS domains A and B, with one real
//! participant in each (the second seed's `DomainBridge` had one participant, which can only
//! ever see its own domain). Samples travel as raw CDR, so any type can be bridged by naming
//! it; nothing is decoded or re-encoded.
//!
//! Topics come from `--topics NAME:TYPE,...` (A to B) or from a configuration file in the
//! format of ROS 2's own `domain_bridge` (`from_domain`, `to_domain`, `topics: {name: {type,
//! qos, remap, reversed, bidirectional}}`). Per topic: the direction, a new name on the far
//! side, and the QoS — given, or (the default, as `domain_bridge` does) the reliability and
//! durability that the source's writers offer, taken once discovery has seen one, so that
//! best-effort sources such as `/clock` and sensor streams cross. A route never forwards what
//! the bridge itself wrote (the other direction's writer), so a bidirectional topic does not
//! loop.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use ros2_client::dds::rustdds::no_key::{DataReader, DataWriter};
use ros2_client::dds::rustdds::policy::{Durability, History, Reliability};
use ros2_client::dds::rustdds::{
    DomainParticipant, QosPolicies, QosPolicyBuilder, RTPSEntity, TopicKind,
};

use crate::bus::{Bus, Ros2Error, Stop, dds, split_topic, stopped};
use crate::raw::{RawAdapter, RawCdr};
use crate::rosargs::{RosArgs, read_bounded};
use crate::yaml::Node;

/// Which way a topic crosses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// From domain A to domain B.
    Forward,
    /// From B to A (`reversed: true`).
    Reverse,
    /// Both ways (`bidirectional: true`).
    Both,
}

/// The QoS a bridged topic is read and written with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TopicQos {
    /// What the source's writers offer (reliability, durability), taken at discovery; the
    /// weaker of each when writers differ (best effort, volatile), as `domain_bridge` does.
    Auto,
    /// Given.
    Fixed {
        /// Reliable, or best effort.
        reliable: bool,
        /// Transient local, or volatile.
        transient_local: bool,
        /// Keep-last depth.
        depth: usize,
    },
}

/// One bridged topic.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BridgedTopic {
    /// ROS name (`/chatter`).
    pub name: String,
    /// ROS type (`std_msgs/msg/String`).
    pub type_name: String,
    /// Its name on the far side, when not the same.
    pub remap: Option<String>,
    /// Which way it crosses.
    pub direction: Direction,
    /// How it is read and written.
    pub qos: TopicQos,
}

impl BridgedTopic {
    /// Parses `NAME:TYPE` (`/drone_0/pose:geometry_msgs/msg/PoseStamped`): A to B, QoS
    /// matched to the source.
    pub fn parse(s: &str) -> Result<BridgedTopic, String> {
        let (name, ty) = s
            .split_once(':')
            .ok_or_else(|| format!("`{s}`: give NAME:TYPE, as /chatter:std_msgs/msg/String"))?;
        BridgedTopic::new(name, ty)
    }

    fn new(name: &str, ty: &str) -> Result<BridgedTopic, String> {
        split_topic(name).map_err(|e| e.to_string())?;
        let parts: Vec<&str> = ty.split('/').collect();
        if parts.len() != 3 || parts[1] != "msg" || parts.iter().any(|p| p.is_empty()) {
            return Err(format!("`{ty}`: a type is pkg/msg/Name"));
        }
        Ok(BridgedTopic {
            name: name.into(),
            type_name: ty.into(),
            remap: None,
            direction: Direction::Forward,
            qos: TopicQos::Auto,
        })
    }

    /// The DDS topic of a ROS name (`/chatter` is `rt/chatter`).
    pub fn dds_name(name: &str) -> String {
        format!("rt{name}")
    }

    /// The DDS type (`std_msgs::msg::dds_::String_`).
    pub fn dds_type(&self) -> String {
        let p: Vec<&str> = self.type_name.split('/').collect();
        format!("{}::msg::dds_::{}_", p[0], p[2])
    }

    /// Its name on the far side.
    pub fn far_name(&self) -> &str {
        self.remap.as_deref().unwrap_or(&self.name)
    }
}

/// What a bridge file says: the two domains and the topics.
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeFile {
    /// Domain A (`from_domain`).
    pub from: u16,
    /// Domain B (`to_domain`).
    pub to: u16,
    /// The topics.
    pub topics: Vec<BridgedTopic>,
}

/// The largest bridge file read.
pub const MAX_BRIDGE_FILE_BYTES: u64 = aeroswarm_types::limits::MAX_ROS_FILE_BYTES;

/// Reads a `domain_bridge` configuration file (YAML). Per-topic `from_domain`/`to_domain`
/// (more than two domains) and services or actions are refused with the reason.
pub fn read_bridge_file(path: &Path) -> Result<BridgeFile, Ros2Error> {
    let bad = |why: String| Ros2Error::Config(format!("{}: {why}", path.display()));
    let text = read_bounded(path, MAX_BRIDGE_FILE_BYTES).map_err(&bad)?;
    let docs = crate::yaml::parse(&text).map_err(|e| {
        Ros2Error::Config(format!(
            "{}:{}:{}: {}",
            path.display(),
            e.line,
            e.col,
            e.why
        ))
    })?;
    let doc = docs.first().ok_or_else(|| bad("empty".into()))?;
    let domain = |key: &str| match doc.get(key) {
        None => Err(bad(format!("`{key}` is missing"))),
        Some(v) => v
            .text()
            .and_then(|t| t.parse::<u16>().ok())
            .filter(|d| *d <= 232)
            .ok_or_else(|| bad(format!("`{key}` must be a domain 0–232"))),
    };
    let (from, to) = (domain("from_domain")?, domain("to_domain")?);
    for key in ["services", "actions"] {
        if doc.get(key).is_some() {
            return Err(bad(format!("`{key}` are not bridged (topics only)")));
        }
    }
    let Some(Node::Map(topics)) = doc.get("topics") else {
        return Err(bad("`topics` must be a map of topic names".into()));
    };
    let mut out = Vec::new();
    for (name, v, (line, col)) in topics {
        out.push(file_topic(name, v).map_err(|e| {
            Ros2Error::Config(format!(
                "{}:{line}:{col}: topic `{name}`: {e}",
                path.display()
            ))
        })?);
    }
    Ok(BridgeFile {
        from,
        to,
        topics: out,
    })
}

/// One entry of a bridge file's `topics`.
fn file_topic(name: &str, v: &Node) -> Result<BridgedTopic, String> {
    let absolute = |n: &str| {
        if n.starts_with('/') {
            n.to_string()
        } else {
            format!("/{n}")
        }
    };
    let ty = v
        .get("type")
        .and_then(Node::text)
        .ok_or("`type` is missing")?;
    let mut t = BridgedTopic::new(&absolute(name), ty)?;
    for key in ["from_domain", "to_domain"] {
        if v.get(key).is_some() {
            return Err(format!(
                "a per-topic `{key}` is not supported: one bridge joins two domains"
            ));
        }
    }
    let flag = |key: &str| match v.get(key).map(|n| n.text()) {
        None => Ok(false),
        Some(Some("true")) => Ok(true),
        Some(Some("false")) => Ok(false),
        Some(_) => Err(format!("`{key}` must be true or false")),
    };
    t.direction = match (flag("reversed")?, flag("bidirectional")?) {
        (_, true) => Direction::Both,
        (true, false) => Direction::Reverse,
        (false, false) => Direction::Forward,
    };
    if let Some(r) = v.get("remap") {
        let r = absolute(r.text().ok_or("`remap` must be a topic name")?);
        split_topic(&r).map_err(|e| e.to_string())?;
        t.remap = Some(r);
    }
    if let Some(q) = v.get("qos") {
        t.qos = file_qos(q)?;
    }
    Ok(t)
}

/// A topic's `qos:` map (`reliability`, `durability`, `depth`; keys not given take ROS's
/// defaults: reliable, volatile, 10).
fn file_qos(q: &Node) -> Result<TopicQos, String> {
    let word = |key: &str, yes: &str, no: &str, default: bool| match q.get(key).map(Node::text) {
        None => Ok(default),
        Some(Some(s)) if s == yes => Ok(true),
        Some(Some(s)) if s == no => Ok(false),
        Some(_) => Err(format!("qos `{key}` is {yes} or {no}")),
    };
    let depth = match q.get("depth") {
        None => 10,
        Some(d) => d
            .text()
            .and_then(|t| t.parse::<usize>().ok())
            .filter(|d| (1..=10_000).contains(d))
            .ok_or("qos `depth` is 1–10000")?,
    };
    Ok(TopicQos::Fixed {
        reliable: word("reliability", "reliable", "best_effort", true)?,
        transient_local: word("durability", "transient_local", "volatile", false)?,
        depth,
    })
}

/// Settings of a bridge.
#[derive(Debug, Clone)]
pub struct BridgeConfig {
    /// Domain A.
    pub from: u16,
    /// Domain B.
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

/// Samples forwarded per route, and those skipped.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct BridgeReport {
    /// Each route (`/chatter 21→22`), in the order of the topics, forward before reverse.
    pub routes: Vec<String>,
    /// Forwarded, per route.
    pub forwarded: Vec<u64>,
    /// Not forwarded: big-endian CDR.
    pub skipped: u64,
    /// Not forwarded: written by the bridge itself (the other direction of a topic).
    pub own: u64,
}

/// One direction of one topic: read on one side, written on the other once its QoS is known.
struct Route<'a> {
    topic: &'a BridgedTopic,
    src_name: String,
    dst_name: String,
    /// Index of the source side (0 = A, 1 = B).
    src: usize,
    label: String,
    pair: Option<(
        DataReader<RawCdr, RawAdapter>,
        DataWriter<RawCdr, RawAdapter>,
    )>,
}

/// The two sides' participants.
struct Sides {
    participants: [DomainParticipant; 2],
}

impl Sides {
    /// The QoS to bridge `route` with, or `None` while discovery has seen no writer of it
    /// (other than the bridge's own).
    fn qos_for(&self, route: &Route) -> Option<QosPolicies> {
        let (reliable, transient_local, depth) = match route.topic.qos {
            TopicQos::Fixed {
                reliable,
                transient_local,
                depth,
            } => (reliable, transient_local, depth),
            TopicQos::Auto => {
                let p = &self.participants[route.src];
                let own = self.participants.each_ref().map(|q| q.guid().prefix);
                let dds_name = BridgedTopic::dds_name(&route.src_name);
                let offers: Vec<_> = p
                    .discovered_writers()
                    .into_iter()
                    .map(|w| w.publication_topic_data)
                    .filter(|d| d.topic_name == dds_name && !own.contains(&d.key.prefix))
                    .collect();
                if offers.is_empty() {
                    return None;
                }
                let reliable = offers
                    .iter()
                    .all(|d| !matches!(d.reliability, Some(Reliability::BestEffort)));
                let transient_local = offers.iter().all(|d| {
                    matches!(
                        d.durability,
                        Some(
                            Durability::TransientLocal
                                | Durability::Transient
                                | Durability::Persistent
                        )
                    )
                });
                (reliable, transient_local, 10)
            }
        };
        Some(
            QosPolicyBuilder::new()
                .reliability(if reliable {
                    Reliability::Reliable {
                        max_blocking_time: ros2_client::dds::rustdds::Duration::from_millis(100),
                    }
                } else {
                    Reliability::BestEffort
                })
                .durability(if transient_local {
                    Durability::TransientLocal
                } else {
                    Durability::Volatile
                })
                .history(History::KeepLast {
                    depth: depth as i32,
                })
                .build(),
        )
    }

    /// Creates `route`'s reader and writer when its QoS is known.
    fn open(&self, route: &mut Route) -> Result<(), Ros2Error> {
        if route.pair.is_some() {
            return Ok(());
        }
        let Some(q) = self.qos_for(route) else {
            return Ok(());
        };
        let (ps, pd) = (
            &self.participants[route.src],
            &self.participants[1 - route.src],
        );
        let ty = route.topic.dds_type();
        let ts = ps
            .create_topic(
                BridgedTopic::dds_name(&route.src_name),
                ty.clone(),
                &q,
                TopicKind::NoKey,
            )
            .map_err(dds)?;
        let td = pd
            .create_topic(
                BridgedTopic::dds_name(&route.dst_name),
                ty,
                &q,
                TopicKind::NoKey,
            )
            .map_err(dds)?;
        let r = ps
            .create_subscriber(&q)
            .map_err(dds)?
            .create_datareader_no_key::<RawCdr, RawAdapter>(&ts, Some(q.clone()))
            .map_err(dds)?;
        let w = pd
            .create_publisher(&q)
            .map_err(dds)?
            .create_datawriter_no_key::<RawCdr, RawAdapter>(&td, Some(q.clone()))
            .map_err(dds)?;
        route.pair = Some((r, w));
        Ok(())
    }
}

/// The routes of `cfg`'s topics: forward (A→B) then reverse (B→A) for each.
fn routes(cfg: &BridgeConfig) -> Vec<Route<'_>> {
    let mut out = Vec::new();
    for t in &cfg.topics {
        let ways: &[usize] = match t.direction {
            Direction::Forward => &[0],
            Direction::Reverse => &[1],
            Direction::Both => &[0, 1],
        };
        for &src in ways {
            // The remap names the topic on B; going back, B's name is read and A's written.
            let (src_name, dst_name) = if src == 0 {
                (t.name.clone(), t.far_name().to_string())
            } else {
                (t.far_name().to_string(), t.name.clone())
            };
            let (a, b) = if src == 0 {
                (cfg.from, cfg.to)
            } else {
                (cfg.to, cfg.from)
            };
            out.push(Route {
                topic: t,
                label: format!("{src_name} {a}→{b} {dst_name}"),
                src_name,
                dst_name,
                src,
                pair: None,
            });
        }
    }
    out
}

/// Runs the bridge; `log` gets a line per route as it opens and one a second while traffic
/// flows.
pub fn run(cfg: &BridgeConfig, log: &mut dyn FnMut(&str)) -> Result<BridgeReport, Ros2Error> {
    if cfg.from == cfg.to {
        return Err(Ros2Error::Config(format!(
            "--from and --to are both domain {}: a bridge joins two domains",
            cfg.from
        )));
    }
    // The source side is a `Bus` too, for its recording.
    let none = RosArgs::default();
    let src = Bus::new("swarm_bridge_in", &none, cfg.from, cfg.record.as_deref())?;
    let dst = Bus::new("swarm_bridge_out", &none, cfg.to, None)?;
    let sides = Sides {
        participants: [
            src.context().domain_participant(),
            dst.context().domain_participant(),
        ],
    };
    let mut routes = routes(cfg);
    let mut report = BridgeReport {
        routes: routes.iter().map(|r| r.label.clone()).collect(),
        forwarded: vec![0; routes.len()],
        ..BridgeReport::default()
    };
    log(&format!(
        "bridge: domain {} ⇄ {}: {}",
        cfg.from,
        cfg.to,
        report.routes.join(", ")
    ));
    let own = sides.participants.each_ref().map(|p| p.guid().prefix);
    let t0 = Instant::now();
    let (mut last_log, mut last_total, mut last_open) = (0.0, 0, f64::NEG_INFINITY);
    loop {
        let now = t0.elapsed().as_secs_f64();
        if stopped(&cfg.stop) || cfg.run_for_s.is_some_and(|r| now > r) {
            break;
        }
        if now - last_open >= 0.1 {
            last_open = now;
            for r in routes.iter_mut().filter(|r| r.pair.is_none()) {
                sides.open(r)?;
                if r.pair.is_some() {
                    log(&format!("bridge: {} open", r.label));
                }
            }
        }
        let mut moved = false;
        for (k, r) in routes.iter_mut().enumerate() {
            let Some((reader, writer)) = r.pair.as_mut() else {
                continue;
            };
            while let Ok(Some(s)) = reader.take_next_sample() {
                moved = true;
                if own.contains(&s.sample_info().writer_guid().prefix) {
                    report.own += 1;
                    continue;
                }
                let raw = s.into_value();
                if !raw.little_endian {
                    report.skipped += 1;
                    continue;
                }
                if r.src == 0 {
                    src.record_raw(&r.src_name, &r.topic.type_name, "", &raw.payload);
                }
                if writer.write(raw, None).is_ok() {
                    report.forwarded[k] += 1;
                }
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
        assert_eq!(BridgedTopic::dds_name(&t.name), "rt/drone_0/pose");
        assert_eq!(t.dds_type(), "geometry_msgs::msg::dds_::PoseStamped_");
        assert_eq!((t.direction, t.qos), (Direction::Forward, TopicQos::Auto));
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

    fn file(text: &str) -> Result<BridgeFile, String> {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bridge.yaml");
        std::fs::write(&p, text).unwrap();
        read_bridge_file(&p).map_err(|e| e.to_string())
    }

    #[test]
    fn domain_bridge_files_give_directions_remaps_and_qos() {
        let f = file(
            "name: b\nfrom_domain: 21\nto_domain: 22\ntopics:\n  chatter:\n    type: std_msgs/msg/String\n\
             \x20 clock:\n    type: rosgraph_msgs/msg/Clock\n    qos:\n      reliability: best_effort\n      depth: 1\n\
             \x20 back:\n    type: std_msgs/msg/String\n    reversed: true\n\
             \x20 both:\n    type: std_msgs/msg/String\n    bidirectional: true\n    remap: /both_b\n",
        )
        .unwrap();
        assert_eq!((f.from, f.to), (21, 22));
        let t = &f.topics;
        assert_eq!(t[0].name, "/chatter");
        assert_eq!(t[0].qos, TopicQos::Auto);
        assert_eq!(
            t[1].qos,
            TopicQos::Fixed {
                reliable: false,
                transient_local: false,
                depth: 1
            }
        );
        assert_eq!(t[2].direction, Direction::Reverse);
        assert_eq!(t[3].direction, Direction::Both);
        let cfg = BridgeConfig {
            from: 21,
            to: 22,
            topics: f.topics.clone(),
            run_for_s: None,
            stop: None,
            record: None,
        };
        let labels: Vec<String> = routes(&cfg).into_iter().map(|r| r.label).collect();
        assert_eq!(
            labels,
            vec![
                "/chatter 21→22 /chatter",
                "/clock 21→22 /clock",
                "/back 22→21 /back",
                "/both 21→22 /both_b",
                "/both_b 22→21 /both",
            ]
        );
    }

    #[test]
    fn bad_bridge_files_say_where_and_what() {
        for (text, want) in [
            ("from_domain: 1\ntopics: {}\n", "`to_domain` is missing"),
            ("from_domain: 1\nto_domain: 300\ntopics: {}\n", "0–232"),
            ("from_domain: 1\nto_domain: 2\n", "`topics` must be a map"),
            (
                "from_domain: 1\nto_domain: 2\ntopics:\n  a: {}\n",
                "`type` is missing",
            ),
            (
                "from_domain: 1\nto_domain: 2\ntopics:\n  a: {type: x/msg/Y, from_domain: 3}\n",
                "per-topic",
            ),
            (
                "from_domain: 1\nto_domain: 2\ntopics:\n  a: {type: x/msg/Y, qos: {reliability: sometimes}}\n",
                "reliable or best_effort",
            ),
            (
                "from_domain: 1\nto_domain: 2\nservices: {}\ntopics: {}\n",
                "topics only",
            ),
            ("from_domain: [1\n", "bridge.yaml:"),
        ] {
            let e = file(text).unwrap_err();
            assert!(e.contains(want), "{text:?}: {e}");
        }
    }
}
