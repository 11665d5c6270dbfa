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
use aeroswarm_control::cascade::{GRAVITY, attitude_lanes, body_z_lanes};
use aeroswarm_types::Vec3;
use aeroswarm_types::lanes::{F64x4, Lane, Mask4, all, any, clamp_each, map4};
use nalgebra::Vector3;
use simba::simd::{SimdComplexField, SimdPartialOrd, SimdValue};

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

impl DynamicsKind {
    /// A drone hovering at `position` under this model: at rest, the quadrotor's thrust
    /// holding its weight.
    pub fn hovering(&self, position: Vec3) -> Body {
        let thrust_n = match self {
            DynamicsKind::Quadrotor(a) => a.mass_kg * aeroswarm_control::cascade::GRAVITY,
            _ => 0.0,
        };
        Body {
            position,
            thrust_n,
            ..Body::default()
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

    /// [`Model::step`] for the quadrotor `af`: lane 0 of [`Model::quadrotor_lanes`], so that a
    /// drone stepped alone gets the bits it gets in a packet of four.
    #[inline(always)]
    pub fn step_quadrotor(&self, b: &mut Body, u: &Inputs<'_>, af: &Airframe) -> f64 {
        self.step_quadrotors(std::slice::from_mut(b), std::slice::from_ref(u), af)[0]
    }

    /// Up to four quadrotors `bodies` under `inputs`, side by side; the energies.
    #[inline(always)]
    pub fn step_quadrotors(
        &self,
        bodies: &mut [Body],
        inputs: &[Inputs<'_>],
        af: &Airframe,
    ) -> [f64; 4] {
        debug_assert!(!bodies.is_empty() && bodies.len() <= 4 && inputs.len() == bodies.len());
        let mut q = Bodies4::pack(bodies);
        let lane = |l: usize| &inputs[if l < inputs.len() { l } else { 0 }];
        let v3 = |f: &dyn Fn(&Inputs<'_>) -> Vec3| {
            let v: [Vec3; 4] = std::array::from_fn(|l| f(lane(l)));
            Vector3::new(
                F64x4::from(v.map(|v| v.x)),
                F64x4::from(v.map(|v| v.y)),
                F64x4::from(v.map(|v| v.z)),
            )
        };
        let (accel, wind) = (v3(&|u| u.accel), v3(&|u| u.wind));
        let yaw: [f64; 4] = std::array::from_fn(|l| lane(l).yaw);
        let off: [bool; 4] = std::array::from_fn(|l| lane(l).motors_off);
        let e = self.quadrotor_lanes(&mut q, accel, F64x4::from(yaw), wind, Mask4::from(off), af);
        q.unpack(bodies);
        e.0.to_array()
    }

    /// The quadrotor step for four drones side by side: `accel`, `yaw` and `wind` per lane,
    /// motors off where `motors_off` holds. The energies spent.
    #[inline(always)]
    pub fn quadrotor_lanes(
        &self,
        q: &mut Bodies4,
        accel: Vector3<F64x4>,
        yaw: F64x4,
        wind: Vector3<F64x4>,
        motors_off: Mask4,
        af: &Airframe,
    ) -> F64x4 {
        let k = F64x4::splat;
        let (thrust, roll, pitch) = attitude_lanes(accel, yaw, &af.limits(), self.tan_max_tilt);
        let (ka, kt) = (k(self.ka), k(self.kt));
        let thrust_target = F64x4::pick(motors_off, k(0.0), thrust);
        q.thrust_n += (thrust_target - q.thrust_n) * kt;
        // A drone with its motors off keeps its attitude.
        let att = q.attitude;
        let lagged = Vector3::new(
            att.x + (roll - att.x) * ka,
            att.y + (pitch - att.y) * ka,
            att.z + wrap4(yaw - att.z) * ka,
        );
        q.attitude = att.zip_map(&lagged, |a, l| F64x4::pick(motors_off, a, l));
        let a = q.attitude;
        let f = body_z_lanes(a.x, a.y, a.z) * q.thrust_n
            + (wind - q.velocity) * k(af.drag_kg_per_s)
            - Vector3::new(k(0.0), k(0.0), k(GRAVITY * af.mass_kg));
        q.velocity += f * k(self.dt_over_m);
        q.position += q.velocity * k(self.dt);
        ground(&mut q.position, &mut q.velocity);
        // Momentum theory, `T^(3/2) / √(2 ρ A)` (see `Airframe::induced_power_w`).
        let t = F64x4::pick(q.thrust_n.simd_gt(k(0.0)), q.thrust_n, k(0.0));
        t * t.simd_sqrt() * k(self.power_k) * k(self.dt)
    }
}

/// Four drones' bodies side by side, for [`Model::quadrotor_lanes`].
#[derive(Debug, Clone, Copy)]
pub struct Bodies4 {
    /// Positions (m).
    pub position: Vector3<F64x4>,
    /// Velocities (m/s).
    pub velocity: Vector3<F64x4>,
    /// Roll, pitch, yaw (rad).
    pub attitude: Vector3<F64x4>,
    /// Collective thrusts (N).
    pub thrust_n: F64x4,
}

impl Bodies4 {
    /// Up to four bodies in lanes; the spare lanes repeat the first body.
    #[inline(always)]
    pub fn pack(bodies: &[Body]) -> Self {
        let b: [&Body; 4] = std::array::from_fn(|l| &bodies[if l < bodies.len() { l } else { 0 }]);
        let v3 = |v: [Vec3; 4]| {
            Vector3::new(
                F64x4::from(v.map(|v| v.x)),
                F64x4::from(v.map(|v| v.y)),
                F64x4::from(v.map(|v| v.z)),
            )
        };
        Bodies4 {
            position: v3(b.map(|b| b.position)),
            velocity: v3(b.map(|b| b.velocity)),
            attitude: v3(b.map(|b| b.attitude)),
            thrust_n: F64x4::from(b.map(|b| b.thrust_n)),
        }
    }

    /// The lanes back into `bodies` (as many as there are).
    #[inline(always)]
    pub fn unpack(&self, bodies: &mut [Body]) {
        let a = |v: &Vector3<F64x4>| [v.x.0.to_array(), v.y.0.to_array(), v.z.0.to_array()];
        let (p, v, att) = (a(&self.position), a(&self.velocity), a(&self.attitude));
        let t = self.thrust_n.0.to_array();
        for (l, b) in bodies.iter_mut().enumerate().take(4) {
            b.position = Vec3::new(p[0][l], p[1][l], p[2][l]);
            b.velocity = Vec3::new(v[0][l], v[1][l], v[2][l]);
            b.attitude = Vec3::new(att[0][l], att[1][l], att[2][l]);
            b.thrust_n = t[l];
        }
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

/// [`wrap`] on four lanes.
#[inline(always)]
fn wrap4(a: F64x4) -> F64x4 {
    let pi = F64x4::splat(std::f64::consts::PI);
    if all(a.simd_gt(-pi) & a.simd_lt(pi)) {
        return a;
    }
    map4(a, wrap)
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
