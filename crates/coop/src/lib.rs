//! Multi-robot coordination, the second seed beyond formation control, as plain algorithms
//! (no IO, no ROS): the ROS 2 nodes and the CLI feed them.
//!
//! - [`allocation`]: the seed's market auction, the exact one-task optimum, and CBBA over a
//!   lossy communication graph;
//! - [`localization`]: cooperative localization — a centralised EKF over every robot's
//!   `[x, y, θ, vx, vy, ω]`, and a distributed filter each robot runs on what the network
//!   delivers (covariance intersection);
//! - [`mapping`]: occupancy grids with `nav_msgs/OccupancyGrid` semantics, simulated lidar, a
//!   log-odds mapper, merging with known transforms and estimating unknown ones;
//! - [`formation`]: ground robots (unicycles) holding a triangle, line or circle about a moving
//!   centre.
//!
//! Units SI, angles in radians, the plane is ENU x/y (REP 103).

pub mod allocation;
pub mod formation;
pub mod localization;
pub mod mapping;
pub mod scenarios;
