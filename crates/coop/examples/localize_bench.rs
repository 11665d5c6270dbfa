//! Cooperative localization at scale: `ROBOTS` robots at 10 Hz for `SECONDS` of simulated time
//! (default 50 and 600, the benchmark), both filters; prints the real-time factor and
//! the accuracy.
//!
//! `cargo run --release -p aeroswarm-coop --example localize_bench -- [ROBOTS] [SECONDS]`

use aeroswarm_coop::localization::scenario::Scenario;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let robots: usize = args.next().map_or(Ok(50), |s| s.parse())?;
    let seconds: f64 = args.next().map_or(Ok(600.0), |s| s.parse())?;
    // The same density as the default scenario (10 robots in 60 m × 60 m).
    let arena = 60.0 * (robots as f64 / 10.0).sqrt();
    let s = Scenario {
        robots,
        duration_s: seconds,
        arena_m: arena,
        ..Scenario::default()
    };
    let o = s.run()?;
    println!(
        "{robots} robots, {seconds} s at {} Hz in {:.2} s wall: {:.1}x real time; RMSE dead reckoning {:.3} m, centralised {:.3} m, distributed {:.3} m; ANEES {:.2} / {:.2}; {} relative measurements, {} broadcasts ({} lost)",
        s.rate_hz,
        o.wall_s,
        seconds / o.wall_s,
        o.rmse_dead_reckoning_m,
        o.rmse_central_m,
        o.rmse_distributed_m,
        o.anees_central,
        o.anees_distributed,
        o.measurements,
        o.broadcasts,
        o.broadcasts_lost
    );
    Ok(())
}
