//! Patterns and show files.

use std::path::{Path, PathBuf};

use numpy::PyArray2;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::{ShowError, points_array};

/// The points of a pattern (`spec`: the show format's pattern table as JSON, as
/// `json.dumps({"kind": "circle", "radius": 5.0})` gives) for `drones` drones, `(n, 3)` in
/// metres; files a pattern names (logos, SVGs, point lists) are read from `base_dir`.
#[pyfunction]
#[pyo3(signature = (spec, drones, base_dir = None))]
pub fn pattern<'py>(
    py: Python<'py>,
    spec: &str,
    drones: usize,
    base_dir: Option<PathBuf>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    use pyo3::exceptions::PyValueError;
    if drones == 0 || drones > aeroswarm_types::limits::MAX_DRONES {
        return Err(PyValueError::new_err(format!(
            "drones must be within 1..={} (MAX_DRONES), got {drones}",
            aeroswarm_types::limits::MAX_DRONES
        )));
    }
    let node: aeroswarm_patterns::spec::PatternNode = serde_json::from_str(spec).map_err(|e| {
        PyValueError::new_err(format!("pattern: {e} (at {}:{})", e.line(), e.column()))
    })?;
    let assets = aeroswarm_show::FileAssets::new(base_dir.unwrap_or_else(|| PathBuf::from(".")));
    let points = py
        .detach(|| aeroswarm_patterns::generate::build(&node, drones, &assets))
        .map_err(|e| PyValueError::new_err(format!("pattern: {e}")))?;
    points_array(py, &points)
}

/// A checked show file: its name, fleet, start and formations (each placed in the world).
#[pyclass(module = "aeroswarm._aeroswarm", frozen)]
pub struct Show {
    pub(crate) path: PathBuf,
    pub(crate) loaded: aeroswarm_show::Loaded,
}

#[pymethods]
impl Show {
    /// The show's title.
    #[getter]
    fn name(&self) -> String {
        self.loaded.show.name.clone()
    }

    /// Fleet size.
    #[getter]
    fn drones(&self) -> usize {
        self.loaded.show.drones
    }

    /// Where each drone starts, `(n, 3)` (m, ENU).
    #[getter]
    fn start<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        points_array(py, &self.loaded.show.start)
    }

    /// The formations in order: `name`, `points` `(n, 3)` (the pattern's first `flying`, then
    /// parking slots), `flying`, `hold_s`, `transition_s` (`None` for auto), `arrive_at_s`.
    #[getter]
    fn formations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for f in &self.loaded.show.formations {
            let d = PyDict::new(py);
            d.set_item("name", &f.name)?;
            d.set_item("points", points_array(py, &f.points)?)?;
            d.set_item("flying", f.flying)?;
            d.set_item("hold_s", f.hold_s)?;
            d.set_item(
                "transition_s",
                match f.transition {
                    aeroswarm_show::Duration::Secs(v) => Some(v),
                    aeroswarm_show::Duration::Auto => None,
                },
            )?;
            d.set_item("arrive_at_s", f.arrive_at_s)?;
            list.append(d)?;
        }
        Ok(list)
    }

    /// The warnings the checks raised (as the CLI prints them).
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.loaded.warnings.iter().map(|d| d.to_string()).collect()
    }

    /// The file it was read from.
    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }

    fn __repr__(&self) -> String {
        format!(
            "Show({:?}, {} drones, {} formations)",
            self.loaded.show.name,
            self.loaded.show.drones,
            self.loaded.show.formations.len()
        )
    }
}

/// Reads and checks a show file (TOML, or JSON by its extension). Raises `ShowError` with
/// every problem's place (`diagnostics`), or `OSError` when it cannot be read.
#[pyfunction]
pub fn load_show(py: Python<'_>, path: PathBuf) -> PyResult<Show> {
    let loaded = py.detach(|| aeroswarm_show::load(&path));
    match loaded {
        Ok(loaded) => Ok(Show { path, loaded }),
        Err(e) => Err(show_error(py, &path, e)),
    }
}

/// A show's load error as Python's: `OSError` for IO, `ShowError` with `diagnostics` else.
pub(crate) fn show_error(py: Python<'_>, path: &Path, e: aeroswarm_show::ShowError) -> PyErr {
    match e {
        aeroswarm_show::ShowError::Io { source, .. } => pyo3::exceptions::PyOSError::new_err(
            format!("cannot read show file `{}`: {source}", path.display()),
        ),
        aeroswarm_show::ShowError::Invalid(diags) => {
            let message = diags
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join("\n");
            let err = ShowError::new_err(message);
            let list = diagnostics(py, &diags);
            if let Ok(list) = list {
                let _ = err.value(py).setattr("diagnostics", list);
            }
            err
        }
    }
}

fn diagnostics<'py>(
    py: Python<'py>,
    diags: &[aeroswarm_show::Diagnostic],
) -> PyResult<Bound<'py, PyList>> {
    let list = PyList::empty(py);
    for d in diags {
        let item = PyDict::new(py);
        item.set_item("severity", format!("{:?}", d.severity).to_lowercase())?;
        item.set_item("file", d.file.display().to_string())?;
        item.set_item("line", d.position.map(|p| p.0))?;
        item.set_item("column", d.position.map(|p| p.1))?;
        item.set_item("key", d.key.clone())?;
        item.set_item("message", &d.message)?;
        item.set_item("help", d.help.clone())?;
        list.append(item)?;
    }
    Ok(list)
}
