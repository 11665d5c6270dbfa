//! The stepping paths. [`Sim::advance`] runs one step with the safety filter (every drone
//! reads this step's states and writes the next), one plain step, or a block of steps in one
//! parallel pass; drones go four at a time on SIMD lanes where they can. Every path performs
//! the same operations per drone (see the parent module for why, and the tests that prove it).

use super::*;

/// Holding still at `p`.
#[inline]
pub(super) fn at_rest(p: Vec3) -> Reference {
    Reference {
        position: p,
        velocity: Vec3::zeros(),
        acceleration: Vec3::zeros(),
    }
}

pub(super) fn reference(flight: &Flight, d: usize, t: f64) -> Option<Reference> {
    flight.routes.sample(d, t)
}

/// Behaviour weights, the mesh, and the states it last exchanged.
pub(super) type BehaviourView<'a> = (
    &'a aeroswarm_control::formation::behaviour::Weights,
    &'a CommGraph,
    &'a [(Vec3, Vec3)],
);

/// What every drone's command needs at one step.
#[derive(Clone, Copy)]
pub(super) struct StepContext<'a> {
    pub(super) flight: &'a Flight,
    pub(super) controller: &'a ControllerKind,
    pub(super) seed: u64,
    pub(super) t: f64,
    pub(super) t_ref: f64,
    pub(super) dt: f64,
    pub(super) gps: f64,
    pub(super) turb: f64,
    /// Steps between GPS fixes and between turbulence draws.
    pub(super) gps_every: u64,
    pub(super) turb_every: u64,
    /// The index of the fix and of the turbulence draw made at this step, if one is (set by
    /// [`StepContext::at_step`] with `k`, once per step rather than once per drone).
    pub(super) gps_draw: Option<u64>,
    pub(super) turb_draw: Option<u64>,
    pub(super) mean_wind: Vec3,
    pub(super) obstacles: &'a [aeroswarm_control::obstacles::Obstacle],
    /// References that replace the plan's (leader–follower followers, the route's leader).
    pub(super) overrides: Option<&'a [Option<Reference>]>,
    /// Behaviour weights, the mesh and the states it last exchanged.
    pub(super) behaviour: Option<BehaviourView<'a>>,
    /// No noise, overrides, behaviour or obstacles: a flying drone's command is its
    /// controller on the plan's reference.
    pub(super) plain: bool,
}

impl StepContext<'_> {
    /// Drone `d`'s nominal command, its reference and the air velocity at it.
    #[inline(always)]
    pub(super) fn command(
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
    pub(super) fn plain_command(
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
    pub(super) fn command_general(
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
    pub(super) fn noise(&self, d: usize, carry: &mut Carry) -> (Vec3, Vec3) {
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
    pub(super) fn at_step(self, k: u64, t: f64, t_ref: f64, mean_wind: Vec3) -> Self {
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

    pub(super) fn inputs<'r>(
        &self,
        a: Vec3,
        r: &'r Reference,
        wind: Vec3,
        status: Status,
    ) -> Inputs<'r> {
        cx_inputs(a, r, wind, status)
    }
}

/// Up to four drones stepped by `f` one at a time; the energies.
#[inline(always)]
pub(super) fn each<F: Fn(&mut Body, &Inputs<'_>) -> f64>(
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
pub(super) fn step_packet<F4: Fn(&mut [Body], &[Inputs<'_>]) -> [f64; 4]>(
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
pub(super) fn general_step<F: Fn(&mut Body, &Inputs<'_>) -> f64>(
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
pub(super) fn noise_every(rate_hz: f64, dt: f64) -> u64 {
    let steps = (1.0 / (rate_hz * dt)).round();
    if steps.is_finite() && steps >= 1.0 {
        steps as u64
    } else {
        1
    }
}

pub(super) fn cx_inputs(a: Vec3, r: &Reference, wind: Vec3, status: Status) -> Inputs<'_> {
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
    /// Whether the next `steps` steps can run as one pass in which every thread advances its
    /// drones through all of them: no drone's command depends on another's (no filter, the
    /// plan's own references) and nothing happens to the fleet in between (no failure due).
    pub(super) fn independent(&self, steps: u64) -> bool {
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
    pub(super) fn advance(&mut self, steps: u64) {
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
}
