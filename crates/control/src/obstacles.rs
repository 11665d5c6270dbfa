//! Static obstacles ([`Obstacle`], from the types crate: balls, boxes, cylinders, prisms): the
//! seed's potential field, and the nearest surface point the safety filter keeps a margin from.
//!
//! The seed measures from the obstacle's centre, so a large obstacle's field starts inside it;
//! here every distance is to the surface, and the field `F (1 − d/ρ)²` (with `d` the clearance
//! and `ρ` the influence range, the seed's 3 m) pushes along the surface normal.

use aeroswarm_types::Vec3;

pub use aeroswarm_types::obstacles::Obstacle;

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
