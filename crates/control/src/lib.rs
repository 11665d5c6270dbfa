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

/// Limits on components and norms, written once for one drone or four side by side
/// ([`aeroswarm_types::lanes`]).
pub use aeroswarm_types::lanes::{clamp_each, clamp_norm, limit_abs};
