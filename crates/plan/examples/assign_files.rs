//! Solves one assignment instance given as two CSV files (`x,y,z` header): drones, then slots.
//! Prints `cost_sum_sq seconds optimal` on one line, for `bench/compare_assignment.sh`.

use aeroswarm_plan::assign::{Assigner, Exact};
use aeroswarm_types::Vec3;
use std::time::Instant;

fn read(path: &str) -> Vec<Vec3> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l
                .split(',')
                .map(|x| x.trim().parse().expect("number"))
                .collect();
            Vec3::new(v[0], v[1], v[2])
        })
        .collect()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    assert_eq!(args.len(), 2, "usage: assign_files DRONES.csv SLOTS.csv");
    let (drones, slots) = (read(&args[0]), read(&args[1]));
    let t = Instant::now();
    let a = Exact::default().assign(&drones, &slots).expect("assign");
    let secs = t.elapsed().as_secs_f64();
    println!("{:.9e} {secs:.6} {}", a.sum_sq_m2, a.certificate.optimal);
}
