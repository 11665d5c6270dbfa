//! MPC solve time per drone per step, on the cases of `tests/data/mpc_cvxpy.json` (the states
//! `bench/mpc_cvxpy.py` times cvxpy on). Prints `seconds_per_solve max_difference_from_cvxpy`.

use aeroswarm_control::mpc::{Mpc, MpcParams, Preview};
use aeroswarm_control::{Measured, Reference};
use aeroswarm_types::Vec3;
use std::sync::{Arc, RwLock};
use std::time::Instant;

/// One recorded case: start state, reference rows, cvxpy's first input.
type Case = (Vec<f64>, Vec<Vec<f64>>, Vec<f64>);

fn main() {
    let path = std::env::args()
        .nth(1)
        .expect("usage: mpc_bench CASES.json");
    let data: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).expect("read")).expect("json");
    let v = |x: &serde_json::Value| -> Vec<f64> {
        x.as_array()
            .unwrap()
            .iter()
            .map(|c| c.as_f64().unwrap())
            .collect()
    };
    let cases: Vec<Case> = data["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            (
                v(&c["x0"]),
                c["x_ref"].as_array().unwrap().iter().map(v).collect(),
                v(&c["u0"]),
            )
        })
        .collect();
    // One persistent MPC (built once, as a drone's controller is), fed case after case.
    let current: Arc<RwLock<Vec<Vec<f64>>>> = Arc::new(RwLock::new(cases[0].1.clone()));
    let c2 = Arc::clone(&current);
    let preview: Preview = Arc::new(move |_, t| {
        let table = c2.read().unwrap();
        let r = &table[((t / 0.1).round() as usize).min(table.len() - 1)];
        Reference {
            position: Vec3::new(r[0], r[1], r[2]),
            velocity: Vec3::new(r[3], r[4], r[5]),
            acceleration: Vec3::zeros(),
        }
    });
    let mut mpc = Mpc::new(1, MpcParams::default(), preview).expect("mpc");
    let rounds = 200;
    let mut worst = 0.0f64;
    let t0 = Instant::now();
    for _ in 0..rounds {
        for (x0, xref, want) in &cases {
            *current.write().unwrap() = xref.clone();
            let u = mpc.solve(
                0,
                &Measured {
                    position: Vec3::new(x0[0], x0[1], x0[2]),
                    velocity: Vec3::new(x0[3], x0[4], x0[5]),
                },
                0.0,
            );
            for ax in 0..3 {
                worst = worst.max((u[ax] - want[ax]).abs());
            }
        }
    }
    let per = t0.elapsed().as_secs_f64() / (rounds * cases.len()) as f64;
    println!("{per:.9} {worst:.3e}");
}
