//! Synchronised straight legs certified by CAPT's pairwise argument instead of a sweep.
//!
//! On a leg where every drone flies its own straight segment with the same timing, two drones'
//! relative position is `(1 − β)·A + β·B` for the common blend `β ∈ [0, 1]`, with `A` and `B`
//! their relative positions at the start and at the end (in the separation's scaled space).
//! When `A·B ≥ −δ`,
//!
//! `|(1 − β)A + βB|² ≥ (1 − β)²|A|² + β²|B|² − δ/2 ≥ min(|A|², |B|²)/2 − δ/2`,
//!
//! so a pair that is at least `√(2c² + δ)` apart at both ends keeps a clearance of at least `c`
//! throughout. With `c` = [`super::EXACT_BELOW`], only the pairs that are close at the start or
//! at the end need the exact (quadratic) minimum: two fixed-radius neighbour searches instead
//! of a sweep over the whole leg.
//!
//! `A·B ≥ −δ` for **every** pair is what has to be shown, and it is shown here, never assumed:
//! - an *affine* leg, where every end is `c + K·start` for one diagonal `K ≥ 0` (a climb, a
//!   descent, a formation scaled about a point), has `A·B = Σ K_x A_x²` up to the residual of
//!   the fit;
//! - an *assignment* leg carries the dual potentials of its sum-of-squares assignment
//!   ([`LegProof`]). They are checked against every pair with threshold queries on a k-d tree
//!   that keeps per-node weight maxima (no pair loop), and then for any two drones
//!   `|a_i − b_i|² + |a_j − b_j|² ≤ |a_i − b_j|² + |a_j − b_i|² + ε` (no swap helps), which
//!   expands to `A·B ≥ −ε/2`. This is CAPT's proof (Turpin, Michael and Kumar 2014), applied
//!   pair by pair, so it needs no spacing condition on the formations: the close pairs are
//!   measured exactly either way.
//!
//! A leg that fails both tests goes to the sweep.

use super::{
    Collector, EXACT_BELOW, Found, Mover, Slice, When, check_parked, closest_on_blend, ordered,
};
use crate::assign::power::PowerTree;
use aeroswarm_types::{Vec3, spatial::Grid};
use rayon::prelude::*;

/// The dual potentials of one synchronised leg's sum-of-squares assignment, in the
/// separation's scaled space (a sphere of one separation has radius 1): drone `d` flies from
/// `a_d` to `b_d`, and `|a_e − b_d|² − start[e] − goal[d] ≥ −tolerance` for every pair.
/// Carried by a [`crate::Plan`] from the planner to the certificate, which checks them.
/// Written to `trajectories.json` as `proofs` (so `aeroswarm certify DIR` uses them too).
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LegProof {
    /// When the leg starts (s).
    pub t0: f64,
    /// How long it lasts (s).
    pub duration_s: f64,
    /// Per drone, the potential of its start.
    pub start: Vec<f64>,
    /// Per drone, the potential of its goal.
    pub goal: Vec<f64>,
}

/// The largest `δ` with `A·B ≥ −δ` proven for every pair of `movers`, or `None` when neither
/// test applies. `ids[k]` is mover `k`'s drone.
pub(super) fn pairwise_bound(
    movers: &[Mover<'_>],
    ids: &[usize],
    proof: Option<&LegProof>,
) -> Option<f64> {
    if movers.len() < 2 {
        return Some(0.0);
    }
    affine_bound(movers)
        .or_else(|| proof.and_then(|p| proof_bound(movers, ids, p)))
        .filter(|&delta| delta.is_finite() && delta <= MAX_DELTA)
}

/// The weakest bound a leg is settled with: past it the pairs that would need measuring
/// (closer than `√(2c² + δ)` at an end) are more than a sweep would measure, and a hostile
/// proof (huge potentials that check out) could ask for every pair of the fleet.
pub(super) const MAX_DELTA: f64 = 2.0 * EXACT_BELOW * EXACT_BELOW;

/// `Σ_x η_x² / K_x` for an end layout `c + K·start` fitted per axis (residual `η_x`), when
/// every `K_x ≥ 0` (and `η_x = 0` where `K_x = 0`).
fn affine_bound(movers: &[Mover<'_>]) -> Option<f64> {
    let scale = movers
        .iter()
        .map(|m| m.a0.abs().max().max((m.a0 + m.da).abs().max()))
        .fold(1.0, f64::max);
    let mut delta = 0.0;
    for x in 0..3 {
        let (mut lo, mut hi) = (0, 0);
        for (k, m) in movers.iter().enumerate() {
            if m.a0[x] < movers[lo].a0[x] {
                lo = k;
            }
            if m.a0[x] > movers[hi].a0[x] {
                hi = k;
            }
        }
        let end = |m: &Mover<'_>| m.a0[x] + m.da[x];
        let range = movers[hi].a0[x] - movers[lo].a0[x];
        let k = if range > 0.0 {
            (end(&movers[hi]) - end(&movers[lo])) / range
        } else {
            1.0
        };
        if k.is_nan() || k < 0.0 {
            return None;
        }
        let c = end(&movers[lo]) - k * movers[lo].a0[x];
        let eta = movers
            .iter()
            .map(|m| (end(m) - (c + k * m.a0[x])).abs())
            .fold(0.0, f64::max);
        if eta > 1e-9 * scale {
            return None;
        }
        if eta > 0.0 {
            if k <= 1e-6 {
                return None;
            }
            delta += eta * eta / k;
        }
    }
    Some(delta)
}

/// `ε/2` from the leg's potentials after checking them against every pair.
fn proof_bound(movers: &[Mover<'_>], ids: &[usize], p: &LegProof) -> Option<f64> {
    let n = p.start.len();
    if p.goal.len() != n || ids.iter().any(|&d| d >= n) {
        return None;
    }
    let starts: Vec<Vec3> = movers.iter().map(|m| m.a0).collect();
    let ends: Vec<Vec3> = movers.iter().map(|m| m.a0 + m.da).collect();
    let phi: Vec<f64> = ids.iter().map(|&d| p.start[d]).collect();
    let psi: Vec<f64> = ids.iter().map(|&d| p.goal[d]).collect();
    if phi.iter().chain(&psi).any(|v| !v.is_finite()) {
        return None;
    }
    let scale = starts
        .iter()
        .chain(&ends)
        .map(|q| q.norm_squared())
        .fold(1.0, f64::max);
    let tol = 1e-10 * scale;
    let mut tree = PowerTree::new(&starts);
    tree.set_weights(&phi);
    // Dual feasibility over all pairs: no start undercuts a goal's potential.
    let feasible = (0..movers.len())
        .into_par_iter()
        .all(|d| !tree.any_below(&ends[d], psi[d] - tol));
    if !feasible {
        return None;
    }
    // Each matched pair's slack; with feasibility, any swap of two drones' goals gains at most
    // ε = r_i + r_j + 2·tol.
    let slack: Vec<f64> = (0..movers.len())
        .map(|d| (ends[d] - starts[d]).norm_squared() - phi[d] - psi[d])
        .collect();
    if slack.iter().any(|r| !r.is_finite()) {
        return None;
    }
    let r_max = slack.into_iter().fold(0.0, f64::max);
    Some(r_max + tol)
}

/// The closest approach (exact below [`EXACT_BELOW`]) and the unproven approaches of a
/// synchronised leg `[t0, t1]` whose movers' pairs all have `A·B ≥ −delta`, and of its movers
/// against its parked drones; and how many pairs were measured.
pub(super) fn proven_leg(s: &Slice<'_>, delta: f64, t0: f64, t1: f64) -> Found {
    let movers = &s.movers;
    let mut col = Collector::new(movers.len());
    if movers.len() >= 2 {
        let reach2 = 2.0 * EXACT_BELOW * EXACT_BELOW + delta.max(0.0);
        let reach = reach2.sqrt() * (1.0 + 1e-12);
        let starts: Vec<Vec3> = movers.iter().map(|m| m.a0).collect();
        let ends: Vec<Vec3> = movers.iter().map(|m| m.a0 + m.da).collect();
        let close = |pts: &[Vec3], x: u32, y: u32| {
            (pts[x as usize] - pts[y as usize]).norm_squared() < reach * reach
        };
        let q = *movers[0].q;
        let mut measure = |x: u32, y: u32| {
            let (mx, my) = (&movers[x as usize], &movers[y as usize]);
            let (c, at) = closest_on_blend(mx.a0 - my.a0, mx.da - my.da, 0.0, 1.0);
            let when = When::Blend { q, s: at, t0, t1 };
            let pair = ordered(s.ids[x as usize], s.ids[y as usize]);
            col.add(x.min(y) as usize, pair, c, c, when);
        };
        // Pairs close at the start, then those close at the end but not at the start (each
        // pair once, streamed: no list of pairs however dense the formations).
        Grid::build(&starts, reach).for_each_neighbour_pair(|x, y| {
            if close(&starts, x, y) {
                measure(x, y);
            }
        });
        Grid::build(&ends, reach).for_each_neighbour_pair(|x, y| {
            if close(&ends, x, y) && !close(&starts, x, y) {
                measure(x, y);
            }
        });
    }
    check_parked(s, t0, t1, &mut col);
    col.finish()
}
