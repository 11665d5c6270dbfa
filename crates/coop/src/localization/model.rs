//! The motion and measurement models, with their Jacobians (derived in the comments, checked
//! against finite differences in the tests).
//!
//! A robot's state is `s = [x, y, θ, vx, vy, ω]` (m, m, rad, m/s, m/s, rad/s; world velocities).
//! Odometry gives the forward speed `v` and yaw rate `w` over a step `dt`; the prediction
//! integrates them with the midpoint heading `θm = θ + w·dt/2`:
//!
//! `x' = x + v cos θm dt`, `y' = y + v sin θm dt`, `θ' = θ + w dt`,
//! `vx' = v cos θ'`, `vy' = v sin θ'`, `ω' = w`,
//!
//! and the odometry's noise enters through `G = ∂f/∂(v, w)`.

use nalgebra::{Matrix2, SMatrix, SVector, Vector2};

/// One robot's state.
pub type State = SVector<f64, 6>;
/// Its covariance.
pub type Cov = SMatrix<f64, 6, 6>;
/// A 2-row Jacobian with respect to one robot's state.
pub type Jac = SMatrix<f64, 2, 6>;

/// Wraps an angle to `(−π, π]`.
pub fn wrap(a: f64) -> f64 {
    let mut a = a % std::f64::consts::TAU;
    if a > std::f64::consts::PI {
        a -= std::f64::consts::TAU;
    } else if a <= -std::f64::consts::PI {
        a += std::f64::consts::TAU;
    }
    a
}

/// Odometry noise and slip.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProcessNoise {
    /// Forward-speed noise (m/s, 1σ).
    pub speed_mps: f64,
    /// Yaw-rate noise (rad/s, 1σ).
    pub yaw_rate_rad_s: f64,
    /// Extra position random walk (m/√s, 1σ), for slip the odometry cannot see.
    pub slip_m: f64,
}

impl Default for ProcessNoise {
    fn default() -> Self {
        ProcessNoise {
            speed_mps: 0.05,
            yaw_rate_rad_s: 0.02,
            slip_m: 0.01,
        }
    }
}

/// The predicted state, `F = ∂f/∂s` and `G = ∂f/∂(v, w)`.
pub fn predict(s: &State, v: f64, w: f64, dt: f64) -> (State, Cov, SMatrix<f64, 6, 2>) {
    let th = s[2];
    let thm = th + 0.5 * w * dt;
    let th1 = th + w * dt;
    let (sm, cm) = thm.sin_cos();
    let (s1, c1) = th1.sin_cos();
    let next = State::from([
        s[0] + v * cm * dt,
        s[1] + v * sm * dt,
        wrap(th1),
        v * c1,
        v * s1,
        w,
    ]);
    let mut f = Cov::zeros();
    f[(0, 0)] = 1.0;
    f[(1, 1)] = 1.0;
    f[(2, 2)] = 1.0;
    f[(0, 2)] = -v * sm * dt;
    f[(1, 2)] = v * cm * dt;
    f[(3, 2)] = -v * s1;
    f[(4, 2)] = v * c1;
    // The velocity states are overwritten from odometry: their columns are zero.
    let mut g = SMatrix::<f64, 6, 2>::zeros();
    g[(0, 0)] = cm * dt;
    g[(0, 1)] = -v * sm * dt * dt / 2.0;
    g[(1, 0)] = sm * dt;
    g[(1, 1)] = v * cm * dt * dt / 2.0;
    g[(2, 1)] = dt;
    g[(3, 0)] = c1;
    g[(3, 1)] = -v * s1 * dt;
    g[(4, 0)] = s1;
    g[(4, 1)] = v * c1 * dt;
    g[(5, 1)] = 1.0;
    (next, f, g)
}

/// Process noise of one step.
pub fn process_cov(g: &SMatrix<f64, 6, 2>, n: &ProcessNoise, dt: f64) -> Cov {
    let q = Matrix2::new(n.speed_mps.powi(2), 0.0, 0.0, n.yaw_rate_rad_s.powi(2));
    let mut c = g * q * g.transpose();
    let slip = n.slip_m.powi(2) * dt;
    c[(0, 0)] += slip;
    c[(1, 1)] += slip;
    // A floor on the velocity states' variance keeps the covariance positive definite.
    for k in 3..6 {
        c[(k, k)] += 1e-9;
    }
    c
}

/// What a robot measures.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Measurement {
    /// Range (m) and bearing (rad, in the observer's frame) of robot `target`.
    RangeBearing {
        /// The robot seen.
        target: usize,
        /// `[range, bearing]`.
        z: [f64; 2],
    },
    /// Robot `target`'s position in the observer's frame (m).
    RelativePosition {
        /// The robot seen.
        target: usize,
        /// `[forward, left]`.
        z: [f64; 2],
    },
    /// The observer's own position from an absolute fix (GPS-like, m).
    Fix {
        /// `[x, y]`.
        z: [f64; 2],
    },
}

/// Predicted measurement and Jacobians with respect to the observer `a` and the target `b`
/// (zero for a fix). Bearings are compared after wrapping the innovation.
pub fn observe(m: &Measurement, a: &State, b: Option<&State>) -> (Vector2<f64>, Jac, Jac) {
    let mut ha = Jac::zeros();
    let mut hb = Jac::zeros();
    match (m, b) {
        (Measurement::Fix { .. }, _) | (_, None) => {
            ha[(0, 0)] = 1.0;
            ha[(1, 1)] = 1.0;
            (Vector2::new(a[0], a[1]), ha, hb)
        }
        (Measurement::RangeBearing { .. }, Some(b)) => {
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let r2 = (dx * dx + dy * dy).max(1e-12);
            let r = r2.sqrt();
            // r = |pb − pa|: ∂r/∂pa = −d/r, ∂r/∂pb = d/r.
            ha[(0, 0)] = -dx / r;
            ha[(0, 1)] = -dy / r;
            hb[(0, 0)] = dx / r;
            hb[(0, 1)] = dy / r;
            // β = atan2(dy, dx) − θa: ∂β/∂pa = (dy, −dx)/r², ∂β/∂θa = −1, ∂β/∂pb = (−dy, dx)/r².
            ha[(1, 0)] = dy / r2;
            ha[(1, 1)] = -dx / r2;
            ha[(1, 2)] = -1.0;
            hb[(1, 0)] = -dy / r2;
            hb[(1, 1)] = dx / r2;
            (Vector2::new(r, wrap(dy.atan2(dx) - a[2])), ha, hb)
        }
        (Measurement::RelativePosition { .. }, Some(b)) => {
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let (s, c) = a[2].sin_cos();
            // z = R(θa)ᵀ (pb − pa) = (c dx + s dy, −s dx + c dy).
            ha[(0, 0)] = -c;
            ha[(0, 1)] = -s;
            ha[(0, 2)] = -s * dx + c * dy;
            ha[(1, 0)] = s;
            ha[(1, 1)] = -c;
            ha[(1, 2)] = -c * dx - s * dy;
            hb[(0, 0)] = c;
            hb[(0, 1)] = s;
            hb[(1, 0)] = -s;
            hb[(1, 1)] = c;
            (Vector2::new(c * dx + s * dy, -s * dx + c * dy), ha, hb)
        }
    }
}

/// The measured values.
pub fn value(m: &Measurement) -> Vector2<f64> {
    match m {
        Measurement::RangeBearing { z, .. }
        | Measurement::RelativePosition { z, .. }
        | Measurement::Fix { z } => Vector2::new(z[0], z[1]),
    }
}

/// Innovation `z − h`, the bearing wrapped.
pub fn innovation(m: &Measurement, h: &Vector2<f64>) -> Vector2<f64> {
    let z = value(m);
    let mut nu = z - h;
    if matches!(m, Measurement::RangeBearing { .. }) {
        nu[1] = wrap(nu[1]);
    }
    nu
}

/// The robot a measurement is of (`None` for a fix).
pub fn target(m: &Measurement) -> Option<usize> {
    match m {
        Measurement::RangeBearing { target, .. } | Measurement::RelativePosition { target, .. } => {
            Some(*target)
        }
        Measurement::Fix { .. } => None,
    }
}

/// Mahalanobis gate for 2 degrees of freedom: `χ²₂(p) = −2 ln(1 − p)` exactly.
pub fn gate_2dof(p: f64) -> f64 {
    -2.0 * (1.0 - p).ln()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn numeric<F: Fn(&State) -> Vector2<f64>>(f: F, s: &State) -> Jac {
        let mut j = Jac::zeros();
        for k in 0..6 {
            let h = 1e-6;
            let (mut p, mut m) = (*s, *s);
            p[k] += h;
            m[k] -= h;
            let d = f(&p) - f(&m);
            let d = Vector2::new(d[0], wrap(d[1]));
            j.set_column(k, &(d / (2.0 * h)));
        }
        j
    }

    #[test]
    fn measurement_jacobians_match_finite_differences() {
        let a = State::from([1.0, -2.0, 0.7, 0.3, 0.1, 0.05]);
        let b = State::from([4.0, 1.5, -1.2, 0.0, 0.2, 0.0]);
        for m in [
            Measurement::RangeBearing {
                target: 1,
                z: [0.0; 2],
            },
            Measurement::RelativePosition {
                target: 1,
                z: [0.0; 2],
            },
            Measurement::Fix { z: [0.0; 2] },
        ] {
            let (_, ha, hb) = observe(&m, &a, Some(&b));
            let na = numeric(|s| observe(&m, s, Some(&b)).0, &a);
            let nb = numeric(|s| observe(&m, &a, Some(s)).0, &b);
            assert!((ha - na).abs().max() < 1e-6, "{m:?}\n{ha}\n{na}");
            if !matches!(m, Measurement::Fix { .. }) {
                assert!((hb - nb).abs().max() < 1e-6, "{m:?}\n{hb}\n{nb}");
            }
        }
    }

    #[test]
    fn motion_jacobians_match_finite_differences() {
        let s = State::from([1.0, 2.0, 0.4, 0.0, 0.0, 0.0]);
        let (v, w, dt) = (1.3, 0.2, 0.1);
        let (_, f, g) = predict(&s, v, w, dt);
        for k in 0..6 {
            let h = 1e-6;
            let (mut p, mut m) = (s, s);
            p[k] += h;
            m[k] -= h;
            let d = (predict(&p, v, w, dt).0 - predict(&m, v, w, dt).0) / (2.0 * h);
            assert!((d - f.column(k)).abs().max() < 1e-6, "column {k}");
        }
        for (k, (dv, dw)) in [(1e-6, 0.0), (0.0, 1e-6)].into_iter().enumerate() {
            let d = (predict(&s, v + dv, w + dw, dt).0 - predict(&s, v - dv, w - dw, dt).0) / 2e-6;
            assert!((d - g.column(k)).abs().max() < 1e-6, "input {k}");
        }
        assert!((gate_2dof(0.99) - 9.2103).abs() < 1e-4);
    }
}
