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
/// every choice of columns). Costs must be finite. `O(rows² · cols)`: a hundred robots over a thousand tasks is ten
/// million steps, not a padded thousand-square problem.
pub fn dense_rectangular(
    cost: &[f64],
    rows: usize,
    cols: usize,
) -> (Vec<usize>, Vec<f64>, Vec<f64>) {
    assert_eq!(cost.len(), rows * cols, "cost matrix must be rows × cols");
    assert!(rows <= cols, "more rows than columns");
    assert!(cost.iter().all(|c| c.is_finite()), "costs must be finite");
    let (n, m) = (rows, cols);
    if n == 0 {
        return (Vec::new(), Vec::new(), vec![0.0; m]);
    }
    const NONE: usize = usize::MAX;
    let mut u = vec![0.0; n];
    let mut v = vec![0.0; m];
    let mut col_of = vec![NONE; n];
    let mut row_of = vec![NONE; m];
    // Row reduction and a greedy start: each row's potential is its smallest cost (so every
    // reduced cost is ≥ 0 with v = 0), and a row whose cheapest column is still free takes it
    // at reduced cost 0. Only the rows left over need an augmenting path.
    for i in 0..n {
        let row = &cost[i * m..(i + 1) * m];
        let (mut best, mut arg) = (f64::INFINITY, NONE);
        for (j, &c) in row.iter().enumerate() {
            if c < best {
                best = c;
                arg = j;
            }
        }
        u[i] = best;
        if row_of[arg] == NONE {
            row_of[arg] = i;
            col_of[i] = arg;
        }
    }
    // Shortest augmenting paths (Dijkstra on reduced costs) for the other rows, in the form
    // of Crouse (IEEE TAES 2016, the scheme of scipy's solver): each step scans only the
    // columns not yet reached, ties go to a free column (ends the path sooner), and the
    // potentials are updated once per path, only where the search went.
    let mut shortest = vec![f64::INFINITY; m];
    let mut path = vec![NONE; m];
    let mut remaining: Vec<usize> = Vec::with_capacity(m);
    let mut scanned_rows: Vec<usize> = Vec::with_capacity(n);
    let mut scanned_cols: Vec<usize> = Vec::with_capacity(m);
    for start in 0..n {
        if col_of[start] != NONE {
            continue;
        }
        remaining.clear();
        remaining.extend(0..m);
        shortest.iter_mut().for_each(|x| *x = f64::INFINITY);
        scanned_rows.clear();
        scanned_cols.clear();
        let (mut i, mut min_val, mut sink) = (start, 0.0f64, NONE);
        while sink == NONE {
            scanned_rows.push(i);
            let row = &cost[i * m..(i + 1) * m];
            let base = min_val - u[i];
            let (mut lowest, mut at) = (f64::INFINITY, NONE);
            for (k, &j) in remaining.iter().enumerate() {
                let r = base + row[j] - v[j];
                if r < shortest[j] {
                    path[j] = i;
                    shortest[j] = r;
                }
                if shortest[j] < lowest || (shortest[j] == lowest && row_of[j] == NONE) {
                    lowest = shortest[j];
                    at = k;
                }
            }
            min_val = lowest;
            let j = remaining.swap_remove(at);
            scanned_cols.push(j);
            if row_of[j] == NONE {
                sink = j;
            } else {
                i = row_of[j];
            }
        }
        u[start] += min_val;
        for &r in &scanned_rows[1..] {
            u[r] += min_val - shortest[col_of[r]];
        }
        for &j in &scanned_cols {
            v[j] -= min_val - shortest[j];
        }
        let mut j = sink;
        loop {
            let r = path[j];
            row_of[j] = r;
            let prev = std::mem::replace(&mut col_of[r], j);
            if r == start {
                break;
            }
            j = prev;
        }
    }
    (col_of, u, v)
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
