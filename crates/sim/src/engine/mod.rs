//! The fixed-step simulation loop.
//!
//! State is kept as structure-of-arrays (one `Vec` per quantity, indexed by drone). Each step:
//! failures due now are applied (and the planner's gap-fill replans the rest of the show);
//! the shared gust advances; every drone measures itself (GPS noise), reads its reference from
//! the plan and computes its command; the safety filter edits commands against the neighbours
//! found on the spatial grid; the dynamics advance. Drones are processed in parallel with
//! rayon; every random draw is addressed by `(seed, drone, step)` and every reduction runs in
//! drone order, so results are identical whatever the thread count.
//!
//! | module | holds |
//! |---|---|
//! | `config` | `SimConfig`, the controller and strategy choices, `SimError` |
//! | this one | the `Sim` and its state: `new`, `run`, `step` |
//! | `stepping` | the stepping paths: one filtered step, one plain step, a block of steps |
//! | `neighbours` | the safety filter's Verlet neighbour lists |
//! | `strategies` | leader–follower, virtual structure and behaviour-based references |
//! | `failures` | failures due and the planner's gap-fill |
//! | `measure` | the metrics row, the closest pair by clearance, the report |
//!
//! **Why the stepping paths must agree bit for bit.** A run takes whichever path is fastest
//! for the step at hand: a block of steps in one parallel pass when no drone's command depends
//! on another's, packets of four drones on SIMD lanes where no drone changes segment, one
//! drone at a time otherwise, single steps with the safety filter. Which path runs depends on
//! the thread count, the fleet size and when the outputs fall, so if two paths differed in one
//! bit, the same seed would give different flights on different machines. Every path therefore
//! performs the same floating-point operations in the same order for each drone. The tests
//! `results_do_not_depend_on_the_thread_count` (in `crates/sim/tests/closed_loop.rs`) and
//! `blocks_of_steps_give_the_single_steps_results_bit_for_bit` (below), and
//! `crates/cli/tests/golden.rs` (the demo's flight hashed) prove it.

mod config;
mod failures;
mod measure;
mod neighbours;
mod stepping;
mod strategies;

pub use config::{ControllerKind, SimConfig, SimError, Strategy};
use neighbours::*;
use stepping::*;
use strategies::*;

use crate::comm::{CommCounter, CommGraph};
use crate::dynamics::{Body, DynamicsKind, Inputs, Model};
use crate::faults::{FailureMode, Faults};
use crate::lanes;
use crate::metrics::{Closest, FailureEvent, GapFillOutcome, MetricRow, Report, column_stats};
use crate::noise;
use crate::routes::Routes;
use aeroswarm_control::formation::leader_follower::{LeaderFollower, LeaderState, offsets};
use aeroswarm_control::mpc::{Mpc, MpcController, MpcParams, Preview};
use aeroswarm_control::pid::{PidGains, pid_step};
use aeroswarm_control::safety::{Neighbour, PairReach, SafetyParams, filter, sensing_radius};
use aeroswarm_control::track::{Track, TrackGains};
use aeroswarm_control::{Controller, Measured, Reference};
use aeroswarm_plan::gapfill::{ReplanInput, replan};
use aeroswarm_plan::{Envelope, Plan};
use aeroswarm_types::Vec3;
use aeroswarm_types::spatial::Grid;
use rayon::prelude::*;
use std::sync::{Arc, RwLock};
use std::time::Instant;

/// What a drone is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Status {
    Flying,
    Failed {
        mode: FailureMode,
        at_s: f64,
        from: Vec3,
    },
}

/// The plan being flown and which plan drone each fleet drone is.
struct Flight {
    plan: Arc<Plan>,
    index: Vec<Option<usize>>,
    /// The same, laid out for the step loop.
    routes: Routes,
}

impl Flight {
    fn new(plan: Arc<Plan>, index: Vec<Option<usize>>) -> Self {
        let routes = Routes::new(&plan, &index);
        Flight {
            plan,
            index,
            routes,
        }
    }

    /// After a change of plan or index.
    fn relayout(&mut self) {
        self.routes = Routes::new(&self.plan, &self.index);
    }
}

/// One drone's controller: its state, the gains are the run's.
enum DroneCtl {
    /// PID with its integral (m·s).
    Pid(Vec3),
    /// Feed-forward tracking (stateless).
    Track,
    /// The seed's MPC.
    Mpc(Box<MpcController>),
}

impl DroneCtl {
    #[inline(always)]
    fn command(&mut self, kind: &ControllerKind, x: &Measured, r: &Reference, dt: f64) -> Vec3 {
        match (self, kind) {
            (DroneCtl::Pid(i), ControllerKind::Pid(g)) => pid_step(g, i, x, r, dt),
            (DroneCtl::Mpc(m), _) => m.command(0, x, r, dt),
            (DroneCtl::Track, ControllerKind::Track(g)) => Track { gains: *g }.command(0, x, r, dt),
            _ => unreachable!("Sim::new builds every drone's controller from the run's kind"),
        }
    }
}

/// What a drone carries from one step to the next besides its body and controller.
#[derive(Debug, Clone, Copy, Default)]
struct Carry {
    /// Its segment in `Flight::routes`.
    cursor: u32,
    /// The GPS error of its last fix (m) and the turbulence of its last draw (m/s), held
    /// between draws (see `StepContext::noise`).
    gps: Vec3,
    turbulence: Vec3,
}

/// The states at one instant, for writers.
pub struct Snapshot<'a> {
    /// Time (s).
    pub t_s: f64,
    /// Every drone's body.
    pub bodies: &'a [Body],
    /// Whether each drone is still flying the show.
    pub flying: &'a [bool],
}

/// A simulation in progress.
pub struct Sim {
    cfg: SimConfig,
    flight: Arc<RwLock<Flight>>,
    bodies: Vec<Body>,
    status: Vec<Status>,
    controllers: Vec<DroneCtl>,
    /// What each drone carries from step to step (its segment, its held noise).
    carry: Vec<Carry>,
    gust: Vec3,
    energy: Vec<f64>,
    k: u64,
    rows: Vec<MetricRow>,
    closest: Closest,
    /// A mixed fleet's metrics per type, kept row by row.
    by_type: Vec<crate::metrics::TypeMetrics>,
    failures: Vec<FailureEvent>,
    comm: CommGraph,
    /// The mesh's counts, kept between metric rows.
    counter: CommCounter,
    delivered: u64,
    lost: u64,
    safety_active: usize,
    compute_s: f64,
    lf: Option<LeaderFollowing>,
    promotions: Vec<(f64, usize)>,
    verlet: Option<Verlet>,
    /// The next step's states (the filtered step writes here, then swaps).
    next: Vec<Body>,
    /// This step's positions (current when `written` is for this step; otherwise scratch).
    positions: Vec<Vec3>,
    /// Scratch: the next step's positions, written by the filtered pass.
    next_positions: Vec<Vec3>,
    /// The same for velocities (the filter reads its neighbours' from these compact arrays
    /// rather than from their bodies).
    velocities: Vec<Vec3>,
    next_velocities: Vec<Vec3>,
    /// Whether each drone is flying the show (`status` is `Flying`), kept with `status`.
    airborne: Vec<bool>,
    /// What the last filtered pass found in the states it wrote.
    written: Option<Written>,
    /// States exchanged at the last comm step (behaviour strategy).
    seen: Vec<(Vec3, Vec3)>,
    /// Virtual structure: each drone's reference in the spinning frame.
    structure: Vec<Option<Reference>>,
    /// Passes that ran a block of several steps (see [`Sim::independent`]).
    blocks: u64,
    /// Of those, the ones run four drones at a time (see `lanes`).
    lane_blocks: u64,
}

/// Fewest drones per parallel task: a drone-step costs tens of nanoseconds, a task hand-off
/// a few microseconds.
const PAR_MIN: usize = 256;

/// Fewest drones per parallel task when each task runs a whole block of steps
/// ([`Sim::independent`]): the hand-off is paid once for the block.
const BLOCK_PAR_MIN: usize = 8;

impl Sim {
    /// A run of `plan` (every drone at its planned start, at rest).
    pub fn new(plan: Plan, mut cfg: SimConfig) -> Result<Self, SimError> {
        let n = plan.segments.len();
        if !(cfg.dt_s.is_finite() && cfg.dt_s > 0.0 && cfg.dt_s <= 0.1) {
            return Err(SimError::Config(format!(
                "the step must be within (0, 0.1] s, got {}",
                cfg.dt_s
            )));
        }
        if cfg.metrics_every == 0 || cfg.states_every == 0 {
            return Err(SimError::Config("output periods must be ≥ 1 step".into()));
        }
        cfg.faults.check(n).map_err(SimError::Config)?;
        // The show's no-fly volumes are obstacles to the safety filter and the field as well.
        if let Some(nf) = &cfg.envelope.no_fly {
            cfg.faults.obstacles.extend(nf.volumes.iter().cloned());
        }
        let bodies: Vec<Body> = (0..n)
            .map(|d| cfg.dynamics.hovering(plan.sample(d, 0.0).position))
            .collect();
        let flight = Arc::new(RwLock::new(Flight::new(
            Arc::new(plan),
            (0..n).map(Some).collect(),
        )));
        let mut controllers: Vec<DroneCtl> = Vec::with_capacity(n);
        for d in 0..n {
            controllers.push(match cfg.controller {
                ControllerKind::Pid(_) => DroneCtl::Pid(Vec3::zeros()),
                ControllerKind::Track(_) => DroneCtl::Track,
                ControllerKind::Mpc(p) => {
                    let f = Arc::clone(&flight);
                    let preview: Preview = Arc::new(move |_, t| {
                        let fl = f.read().unwrap_or_else(std::sync::PoisonError::into_inner);
                        reference(&fl, d, t).unwrap_or(Reference {
                            position: Vec3::zeros(),
                            velocity: Vec3::zeros(),
                            acceleration: Vec3::zeros(),
                        })
                    });
                    DroneCtl::Mpc(Box::new(MpcController::new(Mpc::new(1, p, preview)?, 0.0)))
                }
            });
        }
        let lf = match &cfg.strategy {
            Strategy::Plan | Strategy::Behaviour(_) | Strategy::VirtualStructure { .. } => None,
            Strategy::LeaderFollower { pattern, spacing_m } => {
                if !(spacing_m.is_finite() && *spacing_m > 0.0) {
                    return Err(SimError::Config(format!(
                        "leader-follower spacing must be > 0, got {spacing_m}"
                    )));
                }
                let offs = offsets(pattern, n.saturating_sub(1), *spacing_m).ok_or_else(|| {
                    SimError::Config(format!(
                        "unknown leader-follower pattern `{pattern}` (line, triangle)"
                    ))
                })?;
                let followers: Vec<usize> = (1..n).collect();
                Some(LeaderFollowing {
                    formation: LeaderFollower::new(0, &followers, &offs),
                    route: 0,
                    history: std::collections::VecDeque::new(),
                    received: vec![None; n],
                    yaw: 0.0,
                    yaw_rate: 0.0,
                    ideal: vec![None; n],
                    flown: vec![None; n],
                })
            }
        };
        Ok(Sim {
            lf,
            promotions: Vec::new(),
            verlet: None,
            next: Vec::new(),
            positions: Vec::new(),
            next_positions: Vec::new(),
            velocities: Vec::new(),
            next_velocities: Vec::new(),
            airborne: vec![true; n],
            written: None,
            seen: Vec::new(),
            structure: Vec::new(),
            blocks: 0,
            lane_blocks: 0,
            bodies,
            status: vec![Status::Flying; n],
            controllers,
            carry: vec![Carry::default(); n],
            gust: Vec3::zeros(),
            energy: vec![0.0; n],
            k: 0,
            rows: Vec::new(),
            closest: Closest {
                distance_m: f64::INFINITY,
                clearance: f64::INFINITY,
                t_s: 0.0,
                drones: [0, 0],
            },
            by_type: cfg.envelope.vehicles.as_ref().map_or_else(Vec::new, |v| {
                v.types
                    .iter()
                    .zip(v.counts())
                    .map(|(t, drones)| crate::metrics::TypeMetrics {
                        name: t.name.clone(),
                        drones,
                        closest: Closest {
                            distance_m: f64::INFINITY,
                            clearance: f64::INFINITY,
                            t_s: 0.0,
                            drones: [0, 0],
                        },
                        error_max_m: 0.0,
                        final_error_max_m: 0.0,
                    })
                    .collect()
            }),
            failures: Vec::new(),
            comm: CommGraph::default(),
            counter: CommCounter::default(),
            delivered: 0,
            lost: 0,
            safety_active: 0,
            compute_s: 0.0,
            flight,
            cfg,
        })
    }

    /// Time now (s).
    pub fn t(&self) -> f64 {
        self.k as f64 * self.cfg.dt_s
    }

    /// The bodies now.
    pub fn bodies(&self) -> &[Body] {
        &self.bodies
    }

    /// Whether each drone still flies the show.
    pub fn flying(&self) -> Vec<bool> {
        self.airborne.clone()
    }

    /// Runs to the end, calling `states` at every snapshot and `rows` with every metric row.
    ///
    /// The loop runs on a thread of rayon's pool (the callbacks with it, hence `Send`): each
    /// step's parallel pass then starts by pushing work onto that thread's own queue, where a
    /// loop on another thread would hand every step to the pool and sleep until it is done
    /// (`bench/compare_sim.sh` shows the difference).
    pub fn run(
        &mut self,
        states: &mut (dyn FnMut(&Snapshot<'_>) + Send),
        rows: &mut (dyn FnMut(&MetricRow) + Send),
    ) -> Report {
        rayon::scope(|_| self.run_on_pool(states, rows))
    }

    fn run_on_pool(
        &mut self,
        states: &mut (dyn FnMut(&Snapshot<'_>) + Send),
        rows: &mut (dyn FnMut(&MetricRow) + Send),
    ) -> Report {
        let wall = Instant::now();
        let end = self
            .cfg
            .duration_s
            .unwrap_or_else(|| self.flight.read().map_or(0.0, |f| f.plan.duration_s) + 2.0);
        let steps = (end / self.cfg.dt_s).round() as u64;
        while self.k <= steps {
            if self.k.is_multiple_of(self.cfg.states_every) {
                let flying = self.flying();
                states(&Snapshot {
                    t_s: self.t(),
                    bodies: &self.bodies,
                    flying: &flying,
                });
            }
            if self.k.is_multiple_of(self.cfg.metrics_every) {
                let row = self.metrics();
                rows(&row);
                self.rows.push(row);
            }
            if self.k == steps {
                break;
            }
            // Up to the next output, in one pass when the drones are independent.
            let next = |every: u64| (self.k / every + 1).saturating_mul(every);
            let to = next(self.cfg.states_every)
                .min(next(self.cfg.metrics_every))
                .min(steps);
            let block = to - self.k;
            if block > 1 && self.independent(block) {
                self.blocks += 1;
                self.advance(block);
            } else {
                self.step();
            }
        }
        self.report(wall.elapsed().as_secs_f64())
    }

    /// Advances one step.
    pub fn step(&mut self) {
        self.advance(1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::faults::Failure;
    use crate::scenarios::{Setting, config, hold_grid};
    use aeroswarm_plan::Quintic;

    #[test]
    fn a_noise_is_drawn_every_whole_number_of_steps_nearest_its_period() {
        for (rate_hz, dt, every) in [
            (10.0, 0.01, 10),
            (10.0, 0.0025, 40),
            (3.0, 0.01, 33),
            (100.0, 0.01, 1),
            (1e6, 0.01, 1),
            (10.0, 0.2, 1),
            (0.0, 0.01, 1),
            (f64::NAN, 0.01, 1),
        ] {
            assert_eq!(noise_every(rate_hz, dt), every, "{rate_hz} Hz at {dt} s");
        }
    }

    /// Every body's state and energy, bit for bit.
    fn state_bits(sim: &Sim) -> Vec<u64> {
        sim.bodies
            .iter()
            .zip(&sim.energy)
            .flat_map(|(b, e)| {
                let v = [b.position, b.velocity, b.attitude];
                v.into_iter()
                    .flat_map(|v| [v.x, v.y, v.z])
                    .chain([b.thrust_n, *e])
                    .map(f64::to_bits)
                    .collect::<Vec<_>>()
            })
            .collect()
    }

    /// The grid-holding plan with first transitions of seven lengths (1.5–2.1 s) and then a
    /// second one, a metre up in 1.3 s, before the hold: drones side by side change segment
    /// at different steps, some inside a block, from one moving segment to another.
    fn staggered() -> Plan {
        let mut plan = hold_grid(300);
        for (i, segs) in plan.segments.iter_mut().enumerate() {
            let t1 = 1.5 + 0.1 * (i % 7) as f64;
            let (slot, up) = (segs[1].p0, segs[1].p0 + Vec3::z());
            segs[0].duration_s = t1;
            let second = Quintic {
                t0: t1,
                duration_s: 1.3,
                p0: slot,
                p1: up,
                turn: None,
            };
            segs[1] = Quintic {
                t0: t1 + 1.3,
                p0: up,
                p1: up,
                ..segs[1]
            };
            segs.insert(1, second);
        }
        plan
    }

    #[test]
    fn blocks_of_steps_give_the_single_steps_results_bit_for_bit() {
        for dynamics in [
            DynamicsKind::point_mass(),
            DynamicsKind::quadrotor(),
            DynamicsKind::Ideal,
        ] {
            for (noisy, controller) in [
                (false, ControllerKind::Pid(Default::default())),
                (false, ControllerKind::Track(Default::default())),
                (true, ControllerKind::Track(Default::default())),
            ] {
                let mut cfg = config(Setting::Seed, 400);
                cfg.dynamics = dynamics;
                cfg.controller = controller;
                cfg.metrics_every = 50;
                cfg.states_every = 37;
                cfg.seed = 5;
                if noisy {
                    // The general path: GPS noise, turbulence, a gust that changes every
                    // step, and a drone that fails inside what would be a block.
                    cfg.faults = config(Setting::Full, 400).faults;
                    cfg.faults.failures = vec![Failure {
                        drone: 3,
                        at_s: 1.234,
                        mode: FailureMode::Fall,
                    }];
                }
                let label = format!("{dynamics:?}, {controller:?}, noisy {noisy}");
                // Blocks on four threads (four chunks, each on its own copy), single steps on
                // one.
                let pool = |n| {
                    rayon::ThreadPoolBuilder::new()
                        .num_threads(n)
                        .build()
                        .expect("pool")
                };
                let (four, one) = (pool(4), pool(1));
                let mut blocked = Sim::new(staggered(), cfg.clone()).expect("sim");
                let mut seen = Vec::new();
                four.install(|| {
                    blocked.run(&mut |s| seen.push((s.t_s, s.bodies.to_vec())), &mut |_| {})
                });
                assert!(blocked.blocks > 5, "{label}: blocks were run");
                // Four drones at a time where the model has a lane form and the command is
                // plain; the per-drone blocks otherwise.
                let on_lanes = !noisy && dynamics != DynamicsKind::quadrotor();
                assert_eq!(blocked.lane_blocks > 5, on_lanes, "{label}: lanes");
                let mut single = Sim::new(staggered(), cfg).expect("sim");
                let mut at = seen.iter();
                for k in 0..=400u64 {
                    if k % 37 == 0 {
                        let (t, bodies) = at.next().expect("a snapshot every 37 steps");
                        assert_eq!(*t, single.t(), "{label}");
                        assert!(bodies == &single.bodies, "{label}: step {k}");
                    }
                    if k == 400 {
                        break;
                    }
                    one.install(|| single.step());
                }
                assert_eq!(state_bits(&blocked), state_bits(&single), "{label}");
                assert_eq!(blocked.failures.len(), usize::from(noisy), "{label}");
            }
        }
    }

    #[test]
    fn the_filters_lists_give_the_closest_pair_in_a_hovering_fleet() {
        // The metric's fast path must actually be taken (not only fall back to the grid)
        // and agree with a brute-force search.
        let mut sim = Sim::new(hold_grid(60), config(Setting::Full, 300)).expect("sim");
        sim.run(&mut |_| {}, &mut |_| {});
        let positions: Vec<Vec3> = sim.bodies.iter().map(|b| b.position).collect();
        let flying = sim.flying();
        let (d, a, b) = sim
            .closest_flying(&positions, &flying, None)
            .expect("the lists hold the closest pair of a fleet 3 m apart");
        let brute = aeroswarm_types::spatial::closest_pair_brute(&positions).expect("pair");
        assert!(
            (d - brute.distance_m).abs() < 1e-12,
            "{d} vs {}",
            brute.distance_m
        );
        assert!((positions[a] - positions[b]).norm() - d < 1e-12);
    }
}
