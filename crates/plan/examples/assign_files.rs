//! Solves one assignment instance given as two CSV files (`x,y,z` header): drones, then slots.
//! Prints `cost_sum_sq seconds optimal` on one line, for `bench/compare_assignment.sh`; with
//! `ASSIGN_STATS` set, also the dual certificate (rounds, edges) on stderr.

use aeroswarm_plan::assign::{Assigner, Exact};
use std::time::Instant;

#[path = "common/points.rs"]
mod points;

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() != 2 {
        return Err("usage: assign_files DRONES.csv SLOTS.csv".into());
    }
    let (drones, slots) = (points::read(&args[0])?, points::read(&args[1])?);
    let t = Instant::now();
    let a = Exact::default()
        .assign(&drones, &slots)
        .map_err(|e| format!("assignment: {e}"))?;
    let secs = t.elapsed().as_secs_f64();
    println!("{:.9e} {secs:.6} {}", a.sum_sq_m2, a.certificate.optimal);
    if std::env::var_os("ASSIGN_STATS").is_some() {
        eprintln!("{:?}", a.certificate);
    }
    Ok(())
}
