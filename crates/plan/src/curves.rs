//! The certificate for trajectories aeroswarm did not plan: every drone's flight given as
//! cubic Bézier pieces, as Skybrush's compiled shows (`.skyc`) carry them. It checks what
//! [`crate::certify`] checks — separation over continuous time, speed and acceleration limits,
//! geofence and ceiling — with the same [`Certificate`] as its answer, but for curves that
//! need not be straight or rest to rest.
//!
//! Everything rests on Bernstein bounds: a polynomial written in the Bernstein basis of an
//! interval lies between its smallest and largest coefficient there, and splitting the interval
//! (de Casteljau) narrows that hull quadratically. So:
//!
//! - **Separation**: for two drones on one piece each over a sub-interval, their relative
//!   position (scaled so the separation ellipsoid is the unit sphere) is a cubic Bézier, and its
//!   squared length a degree-6 polynomial; branch and bound on its Bernstein coefficients
//!   proves it ≥ 1 (clearance ≥ 1) or finds the moment it is not, to 1e-9.
//! - **Broad phase**: time is cut into slices in which no drone moves more than about one
//!   separation; a drone's box on a slice is the hull of its pieces' control points there (the
//!   curve stays inside it). Pairs whose boxes come within one separation are measured first
//!   (only they can break it); then those whose boxes are nearer than the closest approach
//!   found, so that the reported closest approach is the show's (when below 2 separations;
//!   with none that close it is reported as infinite).
//! - **Limits**: the velocity of a cubic is a quadratic, its acceleration a line: vertical
//!   speed and acceleration peaks are exact; horizontal speed's square is a quartic, bounded the
//!   same way as separation; the fence and ceiling take each axis' exact extremes.
//!
//! A drone is held at its first point before its first piece and at its last after its last.
//! With a ground level, two drones both at rest on it (before their first move or after their
//! last, as in [`crate::certify`]) are not checked against each other.

use crate::certify::{Certificate, Violation};
use crate::envelope::Envelope;
use aeroswarm_types::Vec3;
use rayon::prelude::*;

/// One cubic Bézier piece of a drone's trajectory over `[t0, t1]` (s), control points in ENU
/// metres. A straight line or a hold is a cubic with evenly spaced or equal control points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BezierPiece {
    /// Start (s).
    pub t0: f64,
    /// End (s).
    pub t1: f64,
    /// The four control points: start, two controls, end.
    pub ctrl: [Vec3; 4],
}

impl BezierPiece {
    /// The straight line from `a` to `b` at constant speed.
    pub fn line(t0: f64, t1: f64, a: Vec3, b: Vec3) -> Self {
        BezierPiece {
            t0,
            t1,
            ctrl: [a, a + (b - a) / 3.0, a + (b - a) * (2.0 / 3.0), b],
        }
    }

    /// Position at time `t` (clamped to the piece).
    pub fn eval(&self, t: f64) -> Vec3 {
        let h = self.t1 - self.t0;
        let u = if h > 0.0 {
            ((t - self.t0) / h).clamp(0.0, 1.0)
        } else {
            0.0
        };
        casteljau(&self.ctrl, u)
    }

    /// True when every control point is the same: the drone is at rest on the piece.
    pub fn at_rest(&self) -> bool {
        self.ctrl.iter().all(|c| *c == self.ctrl[0])
    }

    /// The control points of the piece restricted to `[a, b]` ⊆ `[t0, t1]`.
    fn restrict(&self, a: f64, b: f64) -> [Vec3; 4] {
        let h = self.t1 - self.t0;
        if h <= 0.0 {
            return [self.ctrl[0]; 4];
        }
        let (ua, ub) = (
            ((a - self.t0) / h).clamp(0.0, 1.0),
            ((b - self.t0) / h).clamp(0.0, 1.0),
        );
        let left = split(&self.ctrl, ub).0;
        if ub <= 0.0 {
            return [left[0]; 4];
        }
        split(&left, ua / ub).1
    }
}

/// The point at `u` of a Bézier curve.
fn casteljau<const N: usize>(c: &[Vec3; N], u: f64) -> Vec3 {
    let mut p = *c;
    for k in 1..N {
        for i in 0..N - k {
            p[i] = p[i] * (1.0 - u) + p[i + 1] * u;
        }
    }
    p[0]
}

/// A cubic split at `u` into the curves over `[0, u]` and `[u, 1]`.
fn split(c: &[Vec3; 4], u: f64) -> ([Vec3; 4], [Vec3; 4]) {
    let m = |a: Vec3, b: Vec3| a * (1.0 - u) + b * u;
    let (p01, p12, p23) = (m(c[0], c[1]), m(c[1], c[2]), m(c[2], c[3]));
    let (p012, p123) = (m(p01, p12), m(p12, p23));
    let mid = m(p012, p123);
    ([c[0], p01, p012, mid], [mid, p123, p23, c[3]])
}

/// Why pieces do not make a trajectory.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CurvesError {
    /// A drone has no piece.
    #[error("drone {drone} has no trajectory")]
    Empty {
        /// The drone.
        drone: usize,
    },
    /// A coordinate or time is not a finite number.
    #[error("drone {drone}, piece {piece}: a time or coordinate is not a finite number")]
    NotFinite {
        /// The drone.
        drone: usize,
        /// The piece (0-based).
        piece: usize,
    },
    /// Pieces do not follow each other in time.
    #[error(
        "drone {drone}, piece {piece}: starts at {t0} s, not where the previous ends ({prev_t1} s), or ends before it starts"
    )]
    NotContiguous {
        /// The drone.
        drone: usize,
        /// The piece (0-based).
        piece: usize,
        /// Its start (s).
        t0: f64,
        /// The previous piece's end (s).
        prev_t1: f64,
    },
    /// A piece starts away from where the previous one ended.
    #[error(
        "drone {drone}, piece {piece}: jumps {gap_m:.6} m (from where the previous piece ends, or within no time)"
    )]
    Jump {
        /// The drone.
        drone: usize,
        /// The piece (0-based).
        piece: usize,
        /// How far (m).
        gap_m: f64,
    },
}

/// How far a piece may start from the previous one's end (m): rounding of written files.
pub const CONTINUITY_M: f64 = 1e-6;

/// Every drone's trajectory as contiguous pieces, all covering one common time span (a drone
/// holds its first point before its own first piece and its last after its last).
#[derive(Debug, Clone, PartialEq)]
pub struct Curves {
    drones: Vec<Vec<BezierPiece>>,
    span: (f64, f64),
}

impl Curves {
    /// Checks that each drone's pieces are finite, follow each other in time and in space,
    /// and pads them with holds to the common span.
    pub fn new(mut drones: Vec<Vec<BezierPiece>>) -> Result<Curves, CurvesError> {
        for (d, ps) in drones.iter().enumerate() {
            if ps.is_empty() {
                return Err(CurvesError::Empty { drone: d });
            }
            for (i, p) in ps.iter().enumerate() {
                let finite = p.t0.is_finite()
                    && p.t1.is_finite()
                    && p.ctrl.iter().all(|c| c.iter().all(|x| x.is_finite()));
                if !finite {
                    return Err(CurvesError::NotFinite { drone: d, piece: i });
                }
                let prev_t1 = if i == 0 { p.t0 } else { ps[i - 1].t1 };
                if p.t1 < p.t0 || (p.t0 - prev_t1).abs() > 1e-9 {
                    return Err(CurvesError::NotContiguous {
                        drone: d,
                        piece: i,
                        t0: p.t0,
                        prev_t1,
                    });
                }
                if i > 0 {
                    let gap_m = (p.ctrl[0] - ps[i - 1].ctrl[3]).norm();
                    if gap_m > CONTINUITY_M {
                        return Err(CurvesError::Jump {
                            drone: d,
                            piece: i,
                            gap_m,
                        });
                    }
                }
                // A piece of no duration that moves is a jump in no time.
                let moves_m = (p.ctrl[3] - p.ctrl[0]).norm();
                if p.t1 == p.t0 && moves_m > CONTINUITY_M {
                    return Err(CurvesError::Jump {
                        drone: d,
                        piece: i,
                        gap_m: moves_m,
                    });
                }
            }
        }
        // Each piece starts exactly where and when the one before ends (within the slack
        // allowed above, which no longer matters).
        for ps in &mut drones {
            for i in 1..ps.len() {
                let (t, c) = (ps[i - 1].t1, ps[i - 1].ctrl[3]);
                ps[i].t0 = t;
                ps[i].ctrl[0] = c;
                ps[i].t1 = ps[i].t1.max(t);
            }
        }
        let start = drones.iter().map(|p| p[0].t0).fold(f64::INFINITY, f64::min);
        let end = drones
            .iter()
            .map(|p| p[p.len() - 1].t1)
            .fold(f64::NEG_INFINITY, f64::max);
        for ps in &mut drones {
            let (first, last) = (ps[0], ps[ps.len() - 1]);
            if first.t0 > start {
                ps.insert(
                    0,
                    BezierPiece::line(start, first.t0, first.ctrl[0], first.ctrl[0]),
                );
            }
            if last.t1 < end {
                ps.push(BezierPiece::line(last.t1, end, last.ctrl[3], last.ctrl[3]));
            }
        }
        Ok(Curves {
            drones,
            span: (start.min(end), end),
        })
    }

    /// Drones.
    pub fn len(&self) -> usize {
        self.drones.len()
    }

    /// True without drones.
    pub fn is_empty(&self) -> bool {
        self.drones.is_empty()
    }

    /// The common time span `(start, end)` (s).
    pub fn span(&self) -> (f64, f64) {
        self.span
    }

    /// Drone `d`'s pieces.
    pub fn pieces(&self, d: usize) -> &[BezierPiece] {
        &self.drones[d]
    }

    /// Drone `d`'s position at `t` (held outside the span).
    pub fn position(&self, d: usize, t: f64) -> Vec3 {
        let ps = &self.drones[d];
        let i = ps.partition_point(|p| p.t1 < t).min(ps.len() - 1);
        ps[i].eval(t)
    }

    /// The index of drone `d`'s piece at `t`.
    fn piece_at(&self, d: usize, t: f64) -> usize {
        let ps = &self.drones[d];
        ps.partition_point(|p| p.t1 <= t).min(ps.len() - 1)
    }
}

/// Binomial coefficients up to 6.
const BINOM: [[f64; 7]; 7] = [
    [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1.0, 2.0, 1.0, 0.0, 0.0, 0.0, 0.0],
    [1.0, 3.0, 3.0, 1.0, 0.0, 0.0, 0.0],
    [1.0, 4.0, 6.0, 4.0, 1.0, 0.0, 0.0],
    [1.0, 5.0, 10.0, 10.0, 5.0, 1.0, 0.0],
    [1.0, 6.0, 15.0, 20.0, 15.0, 6.0, 1.0],
];

/// Bernstein coefficients of `a · b` for two Bézier curves of degree `N − 1` (the squared
/// length when `a = b`): degree `2(N − 1)`, `M = 2N − 1` coefficients.
fn product<const N: usize, const M: usize>(a: &[Vec3; N], b: &[Vec3; N]) -> [f64; M] {
    let n = N - 1;
    let mut out = [0.0; M];
    for (i, ai) in a.iter().enumerate() {
        for (j, bj) in b.iter().enumerate() {
            out[i + j] += BINOM[n][i] * BINOM[n][j] * ai.dot(bj);
        }
    }
    for (k, o) in out.iter_mut().enumerate() {
        *o /= BINOM[2 * n][k];
    }
    out
}

/// Bernstein coefficients split at ½.
fn halves<const M: usize>(c: &[f64; M]) -> ([f64; M], [f64; M]) {
    let (mut left, mut right) = ([0.0; M], [0.0; M]);
    let mut p = *c;
    for k in 0..M {
        left[k] = p[0];
        right[M - 1 - k] = p[M - 1 - k];
        for i in 0..M - 1 - k {
            p[i] = 0.5 * (p[i] + p[i + 1]);
        }
    }
    (left, right)
}

/// The smallest value over `[0, 1]` of a polynomial in Bernstein form, by branch and bound:
/// `(value, where, proven lower bound)`, the value being one the polynomial takes. Intervals
/// whose lower bound is at least `cutoff` are not explored further (the answer is then only
/// known to be ≥ the bound returned); otherwise the value is within `tol` of the minimum.
fn minimum<const M: usize>(c: &[f64; M], cutoff: f64, tol: f64) -> (f64, f64, f64) {
    let mut best = (c[0], 0.0);
    if c[M - 1] < best.0 {
        best = (c[M - 1], 1.0);
    }
    let mut lower = f64::INFINITY;
    let mut stack = vec![(*c, 0.0f64, 1.0f64, 0u32)];
    while let Some((q, a, b, depth)) = stack.pop() {
        let lo = q.iter().copied().fold(f64::INFINITY, f64::min);
        if lo >= cutoff.min(best.0 - tol) || depth >= 48 {
            lower = lower.min(lo.min(best.0));
            continue;
        }
        let m = 0.5 * (a + b);
        let (l, r) = halves(&q);
        // The split point's value is the shared end coefficient.
        if r[0] < best.0 {
            best = (r[0], m);
        }
        stack.push((l, a, m, depth + 1));
        stack.push((r, m, b, depth + 1));
    }
    (best.0, best.1, lower.min(best.0))
}

/// The largest value over `[0, 1]` of a polynomial in Bernstein form, to `tol`: `(value taken,
/// proven upper bound)`.
fn maximum<const M: usize>(c: &[f64; M], tol: f64) -> (f64, f64) {
    let neg = c.map(|x| -x);
    let (v, _, lower) = minimum(&neg, f64::INFINITY, tol);
    (-v, -lower)
}

/// Closest approach of one pair on one sub-interval, in clearance.
#[derive(Debug, Clone, Copy)]
struct Approach {
    clearance: f64,
    lower: f64,
    time_s: f64,
    a: usize,
    b: usize,
}

/// How far past the separation approaches are measured exactly (clearance).
const MEASURED: f64 = 2.0;

/// Most fine bins the span is cut into before merging: bounds the broad phase's work for
/// any file.
const MAX_SLICES: usize = 1 << 20;
/// Most boxes (bins × drones) the broad phase builds.
const MAX_BOX_WORK: usize = 100_000_000;
/// Most approaches below the separation kept (a pile of drones has a violation per pair).
const MAX_BAD_KEPT: usize = 100_000;

/// Certifies `curves` against `limits`; see the module documentation.
pub fn certify_curves(curves: &Curves, limits: &Envelope) -> Certificate {
    let n = curves.len();
    let mut cert = Certificate {
        certified: false,
        min_separation_m: f64::INFINITY,
        min_clearance: f64::INFINITY,
        closest_pair: [0, 1.min(n.saturating_sub(1))],
        closest_time_s: curves.span.0,
        max_speed_horizontal_mps: 0.0,
        max_speed_vertical_mps: 0.0,
        max_accel_mps2: 0.0,
        separation: limits.separation,
        limits: limits.certified_part(),
        violations: Vec::new(),
        violation_count: 0,
        pairs_checked: 0,
        legs_by_theorem: 0,
        no_fly_distance_m: None,
        max_yaw_rate_rad_s: None,
        pair_classes: Vec::new(),
    };
    let check = limits.check().and_then(|()| match &limits.vehicles {
        Some(v) if v.of_drone.len() != n => Err(crate::LimitError {
            field: "vehicles",
            message: format!(
                "`of_drone` names {} drones, the show has {n}",
                v.of_drone.len()
            ),
        }),
        _ => Ok(()),
    });
    if let Err(e) = check {
        cert.violations.push(Violation::InvalidLimits {
            field: e.field.to_string(),
            message: e.message,
        });
        cert.violation_count = 1;
        return cert;
    }
    let mut violations = limit_violations(curves, limits, &mut cert);
    // A show over its speed limits is refused as it is: the sweep's cost grows with the speed,
    // and a hostile file could ask for hours of it.
    let too_fast = violations
        .iter()
        .any(|v| matches!(v, Violation::Limit { what, .. } if what.starts_with("speed")));
    if let Some(nf) = &limits.no_fly {
        let (nearest, bad) = no_fly(curves, nf);
        cert.no_fly_distance_m = Some(nearest);
        violations.extend(bad);
    }
    let (best, bad, pairs) = if too_fast {
        (None, Vec::new(), 0)
    } else {
        separation(curves, limits)
    };
    cert.pairs_checked = pairs;
    if let Some(b) = best {
        cert.min_clearance = b.clearance;
        cert.closest_pair = [b.a, b.b];
        cert.closest_time_s = b.time_s;
        cert.min_separation_m =
            (curves.position(b.a, b.time_s) - curves.position(b.b, b.time_s)).norm();
    }
    let mut sep: Vec<Violation> = bad
        .iter()
        .map(|ap| Violation::Separation {
            drones: [ap.a, ap.b],
            time_s: ap.time_s,
            clearance: ap.clearance,
            distance_m: (curves.position(ap.a, ap.time_s) - curves.position(ap.b, ap.time_s))
                .norm(),
        })
        .collect();
    cert.violation_count = sep.len() + violations.len();
    sep.append(&mut violations);
    sep.truncate(1000);
    cert.violations = sep;
    cert.certified = cert.violation_count == 0;
    cert
}

/// Speed, acceleration and fence over every piece; the peaks go into `cert`.
fn limit_violations(curves: &Curves, limits: &Envelope, cert: &mut Certificate) -> Vec<Violation> {
    let mut out = Vec::new();
    for d in 0..curves.len() {
        // Before its first piece a drone is at rest; after its last too. A mixed fleet's
        // drone keeps its type's limits, a ground robot the ground (its control points' hull
        // holds the piece).
        let mut v_before = Vec3::zeros();
        let own = limits.limits_of(d);
        let ground = limits.ground_z_m.filter(|_| limits.is_ground(d));
        for p in curves.pieces(d) {
            if let Some(g) = ground {
                out.extend(crate::certify::off_ground(
                    d,
                    p.t0,
                    p.ctrl.iter().map(|c| c.z),
                    g,
                ));
            }
            if let Some(position) = outside(p, limits) {
                out.push(Violation::Geofence {
                    drone: d,
                    time_s: p.t0,
                    position,
                });
            }
            let h = p.t1 - p.t0;
            if h <= 0.0 {
                continue;
            }
            let (v_start, v_end) = (
                (p.ctrl[1] - p.ctrl[0]) * (3.0 / h),
                (p.ctrl[3] - p.ctrl[2]) * (3.0 / h),
            );
            jump(&mut out, d, p.t0, (v_start - v_before).norm());
            v_before = v_end;
            if p.at_rest() {
                continue;
            }
            let c = p.ctrl;
            let v = [
                (c[1] - c[0]) * (3.0 / h),
                (c[2] - c[1]) * (3.0 / h),
                (c[3] - c[2]) * (3.0 / h),
            ];
            let flat = v.map(|x| Vec3::new(x.x, x.y, 0.0));
            let (_, vh2) = maximum::<5>(&product::<3, 5>(&flat, &flat), 1e-9);
            let vh = vh2.max(0.0).sqrt();
            let vz = quadratic_abs_max([v[0].z, v[1].z, v[2].z]);
            let acc = ((c[2] - c[1] * 2.0 + c[0]) * (6.0 / (h * h)))
                .norm()
                .max(((c[3] - c[2] * 2.0 + c[1]) * (6.0 / (h * h))).norm());
            cert.max_speed_horizontal_mps = cert.max_speed_horizontal_mps.max(vh);
            cert.max_speed_vertical_mps = cert.max_speed_vertical_mps.max(vz);
            cert.max_accel_mps2 = cert.max_accel_mps2.max(acc);
            for (what, value, limit) in [
                ("speed_horizontal", vh, own.max_speed_horizontal_mps),
                ("speed_vertical", vz, own.max_speed_vertical_mps),
                ("acceleration", acc, own.max_accel_mps2),
            ] {
                // NaN (a piece too short to divide by) is a violation too.
                if value.is_nan() || value > limit * (1.0 + 1e-9) {
                    out.push(Violation::Limit {
                        what: what.into(),
                        drone: d,
                        time_s: p.t0,
                        value,
                        limit,
                    });
                }
            }
        }
        let end = curves.pieces(d).last().map_or(0.0, |p| p.t1);
        jump(&mut out, d, end, v_before.norm());
    }
    out
}

/// Largest velocity jump at a knot not counted (m/s): the rounding of written files. A
/// larger jump is an unbounded acceleration.
pub const VELOCITY_JUMP_MPS: f64 = 0.01;

/// A velocity jump of `dv` at `t` beyond [`VELOCITY_JUMP_MPS`] as a violation.
fn jump(out: &mut Vec<Violation>, drone: usize, t: f64, dv: f64) {
    if dv.is_nan() || dv > VELOCITY_JUMP_MPS {
        out.push(Violation::Limit {
            what: "velocity_jump".into(),
            drone,
            time_s: t,
            value: dv,
            limit: VELOCITY_JUMP_MPS,
        });
    }
}

/// Every drone's distance from the no-fly volumes: the smallest, and one violation per drone
/// and volume (its closest moment) below the clearance.
fn no_fly(curves: &Curves, nf: &crate::envelope::NoFly) -> (f64, Vec<Violation>) {
    let found: Vec<(f64, Vec<Violation>)> = (0..curves.len())
        .into_par_iter()
        .map(|d| {
            let mut nearest = f64::INFINITY;
            let mut worst: Vec<Option<(f64, f64)>> = vec![None; nf.volumes.len()];
            for p in curves.pieces(d) {
                for (k, v) in nf.volumes.iter().enumerate() {
                    let want = nf.clearance_m.max(nearest);
                    let (lower, at, u) = hull_distance(&p.ctrl, v, want, (0.0, 1.0), 0);
                    nearest = nearest.min(at);
                    if lower < nf.clearance_m && worst[k].is_none_or(|w| at < w.0) {
                        worst[k] = Some((at, p.t0 + u * (p.t1 - p.t0)));
                    }
                }
            }
            (
                nearest,
                crate::certify::no_fly_of_drone(d, &worst, nf.clearance_m),
            )
        })
        .collect();
    crate::certify::no_fly_gathered(found)
}

/// How close to the truth a Bézier piece's distance from a no-fly volume is measured (m).
const NO_FLY_TOLERANCE_M: f64 = 1e-3;

/// A cubic's distance from a volume over `[u0, u1]` of its parameter: `(proven lower bound,
/// a distance it reaches, where)`. The curve lies in its control points' box, and the distance
/// is 1-Lipschitz in space: the distance at the box's centre less its half-diagonal bounds it.
/// Halves are explored while that bound is below `want` and not within
/// [`NO_FLY_TOLERANCE_M`] of what is
/// reached.
fn hull_distance(
    c: &[Vec3; 4],
    v: &aeroswarm_types::obstacles::Obstacle,
    want: f64,
    (u0, u1): (f64, f64),
    depth: u32,
) -> (f64, f64, f64) {
    let (lo, hi) = c
        .iter()
        .fold((c[0], c[0]), |(lo, hi), p| (lo.inf(p), hi.sup(p)));
    let lower = (v.distance((lo + hi) * 0.5) - (hi - lo).norm() * 0.5).max(0.0);
    let (da, db) = (v.distance(c[0]), v.distance(c[3]));
    let (at, u) = if da <= db { (da, u0) } else { (db, u1) };
    // To a millimetre: finer, a long piece nearly parallel to a surface would split to the
    // depth limit everywhere (a bound short by less is reported, never missed).
    if lower >= want - NO_FLY_TOLERANCE_M || at - lower <= NO_FLY_TOLERANCE_M || depth >= 48 {
        return (lower.min(at), at, u);
    }
    let (l, r) = split(c, 0.5);
    let m = 0.5 * (u0 + u1);
    let a = hull_distance(&l, v, want, (u0, m), depth + 1);
    let b = hull_distance(&r, v, want.min(a.1), (m, u1), depth + 1);
    let lower = a.0.min(b.0);
    if a.1 <= b.1 {
        (lower, a.1, a.2)
    } else {
        (lower, b.1, b.2)
    }
}

/// The largest `|f|` over `[0, 1]` of a quadratic given by its Bernstein coefficients.
fn quadratic_abs_max(b: [f64; 3]) -> f64 {
    let f = |u: f64| b[0] * (1.0 - u) * (1.0 - u) + 2.0 * b[1] * u * (1.0 - u) + b[2] * u * u;
    let mut m = b[0].abs().max(b[2].abs());
    let den = b[0] - 2.0 * b[1] + b[2];
    if den != 0.0 {
        let u = (b[0] - b[1]) / den;
        if (0.0..=1.0).contains(&u) {
            m = m.max(f(u).abs());
        }
    }
    m
}

/// How far past the fence or ceiling a point may evaluate (m): floating-point rounding of a
/// curve that ends exactly on it.
pub const ROUNDING_M: f64 = 1e-9;

/// A point of the piece outside the fence or above the ceiling, if any: each axis' extremes
/// (where the quadratic derivative vanishes) are exact.
fn outside(p: &BezierPiece, limits: &Envelope) -> Option<[f64; 3]> {
    let c = p.ctrl;
    let mut us = vec![0.0, 1.0];
    let (d0, d1, d2) = (c[1] - c[0], c[2] - c[1], c[3] - c[2]);
    for axis in 0..3 {
        let d = [d0[axis], d1[axis], d2[axis]];
        // d0(1-u)² + 2 d1 u(1-u) + d2 u² = 0
        let (qa, qb, qc) = (d[0] - 2.0 * d[1] + d[2], 2.0 * (d[1] - d[0]), d[0]);
        if qa.abs() < 1e-15 {
            if qb != 0.0 {
                us.push(-qc / qb);
            }
        } else {
            let disc = qb * qb - 4.0 * qa * qc;
            if disc >= 0.0 {
                let s = disc.sqrt();
                us.push((-qb + s) / (2.0 * qa));
                us.push((-qb - s) / (2.0 * qa));
            }
        }
    }
    us.into_iter()
        .filter(|u| (0.0..=1.0).contains(u))
        .map(|u| casteljau(&c, u))
        .find(|q| {
            // Evaluating a curve that ends on the fence can round a hair past it.
            let inside = |g: &aeroswarm_types::Aabb| {
                (0..3).all(|i| q[i] >= g.min[i] - ROUNDING_M && q[i] <= g.max[i] + ROUNDING_M)
            };
            limits.geofence.is_some_and(|g| !inside(&g))
                || q.z > limits.altitude_ceiling_m + ROUNDING_M
        })
        .map(|q| [q.x, q.y, q.z])
}

/// Per drone, the times it is parked before and after (`(−∞, +∞)`-free: `(start, end)` of
/// the span when never parked).
fn parked(curves: &Curves, ground_z_m: Option<f64>) -> Vec<(f64, f64)> {
    let (start, end) = curves.span;
    let floor = (0..curves.len())
        .flat_map(|d| curves.pieces(d).iter().flat_map(|p| p.ctrl.map(|c| c.z)))
        .fold(f64::INFINITY, f64::min);
    (0..curves.len())
        .map(|d| {
            let Some(g) = ground_z_m.map(|g| g.min(floor)) else {
                return (f64::NEG_INFINITY, f64::INFINITY);
            };
            let ps = curves.pieces(d);
            let (s0, s1) = (ps[0].ctrl[0], ps[ps.len() - 1].ctrl[3]);
            let away = |p: &BezierPiece, rest: Vec3| p.ctrl.iter().any(|c| *c != rest);
            let first = ps.iter().find(|p| away(p, s0)).map_or(end, |p| p.t0);
            let last = ps
                .iter()
                .rev()
                .find(|p| away(p, s1))
                .map_or(start, |p| p.t1);
            let on = |p: Vec3| p.z <= g + 1e-6;
            (
                if on(s0) { first } else { f64::NEG_INFINITY },
                if on(s1) { last } else { f64::INFINITY },
            )
        })
        .collect()
}

/// Slice boundaries over the span: short enough that no drone moves much more than one
/// separation (scaled) in a slice, merged where nobody moves (holds become one slice).
fn slices(curves: &Curves, sep: &crate::Separation) -> Vec<f64> {
    let (start, end) = curves.span;
    let span = (end - start).max(0.0);
    let speed = |p: &BezierPiece| {
        let h = p.t1 - p.t0;
        if h <= 0.0 || p.at_rest() {
            return 0.0;
        }
        (0..3)
            .map(|k| sep.scale(&(p.ctrl[k + 1] - p.ctrl[k])).norm() * 3.0 / h)
            .fold(0.0, f64::max)
    };
    let vmax = (0..curves.len())
        .flat_map(|d| curves.pieces(d).iter().map(speed))
        .fold(0.0, f64::max);
    if vmax == 0.0 || span == 0.0 {
        return vec![start, end.max(start)];
    }
    // Fine bins in which the fastest covers one separation; each bin's fastest drone. Every
    // bin costs a box per drone: their number is bounded too (longer bins are only slower).
    let most = (MAX_BOX_WORK / curves.len().max(1)).clamp(1, MAX_SLICES);
    let bins = ((span * vmax).ceil() as usize).clamp(1, most);
    let bin = span / bins as f64;
    let mut fastest = vec![0.0f64; bins];
    for d in 0..curves.len() {
        for p in curves.pieces(d) {
            let v = speed(p);
            if v == 0.0 {
                continue;
            }
            let b0 = (((p.t0 - start) / bin).floor().max(0.0) as usize).min(bins - 1);
            let b1 = (((p.t1 - start) / bin).ceil() as usize).clamp(b0 + 1, bins);
            for f in &mut fastest[b0..b1] {
                *f = f.max(v);
            }
        }
    }
    let mut cuts = vec![start];
    let mut moved = 0.0;
    for (k, v) in fastest.iter().enumerate() {
        let step = v * bin;
        if moved + step > 1.0 + 1e-9 && moved > 0.0 {
            cuts.push(start + bin * k as f64);
            moved = 0.0;
        }
        moved += step;
    }
    cuts.push(end);
    cuts
}

/// The separation over the whole span: the closest approach (if any pair came within
/// [`MEASURED`]), one violation per pair (its worst moment), and the pairs measured.
/// In a mixed fleet, every pair is measured in the envelope's separation, then each class of
/// pairs that keeps more in its own ([`crate::fleet::Vehicles::classes_above`]); the closest
/// approach is the smallest clearance of all.
fn separation(curves: &Curves, limits: &Envelope) -> (Option<Approach>, Vec<Approach>, usize) {
    let (mut best, mut bad, mut pairs) = separation_in(curves, limits, &limits.separation, None);
    if let Some(v) = &limits.vehicles {
        let t = v.types.len();
        for class in v.classes_above(&limits.separation) {
            let wants = |a: usize, b: usize| {
                class.wants[usize::from(v.of_drone[a]) * t + usize::from(v.of_drone[b])]
            };
            let (b, more, p) = separation_in(curves, limits, &class.separation, Some(&wants));
            if let Some(b) = b
                && best.is_none_or(|x| b.clearance < x.clearance)
            {
                best = Some(b);
            }
            bad.extend(more);
            pairs += p;
        }
    }
    (best, bad, pairs)
}

/// Which pairs a pass measures (all when `None`).
type Wants<'a> = Option<&'a (dyn Fn(usize, usize) -> bool + Sync)>;

/// [`separation`] in the separation `sep` for the pairs `wants` names.
fn separation_in(
    curves: &Curves,
    limits: &Envelope,
    sep: &crate::Separation,
    wants: Wants<'_>,
) -> (Option<Approach>, Vec<Approach>, usize) {
    let n = curves.len();
    if n < 2 {
        return (None, Vec::new(), 0);
    }
    let sep = *sep;
    let cuts = slices(curves, &sep);
    let parked = parked(curves, limits.ground_z_m);
    // First the pairs whose boxes come within one separation (the only ones that can break
    // it); each slice also says how near its other boxes came. Then, on the slices where that
    // is nearer than the closest approach found, the pairs that could still be closer.
    let first: Vec<(Found, f64)> = cuts
        .par_windows(2)
        .map(|w| slice(curves, (&sep, wants), &parked, (w[0], w[1]), (0.0, 1.0)))
        .collect();
    let mut found = Found::default();
    let mut again = Vec::new();
    for (k, (f, nearest)) in first.into_iter().enumerate() {
        found = found.merge(f);
        again.push((k, nearest));
    }
    let closest = found.best.map_or(MEASURED, |b| b.clearance.min(MEASURED));
    again.retain(|&(_, nearest)| nearest < closest);
    found = again
        .par_iter()
        .map(|&(k, _)| {
            slice(
                curves,
                (&sep, wants),
                &parked,
                (cuts[k], cuts[k + 1]),
                (1.0, closest),
            )
            .0
        })
        .reduce(Found::default, Found::merge)
        .merge(found);
    let mut bad = found.bad;
    crate::certify::worst_per_pair(&mut bad, |x| ((x.a, x.b), x.clearance));
    (found.best, bad, found.pairs)
}

/// What the slices of a pass found: the closest approach, the approaches not proven to keep
/// the separation, and the pairs measured.
#[derive(Default)]
struct Found {
    best: Option<Approach>,
    bad: Vec<Approach>,
    pairs: usize,
}

impl Found {
    fn add(&mut self, ap: Approach) {
        if self.best.is_none_or(|b| ap.clearance < b.clearance) {
            self.best = Some(ap);
        }
        if ap.lower < 1.0 && self.bad.len() < MAX_BAD_KEPT {
            self.bad.push(ap);
        }
    }

    fn merge(mut self, other: Found) -> Found {
        if let Some(b) = other.best
            && self.best.is_none_or(|x| b.clearance < x.clearance)
        {
            self.best = Some(b);
        }
        self.bad.extend(other.bad);
        self.pairs += other.pairs;
        self
    }
}

/// One slice `[t0, t1]`: each drone's box (its pieces' control points there), and the pairs
/// whose boxes are `near` to `far` apart (scaled), each measured; with the nearest gap, below
/// [`MEASURED`], of the pairs farther than `far`.
fn slice(
    curves: &Curves,
    (sep, wants): (&crate::Separation, Wants<'_>),
    parked: &[(f64, f64)],
    (t0, t1): (f64, f64),
    (near, far): (f64, f64),
) -> (Found, f64) {
    let n = curves.len();
    let boxes: Vec<(Vec3, Vec3, usize)> = (0..n)
        .map(|d| {
            let (mut lo, mut hi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
            let (i0, i1) = (curves.piece_at(d, t0), curves.piece_at(d, t1));
            for p in &curves.pieces(d)[i0..=i1] {
                for c in p.restrict(t0.max(p.t0), t1.min(p.t1)) {
                    let s = sep.scale(&c);
                    lo = lo.inf(&s);
                    hi = hi.sup(&s);
                }
            }
            (lo, hi, d)
        })
        .collect();
    let both_parked = |a: usize, b: usize| {
        let still = |d: usize| t1 <= parked[d].0 || t0 >= parked[d].1;
        still(a) && still(b)
    };
    // Two boxes less than `reach` apart have centres less than `reach` plus both half-extents
    // apart on every axis: a grid of that cell holds every such pair of small boxes in
    // neighbouring cells. The few large ones (drones much faster than the rest on the slice)
    // are taken against every other box instead of inflating every cell.
    const LARGE: f64 = 1.0;
    let large: Vec<bool> = boxes
        .iter()
        .map(|b| (b.1 - b.0).max() * 0.5 > LARGE)
        .collect();
    let small: Vec<usize> = (0..n).filter(|&i| !large[i]).collect();
    // Pairs up to MEASURED apart are seen, so as to say how near the unmeasured ones came.
    let reach = far.max(MEASURED);
    let mut out = Found::default();
    let mut nearest = f64::INFINITY;
    let mut visit = |i: usize, j: usize| {
        let ((lo, hi, a), (lo2, hi2, b)) = (boxes[i], boxes[j]);
        let gap = (lo2 - hi).sup(&(lo - hi2)).sup(&Vec3::zeros()).norm();
        if gap < near || gap >= reach || both_parked(a, b) || wants.is_some_and(|w| !w(a, b)) {
            return;
        }
        if gap >= far {
            nearest = nearest.min(gap);
            return;
        }
        out.pairs += 1;
        // Measured up to MEASURED (or `far` when farther): the closest approach is reported.
        if let Some(ap) = measure(
            curves,
            sep,
            (a.min(b), a.max(b)),
            (t0, t1),
            far.max(MEASURED),
        ) {
            out.add(ap);
        }
    };
    if !small.is_empty() {
        let centres: Vec<Vec3> = small
            .iter()
            .map(|&i| (boxes[i].0 + boxes[i].1) * 0.5)
            .collect();
        aeroswarm_types::spatial::Grid::build(&centres, reach + 2.0 * LARGE + 1e-9)
            .for_each_neighbour_pair(|x, y| visit(small[x as usize], small[y as usize]));
    }
    for i in (0..n).filter(|&i| large[i]) {
        for j in (0..n).filter(|&j| !large[j] || j > i) {
            visit(i, j);
        }
    }
    (out, nearest)
}

/// The closest approach of drones `a` and `b` on `[t0, t1]` if it is within `within`
/// (clearance).
fn measure(
    curves: &Curves,
    sep: &crate::Separation,
    (a, b): (usize, usize),
    (t0, t1): (f64, f64),
    within: f64,
) -> Option<Approach> {
    let mut cuts: Vec<f64> = vec![t0, t1];
    for d in [a, b] {
        let (i0, i1) = (curves.piece_at(d, t0), curves.piece_at(d, t1));
        cuts.extend(
            curves.pieces(d)[i0..=i1]
                .iter()
                .map(|p| p.t1)
                .filter(|&t| t > t0 && t < t1),
        );
    }
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();
    let cutoff = within * within;
    if cuts.len() == 1 {
        // A slice of no duration (a show that lasts an instant): the clearance then.
        let c = sep
            .scale(&(curves.position(a, t0) - curves.position(b, t0)))
            .norm();
        return (c < within).then_some(Approach {
            clearance: c,
            lower: c,
            time_s: t0,
            a,
            b,
        });
    }
    let mut best: Option<Approach> = None;
    for w in cuts.windows(2) {
        let (s0, s1) = (w[0], w[1]);
        let mid = 0.5 * (s0 + s1);
        let pa = curves.pieces(a)[curves.piece_at(a, mid)].restrict(s0, s1);
        let pb = curves.pieces(b)[curves.piece_at(b, mid)].restrict(s0, s1);
        let rel: [Vec3; 4] = std::array::from_fn(|k| sep.scale(&(pa[k] - pb[k])));
        let f = product::<4, 7>(&rel, &rel);
        let (value, u, lower) = minimum(&f, cutoff, 1e-9);
        if lower >= cutoff {
            continue;
        }
        let ap = Approach {
            clearance: value.max(0.0).sqrt(),
            lower: lower.max(0.0).sqrt(),
            time_s: s0 + u * (s1 - s0),
            a,
            b,
        };
        if best.is_none_or(|x| ap.clearance < x.clearance) {
            let lower = best.map_or(ap.lower, |x| x.lower.min(ap.lower));
            best = Some(Approach { lower, ..ap });
        } else if let Some(x) = best.as_mut() {
            x.lower = x.lower.min(ap.lower);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::timeline::PlanLimits;
    use crate::{Separation, certify};
    use proptest::prelude::*;

    fn envelope(sep: f64) -> Envelope {
        Envelope::new(
            Separation::sphere(sep),
            PlanLimits {
                max_speed_horizontal_mps: 10.0,
                max_speed_vertical_mps: 10.0,
                max_accel_mps2: 20.0,
            },
        )
    }

    /// The quintic `q` as `k` cubic Hermite pieces (exact in position and velocity at knots).
    fn hermite(q: &crate::Quintic, k: usize) -> Vec<BezierPiece> {
        (0..k)
            .map(|i| {
                let t0 = q.t0 + q.duration_s * i as f64 / k as f64;
                let t1 = q.t0 + q.duration_s * (i + 1) as f64 / k as f64;
                let ((a, va, _), (b, vb, _)) = (q.eval(t0), q.eval(t1));
                let h = t1 - t0;
                BezierPiece {
                    t0,
                    t1,
                    ctrl: [a, a + va * h / 3.0, b - vb * h / 3.0, b],
                }
            })
            .collect()
    }

    #[test]
    fn restrict_keeps_the_curve() {
        let p = BezierPiece {
            t0: 1.0,
            t1: 3.0,
            ctrl: [
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(1.0, 4.0, 0.0),
                Vec3::new(3.0, -2.0, 1.0),
                Vec3::new(4.0, 0.0, 2.0),
            ],
        };
        let r = BezierPiece {
            t0: 1.5,
            t1: 2.7,
            ctrl: p.restrict(1.5, 2.7),
        };
        for i in 0..=20 {
            let t = 1.5 + 1.2 * f64::from(i) / 20.0;
            assert!((r.eval(t) - p.eval(t)).norm() < 1e-12);
        }
    }

    #[test]
    fn head_on_pair_is_caught_and_side_by_side_pair_is_certified() {
        let line = |a: [f64; 3], b: [f64; 3]| {
            vec![BezierPiece::line(0.0, 10.0, Vec3::from(a), Vec3::from(b))]
        };
        // Crossing at the middle: closest 0 m at t = 5 s.
        let c = Curves::new(vec![
            line([-10.0, 0.0, 5.0], [10.0, 0.0, 5.0]),
            line([10.0, 0.0, 5.0], [-10.0, 0.0, 5.0]),
        ])
        .unwrap();
        let cert = certify_curves(&c, &envelope(2.0));
        assert!(!cert.certified);
        assert!(cert.min_separation_m < 1e-6, "{cert:?}");
        assert!((cert.closest_time_s - 5.0).abs() < 1e-3);
        // Parallel 2.5 m apart: certified, closest 2.5 m.
        let c = Curves::new(vec![
            line([-10.0, 0.0, 5.0], [10.0, 0.0, 5.0]),
            line([-10.0, 2.5, 5.0], [10.0, 2.5, 5.0]),
        ])
        .unwrap();
        let cert = certify_curves(&c, &envelope(2.0));
        // (Starting at speed: only the velocity jumps at the ends are violations.)
        assert!(
            cert.violations
                .iter()
                .all(|v| matches!(v, Violation::Limit { what, .. } if what == "velocity_jump")),
            "{cert:?}"
        );
        assert!((cert.min_separation_m - 2.5).abs() < 1e-6);
    }

    #[test]
    fn broken_pieces_are_refused() {
        let p = BezierPiece::line(0.0, 1.0, Vec3::zeros(), Vec3::x());
        let gap = BezierPiece::line(1.5, 2.0, Vec3::x(), Vec3::zeros());
        assert!(matches!(
            Curves::new(vec![vec![p, gap]]),
            Err(CurvesError::NotContiguous { piece: 1, .. })
        ));
        let jump = BezierPiece::line(1.0, 2.0, Vec3::y(), Vec3::zeros());
        assert!(matches!(
            Curves::new(vec![vec![p, jump]]),
            Err(CurvesError::Jump { piece: 1, .. })
        ));
        let mut nan = p;
        nan.ctrl[2].z = f64::NAN;
        assert!(matches!(
            Curves::new(vec![vec![nan]]),
            Err(CurvesError::NotFinite { .. })
        ));
        assert!(matches!(
            Curves::new(vec![vec![]]),
            Err(CurvesError::Empty { drone: 0 })
        ));
    }

    #[test]
    fn limits_and_fence_are_exact_for_a_line() {
        let c = Curves::new(vec![vec![BezierPiece::line(
            0.0,
            2.0,
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(24.0, 0.0, 7.0),
        )]])
        .unwrap();
        let mut env = envelope(1.0);
        env.altitude_ceiling_m = 6.0;
        let cert = certify_curves(&c, &env);
        assert!((cert.max_speed_horizontal_mps - 12.0).abs() < 1e-6);
        assert!((cert.max_speed_vertical_mps - 3.0).abs() < 1e-9);
        assert!(cert.max_accel_mps2.abs() < 1e-9);
        let kinds: Vec<String> = cert
            .violations
            .iter()
            .map(|v| match v {
                Violation::Limit { what, .. } => what.clone(),
                Violation::Geofence { .. } => "geofence".into(),
                other => format!("{other:?}"),
            })
            .collect();
        // Starting and stopping dead: velocity jumps of 12.4 m/s at both ends.
        assert_eq!(
            kinds,
            [
                "geofence",
                "velocity_jump",
                "speed_horizontal",
                "velocity_jump"
            ],
            "{:?}",
            cert.violations
        );
    }

    /// What review found the first version let through: an instant show with two drones in
    /// one place, a piece of no duration that moves, a drone that never moves above the
    /// ceiling, and a velocity that reverses at a knot.
    #[test]
    fn instants_teleports_still_drones_and_kinks_are_caught() {
        let at = |x: f64, y: f64, z: f64| Vec3::new(x, y, z);
        let hold = |t0, t1, p| BezierPiece::line(t0, t1, p, p);
        let c = Curves::new(vec![
            vec![hold(0.0, 0.0, at(0.0, 0.0, 10.0))],
            vec![hold(0.0, 0.0, at(0.0, 0.0, 10.0))],
        ])
        .unwrap();
        let cert = certify_curves(&c, &envelope(1.0));
        assert!(!cert.certified && cert.min_separation_m == 0.0, "{cert:?}");
        let teleport = BezierPiece {
            t0: 5.0,
            t1: 5.0,
            ctrl: [
                at(0.0, 0.0, 10.0),
                at(0.0, 0.0, 10.0),
                at(100.0, 0.0, 10.0),
                at(100.0, 0.0, 10.0),
            ],
        };
        assert!(matches!(
            Curves::new(vec![vec![teleport]]),
            Err(CurvesError::Jump { piece: 0, .. })
        ));
        let high = Curves::new(vec![vec![hold(0.0, 10.0, at(0.0, 0.0, 500.0))]]).unwrap();
        let mut env = envelope(1.0);
        env.altitude_ceiling_m = 100.0;
        assert!(matches!(
            certify_curves(&high, &env).violations[..],
            [Violation::Geofence { .. }]
        ));
        let kink = Curves::new(vec![vec![
            BezierPiece::line(0.0, 1.0, at(0.0, 0.0, 10.0), at(10.0, 0.0, 10.0)),
            BezierPiece::line(1.0, 2.0, at(10.0, 0.0, 10.0), at(0.0, 0.0, 10.0)),
        ]])
        .unwrap();
        let jumps: Vec<f64> = certify_curves(&kink, &envelope(1.0))
            .violations
            .iter()
            .filter_map(|v| match v {
                Violation::Limit { what, value, .. } if what == "velocity_jump" => Some(*value),
                _ => None,
            })
            .collect();
        assert_eq!(jumps.len(), 3, "{jumps:?}");
        assert!((jumps[1] - 20.0).abs() < 1e-9);
    }

    proptest! {
        // Cheap cases, and the reported closest approach depends on every pass of the sweep:
        // many of them (256 missed a pair measured with too low a cutoff; 2,000 found it).
        #![proptest_config(ProptestConfig::with_cases(2000))]

        /// Quintics written as Hermite cubics certify as the quintic plan does: the same
        /// verdict and, when a pair comes within two separations, the same closest distance
        /// (within the cubics' distance from the quintics).
        #[test]
        fn agrees_with_the_quintic_certificate(
            ends in prop::collection::vec((prop::array::uniform3(-8.0..8.0f64), prop::array::uniform3(-8.0..8.0f64)), 2..6),
            dur in 3.0f64..10.0,
        ) {
            let segs: Vec<Vec<crate::Quintic>> = ends
                .iter()
                .map(|(a, b)| {
                    let (a, b) = (Vec3::from(*a) + Vec3::new(0.0, 0.0, 20.0), Vec3::from(*b) + Vec3::new(0.0, 0.0, 20.0));
                    vec![crate::Quintic { t0: 0.0, duration_s: dur, p0: a, p1: b, turn: None }]
                })
                .collect();
            let plan = crate::Plan { segments: segs.clone(), phases: Vec::new(), duration_s: dur, proofs: Vec::new(), yaw: Vec::new() };
            let env = Envelope::new(Separation::sphere(1.5), PlanLimits {
                max_speed_horizontal_mps: 100.0, max_speed_vertical_mps: 100.0, max_accel_mps2: 100.0 });
            let want = certify(&plan, &env);
            let curves = Curves::new(segs.iter().map(|s| hermite(&s[0], 64)).collect()).unwrap();
            let got = certify_curves(&curves, &env);
            // 64 Hermite pieces stay within 1e-4 m of a quintic this size.
            if want.min_separation_m < 2.9 {
                prop_assert!((got.min_separation_m - want.min_separation_m).abs() < 1e-3,
                    "{} vs {}", got.min_separation_m, want.min_separation_m);
            }
            if (want.min_separation_m - 1.5).abs() > 1e-2 {
                prop_assert_eq!(got.certified, want.certified);
            }
        }

        /// The branch and bound's minimum of a random sextic is the true one (dense sampling
        /// never finds lower, and the value is attained).
        #[test]
        fn minimum_is_the_minimum(c in prop::array::uniform7(-5.0..5.0f64)) {
            let (v, u, lower) = minimum(&c, f64::INFINITY, 1e-12);
            let eval = |x: f64| {
                (0..7).map(|k| c[k] * BINOM[6][k] * x.powi(k as i32) * (1.0 - x).powi(6 - k as i32)).sum::<f64>()
            };
            prop_assert!((eval(u) - v).abs() < 1e-9);
            prop_assert!(lower <= v + 1e-12);
            for i in 0..=2000 {
                prop_assert!(eval(f64::from(i) / 2000.0) >= v - 1e-9);
            }
        }
    }
}
