//! The aeroswarm simulator: a fleet flying its plan with real dynamics, controllers, wind,
//! sensor noise, faults and a range-limited network, measured at every step.
//!
//! - [`airframe`]: the default ~1.5 kg show quadrotor, SI parameters.
//! - [`dynamics`]: `ideal`, `point-mass` and `quadrotor` models, one fixed-step integrator.
//! - [`noise`]: counter-based random draws, so that results do not depend on the thread count.
//! - [`faults`]: the fault and environment description (failures, GPS noise, wind, links).
//! - [`comm`]: the communication graph by range on the spatial grid, connectivity, counters.
//! - [`metrics`]: per-step metrics and the performance report (mean, std, min, max).
//! - [`routes`]: the plan flattened for the step loop, with a per-drone cursor.
//! - [`scenarios`]: the benchmark runs, shared by the compare scripts and criterion.
//! - [`engine`]: the fixed-step loop, structure-of-arrays state, parallel over drones; its
//!   blocks of independent steps run four drones at a time (the private `lanes` module).
//!
//! Frame: ENU world (x east, y north, z up, REP 103), metres, seconds, radians; attitude as
//! ZYX Euler angles (roll, pitch, yaw) of the body (x forward, z up).

pub mod airframe;
pub mod comm;
pub mod dynamics;
pub mod engine;
pub mod faults;
mod lanes;
pub mod metrics;
pub mod noise;
pub mod routes;
pub mod scenarios;

pub use airframe::Airframe;
pub use dynamics::DynamicsKind;
pub use engine::{ControllerKind, Sim, SimConfig, SimError, Snapshot, Strategy};
pub use faults::Faults;
pub use metrics::{GapFillOutcome, MetricRow, Report};
