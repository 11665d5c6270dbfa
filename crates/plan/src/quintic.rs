//! Rest-to-rest minimum-jerk segments: `p(τ) = p0 + (p1 − p0)·(10τ³ − 15τ⁴ + 6τ⁵)`, `τ = t/T`.
//!
//! Velocity and acceleration are zero at both ends. Along the straight path the speed peaks at
//! `15/8 · D/T` (τ = ½) and the acceleration at `10/√3 · D/T²` (τ = ½ ∓ √3/6), which gives the
//! shortest duration that respects given limits in closed form.

use aeroswarm_types::Vec3;
use aeroswarm_types::lanes::{Lane, all, any, clamp};
use nalgebra::Vector3;
use serde::Serialize;

/// Peak of `s'(τ)` for the quintic blend `s(τ)`.
pub const PEAK_VEL: f64 = 15.0 / 8.0;
/// Peak of `|s''(τ)|`.
pub const PEAK_ACC: f64 = 5.773_502_691_896_258; // 10/√3

/// One rest-to-rest segment from `p0` at `t0` to `p1` at `t0 + duration_s`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quintic {
    /// Start time (s).
    pub t0: f64,
    /// Duration (s, > 0).
    pub duration_s: f64,
    /// Start position (m, ENU).
    pub p0: Vec3,
    /// End position (m, ENU).
    pub p1: Vec3,
}

impl Quintic {
    /// Position, velocity and acceleration at absolute time `t` (clamped to the segment).
    #[inline]
    pub fn eval(&self, t: f64) -> (Vec3, Vec3, Vec3) {
        eval_lanes(self.t0, self.duration_s, self.p0, self.p1, t)
    }

    /// End time (s).
    #[inline]
    pub fn t1(&self) -> f64 {
        self.t0 + self.duration_s
    }

    /// Peak horizontal speed, vertical speed and acceleration (m/s, m/s, m/s²).
    pub fn peaks(&self) -> (f64, f64, f64) {
        let d = self.p1 - self.p0;
        let t = self.duration_s;
        (
            PEAK_VEL * d.xy().norm() / t,
            PEAK_VEL * d.z.abs() / t,
            PEAK_ACC * d.norm() / (t * t),
        )
    }
}

/// [`Quintic::eval`] of the segment `(t0, duration, p0, p1)` on one drone (`T = f64`) or
/// several side by side ([`aeroswarm_types::lanes`]), the same operations on every lane.
#[inline(always)]
pub fn eval_lanes<T: Lane>(
    t0: T,
    duration_s: T,
    p0: Vector3<T>,
    p1: Vector3<T>,
    t: T,
) -> (Vector3<T>, Vector3<T>, Vector3<T>) {
    // A hold (the same point at both ends) is that point at rest, whatever the time: the
    // polynomial's value too (d = 0, up to the sign of zero), without evaluating it.
    let hold = p0.x.simd_eq(p1.x) & p0.y.simd_eq(p1.y) & p0.z.simd_eq(p1.z);
    let rest = Vector3::repeat(T::k(0.0));
    if all(hold) {
        return (p0, rest, rest);
    }
    let one = T::k(1.0);
    let tau = clamp((t - t0) / duration_s, T::k(0.0), one);
    let (t2, t3) = (tau * tau, tau * tau * tau);
    let s = t3 * (T::k(10.0) - T::k(15.0) * tau + T::k(6.0) * t2);
    let ds = T::k(30.0) * t2 * (one - tau) * (one - tau) / duration_s;
    let dds = T::k(60.0) * tau * (one - tau) * (one - T::k(2.0) * tau) / (duration_s * duration_s);
    let d = p1 - p0;
    let (p, v, a) = (p0 + d * s, d * ds, d * dds);
    if !any(hold) {
        return (p, v, a);
    }
    let pick = |h: Vector3<T>, c: Vector3<T>| h.zip_map(&c, |h, c| T::pick(hold, h, c));
    (pick(p0, p), pick(rest, v), pick(rest, a))
}

/// The shortest duration for a straight quintic over `d` that keeps horizontal speed ≤ `vh`,
/// vertical speed ≤ `vz` and acceleration ≤ `a`.
pub fn min_duration(d: Vec3, vh: f64, vz: f64, a: f64) -> f64 {
    (PEAK_VEL * d.xy().norm() / vh)
        .max(PEAK_VEL * d.z.abs() / vz)
        .max((PEAK_ACC * d.norm() / a).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn min_duration_respects_limits_at_fine_sampling(
            d in prop::array::uniform3(-80.0..80.0f64), vh in 1.0..15.0f64, vz in 0.5..5.0f64, a in 0.5..8.0f64,
        ) {
            let d = Vec3::from(d);
            let t = min_duration(d, vh, vz, a);
            prop_assume!(t > 1e-6);
            let q = Quintic { t0: 3.0, duration_s: t, p0: Vec3::zeros(), p1: d };
            // Checked by sampling, independently of the closed-form peaks.
            let (mut mh, mut mz, mut ma) = (0.0f64, 0.0f64, 0.0f64);
            for k in 0..=2000 {
                let (_, v, acc) = q.eval(3.0 + t * k as f64 / 2000.0);
                mh = mh.max(v.xy().norm());
                mz = mz.max(v.z.abs());
                ma = ma.max(acc.norm());
            }
            prop_assert!(mh <= vh * (1.0 + 1e-9) && mz <= vz * (1.0 + 1e-9) && ma <= a * (1.0 + 1e-9));
            // And it is tight: one limit is reached (within sampling error).
            prop_assert!(mh > vh * 0.999 || mz > vz * 0.999 || ma > a * 0.995);
        }
    }

    #[test]
    fn rest_to_rest() {
        let q = Quintic {
            t0: 1.0,
            duration_s: 2.0,
            p0: Vec3::zeros(),
            p1: Vec3::new(4.0, 0.0, 0.0),
        };
        let (p, v, a) = q.eval(1.0);
        assert_eq!((p, v, a), (Vec3::zeros(), Vec3::zeros(), Vec3::zeros()));
        let (p, v, _) = q.eval(3.0);
        assert!((p.x - 4.0).abs() < 1e-12 && v.norm() < 1e-12);
        let (p, v, _) = q.eval(2.0);
        assert!((p.x - 2.0).abs() < 1e-12 && (v.x - PEAK_VEL * 2.0).abs() < 1e-12);
    }
}
