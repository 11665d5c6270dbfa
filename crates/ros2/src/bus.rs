//! One node's view of the bus: a ROS 2 node on its DDS domain, typed publishers and
//! subscriptions that also feed the node's recording, its clock (wall or `/clock`), and the
//! stop flag that Ctrl-C sets.

use std::cell::RefCell;
use std::path::Path;
use std::rc::Rc;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, NodeName, NodeOptions, QosProfile,
};

use ros2_client::dds::rustdds::DomainParticipant;

use crate::msgs::{Clock, Message};
use crate::qos::{Offered, offered_qos_yaml};
use crate::record::{RecordError, Recorder, now_ns};
use crate::rosargs::{NodeNames, RosArgs};

/// Why a node could not start or stop cleanly.
#[derive(Debug, thiserror::Error)]
pub enum Ros2Error {
    /// DDS refused something.
    #[error("DDS: {0}")]
    Dds(String),
    /// A name is not a ROS name.
    #[error("bad topic name `{0}`: {1}")]
    Name(String, String),
    /// The recording failed.
    #[error("recording: {0}")]
    Record(#[from] RecordError),
    /// A configuration the node cannot run with.
    #[error("{0}")]
    Config(String),
}

pub(crate) fn dds<E: std::fmt::Debug>(e: E) -> Ros2Error {
    Ros2Error::Dds(format!("{e:?}"))
}

/// Set to stop a node (the CLI sets it on Ctrl-C).
pub type Stop = Arc<AtomicBool>;

/// True once `stop` is set.
pub fn stopped(stop: &Option<Stop>) -> bool {
    stop.as_ref().is_some_and(|s| s.load(Ordering::Relaxed))
}

type SharedRecorder = Rc<RefCell<Option<Recorder>>>;

/// Topics that stay absolute whatever the node's namespace.
const GLOBAL_TOPICS: [&str; 1] = ["/clock"];

/// A node and what it records.
pub struct Bus {
    names: NodeNames,
    ctx: Context,
    node: ros2_client::Node,
    recorder: SharedRecorder,
    record_error: Rc<RefCell<Option<RecordError>>>,
    started: Instant,
}

/// Splits `/drone_0/pose` into namespace `/drone_0` and name `pose`.
pub fn split_topic(topic: &str) -> Result<(String, String), Ros2Error> {
    let bad = |why: &str| Ros2Error::Name(topic.to_string(), why.to_string());
    if !topic.starts_with('/') {
        return Err(bad("topics here are absolute: start with `/`"));
    }
    let (ns, name) = topic.rsplit_once('/').ok_or_else(|| bad("no name"))?;
    if name.is_empty() {
        return Err(bad("ends with `/`"));
    }
    Ok((
        if ns.is_empty() { "/".into() } else { ns.into() },
        name.into(),
    ))
}

/// The node's options: its settings declared as ROS 2 parameters, which `ros2 param list|get`
/// (the `rcl_interfaces` services ros2-client starts) read. They are read-only: a node's
/// settings are fixed when it starts, and a set request is refused with the reason.
fn parameters(ros_args: &RosArgs) -> NodeOptions {
    let settings = &ros_args.settings;
    use crate::rosargs::ParamValue as P;
    use ros2_client::ParameterValue as V;
    fn value(v: &P) -> V {
        match v {
            P::Bool(b) => V::Boolean(*b),
            P::Int(i) => V::Integer(*i),
            P::Double(d) => V::Double(*d),
            P::String(s) => V::String(s.clone()),
            P::Array(items) => match items.first() {
                Some(P::Bool(_)) => V::BooleanArray(
                    items
                        .iter()
                        .filter_map(|i| match i {
                            P::Bool(b) => Some(*b),
                            _ => None,
                        })
                        .collect(),
                ),
                Some(P::Int(_)) => V::IntegerArray(
                    items
                        .iter()
                        .filter_map(|i| match i {
                            P::Int(n) => Some(*n),
                            _ => None,
                        })
                        .collect(),
                ),
                Some(P::Double(_)) => V::DoubleArray(
                    items
                        .iter()
                        .filter_map(|i| match i {
                            P::Double(d) => Some(*d),
                            P::Int(n) => Some(*n as f64),
                            _ => None,
                        })
                        .collect(),
                ),
                _ => V::StringArray(
                    items
                        .iter()
                        .map(|i| match i {
                            P::String(s) => s.clone(),
                            other => format!("{other:?}"),
                        })
                        .collect(),
                ),
            },
        }
    }
    let fixed: Vec<(String, V)> = settings
        .iter()
        .map(|p| (p.name.clone(), value(&p.value)))
        .collect();
    let mut o = NodeOptions::new()
        .enable_rosout(!ros_args.disable_rosout)
        .start_parameter_services(!ros_args.no_parameter_services);
    for (name, v) in &fixed {
        o = o.declare_parameter(name, v.clone());
    }
    // The validator also sees the declarations: a setting's own value passes, any other is
    // refused.
    o.parameter_validator(Box::new(move |name, v| {
        if fixed.iter().any(|(n, f)| n == name && f == v) {
            return Ok(());
        }
        Err(format!(
            "`{name}` is read-only: aeroswarm fixes a node's settings when it starts; \
             restart it with --ros-args -p {name}:=VALUE"
        ))
    }))
}

impl Bus {
    /// A node first called `name`, renamed, moved and remapped by `ros_args`, on `domain`,
    /// recording to `record` when given.
    pub fn new(
        name: &str,
        ros_args: &RosArgs,
        domain: u16,
        record: Option<&Path>,
    ) -> Result<Bus, Ros2Error> {
        let started = Instant::now();
        let names = NodeNames::new(name, ros_args);
        let ctx = Context::with_options(ContextOptions::new().domain_id(domain)).map_err(dds)?;
        let node = ctx
            .new_node(
                NodeName::new(&names.namespace, &names.name).map_err(dds)?,
                parameters(ros_args),
            )
            .map_err(dds)?;
        let recorder = match record {
            Some(p) => Some(Recorder::create(p)?),
            None => None,
        };
        let mut bus = Bus {
            names,
            ctx,
            node,
            recorder: Rc::new(RefCell::new(recorder)),
            record_error: Rc::new(RefCell::new(None)),
            started,
        };
        bus.spin()?;
        Ok(bus)
    }

    /// Seconds since the node joined its domain (discovery is timed from here).
    pub fn age_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// The DDS context (for raw readers and writers).
    pub fn context(&self) -> &Context {
        &self.ctx
    }

    /// The name the node's `topic` has on the bus: the node's topics are relative names in its
    /// namespace (`/drone_0/pose` in the code is `drone_0/pose`), remapped by its rules;
    /// `/clock` is absolute, as in ROS.
    pub fn resolve(&self, topic: &str) -> String {
        if GLOBAL_TOPICS.contains(&topic) {
            self.names.resolve(topic)
        } else {
            self.names.resolve(topic.trim_start_matches('/'))
        }
    }

    /// The node's name and namespace.
    pub fn names(&self) -> &NodeNames {
        &self.names
    }

    fn topic<M: Message>(
        &mut self,
        topic: &str,
        qos: &QosProfile,
    ) -> Result<ros2_client::dds::rustdds::Topic, Ros2Error> {
        let (ns, name) = split_topic(topic)?;
        self.node
            .create_topic(
                &Name::new(&ns, &name)
                    .map_err(|e| Ros2Error::Name(topic.into(), format!("{e:?}")))?,
                MessageTypeName::new(M::PACKAGE, M::NAME),
                qos,
            )
            .map_err(dds)
    }

    /// A publisher of `topic` (as [`resolve`](Self::resolve) names it).
    pub fn publisher<M: Message>(
        &mut self,
        topic: &str,
        qos: QosProfile,
    ) -> Result<Pub<M>, Ros2Error> {
        let topic = &self.resolve(topic);
        let offered = Offered::of(&qos);
        let t = self.topic::<M>(topic, &qos)?;
        let inner = self
            .node
            .create_publisher::<M>(&t, Some(qos))
            .map_err(dds)?;
        Ok(Pub {
            inner,
            tap: Tap::new::<M>(topic, Offer::Ours(offered), self),
        })
    }

    /// A subscription to `topic` (as [`resolve`](Self::resolve) names it).
    pub fn subscription<M: Message>(
        &mut self,
        topic: &str,
        qos: QosProfile,
    ) -> Result<Sub<M>, Ros2Error> {
        let topic = &self.resolve(topic);
        let t = self.topic::<M>(topic, &qos)?;
        let inner = self
            .node
            .create_subscription::<M>(&t, Some(qos))
            .map_err(dds)?;
        Ok(Sub {
            inner,
            tap: Tap::new::<M>(topic, Offer::Remote(self.ctx.domain_participant()), self),
        })
    }

    /// Starts the node's background task, which keeps its record of matched remote
    /// endpoints (for [`subscribers`](Self::subscribers)) and answers ROS graph queries, on its
    /// own thread until the node is dropped. It runs from the node's start, before any endpoint
    /// exists: the task drains the participant's discovery events, which RustDDS drops once its
    /// queue of 2,048 is full, so a task started after a large fleet's endpoints misses matches.
    fn spin(&mut self) -> Result<(), Ros2Error> {
        let spinner = self.node.spinner().map_err(dds)?;
        std::thread::Builder::new()
            .name("aeroswarm-spin".into())
            .spawn(move || {
                let _ = futures::executor::block_on(spinner.spin());
            })
            .map_err(|e| Ros2Error::Dds(format!("cannot start the node's spinner: {e}")))?;
        Ok(())
    }

    /// Remote subscriptions matched to `p` (DDS discovery, kept by [`spin`](Self::spin)).
    pub fn subscribers<M: Message>(&self, p: &Pub<M>) -> usize {
        p.inner.get_subscription_count(&self.node)
    }

    /// Remote publishers discovered on `s`'s topic (as [`subscribers`](Self::subscribers)):
    /// tells a drone whose pose never arrives because discovery never announced its writer
    /// from one whose writer is known but sends nothing here.
    pub fn publishers<M: Message>(&self, s: &Sub<M>) -> usize {
        s.inner.get_publisher_count(&self.node)
    }

    /// Records a raw sample seen on `topic` (the bridge).
    pub fn record_raw(&self, topic: &str, type_name: &str, schema: &str, cdr: &[u8]) {
        let channel = Channel {
            topic: topic.into(),
            type_name: type_name.into(),
            schema: schema.into(),
            offer: Offer::Remote(self.ctx.domain_participant()),
        };
        record_into(&self.recorder, &self.record_error, &channel, cdr, now_ns());
    }

    /// Stops recording (the file moves into place); messages recorded per topic.
    pub fn finish(self) -> Result<std::collections::BTreeMap<String, u64>, Ros2Error> {
        if let Some(e) = self.record_error.borrow_mut().take() {
            return Err(e.into());
        }
        match self.recorder.borrow_mut().take() {
            Some(r) => Ok(r.finish()?),
            None => Ok(Default::default()),
        }
    }
}

/// Whose QoS a recorded topic's channel says was offered.
enum Offer {
    /// One of this node's writers.
    Ours(Offered),
    /// The remote writers that discovery knows on the topic (what this node reads).
    Remote(DomainParticipant),
}

/// A recorded topic, as its MCAP channel describes it.
struct Channel {
    topic: String,
    type_name: String,
    schema: String,
    offer: Offer,
}

impl Channel {
    fn offered_qos(&self) -> String {
        match &self.offer {
            Offer::Ours(o) => offered_qos_yaml(&[*o]),
            Offer::Remote(p) => offered_qos_yaml(&Offered::discovered(p, &self.topic)),
        }
    }
}

fn record_into(
    rec: &SharedRecorder,
    err: &Rc<RefCell<Option<RecordError>>>,
    channel: &Channel,
    cdr: &[u8],
    time_ns: u64,
) {
    let mut r = rec.borrow_mut();
    let Some(r) = r.as_mut() else { return };
    if err.borrow().is_some() {
        return;
    }
    if let Err(e) = r.record(
        &channel.topic,
        &channel.type_name,
        &channel.schema,
        &|| channel.offered_qos(),
        cdr,
        time_ns,
    ) {
        *err.borrow_mut() = Some(e);
    }
}

/// What a typed endpoint needs to record what passes through it.
struct Tap {
    channel: Channel,
    recorder: SharedRecorder,
    error: Rc<RefCell<Option<RecordError>>>,
}

impl Tap {
    fn new<M: Message>(topic: &str, offer: Offer, bus: &Bus) -> Tap {
        Tap {
            channel: Channel {
                topic: topic.into(),
                type_name: M::full_name(),
                schema: M::schema(),
                offer,
            },
            recorder: bus.recorder.clone(),
            error: bus.record_error.clone(),
        }
    }
    /// Records `m` as of `time_ns` (ns since the epoch: when it was sent, or received).
    fn record<M: Message>(&self, m: &M, time_ns: u64) {
        if self.recorder.borrow().is_none() {
            return;
        }
        match crate::raw::to_cdr(m) {
            Ok(cdr) => record_into(&self.recorder, &self.error, &self.channel, &cdr, time_ns),
            Err(e) => {
                *self.error.borrow_mut() = Some(RecordError::Io {
                    path: self.channel.topic.clone().into(),
                    message: e,
                })
            }
        }
    }
}

/// A typed publisher that records what it sends.
pub struct Pub<M: Message> {
    inner: ros2_client::Publisher<M>,
    tap: Tap,
}

impl<M: Message> Pub<M> {
    /// Publishes (and records) `m`; false when DDS refused it.
    pub fn publish(&self, m: M) -> bool {
        self.tap.record(&m, now_ns());
        self.inner.publish(m).is_ok()
    }
    /// The topic.
    pub fn topic(&self) -> &str {
        &self.tap.channel.topic
    }
}

/// A typed subscription that records what it takes.
pub struct Sub<M: Message> {
    inner: ros2_client::Subscription<M>,
    tap: Tap,
}

impl<M: Message> Sub<M> {
    /// The next message, if one has arrived (undecodable samples are skipped).
    pub fn take(&self) -> Option<M> {
        self.take_aged().map(|(m, _)| m)
    }
    /// The next message and how long ago DDS received it (s, wall clock): a node that takes
    /// its messages once a tick learns when each one actually arrived. Recorded when taken, so
    /// that a recording's log times keep the order its messages were written in.
    pub fn take_aged(&self) -> Option<(M, f64)> {
        loop {
            match self.inner.take() {
                Ok(Some((m, info))) => {
                    let now = now_ns();
                    let at = info
                        .received_timestamp()
                        .and_then(|t| u64::try_from(t.to_nanos()).ok())
                        .filter(|&t| t <= now)
                        .unwrap_or(now);
                    self.tap.record(&m, now);
                    return Some((m, (now - at) as f64 * 1e-9));
                }
                Ok(None) => return None,
                Err(_) => continue,
            }
        }
    }
    /// The topic.
    pub fn topic(&self) -> &str {
        &self.tap.channel.topic
    }
}

/// A node's time: the wall clock since start, or the simulator's `/clock` (`use_sim_time`).
pub enum NodeClock {
    /// Seconds since the node started.
    Wall(Instant),
    /// The last `/clock` received (`None` before the first).
    Sim(Box<Sub<Clock>>, Option<f64>),
}

impl NodeClock {
    /// Wall time, or sim time from `/clock` on `bus` when `sim_time`.
    pub fn new(bus: &mut Bus, sim_time: bool) -> Result<NodeClock, Ros2Error> {
        Ok(if sim_time {
            NodeClock::Sim(
                Box::new(bus.subscription::<Clock>("/clock", crate::qos::clock())?),
                None,
            )
        } else {
            NodeClock::Wall(Instant::now())
        })
    }
    /// Now (s), or `None` before the first `/clock`.
    pub fn now(&mut self) -> Option<f64> {
        match self {
            NodeClock::Wall(t0) => Some(t0.elapsed().as_secs_f64()),
            NodeClock::Sim(sub, last) => {
                while let Some(c) = sub.take() {
                    *last = Some(c.clock.secs());
                }
                *last
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topics_split_into_namespace_and_name() {
        assert_eq!(
            split_topic("/drone_3/pose").unwrap(),
            ("/drone_3".into(), "pose".into())
        );
        assert_eq!(split_topic("/clock").unwrap(), ("/".into(), "clock".into()));
        for bad in ["pose", "/drone_0/", ""] {
            assert!(split_topic(bad).is_err(), "{bad}");
        }
    }
}
