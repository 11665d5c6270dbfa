//! The separation certificate: the minimum distance between every pair of drones over
//! **continuous time**, not only at samples, plus limit and geofence checks.
//!
//! Separation is an ellipsoid around each drone — `horizontal_m` across, `vertical_m` up and
//! down (downwash: a drone must not fly close above another) — or a sphere when both are equal.
//! Coordinates are scaled so that the ellipsoid becomes the unit sphere; "clearance" below is the
//! distance in that scaled space, and a pair is safe when its clearance stays ≥ 1.
//!
//! Broad phase: between consecutive segment boundaries every drone flies one segment,
//! monotonically in its blend (a quintic never reverses; a turning segment moves along its arc
//! at most its path rate per unit of blend). That interval is cut into slices in which no drone
//! moves much more than one separation, so within a slice each drone stays within its own
//! *reach* (about one separation for the fastest, less for the others) of where it is at the
//! slice's middle: a pair whose middles are more than 2 plus both reaches apart keeps a
//! clearance above 2 throughout, so it is safe and every approach closer than 2 separations is
//! measured exactly. A grid over the middles visits each pair of neighbouring cells once. The
//! cost is `O(slices · n)`, near `n log n` for real shows.
//!
//! Synchronised legs (every drone on one whole segment with the same timing) skip the sweep
//! when every pair is shown CAPT-ordered — by an affine fit of the leg, or by the dual
//! potentials of its assignment that the planner attaches and this module checks ([`capt`]):
//! then only pairs close at the start or the end can come within two separations, and those
//! are measured exactly. The answer is the sweep's (a property test holds them together).
//!
//! Narrow phase: two drones on straight segments with the same timing move as `a + s·b` in the
//! common blend `s ∈ [0, 1]`, so their squared distance is a quadratic in `s` whose minimum is
//! exact. Turning segments with the same timing and angle share a blend too: two drones turning
//! as one rigid body keep their distance (settled in constant time, [`rigid_clearance`]), others
//! are bisected in the blend. Other pairs are checked by bisection over time with a Lipschitz
//! bound (each drone's peak speed on its segment): an interval is safe when the midpoint
//! clearance minus the distance both drones can cover in half the interval is ≥ 1 — a proof,
//! not a sample.

mod capt;

pub use capt::LegProof;

use crate::envelope::{Envelope, LimitError};
use crate::quintic::Quintic;
use crate::timeline::Plan;
pub use aeroswarm_types::Separation;
use aeroswarm_types::{Aabb, Vec3, spatial::Grid};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// One thing the certificate found wrong.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Violation {
    /// Two drones come closer than the separation.
    Separation {
        /// The pair.
        drones: [usize; 2],
        /// When they are closest (s).
        time_s: f64,
        /// Their clearance then (< 1).
        clearance: f64,
        /// Their centre distance then (m).
        distance_m: f64,
    },
    /// A speed or acceleration limit is exceeded.
    Limit {
        /// `speed_horizontal`, `speed_vertical`, `acceleration`, or `ground` (a ground robot
        /// off the ground by `value` m).
        what: String,
        /// The drone.
        drone: usize,
        /// Start of the segment (s).
        time_s: f64,
        /// The peak reached.
        value: f64,
        /// The limit.
        limit: f64,
    },
    /// A drone's yaw track is not a continuous heading profile over the show, or the plan has
    /// headings and the limits no yaw rate.
    Yaw {
        /// The drone.
        drone: usize,
        /// Where (s).
        time_s: f64,
        /// What is wrong.
        message: String,
    },
    /// A drone comes closer to an obstacle or no-fly volume than the clearance.
    NoFly {
        /// The drone.
        drone: usize,
        /// When it is closest (s).
        time_s: f64,
        /// The volume (index in `limits.no_fly.volumes`).
        volume: usize,
        /// Its distance from the volume's surface then (m; 0 inside).
        distance_m: f64,
        /// The clearance required (m).
        clearance_m: f64,
    },
    /// The limits themselves cannot be certified against (nothing else was checked).
    InvalidLimits {
        /// The field.
        field: String,
        /// Why.
        message: String,
    },
    /// A drone leaves the geofence or flies above the ceiling.
    Geofence {
        /// The drone.
        drone: usize,
        /// Start of the segment (s).
        time_s: f64,
        /// The farthest point of the segment outside (m, ENU).
        position: [f64; 3],
    },
}

/// The result of [`certify`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Certificate {
    /// True when nothing is violated.
    pub certified: bool,
    /// The centre distance (m) of the pair with the smallest clearance, when it is closest. For
    /// a sphere that is the smallest centre distance over the show; for a downwash ellipsoid a
    /// pair side by side can be nearer in metres and farther in clearance.
    #[serde(deserialize_with = "crate::envelope::null_is_infinite")]
    pub min_separation_m: f64,
    /// The smallest clearance (≥ 1 is safe; equals `min_separation_m / separation` for spheres).
    #[serde(deserialize_with = "crate::envelope::null_is_infinite")]
    pub min_clearance: f64,
    /// The pair with the smallest clearance.
    pub closest_pair: [usize; 2],
    /// When they are closest (s).
    pub closest_time_s: f64,
    /// Peak horizontal speed over all drones (m/s).
    pub max_speed_horizontal_mps: f64,
    /// Peak vertical speed (m/s).
    pub max_speed_vertical_mps: f64,
    /// Peak acceleration (m/s²).
    pub max_accel_mps2: f64,
    /// The separation checked.
    pub separation: Separation,
    /// Every limit checked (so a certificate says what it certifies against).
    pub limits: Envelope,
    /// Everything wrong, separation violations first (at most 1,000 listed).
    pub violations: Vec<Violation>,
    /// How many violations there are in all.
    pub violation_count: usize,
    /// Pairs that reached the narrow phase.
    pub pairs_checked: usize,
    /// Synchronised legs settled by CAPT's pairwise argument (only their pairs that are close
    /// at the start or the end measured) instead of a sweep.
    pub legs_by_theorem: usize,
    /// The smallest distance of any drone from an obstacle or no-fly volume (m), when the
    /// limits have any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub no_fly_distance_m: Option<f64>,
    /// The peak yaw rate of any drone's heading (rad/s), when the plan has headings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_yaw_rate_rad_s: Option<f64>,
    /// In a mixed fleet, each class of pairs that keeps more than `separation`, with its
    /// closest approach measured in its own separation.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub pair_classes: Vec<ClassApproach>,
}

/// The closest approach among the pairs of one class of a mixed fleet.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassApproach {
    /// The pairs of types in the class, `a–b`.
    pub types: Vec<String>,
    /// The separation they keep.
    pub separation: Separation,
    /// Their smallest clearance (≥ 1 is safe); `+∞` (written `null`) when no pair of the
    /// class comes within two separations.
    #[serde(deserialize_with = "crate::envelope::null_is_infinite")]
    pub min_clearance: f64,
    /// The centre distance of that pair then (m).
    #[serde(deserialize_with = "crate::envelope::null_is_infinite")]
    pub min_separation_m: f64,
    /// The pair.
    pub closest_pair: [usize; 2],
    /// When (s).
    pub closest_time_s: f64,
}

/// Closest approach found for one pair on one slice.
#[derive(Debug, Clone, Copy)]
struct Approach {
    clearance: f64,
    time_s: f64,
    a: usize,
    b: usize,
}

/// Time at which a quintic segment reaches blend `s` (bisection on the monotone blend).
fn time_at_blend(q: &Quintic, s: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        let b = mid * mid * mid * (10.0 - 15.0 * mid + 6.0 * mid * mid);
        if b < s { lo = mid } else { hi = mid }
    }
    q.t0 + 0.5 * (lo + hi) * q.duration_s
}

fn blend(q: &Quintic, t: f64) -> f64 {
    let tau = ((t - q.t0) / q.duration_s).clamp(0.0, 1.0);
    // Rounding can carry the polynomial a hair past 1 just below τ = 1 (the property test
    // found 1 + 2⁻⁵²): the blend is in [0, 1] by definition.
    (tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau)).clamp(0.0, 1.0)
}

/// The smallest `|A + s·B|` over `s ∈ [s0, s1]` and where it is: two drones sharing a time
/// scaling, their relative position `A` at blend 0 and its change `B` over the segment.
fn closest_on_blend(big_a: Vec3, big_b: Vec3, s0: f64, s1: f64) -> (f64, f64) {
    let bb = big_b.norm_squared();
    // The blend's rounding is not monotone to the last bit: order the ends before clamping.
    let (s0, s1) = (s0.min(s1), s0.max(s1));
    let s = if bb > 0.0 {
        (-big_a.dot(&big_b) / bb).clamp(s0, s1)
    } else {
        s0
    };
    ((big_a + big_b * s).norm(), s)
}

/// Closest approach of two drones on `[t0, t1]`, in scaled space: `(clearance, time, proven
/// lower bound)`. The bound equals the clearance when the minimum is exact.
fn narrow(qa: &Quintic, qb: &Quintic, sep: &Separation, t0: f64, t1: f64) -> (f64, When, f64) {
    if qa.turn.is_some() || qb.turn.is_some() {
        return narrow_turning(qa, qb, sep, t0, t1);
    }
    let (a0, a1) = (sep.scale(&qa.p0), sep.scale(&qa.p1));
    let (b0, b1) = (sep.scale(&qb.p0), sep.scale(&qb.p1));
    let (da, db) = (a1 - a0, b1 - b0);
    let same_timing = qa.t0 == qb.t0 && qa.duration_s == qb.duration_s;
    if same_timing || (da.norm() == 0.0 && db.norm() == 0.0) {
        // rel(s) = A + s·B, exact minimum over the slice's blend interval.
        let q = qa;
        let (s0, s1) = if da.norm() == 0.0 && db.norm() == 0.0 {
            (0.0, 0.0)
        } else {
            (blend(q, t0), blend(q, t1))
        };
        let big_b = da - db;
        let (d, s) = closest_on_blend(a0 - b0, big_b, s0, s1);
        let when = if big_b.norm_squared() > 0.0 && same_timing {
            When::Blend { q: *q, s, t0, t1 }
        } else {
            When::At(t0)
        };
        return (d, when, d);
    }
    // Different timings: bisection with two proven lower bounds per interval — a Lipschitz
    // one (the peak relative speed) and a second-order one (the relative motion's tangent at
    // the middle, less what the peak relative acceleration can bend it away in half the
    // interval). The second is what keeps long, slow segments cheap: near a flat minimum the
    // first alone keeps splitting intervals that cannot hide anything.
    let peak = |q: &Quintic, d: &Vec3| crate::quintic::PEAK_VEL * d.norm() / q.duration_s;
    let vmax = peak(qa, &da) + peak(qb, &db);
    let peak_acc =
        |q: &Quintic, d: &Vec3| crate::quintic::PEAK_ACC * d.norm() / (q.duration_s * q.duration_s);
    let amax = peak_acc(qa, &da) + peak_acc(qb, &db);
    let pos = |q: &Quintic, p0: &Vec3, d: &Vec3, t: f64| p0 + d * blend(q, t);
    let vel = |q: &Quintic, d: &Vec3, t: f64| {
        let tau = ((t - q.t0) / q.duration_s).clamp(0.0, 1.0);
        d * (30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / q.duration_s)
    };
    let rel = |t: f64| pos(qa, &a0, &da, t) - pos(qb, &b0, &db, t);
    let clearance = |t: f64| rel(t).norm();
    // |r(t)| ≥ |r(m) + r'(m)(t − m)| − amax·(t − m)²/2 on |t − m| ≤ h (Taylor's remainder),
    // and the first term's minimum over the interval is exact (a point to a segment).
    let second_order = |mid: f64, half: f64| {
        let v = vel(qa, &da, mid) - vel(qb, &db, mid);
        let (near, _) = closest_on_blend(rel(mid) - v * half, v * (2.0 * half), 0.0, 1.0);
        near - 0.5 * amax * half * half
    };
    let mut best = (clearance(t0), t0);
    let e = clearance(t1);
    if e < best.0 {
        best = (e, t1);
    }
    let mut lower = f64::INFINITY;
    let mut stack = vec![(t0, t1)];
    while let Some((lo, hi)) = stack.pop() {
        let mid = 0.5 * (lo + hi);
        let c = clearance(mid);
        if c < best.0 {
            best = (c, mid);
        }
        let bound = (c - vmax * (hi - lo) / 2.0).max(second_order(mid, 0.5 * (hi - lo)));
        // Done with an interval when it cannot hold anything closer than the best found so far
        // (so the pair's minimum is exact to 1e-6, and the pair is proven safe when that
        // minimum is ≥ 1), or when it is shorter than 10 µs.
        if bound >= best.0 - 1e-6 {
            lower = lower.min(bound.max(best.0 - 1e-6));
            continue;
        }
        if hi - lo < 1e-5 {
            lower = lower.min(bound);
            continue;
        }
        stack.push((lo, mid));
        stack.push((mid, hi));
    }
    (best.0, When::At(best.1), lower.min(best.0))
}

/// The most the separation's scaling multiplies a length by.
fn scale_max(sep: &Separation) -> f64 {
    1.0 / sep.horizontal_m.min(sep.vertical_m)
}

/// The smallest `|f(x)|` over `[lo, hi]` where `f` (with its derivative, `f_and_slope`) has
/// `|f'| ≤ lip` and `|f''| ≤ curv`: `(minimum, where, proven lower bound)`, exact to 1e-6.
/// Bisection with two lower bounds per interval — Lipschitz (`|f(m)| − lip·h`) and second
/// order (the tangent at the middle, less what the curvature can bend it away in `h`).
fn minimise(
    f_and_slope: impl Fn(f64) -> (Vec3, Vec3),
    lip: f64,
    curv: f64,
    (lo, hi): (f64, f64),
    shortest: f64,
) -> (f64, f64, f64) {
    let norm = |x: f64| f_and_slope(x).0.norm();
    let mut best = (norm(lo), lo);
    let e = norm(hi);
    if e < best.0 {
        best = (e, hi);
    }
    let mut lower = f64::INFINITY;
    let mut stack = vec![(lo, hi)];
    while let Some((a, b)) = stack.pop() {
        let mid = 0.5 * (a + b);
        let half = 0.5 * (b - a);
        let (v, slope) = f_and_slope(mid);
        let c = v.norm();
        if c < best.0 {
            best = (c, mid);
        }
        let (near, _) = closest_on_blend(v - slope * half, slope * (2.0 * half), 0.0, 1.0);
        let bound = (c - lip * half).max(near - 0.5 * curv * half * half);
        if bound >= best.0 - 1e-6 {
            lower = lower.min(bound.max(best.0 - 1e-6));
            continue;
        }
        if b - a < shortest {
            lower = lower.min(bound);
            continue;
        }
        stack.push((a, mid));
        stack.push((mid, b));
    }
    (best.0, best.1, lower.min(best.0))
}

/// A segment in the common-blend form `p0 + d·s + (cos Θs − 1)·u + sin Θs·w` (a straight one
/// has `u = w = 0`), and its Θ.
fn blend_form(q: &Quintic) -> (Vec3, Vec3, Vec3, Vec3, f64) {
    match q.arc() {
        Some(a) => (q.p0, a.d, a.u, a.w, a.angle),
        None => (q.p0, q.p1 - q.p0, Vec3::zeros(), Vec3::zeros(), 0.0),
    }
}

/// Whether two segments move in one common blend: the same timing, and where both turn, the
/// same angle (their relative position is then `P + s·D + (cos Θs − 1)·U + sin Θs·W`).
fn common_blend(qa: &Quintic, qb: &Quintic) -> bool {
    qa.t0 == qb.t0
        && qa.duration_s == qb.duration_s
        && match (qa.turn, qb.turn) {
            (Some(x), Some(y)) => x.angle_rad == y.angle_rad,
            _ => true,
        }
}

/// The pair's clearance when their offset `P + s·D + (cos Θs − 1)·U + sin Θs·W` nearly keeps
/// its length (two drones turning as one rigid body in a metric that is the same across the
/// rotation's plane). With `Q = P − U` the turning part's squared length is `|Q|² + |U|² +
/// (|W|² − |U|²)·sin² + 2Q·U·cos + 2Q·W·sin + 2U·W·sin·cos`, and `|P|² = |Q|² + |U|² + 2Q·U`,
/// so at every blend it is within `E = ||W|² − |U|²| + 4|Q·U| + 2|Q·W| + |U·W|` of `|P|²`; the
/// drift adds at most `|D|`. So `√max(0, |P|² − E) − |D|` is a proven lower bound for any
/// input, in constant time; it is taken when within 1e-9 of `|P|` (planner output, and anything
/// that near rigid), else `None` and the pair is bisected.
fn rigid_clearance((p, d, u, w): (Vec3, Vec3, Vec3, Vec3)) -> Option<(f64, f64)> {
    let q = p - u;
    let e = (w.norm_squared() - u.norm_squared()).abs()
        + 4.0 * q.dot(&u).abs()
        + 2.0 * q.dot(&w).abs()
        + u.dot(&w).abs();
    let c = p.norm();
    let proven = (c * c - e).max(0.0).sqrt() - d.norm();
    (proven >= c - 1e-9 * (1.0 + c)).then_some((c, proven))
}

/// Closest approach of two segments at least one of which turns, on `[t0, t1]` (scaled):
/// over the common blend when they share one ([`common_blend`]), else over time with each
/// segment's peak bounds.
fn narrow_turning(
    qa: &Quintic,
    qb: &Quintic,
    sep: &Separation,
    t0: f64,
    t1: f64,
) -> (f64, When, f64) {
    let k = scale_max(sep);
    if common_blend(qa, qb) {
        let (pa, da, ua, wa, tha) = blend_form(qa);
        let (pb, db, ub, wb, thb) = blend_form(qb);
        let th = if qa.turn.is_some() { tha } else { thb };
        let (p, d, u, w) = (
            sep.scale(&(pa - pb)),
            sep.scale(&(da - db)),
            sep.scale(&(ua - ub)),
            sep.scale(&(wa - wb)),
        );
        if let Some((c, proven)) = rigid_clearance((p, d, u, w)).filter(|_| th != 0.0) {
            // One rigid motion for both: their distance does not change.
            return (c, When::At(t0), proven);
        }
        let rel = |s: f64| {
            let (sn, cs) = (th * s).sin_cos();
            (
                p + d * s + u * (cs - 1.0) + w * sn,
                d + (w * cs - u * sn) * th,
            )
        };
        let bend = u.norm() + w.norm();
        let (s0, s1) = (qa.blend(t0), qa.blend(t1));
        let (s0, s1) = (s0.min(s1), s0.max(s1));
        let (c, s, lower) = minimise(
            rel,
            d.norm() + th.abs() * bend,
            th * th * bend,
            (s0, s1),
            1e-10,
        );
        let when = When::Blend { q: *qa, s, t0, t1 };
        return (c, when, lower);
    }
    // Closed-form bounds (not `peaks`, whose turn bound is tighter but scans the blend on every
    // call): `|v| ≤ L·max s'`, `|a| ≤ ρΘ²·(max s')² + L·max |s''|`.
    let bound = |q: &Quintic| {
        let t = q.duration_s;
        let (l, bend) = q.arc().map_or(((q.p1 - q.p0).norm(), 0.0), |a| {
            (a.path_rate(), a.radius() * a.angle * a.angle)
        });
        let (pv, pa) = (crate::quintic::PEAK_VEL, crate::quintic::PEAK_ACC);
        (pv * l / t * k, (bend * pv * pv + l * pa) / (t * t) * k)
    };
    let ((va, aa), (vb, ab)) = (bound(qa), bound(qb));
    let rel = |t: f64| {
        let (pa, va, _) = qa.eval(t);
        let (pb, vb, _) = qb.eval(t);
        (sep.scale(&(pa - pb)), sep.scale(&(va - vb)))
    };
    let (c, t, lower) = minimise(rel, va + vb, aa + ab, (t0, t1), 1e-5);
    (c, When::At(t), lower)
}

/// When a closest approach happens: a time, or a blend value whose time is only worked out
/// (by bisection) for the approaches that are kept.
#[derive(Debug, Clone, Copy)]
enum When {
    At(f64),
    Blend {
        q: Quintic,
        s: f64,
        t0: f64,
        t1: f64,
    },
}

impl When {
    fn time(self) -> f64 {
        match self {
            When::At(t) => t,
            When::Blend { q, s, t0, t1 } => time_at_blend(&q, s).clamp(t0, t1),
        }
    }
}

/// The closest approach among the nearest pair (by middle position) of drones not parked of
/// every slice: used only when all pairs stay beyond the broad phase's reach.
fn far_closest(plan: &Plan, cuts: &[f64], sep: &Separation, parked: &Parked) -> Approach {
    let n = plan.segments.len();
    let mut best = Approach {
        clearance: f64::INFINITY,
        time_s: 0.0,
        a: 0,
        b: 1,
    };
    for w in cuts.windows(2) {
        let (ta, tb) = (w[0], w[1]);
        if tb - ta <= 1e-12 {
            continue;
        }
        for k in 0..4 {
            let t = ta + (tb - ta) * (k as f64 + 0.5) / 4.0;
            let ids: Vec<usize> = (0..n).filter(|&d| !parked.is_parked(d, ta, tb)).collect();
            let mids: Vec<Vec3> = ids
                .iter()
                .map(|&d| sep.scale(&plan.sample(d, t).position))
                .collect();
            if let Some(mut c) = aeroswarm_types::spatial::closest_pair(&mids) {
                (c.a, c.b) = (ids[c.a], ids[c.b]);
                let seg = |d: usize| {
                    let segs = &plan.segments[d];
                    &segs[segs.partition_point(|q| q.t1() <= t).min(segs.len() - 1)]
                };
                let (cl, when, _) = narrow(seg(c.a), seg(c.b), sep, ta, tb);
                if cl < best.clearance {
                    best = Approach {
                        clearance: cl,
                        time_s: when.time(),
                        a: c.a,
                        b: c.b,
                    };
                }
            }
        }
    }
    best
}

/// Below this clearance (in separations) every approach is measured exactly.
const EXACT_BELOW: f64 = 2.0;

/// One drone on one slice, in scaled space.
struct Mover<'a> {
    q: &'a Quintic,
    /// Scaled start and displacement of its segment.
    a0: Vec3,
    da: Vec3,
    /// Its blend at the slice's ends.
    s0: f64,
    s1: f64,
    /// Where it is at the slice's middle, and how far it strays from there over the slice.
    mid: Vec3,
    reach: f64,
    /// The most it travels over the slice (scaled).
    travel: f64,
}

/// When each drone is parked: at rest on the ground before its first move or after its last.
/// The ground is the limits' `ground_z_m`, but never above the plan's own floor (its lowest
/// point), so a drone is parked only while it rests at the lowest height anything in the plan
/// reaches: no value in a file can exempt a drone in the air.
struct Parked {
    /// Per drone, parked before `.0` and after `.1`.
    windows: Vec<(f64, f64)>,
}

impl Parked {
    fn new(plan: &Plan, ground_z_m: Option<f64>) -> Self {
        let floor = plan
            .segments
            .iter()
            .flatten()
            .map(Quintic::lowest_z)
            .fold(f64::INFINITY, f64::min);
        let windows = plan
            .segments
            .iter()
            .map(|segs| {
                let Some(g) = ground_z_m.map(|g| g.min(floor)) else {
                    return (f64::NEG_INFINITY, f64::INFINITY);
                };
                // At rest means every segment is a hold at exactly the resting point: the
                // first `p0` before the first move, the last `p1` after the last. (Holds that
                // each start a hair above the one before, within the file's 1 µm continuity
                // slack, climb: they are moves.)
                let (s0, s1) = (segs.first().map(|q| q.p0), segs.last().map(|q| q.p1));
                let away = |q: &Quintic, rest: Option<Vec3>| {
                    Some(q.p0) != rest || Some(q.p1) != rest || q.turn.is_some()
                };
                let first = segs
                    .iter()
                    .find(|q| away(q, s0))
                    .map_or(f64::INFINITY, |q| q.t0);
                let last = segs
                    .iter()
                    .rev()
                    .find(|q| away(q, s1))
                    .map_or(f64::NEG_INFINITY, |q| q.t1());
                let on = |p: &Vec3| p.z <= g + 1e-6;
                (
                    if s0.is_some_and(|p| on(&p)) {
                        first
                    } else {
                        f64::NEG_INFINITY
                    },
                    if s1.is_some_and(|p| on(&p)) {
                        last
                    } else {
                        f64::INFINITY
                    },
                )
            })
            .collect();
        Parked { windows }
    }

    fn is_parked(&self, d: usize, t0: f64, t1: f64) -> bool {
        let (before, after) = self.windows[d];
        t1 <= before + 1e-9 || t0 >= after - 1e-9
    }
}

/// The drones of one slice `[t0, t1]`, on segments `index[d]` of their plans, in scaled space:
/// the movers, and the parked drones as points at rest.
struct Slice<'a> {
    /// Drone of each mover.
    ids: Vec<usize>,
    movers: Vec<Mover<'a>>,
    /// Drone and resting point of each parked drone, scaled (for the grid) and as it is
    /// (for a turning mover's exact check, so no rounding of a round trip through the scale).
    parked: Vec<(usize, Vec3, Vec3)>,
    /// The separation the slice is scaled by.
    sep: Separation,
    /// In a mixed fleet's pass for one class of pairs, which pairs it measures.
    filter: Option<&'a PairFilter<'a>>,
}

impl Slice<'_> {
    /// Whether the pair of drones `a` and `b` is measured by this slice's pass.
    fn wants(&self, a: usize, b: usize) -> bool {
        self.filter.is_none_or(|f| f.wants(a, b))
    }
}

/// The pairs of one class of a mixed fleet ([`crate::fleet::PairClass`]): a pass of the sweep
/// in that class's separation measures only them.
struct PairFilter<'a> {
    of_drone: &'a [u16],
    types: usize,
    class: &'a crate::fleet::PairClass,
}

impl PairFilter<'_> {
    fn involves(&self, d: usize) -> bool {
        self.class.involves[usize::from(self.of_drone[d])]
    }
    fn anchor(&self, d: usize) -> bool {
        self.class.anchors[usize::from(self.of_drone[d])]
    }
    fn wants(&self, a: usize, b: usize) -> bool {
        let (ta, tb) = (usize::from(self.of_drone[a]), usize::from(self.of_drone[b]));
        self.class.wants[ta * self.types + tb]
    }
}

fn slice<'a>(
    plan: &'a Plan,
    sep: &Separation,
    t0: f64,
    t1: f64,
    index: &[u32],
    parked: &Parked,
    filter: Option<&'a PairFilter<'a>>,
) -> Slice<'a> {
    let tm = 0.5 * (t0 + t1);
    let n = index.len();
    let mut out = Slice {
        ids: Vec::with_capacity(n),
        movers: Vec::with_capacity(n),
        parked: Vec::new(),
        sep: *sep,
        filter,
    };
    for (d, &k) in index.iter().enumerate() {
        if filter.is_some_and(|f| !f.involves(d)) {
            continue;
        }
        let q = &plan.segments[d][k as usize];
        let a0 = sep.scale(&q.p0);
        let da = sep.scale(&q.p1) - a0;
        let (s0, s1, sm) = (blend(q, t0), blend(q, t1), blend(q, tm));
        let (mid, rate) = if q.turn.is_some() {
            // A turn: within its path rate (scaled) times the blend it covers.
            (sep.scale(&q.at_blend(sm)), q.path_rate() * scale_max(sep))
        } else {
            (a0 + da * sm, da.norm())
        };
        if parked.is_parked(d, t0, t1) {
            out.parked.push((d, mid, q.at_blend(sm)));
            continue;
        }
        // The drone moves along its segment monotonically: over the slice it stays between its
        // positions at t0 and t1, so within max(sm − s0, s1 − sm)·|da| of its middle position.
        let reach = rate * (sm - s0).max(s1 - sm);
        out.ids.push(d);
        out.movers.push(Mover {
            q,
            a0,
            da,
            s0,
            s1,
            mid,
            reach,
            travel: rate * (s1 - s0),
        });
    }
    out
}

/// What one task of the separation check found: the closest approach it measured, the
/// unproven approaches (the worst per mover) and how many pairs it measured.
#[derive(Default)]
struct Found {
    best: Option<Approach>,
    bad: Vec<Approach>,
    checked: usize,
}

/// Gathers a task's measured pairs in memory linear in its movers, however many pairs there
/// are: the closest, and per mover its worst unproven approach.
struct Collector {
    best: Option<(f64, usize, usize, When)>,
    worst: Vec<Option<(f64, usize, usize, When)>>,
    checked: usize,
}

impl Collector {
    fn new(movers: usize) -> Self {
        Collector {
            best: None,
            worst: vec![None; movers],
            checked: 0,
        }
    }

    /// One measured pair `a < b` (drones), filed under mover `key`: clearance `c`, a proven
    /// lower bound on it, and when.
    fn add(&mut self, key: usize, (a, b): (usize, usize), c: f64, proven: f64, when: When) {
        self.checked += 1;
        let better = |o: &Option<(f64, usize, usize, When)>| {
            o.is_none_or(|(oc, oa, ob, _)| (c, a, b) < (oc, oa, ob))
        };
        if better(&self.best) {
            self.best = Some((c, a, b, when));
        }
        // Unproven counts as unsafe: the certificate only says yes with a proof.
        if proven < 1.0 - 1e-9 && better(&self.worst[key]) {
            self.worst[key] = Some((c, a, b, when));
        }
    }

    fn finish(self) -> Found {
        let timed = |(c, a, b, when): (f64, usize, usize, When)| Approach {
            clearance: c,
            time_s: when.time(),
            a,
            b,
        };
        Found {
            best: self.best.map(timed),
            bad: self.worst.into_iter().flatten().map(timed).collect(),
            checked: self.checked,
        }
    }
}

fn ordered(x: usize, y: usize) -> (usize, usize) {
    (x.min(y), x.max(y))
}

/// The closest approach (exact below [`EXACT_BELOW`] separations) and the unproven approaches
/// among the drones of one slice `[t0, t1]`, moving and parked.
///
/// Broad phase: the movers' middle positions bucketed in cells of `EXACT_BELOW` plus twice the
/// largest reach; every pair of neighbouring cells is visited once
/// ([`Grid::for_each_neighbour_pair`]), and a pair goes to
/// the narrow phase only when its middles are closer than `EXACT_BELOW` plus how far the two
/// stray from them on this slice (each drone's own travel, not the fastest drone's). Pairs
/// with one parked drone are measured by [`check_parked`].
fn check_slice(s: &Slice<'_>, sep: &Separation, t0: f64, t1: f64) -> Found {
    let movers = &s.movers;
    let mut col = Collector::new(movers.len());
    let mids: Vec<Vec3> = movers.iter().map(|m| m.mid).collect();
    // Cells as wide as the farthest pair that can need the narrow phase, so that neighbouring
    // cells hold every such pair (slices keep each drone's reach near or below 1).
    let reach_max = movers.iter().map(|m| m.reach).fold(0.0, f64::max);
    let grid = Grid::build(&mids, EXACT_BELOW + 2.0 * reach_max);
    let mut visit = |x: usize, y: usize| {
        let (mx, my) = (&movers[x], &movers[y]);
        let gap = (mx.mid - my.mid).norm() - mx.reach - my.reach;
        if gap >= EXACT_BELOW || !s.wants(s.ids[x], s.ids[y]) {
            return;
        }
        // Exactly the same timing, or the common-blend minimum is not the pair's: a nanosecond
        // of offset at 1 km/s is a micrometre, a tenth of a millimetre separation's 1e-4.
        let same_timing = mx.q.t0 == my.q.t0 && mx.q.duration_s == my.q.duration_s;
        let straight = mx.q.turn.is_none() && my.q.turn.is_none();
        let (c, when, proven) = if same_timing && straight {
            // Both at the common blend s: rel(s) = A + s·B, an exact minimum on [s0, s1].
            let big_b = mx.da - my.da;
            let (c, s) = closest_on_blend(mx.a0 - my.a0, big_b, mx.s0, mx.s1);
            let when = if big_b.norm_squared() > 0.0 {
                When::Blend {
                    q: *mx.q,
                    s,
                    t0,
                    t1,
                }
            } else {
                When::At(t0)
            };
            (c, when, c)
        } else {
            narrow(mx.q, my.q, sep, t0, t1)
        };
        col.add(x.min(y), ordered(s.ids[x], s.ids[y]), c, proven, when);
    };
    match s.filter {
        None => grid.for_each_neighbour_pair(|x, y| visit(x as usize, y as usize)),
        // A class's pass: every pair it measures has an anchor (a drone of the type whose
        // separation the class keeps), so only the anchors look for neighbours: a few large
        // drones among many small ones cost their own neighbours, not every small pair in a
        // cell as wide as their separation.
        Some(f) => {
            for x in (0..movers.len()).filter(|&x| f.anchor(s.ids[x])) {
                let r = EXACT_BELOW + movers[x].reach + reach_max;
                grid.for_each_candidate(&mids[x], r, |y| {
                    if y != x && !(f.anchor(s.ids[y]) && y < x) {
                        visit(x, y);
                    }
                });
            }
        }
    }
    check_parked(s, t0, t1, &mut col);
    col.finish()
}

/// Measures every mover of `[t0, t1]` against the parked drones near it. A parked drone is a
/// point at rest, so the distance to a mover's straight segment is an exact minimum; a pair
/// with only one drone parked is checked like any other (a drone sliding along the ground
/// through a parked one is a collision).
fn check_parked(s: &Slice<'_>, t0: f64, t1: f64, col: &mut Collector) {
    let sep = &s.sep;
    if s.parked.is_empty() || s.movers.is_empty() {
        return;
    }
    let points: Vec<Vec3> = s.parked.iter().map(|p| p.1).collect();
    let Some(bbox) = Aabb::from_points(&points) else {
        return;
    };
    let near = |m: &Mover<'_>| {
        let r = EXACT_BELOW + m.reach;
        (0..3).all(|i| m.mid[i] + r >= bbox.min[i] && m.mid[i] - r <= bbox.max[i])
    };
    if !s.movers.iter().any(near) {
        return;
    }
    let grid = Grid::build(&points, EXACT_BELOW);
    // A class's pass: a mover that is no anchor meets only the parked anchors (a grid of
    // their own), so many small movers never walk a cell of many small parked drones.
    let anchored: Option<(Vec<usize>, Grid)> = s.filter.map(|f| {
        let ks: Vec<usize> = (0..s.parked.len())
            .filter(|&k| f.anchor(s.parked[k].0))
            .collect();
        let pts: Vec<Vec3> = ks.iter().map(|&k| points[k]).collect();
        (ks, Grid::build(&pts, EXACT_BELOW))
    });
    for (x, m) in s.movers.iter().enumerate() {
        if !near(m) {
            continue;
        }
        let mut each = |k: usize| {
            let (d, p, world) = s.parked[k];
            if !s.wants(s.ids[x], d) {
                return;
            }
            if m.q.turn.is_some() {
                // The parked drone as a hold with the mover's timing: one common blend.
                let rest = Quintic {
                    p0: world,
                    p1: world,
                    turn: None,
                    ..*m.q
                };
                let (c, when, proven) = narrow_turning(m.q, &rest, sep, t0, t1);
                col.add(x, ordered(s.ids[x], d), c, proven, when);
                return;
            }
            let (c, at) = closest_on_blend(m.a0 - p, m.da, m.s0, m.s1);
            let when = if m.da.norm_squared() > 0.0 {
                When::Blend {
                    q: *m.q,
                    s: at,
                    t0,
                    t1,
                }
            } else {
                When::At(t0)
            };
            col.add(x, ordered(s.ids[x], d), c, c, when);
        };
        let r = EXACT_BELOW + m.reach;
        match (&anchored, s.filter) {
            (Some((ks, g)), Some(f)) if !f.anchor(s.ids[x]) => {
                g.for_each_candidate(&m.mid, r, |j| each(ks[j]));
            }
            _ => grid.for_each_candidate(&m.mid, r, each),
        }
    }
}

/// Checks a plan; see the module documentation for the method and its guarantee. Limits that
/// fail [`Envelope::check`] give an uncertified certificate that says which.
pub fn certify(plan: &Plan, limits: &Envelope) -> Certificate {
    certify_with(plan, limits, true)
}

/// Peaks of speed and acceleration over the plan, and the limit and geofence violations.
fn limit_violations(plan: &Plan, limits: &Envelope) -> ([f64; 3], Vec<Violation>) {
    let mut violations: Vec<Violation> = Vec::new();
    let (mut vh_max, mut vz_max, mut a_max) = (0.0f64, 0.0f64, 0.0f64);
    for (d, segs) in plan.segments.iter().enumerate() {
        // A mixed fleet's drone keeps its type's limits (never above the fleet's: the table
        // is checked against them), and a ground robot the ground.
        let own = limits.limits_of(d);
        let ground = limits.ground_z_m.filter(|_| limits.is_ground(d));
        for q in segs {
            let (h, v, a) = q.peaks();
            vh_max = vh_max.max(h);
            vz_max = vz_max.max(v);
            a_max = a_max.max(a);
            if let Some(g) = ground {
                // A straight segment's height is between its ends'; a turn's within its
                // bounds (exact about the vertical).
                let (lo, hi) = if q.turn.is_none() {
                    (q.p0.z.min(q.p1.z), q.p0.z.max(q.p1.z))
                } else {
                    let b = q.bounds();
                    (b.min.z, b.max.z)
                };
                violations.extend(off_ground(d, q.t0, [lo, hi].into_iter(), g));
            }
            for (what, value, limit) in [
                ("speed_horizontal", h, own.max_speed_horizontal_mps),
                ("speed_vertical", v, own.max_speed_vertical_mps),
                ("acceleration", a, own.max_accel_mps2),
            ] {
                if value > limit * (1.0 + 1e-9) {
                    violations.push(Violation::Limit {
                        what: what.to_string(),
                        drone: d,
                        time_s: q.t0,
                        value,
                        limit,
                    });
                }
            }
            // A straight segment stays in the box of its ends; a turn in its bounds' box,
            // whose corners stand for it (a conservative check, to the bounds' centimetre).
            let corners = if q.turn.is_some() {
                let b = q.bounds();
                [b.min, b.max]
            } else {
                [q.p0, q.p1]
            };
            for p in corners {
                let outside = limits.geofence.is_some_and(|g| !g.contains(&p))
                    || p.z > limits.altitude_ceiling_m;
                if outside {
                    violations.push(Violation::Geofence {
                        drone: d,
                        time_s: q.t0,
                        position: [p.x, p.y, p.z],
                    });
                    break;
                }
            }
        }
    }
    ([vh_max, vz_max, a_max], violations)
}

/// A ground robot's piece starting at `time_s` whose heights (`z`, bounding it) leave the
/// ground `g` by more than a micrometre, as a violation; the segment and the Bézier
/// certificates share it.
pub(crate) fn off_ground(
    drone: usize,
    time_s: f64,
    z: impl Iterator<Item = f64>,
    g: f64,
) -> Option<Violation> {
    let off = z.map(|z| (z - g).abs()).fold(0.0, f64::max);
    (off > 1e-6).then(|| Violation::Limit {
        what: "ground".to_string(),
        drone,
        time_s,
        value: off,
        limit: 0.0,
    })
}

/// Most slices one window between segment boundaries is cut into. Past it slices are longer
/// and each drone's reach on them larger: the check stays exact (the broad phase uses each
/// drone's own reach), it only measures more pairs. Bounds the work a hostile file with a
/// huge flight can ask for before anything is measured.
const MAX_SLICES_PER_WINDOW: usize = 4096;
/// Tasks (and window indices, in drone entries) gathered before a batch is checked: memory
/// stays bounded however many windows a plan has.
const TASKS_PER_BATCH: usize = 1 << 18;
const INDEX_ENTRIES_PER_BATCH: usize = 1 << 25;

/// What the separation sweep found over the whole plan.
struct Sweep {
    best: Approach,
    bad: Vec<Approach>,
    pairs_checked: usize,
    legs_by_theorem: usize,
}

/// Tasks of windows waiting to be checked, and each window's segment index per drone.
#[derive(Default)]
struct Batch {
    windows: Vec<Vec<u32>>,
    tasks: Vec<Task>,
}

/// The separation over every window between segment boundaries, in batches of parallel tasks.
fn sweep(
    plan: &Plan,
    sep: &Separation,
    cuts: &[f64],
    parked: &Parked,
    by_theorem: bool,
    filter: Option<&PairFilter<'_>>,
) -> Sweep {
    let n = plan.segments.len();
    let mut out = Sweep {
        best: Approach {
            clearance: f64::INFINITY,
            time_s: 0.0,
            a: 0,
            b: 1.min(n.saturating_sub(1)),
        },
        bad: Vec::new(),
        pairs_checked: 0,
        legs_by_theorem: 0,
    };
    if n < 2 {
        return out;
    }
    let mut batch = Batch::default();
    for w in cuts.windows(2) {
        let (ta, tb) = (w[0], w[1]);
        if tb - ta <= 1e-12 {
            continue;
        }
        let tm = 0.5 * (ta + tb);
        let index: Vec<u32> = plan
            .segments
            .iter()
            .map(|segs| segs.partition_point(|q| q.t1() <= tm).min(segs.len() - 1) as u32)
            .collect();
        plan_window(
            plan,
            (sep, filter),
            (ta, tb),
            index,
            parked,
            by_theorem,
            &mut batch,
            &mut out,
        );
        if batch.tasks.len() >= TASKS_PER_BATCH
            || batch.windows.len() * n >= INDEX_ENTRIES_PER_BATCH
        {
            run_batch(
                plan,
                (sep, filter),
                parked,
                std::mem::take(&mut batch),
                &mut out,
            );
        }
    }
    run_batch(plan, (sep, filter), parked, batch, &mut out);
    // When no pair ever comes within the broad phase's reach, report the closest approach
    // among each slice's nearest pair instead: safe either way. (A class's pass leaves that
    // to the whole fleet's.)
    if !out.best.clearance.is_finite() && filter.is_none() {
        out.best = far_closest(plan, cuts, sep, parked);
    }
    out
}

/// Cuts one window into tasks: the whole window when it is a synchronised leg settled by
/// CAPT's pairwise argument (see `capt`), else slices in which no drone moves more than one
/// (scaled) separation.
#[allow(clippy::too_many_arguments)]
fn plan_window(
    plan: &Plan,
    (sep, filter): (&Separation, Option<&PairFilter<'_>>),
    (ta, tb): (f64, f64),
    index: Vec<u32>,
    parked: &Parked,
    by_theorem: bool,
    batch: &mut Batch,
    out: &mut Sweep,
) {
    let s = slice(plan, sep, ta, tb, &index, parked, filter);
    let w = batch.windows.len();
    batch.windows.push(index);
    // One common blend for the whole leg: every mover on a segment of exactly the same timing.
    let synchronised = s.movers.first().is_none_or(|f| {
        (f.q.t0 - ta).abs() <= 1e-9
            && (f.q.t1() - tb).abs() <= 1e-9
            && s.movers
                .iter()
                .all(|m| m.q.t0 == f.q.t0 && m.q.duration_s == f.q.duration_s && m.q.turn.is_none())
    });
    let proof = plan
        .proofs
        .iter()
        .find(|p| (p.t0 - ta).abs() <= 1e-9 && (p.t0 + p.duration_s - tb).abs() <= 1e-9);
    if let Some(delta) = (by_theorem && synchronised && filter.is_none())
        .then(|| capt::pairwise_bound(&s.movers, &s.ids, proof))
        .flatten()
    {
        batch.tasks.push(Task::Leg(ta, tb, w, delta));
        out.legs_by_theorem += 1;
        return;
    }
    let travel = s.movers.iter().map(|m| m.travel).fold(0.0, f64::max);
    let k = (travel.ceil() as usize).clamp(1, MAX_SLICES_PER_WINDOW);
    for i in 0..k {
        let t0 = ta + (tb - ta) * i as f64 / k as f64;
        let t1 = ta + (tb - ta) * (i + 1) as f64 / k as f64;
        batch.tasks.push(Task::Slice(t0, t1, w));
    }
}

/// Checks a batch's tasks in parallel and folds what they found into `out`.
fn run_batch(
    plan: &Plan,
    (sep, filter): (&Separation, Option<&PairFilter<'_>>),
    parked: &Parked,
    batch: Batch,
    out: &mut Sweep,
) {
    let found: Vec<Found> = batch
        .tasks
        .par_iter()
        .map(|task| match *task {
            Task::Slice(t0, t1, w) => {
                let s = slice(plan, sep, t0, t1, &batch.windows[w], parked, filter);
                check_slice(&s, sep, t0, t1)
            }
            Task::Leg(t0, t1, w, delta) => {
                let s = slice(plan, sep, t0, t1, &batch.windows[w], parked, filter);
                capt::proven_leg(&s, delta, t0, t1)
            }
        })
        .collect();
    for f in found {
        out.pairs_checked += f.checked;
        if let Some(ap) = f.best
            && ap.clearance < out.best.clearance
        {
            out.best = ap;
        }
        out.bad.extend(f.bad);
    }
}

/// [`certify`]; with `by_theorem` false every window is swept (the tests' reference).
pub(crate) fn certify_with(plan: &Plan, limits: &Envelope, by_theorem: bool) -> Certificate {
    let n = plan.segments.len();
    let sep = limits.separation;
    if let Err(e) = limits.check() {
        return refused(plan, limits, e);
    }
    if let Some(v) = limits.vehicles.as_ref().filter(|v| v.of_drone.len() != n) {
        let e = LimitError {
            field: "vehicles",
            message: format!(
                "`of_drone` names {} drones, the plan has {n}",
                v.of_drone.len()
            ),
        };
        return refused(plan, limits, e);
    }
    let ([vh_max, vz_max, a_max], mut violations) = limit_violations(plan, limits);
    let (no_fly_distance_m, no_fly) = no_fly_violations(plan, limits);
    violations.extend(no_fly);
    let (max_yaw_rate_rad_s, yaw) = yaw_violations(plan, limits);
    violations.extend(yaw);

    // Boundaries where some drone changes segment.
    let mut cuts: Vec<f64> = plan
        .segments
        .iter()
        .flatten()
        .flat_map(|q| [q.t0, q.t1()])
        .collect();
    cuts.push(0.0);
    cuts.push(plan.duration_s);
    cuts.sort_by(f64::total_cmp);
    cuts.dedup_by(|a, b| (*a - *b).abs() < 1e-9);

    let parked = Parked::new(plan, limits.ground_z_m);
    let Sweep {
        mut best,
        mut bad,
        mut pairs_checked,
        legs_by_theorem,
    } = sweep(plan, &sep, &cuts, &parked, by_theorem, None);
    // A mixed fleet: every pair was measured against the smallest separation above; the pairs
    // that keep more are measured again, a pass per class in its own separation's space (never
    // by a proof, whose potentials are in the smallest's). Their clearances are against their
    // own separations, so the closest approach is the smallest clearance of all.
    let mut pair_classes = Vec::new();
    if let Some(v) = &limits.vehicles {
        for class in v.classes_above(&sep) {
            let filter = PairFilter {
                of_drone: &v.of_drone,
                types: v.types.len(),
                class: &class,
            };
            let more = sweep(
                plan,
                &class.separation,
                &cuts,
                &parked,
                false,
                Some(&filter),
            );
            pairs_checked += more.pairs_checked;
            let b = more.best;
            let t = v.types.len();
            pair_classes.push(ClassApproach {
                types: (0..t * t)
                    .filter(|&k| class.wants[k] && k / t <= k % t)
                    .map(|k| format!("{}–{}", v.types[k / t].name, v.types[k % t].name))
                    .collect(),
                separation: class.separation,
                min_clearance: b.clearance,
                min_separation_m: if b.clearance.is_finite() {
                    (plan.sample(b.a, b.time_s).position - plan.sample(b.b, b.time_s).position)
                        .norm()
                } else {
                    f64::INFINITY
                },
                closest_pair: [b.a, b.b],
                closest_time_s: b.time_s,
            });
            if b.clearance < best.clearance {
                best = b;
            }
            bad.extend(more.bad);
        }
    }
    worst_per_pair(&mut bad, |x| ((x.a, x.b), x.clearance));
    let sep_violations: Vec<Violation> = bad
        .iter()
        .map(|ap| {
            let d = (plan.sample(ap.a, ap.time_s).position - plan.sample(ap.b, ap.time_s).position)
                .norm();
            Violation::Separation {
                drones: [ap.a, ap.b],
                time_s: ap.time_s,
                clearance: ap.clearance,
                distance_m: d,
            }
        })
        .collect();
    let violation_count = sep_violations.len() + violations.len();
    let mut all = sep_violations;
    all.extend(violations);
    all.truncate(1000);
    // No pair to measure at all (one drone, or every pair parked): nothing comes close.
    let min_sep = if n >= 2 && best.clearance.is_finite() {
        (plan.sample(best.a, best.time_s).position - plan.sample(best.b, best.time_s).position)
            .norm()
    } else {
        f64::INFINITY
    };
    Certificate {
        certified: violation_count == 0,
        min_separation_m: min_sep,
        min_clearance: best.clearance,
        closest_pair: [best.a, best.b],
        closest_time_s: best.time_s,
        max_speed_horizontal_mps: vh_max,
        max_speed_vertical_mps: vz_max,
        max_accel_mps2: a_max,
        separation: sep,
        limits: limits.certified_part(),
        violations: all,
        violation_count,
        pairs_checked,
        legs_by_theorem,
        no_fly_distance_m,
        max_yaw_rate_rad_s,
        pair_classes,
    }
}

/// The headings' peak rate and what is wrong with them: each track a continuous profile over
/// the show ([`crate::yaw::check`]) within `max_yaw_rate_rad_s`, which a plan with headings
/// must have.
fn yaw_violations(plan: &Plan, limits: &Envelope) -> (Option<f64>, Vec<Violation>) {
    // A plan without headings (the planner's own transitions checked alone, or a show without
    // them) has nothing to check here; a file that lost its tracks is refused when read.
    if plan.yaw.is_empty() {
        return (None, Vec::new());
    }
    let Some(limit) = limits.max_yaw_rate_rad_s else {
        return (
            None,
            vec![Violation::Yaw {
                drone: 0,
                time_s: 0.0,
                message: "the plan has headings but the limits no `max_yaw_rate_rad_s`".into(),
            }],
        );
    };
    let (peak, problems) =
        crate::yaw::check(&plan.yaw, plan.segments.len(), plan.duration_s, limit);
    let violations = problems
        .into_iter()
        .map(|p| match p.what.as_str() {
            "yaw_rate" => Violation::Limit {
                what: p.what,
                drone: p.drone,
                time_s: p.time_s,
                value: p.value,
                limit: p.limit,
            },
            _ => Violation::Yaw {
                drone: p.drone,
                time_s: p.time_s,
                message: p.message,
            },
        })
        .collect();
    (Some(peak), violations)
}

/// Every drone's distance from the no-fly volumes over each segment: a straight quintic moves
/// along the line between its ends, so the path's distance from each volume is exact
/// ([`aeroswarm_types::obstacles::Obstacle::path_distance`]); a turn's is bounded along its
/// chords ([`path_distance`]). The smallest distance and one
/// violation per drone and volume (its closest moment) where it is below the clearance.
fn no_fly_violations(plan: &Plan, limits: &Envelope) -> (Option<f64>, Vec<Violation>) {
    let Some(nf) = &limits.no_fly else {
        return (None, Vec::new());
    };
    // A polygon that is not convex is cut into triangles once, for every segment.
    let parts: Vec<Vec<aeroswarm_types::obstacles::Obstacle>> =
        nf.volumes.iter().map(|v| v.convex_parts()).collect();
    let found: Vec<(f64, Vec<Violation>)> = plan
        .segments
        .par_iter()
        .enumerate()
        .map(|(d, segs)| {
            let mut nearest = f64::INFINITY;
            let mut worst: Vec<Option<(f64, f64)>> = vec![None; nf.volumes.len()];
            for q in segs {
                let path = if q.turn.is_some() {
                    q.bounds()
                } else {
                    Aabb {
                        min: q.p0.inf(&q.p1),
                        max: q.p0.sup(&q.p1),
                    }
                };
                for (k, v) in nf.volumes.iter().enumerate() {
                    let b = v.bounds();
                    let gap = (b.min - path.max)
                        .sup(&(path.min - b.max))
                        .sup(&Vec3::zeros());
                    if gap.norm() > nf.clearance_m.max(nearest) {
                        continue;
                    }
                    let (lower, s, at) = path_distance(q, &parts[k]);
                    nearest = nearest.min(at);
                    if lower < nf.clearance_m && worst[k].is_none_or(|w| at < w.0) {
                        let t = if q.is_hold() {
                            q.t0
                        } else {
                            time_at_blend(q, s)
                        };
                        worst[k] = Some((at, t));
                    }
                }
            }
            (nearest, no_fly_of_drone(d, &worst, nf.clearance_m))
        })
        .collect();
    let (nearest, bad) = no_fly_gathered(found);
    (Some(nearest), bad)
}

/// A segment's distance from a volume's convex parts: `(proven lower bound, blend, distance
/// there)`. Exact for a straight segment; a turn by its chords, each bound lowered by how far
/// the chords stray from the path ([`Quintic::chords`]).
fn path_distance(q: &Quintic, parts: &[aeroswarm_types::obstacles::Obstacle]) -> (f64, f64, f64) {
    if q.turn.is_none() {
        return aeroswarm_types::obstacles::path_distance(parts, q.p0, q.p1);
    }
    let (ss, err) = q.chords(1e-3, 1024);
    let mut best = (f64::INFINITY, 0.0, f64::INFINITY);
    for w in ss.windows(2) {
        let (lower, f, _) =
            aeroswarm_types::obstacles::path_distance(parts, q.at_blend(w[0]), q.at_blend(w[1]));
        let s = w[0] + (w[1] - w[0]) * f;
        if lower - err < best.0 {
            let at = parts
                .iter()
                .map(|c| c.distance(q.at_blend(s)))
                .fold(f64::INFINITY, f64::min);
            best = ((lower - err).max(0.0), s, at);
        }
    }
    best
}

/// One entry per pair (`key` gives its pair and clearance): its worst moment, the worst pairs
/// first.
pub(crate) fn worst_per_pair<T>(bad: &mut Vec<T>, key: impl Fn(&T) -> ((usize, usize), f64)) {
    bad.sort_by(|x, y| {
        let ((px, cx), (py, cy)) = (key(x), key(y));
        px.cmp(&py).then(cx.total_cmp(&cy))
    });
    bad.dedup_by_key(|x| key(x).0);
    bad.sort_by(|x, y| key(x).1.total_cmp(&key(y).1));
}

/// Drone `d`'s no-fly violations: `worst[k]` is its closest `(distance, time)` to volume `k`
/// when below the clearance.
pub(crate) fn no_fly_of_drone(
    d: usize,
    worst: &[Option<(f64, f64)>],
    clearance_m: f64,
) -> Vec<Violation> {
    worst
        .iter()
        .enumerate()
        .filter_map(|(k, w)| {
            w.map(|(distance_m, time_s)| Violation::NoFly {
                drone: d,
                time_s,
                volume: k,
                distance_m,
                clearance_m,
            })
        })
        .collect()
}

/// Every drone's `(nearest distance, violations)` as the fleet's nearest and all violations.
pub(crate) fn no_fly_gathered(found: Vec<(f64, Vec<Violation>)>) -> (f64, Vec<Violation>) {
    let nearest = found.iter().map(|f| f.0).fold(f64::INFINITY, f64::min);
    (nearest, found.into_iter().flat_map(|f| f.1).collect())
}

/// The certificate of limits that cannot be certified against: not certified, nothing measured.
fn refused(plan: &Plan, limits: &Envelope, e: LimitError) -> Certificate {
    Certificate {
        certified: false,
        min_separation_m: f64::NAN,
        min_clearance: f64::NAN,
        closest_pair: [0, 1.min(plan.segments.len().saturating_sub(1))],
        closest_time_s: 0.0,
        max_speed_horizontal_mps: f64::NAN,
        max_speed_vertical_mps: f64::NAN,
        max_accel_mps2: f64::NAN,
        separation: limits.separation,
        limits: limits.certified_part(),
        violations: vec![Violation::InvalidLimits {
            field: e.field.to_string(),
            message: e.message,
        }],
        violation_count: 1,
        pairs_checked: 0,
        legs_by_theorem: 0,
        no_fly_distance_m: None,
        max_yaw_rate_rad_s: None,
        pair_classes: Vec::new(),
    }
}

/// One unit of the separation check, run in parallel with the others.
enum Task {
    /// Sweep the slice `[t0, t1]` of window `w`.
    Slice(f64, f64, usize),
    /// Settle the synchronised leg `[t0, t1]` (window `w`) whose pairs have `A·B ≥ −δ`.
    Leg(f64, f64, usize, f64),
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::timeline::Plan;

    fn plan_of(segments: Vec<Vec<Quintic>>) -> Plan {
        let duration_s = segments
            .iter()
            .flatten()
            .map(|q| q.t1())
            .fold(0.0, f64::max);
        Plan {
            segments,
            phases: Vec::new(),
            duration_s,
            proofs: Vec::new(),
            yaw: Vec::new(),
        }
    }

    fn limits(sep: Separation) -> Envelope {
        Envelope {
            separation: sep,
            max_speed_horizontal_mps: 100.0,
            max_speed_vertical_mps: 100.0,
            max_accel_mps2: 100.0,
            geofence: None,
            altitude_ceiling_m: 1000.0,
            ground_z_m: None,
            altitude_floor_m: None,
            no_fly: None,
            max_yaw_rate_rad_s: None,
            vehicles: None,
        }
    }

    /// A drone flying through a box is caught at the moment it is deepest, one passing beside
    /// it keeps the distance the geometry gives, and the smallest distance is reported.
    #[test]
    fn no_fly_volumes_are_kept_over_continuous_time() {
        let wall = aeroswarm_types::obstacles::Obstacle::Box {
            min: [4.0, -1.0, 0.0],
            max: [6.0, 1.0, 20.0],
        };
        let mut env = limits(Separation::sphere(1.0));
        env.no_fly = Some(crate::envelope::NoFly {
            clearance_m: 1.0,
            volumes: vec![wall],
        });
        let plan = |y: f64| Plan {
            segments: vec![vec![q(0.0, 10.0, [0.0, y, 5.0], [10.0, y, 5.0])]],
            phases: Vec::new(),
            duration_s: 10.0,
            proofs: Vec::new(),
            yaw: Vec::new(),
        };
        let c = certify(&plan(0.0), &env);
        assert!(!c.certified);
        match &c.violations[..] {
            [
                Violation::NoFly {
                    drone: 0,
                    volume: 0,
                    distance_m,
                    time_s,
                    ..
                },
            ] => {
                assert_eq!(*distance_m, 0.0);
                // Inside from x = 4 to 6: the blend is ½ at t = 5 s, within the wall.
                let x = q(0.0, 10.0, [0.0, 0.0, 5.0], [10.0, 0.0, 5.0])
                    .eval(*time_s)
                    .0
                    .x;
                assert!((4.0..=6.0).contains(&x), "{time_s} s at x = {x}");
            }
            v => panic!("{v:?}"),
        }
        let c = certify(&plan(3.5), &env);
        assert!(c.certified, "{:?}", c.violations);
        assert!((c.no_fly_distance_m.unwrap() - 2.5).abs() < 1e-9);
    }

    fn q(t0: f64, d: f64, p0: [f64; 3], p1: [f64; 3]) -> Quintic {
        Quintic {
            t0,
            duration_s: d,
            p0: Vec3::from(p0),
            p1: Vec3::from(p1),
            turn: None,
        }
    }

    /// The smallest distance by sampling at 1 kHz: the reference the certificate must not beat.
    fn sampled_min(p: &Plan) -> f64 {
        let n = p.segments.len();
        let mut best = f64::INFINITY;
        let steps = (p.duration_s * 1000.0).ceil() as usize;
        for k in 0..=steps {
            let t = p.duration_s * k as f64 / steps as f64;
            let pos: Vec<Vec3> = (0..n).map(|d| p.sample(d, t).position).collect();
            best = best.min(aeroswarm_types::spatial::min_spacing(&pos));
        }
        best
    }

    #[test]
    fn a_crossing_between_samples_is_caught() {
        // Two drones cross 0.4 m apart at t = 5.15 s, between any 10 Hz samples.
        let p = plan_of(vec![
            vec![q(0.0, 10.3, [-10.0, 0.0, 10.0], [10.0, 0.0, 10.0])],
            vec![q(0.0, 10.3, [0.0, -10.0, 10.4], [0.0, 10.0, 10.4])],
        ]);
        let c = certify(&p, &limits(Separation::sphere(1.5)));
        assert!(!c.certified);
        assert!(
            (c.min_separation_m - 0.4).abs() < 1e-9,
            "{}",
            c.min_separation_m
        );
        assert!(
            (c.closest_time_s - 5.15).abs() < 1e-6,
            "{}",
            c.closest_time_s
        );
        assert!(matches!(
            c.violations[0],
            Violation::Separation { drones: [0, 1], .. }
        ));
        // A check at 1 Hz samples (a typical exported rate) would see them 0.8 m apart or more.
        let at_samples = (0..=10)
            .map(|k| (p.sample(0, k as f64).position - p.sample(1, k as f64).position).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(at_samples > 0.8, "{at_samples}");
    }

    #[test]
    fn staggered_starts_are_bounded_by_bisection() {
        let p = plan_of(vec![
            vec![q(0.0, 8.0, [-10.0, 0.0, 10.0], [10.0, 0.0, 10.0])],
            vec![
                q(0.0, 0.37, [0.0, -10.0, 10.3], [0.0, -10.0, 10.3]),
                q(0.37, 8.0, [0.0, -10.0, 10.3], [0.0, 10.0, 10.3]),
            ],
        ]);
        let c = certify(&p, &limits(Separation::sphere(1.5)));
        let reference = sampled_min(&p);
        assert!(!c.certified);
        assert!(
            c.min_separation_m <= reference + 1e-6,
            "{} vs {reference}",
            c.min_separation_m
        );
        assert!(
            c.min_separation_m >= reference - 1e-2,
            "{} vs {reference}",
            c.min_separation_m
        );
    }

    #[test]
    fn downwash_ellipsoid_is_stricter_than_a_sphere() {
        // One drone hovering 2 m straight above another.
        let p = plan_of(vec![
            vec![q(0.0, 5.0, [0.0, 0.0, 10.0], [0.0, 0.0, 10.0])],
            vec![q(0.0, 5.0, [0.0, 0.0, 12.0], [0.0, 0.0, 12.0])],
        ]);
        assert!(certify(&p, &limits(Separation::sphere(1.5))).certified);
        let c = certify(
            &p,
            &limits(Separation {
                horizontal_m: 1.5,
                vertical_m: 3.0,
            }),
        );
        assert!(!c.certified);
        assert!((c.min_clearance - 2.0 / 3.0).abs() < 1e-9);
    }

    #[test]
    fn limits_and_geofence_are_checked() {
        let p = plan_of(vec![
            vec![q(0.0, 1.0, [0.0, 0.0, 10.0], [30.0, 0.0, 10.0])],
            vec![q(0.0, 1.0, [0.0, 50.0, 10.0], [0.0, 50.0, 10.0])],
        ]);
        let mut l = limits(Separation::sphere(1.5));
        l.max_speed_horizontal_mps = 10.0;
        l.geofence = Some(Aabb {
            min: Vec3::new(-20.0, -20.0, 0.0),
            max: Vec3::new(20.0, 60.0, 50.0),
        });
        let c = certify(&p, &l);
        assert!(!c.certified);
        assert!(c.violations.iter().any(|v| matches!(
            v,
            Violation::Limit {
                what,
                drone: 0,
                ..
            } if what == "speed_horizontal"
        )));
        assert!(
            c.violations
                .iter()
                .any(|v| matches!(v, Violation::Geofence { drone: 0, .. }))
        );
        assert!((c.max_speed_horizontal_mps - 1.875 * 30.0).abs() < 1e-9);
    }

    use proptest::prelude::*;

    /// One synchronised leg `starts[d] → goals[order[d]]` over 4 s, then the same formation
    /// scaled ×1.3 about a point (an affine leg).
    fn synchronised(starts: &[[f64; 3]], goals: &[[f64; 3]], order: &[usize]) -> Plan {
        plan_of(
            starts
                .iter()
                .enumerate()
                .map(|(d, s)| {
                    let g = goals[order[d]];
                    let far = [g[0] * 1.3 + 1.0, g[1] * 1.3 - 2.0, g[2] * 1.3];
                    vec![q(0.0, 4.0, *s, g), q(4.0, 3.0, g, far)]
                })
                .collect(),
        )
    }

    #[test]
    fn a_proven_leg_is_settled_by_the_theorem_and_agrees_with_the_sweep() {
        use crate::assign::{Assigner, Exact};
        let starts: Vec<[f64; 3]> = (0..60)
            .map(|i| [(i % 8) as f64 * 1.6, (i / 8) as f64 * 1.6, 0.0])
            .collect();
        let goals: Vec<[f64; 3]> = (0..60)
            .map(|i| {
                let a = i as f64 * std::f64::consts::TAU / 60.0;
                [12.0 * a.cos(), 12.0 * a.sin(), 8.0 + (i % 3) as f64 * 1.6]
            })
            .collect();
        let v = |p: &[[f64; 3]]| p.iter().map(|&x| Vec3::from(x)).collect::<Vec<_>>();
        let a = Exact::default().assign(&v(&starts), &v(&goals)).unwrap();
        let order: Vec<usize> = a.slot_of_drone.iter().map(|s| s.unwrap()).collect();
        let duals = a.duals.unwrap();
        let sep = Separation::sphere(1.5);
        let mut p = synchronised(&starts, &goals, &order);
        p.proofs.push(LegProof {
            t0: 0.0,
            duration_s: 4.0,
            start: duals.drone.iter().map(|x| x / 2.25).collect(),
            goal: order.iter().map(|&s| duals.slot[s] / 2.25).collect(),
        });
        let fast = certify(&p, &limits(sep));
        let swept = certify_with(&p, &limits(sep), false);
        assert_eq!(
            fast.legs_by_theorem, 2,
            "the assignment leg and the scaling leg"
        );
        assert_eq!(swept.legs_by_theorem, 0);
        assert_eq!(fast.certified, swept.certified);
        assert!((fast.min_clearance - swept.min_clearance).abs() < 1e-9);
        // Without the proof only the scaling leg is settled by the theorem.
        p.proofs.clear();
        assert_eq!(certify(&p, &limits(sep)).legs_by_theorem, 1);
    }

    #[test]
    fn a_leg_with_one_drone_flying_or_none_is_settled_without_pairs() {
        // Both wait on the ground (parked: no pair to check), then drone 0 climbs and holds
        // while drone 1 stays parked (one drone flying).
        let p = plan_of(vec![
            vec![
                q(0.0, 1.0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
                q(1.0, 2.0, [0.0, 0.0, 0.0], [0.0, 0.0, 5.0]),
                q(3.0, 1.0, [0.0, 0.0, 5.0], [0.0, 0.0, 5.0]),
            ],
            vec![q(0.0, 4.0, [2.0, 0.0, 0.0], [2.0, 0.0, 0.0])],
        ]);
        let mut l = limits(Separation::sphere(1.5));
        l.ground_z_m = Some(0.0);
        let c = certify(&p, &l);
        assert!(c.certified, "{c:?}");
        assert!(c.legs_by_theorem >= 1);
        // The climbing drone is measured against the parked one: 1 m beside it is too close.
        let mut p = p;
        for s in &mut p.segments[1] {
            s.p0.x = 1.0;
            s.p1.x = 1.0;
        }
        let c = certify(&p, &l);
        assert!(!c.certified);
        assert!(
            (c.min_separation_m - 1.0).abs() < 1e-12,
            "{}",
            c.min_separation_m
        );
        assert_eq!(c.closest_pair, [0, 1]);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// Whatever potentials a plan carries (random ones here: most are rejected, the
        /// feasible ones prove only a weak bound) and whatever the assignment, the theorem's
        /// answer is the sweep's: the same verdict and, below two separations, the same
        /// minimum clearance.
        #[test]
        fn no_proof_can_hide_an_approach(
            starts in prop::collection::vec(prop::array::uniform3(-6.0..6.0f64), 2..24),
            goals in prop::collection::vec(prop::array::uniform3(-6.0..6.0f64), 24),
            shuffle in prop::collection::vec(0usize..1000, 24),
            potentials in prop::collection::vec(-20.0..20.0f64, 48),
            zero in any::<bool>(),
        ) {
            let n = starts.len();
            let mut order: Vec<usize> = (0..n).collect();
            order.sort_by_key(|&i| shuffle[i]);
            let mut p = synchronised(&starts, &goals, &order);
            p.proofs.push(LegProof {
                t0: 0.0,
                duration_s: 4.0,
                start: (0..n).map(|d| if zero { 0.0 } else { potentials[d] }).collect(),
                goal: (0..n).map(|d| if zero { 0.0 } else { potentials[24 + d] }).collect(),
            });
            let sep = Separation { horizontal_m: 1.5, vertical_m: 2.5 };
            let fast = certify(&p, &limits(sep));
            let swept = certify_with(&p, &limits(sep), false);
            prop_assert!(fast.legs_by_theorem >= 1);
            let sep_s = |p: [f64; 3]| Vec3::new(p[0] / 1.5, p[1] / 1.5, p[2] / 2.5);
            let r_max = (0..n)
                .map(|d| (sep_s(goals[order[d]]) - sep_s(starts[d])).norm_squared())
                .fold(0.0, f64::max);
            if zero && r_max < capt::MAX_DELTA * 0.99 {
                // Zero potentials are always feasible (a weak proof, but a proof), and used
                // while the bound they give is not weaker than a sweep's reach.
                prop_assert_eq!(fast.legs_by_theorem, 2);
            }
            prop_assert_eq!(fast.certified, swept.certified);
            if swept.min_clearance < 2.0 || fast.min_clearance < 2.0 {
                prop_assert!(
                    (fast.min_clearance - swept.min_clearance).abs() < 1e-9,
                    "{} vs {}", fast.min_clearance, swept.min_clearance
                );
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]

        /// Whatever the certificate says, a 1 kHz resampling agrees with its minimum distance:
        /// certified plans never dip below the separation, and the reported minimum is never
        /// above what sampling finds.
        #[test]
        fn certificate_agrees_with_fine_sampling(
            starts in prop::collection::vec(prop::array::uniform3(-12.0..12.0f64), 2..7),
            goals in prop::collection::vec(prop::array::uniform3(-12.0..12.0f64), 7),
            delays in prop::collection::vec(0.0..1.5f64, 7),
        ) {
            let segs: Vec<Vec<Quintic>> = starts.iter().enumerate().map(|(i, s)| {
                let d = delays[i];
                let mut v = Vec::new();
                if d > 0.0 { v.push(q(0.0, d, *s, *s)); }
                v.push(q(d, 4.0, *s, goals[i]));
                v
            }).collect();
            let p = plan_of(segs);
            let c = certify(&p, &limits(Separation::sphere(1.5)));
            let reference = sampled_min(&p);
            if reference < 2.0 * 1.5 {
                // Exact below two separations: never above what sampling finds, and within
                // what the drones can move between two 1 kHz samples.
                prop_assert!(c.min_separation_m <= reference + 1e-6, "{} > {reference}", c.min_separation_m);
                prop_assert!(c.min_separation_m >= reference - 0.02, "{} << {reference}", c.min_separation_m);
            }
            if c.certified {
                prop_assert!(reference >= 1.5 - 1e-9, "certified but sampled {reference}");
            } else {
                prop_assert!(c.min_separation_m < 1.5);
            }
        }
    }

    /// A rigid turn of `angle` about the vertical through `c`, from `t0` over `dur`.
    fn spun(p0: [f64; 3], c: Vec3, axis: Vec3, angle: f64, t0: f64, dur: f64) -> Quintic {
        let m = crate::motion::Motion {
            centre: c,
            axis,
            angle_rad: angle,
            translate_m: Vec3::zeros(),
            duration_s: dur,
        };
        m.segment(t0, Vec3::from(p0))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]

        /// Turning formations (a rigid turn shared by some drones, about any axis, an
        /// ellipsoid separation) among straight movers with other timings: the certificate's
        /// minimum agrees with a 1 kHz resampling, and a certified plan never dips below it.
        #[test]
        fn turning_segments_agree_with_fine_sampling(
            ring in prop::collection::vec(prop::array::uniform3(-8.0..8.0f64), 2..6),
            others in prop::collection::vec((prop::array::uniform3(-10.0..10.0f64), prop::array::uniform3(-10.0..10.0f64), 0.0..2.0f64), 0..3),
            axis in prop::array::uniform3(-1.0..1.0f64),
            angle in -4.0..4.0f64,
            second in -4.0..4.0f64,
            tall in any::<bool>(),
        ) {
            let axis = Vec3::from(axis);
            prop_assume!(axis.norm() > 0.2);
            let axis = axis.normalize();
            let c = Vec3::new(0.5, -0.5, 0.0);
            let mut segs: Vec<Vec<Quintic>> = ring.iter().map(|p| vec![spun(*p, c, axis, angle, 0.0, 4.0)]).collect();
            // One drone turning by another angle about the vertical: no common blend.
            segs.push(vec![spun([3.0, 1.0, 0.5], Vec3::zeros(), Vec3::z(), second, 0.0, 4.0)]);
            for (a, b, delay) in &others {
                let mut v = vec![q(0.0, delay + 1e-3, *a, *a)];
                v.push(q(delay + 1e-3, 3.5, *a, *b));
                segs.push(v);
            }
            let p = plan_of(segs);
            let sep = if tall { Separation { horizontal_m: 1.5, vertical_m: 3.0 } } else { Separation::sphere(1.5) };
            let cert = certify(&p, &limits(sep));
            let n = p.segments.len();
            let mut reference = f64::INFINITY;
            for k in 0..=4000 {
                let t = p.duration_s * k as f64 / 4000.0;
                let pos: Vec<Vec3> = (0..n).map(|d| sep.scale(&p.sample(d, t).position)).collect();
                reference = reference.min(aeroswarm_types::spatial::min_spacing(&pos));
            }
            if reference < 2.0 {
                prop_assert!(cert.min_clearance <= reference + 1e-6, "{} > {reference}", cert.min_clearance);
                prop_assert!(cert.min_clearance >= reference - 0.05, "{} << {reference}", cert.min_clearance);
            }
            if cert.certified {
                prop_assert!(reference >= 1.0 - 1e-9, "certified but sampled {reference}");
            } else {
                prop_assert!(cert.min_clearance < 1.0 + 1e-6);
            }
        }
    }

    #[test]
    fn a_turn_is_held_to_the_geofence_and_the_no_fly_volumes_along_its_arc() {
        use aeroswarm_types::obstacles::Obstacle;
        // Half a turn of radius 10 about the vertical through the origin: from x = 10 round
        // by y = 10 to x = −10. Its ends are within y ≤ 5, its arc is not.
        let p = plan_of(vec![vec![spun(
            [10.0, 0.0, 10.0],
            Vec3::zeros(),
            Vec3::z(),
            std::f64::consts::PI,
            0.0,
            20.0,
        )]]);
        let mut env = limits(Separation::sphere(1.0));
        env.geofence = Some(Aabb {
            min: Vec3::new(-20.0, -20.0, 0.0),
            max: Vec3::new(20.0, 5.0, 50.0),
        });
        let c = certify(&p, &env);
        assert!(
            c.violations
                .iter()
                .any(|v| matches!(v, Violation::Geofence { .. })),
            "{:?}",
            c.violations
        );
        env.geofence = Some(Aabb {
            min: Vec3::new(-20.0, -20.0, 0.0),
            max: Vec3::new(20.0, 10.5, 50.0),
        });
        assert!(certify(&p, &env).certified);
        // A pillar at (0, 10) the arc passes through, 2 m clearance.
        env.no_fly = Some(crate::envelope::NoFly {
            clearance_m: 2.0,
            volumes: vec![Obstacle::Cylinder {
                centre: [0.0, 10.0],
                radius: 0.5,
                z: [0.0, 30.0],
            }],
        });
        let c = certify(&p, &env);
        assert!(!c.certified);
        assert!(
            c.no_fly_distance_m.unwrap() < 1e-3,
            "{:?}",
            c.no_fly_distance_m
        );
        let t = c
            .violations
            .iter()
            .find_map(|v| match v {
                Violation::NoFly { time_s, .. } => Some(*time_s),
                _ => None,
            })
            .unwrap();
        // Inside the pillar (distance 0) for ±0.05 rad of the turn about its middle.
        assert!((t - 10.0).abs() < 0.2, "{t}");
    }
}
