//! MAVLink flight of a certified plan, as an operator runs it: every vehicle checked before it
//! is armed ([`preflight`]), armed and brought to the start by its firmware's sequence with
//! every command acknowledged or retried ([`sequence`], [`command`]) and its mode and armed
//! state confirmed from `HEARTBEAT` before the show clock starts; a vehicle that is refused
//! or does not confirm is excluded and the rest fly a certified plan without it (or, with
//! `require_all`, nothing flies). During the show each drone's trajectory is streamed as
//! `SET_POSITION_TARGET_LOCAL_NED` (position, velocity and acceleration feed-forward, NED) and
//! its telemetry compared with the plan ([`show`]); a drone that strays, goes silent, disarms
//! or leaves offboard gets the per-drone policy, and the others a gap-fill certified with it
//! standing there (or, when none is, a hold where they are). At the end every vehicle lands
//! and its disarming is confirmed; an operator's abort applies the abort policy (hold, land,
//! a certified return to the ground grid, or RTL) to all, confirmed per vehicle. Every tick
//! hands a [`DroneReport`] per drone to the caller, which [`crate::status`] draws as a table.
//! The alternative for autopilots that fly on their own: the plan as missions
//! ([`upload_mission`]).
//!
//! Links are `mavlink` connection strings (`udpout:HOST:PORT`, `udpin:…`, `tcpout:…`); each link
//! carries up to 254 vehicles by system id, so a fleet of thousands is several links, each with
//! its own id space ([`Fleet`]). MAVLink 2 is sent; MAVLink 1 is accepted (pymavlink sends it by
//! default). Positions are the show's frame (ENU, REP 103) inside aeroswarm and NED on the wire.

pub mod command;
pub mod dialect;
mod flight;
mod leds;
mod link;
mod mission;
pub mod preflight;
mod sequence;
mod show;

pub use flight::fly;
pub use mission::{mission_items, upload_mission};
pub use show::setpoint;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use aeroswarm_plan::Plan;
use aeroswarm_types::Vec3;
use mavlink::common;

use crate::geodetic::Origin;
use crate::telemetry::PositionSource;
use command::Protocol;
use preflight::Thresholds;

/// Which autopilot firmware the vehicles run (their mode numbers differ).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Autopilot {
    /// PX4: custom main mode 6 (offboard).
    Px4,
    /// ArduPilot Copter: custom mode 4 (guided).
    ArduPilot,
}

impl Autopilot {
    /// The `MAV_AUTOPILOT` its heartbeat names.
    pub fn firmware(self) -> common::MavAutopilot {
        match self {
            Autopilot::Px4 => common::MavAutopilot::MAV_AUTOPILOT_PX4,
            Autopilot::ArduPilot => common::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        }
    }

    /// `MAV_CMD_DO_SET_MODE`'s parameters for `mode`: custom mode enabled (param 1), then PX4's
    /// main and sub mode (params 2 and 3: offboard 6; auto 4 with loiter 3, rtl 5, land 6) or
    /// ArduCopter's mode number (param 2: guided 4, rtl 6, land 9, brake 17: it stops and holds
    /// position on its own, where LOITER would take its height from an RC throttle).
    pub fn mode_params(self, mode: FlightMode) -> [f32; 7] {
        let (main, sub) = match (self, mode) {
            (Autopilot::Px4, FlightMode::Offboard) => (6.0, 0.0),
            (Autopilot::Px4, FlightMode::Hold) => (4.0, 3.0),
            (Autopilot::Px4, FlightMode::Rtl) => (4.0, 5.0),
            (Autopilot::Px4, FlightMode::Land) => (4.0, 6.0),
            (Autopilot::ArduPilot, FlightMode::Offboard) => (4.0, 0.0),
            (Autopilot::ArduPilot, FlightMode::Hold) => (17.0, 0.0),
            (Autopilot::ArduPilot, FlightMode::Rtl) => (6.0, 0.0),
            (Autopilot::ArduPilot, FlightMode::Land) => (9.0, 0.0),
        };
        let custom = common::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED.bits() as f32;
        [custom, main, sub, 0.0, 0.0, 0.0, 0.0]
    }

    /// The mode a heartbeat's `custom_mode` names, when it is one the flight uses (PX4 puts
    /// its main mode in bits 16–23 and its sub mode in bits 24–31).
    pub fn mode_of(self, custom_mode: u32) -> Option<FlightMode> {
        [
            FlightMode::Offboard,
            FlightMode::Hold,
            FlightMode::Land,
            FlightMode::Rtl,
        ]
        .into_iter()
        .find(|&m| {
            let p = self.mode_params(m);
            match self {
                Autopilot::Px4 => {
                    let main = (custom_mode >> 16) & 0xff;
                    let sub = (custom_mode >> 24) & 0xff;
                    main == p[1] as u32 && (main == 6 || sub == p[2] as u32)
                }
                Autopilot::ArduPilot => custom_mode == p[1] as u32,
            }
        })
    }
}

/// The flight modes a flight commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FlightMode {
    /// Streamed set-points: PX4 offboard, ArduCopter GUIDED.
    Offboard,
    /// Hover where it is: PX4 hold (auto.loiter), ArduCopter BRAKE.
    Hold,
    /// Land where it is.
    Land,
    /// Return to launch.
    Rtl,
}

/// What to do with a drone that strays, goes silent, disarms or leaves offboard.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Policy {
    /// Hold where it was last seen (position set-points there).
    Hold,
    /// Land where it is (`MAV_CMD_NAV_LAND`).
    Land,
    /// Return to launch (`MAV_CMD_NAV_RETURN_TO_LAUNCH`).
    Rtl,
}

/// What every vehicle still flying does when the operator aborts (Ctrl-C, SIGTERM).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AbortPolicy {
    /// The firmware's hold, confirmed by its mode.
    Hold,
    /// Land in place, confirmed by the land mode and then by disarming.
    Land,
    /// Fly a certified plan from where the fleet is back to the ground grid, then land
    /// (land in place when no such plan certifies).
    Return,
    /// The firmware's return to launch, confirmed by its mode.
    Rtl,
}

/// One vehicle: which link it is on and its system id there.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Vehicle {
    /// Index into [`Fleet::links`].
    pub link: usize,
    /// MAVLink system id on that link (1–255).
    pub system_id: u8,
    /// Where the vehicle's `LOCAL_NED` origin is in show coordinates (m), when its estimator
    /// did not start at the show's origin (PX4 and ArduPilot start it where they booted).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub local_origin: Option<[f64; 3]>,
    /// Which vehicle type of a mixed fleet it is (the show's `[[vehicles]]` name): checked
    /// against the type the plan gives its drone, so a small drone never flies a large one's
    /// trajectory.
    #[serde(rename = "type", default, skip_serializing_if = "Option::is_none")]
    pub vehicle_type: Option<String>,
}

/// Links and which vehicle flies which drone.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Fleet {
    /// Connection strings.
    pub links: Vec<String>,
    /// `vehicles[d]`: drone `d`'s vehicle.
    pub vehicles: Vec<Vehicle>,
}

impl Fleet {
    /// One link per drone, system id 1 on each.
    pub fn one_per_link(links: &[String]) -> Fleet {
        Fleet {
            links: links.to_vec(),
            vehicles: (0..links.len())
                .map(|link| Vehicle {
                    link,
                    system_id: 1,
                    local_origin: None,
                    vehicle_type: None,
                })
                .collect(),
        }
    }

    /// Checks ids: 1–255, unique per link, links in range.
    pub fn check(&self, drones: usize) -> Result<(), OffboardError> {
        if self.vehicles.len() != drones {
            return Err(OffboardError::Fleet(format!(
                "{} vehicles for {drones} drones",
                self.vehicles.len()
            )));
        }
        let mut seen = std::collections::HashSet::new();
        for (d, v) in self.vehicles.iter().enumerate() {
            if v.link >= self.links.len() {
                return Err(OffboardError::Fleet(format!(
                    "drone {d}: link {} of {}",
                    v.link,
                    self.links.len()
                )));
            }
            if v.system_id == 0 || v.system_id == 255 || !seen.insert((v.link, v.system_id)) {
                return Err(OffboardError::Fleet(format!(
                    "drone {d}: system id {} is 0, 255 (the ground station's) or used twice on link {}",
                    v.system_id, v.link
                )));
            }
        }
        Ok(())
    }

    /// Checks the vehicles' types against the plan's mixed-fleet table: with one, every
    /// vehicle must name the type of the drone it flies; without one, none may name a type.
    pub fn check_types(
        &self,
        table: Option<&aeroswarm_plan::fleet::Vehicles>,
    ) -> Result<(), OffboardError> {
        for (d, v) in self.vehicles.iter().enumerate() {
            match (table, &v.vehicle_type) {
                (None, None) => {}
                (None, Some(t)) => {
                    return Err(OffboardError::Fleet(format!(
                        "drone {d}: the vehicle says it is a `{t}`, but the plan has no vehicle \
                         types"
                    )));
                }
                (Some(tab), got) => {
                    let want = &tab.type_of(d).name;
                    if got.as_ref() != Some(want) {
                        return Err(OffboardError::Fleet(format!(
                            "drone {d} is a `{want}` in the plan, but its vehicle {}: a mixed \
                             fleet's fleet file names each vehicle's `type`",
                            got.as_ref()
                                .map_or("names no type".to_string(), |g| format!("is a `{g}`"))
                        )));
                    }
                }
            }
        }
        Ok(())
    }
}

/// Settings of a flight.
#[derive(Debug, Clone)]
pub struct FlyConfig {
    /// Set-point rate (Hz); PX4 leaves offboard below 2 Hz.
    pub rate_hz: f64,
    /// Firmware.
    pub autopilot: Autopilot,
    /// What to do with a drone that strays, goes silent, disarms or leaves offboard.
    pub policy: Policy,
    /// What every vehicle does when the operator aborts.
    pub abort_policy: AbortPolicy,
    /// Largest distance from the plan before the policy applies (m).
    pub max_deviation_m: f64,
    /// Silence (no telemetry) before the policy applies (s of wall time).
    pub silence_s: f64,
    /// Show seconds per wall second (1 for real flights; faster for tests).
    pub speedup: f64,
    /// Wall seconds the start set-point streams before the switch to offboard (at least
    /// [`OFFBOARD_STREAM_S`]).
    pub lead_in_s: f64,
    /// The show's place on the Earth: its heading turns the show frame into ENU (and so NED),
    /// and `GLOBAL_POSITION_INT` fixes are placed with it. `None`: the show frame is ENU and
    /// GPS-only vehicles cannot be placed.
    pub origin: Option<Origin>,
    /// Refuse to fly unless every vehicle passes preflight and confirms its arming (otherwise
    /// the rest fly a certified plan without the ones that did not).
    pub require_all: bool,
    /// Preflight thresholds.
    pub preflight: Thresholds,
    /// Longest wait for every vehicle's preflight telemetry (wall s).
    pub preflight_s: f64,
    /// The command protocol's timeout and tries.
    pub commands: Protocol,
    /// Longest a mode change, arming or takeoff may take to be confirmed (wall s).
    pub arm_timeout_s: f64,
    /// Longest a landing may take to be confirmed by disarming (wall s).
    pub land_timeout_s: f64,
    /// Set (by Ctrl-C or SIGTERM at the command line) to abort: every vehicle still flying
    /// gets the abort policy at once.
    pub abort: Option<Arc<AtomicBool>>,
    /// The show's light program, one track per drone of the plan ([`leds`]: ArduPilot's RGB
    /// LEDs through `LED_CONTROL`; PX4 has no MAVLink message for its LED). `None`: no lights.
    pub lights: Option<aeroswarm_mission::lights::Lights>,
}

/// Wall seconds of set-point stream before the switch to offboard (PX4 wants more than one).
pub const OFFBOARD_STREAM_S: f64 = 1.2;

/// Height ArduCopter takes off to when the plan starts on the ground (m): its takeoff is
/// refused below the vehicle ("can't takeoff downwards"), and it obeys position targets only
/// once in the air, so until the plan climbs past this height above the pad the set-points hold
/// it there, on its own takeoff column.
pub const ARDUPILOT_TAKEOFF_M: f64 = 1.0;

impl Default for FlyConfig {
    fn default() -> Self {
        FlyConfig {
            rate_hz: 10.0,
            autopilot: Autopilot::Px4,
            policy: Policy::Hold,
            abort_policy: AbortPolicy::Land,
            max_deviation_m: 2.0,
            silence_s: 2.0,
            speedup: 1.0,
            lead_in_s: OFFBOARD_STREAM_S,
            origin: None,
            require_all: false,
            preflight: Thresholds::default(),
            preflight_s: 5.0,
            commands: Protocol::default(),
            arm_timeout_s: 10.0,
            land_timeout_s: 90.0,
            abort: None,
            lights: None,
        }
    }
}

impl FlyConfig {
    fn check(&self) -> Result<(), OffboardError> {
        if !(self.rate_hz >= 2.0 && self.rate_hz <= 100.0) {
            return Err(OffboardError::Config(format!(
                "rate {} Hz: PX4 leaves offboard below 2 Hz; at most 100 Hz",
                self.rate_hz
            )));
        }
        if !(self.lead_in_s.is_finite()
            && self.lead_in_s >= OFFBOARD_STREAM_S
            && self.lead_in_s <= 60.0)
        {
            return Err(OffboardError::Config(format!(
                "lead-in {} s: PX4 wants more than a second of set-points before offboard \
                 ({OFFBOARD_STREAM_S} to 60 s)",
                self.lead_in_s
            )));
        }
        let positive = [
            self.speedup,
            self.max_deviation_m,
            self.silence_s,
            self.preflight_s,
            self.arm_timeout_s,
            self.land_timeout_s,
        ];
        if !positive.iter().all(|v| v.is_finite() && *v > 0.0) {
            return Err(OffboardError::Config(
                "speedup, deviation, silence and timeouts must be positive".into(),
            ));
        }
        Ok(())
    }

    fn aborted(&self) -> bool {
        self.abort
            .as_ref()
            .is_some_and(|a| a.load(Ordering::Relaxed))
    }
}

/// Why a flight or upload failed.
#[derive(Debug, thiserror::Error)]
pub enum OffboardError {
    /// A link could not be opened.
    #[error("link `{0}`: {1}")]
    Link(String, std::io::Error),
    /// The fleet description is inconsistent.
    #[error("fleet: {0}")]
    Fleet(String),
    /// A bad setting.
    #[error("{0}")]
    Config(String),
    /// The mission protocol failed.
    #[error("drone {drone}: mission upload: {message}")]
    Mission {
        /// The drone.
        drone: usize,
        /// What happened.
        message: String,
    },
}

/// A drone's state during the flight.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub enum DroneState {
    /// Following the plan.
    Flying,
    /// Kept on the ground before takeoff (`reason`: the preflight problem or the sequence
    /// step that failed); the others fly a plan without it.
    Excluded {
        /// Why.
        reason: String,
    },
    /// Given the abort policy when the operator aborted at show time `at_s`.
    Aborted {
        /// Show time (s).
        at_s: f64,
        /// The policy applied.
        policy: AbortPolicy,
    },
    /// Commanded by the policy (`reason`) at show time `at_s`.
    Handled {
        /// What happened.
        reason: String,
        /// Show time (s).
        at_s: f64,
        /// The policy applied.
        policy: Policy,
    },
}

/// How a vehicle's flight ended, as confirmed by its telemetry.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Finish {
    /// Landed and disarmed, confirmed this long after the landing began (wall s).
    Landed {
        /// Wall seconds from the land command to the confirmed disarm.
        after_s: f64,
    },
    /// Disarmed on the ground without flying (excluded, or a refused start).
    Disarmed,
    /// In the firmware's hold, confirmed by its mode (the operator takes it from there).
    Holding,
    /// In return-to-launch, confirmed by its mode.
    Returning,
    /// Not confirmed: the step and why.
    Unconfirmed {
        /// The step ("land", "landed", "hold", ...).
        step: String,
        /// Why.
        reason: String,
    },
}

impl std::fmt::Display for Finish {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Finish::Landed { after_s } => write!(
                f,
                "landed and disarmed {after_s:.1} s after the land command"
            ),
            Finish::Disarmed => write!(f, "disarmed on the ground"),
            Finish::Holding => write!(f, "holding (confirmed by its mode)"),
            Finish::Returning => write!(f, "returning to launch (confirmed by its mode)"),
            Finish::Unconfirmed { step, reason } => write!(f, "{step} not confirmed: {reason}"),
        }
    }
}

impl Finish {
    /// Whether the vehicle ended where the flight meant it to, confirmed.
    pub fn confirmed(&self) -> bool {
        !matches!(self, Finish::Unconfirmed { .. })
    }
}

/// Wall-clock figures of a flight (s from the links opening).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct Timing {
    /// Vehicles, and how many were heard in preflight.
    pub vehicles: usize,
    /// When preflight ended.
    pub preflight_s: f64,
    /// How long arming took, first command to the last vehicle confirmed (mode, armed and,
    /// for ArduPilot, the takeoff).
    pub arming_s: f64,
    /// Slowest vehicle's arming sequence.
    pub slowest_arming_s: f64,
    /// When the show clock started.
    pub show_start_s: f64,
    /// Wall seconds from the show clock's start to the end of the plan's takeoff phase (when
    /// the plan has one).
    pub takeoff_s: Option<f64>,
    /// When the show ended (its end, or the abort).
    pub show_end_s: f64,
    /// How long the final landing (or the abort policy) took to be confirmed for all.
    pub finish_s: f64,
}

/// What a flight did: per drone, its events, preflight, timing and, when a gap-fill took over,
/// the plan the fleet finished on with each trajectory's original drone.
#[derive(Debug, Clone)]
pub struct Flight {
    /// Per drone.
    pub reports: Vec<DroneReport>,
    /// What happened, in order.
    pub events: Vec<String>,
    /// The preflight of every vehicle.
    pub preflight: Vec<preflight::Check>,
    /// Wall-clock figures.
    pub timing: Timing,
    /// The plan flown to the end when it is not the given one, and the original drone of each
    /// of its trajectories.
    pub replanned: Option<(Plan, Vec<usize>)>,
    /// Why nothing flew, when the start was refused.
    pub refused: Option<String>,
}

impl Flight {
    /// The drones that did not fly the show to its confirmed end, each with why.
    pub fn incomplete(&self) -> Vec<(usize, String)> {
        self.reports
            .iter()
            .filter_map(|r| {
                let why = match (&r.state, &r.finish) {
                    (DroneState::Excluded { reason }, _) => {
                        format!("excluded before takeoff: {reason}")
                    }
                    (DroneState::Aborted { at_s, policy }, finish) => format!(
                        "aborted at t = {at_s:.1} s ({}; {})",
                        format!("{policy:?}").to_lowercase(),
                        finish
                            .as_ref()
                            .map_or("not confirmed".into(), Finish::to_string)
                    ),
                    (
                        DroneState::Handled {
                            reason,
                            at_s,
                            policy,
                        },
                        finish,
                    ) => format!(
                        "{} at t = {at_s:.1} s ({reason}); {}",
                        format!("{policy:?}").to_lowercase(),
                        finish
                            .as_ref()
                            .map_or("not confirmed".into(), Finish::to_string)
                    ),
                    (DroneState::Flying, Some(Finish::Unconfirmed { step, reason })) => {
                        format!("{step} not confirmed: {reason}")
                    }
                    (DroneState::Flying, None) => "did not finish".into(),
                    (DroneState::Flying, Some(_)) => return None,
                };
                Some((r.drone, why))
            })
            .collect()
    }
}

/// `fly.json`: what a MAVLink flight did, per drone, with its events, preflight and timing
/// and, when a gap-fill took over, the plan the fleet finished on.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FlightLog {
    /// The frame of the positions in `drones` (MAVLink's `LOCAL_NED`).
    pub frame: String,
    /// Per drone.
    pub drones: Vec<DroneReport>,
    /// What happened, in order.
    pub events: Vec<String>,
    /// Every vehicle's preflight.
    pub preflight: Vec<preflight::Check>,
    /// Wall-clock figures.
    pub timing: Timing,
    /// Why nothing flew, when the start was refused.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refused: Option<String>,
    /// The gap-filled plan flown to the end, when there was one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub replanned: Option<ReplannedLog>,
}

/// Where `fly.json` keeps the gap-filled plan, and which original drone each of its
/// trajectories is.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ReplannedLog {
    /// The trajectories file beside `fly.json`.
    pub file: String,
    /// Original drone of each trajectory.
    pub original_ids: Vec<usize>,
}

/// What a flight did (or is doing), per drone.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DroneReport {
    /// The drone.
    pub drone: usize,
    /// Its link (index into [`Fleet::links`]).
    pub link: usize,
    /// Its system id on that link.
    pub system_id: u8,
    /// Set-points sent.
    pub setpoints: usize,
    /// Telemetry messages received.
    pub telemetry: usize,
    /// Of those, `LOCAL_POSITION_NED`.
    pub local_positions: usize,
    /// Of those, `GLOBAL_POSITION_INT`.
    pub global_positions: usize,
    /// Of those, `HEARTBEAT`.
    pub heartbeats: usize,
    /// Where the position came from.
    pub position_source: Option<PositionSource>,
    /// Wall seconds since the vehicle was last heard.
    pub telemetry_age_s: Option<f64>,
    /// Armed, by its last heartbeat.
    pub armed: Option<bool>,
    /// Flight mode, by its last heartbeat.
    pub mode: Option<String>,
    /// Distance of the last fresh position from the plan (m).
    pub deviation_m: Option<f64>,
    /// Largest distance of reported positions from the plan (m), while flying.
    pub max_deviation_m: f64,
    /// How long its arming sequence took to be confirmed (wall s).
    pub armed_after_s: Option<f64>,
    /// State now (at the end: the final state).
    pub state: DroneState,
    /// How it ended, confirmed (at the end).
    pub finish: Option<Finish>,
    /// What the vehicle said last (`STATUSTEXT`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub last_text: Option<String>,
}

/// What the others do after a drone is taken out mid-show.
#[derive(Debug, Clone)]
pub enum AfterLoss {
    /// A certified gap-fill: the plan, and how its drones relate to those of the plan being
    /// flown (which trajectory each is, whose slots each follows).
    GapFill(Plan, aeroswarm_mission::flight::Relabel),
    /// No gap-fill certifies, but the plan being flown does without the lost drone, with it
    /// standing where it was taken out: carry on.
    Continue,
    /// Neither certifies: the others cannot safely fly on.
    Unsafe,
}

/// The planning a flight needs from the mission layer, each result certified before it is
/// returned: it runs on a worker thread while set-points keep streaming.
pub trait Replanner: Send {
    /// What the others do after `lost` (index in `current`) is taken out at show time `at_s`
    /// at `at` (show frame), where it now holds or, when it `descends` (the `land` policy),
    /// from where it lands.
    fn lost(
        &mut self,
        current: &Plan,
        lost: usize,
        at_s: f64,
        at: Vec3,
        descends: bool,
    ) -> AfterLoss;
    /// Whether a drone held at `at` may land straight down with the others at `others`.
    fn landing_clear(&mut self, at: Vec3, others: &[Vec3]) -> bool;
    /// A plan without the `excluded` drones, who stay parked where it starts them, before
    /// takeoff, and how its drones relate to those of `plan`, a step per replan
    /// ([`aeroswarm_mission::flight::Relabel::composed`]: which drone each trajectory is).
    fn excluded(
        &mut self,
        plan: &Plan,
        excluded: &[usize],
    ) -> Option<(Plan, Vec<aeroswarm_mission::flight::Relabel>)>;
    /// A plan from show time `at_s` of `current` back to the ground grid.
    fn return_to_ground(&mut self, current: &Plan, at_s: f64) -> Option<Plan>;
}

/// What the flight tells its caller as it goes.
pub enum Progress<'a> {
    /// Preflight is done: every vehicle's check.
    Preflight(&'a [preflight::Check]),
    /// About once a second: show time and every drone's report.
    Status(f64, &'a [DroneReport]),
}

#[cfg(test)]
mod tests {
    use super::*;
    use aeroswarm_plan::fleet::{VehicleType, Vehicles};

    #[test]
    fn a_mixed_fleets_vehicles_must_name_the_type_of_the_drone_they_fly() {
        let kind = |name: &str| VehicleType {
            name: name.into(),
            separation: aeroswarm_types::Separation::sphere(2.0),
            body_radius_m: 0.2,
            max_speed_horizontal_mps: 5.0,
            max_speed_vertical_mps: 2.0,
            max_accel_mps2: 3.0,
            ground: false,
        };
        let table = Vehicles {
            types: vec![kind("show"), kind("camera")],
            of_drone: vec![0, 1],
        };
        let mut fleet = Fleet::one_per_link(&["udpin:127.0.0.1:14550".into(), "x".into()]);
        // No types named: refused for a mixed plan, fine for a plain one.
        assert!(fleet.check_types(Some(&table)).is_err());
        assert!(fleet.check_types(None).is_ok());
        fleet.vehicles[0].vehicle_type = Some("show".into());
        fleet.vehicles[1].vehicle_type = Some("show".into());
        let e = fleet.check_types(Some(&table)).unwrap_err().to_string();
        assert!(
            e.contains("drone 1 is a `camera`") && e.contains("is a `show`"),
            "{e}"
        );
        fleet.vehicles[1].vehicle_type = Some("camera".into());
        assert!(fleet.check_types(Some(&table)).is_ok());
        assert!(
            fleet.check_types(None).is_err(),
            "a type named for a plan without types"
        );
        // The file's key is `type`.
        let json = serde_json::to_value(&fleet.vehicles[1]).unwrap();
        assert_eq!(json["type"], "camera");
    }
}
