//! The fixed-step simulation loop.
//!
//! State is kept as structure-of-arrays (one `Vec` per quantity, indexed by drone). Each step:
//! failures due now are applied (and the planner's gap-fill replans the rest of the show);
//! the shared gust advances; every drone measures itself (GPS noise), reads its reference from
//! the plan and computes its command; the safety filter edits commands against the neighbours
//! found on the spatial grid; the dynamics advance. Drones are processed in parallel with
//! rayon; every random draw is addressed by `(seed, drone, step)` and every reduction runs in
//! drone order, so results are identical whatever the thread count.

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

/// Which controller every drone runs.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum ControllerKind {
    /// PID on position (the seed's gains, fixed).
    Pid(PidGains),
    /// Feed-forward tracking of the plan.
    Track(TrackGains),
    /// The seed's MPC, re-solved at its own period.
    Mpc(MpcParams),
}

/// How the fleet decides where each drone should be.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Strategy {
    /// Every drone flies its planned trajectory.
    Plan,
    /// Drone 0 flies its planned route; the others keep the seed's `line` or `triangle`
    /// offsets behind it, from the leader's state as the network delivers it (range, loss,
    /// latency; dead-reckoned between messages). A lost leader is replaced by promotion.
    LeaderFollower {
        /// `line` or `triangle`.
        pattern: String,
        /// Distance between neighbouring slots (m).
        spacing_m: f64,
    },
    /// A virtual structure: the plan's formations become a rigid frame about their centroid
    /// that spins at `yaw_rate_rad_s` about the vertical. A rotation moves every drone by the
    /// same isometry, so every pairwise distance — and with it the plan's separation
    /// certificate — is unchanged; the geofence is not re-checked.
    VirtualStructure {
        /// Spin of the formation frame (rad/s, counter-clockwise seen from above).
        yaw_rate_rad_s: f64,
    },
    /// The seed's behaviour-based formation: each drone steers by cohesion, separation and
    /// alignment over the neighbours the mesh reports (their states as of the last 0.1 s
    /// exchange) plus formation keeping towards its planned slot; no trajectory tracking.
    Behaviour(aeroswarm_control::formation::behaviour::Weights),
}

/// A run's settings.
#[derive(Debug, Clone)]
pub struct SimConfig {
    /// Step (s).
    pub dt_s: f64,
    /// Vehicle model.
    pub dynamics: DynamicsKind,
    /// Controller.
    pub controller: ControllerKind,
    /// The safety filter, when on.
    pub safety: Option<SafetyParams>,
    /// Faults and environment.
    pub faults: Faults,
    /// Seed of every random draw.
    pub seed: u64,
    /// Gap-fill on failures (the rest of the show replanned within `envelope` and certified
    /// against it), when wanted.
    pub gapfill: bool,
    /// Steps between metric rows.
    pub metrics_every: u64,
    /// Steps between state snapshots.
    pub states_every: u64,
    /// Simulated time (s); the plan's end plus 2 s when `None`.
    pub duration_s: Option<f64>,
    /// The show's safety envelope: the separation the report measures against, and what a
    /// gap-fill replans within and certifies against (the geofence and ceiling included).
    pub envelope: Envelope,
    /// Formation strategy.
    pub strategy: Strategy,
    /// With [`Strategy::Plan`], the filter keeps this fraction of its distance. A certified
    /// plan keeps the separation itself, and the filter is the last line against wind, noise
    /// and failures: at the full distance its braking barrier acts on pairs the plan brings
    /// close on purpose, pushes them off their certified paths and starts conflicts in dense
    /// formations (docs/simulation.md has the 500-drone example's figures). Set 1.0 for plans
    /// that are not certified.
    pub filter_fraction_on_plan: f64,
}

impl SimConfig {
    /// Defaults: 100 Hz, quadrotor, tracking, the safety filter keeping the envelope's
    /// separation, metrics at 10 Hz, states at 10 Hz.
    pub fn new(envelope: Envelope) -> Self {
        SimConfig {
            dt_s: 0.01,
            dynamics: DynamicsKind::quadrotor(),
            controller: ControllerKind::Track(TrackGains::default()),
            safety: Some(SafetyParams {
                separation: envelope.separation,
                ..SafetyParams::default()
            }),
            filter_fraction_on_plan: 0.9,
            faults: Faults::default(),
            seed: 0,
            gapfill: false,
            metrics_every: 10,
            states_every: 10,
            duration_s: None,
            envelope,
            strategy: Strategy::Plan,
        }
    }
}

/// Why a run could not start.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A setting is out of range.
    #[error("{0}")]
    Config(String),
    /// The MPC could not be built.
    #[error(transparent)]
    Mpc(#[from] aeroswarm_control::mpc::MpcError),
}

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

/// Steps after which a neighbour list is rebuilt if it was built for a radius more than a
/// third larger than the one wanted now (the fleet has slowed down since): a list that
/// still holds is otherwise kept, however old (a hovering fleet's lists last until a drone
/// has drifted half the skin).
const VERLET_EVERY: u64 = 25;

/// Verlet neighbour lists for the safety filter: every drone's neighbours within
/// `radius + skin`, rebuilt on the grid at most every [`VERLET_EVERY`] steps. Valid while no
/// drone has moved more than `skin / 2` since the build (checked every step) and the radius
/// asked for stays within the one built for, so every pair within `radius` is in the lists.
struct Verlet {
    lists: NeighbourLists,
    at: Vec<Vec3>,
    radius: f64,
    skin: f64,
    built_k: u64,
    failures: usize,
}

impl Verlet {
    /// Whether the lists still contain every pair within `radius` at `positions`: built for
    /// this fleet (no failure since) and no drone has moved half the skin. `moved2`, when
    /// known, is the largest squared distance of `positions` from `at`.
    fn holds(&self, positions: &[Vec3], failures: usize, moved2: Option<f64>) -> bool {
        let half_skin2 = 0.25 * self.skin * self.skin;
        self.failures == failures
            && self.lists.len() == positions.len()
            && match moved2 {
                Some(m) => m <= half_skin2,
                None => positions
                    .par_iter()
                    .zip(&self.at)
                    .all(|(p, q)| (p - q).norm_squared() <= half_skin2),
            }
    }
}

/// Every drone's neighbours in one flat array (drone `d`'s are
/// `flat[starts[d] .. starts[d + 1]]`): one allocation instead of one per drone.
#[derive(Default)]
struct NeighbourLists {
    starts: Vec<u32>,
    flat: Vec<u32>,
}

impl NeighbourLists {
    fn neighbours(&self, d: usize) -> &[u32] {
        &self.flat[self.starts[d] as usize..self.starts[d + 1] as usize]
    }

    fn len(&self) -> usize {
        self.starts.len().saturating_sub(1)
    }
}

/// The current lists, rebuilt when stale. `skin_hint` is how far drones may move before the
/// next planned rebuild; `written` is what the last filtered pass found, if it wrote
/// `positions`.
fn verlet_lists<'a>(
    cache: &'a mut Option<Verlet>,
    positions: &[Vec3],
    radius: f64,
    skin_hint: f64,
    (k, failures): (u64, usize),
    written: Option<Written>,
) -> &'a Verlet {
    let fresh = cache.as_ref().is_some_and(|v| {
        (k - v.built_k < VERLET_EVERY || 1.2 * radius >= 0.75 * v.radius)
            && radius <= v.radius
            && v.holds(positions, failures, moved_since(written, v))
    });
    if !fresh {
        // Headroom on the radius, so that a slowly growing radius does not rebuild each step.
        let radius = 1.2 * radius;
        let skin = skin_hint.max(0.1 * radius).max(0.05);
        let reach = radius + skin;
        let grid = Grid::build(positions, reach.max(1e-3));
        // Per chunk of drones, their lists back to back; then the chunks concatenated.
        let chunks: Vec<(Vec<u32>, Vec<u32>)> = positions
            .par_chunks(256)
            .enumerate()
            .map(|(c, chunk)| {
                let (mut lens, mut flat) = (Vec::with_capacity(chunk.len()), Vec::new());
                for (o, p) in chunk.iter().enumerate() {
                    let i = c * 256 + o;
                    let before = flat.len();
                    grid.for_each_candidate(p, reach, |j| {
                        if j != i && (positions[j] - p).norm_squared() <= reach * reach {
                            flat.push(j as u32);
                        }
                    });
                    lens.push((flat.len() - before) as u32);
                }
                (lens, flat)
            })
            .collect();
        let mut lists = NeighbourLists {
            starts: Vec::with_capacity(positions.len() + 1),
            flat: Vec::with_capacity(chunks.iter().map(|c| c.1.len()).sum()),
        };
        lists.starts.push(0);
        for (lens, flat) in chunks {
            for l in lens {
                let last = *lists.starts.last().unwrap_or(&0);
                lists.starts.push(last + l);
            }
            lists.flat.extend_from_slice(&flat);
        }
        let mut at = cache.take().map(|v| v.at).unwrap_or_default();
        at.clear();
        at.extend_from_slice(positions);
        *cache = Some(Verlet {
            lists,
            at,
            radius,
            skin,
            built_k: k,
            failures,
        });
    }
    match cache {
        Some(v) => v,
        None => unreachable!("built above"),
    }
}

/// What the filtered pass found in the states it wrote, so that the next step (and the
/// metrics row before it) need not read every body again: their positions and velocities
/// (left in `Sim::positions` and `Sim::velocities`), the fastest speed, and the farthest any
/// drone is from where the neighbour lists the pass used were built. Only the passes change
/// the bodies, and each pass advances the step count, so a record is current when its `k` is
/// the step's.
#[derive(Debug, Clone, Copy)]
struct Written {
    /// The step the states are at.
    k: u64,
    /// The largest squared speed.
    speed2: f64,
    /// The largest squared distance from the build positions of the neighbour lists built
    /// at step `built_k` (infinite if a position is not a number).
    moved2: f64,
    built_k: u64,
}

/// The largest squared move since `v` was built, when `written` measured it against `v`.
fn moved_since(written: Option<Written>, v: &Verlet) -> Option<f64> {
    written.filter(|w| w.built_k == v.built_k).map(|w| w.moved2)
}

/// Leader–follower bookkeeping.
struct LeaderFollowing {
    formation: LeaderFollower,
    /// The fleet drone whose planned trajectory is the route.
    route: usize,
    /// The leader's state at the last comm steps (oldest first), for latency.
    history: std::collections::VecDeque<(f64, LeaderState)>,
    /// What each follower last received: the leader's state and its time stamp.
    received: Vec<Option<(f64, LeaderState)>>,
    /// The leader's heading (kept when it hovers) and turn rate.
    yaw: f64,
    yaw_rate: f64,
    /// Each follower's reference from the true leader state (for the formation error).
    ideal: Vec<Option<Reference>>,
    /// Each follower's reference from what it received (what it flies).
    flown: Vec<Option<Reference>>,
}

/// How fast the formation's heading may turn (rad/s): the leader yaws towards its direction
/// of travel at this rate, so a corner in its route swings the formation round smoothly
/// instead of teleporting every slot.
const LEADER_YAW_RATE: f64 = 0.5;

impl LeaderFollowing {
    /// The leader's state with its heading advanced by `dt` towards its direction of travel.
    fn leader_state(&self, b: &Body, yaw_prev: f64, dt: f64) -> LeaderState {
        let v = b.velocity;
        let speed = (v.x * v.x + v.y * v.y).sqrt();
        let want = if speed > 0.3 {
            v.y.atan2(v.x)
        } else {
            yaw_prev
        };
        let diff = (want - yaw_prev + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        let step = diff.clamp(-LEADER_YAW_RATE * dt, LEADER_YAW_RATE * dt);
        LeaderState {
            position: b.position,
            velocity: v,
            yaw: yaw_prev + step,
            yaw_rate: if dt > 0.0 { step / dt } else { 0.0 },
        }
    }
}

/// Holding still at `p`.
#[inline]
fn at_rest(p: Vec3) -> Reference {
    Reference {
        position: p,
        velocity: Vec3::zeros(),
        acceleration: Vec3::zeros(),
    }
}

fn reference(flight: &Flight, d: usize, t: f64) -> Option<Reference> {
    flight.routes.sample(d, t)
}

/// Behaviour weights, the mesh, and the states it last exchanged.
type BehaviourView<'a> = (
    &'a aeroswarm_control::formation::behaviour::Weights,
    &'a CommGraph,
    &'a [(Vec3, Vec3)],
);

/// What every drone's command needs at one step.
#[derive(Clone, Copy)]
struct StepContext<'a> {
    flight: &'a Flight,
    controller: &'a ControllerKind,
    seed: u64,
    t: f64,
    t_ref: f64,
    dt: f64,
    gps: f64,
    turb: f64,
    /// Steps between GPS fixes and between turbulence draws.
    gps_every: u64,
    turb_every: u64,
    /// The index of the fix and of the turbulence draw made at this step, if one is (set by
    /// [`StepContext::at_step`] with `k`, once per step rather than once per drone).
    gps_draw: Option<u64>,
    turb_draw: Option<u64>,
    mean_wind: Vec3,
    obstacles: &'a [aeroswarm_control::obstacles::Obstacle],
    /// References that replace the plan's (leader–follower followers, the route's leader).
    overrides: Option<&'a [Option<Reference>]>,
    /// Behaviour weights, the mesh and the states it last exchanged.
    behaviour: Option<BehaviourView<'a>>,
    /// No noise, overrides, behaviour or obstacles: a flying drone's command is its
    /// controller on the plan's reference.
    plain: bool,
}

impl StepContext<'_> {
    /// Drone `d`'s nominal command, its reference and the air velocity at it.
    #[inline(always)]
    fn command(
        &self,
        d: usize,
        ctl: &mut DroneCtl,
        carry: &mut Carry,
        b: &Body,
        status: Status,
    ) -> (Vec3, Reference, Vec3) {
        if self.plain && status == Status::Flying {
            let (a, reference) = self.plain_command(d, ctl, &mut carry.cursor, b);
            return (a, reference, self.mean_wind);
        }
        self.command_general(d, ctl, carry, b, status)
    }

    /// The common case in few instructions (`plain`, flying): the controller on the plan's
    /// reference and the true state. The air is `mean_wind`.
    #[inline(always)]
    fn plain_command(
        &self,
        d: usize,
        ctl: &mut DroneCtl,
        cursor: &mut u32,
        b: &Body,
    ) -> (Vec3, Reference) {
        let reference = self
            .flight
            .routes
            .sample_from(d, self.t_ref, cursor)
            .unwrap_or_else(|| at_rest(b.position));
        let measured = Measured {
            position: b.position,
            velocity: b.velocity,
        };
        let a = ctl.command(self.controller, &measured, &reference, self.dt);
        (a, reference)
    }

    /// [`StepContext::command`] with noise, overrides, behaviour and obstacles.
    #[inline(never)]
    fn command_general(
        &self,
        d: usize,
        ctl: &mut DroneCtl,
        carry: &mut Carry,
        b: &Body,
        status: Status,
    ) -> (Vec3, Reference, Vec3) {
        let (gps_noise, turbulence) = self.noise(d, carry);
        let measured = Measured {
            position: b.position + gps_noise,
            velocity: b.velocity,
        };
        let own = self.overrides.and_then(|o| o[d]);
        let reference = match (status, own) {
            (Status::Flying, Some(r)) => r,
            (Status::Flying, None) => self
                .flight
                .routes
                .sample_from(d, self.t_ref, &mut carry.cursor)
                .unwrap_or_else(|| at_rest(b.position)),
            (Status::Failed { at_s, from, .. }, _) => {
                // Straight down at 1 m/s from where it left the show.
                let z = (from.z - (self.t - at_s)).max(crate::dynamics::GROUND_Z);
                Reference {
                    position: Vec3::new(from.x, from.y, z),
                    velocity: Vec3::new(0.0, 0.0, if z > 0.0 { -1.0 } else { 0.0 }),
                    acceleration: Vec3::zeros(),
                }
            }
        };
        let mut a = match (self.behaviour, status) {
            (Some((w, mesh, seen)), Status::Flying) => {
                let nb: Vec<aeroswarm_control::formation::behaviour::Seen> = mesh
                    .neighbours
                    .get(d)
                    .map(|v| {
                        v.iter()
                            .map(|&j| aeroswarm_control::formation::behaviour::Seen {
                                position: seen[j as usize].0,
                                velocity: seen[j as usize].1,
                            })
                            .collect()
                    })
                    .unwrap_or_default();
                aeroswarm_control::formation::behaviour::acceleration(
                    w,
                    measured.position,
                    measured.velocity,
                    Some(reference.position),
                    &nb,
                )
            }
            _ => ctl.command(self.controller, &measured, &reference, self.dt),
        };
        if !self.obstacles.is_empty() {
            a += aeroswarm_control::obstacles::repulsion(
                self.obstacles,
                measured.position,
                3.0,
                5.0,
            );
        }
        (a, reference, self.mean_wind + turbulence)
    }

    /// Drone `d`'s GPS error and turbulence at this step: each is drawn every
    /// `gps_every` or `turb_every` steps (a GNSS fix, a turbulence sample) from the drone's
    /// own stream at that draw's index, and held in `carry` until the next; zeros without
    /// noise. Drawn in continuous time's terms, so that the noise's effect does not depend
    /// on the step: a white draw at every step would weigh less the shorter the step.
    #[inline(always)]
    fn noise(&self, d: usize, carry: &mut Carry) -> (Vec3, Vec3) {
        if let Some(fix) = self.gps_draw {
            let mut r = noise::at(self.seed, d as u64, fix);
            carry.gps = Vec3::from(noise::normal3(&mut r)) * self.gps;
        }
        if let Some(draw) = self.turb_draw {
            let stream = noise::channel::TURBULENCE + d as u64;
            let mut r = noise::at(self.seed, stream, draw);
            carry.turbulence = Vec3::from(noise::normal3(&mut r)) * self.turb;
        }
        (carry.gps, carry.turbulence)
    }

    /// This context at step `k` (time `t`, reference time `t_ref`, air `mean_wind`), with
    /// the step's noise draws.
    fn at_step(self, k: u64, t: f64, t_ref: f64, mean_wind: Vec3) -> Self {
        let draw =
            |sigma: f64, every: u64| (sigma > 0.0 && k.is_multiple_of(every)).then_some(k / every);
        StepContext {
            t,
            t_ref,
            mean_wind,
            gps_draw: draw(self.gps, self.gps_every),
            turb_draw: draw(self.turb, self.turb_every),
            ..self
        }
    }

    fn inputs<'r>(&self, a: Vec3, r: &'r Reference, wind: Vec3, status: Status) -> Inputs<'r> {
        cx_inputs(a, r, wind, status)
    }
}

/// Up to four drones stepped by `f` one at a time; the energies.
#[inline(always)]
fn each<F: Fn(&mut Body, &Inputs<'_>) -> f64>(
    f: &F,
    bs: &mut [Body],
    us: &[Inputs<'_>],
) -> [f64; 4] {
    let mut spent = [0.0; 4];
    for ((e, b), u) in spent.iter_mut().zip(bs).zip(us) {
        *e = f(b, u);
    }
    spent
}

/// Up to four drones `bs` (with `statuses`) through `advance4` on their planned command,
/// reference and air velocity; their energies grow by what it spent.
#[inline(always)]
fn step_packet<F4: Fn(&mut [Body], &[Inputs<'_>]) -> [f64; 4]>(
    advance4: &F4,
    planned: &[(Vec3, Reference, Vec3); 4],
    statuses: &[Status],
    bs: &mut [Body],
    es: &mut [f64],
) {
    let m = bs.len();
    let inputs: [Inputs<'_>; 4] = std::array::from_fn(|l| {
        // Spare lanes repeat the last drone; `advance4` reads only the first `m`.
        let l = l.min(m - 1);
        let (a, r, w) = &planned[l];
        cx_inputs(*a, r, *w, statuses[l])
    });
    for (e, spent) in es.iter_mut().zip(advance4(bs, &inputs[..m])) {
        *e += spent;
    }
}

/// One drone's step outside the plain case (noise, overrides, behaviour, obstacles, a failed
/// drone), kept out of line so that the plain loop stays small.
#[inline(never)]
fn general_step<F: Fn(&mut Body, &Inputs<'_>) -> f64>(
    cx: &StepContext<'_>,
    d: usize,
    ctl: &mut DroneCtl,
    carry: &mut Carry,
    b: &mut Body,
    status: Status,
    advance: &F,
) -> f64 {
    let (a, r, w) = cx.command(d, ctl, carry, b, status);
    advance(b, &cx.inputs(a, &r, w, status))
}

/// Steps between draws of a noise drawn at `rate_hz` with step `dt`: the whole number nearest
/// the draw's period, at least one (every step).
fn noise_every(rate_hz: f64, dt: f64) -> u64 {
    let steps = (1.0 / (rate_hz * dt)).round();
    if steps.is_finite() && steps >= 1.0 {
        steps as u64
    } else {
        1
    }
}

fn cx_inputs(a: Vec3, r: &Reference, wind: Vec3, status: Status) -> Inputs<'_> {
    Inputs {
        accel: a,
        yaw: 0.0,
        wind,
        reference: r,
        motors_off: matches!(
            status,
            Status::Failed {
                mode: FailureMode::Fall,
                ..
            }
        ),
    }
}

impl Sim {
    /// A run of `plan` (every drone at its planned start, at rest).
    pub fn new(plan: Plan, cfg: SimConfig) -> Result<Self, SimError> {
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
        let hover = match cfg.dynamics {
            DynamicsKind::Quadrotor(a) => a.mass_kg * aeroswarm_control::cascade::GRAVITY,
            _ => 0.0,
        };
        let bodies: Vec<Body> = (0..n)
            .map(|d| Body {
                position: plan.sample(d, 0.0).position,
                thrust_n: hover,
                ..Body::default()
            })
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

    /// Whether the next `steps` steps can run as one pass in which every thread advances its
    /// drones through all of them: no drone's command depends on another's (no filter, the
    /// plan's own references) and nothing happens to the fleet in between (no failure due).
    fn independent(&self, steps: u64) -> bool {
        let dt = self.cfg.dt_s;
        let (from, to) = (self.t() - 1e-6, (self.k + steps) as f64 * dt + 1e-6);
        self.cfg.safety.is_none()
            && self.cfg.strategy == Strategy::Plan
            && self.lf.is_none()
            && !self
                .cfg
                .faults
                .failures
                .iter()
                .any(|f| f.at_s >= from && f.at_s < to)
    }

    /// Advances `steps` steps: one, or several when [`Sim::independent`], in which case each
    /// drone goes through exactly the operations of as many single steps (the same results,
    /// bit for bit; a test compares) without a hand-over between threads at every step.
    fn advance(&mut self, steps: u64) {
        debug_assert!(steps == 1 || self.independent(steps));
        let t = self.t();
        let dt = self.cfg.dt_s;
        self.apply_failures(t);
        self.update_leader_following(t);
        self.update_structure(t);
        // Shared gust: Ornstein–Uhlenbeck, exact discretisation; one value per step.
        let w = self.cfg.faults.wind;
        let mut winds = Vec::with_capacity(steps as usize);
        for s in 0..steps {
            if w.gust_sigma > 0.0 {
                let mut r = noise::at(self.cfg.seed, noise::channel::GUST, self.k + s);
                let a = (-dt / w.gust_tau_s).exp();
                let sd = w.gust_sigma * (1.0 - a * a).sqrt();
                self.gust = self.gust * a + Vec3::from(noise::normal3(&mut r)) * sd;
            }
            winds.push(self.cfg.faults.mean_wind() + self.gust);
        }
        let mean_wind = winds[0];
        let (seed, k, gps, turb) = (
            self.cfg.seed,
            self.k,
            self.cfg.faults.gps_sigma_m,
            w.turbulence_sigma,
        );
        let clock = Instant::now();
        // Step `kk`'s time and reference time: the ideal model lands exactly on the reference
        // at the end of the step.
        let ideal = self.cfg.dynamics == DynamicsKind::Ideal;
        let times = |kk: u64| {
            let t = kk as f64 * dt;
            (t, if ideal { t + dt } else { t })
        };
        let t_ref = times(k).1;
        let flight = self
            .flight
            .read()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let overrides = match &self.cfg.strategy {
            Strategy::VirtualStructure { .. } => Some(self.structure.as_slice()),
            _ => self.lf.as_ref().map(|l| l.flown.as_slice()),
        };
        let behaviour = match &self.cfg.strategy {
            Strategy::Behaviour(w) => Some((w, &self.comm, self.seen.as_slice())),
            _ => None,
        };
        let obstacles = &self.cfg.faults.obstacles;
        let cx = StepContext {
            plain: gps <= 0.0
                && turb <= 0.0
                && overrides.is_none()
                && behaviour.is_none()
                && obstacles.is_empty(),
            flight: &flight,
            controller: &self.cfg.controller,
            seed,
            t,
            t_ref,
            dt,
            gps,
            turb,
            gps_every: noise_every(self.cfg.faults.gps_rate_hz, dt),
            turb_every: noise_every(w.turbulence_rate_hz, dt),
            gps_draw: None,
            turb_draw: None,
            mean_wind,
            obstacles,
            overrides,
            behaviour,
        }
        .at_step(k, t, t_ref, mean_wind);
        let model = Model::new(self.cfg.dynamics, dt);
        // Four drones at a time in the plain case of a block (see `lanes`).
        let on_lanes = steps > 1
            && cx.plain
            && lanes::supports(&self.cfg.dynamics, &self.cfg.controller)
            && self
                .status
                .iter()
                .enumerate()
                .all(|(d, s)| *s == Status::Flying && flight.routes.has(d));
        let t_refs: Vec<f64> = if on_lanes {
            (0..steps).map(|s| times(k + s).1).collect()
        } else {
            Vec::new()
        };
        let (dynamics, controller, routes) =
            (&self.cfg.dynamics, &self.cfg.controller, &flight.routes);
        let lanes_chunk = |first: usize,
                           ctls: &mut [DroneCtl],
                           carry: &mut [Carry],
                           bs: &mut [Body],
                           es: &mut [f64]| {
            // The lanes take the cursors alone (a plain run has no noise to hold).
            let mut curs: Vec<u32> = carry.iter().map(|c| c.cursor).collect();
            // The PID's integral is the controller's state; tracking has none.
            let mut states: Vec<Vec3> = ctls
                .iter()
                .map(|x| match x {
                    DroneCtl::Pid(i) => *i,
                    _ => Vec3::zeros(),
                })
                .collect();
            lanes::run_chunk(
                dynamics,
                controller,
                &model,
                routes,
                first,
                &t_refs,
                bs,
                &mut states,
                &mut curs,
                es,
            );
            for (c, cursor) in carry.iter_mut().zip(curs) {
                c.cursor = cursor;
            }
            for (x, s) in ctls.iter_mut().zip(states) {
                if let DroneCtl::Pid(i) = x {
                    *i = s;
                }
            }
        };
        // The model is picked once per step, so that the loops below are compiled for it.
        macro_rules! passes {
            ($advance:expr, $advance4:expr) => {{
                let (advance, advance4) = ($advance, $advance4);
                // Whether the model steps four drones at a time (`advance4`) faster than one.
                let packed = matches!(self.cfg.dynamics, DynamicsKind::Quadrotor(_));
                let Some(sp) = self.cfg.safety else {
                    // Without the filter a drone's command depends on itself alone: one fused pass.
                    let status = &self.status;
                    // A plain loop per chunk, which the compiler keeps in registers, rather
                    // than a call per drone; one chunk per thread, since a drone-step here is
                    // a few tens of nanoseconds and every hand-off costs microseconds. Drones
                    // are independent, so the chunking does not change the result.
                    let per_thread = self.bodies.len().div_ceil(rayon::current_num_threads());
                    let chunk = if steps > 1 {
                        // A block pays one hand-off for all its steps, so a small fleet is
                        // split too; each task then works on its own copy of its drones, or
                        // the chunks' borders would share cache lines written at every step
                        // (false sharing, which undoes the split for small fleets).
                        BLOCK_PAR_MIN.max(per_thread)
                    } else {
                        PAR_MIN.max(per_thread)
                    };
                    // One chunk through every step of the block, a step at a time (the chunk
                    // stays in cache from one step to the next).
                    let run_chunk = |c: usize,
                                     ctls: &mut [DroneCtl],
                                     curs: &mut [Carry],
                                     bs: &mut [Body],
                                     es: &mut [f64]| {
                        for (s, &wind) in winds.iter().enumerate() {
                            let kk = k + s as u64;
                            let (t, t_ref) = times(kk);
                            let cx = cx.at_step(kk, t, t_ref, wind);
                            if packed {
                                // Four drones at a time through the model (the quadrotor's
                                // lanes); each lane is its own drone, so the grouping changes
                                // nothing.
                                let n = bs.len();
                                let mut o = 0;
                                while o < n {
                                    let m = (n - o).min(4);
                                    let mut planned =
                                        [(Vec3::zeros(), at_rest(Vec3::zeros()), Vec3::zeros()); 4];
                                    for (l, p) in planned.iter_mut().enumerate().take(m) {
                                        let d = c * chunk + o + l;
                                        let (ctl, cur) = (&mut ctls[o + l], &mut curs[o + l]);
                                        *p = cx.command(d, ctl, cur, &bs[o + l], status[d]);
                                    }
                                    let first = c * chunk + o;
                                    step_packet(
                                        &advance4,
                                        &planned,
                                        &status[first..first + m],
                                        &mut bs[o..o + m],
                                        &mut es[o..o + m],
                                    );
                                    o += m;
                                }
                                continue;
                            }
                            let drones = ctls.iter_mut().zip(curs.iter_mut()).zip(bs.iter_mut());
                            for (o, ((ctl, cur), b)) in drones.enumerate() {
                                let d = c * chunk + o;
                                let e = &mut es[o];
                                if cx.plain && status[d] == Status::Flying {
                                    let (a, r) = cx.plain_command(d, ctl, &mut cur.cursor, b);
                                    let u = cx_inputs(a, &r, cx.mean_wind, Status::Flying);
                                    *e += advance(b, &u);
                                    continue;
                                }
                                *e += general_step(&cx, d, ctl, cur, b, status[d], &advance);
                            }
                        }
                    };
                    self.controllers
                        .par_chunks_mut(chunk)
                        .zip(self.carry.par_chunks_mut(chunk))
                        .zip(self.bodies.par_chunks_mut(chunk))
                        .zip(self.energy.par_chunks_mut(chunk))
                        .enumerate()
                        .for_each(|(c, (((ctls, curs), bs), es))| {
                            if on_lanes {
                                return lanes_chunk(c * chunk, ctls, curs, bs, es);
                            }
                            if steps == 1 {
                                return run_chunk(c, ctls, curs, bs, es);
                            }
                            let mut own_ctls: Vec<DroneCtl> = ctls
                                .iter_mut()
                                .map(|x| std::mem::replace(x, DroneCtl::Track))
                                .collect();
                            let (mut own_curs, mut own_bs, mut own_es) =
                                (curs.to_vec(), bs.to_vec(), es.to_vec());
                            run_chunk(c, &mut own_ctls, &mut own_curs, &mut own_bs, &mut own_es);
                            for (x, own) in ctls.iter_mut().zip(own_ctls) {
                                *x = own;
                            }
                            curs.copy_from_slice(&own_curs);
                            bs.copy_from_slice(&own_bs);
                            es.copy_from_slice(&own_es);
                        });
                    drop(flight);
                    self.compute_s = clock.elapsed().as_secs_f64() / steps as f64;
                    self.safety_active = 0;
                    self.k += steps;
                    self.lane_blocks += u64::from(on_lanes);
                    return;
                };
                // With the filter a drone's command depends on its neighbours' states, so the pass
                // reads this step's states and writes the next ones into a second buffer: one fused
                // pass (command, filter, dynamics) per drone, the same result in any order.
                debug_assert_eq!(steps, 1, "the filter couples drones: one step at a time");
                let sp = SafetyParams {
                    accel_max: sp.accel_max.min(self.cfg.dynamics.accel_capability()),
                    separation: match self.cfg.strategy {
                        Strategy::Plan | Strategy::VirtualStructure { .. } => {
                            sp.separation.scaled_by(self.cfg.filter_fraction_on_plan)
                        }
                        Strategy::LeaderFollower { .. } | Strategy::Behaviour(_) => sp.separation,
                    },
                    ..sp
                };
                let written = self.written.filter(|w| w.k == self.k);
                let mut positions = std::mem::take(&mut self.positions);
                let mut velocities = std::mem::take(&mut self.velocities);
                // The fastest speed is the square root of the largest squared speed, bit
                // for bit (the square root is correctly rounded and monotonic).
                let top_speed = match written {
                    Some(w) => w.speed2.sqrt(),
                    None => {
                        self.bodies
                            .par_iter()
                            .map(|b| b.position)
                            .collect_into_vec(&mut positions);
                        self.bodies
                            .par_iter()
                            .map(|b| b.velocity)
                            .collect_into_vec(&mut velocities);
                        self.bodies
                            .par_iter()
                            .map(|b| b.velocity.norm())
                            .reduce(|| 0.0, f64::max)
                    }
                };
                let v_close = 2.0 * top_speed;
                let radius = sensing_radius(&sp, v_close).min(4.0 * sp.separation.max_m() + 20.0);
                let verlet = verlet_lists(
                    &mut self.verlet,
                    &positions,
                    radius,
                    v_close * VERLET_EVERY as f64 * dt,
                    (self.k, self.failures.len()),
                    written,
                );
                let (lists, built_at, built_k) = (&verlet.lists, &verlet.at, verlet.built_k);
                let mut next_positions = std::mem::take(&mut self.next_positions);
                next_positions.resize(self.bodies.len(), Vec3::zeros());
                let mut next_velocities = std::mem::take(&mut self.next_velocities);
                next_velocities.resize(self.bodies.len(), Vec3::zeros());
                let (velocities_ref, airborne) = (&velocities, &self.airborne);
                debug_assert!(
                    airborne
                        .iter()
                        .zip(&self.status)
                        .all(|(a, s)| *a == (*s == Status::Flying)),
                    "`airborne` is kept with `status`"
                );
                let bodies = &self.bodies;
                let status = &self.status;
                let obstacles = &self.cfg.faults.obstacles;
                let margin = self.cfg.faults.obstacle_margin_m;
                let positions_ref = &positions;
                let reach = PairReach::new(&sp, radius);
                self.next.resize(bodies.len(), Body::default());
                // Packets of four drones, which the quadrotor's model steps side by side (the
                // packets are fixed by drone index, so the thread count changes nothing).
                // Each packet also reports its drones' next positions, largest squared speed
                // and move from the lists' build positions (see `Written`).
                let (active, speed2, moved2) = self
                    .controllers
                    .par_chunks_mut(4)
                    .zip(self.carry.par_chunks_mut(4))
                    .zip(self.next.par_chunks_mut(4))
                    .zip(self.energy.par_chunks_mut(4))
                    .zip(
                        next_positions
                            .par_chunks_mut(4)
                            .zip(next_velocities.par_chunks_mut(4)),
                    )
                    .enumerate()
                    .with_min_len(PAR_MIN / 4)
                    .map_init(
                        // Per task: the neighbours' and the QP's rows, and the packet's
                        // planned commands (each packet writes the lanes it reads).
                        || {
                            let planned =
                                [(Vec3::zeros(), at_rest(Vec3::zeros()), Vec3::zeros()); 4];
                            (Vec::new(), Vec::new(), planned)
                        },
                        |(nbs, rows, planned), (c, ((((ctls, curs), nexts), es), (ps, vs)))| {
                            let mut active = 0;
                            for (l, (ctl, cur)) in ctls.iter_mut().zip(curs.iter_mut()).enumerate()
                            {
                                let d = 4 * c + l;
                                let b = &bodies[d];
                                let (a, r, w) = cx.command(d, ctl, cur, b, status[d]);
                                let a = if status[d] == Status::Flying {
                                    nbs.clear();
                                    for &j in lists.neighbours(d) {
                                        let j = j as usize;
                                        if airborne[j]
                                            && reach.covers(
                                                (positions_ref[j] - b.position).norm_squared(),
                                                (velocities_ref[j] - b.velocity).norm_squared(),
                                            )
                                        {
                                            nbs.push(Neighbour {
                                                position: positions_ref[j],
                                                velocity: velocities_ref[j],
                                                accel_max: sp.accel_max,
                                                keep_m: sp
                                                    .separation
                                                    .along(&(b.position - positions_ref[j])),
                                            });
                                        }
                                    }
                                    for o in obstacles {
                                        let (q, clearance) = o.nearest(b.position);
                                        if clearance < radius {
                                            nbs.push(Neighbour {
                                                position: q,
                                                velocity: Vec3::zeros(),
                                                accel_max: 0.0,
                                                keep_m: margin,
                                            });
                                        }
                                    }
                                    let (a2, on) =
                                        filter(&sp, b.position, b.velocity, a, nbs, rows);
                                    active += usize::from(on);
                                    a2
                                } else {
                                    a
                                };
                                planned[l] = (a, r, w);
                                nexts[l] = *b;
                            }
                            let first = 4 * c;
                            let statuses = &status[first..first + nexts.len()];
                            step_packet(&advance4, planned, statuses, nexts, es);
                            let (mut speed2, mut moved2) = (0.0f64, 0.0f64);
                            let states = ps.iter_mut().zip(vs.iter_mut()).zip(nexts.iter());
                            for (l, ((p, v), b)) in states.enumerate() {
                                (*p, *v) = (b.position, b.velocity);
                                speed2 = speed2.max(b.velocity.norm_squared());
                                // A NaN position must fail the lists' check, as it does
                                // there (`max` would drop it).
                                let d2 = (b.position - built_at[first + l]).norm_squared();
                                moved2 = moved2.max(if d2.is_nan() { f64::INFINITY } else { d2 });
                            }
                            (active, speed2, moved2)
                        },
                    )
                    .reduce(
                        || (0, 0.0, 0.0),
                        |a, b| (a.0 + b.0, a.1.max(b.1), a.2.max(b.2)),
                    );
                drop(flight);
                std::mem::swap(&mut self.bodies, &mut self.next);
                self.safety_active = active;
                self.positions = next_positions;
                self.next_positions = positions;
                self.velocities = next_velocities;
                self.next_velocities = velocities;
                self.compute_s = clock.elapsed().as_secs_f64();
                self.k += 1;
                // (A NaN speed is dropped by `max` here as by the fleet-wide maximum.)
                self.written = Some(Written {
                    k: self.k,
                    speed2,
                    moved2,
                    built_k,
                });
            }};
        }
        match self.cfg.dynamics {
            DynamicsKind::Ideal => passes!(
                |b: &mut Body, u: &Inputs<'_>| model.step_ideal(b, u),
                |bs: &mut [Body], us: &[Inputs<'_>]| each(&|b, u| model.step_ideal(b, u), bs, us)
            ),
            DynamicsKind::PointMass { v_max, a_max } => passes!(
                |b: &mut Body, u: &Inputs<'_>| model.step_point_mass(b, u, v_max, a_max),
                |bs: &mut [Body], us: &[Inputs<'_>]| each(
                    &|b, u| model.step_point_mass(b, u, v_max, a_max),
                    bs,
                    us
                )
            ),
            DynamicsKind::Quadrotor(af) => passes!(
                |b: &mut Body, u: &Inputs<'_>| model.step_quadrotor(b, u, &af),
                |bs: &mut [Body], us: &[Inputs<'_>]| model.step_quadrotors(bs, us, &af)
            ),
        }
    }

    /// Leader–follower: the leader's route reference, and every follower's reference from the
    /// true leader state (for the error metric) and from what it received (what it flies).
    fn update_leader_following(&mut self, t: f64) {
        let Some(lf) = self.lf.as_mut() else {
            return;
        };
        let leader = lf.formation.leader;
        if self.status[leader] != Status::Flying {
            // Promotion: the follower nearest the leader's slot takes over its route.
            let Some(new) = lf.formation.promote() else {
                return;
            };
            self.promotions.push((t, new));
            lf.received.iter_mut().for_each(|r| *r = None);
            lf.history.clear();
        }
        let leader = lf.formation.leader;
        let flight = self
            .flight
            .read()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let route = flight.index[lf.route]
            .map(|i| flight.plan.sample(i, t))
            .map(|s| Reference {
                position: s.position,
                velocity: s.velocity,
                acceleration: s.acceleration,
            });
        drop(flight);
        let truth = lf.leader_state(&self.bodies[leader], lf.yaw, self.cfg.dt_s);
        lf.yaw = truth.yaw;
        lf.yaw_rate = truth.yaw_rate;
        for d in 0..self.bodies.len() {
            lf.ideal[d] = None;
            lf.flown[d] = None;
        }
        lf.ideal[leader] = route;
        lf.flown[leader] = route;
        // Commands use what arrived; dead reckoning covers the time since it was sent.
        for (id, _) in lf.formation.followers.clone() {
            lf.ideal[id] = lf.formation.reference(id, &truth);
            lf.flown[id] = match lf.received[id] {
                Some((stamp, s)) => {
                    // Dead reckoning for at most 1 s; older news is held, not extrapolated.
                    let age = (t - stamp).clamp(0.0, 1.0);
                    let guess = LeaderState {
                        position: s.position + s.velocity * age,
                        yaw: s.yaw + s.yaw_rate * age,
                        ..s
                    };
                    lf.formation.reference(id, &guess)
                }
                // Nothing yet: hold position.
                None => Some(Reference {
                    position: self.bodies[id].position,
                    velocity: Vec3::zeros(),
                    acceleration: Vec3::zeros(),
                }),
            };
        }
    }

    /// Virtual structure: every flying drone's planned state, rotated about the fleet's
    /// planned centroid by `ω t`, with the velocity and acceleration of the rotating frame.
    fn update_structure(&mut self, t: f64) {
        let Strategy::VirtualStructure { yaw_rate_rad_s: w } = self.cfg.strategy else {
            return;
        };
        let flight = self
            .flight
            .read()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let refs: Vec<Option<Reference>> = (0..self.bodies.len())
            .map(|d| {
                (self.status[d] == Status::Flying)
                    .then(|| reference(&flight, d, t))
                    .flatten()
            })
            .collect();
        drop(flight);
        let live: Vec<&Reference> = refs.iter().flatten().collect();
        if live.is_empty() {
            self.structure = refs;
            return;
        }
        let k = live.len() as f64;
        let sum =
            |f: &dyn Fn(&Reference) -> Vec3| live.iter().fold(Vec3::zeros(), |a, r| a + f(r)) / k;
        let (c, cv, ca) = (
            sum(&|r| r.position),
            sum(&|r| r.velocity),
            sum(&|r| r.acceleration),
        );
        let yaw = w * t;
        let rot = |v: Vec3| aeroswarm_control::formation::rotate_z(v, yaw);
        let om = Vec3::new(0.0, 0.0, w);
        self.structure = refs
            .into_iter()
            .map(|r| {
                r.map(|r| {
                    let rp = rot(r.position - c);
                    let rv = rot(r.velocity - cv);
                    Reference {
                        position: c + rp,
                        velocity: cv + rv + om.cross(&rp),
                        acceleration: ca
                            + rot(r.acceleration - ca)
                            + om.cross(&rv) * 2.0
                            + om.cross(&om.cross(&rp)),
                    }
                })
            })
            .collect();
    }

    /// At a comm step: the leader broadcasts; each follower in range receives the state sent
    /// `latency` ago unless the message is lost.
    fn deliver_leader_state(&mut self, t: f64, up: &[bool]) {
        let Some(lf) = self.lf.as_mut() else {
            return;
        };
        let leader = lf.formation.leader;
        // The heading and turn rate broadcast are the ones the leader holds now.
        let state = LeaderState {
            yaw_rate: lf.yaw_rate,
            ..lf.leader_state(&self.bodies[leader], lf.yaw, 0.0)
        };
        lf.history.push_back((t, state));
        let latency = self.cfg.faults.comm.latency_s;
        while lf.history.len() > 1 && lf.history[1].0 <= t - latency + 1e-9 {
            lf.history.pop_front();
        }
        let Some(&(stamp, sent)) = lf.history.front() else {
            return;
        };
        if stamp > t - latency + 1e-9 || !up[leader] {
            return;
        }
        // Multi-hop: the leader's state floods the communication graph one hop per comm
        // step (a mesh relays it), every link subject to loss; each drone keeps the freshest.
        let mut next = lf.received.clone();
        next[leader] = Some((stamp, sent));
        for (id, nb) in self.comm.neighbours.iter().enumerate() {
            if !up[id] || id == leader {
                continue;
            }
            let mut r = noise::at(self.cfg.seed, noise::channel::LEADER + id as u64, self.k);
            for &j in nb {
                let heard = if j as usize == leader {
                    Some((stamp, sent))
                } else {
                    lf.received[j as usize]
                };
                let lost = noise::uniform(&mut r) < self.cfg.faults.comm.loss;
                if let Some(h) = heard
                    && !lost
                    && next[id].is_none_or(|mine| mine.0 < h.0)
                {
                    next[id] = Some(h);
                }
            }
        }
        lf.received = next;
    }

    fn apply_failures(&mut self, t: f64) {
        let dt = self.cfg.dt_s;
        let due: Vec<_> = self
            .cfg
            .faults
            .failures
            .iter()
            .filter(|f| f.at_s >= t - 1e-9 && f.at_s < t + dt - 1e-9)
            .copied()
            .collect();
        for f in due {
            if self.status[f.drone] != Status::Flying {
                continue;
            }
            self.status[f.drone] = Status::Failed {
                mode: f.mode,
                at_s: t,
                from: self.bodies[f.drone].position,
            };
            self.airborne[f.drone] = false;
            let outcome = self.gap_fill(f.drone, t);
            self.failures.push(FailureEvent {
                drone: f.drone,
                at_s: t,
                mode: match f.mode {
                    FailureMode::Fall => "fall".into(),
                    FailureMode::Land => "land".into(),
                },
                gapfill: outcome,
            });
        }
    }

    /// Replans the rest of the show without `drone` within the envelope; returns what happened.
    fn gap_fill(&mut self, drone: usize, t: f64) -> GapFillOutcome {
        let mut f = self
            .flight
            .write()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if !self.cfg.gapfill {
            f.index[drone] = None;
            f.relayout();
            return GapFillOutcome::Off;
        }
        let Some(lost) = f.index[drone] else {
            return GapFillOutcome::NotInPlan;
        };
        let input = ReplanInput {
            lost,
            at_s: t,
            envelope: self.cfg.envelope.clone(),
        };
        match replan(&f.plan, &input) {
            Ok(r) => {
                let cert = aeroswarm_plan::certify(&r.plan, &self.cfg.envelope);
                // New plan index of each old plan drone.
                let mut new_of_old = vec![None; f.plan.segments.len()];
                for (new, &old) in r.original_ids.iter().enumerate() {
                    new_of_old[old] = Some(new);
                }
                f.index = f
                    .index
                    .iter()
                    .map(|i| i.and_then(|i| new_of_old[i]))
                    .collect();
                f.plan = Arc::new(r.plan);
                f.relayout();
                GapFillOutcome::Replanned {
                    from_s: r.from_s,
                    certified: cert.certified,
                    violations: cert.violation_count,
                }
            }
            Err(e) => {
                f.index[drone] = None;
                f.relayout();
                GapFillOutcome::Failed {
                    reason: e.to_string(),
                }
            }
        }
    }

    /// The flying pair with the smallest clearance in the envelope's separation: its centre
    /// distance and drones, and the clearance. For a sphere that is the closest pair (read off
    /// the filter's lists when they hold it); for a downwash ellipsoid it is the closest pair
    /// with heights scaled by `horizontal / vertical`, where the ellipsoid is a sphere.
    fn closest_by_clearance(
        &self,
        positions: &[Vec3],
        flying: &[bool],
        ids: &[usize],
        written: Option<Written>,
    ) -> (Option<(f64, usize, usize)>, f64) {
        let sep = self.cfg.envelope.separation;
        if sep.is_sphere() {
            let closest = self.closest_flying(positions, flying, written).or_else(|| {
                let pts: Vec<Vec3> = ids.iter().map(|&d| positions[d]).collect();
                aeroswarm_types::spatial::closest_pair(&pts)
                    .map(|c| (c.distance_m, ids[c.a], ids[c.b]))
            });
            let clearance = closest.map_or(f64::INFINITY, |c| c.0 / sep.horizontal_m);
            return (closest, clearance);
        }
        let k = sep.vertical_scale();
        let pts: Vec<Vec3> = ids
            .iter()
            .map(|&d| {
                let p = positions[d];
                Vec3::new(p.x, p.y, p.z * k)
            })
            .collect();
        match aeroswarm_types::spatial::closest_pair(&pts) {
            Some(c) => {
                let (a, b) = (ids[c.a], ids[c.b]);
                let d = positions[a] - positions[b];
                (Some((d.norm(), a, b)), sep.clearance(&d))
            }
            None => (None, f64::INFINITY),
        }
    }

    /// The closest pair of flying drones read off the safety filter's neighbour lists, when
    /// they hold it: the lists must still be valid at the current positions (no drone has
    /// moved more than half the skin since they were built, so they contain every pair
    /// within their radius) and the closest listed pair must be within that radius. `None`
    /// otherwise (no filter, stale lists, a sparse fleet): the caller searches the grid.
    /// `written` is the last filtered pass's record, when it wrote `positions`.
    fn closest_flying(
        &self,
        positions: &[Vec3],
        flying: &[bool],
        written: Option<Written>,
    ) -> Option<(f64, usize, usize)> {
        let v = self.verlet.as_ref()?;
        if !v.holds(positions, self.failures.len(), moved_since(written, v)) {
            return None;
        }
        // The least (squared distance, i, j): the same pair whatever the thread count (a
        // chunk keeps its first least pair, in the order of `i` and of the lists).
        let best = positions
            .par_chunks(PAR_MIN)
            .enumerate()
            .filter_map(|(c, chunk)| {
                let mut best: Option<(f64, usize, usize)> = None;
                for (o, p) in chunk.iter().enumerate() {
                    let i = c * PAR_MIN + o;
                    if !flying[i] {
                        continue;
                    }
                    for &j in v.lists.neighbours(i) {
                        let j = j as usize;
                        if j > i && flying[j] {
                            let d2 = (positions[j] - p).norm_squared();
                            if best.is_none_or(|b| d2.total_cmp(&b.0).is_lt()) {
                                best = Some((d2, i, j));
                            }
                        }
                    }
                }
                best
            })
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)))?;
        (best.0 <= v.radius * v.radius).then(|| (best.0.sqrt(), best.1, best.2))
    }

    fn metrics(&mut self) -> MetricRow {
        let t = self.t();
        let flying = self.flying();
        let flight = self
            .flight
            .read()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let ideal = match self.cfg.strategy {
            Strategy::VirtualStructure { .. } if !self.structure.is_empty() => {
                Some(self.structure.as_slice())
            }
            _ => self.lf.as_ref().map(|l| l.ideal.as_slice()),
        };
        let errors: Vec<f64> = (0..self.bodies.len())
            .into_par_iter()
            .map(|d| {
                if !flying[d] {
                    return f64::NAN;
                }
                ideal
                    .and_then(|v| v[d])
                    .or_else(|| reference(&flight, d, t))
                    .map_or(f64::NAN, |r| (r.position - self.bodies[d].position).norm())
            })
            .collect();
        drop(flight);
        let live: Vec<f64> = errors.iter().copied().filter(|e| e.is_finite()).collect();
        let ids: Vec<usize> = (0..self.bodies.len()).filter(|&d| flying[d]).collect();
        // The filtered pass left the positions (and how far they are from the neighbour
        // lists' build positions) when it wrote these states.
        let written = self.written.filter(|w| w.k == self.k);
        let positions: Vec<Vec3> = if written.is_some() {
            std::mem::take(&mut self.positions)
        } else {
            self.bodies.par_iter().map(|b| b.position).collect()
        };
        let (closest, clearance) = self.closest_by_clearance(&positions, &flying, &ids, written);
        let min_d = closest.map_or(f64::INFINITY, |c| c.0);
        if let Some((distance_m, a, b)) = closest
            && clearance < self.closest.clearance
        {
            self.closest = Closest {
                distance_m,
                clearance,
                t_s: t,
                drones: [a, b],
            };
        }
        // Communication: every flying drone broadcasts its state to those in range.
        let up: Vec<bool> = (0..positions.len())
            .map(|d| flying[d] && !self.cfg.faults.link_down(d, t))
            .collect();
        let range = self.cfg.faults.comm.range_m;
        // The neighbour lists only for the strategies that act on what the mesh delivers;
        // the others need only the counts.
        let stats = if self.lf.is_some() || matches!(self.cfg.strategy, Strategy::Behaviour(_)) {
            self.comm = CommGraph::build(&positions, &up, range);
            self.comm.stats(&up)
        } else {
            self.counter.stats(&positions, &up, range)
        };
        self.deliver_leader_state(t, &up);
        if matches!(self.cfg.strategy, Strategy::Behaviour(_)) {
            self.seen = self
                .bodies
                .iter()
                .map(|b| (b.position, b.velocity))
                .collect();
        }
        // Every link carries one state message per comm step; each is lost with probability
        // `loss`, so a sender's losses are binomial in its links.
        let loss = self.cfg.faults.comm.loss;
        let (seed, k) = (self.cfg.seed, self.k);
        let (delivered, lost): (u64, u64) = stats
            .degree
            .par_iter()
            .enumerate()
            .map(|(i, &deg)| {
                let deg = deg as u64;
                if loss <= 0.0 || deg == 0 {
                    return (deg, 0);
                }
                let mut r = noise::at(seed, noise::channel::LINKS + i as u64, k);
                let lost = rand_distr::Binomial::new(deg, loss.min(1.0))
                    .map_or(0, |b| rand_distr::Distribution::sample(&b, &mut r));
                (deg - lost, lost)
            })
            .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
        self.delivered += delivered;
        self.lost += lost;
        // Drones that fly with their link down are islands of their own.
        let islands = (0..positions.len())
            .filter(|&d| flying[d] && !up[d])
            .count();
        self.positions = positions;
        let speeds: f64 = ids.iter().map(|&d| self.bodies[d].velocity.norm()).sum();
        let obstacle_clearance_m = ids
            .iter()
            .flat_map(|&d| {
                let p = self.bodies[d].position;
                self.cfg
                    .faults
                    .obstacles
                    .iter()
                    .map(move |o| o.nearest(p).1)
            })
            .fold(f64::INFINITY, f64::min);
        MetricRow {
            t_s: t,
            formation_error_mean_m: if live.is_empty() {
                0.0
            } else {
                live.iter().sum::<f64>() / live.len() as f64
            },
            formation_error_max_m: live.iter().copied().fold(0.0, f64::max),
            min_distance_m: min_d,
            mean_speed_mps: if ids.is_empty() {
                0.0
            } else {
                speeds / ids.len() as f64
            },
            energy_j: self.energy.iter().sum(),
            comm_links: stats.links,
            comm_delivered: delivered,
            comm_lost: lost,
            comm_bytes: delivered * crate::metrics::STATE_MESSAGE_BYTES,
            comm_components: stats.components + islands,
            safety_active: self.safety_active,
            compute_ms: self.compute_s * 1e3,
            flying: ids.len(),
            obstacle_clearance_m,
        }
    }

    fn report(&self, wall_s: f64) -> Report {
        let n = self.bodies.len();
        let last = self.rows.last().copied().unwrap_or_default();
        Report {
            drones: n,
            steps: self.k,
            dt_s: self.cfg.dt_s,
            duration_s: self.t(),
            wall_s,
            drone_steps_per_s: (n as f64 * self.k as f64) / wall_s.max(1e-9),
            setup: serde_json::json!({
                "dynamics": self.cfg.dynamics,
                "controller": self.cfg.controller,
                "safety_filter": self.cfg.safety,
                "faults": self.cfg.faults,
                "seed": self.cfg.seed,
                "gapfill": self.cfg.gapfill,
                "strategy": self.cfg.strategy,
                "frame": "ENU (x east, y north, z up), metres, seconds, radians",
            }),
            separation: self.cfg.envelope.separation,
            closest: self.closest,
            separation_kept: self.closest.clearance >= 1.0,
            metrics: column_stats(&self.rows),
            final_error_max_m: last.formation_error_max_m,
            failures: self.failures.clone(),
            promotions: self.promotions.clone(),
        }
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
