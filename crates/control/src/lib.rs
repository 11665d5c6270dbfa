//! Low-level control for aeroswarm: how each drone follows its planned trajectory.
//!
//! Every controller maps a drone's measured state and its reference (position, velocity and
//! acceleration from the plan's polynomials) to a commanded **acceleration** in the world frame
//! (ENU, m/s²). Point-mass dynamics apply it directly; the quadrotor turns it into thrust and
//! attitude through [`cascade`]. The [`safety`] filter then edits the commands so that drones
//! keep their separation in closed loop.
//!
//! - [`pid`]: PID per axis with anti-windup, derivative on measurement and output limits.
//! - [`track`]: PD tracking with velocity and acceleration feed-forward.
//! - [`mpc`]: the seed's MPC (double integrator, horizon 20) on the Clarabel QP solver, built
//!   once per drone and updated per step.
//! - [`boxqp`]: the MPC's warm start, an exact active-set method for small box QPs.
//! - [`cascade`]: acceleration → thrust and attitude set-points for a quadrotor.
//! - [`safety`]: reciprocal safety barrier filter (decentralised, pairwise).
//! - [`obstacles`]: spheres and boxes, the seed's potential field, surface distances.
//! - [`formation`]: leader–follower, virtual structure (with unicycle ground robots) and
//!   behaviour-based formations.

pub mod boxqp;
pub mod cascade;
pub mod formation;
pub mod mpc;
pub mod obstacles;
pub mod pid;
pub mod safety;
pub mod track;

use aeroswarm_types::Vec3;

/// A drone's measured state, as a controller sees it (m, m/s, ENU).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    /// Position.
    pub position: Vec3,
    /// Velocity.
    pub velocity: Vec3,
}

/// Where the drone should be (from the plan).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// Position (m).
    pub position: Vec3,
    /// Velocity (m/s).
    pub velocity: Vec3,
    /// Acceleration (m/s²).
    pub acceleration: Vec3,
}

/// A controller for a whole fleet; per-drone memory (integrators, warm starts) lives inside,
/// indexed by drone, so that drones can be updated in parallel through [`Controller::split`].
pub trait Controller: Send {
    /// Commanded acceleration (m/s², ENU) for drone `d`, `dt` seconds after its last command.
    fn command(&mut self, d: usize, x: &Measured, r: &Reference, dt: f64) -> Vec3;
}

/// Clamps each component of `v` to `[-limit, limit]`.
#[inline]
pub fn clamp_each(v: Vec3, limit: f64) -> Vec3 {
    Vec3::new(
        limit_abs(v.x, limit),
        limit_abs(v.y, limit),
        limit_abs(v.z, limit),
    )
}

/// `x` within `[−limit, limit]` (`limit ≥ 0`). Two instructions where `f64::clamp`
/// also checks its bounds and keeps NaN; the controllers run it several times per drone and
/// step. A NaN becomes `−limit`.
#[inline(always)]
pub fn limit_abs(x: f64, limit: f64) -> f64 {
    // Written as comparisons so that they compile to x86's `maxsd` and `minsd` (`f64::max`
    // adds NaN handling around them).
    let y = if x > -limit { x } else { -limit };
    if y < limit { y } else { limit }
}

/// Scales `v` down to norm `limit` when it is longer.
#[inline]
pub fn clamp_norm(v: Vec3, limit: f64) -> Vec3 {
    let n2 = v.norm_squared();
    if n2 > limit * limit && n2 > 0.0 {
        v * (limit / n2.sqrt())
    } else {
        v
    }
}
