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
    dense_rectangular(cost, n, n)
}

/// Exact minimum-cost assignment of every row of a dense `rows × cols` matrix (row-major,
/// `rows ≤ cols`) to a distinct column, with the duals `(col_of_row, u, v)`: `c_ij − u_i − v_j ≥
/// 0` everywhere, equality on the matching, and `v_j ≤ 0` on unmatched columns (optimal over
/// every choice of columns). `O(rows² · cols)`: a hundred robots over a thousand tasks is ten
/// million steps, not a padded thousand-square problem.
pub fn dense_rectangular(
    cost: &[f64],
    rows: usize,
    cols: usize,
) -> (Vec<usize>, Vec<f64>, Vec<f64>) {
    assert_eq!(cost.len(), rows * cols, "cost matrix must be rows × cols");
    assert!(rows <= cols, "more rows than columns");
    let (n, m) = (rows, cols);
    if n == 0 {
        return (Vec::new(), Vec::new(), vec![0.0; m]);
    }
    const NONE: usize = usize::MAX;
    let mut u = vec![0.0; n + 1]; // row potentials (1-based, 0 is a sentinel)
    let mut v = vec![0.0; m + 1]; // column potentials
    let mut row_of = vec![0usize; m + 1]; // row matched to column j (0: none)
    let mut way = vec![0usize; m + 1];
    for i in 1..=n {
        row_of[0] = i;
        let mut j0 = 0usize;
        let mut minv = vec![f64::INFINITY; m + 1];
        let mut used = vec![false; m + 1];
        loop {
            used[j0] = true;
            let i0 = row_of[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = NONE;
            for j in 1..=m {
                if !used[j] {
                    let cur = cost[(i0 - 1) * m + (j - 1)] - u[i0] - v[j];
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
            for j in 0..=m {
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
    for j in 1..=m {
        if row_of[j] != 0 {
            col_of[row_of[j] - 1] = j - 1;
        }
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

    /// Brute force over every injective choice of columns.
    fn brute_rect(cost: &[f64], rows: usize, cols: usize) -> f64 {
        fn rec(
            row: usize,
            rows: usize,
            cols: usize,
            used: &mut Vec<bool>,
            cost: &[f64],
            acc: f64,
            best: &mut f64,
        ) {
            if row == rows {
                *best = best.min(acc);
                return;
            }
            for j in 0..cols {
                if !used[j] {
                    used[j] = true;
                    rec(
                        row + 1,
                        rows,
                        cols,
                        used,
                        cost,
                        acc + cost[row * cols + j],
                        best,
                    );
                    used[j] = false;
                }
            }
        }
        let mut best = f64::INFINITY;
        rec(0, rows, cols, &mut vec![false; cols], cost, 0.0, &mut best);
        best
    }

    proptest! {
        #[test]
        fn rectangular_solver_is_optimal_with_valid_duals(rows in 1usize..5, extra in 0usize..4, seed in prop::collection::vec(-50.0..100.0f64, 40)) {
            let cols = rows + extra;
            let cost: Vec<f64> = (0..rows * cols).map(|k| seed[k % seed.len()] * ((k * 5 % 11) as f64 + 1.0)).collect();
            let (a, u, v) = dense_rectangular(&cost, rows, cols);
            let mut seen = vec![false; cols];
            for &j in &a { prop_assert!(!seen[j]); seen[j] = true; }
            let got: f64 = a.iter().enumerate().map(|(i, &j)| cost[i * cols + j]).sum();
            prop_assert!((got - brute_rect(&cost, rows, cols)).abs() < 1e-9 * (1.0 + got.abs()));
            for i in 0..rows {
                for j in 0..cols {
                    prop_assert!(cost[i * cols + j] - u[i] - v[j] >= -1e-9);
                }
            }
        }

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
