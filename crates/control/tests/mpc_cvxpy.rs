//! The MPC's first input against the seed's cvxpy formulation (reference answers recorded by
//! `bench/mpc_cvxpy.py` with tight OSQP tolerances in `tests/data/mpc_cvxpy.json`).

use aeroswarm_control::mpc::{Mpc, MpcParams, Preview};
use aeroswarm_control::{Measured, Reference};
use aeroswarm_types::Vec3;
use std::sync::Arc;

#[test]
fn first_input_matches_cvxpy_within_1e_3() {
    let text = include_str!("data/mpc_cvxpy.json");
    let data: serde_json::Value = serde_json::from_str(text).unwrap();
    let cases = data["cases"].as_array().unwrap();
    assert!(cases.len() >= 20);
    let v = |x: &serde_json::Value| -> Vec<f64> {
        x.as_array()
            .unwrap()
            .iter()
            .map(|c| c.as_f64().unwrap())
            .collect()
    };
    let mut worst = 0.0f64;
    for (i, c) in cases.iter().enumerate() {
        let x0 = v(&c["x0"]);
        let xref: Vec<Vec<f64>> = c["x_ref"].as_array().unwrap().iter().map(v).collect();
        let want = v(&c["u0"]);
        let table = Arc::new(xref);
        let preview: Preview = Arc::new(move |_, t| {
            let k = ((t / 0.1).round() as usize).min(table.len() - 1);
            let r = &table[k];
            Reference {
                position: Vec3::new(r[0], r[1], r[2]),
                velocity: Vec3::new(r[3], r[4], r[5]),
                acceleration: Vec3::zeros(),
            }
        });
        let mut mpc = Mpc::new(1, MpcParams::default(), preview).unwrap();
        let u = mpc.solve(
            0,
            &Measured {
                position: Vec3::new(x0[0], x0[1], x0[2]),
                velocity: Vec3::new(x0[3], x0[4], x0[5]),
            },
            0.0,
        );
        for ax in 0..3 {
            let e = (u[ax] - want[ax]).abs();
            worst = worst.max(e);
            assert!(
                e < 1e-3,
                "case {i} axis {ax}: {} vs cvxpy {}",
                u[ax],
                want[ax]
            );
        }
    }
    eprintln!("worst difference from cvxpy: {worst:e}");
}
