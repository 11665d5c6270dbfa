//! Planning transitions between formations: which drone flies to which slot, and along what
//! trajectory, within the show's limits.
//!
//! Inputs are plain numbers ([`PlanInput`]): start positions, the sequence of formation targets
//! and the limits, all SI and ENU; this crate does no IO. Outputs are piecewise polynomials per
//! drone ([`Plan`]), sampled at any rate.
//!
//! - [`assign`]: exact assignment (sum of squares, sum of distances, bottleneck) on a sparse
//!   candidate graph, proven optimal over all pairs by a dual certificate; no `n × n` matrix.
//! - [`quintic`]: rest-to-rest minimum-jerk segments and the shortest limit-respecting duration.
//! - [`timeline`]: the show as per-drone segment lists.
//! - [`motion`]: moving holds, a formation turning and drifting as one rigid body.
//! - [`envelope`]: the safety envelope every plan keeps and every certificate checks.
//! - [`certify`]: the continuous-time separation certificate (spherical or downwash-aware).
//! - [`file`]: the `trajectories.json` exchange format.
//! - [`fleet`]: mixed fleets, vehicle types with their own separation and limits.
//! - [`gapfill`]: replanning the rest of a show after losing a drone.
//! - `detour`: transitions flown shifted around the no-fly volumes in their way.
//! - [`repair`]: what the planner did to a transition that was not safe as a straight leg.
//! - [`yaw`]: every drone's heading, planned within a yaw-rate limit and checked against it.

pub mod assign;
pub mod certify;
pub mod curves;
mod detour;
pub mod envelope;
pub mod file;
pub mod fleet;
pub mod gapfill;
pub mod motion;
pub mod quintic;
pub mod repair;
pub mod timeline;
pub mod yaw;

pub use assign::Objective;
pub use certify::{Certificate, Separation, Violation, certify};
pub use envelope::{Envelope, LimitDifference, LimitError};
pub use motion::Motion;
pub use quintic::Quintic;
pub use repair::Repair;
pub use timeline::{
    Phase, PhaseInput, Plan, PlanError, PlanInput, PlanLimits, Sample, Stats, plan,
    plan_with_progress,
};
