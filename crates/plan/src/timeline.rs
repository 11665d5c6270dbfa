//! The show timeline: per drone, a sequence of quintic transitions and holds.

use crate::assign::{Assigner, Exact, Objective};
use crate::quintic::{Quintic, min_duration};
use aeroswarm_types::Vec3;
use serde::Serialize;

/// Limits the trajectories must respect (SI).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlanLimits {
    /// Largest horizontal speed (m/s).
    pub max_speed_horizontal_mps: f64,
    /// Largest vertical speed (m/s).
    pub max_speed_vertical_mps: f64,
    /// Largest acceleration (m/s²).
    pub max_accel_mps2: f64,
}

/// One formation to fly to.
#[derive(Debug, Clone, PartialEq)]
pub struct PhaseInput {
    /// Display name.
    pub name: String,
    /// Target slots (m, ENU), one per drone.
    pub targets: Vec<Vec3>,
    /// Transition duration (s); `None` for the shortest the limits allow.
    pub transition_s: Option<f64>,
    /// Hold time after arriving (s).
    pub hold_s: f64,
}

/// Everything the planner needs.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanInput {
    /// Start position of each drone (m, ENU).
    pub start: Vec<Vec3>,
    /// Formations in order.
    pub phases: Vec<PhaseInput>,
    /// Limits.
    pub limits: PlanLimits,
}

/// What the planner did for one formation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Phase {
    /// Display name.
    pub name: String,
    /// Transition start (s).
    pub start_s: f64,
    /// Transition duration (s).
    pub transition_s: f64,
    /// Hold duration (s).
    pub hold_s: f64,
    /// `slot_of_drone[d]`: which target slot drone `d` flies to.
    pub slot_of_drone: Vec<usize>,
    /// What the assignment minimised.
    pub objective: Objective,
    /// Whether the assignment is proven optimal (dual certificate over all pairs).
    pub assignment_optimal: bool,
    /// Sum of squared flight distances (m²).
    pub cost_sum_sq_m2: f64,
    /// Longest flight (m).
    pub longest_flight_m: f64,
    /// Peak horizontal speed, vertical speed, acceleration over the transition.
    pub peak_speed_horizontal_mps: f64,
    /// Peak vertical speed (m/s).
    pub peak_speed_vertical_mps: f64,
    /// Peak acceleration (m/s²).
    pub peak_accel_mps2: f64,
}

/// A planned show: per drone, its segments in time order, covering `[0, duration_s]`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Plan {
    /// `segments[d]`: drone `d`'s transitions and holds.
    pub segments: Vec<Vec<Quintic>>,
    /// One entry per formation.
    pub phases: Vec<Phase>,
    /// End of the show (s).
    pub duration_s: f64,
}

/// Why a plan could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// A phase's target count differs from the fleet.
    #[error("formation `{name}` has {targets} slots for {drones} drones")]
    CountMismatch {
        /// Formation name.
        name: String,
        /// Its number of slots.
        targets: usize,
        /// The fleet size.
        drones: usize,
    },
    /// A limit is not a positive finite number.
    #[error("limit `{0}` must be a positive finite number")]
    BadLimit(&'static str),
    /// The assignment failed.
    #[error("formation `{0}`: {1}")]
    Assign(String, crate::assign::AssignError),
    /// A duration is not a positive finite number.
    #[error("formation `{0}`: transition and hold must be finite, transition > 0, hold ≥ 0")]
    BadDuration(String),
}

/// One sampled state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Position (m, ENU).
    pub position: Vec3,
    /// Velocity (m/s, ENU).
    pub velocity: Vec3,
    /// Acceleration (m/s², ENU).
    pub acceleration: Vec3,
}

/// Plans every transition of the show.
pub fn plan(input: &PlanInput) -> Result<Plan, PlanError> {
    let l = input.limits;
    for (name, v) in [
        ("max_speed_horizontal", l.max_speed_horizontal_mps),
        ("max_speed_vertical", l.max_speed_vertical_mps),
        ("max_acceleration", l.max_accel_mps2),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(PlanError::BadLimit(name));
        }
    }
    let n = input.start.len();
    let mut pos = input.start.clone();
    let mut segments: Vec<Vec<Quintic>> = vec![Vec::new(); n];
    let mut phases = Vec::new();
    let mut t = 0.0;
    for ph in &input.phases {
        if ph.targets.len() != n {
            return Err(PlanError::CountMismatch {
                name: ph.name.clone(),
                targets: ph.targets.len(),
                drones: n,
            });
        }
        let a = Exact::default()
            .assign(&pos, &ph.targets)
            .map_err(|e| PlanError::Assign(ph.name.clone(), e))?;
        let slot_of_drone: Vec<usize> = a
            .slot_of_drone
            .iter()
            .map(|s| s.expect("equal counts fill every slot"))
            .collect();
        let goal: Vec<Vec3> = slot_of_drone.iter().map(|&s| ph.targets[s]).collect();
        let auto = (0..n)
            .map(|d| {
                min_duration(
                    goal[d] - pos[d],
                    l.max_speed_horizontal_mps,
                    l.max_speed_vertical_mps,
                    l.max_accel_mps2,
                )
            })
            .fold(0.0, f64::max);
        // Round `auto` up to a tenth of a second so timelines stay readable.
        let dur = match ph.transition_s {
            Some(s) => s,
            None => ((auto * 10.0).ceil() / 10.0).max(0.1),
        };
        if !(dur.is_finite() && dur > 0.0 && ph.hold_s.is_finite() && ph.hold_s >= 0.0) {
            return Err(PlanError::BadDuration(ph.name.clone()));
        }
        let (mut ph_h, mut ph_v, mut ph_a, mut cost, mut longest) =
            (0.0f64, 0.0f64, 0.0f64, 0.0, 0.0f64);
        for d in 0..n {
            let q = Quintic {
                t0: t,
                duration_s: dur,
                p0: pos[d],
                p1: goal[d],
            };
            let (h, v, a) = q.peaks();
            ph_h = ph_h.max(h);
            ph_v = ph_v.max(v);
            ph_a = ph_a.max(a);
            let dist = (goal[d] - pos[d]).norm();
            cost += dist * dist;
            longest = longest.max(dist);
            segments[d].push(q);
            if ph.hold_s > 0.0 {
                segments[d].push(Quintic {
                    t0: t + dur,
                    duration_s: ph.hold_s,
                    p0: goal[d],
                    p1: goal[d],
                });
            }
        }
        phases.push(Phase {
            name: ph.name.clone(),
            start_s: t,
            transition_s: dur,
            hold_s: ph.hold_s,
            slot_of_drone,
            objective: a.objective,
            assignment_optimal: a.certificate.optimal,
            cost_sum_sq_m2: cost,
            longest_flight_m: longest,
            peak_speed_horizontal_mps: ph_h,
            peak_speed_vertical_mps: ph_v,
            peak_accel_mps2: ph_a,
        });
        t += dur + ph.hold_s;
        pos = goal;
    }
    Ok(Plan {
        segments,
        phases,
        duration_s: t,
    })
}

impl Plan {
    /// Drone `d`'s state at time `t` (before the first segment: its start; after the last: its
    /// final position at rest).
    pub fn sample(&self, d: usize, t: f64) -> Sample {
        let segs = &self.segments[d];
        let i = segs
            .partition_point(|q| q.t1() < t)
            .min(segs.len().saturating_sub(1));
        let (position, velocity, acceleration) = segs[i].eval(t);
        Sample {
            position,
            velocity,
            acceleration,
        }
    }

    /// Sample times from 0 to the end at `rate_hz`, the end included.
    pub fn sample_times(&self, rate_hz: f64) -> Vec<f64> {
        let steps = (self.duration_s * rate_hz).round() as usize;
        let mut ts: Vec<f64> = (0..=steps)
            .map(|k| k as f64 / rate_hz)
            .filter(|&t| t < self.duration_s - 1e-9)
            .collect();
        ts.push(self.duration_s);
        ts
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> PlanLimits {
        PlanLimits {
            max_speed_horizontal_mps: 10.0,
            max_speed_vertical_mps: 2.0,
            max_accel_mps2: 4.0,
        }
    }

    #[test]
    fn auto_duration_meets_the_limits_and_holds_keep_position() {
        let start = vec![Vec3::zeros(), Vec3::new(5.0, 0.0, 0.0)];
        let targets = vec![Vec3::new(5.0, 0.0, 20.0), Vec3::new(0.0, 0.0, 20.0)];
        let p = plan(&PlanInput {
            start,
            phases: vec![PhaseInput {
                name: "up".into(),
                targets,
                transition_s: None,
                hold_s: 2.0,
            }],
            limits: limits(),
        })
        .unwrap();
        let ph = &p.phases[0];
        // Vertical speed binds: 1.875 · 20 / 2 = 18.75 s.
        assert!((ph.transition_s - 18.8).abs() < 1e-9, "{}", ph.transition_s);
        assert!(ph.peak_speed_vertical_mps <= 2.0);
        // Straight up is cheaper than crossing: drone 0 keeps its column.
        assert_eq!(ph.slot_of_drone, vec![1, 0]);
        let s = p.sample(0, p.duration_s - 1.0);
        assert_eq!(s.position, Vec3::new(0.0, 0.0, 20.0));
        assert_eq!(s.velocity, Vec3::zeros());
        assert_eq!(
            p.sample_times(10.0).len(),
            (p.duration_s * 10.0).round() as usize + 1
        );
    }

    #[test]
    fn mismatched_counts_are_errors() {
        let e = plan(&PlanInput {
            start: vec![Vec3::zeros()],
            phases: vec![PhaseInput {
                name: "x".into(),
                targets: vec![],
                transition_s: Some(1.0),
                hold_s: 0.0,
            }],
            limits: limits(),
        })
        .unwrap_err();
        assert!(matches!(e, PlanError::CountMismatch { .. }));
    }
}
