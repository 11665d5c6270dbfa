//! Vehicle models and their integrator.
//!
//! All models advance with **semi-implicit (symplectic) Euler** at the run's fixed step:
//! velocity first from the forces at the current state, then position from the new velocity.
//! For the conservative part (gravity) this method preserves a modified energy, so a ballistic
//! or hovering drone shows no secular energy drift (explicit Euler would gain energy every
//! step); drag and the first-order attitude and motor lags are integrated exactly
//! (`x += (x* − x)(1 − e^(−dt/τ))`), so they are stable at any step.

use crate::airframe::Airframe;
use aeroswarm_control::Reference;
use aeroswarm_control::cascade::{GRAVITY, attitude_for_tilt, body_z};
use aeroswarm_types::Vec3;
use aeroswarm_types::lanes::{Lane, any, clamp_each};
use nalgebra::Vector3;

/// Which model a run uses.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum DynamicsKind {
    /// Tracks the reference exactly (for checking plans).
    Ideal,
    /// The seed's simulator: a double integrator with speed and acceleration limits.
    PointMass {
        /// Speed limit (m/s); the seed's 10.
        v_max: f64,
        /// Acceleration limit (m/s²); the seed's 5.
        a_max: f64,
    },
    /// Position, velocity, attitude and thrust with lags, limits, drag and wind.
    Quadrotor(Airframe),
}

impl DynamicsKind {
    /// The seed's point mass.
    pub fn point_mass() -> Self {
        DynamicsKind::PointMass {
            v_max: 10.0,
            a_max: 5.0,
        }
    }

    /// The default quadrotor.
    pub fn quadrotor() -> Self {
        DynamicsKind::Quadrotor(Airframe::default())
    }

    /// The largest acceleration the model can produce horizontally (m/s²), for the safety
    /// filter's braking budget.
    pub fn accel_capability(&self) -> f64 {
        match self {
            DynamicsKind::Ideal => 5.0,
            DynamicsKind::PointMass { a_max, .. } => *a_max,
            DynamicsKind::Quadrotor(a) => GRAVITY * a.max_tilt_rad.tan() * 0.8,
        }
    }
}

/// One drone's physical state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Body {
    /// Position (m, ENU).
    pub position: Vec3,
    /// Velocity (m/s).
    pub velocity: Vec3,
    /// Roll, pitch, yaw (rad).
    pub attitude: Vec3,
    /// Collective thrust (N); 0 for models without one.
    pub thrust_n: f64,
}

/// What acts on a drone during one step.
#[derive(Debug, Clone, Copy)]
pub struct Inputs<'a> {
    /// Commanded acceleration (m/s², ENU).
    pub accel: Vec3,
    /// Commanded heading (rad).
    pub yaw: f64,
    /// Air velocity at the drone (m/s).
    pub wind: Vec3,
    /// The reference (used by `ideal` only).
    pub reference: &'a Reference,
    /// Whether the motors are off (a failed drone falls).
    pub motors_off: bool,
}

/// Ground level below which nothing goes (m).
pub const GROUND_Z: f64 = 0.0;

/// Advances `b` by `dt` and returns the energy spent (J): induced rotor power for the
/// quadrotor, `m ∫|a|² dt`-style effort (m²/s³ · kg) for the others.
pub fn step(kind: &DynamicsKind, b: &mut Body, u: &Inputs<'_>, dt: f64) -> f64 {
    Model::new(*kind, dt).step(b, u)
}

/// A model at a fixed step with its per-run constants (the lags' exact factors, the tilt
/// limit's tangent) worked out once.
#[derive(Debug, Clone, Copy)]
pub struct Model {
    kind: DynamicsKind,
    dt: f64,
    /// Attitude and thrust lag factors `1 − e^(−dt/τ)`.
    ka: f64,
    kt: f64,
    tan_max_tilt: f64,
    /// `dt / m` and the induced-power constant `1 / √(2 ρ A)`: multiplications per step
    /// instead of divisions.
    dt_over_m: f64,
    power_k: f64,
}

impl Model {
    /// `kind` stepped by `dt` seconds.
    pub fn new(kind: DynamicsKind, dt: f64) -> Self {
        let (ka, kt, tan_max_tilt) = match kind {
            DynamicsKind::Quadrotor(af) => (
                1.0 - (-dt / af.attitude_tau_s).exp(),
                1.0 - (-dt / af.thrust_tau_s).exp(),
                af.max_tilt_rad.tan(),
            ),
            _ => (1.0, 1.0, 0.0),
        };
        let (dt_over_m, power_k) = match kind {
            DynamicsKind::Quadrotor(af) => (dt / af.mass_kg, af.induced_power_w(1.0)),
            _ => (dt, 0.0),
        };
        Model {
            kind,
            dt,
            ka,
            kt,
            tan_max_tilt,
            dt_over_m,
            power_k,
        }
    }

    /// The step (s).
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Advances `b` by one step under `u`; returns the energy spent (J, or m²/s³ per kg for
    /// the point mass).
    #[inline]
    pub fn step(&self, b: &mut Body, u: &Inputs<'_>) -> f64 {
        match &self.kind {
            DynamicsKind::Ideal => self.step_ideal(b, u),
            DynamicsKind::PointMass { v_max, a_max } => self.step_point_mass(b, u, *v_max, *a_max),
            DynamicsKind::Quadrotor(af) => self.step_quadrotor(b, u, af),
        }
    }

    /// [`Model::step`] for `ideal` (callers that loop over a fleet pick the model once).
    #[inline(always)]
    pub fn step_ideal(&self, b: &mut Body, u: &Inputs<'_>) -> f64 {
        let r = u.reference;
        b.attitude.z = u.yaw;
        self.ideal_lanes(
            &mut b.position,
            &mut b.velocity,
            (r.position, r.velocity, r.acceleration),
        )
    }

    /// [`Model::step_ideal`] of a drone's position and velocity on one drone or several side
    /// by side ([`aeroswarm_types::lanes`]), with the reference `(p, v, a)`; the heading is
    /// the caller's.
    #[inline(always)]
    pub fn ideal_lanes<T: Lane>(
        &self,
        p: &mut Vector3<T>,
        v: &mut Vector3<T>,
        (rp, rv, ra): (Vector3<T>, Vector3<T>, Vector3<T>),
    ) -> T {
        *p = rp;
        *v = rv;
        ground(p, v);
        ra.norm_squared() * T::k(self.dt)
    }

    /// [`Model::step`] for `point-mass` with its limits.
    #[inline(always)]
    pub fn step_point_mass(&self, b: &mut Body, u: &Inputs<'_>, v_max: f64, a_max: f64) -> f64 {
        b.attitude.z = u.yaw;
        if u.motors_off {
            // Falling: gravity alone, no limits, no effort.
            b.velocity += Vec3::new(0.0, 0.0, -GRAVITY) * self.dt;
            b.position += b.velocity * self.dt;
            ground(&mut b.position, &mut b.velocity);
            return 0.0;
        }
        self.point_mass_lanes(&mut b.position, &mut b.velocity, u.accel, v_max, a_max)
    }

    /// [`Model::step_point_mass`] with the motors on, of a drone's position and velocity on
    /// one drone or several side by side ([`aeroswarm_types::lanes`]); the heading is the
    /// caller's.
    #[inline(always)]
    pub fn point_mass_lanes<T: Lane>(
        &self,
        p: &mut Vector3<T>,
        v: &mut Vector3<T>,
        accel: Vector3<T>,
        v_max: f64,
        a_max: f64,
    ) -> T {
        let dt = T::k(self.dt);
        let a = clamp_each(accel, T::k(a_max));
        *v += a * dt;
        // The square root only when the speed limit bites (for some lane); `× 1` leaves the
        // other lanes as they were.
        let s2 = v.norm_squared();
        let over = s2.simd_gt(T::k(v_max * v_max));
        if any(over) {
            *v *= T::pick(over, T::k(v_max) / s2.simd_sqrt(), T::k(1.0));
        }
        *p += *v * dt;
        ground(p, v);
        a.norm_squared() * dt
    }

    /// [`Model::step`] for the quadrotor `af`.
    #[inline(always)]
    pub fn step_quadrotor(&self, b: &mut Body, u: &Inputs<'_>, af: &Airframe) -> f64 {
        let dt = self.dt;
        let target = attitude_for_tilt(u.accel, u.yaw, &af.limits(), self.tan_max_tilt);
        let (ka, kt) = (self.ka, self.kt);
        let thrust_target = if u.motors_off { 0.0 } else { target.thrust_n };
        b.thrust_n += (thrust_target - b.thrust_n) * kt;
        if !u.motors_off {
            b.attitude.x += (target.roll - b.attitude.x) * ka;
            b.attitude.y += (target.pitch - b.attitude.y) * ka;
            b.attitude.z += wrap(target.yaw - b.attitude.z) * ka;
        }
        let f = body_z(b.attitude.x, b.attitude.y, b.attitude.z) * b.thrust_n
            + (u.wind - b.velocity) * af.drag_kg_per_s
            - Vec3::new(0.0, 0.0, GRAVITY * af.mass_kg);
        b.velocity += f * self.dt_over_m;
        b.position += b.velocity * dt;
        ground(&mut b.position, &mut b.velocity);
        // Momentum theory, `T^(3/2) / √(2 ρ A)` (see `Airframe::induced_power_w`).
        let t = b.thrust_n.max(0.0);
        t * t.sqrt() * self.power_k * dt
    }
}

/// Nothing goes below the ground: a drone that reaches it stops there.
#[inline(always)]
fn ground<T: Lane>(p: &mut Vector3<T>, v: &mut Vector3<T>) {
    let below = p.z.simd_lt(T::k(GROUND_Z));
    if any(below) {
        p.z = T::pick(below, T::k(GROUND_Z), p.z);
        *v = v.map(|c| T::pick(below, T::k(0.0), c));
    }
}

/// `a` wrapped to `(−π, π]`.
#[inline(always)]
fn wrap(a: f64) -> f64 {
    // Already inside (the usual case): the formula below gives `a` itself.
    if a > -std::f64::consts::PI && a < std::f64::consts::PI {
        return a;
    }
    let two_pi = std::f64::consts::TAU;
    a - two_pi * ((a + std::f64::consts::PI) / two_pi).floor()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Inputs in still air at heading 0.
    fn calm(accel: Vec3, reference: &Reference, motors_off: bool) -> Inputs<'_> {
        Inputs {
            accel,
            yaw: 0.0,
            wind: Vec3::zeros(),
            reference,
            motors_off,
        }
    }

    fn still() -> Reference {
        Reference {
            position: Vec3::new(0.0, 0.0, 10.0),
            velocity: Vec3::zeros(),
            acceleration: Vec3::zeros(),
        }
    }

    #[test]
    fn quadrotor_hovers_level_with_weight_thrust() {
        let af = Airframe::default();
        let kind = DynamicsKind::Quadrotor(af);
        let mut b = Body {
            position: Vec3::new(0.0, 0.0, 10.0),
            thrust_n: af.mass_kg * GRAVITY,
            ..Body::default()
        };
        let r = still();
        for _ in 0..10_000 {
            step(&kind, &mut b, &calm(Vec3::zeros(), &r, false), 0.01);
        }
        assert!(
            (b.position - Vec3::new(0.0, 0.0, 10.0)).norm() < 1e-9,
            "{:?}",
            b.position
        );
        assert!(b.attitude.norm() < 1e-12);
        assert!((b.thrust_n - af.mass_kg * GRAVITY).abs() < 1e-9);
    }

    #[test]
    fn ballistic_flight_keeps_its_energy() {
        // Motors off, no drag: a thrown point mass. Symplectic Euler keeps the energy within a
        // bounded O(dt) band instead of drifting.
        let kind = DynamicsKind::PointMass {
            v_max: 1e9,
            a_max: 1e9,
        };
        let mut b = Body {
            position: Vec3::new(0.0, 0.0, 1000.0),
            velocity: Vec3::new(3.0, 0.0, 40.0),
            ..Body::default()
        };
        let r = still();
        let dt = 0.01;
        // Symplectic Euler conserves H = ½|v|² + g (z − ½ v_z dt) exactly under gravity.
        let h = |b: &Body| {
            0.5 * b.velocity.norm_squared() + GRAVITY * (b.position.z - 0.5 * b.velocity.z * dt)
        };
        let e0 = h(&b);
        let mut worst = 0.0f64;
        for _ in 0..1000 {
            step(&kind, &mut b, &calm(Vec3::zeros(), &r, true), dt);
            worst = worst.max((h(&b) - e0).abs());
        }
        // No drift, only rounding (explicit Euler gains ½ g² dt² per step: 0.48 J/kg here).
        assert!(worst < 1e-9 * e0, "energy error {worst}");
    }

    #[test]
    fn quadrotor_follows_a_commanded_acceleration_after_its_lag() {
        let kind = DynamicsKind::quadrotor();
        let af = Airframe::default();
        let mut b = Body {
            position: Vec3::new(0.0, 0.0, 50.0),
            thrust_n: af.mass_kg * GRAVITY,
            ..Body::default()
        };
        let r = still();
        let a = Vec3::new(2.0, -1.0, 0.5);
        let mut v_prev = b.velocity;
        let dt = 0.001;
        for _ in 0..2000 {
            v_prev = b.velocity;
            // Feed the drag forward, as a tracking controller does.
            let accel = a + v_prev * (af.drag_kg_per_s / af.mass_kg);
            step(&kind, &mut b, &calm(accel, &r, false), dt);
        }
        let got = (b.velocity - v_prev) / dt;
        assert!((got - a).norm() < 0.05, "{got:?}");
        assert!(
            b.attitude.y > 0.0 && b.attitude.x > 0.0,
            "pitches forward (east) and rolls right: {:?}",
            b.attitude
        );
    }

    #[test]
    fn a_failed_drone_falls_to_the_ground_and_stops() {
        let kind = DynamicsKind::quadrotor();
        let mut b = Body {
            position: Vec3::new(0.0, 0.0, 20.0),
            thrust_n: 14.7,
            ..Body::default()
        };
        let r = still();
        for _ in 0..1000 {
            step(&kind, &mut b, &calm(Vec3::zeros(), &r, true), 0.01);
        }
        assert_eq!(b.position.z, 0.0);
        assert_eq!(b.velocity, Vec3::zeros());
    }
}
