//! The swarm controller node (the seed's `SwarmControlNode`): subscribes `/drone_i/pose`
//! (`geometry_msgs/PoseStamped`) and `/formation_command` (`std_msgs/String`, JSON); on a
//! command it samples the pattern, assigns, plans and certifies the transition from where the
//! drones are, publishes `/drone_i/planned_path` (`nav_msgs/Path`), then tracks it with
//! `/drone_i/cmd_vel` (`geometry_msgs/Twist`: planned velocity plus a proportional correction)
//! at the configured rate. It also flies a whole planned show (`plan`), started when every
//! drone reports a pose at its start. `/swarm/status` (`std_msgs/String`, JSON) says what it
//! did, including rejected commands; a bad command never stops the node, and the drones hold
//! the formation they are in.
//!
//! A command is the seed's `{"pattern_type": "circle", "scale": 10.0}` or any pattern of the
//! show format under `"pattern"`, with optional `"center": [x, y, z]` (default: the fleet's
//! centroid) and `"transition_s"` (default: the shortest the limits allow).
//!
//! Safety: a command is planned only if its formation is spaced at least the separation, its
//! centre and every slot lie inside the geofence and above the altitude floor, and the
//! transition certifies; commands closer together than the minimum interval are refused; every
//! `cmd_vel` is clipped so that it never pushes a drone out of the fence or below the floor.
//! A drone whose pose stops for `pose_timeout_s` is dropped: during a show the planner's
//! gap-fill replans the others (certified), after a command they re-form without it.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use aeroswarm_plan::{Envelope, PhaseInput, Plan, PlanInput, PlanLimits, Separation};
use aeroswarm_types::{Aabb, Vec3};

pub use crate::bus::Ros2Error;
use crate::bus::{Bus, NodeClock, Pub, Stop, Sub, stopped};
use crate::ground::yaw_of;
use crate::msgs::{
    Header, Path, Point, Pose, PoseArray, PoseStamped, StringMsg, Time, Twist, TwistArray,
    TwistStamped,
};
use crate::qos;
use crate::stampclock::{self, StampClock};

/// A gap-fill replanner: given the plan being flown, the index (in it) of a drone that was
/// dropped and the show time, a certified plan for the others (`ids[k]`: which trajectory of
/// the given plan trajectory `k` continues), or `None` to carry on as planned.
pub type Replan<'a> = dyn FnMut(&Plan, usize, f64) -> Option<(Plan, Vec<usize>)> + 'a;

/// Settings of the node.
#[derive(Debug, Clone)]
pub struct ControlConfig {
    /// Drones (`/drone_0` … `/drone_{n-1}`).
    pub drones: usize,
    /// `cmd_vel` rate (Hz; the seed's 10).
    pub rate_hz: f64,
    /// DDS domain (`ROS_DOMAIN_ID`).
    pub domain_id: u16,
    /// What every command is planned within and certified against: separation (sphere or
    /// downwash ellipsoid), speed and acceleration limits, geofence and ceiling. No command
    /// may place or move a drone outside the geofence.
    pub envelope: Envelope,
    /// Position gain of the tracking (1/s).
    pub gain: f64,
    /// Velocity look-ahead (s): the planned velocity this far ahead is sent, to make up for
    /// the vehicle's velocity response and the command period.
    pub lead_s: f64,
    /// Stop after this long (s); `None` runs until killed (or, with a show, until it ends).
    pub run_for_s: Option<f64>,
    /// No formation slot below this height (m); `cmd_vel` never descends below it.
    pub altitude_floor_m: f64,
    /// Commands closer together than this are refused (s).
    pub min_command_interval_s: f64,
    /// A drone silent this long is dropped (s).
    pub pose_timeout_s: f64,
    /// A show starts this long after every drone is at its start and every `cmd_vel` is
    /// matched (s): DDS matches the two ends of a topic separately, and the vehicle's side
    /// may come later.
    pub start_settle_s: f64,
    /// A show not started this long after the node's first control period ends the run,
    /// with the reason it waited (`None`: it waits until stopped).
    pub start_timeout_s: Option<f64>,
    /// Before a show, wait until the vehicles report on `/swarm/vehicles` that every drone
    /// receives its `cmd_vel` (aeroswarm's simulator and agents do).
    pub handshake: bool,
    /// Take time from `/clock` (`use_sim_time`).
    pub use_sim_time: bool,
    /// Publish `TwistStamped` (stamp: the pose the command answers).
    pub stamped: bool,
    /// Record to this MCAP file.
    pub record: Option<PathBuf>,
    /// Set to stop.
    pub stop: Option<Stop>,
    /// Read all poses from one `/swarm/poses` (`geometry_msgs/PoseArray`) and send all
    /// commands on one `/swarm/cmd_vel` (`aeroswarm/TwistArray`, stamped with the poses'
    /// stamp) instead of per-drone topics; no per-drone `planned_path`.
    pub swarm_topics: bool,
    /// The node's `--ros-args`: its name, namespace and remapping rules.
    pub ros_args: crate::rosargs::RosArgs,
}

/// The controller's node name (before `__node` remapping).
pub const NODE_NAME: &str = "swarm_control";

impl Default for ControlConfig {
    fn default() -> Self {
        ControlConfig {
            drones: 4,
            rate_hz: 10.0,
            domain_id: 0,
            envelope: Envelope::new(
                Separation::sphere(1.5),
                PlanLimits {
                    max_speed_horizontal_mps: 3.0,
                    max_speed_vertical_mps: 2.0,
                    max_accel_mps2: 2.0,
                },
            )
            .within(Aabb {
                min: Vec3::new(-100.0, -100.0, 0.0),
                max: Vec3::new(100.0, 100.0, 60.0),
            }),
            gain: 1.5,
            lead_s: 0.25,
            run_for_s: None,
            altitude_floor_m: 1.0,
            min_command_interval_s: 1.0,
            pose_timeout_s: 1.5,
            start_settle_s: 1.0,
            start_timeout_s: None,
            handshake: true,
            use_sim_time: false,
            stamped: false,
            record: None,
            stop: None,
            swarm_topics: false,
            ros_args: Default::default(),
        }
    }
}

/// A parsed formation command.
#[derive(Debug, Clone, PartialEq)]
pub struct Command {
    /// The pattern (show-format node).
    pub pattern: aeroswarm_patterns::PatternNode,
    /// Where to centre it (m, ENU).
    pub center: Option<Vec3>,
    /// Transition time (s).
    pub transition_s: Option<f64>,
}

/// Parses a `/formation_command` JSON text; errors say what is wrong.
pub fn parse_command(text: &str) -> Result<Command, String> {
    if text.len() > 64 * 1024 {
        return Err(format!(
            "a command is at most 64 KiB (got {} bytes)",
            text.len()
        ));
    }
    let v: serde_json::Value = serde_json::from_str(text)
        .map_err(|e| format!("not JSON at {}:{}: {e}", e.line(), e.column()))?;
    let obj = v.as_object().ok_or("a command is a JSON object")?;
    let pattern = if let Some(p) = obj.get("pattern") {
        aeroswarm_patterns::PatternNode::from_json(p.clone())?
    } else {
        let kind = obj
            .get("pattern_type")
            .and_then(|k| k.as_str())
            .ok_or("give `pattern_type` (the seed's form) or `pattern` (a show-format pattern)")?;
        let mut m = serde_json::Map::new();
        m.insert("kind".into(), kind.into());
        // The seed's `scale` is the pattern's size: a radius for round shapes, else a scale.
        if let Some(s) = obj.get("scale") {
            let s = s.as_f64().ok_or("`scale` must be a number")?;
            if !(s.is_finite() && s > 0.0) {
                return Err(format!("`scale` must be positive, got {s}"));
            }
            match kind {
                "circle" | "sphere" | "star" | "polygon" | "helix" => {
                    m.insert("radius".into(), s.into());
                }
                _ => {
                    m.insert("scale".into(), s.into());
                }
            }
        }
        aeroswarm_patterns::PatternNode::from_json(serde_json::Value::Object(m))?
    };
    let center = match obj.get("center") {
        None => None,
        Some(c) => {
            let a: Vec<f64> =
                serde_json::from_value(c.clone()).map_err(|_| "`center` must be [x, y, z]")?;
            if a.len() != 3 || a.iter().any(|x| !x.is_finite()) {
                return Err("`center` must be [x, y, z]".into());
            }
            Some(Vec3::new(a[0], a[1], a[2]))
        }
    };
    let transition_s = match obj.get("transition_s") {
        None => None,
        Some(t) => match t.as_f64() {
            Some(t) if t.is_finite() && t > 0.0 && t <= 3600.0 => Some(t),
            _ => return Err("`transition_s` must be a positive number of seconds (≤ 3600)".into()),
        },
    };
    Ok(Command {
        pattern,
        center,
        transition_s,
    })
}

fn fence_text(b: &Aabb) -> String {
    format!(
        "[{:.1}, {:.1}, {:.1}]–[{:.1}, {:.1}, {:.1}]",
        b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z
    )
}

/// Plans the transition of the fleet at `start` to `cmd`; the plan and its certificate, or
/// why the command cannot be flown.
pub fn plan_command(
    cmd: &Command,
    start: &[Vec3],
    cfg: &ControlConfig,
) -> Result<(Plan, aeroswarm_plan::Certificate), String> {
    if start.is_empty() {
        return Err("no drone to command".into());
    }
    let assets = aeroswarm_show::assets::FileAssets::new(".");
    let f = aeroswarm_patterns::formation(&cmd.pattern, start.len(), &assets)
        .map_err(|e| e.to_string())?;
    let sep = cfg.envelope.separation;
    if let Some(c) = sep.closest_pair(&f.points)
        && c.clearance < 1.0
    {
        return Err(format!(
            "two slots are {:.2} m apart, inside the separation ({}): scale the formation up by at least {:.2}×",
            c.distance_m,
            sep,
            1.0 / c.clearance.max(1e-9)
        ));
    }
    let centroid = start.iter().sum::<Vec3>() / start.len() as f64;
    let pc = f.points.iter().sum::<Vec3>() / f.points.len().max(1) as f64;
    let at = cmd.center.unwrap_or(centroid);
    if let Some(b) = &cfg.envelope.geofence
        && !b.contains(&at)
    {
        return Err(format!(
            "the centre [{:.1}, {:.1}, {:.1}] is outside the geofence {}",
            at.x,
            at.y,
            at.z,
            fence_text(b)
        ));
    }
    let targets: Vec<Vec3> = f.points.iter().map(|p| p - pc + at).collect();
    if let Some(b) = &cfg.envelope.geofence
        && let Some(p) = targets.iter().find(|p| !b.contains(p))
    {
        return Err(format!(
            "the formation does not fit the geofence {}: a slot falls at [{:.1}, {:.1}, {:.1}]",
            fence_text(b),
            p.x,
            p.y,
            p.z
        ));
    }
    if let Some(p) = targets.iter().find(|p| p.z < cfg.altitude_floor_m) {
        return Err(format!(
            "a slot at height {:.2} m is below the altitude floor {} m",
            p.z, cfg.altitude_floor_m
        ));
    }
    let input = PlanInput {
        start: start.to_vec(),
        phases: vec![PhaseInput {
            name: "command".into(),
            targets,
            transition_s: cmd.transition_s,
            hold_s: 0.0,
            arrive_at_s: None,
            motion: None,
            groups: None,
        }],
        envelope: cfg.envelope.clone(),
        check_transitions: true,
        objective: aeroswarm_plan::Objective::SumSquared,
    };
    let plan = aeroswarm_plan::plan(&input).map_err(|e| e.to_string())?;
    let cert = aeroswarm_plan::certify(&plan, &cfg.envelope);
    Ok((plan, cert))
}

/// `angular.z` (rad/s, REP 103: counter-clockwise about up) that follows the plan's heading:
/// its rate plus `gain` times the heading error (the shorter way round), within the envelope's
/// yaw-rate limit when it has one. Without a measured heading, the plan's rate alone.
pub fn yaw_rate_command(
    (plan_yaw, plan_rate): (f64, f64),
    measured: Option<f64>,
    gain: f64,
    envelope: &Envelope,
) -> f64 {
    let error = measured.map_or(0.0, |m| aeroswarm_plan::yaw::wrap_difference(plan_yaw, m));
    let w = plan_rate + gain * error;
    match envelope.max_yaw_rate_rad_s {
        Some(l) => w.clamp(-l, l),
        None => w,
    }
}

/// Clips a velocity so that it does not carry a drone at `p` out of `fence` or below `floor`
/// within the next `horizon_s` seconds (components pointing out are cut to what remains).
pub fn fence_velocity(p: Vec3, v: Vec3, fence: Option<&Aabb>, floor: f64, horizon_s: f64) -> Vec3 {
    let mut v = v;
    let (lo, hi) = match fence {
        Some(b) => (b.min, b.max),
        None => (Vec3::repeat(f64::NEG_INFINITY), Vec3::repeat(f64::INFINITY)),
    };
    let lo = Vec3::new(lo.x, lo.y, lo.z.max(floor));
    for k in 0..3 {
        if !v[k].is_finite() {
            v[k] = 0.0;
        }
        let room_up = ((hi[k] - p[k]) / horizon_s).max(0.0);
        let room_down = ((p[k] - lo[k]) / horizon_s).max(0.0);
        v[k] = v[k].clamp(-room_down, room_up);
    }
    v
}

fn stamp(t: f64) -> Header {
    Header {
        stamp: Time::from_secs(t),
        frame_id: "map".into(),
    }
}

fn point(v: Vec3) -> Point {
    Point {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

enum CmdVel {
    Plain(Pub<Twist>),
    Stamped(Pub<TwistStamped>),
}

impl CmdVel {
    /// Readers DDS discovery has matched to this writer.
    fn subscribers(&self, bus: &Bus) -> usize {
        match self {
            CmdVel::Plain(p) => bus.subscribers(p),
            CmdVel::Stamped(p) => bus.subscribers(p),
        }
    }
}

/// What the controller is flying.
struct Active {
    plan: Plan,
    /// Node time at plan time 0.
    t0: f64,
    /// `slot[d]`: drone `d`'s trajectory in `plan`, `None` once dropped.
    slot: Vec<Option<usize>>,
    /// A show (gap-fill on loss) or a command (re-form after it).
    show: bool,
    /// The command, to re-form without dropped drones.
    command: Option<Command>,
    /// Drones the plan was made for.
    formed_for: usize,
    last_path: f64,
}

impl Active {
    /// A command's transition flown by drones `ids` (the plan's trajectories in that order).
    fn command(plan: Plan, t0: f64, ids: &[usize], drones: usize, cmd: Command) -> Active {
        let mut slot = vec![None; drones];
        for (k, &d) in ids.iter().enumerate() {
            slot[d] = Some(k);
        }
        Active {
            plan,
            t0,
            slot,
            show: false,
            command: Some(cmd),
            formed_for: ids.len(),
            last_path: f64::NEG_INFINITY,
        }
    }
}

/// What the node did, for the CLI.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct ControlReport {
    /// Commands planned.
    pub planned: usize,
    /// Commands rejected.
    pub rejected: usize,
    /// Drones dropped.
    pub dropped: Vec<usize>,
    /// Closest distance between live drones seen in their poses (m).
    pub observed_closest_m: f64,
    /// Smallest clearance between live drones seen in their poses, in the envelope's
    /// separation (≥ 1 kept; a downwash ellipsoid's pair one above the other counts).
    pub observed_min_clearance: f64,
    /// Whether the show ran to its end (show mode).
    pub show_finished: bool,
    /// Largest distance of a live drone from its planned end at the end of the show (m).
    pub show_end_error_m: f64,
    /// Why the show did not start within the start timeout, when it did not.
    pub start_timed_out: Option<String>,
    /// Poses taken, per drone.
    pub poses: Vec<u64>,
    /// Node time of the first and last pose taken, per drone (s).
    pub pose_span_s: Vec<Option<(f64, f64)>>,
    /// `cmd_vel` messages published.
    pub commands_sent: u64,
    /// Messages recorded per topic.
    pub recorded: std::collections::BTreeMap<String, u64>,
}

/// The node's DDS endpoints.
struct Topics {
    commands: Sub<StringMsg>,
    status: Pub<StringMsg>,
    vehicles: Sub<StringMsg>,
    poses: Vec<Sub<PoseStamped>>,
    cmd_vel: Vec<CmdVel>,
    paths: Vec<Pub<Path>>,
    /// Swarm-wide topics instead of per-drone ones.
    swarm: Option<(Sub<PoseArray>, Pub<TwistArray>)>,
}

impl Topics {
    /// Every topic the node reads and writes, per drone or swarm-wide.
    fn open(bus: &mut Bus, cfg: &ControlConfig) -> Result<Topics, Ros2Error> {
        let reliable = qos::ros_default();
        let swarm = if cfg.swarm_topics {
            Some((
                bus.subscription("/swarm/poses", qos::sensor_data())?,
                bus.publisher("/swarm/cmd_vel", reliable.clone())?,
            ))
        } else {
            None
        };
        let mut t = Topics {
            commands: bus.subscription("/formation_command", reliable.clone())?,
            status: bus.publisher("/swarm/status", reliable.clone())?,
            vehicles: bus.subscription("/swarm/vehicles", reliable.clone())?,
            poses: Vec::new(),
            cmd_vel: Vec::new(),
            paths: Vec::new(),
            swarm,
        };
        for i in (0..cfg.drones).filter(|_| t.swarm.is_none()) {
            let ns = format!("/drone_{i}");
            // Streams read best effort (the sensor-data profile): a late pose is worth nothing,
            // and a reliable reader makes the writer hold and repair old samples.
            t.poses
                .push(bus.subscription(&format!("{ns}/pose"), qos::sensor_data())?);
            t.cmd_vel.push(if cfg.stamped {
                CmdVel::Stamped(bus.publisher(&format!("{ns}/cmd_vel"), reliable.clone())?)
            } else {
                CmdVel::Plain(bus.publisher(&format!("{ns}/cmd_vel"), reliable.clone())?)
            });
            t.paths
                .push(bus.publisher(&format!("{ns}/planned_path"), reliable.clone())?);
        }
        Ok(t)
    }
}

/// A drone's latest pose, as the controller heard it.
#[derive(Clone, Copy, Debug)]
struct Heard {
    position: Vec3,
    /// The sender's stamp (its clock), echoed on stamped commands.
    stamp: Time,
    /// When it arrived (node time): silence is judged from this.
    received_s: f64,
    /// When it was measured (node time), estimated from the stamp: feedback is judged at this.
    measured_s: f64,
}

/// What the node knows and does, carried from one tick to the next. A tick goes through the
/// named steps of [`Node::tick`] in order.
struct Node<'a, 'r> {
    cfg: &'a ControlConfig,
    topics: Topics,
    replan: Option<&'a mut Replan<'r>>,
    /// Latest pose per drone.
    latest: Vec<Option<Heard>>,
    /// Each drone's clock offset, learned from its poses' stamps.
    clocks: Vec<StampClock>,
    /// Each drone's heading from its last pose (rad, ENU).
    yaw: Vec<Option<f64>>,
    alive: Vec<bool>,
    /// Where each drone holds when no plan moves it.
    hold: Vec<Option<Vec3>>,
    /// Wall time each drone was last reported receiving commands.
    confirmed: Vec<Option<Instant>>,
    all_heard: bool,
    /// Every command writer has been matched by a reader.
    all_matched: bool,
    last_match_note: f64,
    active: Option<Active>,
    /// A show waiting for every drone to be ready.
    pending_show: Option<Plan>,
    last_command: f64,
    last_wait_note: f64,
    /// When the node began waiting for the show's start.
    waiting_since: Option<f64>,
    ready_since: Option<f64>,
    report: ControlReport,
}

// The drone index runs over several parallel per-drone arrays (poses, slots, holds, writers).
#[allow(clippy::needless_range_loop)]
impl<'a, 'r> Node<'a, 'r> {
    fn new(
        cfg: &'a ControlConfig,
        topics: Topics,
        show: Option<Plan>,
        replan: Option<&'a mut Replan<'r>>,
    ) -> Self {
        Node {
            cfg,
            topics,
            replan,
            latest: vec![None; cfg.drones],
            clocks: vec![StampClock::default(); cfg.drones],
            yaw: vec![None; cfg.drones],
            alive: vec![true; cfg.drones],
            hold: vec![None; cfg.drones],
            confirmed: vec![None; cfg.drones],
            all_heard: false,
            all_matched: false,
            last_match_note: f64::NEG_INFINITY,
            active: None,
            pending_show: show,
            last_command: f64::NEG_INFINITY,
            last_wait_note: f64::NEG_INFINITY,
            waiting_since: None,
            ready_since: None,
            report: ControlReport {
                observed_closest_m: f64::INFINITY,
                observed_min_clearance: f64::INFINITY,
                poses: vec![0; cfg.drones],
                pose_span_s: vec![None; cfg.drones],
                ..ControlReport::default()
            },
        }
    }

    /// Logs an event and publishes it on `/swarm/status`.
    fn say(&self, v: serde_json::Value, log: &mut dyn FnMut(&str)) {
        let text = v.to_string();
        log(&text);
        if !self.topics.status.publish(StringMsg { data: text }) {
            log("status publish failed");
        }
    }

    /// One control period; true when the node is done (a show flown to its end).
    fn tick(&mut self, bus: &Bus, now: f64, log: &mut dyn FnMut(&str)) -> bool {
        self.take_poses(bus, now, log);
        self.note_matched(bus, now, log);
        let dropped = self.drop_silent(now, log);
        self.observe_separation();
        self.gap_fill(&dropped, now, log);
        if self.start_show_when_ready(bus, now, log) {
            return true;
        }
        self.take_commands(now, log);
        let finished = self.track(now);
        self.send_commands(now);
        finished && self.finish(now, log)
    }

    /// Poses that arrived (one array for the fleet, or one topic per drone) and the vehicles'
    /// reports of which drones receive their commands.
    fn take_poses(&mut self, bus: &Bus, now: f64, log: &mut dyn FnMut(&str)) {
        let drones = self.cfg.drones;
        // (drone, position, stamp, heading, how long ago DDS received it)
        let mut arrived: Vec<(usize, Point, Time, f64, f64)> = Vec::new();
        if let Some((sub, _)) = &self.topics.swarm {
            while let Some((m, age)) = sub.take_aged() {
                let stamp = m.header.stamp;
                arrived.extend(
                    m.poses
                        .into_iter()
                        .take(drones)
                        .enumerate()
                        .map(|(i, p)| (i, p.position, stamp, yaw_of(&p.orientation), age)),
                );
            }
        }
        for (i, sub) in self.topics.poses.iter().enumerate() {
            while let Some((p, age)) = sub.take_aged() {
                arrived.push((
                    i,
                    p.pose.position,
                    p.header.stamp,
                    yaw_of(&p.pose.orientation),
                    age,
                ));
            }
        }
        for (i, q, stamp, yaw, age) in arrived {
            let v = Vec3::new(q.x, q.y, q.z);
            if v.iter().all(|x| x.is_finite()) {
                self.yaw[i] = yaw.is_finite().then_some(yaw);
                let measured_s = if self.cfg.use_sim_time {
                    stampclock::on_shared_clock(stamp.secs(), now)
                } else {
                    self.clocks[i].measured(stamp.secs(), now - age)
                };
                self.latest[i] = Some(Heard {
                    position: v,
                    stamp,
                    received_s: now,
                    measured_s,
                });
                self.report.poses[i] += 1;
                self.report.pose_span_s[i].get_or_insert((now, now)).1 = now;
                self.rejoin(i, log);
            }
        }
        while let Some(m) = self.topics.vehicles.take() {
            if let Ok(v) = serde_json::from_str::<serde_json::Value>(&m.data)
                && let Some(ids) = v["commanded"].as_array()
            {
                for id in ids.iter().filter_map(|i| i.as_u64()) {
                    if let Some(c) = self.confirmed.get_mut(id as usize) {
                        *c = Some(Instant::now());
                    }
                }
            }
        }
        if !self.all_heard && self.latest.iter().all(Option::is_some) {
            self.all_heard = true;
            self.say(
                serde_json::json!({"event": "all_heard", "drones": drones, "at_s": now,
                    "since_start_s": bus.age_s()}),
                log,
            );
        }
    }

    /// A dropped drone heard again while no plan is under way (before a show starts, or
    /// between commands) takes part again, holding where it is: dropping is for plans, which
    /// fly on without it, and a discovery burst can silence a drone on the ground for a
    /// moment. Once a plan is under way a dropped drone stays dropped.
    fn rejoin(&mut self, d: usize, log: &mut dyn FnMut(&str)) {
        if self.alive[d] || self.active.is_some() {
            return;
        }
        self.alive[d] = true;
        self.hold[d] = None;
        self.report.dropped.retain(|&x| x != d);
        self.say(serde_json::json!({"event": "rejoined", "drone": d}), log);
    }

    /// Says once when every command writer has a matched reader (DDS discovery done on the
    /// command side), timed from the node's start like `all_heard`.
    fn note_matched(&mut self, bus: &Bus, now: f64, log: &mut dyn FnMut(&str)) {
        if self.all_matched {
            return;
        }
        let (matched, of) = match &self.topics.swarm {
            Some((_, p)) => (usize::from(bus.subscribers(p) > 0), 1),
            None => (
                self.topics
                    .cmd_vel
                    .iter()
                    .filter(|c| c.subscribers(bus) > 0)
                    .count(),
                self.topics.cmd_vel.len(),
            ),
        };
        if matched < of {
            if now - self.last_match_note >= 5.0 {
                self.last_match_note = now;
                self.say(
                    serde_json::json!({"event": "matching", "matched": matched, "of": of,
                        "since_start_s": bus.age_s()}),
                    log,
                );
            }
        } else {
            self.all_matched = true;
            self.say(
                serde_json::json!({"event": "all_matched", "drones": self.cfg.drones,
                    "at_s": now, "since_start_s": bus.age_s()}),
                log,
            );
        }
    }

    /// Drones gone silent (only once they had reported) are dropped; returns them.
    fn drop_silent(&mut self, now: f64, log: &mut dyn FnMut(&str)) -> Vec<usize> {
        let mut dropped = Vec::new();
        for d in 0..self.cfg.drones {
            if self.alive[d]
                && let Some(Heard { received_s: at, .. }) = self.latest[d]
                && now - at > self.cfg.pose_timeout_s
            {
                self.alive[d] = false;
                self.clocks[d] = StampClock::default();
                dropped.push(d);
                self.report.dropped.push(d);
                self.say(
                    serde_json::json!({"event": "dropped", "drone": d,
                        "reason": format!("no pose for {:.1} s", now - at)}),
                    log,
                );
            }
        }
        dropped
    }

    /// The closest pair of live drones in their poses, in metres and in clearance of the
    /// envelope's separation (heights scaled for a downwash ellipsoid).
    /// In a mixed fleet (the plan's table, one entry per drone of the controller) each pair in
    /// its own types' separation.
    fn observe_separation(&mut self) {
        let (ids, live): (Vec<usize>, Vec<Vec3>) = (0..self.cfg.drones)
            .filter(|&d| self.alive[d])
            .filter_map(|d| self.latest[d].map(|l| (d, l.position)))
            .unzip();
        if live.len() < 2 {
            return;
        }
        if let Some(cp) = aeroswarm_types::spatial::closest_pair(&live) {
            self.report.observed_closest_m = self.report.observed_closest_m.min(cp.distance_m);
        }
        let sep = &self.cfg.envelope.separation;
        let closest = match &self.cfg.envelope.vehicles {
            Some(v) if v.of_drone.len() == self.cfg.drones => {
                v.closest_pair(&live, Some(&ids), sep)
            }
            _ => sep.closest_pair(&live),
        };
        if let Some(c) = closest {
            self.report.observed_min_clearance =
                self.report.observed_min_clearance.min(c.clearance);
        }
    }

    /// A show's gap-fill for the drones dropped this tick: a certified replan of the rest,
    /// or the others fly on as planned.
    fn gap_fill(&mut self, dropped: &[usize], now: f64, log: &mut dyn FnMut(&str)) {
        for &d in dropped {
            let Some(a) = self.active.as_mut() else {
                continue;
            };
            let Some(k) = a.slot[d] else { continue };
            a.slot[d] = None;
            if !a.show {
                continue;
            }
            let t = now - a.t0;
            let event = match self.replan.as_mut().and_then(|r| r(&a.plan, k, t)) {
                Some((next, ids)) => {
                    for s in a.slot.iter_mut() {
                        *s = s.and_then(|old| ids.iter().position(|&i| i == old));
                    }
                    a.plan = next;
                    a.last_path = f64::NEG_INFINITY;
                    serde_json::json!({"event": "replanned", "certified": true,
                        "lost": d, "fly_on": ids.len(), "at_s": t})
                }
                None => serde_json::json!({"event": "replan_failed", "lost": d, "at_s": t,
                    "reason": "no certified gap-fill; the others fly the plan"}),
            };
            self.say(event, log);
        }
    }

    /// Why the pending show cannot start yet, or `None` when every drone is at its start
    /// and receives its commands.
    fn show_blocker(&self, bus: &Bus, plan: &Plan) -> Option<String> {
        let cfg = self.cfg;
        for d in 0..cfg.drones {
            let want = plan.sample(d, 0.0).position;
            match self.latest[d] {
                None => {
                    // Which side of discovery is missing (the topic's publishers this node
                    // knows), for a drone that never comes up.
                    let (known, topic) = match (&self.topics.swarm, self.topics.poses.get(d)) {
                        (Some((s, _)), _) => (bus.publishers(s), s.topic()),
                        (None, Some(s)) => (bus.publishers(s), s.topic()),
                        (None, None) => (0, ""),
                    };
                    return Some(format!(
                        "no pose from /drone_{d} yet ({known} publisher(s) of {topic} discovered)"
                    ));
                }
                Some(Heard { position: p, .. }) if (p - want).norm() > 1.0 => {
                    return Some(format!(
                        "drone {d} is {:.1} m from its start",
                        (p - want).norm()
                    ));
                }
                _ => {}
            }
        }
        if let Some((_, p)) = &self.topics.swarm
            && bus.subscribers(p) == 0
        {
            return Some("nobody subscribes /swarm/cmd_vel yet".into());
        }
        if let Some(d) =
            (0..self.topics.cmd_vel.len()).find(|&d| self.topics.cmd_vel[d].subscribers(bus) == 0)
        {
            return Some(format!("nobody subscribes /drone_{d}/cmd_vel yet"));
        }
        if cfg.handshake
            && let Some(d) = (0..cfg.drones)
                .find(|&d| self.confirmed[d].is_none_or(|c| c.elapsed() >= Duration::from_secs(3)))
        {
            return Some(format!(
                "drone {d} does not report receiving cmd_vel yet (/swarm/vehicles)"
            ));
        }
        None
    }

    /// Starts the pending show once nothing blocks it for the settling time; says why it
    /// waits every 2 s until then. True when it has waited longer than the start timeout
    /// (the run ends, with the reason in the report).
    fn start_show_when_ready(&mut self, bus: &Bus, now: f64, log: &mut dyn FnMut(&str)) -> bool {
        let Some(plan) = &self.pending_show else {
            return false;
        };
        let since = *self.waiting_since.get_or_insert(now);
        let mut far = self.show_blocker(bus, plan);
        match &far {
            None => {
                self.ready_since.get_or_insert(now);
            }
            Some(_) => self.ready_since = None,
        }
        if far.is_none()
            && self
                .ready_since
                .is_some_and(|t| now - t < self.cfg.start_settle_s)
        {
            far = Some("settling: every drone is ready".into());
        }
        match far {
            Some(why) if self.cfg.start_timeout_s.is_some_and(|t| now - since > t) => {
                self.say(
                    serde_json::json!({"event": "start_timed_out", "reason": why,
                        "after_s": now - since}),
                    log,
                );
                self.report.start_timed_out = Some(why);
                return true;
            }
            Some(why) => {
                if now - self.last_wait_note >= 2.0 {
                    self.last_wait_note = now;
                    self.say(serde_json::json!({"event": "waiting", "reason": why}), log);
                }
            }
            None => {
                if let Some(plan) = self.pending_show.take() {
                    self.say(
                        serde_json::json!({"event": "show_started", "duration_s": plan.duration_s, "at_s": now}),
                        log,
                    );
                    self.active = Some(Active {
                        slot: (0..self.cfg.drones).map(Some).collect(),
                        plan,
                        t0: now,
                        show: true,
                        command: None,
                        formed_for: self.cfg.drones,
                        last_path: f64::NEG_INFINITY,
                    });
                }
            }
        }
        false
    }

    /// Formation commands that arrived: each planned and certified, or rejected with the
    /// reason.
    fn take_commands(&mut self, now: f64, log: &mut dyn FnMut(&str)) {
        while let Some(m) = self.topics.commands.take() {
            let in_show =
                self.active.as_ref().is_some_and(|a| a.show) || self.pending_show.is_some();
            let reply = handle_command(
                &m.data,
                now,
                &mut self.last_command,
                &self.latest,
                &self.alive,
                in_show,
                self.cfg,
            );
            match reply {
                Err(reason) => {
                    self.report.rejected += 1;
                    self.say(
                        serde_json::json!({"event": "rejected", "reason": reason, "command": m.data}),
                        log,
                    );
                }
                Ok((cmd, plan, cert, ids)) => {
                    self.report.planned += 1;
                    self.say(
                        serde_json::json!({"event": "planned", "duration_s": plan.duration_s,
                            "min_separation_m": cert.min_separation_m, "certified": true,
                            "drones": ids.len()}),
                        log,
                    );
                    self.active = Some(Active::command(plan, now, &ids, self.cfg.drones, cmd));
                }
            }
        }
    }

    /// The plan under way: its paths once a second (late subscribers get them too) and every
    /// drone's planned position; true once it has ended and settled.
    fn track(&mut self, now: f64) -> bool {
        let Some(a) = self.active.as_mut() else {
            return false;
        };
        let t = now - a.t0;
        if now - a.last_path >= 1.0 {
            a.last_path = now;
            let times = a.plan.sample_times(4.0);
            for (d, publ) in self.topics.paths.iter().enumerate() {
                let Some(k) = a.slot[d] else { continue };
                let poses = times
                    .iter()
                    .copied()
                    .map(|s| PoseStamped {
                        header: stamp(a.t0 + s),
                        pose: Pose {
                            position: point(a.plan.sample(k, s).position),
                            ..Pose::default()
                        },
                    })
                    .collect();
                publ.publish(Path {
                    header: stamp(now),
                    poses,
                });
            }
        }
        for d in 0..self.cfg.drones {
            let Some(k) = a.slot[d] else { continue };
            let s = a.plan.sample(k, t.min(a.plan.duration_s));
            self.hold[d] = Some(s.position);
        }
        let settle = if a.show { 2.0 } else { 5.0 };
        t > a.plan.duration_s + settle
    }

    /// `cmd_vel` for every live drone heard: along the plan, or holding the last formation,
    /// kept inside the geofence and above the floor. In the swarm-topic mode one array
    /// carries them all (a drone not heard, or dropped, gets zero velocity).
    fn send_commands(&mut self, now: f64) {
        let cfg = self.cfg;
        let mut array: Option<TwistArray> = self.topics.swarm.as_ref().map(|_| TwistArray {
            header: Header {
                stamp: self
                    .latest
                    .iter()
                    .flatten()
                    .map(|l| l.stamp)
                    .max_by(|a, b| a.secs().total_cmp(&b.secs()))
                    .unwrap_or_default(),
                frame_id: "map".into(),
            },
            twists: vec![Twist::default(); cfg.drones],
        });
        for d in 0..cfg.drones {
            if !self.alive[d] {
                continue;
            }
            let Some(heard) = self.latest[d] else {
                continue;
            };
            let here = heard.position;
            let target = self.hold[d].get_or_insert(here);
            let (p, v_ff, w) = match self.active.as_ref().and_then(|a| a.slot[d].map(|k| (a, k))) {
                Some((a, k)) => {
                    let t = now - a.t0;
                    // The pose is compared with where the plan was when it was measured, not
                    // now: feedback on a pose tens of milliseconds old against the plan of now
                    // pushes a moving drone ahead of its trajectory (stampclock.rs).
                    let then = (heard.measured_s - a.t0).clamp(0.0, a.plan.duration_s);
                    let s = a.plan.sample(k, then);
                    let ahead = a.plan.sample(k, (t + cfg.lead_s).min(a.plan.duration_s));
                    let w = a.plan.yaw.get(k).map_or(0.0, |track| {
                        // The heading error, like the position error, at the pose's time.
                        let (y, _, _) = aeroswarm_plan::yaw::sample(track, then);
                        let (_, rate, _) = aeroswarm_plan::yaw::sample(track, t);
                        yaw_rate_command((y, rate), self.yaw[d], cfg.gain, &cfg.envelope)
                    });
                    (s.position, ahead.velocity, w)
                }
                // Holding: the heading too.
                None => (*target, Vec3::zeros(), 0.0),
            };
            let v = v_ff + (p - here) * cfg.gain;
            let v = fence_velocity(
                here,
                v,
                cfg.envelope.geofence.as_ref(),
                cfg.altitude_floor_m.min(here.z),
                1.0,
            );
            let tw = Twist {
                linear: point(v),
                angular: Point {
                    x: 0.0,
                    y: 0.0,
                    z: w,
                },
            };
            self.report.commands_sent += 1;
            if let Some(a) = array.as_mut() {
                a.twists[d] = tw;
                continue;
            }
            match &self.topics.cmd_vel[d] {
                CmdVel::Plain(p) => {
                    p.publish(tw);
                }
                CmdVel::Stamped(p) => {
                    p.publish(TwistStamped {
                        header: Header {
                            stamp: heard.stamp,
                            frame_id: "map".into(),
                        },
                        twist: tw,
                    });
                }
            }
        }
        if let (Some(a), Some((_, p))) = (array, &self.topics.swarm)
            && self.latest.iter().any(Option::is_some)
        {
            p.publish(a);
        }
    }

    /// The plan under way has ended: reported, and a command re-formed without drones dropped
    /// on the way. True when the node is done (a show, with no `run_for_s`).
    fn finish(&mut self, now: f64, log: &mut dyn FnMut(&str)) -> bool {
        let Some(a) = self.active.take() else {
            return false;
        };
        let cfg = self.cfg;
        let mut worst: f64 = 0.0;
        for d in 0..cfg.drones {
            if let (Some(k), Some(Heard { position: p, .. })) = (a.slot[d], self.latest[d]) {
                worst = worst.max((a.plan.sample(k, a.plan.duration_s).position - p).norm());
            }
        }
        let live = a.slot.iter().flatten().count();
        self.say(
            serde_json::json!({"event": if a.show { "show_finished" } else { "arrived" },
                "drones": live, "max_error_m": worst,
                "observed_closest_m": self.report.observed_closest_m}),
            log,
        );
        if a.show {
            self.report.show_finished = true;
            self.report.show_end_error_m = worst;
            return cfg.run_for_s.is_none();
        }
        if let Some(cmd) = a.command
            && a.formed_for > self.alive.iter().filter(|x| **x).count()
        {
            // A drone was dropped during the transition: re-form without it.
            let ids: Vec<usize> = (0..cfg.drones)
                .filter(|&d| self.alive[d] && self.latest[d].is_some())
                .collect();
            let start: Vec<Vec3> = ids
                .iter()
                .filter_map(|&d| self.latest[d].map(|l| l.position))
                .collect();
            let event = match plan_command(&cmd, &start, cfg) {
                Ok((plan, cert)) if cert.certified => {
                    let e = serde_json::json!({"event": "replanned", "certified": true,
                        "fly_on": ids.len(), "min_separation_m": cert.min_separation_m});
                    self.active = Some(Active::command(plan, now, &ids, cfg.drones, cmd));
                    e
                }
                Ok(_) => serde_json::json!({"event": "replan_failed", "reason": "not certified"}),
                Err(e) => serde_json::json!({"event": "replan_failed", "reason": e}),
            };
            self.say(event, log);
        }
        false
    }
}

/// Runs the node; with `show`, flies that plan (gap-filled by `replan` when a drone drops) and
/// returns when it is done. `log` gets one line per event. Each control period is one
/// [`Node::tick`]: poses in, silent drones dropped (and a show gap-filled), the show started
/// when every drone is ready, commands planned, the plan tracked, `cmd_vel` out.
pub fn run(
    cfg: &ControlConfig,
    show: Option<(Plan, &mut Replan<'_>)>,
    log: &mut dyn FnMut(&str),
) -> Result<ControlReport, Ros2Error> {
    if !(cfg.rate_hz > 0.0 && cfg.rate_hz <= 100.0) || cfg.drones == 0 {
        return Err(Ros2Error::Config(
            "rate within (0, 100] Hz and at least one drone".into(),
        ));
    }
    let (show_plan, replan) = match show {
        Some((p, r)) => (Some(p), Some(r)),
        None => (None, None),
    };
    if let Some(p) = &show_plan
        && p.segments.len() != cfg.drones
    {
        return Err(Ros2Error::Config(format!(
            "the show has {} drones, the node was given {}",
            p.segments.len(),
            cfg.drones
        )));
    }
    let mut bus = Bus::new(
        NODE_NAME,
        &cfg.ros_args,
        cfg.domain_id,
        cfg.record.as_deref(),
    )?;
    let topics = Topics::open(&mut bus, cfg)?;
    let mut clock = NodeClock::new(&mut bus, cfg.use_sim_time)?;
    let mut node = Node::new(cfg, topics, show_plan, replan);
    let wall = Instant::now();
    let period = 1.0 / cfg.rate_hz;
    let started_wall = wall.elapsed().as_secs_f64();
    node.say(
        serde_json::json!({"event": "ready", "drones": cfg.drones,
            "separation": cfg.envelope.separation,
            "mode": if node.pending_show.is_some() { "show" } else { "commands" }}),
        log,
    );
    let mut next_tick: Option<f64> = None;
    loop {
        if stopped(&cfg.stop) {
            break;
        }
        let Some(now) = clock.now() else {
            // Waiting for the first /clock.
            std::thread::sleep(Duration::from_millis(5));
            if cfg
                .run_for_s
                .is_some_and(|r| wall.elapsed().as_secs_f64() - started_wall > r)
            {
                break;
            }
            continue;
        };
        if cfg.run_for_s.is_some_and(|r| now > r) {
            break;
        }
        let due = *next_tick.get_or_insert(now);
        if now < due {
            std::thread::sleep(Duration::from_millis(2));
            continue;
        }
        next_tick = Some(due + period * ((now - due) / period).floor().max(0.0) + period);
        if node.tick(&bus, now, log) {
            break;
        }
    }
    node.say(serde_json::json!({"event": "stopped"}), log);
    let mut report = std::mem::take(&mut node.report);
    drop(node);
    report.recorded = bus.finish()?;
    Ok(report)
}

type Accepted = (Command, Plan, aeroswarm_plan::Certificate, Vec<usize>);

/// Checks and plans one command (the node's reply to it).
fn handle_command(
    text: &str,
    now: f64,
    last_command: &mut f64,
    latest: &[Option<Heard>],
    alive: &[bool],
    in_show: bool,
    cfg: &ControlConfig,
) -> Result<Accepted, String> {
    if now - *last_command < cfg.min_command_interval_s {
        return Err(format!(
            "rate-limited: at most one command every {} s",
            cfg.min_command_interval_s
        ));
    }
    *last_command = now;
    if in_show {
        return Err("a show is being flown; commands are refused until it ends".into());
    }
    let cmd = parse_command(text)?;
    let ids: Vec<usize> = (0..alive.len()).filter(|&d| alive[d]).collect();
    if let Some(missing) = ids.iter().find(|&&d| latest[d].is_none()) {
        return Err(format!("no pose from /drone_{missing} yet"));
    }
    let start: Vec<Vec3> = ids
        .iter()
        .filter_map(|&d| latest[d].map(|l| l.position))
        .collect();
    let (plan, cert) = plan_command(&cmd, &start, cfg)?;
    if !cert.certified {
        return Err(format!(
            "the transition is not certified (closest {:.2} m for {})",
            cert.min_separation_m, cfg.envelope.separation
        ));
    }
    Ok((cmd, plan, cert, ids))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_heading_command_follows_the_plan_the_shorter_way_within_the_limit() {
        let mut env = Envelope::new(
            Separation::sphere(1.5),
            PlanLimits {
                max_speed_horizontal_mps: 5.0,
                max_speed_vertical_mps: 2.0,
                max_accel_mps2: 3.0,
            },
        );
        // On the plan: its rate. Behind by 0.2 rad: gain × 0.2 more.
        assert_eq!(yaw_rate_command((1.0, 0.3), Some(1.0), 2.0, &env), 0.3);
        assert!((yaw_rate_command((1.0, 0.3), Some(0.8), 2.0, &env) - 0.7).abs() < 1e-12);
        // Across ±π the shorter way: from 3.1 to −3.1 is +0.083 rad, not −6.2.
        let w = yaw_rate_command((-3.1, 0.0), Some(3.1), 1.0, &env);
        assert!((w - (2.0 * std::f64::consts::PI - 6.2)).abs() < 1e-9, "{w}");
        // No heading heard: the plan's rate; a limit caps the correction.
        assert_eq!(yaw_rate_command((2.0, 0.1), None, 5.0, &env), 0.1);
        env.max_yaw_rate_rad_s = Some(0.5);
        assert_eq!(yaw_rate_command((2.0, 0.1), Some(0.0), 5.0, &env), 0.5);
    }
    use proptest::prelude::*;

    #[test]
    fn bad_commands_say_what_is_wrong() {
        let cases = [
            ("{not json", "not JSON at 1:2"),
            ("[1, 2]", "a command is a JSON object"),
            ("{}", "give `pattern_type`"),
            (
                r#"{"pattern_type": "circle", "scale": "big"}"#,
                "`scale` must be a number",
            ),
            (r#"{"pattern_type": "circle", "scale": NaN}"#, "not JSON"),
            (
                r#"{"pattern_type": "circle", "scale": -3}"#,
                "`scale` must be positive",
            ),
            (r#"{"pattern_type": "circle", "scale": 1e999}"#, "not JSON"),
            (
                r#"{"pattern_type": "circle", "center": [1, 2]}"#,
                "`center` must be [x, y, z]",
            ),
            (
                r#"{"pattern_type": "circle", "transition_s": -1}"#,
                "`transition_s` must be a positive",
            ),
            (r#"{"pattern_type": "no_such_shape"}"#, "no_such_shape"),
        ];
        for (text, want) in cases {
            let e = parse_command(text).unwrap_err();
            assert!(e.contains(want), "{text}: {e}");
        }
    }

    fn line(n: usize) -> Vec<Vec3> {
        (0..n)
            .map(|i| Vec3::new(3.0 * i as f64, 0.0, 5.0))
            .collect()
    }

    #[test]
    fn commands_that_break_the_fence_the_floor_or_the_spacing_are_refused() {
        let cfg = ControlConfig::default();
        let cases = [
            (
                r#"{"pattern_type": "circle", "scale": 10, "center": [500, 0, 10]}"#,
                "outside the geofence",
            ),
            (
                r#"{"pattern_type": "circle", "scale": 150, "center": [0, 0, 10]}"#,
                "does not fit the geofence",
            ),
            (
                r#"{"pattern_type": "circle", "scale": 10, "center": [0, 0, 0.5]}"#,
                "below the altitude floor",
            ),
            (
                r#"{"pattern_type": "circle", "scale": 0.5, "center": [0, 0, 10]}"#,
                "inside the separation",
            ),
        ];
        for (text, want) in cases {
            let cmd = parse_command(text).unwrap();
            let e = plan_command(&cmd, &line(8), &cfg).unwrap_err();
            assert!(e.contains(want), "{text}: {e}");
        }
    }

    #[test]
    fn commands_are_rate_limited_and_refused_during_a_show() {
        let cfg = ControlConfig::default();
        let latest: Vec<_> = line(4)
            .into_iter()
            .map(|p| {
                Some(Heard {
                    position: p,
                    stamp: Time::default(),
                    received_s: 0.0,
                    measured_s: 0.0,
                })
            })
            .collect();
        let alive = vec![true; 4];
        let text = r#"{"pattern_type": "circle", "scale": 5, "center": [4, 0, 6]}"#;
        let mut last = f64::NEG_INFINITY;
        assert!(handle_command(text, 10.0, &mut last, &latest, &alive, false, &cfg).is_ok());
        let e = handle_command(text, 10.5, &mut last, &latest, &alive, false, &cfg).unwrap_err();
        assert!(e.contains("rate-limited"), "{e}");
        let e = handle_command(text, 20.0, &mut last, &latest, &alive, true, &cfg).unwrap_err();
        assert!(e.contains("show is being flown"), "{e}");
        // A dropped drone is left out of the plan.
        let alive = vec![true, false, true, true];
        let (_, plan, _, ids) =
            handle_command(text, 30.0, &mut last, &latest, &alive, false, &cfg).unwrap();
        assert_eq!(ids, [0, 2, 3]);
        assert_eq!(plan.segments.len(), 3);
    }

    #[test]
    fn the_fence_clips_velocities_that_point_out() {
        let fence = Aabb {
            min: Vec3::new(-10.0, -10.0, 0.0),
            max: Vec3::new(10.0, 10.0, 20.0),
        };
        let v = fence_velocity(
            Vec3::new(9.5, 0.0, 1.2),
            Vec3::new(3.0, -2.0, -5.0),
            Some(&fence),
            1.0,
            1.0,
        );
        assert!(
            (v.x - 0.5).abs() < 1e-12 && v.y == -2.0 && (v.z + 0.2).abs() < 1e-12,
            "{v:?}"
        );
        let v = fence_velocity(
            Vec3::new(11.0, 0.0, 5.0),
            Vec3::new(3.0, 0.0, 0.0),
            Some(&fence),
            1.0,
            1.0,
        );
        assert_eq!(v.x, 0.0);
        let v = fence_velocity(
            Vec3::new(0.0, 0.0, 5.0),
            Vec3::new(f64::NAN, 1.0, 0.0),
            None,
            0.0,
            1.0,
        );
        assert_eq!(v, Vec3::new(0.0, 1.0, 0.0));
    }

    #[test]
    fn the_seeds_command_plans_a_certified_circle_from_where_the_drones_are() {
        let cmd =
            parse_command(r#"{"pattern_type": "circle", "scale": 10.0, "center": [0, 0, 10]}"#)
                .unwrap();
        let start = line(8);
        let (plan, cert) = plan_command(&cmd, &start, &ControlConfig::default()).unwrap();
        assert!(cert.certified, "{cert:?}");
        for (d, s) in start.iter().enumerate() {
            assert!((plan.sample(d, 0.0).position - s).norm() < 1e-9);
            let end = plan.sample(d, plan.duration_s).position;
            assert!(
                ((end - Vec3::new(0.0, 0.0, 10.0)).norm() - 10.0).abs() < 1e-6,
                "{end:?}"
            );
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(400))]
        /// Fuzz: any text, and JSON commands with arbitrary values in the known keys, gets a
        /// command or an error, never a panic.
        #[test]
        fn the_command_parser_never_panics(text in ".{0,200}") {
            let _ = parse_command(&text);
        }

        #[test]
        fn structured_commands_never_panic(
            kind in prop::sample::select(vec!["circle", "star", "grid", "heart", "line", "sphere", "x", ""]),
            scale in prop_oneof![any::<f64>().prop_map(|x| x.to_string()), ".{0,8}".prop_map(|s| format!("{s:?}"))],
            center in prop::collection::vec(-1e6f64..1e6, 0..5),
            t in any::<f64>(),
        ) {
            let text = format!(
                r#"{{"pattern_type": "{kind}", "scale": {scale}, "center": {center:?}, "transition_s": {t}}}"#
            );
            if let Ok(cmd) = parse_command(&text) {
                // Whatever parses is planned or refused cleanly for a small fleet.
                let _ = plan_command(&cmd, &line(4), &ControlConfig::default());
            }
        }
    }
}
