//! Leader–follower: each follower keeps an offset expressed in the leader's frame (x forward,
//! y left, z up), so the formation turns with the leader's heading.
//!
//! The seed's offsets: `line` puts follower `i` at `(−2i, 0, 0)`; `triangle` fills rows behind
//! the leader, row `r` holding `r + 1` followers at `(−2r, 2c − r, 0)`. When the leader is lost
//! the follower nearest to the leader's slot (smallest offset, then lowest id) is promoted and
//! every offset is re-based on it, so the formation keeps its shape around the new leader.

use super::rotate_z;
use crate::Reference;
use aeroswarm_types::Vec3;

/// Offsets of the seed's patterns (m, leader frame) for `followers` followers.
pub fn offsets(kind: &str, followers: usize, spacing: f64) -> Option<Vec<Vec3>> {
    let s = spacing / 2.0;
    match kind {
        "line" => Some(
            (1..=followers)
                .map(|i| Vec3::new(-2.0 * s * i as f64, 0.0, 0.0))
                .collect(),
        ),
        "triangle" => {
            let (mut row, mut col) = (1usize, 0usize);
            let mut out = Vec::with_capacity(followers);
            for _ in 0..followers {
                out.push(Vec3::new(
                    -2.0 * s * row as f64,
                    s * (2.0 * col as f64 - row as f64),
                    0.0,
                ));
                col += 1;
                if col > row {
                    row += 1;
                    col = 0;
                }
            }
            Some(out)
        }
        _ => None,
    }
}

/// The leader's state as a follower received it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeaderState {
    /// Position (m).
    pub position: Vec3,
    /// Velocity (m/s).
    pub velocity: Vec3,
    /// Heading (rad, ENU: 0 = east, counter-clockwise).
    pub yaw: f64,
    /// Turn rate (rad/s).
    pub yaw_rate: f64,
}

/// A leader–follower formation over drone ids.
#[derive(Debug, Clone, PartialEq)]
pub struct LeaderFollower {
    /// The leader's id.
    pub leader: usize,
    /// `(id, offset)` of every follower.
    pub followers: Vec<(usize, Vec3)>,
}

impl LeaderFollower {
    /// A formation led by `leader` with `followers[k]` at `offsets[k]`.
    pub fn new(leader: usize, followers: &[usize], offsets: &[Vec3]) -> Self {
        LeaderFollower {
            leader,
            followers: followers
                .iter()
                .copied()
                .zip(offsets.iter().copied())
                .collect(),
        }
    }

    /// Where follower `id` should be: `p_L + R(ψ) o` with velocity `v_L + ω ẑ × R(ψ) o`.
    pub fn reference(&self, id: usize, leader: &LeaderState) -> Option<Reference> {
        let (_, o) = self.followers.iter().find(|(f, _)| *f == id)?;
        let r = rotate_z(*o, leader.yaw);
        let omega = Vec3::new(0.0, 0.0, leader.yaw_rate);
        Some(Reference {
            position: leader.position + r,
            velocity: leader.velocity + omega.cross(&r),
            acceleration: -r * leader.yaw_rate * leader.yaw_rate,
        })
    }

    /// The leader is lost: promotes the follower with the smallest offset (lowest id on ties)
    /// and re-bases the other offsets on it. Returns the new leader, `None` when nobody is left.
    pub fn promote(&mut self) -> Option<usize> {
        let k = (0..self.followers.len()).min_by(|&a, &b| {
            let (ia, oa) = self.followers[a];
            let (ib, ob) = self.followers[b];
            oa.norm().total_cmp(&ob.norm()).then(ia.cmp(&ib))
        })?;
        let (new, base) = self.followers.remove(k);
        for (_, o) in &mut self.followers {
            *o -= base;
        }
        self.leader = new;
        Some(new)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_seeds_offsets() {
        let l = offsets("line", 3, 2.0).unwrap();
        assert_eq!(
            l,
            vec![
                Vec3::new(-2.0, 0.0, 0.0),
                Vec3::new(-4.0, 0.0, 0.0),
                Vec3::new(-6.0, 0.0, 0.0)
            ]
        );
        let t = offsets("triangle", 5, 2.0).unwrap();
        assert_eq!(t[0], Vec3::new(-2.0, -1.0, 0.0));
        assert_eq!(t[1], Vec3::new(-2.0, 1.0, 0.0));
        assert_eq!(t[2], Vec3::new(-4.0, -2.0, 0.0));
        assert_eq!(t[4], Vec3::new(-4.0, 2.0, 0.0));
        assert!(offsets("blob", 3, 2.0).is_none());
    }

    #[test]
    fn offsets_turn_with_the_leader_and_promotion_keeps_the_shape() {
        let offs = offsets("triangle", 5, 2.0).unwrap();
        let mut lf = LeaderFollower::new(0, &[1, 2, 3, 4, 5], &offs);
        let leader = LeaderState {
            position: Vec3::new(10.0, 0.0, 5.0),
            velocity: Vec3::new(0.0, 2.0, 0.0),
            yaw: std::f64::consts::FRAC_PI_2, // heading north
            yaw_rate: 0.0,
        };
        // Behind a north-facing leader is south.
        let r = lf.reference(1, &leader).unwrap();
        assert!(
            (r.position - Vec3::new(11.0, -2.0, 5.0)).norm() < 1e-12,
            "{:?}",
            r.position
        );
        assert_eq!(r.velocity, leader.velocity);
        let before: Vec<Vec3> = [2, 3, 4, 5]
            .iter()
            .map(|&i| lf.reference(i, &leader).unwrap().position)
            .collect();
        // Leader lost: follower 1 (smallest offset, lowest id) leads from where it stood.
        assert_eq!(lf.promote(), Some(1));
        let new_leader = LeaderState {
            position: r.position,
            ..leader
        };
        let after: Vec<Vec3> = [2, 3, 4, 5]
            .iter()
            .map(|&i| lf.reference(i, &new_leader).unwrap().position)
            .collect();
        for (a, b) in before.iter().zip(&after) {
            assert!((a - b).norm() < 1e-12, "the others keep their places");
        }
        assert!(lf.reference(1, &new_leader).is_none());
    }
}
