//! ENU ↔ NED. aeroswarm works in ENU (x east, y north, z up; ROS REP 103); MAVLink's local
//! frame (`MAV_FRAME_LOCAL_NED`) is x north, y east, z down, and its yaw is measured from north
//! towards east. The map swaps x and y and negates z; yaw becomes `π/2 − ψ`. It is its own
//! inverse.

use aeroswarm_types::Vec3;

/// An ENU vector in NED (or back: the map is an involution).
pub fn enu_to_ned(v: Vec3) -> Vec3 {
    Vec3::new(v.y, v.x, -v.z)
}

/// A NED vector in ENU.
pub fn ned_to_enu(v: Vec3) -> Vec3 {
    enu_to_ned(v)
}

/// An ENU yaw (from east, counter-clockwise, rad) as a NED yaw (from north, clockwise), wrapped
/// to `(−π, π]`.
pub fn yaw_enu_to_ned(yaw: f64) -> f64 {
    let y = std::f64::consts::FRAC_PI_2 - yaw;
    (y + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn enu_north_up_is_ned_north_down() {
        // 1 m east, 2 m north, 3 m up is 2 m north, 1 m east, −3 m down.
        assert_eq!(
            enu_to_ned(Vec3::new(1.0, 2.0, 3.0)),
            Vec3::new(2.0, 1.0, -3.0)
        );
        let v = Vec3::new(-4.0, 0.5, 7.0);
        assert_eq!(ned_to_enu(enu_to_ned(v)), v);
        // Facing east in ENU (0) is yaw π/2 in NED; facing north (π/2) is 0.
        assert!((yaw_enu_to_ned(0.0) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!(yaw_enu_to_ned(std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }
}
