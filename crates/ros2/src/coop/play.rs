//! `aeroswarm ros2 play localize|map|allocate SCENARIO`: a coordination scenario of
//! `aeroswarm coop` as the sensor streams its robots would publish, so that the live nodes
//! ([`super::localize`], [`super::map`], [`super::allocate`]) can be run and checked against
//! the offline figures: the same seed gives the same streams as `aeroswarm coop` consumes.
//!
//! - localize: per step, each robot's `/robot_i/fix` (when it has one), `/robot_i/relative`
//!   and `/robot_i/odom` (the twist is the odometry, the pose dead reckoning), in that order,
//!   and `/robot_i/ground_truth`; before the first step `/robot_i/initialpose` (latched);
//! - map: each robot's sweeps, one a second, as `/robot_i/scan` with `/robot_i/pose` (its pose
//!   in its own map frame, same stamp), over and over (a lost best-effort scan comes round
//!   again); the true world on `/world/map` (latched);
//! - allocate: each robot's position on `/robot_i/odom` once a second, the tasks on
//!   `/swarm/tasks` (latched, every task), and the scenario's arriving tasks `arrive_after_s`
//!   later (on the first whole second after it).
//!
//! The player first waits (up to `wait_s`) until every stream it sends has a subscriber, so
//! that the first steps are not lost on nodes still starting.

use std::time::{Duration, Instant};

use aeroswarm_coop::localization::model::{Measurement, State, predict};
use aeroswarm_coop::localization::scenario::{Scenario, Step, Team};
use aeroswarm_coop::mapping::grid::{Pose2, cast_scan};
use aeroswarm_coop::scenarios::{AllocateScenario, MapScenario};

use super::{
    CoopConfig, header, occupancy, planar, running, swarm_task, wait_until, with_covariance,
};
use crate::bus::{Bus, Pub, Ros2Error};
use crate::msgs::{
    Covariance, LaserScan, OccupancyGrid, Odometry, PoseStamped, PoseWithCovariance,
    PoseWithCovarianceStamped, RelativeMeasurement, RelativeMeasurements, SwarmTask,
    TwistWithCovariance,
};
use crate::qos;

/// The player's node name.
pub const NODE_NAME: &str = "scenario_player";

/// Settings of the player.
#[derive(Debug, Clone)]
pub struct PlayConfig {
    /// Name, domain, stop, recording.
    pub coop: CoopConfig,
    /// Simulated seconds per wall second.
    pub speed: f64,
    /// How long to wait for subscribers before playing anyway (s).
    pub wait_s: f64,
    /// Allocate: the arriving tasks come this long after the first ones (s, wall).
    pub arrive_after_s: f64,
}

/// Depth of the player's reliable streams: a filter that falls this many steps behind loses
/// steps (the publisher's history is what a reliable writer can resend).
const DEPTH: usize = 1000;

/// Waits until every publisher has a subscriber (or `wait_s`); logs the outcome.
fn wait_for_readers(
    bus: &Bus,
    cfg: &PlayConfig,
    count: &dyn Fn(&Bus) -> (usize, usize),
    log: &mut dyn FnMut(&str),
) {
    let t0 = Instant::now();
    loop {
        let (matched, total) = count(bus);
        if matched == total {
            log(&format!(
                "play: all {total} streams have subscribers after {:.2} s",
                t0.elapsed().as_secs_f64()
            ));
            return;
        }
        if t0.elapsed().as_secs_f64() > cfg.wait_s || !running(&cfg.coop, t0) {
            log(&format!(
                "play: {matched} of {total} streams have subscribers after {:.1} s; playing anyway",
                cfg.wait_s
            ));
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

struct LocalizeStreams {
    initial: Vec<Pub<PoseWithCovarianceStamped>>,
    odom: Vec<Pub<Odometry>>,
    relative: Vec<Pub<RelativeMeasurements>>,
    fix: Vec<Pub<PoseWithCovarianceStamped>>,
    truth: Vec<Pub<Odometry>>,
}

/// Plays a localization scenario; messages sent.
pub fn localize(
    cfg: &PlayConfig,
    scenario: &Scenario,
    log: &mut dyn FnMut(&str),
) -> Result<u64, Ros2Error> {
    let mut team = Team::new(scenario).map_err(|e| Ros2Error::Config(e.to_string()))?;
    let c = &cfg.coop;
    let mut bus = Bus::new(NODE_NAME, &c.ros_args, c.domain_id, c.record.as_deref())?;
    let q = qos::reliable_keep_last(DEPTH);
    let n = scenario.robots;
    let mut s = LocalizeStreams {
        initial: Vec::new(),
        odom: Vec::new(),
        relative: Vec::new(),
        fix: Vec::new(),
        truth: Vec::new(),
    };
    for i in 0..n {
        s.initial
            .push(bus.publisher(&format!("robot_{i}/initialpose"), qos::map())?);
        s.odom
            .push(bus.publisher(&format!("robot_{i}/odom"), q.clone())?);
        s.relative
            .push(bus.publisher(&format!("robot_{i}/relative"), q.clone())?);
        s.fix
            .push(bus.publisher(&format!("robot_{i}/fix"), q.clone())?);
        s.truth
            .push(bus.publisher(&format!("robot_{i}/ground_truth"), qos::ros_default())?);
    }
    let count = |b: &Bus| {
        let m = (s.odom.iter().filter(|p| b.subscribers(p) > 0).count())
            + s.relative.iter().filter(|p| b.subscribers(p) > 0).count()
            + s.initial.iter().filter(|p| b.subscribers(p) > 0).count();
        (m, 3 * n)
    };
    wait_for_readers(&bus, cfg, &count, log);
    let mut sent = 0u64;
    let mut dead: Vec<State> = team.initial().iter().map(|(x, _)| *x).collect();
    for (i, (x, p)) in team.initial().iter().enumerate() {
        s.initial[i].publish(PoseWithCovarianceStamped {
            header: header(0.0, "map"),
            pose: with_covariance(x, p),
        });
        sent += 1;
    }
    let (r_rel, r_fix) = (team.r_relative(), team.r_fix());
    let dt = team.dt();
    log(&format!(
        "play localize: {n} robots, {} steps of {dt} s at {}x",
        team.steps(),
        cfg.speed
    ));
    let t0 = Instant::now();
    while let Some(step) = team.step().map_err(|e| Ros2Error::Config(e.to_string()))? {
        if !wait_until(c, t0, step.t / cfg.speed) {
            break;
        }
        for (d, &(v, w)) in dead.iter_mut().zip(&step.odometry) {
            *d = predict(d, v, w, dt).0;
        }
        sent += publish_step(&s, &step, &dead, (&r_rel, &r_fix), scenario);
    }
    log(&format!(
        "play localize: done after {:.1} s",
        t0.elapsed().as_secs_f64()
    ));
    // Late readers still get the last steps resent from the writers' histories.
    wait_until(c, Instant::now(), 2.0);
    bus.finish()?;
    Ok(sent)
}

fn publish_step(
    s: &LocalizeStreams,
    step: &Step,
    dead: &[State],
    (r_rel, r_fix): (&nalgebra::Matrix2<f64>, &nalgebra::Matrix2<f64>),
    scenario: &Scenario,
) -> u64 {
    let mut sent = 0;
    for (i, me) in dead.iter().enumerate() {
        let h = |frame: &str| header(step.t, frame);
        if let Some(z) = step.fixes[i] {
            let mut c = Covariance::default();
            c.0[0] = r_fix[(0, 0)];
            c.0[7] = r_fix[(1, 1)];
            s.fix[i].publish(PoseWithCovarianceStamped {
                header: h("map"),
                pose: PoseWithCovariance {
                    pose: planar(z[0], z[1], 0.0),
                    covariance: c,
                },
            });
            sent += 1;
        }
        let measurements = step.relative[i]
            .iter()
            .filter_map(|m| {
                let (kind, target, z) = match *m {
                    Measurement::RangeBearing { target, z } => {
                        (RelativeMeasurement::RANGE_BEARING, target, z)
                    }
                    Measurement::RelativePosition { target, z } => {
                        (RelativeMeasurement::RELATIVE_POSITION, target, z)
                    }
                    Measurement::Fix { .. } => return None,
                };
                Some(RelativeMeasurement {
                    kind,
                    target: target as i32,
                    z,
                    covariance: [r_rel[(0, 0)], r_rel[(0, 1)], r_rel[(1, 0)], r_rel[(1, 1)]],
                })
            })
            .collect();
        s.relative[i].publish(RelativeMeasurements {
            header: h(&format!("robot_{i}/base_link")),
            measurements,
        });
        let (v, w) = step.odometry[i];
        let mut tc = Covariance::default();
        tc.0[0] = scenario.odometry.speed_mps.powi(2);
        tc.0[35] = scenario.odometry.yaw_rate_rad_s.powi(2);
        let mut twist = TwistWithCovariance {
            covariance: tc,
            ..Default::default()
        };
        twist.twist.linear.x = v;
        twist.twist.angular.z = w;
        s.odom[i].publish(Odometry {
            header: h("map"),
            child_frame_id: format!("robot_{i}/base_link"),
            pose: PoseWithCovariance {
                pose: planar(me[0], me[1], me[2]),
                ..Default::default()
            },
            twist,
        });
        let tr = &step.truth[i];
        s.truth[i].publish(Odometry {
            header: h("map"),
            child_frame_id: format!("robot_{i}/base_link"),
            pose: PoseWithCovariance {
                pose: planar(tr[0], tr[1], tr[2]),
                ..Default::default()
            },
            ..Default::default()
        });
        sent += 3;
    }
    sent
}

/// A sweep of the scenario's lidar as `sensor_msgs/LaserScan`.
fn laser_scan(sc: &aeroswarm_coop::mapping::grid::Scan, t: f64, frame: &str) -> LaserScan {
    LaserScan {
        header: header(t, frame),
        angle_min: sc.angle_min as f32,
        angle_max: (sc.angle_min + sc.angle_increment * (sc.ranges.len().max(1) - 1) as f64) as f32,
        angle_increment: sc.angle_increment as f32,
        time_increment: 0.0,
        scan_time: 1.0,
        range_min: 0.0,
        range_max: sc.range_max as f32,
        ranges: sc.ranges.iter().map(|r| *r as f32).collect(),
        intensities: Vec::new(),
    }
}

/// Plays a map scenario; messages sent.
pub fn map(
    cfg: &PlayConfig,
    scenario: &MapScenario,
    log: &mut dyn FnMut(&str),
) -> Result<u64, Ros2Error> {
    let truth = scenario
        .world
        .grid()
        .map_err(|e| Ros2Error::Config(e.to_string()))?;
    let c = &cfg.coop;
    let mut bus = Bus::new(NODE_NAME, &c.ros_args, c.domain_id, c.record.as_deref())?;
    let world: Pub<OccupancyGrid> = bus.publisher("world/map", qos::map())?;
    let mut scans: Vec<Pub<LaserScan>> = Vec::new();
    let mut poses: Vec<Pub<PoseStamped>> = Vec::new();
    // (scan, pose in the robot's own map frame) per sweep, per robot.
    let mut sweeps: Vec<Vec<(LaserScan, PoseStamped)>> = Vec::new();
    for (i, r) in scenario.robots.iter().enumerate() {
        scans.push(bus.publisher(&format!("robot_{i}/scan"), qos::sensor_data())?);
        poses.push(bus.publisher(&format!("robot_{i}/pose"), qos::reliable_keep_last(100))?);
        let start = Pose2 {
            x: r.start[0],
            y: r.start[1],
            theta: r.start[2],
        };
        let inv = start.inverse();
        let mut v = Vec::new();
        for (k, p) in r.scans.iter().enumerate() {
            let at = Pose2 {
                x: p[0],
                y: p[1],
                theta: p[2],
            };
            let sc = cast_scan(&truth, at, scenario.beams, scenario.range_m);
            let own = inv.compose(&at);
            let t = k as f64 + 1.0;
            v.push((
                laser_scan(&sc, t, &format!("robot_{i}/laser")),
                PoseStamped {
                    header: header(t, &format!("robot_{i}/map")),
                    pose: planar(own.x, own.y, own.theta),
                },
            ));
        }
        sweeps.push(v);
    }
    let count = |b: &Bus| {
        let m = scans.iter().filter(|p| b.subscribers(p) > 0).count()
            + poses.iter().filter(|p| b.subscribers(p) > 0).count();
        (m, 2 * scans.len())
    };
    wait_for_readers(&bus, cfg, &count, log);
    world.publish(occupancy(&truth, 0.0));
    let longest = sweeps.iter().map(Vec::len).max().unwrap_or(0).max(1);
    log(&format!(
        "play map: {} robots, {longest} sweeps each at most, one a second at {}x, repeated",
        sweeps.len(),
        cfg.speed
    ));
    let t0 = Instant::now();
    let mut sent = 1u64;
    for n in 0usize.. {
        if !wait_until(c, t0, n as f64 / cfg.speed) {
            break;
        }
        for (i, v) in sweeps.iter().enumerate() {
            if let Some((scan, pose)) = v.get(n % longest) {
                // The pose first: a mapper keeps scans until their pose arrives either way.
                poses[i].publish(pose.clone());
                scans[i].publish(scan.clone());
                sent += 2;
            }
        }
    }
    bus.finish()?;
    Ok(sent)
}

/// Plays an allocation scenario; messages sent.
pub fn allocate(
    cfg: &PlayConfig,
    scenario: &AllocateScenario,
    log: &mut dyn FnMut(&str),
) -> Result<u64, Ros2Error> {
    if !scenario.walls.is_empty() {
        return Err(Ros2Error::Config(
            "allocate: the ROS 2 nodes plan straight-line travel; a scenario with walls cannot \
             be played (drop `walls`)"
                .into(),
        ));
    }
    let inst = scenario
        .instance()
        .map_err(|e| Ros2Error::Config(e.to_string()))?;
    let (robots, all) = (inst.starts.len(), inst.tasks.len() + inst.arriving.len());
    if robots > super::MAX_ROBOTS || all > super::allocate::MAX_TASKS {
        return Err(Ros2Error::Config(format!(
            "allocate: at most {} robots and {} tasks on ROS 2, got {robots} and {all}",
            super::MAX_ROBOTS,
            super::allocate::MAX_TASKS
        )));
    }
    let c = &cfg.coop;
    let mut bus = Bus::new(NODE_NAME, &c.ros_args, c.domain_id, c.record.as_deref())?;
    let all = inst.tasks.len() + inst.arriving.len();
    let tasks: Pub<SwarmTask> = bus.publisher("swarm/tasks", qos::latched_keep_last(all.max(1)))?;
    let mut odom: Vec<Pub<Odometry>> = Vec::new();
    for i in 0..inst.starts.len() {
        odom.push(bus.publisher(&format!("robot_{i}/odom"), qos::ros_default())?);
    }
    let count = |b: &Bus| (usize::from(b.subscribers(&tasks) > 0), 1);
    wait_for_readers(&bus, cfg, &count, log);
    // Positions once a second, as odometry streams (volatile readers join any time).
    let positions = |t: f64| {
        for (i, p) in inst.starts.iter().enumerate() {
            odom[i].publish(Odometry {
                header: header(t, "map"),
                child_frame_id: format!("robot_{i}/base_link"),
                pose: PoseWithCovariance {
                    pose: planar(p.x, p.y, 0.0),
                    ..Default::default()
                },
                ..Default::default()
            });
        }
        inst.starts.len() as u64
    };
    let mut sent = positions(0.0);
    for (j, t) in inst.tasks.iter().enumerate() {
        tasks.publish(swarm_task(j, t, None, 0));
        sent += 1;
    }
    log(&format!(
        "play allocate: {} robots, {} tasks, {} arriving after {} s",
        inst.starts.len(),
        inst.tasks.len(),
        inst.arriving.len(),
        cfg.arrive_after_s
    ));
    let t0 = Instant::now();
    let mut arrived = inst.arriving.is_empty();
    for k in 1u64.. {
        if !wait_until(c, t0, k as f64) {
            break;
        }
        sent += positions(k as f64);
        if !arrived && k as f64 >= cfg.arrive_after_s {
            for (j, t) in inst.arriving.iter().enumerate() {
                tasks.publish(swarm_task(inst.tasks.len() + j, t, None, 0));
                sent += 1;
            }
            log(&format!(
                "play allocate: {} tasks arrived",
                inst.arriving.len()
            ));
            arrived = true;
        }
    }
    bus.finish()?;
    Ok(sent)
}
