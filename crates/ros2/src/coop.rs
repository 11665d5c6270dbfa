//! `aeroswarm ros2 coop localize|map|allocate SCENARIO`: the coordination scenarios
//! (`aeroswarm-coop`) played out on ROS 2 topics, so that ROS tools (RViz, Foxglove, `ros2
//! bag`) and other nodes see them as the second seed's robots would publish them:
//!
//! - localize: `/robot_i/odom` (`nav_msgs/Odometry`, dead reckoning) and `/robot_i/swarm_pose`
//!   (`geometry_msgs/PoseWithCovarianceStamped`, the distributed cooperative estimate with its
//!   x–y covariance), one track point per simulated second, played at `rate` points a second,
//!   in a loop;
//! - map: `/robot_i/scan` (`sensor_msgs/LaserScan`, every sweep the robot took),
//!   `/robot_i/map` (`nav_msgs/OccupancyGrid`, its own map) and `/swarm/map` (the merge),
//!   republished once a second (late subscribers get them);
//! - allocate: `/swarm/task` (`aeroswarm/msg/SwarmTask`, one per task: winner and bid from
//!   CBBA), republished once a second.
//!
//! The scenario runs first (in process, as `aeroswarm coop` runs it); the node then publishes.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use aeroswarm_coop::localization::scenario::Outcome;
use aeroswarm_coop::mapping::grid::{Grid, Pose2, cast_scan};
use aeroswarm_coop::scenarios::{AllocateReport, MapOutput, MapScenario};

use crate::bus::{Bus, Pub, Ros2Error, Stop, stopped};
use crate::msgs::{
    Covariance, Header, LaserScan, MapMetaData, OccupancyGrid, Odometry, Point, Pose,
    PoseWithCovariance, PoseWithCovarianceStamped, Quaternion, SwarmTask, Time,
};
use crate::qos;

/// Settings of the coordination node.
#[derive(Debug, Clone)]
pub struct CoopConfig {
    /// DDS domain.
    pub domain_id: u16,
    /// Track points (simulated seconds) per wall second (localize).
    pub rate: f64,
    /// Stop after this long (s); localize stops at the end of the tracks anyway.
    pub run_for_s: f64,
    /// Record to this MCAP file.
    pub record: Option<PathBuf>,
    /// Set to stop.
    pub stop: Option<Stop>,
    /// The node's `--ros-args`: its name, namespace and remapping rules.
    pub ros_args: crate::rosargs::RosArgs,
}

fn header(t: f64, frame: &str) -> Header {
    Header {
        stamp: Time::from_secs(t),
        frame_id: frame.into(),
    }
}

fn at(x: f64, y: f64) -> Pose {
    Pose {
        position: Point { x, y, z: 0.0 },
        orientation: Quaternion::default(),
    }
}

/// A grid as `nav_msgs/OccupancyGrid` (rotated origins carry their heading).
pub fn occupancy(g: &Grid, t: f64) -> OccupancyGrid {
    let o: Pose2 = g.origin;
    OccupancyGrid {
        header: header(t, "map"),
        info: MapMetaData {
            map_load_time: Time::from_secs(t),
            resolution: g.resolution as f32,
            width: g.width as u32,
            height: g.height as u32,
            origin: Pose {
                position: Point {
                    x: o.x,
                    y: o.y,
                    z: 0.0,
                },
                orientation: Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: (o.theta / 2.0).sin(),
                    w: (o.theta / 2.0).cos(),
                },
            },
        },
        data: g.data.clone(),
    }
}

fn wait_or_stop(cfg: &CoopConfig, t0: Instant, until: Duration) -> bool {
    while t0.elapsed() < until {
        if stopped(&cfg.stop) || t0.elapsed().as_secs_f64() > cfg.run_for_s {
            return false;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    !stopped(&cfg.stop) && t0.elapsed().as_secs_f64() <= cfg.run_for_s
}

/// Publishes a localization outcome; messages sent.
pub fn localize(
    cfg: &CoopConfig,
    out: &Outcome,
    log: &mut dyn FnMut(&str),
) -> Result<u64, Ros2Error> {
    let mut bus = Bus::new(
        "coop_localize",
        &cfg.ros_args,
        cfg.domain_id,
        cfg.record.as_deref(),
    )?;
    let q = qos::ros_default();
    let mut odom: Vec<Pub<Odometry>> = Vec::new();
    let mut est: Vec<Pub<PoseWithCovarianceStamped>> = Vec::new();
    for i in 0..out.tracks.len() {
        odom.push(bus.publisher(&format!("/robot_{i}/odom"), q.clone())?);
        est.push(bus.publisher(&format!("/robot_{i}/swarm_pose"), q.clone())?);
    }
    let steps = out.tracks.iter().map(Vec::len).max().unwrap_or(0);
    log(&format!(
        "coop localize: {} robots, {steps} track points at {} a second",
        out.tracks.len(),
        cfg.rate
    ));
    let t0 = Instant::now();
    let mut sent = 0;
    // Played in a loop until `run_for_s` (stamps keep counting), so late subscribers see it.
    for n in 0.. {
        let k = n % steps.max(1);
        let lap = (n / steps.max(1)) as f64 * steps as f64;
        if steps == 0 || !wait_or_stop(cfg, t0, Duration::from_secs_f64(n as f64 / cfg.rate)) {
            break;
        }
        for (i, track) in out.tracks.iter().enumerate() {
            let Some(p) = track.get(k) else { continue };
            let p = aeroswarm_coop::localization::scenario::TrackPoint { t: p.t + lap, ..*p };
            odom[i].publish(Odometry {
                header: header(p.t, "map"),
                child_frame_id: format!("robot_{i}/base_link"),
                pose: PoseWithCovariance {
                    pose: at(p.dead_reckoning[0], p.dead_reckoning[1]),
                    ..Default::default()
                },
                ..Default::default()
            });
            let mut c = Covariance::default();
            // Row-major 6×6 over (x, y, z, roll, pitch, yaw): x–y block.
            c.0[0] = p.distributed_cov[0];
            c.0[1] = p.distributed_cov[1];
            c.0[6] = p.distributed_cov[1];
            c.0[7] = p.distributed_cov[2];
            est[i].publish(PoseWithCovarianceStamped {
                header: header(p.t, "map"),
                pose: PoseWithCovariance {
                    pose: at(p.distributed[0], p.distributed[1]),
                    covariance: c,
                },
            });
            sent += 2;
        }
    }
    bus.finish()?;
    Ok(sent)
}

/// Publishes a map run; messages sent.
pub fn map(
    cfg: &CoopConfig,
    scenario: &MapScenario,
    out: &MapOutput,
    log: &mut dyn FnMut(&str),
) -> Result<u64, Ros2Error> {
    let mut bus = Bus::new(
        "coop_map",
        &cfg.ros_args,
        cfg.domain_id,
        cfg.record.as_deref(),
    )?;
    let mut scans: Vec<Pub<LaserScan>> = Vec::new();
    let mut maps: Vec<Pub<OccupancyGrid>> = Vec::new();
    for i in 0..scenario.robots.len() {
        scans.push(bus.publisher(&format!("/robot_{i}/scan"), qos::sensor_data())?);
        maps.push(bus.publisher(&format!("/robot_{i}/map"), qos::map())?);
    }
    let merged: Pub<OccupancyGrid> = bus.publisher("/swarm/map", qos::map())?;
    // The sweeps, as the robots' lidars saw them.
    let mut sweeps: Vec<Vec<LaserScan>> = Vec::new();
    for (i, r) in scenario.robots.iter().enumerate() {
        let mut v = Vec::new();
        for (k, s) in r.scans.iter().enumerate() {
            let sc = cast_scan(
                &out.truth,
                Pose2 {
                    x: s[0],
                    y: s[1],
                    theta: s[2],
                },
                scenario.beams,
                scenario.range_m,
            );
            v.push(LaserScan {
                header: header(k as f64, &format!("robot_{i}/laser")),
                angle_min: sc.angle_min as f32,
                angle_max: (sc.angle_min + sc.angle_increment * (sc.ranges.len().max(1) - 1) as f64)
                    as f32,
                angle_increment: sc.angle_increment as f32,
                time_increment: 0.0,
                scan_time: 1.0,
                range_min: 0.0,
                range_max: sc.range_max as f32,
                ranges: sc.ranges.iter().map(|r| *r as f32).collect(),
                intensities: Vec::new(),
            });
        }
        sweeps.push(v);
    }
    log(&format!(
        "coop map: {} robots, {} cells merged ({:.1} % right)",
        scenario.robots.len(),
        out.report.known_cells,
        100.0 * out.report.accuracy
    ));
    let t0 = Instant::now();
    let mut sent = 0;
    let mut k = 0u64;
    while wait_or_stop(cfg, t0, Duration::from_secs(k)) {
        let t = k as f64;
        for (i, local) in out.local.iter().enumerate() {
            for s in &sweeps[i] {
                scans[i].publish(s.clone());
                sent += 1;
            }
            maps[i].publish(occupancy(local, t));
            sent += 1;
        }
        merged.publish(occupancy(&out.merged, t));
        sent += 1;
        k += 1;
    }
    bus.finish()?;
    Ok(sent)
}

/// Publishes an allocation; messages sent.
pub fn allocate(
    cfg: &CoopConfig,
    report: &AllocateReport,
    log: &mut dyn FnMut(&str),
) -> Result<u64, Ros2Error> {
    let mut bus = Bus::new(
        "coop_allocate",
        &cfg.ros_args,
        cfg.domain_id,
        cfg.record.as_deref(),
    )?;
    // Every task once a second, spread over the second (a burst would overflow a default
    // keep-last-10 history on either side), with a writer history that holds them all.
    let q = qos::reliable_keep_last(report.tasks.len().max(10));
    let tasks: Pub<SwarmTask> = bus.publisher("/swarm/task", q)?;
    let mut winner = vec![-1i32; report.tasks.len()];
    for (r, route) in report.cbba_routes.iter().enumerate() {
        for &t in route {
            if let Some(w) = winner.get_mut(t) {
                *w = r as i32;
            }
        }
    }
    let round = report.cbba["rounds"].as_u64().unwrap_or(0) as u32;
    log(&format!(
        "coop allocate: {} tasks, {} assigned by CBBA",
        report.tasks.len(),
        winner.iter().filter(|w| **w >= 0).count()
    ));
    let t0 = Instant::now();
    let mut sent = 0;
    let mut k = 0u64;
    while wait_or_stop(cfg, t0, Duration::from_secs(k)) {
        let n = report.tasks.len().max(1) as f64;
        for (i, t) in report.tasks.iter().enumerate() {
            if !wait_or_stop(cfg, t0, Duration::from_secs_f64(k as f64 + i as f64 / n)) {
                break;
            }
            tasks.publish(SwarmTask {
                header: header(k as f64, "map"),
                task_id: i as u32,
                position: Point {
                    x: t.position[0],
                    y: t.position[1],
                    z: 0.0,
                },
                reward: t.reward,
                winner: winner[i],
                bid: if winner[i] >= 0 {
                    report.cbba_bids.get(i).copied().unwrap_or(0.0)
                } else {
                    0.0
                },
                round,
            });
            sent += 1;
        }
        k += 1;
    }
    bus.finish()?;
    Ok(sent)
}
