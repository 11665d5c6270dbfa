//! Virtual structure: the formation is a rigid body (centre `c`, heading `ψ`, scale `s`) that
//! moves, turns and grows; member `i` sits at `c + s R(ψ) bᵢ`, with velocity
//! `ċ + ṡ R(ψ) bᵢ + s ψ̇ ẑ × R(ψ) bᵢ`. The module also holds the second seed's ground-robot
//! version: [`unicycle`] turns a member's reference into linear and angular velocity commands.

use super::rotate_z;
use crate::Reference;
use aeroswarm_types::Vec3;

/// The formation frame's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// Centre (m).
    pub centre: Vec3,
    /// Centre velocity (m/s).
    pub velocity: Vec3,
    /// Heading (rad).
    pub yaw: f64,
    /// Turn rate (rad/s).
    pub yaw_rate: f64,
    /// Scale (1 = the body points as given).
    pub scale: f64,
    /// Scale rate (1/s).
    pub scale_rate: f64,
}

/// Member `b`'s reference (body point `b`, m) in `frame`.
pub fn reference(frame: &Frame, b: Vec3) -> Reference {
    let r = rotate_z(b, frame.yaw);
    let omega = Vec3::new(0.0, 0.0, frame.yaw_rate);
    Reference {
        position: frame.centre + r * frame.scale,
        velocity: frame.velocity + r * frame.scale_rate + omega.cross(&r) * frame.scale,
        acceleration: omega.cross(&omega.cross(&r)) * frame.scale,
    }
}

/// Unicycle robots (the second seed's ground robots: `/robot_i/cmd_vel` with linear x and
/// angular z).
pub mod unicycle {
    use crate::Reference;

    /// A ground robot's pose (m, m, rad).
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct Pose {
        /// East (m).
        pub x: f64,
        /// North (m).
        pub y: f64,
        /// Heading (rad).
        pub theta: f64,
    }

    /// Tracking gains of Kanayama et al. (1990), "A stable tracking control method for an
    /// autonomous mobile robot".
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct Gains {
        /// Along-track gain (1/s).
        pub kx: f64,
        /// Cross-track gain (1/m²).
        pub ky: f64,
        /// Heading gain (1/m).
        pub ktheta: f64,
        /// Speed limit (m/s).
        pub v_max: f64,
        /// Turn-rate limit (rad/s).
        pub w_max: f64,
    }

    impl Default for Gains {
        fn default() -> Self {
            Gains {
                kx: 1.0,
                ky: 4.0,
                ktheta: 3.0,
                v_max: 1.0,
                w_max: 2.0,
            }
        }
    }

    /// `(v, ω)` that drives `pose` onto the planar part of `r` (Kanayama's law: stable for
    /// references moving forward with bounded curvature).
    pub fn command(pose: &Pose, r: &Reference, g: &Gains) -> (f64, f64) {
        let vr = (r.velocity.x * r.velocity.x + r.velocity.y * r.velocity.y).sqrt();
        let theta_r = if vr > 1e-6 {
            r.velocity.y.atan2(r.velocity.x)
        } else {
            pose.theta
        };
        // Reference turn rate from velocity and acceleration: ω = (vx ay − vy ax) / v².
        let wr = if vr > 1e-6 {
            (r.velocity.x * r.acceleration.y - r.velocity.y * r.acceleration.x) / (vr * vr)
        } else {
            0.0
        };
        let (dx, dy) = (r.position.x - pose.x, r.position.y - pose.y);
        let (s, c) = pose.theta.sin_cos();
        let ex = c * dx + s * dy;
        let ey = -s * dx + c * dy;
        let et = wrap(theta_r - pose.theta);
        let v = vr * et.cos() + g.kx * ex;
        let w = wr + vr * (g.ky * ey + g.ktheta * et.sin());
        (v.clamp(-g.v_max, g.v_max), w.clamp(-g.w_max, g.w_max))
    }

    /// Advances a unicycle by `(v, ω)` for `dt` (exact arc).
    pub fn advance(p: &mut Pose, v: f64, w: f64, dt: f64) {
        if w.abs() < 1e-9 {
            p.x += v * p.theta.cos() * dt;
            p.y += v * p.theta.sin() * dt;
        } else {
            let th = p.theta + w * dt;
            p.x += v / w * (th.sin() - p.theta.sin());
            p.y -= v / w * (th.cos() - p.theta.cos());
            p.theta = th;
        }
    }

    fn wrap(a: f64) -> f64 {
        (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
    }
}

#[cfg(test)]
mod tests {
    use super::unicycle::{Gains, Pose, advance, command};
    use super::*;

    #[test]
    fn members_move_with_the_frame() {
        let f = Frame {
            centre: Vec3::new(1.0, 2.0, 3.0),
            velocity: Vec3::new(1.0, 0.0, 0.0),
            yaw: std::f64::consts::FRAC_PI_2,
            yaw_rate: 0.5,
            scale: 2.0,
            scale_rate: 0.1,
        };
        let r = reference(&f, Vec3::new(1.0, 0.0, 0.0));
        assert!((r.position - Vec3::new(1.0, 4.0, 3.0)).norm() < 1e-12);
        // Finite difference of the position agrees with the velocity.
        let h = 1e-6;
        let g = Frame {
            centre: f.centre + f.velocity * h,
            yaw: f.yaw + f.yaw_rate * h,
            scale: f.scale + f.scale_rate * h,
            ..f
        };
        let fd = (reference(&g, Vec3::new(1.0, 0.0, 0.0)).position - r.position) / h;
        assert!(
            (fd - r.velocity).norm() < 1e-5,
            "{fd:?} vs {:?}",
            r.velocity
        );
    }

    #[test]
    fn ground_robots_converge_onto_a_moving_turning_formation() {
        let body = [
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(-1.0, 1.5, 0.0),
            Vec3::new(-1.0, -1.5, 0.0),
        ];
        let mut robots = [
            Pose {
                x: -3.0,
                y: 2.0,
                theta: 1.0,
            },
            Pose {
                x: -5.0,
                y: -1.0,
                theta: -0.5,
            },
            Pose {
                x: -2.0,
                y: -4.0,
                theta: 2.0,
            },
        ];
        let dt = 0.01;
        let g = Gains::default();
        let mut err = 0.0;
        for k in 0..6000 {
            let t = k as f64 * dt;
            // The frame drives a 10 m circle at 0.3 m/s, turning with it.
            let w = 0.03;
            let frame = Frame {
                centre: Vec3::new(10.0 * (w * t).sin(), 10.0 * (1.0 - (w * t).cos()), 0.0),
                velocity: Vec3::new(0.3 * (w * t).cos(), 0.3 * (w * t).sin(), 0.0),
                yaw: w * t,
                yaw_rate: w,
                scale: 1.0,
                scale_rate: 0.0,
            };
            err = 0.0f64;
            for (p, b) in robots.iter_mut().zip(&body) {
                let r = reference(&frame, *b);
                let (v, om) = command(p, &r, &g);
                advance(p, v, om, dt);
                err = err.max(((r.position.x - p.x).powi(2) + (r.position.y - p.y).powi(2)).sqrt());
            }
        }
        assert!(err < 0.05, "tracking error after 60 s: {err} m");
    }
}
