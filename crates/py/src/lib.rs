//! Python bindings of aeroswarm (`import aeroswarm`): the pieces a swarm researcher scripts —
//! formation patterns as numpy arrays, show files with their checked errors, plans with their
//! continuous-time certificate, a vectorised swarm simulator to learn on, and the coordination
//! algorithms. Glue only: every algorithm is the workspace's own crate, called as the CLI
//! calls it; the Gymnasium and PettingZoo environments are Python (`python/aeroswarm/env.py`)
//! over [`fleets::Fleets`].

mod coop;
mod fleets;
mod plan;
mod show;

use pyo3::prelude::*;

pyo3::create_exception!(
    _aeroswarm,
    ShowError,
    pyo3::exceptions::PyValueError,
    "A show file that does not load. `diagnostics` lists every problem: file, line and column \
     (1-based, when known), the key path, the message and a hint."
);
pyo3::create_exception!(
    _aeroswarm,
    PlanError,
    pyo3::exceptions::PyValueError,
    "A show the planner refuses, or a plan folder that does not verify."
);

/// A value of a JSON text as a Python object (through the standard `json` module: the
/// library's serde types print the JSON their files use, so Python sees the same keys).
pub(crate) fn json_value<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

/// Points `[x, y, z]` (m) as an `(n, 3)` float array.
pub(crate) fn points_array<'py>(
    py: Python<'py>,
    points: &[aeroswarm_types::Vec3],
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    use numpy::PyArrayMethods;
    let flat: Vec<f64> = points.iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    numpy::PyArray1::from_vec(py, flat).reshape([points.len(), 3])
}

/// The native module `aeroswarm._aeroswarm`.
#[pymodule]
fn _aeroswarm(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("ShowError", py.get_type::<ShowError>())?;
    m.add("PlanError", py.get_type::<PlanError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(show::pattern, m)?)?;
    m.add_function(wrap_pyfunction!(show::load_show, m)?)?;
    m.add_class::<show::Show>()?;
    m.add_function(wrap_pyfunction!(plan::plan_show, m)?)?;
    m.add_function(wrap_pyfunction!(plan::open_plan, m)?)?;
    m.add_function(wrap_pyfunction!(plan::assign, m)?)?;
    m.add_class::<plan::Plan>()?;
    m.add_class::<fleets::Fleets>()?;
    m.add_function(wrap_pyfunction!(coop::auction, m)?)?;
    m.add_function(wrap_pyfunction!(coop::allocate_optimal, m)?)?;
    m.add_function(wrap_pyfunction!(coop::cbba, m)?)?;
    Ok(())
}
