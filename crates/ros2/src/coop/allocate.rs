//! `aeroswarm ros2 coop allocate`: CBBA over the network, one [`CbbaAgent`] per hosted robot.
//!
//! A robot joins when its position arrives on `/robot_i/odom`. Tasks come on `/swarm/tasks`
//! (`aeroswarm/SwarmTask`, latched, numbered from 0; a task is taken only once every lower
//! number is known, so every robot numbers them alike). Every `period_s` each robot builds its
//! bundle and sends its consensus vectors on `/swarm/cbba`; it hears the messages of robots
//! within `range_m` (the radio range, from the positions the messages carry) through CBBA's
//! decision table. A robot silent for `silence_s` is taken as failed: its bids are forgotten
//! and its tasks bid for again. Each robot announces what it won on `/swarm/task` (winner, its
//! bid; the bids of a robot sum to its route's score) every second.
//!
//! CBBA's timestamps are the send times in nanoseconds of the wall clock: nodes on several
//! machines need synchronised clocks (NTP or PTP, as any multi-machine ROS 2 system does).

use std::collections::BTreeMap;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use aeroswarm_coop::allocation::cbba::{CbbaAgent, Consensus};
use aeroswarm_coop::allocation::{Euclidean, P2, Score, Task};

use super::{CoopConfig, Team, running, stamp_ns, swarm_task, time_of_ns};
use crate::bus::{Bus, Pub, Ros2Error, Sub};
use crate::msgs::{CbbaConsensus, Odometry, Point, SwarmTask};
use crate::qos;

/// Most tasks a team allocates.
pub const MAX_TASKS: usize = 10_000;
/// Furthest a peer's timestamps may be ahead of this node's clock (s).
pub const MAX_CLOCK_AHEAD_S: f64 = 10.0;

/// Settings of the allocation node.
#[derive(Debug, Clone)]
pub struct AllocateConfig {
    /// Name, domain, stop, recording.
    pub coop: CoopConfig,
    /// The team, and which robots this node runs.
    pub team: Team,
    /// What a route is worth.
    pub score: Score,
    /// Most tasks a robot takes.
    pub bundle: usize,
    /// Radio range (m).
    pub range_m: f64,
    /// Consensus messages every this long (s).
    pub period_s: f64,
    /// A robot silent this long is taken as failed (s).
    pub silence_s: f64,
}

/// What the node did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AllocateReport {
    /// Consensus messages sent.
    pub sent: u64,
    /// Consensus messages heard (from robots in range).
    pub heard: u64,
    /// Robots taken as failed.
    pub failed: Vec<usize>,
    /// Network messages refused (malformed, another team size, a clock far ahead).
    pub refused: u64,
    /// Tasks known at the end.
    pub tasks: usize,
    /// Per hosted robot: the tasks it won, with its bids.
    pub won: Vec<(usize, Vec<(usize, f64)>)>,
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

struct Node<'a> {
    cfg: &'a AllocateConfig,
    agents: BTreeMap<usize, CbbaAgent>,
    /// Tasks by number, and how many (from 0, without a gap) the agents have.
    tasks: BTreeMap<usize, Task>,
    taken: usize,
    /// Robot positions and when each was last heard.
    positions: Vec<Option<P2>>,
    last_heard: Vec<Option<Instant>>,
    failed: Vec<bool>,
    report: AllocateReport,
    rounds: u32,
}

/// Runs the node until stopped.
pub fn run(cfg: &AllocateConfig, log: &mut dyn FnMut(&str)) -> Result<AllocateReport, Ros2Error> {
    if !(cfg.range_m > 0.0 && cfg.period_s > 0.0 && cfg.silence_s > cfg.period_s) {
        return Err(Ros2Error::Config(
            "allocate: range and period must be positive and silence longer than the period".into(),
        ));
    }
    let c = &cfg.coop;
    let mut bus = Bus::new(
        "coop_allocate",
        &c.ros_args,
        c.domain_id,
        c.record.as_deref(),
    )?;
    let tasks_sub: Sub<SwarmTask> =
        bus.subscription("swarm/tasks", qos::latched_keep_last(MAX_TASKS))?;
    let cbba_sub: Sub<CbbaConsensus> =
        bus.subscription("swarm/cbba", qos::reliable_keep_last(1000))?;
    let cbba_pub: Pub<CbbaConsensus> = bus.publisher("swarm/cbba", qos::reliable_keep_last(100))?;
    let awards: Pub<SwarmTask> = bus.publisher("swarm/task", qos::reliable_keep_last(1000))?;
    let mut odom: Vec<(usize, Sub<Odometry>)> = Vec::new();
    for &i in &cfg.team.host {
        odom.push((
            i,
            bus.subscription(&format!("robot_{i}/odom"), qos::ros_default())?,
        ));
    }
    let n = cfg.team.robots;
    let mut node = Node {
        cfg,
        agents: BTreeMap::new(),
        tasks: BTreeMap::new(),
        taken: 0,
        positions: vec![None; n],
        last_heard: vec![None; n],
        failed: vec![false; n],
        report: AllocateReport::default(),
        rounds: 0,
    };
    log(&format!(
        "coop allocate: robots {:?} of {n}, bundles of {}, radio range {} m",
        cfg.team.host, cfg.bundle, cfg.range_m
    ));
    let t0 = Instant::now();
    let mut next_award = Instant::now();
    let mut last_change = Instant::now();
    let mut agreed_logged = false;
    while running(c, t0) {
        for (i, sub) in &odom {
            while let Some(m) = sub.take() {
                node.join(
                    *i,
                    P2::new(m.pose.pose.position.x, m.pose.pose.position.y),
                    log,
                );
            }
        }
        while let Some(t) = tasks_sub.take() {
            node.offer(&t);
        }
        let mut changed = node.take_tasks();
        while let Some(m) = cbba_sub.take() {
            changed |= node.hear(&m, log);
        }
        changed |= node.notice_silence(log);
        changed |= node.round(&cbba_pub);
        if changed {
            last_change = Instant::now();
            agreed_logged = false;
        } else if !agreed_logged && last_change.elapsed() > Duration::from_secs(2) && node.taken > 0
        {
            log(&format!(
                "coop allocate: stable for 2 s at {} tasks: {}",
                node.taken,
                node.summary()
            ));
            agreed_logged = true;
        }
        if Instant::now() >= next_award {
            node.announce(&awards);
            next_award += Duration::from_secs(1);
        }
        std::thread::sleep(Duration::from_secs_f64(cfg.period_s));
    }
    node.report.tasks = node.taken;
    node.report.won = node.agents.iter().map(|(i, a)| (*i, a.won())).collect();
    bus.finish()?;
    Ok(node.report)
}

impl Node<'_> {
    fn join(&mut self, i: usize, at: P2, log: &mut dyn FnMut(&str)) {
        if !(at.x.is_finite() && at.y.is_finite()) {
            return;
        }
        // Bids are from where a robot joined (its route starts there); the radio range is
        // judged from where it is now.
        self.positions[i] = Some(at);
        if self.agents.contains_key(&i) {
            return;
        }
        let mut a = CbbaAgent::new(i, self.cfg.team.robots, at, self.cfg.score, self.cfg.bundle);
        for j in 0..self.taken {
            a.add_task(self.tasks[&j]);
        }
        self.agents.insert(i, a);
        log(&format!(
            "coop allocate: robot {i} joins at ({:.1}, {:.1})",
            at.x, at.y
        ));
    }

    fn offer(&mut self, t: &SwarmTask) {
        let id = t.task_id as usize;
        if id < MAX_TASKS
            && t.reward.is_finite()
            && t.position.x.is_finite()
            && t.position.y.is_finite()
        {
            self.tasks.entry(id).or_insert(Task {
                position: [t.position.x, t.position.y],
                reward: t.reward,
            });
        }
    }

    /// Hands the agents every task numbered next without a gap; true if any.
    fn take_tasks(&mut self) -> bool {
        let mut any = false;
        while let Some(t) = self.tasks.get(&self.taken).copied() {
            for a in self.agents.values_mut() {
                a.add_task(t);
            }
            self.taken += 1;
            any = true;
        }
        any
    }

    fn in_range(&self, a: P2, b: P2) -> bool {
        (a - b).norm() <= self.cfg.range_m
    }

    /// A network message as CBBA takes it, or why not: from a robot of the team not run
    /// here, one timestamp per robot, bids finite and not negative, no timestamp more than
    /// [`MAX_CLOCK_AHEAD_S`] ahead of this clock (one peer's bad clock would otherwise make
    /// every honest message look old, through every robot that heard it).
    fn consensus(&self, m: &CbbaConsensus) -> Result<Consensus, String> {
        let n = self.cfg.team.robots;
        let k = usize::try_from(m.robot)
            .ok()
            .filter(|&k| k < n && !self.cfg.team.hosts(k))
            .ok_or_else(|| format!("robot {} is not a robot of the team run elsewhere", m.robot))?;
        if m.timestamps.len() != n {
            return Err(format!(
                "robot {k} sends {} timestamps for a team of {n} (a node started with another \
                 --robots?)",
                m.timestamps.len()
            ));
        }
        let taken = self.taken.min(m.winning_bids.len()).min(m.winners.len());
        let y = m.winning_bids[..taken].to_vec();
        if y.iter().any(|b| !(b.is_finite() && *b >= 0.0)) {
            return Err(format!(
                "robot {k} sends a bid that is not a finite positive number"
            ));
        }
        let horizon = now_ns().saturating_add((MAX_CLOCK_AHEAD_S * 1e9) as u64);
        let s: Vec<u64> = m
            .timestamps
            .iter()
            .map(|t| stamp_ns(t).max(0) as u64)
            .collect();
        if s.iter().any(|&t| t > horizon) {
            return Err(format!(
                "robot {k} sends timestamps more than {MAX_CLOCK_AHEAD_S} s ahead of this clock"
            ));
        }
        if !(m.position.x.is_finite() && m.position.y.is_finite()) {
            return Err(format!("robot {k} sends a position that is not finite"));
        }
        Ok(Consensus {
            robot: k,
            y,
            z: m.winners[..taken]
                .iter()
                .map(|&w| usize::try_from(w).ok())
                .collect(),
            s,
        })
    }

    /// Hears a message from the network (hosted robots hear each other directly).
    fn hear(&mut self, m: &CbbaConsensus, log: &mut dyn FnMut(&str)) -> bool {
        let c = match self.consensus(m) {
            Ok(c) => c,
            Err(why) => {
                self.report.refused += 1;
                if self.report.refused == 1 {
                    log(&format!(
                        "coop allocate: message refused (first of its kind): {why}"
                    ));
                }
                return false;
            }
        };
        let k = c.robot;
        let at = P2::new(m.position.x, m.position.y);
        self.positions[k] = Some(at);
        self.last_heard[k] = Some(Instant::now());
        self.failed[k] = false;
        let mut changed = false;
        let ids: Vec<usize> = self.agents.keys().copied().collect();
        for i in ids {
            let near = self.positions[i].is_some_and(|p| self.in_range(p, at));
            if near && let Some(a) = self.agents.get_mut(&i) {
                self.report.heard += 1;
                changed |= a.hear(&c);
            }
        }
        changed
    }

    /// Robots silent too long are forgotten; true if one was.
    fn notice_silence(&mut self, log: &mut dyn FnMut(&str)) -> bool {
        let mut any = false;
        for k in 0..self.cfg.team.robots {
            let silent =
                self.last_heard[k].is_some_and(|t| t.elapsed().as_secs_f64() > self.cfg.silence_s);
            if silent && !self.failed[k] {
                self.failed[k] = true;
                for a in self.agents.values_mut() {
                    a.forget(k);
                }
                if !self.report.failed.contains(&k) {
                    self.report.failed.push(k);
                }
                log(&format!(
                    "coop allocate: robot {k} silent for {} s: its tasks are bid for again",
                    self.cfg.silence_s
                ));
                any = true;
            }
        }
        any
    }

    /// Bids, then tells every robot in range; true if a bundle or winner changed.
    fn round(&mut self, out: &Pub<CbbaConsensus>) -> bool {
        self.rounds += 1;
        let mut changed = false;
        for a in self.agents.values_mut() {
            changed |= a.bid(&Euclidean);
        }
        let now = now_ns();
        let msgs: Vec<Consensus> = self.agents.values().map(|a| a.consensus(now)).collect();
        let ids: Vec<usize> = self.agents.keys().copied().collect();
        for c in &msgs {
            let at = self.positions[c.robot].unwrap_or_default();
            out.publish(CbbaConsensus {
                header: crate::msgs::Header {
                    stamp: time_of_ns(now as i64),
                    frame_id: "map".into(),
                },
                robot: c.robot as i32,
                position: Point {
                    x: at.x,
                    y: at.y,
                    z: 0.0,
                },
                winning_bids: c.y.clone(),
                winners: c.z.iter().map(|w| w.map_or(-1, |r| r as i32)).collect(),
                timestamps: c.s.iter().map(|&t| time_of_ns(t as i64)).collect(),
            });
            self.report.sent += 1;
            for &i in &ids {
                let near = i != c.robot && self.positions[i].is_some_and(|p| self.in_range(p, at));
                if near && let Some(a) = self.agents.get_mut(&i) {
                    changed |= a.hear(c);
                }
            }
        }
        changed
    }

    /// Each hosted robot's won tasks on `/swarm/task`.
    fn announce(&self, out: &Pub<SwarmTask>) {
        for (i, a) in &self.agents {
            for (j, bid) in a.won() {
                out.publish(swarm_task(j, &a.tasks()[j], Some((*i, bid)), self.rounds));
            }
        }
    }

    fn summary(&self) -> String {
        let won: usize = self.agents.values().map(|a| a.won().len()).sum();
        let total: f64 = self
            .agents
            .values()
            .flat_map(|a| a.won())
            .map(|(_, b)| b)
            .sum();
        format!(
            "robots here won {won} tasks worth {total:.4} (routes {})",
            self.agents
                .iter()
                .map(|(i, a)| format!("{i}:{:?}", a.path()))
                .collect::<Vec<_>>()
                .join(" ")
        )
    }
}
