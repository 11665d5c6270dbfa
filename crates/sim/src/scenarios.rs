//! The benchmark scenarios, shared by `examples/sim_bench.rs` (the compare scripts) and the
//! criterion benchmarks, so that both measure the same runs.
//!
//! Every scenario is `n` drones on a grid of slots 3 m apart at 20 m, each starting about a
//! metre off its slot, flying to it in 2 s and holding it.

use crate::faults::{Faults, Wind};
use crate::{ControllerKind, DynamicsKind, SimConfig};
use aeroswarm_plan::{Plan, Quintic};
use aeroswarm_types::Vec3;

/// Which run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Setting {
    /// The seed's simulator: point mass, PID, no safety filter, metrics only at the ends.
    Seed,
    /// Quadrotors tracking the plan with the safety filter, wind, gusts, turbulence, GPS
    /// noise, and the mesh and metrics at 10 Hz.
    Full,
    /// The seed's setting flown by the seed's MPC (re-solved at 10 Hz, held between).
    Mpc,
}

/// The grid-holding plan for `n` drones.
pub fn hold_grid(n: usize) -> Plan {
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
                    turn: None,
                },
                Quintic {
                    t0: 2.0,
                    duration_s: 1e6,
                    p0: slot,
                    p1: slot,
                    turn: None,
                },
            ]
        })
        .collect();
    Plan {
        segments,
        phases: Vec::new(),
        duration_s: 1e6,
        proofs: Vec::new(),
        yaw: Vec::new(),
    }
}

/// The run's settings for `steps` steps of 0.01 s.
pub fn config(setting: Setting, steps: u64) -> SimConfig {
    let mut cfg = SimConfig::new(aeroswarm_plan::Envelope::new(
        aeroswarm_types::Separation::sphere(1.5),
        aeroswarm_plan::PlanLimits {
            max_speed_horizontal_mps: 10.0,
            max_speed_vertical_mps: 5.0,
            max_accel_mps2: 6.0,
        },
    ));
    cfg.dt_s = 0.01;
    cfg.duration_s = Some(steps as f64 * cfg.dt_s);
    cfg.states_every = u64::MAX / 2;
    match setting {
        Setting::Full => {
            cfg.dynamics = DynamicsKind::quadrotor();
            cfg.controller = ControllerKind::Track(Default::default());
            cfg.faults = Faults {
                gps_sigma_m: 0.1,
                wind: Wind {
                    mean: [2.0, 0.0, 0.0],
                    gust_sigma: 1.0,
                    gust_tau_s: 2.0,
                    turbulence_sigma: 0.2,
                    ..Wind::default()
                },
                ..Faults::default()
            };
            cfg.metrics_every = 10;
        }
        Setting::Seed | Setting::Mpc => {
            cfg.dynamics = DynamicsKind::point_mass();
            cfg.controller = if setting == Setting::Mpc {
                ControllerKind::Mpc(Default::default())
            } else {
                ControllerKind::Pid(Default::default())
            };
            cfg.safety = None;
            cfg.metrics_every = steps.max(1);
        }
    }
    cfg
}
