//! CBBA, the consensus-based bundle algorithm (Choi, Brunet and How, "Consensus-based
//! decentralized auctions for robust task allocation", IEEE T-RO 2009), run decentralised:
//! every robot builds its own bundle greedily by marginal gain, then agrees on winners with its
//! neighbours only, using the paper's decision table (update / reset / leave) with information
//! timestamps. Messages travel over a communication graph and may be lost (seeded, addressed by
//! round, sender and receiver, so a run is reproducible).
//!
//! With a score of diminishing marginal gain ([`Score::TimeDiscounted`]) and a static,
//! connected, lossless network, CBBA reaches a conflict-free allocation within `N · D` rounds
//! (`N = min(tasks, robots × bundle size)`, the assignments to make; `D` the graph's diameter)
//! worth at least half the optimum; both are tested.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

use super::{Allocation, P2, Score, Task, Travel};

const NONE: usize = usize::MAX;

/// Settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CbbaConfig {
    /// Most tasks one robot takes (`L_t`).
    pub max_bundle: usize,
    /// Probability that one message is lost.
    pub loss: f64,
    /// Seed of the losses.
    pub seed: u64,
    /// Give up after this many rounds.
    pub max_rounds: usize,
}

impl Default for CbbaConfig {
    fn default() -> Self {
        CbbaConfig {
            max_bundle: 3,
            loss: 0.0,
            seed: 0,
            max_rounds: 10_000,
        }
    }
}

/// One robot's view.
#[derive(Debug, Clone, PartialEq)]
struct Agent {
    start: P2,
    /// Tasks in the order added.
    bundle: Vec<usize>,
    /// Tasks in visiting order.
    path: Vec<usize>,
    /// Winning bid per task, as this robot believes.
    y: Vec<f64>,
    /// Winner per task (`NONE`: nobody).
    z: Vec<usize>,
    /// Round of the latest information from each robot.
    s: Vec<usize>,
    alive: bool,
}

/// What a robot's bidding needs to know of the world.
struct World<'w> {
    tasks: &'w [Task],
    score: &'w Score,
    travel: &'w dyn Travel,
    max_bundle: usize,
}

impl Agent {
    /// The best insertion of task `j` into `path`: (marginal gain, position).
    fn best_insert(&self, j: usize, w: &World) -> (f64, usize) {
        let a = self;
        let base = w.score.route(a.start, &a.path, w.tasks, w.travel);
        let mut best = (f64::NEG_INFINITY, 0);
        let mut trial = Vec::with_capacity(a.path.len() + 1);
        for pos in 0..=a.path.len() {
            trial.clear();
            trial.extend_from_slice(&a.path[..pos]);
            trial.push(j);
            trial.extend_from_slice(&a.path[pos..]);
            let gain = w.score.route(a.start, &trial, w.tasks, w.travel) - base;
            if gain > best.0 {
                best = (gain, pos);
            }
        }
        best
    }

    /// Phase 1 for robot `i`: add tasks by marginal gain while it can outbid the known winner.
    fn build_bundle(&mut self, i: usize, w: &World) {
        loop {
            let a = &*self;
            if !a.alive || a.bundle.len() >= w.max_bundle {
                return;
            }
            let mut pick: Option<(f64, usize, usize)> = None;
            for j in 0..w.tasks.len().min(a.y.len()) {
                if a.bundle.contains(&j) {
                    continue;
                }
                let (gain, pos) = a.best_insert(j, w);
                if gain <= 0.0 || !outbids(gain, i, a.y[j], a.z[j]) {
                    continue;
                }
                if pick.is_none_or(|(g, _, _)| gain > g) {
                    pick = Some((gain, j, pos));
                }
            }
            let Some((gain, j, pos)) = pick else { return };
            let a = &mut *self;
            a.bundle.push(j);
            a.path.insert(pos, j);
            a.y[j] = gain;
            a.z[j] = i;
        }
    }

    /// Applies the decision table for every task to receiver `i` from sender `k`'s snapshot.
    // One branch per row of the paper's Table 1, in its order, so that the code can be checked
    // against it line by line; merging equal rows would hide that.
    #[allow(clippy::if_same_then_else)]
    fn receive(&mut self, i: usize, k: usize, ky: &[f64], kz: &[usize], ks: &[usize]) {
        let a = self;
        let newer = |m: usize, a: &Agent| m != NONE && m < ks.len() && ks[m] > a.s[m];
        for j in 0..ky.len().min(kz.len()).min(a.y.len()) {
            let (zk, yk) = (kz[j], ky[j]);
            let (zi, yi) = (a.z[j], a.y[j]);
            enum Act {
                Update,
                Reset,
                Leave,
            }
            let act = if zk == k {
                if zi == i {
                    if outbids(yk, zk, yi, zi) {
                        Act::Update
                    } else {
                        Act::Leave
                    }
                } else if zi == k || zi == NONE {
                    Act::Update
                } else if newer(zi, a) || outbids(yk, zk, yi, zi) {
                    Act::Update
                } else {
                    Act::Leave
                }
            } else if zk == i {
                if zi == i || zi == NONE {
                    Act::Leave
                } else if zi == k {
                    Act::Reset
                } else if newer(zi, a) {
                    Act::Reset
                } else {
                    Act::Leave
                }
            } else if zk != NONE {
                let m = zk;
                if zi == i {
                    if newer(m, a) && outbids(yk, zk, yi, zi) {
                        Act::Update
                    } else {
                        Act::Leave
                    }
                } else if zi == k {
                    if newer(m, a) { Act::Update } else { Act::Reset }
                } else if zi == m {
                    if newer(m, a) { Act::Update } else { Act::Leave }
                } else if zi == NONE {
                    if newer(m, a) { Act::Update } else { Act::Leave }
                } else {
                    let n = zi;
                    if newer(m, a) && newer(n, a) {
                        Act::Update
                    } else if newer(m, a) && outbids(yk, zk, yi, zi) {
                        Act::Update
                    } else if newer(n, a) && !newer(m, a) {
                        Act::Reset
                    } else {
                        Act::Leave
                    }
                }
            } else if zi == k {
                Act::Update
            } else if zi != i && zi != NONE && newer(zi, a) {
                Act::Update
            } else {
                Act::Leave
            };
            match act {
                Act::Update => {
                    a.y[j] = yk;
                    a.z[j] = zk;
                }
                Act::Reset => {
                    a.y[j] = 0.0;
                    a.z[j] = NONE;
                }
                Act::Leave => {}
            }
        }
        // Timestamps: direct contact as the sender stamped it (this round offline; its send
        // time on a network), others as fresh as the sender's.
        for (m, (mine, &theirs)) in a.s.iter_mut().zip(ks).enumerate() {
            if m != i {
                *mine = (*mine).max(theirs);
            }
        }
    }

    /// Drops every task from the first one robot `i` no longer wins; tasks added after it are
    /// released (their bids depended on it).
    fn release(&mut self, i: usize) {
        let a = self;
        if let Some(cut) = a.bundle.iter().position(|&j| a.z[j] != i) {
            let dropped: Vec<usize> = a.bundle.drain(cut..).collect();
            for (n, &j) in dropped.iter().enumerate() {
                if n > 0 && a.z[j] == i {
                    a.z[j] = NONE;
                    a.y[j] = 0.0;
                }
            }
            a.path.retain(|j| !dropped.contains(j));
        }
    }
}

/// What a run did.
#[derive(Debug, Clone, PartialEq)]
pub struct CbbaReport {
    /// The agreed allocation (each robot's path).
    pub allocation: Allocation,
    /// Total score.
    pub total: f64,
    /// Rounds run, up to and including the round that confirmed nothing changes any more.
    pub rounds: usize,
    /// The round after which every robot agreed on a conflict-free allocation and nothing
    /// changed again (what CBBA's `N · D` bound is about).
    pub agreed_round: Option<usize>,
    /// Whether it converged.
    pub converged: bool,
    /// Messages sent (one per robot and live neighbour per round).
    pub messages: usize,
    /// Messages lost.
    pub lost: usize,
}

/// A CBBA run that can be continued after tasks arrive or robots fail.
pub struct Cbba<'a> {
    agents: Vec<Agent>,
    tasks: Vec<Task>,
    neighbours: Vec<Vec<usize>>,
    score: Score,
    travel: &'a dyn Travel,
    config: CbbaConfig,
    round: usize,
    messages: usize,
    lost: usize,
}

/// Ties go to the lower robot index.
fn outbids(y_a: f64, z_a: usize, y_b: f64, z_b: usize) -> bool {
    let eps = 1e-12 * (1.0 + y_a.abs().max(y_b.abs()));
    y_a > y_b + eps || ((y_a - y_b).abs() <= eps && z_a < z_b)
}

impl<'a> Cbba<'a> {
    /// Robots at `starts`, talking along `neighbours` (symmetric adjacency lists).
    pub fn new(
        starts: &[P2],
        tasks: &[Task],
        neighbours: Vec<Vec<usize>>,
        score: Score,
        travel: &'a dyn Travel,
        config: CbbaConfig,
    ) -> Cbba<'a> {
        let n = starts.len();
        let agents = starts
            .iter()
            .map(|&start| Agent {
                start,
                bundle: Vec::new(),
                path: Vec::new(),
                y: vec![0.0; tasks.len()],
                z: vec![NONE; tasks.len()],
                s: vec![0; n],
                alive: true,
            })
            .collect();
        Cbba {
            agents,
            tasks: tasks.to_vec(),
            neighbours,
            score,
            travel,
            config,
            round: 0,
            messages: 0,
            lost: 0,
        }
    }

    /// The tasks, including any that arrived.
    pub fn tasks(&self) -> &[Task] {
        &self.tasks
    }

    /// A new task appears; every robot learns of it (as a broadcast announcement would).
    pub fn add_task(&mut self, t: Task) {
        self.tasks.push(t);
        for a in &mut self.agents {
            a.y.push(0.0);
            a.z.push(NONE);
        }
    }

    /// Robot `r` fails: it stops talking, its links go, and everyone forgets its bids (its
    /// neighbours notice the silence; the rest learn it through the reset that follows).
    pub fn fail(&mut self, r: usize) {
        self.agents[r].alive = false;
        self.agents[r].bundle.clear();
        self.agents[r].path.clear();
        for nb in &mut self.neighbours {
            nb.retain(|&k| k != r);
        }
        self.neighbours[r].clear();
        for a in &mut self.agents {
            for j in 0..a.z.len() {
                if a.z[j] == r {
                    a.z[j] = NONE;
                    a.y[j] = 0.0;
                }
            }
        }
    }

    fn delivered(&self, from: usize, to: usize) -> bool {
        if self.config.loss <= 0.0 {
            return true;
        }
        // One stream per (round, sender, receiver): reproducible whatever the order of work.
        let mut rng = ChaCha8Rng::seed_from_u64(self.config.seed);
        rng.set_stream(((self.round as u64) << 32) ^ ((from as u64) << 16) ^ to as u64);
        let u = rng.next_u64() as f64 / u64::MAX as f64;
        u >= self.config.loss
    }

    /// One round: every live robot builds its bundle, then hears its neighbours.
    /// Returns whether anything changed.
    pub fn step(&mut self) -> bool {
        self.round += 1;
        let before: Vec<(Vec<usize>, Vec<usize>)> = self
            .agents
            .iter()
            .map(|a| (a.bundle.clone(), a.z.clone()))
            .collect();
        let world = World {
            tasks: &self.tasks,
            score: &self.score,
            travel: self.travel,
            max_bundle: self.config.max_bundle,
        };
        for (i, a) in self.agents.iter_mut().enumerate() {
            a.build_bundle(i, &world);
        }
        let snapshot: Vec<(Vec<f64>, Vec<usize>, Vec<usize>)> = self
            .agents
            .iter()
            .enumerate()
            .map(|(k, a)| {
                let mut s = a.s.clone();
                s[k] = self.round;
                (a.y.clone(), a.z.clone(), s)
            })
            .collect();
        for i in 0..self.agents.len() {
            if !self.agents[i].alive {
                continue;
            }
            for idx in 0..self.neighbours[i].len() {
                let k = self.neighbours[i][idx];
                if !self.agents[k].alive {
                    continue;
                }
                self.messages += 1;
                if !self.delivered(k, i) {
                    self.lost += 1;
                    continue;
                }
                let (ky, kz, ks) = &snapshot[k];
                self.agents[i].receive(i, k, ky, kz, ks);
            }
            self.agents[i].release(i);
        }
        self.agents
            .iter()
            .zip(before)
            .any(|(a, (b, z))| a.bundle != b || a.z != z)
    }

    /// Whether every live robot agrees on every task's winner with every robot it can reach
    /// (robots in different components of the graph cannot agree, and their allocations may
    /// conflict: [`Allocation::conflict_free`] tells).
    pub fn agreed(&self) -> bool {
        let n = self.agents.len();
        let mut comp = vec![usize::MAX; n];
        for s in 0..n {
            if comp[s] != usize::MAX || !self.agents[s].alive {
                continue;
            }
            comp[s] = s;
            let mut stack = vec![s];
            while let Some(u) = stack.pop() {
                for &v in &self.neighbours[u] {
                    if comp[v] == usize::MAX && self.agents[v].alive {
                        comp[v] = s;
                        stack.push(v);
                    }
                }
            }
        }
        (0..n)
            .filter(|&i| self.agents[i].alive)
            .all(|i| self.agents[i].z == self.agents[comp[i]].z)
    }

    /// Runs rounds until a round changes nothing and everyone agrees.
    pub fn run(&mut self) -> CbbaReport {
        let start = self.round;
        let mut converged = false;
        // The state is final from the last round that changed it.
        let mut last_change = 0;
        while self.round - start < self.config.max_rounds {
            let changed = self.step();
            if changed {
                last_change = self.round - start;
            } else if self.agreed() {
                converged = true;
                break;
            }
        }
        let rounds = self.round - start;
        let agreed = converged && self.current().conflict_free(self.tasks.len());
        self.report(rounds, converged, agreed.then_some(last_change))
    }

    fn current(&self) -> Allocation {
        Allocation {
            routes: self.agents.iter().map(|a| a.path.clone()).collect(),
        }
    }

    fn report(&self, rounds: usize, converged: bool, agreed_round: Option<usize>) -> CbbaReport {
        let allocation = Allocation {
            routes: self.agents.iter().map(|a| a.path.clone()).collect(),
        };
        let starts: Vec<P2> = self.agents.iter().map(|a| a.start).collect();
        let total = allocation.total(&self.score, &starts, &self.tasks, self.travel);
        CbbaReport {
            allocation,
            total,
            rounds,
            agreed_round,
            converged,
            messages: self.messages,
            lost: self.lost,
        }
    }
}

/// One robot's CBBA on its own, for running over a real network (`aeroswarm ros2 coop
/// allocate`): the same bundle building, decision table and release as [`Cbba`], with the
/// robot's consensus vectors sent and heard as messages ([`Consensus`]) instead of through a
/// shared array. Timestamps are the senders' send times (any clock every robot shares, such as
/// nanoseconds of the wall clock on one host or of synchronised hosts), as in the asynchronous
/// CBBA of Johnson, Ponda, Choi and How (2010).
#[derive(Debug, Clone, PartialEq)]
pub struct CbbaAgent {
    id: usize,
    agent: Agent,
    tasks: Vec<Task>,
    score: Score,
    max_bundle: usize,
}

/// What a robot tells its neighbours: its winning bids, winners and the freshness of what it
/// knows of every robot.
#[derive(Debug, Clone, PartialEq)]
pub struct Consensus {
    /// The sender.
    pub robot: usize,
    /// Winning bid per task, as the sender believes (`y`).
    pub y: Vec<f64>,
    /// Winner per task (`z`; `None`: nobody).
    pub z: Vec<Option<usize>>,
    /// Per robot, the time of the sender's latest information from it (`s`); the sender's own
    /// entry is the send time.
    pub s: Vec<u64>,
}

impl CbbaAgent {
    /// Robot `id` of `robots`, starting at `start`.
    pub fn new(id: usize, robots: usize, start: P2, score: Score, max_bundle: usize) -> Self {
        CbbaAgent {
            id,
            agent: Agent {
                start,
                bundle: Vec::new(),
                path: Vec::new(),
                y: Vec::new(),
                z: Vec::new(),
                s: vec![0; robots],
                alive: true,
            },
            tasks: Vec::new(),
            score,
            max_bundle: max_bundle.max(1),
        }
    }

    /// The robot.
    pub fn id(&self) -> usize {
        self.id
    }

    /// A new task, numbered in arrival order (every robot must number them alike).
    pub fn add_task(&mut self, t: Task) {
        self.tasks.push(t);
        self.agent.y.push(0.0);
        self.agent.z.push(NONE);
    }

    /// The tasks known.
    pub fn tasks(&self) -> &[Task] {
        &self.tasks
    }

    /// Phase 1: adds tasks to the bundle while it can outbid the known winners. Returns
    /// whether the bundle changed.
    pub fn bid(&mut self, travel: &dyn Travel) -> bool {
        let before = self.agent.bundle.clone();
        let world = World {
            tasks: &self.tasks,
            score: &self.score,
            travel,
            max_bundle: self.max_bundle,
        };
        self.agent.build_bundle(self.id, &world);
        self.agent.bundle != before
    }

    /// The message to send at time `now`.
    pub fn consensus(&self, now: u64) -> Consensus {
        let mut s: Vec<u64> = self.agent.s.iter().map(|&t| t as u64).collect();
        s[self.id] = now;
        Consensus {
            robot: self.id,
            y: self.agent.y.clone(),
            z: self
                .agent
                .z
                .iter()
                .map(|&w| (w != NONE).then_some(w))
                .collect(),
            s,
        }
    }

    /// Phase 2: hears a neighbour's message (the decision table, then releases every task
    /// after the first it lost). Entries for robots or tasks it does not know are ignored.
    /// Returns whether its winners changed.
    pub fn hear(&mut self, c: &Consensus) -> bool {
        let robots = self.agent.s.len();
        if c.robot == self.id || c.robot >= robots {
            return false;
        }
        let before = self.agent.z.clone();
        let kz: Vec<usize> =
            c.z.iter()
                .map(|w| w.filter(|&r| r < robots).unwrap_or(NONE))
                .collect();
        let ks: Vec<usize> = c.s.iter().take(robots).map(|&t| t as usize).collect();
        if ks.len() < robots {
            return false;
        }
        self.agent.receive(self.id, c.robot, &c.y, &kz, &ks);
        self.agent.release(self.id);
        self.agent.z != before
    }

    /// Robot `r` is gone (silent too long): every bid it held is forgotten, so the tasks are
    /// bid for again.
    pub fn forget(&mut self, r: usize) {
        for j in 0..self.agent.z.len() {
            if self.agent.z[j] == r {
                self.agent.z[j] = NONE;
                self.agent.y[j] = 0.0;
            }
        }
    }

    /// Its tasks in visiting order.
    pub fn path(&self) -> &[usize] {
        &self.agent.path
    }

    /// Its tasks in the order added, with its bid for each (their sum is its route's score).
    pub fn won(&self) -> Vec<(usize, f64)> {
        self.agent
            .bundle
            .iter()
            .map(|&j| (j, self.agent.y[j]))
            .collect()
    }

    /// Who it believes wins task `j`.
    pub fn winner(&self, j: usize) -> Option<usize> {
        self.agent.z.get(j).copied().filter(|&w| w != NONE)
    }
}

/// Neighbours within `range_m` of each other.
pub fn disc_graph(positions: &[P2], range_m: f64) -> Vec<Vec<usize>> {
    (0..positions.len())
        .map(|i| {
            (0..positions.len())
                .filter(|&j| j != i && (positions[i] - positions[j]).norm() <= range_m)
                .collect()
        })
        .collect()
}

/// The graph's diameter in hops (`None` when it is not connected), by breadth-first search
/// from every node.
pub fn diameter(neighbours: &[Vec<usize>]) -> Option<usize> {
    let n = neighbours.len();
    let mut worst = 0;
    for s in 0..n {
        let mut dist = vec![usize::MAX; n];
        dist[s] = 0;
        let mut queue = std::collections::VecDeque::from([s]);
        while let Some(u) = queue.pop_front() {
            for &v in &neighbours[u] {
                if dist[v] == usize::MAX {
                    dist[v] = dist[u] + 1;
                    queue.push_back(v);
                }
            }
        }
        let far = *dist.iter().max()?;
        if far == usize::MAX {
            return None;
        }
        worst = worst.max(far);
    }
    Some(worst)
}
