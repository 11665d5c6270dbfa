//! Static obstacles (spheres and axis-aligned boxes): the seed's potential field, and the
//! nearest surface point the safety filter keeps a margin from.
//!
//! The seed measures from the obstacle's centre, so a large obstacle's field starts inside it;
//! here every distance is to the surface, and the field `F (1 − d/ρ)²` (with `d` the clearance
//! and `ρ` the influence range, the seed's 3 m) pushes along the surface normal.

use aeroswarm_types::Vec3;

/// An obstacle (m, ENU).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Obstacle {
    /// A ball.
    Sphere {
        /// Centre.
        centre: [f64; 3],
        /// Radius (> 0).
        radius: f64,
    },
    /// An axis-aligned box.
    Box {
        /// Lower corner.
        min: [f64; 3],
        /// Upper corner.
        max: [f64; 3],
    },
}

fn v3(a: [f64; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

impl Obstacle {
    /// The nearest point of the surface to `p`, and the signed clearance (negative inside).
    pub fn nearest(&self, p: Vec3) -> (Vec3, f64) {
        match *self {
            Obstacle::Sphere { centre, radius } => {
                let c = v3(centre);
                let d = p - c;
                let n = d.norm();
                let dir = if n > 1e-12 {
                    d / n
                } else {
                    Vec3::new(0.0, 0.0, 1.0)
                };
                (c + dir * radius, n - radius)
            }
            Obstacle::Box { min, max } => {
                let (lo, hi) = (v3(min), v3(max));
                let q = Vec3::new(
                    p.x.clamp(lo.x, hi.x),
                    p.y.clamp(lo.y, hi.y),
                    p.z.clamp(lo.z, hi.z),
                );
                if q != p {
                    (q, (p - q).norm())
                } else {
                    // Inside: the nearest face.
                    let mut best = (q, f64::INFINITY);
                    for ax in 0..3 {
                        for (face, depth) in [(lo[ax], p[ax] - lo[ax]), (hi[ax], hi[ax] - p[ax])] {
                            if depth < best.1 {
                                let mut f = p;
                                f[ax] = face;
                                best = (f, depth);
                            }
                        }
                    }
                    (best.0, -best.1)
                }
            }
        }
    }

    /// Checks the shape; the message names the field.
    pub fn check(&self) -> Result<(), String> {
        match *self {
            Obstacle::Sphere { centre, radius } => {
                if !(centre.iter().all(|v| v.is_finite()) && radius.is_finite() && radius > 0.0) {
                    return Err("a sphere needs a finite centre and radius > 0".into());
                }
            }
            Obstacle::Box { min, max } => {
                if !(0..3).all(|i| min[i].is_finite() && max[i].is_finite() && min[i] < max[i]) {
                    return Err("a box needs finite corners with min < max on every axis".into());
                }
            }
        }
        Ok(())
    }
}

/// The seed's repulsive field at `p`: `F (1 − d/ρ)²` along the outward normal for each
/// obstacle whose clearance `d` is below `ρ` (full strength when inside).
pub fn repulsion(obstacles: &[Obstacle], p: Vec3, influence_m: f64, max_force: f64) -> Vec3 {
    let mut f = Vec3::zeros();
    for o in obstacles {
        let (q, d) = o.nearest(p);
        if d >= influence_m {
            continue;
        }
        let away = p - q;
        let n = away.norm();
        let dir = if d < 0.0 {
            if n > 1e-12 {
                -away / n
            } else {
                Vec3::new(0.0, 0.0, 1.0)
            }
        } else if n > 1e-12 {
            away / n
        } else {
            continue;
        };
        let k = (1.0 - d.max(0.0) / influence_m).powi(2);
        f += dir * (max_force * k);
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_points_and_clearances() {
        let s = Obstacle::Sphere {
            centre: [0.0, 0.0, 10.0],
            radius: 2.0,
        };
        let (q, d) = s.nearest(Vec3::new(5.0, 0.0, 10.0));
        assert!((q - Vec3::new(2.0, 0.0, 10.0)).norm() < 1e-12 && (d - 3.0).abs() < 1e-12);
        let b = Obstacle::Box {
            min: [0.0, 0.0, 0.0],
            max: [2.0, 4.0, 6.0],
        };
        let (q, d) = b.nearest(Vec3::new(3.0, 1.0, 1.0));
        assert_eq!((q, d), (Vec3::new(2.0, 1.0, 1.0), 1.0));
        let (q, d) = b.nearest(Vec3::new(1.8, 2.0, 3.0));
        assert!((q - Vec3::new(2.0, 2.0, 3.0)).norm() < 1e-12 && (d + 0.2).abs() < 1e-12);
        assert!(
            b.check().is_ok()
                && Obstacle::Box {
                    min: [0.0; 3],
                    max: [0.0, 1.0, 1.0]
                }
                .check()
                .is_err()
        );
    }

    #[test]
    fn the_field_pushes_out_and_fades_with_clearance() {
        let s = [Obstacle::Sphere {
            centre: [0.0, 0.0, 0.0],
            radius: 5.0,
        }];
        let near = repulsion(&s, Vec3::new(6.0, 0.0, 0.0), 3.0, 5.0);
        let far = repulsion(&s, Vec3::new(7.5, 0.0, 0.0), 3.0, 5.0);
        assert!(near.x > far.x && far.x > 0.0 && near.y == 0.0);
        assert_eq!(
            repulsion(&s, Vec3::new(9.0, 0.0, 0.0), 3.0, 5.0),
            Vec3::zeros()
        );
        // The seed measured from the centre: a drone 1 m off a 5 m sphere felt nothing.
        assert!((near.x - 5.0 * (1.0f64 - 1.0 / 3.0).powi(2)).abs() < 1e-12);
    }
}
