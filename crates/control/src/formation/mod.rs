//! The seed's three formation strategies (§3.2) and the second seed's ground-robot controller.
//!
//! Each strategy turns what a drone knows (its own state and what the network delivered about
//! others) into a [`crate::Reference`] or an acceleration, which the fleet's controller then
//! tracks like a planned trajectory:
//! - [`leader_follower`]: offsets in the leader's frame, heading included, with promotion of a
//!   new leader when the leader is lost;
//! - [`virtual_structure`]: a moving, rotating, scaling formation frame; with
//!   [`virtual_structure::unicycle`] for ground robots commanded by linear and angular velocity;
//! - [`behaviour`]: cohesion, separation, alignment and formation keeping, weighted, over the
//!   neighbours within a sensing radius.

pub mod behaviour;
pub mod leader_follower;
pub mod virtual_structure;

use aeroswarm_types::Vec3;

/// `v` rotated by `yaw` about z.
pub fn rotate_z(v: Vec3, yaw: f64) -> Vec3 {
    let (s, c) = yaw.sin_cos();
    Vec3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z)
}
