//! PID position control per axis, fixed where the seed's `PIDController` goes wrong.
//!
//! The seed differentiates the error, so a set-point step produces a derivative "kick", and it
//! integrates without bound, so after saturation the integral winds up and overshoots. Here:
//! - **derivative on measurement**: the D term is `−kd · v` (the measured velocity), which
//!   does not jump when the set-point does;
//! - **anti-windup by conditional integration**: the integral only grows while the output is
//!   not saturated in the direction that would grow it, and it is clamped to `i_limit`;
//! - **output limits** per axis (`a_max`).
//!
//! Default gains are the seed's (kp = 2, ki = 0.1, kd = 1 per axis, in 1/s², 1/s³, 1/s): on a
//! double integrator that is ωn = √2 rad/s and ζ = kd / (2√kp) ≈ 0.35, about 30 % overshoot
//! for small steps; the step test states the bound for a saturated 10 m step. Use [`crate::track`]
//! to follow a plan: its feed-forward removes the lag a PID has on a moving set-point.

use crate::{Controller, Measured, Reference, limit_abs};
use aeroswarm_types::Vec3;
use aeroswarm_types::lanes::Lane;
use nalgebra::Vector3;

/// PID gains and limits (per axis, SI).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PidGains {
    /// Proportional gain (1/s²).
    pub kp: f64,
    /// Integral gain (1/s³).
    pub ki: f64,
    /// Derivative gain on measured velocity (1/s).
    pub kd: f64,
    /// Output limit per axis (m/s²); the seed's 5.
    pub a_max: f64,
    /// Bound on the integral state (m·s).
    pub i_limit: f64,
}

impl Default for PidGains {
    fn default() -> Self {
        PidGains {
            kp: 2.0,
            ki: 0.1,
            kd: 1.0,
            a_max: 5.0,
            i_limit: 5.0,
        }
    }
}

/// PID for a fleet: one integral state per drone.
#[derive(Debug, Clone)]
pub struct Pid {
    /// Gains shared by every drone.
    pub gains: PidGains,
    integral: Vec<Vec3>,
}

impl Pid {
    /// A PID for `n` drones.
    pub fn new(n: usize, gains: PidGains) -> Self {
        Pid {
            gains,
            integral: vec![Vec3::zeros(); n],
        }
    }

    /// Drone `d`'s integral state (m·s).
    pub fn integral(&self, d: usize) -> Vec3 {
        self.integral[d]
    }
}

impl Controller for Pid {
    fn command(&mut self, d: usize, x: &Measured, r: &Reference, dt: f64) -> Vec3 {
        pid_step(&self.gains, &mut self.integral[d], x, r, dt)
    }
}

/// One drone's PID step with its integral state `i` (m·s): the command, and `i` advanced.
/// [`Pid`] is this over a fleet; the simulator keeps the integrals beside its other state.
#[inline(always)]
pub fn pid_step(g: &PidGains, i: &mut Vec3, x: &Measured, r: &Reference, dt: f64) -> Vec3 {
    pid_lanes(g, i, x.position, x.velocity, r.position, r.velocity, dt)
}

/// [`pid_step`] on one drone (`T = f64`) or several side by side ([`aeroswarm_types::lanes`]),
/// from the measured position and velocity `p`, `v` and the reference's `rp`, `rv`.
#[inline(always)]
pub fn pid_lanes<T: Lane>(
    g: &PidGains,
    i: &mut Vector3<T>,
    p: Vector3<T>,
    v: Vector3<T>,
    rp: Vector3<T>,
    rv: Vector3<T>,
    dt: f64,
) -> Vector3<T> {
    let e = rp - p;
    // Derivative on measurement; the reference velocity is still fed back so that a moving
    // set-point is followed without lag (it is smooth, so it cannot kick).
    let pd = e * T::k(g.kp) + (rv - v) * T::k(g.kd);
    let (ki, a_max, zero) = (T::k(g.ki), T::k(g.a_max), T::k(0.0));
    let axis = |pd: T, e: T, i: &mut T| {
        let unsat = pd + *i * ki;
        let saturated_up = unsat.simd_ge(a_max) & e.simd_gt(zero);
        let saturated_down = unsat.simd_le(-a_max) & e.simd_lt(zero);
        // Conditional integration: the integral holds while the output is saturated in the
        // direction that would grow it.
        let grown = limit_abs(*i + e * T::k(dt), T::k(g.i_limit));
        *i = T::pick(saturated_up | saturated_down, *i, grown);
        limit_abs(pd + *i * ki, a_max)
    };
    Vector3::new(
        axis(pd.x, e.x, &mut i.x),
        axis(pd.y, e.y, &mut i.y),
        axis(pd.z, e.z, &mut i.z),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Double integrator under PID from rest at 0 to a step set-point at 10 m.
    fn step_response(gains: PidGains, secs: f64) -> Vec<(f64, f64, f64)> {
        let mut pid = Pid::new(1, gains);
        let (mut p, mut v, dt) = (0.0, 0.0, 0.01);
        let r = Reference {
            position: Vec3::new(10.0, 0.0, 0.0),
            velocity: Vec3::zeros(),
            acceleration: Vec3::zeros(),
        };
        let mut out = Vec::new();
        for k in 0..(secs / dt) as usize {
            let a = pid.command(
                0,
                &Measured {
                    position: Vec3::new(p, 0.0, 0.0),
                    velocity: Vec3::new(v, 0.0, 0.0),
                },
                &r,
                dt,
            );
            v += a.x * dt;
            p += v * dt;
            out.push((k as f64 * dt, p, a.x));
        }
        out
    }

    #[test]
    fn step_settles_with_bounded_overshoot_and_no_kick() {
        let g = PidGains::default();
        let run = step_response(g, 40.0);
        let peak = run.iter().map(|s| s.1).fold(f64::MIN, f64::max);
        // Stated bound: under 35 % overshoot with the seed's gains (ζ ≈ 0.35 in the linear
        // region; saturation at 5 m/s² trims it), settled within 2 % by 25 s.
        assert!(peak < 13.5, "overshoot {peak}");
        assert!(
            run.iter()
                .filter(|s| s.0 > 25.0)
                .all(|s| (s.1 - 10.0).abs() < 0.2),
            "settles"
        );
    }

    #[test]
    fn a_set_point_step_gives_no_derivative_kick() {
        // A small step (0.1 m) keeps the output unsaturated: derivative on the error, as the
        // seed does, would add kd · 0.1 / dt = 10 m/s² on the first step; derivative on the
        // measurement adds nothing, so the first command is the P and I terms alone.
        let g = PidGains::default();
        let mut pid = Pid::new(1, g);
        let dt = 0.01;
        let x = Measured {
            position: Vec3::zeros(),
            velocity: Vec3::zeros(),
        };
        let r = Reference {
            position: Vec3::new(0.1, 0.0, 0.0),
            velocity: Vec3::zeros(),
            acceleration: Vec3::zeros(),
        };
        let a = pid.command(0, &x, &r, dt);
        let expected = g.kp * 0.1 + g.ki * 0.1 * dt;
        assert!((a.x - expected).abs() < 1e-12, "{} vs {expected}", a.x);
        assert!(a.x < 0.5, "no kick");
    }

    #[test]
    fn integral_does_not_wind_up_while_saturated() {
        let g = PidGains {
            ki: 1.0,
            ..PidGains::default()
        };
        let mut pid = Pid::new(1, g);
        // Held far away (saturated) for a long time: the integral must not grow.
        let x = Measured {
            position: Vec3::zeros(),
            velocity: Vec3::zeros(),
        };
        let r = Reference {
            position: Vec3::new(100.0, 0.0, 0.0),
            velocity: Vec3::zeros(),
            acceleration: Vec3::zeros(),
        };
        for _ in 0..10_000 {
            pid.command(0, &x, &r, 0.01);
        }
        assert_eq!(pid.integral(0).x, 0.0);
        // A long saturated step: the seed's PID (error derivative, unbounded integral, clipped
        // output) winds up and overshoots far more than this one.
        let seed_peak = {
            let (mut p, mut v, dt) = (0.0f64, 0.0f64, 0.01);
            let (mut sum, mut last) = (0.0, 10.0f64 * 3.0);
            let mut peak = f64::MIN;
            for _ in 0..6000 {
                let e = 30.0 - p;
                sum += e * dt;
                let u = (g.kp * e + g.ki * sum + g.kd * (e - last) / dt).clamp(-5.0, 5.0);
                last = e;
                v += u * dt;
                p += v * dt;
                peak = peak.max(p);
            }
            peak - 30.0
        };
        let ours = {
            let mut pid = Pid::new(1, g);
            let (mut p, mut v, dt) = (0.0f64, 0.0f64, 0.01);
            let r = Reference {
                position: Vec3::new(30.0, 0.0, 0.0),
                velocity: Vec3::zeros(),
                acceleration: Vec3::zeros(),
            };
            let mut peak = f64::MIN;
            for _ in 0..6000 {
                let m = Measured {
                    position: Vec3::new(p, 0.0, 0.0),
                    velocity: Vec3::new(v, 0.0, 0.0),
                };
                v += pid.command(0, &m, &r, dt).x * dt;
                p += v * dt;
                peak = peak.max(p);
            }
            peak - 30.0
        };
        assert!(
            ours < 0.6 * seed_peak,
            "ours {ours} m vs the seed's {seed_peak} m"
        );
    }
}
