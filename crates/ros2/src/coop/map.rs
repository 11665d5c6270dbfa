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
/// Most cells over all robots' maps (memory: about 6 bytes a cell).
pub const MAX_TOTAL_CELLS: usize = 100_000_000;
/// Most beams in one scan (a larger scan is dropped).
pub const MAX_BEAMS: usize = 100_000;
/// Most scans, and most poses, waiting for their partner per robot (the oldest go first).
pub const MAX_PENDING: usize = 1000;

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
        let side = cells.round() as usize;
        if self.robots.saturating_mul(side * side) > MAX_TOTAL_CELLS {
            return Err(Ros2Error::Config(format!(
                "map: {} robots' maps of {side} x {side} cells exceed {MAX_TOTAL_CELLS} cells in all",
                self.robots
            )));
        }
        if !(self.search_m > 0.0 && self.search_m <= self.size_m) {
            return Err(Ros2Error::Config(format!(
                "map: the pose search must be positive and at most the map's side ({} m), got {}",
                self.size_m, self.search_m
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
    /// Scans and poses dropped as unusable.
    pub dropped: u64,
}

struct Mapper {
    grid: LogOdds,
    done: BTreeSet<i64>,
    scans: BTreeMap<i64, Scan>,
    poses: BTreeMap<i64, Pose2>,
    scan_sub: Sub<LaserScan>,
    pose_sub: Sub<PoseStamped>,
    out: Pub<OccupancyGrid>,
}

impl Mapper {
    /// Takes what arrived and integrates every sweep whose pose is known; (sweeps
    /// integrated, inputs dropped as unusable).
    fn work(&mut self, reach_m: f64) -> (u64, u64) {
        let mut dropped = 0;
        while let Some(s) = self.scan_sub.take() {
            let k = stamp_ns(&s.header.stamp);
            match scan(&s, reach_m) {
                Some(sc) if !self.done.contains(&k) => {
                    self.scans.insert(k, sc);
                    while self.scans.len() > MAX_PENDING {
                        self.scans.pop_first();
                    }
                }
                Some(_) => {}
                None => dropped += 1,
            }
        }
        while let Some(p) = self.pose_sub.take() {
            let k = stamp_ns(&p.header.stamp);
            let q = &p.pose;
            let pose = Pose2 {
                x: q.position.x,
                y: q.position.y,
                theta: yaw(q),
            };
            if !(pose.x.is_finite() && pose.y.is_finite() && pose.theta.is_finite()) {
                dropped += 1;
            } else if !self.done.contains(&k) {
                self.poses.insert(k, pose);
                while self.poses.len() > MAX_PENDING {
                    self.poses.pop_first();
                }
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
                self.grid.integrate(p, &s);
                self.done.insert(*k);
            }
        }
        (ready.len() as u64, dropped)
    }
}

/// A `LaserScan` as the mapper takes it, or `None` when it cannot be used (no finite
/// positive `range_max`, angles not finite, more than [`MAX_BEAMS`] beams). As REP 117 has it,
/// `+Inf` is no object within range (clear space to `range_max`), and NaN, `-Inf` and any
/// range outside `[range_min, range_max]` are no reading (the beam is skipped); `range_max`
/// itself is cut to `reach_m` (the map's diagonal), so no beam walks further than the map.
fn scan(s: &LaserScan, reach_m: f64) -> Option<Scan> {
    let (min, max) = (s.range_min as f64, s.range_max as f64);
    let usable = max.is_finite()
        && max > 0.0
        && s.angle_min.is_finite()
        && s.angle_increment.is_finite()
        && s.ranges.len() <= MAX_BEAMS;
    if !usable {
        return None;
    }
    let range_max = max.min(reach_m);
    Some(Scan {
        angle_min: s.angle_min as f64,
        angle_increment: s.angle_increment as f64,
        range_max,
        ranges: s
            .ranges
            .iter()
            .map(|&r| {
                let r = r as f64;
                // NaN: `LogOdds::integrate` marks nothing along a NaN beam.
                if r == f64::INFINITY {
                    range_max
                } else if !(r >= min && r <= max) {
                    f64::NAN
                } else {
                    r.min(range_max)
                }
            })
            .collect(),
    })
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
    let reach_m = cfg.size_m * std::f64::consts::SQRT_2;
    let t0 = Instant::now();
    let mut changed = false;
    let mut last = Instant::now();
    while running(c, t0) {
        let mut got = 0;
        for m in &mut mappers {
            let (n, bad) = m.work(reach_m);
            got += n;
            report.dropped += bad;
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

#[cfg(test)]
mod tests {
    use super::*;

    fn laser(ranges: Vec<f32>, range_max: f32) -> LaserScan {
        LaserScan {
            angle_min: 0.0,
            angle_increment: 0.1,
            range_min: 0.2,
            range_max,
            ranges,
            ..Default::default()
        }
    }

    #[test]
    fn scans_follow_rep_117_and_never_walk_past_the_map() {
        let s = scan(
            &laser(
                vec![1.0, f32::INFINITY, f32::NAN, f32::NEG_INFINITY, 0.1, 50.0],
                10.0,
            ),
            100.0,
        )
        .unwrap();
        assert_eq!(s.ranges[0], 1.0);
        assert_eq!(s.ranges[1], 10.0, "+Inf: clear to range_max");
        for k in 2..6 {
            assert!(
                s.ranges[k].is_nan(),
                "beam {k} is no reading: {}",
                s.ranges[k]
            );
        }
        // An infinite range_max is no scan; a huge one is cut to the map's reach.
        assert!(scan(&laser(vec![1.0], f32::INFINITY), 100.0).is_none());
        let far = scan(&laser(vec![1e30], 1e30), 68.0).unwrap();
        assert_eq!(far.range_max, 68.0);
        assert_eq!(far.ranges[0], 68.0);
        assert!(scan(&laser(vec![1.0; MAX_BEAMS + 1], 10.0), 100.0).is_none());
        // Integrating the cut scan touches at most the cells of the map.
        let mut g = LogOdds::new(Grid::unknown(
            10,
            10,
            1.0,
            Pose2 {
                x: -5.0,
                y: -5.0,
                theta: 0.0,
            },
        ));
        g.integrate(
            Pose2 {
                x: 0.0,
                y: 0.0,
                theta: 0.0,
            },
            &far,
        );
        // The one beam (along +x, clear to the cut range) marks the five cells from the robot
        // to the edge free and nothing else.
        let known: Vec<usize> = (0..100).filter(|&k| g.to_grid().data[k] >= 0).collect();
        assert_eq!(known, vec![55, 56, 57, 58, 59], "{known:?}");
        assert!(known.iter().all(|&k| g.to_grid().data[k] < 50));
    }
}
