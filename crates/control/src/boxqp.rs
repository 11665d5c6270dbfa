//! Exact solution of a small dense box-constrained QP, `min ½ uᵀ H u + qᵀ u` subject to
//! `|u_i| ≤ m`, by the primal–dual active-set method (Hintermüller, Ito and Kunisch, SIAM J.
//! Optim. 2002), warm-started from a guess of which bounds are active.
//!
//! Written here rather than taken from a crate because it is the MPC's warm start: Clarabel
//! (an interior-point method) cannot start from the previous solution, while the receding
//! horizon makes the previous step's active set, shifted by one step, almost always right.
//! With it a 20-input solve is a few 20 × 20 Cholesky factorisations (about 2 µs) instead of
//! ten-odd interior-point iterations (about 100 µs). The method stops only at a point that
//! satisfies the KKT conditions (free components strictly inside the bounds with zero
//! gradient, bound components with multipliers of the right sign), so an answer it returns is
//! the optimum to rounding; when it does not settle within [`MAX_ITERATIONS`] (it can cycle
//! when `H` is far from an M-matrix) it says so and the caller solves the QP with Clarabel.

/// Active-set rounds tried before giving up.
pub const MAX_ITERATIONS: usize = 60;

/// Rounds that change every violated component at once.
const FULL_STEPS: usize = 8;

/// Where each component sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Bound {
    /// Strictly inside the bounds.
    #[default]
    Free,
    /// At `+m`.
    Upper,
    /// At `−m`.
    Lower,
}

/// A dense symmetric positive definite `n × n` Hessian, row-major, for repeated box QPs.
#[derive(Debug, Clone)]
pub struct BoxQp {
    n: usize,
    h: Vec<f64>,
    /// Scratch: the free block's Cholesky factor and right-hand side.
    chol: Vec<f64>,
    rhs: Vec<f64>,
    free: Vec<usize>,
}

impl BoxQp {
    /// The QP family with Hessian `h` (`h[i][j]`, symmetric positive definite).
    pub fn new(h: &[Vec<f64>]) -> Self {
        let n = h.len();
        BoxQp {
            n,
            h: h.iter().flat_map(|r| r.iter().copied()).collect(),
            chol: vec![0.0; n * n],
            rhs: vec![0.0; n],
            free: Vec::with_capacity(n),
        }
    }

    /// Solves for linear term `q` and bound `m`, starting from the active set `set` (updated
    /// in place to the optimal one) and writing the minimiser to `u`. Returns the number of
    /// active-set iterations, or `None` when it did not settle (then `u` and `set` are
    /// unspecified and the caller must solve another way).
    pub fn solve(&mut self, q: &[f64], m: f64, set: &mut [Bound], u: &mut [f64]) -> Option<usize> {
        let n = self.n;
        debug_assert!(q.len() == n && set.len() == n && u.len() == n);
        // A threshold on the multipliers and on the bounds: a component on a bound with a
        // zero multiplier (degenerate) may sit in either set.
        let scale = q.iter().fold(m, |a, &x| a.max(x.abs()));
        let tol = 1e-9 * scale;
        for it in 0..MAX_ITERATIONS {
            // Active components at their bounds, free ones from H_FF u_F = −(q_F + H_FA u_A).
            self.free.clear();
            for i in 0..n {
                match set[i] {
                    Bound::Free => self.free.push(i),
                    Bound::Upper => u[i] = m,
                    Bound::Lower => u[i] = -m,
                }
            }
            let nf = self.free.len();
            for (a, &i) in self.free.iter().enumerate() {
                let row = &self.h[i * n..(i + 1) * n];
                let mut r = -q[i];
                for j in 0..n {
                    if set[j] != Bound::Free {
                        r -= row[j] * u[j];
                    }
                }
                self.rhs[a] = r;
                for (b, &j) in self.free.iter().enumerate().take(a + 1) {
                    self.chol[a * nf + b] = row[j];
                }
            }
            if !cholesky_solve(&mut self.chol[..nf * nf], nf, &mut self.rhs[..nf]) {
                return None;
            }
            for (a, &i) in self.free.iter().enumerate() {
                u[i] = self.rhs[a];
            }
            // New sets from u − g (c = 1 in the method's complementarity function). After
            // [`FULL_STEPS`] rounds of changing every violated component at once (which can
            // cycle), only the worst one changes per round.
            let mut changes = 0;
            let mut worst: Option<(f64, usize, Bound)> = None;
            for i in 0..n {
                let row = &self.h[i * n..(i + 1) * n];
                let g = q[i] + row.iter().zip(u.iter()).map(|(a, b)| a * b).sum::<f64>();
                let (next, by) = match set[i] {
                    // Free: leaves when it crosses a bound.
                    Bound::Free if u[i] > m + tol => (Bound::Upper, u[i] - m),
                    Bound::Free if u[i] < -m - tol => (Bound::Lower, -m - u[i]),
                    // Bound: released when its multiplier has the wrong sign (the gradient
                    // points out of the box at +m when g < 0, at −m when g > 0).
                    Bound::Upper if g > tol => (Bound::Free, g),
                    Bound::Lower if g < -tol => (Bound::Free, -g),
                    s => (s, 0.0),
                };
                if next != set[i] {
                    changes += 1;
                    if it < FULL_STEPS {
                        set[i] = next;
                    } else if worst.is_none_or(|w| by > w.0) {
                        worst = Some((by, i, next));
                    }
                }
            }
            if changes == 0 {
                return Some(it + 1);
            }
            if let Some((_, i, next)) = worst {
                set[i] = next;
            }
        }
        None
    }
}

/// In-place Cholesky of the lower triangle of the `n × n` row-major `a`, then solves
/// `a x = b` into `b`. False when `a` is not positive definite.
fn cholesky_solve(a: &mut [f64], n: usize, b: &mut [f64]) -> bool {
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        a[j * n + j] = d;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = s / d;
        }
    }
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= a[i * n + k] * b[k];
        }
        b[i] = s / a[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= a[k * n + i] * b[k];
        }
        b[i] = s / a[i * n + i];
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// KKT residual of `u` for the box QP: the worst of bound violation, free gradient, and
    /// wrong-signed multipliers.
    fn kkt(h: &[Vec<f64>], q: &[f64], m: f64, u: &[f64]) -> f64 {
        let n = q.len();
        let mut worst = 0.0f64;
        for i in 0..n {
            let g = q[i] + (0..n).map(|j| h[i][j] * u[j]).sum::<f64>();
            worst = worst.max((u[i].abs() - m).max(0.0));
            let r = if (u[i] - m).abs() < 1e-9 {
                g.max(0.0)
            } else if (u[i] + m).abs() < 1e-9 {
                (-g).max(0.0)
            } else {
                g.abs()
            };
            worst = worst.max(r);
        }
        worst
    }

    fn spd(n: usize, entries: &[f64]) -> Vec<Vec<f64>> {
        // B Bᵀ + I from arbitrary entries.
        let b: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| entries[(i * n + j) % entries.len()])
                    .collect()
            })
            .collect();
        (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| {
                        (0..n).map(|k| b[i][k] * b[j][k]).sum::<f64>()
                            + if i == j { 1.0 } else { 0.0 }
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn unconstrained_and_fully_saturated_cases() {
        let h = vec![vec![2.0, 0.5], vec![0.5, 1.0]];
        let mut qp = BoxQp::new(&h);
        let (mut set, mut u) = (vec![Bound::Free; 2], vec![0.0; 2]);
        // Interior optimum: H u = −q.
        qp.solve(&[-1.0, -0.5], 10.0, &mut set, &mut u).unwrap();
        assert!((2.0 * u[0] + 0.5 * u[1] - 1.0).abs() < 1e-12);
        assert!((0.5 * u[0] + u[1] - 0.5).abs() < 1e-12);
        assert_eq!(set, vec![Bound::Free; 2]);
        // A huge pull: both at their bounds.
        qp.solve(&[-100.0, 100.0], 1.0, &mut set, &mut u).unwrap();
        assert_eq!(set, vec![Bound::Upper, Bound::Lower]);
        assert_eq!(u, vec![1.0, -1.0]);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]
        /// Whatever the start, it settles, and its answer satisfies the KKT conditions (hence is the
        /// unique optimum of the strictly convex QP).
        #[test]
        fn returned_answers_are_kkt_points(
            n in 1usize..12,
            entries in proptest::collection::vec(-2.0f64..2.0, 1..144),
            q in proptest::collection::vec(-30.0f64..30.0, 12),
            m in 0.1f64..5.0,
            start in proptest::collection::vec(0u8..3, 12),
        ) {
            let h = spd(n, &entries);
            let mut qp = BoxQp::new(&h);
            let mut set: Vec<Bound> = start[..n]
                .iter()
                .map(|s| [Bound::Free, Bound::Upper, Bound::Lower][*s as usize])
                .collect();
            let mut u = vec![0.0; n];
            let settled = qp.solve(&q[..n], m, &mut set, &mut u);
            prop_assert!(settled.is_some(), "did not settle in {} rounds", MAX_ITERATIONS);
            let r = kkt(&h, &q[..n], m, &u);
            prop_assert!(r < 1e-8 * (1.0 + q.iter().fold(0.0f64, |a, x| a.max(x.abs()))), "KKT residual {}", r);
        }
    }
}
