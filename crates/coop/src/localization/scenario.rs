//! A simulated team for evaluating the filters: robots driving smooth unicycle paths in a
//! square arena, noisy odometry, relative measurements of their nearest neighbours within
//! sensor range, absolute fixes on some robots, optional outliers, and broadcast estimates that
//! may be lost. Every draw comes from one seeded generator, so a scenario is reproducible.

use nalgebra::Matrix2;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_distr::{Distribution, StandardNormal, Uniform};

use super::central::CentralEkf;
use super::distributed::LocalFilter;
use super::model::{Cov, Measurement, ProcessNoise, State, gate_2dof, observe, predict, wrap};

/// Which relative measurement robots take.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Relative {
    /// Range and bearing.
    RangeBearing,
    /// Position in the observer's frame.
    RelativePosition,
}

/// A localization scenario (every field has a default; see `docs/coordination.md`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// Robots.
    pub robots: usize,
    /// Simulated time (s).
    pub duration_s: f64,
    /// Filter and sensor rate (Hz).
    pub rate_hz: f64,
    /// Seed of every draw.
    pub seed: u64,
    /// Side of the square arena (m).
    pub arena_m: f64,
    /// Sensor (and radio) range (m).
    pub range_m: f64,
    /// Each robot measures at most this many nearest neighbours per step.
    pub neighbours: usize,
    /// Relative measurement kind.
    pub relative: Relative,
    /// Odometry noise.
    pub odometry: ProcessNoise,
    /// Range noise (m, 1σ), also the relative-position noise per axis.
    pub range_sigma_m: f64,
    /// Bearing noise (rad, 1σ).
    pub bearing_sigma_rad: f64,
    /// Every k-th robot has absolute fixes (0: none).
    pub fix_every: usize,
    /// Fix noise (m, 1σ).
    pub fix_sigma_m: f64,
    /// Fix rate (Hz).
    pub fix_rate_hz: f64,
    /// Probability that a relative measurement is an outlier (range or position off by 5–20 m).
    pub outlier_probability: f64,
    /// Probability that a broadcast estimate is lost.
    pub loss: f64,
    /// Initial position error (m, 1σ) and heading error (rad, 1σ / 10).
    pub init_sigma_m: f64,
    /// Gate probability (Mahalanobis, 2 dof); `None` accepts everything.
    pub gate: Option<f64>,
}

impl Default for Scenario {
    fn default() -> Self {
        Scenario {
            robots: 10,
            duration_s: 120.0,
            rate_hz: 10.0,
            seed: 0,
            arena_m: 60.0,
            range_m: 20.0,
            neighbours: 3,
            relative: Relative::RangeBearing,
            odometry: ProcessNoise::default(),
            range_sigma_m: 0.1,
            bearing_sigma_rad: 0.02,
            fix_every: 4,
            fix_sigma_m: 1.0,
            fix_rate_hz: 1.0,
            outlier_probability: 0.0,
            loss: 0.1,
            init_sigma_m: 0.5,
            gate: Some(0.999),
        }
    }
}

/// One sample of a robot's track for plots (every second).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TrackPoint {
    /// Time (s).
    pub t: f64,
    /// Truth `[x, y]`.
    pub truth: [f64; 2],
    /// Dead reckoning.
    pub dead_reckoning: [f64; 2],
    /// Centralised estimate.
    pub central: [f64; 2],
    /// Distributed estimate.
    pub distributed: [f64; 2],
    /// Distributed position covariance `[σxx, σxy, σyy]`.
    pub distributed_cov: [f64; 3],
}

/// What a run measured.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Outcome {
    /// Position RMSE over all robots and steps (m).
    pub rmse_dead_reckoning_m: f64,
    /// Centralised EKF.
    pub rmse_central_m: f64,
    /// Distributed CI filter.
    pub rmse_distributed_m: f64,
    /// Average NEES of `(x, y, θ)` (3 degrees of freedom: consistent near 3).
    pub anees_central: f64,
    /// Same for the distributed filter (below 3 when conservative).
    pub anees_distributed: f64,
    /// Per-step average NEES over robots, centralised.
    pub nees_central: Vec<f64>,
    /// Relative measurements taken.
    pub measurements: usize,
    /// Outliers injected.
    pub outliers: usize,
    /// Measurements the centralised gate rejected.
    pub rejected_central: usize,
    /// Measurements the distributed gates rejected.
    pub rejected_distributed: usize,
    /// Broadcasts sent and lost.
    pub broadcasts: usize,
    /// Broadcasts lost.
    pub broadcasts_lost: usize,
    /// Tracks per robot (one point per second).
    pub tracks: Vec<Vec<TrackPoint>>,
    /// Wall time of the run (s).
    pub wall_s: f64,
}

/// Why a scenario cannot run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("scenario: {0}")]
pub struct ScenarioError(pub String);

/// One standard normal draw.
fn g(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

impl Scenario {
    /// Checks the numbers.
    pub fn check(&self) -> Result<(), ScenarioError> {
        let bad = |m: &str| Err(ScenarioError(m.to_string()));
        if self.robots == 0 {
            return bad("`robots` must be at least 1");
        }
        for (v, name) in [
            (self.duration_s, "duration_s"),
            (self.rate_hz, "rate_hz"),
            (self.arena_m, "arena_m"),
            (self.range_m, "range_m"),
            (self.range_sigma_m, "range_sigma_m"),
            (self.bearing_sigma_rad, "bearing_sigma_rad"),
            (self.fix_sigma_m, "fix_sigma_m"),
            (self.fix_rate_hz, "fix_rate_hz"),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ScenarioError(format!("`{name}` must be positive, got {v}")));
            }
        }
        for (v, name) in [
            (self.outlier_probability, "outlier_probability"),
            (self.loss, "loss"),
        ] {
            if !(0.0..1.0).contains(&v) {
                return Err(ScenarioError(format!(
                    "`{name}` must be in [0, 1), got {v}"
                )));
            }
        }
        if let Some(g) = self.gate
            && !(g > 0.0 && g < 1.0)
        {
            return Err(ScenarioError(format!("`gate` must be in (0, 1), got {g}")));
        }
        Ok(())
    }

    /// Runs the scenario: the team's sensor streams ([`Team`]) through the centralised and
    /// the distributed filters.
    pub fn run(&self) -> Result<Outcome, ScenarioError> {
        let clock = std::time::Instant::now();
        let mut team = Team::new(self)?;
        let n = self.robots;
        let dt = team.dt();
        let init = team.initial().to_vec();
        let gate = self.gate.map_or(f64::INFINITY, gate_2dof);
        let mut central = CentralEkf::new(&init, self.odometry, gate);
        let mut local: Vec<LocalFilter> = init
            .iter()
            .map(|(x, p)| LocalFilter::new(*x, *p, self.odometry, gate))
            .collect();
        let mut dead: Vec<State> = init.iter().map(|(x, _)| *x).collect();
        // latest[i][j]: what robot i last heard from robot j.
        let mut latest: Vec<Vec<Option<(State, Cov)>>> = vec![vec![None; n]; n];
        let (r_rel, r_fix) = (team.r_relative(), team.r_fix());
        let mut out = Outcome {
            rmse_dead_reckoning_m: 0.0,
            rmse_central_m: 0.0,
            rmse_distributed_m: 0.0,
            anees_central: 0.0,
            anees_distributed: 0.0,
            nees_central: Vec::with_capacity(team.steps()),
            measurements: 0,
            outliers: 0,
            rejected_central: 0,
            rejected_distributed: 0,
            broadcasts: 0,
            broadcasts_lost: 0,
            tracks: vec![Vec::new(); n],
            wall_s: 0.0,
        };
        let (mut se_dr, mut se_c, mut se_d) = (0.0, 0.0, 0.0);
        let (mut nees_c, mut nees_d) = (0.0, 0.0);
        let per_second = self.rate_hz.round().max(1.0) as usize;
        while let Some(step) = team.step()? {
            for (d, &(v, w)) in dead.iter_mut().zip(&step.odometry) {
                *d = predict(d, v, w, dt).0;
            }
            central.predict(&step.odometry, dt);
            for (f, &(v, w)) in local.iter_mut().zip(&step.odometry) {
                f.predict(v, w, dt);
            }
            for (i, seen) in step.relative.iter().enumerate() {
                for meas in seen {
                    central.update(i, meas, &r_rel);
                    let j = super::model::target(meas).unwrap_or(i);
                    if let Some(nb) = latest[i][j] {
                        local[i].update(meas, &r_rel, Some(&nb));
                    }
                }
            }
            for (i, fix) in step.fixes.iter().enumerate() {
                if let Some(z) = fix {
                    let m = Measurement::Fix { z: *z };
                    central.update(i, &m, &r_fix);
                    local[i].update(&m, &r_fix, None);
                }
            }
            for (i, heard) in step.heard.iter().enumerate() {
                for &j in heard {
                    latest[i][j] = Some((local[j].x, local[j].p));
                }
            }
            // Errors and consistency.
            let truth = &step.truth;
            let mut step_nees = 0.0;
            for i in 0..n {
                let e2 = |s: &State| (s[0] - truth[i][0]).powi(2) + (s[1] - truth[i][1]).powi(2);
                se_dr += e2(&dead[i]);
                let c = central.state(i);
                se_c += e2(&c);
                se_d += e2(&local[i].x);
                let nc = nees(&c, &central.cov(i), &truth[i]);
                step_nees += nc;
                nees_c += nc;
                nees_d += nees(&local[i].x, &local[i].p, &truth[i]);
                if step.k % per_second == 0 {
                    let pd = &local[i].p;
                    out.tracks[i].push(TrackPoint {
                        t: step.t,
                        truth: [truth[i][0], truth[i][1]],
                        dead_reckoning: [dead[i][0], dead[i][1]],
                        central: [c[0], c[1]],
                        distributed: [local[i].x[0], local[i].x[1]],
                        distributed_cov: [pd[(0, 0)], pd[(0, 1)], pd[(1, 1)]],
                    });
                }
            }
            out.nees_central.push(step_nees / n as f64);
        }
        let samples = (team.steps() * n).max(1) as f64;
        out.rmse_dead_reckoning_m = (se_dr / samples).sqrt();
        out.rmse_central_m = (se_c / samples).sqrt();
        out.rmse_distributed_m = (se_d / samples).sqrt();
        out.anees_central = nees_c / samples;
        out.anees_distributed = nees_d / samples;
        out.measurements = team.measurements;
        out.outliers = team.outliers;
        out.broadcasts = team.broadcasts;
        out.broadcasts_lost = team.broadcasts_lost;
        out.rejected_central = central.rejected;
        out.rejected_distributed = local.iter().map(|f| f.rejected).sum();
        out.wall_s = clock.elapsed().as_secs_f64();
        Ok(out)
    }
}

/// The normalised estimation error squared of `(x, y, θ)`.
pub fn nees(x: &State, p: &Cov, truth: &State) -> f64 {
    let e = nalgebra::Vector3::new(x[0] - truth[0], x[1] - truth[1], wrap(x[2] - truth[2]));
    let p3 = p.fixed_view::<3, 3>(0, 0).into_owned();
    p3.try_inverse()
        .map_or(f64::NAN, |pi| (e.transpose() * pi * e)[0])
}

/// What the team's sensors gave in one step: the input of the filters offline, and what the
/// scenario player (`aeroswarm ros2 coop play localize`) publishes on ROS 2.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// Step number, from 1.
    pub k: usize,
    /// Time at its end (s).
    pub t: f64,
    /// Each robot's measured forward speed and yaw rate over the step.
    pub odometry: Vec<(f64, f64)>,
    /// Each robot's relative measurements of its nearest neighbours in range.
    pub relative: Vec<Vec<Measurement>>,
    /// Each robot's absolute fix this step, if it has one.
    pub fixes: Vec<Option<[f64; 2]>>,
    /// Per robot, the robots whose estimate it heard at the end of the step (in radio range,
    /// not lost).
    pub heard: Vec<Vec<usize>>,
    /// The true states at the end of the step.
    pub truth: Vec<State>,
}

/// The simulated team: true motion, noisy odometry, relative measurements, fixes and radio
/// delivery, drawn step by step from the scenario's one seeded generator (the order of draws
/// is part of the reproducibility contract: the same seed gives the same streams).
pub struct Team {
    s: Scenario,
    rng: ChaCha8Rng,
    truth: Vec<State>,
    init: Vec<(State, Cov)>,
    outlier: Uniform<f64>,
    k: usize,
    /// Relative measurements drawn so far.
    pub measurements: usize,
    /// Outliers injected so far.
    pub outliers: usize,
    /// Broadcasts sent so far (to robots in range).
    pub broadcasts: usize,
    /// Broadcasts lost so far.
    pub broadcasts_lost: usize,
}

impl Team {
    /// The team at time 0 (robots on a jittered grid, facing anywhere, and each filter's
    /// initial estimate drawn about the truth).
    pub fn new(s: &Scenario) -> Result<Team, ScenarioError> {
        s.check()?;
        let n = s.robots;
        let mut rng = ChaCha8Rng::seed_from_u64(s.seed);
        let half = s.arena_m / 2.0;
        let side = (n as f64).sqrt().ceil() as usize;
        let pitch = s.arena_m / (side as f64 + 1.0);
        let truth: Vec<State> = (0..n)
            .map(|i| {
                let (gx, gy) = ((i % side) as f64, (i / side) as f64);
                State::from([
                    -half + pitch * (gx + 1.0) + 0.2 * pitch * g(&mut rng),
                    -half + pitch * (gy + 1.0) + 0.2 * pitch * g(&mut rng),
                    wrap(3.0 * g(&mut rng)),
                    0.0,
                    0.0,
                    0.0,
                ])
            })
            .collect();
        let p0 = initial_cov(s.init_sigma_m);
        let init = truth
            .iter()
            .map(|t| {
                let mut e = *t;
                e[0] += s.init_sigma_m * g(&mut rng);
                e[1] += s.init_sigma_m * g(&mut rng);
                e[2] = wrap(e[2] + s.init_sigma_m / 10.0 * g(&mut rng));
                (e, p0)
            })
            .collect();
        Ok(Team {
            s: s.clone(),
            rng,
            truth,
            init,
            outlier: Uniform::new(5.0, 20.0).map_err(|e| ScenarioError(e.to_string()))?,
            k: 0,
            measurements: 0,
            outliers: 0,
            broadcasts: 0,
            broadcasts_lost: 0,
        })
    }

    /// Each robot's initial estimate and covariance.
    pub fn initial(&self) -> &[(State, Cov)] {
        &self.init
    }

    /// The true states now.
    pub fn truth(&self) -> &[State] {
        &self.truth
    }

    /// The step (s).
    pub fn dt(&self) -> f64 {
        1.0 / self.s.rate_hz
    }

    /// Steps in the scenario.
    pub fn steps(&self) -> usize {
        (self.s.duration_s * self.s.rate_hz).round() as usize
    }

    /// The relative measurements' noise covariance.
    pub fn r_relative(&self) -> Matrix2<f64> {
        match self.s.relative {
            Relative::RangeBearing => Matrix2::new(
                self.s.range_sigma_m.powi(2),
                0.0,
                0.0,
                self.s.bearing_sigma_rad.powi(2),
            ),
            Relative::RelativePosition => Matrix2::identity() * self.s.range_sigma_m.powi(2),
        }
    }

    /// The fixes' noise covariance.
    pub fn r_fix(&self) -> Matrix2<f64> {
        Matrix2::identity() * self.s.fix_sigma_m.powi(2)
    }

    /// The next step, `None` after the last.
    pub fn step(&mut self) -> Result<Option<Step>, ScenarioError> {
        if self.k >= self.steps() {
            return Ok(None);
        }
        self.k += 1;
        let (k, dt) = (self.k, self.dt());
        let t = k as f64 * dt;
        let odometry = self.drive(t, dt);
        let relative = self.measure();
        let fix_period = ((self.s.rate_hz / self.s.fix_rate_hz).round() as usize).max(1);
        let mut fixes = vec![None; self.s.robots];
        if self.s.fix_every > 0 && k % fix_period == 0 {
            for i in (0..self.s.robots).step_by(self.s.fix_every) {
                fixes[i] = Some([
                    self.truth[i][0] + self.s.fix_sigma_m * g(&mut self.rng),
                    self.truth[i][1] + self.s.fix_sigma_m * g(&mut self.rng),
                ]);
            }
        }
        let heard = self.broadcast();
        Ok(Some(Step {
            k,
            t,
            odometry,
            relative,
            fixes,
            heard,
            truth: self.truth.clone(),
        }))
    }

    /// Truth: smooth turns, steering home near the walls; returns the noisy odometry.
    fn drive(&mut self, t: f64, dt: f64) -> Vec<(f64, f64)> {
        let half = self.s.arena_m / 2.0;
        let mut odom = Vec::with_capacity(self.truth.len());
        for (i, s) in self.truth.iter_mut().enumerate() {
            let phase = i as f64 * 1.7;
            let v = 0.6 + 0.3 * (0.05 * t + phase).sin();
            let mut w = 0.15 * (0.11 * t + phase).sin();
            let r = (s[0] * s[0] + s[1] * s[1]).sqrt();
            if r > 0.7 * half {
                let home = wrap((-s[1]).atan2(-s[0]) - s[2]);
                w += 0.5 * home;
            }
            *s = predict(s, v, w, dt).0;
            odom.push((
                v + self.s.odometry.speed_mps * g(&mut self.rng),
                w + self.s.odometry.yaw_rate_rad_s * g(&mut self.rng),
            ));
        }
        odom
    }

    /// Relative measurements of each robot's nearest neighbours in range.
    fn measure(&mut self) -> Vec<Vec<Measurement>> {
        let n = self.truth.len();
        let r_rel = self.r_relative();
        let mut all = Vec::with_capacity(n);
        for i in 0..n {
            let truth = &self.truth;
            let mut near: Vec<(f64, usize)> = (0..n)
                .filter(|&j| j != i)
                .map(|j| (distance(&truth[i], &truth[j]), j))
                .filter(|&(d, _)| d <= self.s.range_m)
                .collect();
            near.sort_by(|a, b| a.0.total_cmp(&b.0));
            let mut seen = Vec::new();
            for &(_, j) in near.iter().take(self.s.neighbours) {
                let kind = self.kind(j, [0.0; 2]);
                let (h, _, _) = observe(&kind, &self.truth[i], Some(&self.truth[j]));
                let mut z = [
                    h[0] + r_rel[(0, 0)].sqrt() * g(&mut self.rng),
                    h[1] + r_rel[(1, 1)].sqrt() * g(&mut self.rng),
                ];
                let u: f64 = rand_distr::StandardUniform.sample(&mut self.rng);
                if u < self.s.outlier_probability {
                    z[0] += self.outlier.sample(&mut self.rng);
                    self.outliers += 1;
                }
                self.measurements += 1;
                seen.push(self.kind(j, z));
            }
            all.push(seen);
        }
        all
    }

    fn kind(&self, target: usize, z: [f64; 2]) -> Measurement {
        match self.s.relative {
            Relative::RangeBearing => Measurement::RangeBearing { target, z },
            Relative::RelativePosition => Measurement::RelativePosition { target, z },
        }
    }

    /// Who hears whose broadcast estimate at the end of the step.
    fn broadcast(&mut self) -> Vec<Vec<usize>> {
        let n = self.truth.len();
        let mut heard = vec![Vec::new(); n];
        for j in 0..n {
            for (i, h) in heard.iter_mut().enumerate() {
                if i == j || distance(&self.truth[i], &self.truth[j]) > self.s.range_m {
                    continue;
                }
                self.broadcasts += 1;
                let u: f64 = rand_distr::StandardUniform.sample(&mut self.rng);
                if u < self.s.loss {
                    self.broadcasts_lost += 1;
                } else {
                    h.push(j);
                }
            }
        }
        heard
    }
}

fn distance(a: &State, b: &State) -> f64 {
    ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt()
}

/// The initial covariance of every filter: `init_sigma_m` in position, a tenth of it in
/// heading (rad), 0.1 m/s and rad/s in the velocity states.
pub fn initial_cov(init_sigma_m: f64) -> Cov {
    let mut c = Cov::zeros();
    c[(0, 0)] = init_sigma_m.powi(2);
    c[(1, 1)] = init_sigma_m.powi(2);
    c[(2, 2)] = (init_sigma_m / 10.0).powi(2);
    for k in 3..6 {
        c[(k, k)] = 0.01;
    }
    c
}
