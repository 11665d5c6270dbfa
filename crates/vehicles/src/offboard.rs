//! MAVLink offboard flight: each drone's certified trajectory streamed as
//! `SET_POSITION_TARGET_LOCAL_NED` (position, velocity and acceleration feed-forward, NED) at a
//! fixed rate over its link, after `HEARTBEAT`s, a mode switch (PX4 offboard or ArduPilot
//! guided) and arming; telemetry (`LOCAL_POSITION_NED`, `GLOBAL_POSITION_INT`, `HEARTBEAT`;
//! see [`crate::telemetry`]) read back and compared with the plan; a drone that strays too far
//! or goes silent is commanded to hold or land. Every status tick hands a [`DroneReport`] per
//! drone (state, armed, mode, telemetry age and source, deviation) to the caller, which
//! [`crate::status`] draws as a table.
//! The alternative for autopilots that fly on their own: the plan as a mission, uploaded with
//! the MAVLink mission protocol ([`upload_mission`]).
//!
//! Links are `mavlink` connection strings (`udpout:HOST:PORT`, `udpin:…`, `tcpout:…`); each link
//! carries up to 255 vehicles by system id, so a fleet of thousands is several links, each with
//! its own id space ([`Fleet`]). MAVLink 2 is sent; MAVLink 1 is accepted (pymavlink sends it by
//! default).

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use aeroswarm_plan::Plan;
use aeroswarm_types::Vec3;
use mavlink::common::{self, MavMessage};
use mavlink::{MavConnection, MavHeader, MavlinkVersion};

use crate::geodetic::Origin;
use crate::telemetry::{PositionSource, Telemetry, VehicleFrame, mode_name};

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
    /// The `MAV_CMD_DO_SET_MODE` custom mode (param 2) for streamed set-points.
    pub fn offboard_mode(self) -> f32 {
        match self {
            Autopilot::Px4 => 6.0,
            Autopilot::ArduPilot => 4.0,
        }
    }
}

/// What to do with a drone that strays or goes silent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Policy {
    /// Hold where it was last seen (position set-point there).
    Hold,
    /// Land where it is (`MAV_CMD_NAV_LAND`).
    Land,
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
            if v.system_id == 0 || !seen.insert((v.link, v.system_id)) {
                return Err(OffboardError::Fleet(format!(
                    "drone {d}: system id {} is 0 or used twice on link {}",
                    v.system_id, v.link
                )));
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
    /// What to do with a drone that strays or goes silent.
    pub policy: Policy,
    /// Largest distance from the plan before the policy applies (m).
    pub max_deviation_m: f64,
    /// Silence (no telemetry) before the policy applies (s of wall time).
    pub silence_s: f64,
    /// Show seconds per wall second (1 for real flights; faster for tests).
    pub speedup: f64,
    /// Set-points streamed before the mode switch, and the delay to the synchronised start (s).
    pub lead_in_s: f64,
    /// The show's place on the Earth: its heading turns the show frame into ENU (and so NED),
    /// and `GLOBAL_POSITION_INT` fixes are placed with it. `None`: the show frame is ENU and
    /// GPS-only vehicles cannot be placed.
    pub origin: Option<Origin>,
    /// Set (by Ctrl-C or SIGTERM at the command line) to abort: every vehicle still flying
    /// gets the policy at once, repeated for [`ABORT_LINGER_S`], then the flight ends.
    pub abort: Option<Arc<std::sync::atomic::AtomicBool>>,
}

/// Wall seconds of set-point stream before the switch to offboard (PX4 wants more than one).
pub const OFFBOARD_STREAM_S: f64 = 1.2;

/// Wall seconds an aborted flight keeps sending its policy (land commands again, hold
/// set-points so PX4 stays in offboard) before it returns.
pub const ABORT_LINGER_S: f64 = 2.0;

impl Default for FlyConfig {
    fn default() -> Self {
        FlyConfig {
            rate_hz: 10.0,
            autopilot: Autopilot::Px4,
            policy: Policy::Hold,
            max_deviation_m: 2.0,
            silence_s: 2.0,
            speedup: 1.0,
            lead_in_s: 1.0,
            origin: None,
            abort: None,
        }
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

/// `fly.json`: what a MAVLink flight did, per drone, with its events and, when a gap-fill
/// took over, the plan the fleet finished on.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FlightLog {
    /// The frame of the positions in `drones` (MAVLink's `LOCAL_NED`).
    pub frame: String,
    /// Per drone.
    pub drones: Vec<DroneReport>,
    /// What happened, in order.
    pub events: Vec<String>,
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
    /// State now (at the end: the final state).
    pub state: DroneState,
}

fn header(seq: u8) -> MavHeader {
    // The ground station's identity: system 255, component 190 (MAV_COMP_ID_MISSIONPLANNER).
    MavHeader {
        system_id: 255,
        component_id: 190,
        sequence: seq,
    }
}

type Link = Arc<mavlink::Connection<MavMessage>>;

fn open(links: &[String]) -> Result<Vec<Link>, OffboardError> {
    links
        .iter()
        .map(|a| {
            let mut c =
                mavlink::connect::<MavMessage>(a).map_err(|e| OffboardError::Link(a.clone(), e))?;
            c.set_protocol_version(MavlinkVersion::V2);
            c.set_allow_recv_any_version(true);
            Ok(Arc::new(c))
        })
        .collect()
}

fn command(system: u8, cmd: common::MavCmd, p: [f32; 7]) -> MavMessage {
    MavMessage::COMMAND_LONG(common::COMMAND_LONG_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        param5: p[4],
        param6: p[5],
        param7: p[6],
        command: cmd,
        target_system: system,
        target_component: 1,
        confirmation: 0,
    })
}

fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(common::HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: common::MavType::MAV_TYPE_GCS,
        autopilot: common::MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: common::MavModeFlag::empty(),
        system_status: common::MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// The set-point of drone `d` at show time `t`: position, velocity and acceleration in the
/// vehicle's NED frame; yaw and yaw rate ignored.
pub fn setpoint(
    plan: &Plan,
    d: usize,
    t: f64,
    frame: &VehicleFrame,
    system: u8,
    time_boot_ms: u32,
) -> MavMessage {
    let s = plan.sample(d, t);
    let (p, v, a) = (
        frame.position_to_ned(s.position),
        frame.vector_to_ned(s.velocity),
        frame.vector_to_ned(s.acceleration),
    );
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(common::SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms,
        x: p.x as f32,
        y: p.y as f32,
        z: p.z as f32,
        vx: v.x as f32,
        vy: v.y as f32,
        vz: v.z as f32,
        afx: a.x as f32,
        afy: a.y as f32,
        afz: a.z as f32,
        yaw: 0.0,
        yaw_rate: 0.0,
        // Use position, velocity and acceleration; ignore yaw and yaw rate.
        type_mask: common::PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_IGNORE
            | common::PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE,
        target_system: system,
        target_component: 1,
        coordinate_frame: common::MavFrame::MAV_FRAME_LOCAL_NED,
    })
}

/// A position-only set-point at `p` (vehicle NED).
fn hold_at(p: Vec3, system: u8, time_boot_ms: u32) -> MavMessage {
    use common::PositionTargetTypemask as M;
    MavMessage::SET_POSITION_TARGET_LOCAL_NED(common::SET_POSITION_TARGET_LOCAL_NED_DATA {
        time_boot_ms,
        x: p.x as f32,
        y: p.y as f32,
        z: p.z as f32,
        type_mask: M::POSITION_TARGET_TYPEMASK_VX_IGNORE
            | M::POSITION_TARGET_TYPEMASK_VY_IGNORE
            | M::POSITION_TARGET_TYPEMASK_VZ_IGNORE
            | M::POSITION_TARGET_TYPEMASK_AX_IGNORE
            | M::POSITION_TARGET_TYPEMASK_AY_IGNORE
            | M::POSITION_TARGET_TYPEMASK_AZ_IGNORE
            | M::POSITION_TARGET_TYPEMASK_YAW_IGNORE
            | M::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE,
        target_system: system,
        target_component: 1,
        coordinate_frame: common::MavFrame::MAV_FRAME_LOCAL_NED,
        ..Default::default()
    })
}

/// A gap-fill replanner: given the plan being flown, the index (in it) of a drone the policy
/// took out and the show time, a certified plan for the others (`ids[k]`: which drone of the
/// given plan flies trajectory `k`), or `None` to carry on as planned.
pub type Replan<'a> = dyn FnMut(&Plan, usize, f64) -> Option<(Plan, Vec<usize>)> + 'a;

/// Flies `plan` over `fleet`; `status(report)` is called about once a second; `replan` is
/// asked for a new plan whenever the policy takes a drone out. Blocks for the show's length
/// over `speedup`.
pub fn fly(
    plan: &Plan,
    fleet: &Fleet,
    cfg: &FlyConfig,
    status: &mut dyn FnMut(f64, &[DroneReport]),
    replan: &mut Replan<'_>,
) -> Result<(Vec<DroneReport>, Vec<String>), OffboardError> {
    let n = plan.segments.len();
    fleet.check(n)?;
    if !(cfg.rate_hz >= 2.0 && cfg.rate_hz <= 100.0) {
        return Err(OffboardError::Config(format!(
            "rate {} Hz: PX4 leaves offboard below 2 Hz; at most 100 Hz",
            cfg.rate_hz
        )));
    }
    if !(cfg.speedup > 0.0 && cfg.max_deviation_m > 0.0 && cfg.silence_s > 0.0) {
        return Err(OffboardError::Config(
            "speedup, max deviation and silence must be positive".into(),
        ));
    }
    let links = open(&fleet.links)?;
    let heading = cfg.origin.map_or(0.0, |o| o.heading_deg);
    let frames: Vec<VehicleFrame> = fleet
        .vehicles
        .iter()
        .map(|v| VehicleFrame {
            heading_deg: heading,
            local_origin: v.local_origin.map_or(Vec3::zeros(), Vec3::from),
        })
        .collect();
    // One receiver thread per link; telemetry by (link, system id).
    let tele: Arc<Mutex<Vec<Telemetry>>> =
        Arc::new(Mutex::new((0..n).map(|_| Telemetry::default()).collect()));
    for (li, link) in links.iter().enumerate() {
        let link = Arc::clone(link);
        let tele = Arc::clone(&tele);
        let frames = frames.clone();
        let origin = cfg.origin;
        let index: Vec<(u8, usize)> = fleet
            .vehicles
            .iter()
            .enumerate()
            .filter(|(_, v)| v.link == li)
            .map(|(d, v)| (v.system_id, d))
            .collect();
        std::thread::spawn(move || {
            while let Ok((h, msg)) = link.recv() {
                let Some(&(_, d)) = index.iter().find(|(s, _)| *s == h.system_id) else {
                    continue;
                };
                let Ok(mut t) = tele.lock() else { return };
                t[d].update(&msg, Instant::now(), &frames[d], origin.as_ref());
            }
        });
    }
    let send = |d: usize, msg: &MavMessage, seq: u8| {
        let v = &fleet.vehicles[d];
        // A send error (a link down) shows up as silence; the loop carries on for the others.
        let _ = links[v.link].send(&header(seq), msg);
    };
    let clock = Instant::now();
    let boot_ms = |c: &Instant| c.elapsed().as_millis() as u32;
    let mut reports: Vec<DroneReport> = (0..n)
        .map(|drone| DroneReport {
            drone,
            link: fleet.vehicles[drone].link,
            system_id: fleet.vehicles[drone].system_id,
            setpoints: 0,
            telemetry: 0,
            local_positions: 0,
            global_positions: 0,
            heartbeats: 0,
            position_source: None,
            telemetry_age_s: None,
            armed: None,
            mode: None,
            deviation_m: None,
            max_deviation_m: 0.0,
            state: DroneState::Flying,
        })
        .collect();
    // Per drone: already warned about GPS fixes it cannot place, and about another firmware.
    let mut warned_gps = vec![false; n];
    let mut warned_firmware = vec![false; n];
    let expected_firmware = match cfg.autopilot {
        Autopilot::Px4 => common::MavAutopilot::MAV_AUTOPILOT_PX4,
        Autopilot::ArduPilot => common::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
    };
    let period = Duration::from_secs_f64(1.0 / cfg.rate_hz);
    // A ground station's HEARTBEAT names no target: one per link reaches every vehicle on it
    // (MAVLink heartbeat protocol), so it goes once per link, by the link's first vehicle, not
    // once per vehicle down a shared link.
    let beat_by: Vec<usize> = (0..n)
        .filter(|&d| (0..d).all(|e| fleet.vehicles[e].link != fleet.vehicles[d].link))
        .collect();
    let mut seq: u8 = 0;
    // The plan being flown (replaced by gap-fill) and each drone's trajectory in it.
    let mut current = plan.clone();
    let mut slot: Vec<Option<usize>> = (0..n).map(Some).collect();
    let mut events: Vec<String> = Vec::new();
    // Lead-in: heartbeats and the first set-point streamed, then mode and arm, then a common
    // start time for everyone.
    let lead = Instant::now();
    let mut switched = false;
    // PX4 enters offboard (and arms in it) only once the set-point stream has run for more than
    // a second (docs.px4.io, Offboard Mode: "must be streamed for more than one second before
    // arming or switching"): the switch waits OFFBOARD_STREAM_S, the lead-in lasts at least
    // twice that.
    let lead_s = cfg.lead_in_s.max(2.0 * OFFBOARD_STREAM_S);
    let switch_s = (lead_s / 2.0).max(OFFBOARD_STREAM_S);
    while lead.elapsed().as_secs_f64() < lead_s {
        for &d in &beat_by {
            send(d, &heartbeat(), seq);
        }
        for (d, frame) in frames.iter().enumerate() {
            let sys = fleet.vehicles[d].system_id;
            send(d, &setpoint(plan, d, 0.0, frame, sys, boot_ms(&clock)), seq);
            if !switched && lead.elapsed().as_secs_f64() > switch_s {
                send(
                    d,
                    &command(
                        sys,
                        common::MavCmd::MAV_CMD_DO_SET_MODE,
                        [1.0, cfg.autopilot.offboard_mode(), 0.0, 0.0, 0.0, 0.0, 0.0],
                    ),
                    seq,
                );
                send(
                    d,
                    &command(
                        sys,
                        common::MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                    ),
                    seq,
                );
                // ArduCopter in GUIDED takes position targets only once armed and taken off
                // (ardupilot.org/dev/docs/copter-commands-in-guided-mode.html): a takeoff to
                // the height of the first set-point above the vehicle's own origin.
                if cfg.autopilot == Autopilot::ArduPilot {
                    let first = frame.position_to_ned(plan.sample(d, 0.0).position);
                    send(
                        d,
                        &command(
                            sys,
                            common::MavCmd::MAV_CMD_NAV_TAKEOFF,
                            [
                                0.0,
                                0.0,
                                0.0,
                                f32::NAN,
                                f32::NAN,
                                f32::NAN,
                                (-first.z) as f32,
                            ],
                        ),
                        seq,
                    );
                }
            }
        }
        if lead.elapsed().as_secs_f64() > switch_s {
            switched = true;
        }
        seq = seq.wrapping_add(1);
        std::thread::sleep(period);
    }
    let start = Instant::now();
    let mut last_status = 0.0;
    let mut last_heartbeat = 0.0;
    // When the operator aborted (wall s), and when the policy was last sent again.
    let mut aborted_at: Option<f64> = None;
    let mut last_abort_send = f64::NEG_INFINITY;
    loop {
        let wall = start.elapsed().as_secs_f64();
        let t = wall * cfg.speedup;
        if t > current.duration_s.max(plan.duration_s) + 1e-9 {
            break;
        }
        let abort_now = cfg
            .abort
            .as_ref()
            .is_some_and(|a| a.load(std::sync::atomic::Ordering::Relaxed));
        if abort_now && aborted_at.is_none() {
            aborted_at = Some(wall);
            for r in reports.iter_mut() {
                if r.state == DroneState::Flying {
                    r.state = DroneState::Handled {
                        reason: "aborted by the operator".into(),
                        at_s: t,
                        policy: cfg.policy,
                    };
                }
            }
            events.push(format!(
                "t = {t:.1} s: aborted by the operator; every vehicle still flying told to {}",
                match cfg.policy {
                    Policy::Land => "land",
                    Policy::Hold => "hold",
                }
            ));
        }
        if let Some(at) = aborted_at {
            if wall - at > ABORT_LINGER_S {
                break;
            }
            // Land commands again once a second (no acknowledgement is awaited yet).
            if cfg.policy == Policy::Land && wall - last_abort_send >= 1.0 {
                last_abort_send = wall;
                for d in 0..n {
                    send(
                        d,
                        &command(
                            fleet.vehicles[d].system_id,
                            common::MavCmd::MAV_CMD_NAV_LAND,
                            [0.0, 0.0, 0.0, f32::NAN, f32::NAN, f32::NAN, f32::NAN],
                        ),
                        seq,
                    );
                }
            }
        }
        let snapshot: Vec<Telemetry> = match tele.lock() {
            Ok(g) => g.clone(),
            Err(_) => vec![Telemetry::default(); n],
        };
        let beat = wall - last_heartbeat >= 1.0;
        let mut lost_now: Vec<usize> = Vec::new();
        for d in 0..n {
            let sys = fleet.vehicles[d].system_id;
            let tm = &snapshot[d];
            let seen = tm.last_seen;
            let pos = tm.position.map(|(p, _)| p);
            let r = &mut reports[d];
            r.telemetry = tm.messages;
            r.local_positions = tm.local_positions;
            r.global_positions = tm.global_positions;
            r.heartbeats = tm.heartbeats;
            r.position_source = tm.source;
            r.telemetry_age_s = seen.map(|s| s.elapsed().as_secs_f64());
            r.armed = tm.armed;
            r.mode = tm.custom_mode.map(|m| mode_name(tm.autopilot, m));
            if !warned_gps[d] && tm.unplaced_global > 0 && tm.local_positions == 0 {
                warned_gps[d] = true;
                events.push(format!(
                    "drone {d}: reports GLOBAL_POSITION_INT only; give the show's origin \
                         (--origin) to place it"
                ));
            }
            if !warned_firmware[d]
                && let Some(a) = tm.autopilot.filter(|&a| a != expected_firmware)
            {
                warned_firmware[d] = true;
                events.push(format!(
                    "drone {d}: its heartbeat names {a:?}, but the flight is set for {:?}",
                    cfg.autopilot
                ));
            }
            if beat && beat_by.contains(&d) {
                send(d, &heartbeat(), seq);
            }
            if let DroneState::Handled { policy, .. } = reports[d].state {
                if policy == Policy::Hold
                    && let Some(p) = pos
                {
                    send(
                        d,
                        &hold_at(frames[d].position_to_ned(p), sys, boot_ms(&clock)),
                        seq,
                    );
                }
                continue;
            }
            // Deviation from the plan a moment ago (telemetry lags a set-point period).
            let silent = seen.is_none_or(|s| s.elapsed().as_secs_f64() > cfg.silence_s)
                && wall > cfg.silence_s;
            // Only fresh telemetry measures deviation; a stale position is silence, not drift.
            let fresh = tm
                .position
                .is_some_and(|(_, at)| at.elapsed().as_secs_f64() < (3.0 / cfg.rate_hz).max(0.3));
            let Some(k) = slot[d] else { continue };
            // Distances are the same in every frame; compared in the show's.
            let dev = pos.filter(|_| fresh).map(|p| {
                let lag = (t - cfg.speedup / cfg.rate_hz).max(0.0);
                (p - current.sample(k, lag).position)
                    .norm()
                    .min((p - current.sample(k, t).position).norm())
            });
            reports[d].deviation_m = dev;
            if let Some(dv) = dev {
                reports[d].max_deviation_m = reports[d].max_deviation_m.max(dv);
            }
            let reason = if silent {
                Some(format!("no telemetry for {:.1} s", cfg.silence_s))
            } else {
                dev.filter(|&dv| dv > cfg.max_deviation_m)
                    .map(|dv| format!("{dv:.2} m from its plan (limit {} m)", cfg.max_deviation_m))
            };
            if let Some(reason) = reason {
                match cfg.policy {
                    Policy::Land => send(
                        d,
                        &command(
                            sys,
                            common::MavCmd::MAV_CMD_NAV_LAND,
                            [0.0, 0.0, 0.0, f32::NAN, f32::NAN, f32::NAN, f32::NAN],
                        ),
                        seq,
                    ),
                    Policy::Hold => {
                        if let Some(p) = pos {
                            send(
                                d,
                                &hold_at(frames[d].position_to_ned(p), sys, boot_ms(&clock)),
                                seq,
                            );
                        }
                    }
                }
                reports[d].state = DroneState::Handled {
                    reason,
                    at_s: t,
                    policy: cfg.policy,
                };
                lost_now.push(d);
                continue;
            }
            send(
                d,
                &setpoint(&current, k, t, &frames[d], sys, boot_ms(&clock)),
                seq,
            );
            reports[d].setpoints += 1;
        }
        // Gap-fill: the others close the hole the lost drone left, on a certified plan.
        for d in lost_now {
            let Some(k) = slot[d] else { continue };
            match replan(&current, k, t) {
                Some((next, ids)) => {
                    for s in slot.iter_mut() {
                        *s = s.and_then(|old| ids.iter().position(|&i| i == old));
                    }
                    current = next;
                    events.push(format!(
                        "t = {t:.1} s: drone {d} out; gap-fill replan certified, {} fly on",
                        ids.len()
                    ));
                }
                None => {
                    slot[d] = None;
                    events.push(format!("t = {t:.1} s: drone {d} out; no certified gap-fill, the others fly the plan"));
                }
            }
        }
        if beat {
            last_heartbeat = wall;
        }
        seq = seq.wrapping_add(1);
        if wall - last_status >= 1.0 {
            status(t, &reports);
            last_status = wall;
        }
        let next = start + period.mul_f64(((wall / period.as_secs_f64()).floor() + 1.0).max(1.0));
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
    }
    status(plan.duration_s, &reports);
    Ok((reports, events))
}

/// The plan as mission items: a waypoint at every segment end (global, relative altitude,
/// placed with `origin`), holding for the segment's hold time.
pub fn mission_items(
    plan: &Plan,
    d: usize,
    origin: &Origin,
    system: u8,
) -> Vec<common::MISSION_ITEM_INT_DATA> {
    let mut items = Vec::new();
    let segs = &plan.segments[d];
    let mut k = 0;
    while k < segs.len() {
        let q = &segs[k];
        // A move followed by holds at its end: one waypoint with the hold time.
        let mut hold = 0.0;
        let mut j = k + 1;
        while j < segs.len() && (segs[j].p1 - segs[j].p0).norm() < 1e-9 {
            hold += segs[j].duration_s;
            j += 1;
        }
        let g = origin.to_geodetic(q.p1);
        items.push(common::MISSION_ITEM_INT_DATA {
            param1: hold as f32,
            param2: 0.5,
            param3: 0.0,
            param4: f32::NAN,
            x: (g.lat_deg * 1e7).round() as i32,
            y: (g.lon_deg * 1e7).round() as i32,
            z: (g.alt_m - origin.at.alt_m) as f32,
            seq: items.len() as u16,
            command: common::MavCmd::MAV_CMD_NAV_WAYPOINT,
            target_system: system,
            target_component: 1,
            frame: common::MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
            current: u8::from(items.is_empty()),
            autocontinue: 1,
        });
        k = j;
    }
    items
}

/// Uploads every drone's mission with the MAVLink mission protocol (count → the vehicle
/// requests each item → item → … → ack), waiting up to `timeout` for each reply and resending
/// the count or item when it does not come. Returns the items sent per drone.
pub fn upload_mission(
    plan: &Plan,
    fleet: &Fleet,
    origin: &Origin,
    timeout: Duration,
) -> Result<Vec<usize>, OffboardError> {
    let n = plan.segments.len();
    fleet.check(n)?;
    let links = open(&fleet.links)?;
    let mut sent = Vec::with_capacity(n);
    for d in 0..n {
        let v = &fleet.vehicles[d];
        let link = &links[v.link];
        let items = mission_items(plan, d, origin, v.system_id);
        let count = MavMessage::MISSION_COUNT(common::MISSION_COUNT_DATA {
            count: items.len() as u16,
            target_system: v.system_id,
            target_component: 1,
        });
        let fail = |m: String| OffboardError::Mission {
            drone: d,
            message: m,
        };
        let _ = link.send(&header(0), &count);
        let mut last_sent = Instant::now();
        let deadline = Instant::now() + timeout * (items.len() as u32 + 2);
        loop {
            if Instant::now() > deadline {
                return Err(fail("the vehicle stopped answering".into()));
            }
            match link.try_recv() {
                Ok((h, msg)) if h.system_id == v.system_id => match msg {
                    MavMessage::MISSION_REQUEST_INT(r) => {
                        let item = items.get(r.seq as usize).ok_or_else(|| {
                            fail(format!("asked for item {} of {}", r.seq, items.len()))
                        })?;
                        let _ = link.send(&header(0), &MavMessage::MISSION_ITEM_INT(item.clone()));
                        last_sent = Instant::now();
                    }
                    // pymavlink and older firmware still ask with the deprecated request.
                    #[allow(deprecated)]
                    MavMessage::MISSION_REQUEST(r) => {
                        let item = items.get(r.seq as usize).ok_or_else(|| {
                            fail(format!("asked for item {} of {}", r.seq, items.len()))
                        })?;
                        let _ = link.send(&header(0), &MavMessage::MISSION_ITEM_INT(item.clone()));
                        last_sent = Instant::now();
                    }
                    MavMessage::MISSION_ACK(a) => {
                        if a.mavtype == common::MavMissionResult::MAV_MISSION_ACCEPTED {
                            break;
                        }
                        return Err(fail(format!("rejected: {:?}", a.mavtype)));
                    }
                    _ => {}
                },
                Ok(_) => {}
                Err(_) => {
                    if last_sent.elapsed() > timeout {
                        let _ = link.send(&header(0), &count);
                        last_sent = Instant::now();
                    }
                    std::thread::sleep(Duration::from_millis(2));
                }
            }
        }
        sent.push(items.len());
    }
    Ok(sent)
}
