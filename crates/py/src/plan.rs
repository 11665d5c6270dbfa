//! Plans and their certificate.

use std::path::PathBuf;

use numpy::{PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;
use rayon::prelude::*;

use crate::{PlanError, json_value, points_array};

/// A planned show: every drone's trajectory (piecewise polynomials, sampled at any time),
/// the envelope it keeps and its continuous-time certificate.
#[pyclass(module = "aeroswarm._aeroswarm", frozen)]
pub struct Plan {
    plan: aeroswarm_plan::Plan,
    envelope: aeroswarm_plan::Envelope,
    certificate: aeroswarm_plan::Certificate,
    /// What `plan.json` says, with the light tracks, when planned from a show here.
    planned: Option<(
        aeroswarm_mission::PlanSummary,
        Option<aeroswarm_mission::lights::Lights>,
    )>,
}

/// A time that is a number (±∞ clamp to the plan's ends; NaN is no time).
fn time(t: f64) -> PyResult<()> {
    if t.is_nan() {
        return Err(pyo3::exceptions::PyValueError::new_err("a time is NaN"));
    }
    Ok(())
}

fn plan_error(e: impl std::fmt::Display) -> PyErr {
    PlanError::new_err(e.to_string())
}

/// Plans and certifies the show file at `path`, as `aeroswarm plan` does (warnings are in
/// `Plan.summary`). Raises `ShowError` for a file that does not check, `PlanError` when the
/// planner refuses it.
#[pyfunction]
pub fn plan_show(py: Python<'_>, path: PathBuf) -> PyResult<Plan> {
    let loaded = py
        .detach(|| aeroswarm_show::load(&path))
        .map_err(|e| crate::show::show_error(py, &path, e))?;
    let planned = py
        .detach(|| aeroswarm_mission::plan_show(&loaded, &path, 10.0, &mut |_, _, _| {}))
        .map_err(plan_error)?;
    Ok(Plan {
        plan: planned.plan,
        envelope: planned.envelope,
        certificate: planned.certificate,
        planned: Some((planned.summary, planned.lights)),
    })
}

/// Opens a plan folder (`aeroswarm plan --out DIR`) and certifies its trajectories again from
/// `trajectories.json` alone; raises `PlanError` when the folder does not verify (its
/// certificate not bound to its trajectories, limits that disagree).
#[pyfunction]
pub fn open_plan(py: Python<'_>, dir: PathBuf) -> PyResult<Plan> {
    let r = py
        .detach(|| aeroswarm_mission::PlanFolder::new(&dir).verify())
        .map_err(plan_error)?;
    Ok(Plan {
        plan: r.plan,
        envelope: r.envelope,
        certificate: r.certificate,
        planned: None,
    })
}

#[pymethods]
impl Plan {
    /// Fleet size.
    #[getter]
    fn drones(&self) -> usize {
        self.plan.segments.len()
    }

    /// End of the show (s).
    #[getter]
    fn duration_s(&self) -> f64 {
        self.plan.duration_s
    }

    /// Every drone's position at `t` (s), `(n, 3)` (m, ENU).
    fn sample<'py>(&self, py: Python<'py>, t: f64) -> PyResult<Bound<'py, PyArray2<f64>>> {
        time(t)?;
        let p: Vec<_> = (0..self.drones())
            .map(|d| self.plan.sample(d, t).position)
            .collect();
        points_array(py, &p)
    }

    /// Every drone's position, velocity and acceleration at `t`: three `(n, 3)` arrays.
    #[allow(clippy::type_complexity)]
    fn state<'py>(
        &self,
        py: Python<'py>,
        t: f64,
    ) -> PyResult<(
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray2<f64>>,
    )> {
        time(t)?;
        let s: Vec<_> = (0..self.drones()).map(|d| self.plan.sample(d, t)).collect();
        let pick = |f: fn(&aeroswarm_plan::Sample) -> aeroswarm_types::Vec3| {
            s.iter().map(f).collect::<Vec<_>>()
        };
        Ok((
            points_array(py, &pick(|s| s.position))?,
            points_array(py, &pick(|s| s.velocity))?,
            points_array(py, &pick(|s| s.acceleration))?,
        ))
    }

    /// Positions at each of `times` (s): `(len(times), n, 3)`, sampled in parallel.
    fn positions<'py>(
        &self,
        py: Python<'py>,
        times: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let times = times.as_array().to_vec();
        let n = self.drones();
        for &t in &times {
            time(t)?;
        }
        if times.len() as f64 * n as f64 * 24.0 > 2e9 {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "{} times × {n} drones would take more than 2e9 bytes: sample fewer times",
                times.len()
            )));
        }
        let flat: Vec<f64> = py.detach(|| {
            times
                .par_iter()
                .flat_map_iter(|&t| {
                    (0..n).flat_map(move |d| {
                        let p = self.plan.sample(d, t).position;
                        [p.x, p.y, p.z]
                    })
                })
                .collect()
        });
        numpy::PyArray1::from_vec(py, flat).reshape([times.len(), n, 3])
    }

    /// Each drone's heading at `t` (rad, ENU, unwrapped), or `None` without headings.
    fn yaw<'py>(
        &self,
        py: Python<'py>,
        t: f64,
    ) -> PyResult<Option<Bound<'py, numpy::PyArray1<f64>>>> {
        time(t)?;
        Ok((!self.plan.yaw.is_empty()).then(|| {
            let y: Vec<f64> = self
                .plan
                .yaw
                .iter()
                .map(|tr| aeroswarm_plan::yaw::sample(tr, t).0)
                .collect();
            numpy::PyArray1::from_vec(py, y)
        }))
    }

    /// The certificate (as `certificate.json` holds it): `certified`, `min_separation_m`,
    /// `closest_pair`, `closest_time_s`, `violations`, …
    #[getter]
    fn certificate<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = serde_json::to_string(&self.certificate).map_err(plan_error)?;
        json_value(py, &text)
    }

    /// Certifies the trajectories again over continuous time (the same answer as
    /// `certificate`, measured now).
    fn certify<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let c = py.detach(|| aeroswarm_plan::certify(&self.plan, &self.envelope));
        let text = serde_json::to_string(&c).map_err(plan_error)?;
        json_value(py, &text)
    }

    /// The limits the plan keeps (as `trajectories.json` records them).
    #[getter]
    fn envelope<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = serde_json::to_string(&self.envelope.certified_part()).map_err(plan_error)?;
        json_value(py, &text)
    }

    /// `plan.json` (phases, durations, repairs, peaks) when planned from a show here.
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        match &self.planned {
            Some((s, _)) => {
                let text = serde_json::to_string(s).map_err(plan_error)?;
                json_value(py, &text).map(Some)
            }
            None => Ok(None),
        }
    }

    /// Writes the plan folder (`trajectories.csv` at `rate_hz`, `trajectories.json`,
    /// `plan.json`, `lights.json`, `certificate.json` last), as `aeroswarm plan --out` does;
    /// only for a plan made by `plan_show`.
    #[pyo3(signature = (dir, rate_hz = 10.0))]
    fn write(&self, py: Python<'_>, dir: PathBuf, rate_hz: f64) -> PyResult<()> {
        if dir.as_os_str().is_empty() {
            return Err(pyo3::exceptions::PyValueError::new_err(
                "write needs a folder to write the plan into, got an empty path",
            ));
        }
        let Some((summary, lights)) = &self.planned else {
            return Err(PlanError::new_err(
                "only a plan made by plan_show has a plan.json to write; copy the folder instead",
            ));
        };
        if !(rate_hz > 0.0 && rate_hz <= aeroswarm_types::limits::MAX_RATE_HZ) {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "rate_hz must be within (0, {}], got {rate_hz}",
                aeroswarm_types::limits::MAX_RATE_HZ
            )));
        }
        let mut summary = summary.clone();
        summary.rate_hz = rate_hz;
        summary.samples_per_drone = self.plan.sample_times(rate_hz).len();
        py.detach(|| {
            aeroswarm_mission::PlanFolder::new(&dir).write_plan_and_lights(
                &self.plan,
                &self.envelope,
                &self.certificate,
                &summary,
                rate_hz,
                lights.as_ref(),
            )
        })
        .map_err(plan_error)?;
        Ok(())
    }

    /// Flies the plan in the simulator, as `aeroswarm sim DIR` does: `dynamics` `"quadrotor"`,
    /// `"point-mass"` or `"ideal"`; `controller` `"track"`, `"pid"` or `"mpc"`; the safety
    /// filter on unless `safety=False`; every random draw from `seed`; states sampled at
    /// `rate_hz`. Returns `times` `(T,)`, `positions` and `velocities` `(T, n, 3)`, `metrics`
    /// (each column of `metrics.csv` as an array, 10 Hz) and `report` (`report.json`).
    #[pyo3(signature = (dynamics = "quadrotor", controller = "track", dt = 0.01, safety = true, seed = 0, rate_hz = 10.0, duration_s = None))]
    #[allow(clippy::too_many_arguments)]
    fn simulate<'py>(
        &self,
        py: Python<'py>,
        dynamics: &str,
        controller: &str,
        dt: f64,
        safety: bool,
        seed: u64,
        rate_hz: f64,
        duration_s: Option<f64>,
    ) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        use aeroswarm_sim::{ControllerKind, DynamicsKind, SimConfig};
        use pyo3::exceptions::PyValueError;
        let mut cfg = SimConfig::new(self.envelope.clone());
        cfg.dynamics = match dynamics {
            "quadrotor" => DynamicsKind::quadrotor(),
            "point-mass" => DynamicsKind::point_mass(),
            "ideal" => DynamicsKind::Ideal,
            other => {
                return Err(PyValueError::new_err(format!(
                    "dynamics must be \"quadrotor\", \"point-mass\" or \"ideal\", got {other:?}"
                )));
            }
        };
        cfg.controller = match controller {
            "track" => ControllerKind::Track(aeroswarm_control::track::TrackGains::default()),
            "pid" => ControllerKind::Pid(aeroswarm_control::pid::PidGains::default()),
            "mpc" => ControllerKind::Mpc(aeroswarm_control::mpc::MpcParams::default()),
            other => {
                return Err(PyValueError::new_err(format!(
                    "controller must be \"track\", \"pid\" or \"mpc\", got {other:?}"
                )));
            }
        };
        // The CLI's bounds (`aeroswarm sim --dt`, `--until`), and what the arrays may take.
        if !((1e-4..=0.1).contains(&dt) && rate_hz > 0.0 && rate_hz <= 1.0 / dt) {
            return Err(PyValueError::new_err(format!(
                "dt must be within [0.0001, 0.1] s and rate_hz within (0, 1/dt], got {dt} and {rate_hz}"
            )));
        }
        let max = aeroswarm_types::limits::MAX_DURATION_S;
        if let Some(u) = duration_s
            && !(u.is_finite() && u > 0.0 && u <= max)
        {
            return Err(PyValueError::new_err(format!(
                "duration_s must be a time within (0, {max}] s (MAX_DURATION_S), got {u}"
            )));
        }
        let until = duration_s.unwrap_or(self.plan.duration_s + 2.0);
        let n = self.drones() as f64;
        let (steps, rows) = (until / dt, until * rate_hz + 1.0);
        if steps * n > 1e10 || rows * n * 48.0 > 2e9 {
            return Err(PyValueError::new_err(format!(
                "a flight of {until} s at dt = {dt} s is {:.1e} drone-steps and {:.1e} bytes of \
                 states for {n} drones; at most 1e10 drone-steps and 2e9 bytes: lower the rate, \
                 shorten duration_s or raise dt",
                steps * n,
                rows * n * 48.0
            )));
        }
        if !safety {
            cfg.safety = None;
        }
        cfg.dt_s = dt;
        cfg.seed = seed;
        cfg.duration_s = duration_s;
        cfg.gapfill = true;
        cfg.states_every = ((1.0 / (rate_hz * dt)).round() as u64).max(1);
        cfg.metrics_every = ((0.1 / dt).round() as u64).max(1);
        let n = self.drones();
        let plan = self.plan.clone();
        let (times, flat, vel, rows, report) = py
            .detach(move || {
                let mut sim = aeroswarm_sim::Sim::new(plan, cfg).map_err(|e| e.to_string())?;
                let (mut times, mut flat, mut vel, mut rows) =
                    (Vec::new(), Vec::new(), Vec::new(), Vec::new());
                let report = sim.run(
                    &mut |s| {
                        times.push(s.t_s);
                        for b in s.bodies {
                            flat.extend([b.position.x, b.position.y, b.position.z]);
                            vel.extend([b.velocity.x, b.velocity.y, b.velocity.z]);
                        }
                    },
                    &mut |r| rows.push(r.csv()),
                );
                Ok::<_, String>((times, flat, vel, rows, report))
            })
            .map_err(PyValueError::new_err)?;
        let d = pyo3::types::PyDict::new(py);
        let t = times.len();
        d.set_item("times", numpy::PyArray1::from_vec(py, times))?;
        d.set_item(
            "positions",
            numpy::PyArray1::from_vec(py, flat).reshape([t, n, 3])?,
        )?;
        d.set_item(
            "velocities",
            numpy::PyArray1::from_vec(py, vel).reshape([t, n, 3])?,
        )?;
        let metrics = pyo3::types::PyDict::new(py);
        for (k, name) in aeroswarm_sim::metrics::COLUMNS.iter().enumerate() {
            let col: Vec<f64> = rows
                .iter()
                .map(|r| {
                    r.split(',')
                        .nth(k)
                        .and_then(|v| v.parse().ok())
                        .unwrap_or(f64::NAN)
                })
                .collect();
            metrics.set_item(*name, numpy::PyArray1::from_vec(py, col))?;
        }
        d.set_item("metrics", metrics)?;
        let text = serde_json::to_string(&report).map_err(plan_error)?;
        d.set_item("report", json_value(py, &text)?)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "Plan({} drones, {:.1} s, {})",
            self.drones(),
            self.plan.duration_s,
            if self.certificate.certified {
                "certified"
            } else {
                "NOT certified"
            }
        )
    }
}

/// The optimal assignment of `drones` `(n, 3)` to `slots` `(m, 3)` (m ≥ n), as the planner
/// solves it: `objective` `"sum-squares"` (CAPT's), `"sum-distance"` or `"bottleneck"`. Returns
/// each drone's slot index `(n,)` and whether the dual certificate proves it optimal.
#[pyfunction]
#[pyo3(signature = (drones, slots, objective = "sum-squares"))]
pub fn assign<'py>(
    py: Python<'py>,
    drones: numpy::PyReadonlyArray2<'py, f64>,
    slots: numpy::PyReadonlyArray2<'py, f64>,
    objective: &str,
) -> PyResult<(Bound<'py, numpy::PyArray1<i64>>, bool)> {
    use aeroswarm_plan::assign::{Assigner, Exact, Objective};
    use pyo3::exceptions::PyValueError;
    let objective = match objective {
        "sum-squares" => Objective::SumSquared,
        "sum-distance" => Objective::SumDistance,
        "bottleneck" => Objective::Bottleneck,
        other => {
            return Err(PyValueError::new_err(format!(
                "objective must be \"sum-squares\", \"sum-distance\" or \"bottleneck\", got {other:?}"
            )));
        }
    };
    let points = |a: &numpy::PyReadonlyArray2<'py, f64>,
                  what: &str|
     -> PyResult<Vec<aeroswarm_types::Vec3>> {
        let v = a.as_array();
        if v.ncols() != 3 || v.nrows() > aeroswarm_types::limits::MAX_DRONES {
            return Err(PyValueError::new_err(format!(
                "{what} must be (n, 3) with n ≤ {}",
                aeroswarm_types::limits::MAX_DRONES
            )));
        }
        let p: Vec<_> = v
            .outer_iter()
            .map(|r| aeroswarm_types::Vec3::new(r[0], r[1], r[2]))
            .collect();
        let max = aeroswarm_types::limits::MAX_COORDINATE_M;
        if p.iter()
            .any(|q| !q.iter().all(|x| x.is_finite() && x.abs() <= max))
        {
            return Err(PyValueError::new_err(format!(
                "{what} has a number that is not finite or beyond ±{max} m (MAX_COORDINATE_M)"
            )));
        }
        Ok(p)
    };
    let (d, s) = (points(&drones, "drones")?, points(&slots, "slots")?);
    if s.len() < d.len() {
        return Err(PyValueError::new_err(format!(
            "{} slots for {} drones: every drone needs one",
            s.len(),
            d.len()
        )));
    }
    // The solver fills every slot: with spare slots, slots and drones swap roles.
    let a = py
        .detach(|| {
            if s.len() == d.len() {
                Exact::new(objective).assign(&d, &s)
            } else {
                Exact::new(objective).assign(&s, &d)
            }
        })
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let mut slot = vec![-1i64; d.len()];
    if s.len() == d.len() {
        for (i, v) in a.slot_of_drone.iter().enumerate() {
            slot[i] = v.map_or(-1, |v| v as i64);
        }
    } else {
        for (slot_index, drone) in a.slot_of_drone.iter().enumerate() {
            if let Some(j) = drone {
                slot[*j] = slot_index as i64;
            }
        }
    }
    Ok((numpy::PyArray1::from_vec(py, slot), a.certificate.optimal))
}
