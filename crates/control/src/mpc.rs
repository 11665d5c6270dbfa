//! Model predictive control as in the seed's §5.2, on the Clarabel QP solver.
//!
//! Model: per drone a 6-state double integrator `x = (p, v)`, `x⁺ = A x + B u` with the
//! seed's `dt = 0.1 s`; cost `Σ_{k<N} (x_k − r_k)ᵀ Q (x_k − r_k) + u_kᵀ R u_k` plus the
//! terminal `(x_N − r_N)ᵀ 10 Q (x_N − r_N)`, `Q = diag(10, 10, 10, 1, 1, 1)`, `R = 0.1 I`,
//! horizon `N = 20`, and `|u|∞ ≤ u_max`: the same problem the seed hands cvxpy.
//!
//! Two things make it fast without changing its answer:
//! - **condensing**: the states are eliminated (`X = Φ x₀ + Γ U`), leaving a QP in the inputs
//!   alone with box constraints;
//! - **separation by axis**: `A`, `B`, `Q`, `R` are block-diagonal over x, y, z and `|u|∞ ≤ u_max`
//!   bounds each component, so the 60-variable QP is exactly three independent 20-variable QPs
//!   that share one Hessian.
//!
//! Each drone owns three Clarabel solvers built once (the Hessian and constraints never change);
//! every solve only updates the linear term `q = 2 Γᵀ Q̄ (Φ x₀ − r)`. Clarabel is an interior-
//! point method, which cannot start from the previous answer, so each axis is first tried by
//! the warm-started active-set method of [`crate::boxqp`], started from the previous step's
//! active bounds shifted by one step: it returns only KKT points (the exact optimum), and when
//! it does not settle the axis goes to Clarabel. [`Mpc::stats`] counts which solver answered.
//! The controller re-solves every `dt` and holds the first input in between (zero-order
//! hold), as the seed's 10 Hz loop does.

// Matrix code reads clearer with explicit indices.
#![allow(clippy::needless_range_loop)]

use crate::boxqp::{Bound, BoxQp};
use crate::{Controller, Measured, Reference};
use aeroswarm_types::Vec3;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT,
    SolverStatus, SupportedConeT,
};
use std::sync::Arc;

/// MPC parameters (the seed's by default).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MpcParams {
    /// Horizon (steps).
    pub horizon: usize,
    /// Model step and re-solve period (s).
    pub dt: f64,
    /// Position weight.
    pub q_pos: f64,
    /// Velocity weight.
    pub q_vel: f64,
    /// Input weight.
    pub r: f64,
    /// Terminal weight factor.
    pub terminal: f64,
    /// Input bound per axis (m/s²).
    pub u_max: f64,
}

impl Default for MpcParams {
    fn default() -> Self {
        MpcParams {
            horizon: 20,
            dt: 0.1,
            q_pos: 10.0,
            q_vel: 1.0,
            r: 0.1,
            terminal: 10.0,
            u_max: 5.0,
        }
    }
}

/// Why an MPC could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum MpcError {
    /// A parameter is out of range.
    #[error("MPC parameter `{0}` must be positive and finite")]
    BadParam(&'static str),
    /// The solver refused the problem.
    #[error("QP solver: {0}")]
    Solver(String),
}

/// The condensed single-axis problem: `x_k = Φ_k x₀ + Σ_j Γ_kj u_j` for `k = 1..=N`.
#[derive(Debug, Clone)]
struct Condensed {
    n: usize,
    /// `phi[k]`: row pair (position, velocity) of `A^(k+1)` applied to `(p₀, v₀)`.
    phi: Vec<[[f64; 2]; 2]>,
    /// `gamma[k][j]`: effect of `u_j` on `x_(k+1)` (position, velocity).
    gamma: Vec<Vec<[f64; 2]>>,
    /// Stage weights (position, velocity) for `x_(k+1)`.
    w: Vec<[f64; 2]>,
}

impl Condensed {
    fn new(p: &MpcParams) -> Self {
        let (n, dt) = (p.horizon, p.dt);
        let mut phi = Vec::with_capacity(n);
        let mut gamma = vec![vec![[0.0; 2]; n]; n];
        for k in 0..n {
            let s = (k + 1) as f64 * dt;
            phi.push([[1.0, s], [0.0, 1.0]]);
            for (j, g) in gamma[k].iter_mut().enumerate().take(k + 1) {
                // u_j enters v_(j+1) as dt and then p through the remaining k − j steps.
                let steps = (k - j) as f64;
                *g = [dt * dt * steps, dt];
            }
        }
        let w = (0..n)
            .map(|k| {
                let f = if k + 1 == n { p.terminal } else { 1.0 };
                [p.q_pos * f, p.q_vel * f]
            })
            .collect();
        Condensed { n, phi, gamma, w }
    }

    /// `P = 2 (Γᵀ Q̄ Γ + R)`, dense, `n × n`.
    fn hessian(&self, r: f64) -> Vec<Vec<f64>> {
        let n = self.n;
        let mut h = vec![vec![0.0; n]; n];
        for (k, w) in self.w.iter().enumerate() {
            for i in 0..n {
                let gi = self.gamma[k][i];
                if gi == [0.0, 0.0] {
                    continue;
                }
                for j in 0..n {
                    let gj = self.gamma[k][j];
                    h[i][j] += 2.0 * (gi[0] * w[0] * gj[0] + gi[1] * w[1] * gj[1]);
                }
            }
        }
        for (i, row) in h.iter_mut().enumerate() {
            row[i] += 2.0 * r;
        }
        h
    }

    /// `q = 2 Γᵀ Q̄ (Φ x₀ − r)` for one axis; `r[k]` is the reference at step `k + 1`.
    fn linear(&self, p0: f64, v0: f64, refs: &[[f64; 2]], q: &mut [f64]) {
        q.iter_mut().for_each(|x| *x = 0.0);
        for k in 0..self.n {
            let f = self.phi[k];
            let e = [
                f[0][0] * p0 + f[0][1] * v0 - refs[k][0],
                f[1][0] * p0 + f[1][1] * v0 - refs[k][1],
            ];
            let w = self.w[k];
            for (j, qj) in q.iter_mut().enumerate().take(k + 1) {
                let g = self.gamma[k][j];
                *qj += 2.0 * (g[0] * w[0] * e[0] + g[1] * w[1] * e[1]);
            }
        }
    }
}

/// One drone's three single-axis solvers.
struct AxisSolvers {
    solvers: [DefaultSolver<f64>; 3],
    /// Each axis's active bounds at the last solve (the warm start).
    sets: [Vec<Bound>; 3],
    /// The input being held (m/s²) and when it was computed (s).
    held: Vec3,
    since: f64,
    solves: u64,
}

/// A reference provider: drone `d`'s reference at time `t` (s); the MPC looks ahead with it.
pub type Preview = Arc<dyn Fn(usize, f64) -> Reference + Send + Sync>;

/// The seed's MPC for a fleet.
pub struct Mpc {
    params: MpcParams,
    model: Condensed,
    drones: Vec<AxisSolvers>,
    preview: Preview,
    q: Vec<f64>,
    refs: Vec<[f64; 2]>,
    previews: Vec<Reference>,
    u: Vec<f64>,
    fast: BoxQp,
    stats: MpcStats,
    /// Try the warm-started active-set method before Clarabel (default on; off, every axis
    /// is solved by Clarabel, for comparison).
    pub warm_start: bool,
    /// Solves that did not reach `Solved` (their input falls back to the held one).
    pub failures: u64,
}

/// Which solver answered, per single-axis QP.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct MpcStats {
    /// Axes solved by the warm-started active-set method.
    pub active_set: u64,
    /// Axes solved by Clarabel (active set off, or it did not settle).
    pub clarabel: u64,
    /// Active-set iterations over all its solves.
    pub active_set_iterations: u64,
}

fn settings() -> DefaultSettings<f64> {
    // One thread and the small sparse LDLᵀ: the problems are tiny and solved by the thousand
    // in parallel over drones, so the solver must not start threads of its own. Iterative
    // refinement is off (it nearly halves the solve time), and so is equilibration (the
    // condensed problem is well scaled); the first input still agrees with cvxpy to ~2e-6
    // (tests/mpc_cvxpy.rs).
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .max_threads(1)
        .direct_solve_method("qdldl".to_string())
        .tol_gap_abs(1e-11)
        .tol_gap_rel(1e-11)
        .tol_feas(1e-11)
        .tol_ktratio(1e-9)
        .build()
        .expect("static settings are valid")
}

impl Mpc {
    /// An MPC for `n` drones following `preview`.
    pub fn new(n: usize, params: MpcParams, preview: Preview) -> Result<Self, MpcError> {
        for (name, v) in [
            ("dt", params.dt),
            ("q_pos", params.q_pos),
            ("q_vel", params.q_vel),
            ("r", params.r),
            ("terminal", params.terminal),
            ("u_max", params.u_max),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(MpcError::BadParam(name));
            }
        }
        if params.horizon == 0 {
            return Err(MpcError::BadParam("horizon"));
        }
        let model = Condensed::new(&params);
        let h = model.hessian(params.r);
        let p = CscMatrix::from(h.iter().map(|r| r.as_slice())).to_triu();
        let nh = params.horizon;
        // Box constraints as A u + s = b, s ≥ 0 with A = [I; −I], b = u_max.
        let mut a_rows = vec![vec![0.0; nh]; 2 * nh];
        for i in 0..nh {
            a_rows[i][i] = 1.0;
            a_rows[nh + i][i] = -1.0;
        }
        let a = CscMatrix::from(a_rows.iter().map(|r| r.as_slice()));
        let b = vec![params.u_max; 2 * nh];
        let cones: [SupportedConeT<f64>; 1] = [NonnegativeConeT(2 * nh)];
        let q0 = vec![0.0; nh];
        let build = || {
            DefaultSolver::new(&p, &q0, &a, &b, &cones, settings())
                .map_err(|e| MpcError::Solver(e.to_string()))
        };
        let mut drones = Vec::with_capacity(n);
        for _ in 0..n {
            drones.push(AxisSolvers {
                solvers: [build()?, build()?, build()?],
                sets: std::array::from_fn(|_| vec![Bound::Free; nh]),
                held: Vec3::zeros(),
                since: f64::NEG_INFINITY,
                solves: 0,
            });
        }
        Ok(Mpc {
            params,
            model,
            drones,
            preview,
            q: vec![0.0; nh],
            refs: vec![[0.0; 2]; nh],
            previews: Vec::with_capacity(nh),
            u: vec![0.0; nh],
            fast: BoxQp::new(&h),
            stats: MpcStats::default(),
            warm_start: true,
            failures: 0,
        })
    }

    /// The first input of the optimal sequence from state `x` at time `t` for drone `d`.
    pub fn solve(&mut self, d: usize, x: &Measured, t: f64) -> Vec3 {
        let nh = self.params.horizon;
        let u_max = self.params.u_max;
        self.previews.clear();
        for k in 1..=nh {
            self.previews
                .push((self.preview)(d, t + k as f64 * self.params.dt));
        }
        let mut u = Vec3::zeros();
        for ax in 0..3 {
            for (k, r) in self.previews.iter().enumerate() {
                self.refs[k] = [r.position[ax], r.velocity[ax]];
            }
            self.model
                .linear(x.position[ax], x.velocity[ax], &self.refs, &mut self.q);
            let slot = &mut self.drones[d];
            if self.warm_start {
                // Receding horizon: the last solve's bounds, one step on.
                let set = &mut slot.sets[ax];
                set.rotate_left(1);
                set[nh - 1] = set[nh.saturating_sub(2)];
                let mut answer = self.fast.solve(&self.q, u_max, set, &mut self.u);
                if answer.is_none() {
                    // A poor guess can make the method cycle: start again from no bounds
                    // (its first step is then the clipped unconstrained minimiser).
                    set.iter_mut().for_each(|b| *b = Bound::Free);
                    answer = self.fast.solve(&self.q, u_max, set, &mut self.u);
                }
                if let Some(it) = answer {
                    self.stats.active_set += 1;
                    self.stats.active_set_iterations += it as u64;
                    u[ax] = self.u[0].clamp(-u_max, u_max);
                    continue;
                }
                set.iter_mut().for_each(|b| *b = Bound::Free);
            }
            self.stats.clarabel += 1;
            let s = &mut slot.solvers[ax];
            if s.update_q(&self.q).is_err() {
                self.failures += 1;
                u[ax] = slot.held[ax];
                continue;
            }
            s.solve();
            if matches!(
                s.solution.status,
                SolverStatus::Solved | SolverStatus::AlmostSolved
            ) {
                u[ax] = s.solution.x[0].clamp(-u_max, u_max);
                if self.warm_start {
                    // Seed the next warm start with Clarabel's active bounds.
                    for (b, &v) in slot.sets[ax].iter_mut().zip(&s.solution.x) {
                        *b = if v > u_max * (1.0 - 1e-6) {
                            Bound::Upper
                        } else if v < -u_max * (1.0 - 1e-6) {
                            Bound::Lower
                        } else {
                            Bound::Free
                        };
                    }
                }
            } else {
                self.failures += 1;
                u[ax] = slot.held[ax];
            }
        }
        let slot = &mut self.drones[d];
        slot.held = u;
        slot.since = t;
        slot.solves += 1;
        u
    }

    /// Which solver answered so far.
    pub fn stats(&self) -> MpcStats {
        self.stats
    }

    /// Total QP solves so far (three axes count as one).
    pub fn solves(&self) -> u64 {
        self.drones.iter().map(|d| d.solves).sum()
    }

    /// The parameters.
    pub fn params(&self) -> &MpcParams {
        &self.params
    }
}

impl Mpc {
    /// [`Controller::command`] with the time, which the MPC needs for its preview.
    pub fn command_at(&mut self, d: usize, x: &Measured, t: f64) -> Vec3 {
        if t - self.drones[d].since >= self.params.dt - 1e-9 {
            self.solve(d, x, t)
        } else {
            self.drones[d].held
        }
    }
}

/// The MPC needs the time; as a plain [`Controller`] it keeps its own clock from `dt`.
pub struct MpcController {
    /// The MPC.
    pub mpc: Mpc,
    clock: Vec<f64>,
}

impl MpcController {
    /// Wraps `mpc`, starting every drone's clock at `t0`.
    pub fn new(mpc: Mpc, t0: f64) -> Self {
        let n = mpc.drones.len();
        MpcController {
            mpc,
            clock: vec![t0; n],
        }
    }
}

impl Controller for MpcController {
    fn command(&mut self, d: usize, x: &Measured, _r: &Reference, dt: f64) -> Vec3 {
        let t = self.clock[d];
        self.clock[d] += dt;
        self.mpc.command_at(d, x, t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hold_at(p: Vec3) -> Preview {
        Arc::new(move |_, _| Reference {
            position: p,
            velocity: Vec3::zeros(),
            acceleration: Vec3::zeros(),
        })
    }

    /// An independent solution of the same box-constrained QP: projected gradient with many
    /// iterations on the condensed problem (slow, simple, exact in the limit).
    fn projected_gradient(model: &Condensed, h: &[Vec<f64>], q: &[f64], u_max: f64) -> Vec<f64> {
        let n = q.len();
        let lmax: f64 = h
            .iter()
            .map(|r| r.iter().map(|x| x.abs()).sum::<f64>())
            .fold(0.0, f64::max);
        let step = 1.0 / lmax;
        let mut u = vec![0.0; n];
        let _ = model;
        for _ in 0..200_000 {
            let g: Vec<f64> = (0..n)
                .map(|i| (0..n).map(|j| h[i][j] * u[j]).sum::<f64>() + q[i])
                .collect();
            for i in 0..n {
                u[i] = (u[i] - step * g[i]).clamp(-u_max, u_max);
            }
        }
        u
    }

    #[test]
    fn first_input_matches_an_independent_qp_solution() {
        let p = MpcParams::default();
        let mut mpc = Mpc::new(1, p, hold_at(Vec3::new(3.0, -20.0, 0.5))).unwrap();
        let x = Measured {
            position: Vec3::new(0.0, 0.0, 0.0),
            velocity: Vec3::new(1.0, 0.5, -0.2),
        };
        let u = mpc.solve(0, &x, 0.0);
        let model = Condensed::new(&p);
        let h = model.hessian(p.r);
        for (ax, target) in [(0, 3.0), (1, -20.0), (2, 0.5)] {
            let refs = vec![[target, 0.0]; p.horizon];
            let mut q = vec![0.0; p.horizon];
            model.linear(x.position[ax], x.velocity[ax], &refs, &mut q);
            let reference = projected_gradient(&model, &h, &q, p.u_max);
            assert!(
                (u[ax] - reference[0]).abs() < 1e-9,
                "axis {ax}: {} vs {}",
                u[ax],
                reference[0]
            );
        }
        // A 20 m error saturates the bound.
        assert!((u.y + p.u_max).abs() < 1e-6, "{u:?}");
        assert!(u.iter().all(|c| c.abs() <= p.u_max + 1e-12));
    }

    #[test]
    fn closed_loop_reaches_the_reference_within_bounds() {
        let target = Vec3::new(5.0, -3.0, 2.0);
        let mut mpc = Mpc::new(1, MpcParams::default(), hold_at(target)).unwrap();
        let (mut p, mut v) = (Vec3::zeros(), Vec3::zeros());
        let dt = 0.01;
        for k in 0..1500 {
            let u = mpc.command_at(
                0,
                &Measured {
                    position: p,
                    velocity: v,
                },
                k as f64 * dt,
            );
            assert!(u.iter().all(|c| c.abs() <= 5.0 + 1e-9));
            v += u * dt;
            p += v * dt;
        }
        assert!((p - target).norm() < 0.05, "{p:?}");
        assert_eq!(mpc.failures, 0);
        assert_eq!(mpc.solves(), 150);
    }

    #[test]
    fn warm_started_active_set_agrees_with_clarabel() {
        // A drone chasing a moving reference from a scatter of states, solved twice: with the
        // active-set warm start and by Clarabel alone. Same first inputs; the warm start
        // answers nearly every axis.
        let target = Arc::new(|_: usize, t: f64| Reference {
            position: Vec3::new(3.0 * t, 20.0 * (0.3 * t).sin(), 1.0),
            velocity: Vec3::new(3.0, 6.0 * (0.3 * t).cos(), 0.0),
            acceleration: Vec3::zeros(),
        });
        let mut warm = Mpc::new(1, MpcParams::default(), target.clone()).unwrap();
        let mut cold = Mpc::new(1, MpcParams::default(), target).unwrap();
        cold.warm_start = false;
        let mut worst = 0.0f64;
        let mut saturated = 0;
        for k in 0..400 {
            let t = k as f64 * 0.1;
            let f = k as f64;
            let x = Measured {
                position: Vec3::new(
                    3.0 * t + 8.0 * (f * 0.37).sin(),
                    12.0 * (f * 0.11).cos(),
                    0.0,
                ),
                velocity: Vec3::new(2.0 * (f * 0.7).cos(), (f * 0.3).sin(), 0.5),
            };
            let (a, b) = (warm.solve(0, &x, t), cold.solve(0, &x, t));
            worst = worst.max((a - b).amax());
            saturated += a.iter().filter(|c| c.abs() > 4.999).count();
        }
        // Clarabel stops at its tolerances, up to a few 1e-5 from the optimum on these
        // flat-bottomed problems (the active set agrees with projected gradient to 1e-12).
        assert!(worst < 1e-4, "active set vs Clarabel: {worst:e}");
        assert!(saturated > 100, "the bounds were exercised ({saturated})");
        let (w, c) = (warm.stats(), cold.stats());
        assert_eq!(c.active_set, 0);
        assert_eq!(c.clarabel, 1200);
        assert_eq!(w.active_set + w.clarabel, 1200);
        assert!(w.active_set >= 1150, "{w:?}");
        assert_eq!((warm.failures, cold.failures), (0, 0));
    }

    #[test]
    fn bad_parameters_are_refused() {
        let bad = MpcParams {
            u_max: 0.0,
            ..MpcParams::default()
        };
        assert!(matches!(
            Mpc::new(1, bad, hold_at(Vec3::zeros())),
            Err(MpcError::BadParam("u_max"))
        ));
    }
}
