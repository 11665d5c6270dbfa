//! The quadrotor's inner loop: a commanded acceleration becomes a collective thrust and roll,
//! pitch set-points (ZYX Euler angles, ENU world, body z up), within the airframe's thrust and
//! tilt limits.
//!
//! The thrust vector must be `f = m (a + g ẑ)`; its direction is the body z axis and its norm
//! the thrust. When `f` tilts more than `max_tilt`, its horizontal part is shortened (altitude
//! keeps priority over horizontal acceleration, as in PX4's position controller). For
//! `R = Rz(ψ) Ry(θ) Rx(φ)` the body z axis is `(cψ sθ cφ + sψ sφ, sψ sθ cφ − cψ sφ, cθ cφ)`,
//! so `φ = asin(bx sψ − by cψ)` and `θ = atan2(bx cψ + by sψ, bz)`.
//!
//! Written for four drones side by side ([`attitude_lanes`], [`body_z_lanes`]), which is how
//! the simulator steps quadrotors; the one-drone forms are lane 0 of them.

use aeroswarm_types::Vec3;
use aeroswarm_types::lanes::{F64x4, Lane, all, any, asin4, atan2_4, clamp, one, sin_cos4};
use nalgebra::Vector3;
use simba::simd::{SimdComplexField, SimdPartialOrd, SimdValue};

/// Standard gravity (m/s²).
pub const GRAVITY: f64 = 9.806_65;

/// What the inner loop needs to know about the airframe.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ThrustLimits {
    /// Mass (kg).
    pub mass_kg: f64,
    /// Largest collective thrust (N).
    pub max_thrust_n: f64,
    /// Largest tilt of the body z axis from vertical (rad).
    pub max_tilt_rad: f64,
}

/// Thrust and attitude set-points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeTarget {
    /// Collective thrust (N).
    pub thrust_n: f64,
    /// Roll (rad).
    pub roll: f64,
    /// Pitch (rad).
    pub pitch: f64,
    /// Yaw (rad).
    pub yaw: f64,
}

/// The thrust and attitude that produce acceleration `a` (m/s², ENU) at heading `yaw`.
pub fn attitude_for(a: Vec3, yaw: f64, lim: &ThrustLimits) -> AttitudeTarget {
    attitude_for_tilt(a, yaw, lim, lim.max_tilt_rad.tan())
}

/// [`attitude_for`] with `tan(lim.max_tilt_rad)` computed by the caller (once per run, not
/// per drone and step): lane 0 of [`attitude_lanes`].
#[inline]
pub fn attitude_for_tilt(
    a: Vec3,
    yaw: f64,
    lim: &ThrustLimits,
    tan_max_tilt: f64,
) -> AttitudeTarget {
    let a = Vector3::new(one(a.x), one(a.y), one(a.z));
    let (thrust, roll, pitch) = attitude_lanes(a, one(yaw), lim, tan_max_tilt);
    AttitudeTarget {
        thrust_n: thrust.extract(0),
        roll: roll.extract(0),
        pitch: pitch.extract(0),
        yaw,
    }
}

/// [`attitude_for_tilt`] for four drones side by side: thrust, roll and pitch set-points.
/// The simulator steps quadrotors four at a time with this; a drone alone is lane 0 of it, so
/// the two give the same bits.
#[inline(always)]
pub fn attitude_lanes(
    a: Vector3<F64x4>,
    yaw: F64x4,
    lim: &ThrustLimits,
    tan_max_tilt: f64,
) -> (F64x4, F64x4, F64x4) {
    let k = F64x4::splat;
    let mut f = (a + Vector3::new(k(0.0), k(0.0), k(GRAVITY))) * k(lim.mass_kg);
    // Never ask for thrust pointing down: keep a small upward component.
    let floor = k(0.05 * lim.mass_kg * GRAVITY);
    f.z = F64x4::pick(f.z.simd_gt(floor), f.z, floor);
    let horizontal = (f.x * f.x + f.y * f.y).simd_sqrt();
    let max_h = f.z * k(tan_max_tilt);
    let over = horizontal.simd_gt(max_h) & horizontal.simd_gt(k(0.0));
    if any(over) {
        // `× 1` leaves the other lanes as they were.
        let shrink = F64x4::pick(over, max_h / horizontal, k(1.0));
        f.x *= shrink;
        f.y *= shrink;
    }
    let norm = f.norm();
    let b = f * (k(1.0) / norm);
    let (s, c) = yaw_sin_cos(yaw);
    let thrust = F64x4::pick(norm.simd_lt(k(lim.max_thrust_n)), norm, k(lim.max_thrust_n));
    let roll = asin4(clamp(b.x * s - b.y * c, k(-1.0), k(1.0)));
    let pitch = atan2_4(b.x * c + b.y * s, b.z);
    (thrust, roll, pitch)
}

/// The body z axis of ZYX Euler angles `(roll, pitch, yaw)`: lane 0 of [`body_z_lanes`].
#[inline]
pub fn body_z(roll: f64, pitch: f64, yaw: f64) -> Vec3 {
    let b = body_z_lanes(one(roll), one(pitch), one(yaw));
    Vec3::new(b.x.extract(0), b.y.extract(0), b.z.extract(0))
}

/// [`body_z`] for four drones side by side.
#[inline(always)]
pub fn body_z_lanes(roll: F64x4, pitch: F64x4, yaw: F64x4) -> Vector3<F64x4> {
    let (sf, cf) = sin_cos4(roll);
    let (st, ct) = sin_cos4(pitch);
    let (sp, cp) = yaw_sin_cos(yaw);
    Vector3::new(cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf)
}

/// `(sin ψ, cos ψ)` of headings, without the polynomials when every heading is zero (the
/// usual case; the same values, `(±0, 1)`).
#[inline(always)]
fn yaw_sin_cos(yaw: F64x4) -> (F64x4, F64x4) {
    if all(yaw.simd_eq(F64x4::splat(0.0))) {
        (yaw, F64x4::splat(1.0))
    } else {
        sin_cos4(yaw)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const LIM: ThrustLimits = ThrustLimits {
        mass_kg: 1.5,
        max_thrust_n: 1.5 * GRAVITY * 2.5,
        max_tilt_rad: 0.6,
    };

    #[test]
    fn hover_is_level_with_weight_thrust() {
        let t = attitude_for(Vec3::zeros(), 0.3, &LIM);
        assert!((t.thrust_n - 1.5 * GRAVITY).abs() < 1e-12);
        assert!(t.roll.abs() < 1e-12 && t.pitch.abs() < 1e-12);
    }

    proptest! {
        /// Within the limits, the set-points reproduce the commanded acceleration exactly.
        #[test]
        fn attitude_reproduces_the_acceleration(
            ax in -4.0f64..4.0, ay in -4.0f64..4.0, az in -3.0f64..6.0, yaw in -3.0f64..3.0,
        ) {
            let a = Vec3::new(ax, ay, az);
            let t = attitude_for(a, yaw, &LIM);
            let tilt = (ax * ax + ay * ay).sqrt() / (az + GRAVITY);
            prop_assume!(tilt < LIM.max_tilt_rad.tan() * 0.99 && t.thrust_n < LIM.max_thrust_n * 0.99);
            let got = body_z(t.roll, t.pitch, t.yaw) * t.thrust_n / LIM.mass_kg - Vec3::new(0.0, 0.0, GRAVITY);
            prop_assert!((got - a).norm() < 1e-9, "{got:?} vs {a:?}");
        }

        /// Outside them, tilt and thrust stay within bounds.
        #[test]
        fn limits_hold(ax in -50.0f64..50.0, ay in -50.0f64..50.0, az in -30.0f64..60.0) {
            let t = attitude_for(Vec3::new(ax, ay, az), 0.0, &LIM);
            let b = body_z(t.roll, t.pitch, 0.0);
            prop_assert!(b.z.acos() <= LIM.max_tilt_rad + 1e-9);
            prop_assert!(t.thrust_n <= LIM.max_thrust_n + 1e-9 && t.thrust_n > 0.0);
        }
    }
}
