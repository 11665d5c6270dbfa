//! The quadrotor's inner loop: a commanded acceleration becomes a collective thrust and roll,
//! pitch set-points (ZYX Euler angles, ENU world, body z up), within the airframe's thrust and
//! tilt limits.
//!
//! The thrust vector must be `f = m (a + g ẑ)`; its direction is the body z axis and its norm
//! the thrust. When `f` tilts more than `max_tilt`, its horizontal part is shortened (altitude
//! keeps priority over horizontal acceleration, as in PX4's position controller). For
//! `R = Rz(ψ) Ry(θ) Rx(φ)` the body z axis is `(cψ sθ cφ + sψ sφ, sψ sθ cφ − cψ sφ, cθ cφ)`,
//! so `φ = asin(bx sψ − by cψ)` and `θ = atan2(bx cψ + by sψ, bz)`.

use aeroswarm_types::Vec3;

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
/// per drone and step).
#[inline]
pub fn attitude_for_tilt(
    a: Vec3,
    yaw: f64,
    lim: &ThrustLimits,
    tan_max_tilt: f64,
) -> AttitudeTarget {
    let mut f = (a + Vec3::new(0.0, 0.0, GRAVITY)) * lim.mass_kg;
    // Never ask for thrust pointing down: keep a small upward component.
    f.z = f.z.max(0.05 * lim.mass_kg * GRAVITY);
    let horizontal = (f.x * f.x + f.y * f.y).sqrt();
    let max_h = f.z * tan_max_tilt;
    if horizontal > max_h && horizontal > 0.0 {
        let k = max_h / horizontal;
        f.x *= k;
        f.y *= k;
    }
    let norm = f.norm();
    let b = f * (1.0 / norm);
    let (s, c) = sin_cos(yaw);
    AttitudeTarget {
        thrust_n: norm.min(lim.max_thrust_n),
        roll: (b.x * s - b.y * c).clamp(-1.0, 1.0).asin(),
        pitch: (b.x * c + b.y * s).atan2(b.z),
        yaw,
    }
}

/// The body z axis of ZYX Euler angles `(roll, pitch, yaw)`.
#[inline]
pub fn body_z(roll: f64, pitch: f64, yaw: f64) -> Vec3 {
    let (sf, cf) = sin_cos(roll);
    let (st, ct) = sin_cos(pitch);
    let (sp, cp) = sin_cos(yaw);
    Vec3::new(cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf)
}

/// `(sin x, cos x)`, without the library call at zero (the usual yaw; exact, the sign of
/// zero kept). A quadrotor step calls this five times, twice for a yaw that is zero in most
/// shows (callgrind, 2,000 quadrotors: 1.4 % fewer instructions). An inlined fdlibm port was
/// tried for the other calls and was 6 % slower at 20,000 quadrotors (`sim_bench 20000 150
/// full`): on a baseline x86-64 build it has no FMA, which the C library picks at run time.
#[inline(always)]
fn sin_cos(x: f64) -> (f64, f64) {
    if x == 0.0 { (x, 1.0) } else { x.sin_cos() }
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
