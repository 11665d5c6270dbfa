//! Crazyswarm2's trajectory CSV: one row per piece, `Duration,x^0,…,x^7,y^0,…,y^7,z^0,…,z^7,
//! yaw^0,…,yaw^7`, each axis a 7th-order polynomial in the piece's own time (seconds from its
//! start), as `uav_trajectory.py` reads and `upload_trajectory` sends.
//!
//! A planned segment is a rest-to-rest quintic, so it is exactly one piece (its coefficients in
//! seconds, `c₆ = c₇ = 0`). The Crazyflie keeps trajectories in 4 KiB of memory, 132 bytes per
//! piece ([`MAX_PIECES`] = 31): consecutive holds at one point become one piece, and if a drone
//! still has too many, adjacent pieces are refitted as one, keeping position, velocity and
//! acceleration exact at both ends (`p₀ + Δ s(u) + u³(1−u)³(α + βu)` per axis, `α, β` by least
//! squares), cheapest first, each accepted only if it stays within the tolerance of the plan at
//! 1 kHz. Yaw is 0 (the plan has none).

use aeroswarm_plan::Plan;
use aeroswarm_plan::quintic::Quintic;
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
    /// Even refitted, the drone needs more pieces than a Crazyflie holds.
    #[error(
        "drone {drone}: {pieces} pieces after merging, more than the Crazyflie's {max}; no further refit stays within {tolerance_m} m"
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
    Piece { duration, coef }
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

/// A span of the plan: start time, duration, and the positions it must follow.
#[derive(Debug, Clone)]
struct Span {
    t0: f64,
    duration: f64,
    p0: Vec3,
    p1: Vec3,
    piece: Piece,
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
    let piece = from_u(duration, u);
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
/// `tolerance_m`. Returns the pieces and the worst refit error (0 when all are exact).
pub fn pieces(plan: &Plan, d: usize, tolerance_m: f64) -> Result<(Vec<Piece>, f64), ExportError> {
    let mut spans: Vec<Span> = Vec::new();
    for q in &plan.segments[d] {
        let hold = (q.p1 - q.p0).norm() < 1e-9;
        if let Some(last) = spans.last_mut()
            && hold
            && (last.p1 - last.p0).norm() < 1e-9
            && (last.p1 - q.p0).norm() < 1e-9
        {
            last.duration += q.duration_s;
            last.piece = exact_piece(&Quintic {
                t0: last.t0,
                duration_s: last.duration,
                p0: last.p0,
                p1: last.p1,
            });
            continue;
        }
        spans.push(Span {
            t0: q.t0,
            duration: q.duration_s,
            p0: q.p0,
            p1: q.p1,
            piece: exact_piece(q),
        });
    }
    let mut worst = 0.0f64;
    while spans.len() > MAX_PIECES {
        // The adjacent pair whose one-piece refit strays least.
        let best = (0..spans.len() - 1)
            .map(|i| {
                let (a, b) = (&spans[i], &spans[i + 1]);
                let (piece, err) = refit(plan, d, a.t0, a.duration + b.duration);
                (err, i, piece)
            })
            .min_by(|x, y| x.0.total_cmp(&y.0));
        match best {
            Some((err, i, piece)) if err <= tolerance_m => {
                worst = worst.max(err);
                let b = spans.remove(i + 1);
                let a = &mut spans[i];
                a.duration += b.duration;
                a.p1 = b.p1;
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
    Ok((spans.into_iter().map(|s| s.piece).collect(), worst))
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
