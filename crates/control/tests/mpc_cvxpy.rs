//! The MPC's first input against the seed's cvxpy formulation (reference answers recorded by
//! `bench/mpc_cvxpy.py` with tight OSQP tolerances in `tests/data/mpc_cvxpy.json`).

#[path = "../examples/common/cases.rs"]
mod cases;

use aeroswarm_control::mpc::{Mpc, MpcParams, Preview};
use std::sync::Arc;

#[test]
fn first_input_matches_cvxpy_within_1e_3() {
    let all = cases::parse(include_str!("data/mpc_cvxpy.json")).unwrap();
    assert!(all.len() >= 20);
    let mut worst = 0.0f64;
    for (i, c) in all.iter().enumerate() {
        let table = Arc::new(c.x_ref.clone());
        let preview: Preview = Arc::new(move |_, t| cases::at(&table, t));
        let mut mpc = Mpc::new(1, MpcParams::default(), preview).unwrap();
        let u = mpc.solve(0, &c.measured(), 0.0);
        for ax in 0..3 {
            let e = (u[ax] - c.u0[ax]).abs();
            worst = worst.max(e);
            assert!(
                e < 1e-3,
                "case {i} axis {ax}: {} vs cvxpy {}",
                u[ax],
                c.u0[ax]
            );
        }
    }
    eprintln!("worst difference from cvxpy: {worst:e}");
}
