//! Detours around no-fly volumes. A transition whose straight legs come within the clearance
//! of a volume is flown shifted: the whole fleet moves rigidly over (or under, or to either
//! side of) the volumes in its way, flies the transition there, and moves back.
//!
//! Why rigid: every drone moves by the same vector over the same time, so every pair keeps its
//! offset through the shifting legs — the formations' own spacing carries the separation — and
//! the transition itself is the same one moved, so its assignment's potentials still prove it
//! (squared distances do not change under a translation). The shift is the smallest that takes
//! the box around the transition's paths (straight lines stay in the box of their ends) out of
//! every nearby volume's box, inflated by the clearance, along one direction; each candidate
//! stays within the repair bounds, and the planner certifies it like any leg before it is
//! taken. The shifting legs themselves are not cleared by construction (a drone under an
//! overhang cannot rise): the certificate decides.

use crate::envelope::Envelope;
use crate::quintic::min_duration;
use crate::timeline::{Leg, PlanLimits};
use aeroswarm_types::{Aabb, Vec3};

/// The gap kept beyond the clearance, so that rounding cannot put a path on its edge (m).
const MARGIN_M: f64 = 0.05;

/// A detour: the fleet's shift, and the legs flown (shift, the transition moved, back).
pub(crate) struct Detour {
    /// The shift (m, ENU).
    pub shift: Vec3,
    /// The legs, in order.
    pub legs: Vec<Leg>,
    /// How long the shifting legs take together (s).
    pub added_s: f64,
}

/// The box around every end of `legs`.
fn swept(legs: &[Leg]) -> Option<Aabb> {
    Aabb::from_points(
        &legs
            .iter()
            .flat_map(|l| l.from.iter().chain(&l.to).copied())
            .collect::<Vec<_>>(),
    )
}

fn inflate(b: &Aabb, by: f64) -> Aabb {
    Aabb {
        min: b.min - Vec3::repeat(by),
        max: b.max + Vec3::repeat(by),
    }
}

fn overlaps(a: &Aabb, b: &Aabb) -> bool {
    (0..3).all(|k| a.min[k] <= b.max[k] && b.min[k] <= a.max[k])
}

/// The corners' extent of `b` along the unit vector `u`.
fn along(b: &Aabb, u: Vec3) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for k in 0..8 {
        let c = Vec3::new(
            if k & 1 == 0 { b.min.x } else { b.max.x },
            if k & 2 == 0 { b.min.y } else { b.max.y },
            if k & 4 == 0 { b.min.z } else { b.max.z },
        );
        let s = c.dot(&u);
        lo = lo.min(s);
        hi = hi.max(s);
    }
    (lo, hi)
}

/// Rounds of [`past`] before a direction is given up (each takes in more volumes).
const MAX_ROUNDS: usize = 8;

/// The shift along the unit vector `u` that takes `sweep` past the `blocked` box (its low side
/// along `u` beyond the box's high side) and past every volume box of `boxes` the moved sweep
/// then comes near, and the moved sweep; `None` when no such shift is found in
/// [`MAX_ROUNDS`].
fn past(sweep: &Aabb, mut blocked: Aabb, boxes: &[Aabb], u: Vec3) -> Option<(Vec3, Aabb)> {
    let (sweep_lo, _) = along(sweep, u);
    for _ in 0..MAX_ROUNDS {
        let by = along(&blocked, u).1 - sweep_lo;
        if !(by.is_finite() && by > 0.0) {
            return None;
        }
        let shift = u * by;
        let moved = Aabb {
            min: sweep.min + shift,
            max: sweep.max + shift,
        };
        // A volume the moved sweep comes near that the blocked box does not hold yet: taken in.
        let inside =
            |b: &Aabb| (0..3).all(|k| blocked.min[k] <= b.min[k] && b.max[k] <= blocked.max[k]);
        match boxes.iter().find(|b| overlaps(b, &moved) && !inside(b)) {
            None => return Some((shift, moved)),
            Some(b) => {
                blocked = Aabb {
                    min: blocked.min.inf(&b.min),
                    max: blocked.max.sup(&b.max),
                }
            }
        }
    }
    None
}

/// The detours of `legs` (a transition from the fleet's position to its goal) around the
/// no-fly volumes of `env` near them, fastest first; none when no volume is near or none fits
/// `bounds`.
pub(crate) fn candidates(
    legs: &[Leg],
    env: &Envelope,
    bounds: Option<&Aabb>,
    limits: &PlanLimits,
) -> Vec<Detour> {
    let (Some(nf), Some(sweep), Some(first), Some(last)) =
        (&env.no_fly, swept(legs), legs.first(), legs.last())
    else {
        return Vec::new();
    };
    let reach = nf.clearance_m + MARGIN_M;
    let boxes: Vec<Aabb> = nf
        .volumes
        .iter()
        .map(|v| inflate(&v.bounds(), reach))
        .collect();
    let union = |a: Aabb, b: &Aabb| Aabb {
        min: a.min.inf(&b.min),
        max: a.max.sup(&b.max),
    };
    let Some(near) = boxes
        .iter()
        .filter(|b| overlaps(b, &sweep))
        .fold(None, |acc: Option<Aabb>, b| {
            Some(acc.map_or(*b, |a| union(a, b)))
        })
    else {
        return Vec::new();
    };
    // Directions: up, down, and both sides across the way the fleet travels.
    let centre = |ps: &[Vec3]| ps.iter().fold(Vec3::zeros(), |a, p| a + p) / ps.len().max(1) as f64;
    let way = centre(&last.to) - centre(&first.from);
    let across = if way.xy().norm() > 1e-9 {
        Vec3::new(-way.y, way.x, 0.0).normalize()
    } else {
        Vec3::x()
    };
    let mut out = Vec::new();
    for u in [Vec3::z(), -Vec3::z(), across, -across] {
        let Some((shift, moved)) = past(&sweep, near, &boxes, u) else {
            continue;
        };
        if bounds.is_some_and(|b| !(b.contains(&moved.min) && b.contains(&moved.max))) {
            continue;
        }
        // Under a volume only above a known ground (without a floor, a geofence or a ground
        // level nothing says where the earth is).
        let floor = bounds
            .map(|b| b.min.z)
            .into_iter()
            .chain(env.ground_z_m)
            .reduce(f64::max);
        if shift.z < 0.0 && floor.is_none_or(|f| moved.min.z < f) {
            continue;
        }
        let step = min_duration(
            shift,
            limits.max_speed_horizontal_mps,
            limits.max_speed_vertical_mps,
            limits.max_accel_mps2,
        )
        .max(aeroswarm_types::limits::MIN_SEGMENT_S);
        let shifted = |ps: &[Vec3]| ps.iter().map(|p| p + shift).collect::<Vec<_>>();
        let mut detour = vec![Leg {
            from: first.from.clone(),
            to: shifted(&first.from),
            duration_s: step,
        }];
        detour.extend(legs.iter().map(|l| Leg {
            from: shifted(&l.from),
            to: shifted(&l.to),
            duration_s: l.duration_s,
        }));
        detour.push(Leg {
            from: shifted(&last.to),
            to: last.to.clone(),
            duration_s: step,
        });
        out.push(Detour {
            shift,
            legs: detour,
            added_s: 2.0 * step,
        });
    }
    out.sort_by(|a, b| a.added_s.total_cmp(&b.added_s));
    out
}

#[cfg(test)]
mod tests {
    use crate::envelope::{Envelope, NoFly};
    use crate::timeline::{PhaseInput, PlanInput, PlanLimits, plan};
    use crate::{Objective, Repair, Separation, certify};
    use aeroswarm_types::obstacles::Obstacle;
    use aeroswarm_types::{Aabb, Vec3};

    /// A 4 × 3 grid at `x`, `z`, 3 m apart in y and z.
    fn grid(x: f64, z: f64) -> Vec<Vec3> {
        (0..12)
            .map(|i| Vec3::new(x + (i % 4) as f64 * 3.0, (i / 4) as f64 * 3.0 - 3.0, z))
            .collect()
    }

    fn input(wall: Obstacle, ceiling: f64) -> PlanInput {
        let limits = PlanLimits {
            max_speed_horizontal_mps: 6.0,
            max_speed_vertical_mps: 3.0,
            max_accel_mps2: 3.0,
        };
        PlanInput {
            start: grid(-30.0, 10.0),
            phases: vec![PhaseInput {
                name: "across".into(),
                targets: grid(21.0, 10.0),
                transition_s: None,
                hold_s: 1.0,
                arrive_at_s: None,
                motion: None,
                groups: None,
            }],
            envelope: Envelope {
                geofence: Some(Aabb {
                    min: Vec3::new(-60.0, -60.0, 0.0),
                    max: Vec3::new(60.0, 60.0, 80.0),
                }),
                altitude_ceiling_m: ceiling,
                no_fly: Some(NoFly {
                    clearance_m: 1.0,
                    volumes: vec![wall],
                }),
                ..Envelope::new(Separation::sphere(1.5), limits)
            },
            check_transitions: true,
            objective: Objective::SumSquared,
        }
    }

    /// The plan of `input`, certified, and the shift of its first transition's detour.
    fn detoured(input: &PlanInput) -> (crate::Plan, [f64; 3]) {
        let p = plan(input).unwrap();
        let c = certify(&p, &input.envelope);
        assert!(c.certified, "{:?}", c.violations);
        let Some(Repair::Detour { shift_m }) = p.phases[0].repair else {
            panic!("{:?}", p.phases[0].repair)
        };
        (p, shift_m)
    }

    /// A low wall between the formations: the fleet climbs over it, and the plan certifies.
    #[test]
    fn a_low_wall_is_flown_over() {
        let wall = Obstacle::Box {
            min: [-2.0, -20.0, 0.0],
            max: [2.0, 20.0, 14.0],
        };
        let input = input(wall.clone(), 60.0);
        let (p, shift_m) = detoured(&input);
        let ph = &p.phases[0];
        // Over the top: the fleet (at z = 10) lifted above 14 m plus the clearance and margin.
        assert_eq!(shift_m, [0.0, 0.0, 5.05]);
        assert_eq!(ph.legs, 3);
        // Every drone ends on its slot of the target.
        let end = p.duration_s;
        let mut at: Vec<Vec3> = (0..12).map(|d| p.sample(d, end).position).collect();
        at.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
        let mut want = grid(21.0, 10.0);
        want.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
        for (a, b) in at.iter().zip(&want) {
            assert!((a - b).norm() < 1e-9);
        }
        // And the straight transition it replaces would not have certified.
        let mut direct = input.clone();
        direct.envelope.no_fly = None;
        let straight = plan(&direct).unwrap();
        assert!(!certify(&straight, &input.envelope).certified);
    }

    /// A wall with a bar above it: lifted over the wall alone the fleet would meet the bar, so
    /// the shift takes both in and goes over the bar too.
    #[test]
    fn a_detour_takes_in_the_volumes_it_would_meet() {
        let mut input = input(
            Obstacle::Box {
                min: [-2.0, -20.0, 0.0],
                max: [2.0, 20.0, 14.0],
            },
            60.0,
        );
        let bar = Obstacle::Box {
            min: [-10.0, -30.0, 15.5],
            max: [10.0, 30.0, 17.0],
        };
        input.envelope.no_fly.as_mut().unwrap().volumes.push(bar);
        let (_, shift_m) = detoured(&input);
        // Over both: the fleet at z = 10 lifted above 17 m plus the clearance and margin (round
        // the bar's ends would be 34 m sideways, slower).
        assert_eq!(shift_m, [0.0, 0.0, 8.05]);
    }

    /// A tower reaching past the ceiling: no way over it, so the fleet goes round a side.
    #[test]
    fn a_tall_tower_is_flown_round() {
        let tower = Obstacle::Cylinder {
            centre: [0.0, 0.0],
            radius: 4.0,
            z: [0.0, 200.0],
        };
        let input = input(tower, 40.0);
        let (_, shift_m) = detoured(&input);
        // Across the way it travels (+x), past the tower's side with the clearance and margin.
        assert_eq!(shift_m, [0.0, 8.05, 0.0]);
    }
}
