//! Moving holds: a formation that turns about an axis and drifts while it holds, as one rigid
//! body, so it keeps the spacing it arrived with.
//!
//! Every drone flies one [`Quintic`] with the same [`Turn`] and translation: the same
//! rest-to-rest blend, so the formation starts and ends the motion at rest and the next
//! transition joins without a jump (the motion's average rate is the one asked for; it peaks at
//! 15/8 of it at the middle). The certificate checks these segments like any other (rigid
//! motion keeps every distance of a spherical separation; about a tilted axis a downwash
//! ellipsoid's clearance changes and is measured).

use crate::quintic::{Quintic, Turn, turn_peaks};
use crate::timeline::PlanLimits;
use aeroswarm_types::Vec3;
use aeroswarm_types::limits::{MAX_COORDINATE_M, MAX_TURN_RAD, MIN_SEGMENT_S};
use serde::{Deserialize, Serialize};

/// A formation's rigid motion over the first `duration_s` of its hold.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Motion {
    /// A point of the rotation's axis (m, ENU).
    pub centre: Vec3,
    /// The axis' direction (unit; right-handed).
    pub axis: Vec3,
    /// The angle turned (rad; 0 for a translation alone).
    pub angle_rad: f64,
    /// How far the formation moves (m, ENU).
    pub translate_m: Vec3,
    /// How long the motion takes (s), from the arrival.
    pub duration_s: f64,
}

impl Motion {
    /// Why the motion cannot be flown, if it cannot: every number finite, a unit axis, the
    /// angle within ±[`MAX_TURN_RAD`], the move within the coordinate limit, and a duration
    /// of at least [`MIN_SEGMENT_S`].
    pub fn check(&self) -> Result<(), String> {
        let nums = [self.angle_rad, self.duration_s]
            .into_iter()
            .chain(self.centre.iter().copied())
            .chain(self.axis.iter().copied())
            .chain(self.translate_m.iter().copied());
        if nums.into_iter().any(|v| !v.is_finite()) {
            return Err("has a number that is not finite".into());
        }
        if (self.axis.norm() - 1.0).abs() > 1e-9 {
            return Err(format!(
                "the axis must be a unit vector, |axis| = {}",
                self.axis.norm()
            ));
        }
        if self.angle_rad.abs() > MAX_TURN_RAD {
            return Err(format!(
                "turns {:.1}°, beyond the limit of {:.0}° (MAX_TURN_RAD)",
                self.angle_rad.to_degrees(),
                MAX_TURN_RAD.to_degrees()
            ));
        }
        if self.centre.abs().max() > MAX_COORDINATE_M
            || self.translate_m.abs().max() > MAX_COORDINATE_M
        {
            return Err(format!("a coordinate is beyond ±{MAX_COORDINATE_M} m"));
        }
        if self.duration_s < MIN_SEGMENT_S {
            return Err(format!(
                "lasts {} s, under {MIN_SEGMENT_S} s",
                self.duration_s
            ));
        }
        Ok(())
    }

    /// The rotation, when the motion turns.
    pub fn turn(&self) -> Option<Turn> {
        (self.angle_rad != 0.0).then_some(Turn {
            centre: self.centre,
            axis: self.axis,
            angle_rad: self.angle_rad,
        })
    }

    /// Where the motion takes a point of the formation.
    pub fn end(&self, p: Vec3) -> Vec3 {
        let rot = nalgebra::Rotation3::from_scaled_axis(self.axis * self.angle_rad);
        self.centre + rot * (p - self.centre) + self.translate_m
    }

    /// The segment a drone at `p` flies, from `t0`.
    pub fn segment(&self, t0: f64, p: Vec3) -> Quintic {
        Quintic {
            t0,
            duration_s: self.duration_s,
            p0: p,
            p1: self.end(p),
            turn: self.turn(),
        }
    }

    /// The shortest duration in which the formation `points` can make this motion within
    /// `limits` (s): the segments' peak bounds scale as `1/T` (speeds) and `1/T²` (acceleration).
    pub fn shortest_s(&self, points: &[Vec3], limits: &PlanLimits) -> f64 {
        self.shortest_each(points, |_| *limits)
    }

    /// [`Motion::shortest_s`] with each point's own limits (`limits(k)` for point `k`: the
    /// slowest type that may take it, in a mixed fleet).
    pub fn shortest_each(&self, points: &[Vec3], limits: impl Fn(usize) -> PlanLimits) -> f64 {
        let unit = Motion {
            duration_s: 1.0,
            ..*self
        };
        points
            .iter()
            .enumerate()
            .map(|(k, &p)| {
                let limits = limits(k);
                let q = unit.segment(0.0, p);
                let (h, z, a) = match q.arc() {
                    Some(arc) => turn_peaks(&arc, 1.0),
                    None => q.peaks(),
                };
                (h / limits.max_speed_horizontal_mps)
                    .max(z / limits.max_speed_vertical_mps)
                    .max((a / limits.max_accel_mps2).sqrt())
            })
            .fold(0.0, f64::max)
    }

    /// Whether every point keeps its height: a turn about the vertical (or none) and no
    /// vertical drift (so a ground robot can drive it).
    pub fn keeps_level(&self) -> bool {
        (self.angle_rad == 0.0
            || (self.axis.x == 0.0 && self.axis.y == 0.0 && self.axis.z.abs() == 1.0))
            && self.translate_m.z == 0.0
    }

    /// How far the motion turns the formation about the vertical (rad), which headings that
    /// follow the formation turn with; 0 about any other axis.
    pub fn yaw_turn(&self) -> f64 {
        if self.axis.xy().norm() <= 1e-9 {
            self.angle_rad * self.axis.z.signum()
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn spin(angle: f64, duration_s: f64) -> Motion {
        Motion {
            centre: Vec3::new(0.0, 0.0, 20.0),
            axis: Vec3::z(),
            angle_rad: angle,
            translate_m: Vec3::zeros(),
            duration_s,
        }
    }

    #[test]
    fn a_half_turn_swaps_opposite_points_and_its_shortest_duration_meets_the_limits() {
        let m = spin(PI, 10.0);
        assert!((m.end(Vec3::new(5.0, 0.0, 20.0)) - Vec3::new(-5.0, 0.0, 20.0)).norm() < 1e-12);
        let limits = PlanLimits {
            max_speed_horizontal_mps: 3.0,
            max_speed_vertical_mps: 1.0,
            max_accel_mps2: 100.0,
        };
        let pts = [Vec3::new(5.0, 0.0, 20.0), Vec3::new(0.0, 2.0, 20.0)];
        // Speed-bound: 15/8 · π · 5 m / 3 m/s.
        let t = m.shortest_s(&pts, &limits);
        assert!((t - 15.0 / 8.0 * PI * 5.0 / 3.0).abs() < 1e-9, "{t}");
        let q = Motion { duration_s: t, ..m }.segment(0.0, pts[0]);
        let (h, z, _) = q.peaks();
        assert!(h <= 3.0 + 1e-9 && z == 0.0);
        assert_eq!(m.yaw_turn(), PI);
        assert_eq!(
            Motion {
                axis: Vec3::x(),
                ..m
            }
            .yaw_turn(),
            0.0
        );
    }

    #[test]
    fn bad_motions_are_refused_with_what_is_wrong() {
        let m = spin(1.0, 5.0);
        assert!(m.check().is_ok());
        for (bad, says) in [
            (
                Motion {
                    axis: Vec3::new(0.0, 0.0, 2.0),
                    ..m
                },
                "unit",
            ),
            (
                Motion {
                    angle_rad: f64::NAN,
                    ..m
                },
                "finite",
            ),
            (
                Motion {
                    angle_rad: 1e4,
                    ..m
                },
                "MAX_TURN_RAD",
            ),
            (
                Motion {
                    duration_s: 0.0,
                    ..m
                },
                "lasts",
            ),
            (
                Motion {
                    translate_m: Vec3::new(2e5, 0.0, 0.0),
                    ..m
                },
                "coordinate",
            ),
        ] {
            let e = bad.check().unwrap_err();
            assert!(e.contains(says), "{e}");
        }
    }
}
