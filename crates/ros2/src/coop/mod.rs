//! The second seed's coordination on live ROS 2 topics, and a player that feeds them:
//!
//! - [`localize`] (`aeroswarm ros2 coop localize`): each robot's distributed filter (covariance
//!   intersection, `aeroswarm-coop`), fed by `/robot_i/odom` (`nav_msgs/Odometry`: the twist is
//!   the odometry), `/robot_i/relative` (`aeroswarm/RelativeMeasurements`) and optional
//!   absolute fixes `/robot_i/fix` (`geometry_msgs/PoseWithCovarianceStamped`), started from
//!   `/robot_i/initialpose`; it publishes `/robot_i/swarm_pose`, which is also what the other
//!   robots' filters take as the neighbour's estimate;
//! - [`map`] (`aeroswarm ros2 coop map`): each robot's occupancy grid from `/robot_i/scan`
//!   (`sensor_msgs/LaserScan`) at `/robot_i/pose` (its pose in its own map frame), published
//!   as `/robot_i/map`, merged into `/swarm/map` with known start poses or poses estimated
//!   from the maps;
//! - [`allocate`] (`aeroswarm ros2 coop allocate`): one CBBA agent per robot, tasks from
//!   `/swarm/tasks`, positions from `/robot_i/odom`, consensus over `/swarm/cbba`
//!   (`aeroswarm/CbbaConsensus`), awards on `/swarm/task`;
//! - [`play`] (`aeroswarm ros2 play`): a scenario of `aeroswarm coop` as the robots' sensor
//!   streams (and the ground truth, on `/robot_i/ground_truth` and `/world/map`, for checking).
//!
//! A node may run every robot of the team or some of them (`host`): several nodes on several
//! machines make one team, talking only through the topics.

pub mod allocate;
pub mod localize;
pub mod map;
pub mod play;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use aeroswarm_coop::allocation::Task;
use aeroswarm_coop::localization::model::{Cov, State};
use aeroswarm_coop::mapping::grid::{Grid, Pose2};

use crate::bus::{Ros2Error, Stop, stopped};
use crate::msgs::{
    Covariance, Header, MapMetaData, OccupancyGrid, Point, Pose, PoseWithCovariance, Quaternion,
    SwarmTask, Time,
};

/// Most robots in one team (topics `/robot_0` … `/robot_{N-1}`).
pub const MAX_ROBOTS: usize = 1000;

/// What every coordination node and the player share.
#[derive(Debug, Clone)]
pub struct CoopConfig {
    /// DDS domain.
    pub domain_id: u16,
    /// Stop after this long (s).
    pub run_for_s: f64,
    /// Record to this MCAP file.
    pub record: Option<PathBuf>,
    /// Set to stop.
    pub stop: Option<Stop>,
    /// The node's `--ros-args`: its name, namespace and remapping rules.
    pub ros_args: crate::rosargs::RosArgs,
}

/// The robots of a team, and which of them this node runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Team {
    /// Robots in the team.
    pub robots: usize,
    /// The ones this node runs (sorted, no repeats, each below `robots`).
    pub host: Vec<usize>,
}

impl Team {
    /// A team of `robots`, this node running `host` (all of them when empty).
    pub fn new(robots: usize, host: &[usize]) -> Result<Team, Ros2Error> {
        if robots == 0 || robots > MAX_ROBOTS {
            return Err(Ros2Error::Config(format!(
                "robots must be 1 to {MAX_ROBOTS}, got {robots}"
            )));
        }
        let mut h: Vec<usize> = if host.is_empty() {
            (0..robots).collect()
        } else {
            host.to_vec()
        };
        h.sort_unstable();
        h.dedup();
        if let Some(&bad) = h.iter().find(|&&r| r >= robots) {
            return Err(Ros2Error::Config(format!(
                "robot {bad} is not in a team of {robots} (robots 0 to {})",
                robots - 1
            )));
        }
        Ok(Team { robots, host: h })
    }

    /// Whether this node runs robot `r`.
    pub fn hosts(&self, r: usize) -> bool {
        self.host.binary_search(&r).is_ok()
    }
}

/// A header at `t` (s) in `frame`.
pub fn header(t: f64, frame: &str) -> Header {
    Header {
        stamp: Time::from_secs(t),
        frame_id: frame.into(),
    }
}

/// A pose in the plane with heading `theta` (rad).
pub fn planar(x: f64, y: f64, theta: f64) -> Pose {
    Pose {
        position: Point { x, y, z: 0.0 },
        orientation: Quaternion {
            x: 0.0,
            y: 0.0,
            z: (theta / 2.0).sin(),
            w: (theta / 2.0).cos(),
        },
    }
}

/// The heading of a pose about z (rad).
pub fn yaw(p: &Pose) -> f64 {
    let q = &p.orientation;
    (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z))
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
            origin: planar(o.x, o.y, o.theta),
        },
        data: g.data.clone(),
    }
}

/// Whether the node should go on at `t0.elapsed()`.
fn running(cfg: &CoopConfig, t0: Instant) -> bool {
    !stopped(&cfg.stop) && t0.elapsed().as_secs_f64() <= cfg.run_for_s
}

/// Sleeps until `until_s` seconds after `t0` (any number: one too large to wait for waits
/// until stopped); false when told to stop first.
fn wait_until(cfg: &CoopConfig, t0: Instant, until_s: f64) -> bool {
    let until = Duration::try_from_secs_f64(until_s.max(0.0)).unwrap_or(Duration::MAX);
    while t0.elapsed() < until {
        if !running(cfg, t0) {
            return false;
        }
        let left = until.saturating_sub(t0.elapsed());
        std::thread::sleep(Duration::from_millis(2).min(left));
    }
    running(cfg, t0)
}

/// A stamp as whole nanoseconds (the key messages of one instant share).
fn stamp_ns(t: &Time) -> i64 {
    t.sec as i64 * 1_000_000_000 + t.nanosec as i64
}

/// Nanoseconds as a stamp (the inverse of [`stamp_ns`], exactly).
fn time_of_ns(ns: i64) -> Time {
    Time {
        sec: ns.div_euclid(1_000_000_000) as i32,
        nanosec: ns.rem_euclid(1_000_000_000) as u32,
    }
}

/// Where a 6-state estimate's `(x, y, θ)` sit in ROS's 6 × 6 pose covariance, which is over
/// `(x, y, z, roll, pitch, yaw)`.
const ROS_POSE_INDEX: [usize; 3] = [0, 1, 5];

/// `PoseWithCovariance` of a 6-state estimate: x, y and heading with their covariance.
pub fn with_covariance(x: &State, p: &Cov) -> PoseWithCovariance {
    let mut c = Covariance::default();
    for (a, &ra) in ROS_POSE_INDEX.iter().enumerate() {
        for (b, &rb) in ROS_POSE_INDEX.iter().enumerate() {
            c.0[ra * 6 + rb] = p[(a, b)];
        }
    }
    PoseWithCovariance {
        pose: planar(x[0], x[1], x[2]),
        covariance: c,
    }
}

/// A 6-state estimate from a ROS pose with covariance, the inverse of [`with_covariance`]
/// (the velocity states get a loose prior: the odometry sets them at the first step); `None`
/// unless every number is finite.
pub fn estimate(p: &PoseWithCovariance) -> Option<(State, Cov)> {
    let q = &p.pose.position;
    let x = State::from([q.x, q.y, yaw(&p.pose), 0.0, 0.0, 0.0]);
    let mut c = Cov::zeros();
    for (a, &ra) in ROS_POSE_INDEX.iter().enumerate() {
        for (b, &rb) in ROS_POSE_INDEX.iter().enumerate() {
            c[(a, b)] = p.covariance.0[ra * 6 + rb];
        }
    }
    for k in 3..6 {
        c[(k, k)] = 0.01;
    }
    (x.iter().chain(c.iter()).all(|v| v.is_finite())).then_some((x, c))
}

/// `/swarm/tasks` and `/swarm/task` messages: task `id`, offered (`won: None`) or won by a
/// robot with its bid.
pub fn swarm_task(id: usize, t: &Task, won: Option<(usize, f64)>, round: u32) -> SwarmTask {
    SwarmTask {
        header: header(0.0, "map"),
        task_id: id as u32,
        position: Point {
            x: t.position[0],
            y: t.position[1],
            z: 0.0,
        },
        reward: t.reward,
        winner: won.map_or(-1, |(r, _)| r as i32),
        bid: won.map_or(0.0, |(_, b)| b),
        round,
    }
}
