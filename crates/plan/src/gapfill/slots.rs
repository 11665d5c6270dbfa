//! Gap-fill on the show's own timeline: the remaining drones fly the original trajectories, slot
//! for slot, and only the hole the lost drone leaves moves.
//!
//! A slot's trajectory is an original drone's: after the loss nobody flies the lost drone's, and
//! on each synchronised assignment leg that carries its optimality proof ([`LegProof`]) the
//! hole goes where the optimal assignment of the `n − 1` drones to the `n` slots leaves it.
//! Deleting one row from an optimal assignment changes the optimum along one alternating path
//! (Hungarian method): one shortest-path search from a zero-cost dummy row to the freed slot,
//! in the reduced costs of the leg's own dual potentials, finds it, and the potentials updated
//! along it prove the new assignment (the certificate checks them, as for any leg). The drones
//! on the path each shift to the next slot; everyone else flies what was certified before. The
//! show keeps its cue times and its end, and nothing is planned from scratch, so a loss at
//! 5,000 or 20,000 drones is absorbed in the time it takes to certify the result.
//!
//! It applies when every drone's segments after the loss share one timing (the planner's legs
//! are shared by the whole fleet); otherwise [`super::replan`] plans the rest again.

use super::Replanned;
use crate::assign::power::PowerTree;
use crate::certify::LegProof;
use crate::envelope::Envelope;
use crate::quintic::{Quintic, min_duration};
use crate::timeline::{Phase, Plan};
use aeroswarm_types::Vec3;
use rayon::prelude::*;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// The plan after losing `lost` at `from_s` (a leg end), on the original timeline, or `None`
/// when the drones' segments after `from_s` do not share one timing.
/// On the legs starting at a time in `frozen` the hole stays where it is. Also returns the legs
/// `(t0, t1)` on which it moved.
pub(super) fn follow_slots(
    original: &Plan,
    (lost, from_s): (usize, f64),
    envelope: &Envelope,
    frozen: &[f64],
) -> Option<(Replanned, Vec<(f64, f64)>)> {
    let n = original.segments.len();
    let keep: Vec<usize> = (0..n).filter(|&d| d != lost).collect();
    let first = first_leg_after(original, from_s)?;
    let legs = original.segments[0].len() - first[0];
    let mut segments: Vec<Vec<Quintic>> = keep
        .iter()
        .map(|&d| original.segments[d][..first[d]].to_vec())
        .collect();
    // `follow[k]`: whose original trajectory drone `keep[k]` flies now; nobody flies `hole`'s.
    let mut follow = keep.clone();
    let mut hole = lost;
    // Legs already flown keep their proofs, without the lost drone.
    let mut proofs: Vec<LegProof> = original
        .proofs
        .iter()
        .filter(|p| p.t0 + p.duration_s <= from_s + 1e-9)
        .filter(|p| fits(p, n))
        .map(|p| LegProof {
            start: keep.iter().map(|&d| p.start[d]).collect(),
            goal: keep.iter().map(|&d| p.goal[d]).collect(),
            ..p.clone()
        })
        .collect();
    let mut slot_at: Vec<(f64, Vec<usize>)> = Vec::new();
    let mut moved = vec![false; keep.len()];
    // Ends of the legs whose new assignment is not proven optimal.
    let mut unproven: Vec<f64> = Vec::new();
    let mut shifted = Vec::new();
    let mut follows = vec![(from_s, follow.clone())];
    for leg in 0..legs {
        let seg = |d: usize| &original.segments[d][first[d] + leg];
        let q = *seg(hole);
        let proof = original
            .proofs
            .iter()
            .find(|p| (p.t0 - q.t0).abs() <= 1e-9 && (p.duration_s - q.duration_s).abs() <= 1e-9);
        let mut after = follow.clone();
        let frozen = frozen.iter().any(|&t| (t - q.t0).abs() <= 1e-9);
        // A proof that does not fit the leg is not carried (the certificate would ignore it).
        let proof = proof.filter(|p| fits(p, n));
        if let Some(p) = proof {
            let ends: Vec<Quintic> = (0..n).map(|d| *seg(d)).collect();
            let shift = if frozen {
                None
            } else {
                shift_hole(&ends, p, hole, envelope)
            };
            // Where the hole stays, proven so or not.
            if frozen
                || shift
                    .as_ref()
                    .is_some_and(|s| s.path.is_empty() && !s.optimal)
            {
                unproven.push(q.t1());
            }
            match shift.filter(|s| !s.path.is_empty()) {
                Some(shift) => {
                    let to: std::collections::HashMap<usize, usize> =
                        shift.path.iter().copied().collect();
                    for (k, f) in after.iter_mut().enumerate() {
                        if let Some(&j) = to.get(f) {
                            *f = j;
                            moved[k] = true;
                        }
                    }
                    proofs.push(LegProof {
                        t0: p.t0,
                        duration_s: p.duration_s,
                        start: follow.iter().map(|&s| shift.start[s]).collect(),
                        goal: after.iter().map(|&j| shift.goal[j]).collect(),
                    });
                    hole = shift.hole;
                    shifted.push((q.t0, q.t1()));
                    if !shift.optimal {
                        unproven.push(q.t1());
                    }
                }
                None => proofs.push(LegProof {
                    t0: p.t0,
                    duration_s: p.duration_s,
                    start: follow.iter().map(|&s| p.start[s]).collect(),
                    goal: follow.iter().map(|&s| p.goal[s]).collect(),
                }),
            }
        }
        for (k, (&s, &j)) in follow.iter().zip(&after).enumerate() {
            let mut q = *seg(s);
            if s != j {
                q.p1 = seg(j).p1;
            }
            segments[k].push(q);
        }
        if after != follow {
            follows.push((q.t0, after.clone()));
        }
        follow = after;
        slot_at.push((q.t1(), follow.clone()));
    }
    let phases = original
        .phases
        .iter()
        .map(|ph| {
            let mut ph = phase_without(ph, &keep, &slot_at);
            let (t0, t1) = (ph.start_s, ph.start_s + ph.transition_s);
            if unproven.iter().any(|&t| t > t0 + 1e-9 && t <= t1 + 1e-9) {
                ph.assignment_optimal = false;
            }
            ph
        })
        .collect();
    let mut plan = Plan {
        segments,
        phases,
        duration_s: original.duration_s,
        proofs,
        yaw: Vec::new(),
    };
    // Headings planned again from the loss on, for the paths the drones now fly.
    plan.yaw = crate::yaw::continued(
        &original.yaw,
        &keep,
        &plan,
        from_s,
        envelope.max_yaw_rate_rad_s,
    )
    .ok()?
    .tracks;
    let r = Replanned {
        plan,
        original_ids: keep,
        from_s,
        kept_timing: true,
        moved: moved.iter().filter(|&&m| m).count(),
        follows,
        certificate: None,
    };
    Some((r, shifted))
}

/// Whether proof `p` can be read for a plan of `n` drones: one finite potential per drone on
/// each side. Others are dropped, never indexed (the certificate would ignore them anyway).
fn fits(p: &LegProof, n: usize) -> bool {
    p.start.len() == n && p.goal.len() == n && p.start.iter().chain(&p.goal).all(|v| v.is_finite())
}

/// Per drone, the index of its first segment starting at `from_s`, when every drone's segments
/// from there on have one timing (same count, starts and durations).
fn first_leg_after(plan: &Plan, from_s: f64) -> Option<Vec<usize>> {
    let first: Vec<usize> = plan
        .segments
        .iter()
        .map(|segs| segs.partition_point(|q| q.t0 < from_s - 1e-9))
        .collect();
    let lead = &plan.segments.first()?[first[0]..];
    let same = plan.segments.iter().zip(&first).all(|(segs, &f)| {
        let rest = &segs[f..];
        rest.len() == lead.len()
            && rest.iter().zip(lead).all(|(a, b)| {
                (a.t0 - b.t0).abs() <= 1e-9 && (a.duration_s - b.duration_s).abs() <= 1e-9
            })
    });
    let starts_at_from = lead.first().is_none_or(|q| (q.t0 - from_s).abs() <= 1e-9);
    (same && starts_at_from).then_some(first)
}

/// `ph` for the drones `keep`: the slot each flies to is the slot of the trajectory it follows
/// when the transition ends (`slot_at`: per leg end after the loss, who follows whom).
fn phase_without(ph: &Phase, keep: &[usize], slot_at: &[(f64, Vec<usize>)]) -> Phase {
    let end = ph.start_s + ph.transition_s;
    let follow = slot_at
        .iter()
        .find(|(t, _)| (t - end).abs() <= 1e-9)
        .map_or(keep, |(_, f)| f.as_slice());
    let slot_of_drone = if ph.slot_of_drone.len() > keep.len() {
        follow.iter().map(|&s| ph.slot_of_drone[s]).collect()
    } else {
        (0..keep.len()).collect()
    };
    Phase {
        slot_of_drone,
        ..ph.clone()
    }
}

/// Where the hole goes on one leg and the potentials that prove it.
struct Shift {
    /// `(s, j)`: the drone on trajectory `s` takes slot `j` instead (the alternating path).
    path: Vec<(usize, usize)>,
    /// The slot left empty at the leg's end.
    hole: usize,
    /// Potentials by trajectory (start) and by slot (goal), feasible over every pair.
    start: Vec<f64>,
    goal: Vec<f64>,
    /// Whether the potentials prove the new assignment optimal (every drone tight on its slot).
    optimal: bool,
}

/// Candidate slots per drone in each round of [`shift_hole`], cheapest in reduced cost first.
const ROUNDS: [usize; 2] = [16, 64];

/// The optimal assignment of every trajectory but `hole`'s to the leg's `n` slots, from the
/// leg's proof `p` (segment `legs[d]` of trajectory `d`; potentials in the separation's scaled
/// space), among the slots each drone can reach in the leg's time (an empty path: the hole
/// stays). `None` when the proof does not fit the leg.
///
/// The search walks each drone's cheapest slots only. The potentials it ends with are then
/// completed over every pair (the start side as the c-transform of the goal side): when every
/// drone is tight on its slot they prove the new assignment optimal. When one is not, a cheaper
/// path used a slot the search did not know, and it runs again with more. If the last round is
/// still not proven, its shift is kept with the leg's own goal potentials and their c-transform:
/// always feasible, its slack (the reduced costs of the moves) goes into the certificate's bound.
fn shift_hole(legs: &[Quintic], p: &LegProof, hole: usize, env: &Envelope) -> Option<Shift> {
    shift_hole_in(legs, p, hole, env, &ROUNDS)
}

/// [`shift_hole`] with `rounds` candidates per drone in its successive rounds.
fn shift_hole_in(
    legs: &[Quintic],
    p: &LegProof,
    hole: usize,
    env: &Envelope,
    rounds: &[usize],
) -> Option<Shift> {
    let n = legs.len();
    if !fits(p, n) || hole >= n {
        return None;
    }
    let sep = &env.separation;
    let a: Vec<Vec3> = legs.iter().map(|q| sep.scale(&q.p0)).collect();
    let b: Vec<Vec3> = legs.iter().map(|q| sep.scale(&q.p1)).collect();
    let scale = a
        .iter()
        .chain(&b)
        .map(|q| q.norm_squared())
        .fold(1.0, f64::max);
    let mut tree = PowerTree::new(&b);
    tree.set_weights(&p.goal);
    let ok = |i: usize, j: usize| reachable(&legs[i], &legs[j], env);
    let mut last = None;
    for &k in rounds {
        let shift = shortest_shift(&a, &b, p, &tree, (hole, k), 1e-9 * scale, ok);
        if shift.optimal || k >= n {
            return Some(shift);
        }
        last = Some(shift);
    }
    last
}

/// One round of [`shift_hole`] on the `k` cheapest slots of each drone (`tree`: the slots
/// weighted by the goal potentials), drone `i` flying only to the slots `j` with `ok(i, j)`.
fn shortest_shift(
    a: &[Vec3],
    b: &[Vec3],
    p: &LegProof,
    tree: &PowerTree,
    (hole, k): (usize, usize),
    tol: f64,
    ok: impl Fn(usize, usize) -> bool + Sync,
) -> Shift {
    let n = a.len();
    let psi = &p.goal;
    // Each drone's `k` cheapest slots, `(|a_i − b_j|² − ψ_j, j)` in increasing order, found in
    // parallel up front: the search then only walks lists.
    let best: Vec<Vec<(f64, u32)>> = (0..n)
        .into_par_iter()
        .map(|i| {
            let mut out = Vec::new();
            if i != hole {
                tree.k_best(&a[i], k, &mut out);
            }
            out
        })
        .collect();
    // In reduced cost relative to the drone's own slot (≥ 0 up to the proof's slack).
    let edges: Vec<Vec<(f64, usize)>> = best
        .par_iter()
        .enumerate()
        .map(|(i, list)| {
            let own = (a[i] - b[i]).norm_squared() - psi[i];
            list.iter()
                .map(|&(v, j)| (v, j as usize))
                .filter(|&(_, j)| j != i && ok(i, j))
                .map(|(v, j)| ((v - own).max(0.0), j))
                .collect()
        })
        .collect();
    let (dist, pred) = search(psi, &edges, hole);
    let path = walk(&pred, hole);
    let new_hole = path.last().map_or(hole, |&(s, _)| s);
    let slot: std::collections::HashMap<usize, usize> = path.iter().copied().collect();
    let slot = |i: usize| slot.get(&i).copied().unwrap_or(i);
    // Settled slots' potentials lowered by how much sooner they were reached (the Hungarian
    // update; the new hole's ends highest, as an empty slot's must), then the start potentials
    // as their c-transform over every slot: dual feasible over every pair by construction.
    let far = dist[hole];
    let lowered = |j: usize| (far - dist[j]).max(0.0);
    let goal: Vec<f64> = (0..n).map(|j| psi[j] - lowered(j)).collect();
    // Lowering a slot's potential only raises `|a_i − b_j|² − ψ_j`, so the minimum over a
    // drone's list is the minimum over all slots whenever it is no more than the list's last
    // (unlowered) value; otherwise, or when a list was cut short, the tree is asked again.
    let moved = std::sync::OnceLock::new();
    let start: Vec<f64> = (0..n)
        .into_par_iter()
        .map(|i| {
            let list = &best[i];
            let low = list
                .iter()
                .map(|&(v, j)| v + lowered(j as usize))
                .fold(f64::INFINITY, f64::min);
            if list.len() == n || list.last().is_some_and(|&(v, _)| low <= v) {
                return low;
            }
            let tree = moved.get_or_init(|| {
                let mut t = tree.clone();
                t.set_weights(&goal);
                t
            });
            let mut out = Vec::new();
            tree.k_best(&a[i], 1, &mut out);
            out.first().map_or(p.start[i], |&(v, _)| v)
        })
        .collect();
    let slack = |start: &[f64], goal: &[f64], i: usize| {
        (a[i] - b[slot(i)]).norm_squared() - start[i] - goal[slot(i)]
    };
    let optimal = (0..n)
        .filter(|&i| i != hole)
        .all(|i| slack(&start, &goal, i) <= tol);
    if optimal {
        return Shift {
            path,
            hole: new_hole,
            start,
            goal,
            optimal,
        };
    }
    // Not proven: the leg's own goal potentials, whose c-transform is each list's first value
    // (the lists are the true `k` best under them).
    let start = (0..n)
        .map(|i| best[i].first().map_or(p.start[i], |&(v, _)| v))
        .collect();
    Shift {
        path,
        hole: new_hole,
        start,
        goal: psi.clone(),
        optimal,
    }
}

/// Whether the drone on `from`'s trajectory can fly to `to`'s end in the leg's time within the
/// limits (a straight quintic between two points of the geofence stays in it).
fn reachable(from: &Quintic, to: &Quintic, env: &Envelope) -> bool {
    let need = min_duration(
        to.p1 - from.p0,
        env.max_speed_horizontal_mps,
        env.max_speed_vertical_mps,
        env.max_accel_mps2,
    );
    need <= from.duration_s * (1.0 + 1e-9)
}

/// Dijkstra from a dummy row that may take any slot `j` at `max ψ − ψ_j` (reduced, ≥ 0) to the
/// freed slot `hole`; from slot `j` the drone matched to it moves on to its candidates. Returns
/// each slot's distance (settled slots exact, others an upper bound) and predecessor row.
fn search(psi: &[f64], edges: &[Vec<(f64, usize)>], hole: usize) -> (Vec<f64>, Vec<usize>) {
    let n = psi.len();
    let top = psi.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut dist: Vec<f64> = psi.iter().map(|v| top - v).collect();
    let mut pred = vec![usize::MAX; n];
    let mut done = vec![false; n];
    let key = |d: f64| Reverse(ordered(d));
    let mut heap: BinaryHeap<(Reverse<u64>, usize)> = (0..n).map(|j| (key(dist[j]), j)).collect();
    while let Some((Reverse(k), j)) = heap.pop() {
        if done[j] || k != ordered(dist[j]) {
            continue;
        }
        done[j] = true;
        if j == hole {
            break;
        }
        // Row `j` (matched to slot `j`) takes slot `to` instead.
        for &(w, to) in &edges[j] {
            let nd = dist[j] + w;
            if !done[to] && nd < dist[to] {
                dist[to] = nd;
                pred[to] = j;
                heap.push((key(nd), to));
            }
        }
    }
    // Slots not settled keep their potential: only the settled ones are lowered.
    let far = dist[hole];
    for j in 0..n {
        if !done[j] {
            dist[j] = dist[j].max(far);
        }
    }
    (dist, pred)
}

/// A non-negative `f64` as a key that sorts the same way.
fn ordered(d: f64) -> u64 {
    d.max(0.0).to_bits()
}

/// The alternating path back from the freed slot: `(s, j)` for each row `s` that takes slot
/// `j`, the last row's own slot being the new hole.
fn walk(pred: &[usize], hole: usize) -> Vec<(usize, usize)> {
    let mut path = Vec::new();
    let mut slot = hole;
    while pred[slot] != usize::MAX && path.len() < pred.len() {
        let row = pred[slot];
        path.push((row, slot));
        slot = row;
    }
    path
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::assign::Objective;
    use crate::assign::dense::{dense_rectangular, dense_with_duals};
    use crate::timeline::{PhaseInput, PlanInput, PlanLimits, plan};
    use aeroswarm_types::Separation;
    use proptest::prelude::*;

    fn envelope(speed: f64) -> Envelope {
        Envelope::new(
            Separation::sphere(1.0),
            PlanLimits {
                max_speed_horizontal_mps: speed,
                max_speed_vertical_mps: speed,
                max_accel_mps2: speed,
            },
        )
    }

    fn pts(v: &[(f64, f64, f64)]) -> Vec<Vec3> {
        v.iter().map(|&(x, y, z)| Vec3::new(x, y, z)).collect()
    }

    /// A random leg for the property tests: starts `a`, goals the first `a.len()` of `b`
    /// shifted, assigned optimally, and the hole's index within it.
    fn random_leg(
        a: &[(f64, f64, f64)],
        b: &[(f64, f64, f64)],
        shift: (f64, f64),
        hole: usize,
    ) -> (Vec<Quintic>, LegProof, usize) {
        let a = pts(a);
        let n = a.len();
        let b: Vec<Vec3> = pts(&b[..n])
            .iter()
            .map(|p| p + Vec3::new(shift.0, shift.1, 0.0))
            .collect();
        let (legs, proof) = optimal_leg(&a, &b);
        (legs, proof, hole % n)
    }

    /// One leg from `a` to `b` assigned optimally by the dense solver, with its proof.
    fn optimal_leg(a: &[Vec3], b: &[Vec3]) -> (Vec<Quintic>, LegProof) {
        let n = a.len();
        let cost: Vec<f64> = (0..n * n)
            .map(|k| (a[k / n] - b[k % n]).norm_squared())
            .collect();
        let (col, u, v) = dense_with_duals(&cost, n);
        let legs = (0..n)
            .map(|d| Quintic {
                t0: 10.0,
                duration_s: 30.0,
                p0: a[d],
                p1: b[col[d]],
                turn: None,
            })
            .collect();
        let proof = LegProof {
            t0: 10.0,
            duration_s: 30.0,
            start: u,
            goal: (0..n).map(|d| v[col[d]]).collect(),
        };
        (legs, proof)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Moving the hole along the shortest path gives the optimum of the `n − 1` drones over
        /// the `n` slots (the dense rectangular solver's), with potentials feasible over every
        /// pair and tight on the new assignment; up to 40 drones, so the search runs short of
        /// candidates and has to widen.
        #[test]
        fn the_hole_goes_where_the_rectangular_optimum_leaves_it(
            a in proptest::collection::vec((-6.0f64..6.0, -6.0f64..6.0, 0.0f64..6.0), 2..40),
            b in proptest::collection::vec((-6.0f64..6.0, -6.0f64..6.0, 0.0f64..6.0), 40),
            shift in (-20.0f64..20.0, -20.0f64..20.0),
            hole in 0usize..40,
        ) {
            let (legs, proof, hole) = random_leg(&a, &b, shift, hole);
            let n = legs.len();
            let rows: Vec<usize> = (0..n).filter(|&d| d != hole).collect();
            let legs_ref = &legs;
            let cost: Vec<f64> = rows
                .iter()
                .flat_map(|&i| legs_ref.iter().map(move |q| (legs_ref[i].p0 - q.p1).norm_squared()))
                .collect();
            let (col, _, _) = dense_rectangular(&cost, n - 1, n);
            let best: f64 = col.iter().enumerate().map(|(r, &j)| cost[r * n + j]).sum();
            let kept: f64 = rows.iter().map(|&i| (legs[i].p0 - legs[i].p1).norm_squared()).sum();
            let (slot, start, goal) = match shift_hole(&legs, &proof, hole, &envelope(100.0)) {
                Some(s) => {
                    let to: std::collections::HashMap<_, _> = s.path.iter().copied().collect();
                    prop_assert!(s.path.iter().all(|&(r, _)| r != hole));
                    let slot: Vec<usize> = (0..n).map(|i| to.get(&i).copied().unwrap_or(i)).collect();
                    prop_assert!(rows.iter().all(|&i| slot[i] != s.hole), "a drone on the new hole");
                    (slot, s.start, s.goal)
                }
                None => ((0..n).collect(), proof.start.clone(), proof.goal.clone()),
            };
            let got: f64 = rows.iter().map(|&i| (legs[i].p0 - legs[slot[i]].p1).norm_squared()).sum();
            prop_assert!((got - best).abs() <= 1e-7 * (1.0 + best), "{got} vs optimum {best} (kept {kept})");
            let mut used: Vec<usize> = rows.iter().map(|&i| slot[i]).collect();
            used.sort_unstable();
            used.dedup();
            prop_assert_eq!(used.len(), n - 1, "two drones on one slot");
            for &i in &rows {
                for (j, q) in legs.iter().enumerate() {
                    let rc = (legs[i].p0 - q.p1).norm_squared() - start[i] - goal[j];
                    prop_assert!(rc >= -1e-7, "infeasible pair {i},{j}: {rc}");
                }
                let own = (legs[i].p0 - legs[slot[i]].p1).norm_squared() - start[i] - goal[slot[i]];
                prop_assert!(own <= 1e-7, "drone {i} not tight: {own}");
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        /// With too few candidates to prove anything, the shift is still a valid assignment
        /// no dearer than leaving the hole, with potentials feasible over every pair; and
        /// whenever it says optimal, it is.
        #[test]
        fn an_unproven_shift_still_carries_a_feasible_proof(
            a in proptest::collection::vec((-6.0f64..6.0, -6.0f64..6.0, 0.0f64..6.0), 6..30),
            b in proptest::collection::vec((-6.0f64..6.0, -6.0f64..6.0, 0.0f64..6.0), 30),
            shift in (-20.0f64..20.0, -20.0f64..20.0),
            hole in 0usize..30,
        ) {
            let (legs, proof, hole) = random_leg(&a, &b, shift, hole);
            let n = legs.len();
            let Some(s) = shift_hole_in(&legs, &proof, hole, &envelope(100.0), &[2]) else {
                return Err(TestCaseError::fail("the proof fits the leg"));
            };
            let to: std::collections::HashMap<_, _> = s.path.iter().copied().collect();
            let slot = |i: usize| to.get(&i).copied().unwrap_or(i);
            let rows: Vec<usize> = (0..n).filter(|&d| d != hole).collect();
            let mut used: Vec<usize> = rows.iter().map(|&i| slot(i)).collect();
            used.sort_unstable();
            used.dedup();
            prop_assert_eq!(used.len(), n - 1);
            prop_assert!(!used.contains(&s.hole));
            let got: f64 = rows.iter().map(|&i| (legs[i].p0 - legs[slot(i)].p1).norm_squared()).sum();
            let kept: f64 = rows.iter().map(|&i| (legs[i].p0 - legs[i].p1).norm_squared()).sum();
            prop_assert!(got <= kept + 1e-9, "{got} > {kept}");
            for &i in &rows {
                for (j, q) in legs.iter().enumerate() {
                    let rc = (legs[i].p0 - q.p1).norm_squared() - s.start[i] - s.goal[j];
                    prop_assert!(rc >= -1e-7, "infeasible pair {i},{j}: {rc}");
                }
                let own = (legs[i].p0 - legs[slot(i)].p1).norm_squared() - s.start[i] - s.goal[slot(i)];
                prop_assert!(!s.optimal || own <= 1e-7, "said optimal, drone {i} loose by {own}");
            }
        }
    }

    /// A drone that cannot reach a slot in the leg's time is never sent there, even when that
    /// is the cheaper hole.
    #[test]
    fn the_hole_moves_only_within_the_limits() {
        // On a line: A −6 → −3, B 0 → 1, C 10 → 20. Losing A, B taking A's slot and C B's
        // costs 9 + 81 instead of 1 + 100, but B then flies 3 m instead of 1 m: at 0.15 m/s
        // over the leg's 30 s a drone reaches 2.4 m, so the hole stays.
        let x = |v: f64| Vec3::new(v, 0.0, 0.0);
        let (legs, proof) = optimal_leg(&[x(-6.0), x(0.0), x(10.0)], &[x(-3.0), x(1.0), x(20.0)]);
        let free = shift_hole(&legs, &proof, 0, &envelope(100.0)).expect("the hole moves");
        assert_eq!(free.hole, 2, "{:?}", free.path);
        assert_eq!(free.path, vec![(1, 0), (2, 1)]);
        assert!(shift_hole(&legs, &proof, 0, &envelope(0.15)).is_some_and(|s| s.path.is_empty()));
    }

    /// On a planned show: the loss keeps the timeline, the drones off the path fly exactly what
    /// they flew, the result certifies with every proven leg still proven, and each leg costs
    /// no more than leaving the lost drone's slot empty.
    #[test]
    fn a_planned_show_keeps_its_timeline_and_certifies() {
        let grid = |z: f64, k: f64| -> Vec<Vec3> {
            (0..36)
                .map(|i| Vec3::new(f64::from(i % 6) * k, f64::from(i / 6) * k, z))
                .collect()
        };
        let line: Vec<Vec3> = (0..36)
            .map(|i| Vec3::new(f64::from(i) * 2.0, 40.0, 20.0))
            .collect();
        let show = plan(&PlanInput {
            start: grid(10.0, 3.0),
            phases: vec![
                PhaseInput {
                    name: "line".into(),
                    targets: line,
                    transition_s: None,
                    hold_s: 4.0,
                    arrive_at_s: None,
                    motion: None,
                    groups: None,
                },
                PhaseInput {
                    name: "wide".into(),
                    targets: grid(30.0, 4.0),
                    transition_s: None,
                    hold_s: 4.0,
                    arrive_at_s: None,
                    motion: None,
                    groups: None,
                },
                PhaseInput {
                    name: "back".into(),
                    targets: grid(12.0, 3.0),
                    transition_s: None,
                    hold_s: 0.0,
                    arrive_at_s: None,
                    motion: None,
                    groups: None,
                },
            ],
            envelope: Envelope::new(
                Separation::sphere(1.5),
                PlanLimits {
                    max_speed_horizontal_mps: 8.0,
                    max_speed_vertical_mps: 3.0,
                    max_accel_mps2: 4.0,
                },
            ),
            check_transitions: true,
            objective: Objective::SumSquared,
        })
        .unwrap();
        let env = Envelope::new(
            Separation::sphere(1.5),
            PlanLimits {
                max_speed_horizontal_mps: 8.0,
                max_speed_vertical_mps: 3.0,
                max_accel_mps2: 4.0,
            },
        );
        assert!(crate::certify(&show, &env).certified);
        let mid = show.phases[0].start_s + show.phases[0].transition_s / 2.0;
        for lost in [0, 17, 35] {
            let from = super::super::leg_end(&show, mid, lost);
            let (r, _) = follow_slots(&show, (lost, from), &env, &[]).expect("one timeline");
            assert!(r.kept_timing);
            assert_eq!(r.plan.duration_s, show.duration_s);
            assert_eq!(r.plan.phases.len(), show.phases.len());
            assert_eq!(r.original_ids.len(), 35);
            let c = crate::certify(&r.plan, &env);
            assert!(c.certified, "lost {lost}: {c:?}");
            assert_eq!(
                c.legs_by_theorem,
                crate::certify(&show, &env).legs_by_theorem
            );
            let mut shifted = 0;
            for (k, &d) in r.original_ids.iter().enumerate() {
                let (old, new) = (&show.segments[d], &r.plan.segments[k]);
                assert_eq!(old.len(), new.len());
                assert_eq!(
                    old.iter().filter(|q| q.t0 < from).collect::<Vec<_>>(),
                    new.iter().filter(|q| q.t0 < from).collect::<Vec<_>>()
                );
                shifted += usize::from(old != new);
            }
            assert_eq!(shifted, r.moved);
            // Proofs that do not fit (too short, not finite) are dropped, never indexed.
            let mut bad = show.clone();
            for (k, p) in bad.proofs.iter_mut().enumerate() {
                if k % 2 == 0 {
                    p.start.pop();
                } else {
                    p.goal[3] = f64::NAN;
                }
            }
            let (b, _) = follow_slots(&bad, (lost, from), &env, &[]).expect("one timeline");
            assert!(b.plan.proofs.is_empty(), "{:?}", b.plan.proofs.len());
            assert_eq!(b.moved, 0);
            assert!(crate::certify(&b.plan, &env).certified);
            // Every proven leg after the loss is the optimum of the drones where they are over
            // all of the formation's slots (the dense rectangular solver's).
            for p in r.plan.proofs.iter().filter(|p| p.t0 >= from) {
                let leg = |plan: &Plan, d: usize| {
                    *plan.segments[d].iter().find(|q| q.t0 == p.t0).unwrap()
                };
                let starts: Vec<Vec3> = (0..35).map(|k| leg(&r.plan, k).p0).collect();
                let slots: Vec<Vec3> = (0..36).map(|d| leg(&show, d).p1).collect();
                let cost: Vec<f64> = starts
                    .iter()
                    .flat_map(|a| slots.iter().map(move |b| (a - b).norm_squared()))
                    .collect();
                let (col, _, _) = dense_rectangular(&cost, 35, 36);
                let best: f64 = col.iter().enumerate().map(|(k, &j)| cost[k * 36 + j]).sum();
                let got: f64 = (0..35)
                    .map(|k| (leg(&r.plan, k).p1 - starts[k]).norm_squared())
                    .sum();
                assert!(
                    (got - best).abs() <= 1e-6 * (1.0 + best),
                    "leg at {}: {got} vs {best}",
                    p.t0
                );
            }
        }
    }
}
