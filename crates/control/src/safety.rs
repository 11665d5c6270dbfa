//! The reciprocal safety filter: decentralised safety barrier certificates for double
//! integrators (Wang, Ames & Egerstedt, "Safety barrier certificates for collisions-free
//! multirobot systems", IEEE T-RO 2017).
//!
//! For drones `i`, `j` with relative position `Δp`, velocity `Δv`, safety distance `D` and
//! braking capabilities `αᵢ, αⱼ` (m/s²), the barrier
//! `h = √(2 (αᵢ + αⱼ)(‖Δp‖ − D)) + Δpᵀ Δv / ‖Δp‖`
//! is non-negative exactly when the pair can still brake to a stop without coming closer than
//! `D`. Keeping `ḣ ≥ −γ h³` is a linear constraint on the relative acceleration,
//! `−Δpᵀ Δa ≤ b`, and each drone takes its share `αᵢ / (αᵢ + αⱼ)` of it, so that the pair is
//! safe when both drones obey their halves without talking to each other (reciprocity).
//!
//! **Guarantee** (the paper's Theorem 3, in continuous time): if every drone's filtered
//! command satisfies its constraints and `‖a‖∞ ≤ α`, the set `h ≥ 0` is forward invariant, so
//! no two drones come closer than `D`. With a fixed time step, wind and noise this holds up to
//! the discretisation and disturbance; the simulator measures the minimum distance reached.
//!
//! Each drone then solves `min ‖a − a_nom‖² s.t. Gᵀ a ≤ b` over its neighbours' constraints and
//! its acceleration box. That QP has a handful of rows and is solved for every drone at every
//! step (20,000 drones at 100 Hz), so it is solved here by Hildreth's dual coordinate ascent
//! (exact in the limit, no allocation per call) rather than by setting up a general solver
//! for each: the setup alone would cost more than the solve.

use aeroswarm_types::{Separation, Vec3};

/// Safety filter parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SafetyParams {
    /// The separation to keep between drones. For a downwash ellipsoid each pair keeps the
    /// ellipsoid's radius along the line between them ([`Separation::along`]), taken afresh
    /// every step: the barrier's guarantee is the sphere's in the pair's current direction, and
    /// the simulator measures the clearance reached.
    pub separation: Separation,
    /// Braking capability of every drone (m/s²): the acceleration bound the filter may use.
    pub accel_max: f64,
    /// Barrier gain γ.
    pub gamma: f64,
}

impl Default for SafetyParams {
    fn default() -> Self {
        SafetyParams {
            separation: Separation::sphere(1.5),
            accel_max: 5.0,
            gamma: 1.0,
        }
    }
}

/// A neighbour as drone `i` sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Neighbour {
    /// Its position (m).
    pub position: Vec3,
    /// Its velocity (m/s).
    pub velocity: Vec3,
    /// Its braking capability (m/s²); 0 for an obstacle, which takes no share.
    pub accel_max: f64,
    /// Distance to keep from it (m): the separation for a drone, a margin for an obstacle
    /// (whose position is then the nearest point of its surface).
    pub keep_m: f64,
}

/// The neighbours far enough apart never constrain: beyond this range, even closing at
/// `v_close` m/s, a pair can brake in time. Callers query neighbours within it.
#[inline]
pub fn sensing_radius(p: &SafetyParams, v_close: f64) -> f64 {
    PairReach::new(p, f64::INFINITY).radius(v_close * v_close)
}

/// Which neighbours need a row: those within the pair's own [`sensing_radius`] (a pair
/// closes at most at its relative speed `|Δv|`), capped at `cap`. The fleet-wide radius (at
/// twice the fastest drone's speed) only says which pairs to look at; this keeps hovering
/// neighbours a lattice spacing apart out of every drone's QP. Built once per step: the test
/// runs for every listed neighbour of every drone, so it multiplies instead of dividing.
#[derive(Debug, Clone, Copy)]
pub struct PairReach {
    two_d: f64,
    inv_4a: f64,
    cap: f64,
}

impl PairReach {
    /// The test for `p`, never beyond `cap` (m).
    pub fn new(p: &SafetyParams, cap: f64) -> Self {
        PairReach {
            two_d: 2.0 * p.separation.max_m(),
            inv_4a: 0.25 / p.accel_max,
            cap,
        }
    }

    /// The reach for a squared closing speed `v2`: `2D + v²/(4α)`, at most the cap.
    #[inline(always)]
    pub fn radius(&self, v2: f64) -> f64 {
        let r = self.two_d + v2 * self.inv_4a;
        if r < self.cap { r } else { self.cap }
    }

    /// Whether a neighbour at squared distance `dist2` and squared relative speed `dv2`
    /// needs a row.
    #[inline(always)]
    pub fn covers(&self, dist2: f64, dv2: f64) -> bool {
        let r = self.radius(dv2);
        dist2 <= r * r
    }
}

/// The filtered acceleration for a drone at `(p, v)` with nominal command `a_nom`.
/// Returns the command and whether any constraint was active.
pub fn filter(
    params: &SafetyParams,
    p: Vec3,
    v: Vec3,
    a_nom: Vec3,
    neighbours: &[Neighbour],
    rows: &mut Vec<(Vec3, f64)>,
) -> (Vec3, bool) {
    rows.clear();
    let ai = params.accel_max;
    for nb in neighbours {
        let dp = p - nb.position;
        let dist = dp.norm();
        if dist <= 1e-9 {
            continue;
        }
        let dv = v - nb.velocity;
        let alpha = ai + nb.accel_max;
        let share = ai / alpha;
        let n = dp / dist;
        let gap = dist - nb.keep_m;
        if gap <= 1e-6 {
            // Already inside: accelerate apart with at least half the capability.
            rows.push((-n, -0.5 * ai));
            continue;
        }
        let root = (2.0 * alpha * gap).sqrt();
        let closing = dp.dot(&dv) / dist;
        let h = root + closing;
        let b = params.gamma * h * h * h * dist - closing * closing
            + dv.norm_squared()
            + alpha * dp.dot(&dv) / root;
        // −Δpᵀ aᵢ ≤ share · b (drone i's part of −Δpᵀ Δa ≤ b), normalised by ‖Δp‖.
        rows.push((-n, share * b / dist));
    }
    // The box alone is a clamp. When the clamped command also meets every neighbour's row,
    // it is the projection onto the whole feasible set (the nearest point of the box lies in
    // the smaller set), so the dual ascent is needed only when a neighbour binds.
    let boxed = crate::clamp_each(a_nom, ai);
    if !rows.iter().any(|(g, b)| g.dot(&boxed) > *b + 1e-12) {
        return (boxed, boxed != a_nom);
    }
    for ax in 0..3 {
        let mut e = Vec3::zeros();
        e[ax] = 1.0;
        rows.push((e, ai));
        rows.push((-e, ai));
    }
    (hildreth(a_nom, rows), true)
}

/// `argmin ‖a − a0‖² s.t. gₖᵀ a ≤ bₖ` by Hildreth's method: coordinate ascent on the dual
/// multipliers `λₖ ≥ 0`, `a = a0 − Σ λₖ gₖ`. Converges to the exact projection when the set is
/// non-empty; when it is empty (conflicting neighbours) it ends near the least-violating point
/// and the box rows keep the command physical.
fn hildreth(a0: Vec3, rows: &[(Vec3, f64)]) -> Vec3 {
    // The multipliers on the stack for the usual handful of rows (this runs for every drone
    // whose neighbours bind, every step).
    let mut on_stack = [0.0f64; 64];
    let mut on_heap = Vec::new();
    let lambda: &mut [f64] = if rows.len() <= on_stack.len() {
        &mut on_stack[..rows.len()]
    } else {
        on_heap.resize(rows.len(), 0.0);
        &mut on_heap
    };
    let mut a = a0;
    for _ in 0..200 {
        let mut change = 0.0f64;
        for (k, &(g, b)) in rows.iter().enumerate() {
            let gg = g.norm_squared();
            if gg == 0.0 {
                continue;
            }
            // Raise λₖ until row k holds, never below 0.
            let step = (g.dot(&a) - b) / gg;
            let new = (lambda[k] + step).max(0.0);
            let d = new - lambda[k];
            if d != 0.0 {
                a -= g * d;
                lambda[k] = new;
                change = change.max(d.abs() * gg.sqrt());
            }
        }
        if change < 1e-10 {
            break;
        }
    }
    a.map(|c| c.clamp(-1e6, 1e6))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two drones flying head-on at 4 m/s each, with and without the filter.
    fn head_on(filtered: bool) -> f64 {
        let params = SafetyParams::default();
        let (mut p, mut v) = (
            [Vec3::new(-20.0, 0.05, 10.0), Vec3::new(20.0, -0.05, 10.0)],
            [Vec3::new(4.0, 0.0, 0.0), Vec3::new(-4.0, 0.0, 0.0)],
        );
        let goal = [Vec3::new(20.0, 0.0, 10.0), Vec3::new(-20.0, 0.0, 10.0)];
        let dt = 0.01;
        let mut closest = f64::INFINITY;
        let mut rows = Vec::new();
        for _ in 0..2000 {
            let mut a = [Vec3::zeros(); 2];
            for i in 0..2 {
                // Nominal: fly at 4 m/s towards the goal, straight through the other drone.
                let want = (goal[i] - p[i]).normalize() * 4.0;
                let nom = crate::clamp_each((want - v[i]) * 2.0, 5.0);
                a[i] = if filtered {
                    let j = 1 - i;
                    filter(
                        &params,
                        p[i],
                        v[i],
                        nom,
                        &[Neighbour {
                            position: p[j],
                            velocity: v[j],
                            accel_max: 5.0,
                            keep_m: 1.5,
                        }],
                        &mut rows,
                    )
                    .0
                } else {
                    nom
                };
            }
            for i in 0..2 {
                v[i] += a[i] * dt;
                p[i] += v[i] * dt;
            }
            closest = closest.min((p[0] - p[1]).norm());
        }
        closest
    }

    #[test]
    fn head_on_pair_keeps_its_distance_only_with_the_filter() {
        assert!(head_on(false) < 0.5, "the plain controller collides");
        let d = head_on(true);
        assert!(d >= 1.5 * 0.97, "filtered pair came to {d} m");
    }

    #[test]
    fn inactive_when_far_and_projection_is_exact_when_one_row_binds() {
        let params = SafetyParams::default();
        let mut rows = Vec::new();
        let far = Neighbour {
            position: Vec3::new(100.0, 0.0, 0.0),
            velocity: Vec3::zeros(),
            accel_max: 5.0,
            keep_m: 1.5,
        };
        let (a, active) = filter(
            &params,
            Vec3::zeros(),
            Vec3::zeros(),
            Vec3::new(1.0, 2.0, 0.0),
            &[far],
            &mut rows,
        );
        assert!(!active);
        assert_eq!(a, Vec3::new(1.0, 2.0, 0.0));
        // A single half-space: the projection is a0 − (gᵀa0 − b) g / ‖g‖².
        let rows = vec![(Vec3::new(1.0, 0.0, 0.0), 0.5)];
        let a = hildreth(Vec3::new(2.0, 1.0, 0.0), &rows);
        assert!((a - Vec3::new(0.5, 1.0, 0.0)).norm() < 1e-12);
    }
}
