//! Simulator throughput for `bench/compare_sim.sh` (the scenarios are
//! [`aeroswarm_sim::scenarios`]).
//!
//! `sim_bench N STEPS seed`: the seed's setting — point mass, PID, drones from a seeded random
//! scatter holding their slots of a grid, no safety filter, metrics only at the ends.
//! `sim_bench N STEPS full`: quadrotors with the safety filter, wind, GPS noise and the
//! communication graph and metrics at 10 Hz, at dt = 0.01 s.
//! `sim_bench N STEPS mpc`: the seed's setting flown by the seed's MPC (re-solved at 10 Hz,
//! held in between) at dt = 0.01 s.
//! Prints `drone_steps_per_s realtime_factor`.

use aeroswarm_sim::Sim;
use aeroswarm_sim::scenarios::{Setting, config, hold_grid};

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: sim_bench N STEPS seed|full|mpc";
    if args.len() != 3 {
        return Err(usage.into());
    }
    let n: usize = args[0]
        .parse()
        .map_err(|e| format!("N `{}`: {e}; {usage}", args[0]))?;
    let steps: u64 = args[1]
        .parse()
        .map_err(|e| format!("STEPS `{}`: {e}; {usage}", args[1]))?;
    let setting = match args[2].as_str() {
        "seed" => Setting::Seed,
        "full" => Setting::Full,
        "mpc" => Setting::Mpc,
        other => return Err(format!("setting `{other}`; {usage}")),
    };
    let mut sim = Sim::new(hold_grid(n), config(setting, steps)).map_err(|e| e.to_string())?;
    let r = sim.run(&mut |_| {}, &mut |_| {});
    println!("{:.1} {:.3}", r.drone_steps_per_s, r.duration_s / r.wall_s);
    Ok(())
}
