//! Shared vocabulary of aeroswarm.
//!
//! Every crate of the workspace speaks in these types. Units are SI (metres, seconds, radians) and
//! positions are in the **world frame, ENU** (x east, y north, z up) as in ROS REP 103. Adapters
//! to frames that differ (MAVLink's NED) convert at their edge, never here.
//!
//! - [`Vec3`]: a position, velocity or acceleration in the world frame.
//! - [`Aabb`]: an axis-aligned box, used for geofences and bounds.
//! - [`DroneId`]: the index of a drone in its show (0-based).
//! - [`spatial`]: a uniform grid over points for neighbour queries and the closest pair, shared
//!   by the pattern library, the planner and the simulator;
//! - [`fixed`]: fast fixed-point decimal text for the large CSV outputs.
//! - [`lanes`]: arithmetic written once for one drone (`f64`) or four side by side
//!   (`WideF64x4`), for the simulator's inner loops.
//! - [`limits`]: the limits table, every size a user can type bounded in one place.
//! - [`Separation`]: the sphere or downwash ellipsoid each drone keeps around it.
//! - [`obstacles`]: obstacles and no-fly volumes (balls, boxes, cylinders, prisms) and the
//!   distance of a point or a straight path from them.

pub mod aabb;
pub mod fixed;
pub mod lanes;
pub mod limits;
pub mod obstacles;
pub mod separation;
pub mod spatial;

pub use aabb::Aabb;
pub use separation::{ClosestByClearance, Separation};

/// A vector in the ENU world frame, metres (or m/s, m/s² where the name says so).
pub type Vec3 = nalgebra::Vector3<f64>;

/// The index of a drone within its show, 0-based and dense.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(transparent)]
pub struct DroneId(pub u32);

impl std::fmt::Display for DroneId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "drone {}", self.0)
    }
}

/// True when every coordinate of `v` is finite (neither NaN nor infinite).
pub fn is_finite(v: &Vec3) -> bool {
    v.iter().all(|c| c.is_finite())
}
