//! The distributed filter each robot runs alone: its own 6-state estimate, predicted from its
//! odometry, corrected by its own absolute fixes (a plain EKF update) and by its relative
//! measurements of neighbours, using the neighbour's latest broadcast estimate.
//!
//! The neighbour's estimate and this robot's are correlated in ways neither knows (they have
//! fused each other's information before), so a plain update would double count and grow
//! overconfident. Relative updates therefore use covariance intersection (Julier and Uhlmann,
//! 1997; for cooperative localization, Carrillo-Arce et al., 2013): the measurement, with the
//! neighbour's uncertainty folded into its noise (`R + H_b P_b H_bᵀ`), is turned into
//! information about this robot and fused with the prior as
//! `P⁻¹ = ω P⁻¹_prior + (1 − ω) Hₐᵀ R'⁻¹ Hₐ`, `ω` minimising `tr P` (golden-section search). CI is
//! consistent for any unknown correlation; the price is some conservatism, measured against
//! the centralised filter in the tests.

use nalgebra::Matrix2;

use super::model::{
    Cov, Measurement, ProcessNoise, State, innovation, observe, predict, process_cov, wrap,
};

/// One robot's filter.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalFilter {
    /// Estimate.
    pub x: State,
    /// Covariance.
    pub p: Cov,
    noise: ProcessNoise,
    /// Gate (squared Mahalanobis distance).
    pub gate: f64,
    /// Measurements the gate rejected.
    pub rejected: usize,
}

impl LocalFilter {
    /// A filter starting at `x` with covariance `p`.
    pub fn new(x: State, p: Cov, noise: ProcessNoise, gate: f64) -> LocalFilter {
        LocalFilter {
            x,
            p,
            noise,
            gate,
            rejected: 0,
        }
    }

    /// Predicts from odometry.
    pub fn predict(&mut self, v: f64, w: f64, dt: f64) {
        let (next, f, g) = predict(&self.x, v, w, dt);
        self.x = next;
        self.p = f * self.p * f.transpose() + process_cov(&g, &self.noise, dt);
    }

    /// Fuses a measurement; `neighbour` is the target's broadcast `(estimate, covariance)` for
    /// relative measurements (`None` for a fix). Returns whether the gate accepted it.
    pub fn update(
        &mut self,
        meas: &Measurement,
        r: &Matrix2<f64>,
        neighbour: Option<&(State, Cov)>,
    ) -> bool {
        let (h, ha, hb) = observe(meas, &self.x, neighbour.map(|n| &n.0));
        let nu = innovation(meas, &h);
        let r_eff = match neighbour {
            Some((_, pb)) => r + hb * pb * hb.transpose(),
            None => *r,
        };
        let s = ha * self.p * ha.transpose() + r_eff;
        let Some(s_inv) = s.try_inverse() else {
            self.rejected += 1;
            return false;
        };
        // A measurement, noise or neighbour that is not finite (a bad message on a network) is
        // refused even with the gate open.
        let finite = nu.iter().chain(s.iter()).all(|v| v.is_finite());
        let d2 = (nu.transpose() * s_inv * nu)[0];
        if !finite || d2.is_nan() || d2 > self.gate {
            self.rejected += 1;
            return false;
        }
        match neighbour {
            None => {
                // Independent information: the ordinary EKF update, in Joseph form.
                let k = self.p * ha.transpose() * s_inv;
                self.x += k * nu;
                let ikh = Cov::identity() - k * ha;
                self.p = ikh * self.p * ikh.transpose() + k * r * k.transpose();
            }
            Some(_) => {
                let Some(r_inv) = r_eff.try_inverse() else {
                    self.rejected += 1;
                    return false;
                };
                let Some(p_inv) = self.p.try_inverse() else {
                    self.rejected += 1;
                    return false;
                };
                let info = ha.transpose() * r_inv * ha;
                // Linearised about the prior: the measurement says Hₐ x ≈ Hₐ x̂ + ν.
                let fuse = |w: f64| -> Option<(Cov, State)> {
                    let pn = (p_inv * w + info * (1.0 - w)).try_inverse()?;
                    let dx = pn * (ha.transpose() * r_inv * nu) * (1.0 - w);
                    Some((pn, dx))
                };
                let trace = |w: f64| fuse(w).map_or(f64::INFINITY, |(pn, _)| pn.trace());
                let w = golden(trace, 1e-3, 1.0);
                let Some((pn, dx)) = fuse(w) else {
                    self.rejected += 1;
                    return false;
                };
                self.x += dx;
                self.p = (pn + pn.transpose()) * 0.5;
            }
        }
        self.x[2] = wrap(self.x[2]);
        true
    }
}

/// The minimiser of a unimodal `f` on `[a, b]` by golden-section search (40 steps: 1e-8 of
/// the interval).
fn golden(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let mut c = b - g * (b - a);
    let mut d = a + g * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..40 {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = f(d);
        }
    }
    (a + b) / 2.0
}
