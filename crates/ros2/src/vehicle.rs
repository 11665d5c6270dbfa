//! The vehicles the simulator node and the agents fly: a drone that tracks a commanded
//! velocity (`cmd_vel`) with a first-order response under speed and acceleration limits, as a
//! flight controller in velocity mode does, and a unicycle ground robot (`linear.x`,
//! `angular.z`). A command older than the timeout is dropped and the vehicle brakes to a hover
//! (PX4 leaves offboard the same way when set-points stop).
//!
//! The drone's physics are the simulator crate's own ([`aeroswarm_sim::dynamics`]): the velocity
//! loop turns `cmd_vel` into an acceleration command, and the point mass (the default) or the
//! quadrotor (attitude and thrust lags, drag) flies it, as in `aeroswarm sim`. One vehicle model,
//! swappable backends, so a flight over DDS and an in-process simulation fly the same physics.

use aeroswarm_control::Reference;
use aeroswarm_control::formation::virtual_structure::unicycle;
use aeroswarm_sim::DynamicsKind;
use aeroswarm_sim::dynamics::{Body, Inputs};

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
    /// Largest yaw rate a drone follows `angular.z` at (rad/s).
    pub max_yaw_rate_rad_s: f64,
    /// What flies the velocity loop's acceleration: the simulator's point mass (whose limits
    /// are taken from the fields above when stepped, so the two cannot disagree) or quadrotor.
    pub dynamics: DynamicsKind,
}

impl Default for DroneModel {
    fn default() -> Self {
        let (h, v, a) = (12.0, 4.0, 6.0);
        DroneModel {
            tau_s: 0.2,
            max_accel_mps2: a,
            max_speed_horizontal_mps: h,
            max_speed_vertical_mps: v,
            cmd_timeout_s: 0.5,
            // PX4's default `MC_YAWRATE_MAX` (200°/s).
            max_yaw_rate_rad_s: 200f64.to_radians(),
            // The speed limit of the point mass is a norm: the fastest command it may get.
            dynamics: DynamicsKind::PointMass {
                v_max: f64::hypot(h, v),
                a_max: a,
            },
        }
    }
}

/// One simulated vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Vehicle {
    /// A drone: the simulator's body (position, velocity, attitude, thrust; m, m/s, rad, N,
    /// ENU).
    Drone {
        /// Its state.
        body: Body,
        /// The heading it is told to hold (rad, ENU), turned by `angular.z`; the point mass
        /// faces it at once, the quadrotor turns to it with its attitude loop's lag.
        yaw_sp: f64,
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
    /// A drone hovering at `position` under `dynamics` (the model it will be stepped with),
    /// facing east.
    pub fn drone(position: Vec3, dynamics: &DynamicsKind) -> Vehicle {
        Vehicle::drone_facing(position, 0.0, dynamics)
    }

    /// A drone hovering at `position`, facing `yaw` (rad, ENU): where a show drone is set out.
    pub fn drone_facing(position: Vec3, yaw: f64, dynamics: &DynamicsKind) -> Vehicle {
        let mut body = dynamics.hovering(position);
        body.attitude.z = yaw;
        Vehicle::Drone { body, yaw_sp: yaw }
    }

    /// Where it is (m).
    pub fn position(&self) -> Vec3 {
        match self {
            Vehicle::Drone { body, .. } => body.position,
            Vehicle::Ground { pose, .. } => Vec3::new(pose.x, pose.y, 0.0),
        }
    }
    /// World-frame velocity (m/s).
    pub fn velocity(&self) -> Vec3 {
        match self {
            Vehicle::Drone { body, .. } => body.velocity,
            Vehicle::Ground { pose, v, .. } => {
                Vec3::new(v * pose.theta.cos(), v * pose.theta.sin(), 0.0)
            }
        }
    }
    /// Heading (rad; drones point east).
    pub fn yaw(&self) -> f64 {
        match self {
            Vehicle::Drone { body, .. } => body.attitude.z,
            Vehicle::Ground { pose, .. } => pose.theta,
        }
    }

    /// Advances `dt` seconds at time `now` under `cmd` (ignored once stale).
    pub fn step(&mut self, cmd: Option<&Command>, now: f64, dt: f64, m: &DroneModel) {
        let live = cmd.filter(|c| now - c.at_s <= m.cmd_timeout_s);
        match self {
            Vehicle::Drone { body, yaw_sp } => {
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
                let mut a = (want - body.velocity) / m.tau_s;
                let an = a.norm();
                if an > m.max_accel_mps2 {
                    a *= m.max_accel_mps2 / an;
                }
                let hover = Reference {
                    position: body.position,
                    velocity: Vec3::zeros(),
                    acceleration: Vec3::zeros(),
                };
                // `angular.z` turns the heading (REP 103: about the up axis, counter-clockwise;
                // for a level drone the world yaw rate), within the yaw-rate limit.
                let w = live.map_or(0.0, |c| c.angular.z);
                let w = if w.is_finite() {
                    w.clamp(-m.max_yaw_rate_rad_s, m.max_yaw_rate_rad_s)
                } else {
                    0.0
                };
                *yaw_sp += w * dt;
                let inputs = Inputs {
                    accel: a,
                    yaw: *yaw_sp,
                    wind: Vec3::zeros(),
                    reference: &hover,
                    motors_off: false,
                };
                let dynamics = match m.dynamics {
                    // The fastest command the loop can give, and its acceleration bound.
                    DynamicsKind::PointMass { .. } => DynamicsKind::PointMass {
                        v_max: f64::hypot(m.max_speed_horizontal_mps, m.max_speed_vertical_mps),
                        a_max: m.max_accel_mps2,
                    },
                    other => other,
                };
                aeroswarm_sim::dynamics::step(&dynamics, body, &inputs, dt);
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
    fn a_drone_turns_at_its_commanded_yaw_rate_within_the_limit_and_stops_when_told() {
        let m = DroneModel::default();
        let mut d = Vehicle::drone(Vec3::new(0.0, 0.0, 50.0), &m.dynamics);
        let dt = 0.01;
        // 0.5 rad/s for 2 s: a turn of 1 rad (counter-clockwise, REP 103).
        for k in 0..200 {
            let c = Command {
                angular: Vec3::new(0.0, 0.0, 0.5),
                at_s: k as f64 * dt,
                ..Command::default()
            };
            d.step(Some(&c), k as f64 * dt, dt, &m);
        }
        assert!((d.yaw() - 1.0).abs() < 1e-9, "{}", d.yaw());
        // Ten times the limit: turned at the limit only.
        let fast = Command {
            angular: Vec3::new(0.0, 0.0, 10.0 * m.max_yaw_rate_rad_s),
            at_s: 2.0,
            ..Command::default()
        };
        d.step(Some(&fast), 2.0, dt, &m);
        assert!((d.yaw() - 1.0 - m.max_yaw_rate_rad_s * dt).abs() < 1e-9);
        // A stale command turns nothing.
        let y = d.yaw();
        d.step(Some(&fast), 5.0, dt, &m);
        assert_eq!(d.yaw(), y);
    }

    #[test]
    fn a_drone_reaches_its_commanded_velocity_and_hovers_when_commands_stop() {
        let m = DroneModel::default();
        let mut d = Vehicle::drone(Vec3::new(0.0, 0.0, 100.0), &m.dynamics);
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
    fn the_quadrotor_backend_tracks_cmd_vel_and_holds_its_height() {
        let m = DroneModel {
            dynamics: DynamicsKind::quadrotor(),
            ..DroneModel::default()
        };
        let mut d = Vehicle::drone(Vec3::new(0.0, 0.0, 10.0), &m.dynamics);
        let dt = 0.01;
        // Hovering with no command: the thrust starts at the weight, so it stays put.
        for k in 0..100 {
            d.step(None, k as f64 * dt, dt, &m);
        }
        assert!(
            (d.position() - Vec3::new(0.0, 0.0, 10.0)).norm() < 0.05,
            "{:?}",
            d.position()
        );
        for k in 100..600 {
            let c = Command {
                linear: Vec3::new(2.0, -1.0, 0.5),
                at_s: k as f64 * dt,
                ..Command::default()
            };
            d.step(Some(&c), k as f64 * dt, dt, &m);
        }
        assert!(
            (d.velocity() - Vec3::new(2.0, -1.0, 0.5)).norm() < 0.15,
            "{:?}",
            d.velocity()
        );
        // It flew tilted (the point mass has no attitude).
        assert!(d.position().x > 5.0);
    }

    #[test]
    fn commands_beyond_the_limits_are_clipped() {
        let m = DroneModel::default();
        let mut d = Vehicle::drone(Vec3::new(0.0, 0.0, 100.0), &m.dynamics);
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
