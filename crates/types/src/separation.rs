//! The separation each drone keeps around it: a sphere, or a downwash ellipsoid (a drone must
//! not fly close above another, so the vertical distance may be larger than the horizontal).
//!
//! One type from the show file to the viewer: planner, certificate, simulator (safety filter and
//! report), viewer and ROS 2 all measure a pair with [`Separation::clearance`], never with a
//! bare distance compared against one number.

use crate::Vec3;
use serde::{Deserialize, Serialize};

/// Minimum centre distances between two drones (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Separation {
    /// Minimum horizontal centre distance (m).
    pub horizontal_m: f64,
    /// Minimum vertical centre distance when directly above each other (m).
    pub vertical_m: f64,
}

impl Separation {
    /// A sphere of diameter `m`.
    pub fn sphere(m: f64) -> Self {
        Separation {
            horizontal_m: m,
            vertical_m: m,
        }
    }

    /// True when the vertical and horizontal distances are the same number.
    pub fn is_sphere(&self) -> bool {
        self.horizontal_m == self.vertical_m
    }

    /// `p` in the space where the ellipsoid is the unit sphere.
    pub fn scale(&self, p: &Vec3) -> Vec3 {
        Vec3::new(
            p.x / self.horizontal_m,
            p.y / self.horizontal_m,
            p.z / self.vertical_m,
        )
    }

    /// The clearance of two drones `d` apart (centre to centre): ≥ 1 is safe, 1 is on the
    /// ellipsoid.
    pub fn clearance(&self, d: &Vec3) -> f64 {
        self.scale(d).norm()
    }

    /// True when two drones `d` apart keep the separation.
    pub fn kept(&self, d: &Vec3) -> bool {
        self.clearance(d) >= 1.0
    }

    /// The ratio that maps the vertical axis onto the horizontal one (`horizontal / vertical`):
    /// a position with `z` multiplied by it is measured against a sphere of `horizontal_m`.
    pub fn vertical_scale(&self) -> f64 {
        self.horizontal_m / self.vertical_m
    }

    /// The distance to keep along `d` (centre to centre): the ellipsoid's radius in the
    /// direction of `d` (`horizontal_m` exactly for a sphere; the larger distance when `d` is
    /// zero and no direction is known).
    pub fn along(&self, d: &Vec3) -> f64 {
        if self.is_sphere() {
            return self.horizontal_m;
        }
        let c = self.clearance(d);
        if c > 0.0 { d.norm() / c } else { self.max_m() }
    }

    /// Both distances times `k`.
    pub fn scaled_by(&self, k: f64) -> Separation {
        Separation {
            horizontal_m: self.horizontal_m * k,
            vertical_m: self.vertical_m * k,
        }
    }

    /// The largest of the two distances: no pair farther apart than this can be too close.
    pub fn max_m(&self) -> f64 {
        self.horizontal_m.max(self.vertical_m)
    }
}

/// The pair of points with the smallest clearance in a separation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosestByClearance {
    /// The smaller index of the pair.
    pub a: usize,
    /// The larger index.
    pub b: usize,
    /// Their centre distance (m).
    pub distance_m: f64,
    /// Their clearance (≥ 1 keeps the separation).
    pub clearance: f64,
}

impl Separation {
    /// The pair of `points` with the smallest clearance, exactly (the spatial grid's closest
    /// pair with heights scaled by `horizontal / vertical`, where the ellipsoid is a sphere);
    /// `None` with fewer than two points. For a sphere the distance is the closest pair's own.
    pub fn closest_pair(&self, points: &[Vec3]) -> Option<ClosestByClearance> {
        if self.is_sphere() {
            let c = crate::spatial::closest_pair(points)?;
            return Some(ClosestByClearance {
                a: c.a,
                b: c.b,
                distance_m: c.distance_m,
                clearance: c.distance_m / self.horizontal_m,
            });
        }
        let k = self.vertical_scale();
        let scaled: Vec<Vec3> = points
            .iter()
            .map(|p| Vec3::new(p.x, p.y, p.z * k))
            .collect();
        let c = crate::spatial::closest_pair(&scaled)?;
        let d = points[c.a] - points[c.b];
        Some(ClosestByClearance {
            a: c.a,
            b: c.b,
            distance_m: d.norm(),
            clearance: self.clearance(&d),
        })
    }
}

/// `1.5 m`, or `1.5 m horizontal, 3 m vertical` for a downwash ellipsoid.
impl std::fmt::Display for Separation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.is_sphere() {
            write!(f, "{} m", self.horizontal_m)
        } else {
            write!(
                f,
                "{} m horizontal, {} m vertical",
                self.horizontal_m, self.vertical_m
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pair_above_another_is_measured_against_the_vertical_distance() {
        let s = Separation {
            horizontal_m: 1.5,
            vertical_m: 3.0,
        };
        assert!(s.kept(&Vec3::new(1.6, 0.0, 0.0)));
        assert!(
            !s.kept(&Vec3::new(0.0, 0.0, 2.0)),
            "2 m above is inside 3 m of downwash"
        );
        assert!(s.kept(&Vec3::new(0.0, 0.0, 3.0)));
        assert!((s.clearance(&Vec3::new(0.0, 0.0, 1.5)) - 0.5).abs() < 1e-12);
        assert!(Separation::sphere(2.0).is_sphere() && !s.is_sphere());
        assert_eq!(s.max_m(), 3.0);
        assert!((s.along(&Vec3::new(0.0, 0.0, -7.0)) - 3.0).abs() < 1e-12);
        assert!((s.along(&Vec3::new(0.0, 4.0, 0.0)) - 1.5).abs() < 1e-12);
        let diagonal = Vec3::new(1.0, 0.0, 1.0);
        assert!(
            (s.clearance(&(diagonal * (s.along(&diagonal) / diagonal.norm()))) - 1.0).abs() < 1e-12
        );
        assert_eq!(s.to_string(), "1.5 m horizontal, 3 m vertical");
        // Side by side 2 m, stacked 2.5 m: the stacked pair is the one inside the ellipsoid.
        let pts = [
            Vec3::new(0.0, 0.0, 10.0),
            Vec3::new(2.0, 0.0, 10.0),
            Vec3::new(0.0, 0.0, 12.5),
        ];
        let c = s.closest_pair(&pts).unwrap();
        assert_eq!((c.a, c.b), (0, 2));
        assert!((c.distance_m - 2.5).abs() < 1e-12 && (c.clearance - 2.5 / 3.0).abs() < 1e-12);
        let c = Separation::sphere(1.5).closest_pair(&pts).unwrap();
        assert_eq!((c.a, c.b, c.distance_m), (0, 1, 2.0));
        assert!(s.closest_pair(&pts[..1]).is_none());
        assert_eq!(Separation::sphere(2.0).to_string(), "2 m");
        assert_eq!(
            Separation::sphere(2.0).along(&Vec3::new(0.0, 0.0, 1.0)),
            2.0
        );
    }
}
