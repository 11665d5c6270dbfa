//! `aeroswarm ros2 coop map`: occupancy-grid mapping and map merging on live topics.
//!
//! Each robot's lidar sweeps on `/robot_i/scan` are paired by stamp with its pose in its own
//! map frame on `/robot_i/pose` and integrated (log-odds, `aeroswarm-coop`'s
//! [`LogOdds`]) into a square grid centred on its start; each sweep once, so a player or
//! driver that repeats sweeps (best-effort scans get lost) does no harm. The robot's map goes
//! out on `/robot_i/map` and the merge on `/swarm/map` (both latched, as `map_server` and
//! `multirobot_map_merge` publish maps), at most once a `publish_period_s`, when something
//! changed. The merge uses each robot's known start pose in the common frame (as map_merge's
//! `init_pose` parameters), or transforms into robot 0's map estimated from the maps themselves
//! (robot 0 at its given start pose, or defining the common frame).

use std::collections::{BTreeMap, BTreeSet};
use std::time::Instant;

use aeroswarm_coop::mapping::grid::{Grid, LogOdds, Pose2, Scan};
use aeroswarm_coop::mapping::{merge_known, register};

use super::{CoopConfig, Team, occupancy, running, stamp_ns, yaw};
use crate::bus::{Bus, Pub, Ros2Error, Sub};
use crate::msgs::{LaserScan, OccupancyGrid, PoseStamped};
use crate::qos;

/// Most cells a side of a map (the grids are square).
pub const MAX_MAP_CELLS: usize = 8000;

/// Settings of the mapping node.
#[derive(Debug, Clone)]
pub struct MapConfig {
    /// Name, domain, stop, recording.
    pub coop: CoopConfig,
    /// Robots in the team (all mapped here).
    pub robots: usize,
    /// Side of every map (m).
    pub size_m: f64,
    /// Cell size (m).
    pub resolution_m: f64,
    /// Each robot's start pose in the common frame; robot 0's alone (or none): the others'
    /// estimated from the maps.
    pub init_poses: Vec<Pose2>,
    /// Largest offset the estimate searches (m).
    pub search_m: f64,
    /// Maps go out at most this often (s).
    pub publish_period_s: f64,
}

impl MapConfig {
    /// Checks the sizes.
    pub fn check(&self) -> Result<(), Ros2Error> {
        Team::new(self.robots, &[])?;
        let cells = self.size_m / self.resolution_m;
        if !(self.size_m > 0.0 && self.resolution_m > 0.0 && cells <= MAX_MAP_CELLS as f64) {
            return Err(Ros2Error::Config(format!(
                "map: size / resolution must be positive and at most {MAX_MAP_CELLS} cells a \
                 side, got {} / {}",
                self.size_m, self.resolution_m
            )));
        }
        if self.init_poses.len() > 1 && self.init_poses.len() != self.robots {
            return Err(Ros2Error::Config(format!(
                "map: give one initial pose per robot ({}), or robot 0's alone (the others \
                 estimated from the maps), or none; got {}",
                self.robots,
                self.init_poses.len()
            )));
        }
        Ok(())
    }

    fn frame(&self) -> Grid {
        let n = (self.size_m / self.resolution_m).round() as usize;
        let h = self.size_m / 2.0;
        Grid::unknown(
            n,
            n,
            self.resolution_m,
            Pose2 {
                x: -h,
                y: -h,
                theta: 0.0,
            },
        )
    }
}

/// What the node did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MapReport {
    /// Sweeps integrated, over all robots.
    pub sweeps: u64,
    /// Merges published.
    pub merges: u64,
}

struct Mapper {
    grid: LogOdds,
    done: BTreeSet<i64>,
    scans: BTreeMap<i64, LaserScan>,
    poses: BTreeMap<i64, Pose2>,
    scan_sub: Sub<LaserScan>,
    pose_sub: Sub<PoseStamped>,
    out: Pub<OccupancyGrid>,
}

impl Mapper {
    /// Takes what arrived and integrates every sweep whose pose is known; sweeps integrated.
    fn work(&mut self) -> u64 {
        while let Some(s) = self.scan_sub.take() {
            let k = stamp_ns(&s.header.stamp);
            if !self.done.contains(&k) {
                self.scans.insert(k, s);
            }
        }
        while let Some(p) = self.pose_sub.take() {
            let k = stamp_ns(&p.header.stamp);
            if !self.done.contains(&k) {
                let q = &p.pose;
                self.poses.insert(
                    k,
                    Pose2 {
                        x: q.position.x,
                        y: q.position.y,
                        theta: yaw(q),
                    },
                );
            }
        }
        let ready: Vec<i64> = self
            .scans
            .keys()
            .filter(|k| self.poses.contains_key(k))
            .copied()
            .collect();
        for k in &ready {
            if let (Some(s), Some(p)) = (self.scans.remove(k), self.poses.remove(k)) {
                self.grid.integrate(p, &scan(&s));
                self.done.insert(*k);
            }
        }
        ready.len() as u64
    }
}

/// A `LaserScan` as the mapper takes it (ranges beyond `range_max` or not finite: no hit).
fn scan(s: &LaserScan) -> Scan {
    Scan {
        angle_min: s.angle_min as f64,
        angle_increment: s.angle_increment as f64,
        range_max: s.range_max as f64,
        ranges: s
            .ranges
            .iter()
            .map(|&r| {
                if r.is_finite() {
                    r as f64
                } else {
                    s.range_max as f64
                }
            })
            .collect(),
    }
}

/// Runs the node until stopped.
pub fn run(cfg: &MapConfig, log: &mut dyn FnMut(&str)) -> Result<MapReport, Ros2Error> {
    cfg.check()?;
    let c = &cfg.coop;
    let mut bus = Bus::new("coop_map", &c.ros_args, c.domain_id, c.record.as_deref())?;
    let frame = cfg.frame();
    let mut mappers = Vec::new();
    for i in 0..cfg.robots {
        mappers.push(Mapper {
            grid: LogOdds::new(frame.clone()),
            done: BTreeSet::new(),
            scans: BTreeMap::new(),
            poses: BTreeMap::new(),
            scan_sub: bus.subscription(&format!("robot_{i}/scan"), qos::sensor_data())?,
            pose_sub: bus.subscription(&format!("robot_{i}/pose"), qos::reliable_keep_last(100))?,
            out: bus.publisher(&format!("robot_{i}/map"), qos::map())?,
        });
    }
    let merged: Pub<OccupancyGrid> = bus.publisher("swarm/map", qos::map())?;
    log(&format!(
        "coop map: {} robots, {} m maps at {} m, merged with {}",
        cfg.robots,
        cfg.size_m,
        cfg.resolution_m,
        if cfg.init_poses.len() < cfg.robots.max(2) {
            "transforms estimated from the maps"
        } else {
            "the known start poses"
        }
    ));
    let mut report = MapReport::default();
    let t0 = Instant::now();
    let mut changed = false;
    let mut last = Instant::now();
    while running(c, t0) {
        let mut got = 0;
        for m in &mut mappers {
            got += m.work();
        }
        report.sweeps += got;
        changed |= got > 0;
        if changed && last.elapsed().as_secs_f64() >= cfg.publish_period_s {
            let t = t0.elapsed().as_secs_f64();
            let grids: Vec<Grid> = mappers.iter().map(|m| m.grid.to_grid()).collect();
            for (m, g) in mappers.iter().zip(&grids) {
                m.out.publish(occupancy(g, t));
            }
            let (g, note) = merge(cfg, &grids, &frame);
            merged.publish(occupancy(&g, t));
            report.merges += 1;
            let known = g.data.iter().filter(|v| **v >= 0).count();
            log(&format!(
                "coop map: {} sweeps, /swarm/map with {known} cells known{note}",
                report.sweeps
            ));
            changed = false;
            last = Instant::now();
        }
        if got == 0 {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    }
    bus.finish()?;
    Ok(report)
}

/// The merge of `grids`, and a note on the transforms used.
fn merge(cfg: &MapConfig, grids: &[Grid], frame: &Grid) -> (Grid, String) {
    if cfg.init_poses.len() == grids.len() && grids.len() > 1 {
        let with: Vec<(&Grid, Pose2)> = grids.iter().zip(cfg.init_poses.iter().copied()).collect();
        return (merge_known(&with, frame), String::new());
    }
    // Robot 0's map anchors the merge (at its given start pose, or as the common frame).
    let anchor = cfg.init_poses.first().copied().unwrap_or(Pose2 {
        x: 0.0,
        y: 0.0,
        theta: 0.0,
    });
    let mut with = vec![(&grids[0], anchor)];
    let mut note = String::new();
    for (k, g) in grids.iter().enumerate().skip(1) {
        let r = register(&grids[0], g, cfg.search_m);
        note.push_str(&format!(
            "; robot {k} estimated at ({:.2}, {:.2}, {:.3} rad) in robot 0's map, confidence {:.2}",
            r.transform.x, r.transform.y, r.transform.theta, r.confidence
        ));
        with.push((g, anchor.compose(&r.transform)));
    }
    (merge_known(&with, frame), note)
}
