//! The mission layer: a checked show turned into a certified plan, and the plan folder every
//! consumer reads it back from.
//!
//! This crate sits between the algorithm crates (patterns, planner, certificate, simulator) and
//! the adapters (command line, pictures, ROS 2, MAVLink, exports). It holds the pipeline
//! show → planner input → plan → certificate → folder once, so no adapter builds the limits of
//! a certificate or the JSON of a plan file itself:
//!
//! - [`envelope_of`]: the one place a show's safety envelope is built (from the file as written).
//! - [`plan_show`]: a loaded show planned and certified; the typed summary `plan.json` holds.
//! - [`folder`]: [`PlanFolder`] and the versioned serde types of its files (`plan.json`,
//!   `certificate.json`, `trajectories.json`, `report.json`, `states.csv`, `metrics.csv`).
//!   Writes leave no certificate beside trajectories it did not certify; reads verify the
//!   certificate's SHA-256 binding and re-certify before a plan is flown or exported.
//! - [`lights`]: the show's light programs compiled to per-drone colour keys (`lights.json`).
//! - [`replan`]: gap-fill of a plan folder after losing a drone.
//! - [`flight`]: a certified plan flown in the simulator, the flight written into the folder.

pub mod error;
pub mod flight;
pub mod folder;
pub mod lights;
pub mod planning;
pub mod replan;
mod trajectories_json;

pub use error::MissionError;
pub use folder::{
    CertificateFile, PhaseDetails, PhaseSummary, PlanFolder, PlanSummary, RecordedLimits,
    RepairRecord,
};
pub use planning::{MissedCue, Planned, Retimed, envelope_of, plan_input, plan_show};
