//! Times the exact assignment from a ground grid to a sphere at several fleet sizes.
//! `cargo run --release -p aeroswarm-plan --example assign_scale -- 1000 5000 20000`

use aeroswarm_plan::assign::{Assigner, Exact};
use aeroswarm_types::Vec3;
use std::time::Instant;

fn main() {
    let sizes: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let sizes = if sizes.is_empty() {
        vec![1000, 2000, 5000, 10000, 20000]
    } else {
        sizes
    };
    println!(
        "{:>7} {:>9} {:>7} {:>9} {:>8}",
        "n", "time_s", "rounds", "edges", "optimal"
    );
    for n in sizes {
        let cols = (n as f64).sqrt().ceil() as usize;
        let drones: Vec<Vec3> = (0..n)
            .map(|i| Vec3::new((i % cols) as f64 * 2.0, (i / cols) as f64 * 2.0, 0.0))
            .collect();
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        let r = (n as f64 * 6.0 / (4.0 * std::f64::consts::PI)).sqrt();
        let slots: Vec<Vec3> = (0..n)
            .map(|i| {
                let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
                let q = (1.0 - z * z).sqrt();
                Vec3::new(
                    r * q * (golden * i as f64).cos(),
                    r * q * (golden * i as f64).sin(),
                    80.0 + r * z,
                )
            })
            .collect();
        let t = Instant::now();
        let a = Exact::default().assign(&drones, &slots).expect("assign");
        println!(
            "{n:>7} {:>9.3} {:>7} {:>9} {:>8}",
            t.elapsed().as_secs_f64(),
            a.certificate.rounds,
            a.certificate.edges,
            a.certificate.optimal
        );
    }
}
