//! Behaviour-based formation: the seed's cohesion, separation and alignment plus formation
//! keeping, each weighted, over the neighbours a drone senses within its radius.
//!
//! Fixed from the seed: separation pushes with `(d_min − ‖Δp‖)/‖Δp‖` (bounded, zero at `d_min`)
//! instead of `1/‖Δp‖²`, which explodes as drones touch; the weights are per behaviour in the
//! parameters rather than buried constants; a velocity damping term keeps the sum stable.

use aeroswarm_types::Vec3;

/// Behaviour weights (SI).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Weights {
    /// Towards the neighbours' centroid (1/s²).
    pub cohesion: f64,
    /// Away from neighbours closer than `min_distance` (m/s² per unit overlap).
    pub separation: f64,
    /// Towards the neighbours' mean velocity (1/s).
    pub alignment: f64,
    /// Towards the drone's formation slot (1/s²).
    pub formation: f64,
    /// Velocity damping (1/s).
    pub damping: f64,
    /// Distance below which separation acts (m).
    pub min_distance: f64,
    /// Acceleration limit (m/s²).
    pub a_max: f64,
}

impl Default for Weights {
    fn default() -> Self {
        Weights {
            cohesion: 0.05,
            separation: 12.0,
            alignment: 0.5,
            formation: 1.0,
            damping: 1.6,
            min_distance: 2.5,
            a_max: 5.0,
        }
    }
}

/// A neighbour's state as sensed or received.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Seen {
    /// Position (m).
    pub position: Vec3,
    /// Velocity (m/s).
    pub velocity: Vec3,
}

/// The behaviour-based acceleration of a drone at `(p, v)` with slot `slot` (none: flocking
/// only) and neighbours `nb`.
pub fn acceleration(w: &Weights, p: Vec3, v: Vec3, slot: Option<Vec3>, nb: &[Seen]) -> Vec3 {
    let mut a = -v * w.damping;
    if !nb.is_empty() {
        let k = nb.len() as f64;
        let centroid = nb.iter().fold(Vec3::zeros(), |s, n| s + n.position) / k;
        let mean_v = nb.iter().fold(Vec3::zeros(), |s, n| s + n.velocity) / k;
        a += (centroid - p) * w.cohesion + (mean_v - v) * w.alignment;
        for n in nb {
            let d = p - n.position;
            let dist = d.norm();
            if dist < w.min_distance && dist > 1e-9 {
                a += d * (w.separation * (w.min_distance - dist) / dist);
            }
        }
    }
    if let Some(s) = slot {
        a += (s - p) * w.formation;
    }
    crate::clamp_norm(a, w.a_max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use aeroswarm_types::spatial::{Grid, min_spacing};

    #[test]
    fn a_cloud_settles_into_its_slots_without_touching() {
        let n = 49;
        let slots: Vec<Vec3> = (0..n)
            .map(|i| Vec3::new((i % 7) as f64 * 3.0, (i / 7) as f64 * 3.0, 20.0))
            .collect();
        // Start in a tight, shuffled cloud (1.2 m apart, slots far away and permuted).
        let mut p: Vec<Vec3> = (0..n)
            .map(|i| {
                let j = (i * 17) % n;
                Vec3::new(
                    (j % 7) as f64 * 1.2 - 20.0,
                    (j / 7) as f64 * 1.2,
                    15.0 + (i % 3) as f64 * 1.2,
                )
            })
            .collect();
        let mut v = vec![Vec3::zeros(); n];
        let w = Weights::default();
        let (dt, radius) = (0.02, 6.0);
        let mut closest = f64::INFINITY;
        for _ in 0..6000 {
            let grid = Grid::build(&p, radius);
            let acc: Vec<Vec3> = (0..n)
                .map(|i| {
                    let mut nb = Vec::new();
                    grid.for_each_candidate(&p[i], radius, |j| {
                        if j != i && (p[j] - p[i]).norm() <= radius {
                            nb.push(Seen {
                                position: p[j],
                                velocity: v[j],
                            });
                        }
                    });
                    acceleration(&w, p[i], v[i], Some(slots[i]), &nb)
                })
                .collect();
            for i in 0..n {
                v[i] += acc[i] * dt;
                p[i] += v[i] * dt;
            }
            closest = closest.min(min_spacing(&p));
        }
        let worst = (0..n).map(|i| (p[i] - slots[i]).norm()).fold(0.0, f64::max);
        assert!(worst < 0.3, "slot error {worst}");
        assert!(closest > 0.8, "closest approach {closest}");
    }
}
