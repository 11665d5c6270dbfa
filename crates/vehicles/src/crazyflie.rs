//! Crazyswarm2's trajectory CSV: one row per piece, `Duration,x^0,…,x^7,y^0,…,y^7,z^0,…,z^7,
//! yaw^0,…,yaw^7`, each axis a 7th-order polynomial in the piece's own time (seconds from its
//! start), as `uav_trajectory.py` reads and `upload_trajectory` sends.
//!
//! A planned straight segment is a rest-to-rest quintic, so it is exactly one piece (its
//! coefficients in seconds, `c₆ = c₇ = 0`); a turning one (a moving hold) is cut into at least
//! two pieces of at most ¾ rad, more until each is within half the tolerance, each the quintic
//! with the turn's position, velocity and acceleration at both ends, counted as refitted. The Crazyflie keeps trajectories in 4 KiB of memory, 132 bytes per
//! piece ([`MAX_PIECES`] = 31): consecutive holds at one point become one piece, and if a drone
//! still has too many, adjacent pieces are refitted as one, keeping position, velocity and
//! acceleration exact at both ends (`p₀ + Δ s(u) + u³(1−u)³(α + βu)` per axis, `α, β` by least
//! squares), cheapest first, each accepted only if it stays within the tolerance of the plan at
//! 1 kHz. A span where the drone stands on the ground is never merged, so a parked drone stays
//! exactly parked.
//!
//! Yaw is the plan's heading (rad, ENU, as Crazyswarm2's world frame) or 0 when it has none.
//! Pieces are cut where a heading piece starts, so each piece lies inside one heading blend
//! and carries it exactly (re-expanded about the piece's start; a moving segment cut that way
//! is re-expanded too and counted as refitted, its tiny rounding measured); pieces are merged
//! only where the heading is steady.
//!
//! Refitted pieces are not the certified trajectories, so they are certified again before they
//! are written ([`certify_pieces`]): a bound on how far each piece can be from the plan over
//! continuous time — the worst error at 1 kHz samples plus `M h²/8` between them, `M` bounding
//! the error's second derivative (the piece's, from its coefficients, plus the plan's certified
//! acceleration) — then the plan certified with its separation scaled by `1 + 2ε/min(h, v)`:
//! two drones each within `ε` of a plan that keeps that larger ellipsoid keep the real one; the
//! refitted pieces' own range (sampled, widened by `M h²/8`) is checked against the geofence
//! and the ceiling. The pieces' own speed and acceleration, bounded the
//! same way, are checked against the limits. The bound is for the pieces as written (f64);
//! the Crazyflie evaluates them in f32, which adds rounding of the order of 10⁻⁵ m not counted
//! here.

use aeroswarm_plan::quintic::Quintic;
use aeroswarm_plan::{Certificate, Envelope, Plan};
use aeroswarm_types::Vec3;
use nalgebra::{Matrix2, Vector2};

/// Pieces a Crazyflie can hold: 4096 bytes of trajectory memory over 132 bytes per
/// `poly4d` piece (4 × 8 floats and a duration).
pub const MAX_PIECES: usize = 31;

/// One piece: a duration and 8 coefficients per axis (x, y, z, yaw), lowest power first, in
/// seconds from the piece's start.
#[derive(Debug, Clone, PartialEq)]
pub struct Piece {
    /// Duration (s).
    pub duration: f64,
    /// `[x, y, z, yaw]` coefficients.
    pub coef: [[f64; 8]; 4],
    /// Fitted over several planned segments (not one of them exactly).
    pub refitted: bool,
}

impl Piece {
    /// Position at `t` seconds into the piece.
    pub fn eval(&self, t: f64) -> Vec3 {
        let ax = |c: &[f64; 8]| c.iter().rev().fold(0.0, |acc, &k| acc * t + k);
        Vec3::new(ax(&self.coef[0]), ax(&self.coef[1]), ax(&self.coef[2]))
    }
}

/// Why a trajectory cannot be exported.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExportError {
    /// The refitted pieces, as written, break a limit the plan keeps.
    #[error(
        "drone {drone}: the exported pieces reach {what} {value:.3}, above {limit:.3} (the limit with its refit margin)"
    )]
    RefitLimit {
        /// The drone.
        drone: usize,
        /// Which limit ("horizontal speed (m/s)", …).
        what: &'static str,
        /// The bound reached.
        value: f64,
        /// The limit.
        limit: f64,
    },
    /// The refitted pieces could not be certified: the plan does not keep the separation
    /// enlarged by how far they may stray.
    #[error(
        "the exported pieces stray up to {deviation_m:.4} m from the plan, and the plan does not keep the separation enlarged by that (clearance {clearance:.4} against {scale:.4}× the separation, drones {pair:?} at t = {time_s:.2} s; first violation: {first}); lower --tolerance"
    )]
    RefitNotCertified {
        /// The continuous-time bound on the pieces' distance from the plan (m).
        deviation_m: f64,
        /// The separation scale the plan was checked against.
        scale: f64,
        /// The plan's smallest clearance against that scaled separation.
        clearance: f64,
        /// The closest pair.
        pair: [usize; 2],
        /// When.
        time_s: f64,
        /// The certificate's first violation, as JSON.
        first: String,
    },
    /// Even refitted, the drone needs more pieces than a Crazyflie holds.
    #[error(
        "drone {drone}: {pieces} pieces after merging, more than the Crazyflie's {max}; no further refit stays within {tolerance_m} m and the plan's speed and acceleration limits"
    )]
    TooManyPieces {
        /// The drone.
        drone: usize,
        /// Pieces left.
        pieces: usize,
        /// The limit.
        max: usize,
        /// The tolerance.
        tolerance_m: f64,
    },
}

/// The blend `s(u) = 10u³ − 15u⁴ + 6u⁵` as coefficients of `u`.
const BLEND: [f64; 8] = [0.0, 0.0, 0.0, 10.0, -15.0, 6.0, 0.0, 0.0];
/// `u³(1−u)³ = u³ − 3u⁴ + 3u⁵ − u⁶`.
const BUMP: [f64; 8] = [0.0, 0.0, 0.0, 1.0, -3.0, 3.0, -1.0, 0.0];
/// `u⁴(1−u)³ = u⁴ − 3u⁵ + 3u⁶ − u⁷`.
const BUMP_U: [f64; 8] = [0.0, 0.0, 0.0, 0.0, 1.0, -3.0, 3.0, -1.0];

/// A piece from per-axis coefficients in `u = t / duration`.
fn from_u(duration: f64, u_coef: [[f64; 8]; 3]) -> Piece {
    let mut coef = [[0.0; 8]; 4];
    for a in 0..3 {
        for k in 0..8 {
            coef[a][k] = u_coef[a][k] / duration.powi(k as i32);
        }
    }
    Piece {
        duration,
        coef,
        refitted: false,
    }
}

/// A planned segment as one exact piece.
pub fn exact_piece(q: &Quintic) -> Piece {
    let mut u = [[0.0; 8]; 3];
    for (a, ua) in u.iter_mut().enumerate() {
        let d = q.p1[a] - q.p0[a];
        for k in 0..8 {
            ua[k] = BLEND[k] * d;
        }
        ua[0] = q.p0[a];
    }
    from_u(q.duration_s, u)
}

/// `Σ c_k (u0 + s/T)^k` as coefficients of `s`: a polynomial in `u = (t − t0)/T` re-expanded in
/// seconds from the time where `u = u0`.
fn shifted(c_u: &[f64; 8], u0: f64, duration: f64) -> [f64; 8] {
    let mut out = [0.0; 8];
    for (k, &c) in c_u.iter().enumerate() {
        if c == 0.0 {
            continue;
        }
        let mut binom = 1.0;
        for (j, o) in out.iter_mut().enumerate().take(k + 1) {
            *o += c * binom * u0.powi((k - j) as i32) / duration.powi(j as i32);
            binom = binom * (k - j) as f64 / (j + 1) as f64;
        }
    }
    out
}

/// The part `[ta, tb]` of segment `q` as a piece (exact when it is the whole segment).
fn sub_piece(q: &Quintic, ta: f64, tb: f64) -> Piece {
    if (ta - q.t0).abs() < 1e-12 && (tb - q.t1()).abs() < 1e-12 || q.p0 == q.p1 {
        return Piece {
            duration: tb - ta,
            ..exact_piece(&Quintic {
                t0: ta,
                duration_s: tb - ta,
                ..*q
            })
        };
    }
    let u0 = (ta - q.t0) / q.duration_s;
    let mut coef = [[0.0; 8]; 4];
    for (a, c) in coef.iter_mut().take(3).enumerate() {
        let d = q.p1[a] - q.p0[a];
        let mut u = BLEND.map(|k| k * d);
        u[0] = q.p0[a];
        *c = shifted(&u, u0, q.duration_s);
    }
    Piece {
        duration: tb - ta,
        coef,
        refitted: true,
    }
}

/// The heading over `[t0, t0 + duration]` of drone `d` as yaw coefficients, when one heading
/// blend covers it (the pieces are cut at the blends' starts); `None` otherwise.
fn yaw_coefficients(plan: &Plan, d: usize, t0: f64, duration: f64) -> Option<[f64; 8]> {
    let Some(track) = plan.yaw.get(d) else {
        return Some([0.0; 8]);
    };
    let t1 = t0 + duration;
    let covering: Vec<&aeroswarm_plan::yaw::YawSegment> = track
        .iter()
        .filter(|s| s.t1() > t0 + 1e-9 && s.t0 < t1 - 1e-9)
        .collect();
    let steady = |s: &&aeroswarm_plan::yaw::YawSegment| s.y0 == s.y1;
    match covering[..] {
        [] => Some([
            track.last().map_or(0.0, |s| s.y1),
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ]),
        [s] => {
            let mut u = [0.0; 8];
            u[..6].copy_from_slice(&s.coefficients());
            Some(shifted(&u, (t0 - s.t0) / s.duration_s, s.duration_s))
        }
        _ if covering.iter().all(steady) && covering.iter().all(|s| s.y0 == covering[0].y0) => {
            Some([covering[0].y0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        }
        _ => None,
    }
}

/// The part `[ta, tb]` of segment `q` as the quintic with `q`'s position, velocity and
/// acceleration at both ends (per axis in seconds from `ta`).
fn hermite_piece(q: &Quintic, ta: f64, tb: f64) -> Piece {
    let h = tb - ta;
    let (p0, v0, a0) = q.eval(ta);
    let (p1, v1, a1) = q.eval(tb);
    let mut coef = [[0.0; 8]; 4];
    for (a, c) in coef.iter_mut().take(3).enumerate() {
        let (dp, sv, dv) = (p1[a] - p0[a], v0[a], v1[a]);
        c[0] = p0[a];
        c[1] = sv;
        c[2] = a0[a] / 2.0;
        c[3] = (20.0 * dp - (8.0 * dv + 12.0 * sv) * h - (3.0 * a0[a] - a1[a]) * h * h)
            / (2.0 * h.powi(3));
        c[4] = (-30.0 * dp + (14.0 * dv + 16.0 * sv) * h + (3.0 * a0[a] - 2.0 * a1[a]) * h * h)
            / (2.0 * h.powi(4));
        c[5] = (12.0 * dp - 6.0 * (dv + sv) * h - (a0[a] - a1[a]) * h * h) / (2.0 * h.powi(5));
    }
    Piece {
        duration: h,
        coef,
        refitted: true,
    }
}

/// The piece boundaries of turning segment `q` (with the heading `cuts` inside it): `k ≥ 2`
/// pieces even in blend, at most ¾ rad each, doubled until every [`hermite_piece`] stays
/// within `tol_m` of the turn at 1 kHz; `None` past `budget` pieces.
fn turn_edges(q: &Quintic, cuts: &[f64], tol_m: f64, budget: usize) -> Option<Vec<f64>> {
    let angle = q.turn.map_or(0.0, |t| t.angle_rad.abs());
    let mut k = ((angle / 0.75).ceil() as usize).max(2);
    loop {
        let mut edges: Vec<f64> = (0..=k)
            .map(|i| time_at_blend(q, i as f64 / k as f64))
            .collect();
        edges.extend(
            cuts.iter()
                .copied()
                .filter(|&c| c > q.t0 + 1e-6 && c < q.t1() - 1e-6),
        );
        edges.sort_by(f64::total_cmp);
        edges.dedup_by(|b, a| *b - *a < 1e-6);
        if edges.len() - 1 > budget {
            return None;
        }
        let worst = edges
            .windows(2)
            .map(|w| {
                let piece = hermite_piece(q, w[0], w[1]);
                let steps = ((piece.duration * 1000.0).ceil() as usize).max(1);
                (0..=steps)
                    .map(|i| {
                        let t = piece.duration * i as f64 / steps as f64;
                        (piece.eval(t) - q.eval(w[0] + t).0).norm()
                    })
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max);
        if worst <= tol_m {
            return Some(edges);
        }
        k *= 2;
    }
}

/// A span of the plan: start time, duration, and the positions it must follow.
#[derive(Debug, Clone)]
struct Span {
    t0: f64,
    duration: f64,
    p0: Vec3,
    p1: Vec3,
    /// At rest throughout (a hold's span, or holds merged).
    hold: bool,
    piece: Piece,
}

/// When segment `q` reaches blend `s` (bisection on the monotone blend).
fn time_at_blend(q: &Quintic, s: f64) -> f64 {
    let (mut lo, mut hi) = (q.t0, q.t1());
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if q.blend(mid) < s {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    if s <= 0.0 {
        q.t0
    } else if s >= 1.0 {
        q.t1()
    } else {
        0.5 * (lo + hi)
    }
}

/// Fits one piece to the plan over `[t0, t0 + duration]` with rest-to-rest ends: returns it
/// and its worst error (m) at 1 kHz.
fn refit(plan: &Plan, d: usize, t0: f64, duration: f64) -> (Piece, f64) {
    let p0 = plan.sample(d, t0).position;
    let p1 = plan.sample(d, t0 + duration).position;
    let samples = ((duration * 200.0).ceil() as usize).max(50);
    let mut u = [[0.0; 8]; 3];
    for a in 0..3 {
        // Least squares for α, β in r(u) = α b₁(u) + β b₂(u), r the residual after the blend.
        let (mut m, mut rhs) = (Matrix2::zeros(), Vector2::zeros());
        for k in 0..=samples {
            let uu = k as f64 / samples as f64;
            let poly = |c: &[f64; 8]| c.iter().rev().fold(0.0, |acc, &x| acc * uu + x);
            let target = plan.sample(d, t0 + uu * duration).position[a];
            let r = target - p0[a] - (p1[a] - p0[a]) * poly(&BLEND);
            let b = Vector2::new(poly(&BUMP), poly(&BUMP_U));
            m += b * b.transpose();
            rhs += b * r;
        }
        let ab = m.try_inverse().map_or(Vector2::zeros(), |mi| mi * rhs);
        for k in 0..8 {
            u[a][k] = BLEND[k] * (p1[a] - p0[a]) + ab[0] * BUMP[k] + ab[1] * BUMP_U[k];
        }
        u[a][0] += p0[a];
    }
    let piece = Piece {
        refitted: true,
        ..from_u(duration, u)
    };
    let steps = (duration * 1000.0).ceil() as usize;
    let err = (0..=steps)
        .map(|k| {
            let t = duration * k as f64 / steps.max(1) as f64;
            (piece.eval(t) - plan.sample(d, t0 + t).position).norm()
        })
        .fold(0.0, f64::max);
    (piece, err)
}

/// Drone `d`'s pieces: exact per segment, holds merged, refitted down to [`MAX_PIECES`] within
/// `tolerance_m` and within `envelope`'s speed and acceleration limits, never merging a hold on
/// its ground (a parked drone stays exactly parked). Returns the pieces and the worst refit
/// error at 1 kHz (0 when all are exact).
pub fn pieces(
    plan: &Plan,
    d: usize,
    fit: &Fit,
    envelope: &Envelope,
) -> Result<(Vec<Piece>, f64), ExportError> {
    let tolerance_m = fit.tolerance_m;
    let ground_z = envelope.ground_z_m;
    let mut spans: Vec<Span> = Vec::new();
    // Where a heading blend starts: pieces are cut there so each carries one blend exactly.
    let cuts: Vec<f64> = plan
        .yaw
        .get(d)
        .map(|t| t.iter().skip(1).map(|s| s.t0).collect())
        .unwrap_or_default();
    let mut turn_pieces = 0;
    for q in &plan.segments[d] {
        let mut edges = vec![q.t0];
        edges.extend(
            cuts.iter()
                .copied()
                .filter(|&c| c > q.t0 + 1e-6 && c < q.t1() - 1e-6),
        );
        edges.push(q.t1());
        if q.turn.is_some() {
            // A turn is no polynomial: pieces cut evenly in its blend, at least two and at
            // most ¾ rad each, doubled until each, a quintic with the turn's position,
            // velocity and acceleration at both ends, stays within half the tolerance at
            // 1 kHz (refitted, so measured and certified like any refit). Pieces of a turn
            // never merge (they do not start and end at rest), so a drone whose turns alone
            // need more than the Crazyflie holds is refused.
            edges = turn_edges(
                q,
                &cuts,
                tolerance_m / 2.0,
                MAX_PIECES - turn_pieces.min(MAX_PIECES),
            )
            .ok_or(ExportError::TooManyPieces {
                drone: d,
                pieces: MAX_PIECES + 1,
                max: MAX_PIECES,
                tolerance_m,
            })?;
            turn_pieces += edges.len() - 1;
        }
        for w in edges.windows(2) {
            let (ta, tb) = (w[0], w[1]);
            let (p0, p1) = (plan.sample(d, ta).position, plan.sample(d, tb).position);
            if q.turn.is_some() {
                spans.push(Span {
                    t0: ta,
                    duration: tb - ta,
                    p0,
                    p1,
                    hold: false,
                    piece: hermite_piece(q, ta, tb),
                });
                continue;
            }
            let hold = (q.p1 - q.p0).norm() < 1e-9;
            // Only a hold merges with a hold before it: a turn may end where it started.
            if let Some(last) = spans.last_mut()
                && hold
                && last.hold
                && (last.p1 - q.p0).norm() < 1e-9
                && yaw_coefficients(plan, d, last.t0, tb - last.t0).is_some()
            {
                last.duration = tb - last.t0;
                last.piece = exact_piece(&Quintic {
                    t0: last.t0,
                    duration_s: last.duration,
                    p0: last.p0,
                    p1: last.p1,
                    turn: None,
                });
                continue;
            }
            spans.push(Span {
                t0: ta,
                duration: tb - ta,
                p0: if hold { q.p0 } else { p0 },
                p1: if hold { q.p1 } else { p1 },
                hold,
                piece: sub_piece(q, ta, tb),
            });
        }
    }
    let mut worst = 0.0f64;
    while spans.len() > MAX_PIECES {
        // The adjacent pair whose one-piece refit strays least.
        // Parked as the certificate counts it: at rest, within a micrometre of the ground.
        let parked = |s: &Span| s.hold && ground_z.is_some_and(|g| s.p0.z <= g + 1e-6);
        // A refit is rest to rest: only spans that start and end at rest are merged.
        let rest = |t: f64| plan.sample(d, t).velocity.norm() < 1e-9;
        let best = (0..spans.len() - 1)
            .filter(|&i| !parked(&spans[i]) && !parked(&spans[i + 1]))
            .filter(|&i| rest(spans[i].t0) && rest(spans[i + 1].t0 + spans[i + 1].duration))
            .filter(|&i| {
                let (a, b) = (&spans[i], &spans[i + 1]);
                yaw_coefficients(plan, d, a.t0, a.duration + b.duration).is_some()
            })
            .filter_map(|i| {
                let (a, b) = (&spans[i], &spans[i + 1]);
                let (piece, err) = refit(plan, d, a.t0, a.duration + b.duration);
                let pb = piece_bounds(plan, d, a.t0, &piece, envelope.max_accel_mps2);
                within_limits(&pb, &envelope.limits_of(d), fit.limit_margin)
                    .is_none()
                    .then_some((err, i, piece))
            })
            .min_by(|x, y| x.0.total_cmp(&y.0));
        match best {
            Some((err, i, piece)) if err <= tolerance_m => {
                worst = worst.max(err);
                let b = spans.remove(i + 1);
                let a = &mut spans[i];
                a.duration += b.duration;
                a.p1 = b.p1;
                a.hold = false;
                a.piece = piece;
            }
            _ => {
                return Err(ExportError::TooManyPieces {
                    drone: d,
                    pieces: spans.len(),
                    max: MAX_PIECES,
                    tolerance_m,
                });
            }
        }
    }
    Ok((
        spans
            .into_iter()
            .map(|s| {
                let mut piece = s.piece;
                // Every span lies in one heading blend (cut and merged so above).
                piece.coef[3] = yaw_coefficients(plan, d, s.t0, s.duration).unwrap_or([0.0; 8]);
                piece
            })
            .collect(),
        worst,
    ))
}

/// The `n`-th derivative of the polynomial `c` at `t`.
fn derivative(c: &[f64; 8], n: u32, t: f64) -> f64 {
    (n as usize..8).rev().fold(0.0, |acc, k| {
        let f: f64 = (0..n).map(|j| (k as u32 - j) as f64).product();
        acc * t + f * c[k]
    })
}

/// A bound on the `n`-th derivative's size over the piece: per axis `Σ k!/(k−n)! |c_k| T^(k−n)`,
/// combined over the three axes as a Euclidean norm.
fn derivative_bound(p: &Piece, n: u32) -> f64 {
    (0..3)
        .map(|a| axis_bound(p, n, a))
        .map(|b| b * b)
        .sum::<f64>()
        .sqrt()
}

/// [`derivative_bound`] of axis `a` alone.
fn axis_bound(p: &Piece, n: u32, a: usize) -> f64 {
    let c = &p.coef[a];
    (n as usize..8)
        .map(|k| {
            let f: f64 = (0..n).map(|j| (k as u32 - j) as f64).product();
            f * c[k].abs() * p.duration.powi(k as i32 - n as i32)
        })
        .sum::<f64>()
}

/// How drone `d`'s pieces fly, bounded over continuous time.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PieceBounds {
    /// Largest distance from the plan (m).
    pub deviation_m: f64,
    /// Largest horizontal speed (m/s).
    pub speed_horizontal_mps: f64,
    /// Largest vertical speed (m/s).
    pub speed_vertical_mps: f64,
    /// Largest acceleration (m/s²).
    pub accel_mps2: f64,
}

/// Bounds for one piece of drone `d` starting at show time `t0`, against `plan`, whose
/// acceleration is at most `plan_accel_mps2`: sampled at 1 kHz, then widened by what the next
/// derivative allows between samples (`M h²/8` for the distance, `M h/2` for speed and
/// acceleration).
fn piece_bounds(plan: &Plan, d: usize, t0: f64, p: &Piece, plan_accel_mps2: f64) -> PieceBounds {
    let steps = ((p.duration * 1000.0).ceil() as usize).max(1);
    let h = p.duration / steps as f64;
    let (acc, jerk) = (derivative_bound(p, 2), derivative_bound(p, 3));
    let mut s = PieceBounds::default();
    for k in 0..=steps {
        let t = h * k as f64;
        let at = |n| {
            Vec3::new(
                derivative(&p.coef[0], n, t),
                derivative(&p.coef[1], n, t),
                derivative(&p.coef[2], n, t),
            )
        };
        s.deviation_m = s
            .deviation_m
            .max((p.eval(t) - plan.sample(d, t0 + t).position).norm());
        let v = at(1);
        s.speed_horizontal_mps = s.speed_horizontal_mps.max(v.xy().norm());
        s.speed_vertical_mps = s.speed_vertical_mps.max(v.z.abs());
        s.accel_mps2 = s.accel_mps2.max(at(2).norm());
    }
    PieceBounds {
        deviation_m: s.deviation_m + (acc + plan_accel_mps2) * h * h / 8.0,
        speed_horizontal_mps: s.speed_horizontal_mps + acc * h / 2.0,
        speed_vertical_mps: s.speed_vertical_mps + acc * h / 2.0,
        accel_mps2: s.accel_mps2 + jerk * h / 2.0,
    }
}

/// The bounds of drone `d`'s refitted pieces (exact pieces are the plan's own polynomials and
/// add nothing; their limits are the plan's, already certified).
pub fn bounds(plan: &Plan, d: usize, pieces: &[Piece], plan_accel_mps2: f64) -> PieceBounds {
    let mut b = PieceBounds::default();
    let mut t0 = plan.segments[d].first().map_or(0.0, |q| q.t0);
    for p in pieces {
        if p.refitted {
            let pb = piece_bounds(plan, d, t0, p, plan_accel_mps2);
            b.deviation_m = b.deviation_m.max(pb.deviation_m);
            b.speed_horizontal_mps = b.speed_horizontal_mps.max(pb.speed_horizontal_mps);
            b.speed_vertical_mps = b.speed_vertical_mps.max(pb.speed_vertical_mps);
            b.accel_mps2 = b.accel_mps2.max(pb.accel_mps2);
        }
        t0 += p.duration;
    }
    b
}

/// Where a refitted piece of `pieces` (starting at `t0`) may leave `envelope`'s geofence or
/// ceiling, if anywhere: `(time, position)`. Each piece is sampled at 1 kHz or finer and its
/// range widened by `M·h²/8` (`M` bounding its second derivative, [`derivative_bound`]), the
/// most a polynomial strays from its samples' chords.
fn outside(pieces: &[Piece], t0: f64, envelope: &Envelope) -> Option<(f64, Vec3)> {
    let mut start = t0;
    for p in pieces {
        if p.refitted {
            let steps = ((p.duration * 1000.0).ceil() as usize).max(1);
            let h = p.duration / steps as f64;
            // Per axis: a piece level in height (a ground robot's) does not stray in it.
            let margin = [0, 1, 2].map(|a| axis_bound(p, 2, a) * h * h / 8.0);
            for k in 0..=steps {
                let t = p.duration * k as f64 / steps as f64;
                let q = p.eval(t);
                let fenced = envelope.geofence.is_none_or(|f| {
                    (0..3).all(|a| q[a] - margin[a] >= f.min[a] && q[a] + margin[a] <= f.max[a])
                });
                if !fenced || q.z + margin[2] > envelope.altitude_ceiling_m {
                    return Some((start + t, q));
                }
            }
        }
        start += p.duration;
    }
    None
}

/// How pieces are fitted: how far a refit may stray from the plan, and by what fraction its
/// speed and acceleration may exceed the plan's limits (a transition timed by the planner runs
/// at its limit, and a piece fitted over it and the hold after overshoots a little; the
/// separation is certified with no such margin).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fit {
    /// Largest distance of a refit from the plan at 1 kHz (m).
    pub tolerance_m: f64,
    /// Fraction by which a refit's speed and acceleration may exceed the limits.
    pub limit_margin: f64,
}

impl Default for Fit {
    fn default() -> Self {
        Fit {
            tolerance_m: 0.05,
            limit_margin: 0.25,
        }
    }
}

/// The first limit of `envelope`, widened by `margin`, that `b` breaks: which, the bound, the
/// limit (within a micrometre's rounding, as the planner's own certificate allows).
fn within_limits(
    b: &PieceBounds,
    limits: &aeroswarm_plan::PlanLimits,
    margin: f64,
) -> Option<(&'static str, f64, f64)> {
    [
        (
            "horizontal speed (m/s)",
            b.speed_horizontal_mps,
            limits.max_speed_horizontal_mps,
        ),
        (
            "vertical speed (m/s)",
            b.speed_vertical_mps,
            limits.max_speed_vertical_mps,
        ),
        ("acceleration (m/s²)", b.accel_mps2, limits.max_accel_mps2),
    ]
    .into_iter()
    .map(|(what, value, limit)| (what, value, limit * (1.0 + margin)))
    .find(|&(_, value, limit)| value > limit * (1.0 + 1e-6))
}

/// The certificate of every drone's pieces (`pieces[d]`) against `envelope`, the plan's.
#[derive(Debug, Clone)]
pub struct PiecesCertificate {
    /// The worst continuous-time distance of any piece from the plan (m).
    pub deviation_m: f64,
    /// The separation scale the plan was certified against.
    pub separation_scale: f64,
    /// The refitted pieces' peaks (zero when none is refitted).
    pub refit_peaks: PieceBounds,
    /// The plan's certificate against the enlarged separation and the narrowed fence.
    pub certificate: Certificate,
}

/// Certifies the pieces: every refitted piece's speed and acceleration within the limits, and
/// the plan certified against the separation enlarged, and the fence and ceiling narrowed, by
/// how far those pieces may stray (see the module documentation). Exact pieces are the
/// certified polynomials themselves, written to the last bit, and count as not straying.
pub fn certify_pieces(
    plan: &Plan,
    pieces: &[Vec<Piece>],
    envelope: &Envelope,
    fit: &Fit,
) -> Result<PiecesCertificate, ExportError> {
    let mut eps = 0.0f64;
    let mut peaks = PieceBounds::default();
    for (d, ps) in pieces.iter().enumerate() {
        let b = bounds(plan, d, ps, envelope.max_accel_mps2);
        peaks.speed_horizontal_mps = peaks.speed_horizontal_mps.max(b.speed_horizontal_mps);
        peaks.speed_vertical_mps = peaks.speed_vertical_mps.max(b.speed_vertical_mps);
        peaks.accel_mps2 = peaks.accel_mps2.max(b.accel_mps2);
        // A mixed fleet's drone within its own type's limits.
        if let Some((what, value, limit)) =
            within_limits(&b, &envelope.limits_of(d), fit.limit_margin)
        {
            return Err(ExportError::RefitLimit {
                drone: d,
                what,
                value,
                limit,
            });
        }
        eps = eps.max(b.deviation_m);
    }
    let sep = envelope.separation;
    let scale = 1.0 + 2.0 * eps / sep.horizontal_m.min(sep.vertical_m);
    // The geofence and the ceiling are checked on the refitted pieces themselves (the exact
    // ones are the plan's own segments, which the certificate checks): narrowing the fence by
    // the deviation would put a drone parked on a fence's floor outside it.
    for (d, ps) in pieces.iter().enumerate() {
        if let Some((t, p)) = outside(ps, plan.segments[d].first().map_or(0.0, |q| q.t0), envelope)
        {
            return Err(ExportError::RefitNotCertified {
                deviation_m: eps,
                scale,
                clearance: f64::NAN,
                pair: [d, d],
                time_s: t,
                first: format!(
                    "a refitted piece of drone {d} leaves the geofence or the ceiling near {p:?}"
                ),
            });
        }
    }
    let narrowed = envelope.separations_scaled_by(scale);
    let certificate = aeroswarm_plan::certify(plan, &narrowed);
    if !certificate.certified {
        return Err(ExportError::RefitNotCertified {
            deviation_m: eps,
            scale,
            clearance: certificate.min_clearance,
            pair: certificate.closest_pair,
            time_s: certificate.closest_time_s,
            first: certificate
                .violations
                .first()
                .map(|v| serde_json::to_string(v).unwrap_or_default())
                .unwrap_or_default(),
        });
    }
    Ok(PiecesCertificate {
        deviation_m: eps,
        separation_scale: scale,
        refit_peaks: peaks,
        certificate,
    })
}

/// The CSV text of `pieces`, as Crazyswarm2 reads it.
pub fn csv(pieces: &[Piece]) -> String {
    let mut out = String::from("Duration");
    for axis in ["x", "y", "z", "yaw"] {
        for k in 0..8 {
            out.push_str(&format!(",{axis}^{k}"));
        }
    }
    out.push('\n');
    for p in pieces {
        out.push_str(&format!("{}", p.duration));
        for axis in &p.coef {
            for c in axis {
                out.push_str(&format!(",{c:e}"));
            }
        }
        out.push('\n');
    }
    out
}
