//! Planning transitions between formations: which drone flies to which slot, and along what
//! trajectory, within the show's limits.
//!
//! Inputs are plain numbers ([`PlanInput`]): start positions, the sequence of formation targets
//! and the limits, all SI and ENU; this crate does no IO. Outputs are piecewise polynomials per
//! drone ([`Plan`]), sampled at any rate.
//!
//! Status: this is the foundation's planner — optimal assignment on the sum of squared distances
//! (exact, dense `O(n³)` up to [`assign::DENSE_LIMIT`] drones; a sort-based heuristic above) and
//! straight rest-to-rest quintic transitions with limit-respecting `auto` durations. The
//! transition-planner issue replaces it with sparse exact assignment, a continuous-time
//! separation certificate and repair.

pub mod assign;
pub mod quintic;
pub mod timeline;

pub use quintic::Quintic;
pub use timeline::{Phase, PhaseInput, Plan, PlanError, PlanInput, PlanLimits, Sample, plan};
