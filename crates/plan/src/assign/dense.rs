//! The dense exact solver: `O(n³)` time and an `n × n` matrix, for small instances and as the
//! independent oracle the sparse solver is tested against.

/// Exact minimum-cost perfect matching of a dense `n × n` cost matrix (row-major), by shortest
/// augmenting paths with potentials (the Jonker–Volgenant scheme). Returns `col_of_row`.
///
/// Hand-written because it is small and it is the independent exact oracle that the planner's
/// sparse solver is tested against.
pub fn dense_min_cost(cost: &[f64], n: usize) -> Vec<usize> {
    dense_with_duals(cost, n).0
}

/// [`dense_min_cost`] with the dual potentials `(col_of_row, u, v)`: `c_ij − u_i − v_j ≥ 0` for
/// every pair, with equality on the matching, which proves it optimal.
pub fn dense_with_duals(cost: &[f64], n: usize) -> (Vec<usize>, Vec<f64>, Vec<f64>) {
    assert_eq!(cost.len(), n * n, "cost matrix must be n × n");
    if n == 0 {
        return (Vec::new(), Vec::new(), Vec::new());
    }
    const NONE: usize = usize::MAX;
    let mut u = vec![0.0; n + 1]; // row potentials (1-based, 0 is a sentinel)
    let mut v = vec![0.0; n + 1]; // column potentials
    let mut row_of = vec![0usize; n + 1]; // row matched to column j (0: none)
    let mut way = vec![0usize; n + 1];
    for i in 1..=n {
        row_of[0] = i;
        let mut j0 = 0usize;
        let mut minv = vec![f64::INFINITY; n + 1];
        let mut used = vec![false; n + 1];
        loop {
            used[j0] = true;
            let i0 = row_of[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = NONE;
            for j in 1..=n {
                if !used[j] {
                    let cur = cost[(i0 - 1) * n + (j - 1)] - u[i0] - v[j];
                    if cur < minv[j] {
                        minv[j] = cur;
                        way[j] = j0;
                    }
                    if minv[j] < delta {
                        delta = minv[j];
                        j1 = j;
                    }
                }
            }
            for j in 0..=n {
                if used[j] {
                    u[row_of[j]] += delta;
                    v[j] -= delta;
                } else {
                    minv[j] -= delta;
                }
            }
            j0 = j1;
            if row_of[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            row_of[j0] = row_of[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    let mut col_of = vec![0usize; n];
    for j in 1..=n {
        col_of[row_of[j] - 1] = j - 1;
    }
    (col_of, u[1..].to_vec(), v[1..].to_vec())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn brute(cost: &[f64], n: usize) -> f64 {
        fn rec(row: usize, n: usize, used: &mut Vec<bool>, cost: &[f64], acc: f64, best: &mut f64) {
            if row == n {
                *best = best.min(acc);
                return;
            }
            for j in 0..n {
                if !used[j] {
                    used[j] = true;
                    rec(row + 1, n, used, cost, acc + cost[row * n + j], best);
                    used[j] = false;
                }
            }
        }
        let mut best = f64::INFINITY;
        rec(0, n, &mut vec![false; n], cost, 0.0, &mut best);
        best
    }

    proptest! {
        #[test]
        fn dense_solver_is_optimal_against_brute_force(n in 1usize..8, seed in prop::collection::vec(0.0..100.0f64, 64)) {
            let cost: Vec<f64> = (0..n * n).map(|k| seed[k % seed.len()] * ((k * 7 % 13) as f64 + 1.0)).collect();
            let a = dense_min_cost(&cost, n);
            let mut seen = vec![false; n];
            for &j in &a { prop_assert!(!seen[j]); seen[j] = true; }
            let got: f64 = a.iter().enumerate().map(|(i, &j)| cost[i * n + j]).sum();
            prop_assert!((got - brute(&cost, n)).abs() < 1e-9 * (1.0 + got));
        }
    }
}
