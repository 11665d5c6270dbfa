//! MPC solve time per drone per step, on the cases of `tests/data/mpc_cvxpy.json` (the states
//! `bench/mpc_cvxpy.py` times cvxpy on). Prints, with the warm start and then with Clarabel alone, `seconds_per_solve
//! max_difference_from_cvxpy active_set_fraction`.

#[path = "common/cases.rs"]
mod cases;

use aeroswarm_control::mpc::{Mpc, MpcParams, Preview};
use std::sync::{Arc, PoisonError, RwLock};
use std::time::Instant;

fn main() -> Result<(), String> {
    let path = std::env::args()
        .nth(1)
        .ok_or("usage: mpc_bench CASES.json")?;
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{path}: {e}"))?;
    let all = cases::parse(&text).map_err(|e| format!("{path}: {e}"))?;
    let first = all.first().ok_or(format!("{path}: no cases"))?;
    // One persistent MPC (built once, as a drone's controller is), fed case after case.
    let current = Arc::new(RwLock::new(first.x_ref.clone()));
    let shared = Arc::clone(&current);
    let preview: Preview =
        Arc::new(move |_, t| cases::at(&shared.read().unwrap_or_else(PoisonError::into_inner), t));
    // Twice: with the active-set warm start (the default) and with Clarabel alone.
    let mut out = Vec::new();
    for warm in [true, false] {
        let mut mpc =
            Mpc::new(1, MpcParams::default(), preview.clone()).map_err(|e| e.to_string())?;
        mpc.warm_start = warm;
        let rounds = if warm { 2000 } else { 200 };
        let mut worst = 0.0f64;
        let t0 = Instant::now();
        for _ in 0..rounds {
            for c in &all {
                current
                    .write()
                    .unwrap_or_else(PoisonError::into_inner)
                    .clone_from(&c.x_ref);
                let u = mpc.solve(0, &c.measured(), 0.0);
                for ax in 0..3 {
                    worst = worst.max((u[ax] - c.u0[ax]).abs());
                }
            }
        }
        let per = t0.elapsed().as_secs_f64() / (rounds * all.len()) as f64;
        let st = mpc.stats();
        out.push(format!(
            "{per:.9} {worst:.3e} {:.4}",
            st.active_set as f64 / (st.active_set + st.clarabel) as f64
        ));
    }
    println!("{}", out.join(" "));
    Ok(())
}
