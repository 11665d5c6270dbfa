//! Map merging at the seed's size: four 2,000 × 2,000 grids at 5 cm (100 m × 100 m each),
//! each rotated and shifted, fused in log-odds into one 2,000 × 2,000 grid.
//!
//! `cargo run --release -p aeroswarm-coop --example merge_bench`

use aeroswarm_coop::mapping::{Grid, Pose2, merge_known};
use std::time::Instant;

fn main() {
    let n = 2000;
    let res = 0.05;
    // Four local maps: a third unknown, the rest free with walls every 5 m.
    let maps: Vec<(Grid, Pose2)> = (0..4)
        .map(|k| {
            let mut g = Grid::unknown(
                n,
                n,
                res,
                Pose2 {
                    x: -50.0,
                    y: -50.0,
                    theta: 0.0,
                },
            );
            for j in 0..n {
                for i in 0..n {
                    g.data[j * n + i] = if (i + j + 300 * k) % 3000 < 1000 {
                        -1
                    } else if i % 100 < 2 || j % 100 < 2 {
                        100
                    } else {
                        0
                    };
                }
            }
            let t = Pose2 {
                x: 3.0 * k as f64,
                y: -2.0 * k as f64,
                theta: 0.3 * k as f64,
            };
            (g, t)
        })
        .collect();
    let frame = Grid::unknown(
        n,
        n,
        res,
        Pose2 {
            x: -50.0,
            y: -50.0,
            theta: 0.0,
        },
    );
    let with: Vec<(&Grid, Pose2)> = maps.iter().map(|(g, t)| (g, *t)).collect();
    let _ = merge_known(&with, &frame);
    let reps = 5;
    let t = Instant::now();
    let mut known = 0;
    for _ in 0..reps {
        let m = merge_known(&with, &frame);
        known = m.data.iter().filter(|&&v| v >= 0).count();
    }
    let s = t.elapsed().as_secs_f64() / reps as f64;
    println!(
        "merged four {n}x{n} grids (rotated and shifted) into one {n}x{n} in {:.1} ms on {} threads; {known} cells known",
        s * 1e3,
        rayon::current_num_threads()
    );
}
