//! The plan exchange format, `trajectories.json` (see `docs/trajectory-format.md`): every drone's
//! polynomial segments plus the limits the plan was made for, enough to certify it again from
//! the file alone. Serde types only; reading and writing files is the caller's.

use crate::certify::{CertifyLimits, LegProof, Separation};
use crate::quintic::Quintic;
use crate::timeline::Plan;
use aeroswarm_types::{Aabb, Vec3};
use serde::{Deserialize, Serialize};

/// The format name written in every file.
pub const FORMAT: &str = "aeroswarm-trajectories";
/// The format version this build reads and writes.
pub const VERSION: u32 = 1;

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
}

/// One drone's trajectory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DroneFile {
    /// Drone index, 0-based.
    pub id: usize,
    /// Segments in time order.
    pub segments: Vec<SegmentFile>,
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
    pub limits: CertifyLimits,
    /// Per drone.
    pub drones: Vec<DroneFile>,
    /// Optional: the dual potentials of synchronised legs' assignments, one value per drone
    /// in id order, which let the certificate settle those legs by CAPT's argument. They are
    /// checked against the segments, never trusted: a stale or edited one only costs time.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub proofs: Vec<LegProof>,
}

/// Why a trajectories file cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FileError {
    /// Wrong format or version.
    #[error("not an {FORMAT} version {VERSION} file (format `{0}`, version {1})")]
    Format(String, u32),
    /// A drone's segments are not usable.
    #[error("drone {drone}, segment {segment}: {message}")]
    Segment {
        /// Drone index in the file.
        drone: usize,
        /// Segment index.
        segment: usize,
        /// What is wrong.
        message: String,
    },
    /// A proof is malformed.
    #[error("proof {index}: {message}")]
    Proof {
        /// Position in `proofs`.
        index: usize,
        /// What is wrong.
        message: String,
    },
    /// Ids are not 0..n in order.
    #[error("drone ids must be 0, 1, 2, … in order; found {found} at position {index}")]
    Ids {
        /// Position in the list.
        index: usize,
        /// Id found there.
        found: usize,
    },
}

fn coefficients(q: &Quintic) -> [[f64; 6]; 3] {
    let d = q.p1 - q.p0;
    let mut c = [[0.0; 6]; 3];
    for ax in 0..3 {
        c[ax] = [q.p0[ax], 0.0, 0.0, 10.0 * d[ax], -15.0 * d[ax], 6.0 * d[ax]];
    }
    c
}

impl TrajectoriesFile {
    /// The file for `plan`, certified against `limits`.
    pub fn from_plan(plan: &Plan, limits: &CertifyLimits) -> Self {
        TrajectoriesFile {
            format: FORMAT.into(),
            version: VERSION,
            frame: "ENU".into(),
            duration_s: plan.duration_s,
            limits: limits.clone(),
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
                            coefficients: Some(coefficients(q)),
                        })
                        .collect(),
                })
                .collect(),
            proofs: plan.proofs.clone(),
        }
    }

    /// The plan in the file, checked: format, ids, finite numbers, positive durations,
    /// segments in time order without gaps or overlaps (1 µs slack), each drone continuous.
    pub fn to_plan(&self) -> Result<(Plan, CertifyLimits), FileError> {
        if self.format != FORMAT || self.version != VERSION {
            return Err(FileError::Format(self.format.clone(), self.version));
        }
        let mut segments = Vec::with_capacity(self.drones.len());
        for (index, d) in self.drones.iter().enumerate() {
            if d.id != index {
                return Err(FileError::Ids { index, found: d.id });
            }
            let mut segs = Vec::with_capacity(d.segments.len());
            for (k, s) in d.segments.iter().enumerate() {
                let bad = |message: String| FileError::Segment {
                    drone: index,
                    segment: k,
                    message,
                };
                let nums = [s.t0, s.duration_s].into_iter().chain(s.p0).chain(s.p1);
                if nums.into_iter().any(|x| !x.is_finite()) {
                    return Err(bad("has a number that is not finite".into()));
                }
                if s.duration_s <= 0.0 {
                    return Err(bad(format!("duration must be > 0, got {}", s.duration_s)));
                }
                let q = Quintic {
                    t0: s.t0,
                    duration_s: s.duration_s,
                    p0: Vec3::from(s.p0),
                    p1: Vec3::from(s.p1),
                };
                if let Some(prev) = segs.last() {
                    let prev: &Quintic = prev;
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
                    drone: index,
                    segment: 0,
                    message: "has no segments".into(),
                });
            }
            segments.push(segs);
        }
        let duration_s = segments
            .iter()
            .flatten()
            .map(|q| q.t1())
            .fold(0.0, f64::max);
        for (index, p) in self.proofs.iter().enumerate() {
            let bad = |message: String| FileError::Proof { index, message };
            for (what, v) in [("start", &p.start), ("goal", &p.goal)] {
                if v.len() != segments.len() {
                    return Err(bad(format!(
                        "`{what}` has {} values for {} drones",
                        v.len(),
                        segments.len()
                    )));
                }
            }
            let nums = [p.t0, p.duration_s]
                .into_iter()
                .chain(p.start.iter().copied());
            if nums.chain(p.goal.iter().copied()).any(|x| !x.is_finite()) {
                return Err(bad("has a number that is not finite".into()));
            }
        }
        Ok((
            Plan {
                segments,
                phases: Vec::new(),
                duration_s,
                proofs: self.proofs.clone(),
            },
            self.limits.clone(),
        ))
    }
}

/// Certify limits with a geofence, for convenience of callers building one.
pub fn limits(
    separation: Separation,
    speeds: [f64; 3],
    geofence: Option<Aabb>,
    ceiling_m: f64,
) -> CertifyLimits {
    CertifyLimits {
        separation,
        max_speed_horizontal_mps: speeds[0],
        max_speed_vertical_mps: speeds[1],
        max_accel_mps2: speeds[2],
        geofence,
        altitude_ceiling_m: ceiling_m,
        ground_z_m: None,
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
        };
        let plan = Plan {
            segments: vec![vec![q]],
            phases: Vec::new(),
            duration_s: 3.0,
            proofs: Vec::new(),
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
            "proof 0: `goal` has 2 values for 1 drones"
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
}
