//! The vehicles the simulator node and the agents fly: a drone that tracks a commanded
//! velocity (`cmd_vel`) with a first-order response under speed and acceleration limits, as a
//! flight controller in velocity mode does, and a unicycle ground robot (`linear.x`,
//! `angular.z`). A command older than the timeout is dropped and the vehicle brakes to a hover
//! (PX4 leaves offboard the same way when set-points stop).

use aeroswarm_control::formation::virtual_structure::unicycle;
use aeroswarm_types::Vec3;

/// Limits and response of the simulated drone (SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DroneModel {
    /// Time constant of the velocity response (s).
    pub tau_s: f64,
    /// Largest acceleration (m/s²).
    pub max_accel_mps2: f64,
    /// Largest horizontal speed (m/s).
    pub max_speed_horizontal_mps: f64,
    /// Largest vertical speed (m/s).
    pub max_speed_vertical_mps: f64,
    /// A command older than this is dropped (s).
    pub cmd_timeout_s: f64,
}

impl Default for DroneModel {
    fn default() -> Self {
        DroneModel {
            tau_s: 0.2,
            max_accel_mps2: 6.0,
            max_speed_horizontal_mps: 12.0,
            max_speed_vertical_mps: 4.0,
            cmd_timeout_s: 0.5,
        }
    }
}

/// One simulated vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Vehicle {
    /// A drone (position, velocity; m, m/s, ENU).
    Drone {
        /// Position.
        position: Vec3,
        /// Velocity.
        velocity: Vec3,
    },
    /// A ground robot.
    Ground {
        /// Pose (x, y, heading).
        pose: unicycle::Pose,
        /// Last speeds (m/s, rad/s).
        v: f64,
        /// Yaw rate.
        w: f64,
    },
}

/// The last command a vehicle got and when (vehicle time, s).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    /// Linear velocity (m/s; ground robots use x, forward).
    pub linear: Vec3,
    /// Angular velocity (rad/s; ground robots use z).
    pub angular: Vec3,
    /// When received.
    pub at_s: f64,
}

impl Vehicle {
    /// Where it is (m).
    pub fn position(&self) -> Vec3 {
        match self {
            Vehicle::Drone { position, .. } => *position,
            Vehicle::Ground { pose, .. } => Vec3::new(pose.x, pose.y, 0.0),
        }
    }
    /// World-frame velocity (m/s).
    pub fn velocity(&self) -> Vec3 {
        match self {
            Vehicle::Drone { velocity, .. } => *velocity,
            Vehicle::Ground { pose, v, .. } => {
                Vec3::new(v * pose.theta.cos(), v * pose.theta.sin(), 0.0)
            }
        }
    }
    /// Heading (rad; drones point east).
    pub fn yaw(&self) -> f64 {
        match self {
            Vehicle::Drone { .. } => 0.0,
            Vehicle::Ground { pose, .. } => pose.theta,
        }
    }

    /// Advances `dt` seconds at time `now` under `cmd` (ignored once stale).
    pub fn step(&mut self, cmd: Option<&Command>, now: f64, dt: f64, m: &DroneModel) {
        let live = cmd.filter(|c| now - c.at_s <= m.cmd_timeout_s);
        match self {
            Vehicle::Drone { position, velocity } => {
                let mut want = live.map_or(Vec3::zeros(), |c| c.linear);
                if !want.iter().all(|x| x.is_finite()) {
                    want = Vec3::zeros();
                }
                let h = (want.x * want.x + want.y * want.y).sqrt();
                if h > m.max_speed_horizontal_mps {
                    let k = m.max_speed_horizontal_mps / h;
                    want.x *= k;
                    want.y *= k;
                }
                want.z = want
                    .z
                    .clamp(-m.max_speed_vertical_mps, m.max_speed_vertical_mps);
                let mut a = (want - *velocity) / m.tau_s;
                let an = a.norm();
                if an > m.max_accel_mps2 {
                    a *= m.max_accel_mps2 / an;
                }
                // Semi-implicit Euler: velocity first, then position with the new velocity.
                *velocity += a * dt;
                *position += *velocity * dt;
            }
            Vehicle::Ground { pose, v, w } => {
                let (cv, cw) = live.map_or((0.0, 0.0), |c| (c.linear.x, c.angular.z));
                *v = if cv.is_finite() {
                    cv.clamp(-2.0, 2.0)
                } else {
                    0.0
                };
                *w = if cw.is_finite() {
                    cw.clamp(-3.0, 3.0)
                } else {
                    0.0
                };
                unicycle::advance(pose, *v, *w, dt);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_drone_reaches_its_commanded_velocity_and_hovers_when_commands_stop() {
        let m = DroneModel::default();
        let mut d = Vehicle::Drone {
            position: Vec3::zeros(),
            velocity: Vec3::zeros(),
        };
        let c = Command {
            linear: Vec3::new(2.0, 0.0, 1.0),
            at_s: 0.0,
            ..Command::default()
        };
        let dt = 0.01;
        for k in 0..150 {
            // Re-sent every step, as a 100 Hz controller would.
            let c = Command {
                at_s: k as f64 * dt,
                ..c
            };
            d.step(Some(&c), k as f64 * dt, dt, &m);
        }
        assert!(
            (d.velocity() - Vec3::new(2.0, 0.0, 1.0)).norm() < 0.05,
            "{:?}",
            d.velocity()
        );
        // Silence: after the timeout the drone brakes to a stop.
        let c = Command { at_s: 1.5, ..c };
        let mut t = 1.5;
        for _ in 0..300 {
            t += dt;
            d.step(Some(&c), t, dt, &m);
        }
        assert!(d.velocity().norm() < 1e-3, "{:?}", d.velocity());
    }

    #[test]
    fn commands_beyond_the_limits_are_clipped() {
        let m = DroneModel::default();
        let mut d = Vehicle::Drone {
            position: Vec3::zeros(),
            velocity: Vec3::zeros(),
        };
        let c = Command {
            linear: Vec3::new(100.0, 0.0, -50.0),
            ..Command::default()
        };
        let mut worst_a: f64 = 0.0;
        let mut v0 = d.velocity();
        for k in 0..400 {
            let c = Command {
                at_s: k as f64 * 0.01,
                ..c
            };
            d.step(Some(&c), k as f64 * 0.01, 0.01, &m);
            worst_a = worst_a.max((d.velocity() - v0).norm() / 0.01);
            v0 = d.velocity();
        }
        assert!(worst_a <= m.max_accel_mps2 + 1e-9);
        assert!((d.velocity().x - 12.0).abs() < 0.01 && (d.velocity().z + 4.0).abs() < 0.01);
        let nan = Command {
            linear: Vec3::new(f64::NAN, 0.0, 0.0),
            ..Command::default()
        };
        d.step(Some(&nan), 0.0, 0.01, &m);
        assert!(d.position().iter().all(|x| x.is_finite()));
    }
}
