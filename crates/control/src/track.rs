//! Trajectory tracking: PD on position and velocity error plus the plan's acceleration as
//! feed-forward, `a = a_ref + kp (p_ref − p) + kd (v_ref − v)`.
//!
//! With exact feed-forward the error dynamics are `ë + kd ė + kp e = 0` whatever the
//! trajectory, so a drone on its plan stays on it; the default gains (kp = 4, kd = 4) are
//! critically damped (ζ = 1, ωn = 2 rad/s).

use crate::{Controller, Measured, Reference, clamp_norm};
use aeroswarm_types::Vec3;
use aeroswarm_types::lanes::Lane;
use nalgebra::Vector3;

/// Tracking gains (SI).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrackGains {
    /// Position gain (1/s²).
    pub kp: f64,
    /// Velocity gain (1/s).
    pub kd: f64,
    /// Limit on the commanded acceleration's norm (m/s²).
    pub a_max: f64,
}

impl Default for TrackGains {
    fn default() -> Self {
        TrackGains {
            kp: 4.0,
            kd: 4.0,
            a_max: 8.0,
        }
    }
}

/// Feed-forward tracking for a fleet (stateless).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Track {
    /// Gains.
    pub gains: TrackGains,
}

impl Controller for Track {
    #[inline]
    fn command(&mut self, _d: usize, x: &Measured, r: &Reference, _dt: f64) -> Vec3 {
        track_lanes(
            &self.gains,
            x.position,
            x.velocity,
            r.position,
            r.velocity,
            r.acceleration,
        )
    }
}

/// [`Track`]'s command on one drone (`T = f64`) or several side by side
/// ([`aeroswarm_types::lanes`]), from the measured position `p` and velocity `v` and the
/// reference's position, velocity and acceleration `rp`, `rv`, `ra`.
#[inline(always)]
pub fn track_lanes<T: Lane>(
    g: &TrackGains,
    p: Vector3<T>,
    v: Vector3<T>,
    rp: Vector3<T>,
    rv: Vector3<T>,
    ra: Vector3<T>,
) -> Vector3<T> {
    clamp_norm(
        ra + (rp - p) * T::k(g.kp) + (rv - v) * T::k(g.kd),
        T::k(g.a_max),
    )
}
