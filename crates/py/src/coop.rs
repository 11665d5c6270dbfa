//! Task allocation: the seed's auction, the exact one-task optimum and CBBA.

use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use aeroswarm_coop::allocation::cbba as consensus;
use aeroswarm_coop::allocation::{Euclidean, P2, Score, Task, greedy, optimal};

/// Robots `(r, 2)`, task positions `(t, 2)` and rewards `(t,)`, checked.
fn instance(
    robots: &PyReadonlyArray2<'_, f64>,
    tasks: &PyReadonlyArray2<'_, f64>,
    rewards: &PyReadonlyArray1<'_, f64>,
) -> PyResult<(Vec<P2>, Vec<Task>)> {
    use numpy::PyUntypedArrayMethods;
    let (r, t, w) = (robots.as_array(), tasks.as_array(), rewards.as_array());
    if r.ncols() != 2 || t.ncols() != 2 || w.len() != t.nrows() {
        return Err(PyValueError::new_err(format!(
            "robots must be (r, 2), tasks (t, 2) and rewards (t,); got {:?}, {:?}, {:?}",
            robots.shape(),
            tasks.shape(),
            rewards.shape()
        )));
    }
    if r.nrows() > 100_000 || t.nrows() > 100_000 {
        return Err(PyValueError::new_err(
            "at most 100,000 robots and 100,000 tasks",
        ));
    }
    if r.iter()
        .chain(t.iter())
        .chain(w.iter())
        .any(|v| !v.is_finite())
    {
        return Err(PyValueError::new_err("every number must be finite"));
    }
    let starts = r.outer_iter().map(|p| P2::new(p[0], p[1])).collect();
    let tasks = t
        .outer_iter()
        .zip(w.iter())
        .map(|(p, &reward)| Task {
            position: [p[0], p[1]],
            reward,
        })
        .collect();
    Ok((starts, tasks))
}

/// Refuses an instance whose work (`what`) would pass `max`, before it starts.
fn work(size: f64, max: f64, name: &str, what: &str) -> PyResult<()> {
    if size > max {
        return Err(PyValueError::new_err(format!(
            "{name}: {what} is {size:.0}, more than {max:.0}: split the instance"
        )));
    }
    Ok(())
}

/// The seed's market auction (reward minus distance, highest bid first): each robot's route
/// (task indices in order) and the net reward.
#[pyfunction]
#[pyo3(signature = (robots, tasks, rewards, max_rounds = None))]
pub fn auction(
    robots: PyReadonlyArray2<'_, f64>,
    tasks: PyReadonlyArray2<'_, f64>,
    rewards: PyReadonlyArray1<'_, f64>,
    max_rounds: Option<usize>,
) -> PyResult<(Vec<Vec<usize>>, f64)> {
    let (starts, tasks) = instance(&robots, &tasks, &rewards)?;
    work(
        starts.len() as f64 * tasks.len() as f64,
        1e8,
        "auction",
        "robots × tasks",
    )?;
    let r = greedy::auction(&starts, &tasks, &Euclidean, max_rounds);
    Ok((r.allocation.routes, r.net_reward))
}

/// The best allocation with at most one task per robot (reward minus distance), exact: each
/// robot's route and the total.
#[pyfunction]
pub fn allocate_optimal(
    robots: PyReadonlyArray2<'_, f64>,
    tasks: PyReadonlyArray2<'_, f64>,
    rewards: PyReadonlyArray1<'_, f64>,
) -> PyResult<(Vec<Vec<usize>>, f64)> {
    let (starts, tasks) = instance(&robots, &tasks, &rewards)?;
    // A dense robots × (tasks + robots) cost matrix.
    let (r, t) = (starts.len() as f64, tasks.len() as f64);
    work(
        r * (t + r),
        2.5e7,
        "allocate_optimal",
        "robots × (tasks + robots)",
    )?;
    let (a, total) = optimal::one_each(&starts, &tasks, &Score::NetReward, &Euclidean);
    Ok((a.routes, total))
}

/// CBBA over a communication graph of range `comm_range_m` (robots talk to those within it),
/// bundles of at most `max_bundle`, each message lost with probability `loss` (seeded); the
/// score is reward minus distance, or with `discount = (lambda, speed_mps)` each reward
/// discounted by `lambda` per second of arrival (what CBBA's guarantees for bundles need):
/// `routes`, `total`, `rounds`, `converged`, `messages`, `lost`.
#[pyfunction]
#[pyo3(signature = (robots, tasks, rewards, comm_range_m, max_bundle = 1, loss = 0.0, seed = 0, max_rounds = 1000, discount = None))]
#[allow(clippy::too_many_arguments)]
pub fn cbba<'py>(
    py: Python<'py>,
    robots: PyReadonlyArray2<'py, f64>,
    tasks: PyReadonlyArray2<'py, f64>,
    rewards: PyReadonlyArray1<'py, f64>,
    comm_range_m: f64,
    max_bundle: usize,
    loss: f64,
    seed: u64,
    max_rounds: usize,
    discount: Option<(f64, f64)>,
) -> PyResult<Bound<'py, PyDict>> {
    let (starts, tasks) = instance(&robots, &tasks, &rewards)?;
    work(
        starts.len() as f64 * tasks.len() as f64,
        1e6,
        "cbba",
        "robots × tasks",
    )?;
    if !(comm_range_m.is_finite() && comm_range_m > 0.0 && (0.0..1.0).contains(&loss))
        || max_bundle == 0
        || max_rounds == 0
        || max_rounds > 1_000_000
    {
        return Err(PyValueError::new_err(
            "comm_range_m > 0, 0 ≤ loss < 1, max_bundle ≥ 1 and 1 ≤ max_rounds ≤ 1,000,000",
        ));
    }
    let score = match discount {
        None => Score::NetReward,
        Some((lambda, speed_mps))
            if lambda > 0.0 && lambda <= 1.0 && speed_mps > 0.0 && speed_mps.is_finite() =>
        {
            Score::TimeDiscounted { lambda, speed_mps }
        }
        Some(_) => {
            return Err(PyValueError::new_err(
                "discount is (lambda, speed_mps) with 0 < lambda ≤ 1 and speed_mps > 0",
            ));
        }
    };
    let graph = consensus::disc_graph(&starts, comm_range_m);
    let config = consensus::CbbaConfig {
        max_bundle,
        loss,
        seed,
        max_rounds,
    };
    let report =
        py.detach(|| consensus::Cbba::new(&starts, &tasks, graph, score, &Euclidean, config).run());
    let d = PyDict::new(py);
    d.set_item("routes", report.allocation.routes)?;
    d.set_item("total", report.total)?;
    d.set_item("rounds", report.rounds)?;
    d.set_item("converged", report.converged)?;
    d.set_item("messages", report.messages)?;
    d.set_item("lost", report.lost)?;
    Ok(d)
}
