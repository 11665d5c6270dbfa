//! The centralised EKF: one joint state of every robot (`6N`) and the full covariance, so
//! relative measurements correlate robots exactly. The reference the distributed filter is
//! measured against (and what a base station with every message would run).
//!
//! Prediction is block-wise (`F` is block-diagonal: `O(N²)` per step); an update touches the
//! two robots' columns of `P` (`O(N²)` per measurement) in the symmetric form
//! `P − K S Kᵀ`.

use nalgebra::{DMatrix, DVector, Matrix2};

use super::model::{
    Cov, Measurement, ProcessNoise, State, innovation, observe, predict, process_cov, target, wrap,
};

/// The joint filter.
#[derive(Debug, Clone)]
pub struct CentralEkf {
    x: DVector<f64>,
    p: DMatrix<f64>,
    n: usize,
    noise: ProcessNoise,
    /// Gate (squared Mahalanobis distance) above which a measurement is rejected.
    pub gate: f64,
    /// Measurements rejected by the gate.
    pub rejected: usize,
}

impl CentralEkf {
    /// Starts from each robot's estimate and covariance.
    pub fn new(init: &[(State, Cov)], noise: ProcessNoise, gate: f64) -> CentralEkf {
        let n = init.len();
        let mut x = DVector::zeros(6 * n);
        let mut p = DMatrix::zeros(6 * n, 6 * n);
        for (i, (s, c)) in init.iter().enumerate() {
            x.rows_mut(6 * i, 6).copy_from(s);
            p.view_mut((6 * i, 6 * i), (6, 6)).copy_from(c);
        }
        CentralEkf {
            x,
            p,
            n,
            noise,
            gate,
            rejected: 0,
        }
    }

    /// Robot `i`'s estimate.
    pub fn state(&self, i: usize) -> State {
        State::from_iterator(self.x.rows(6 * i, 6).iter().copied())
    }

    /// Robot `i`'s marginal covariance.
    pub fn cov(&self, i: usize) -> Cov {
        Cov::from_iterator(self.p.view((6 * i, 6 * i), (6, 6)).iter().copied())
    }

    /// Predicts every robot from its odometry `(v, w)` over `dt`.
    pub fn predict(&mut self, odom: &[(f64, f64)], dt: f64) {
        let m = 6 * self.n;
        // Rounding leaves the in-place updates a hair off symmetric: restore it once per step.
        for i in 0..m {
            for j in i + 1..m {
                let v = 0.5 * (self.p[(i, j)] + self.p[(j, i)]);
                self.p[(i, j)] = v;
                self.p[(j, i)] = v;
            }
        }
        for (i, &(v, w)) in odom.iter().enumerate() {
            let (next, f, g) = predict(&self.state(i), v, w, dt);
            self.x.rows_mut(6 * i, 6).copy_from(&next);
            // Rows then columns of block i: P ← F P Fᵀ for a block-diagonal F.
            let rows = f * self.p.view((6 * i, 0), (6, m));
            self.p.view_mut((6 * i, 0), (6, m)).copy_from(&rows);
            let cols = self.p.view((0, 6 * i), (m, 6)) * f.transpose();
            self.p.view_mut((0, 6 * i), (m, 6)).copy_from(&cols);
            let q = process_cov(&g, &self.noise, dt);
            let mut blk = self.p.view_mut((6 * i, 6 * i), (6, 6));
            blk += q;
        }
    }

    /// Fuses robot `observer`'s measurement with noise covariance `r`. Returns whether the
    /// gate accepted it.
    ///
    /// An iterated EKF update (three Gauss–Newton steps on the two robots involved): range and
    /// bearing are nonlinear enough at the first metres of error that a single linearisation
    /// makes the filter overconfident; iterating costs only `O(N)` per step, the covariance
    /// update (`O(N²)`) is done once, at the last linearisation.
    pub fn update(&mut self, observer: usize, meas: &Measurement, r: &Matrix2<f64>) -> bool {
        let m = 6 * self.n;
        let tgt = target(meas);
        let x0 = self.x.clone();
        let state_of =
            |x: &DVector<f64>, i: usize| State::from_iterator(x.rows(6 * i, 6).iter().copied());
        let mut xi = x0.clone();
        let mut last = None;
        for iter in 0..3 {
            let a = state_of(&xi, observer);
            let b = tgt.map(|t| state_of(&xi, t));
            let (h, ha, hb) = observe(meas, &a, b.as_ref());
            // P Hᵀ from the observer's and target's columns.
            let mut pht = DMatrix::<f64>::zeros(m, 2);
            pht += self.p.view((0, 6 * observer), (m, 6)) * ha.transpose();
            if let Some(t) = tgt {
                pht += self.p.view((0, 6 * t), (m, 6)) * hb.transpose();
            }
            let mut s = ha * pht.view((6 * observer, 0), (6, 2)) + r;
            if let Some(t) = tgt {
                s += hb * pht.view((6 * t, 0), (6, 2));
            }
            let Some(s_inv) = s.try_inverse() else {
                self.rejected += 1;
                return false;
            };
            // z − h(xᵢ) − H (x₀ − xᵢ), only the two robots' blocks of x₀ − xᵢ matter.
            let mut nu = innovation(meas, &h);
            let da = state_of(&x0, observer) - a;
            nu -= ha * da;
            if let (Some(t), Some(b)) = (tgt, b) {
                nu -= hb * (state_of(&x0, t) - b);
            }
            if iter == 0 {
                let d2 = (nu.transpose() * s_inv * nu)[0];
                // A NaN distance is outside the gate too.
                if d2.is_nan() || d2 > self.gate {
                    self.rejected += 1;
                    return false;
                }
            }
            let k = &pht * s_inv;
            xi = &x0 + &k * DVector::from_column_slice(nu.as_slice());
            last = Some((k, s));
        }
        let Some((k, s)) = last else { return false };
        self.x = xi;
        for i in 0..self.n {
            self.x[6 * i + 2] = wrap(self.x[6 * i + 2]);
        }
        // P − K S Kᵀ = P − K (P Hᵀ)ᵀ, in place (no 6N × 6N temporaries); `predict`
        // re-symmetrises once per step.
        let pht = &k * s;
        self.p.gemm(-1.0, &k, &pht.transpose(), 1.0);
        true
    }
}
