//! The recorded MPC cases (`tests/data/mpc_cvxpy.json`, written by `bench/mpc_cvxpy.py`), shared
//! by the cvxpy comparison test and the benchmark.

use aeroswarm_control::{Measured, Reference};
use aeroswarm_types::Vec3;

/// One case: the state, the reference rows (k = 0..=20, `[p, v]`) and cvxpy's first input.
#[derive(Debug, Clone, serde::Deserialize)]
pub struct Case {
    /// `[x, y, z, vx, vy, vz]`.
    pub x0: [f64; 6],
    /// Reference at steps 0..=N.
    pub x_ref: Vec<[f64; 6]>,
    /// cvxpy's first input.
    pub u0: [f64; 3],
}

#[derive(serde::Deserialize)]
struct File {
    cases: Vec<Case>,
}

/// The cases of a recorded file's text.
pub fn parse(text: &str) -> Result<Vec<Case>, String> {
    let f: File = serde_json::from_str(text).map_err(|e| format!("MPC cases: {e}"))?;
    if f.cases.iter().any(|c| c.x_ref.is_empty()) {
        return Err("MPC cases: a case without reference rows".into());
    }
    Ok(f.cases)
}

impl Case {
    /// The start state as the controller measures it.
    pub fn measured(&self) -> Measured {
        let x = &self.x0;
        Measured {
            position: Vec3::new(x[0], x[1], x[2]),
            velocity: Vec3::new(x[3], x[4], x[5]),
        }
    }
}

/// The reference of `table` at time `t` (rows every 0.1 s, the last held).
pub fn at(table: &[[f64; 6]], t: f64) -> Reference {
    let r = &table[((t / 0.1).round() as usize).min(table.len() - 1)];
    Reference {
        position: Vec3::new(r[0], r[1], r[2]),
        velocity: Vec3::new(r[3], r[4], r[5]),
        acceleration: Vec3::zeros(),
    }
}
