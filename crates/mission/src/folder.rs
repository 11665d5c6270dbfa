//! The plan folder and the types of its files, read and written only here.
//!
//! | file | type | written by |
//! |---|---|---|
//! | `trajectories.json` | [`aeroswarm_plan::file::TrajectoriesFile`] | [`PlanFolder::write_plan`] |
//! | `trajectories.csv` | rows `drone,t,x,y,z,vx,vy,vz` | [`PlanFolder::write_plan`] |
//! | `plan.json` | [`PlanSummary`] | [`PlanFolder::write_plan`] |
//! | `certificate.json` | [`CertificateFile`] | [`PlanFolder::write_plan`], [`PlanFolder::rebind`] |
//! | `states.csv`, `metrics.csv`, `report.json` | [`aeroswarm_sim::Report`] and rows | [`crate::flight`] |
//!
//! **A folder that cannot lie.** `certificate.json` records the SHA-256 of the
//! `trajectories.json` it certified. A plan is written with the old certificate (and any
//! flight of the old plan) removed first and the new certificate written last, each file
//! through a temporary file renamed into place: whatever fails in between, the folder never
//! holds a certificate beside trajectories it did not check. [`PlanFolder::verify`], which
//! every consumer that flies or exports calls, re-certifies the trajectories, compares their
//! limits with `plan.json`, the show it names and `certificate.json`, and checks the binding.
//!
//! JSON objects are written with their keys in sorted order (through `serde_json::Value`), so
//! files are byte-identical to the ones this format had before it had types.

use crate::MissionError;
use aeroswarm_plan::file::TrajectoriesFile;
use aeroswarm_plan::{Certificate, Envelope, LimitDifference, Objective, Plan, Repair, Separation};
use aeroswarm_show::io::{read_bounded, read_text, write_atomic};
use aeroswarm_types::Aabb;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The show's limits as `plan.json` records them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordedLimits {
    /// Horizontal separation (m).
    pub min_separation_m: f64,
    /// Vertical separation (m).
    pub min_separation_vertical_m: f64,
    /// Largest horizontal speed (m/s).
    pub max_speed_horizontal_mps: f64,
    /// Largest vertical speed (m/s).
    pub max_speed_vertical_mps: f64,
    /// Largest acceleration (m/s²).
    pub max_accel_mps2: f64,
    /// Lowest altitude a repair may route through (m).
    pub altitude_floor_m: Option<f64>,
    /// Highest altitude (m).
    pub altitude_ceiling_m: f64,
    /// Box nothing may leave.
    pub geofence: Option<Aabb>,
    /// Obstacles and no-fly volumes, and the clearance kept from them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub no_fly: Option<aeroswarm_plan::envelope::NoFly>,
    /// Largest yaw rate of the headings (rad/s), when the show sets headings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_yaw_rate_rad_s: Option<f64>,
    /// A mixed fleet's vehicle types and each drone's type.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vehicles: Option<aeroswarm_plan::fleet::Vehicles>,
}

impl From<&Envelope> for RecordedLimits {
    fn from(e: &Envelope) -> Self {
        RecordedLimits {
            min_separation_m: e.separation.horizontal_m,
            min_separation_vertical_m: e.separation.vertical_m,
            max_speed_horizontal_mps: e.max_speed_horizontal_mps,
            max_speed_vertical_mps: e.max_speed_vertical_mps,
            max_accel_mps2: e.max_accel_mps2,
            altitude_floor_m: e.altitude_floor_m,
            altitude_ceiling_m: e.altitude_ceiling_m,
            geofence: e.geofence,
            no_fly: e.no_fly.clone(),
            max_yaw_rate_rad_s: e.max_yaw_rate_rad_s,
            vehicles: e.vehicles.clone(),
        }
    }
}

impl RecordedLimits {
    /// The envelope these limits describe, on the ground `ground_z_m`.
    pub fn envelope(&self, ground_z_m: Option<f64>) -> Envelope {
        Envelope {
            separation: Separation {
                horizontal_m: self.min_separation_m,
                vertical_m: self.min_separation_vertical_m,
            },
            max_speed_horizontal_mps: self.max_speed_horizontal_mps,
            max_speed_vertical_mps: self.max_speed_vertical_mps,
            max_accel_mps2: self.max_accel_mps2,
            geofence: self.geofence,
            altitude_ceiling_m: self.altitude_ceiling_m,
            ground_z_m,
            altitude_floor_m: self.altitude_floor_m,
            no_fly: self.no_fly.clone(),
            max_yaw_rate_rad_s: self.max_yaw_rate_rad_s,
            vehicles: self.vehicles.clone(),
        }
    }
}

/// What the planner did for a show formation (absent for replanned phases, which carry only
/// their timing).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhaseDetails {
    /// The formation's smallest point spacing (m); `None` for takeoff and landing.
    pub min_spacing_m: Option<f64>,
    /// The transition duration the show asked for (s); absent for `auto` and the ground
    /// phases. `transition_s` is what was planned: longer when the limits and the separation
    /// needed it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub requested_transition_s: Option<f64>,
    /// When the show asked the drones to arrive (s, the cue snapped to the beat grid); absent
    /// without a cue. `start_s + transition_s` is when they do.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cue_s: Option<f64>,
    /// How late the drones face this formation's heading (s): a turn the yaw-rate limit could
    /// not fit in time; absent when on time or without headings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heading_late_s: Option<f64>,
    /// Drones parked (not in the pattern) during this formation.
    pub parked_drones: Option<Vec<usize>>,
    /// Each drone's colour (`#rrggbb`), when the show gives colours.
    pub colors: Option<Vec<String>>,
    /// What the assignment minimised.
    pub assignment: Objective,
    /// Whether the assignment is proven optimal.
    pub assignment_optimal: bool,
    /// Sum of squared flight distances (m²).
    pub cost_sum_sq_m2: f64,
    /// Longest flight (m).
    pub longest_flight_m: f64,
    /// Peak horizontal speed (m/s).
    pub peak_speed_horizontal_mps: f64,
    /// Peak vertical speed (m/s).
    pub peak_speed_vertical_mps: f64,
    /// Peak acceleration (m/s²).
    pub peak_accel_mps2: f64,
    /// Peaks above the limits, as sentences.
    pub limit_violations: Vec<String>,
}

/// One phase of `plan.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhaseSummary {
    /// Display name (`takeoff` and `landing` for the ground phases).
    pub name: String,
    /// Transition start (s).
    pub start_s: f64,
    /// Transition duration (s).
    pub transition_s: f64,
    /// Hold after arriving (s).
    pub hold_s: f64,
    /// Synchronised straight legs flown.
    pub legs: usize,
    /// The repair applied, if any.
    pub repair: Option<Repair>,
    /// Whether the transition alone certified.
    pub transition_certified: Option<bool>,
    /// Index of the show formation; `None` for takeoff and landing.
    pub formation: Option<usize>,
    /// Where the drones face (the formation's heading), which a gap-fill plans the rest's
    /// headings with; absent without one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heading: Option<aeroswarm_plan::yaw::Heading>,
    /// How the formation moves over the start of its hold (a replan flies it again when the
    /// loss comes before it); absent for a still hold.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motion: Option<aeroswarm_plan::Motion>,
    /// Assignment, peaks and colours (only for a planned show's phases).
    #[serde(flatten)]
    pub details: Option<PhaseDetails>,
}

/// A drone lost and the plan replanned without it (`plan.json` of a replanned folder).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Lost {
    /// The drone (index in the plan that was replanned; `original_ids` maps the result back
    /// to the first plan's drones).
    pub drone: usize,
    /// When it was lost (s).
    pub at_s: f64,
    /// When the new plan takes over (s).
    pub replanned_from_s: f64,
}

/// `plan.json`: what was planned, from which show, within which limits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanSummary {
    /// Always [`PlanSummary::FORMAT`].
    pub format: String,
    /// [`PlanSummary::VERSION`].
    pub version: u32,
    /// The show's title.
    pub show: String,
    /// The show file planned.
    pub source: String,
    /// The frame and units.
    pub frame: String,
    /// Fleet size.
    pub drones: usize,
    /// Show formations.
    pub formations: usize,
    /// End of the show (s).
    pub duration_s: f64,
    /// Sample rate of `trajectories.csv` (Hz).
    pub rate_hz: f64,
    /// Rows per drone in `trajectories.csv`.
    pub samples_per_drone: usize,
    /// How it was planned.
    pub planner: String,
    /// Whether the plan certified when it was made (a claim; consumers certify again).
    pub certified: bool,
    /// The show's limits.
    pub limits: RecordedLimits,
    /// Where repairs could go.
    pub repair_bounds: Option<Aabb>,
    /// Ground level of a show that takes off and lands.
    pub ground_z_m: Option<f64>,
    /// The phases in order.
    pub phases: Vec<PhaseSummary>,
    /// For a replanned folder: the original index of each drone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub original_ids: Option<Vec<usize>>,
    /// For a replanned folder: the loss.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lost: Option<Lost>,
}

impl PhaseSummary {
    /// A plan's phase by its timing, repair and formation (no details).
    pub fn timing(ph: &aeroswarm_plan::Phase) -> PhaseSummary {
        PhaseSummary {
            name: ph.name.clone(),
            start_s: ph.start_s,
            transition_s: ph.transition_s,
            hold_s: ph.hold_s,
            legs: ph.legs,
            repair: ph.repair,
            transition_certified: ph.transition_certified,
            formation: ph.formation,
            heading: ph.heading,
            motion: ph.motion,
            details: None,
        }
    }
}

impl PlanSummary {
    /// `format` of every `plan.json`.
    pub const FORMAT: &'static str = "aeroswarm-plan";
    /// The version this crate writes and reads.
    pub const VERSION: u32 = 1;

    /// The envelope `plan.json` describes.
    pub fn envelope(&self) -> Envelope {
        self.limits.envelope(self.ground_z_m)
    }

    /// Index of the phase flown to or held at `t` (the last one started).
    pub fn phase_at(&self, t: f64) -> Option<usize> {
        let k = self.phases.partition_point(|p| p.start_s <= t + 1e-9);
        k.checked_sub(1)
    }

    /// Drone `d`'s colour at `t`: the one of the phase under way, when the show gives colours
    /// (and `#rrggbb` parses).
    pub fn color_at(&self, d: usize, t: f64) -> Option<[u8; 3]> {
        let ph = &self.phases[self.phase_at(t)?];
        let c = ph.details.as_ref()?.colors.as_ref()?.get(d)?;
        parse_hex(c)
    }
}

/// A repair as `certificate.json` lists it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RepairRecord {
    /// The formation repaired.
    pub formation: String,
    /// What was done.
    pub repair: Repair,
}

/// `certificate.json`: the certificate, bound to the trajectories it certified.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CertificateFile {
    /// The certificate.
    #[serde(flatten)]
    pub certificate: Certificate,
    /// SHA-256 (lower-case hex) of the `trajectories.json` certified; `None` in files older
    /// than the binding, which no consumer accepts.
    #[serde(default)]
    pub trajectories_sha256: Option<String>,
    /// The repairs the planner made.
    #[serde(default)]
    pub repairs: Vec<RepairRecord>,
}

/// How a folder's `certificate.json` relates to its `trajectories.json`.
#[derive(Debug, Clone, PartialEq)]
pub enum Binding {
    /// It records their SHA-256.
    Bound,
    /// It records another hash (`none` when it records none): made for other trajectories.
    Other(String),
    /// There is none.
    Missing,
}

/// Limits that another description of the plan gives differently from those certified against.
#[derive(Debug, Clone, PartialEq)]
pub struct Disagreement {
    /// Where the other description is (`plan.json`, the show, `certificate.json`).
    pub source: String,
    /// What differs.
    pub differences: Vec<LimitDifference>,
}

/// A plan re-checked from its trajectories alone.
#[derive(Debug, Clone)]
pub struct Rechecked {
    /// The trajectories as a plan (no phases).
    pub plan: Plan,
    /// The limits `trajectories.json` carries, checked against.
    pub envelope: Envelope,
    /// The new certificate.
    pub certificate: Certificate,
    /// Every other description of the plan that disagrees with the limits.
    pub disagreements: Vec<Disagreement>,
    /// SHA-256 of the `trajectories.json` checked.
    pub sha256: String,
    /// Whether the folder's certificate is the one of these trajectories.
    pub binding: Binding,
    /// What could not be compared (the show `plan.json` names is gone or does not parse):
    /// worth saying, not a refusal, since plan folders travel without their shows.
    pub notes: Vec<String>,
    /// The folder.
    pub folder: PlanFolder,
}

/// A plan folder read back for gap-fill: the plan with its phases, its envelope (floor and
/// ground from `plan.json`) and `plan.json` itself.
#[derive(Debug, Clone)]
pub struct Replannable {
    /// The plan, phases included (timing and formation index).
    pub plan: Plan,
    /// The envelope to replan within and certify against.
    pub envelope: Envelope,
    /// `plan.json`.
    pub summary: PlanSummary,
}

/// A plan's files, in the order they are written (the certificate last).
pub const PLAN_FILES: [&str; 4] = [
    "trajectories.csv",
    "trajectories.json",
    "plan.json",
    "certificate.json",
];

/// What a folder holds about its plan besides the plan itself: flights (`sim`, `fly`) and
/// pictures. All of it describes the plan it was made from, so it is removed when a new plan
/// is written there.
pub const STALE_FILES: [&str; 10] = [
    "lights.json",
    "states.csv",
    "metrics.csv",
    "report.json",
    "fly.json",
    "fly-replanned.json",
    "swarm.gif",
    "metrics.png",
    "metrics.svg",
    "viewer.html",
];

/// Bytes a `trajectories.csv` row takes at most, near enough: `drone,t,x,y,z,vx,vy,vz` with
/// four decimals.
pub const TRAJECTORY_ROW_BYTES: u64 = 80;

/// A folder holding a plan (and maybe its flight).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlanFolder {
    dir: PathBuf,
}

/// Parses `#rrggbb`.
pub fn parse_hex(c: &str) -> Option<[u8; 3]> {
    let h = c.strip_prefix('#')?;
    if h.len() != 6 || !h.is_ascii() {
        return None;
    }
    let byte = |i: usize| u8::from_str_radix(&h[i..i + 2], 16).ok();
    Some([byte(0)?, byte(2)?, byte(4)?])
}

/// Lower-case hexadecimal SHA-256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Parses JSON `bytes` read from `path`; errors say `file:line:column`.
pub fn parse_json<T: serde::de::DeserializeOwned>(
    path: &Path,
    bytes: &[u8],
) -> Result<T, MissionError> {
    serde_json::from_slice(bytes).map_err(|e| {
        MissionError::Invalid(format!(
            "{}:{}:{}: {e}",
            path.display(),
            e.line(),
            e.column()
        ))
    })
}

/// Reads and parses a JSON file within the input size limit.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, MissionError> {
    let text = read_text(path)
        .map_err(|e| MissionError::Invalid(format!("cannot read `{}`: {e}", path.display())))?;
    parse_json(path, text.as_bytes())
}

/// Writes `v` as pretty JSON with sorted keys and a final newline, atomically.
fn write_json<T: Serialize>(path: &Path, v: &T) -> Result<(), MissionError> {
    let value = serde_json::to_value(v).map_err(|e| MissionError::write(path, e.into()))?;
    write_atomic(path, |w| {
        serde_json::to_writer_pretty(&mut *w, &value)?;
        w.write_all(b"\n")
    })
    .map_err(|e| MissionError::write(path, e))
}

/// The estimated size of `trajectories.csv` for `plan` sampled at `rate` Hz.
pub fn trajectories_csv_bytes(plan: &Plan, rate: f64) -> u64 {
    let samples = (plan.duration_s * rate).ceil() as u64 + 1;
    samples
        .saturating_mul(plan.segments.len() as u64)
        .saturating_mul(TRAJECTORY_ROW_BYTES)
}

impl PlanFolder {
    /// The folder at `dir` (nothing is read or created yet).
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        PlanFolder { dir: dir.into() }
    }

    /// The folder's path.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The path of `file` in the folder.
    pub fn path(&self, file: &str) -> PathBuf {
        self.dir.join(file)
    }

    /// Writes a plan: `trajectories.csv` (sampled at `rate` Hz), `trajectories.json`,
    /// `plan.json` and `certificate.json` bound to the trajectories' bytes. The old
    /// certificate and any flight of an old plan are removed first, the certificate written
    /// last. Returns the trajectories' SHA-256.
    pub fn write_plan(
        &self,
        plan: &Plan,
        envelope: &Envelope,
        certificate: &Certificate,
        summary: &PlanSummary,
        rate: f64,
    ) -> Result<String, MissionError> {
        self.write_plan_and_lights(plan, envelope, certificate, summary, rate, None)
    }

    /// [`PlanFolder::write_plan`] with the plan's light tracks (`lights.json`), written beside
    /// the trajectories, before the certificate.
    pub fn write_plan_and_lights(
        &self,
        plan: &Plan,
        envelope: &Envelope,
        certificate: &Certificate,
        summary: &PlanSummary,
        rate: f64,
        lights: Option<&crate::lights::Lights>,
    ) -> Result<String, MissionError> {
        std::fs::create_dir_all(&self.dir).map_err(|e| MissionError::write(&self.dir, e))?;
        let cert_path = self.path("certificate.json");
        self.clear_for_new_plan()?;
        // The samples, the JSON and its digest side by side: writing waits on the disk
        // (each file is synced before it is renamed into place), printing on the cores.
        let traj_path = self.path("trajectories.json");
        let ((csv, lit), json) = rayon::join(
            || {
                rayon::join(
                    || self.write_trajectories_csv(plan, rate),
                    || lights.map_or(Ok(()), |l| self.write_lights(l)),
                )
            },
            || -> Result<String, MissionError> {
                let traj = TrajectoriesFile::from_plan(plan, envelope);
                let mut bytes = crate::trajectories_json::print(&traj)
                    .map_err(|e| MissionError::write(&traj_path, e.into()))?;
                bytes.push(b'\n');
                let (written, sha256) = rayon::join(
                    || write_atomic(&traj_path, |w| w.write_all(&bytes)),
                    || sha256_hex(&bytes),
                );
                written.map_err(|e| MissionError::write(&traj_path, e))?;
                Ok(sha256)
            },
        );
        csv?;
        lit?;
        let sha256 = json?;
        write_json(&self.path("plan.json"), summary)?;
        let file = CertificateFile {
            certificate: certificate.clone(),
            trajectories_sha256: Some(sha256.clone()),
            repairs: plan
                .phases
                .iter()
                .filter_map(|ph| {
                    ph.repair.map(|repair| RepairRecord {
                        formation: ph.name.clone(),
                        repair,
                    })
                })
                .collect(),
        };
        write_json(&cert_path, &file)?;
        Ok(sha256)
    }

    /// Writes the plan's light tracks as `lights.json` (after [`PlanFolder::write_plan`],
    /// which removes an old one; [`PlanFolder::write_plan_and_lights`] writes both).
    pub fn write_lights(&self, lights: &crate::lights::Lights) -> Result<(), MissionError> {
        // Compact, and printed from the struct (its fields are declared in sorted order), not
        // through a `serde_json::Value`: a light track is millions of small keys, and pretty
        // or through a `Value` the 5,000-drone example's took three times the size on disk,
        // ten times in memory, and most of its planning time.
        let path = self.path("lights.json");
        write_atomic(&path, |w| {
            serde_json::to_writer(&mut *w, lights)?;
            w.write_all(b"\n")
        })
        .map_err(|e| MissionError::write(&path, e))
    }

    /// The folder's light tracks for its `drones` drones, checked; `None` without a
    /// `lights.json` (a show without colours, or a replanned plan).
    pub fn read_lights(
        &self,
        drones: usize,
    ) -> Result<Option<crate::lights::Lights>, MissionError> {
        let path = self.path("lights.json");
        if !path.exists() {
            return Ok(None);
        }
        crate::lights::read(&path, drones).map(Some)
    }

    /// Removes the certificate and whatever describes the plan the folder held
    /// ([`STALE_FILES`]) before a new plan is written, so no later failure leaves a certificate
    /// or a flight beside a plan it is not of.
    fn clear_for_new_plan(&self) -> Result<(), MissionError> {
        for stale in std::iter::once("certificate.json").chain(STALE_FILES) {
            let p = self.path(stale);
            match std::fs::remove_file(&p) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(MissionError::write(&p, e));
                }
                _ => {}
            }
        }
        Ok(())
    }

    /// Copies this folder's plan (its four files, byte for byte, so the certificate's binding
    /// holds) into `to`, with `to`'s old certificate and flight removed first and the
    /// certificate copied last. Nothing is done when both are the same folder.
    pub fn copy_plan_to(&self, to: &PlanFolder) -> Result<(), MissionError> {
        let same = match (self.dir.canonicalize(), to.dir.canonicalize()) {
            (Ok(a), Ok(b)) => a == b,
            _ => false,
        };
        if same {
            return Ok(());
        }
        std::fs::create_dir_all(&to.dir).map_err(|e| MissionError::write(&to.dir, e))?;
        to.clear_for_new_plan()?;
        for file in PLAN_FILES {
            let bytes = read_bounded(&self.path(file), aeroswarm_types::limits::MAX_FILE_BYTES)
                .map_err(|e| {
                    MissionError::Invalid(format!(
                        "cannot read `{}`: {e}",
                        self.path(file).display()
                    ))
                })?;
            let dest = to.path(file);
            write_atomic(&dest, |w| w.write_all(&bytes))
                .map_err(|e| MissionError::write(&dest, e))?;
        }
        Ok(())
    }

    /// `trajectories.csv`: rows formatted in parallel, a block of drones at a time, written in
    /// order; a block holds at most about 64 MB of text, so memory stays bounded at any rate.
    fn write_trajectories_csv(&self, plan: &Plan, rate: f64) -> Result<(), MissionError> {
        use aeroswarm_types::fixed;
        use rayon::prelude::*;
        let times = plan.sample_times(rate);
        let path = self.path("trajectories.csv");
        write_atomic(&path, |w| {
            w.write_all(b"drone,t,x,y,z,vx,vy,vz\n")?;
            let n = plan.segments.len();
            let per_drone = (times.len() as u64 * TRAJECTORY_ROW_BYTES).max(1);
            let block_len = ((64u64 << 20) / per_drone).clamp(1, 1024) as usize;
            for block in (0..n).collect::<Vec<_>>().chunks(block_len) {
                let texts: Vec<Vec<u8>> = block
                    .par_iter()
                    .map(|&d| {
                        let mut b = Vec::with_capacity(times.len() * 64);
                        for &t in &times {
                            let q = plan.sample(d, t);
                            fixed::push_u64(&mut b, d as u64);
                            for v in [
                                t,
                                q.position.x,
                                q.position.y,
                                q.position.z,
                                q.velocity.x,
                                q.velocity.y,
                                q.velocity.z,
                            ] {
                                b.push(b',');
                                fixed::push(&mut b, v, 4);
                            }
                            b.push(b'\n');
                        }
                        b
                    })
                    .collect();
                for t in texts {
                    w.write_all(&t)?;
                }
            }
            Ok(())
        })
        .map_err(|e| MissionError::write(&path, e))
    }

    /// `plan.json`, checked for its format and version.
    pub fn read_summary(&self) -> Result<PlanSummary, MissionError> {
        let path = self.path("plan.json");
        let s: PlanSummary = read_json(&path)?;
        if s.format != PlanSummary::FORMAT || s.version != PlanSummary::VERSION {
            return Err(MissionError::Invalid(format!(
                "{}: `format` = {:?}, `version` = {}: this is not an `{}` file of version {}",
                path.display(),
                s.format,
                s.version,
                PlanSummary::FORMAT,
                PlanSummary::VERSION
            )));
        }
        Ok(s)
    }

    /// `certificate.json`, when there is one.
    pub fn read_certificate(&self) -> Result<Option<CertificateFile>, MissionError> {
        let path = self.path("certificate.json");
        if !path.exists() {
            return Ok(None);
        }
        read_json(&path).map(Some)
    }

    /// Writes `file` (a record of this folder's plan, such as a flight's `fly.json`) as JSON
    /// with sorted keys, atomically.
    pub fn write_record<T: Serialize>(&self, file: &str, v: &T) -> Result<(), MissionError> {
        write_json(&self.path(file), v)
    }

    /// Writes `plan` as a trajectories file named `file` (not the folder's
    /// `trajectories.json`: a derived plan, such as the gap-fill a flight finished on).
    pub fn write_trajectories_as(
        &self,
        file: &str,
        plan: &Plan,
        envelope: &Envelope,
    ) -> Result<(), MissionError> {
        if PLAN_FILES.contains(&file) {
            return Err(MissionError::Invalid(format!(
                "`{file}` is the folder's own plan file; a derived plan takes another name"
            )));
        }
        let path = self.path(file);
        let traj = TrajectoriesFile::from_plan(plan, envelope);
        let mut bytes =
            serde_json::to_vec(&traj).map_err(|e| MissionError::write(&path, e.into()))?;
        bytes.push(b'\n');
        write_atomic(&path, |w| w.write_all(&bytes)).map_err(|e| MissionError::write(&path, e))
    }

    /// `report.json` of a flight, when the folder holds one.
    pub fn read_report(&self) -> Result<Option<aeroswarm_sim::Report>, MissionError> {
        let path = self.path("report.json");
        if !path.is_file() {
            return Ok(None);
        }
        let r: aeroswarm_sim::Report = read_json(&path)?;
        let max = aeroswarm_types::limits::MAX_DURATION_S;
        if !(r.duration_s.is_finite() && (0.0..=max).contains(&r.duration_s)) {
            return Err(MissionError::Invalid(format!(
                "{}: `duration_s` must be within [0, {max}] s (MAX_DURATION_S), got {}",
                path.display(),
                r.duration_s
            )));
        }
        if r.closest.drones.iter().any(|&d| d >= r.drones.max(1)) {
            return Err(MissionError::Invalid(format!(
                "{}: `closest.drones` {:?} are not drones of a {}-drone flight",
                path.display(),
                r.closest.drones,
                r.drones
            )));
        }
        Ok(Some(r))
    }

    /// The trajectories as a plan with the limits they carry, checked as a file
    /// ([`TrajectoriesFile::to_plan`]) but not certified: for pictures, never for flight.
    pub fn read_trajectories(&self) -> Result<(Plan, Envelope), MissionError> {
        let path = self.path("trajectories.json");
        let bytes = read_bounded(&path, aeroswarm_types::limits::MAX_FILE_BYTES)
            .map_err(|e| MissionError::Invalid(format!("cannot read `{}`: {e}", path.display())))?;
        aeroswarm_plan::file::precheck(&bytes)
            .map_err(|e| MissionError::Invalid(format!("{}: {e}", path.display())))?;
        let file: TrajectoriesFile = parse_json(&path, &bytes)?;
        file.to_plan()
            .map_err(|e| MissionError::Invalid(format!("{}: {e}", path.display())))
    }

    /// `plan.json`'s `original_ids` before they relabel the show's table: only after a loss,
    /// one per drone of the plan, each a distinct drone of the show's fleet.
    fn check_original_ids(
        &self,
        ids: &[usize],
        summary: &PlanSummary,
        (drones, fleet): (Option<usize>, usize),
    ) -> Result<(), MissionError> {
        let bad = |why: String| {
            Err(MissionError::Invalid(format!(
                "{}: `original_ids` {why}",
                self.path("plan.json").display()
            )))
        };
        if summary.lost.is_none() {
            return bad("without `lost`: only a replanned plan names its drones' originals".into());
        }
        let n = drones.unwrap_or(summary.drones);
        if ids.len() != n || summary.drones != n {
            return bad(format!("names {} drones, the plan has {n}", ids.len()));
        }
        let mut seen = ids.to_vec();
        seen.sort_unstable();
        seen.dedup();
        if seen.len() != ids.len() || seen.last().is_some_and(|&d| d >= fleet) {
            return bad(format!("must name distinct drones of the show's {fleet}"));
        }
        Ok(())
    }

    /// Compares the limits certified against with every other description of the plan in the
    /// folder: `plan.json` (and the show it names, when that file is still there) and the
    /// limits `certificate.json` says it used.
    pub fn disagreements(
        &self,
        limits: &Envelope,
    ) -> Result<(Vec<Disagreement>, Vec<String>), MissionError> {
        let mut out = Vec::new();
        let mut notes = Vec::new();
        let mut floors = Vec::new();
        let mut add = |source: String, other: &Envelope| {
            let differences = limits.differences(other);
            if !differences.is_empty() {
                out.push(Disagreement {
                    source,
                    differences,
                });
            }
        };
        if self.path("plan.json").exists() {
            let summary = self.read_summary()?;
            let recorded = summary.envelope();
            add("plan.json".into(), &recorded);
            // The show as written is enough for its limits (its formations need not be built).
            // A relative `source` is as the plan was made: from the folder it was run in.
            let show = Path::new(&summary.source);
            if !show.is_file() {
                notes.push(format!(
                    "the show `{}` that plan.json names is not there (from {}): its limits \
                     were not compared",
                    show.display(),
                    std::env::current_dir()
                        .map_or_else(|_| ".".into(), |d| d.display().to_string())
                ));
            } else {
                match aeroswarm_show::parse_file(show) {
                    Ok(raw) => {
                        // After a gap-fill a mixed fleet's table is the show's for the
                        // drones that fly on.
                        let from_show = match &summary.original_ids {
                            Some(ids) => {
                                let n = limits.vehicles.as_ref().map(|v| v.of_drone.len());
                                self.check_original_ids(ids, &summary, (n, raw.drones))?;
                                crate::envelope_of(&raw).for_drones(ids)
                            }
                            None => crate::envelope_of(&raw),
                        };
                        add(format!("the show `{}`", show.display()), &from_show);
                        // The floor is no certified limit, but repairs and gap-fill use the
                        // one plan.json records: it must be the show's.
                        if recorded.altitude_floor_m != from_show.altitude_floor_m {
                            let text = |v: Option<f64>| v.map_or("none".into(), |v| format!("{v}"));
                            floors.push(Disagreement {
                                source: format!("the show `{}`", show.display()),
                                differences: vec![LimitDifference {
                                    field: "altitude_floor_m",
                                    checked: text(recorded.altitude_floor_m),
                                    other: text(from_show.altitude_floor_m),
                                }],
                            });
                        }
                    }
                    Err(e) => notes.push(format!(
                        "the show `{}` that plan.json names does not parse ({e}): its limits \
                         were not compared",
                        show.display()
                    )),
                }
            }
        }
        if let Some(c) = self.read_certificate()? {
            add("certificate.json".into(), &c.certificate.limits);
        }
        out.extend(floors);
        Ok((out, notes))
    }

    /// Writes a `certificate.json` for the trajectories `r` re-checked (after `aeroswarm
    /// certify` found the folder's certificate missing or for other trajectories).
    pub fn rebind(&self, r: &Rechecked) -> Result<PathBuf, MissionError> {
        let path = self.path("certificate.json");
        let repairs = match self.read_certificate() {
            Ok(Some(old)) => old.repairs,
            _ => Vec::new(),
        };
        write_json(
            &path,
            &CertificateFile {
                certificate: r.certificate.clone(),
                trajectories_sha256: Some(r.sha256.clone()),
                repairs,
            },
        )?;
        Ok(path)
    }

    /// For anything that flies or exports the plan: the trajectories certified again here (a
    /// `certified: true` on file is a claim, not a proof), against limits that agree with
    /// `plan.json`, the show and `certificate.json`, and `certificate.json` bound to them.
    pub fn verify(&self) -> Result<Rechecked, MissionError> {
        self.accept(recheck(&self.dir)?)
    }

    /// [`PlanFolder::verify`] on the certificate's own word: the same refusals (uncertified,
    /// limits that disagree, a certificate not bound to these trajectories by SHA-256) but no
    /// re-certification. Only for a caller that certifies everything it derives from the plan
    /// before using it (gap-fill certifies the whole new show, the part already flown
    /// included), so the claim can refuse but never pass anything.
    pub fn verify_claimed(&self) -> Result<Rechecked, MissionError> {
        let r = read_checked(&self.dir, false)?;
        // Without a bound certificate there is no claim to go on.
        self.bound(&r)?;
        self.accept(r)
    }

    /// The refusals of [`PlanFolder::verify`] applied to `r`.
    fn accept(&self, r: Rechecked) -> Result<Rechecked, MissionError> {
        let dir = self.dir.display();
        if !r.certificate.certified {
            return Err(MissionError::Uncertified(format!(
                "{dir}: the trajectories are not certified ({} violation(s)); they must not be \
                 flown or exported (run `aeroswarm certify {dir}` for the list)",
                r.certificate.violation_count
            )));
        }
        if let Some(d) = r.disagreements.first() {
            let x = &d.differences[0];
            return Err(MissionError::Uncertified(format!(
                "{dir}: trajectories.json was certified with `{}` = {} but {} says {}; run \
                 `aeroswarm certify {dir}`",
                x.field, x.checked, d.source, x.other
            )));
        }
        self.bound(&r)?;
        Ok(r)
    }

    /// Refuses `r` unless the folder's certificate is bound to its trajectories.
    fn bound(&self, r: &Rechecked) -> Result<(), MissionError> {
        if r.binding == Binding::Bound {
            return Ok(());
        }
        let dir = self.dir.display();
        let found = match &r.binding {
            Binding::Other(h) => format!("one for other trajectories (sha256 {h})"),
            _ => "none".into(),
        };
        Err(MissionError::Uncertified(format!(
            "{dir}: certificate.json is not the certificate of this trajectories.json \
             (sha256 {}; found {found}); run `aeroswarm certify {dir}`",
            r.sha256
        )))
    }

    /// The folder read for gap-fill (during `fly`, `ros2 control --plan` and `replan`):
    /// verified first, then the phases and envelope read from `plan.json`.
    pub fn replannable(&self) -> Result<Replannable, MissionError> {
        self.replannable_from(self.verify()?)
    }

    /// [`PlanFolder::replannable`] on the certificate's word ([`PlanFolder::verify_claimed`]):
    /// for `aeroswarm replan`, which certifies the whole replanned show before writing it.
    pub fn replannable_claimed(&self) -> Result<Replannable, MissionError> {
        self.replannable_from(self.verify_claimed()?)
    }

    /// [`PlanFolder::replannable`] for a folder [`PlanFolder::verify`] has just returned `r` for.
    pub fn replannable_from(&self, r: Rechecked) -> Result<Replannable, MissionError> {
        let summary = self.read_summary()?;
        let at = |e: &dyn std::fmt::Display| {
            MissionError::Invalid(format!("{}: {e}", self.path("plan.json").display()))
        };
        check_phases(&summary, &r.plan).map_err(|e| at(&e))?;
        let mut plan = r.plan;
        let n = plan.segments.len();
        plan.phases = summary
            .phases
            .iter()
            .map(|ph| aeroswarm_plan::Phase {
                legs: ph.legs,
                repair: ph.repair,
                transition_certified: ph.transition_certified,
                formation: ph.formation,
                heading: ph.heading,
                motion: ph.motion,
                ..aeroswarm_plan::Phase::timed(&ph.name, ph.start_s, ph.transition_s, ph.hold_s, n)
            })
            .collect();
        // The certified limits with what only plan.json records: the floor repairs respect.
        let envelope = Envelope {
            altitude_floor_m: summary.limits.altitude_floor_m,
            ..r.envelope
        };
        envelope.check().map_err(|e| at(&e))?;
        Ok(Replannable {
            plan,
            envelope,
            summary,
        })
    }
}

/// Phases of `plan.json` that the trajectories bear out: in order, contiguous from 0 to the
/// plan's end, finite, and every phase's start and transition end a segment boundary of every
/// drone (each phase is flown by the whole fleet at once). Gap-fill replans from these phases,
/// so they are checked rather than trusted: `plan.json` is not covered by the certificate.
fn check_phases(summary: &PlanSummary, plan: &Plan) -> Result<(), String> {
    let ph = &summary.phases;
    if ph.is_empty() {
        return Err("`phases` is empty; a plan has at least one".into());
    }
    let longest = plan.segments.iter().map(Vec::len).max().unwrap_or(0);
    if ph.len() > longest.max(1) {
        return Err(format!(
            "`phases` lists {} phases, more than the {longest} segments of any drone",
            ph.len()
        ));
    }
    let tol = 1e-6 * (1.0 + plan.duration_s);
    let boundary = |t: f64| {
        plan.segments.iter().all(|segs| {
            segs.iter()
                .any(|q| (q.t0 - t).abs() <= tol || (q.t1() - t).abs() <= tol)
                || (t - plan.duration_s).abs() <= tol
        })
    };
    let mut end = 0.0;
    for (k, p) in ph.iter().enumerate() {
        let finite = [p.start_s, p.transition_s, p.hold_s];
        if finite.iter().any(|v| !v.is_finite() || *v < 0.0) {
            return Err(format!(
                "`phases[{k}]`: times must be finite and not negative"
            ));
        }
        if let Some(m) = &p.motion {
            m.check()
                .map_err(|e| format!("`phases[{k}].motion`: the motion {e}"))?;
            if m.duration_s > p.hold_s + tol {
                return Err(format!(
                    "`phases[{k}].motion` lasts {} s, longer than the {} s hold",
                    m.duration_s, p.hold_s
                ));
            }
        }
        if (p.start_s - end).abs() > tol {
            return Err(format!(
                "`phases[{k}].start_s` = {} but the phase before it ends at {end}",
                p.start_s
            ));
        }
        for t in [p.start_s, p.start_s + p.transition_s] {
            if !boundary(t) {
                return Err(format!(
                    "`phases[{k}]`: t = {t} s is not where every drone's segment ends in \
                     trajectories.json"
                ));
            }
        }
        end = p.start_s + p.transition_s + p.hold_s;
    }
    if (end - plan.duration_s).abs() > tol {
        return Err(format!(
            "`phases` end at {end} s but the trajectories at {} s",
            plan.duration_s
        ));
    }
    Ok(())
}

/// Re-checks a plan folder (or a loose `trajectories.json`) from its trajectories: the
/// certificate, how the limits it used compare with the folder's other files, and whether the
/// folder's certificate is bound to them.
pub fn recheck(path: &Path) -> Result<Rechecked, MissionError> {
    read_checked(path, true)
}

/// [`recheck`], re-certifying only when `recertify`; otherwise `certificate` is the one
/// `certificate.json` claims (the verdict of a missing or unbound file: not certified).
fn read_checked(path: &Path, recertify: bool) -> Result<Rechecked, MissionError> {
    let file_path = if path.is_dir() {
        path.join("trajectories.json")
    } else {
        path.to_path_buf()
    };
    let bytes = read_bounded(&file_path, aeroswarm_types::limits::MAX_FILE_BYTES).map_err(|e| {
        MissionError::Invalid(format!("cannot read `{}`: {e}", file_path.display()))
    })?;
    let at =
        |e: &dyn std::fmt::Display| MissionError::Invalid(format!("{}: {e}", file_path.display()));
    // The digest on one core while the other parses.
    let (sha256, file) = rayon::join(
        || sha256_hex(&bytes),
        || -> Result<TrajectoriesFile, MissionError> {
            aeroswarm_plan::file::precheck(&bytes).map_err(|e| at(&e))?;
            crate::trajectories_json::parse(&bytes).map_err(|e| {
                MissionError::Invalid(format!(
                    "{}:{}:{}: {e}",
                    file_path.display(),
                    e.line(),
                    e.column()
                ))
            })
        },
    );
    let (plan, envelope) = file?.to_plan().map_err(|e| at(&e))?;
    let folder = PlanFolder::new(match file_path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    });
    let (disagreements, notes) = folder.disagreements(&envelope)?;
    let claimed = folder.read_certificate()?;
    let binding = match &claimed {
        None => Binding::Missing,
        Some(c) => match &c.trajectories_sha256 {
            Some(h) if *h == sha256 => Binding::Bound,
            Some(h) => Binding::Other(h.clone()),
            None => Binding::Other("none".into()),
        },
    };
    let certificate = match claimed {
        _ if recertify => aeroswarm_plan::certify(&plan, &envelope),
        Some(c) if binding == Binding::Bound => c.certificate,
        _ => Certificate {
            certified: false,
            ..aeroswarm_plan::certify(
                &Plan {
                    segments: Vec::new(),
                    phases: Vec::new(),
                    duration_s: 0.0,
                    proofs: Vec::new(),
                    yaw: Vec::new(),
                },
                &envelope,
            )
        },
    };
    Ok(Rechecked {
        plan,
        envelope,
        certificate,
        disagreements,
        sha256,
        binding,
        notes,
        folder,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `lights.json` as written is the compact JSON of the tracks with sorted keys, as sorting
    /// them through a `Value` gives (the structs declare their fields in sorted order), however
    /// the drones are split between threads.
    #[test]
    fn light_tracks_print_as_their_sorted_json() {
        use crate::lights::{Key, Lights};
        let key = |t: f64, rgb: [u8; 3], fade: bool| Key { t, rgb, fade };
        for drones in [0, 1, 3, 1000] {
            let l = Lights {
                format: Lights::FORMAT.into(),
                version: Lights::VERSION,
                drones: (0..drones)
                    .map(|d| match d % 3 {
                        0 => Vec::new(),
                        1 => vec![key(0.1 * d as f64, [1, 2, 3], true)],
                        _ => vec![key(0.0, [255, 0, 9], false), key(2.5e-7, [0, 0, 0], true)],
                    })
                    .collect(),
            };
            let dir = tempfile::tempdir().unwrap();
            PlanFolder::new(dir.path()).write_lights(&l).unwrap();
            let sorted = serde_json::to_string(&serde_json::to_value(&l).unwrap()).unwrap() + "\n";
            let written = std::fs::read_to_string(dir.path().join("lights.json")).unwrap();
            assert_eq!(written, sorted);
            assert_eq!(
                crate::lights::read(&dir.path().join("lights.json"), drones).unwrap(),
                l
            );
        }
    }
}
