//! Simulator throughput for `bench/compare_sim.sh` and `bench/sim_scale.sh`.
//!
//! `sim_bench N STEPS seed`: the seed's setting — point mass, PID, drones from a seeded random
//! scatter holding their slots of a grid, no safety filter, metrics only at the ends.
//! `sim_bench N STEPS full`: quadrotors with the safety filter, wind, GPS noise and the
//! communication graph and metrics at 10 Hz, at dt = 0.01 s.
//! `sim_bench N STEPS mpc`: the seed's setting flown by the seed's MPC (re-solved at 10 Hz,
//! held in between) at dt = 0.01 s.
//! Prints `drone_steps_per_s realtime_factor`.

use aeroswarm_plan::{Plan, Quintic};
use aeroswarm_sim::faults::{Faults, Wind};
use aeroswarm_sim::{ControllerKind, DynamicsKind, Sim, SimConfig};
use aeroswarm_types::Vec3;

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: sim_bench N STEPS seed|full|mpc";
    if args.len() != 3 || !matches!(args[2].as_str(), "seed" | "full" | "mpc") {
        return Err(usage.into());
    }
    let n: usize = args[0]
        .parse()
        .map_err(|e| format!("N `{}`: {e}; {usage}", args[0]))?;
    let steps: u64 = args[1]
        .parse()
        .map_err(|e| format!("STEPS `{}`: {e}; {usage}", args[1]))?;
    let full = args[2] == "full";
    let dt = 0.01;
    // Slots on a grid 3 m apart; every drone starts 1 m off its slot and holds it.
    let side = (n as f64).sqrt().ceil() as usize;
    let segments: Vec<Vec<Quintic>> = (0..n)
        .map(|i| {
            let slot = Vec3::new((i % side) as f64 * 3.0, (i / side) as f64 * 3.0, 20.0);
            let k = i as f64;
            let start = slot + Vec3::new((k * 0.7).sin(), (k * 1.3).cos(), 0.5 * (k * 0.3).sin());
            vec![
                Quintic {
                    t0: 0.0,
                    duration_s: 2.0,
                    p0: start,
                    p1: slot,
                },
                Quintic {
                    t0: 2.0,
                    duration_s: 1e6,
                    p0: slot,
                    p1: slot,
                },
            ]
        })
        .collect();
    let plan = Plan {
        segments,
        phases: Vec::new(),
        duration_s: 1e6,
        proofs: Vec::new(),
    };
    let mut cfg = SimConfig::new(1.5);
    cfg.dt_s = dt;
    cfg.duration_s = Some(steps as f64 * dt);
    cfg.states_every = u64::MAX / 2;
    if full {
        cfg.dynamics = DynamicsKind::quadrotor();
        cfg.controller = ControllerKind::Track(Default::default());
        cfg.faults = Faults {
            gps_sigma_m: 0.1,
            wind: Wind {
                mean: [2.0, 0.0, 0.0],
                gust_sigma: 1.0,
                gust_tau_s: 2.0,
                turbulence_sigma: 0.2,
            },
            ..Faults::default()
        };
        cfg.metrics_every = 10;
    } else {
        cfg.dynamics = DynamicsKind::point_mass();
        cfg.controller = if args[2] == "mpc" {
            ControllerKind::Mpc(Default::default())
        } else {
            ControllerKind::Pid(Default::default())
        };
        cfg.safety = None;
        cfg.metrics_every = steps.max(1);
    }
    let mut sim = Sim::new(plan, cfg).map_err(|e| e.to_string())?;
    let r = sim.run(&mut |_| {}, &mut |_| {});
    println!("{:.1} {:.3}", r.drone_steps_per_s, r.duration_s / r.wall_s);
    Ok(())
}
