//! Many fleets stepped in one call: the simulator's own dynamics (point mass or quadrotor,
//! [`aeroswarm_sim::dynamics`]) under set-points from Python, with the observations, rewards
//! and terminations of a formation-keeping task computed here, in parallel over the fleets.
//! The Gymnasium and PettingZoo environments (`aeroswarm.env`) are thin Python over this.
//!
//! Per drone, the observation is its offset from its formation slot (3), its velocity (3) and,
//! for its `neighbours` nearest drones within `sensing` metres (nearest first, zeros where
//! fewer), their position and velocity relative to it (6 each): `6 + 6·neighbours` numbers.
//! The reward is `−|offset| − 10·[closer than the separation to any drone] − 0.01·|a|²` per
//! step (`a` the acceleration flown, m/s²): formation error, collisions and energy. A fleet
//! *collides* when any pair is closer than the separation and is *out* when a drone leaves the
//! geofence.

use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use rayon::prelude::*;

use aeroswarm_control::Reference;
use aeroswarm_sim::DynamicsKind;
use aeroswarm_sim::dynamics::{Body, Inputs, Model};
use aeroswarm_types::{Aabb, Vec3, spatial::Grid};

/// What an action means.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    /// A velocity set-point (m/s), followed with a first-order response as a flight
    /// controller in velocity mode does.
    Velocity,
    /// An acceleration command (m/s²).
    Acceleration,
}

/// The task's numbers, fixed for a run.
#[derive(Debug, Clone, Copy)]
struct Task {
    mode: Mode,
    tau_s: f64,
    max_speed: f64,
    max_accel: f64,
    separation: f64,
    sensing: f64,
    neighbours: usize,
    fence: Option<Aabb>,
}

/// What one fleet's step gives back.
struct Stepped {
    obs: Vec<f32>,
    error: f64,
    reward: Vec<f64>,
    collided: bool,
    out: bool,
    closest: f64,
}

/// `envs` fleets of `drones` drones each, stepped together.
#[pyclass(module = "aeroswarm._aeroswarm")]
pub struct Fleets {
    envs: usize,
    drones: usize,
    kind: DynamicsKind,
    model: Model,
    task: Task,
    bodies: Vec<Body>,
    slots: Vec<Vec3>,
    positions: Py<PyArray3<f64>>,
    velocities: Py<PyArray3<f64>>,
}

/// Actions as float64 or float32 arrays (observations are float32, so `-obs[..., :3]` is).
fn actions_of(a: &Bound<'_, PyAny>, want: [usize; 3]) -> PyResult<Vec<Vec3>> {
    points_of(a, want, "actions")
}

/// Points `(…, 3)` of a float64 or float32 array, copied out (the array's borrow ends here, so
/// it may be one of the fleets' own arrays).
fn points_of(a: &Bound<'_, PyAny>, want: [usize; 3], what: &str) -> PyResult<Vec<Vec3>> {
    if let Ok(a) = a.extract::<PyReadonlyArray3<'_, f64>>() {
        return shape3(&a, want, what);
    }
    match a.extract::<PyReadonlyArray3<'_, f32>>() {
        Ok(a) => {
            use numpy::PyUntypedArrayMethods;
            if a.shape() != want {
                return Err(PyValueError::new_err(format!(
                    "{what} must have shape {want:?}, got {:?}",
                    a.shape()
                )));
            }
            let v: Vec<f64> = a.as_array().iter().map(|&x| f64::from(x)).collect();
            checked(
                v.chunks(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect(),
                what,
            )
        }
        Err(_) => Err(PyValueError::new_err(format!(
            "{what} must be a float64 or float32 array of shape {want:?}"
        ))),
    }
}

fn shape3(a: &PyReadonlyArray3<'_, f64>, want: [usize; 3], what: &str) -> PyResult<Vec<Vec3>> {
    use numpy::PyUntypedArrayMethods;
    if a.shape() != want {
        return Err(PyValueError::new_err(format!(
            "{what} must have shape {want:?}, got {:?}",
            a.shape()
        )));
    }
    let v = a.as_array();
    let out: Vec<Vec3> = v
        .outer_iter()
        .flat_map(|e| {
            e.outer_iter()
                .map(|p| Vec3::new(p[0], p[1], p[2]))
                .collect::<Vec<_>>()
        })
        .collect();
    checked(out, what)
}

/// Points with finite numbers, positions (not actions) within the coordinate limit.
fn checked(out: Vec<Vec3>, what: &str) -> PyResult<Vec<Vec3>> {
    if out.iter().any(|p| !p.iter().all(|x| x.is_finite())) {
        return Err(PyValueError::new_err(format!(
            "{what} has a number that is not finite"
        )));
    }
    let max = aeroswarm_types::limits::MAX_COORDINATE_M;
    if what != "actions" && out.iter().any(|p| !p.iter().all(|x| x.abs() <= max)) {
        return Err(PyValueError::new_err(format!(
            "{what} has a coordinate beyond ±{max} m (MAX_COORDINATE_M)"
        )));
    }
    Ok(out)
}

#[pymethods]
impl Fleets {
    /// `envs` fleets of `drones`: `dynamics` `"point-mass"` or `"quadrotor"`, stepped by `dt`
    /// seconds; actions are velocity set-points (`mode="velocity"`, followed with time
    /// constant `tau_s`) or accelerations (`"acceleration"`), within `max_speed` (m/s) and
    /// `max_accel` (m/s²). `separation`, `sensing` (m) and `neighbours` shape the task;
    /// `geofence` is `((x, y, z), (x, y, z))`, the box no drone may leave.
    #[new]
    #[pyo3(signature = (envs, drones, dynamics = "point-mass", dt = 0.05, mode = "velocity",
        tau_s = 0.2, max_speed = 5.0, max_accel = 4.0, separation = 1.0, sensing = 6.0,
        neighbours = 4, geofence = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        envs: usize,
        drones: usize,
        dynamics: &str,
        dt: f64,
        mode: &str,
        tau_s: f64,
        max_speed: f64,
        max_accel: f64,
        separation: f64,
        sensing: f64,
        neighbours: usize,
        geofence: Option<([f64; 3], [f64; 3])>,
    ) -> PyResult<Self> {
        let total = envs.saturating_mul(drones);
        if envs == 0 || drones == 0 || total > 10 * aeroswarm_types::limits::MAX_DRONES {
            return Err(PyValueError::new_err(format!(
                "need 1 ≤ envs and 1 ≤ drones with envs × drones ≤ {} drones, got {envs} × {drones}",
                10 * aeroswarm_types::limits::MAX_DRONES
            )));
        }
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if ![dt, tau_s, max_speed, max_accel, separation, sensing]
            .into_iter()
            .all(positive)
            || dt > 1.0
            || neighbours > 64
        {
            return Err(PyValueError::new_err(
                "dt (≤ 1 s), tau_s, max_speed, max_accel, separation and sensing must be positive \
                 and finite, neighbours at most 64",
            ));
        }
        let kind = match dynamics {
            "point-mass" => DynamicsKind::PointMass {
                v_max: max_speed,
                a_max: max_accel,
            },
            "quadrotor" => DynamicsKind::quadrotor(),
            other => {
                return Err(PyValueError::new_err(format!(
                    "dynamics must be \"point-mass\" or \"quadrotor\", got {other:?}"
                )));
            }
        };
        let mode = match mode {
            "velocity" => Mode::Velocity,
            "acceleration" => Mode::Acceleration,
            other => {
                return Err(PyValueError::new_err(format!(
                    "mode must be \"velocity\" or \"acceleration\", got {other:?}"
                )));
            }
        };
        let fence = geofence.map(|(lo, hi)| Aabb {
            min: Vec3::from(lo),
            max: Vec3::from(hi),
        });
        if let Some(f) = &fence
            && !(f.min.iter().chain(f.max.iter()).all(|v| v.is_finite())
                && (0..3).all(|i| f.min[i] < f.max[i]))
        {
            return Err(PyValueError::new_err(
                "geofence must be ((x, y, z), (x, y, z)) of finite numbers, min below max",
            ));
        }
        Ok(Fleets {
            envs,
            drones,
            kind,
            model: Model::new(kind, dt),
            task: Task {
                mode,
                tau_s,
                max_speed,
                max_accel,
                separation,
                sensing,
                neighbours,
                fence,
            },
            bodies: vec![kind.hovering(Vec3::zeros()); total],
            slots: vec![Vec3::zeros(); total],
            positions: PyArray3::zeros(py, [envs, drones, 3], false).unbind(),
            velocities: PyArray3::zeros(py, [envs, drones, 3], false).unbind(),
        })
    }

    /// Numbers per drone in an observation.
    #[getter]
    fn obs_dim(&self) -> usize {
        6 + 6 * self.task.neighbours
    }

    /// Positions `(envs, drones, 3)` (m, ENU): the same array after every step, updated in
    /// place.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f64>> {
        self.positions.bind(py).clone()
    }

    /// Velocities `(envs, drones, 3)` (m/s), updated in place.
    #[getter]
    fn velocities<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f64>> {
        self.velocities.bind(py).clone()
    }

    /// Puts every fleet at `starts` (at rest) with formation slots `slots`, both
    /// `(envs, drones, 3)`; returns the observations `(envs, drones, obs_dim)` (float32).
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        starts: &Bound<'py, PyAny>,
        slots: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let shape = [self.envs, self.drones, 3];
        let (starts, slots) = (
            points_of(starts, shape, "starts")?,
            points_of(slots, shape, "slots")?,
        );
        self.writable(py)?;
        self.slots = slots;
        let kind = self.kind;
        for (b, p) in self.bodies.iter_mut().zip(&starts) {
            *b = kind.hovering(*p);
        }
        self.publish(py)?;
        self.observe_all(py)
    }

    /// Puts the fleets `envs` (indices) at `starts` (at rest) with slots `slots`, both
    /// `(len(envs), drones, 3)`, the others as they are; returns every fleet's observations.
    fn reset_envs<'py>(
        &mut self,
        py: Python<'py>,
        envs: Vec<usize>,
        starts: &Bound<'py, PyAny>,
        slots: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let (n, k) = (self.drones, envs.len());
        if let Some(&bad) = envs.iter().find(|&&e| e >= self.envs) {
            return Err(PyValueError::new_err(format!(
                "env {bad} is not one of the {} fleets",
                self.envs
            )));
        }
        let (starts, new_slots) = (
            points_of(starts, [k, n, 3], "starts")?,
            points_of(slots, [k, n, 3], "slots")?,
        );
        self.writable(py)?;
        for (i, &e) in envs.iter().enumerate() {
            for d in 0..n {
                self.bodies[e * n + d] = self.kind.hovering(starts[i * n + d]);
                self.slots[e * n + d] = new_slots[i * n + d];
            }
        }
        self.publish(py)?;
        self.observe_all(py)
    }

    /// One step of every fleet under `actions` `(envs, drones, 3)`: returns observations
    /// `(envs, drones, obs_dim)` (float32), rewards `(envs, drones)`, whether each fleet
    /// collided and whether it left the geofence `(envs,)`, each fleet's closest pair distance
    /// (m) and its mean distance from the slots (m).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> PyResult<(
        Bound<'py, PyArray3<f32>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
    )> {
        let actions = actions_of(actions, [self.envs, self.drones, 3])?;
        self.writable(py)?;
        let (n, task, model) = (self.drones, self.task, self.model);
        let slots = &self.slots;
        let stepped: Vec<Stepped> = py.detach(|| {
            self.bodies
                .par_chunks_mut(n)
                .zip(actions.par_chunks(n))
                .zip(slots.par_chunks(n))
                .map(|((b, a), s)| step_fleet(b, a, s, &task, &model))
                .collect()
        });
        self.publish(py)?;
        let (e, d) = (self.envs, self.obs_dim());
        let mut obs = Vec::with_capacity(e * n * d);
        let mut reward = Vec::with_capacity(e * n);
        let (mut collided, mut out, mut closest, mut error) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for s in stepped {
            obs.extend(s.obs);
            reward.extend(s.reward);
            collided.push(s.collided);
            out.push(s.out);
            closest.push(s.closest);
            error.push(s.error);
        }
        Ok((
            PyArray1::from_vec(py, obs).reshape([e, n, d])?,
            PyArray1::from_vec(py, reward).reshape([e, n])?,
            PyArray1::from_vec(py, collided),
            PyArray1::from_vec(py, out),
            PyArray1::from_vec(py, closest),
            PyArray1::from_vec(py, error),
        ))
    }
}

impl Fleets {
    /// Every fleet's observations, `(envs, drones, obs_dim)` float32.
    fn observe_all<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f32>>> {
        let (n, task) = (self.drones, self.task);
        let obs: Vec<f32> = py.detach(|| {
            self.bodies
                .par_chunks(n)
                .zip(self.slots.par_chunks(n))
                .flat_map_iter(|(b, s)| observe(b, s, &task).0)
                .collect()
        });
        PyArray1::from_vec(py, obs).reshape([self.envs, self.drones, self.obs_dim()])
    }

    /// Whether the arrays Python holds can still be written (not made read-only, resized or
    /// borrowed): checked before any state changes, so a refusal leaves the fleets as they were.
    fn writable(&self, py: Python<'_>) -> PyResult<()> {
        use numpy::PyUntypedArrayMethods;
        for arr in [&self.positions, &self.velocities] {
            let a = arr.bind(py);
            if a.shape() != [self.envs, self.drones, 3] || !a.is_contiguous() {
                return Err(PyValueError::new_err(
                    "the fleets' positions and velocities arrays were resized or replaced",
                ));
            }
            drop(a.try_readwrite().map_err(|e| {
                PyValueError::new_err(format!(
                    "the fleets' positions and velocities arrays must stay writeable and \
                     unborrowed: {e}"
                ))
            })?);
        }
        Ok(())
    }

    /// Copies the bodies' state into the arrays Python holds.
    fn publish(&self, py: Python<'_>) -> PyResult<()> {
        let write = |arr: &Py<PyArray3<f64>>, f: fn(&Body) -> Vec3| -> PyResult<()> {
            let mut w = arr.bind(py).try_readwrite().map_err(|e| {
                PyValueError::new_err(format!(
                    "the fleets' positions and velocities arrays must stay writeable and unborrowed: {e}"
                ))
            })?;
            let s = w
                .as_slice_mut()
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            for (k, b) in self.bodies.iter().enumerate() {
                let v = f(b);
                s[3 * k..3 * k + 3].copy_from_slice(&[v.x, v.y, v.z]);
            }
            Ok(())
        };
        write(&self.positions, |b| b.position)?;
        write(&self.velocities, |b| b.velocity)
    }
}

/// One fleet's step: each drone's command from its action, the dynamics, then what it sees.
fn step_fleet(
    bodies: &mut [Body],
    actions: &[Vec3],
    slots: &[Vec3],
    task: &Task,
    model: &Model,
) -> Stepped {
    let mut effort = Vec::with_capacity(bodies.len());
    for (b, a) in bodies.iter_mut().zip(actions) {
        let mut acc = match task.mode {
            Mode::Velocity => {
                let mut v = *a;
                let s = v.norm();
                if s > task.max_speed {
                    v *= task.max_speed / s;
                }
                (v - b.velocity) / task.tau_s
            }
            // Within the speed limit whatever the model (the point mass caps it itself).
            Mode::Acceleration => {
                let dt = model.dt();
                let next = b.velocity + *a * dt;
                let s = next.norm();
                if s > task.max_speed {
                    (next * (task.max_speed / s) - b.velocity) / dt
                } else {
                    *a
                }
            }
        };
        let an = acc.norm();
        if an > task.max_accel {
            acc *= task.max_accel / an;
        }
        let hover = Reference {
            position: b.position,
            velocity: Vec3::zeros(),
            acceleration: Vec3::zeros(),
        };
        let inputs = Inputs {
            accel: acc,
            yaw: b.attitude.z,
            wind: Vec3::zeros(),
            reference: &hover,
            motors_off: false,
        };
        model.step(b, &inputs);
        effort.push(acc.norm_squared());
    }
    let (obs, near) = observe(bodies, slots, task);
    let reward = bodies
        .iter()
        .zip(slots)
        .zip(near.iter().zip(&effort))
        .map(|((b, s), (&nd, &e))| {
            let hit = if nd < task.separation { 10.0 } else { 0.0 };
            -(b.position - s).norm() - hit - 0.01 * e
        })
        .collect();
    let closest = near.iter().copied().fold(f64::INFINITY, f64::min);
    let error = bodies
        .iter()
        .zip(slots)
        .map(|(b, s)| (b.position - s).norm())
        .sum::<f64>()
        / bodies.len() as f64;
    let out = task
        .fence
        .is_some_and(|f| bodies.iter().any(|b| !f.contains(&b.position)));
    Stepped {
        obs,
        error,
        reward,
        collided: closest < task.separation,
        out,
        closest,
    }
}

/// A fleet's observations (see the module documentation), and each drone's distance to its
/// nearest drone (∞ alone, or with nobody within `max(sensing, separation)`).
fn observe(bodies: &[Body], slots: &[Vec3], task: &Task) -> (Vec<f32>, Vec<f64>) {
    let k = task.neighbours;
    let dim = 6 + 6 * k;
    let pos: Vec<Vec3> = bodies.iter().map(|b| b.position).collect();
    let reach = task.sensing.max(task.separation);
    let grid = Grid::build(&pos, reach);
    let mut obs = vec![0.0f32; bodies.len() * dim];
    let mut near = vec![f64::INFINITY; bodies.len()];
    let mut found: Vec<(f64, usize)> = Vec::new();
    for (i, b) in bodies.iter().enumerate() {
        let o = &mut obs[i * dim..(i + 1) * dim];
        let off = b.position - slots[i];
        let v = b.velocity;
        o[..6].copy_from_slice(&[off.x, off.y, off.z, v.x, v.y, v.z].map(|x| x as f32));
        found.clear();
        grid.for_each_candidate(&b.position, reach, |j| {
            let d2 = (pos[j] - b.position).norm_squared();
            if j != i && d2 <= reach * reach {
                found.push((d2, j));
            }
        });
        // Nearest first; ties to the lower index, so the order is deterministic.
        found.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        if let Some(&(d2, _)) = found.first() {
            near[i] = d2.sqrt();
        }
        for (slot, &(d2, j)) in found.iter().take(k).enumerate() {
            if d2.sqrt() > task.sensing {
                break;
            }
            let (dp, dv) = (pos[j] - b.position, bodies[j].velocity - b.velocity);
            let at = 6 + 6 * slot;
            o[at..at + 6].copy_from_slice(&[dp.x, dp.y, dp.z, dv.x, dv.y, dv.z].map(|x| x as f32));
        }
    }
    (obs, near)
}
