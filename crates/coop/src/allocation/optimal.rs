//! The exact optimum when each robot does at most one task: a rectangular assignment (robots ×
//! tasks, plus one "stay idle" column per robot worth 0), solved by the planner's dense
//! shortest-augmenting-path solver with duals. The optimum that greedy and CBBA are measured
//! against when bundles hold one task.

use super::{Allocation, P2, Score, Task, Travel};

/// The best one-task-per-robot allocation under `score`, and its total.
pub fn one_each(
    starts: &[P2],
    tasks: &[Task],
    score: &Score,
    travel: &dyn Travel,
) -> (Allocation, f64) {
    let (r, t) = (starts.len(), tasks.len());
    let cols = t + r;
    let mut cost = vec![0.0; r * cols];
    for (i, &s) in starts.iter().enumerate() {
        for j in 0..t {
            // Minimise the negated worth; a task not worth doing loses to idling.
            cost[i * cols + j] = -score.route(s, &[j], tasks, travel).max(0.0);
        }
    }
    let (col_of, _, _) = aeroswarm_plan::assign::dense::dense_rectangular(&cost, r, cols);
    let mut routes = vec![Vec::new(); r];
    let mut total = 0.0;
    for (i, &j) in col_of.iter().enumerate() {
        if j < t && cost[i * cols + j] < 0.0 {
            routes[i].push(j);
            total -= cost[i * cols + j];
        }
    }
    (Allocation { routes }, total)
}
