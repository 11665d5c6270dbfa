//! Occupancy grids with `nav_msgs/OccupancyGrid` semantics (row-major from the origin cell,
//! `-1` unknown, `0`–`100` occupancy probability in percent), a simulated lidar ray-cast
//! from a ground-truth grid, a log-odds mapper per robot, and merging of several robots' maps
//! with full 2D transforms.
//!
//! Merging fuses in log-odds: each robot's evidence adds, a cell no robot observed stays
//! unknown (the seed treats unknown as free and keeps the maximum, so one robot's "unknown"
//! erases another's "free" and one stray hit marks a cell occupied for good).

pub mod grid;
pub mod merge;

pub use grid::{Grid, LogOdds, Pose2, Scan, cast_scan};
pub use merge::{Registration, merge_known, register};
