//! The plan exchange format, `trajectories.json` (see `docs/trajectory-format.md`): every drone's
//! polynomial segments plus the limits the plan was made for, enough to certify it again from
//! the file alone. Serde types only; reading and writing files is the caller's.

use crate::certify::{LegProof, Separation};
use crate::envelope::Envelope;
use crate::quintic::Quintic;
use crate::timeline::Plan;
use crate::yaw::YawSegment;
use aeroswarm_types::{Aabb, Vec3};
use serde::{Deserialize, Serialize};

/// The format name written in every file.
pub const FORMAT: &str = "aeroswarm-trajectories";
/// The format version this build writes for a plan without turning segments (and reads).
pub const VERSION: u32 = 1;
/// The version written when a segment turns (a moving hold): a reader of version 1 would
/// take such a segment for the straight blend between its ends, so it must refuse the file.
/// This build reads both; a `turn` in a version-1 file is refused.
pub const TURN_VERSION: u32 = 2;

/// One segment: a rest-to-rest minimum-jerk blend from `p0` to `p1`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SegmentFile {
    /// Start time (s).
    pub t0: f64,
    /// Duration (s).
    pub duration_s: f64,
    /// Start position (m, ENU).
    pub p0: [f64; 3],
    /// End position (m, ENU).
    pub p1: [f64; 3],
    /// The same segment as polynomial coefficients in `τ = (t − t0) / duration_s`, per axis
    /// `[c0, …, c5]` with `x(τ) = Σ cₖ τᵏ` (written for other tools; not needed on reading,
    /// where `p0`/`p1` define the segment).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coefficients: Option<[[f64; 6]; 3]>,
    /// A rotation on the way ([`crate::quintic::Turn`]): the drone turns about the line
    /// through `centre` along `axis` by `angle_rad` with the same blend (a moving hold);
    /// such a segment is not a polynomial and has no `coefficients`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub turn: Option<TurnFile>,
}

/// A segment's rotation as the file carries it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TurnFile {
    /// A point of the axis (m, ENU).
    pub centre: [f64; 3],
    /// The axis' direction (unit, right-handed).
    pub axis: [f64; 3],
    /// The angle turned over the segment (rad, non-zero).
    pub angle_rad: f64,
}

/// One drone's trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DroneFile {
    /// Drone index, 0-based.
    pub id: usize,
    /// Segments in time order.
    pub segments: Vec<SegmentFile>,
    /// The drone's heading over the show (rad, ENU: 0 east, counter-clockwise; unwrapped),
    /// rest-to-rest blends like the segments'; absent when the plan has no headings (then no
    /// drone has them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw: Option<Vec<YawSegment>>,
}

/// A whole `trajectories.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectoriesFile {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`].
    pub version: u32,
    /// World frame, for readers: `ENU`.
    pub frame: String,
    /// End of the show (s).
    pub duration_s: f64,
    /// What the plan was certified against.
    pub limits: Envelope,
    /// Per drone.
    pub drones: Vec<DroneFile>,
    /// Optional: the dual potentials of synchronised legs' assignments, one value per drone
    /// in id order, which let the certificate settle those legs by CAPT's argument. They are
    /// checked against the segments, never trusted: a stale or edited one only costs time.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub proofs: Vec<LegProof>,
}

/// Why a trajectories file cannot be used. Places are JSON paths into the file
/// (`drones[3].segments[1].t0`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FileError {
    /// Wrong format or version.
    #[error("not an {FORMAT} version {VERSION} or {TURN_VERSION} file (format `{0}`, version {1})")]
    Format(String, u32),
    /// A frame other than ENU.
    #[error("`frame`: must be \"ENU\" (x east, y north, z up; REP 103), got \"{0}\"")]
    Frame(String),
    /// A limit that cannot be certified against.
    #[error(transparent)]
    Limits(#[from] crate::envelope::LimitError),
    /// A drone's segments are not usable.
    #[error("`drones[{drone}].segments[{segment}]`: {message}")]
    Segment {
        /// Drone index in the file.
        drone: usize,
        /// Segment index.
        segment: usize,
        /// What is wrong.
        message: String,
    },
    /// A proof is malformed.
    #[error("`proofs[{index}]`: {message}")]
    Proof {
        /// Position in `proofs`.
        index: usize,
        /// What is wrong.
        message: String,
    },
    /// Ids are not 0..n in order.
    #[error("`drones[{index}].id`: drone ids must be 0, 1, 2, … in order; found {found}")]
    Ids {
        /// Position in the list.
        index: usize,
        /// Id found there.
        found: usize,
    },
    /// A drone's yaw track is not a continuous profile over the show.
    #[error("`drones[{drone}].yaw`: {message}")]
    Yaw {
        /// Drone index.
        drone: usize,
        /// What is wrong and where.
        message: String,
    },
    /// Anything else about the file as a whole: the field and what is wrong.
    #[error("`{field}`: {message}")]
    Field {
        /// The field.
        field: &'static str,
        /// What is wrong, with the limit.
        message: String,
    },
}

/// How far a segment's `coefficients` may stray from the blend its `p0` and `p1` define, per
/// coefficient, relative to `1 + |p0| + |p1|` (m): the file's two representations of a segment
/// must describe the same motion (a reader that flies the coefficients flies what was
/// certified, to within 6 times this), and decimal round trips stay far inside it.
pub const COEFFICIENT_TOLERANCE: f64 = 1e-9;

fn coefficients(q: &Quintic) -> [[f64; 6]; 3] {
    let d = q.p1 - q.p0;
    let mut c = [[0.0; 6]; 3];
    for ax in 0..3 {
        c[ax] = [q.p0[ax], 0.0, 0.0, 10.0 * d[ax], -15.0 * d[ax], 6.0 * d[ax]];
    }
    c
}

/// Checks a trajectories file's size before it is parsed: every segment (and proof) has a
/// `"t0"` key, so counting them bounds the segments the parser would allocate (a file of
/// short holds near the byte limit once made the parser ask for 3.6 GB).
pub fn precheck(bytes: &[u8]) -> Result<(), FileError> {
    use aeroswarm_types::limits::MAX_SEGMENTS;
    let keys = bytes.windows(4).filter(|w| w == b"\"t0\"").count();
    if keys > MAX_SEGMENTS {
        return Err(FileError::Field {
            field: "drones",
            message: format!(
                "at most {MAX_SEGMENTS} segments in all (MAX_SEGMENTS); the file has {keys} `t0` keys"
            ),
        });
    }
    Ok(())
}

impl TrajectoriesFile {
    /// The file for `plan`, certified against `limits`.
    pub fn from_plan(plan: &Plan, limits: &Envelope) -> Self {
        TrajectoriesFile {
            format: FORMAT.into(),
            version: if plan.segments.iter().flatten().any(|q| q.turn.is_some()) {
                TURN_VERSION
            } else {
                VERSION
            },
            frame: "ENU".into(),
            duration_s: plan.duration_s,
            limits: limits.certified_part(),
            drones: plan
                .segments
                .iter()
                .enumerate()
                .map(|(id, segs)| DroneFile {
                    id,
                    segments: segs
                        .iter()
                        .map(|q| SegmentFile {
                            t0: q.t0,
                            duration_s: q.duration_s,
                            p0: [q.p0.x, q.p0.y, q.p0.z],
                            p1: [q.p1.x, q.p1.y, q.p1.z],
                            coefficients: q.turn.is_none().then(|| coefficients(q)),
                            turn: q.turn.map(|r| TurnFile {
                                centre: r.centre.into(),
                                axis: r.axis.into(),
                                angle_rad: r.angle_rad,
                            }),
                        })
                        .collect(),
                    yaw: plan.yaw.get(id).cloned(),
                })
                .collect(),
            proofs: plan.proofs.clone(),
        }
    }

    /// The plan in the file, checked against what it claims and against
    /// [`aeroswarm_types::limits`]: format, ENU frame, valid limits, ids `0, 1, …`, at most
    /// `MAX_DRONES` drones and `MAX_SEGMENTS` segments, finite coordinates within
    /// `MAX_COORDINATE_M`, times in `[0, MAX_DURATION_S]`, segments at least `MIN_SEGMENT_S`
    /// long, in time order without gaps or overlaps (1 µs slack), each drone continuous (1 µm),
    /// coefficients that agree with `p0`/`p1` ([`COEFFICIENT_TOLERANCE`]), `duration_s` equal
    /// to the last segment's end, a ground no higher than the plan's lowest point, and proofs
    /// of the right length with finite potentials within `MAX_POTENTIAL`.
    pub fn to_plan(&self) -> Result<(Plan, Envelope), FileError> {
        use aeroswarm_types::limits::{MAX_DRONES, MAX_DURATION_S, MAX_SEGMENTS};
        if self.format != FORMAT || !(self.version == VERSION || self.version == TURN_VERSION) {
            return Err(FileError::Format(self.format.clone(), self.version));
        }
        if self.frame != "ENU" {
            return Err(FileError::Frame(self.frame.clone()));
        }
        self.limits.check()?;
        let field = |field, message| Err(FileError::Field { field, message });
        if self.limits.altitude_floor_m.is_some() {
            return field(
                "limits.altitude_floor_m",
                "is not part of trajectories.json (the certificate does not check it; plan.json \
                 records it)"
                    .into(),
            );
        }
        if self.drones.len() > MAX_DRONES {
            return field(
                "drones",
                format!("at most {MAX_DRONES} drones, got {}", self.drones.len()),
            );
        }
        if let Some(v) = &self.limits.vehicles
            && v.of_drone.len() != self.drones.len()
        {
            return field(
                "limits.vehicles.of_drone",
                format!(
                    "names {} drones, the file has {}",
                    v.of_drone.len(),
                    self.drones.len()
                ),
            );
        }
        let total: usize = self.drones.iter().map(|d| d.segments.len()).sum();
        if total > MAX_SEGMENTS {
            return field(
                "drones",
                format!("at most {MAX_SEGMENTS} segments in all, got {total}"),
            );
        }
        let mut segments = Vec::with_capacity(self.drones.len());
        for (index, d) in self.drones.iter().enumerate() {
            if d.id != index {
                return Err(FileError::Ids { index, found: d.id });
            }
            segments.push(drone_segments(index, &d.segments, self.version)?);
        }
        let duration_s = segments
            .iter()
            .flatten()
            .map(|q| q.t1())
            .fold(0.0, f64::max);
        if !(self.duration_s.is_finite() && (self.duration_s - duration_s).abs() <= 1e-6) {
            return field(
                "duration_s",
                format!(
                    "is {} s but the last segment ends at {duration_s} s (must agree to 1 µs, \
                     at most {MAX_DURATION_S} s)",
                    self.duration_s
                ),
            );
        }
        let floor = segments
            .iter()
            .flatten()
            .map(Quintic::lowest_z)
            .fold(f64::INFINITY, f64::min);
        if let Some(g) = self.limits.ground_z_m
            && g > floor + 1e-6
        {
            return field(
                "limits.ground_z_m",
                format!(
                    "the ground ({g} m) is above the plan's lowest point ({floor} m): \
                     drones parked there would be in the air"
                ),
            );
        }
        for (index, p) in self.proofs.iter().enumerate() {
            check_proof(index, p, segments.len())?;
        }
        let yaw = self.yaw_tracks(duration_s)?;
        Ok((
            Plan {
                segments,
                phases: Vec::new(),
                duration_s,
                proofs: self.proofs.clone(),
                yaw,
            },
            self.limits.certified_part(),
        ))
    }
}

impl TrajectoriesFile {
    /// The drones' yaw tracks, checked as profiles over the show (every drone has one or
    /// none has; continuous, in time order, finite; [`crate::yaw::check`]) and with the yaw-rate
    /// limit they need. The rate itself is the certificate's to check.
    fn yaw_tracks(&self, duration_s: f64) -> Result<Vec<Vec<YawSegment>>, FileError> {
        let with = self.drones.iter().filter(|d| d.yaw.is_some()).count();
        if with == 0 {
            // A plan made with headings has them: a yaw rate without tracks means they were
            // taken out (the vehicles would then choose their own).
            if self.limits.max_yaw_rate_rad_s.is_some() && !self.drones.is_empty() {
                return Err(FileError::Field {
                    field: "limits.max_yaw_rate_rad_s",
                    message: "is given but no drone has a `yaw` track: a plan with headings \
                              carries every drone's"
                        .into(),
                });
            }
            return Ok(Vec::new());
        }
        if with != self.drones.len() {
            let index = self
                .drones
                .iter()
                .position(|d| d.yaw.is_none())
                .unwrap_or(0);
            return Err(FileError::Field {
                field: "drones",
                message: format!(
                    "drone {index} has no `yaw` but others do: every drone has a heading track or none has"
                ),
            });
        }
        if self.limits.max_yaw_rate_rad_s.is_none() {
            return Err(FileError::Field {
                field: "limits.max_yaw_rate_rad_s",
                message: "is required when the drones carry `yaw` tracks".into(),
            });
        }
        let tracks: Vec<Vec<YawSegment>> = self
            .drones
            .iter()
            .map(|d| d.yaw.clone().unwrap_or_default())
            .collect();
        let (_, problems) = crate::yaw::check(&tracks, tracks.len(), duration_s, f64::INFINITY);
        if let Some(p) = problems.into_iter().find(|p| p.what == "yaw_track") {
            return Err(FileError::Yaw {
                drone: p.drone,
                message: p.message,
            });
        }
        Ok(tracks)
    }
}

/// One drone's segments, checked (see [`TrajectoriesFile::to_plan`]).
fn drone_segments(
    drone: usize,
    file: &[SegmentFile],
    version: u32,
) -> Result<Vec<Quintic>, FileError> {
    use aeroswarm_types::limits::{MAX_COORDINATE_M, MAX_DURATION_S, MIN_SEGMENT_S};
    let mut segs: Vec<Quintic> = Vec::with_capacity(file.len());
    for (k, s) in file.iter().enumerate() {
        let bad = |message: String| FileError::Segment {
            drone,
            segment: k,
            message,
        };
        let nums = [s.t0, s.duration_s].into_iter().chain(s.p0).chain(s.p1);
        if nums.into_iter().any(|x| !x.is_finite()) {
            return Err(bad("has a number that is not finite".into()));
        }
        if s.p0.iter().chain(&s.p1).any(|x| x.abs() > MAX_COORDINATE_M) {
            return Err(bad(format!(
                "a coordinate is beyond ±{MAX_COORDINATE_M} m (the limit for any file)"
            )));
        }
        if s.t0 < 0.0 {
            return Err(bad(format!("`t0` must be ≥ 0, got {}", s.t0)));
        }
        if s.duration_s < MIN_SEGMENT_S {
            return Err(bad(format!(
                "`duration_s` must be ≥ {MIN_SEGMENT_S} s, got {}",
                s.duration_s
            )));
        }
        if s.t0 + s.duration_s > MAX_DURATION_S {
            return Err(bad(format!(
                "ends at {} s, after the limit of {MAX_DURATION_S} s",
                s.t0 + s.duration_s
            )));
        }
        let q = Quintic {
            t0: s.t0,
            duration_s: s.duration_s,
            p0: Vec3::from(s.p0),
            p1: Vec3::from(s.p1),
            turn: match &s.turn {
                Some(_) if version < TURN_VERSION => {
                    return Err(bad(format!(
                        "has a `turn`, which needs `version` {TURN_VERSION} (the file says {version})"
                    )));
                }
                t => t.as_ref().map(read_turn).transpose().map_err(bad)?,
            },
        };
        if let Some(c) = &s.coefficients {
            if q.turn.is_some() {
                return Err(bad(
                    "has both `turn` and `coefficients`: a turning segment is not a polynomial"
                        .into(),
                ));
            }
            check_coefficients(&q, c).map_err(bad)?;
        }
        if let Some(prev) = segs.last() {
            if (q.t0 - prev.t1()).abs() > 1e-6 {
                return Err(bad(format!(
                    "starts at {} s but the previous segment ends at {} s",
                    q.t0,
                    prev.t1()
                )));
            }
            if (q.p0 - prev.p1).norm() > 1e-6 {
                return Err(bad("does not start where the previous segment ends".into()));
            }
        }
        segs.push(q);
    }
    if segs.is_empty() {
        return Err(FileError::Segment {
            drone,
            segment: 0,
            message: "has no segments".into(),
        });
    }
    Ok(segs)
}

/// A segment's turn, checked: finite, within the coordinate limit, a unit axis (to 1e-9; kept
/// as written, so the segment read is the one written), a non-zero angle within
/// ±`MAX_TURN_RAD`.
fn read_turn(t: &TurnFile) -> Result<crate::quintic::Turn, String> {
    use aeroswarm_types::limits::{MAX_COORDINATE_M, MAX_TURN_RAD};
    let nums = t.centre.iter().chain(&t.axis).chain([&t.angle_rad]);
    if nums.clone().any(|v| !v.is_finite()) {
        return Err("`turn` has a number that is not finite".into());
    }
    if t.centre.iter().any(|v| v.abs() > MAX_COORDINATE_M) {
        return Err(format!("`turn.centre` is beyond ±{MAX_COORDINATE_M} m"));
    }
    let axis = Vec3::from(t.axis);
    if (axis.norm() - 1.0).abs() > 1e-9 {
        return Err(format!(
            "`turn.axis` must be a unit vector, its length is {}",
            axis.norm()
        ));
    }
    if t.angle_rad == 0.0 || t.angle_rad.abs() > MAX_TURN_RAD {
        return Err(format!(
            "`turn.angle_rad` must be non-zero and within ±{MAX_TURN_RAD} rad (MAX_TURN_RAD), got {}",
            t.angle_rad
        ));
    }
    Ok(crate::quintic::Turn {
        centre: Vec3::from(t.centre),
        axis,
        angle_rad: t.angle_rad,
    })
}

/// The coefficients must be the blend's: one segment, one motion.
fn check_coefficients(q: &Quintic, c: &[[f64; 6]; 3]) -> Result<(), String> {
    let want = coefficients(q);
    let tol = COEFFICIENT_TOLERANCE * (1.0 + q.p0.abs().max() + q.p1.abs().max());
    for ax in 0..3 {
        for k in 0..6 {
            if !aeroswarm_types::limits::within_abs(c[ax][k] - want[ax][k], tol) {
                return Err(format!(
                    "`coefficients[{ax}][{k}]` is {} but `p0`/`p1` give {} (the two must agree \
                     to {tol:e} m; a segment is checked and flown as one motion)",
                    c[ax][k], want[ax][k]
                ));
            }
        }
    }
    Ok(())
}

fn check_proof(index: usize, p: &LegProof, drones: usize) -> Result<(), FileError> {
    use aeroswarm_types::limits::MAX_POTENTIAL;
    let bad = |message: String| Err(FileError::Proof { index, message });
    for (what, v) in [("start", &p.start), ("goal", &p.goal)] {
        if v.len() != drones {
            return bad(format!(
                "`{what}` has {} values for {drones} drones",
                v.len()
            ));
        }
    }
    if [p.t0, p.duration_s].iter().any(|x| !x.is_finite()) {
        return bad("has a number that is not finite".into());
    }
    if p.start
        .iter()
        .chain(&p.goal)
        .any(|x| !aeroswarm_types::limits::within_abs(*x, MAX_POTENTIAL))
    {
        return bad(format!(
            "a potential is not finite or beyond ±{MAX_POTENTIAL:e} (scaled m²)"
        ));
    }
    Ok(())
}

/// Certify limits with a geofence, for convenience of callers building one.
pub fn limits(
    separation: Separation,
    speeds: [f64; 3],
    geofence: Option<Aabb>,
    ceiling_m: f64,
) -> Envelope {
    Envelope {
        separation,
        max_speed_horizontal_mps: speeds[0],
        max_speed_vertical_mps: speeds[1],
        max_accel_mps2: speeds[2],
        geofence,
        altitude_ceiling_m: ceiling_m,
        ground_z_m: None,
        altitude_floor_m: None,
        no_fly: None,
        max_yaw_rate_rad_s: None,
        vehicles: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_coefficients_match_the_blend() {
        let q = Quintic {
            t0: 1.0,
            duration_s: 2.0,
            p0: Vec3::new(0.0, 1.0, 2.0),
            p1: Vec3::new(4.0, 1.0, 10.0),
            turn: None,
        };
        let plan = Plan {
            segments: vec![vec![q]],
            phases: Vec::new(),
            duration_s: 3.0,
            proofs: Vec::new(),
            yaw: Vec::new(),
        };
        let l = limits(Separation::sphere(1.5), [10.0, 2.0, 4.0], None, 120.0);
        let f = TrajectoriesFile::from_plan(&plan, &l);
        let json = serde_json::to_string(&f).unwrap();
        let back: TrajectoriesFile = serde_json::from_str(&json).unwrap();
        let (p2, l2) = back.to_plan().unwrap();
        assert_eq!(p2.segments, plan.segments);
        assert_eq!(l2, l);
        let c = f.drones[0].segments[0].coefficients.unwrap();
        let tau: f64 = 0.3;
        let z: f64 = (0..6).map(|k| c[2][k] * tau.powi(k as i32)).sum();
        assert!((z - q.eval(1.0 + 0.3 * 2.0).0.z).abs() < 1e-12);
    }

    #[test]
    fn broken_files_are_rejected_with_their_place() {
        let q = |t0: f64, p0: f64| SegmentFile {
            t0,
            duration_s: 1.0,
            p0: [p0, 0.0, 0.0],
            p1: [p0, 0.0, 0.0],
            coefficients: None,
            turn: None,
        };
        let mut f = TrajectoriesFile {
            format: FORMAT.into(),
            version: VERSION,
            frame: "ENU".into(),
            duration_s: 2.0,
            limits: limits(Separation::sphere(1.5), [10.0, 2.0, 4.0], None, 120.0),
            drones: vec![DroneFile {
                id: 0,
                segments: vec![q(0.0, 0.0), q(1.5, 0.0)],
                yaw: None,
            }],
            proofs: Vec::new(),
        };
        assert!(matches!(
            f.to_plan(),
            Err(FileError::Segment {
                drone: 0,
                segment: 1,
                ..
            })
        ));
        f.drones[0].segments[1] = q(1.0, 3.0);
        assert!(
            f.to_plan()
                .unwrap_err()
                .to_string()
                .contains("does not start where")
        );
        f.drones[0].segments[1] = q(1.0, 0.0);
        f.proofs.push(LegProof {
            t0: 0.0,
            duration_s: 1.0,
            start: vec![0.0],
            goal: vec![0.0, 1.0],
        });
        assert_eq!(
            f.to_plan().unwrap_err().to_string(),
            "`proofs[0]`: `goal` has 2 values for 1 drones"
        );
        f.proofs[0].goal = vec![f64::NAN];
        assert!(matches!(
            f.to_plan(),
            Err(FileError::Proof { index: 0, .. })
        ));
        f.proofs[0].goal = vec![0.5];
        assert_eq!(f.to_plan().unwrap().0.proofs, f.proofs);
        f.drones[0].id = 3;
        assert!(matches!(
            f.to_plan(),
            Err(FileError::Ids { index: 0, found: 3 })
        ));
        f.version = 9;
        assert!(matches!(f.to_plan(), Err(FileError::Format(_, 9))));
    }

    #[test]
    fn a_turning_segment_round_trips_and_a_bad_turn_is_refused() {
        let m = crate::motion::Motion {
            centre: Vec3::new(1.0, 2.0, 10.0),
            axis: Vec3::new(0.0, 0.6, 0.8),
            angle_rad: 2.5,
            translate_m: Vec3::new(0.5, 0.0, 0.0),
            duration_s: 6.0,
        };
        let plan = Plan {
            segments: vec![vec![
                Quintic::straight(
                    0.0,
                    1.0,
                    Vec3::new(4.0, 2.0, 10.0),
                    Vec3::new(4.0, 2.0, 10.0),
                ),
                m.segment(1.0, Vec3::new(4.0, 2.0, 10.0)),
            ]],
            phases: Vec::new(),
            duration_s: 7.0,
            proofs: Vec::new(),
            yaw: Vec::new(),
        };
        let env = limits(Separation::sphere(1.5), [10.0, 10.0, 10.0], None, 120.0);
        let f = TrajectoriesFile::from_plan(&plan, &env);
        let text = serde_json::to_string(&f).unwrap();
        let back: TrajectoriesFile = serde_json::from_str(&text).unwrap();
        let (read, _) = back.to_plan().unwrap();
        assert_eq!(read.segments, plan.segments);
        assert!(back.drones[0].segments[1].coefficients.is_none());
        assert_eq!(back.version, TURN_VERSION);
        let mut old = back.clone();
        old.version = VERSION;
        assert!(
            old.to_plan()
                .unwrap_err()
                .to_string()
                .contains("needs `version` 2")
        );
        for (turn, says) in [
            (
                TurnFile {
                    centre: [0.0; 3],
                    axis: [0.0, 0.0, 2.0],
                    angle_rad: 1.0,
                },
                "unit",
            ),
            (
                TurnFile {
                    centre: [0.0; 3],
                    axis: [0.0, 0.0, 1.0],
                    angle_rad: 0.0,
                },
                "non-zero",
            ),
            (
                TurnFile {
                    centre: [0.0; 3],
                    axis: [0.0, 0.0, 1.0],
                    angle_rad: 1e9,
                },
                "MAX_TURN_RAD",
            ),
            (
                TurnFile {
                    centre: [f64::NAN, 0.0, 0.0],
                    axis: [0.0, 0.0, 1.0],
                    angle_rad: 1.0,
                },
                "finite",
            ),
            (
                TurnFile {
                    centre: [2e5, 0.0, 0.0],
                    axis: [0.0, 0.0, 1.0],
                    angle_rad: 1.0,
                },
                "beyond",
            ),
        ] {
            let mut bad = back.clone();
            bad.drones[0].segments[1].turn = Some(turn);
            let e = bad.to_plan().unwrap_err().to_string();
            assert!(e.contains(says) && e.contains("segments[1]"), "{e}");
        }
        let mut both = back.clone();
        both.drones[0].segments[1].coefficients = back.drones[0].segments[0].coefficients;
        assert!(
            both.to_plan()
                .unwrap_err()
                .to_string()
                .contains("not a polynomial")
        );
    }
}
