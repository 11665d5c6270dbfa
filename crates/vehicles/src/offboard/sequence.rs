//! Firmware sequences: the steps that arm a vehicle and take it off, land it, hold it or send
//! it home, each a command (acknowledged through the [command protocol](super::command)) and a
//! confirmation read back from telemetry (`HEARTBEAT`'s mode and armed flag, or a height), run
//! for many vehicles at once, each at its own pace, while set-points keep streaming to those
//! that need them (PX4 leaves offboard when they stop).
//!
//! - PX4 offboard (docs.px4.io, Offboard Mode): set-points streamed for more than a second
//!   before the switch ("must be streamed for more than one second before arming or
//!   switching"), then `DO_SET_MODE` offboard, then arm; the stream continues (below 2 Hz PX4
//!   leaves offboard after `COM_OF_LOSS_T`). Landing: `MAV_CMD_NAV_LAND` (auto.land), then
//!   PX4 disarms by itself once landed (`COM_DISARM_LAND`).
//! - ArduPilot Copter GUIDED (ardupilot.org/dev/docs/copter-commands-in-guided-mode.html): mode
//!   GUIDED, arm, `MAV_CMD_NAV_TAKEOFF` to the first altitude; position targets are obeyed only
//!   after the takeoff. Landing: `MAV_CMD_NAV_LAND` (LAND mode), which disarms on touchdown.

use std::time::{Duration, Instant};

use aeroswarm_types::Vec3;
use mavlink::common::MavMessage;

use super::command::{Answer, Command, InFlight};
use super::link::Links;
use super::{Autopilot, FlightMode, FlyConfig};
use crate::telemetry::Telemetry;

/// What confirms a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Confirm {
    /// A `HEARTBEAT` after the step began shows this mode.
    Mode(FlightMode),
    /// A `HEARTBEAT` after the step began shows this armed state.
    Armed(bool),
    /// Disarmed by a fresh `HEARTBEAT`, and on the ground by `EXTENDED_SYS_STATE` when the
    /// vehicle sends it.
    Landed,
    /// A fresh `HEARTBEAT` shows the vehicle armed in this mode (ready for the show clock).
    ArmedIn(FlightMode),
    /// A fresh position at least this high (show z, m).
    Above(f64),
}

/// One step of a sequence.
#[derive(Debug, Clone)]
pub(crate) struct Step {
    /// For reports ("offboard", "arm", "takeoff", "landed").
    pub name: &'static str,
    /// Sent (with retries) when the step begins; `None`: only wait for the confirmation.
    pub command: Option<Command>,
    /// What ends the step.
    pub confirm: Confirm,
    /// Keep streaming set-points to the vehicle during the step.
    pub stream: bool,
    /// The step does not begin before this long after the sequence began.
    pub not_before: Duration,
    /// Longest the step may take.
    pub timeout: Duration,
}

impl Step {
    fn new(name: &'static str, command: Option<Command>, confirm: Confirm, timeout_s: f64) -> Step {
        Step {
            name,
            command,
            confirm,
            stream: false,
            not_before: Duration::ZERO,
            timeout: Duration::from_secs_f64(timeout_s),
        }
    }
}

/// `DO_SET_MODE` to `mode` for `autopilot`.
pub(crate) fn set_mode(autopilot: Autopilot, mode: FlightMode) -> Command {
    Command::new(
        mavlink::common::MavCmd::MAV_CMD_DO_SET_MODE,
        autopilot.mode_params(mode),
    )
}

/// The first phase, for every vehicle: its offboard mode (PX4 offboard after the set-point
/// stream has run for the lead-in; ArduCopter GUIDED).
pub(crate) fn mode_steps(cfg: &FlyConfig) -> Vec<Step> {
    let mut mode = Step::new(
        match cfg.autopilot {
            Autopilot::Px4 => "offboard",
            Autopilot::ArduPilot => "guided",
        },
        Some(set_mode(cfg.autopilot, FlightMode::Offboard)),
        Confirm::Mode(FlightMode::Offboard),
        cfg.arm_timeout_s,
    );
    if cfg.autopilot == Autopilot::Px4 {
        mode.stream = true;
        mode.not_before = Duration::from_secs_f64(cfg.lead_in_s.max(super::OFFBOARD_STREAM_S));
    }
    vec![mode]
}

/// Longest the arming of the whole fleet may take (wall s): PX4 (`COM_DISARM_PRFLT`) and
/// ArduCopter (`DISARM_DELAY`) disarm a vehicle left on the ground 10 s after arming, so
/// arming comes last, for every vehicle at once, and well inside that.
pub(crate) const ARM_WINDOW_S: f64 = 5.0;

/// The second phase, once every vehicle is in its mode: arm and, for ArduCopter, take off to
/// `takeoff_up_m` above the vehicle's origin (`start`: that point in the show frame).
pub(crate) fn arm_steps(cfg: &FlyConfig, takeoff_up_m: f64, start: Vec3) -> Vec<Step> {
    let t = cfg.arm_timeout_s.min(ARM_WINDOW_S);
    let mut arm = Step::new("arm", Some(Command::arm(true)), Confirm::Armed(true), t);
    arm.stream = cfg.autopilot == Autopilot::Px4;
    match cfg.autopilot {
        Autopilot::Px4 => vec![arm],
        Autopilot::ArduPilot => vec![
            arm,
            Step::new(
                "takeoff",
                Some(Command::new(
                    mavlink::common::MavCmd::MAV_CMD_NAV_TAKEOFF,
                    [
                        0.0,
                        0.0,
                        0.0,
                        f32::NAN,
                        f32::NAN,
                        f32::NAN,
                        takeoff_up_m as f32,
                    ],
                )),
                // Within 0.3 m of the takeoff height (ArduCopter completes its takeoff there).
                Confirm::Above(start.z - 0.3),
                cfg.arm_timeout_s + takeoff_up_m / 0.5,
            ),
        ],
    }
}

/// One command whose effect is a mode, confirmed by that mode; set-points keep streaming
/// until then (the vehicle may still be in offboard, which PX4 leaves without them).
fn into_mode(name: &'static str, command: Command, mode: FlightMode, cfg: &FlyConfig) -> Step {
    let mut step = Step::new(name, Some(command), Confirm::Mode(mode), cfg.arm_timeout_s);
    step.stream = true;
    step
}

/// Landing where the vehicle is, confirmed by the land mode, then by its disarming.
pub(crate) fn land_steps(cfg: &FlyConfig) -> Vec<Step> {
    vec![
        into_mode("land", Command::land(), FlightMode::Land, cfg),
        Step::new("landed", None, Confirm::Landed, cfg.land_timeout_s),
    ]
}

/// The firmware's own hold (PX4 auto.loiter, ArduCopter BRAKE), confirmed by the mode.
pub(crate) fn hold_steps(cfg: &FlyConfig) -> Vec<Step> {
    let command = set_mode(cfg.autopilot, FlightMode::Hold);
    vec![into_mode("hold", command, FlightMode::Hold, cfg)]
}

/// Return to launch, confirmed by the mode.
pub(crate) fn rtl_steps(cfg: &FlyConfig) -> Vec<Step> {
    let command = Command::return_to_launch();
    vec![into_mode("rtl", command, FlightMode::Rtl, cfg)]
}

/// The check just before the show clock starts: a fresh heartbeat shows the vehicle still
/// armed in its offboard mode (PX4 disarms by itself after `COM_DISARM_PRFLT` on the ground).
pub(crate) fn ready_steps() -> Vec<Step> {
    let mut ready = Step::new("ready", None, Confirm::ArmedIn(FlightMode::Offboard), 2.5);
    ready.stream = true;
    vec![ready]
}

/// A vehicle that says it is disarmed, confirmed by a heartbeat newer than the step.
pub(crate) fn disarmed_steps() -> Vec<Step> {
    vec![Step::new("disarmed", None, Confirm::Armed(false), 3.5)]
}

/// How one vehicle's sequence ended.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Done {
    /// Every step confirmed, after this long.
    Confirmed(Duration),
    /// A step failed: its name and why.
    Failed(&'static str, String),
}

/// One vehicle's progress through its steps.
struct Runner {
    steps: Vec<Step>,
    at: usize,
    /// When the current step began, and the vehicle's heartbeat count then.
    began: Option<(Instant, usize)>,
    command: Option<InFlight>,
    accepted: bool,
    done: Option<Done>,
}

impl Runner {
    fn confirmed(&self, step: &Step, tm: &Telemetry, autopilot: Autopilot, beats: usize) -> bool {
        let fresh_beat = tm.heartbeats > beats;
        match step.confirm {
            Confirm::Mode(m) => {
                fresh_beat && tm.custom_mode.and_then(|c| autopilot.mode_of(c)) == Some(m)
            }
            Confirm::Armed(a) => fresh_beat && tm.armed == Some(a),
            Confirm::Landed => {
                fresh_beat
                    && tm.armed == Some(false)
                    && tm.landed.is_none_or(|l| {
                        l == mavlink::common::MavLandedState::MAV_LANDED_STATE_ON_GROUND
                    })
            }
            Confirm::ArmedIn(m) => {
                fresh_beat
                    && tm.armed == Some(true)
                    && tm.custom_mode.and_then(|c| autopilot.mode_of(c)) == Some(m)
            }
            Confirm::Above(z) => tm
                .position
                .is_some_and(|(p, at)| p.z >= z && self.began.is_some_and(|(b, _)| at >= b)),
        }
    }

    /// Advances the vehicle by what its telemetry says at `now`.
    fn advance(
        &mut self,
        d: usize,
        links: &Links,
        cfg: &FlyConfig,
        tm: &Telemetry,
        started: Instant,
        now: Instant,
    ) {
        let Some(step) = self.steps.get(self.at).cloned() else {
            self.done = Some(Done::Confirmed(now - started));
            return;
        };
        let (began, beats) = match self.began {
            Some(b) => b,
            None => {
                if now - started < step.not_before {
                    return;
                }
                self.began = Some((now, tm.heartbeats));
                if let Some(c) = step.command {
                    let f = InFlight::start(c, now);
                    links.send(d, &f.message(links.system(d)));
                    self.command = Some(f);
                }
                (now, tm.heartbeats)
            }
        };
        if let Some(f) = self.command.as_mut().filter(|_| !self.accepted) {
            let (answer, resend) = f.poll(tm, now, &cfg.commands);
            if resend {
                links.send(d, &f.message(links.system(d)));
            }
            match answer {
                Answer::Accepted => self.accepted = true,
                Answer::Waiting => {}
                refused => {
                    self.done = Some(Done::Failed(step.name, refused.describe(&f.command)));
                    return;
                }
            }
        }
        let acked = self.accepted || step.command.is_none();
        if acked && self.confirmed(&step, tm, cfg.autopilot, beats) {
            self.at += 1;
            self.began = None;
            self.command = None;
            self.accepted = false;
            if self.at == self.steps.len() {
                self.done = Some(Done::Confirmed(now - started));
            }
            return;
        }
        if now - began > step.timeout {
            let why = match (&self.command, acked) {
                (Some(f), false) => format!("{} not acknowledged", f.command.name()),
                _ => format!("{} not confirmed by telemetry", describe(step.confirm)),
            };
            self.done = Some(Done::Failed(
                step.name,
                format!("{why} within {:.1} s", step.timeout.as_secs_f64()),
            ));
        }
    }
}

fn describe(c: Confirm) -> String {
    match c {
        Confirm::Mode(m) => format!("mode {m:?}").to_lowercase(),
        Confirm::Armed(true) => "armed".into(),
        Confirm::Armed(false) => "disarmed".into(),
        Confirm::Landed => "disarmed on the ground".into(),
        Confirm::ArmedIn(m) => format!("armed in mode {m:?}").to_lowercase(),
        Confirm::Above(z) => format!("height {z:.1} m"),
    }
}

/// Runs `steps(d)` for every drone in `who` at once, streaming `stream(d)` to those whose
/// current step asks for it and to every drone of `keep_alive` (vehicles waiting in offboard
/// meanwhile), and a ground-station heartbeat once a second, until every one has confirmed or
/// failed, or `interrupted()` (the rest then fail as interrupted). Returns each drone's
/// outcome, in `who`'s order.
pub(crate) fn run(
    links: &Links,
    cfg: &FlyConfig,
    who: &[usize],
    steps: &dyn Fn(usize) -> Vec<Step>,
    stream: &dyn Fn(usize, &Telemetry) -> Option<MavMessage>,
    keep_alive: &[usize],
    interrupted: &dyn Fn() -> bool,
) -> Vec<(usize, Done)> {
    let mut runners: Vec<Runner> = who
        .iter()
        .map(|&d| Runner {
            steps: steps(d),
            at: 0,
            began: None,
            command: None,
            accepted: false,
            done: None,
        })
        .collect();
    let period = Duration::from_secs_f64(1.0 / cfg.rate_hz);
    let started = Instant::now();
    while runners.iter().any(|r| r.done.is_none()) {
        let now = Instant::now();
        links.heartbeat_if_due();
        let tele = links.snapshot();
        let stop = interrupted();
        for &d in keep_alive {
            if let Some(m) = stream(d, &tele[d]) {
                links.send(d, &m);
            }
        }
        for (r, &d) in runners.iter_mut().zip(who) {
            // A vehicle done with a streamed last step (PX4 armed in offboard) keeps getting
            // set-points while the others finish, or it leaves offboard after COM_OF_LOSS_T.
            let streams = match r.done {
                None => r.steps.get(r.at).is_some_and(|s| s.stream),
                Some(Done::Confirmed(_)) => r.steps.last().is_some_and(|s| s.stream),
                Some(Done::Failed(..)) => false,
            };
            if streams && let Some(m) = stream(d, &tele[d]) {
                links.send(d, &m);
            }
            if r.done.is_some() {
                continue;
            }
            if stop {
                let name = r.steps.get(r.at).map_or("end", |s| s.name);
                r.done = Some(Done::Failed(name, "interrupted by the operator".into()));
                continue;
            }
            r.advance(d, links, cfg, &tele[d], started, now);
        }
        std::thread::sleep(period);
    }
    runners
        .into_iter()
        .zip(who)
        .map(|(r, &d)| (d, r.done.unwrap_or(Done::Confirmed(Duration::ZERO))))
        .collect()
}
