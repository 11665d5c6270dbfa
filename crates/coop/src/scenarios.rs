//! Scenario files for `aeroswarm coop map` and `aeroswarm coop allocate` (the localization
//! scenario is [`crate::localization::scenario::Scenario`]): what to simulate, and the reports
//! they produce. Every field has a default; unknown keys are errors. See
//! `docs/coordination.md` for the format.

use crate::allocation::cbba::{Cbba, CbbaConfig, CbbaReport, diameter, disc_graph};
use crate::allocation::greedy::auction;
use crate::allocation::optimal::one_each;
use crate::allocation::paths::GridPaths;
use crate::allocation::{Euclidean, P2, Score, Task, Travel};
use crate::mapping::{Grid, LogOdds, Pose2, cast_scan, merge_known, register};
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use rand_distr::{Distribution, Uniform};

/// Why a scenario cannot run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("scenario: {0}")]
pub struct Invalid(pub String);

/// A rectangle of wall (m): `[x0, y0, x1, y1]`.
pub type Rect = [f64; 4];

/// A ground-truth world: a square with walls.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct World {
    /// Side (m); the world spans `[−side/2, side/2]²` and is walled round.
    pub side_m: f64,
    /// Cell size (m).
    pub resolution_m: f64,
    /// Walls inside.
    pub walls: Vec<Rect>,
}

impl Default for World {
    fn default() -> Self {
        World {
            side_m: 24.0,
            resolution_m: 0.1,
            walls: vec![
                [-0.1, -12.0, 0.1, -2.0],
                [-0.1, 1.0, 0.1, 12.0],
                [-6.0, 4.0, -4.5, 5.5],
                [5.0, -8.0, 6.0, -6.0],
                [4.0, 6.0, 12.0, 6.2],
                [-12.0, -5.0, -7.0, -4.8],
            ],
        }
    }
}

impl World {
    /// The world as a grid (walls 100, the rest 0).
    pub fn grid(&self) -> Result<Grid, Invalid> {
        if !(self.side_m > 0.0
            && self.resolution_m > 0.0
            && self.side_m / self.resolution_m <= 8000.0)
        {
            return Err(Invalid(format!(
                "world: side_m / resolution_m must be positive and at most 8000 cells a side, got {} / {}",
                self.side_m, self.resolution_m
            )));
        }
        let n = (self.side_m / self.resolution_m).round() as usize;
        let h = self.side_m / 2.0;
        let mut g = Grid::unknown(
            n,
            n,
            self.resolution_m,
            Pose2 {
                x: -h,
                y: -h,
                theta: 0.0,
            },
        );
        for j in 0..n {
            for i in 0..n {
                let (x, y) = g.centre(i, j);
                let border = i < 2 || j < 2 || i + 2 >= n || j + 2 >= n;
                let wall = border
                    || self
                        .walls
                        .iter()
                        .any(|w| x >= w[0] && x <= w[2] && y >= w[1] && y <= w[3]);
                g.data[j * n + i] = if wall { 100 } else { 0 };
            }
        }
        Ok(g)
    }
}

/// One mapping robot: its start pose (its map's frame) and where it scans (world poses).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mapper {
    /// Start pose `[x, y, θ]` (m, m, rad): the frame its map is drawn in.
    pub start: [f64; 3],
    /// Scan poses `[x, y, θ]` in the world.
    pub scans: Vec<[f64; 3]>,
}

/// `aeroswarm coop map`: robots map a world, and their maps are merged.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MapScenario {
    /// The world.
    pub world: World,
    /// The robots.
    pub robots: Vec<Mapper>,
    /// Beams per sweep.
    pub beams: usize,
    /// Lidar range (m).
    pub range_m: f64,
    /// Also estimate every robot's transform to robot 0's map from the maps alone.
    pub estimate: bool,
    /// Largest offset the estimate searches (m).
    pub search_m: f64,
}

impl Default for MapScenario {
    fn default() -> Self {
        let p = |x: f64, y: f64, t: f64| [x, y, t];
        MapScenario {
            world: World::default(),
            robots: vec![
                Mapper {
                    start: p(-6.0, -6.0, 0.0),
                    scans: vec![p(-6.0, -6.0, 0.0), p(-6.0, 6.0, 0.0), p(-2.0, 0.0, 0.0)],
                },
                Mapper {
                    start: p(5.0, 3.0, 0.7),
                    scans: vec![
                        p(5.0, 3.0, 0.7),
                        p(6.0, -3.0, 0.0),
                        p(3.0, 8.0, 0.0),
                        p(-2.0, -1.0, 0.0),
                    ],
                },
            ],
            beams: 720,
            range_m: 12.0,
            estimate: true,
            search_m: 15.0,
        }
    }
}

/// One robot's estimated transform against the truth.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Estimate {
    /// The robot (its map registered into robot 0's).
    pub robot: usize,
    /// Estimated `[x, y, θ]`.
    pub estimated: [f64; 3],
    /// True `[x, y, θ]`.
    pub truth: [f64; 3],
    /// Translation error (m).
    pub error_m: f64,
    /// Rotation error (degrees).
    pub error_deg: f64,
    /// The registration's confidence (0–1).
    pub confidence: f64,
    /// The best clearly different fit over the answer's (near 1: ambiguous).
    pub runner_up: f64,
}

/// What `coop map` measured.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MapReport {
    /// Cells known in the merge (known transforms).
    pub known_cells: usize,
    /// Share of known cells that match the truth (occupied vs free).
    pub accuracy: f64,
    /// Cells no robot saw that the merge left unknown, over all cells no robot saw.
    pub unknown_kept: f64,
    /// Per robot beyond the first, when estimated.
    pub estimates: Vec<Estimate>,
    /// Accuracy of the merge with estimated transforms.
    pub accuracy_estimated: Option<f64>,
    /// Wall time (s).
    pub wall_s: f64,
}

/// The grids a map run makes, for pictures.
#[derive(Debug, Clone)]
pub struct MapOutput {
    /// Ground truth.
    pub truth: Grid,
    /// Each robot's own map.
    pub local: Vec<Grid>,
    /// Merged with known transforms.
    pub merged: Grid,
    /// Merged with estimated transforms.
    pub merged_estimated: Option<Grid>,
    /// Numbers.
    pub report: MapReport,
}

fn pose(p: [f64; 3]) -> Pose2 {
    Pose2 {
        x: p[0],
        y: p[1],
        theta: p[2],
    }
}

fn accuracy(merged: &Grid, truth: &Grid) -> (usize, f64) {
    let mut known = 0;
    let mut right = 0;
    for (m, t) in merged.data.iter().zip(&truth.data) {
        if *m >= 0 {
            known += 1;
            if (*m >= 50) == (*t >= 50) {
                right += 1;
            }
        }
    }
    (known, right as f64 / known.max(1) as f64)
}

impl MapScenario {
    /// Runs it.
    pub fn run(&self) -> Result<MapOutput, Invalid> {
        let clock = std::time::Instant::now();
        if self.robots.is_empty() {
            return Err(Invalid("map: give at least one robot".into()));
        }
        if self.beams == 0 || self.range_m.is_nan() || self.range_m <= 0.0 {
            return Err(Invalid("map: beams and range_m must be positive".into()));
        }
        let truth = self.world.grid()?;
        let side = self.world.side_m + 2.0 * self.range_m;
        let n = (side / self.world.resolution_m).round() as usize;
        let frame = Grid::unknown(
            n,
            n,
            self.world.resolution_m,
            Pose2 {
                x: -side / 2.0,
                y: -side / 2.0,
                theta: 0.0,
            },
        );
        let local: Vec<Grid> = self
            .robots
            .iter()
            .map(|r| {
                let inv = pose(r.start).inverse();
                let mut m = LogOdds::new(frame.clone());
                for &s in &r.scans {
                    let scan = cast_scan(&truth, pose(s), self.beams, self.range_m);
                    m.integrate(inv.compose(&pose(s)), &scan);
                }
                m.to_grid()
            })
            .collect();
        let starts: Vec<Pose2> = self.robots.iter().map(|r| pose(r.start)).collect();
        let with: Vec<(&Grid, Pose2)> = local.iter().zip(starts.iter().copied()).collect();
        let mut out_frame = truth.clone();
        out_frame.data.iter_mut().for_each(|v| *v = -1);
        let merged = merge_known(&with, &out_frame);
        let (known_cells, acc) = accuracy(&merged, &truth);
        // Cells no robot saw: unknown in every local map after transforming.
        let mut never = 0;
        let mut kept = 0;
        for j in 0..truth.height {
            for i in 0..truth.width {
                let (x, y) = truth.centre(i, j);
                let seen = with.iter().any(|(g, t)| {
                    let (lx, ly) = t.inverse().apply(x, y);
                    g.at(lx, ly) >= 0
                });
                if !seen {
                    never += 1;
                    if merged.data[j * truth.width + i] < 0 {
                        kept += 1;
                    }
                }
            }
        }
        let mut estimates = Vec::new();
        let mut merged_estimated = None;
        let mut accuracy_estimated = None;
        if self.estimate && local.len() > 1 {
            let mut est_with = vec![(&local[0], starts[0])];
            for k in 1..local.len() {
                let reg = register(&local[0], &local[k], self.search_m);
                let e = reg.transform;
                let t = starts[0].inverse().compose(&starts[k]);
                let dth = crate::localization::model::wrap(e.theta - t.theta)
                    .abs()
                    .to_degrees();
                estimates.push(Estimate {
                    robot: k,
                    estimated: [e.x, e.y, e.theta],
                    truth: [t.x, t.y, t.theta],
                    error_m: ((e.x - t.x).powi(2) + (e.y - t.y).powi(2)).sqrt(),
                    error_deg: dth,
                    confidence: reg.confidence,
                    runner_up: reg.runner_up,
                });
                est_with.push((&local[k], starts[0].compose(&e)));
            }
            let m = merge_known(&est_with, &out_frame);
            accuracy_estimated = Some(accuracy(&m, &truth).1);
            merged_estimated = Some(m);
        }
        let report = MapReport {
            known_cells,
            accuracy: acc,
            unknown_kept: if never == 0 {
                1.0
            } else {
                kept as f64 / never as f64
            },
            estimates,
            accuracy_estimated,
            wall_s: clock.elapsed().as_secs_f64(),
        };
        Ok(MapOutput {
            truth,
            local,
            merged,
            merged_estimated,
            report,
        })
    }
}

/// `aeroswarm coop allocate`: robots and tasks in an arena (walls optional).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AllocateScenario {
    /// Robots placed at random (ignored when `robot_positions` is given).
    pub robots: usize,
    /// Robot positions (m).
    pub robot_positions: Vec<[f64; 2]>,
    /// Tasks placed at random with rewards in `[reward_min, reward_max]` (ignored when
    /// `task_list` is given).
    pub tasks: usize,
    /// Explicit tasks.
    pub task_list: Vec<Task>,
    /// Smallest random reward.
    pub reward_min: f64,
    /// Largest random reward.
    pub reward_max: f64,
    /// Side of the square arena `[0, side]²` (m).
    pub arena_m: f64,
    /// Seed of the random placement and of message loss.
    pub seed: u64,
    /// CBBA's score.
    pub score: Score,
    /// CBBA's bundle size.
    pub bundle: usize,
    /// Radio range (m).
    pub range_m: f64,
    /// Message loss probability.
    pub loss: f64,
    /// Walls (rectangles, m): travel follows shortest paths round them on a 0.5 m grid.
    pub walls: Vec<Rect>,
    /// After CBBA agrees: this robot fails and CBBA rebalances.
    pub fail_robot: Option<usize>,
    /// After CBBA agrees: this many new random tasks arrive.
    pub new_tasks: usize,
}

impl Default for AllocateScenario {
    fn default() -> Self {
        AllocateScenario {
            robots: 12,
            robot_positions: Vec::new(),
            tasks: 60,
            task_list: Vec::new(),
            reward_min: 20.0,
            reward_max: 80.0,
            arena_m: 100.0,
            seed: 1,
            score: Score::TimeDiscounted {
                lambda: 0.98,
                speed_mps: 2.0,
            },
            bundle: 4,
            range_m: 40.0,
            loss: 0.1,
            walls: Vec::new(),
            fail_robot: None,
            new_tasks: 0,
        }
    }
}

/// What `coop allocate` measured.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct AllocateReport {
    /// Robot positions (m).
    pub robots: Vec<[f64; 2]>,
    /// Tasks (after any that arrived).
    pub tasks: Vec<Task>,
    /// The seed's auction: routes, net reward, rounds.
    pub auction: serde_json::Value,
    /// The one-task optimum under CBBA's score and CBBA with bundles of one, for the ratio.
    pub one_each: serde_json::Value,
    /// CBBA with the scenario's bundles.
    pub cbba: serde_json::Value,
    /// CBBA after the failure / new tasks, when asked.
    pub rebalanced: Option<serde_json::Value>,
    /// Hops across the radio graph.
    pub diameter: Option<usize>,
    /// Auction routes.
    pub auction_routes: Vec<Vec<usize>>,
    /// CBBA routes (after rebalancing, when asked).
    pub cbba_routes: Vec<Vec<usize>>,
    /// Per task, the marginal score it adds to its CBBA route (0 when unassigned).
    pub cbba_bids: Vec<f64>,
    /// Wall time (s).
    pub wall_s: f64,
}

fn cbba_json(r: &CbbaReport, tasks: usize) -> serde_json::Value {
    serde_json::json!({
        "total": r.total, "rounds": r.rounds, "agreed_round": r.agreed_round,
        "converged": r.converged, "messages": r.messages, "lost": r.lost,
        "conflict_free": r.allocation.conflict_free(tasks),
    })
}

/// The robots and tasks of an allocation scenario, drawn from its seed.
#[derive(Debug, Clone, PartialEq)]
pub struct Instance {
    /// Robot positions (m).
    pub starts: Vec<P2>,
    /// The tasks known from the start.
    pub tasks: Vec<Task>,
    /// The tasks that arrive after CBBA agrees.
    pub arriving: Vec<Task>,
}

impl AllocateScenario {
    /// Places the robots and tasks (random ones from the seed, in a fixed order of draws).
    pub fn instance(&self) -> Result<Instance, Invalid> {
        if !(self.arena_m > 0.0 && self.range_m > 0.0 && (0.0..1.0).contains(&self.loss)) {
            return Err(Invalid(
                "allocate: arena_m and range_m must be positive, loss in [0, 1)".into(),
            ));
        }
        if self.bundle == 0 {
            return Err(Invalid("allocate: bundle must be at least 1".into()));
        }
        if self.reward_min.is_nan() || self.reward_max.is_nan() || self.reward_min > self.reward_max
        {
            return Err(Invalid(
                "allocate: reward_min must not exceed reward_max".into(),
            ));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let coord = Uniform::new(0.0, self.arena_m).map_err(|e| Invalid(e.to_string()))?;
        let reward = Uniform::new_inclusive(self.reward_min, self.reward_max)
            .map_err(|e| Invalid(e.to_string()))?;
        let starts: Vec<P2> = if self.robot_positions.is_empty() {
            (0..self.robots)
                .map(|_| P2::new(coord.sample(&mut rng), coord.sample(&mut rng)))
                .collect()
        } else {
            self.robot_positions
                .iter()
                .map(|p| P2::new(p[0], p[1]))
                .collect()
        };
        if starts.is_empty() {
            return Err(Invalid("allocate: give at least one robot".into()));
        }
        let random_task = |rng: &mut ChaCha8Rng| Task {
            position: [coord.sample(rng), coord.sample(rng)],
            reward: reward.sample(rng),
        };
        let tasks: Vec<Task> = if self.task_list.is_empty() {
            (0..self.tasks).map(|_| random_task(&mut rng)).collect()
        } else {
            self.task_list.clone()
        };
        let arriving: Vec<Task> = (0..self.new_tasks).map(|_| random_task(&mut rng)).collect();
        if let Some(f) = self.fail_robot
            && f >= starts.len()
        {
            return Err(Invalid(format!(
                "allocate: fail_robot {f} but only {} robots",
                starts.len()
            )));
        }
        Ok(Instance {
            starts,
            tasks,
            arriving,
        })
    }

    /// Runs it.
    pub fn run(&self) -> Result<AllocateReport, Invalid> {
        let clock = std::time::Instant::now();
        let Instance {
            starts,
            mut tasks,
            arriving,
        } = self.instance()?;
        let all: Vec<Task> = tasks.iter().chain(&arriving).copied().collect();
        let grid_travel;
        let travel: &dyn Travel = if self.walls.is_empty() {
            &Euclidean
        } else {
            let world = World {
                side_m: self.arena_m,
                resolution_m: 0.5,
                walls: self
                    .walls
                    .iter()
                    .map(|w| {
                        [
                            w[0] - self.arena_m / 2.0,
                            w[1] - self.arena_m / 2.0,
                            w[2] - self.arena_m / 2.0,
                            w[3] - self.arena_m / 2.0,
                        ]
                    })
                    .collect(),
            };
            let mut g = world.grid()?;
            g.origin = Pose2 {
                x: 0.0,
                y: 0.0,
                theta: 0.0,
            };
            let dest: Vec<P2> = all.iter().map(Task::at).collect();
            grid_travel = GridPaths::new(&g, &dest, false);
            &grid_travel
        };
        let n0 = tasks.len();
        let a = auction(&starts, &tasks, travel, None);
        let (opt, opt_total) = one_each(&starts, &tasks, &self.score, travel);
        let graph = disc_graph(&starts, self.range_m);
        let config = CbbaConfig {
            max_bundle: self.bundle,
            loss: self.loss,
            seed: self.seed,
            max_rounds: 5000,
        };
        let one = Cbba::new(
            &starts,
            &tasks,
            graph.clone(),
            self.score,
            travel,
            CbbaConfig {
                max_bundle: 1,
                ..config
            },
        )
        .run();
        let mut cbba = Cbba::new(&starts, &tasks, graph.clone(), self.score, travel, config);
        let first = cbba.run();
        let mut cbba_routes = first.allocation.routes.clone();
        let rebalanced = if self.fail_robot.is_some() || !arriving.is_empty() {
            if let Some(f) = self.fail_robot {
                cbba.fail(f);
            }
            for t in &arriving {
                cbba.add_task(*t);
            }
            let r = cbba.run();
            cbba_routes = r.allocation.routes.clone();
            tasks.extend(arriving.iter().copied());
            debug_assert_eq!(tasks.len(), n0 + arriving.len());
            Some(cbba_json(&r, tasks.len()))
        } else {
            None
        };
        // Each assigned task's marginal score: its route's score with it, less without it.
        let route_score = |r: usize, route: Vec<usize>| {
            let mut routes = vec![Vec::new(); starts.len()];
            routes[r] = route;
            crate::allocation::Allocation { routes }.total(&self.score, &starts, &tasks, travel)
        };
        let mut cbba_bids = vec![0.0; tasks.len()];
        for (r, route) in cbba_routes.iter().enumerate() {
            let whole = route_score(r, route.clone());
            for (k, &t) in route.iter().enumerate() {
                let mut without = route.clone();
                without.remove(k);
                if let Some(b) = cbba_bids.get_mut(t) {
                    *b = whole - route_score(r, without);
                }
            }
        }
        Ok(AllocateReport {
            robots: starts.iter().map(|p| [p.x, p.y]).collect(),
            auction: serde_json::json!({
                "net_reward": a.net_reward, "rounds": a.rounds,
                "score": a.allocation.total(&self.score, &starts, &tasks, travel),
            }),
            one_each: serde_json::json!({
                "optimum": opt_total, "optimum_routes": opt.routes, "cbba": one.total,
                "ratio": if opt_total > 0.0 { one.total / opt_total } else { 1.0 },
            }),
            cbba: cbba_json(&first, n0),
            rebalanced,
            diameter: diameter(&graph),
            auction_routes: a.allocation.routes,
            cbba_routes,
            cbba_bids,
            tasks,
            wall_s: clock.elapsed().as_secs_f64(),
        })
    }
}
