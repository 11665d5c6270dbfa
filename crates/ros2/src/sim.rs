//! The simulator as a node (`aeroswarm ros2 sim`) and the per-drone agent
//! (`aeroswarm ros2 agent`, the same loop for one vehicle): each vehicle publishes its state
//! and executes the `cmd_vel` it receives, so the controller and the vehicles run as separate
//! processes — on one machine or many — and close the loop over DDS.
//!
//! Drones publish `/drone_i/pose` (`geometry_msgs/PoseStamped`); ground robots publish
//! `/robot_i/odom` (`nav_msgs/Odometry`, twist in the body frame). Commands come on
//! `/<prefix>_i/cmd_vel` (`geometry_msgs/Twist`, or `TwistStamped` with `stamped`, whose stamp
//! is the time of the state the command answers: the vehicle measures the loop's latency from
//! it). The simulator steps at a fixed rate on its own clock, `speed` simulated seconds per
//! wall second, and publishes `/clock` for nodes with `use_sim_time`; stamps are sim time.
//!
//! Swarm topics (`swarm_topics`, drones only): one `/swarm/poses` (`geometry_msgs/PoseArray`,
//! drone `ids[k]` at index `k`) and one `/swarm/cmd_vel` (`aeroswarm/TwistArray`, stamped) for
//! the whole fleet instead of two topics per drone — two DDS endpoints instead of `2n`, for
//! tools that want the fleet in one message.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use aeroswarm_types::Vec3;

use crate::bus::{Bus, Pub, Ros2Error, Stop, Sub, stopped};
use crate::msgs::{
    Clock, Header, Odometry, Point, Pose, PoseArray, PoseStamped, PoseWithCovariance, Quaternion,
    StringMsg, Time, Twist, TwistArray, TwistStamped, TwistWithCovariance,
};
use crate::qos;
use crate::vehicle::{Command, DroneModel, Vehicle};

/// Settings of a simulator or agent.
#[derive(Debug, Clone)]
pub struct SimConfig {
    /// Vehicle ids (`/drone_{id}`), one per vehicle in `vehicles`.
    pub ids: Vec<usize>,
    /// Initial states.
    pub vehicles: Vec<Vehicle>,
    /// DDS domain.
    pub domain_id: u16,
    /// Physics steps per simulated second.
    pub physics_hz: f64,
    /// State messages per simulated second.
    pub pose_hz: f64,
    /// Simulated seconds per wall second.
    pub speed: f64,
    /// Publish `/clock`.
    pub publish_clock: bool,
    /// Commands are `TwistStamped`.
    pub stamped: bool,
    /// The drone model.
    pub model: DroneModel,
    /// Stop after this much simulated time (s).
    pub run_for_s: Option<f64>,
    /// Set to stop.
    pub stop: Option<Stop>,
    /// Record to this MCAP file.
    pub record: Option<PathBuf>,
    /// Node name.
    pub node_name: String,
    /// One `/swarm/poses` and one `/swarm/cmd_vel` for all drones instead of per-drone topics.
    pub swarm_topics: bool,
    /// The node's `--ros-args`: its name, namespace and remapping rules.
    pub ros_args: crate::rosargs::RosArgs,
}

impl SimConfig {
    /// Defaults for `vehicles` numbered from 0.
    pub fn new(vehicles: Vec<Vehicle>) -> SimConfig {
        SimConfig {
            ids: (0..vehicles.len()).collect(),
            vehicles,
            domain_id: 0,
            physics_hz: 100.0,
            pose_hz: 50.0,
            speed: 1.0,
            publish_clock: true,
            stamped: false,
            model: DroneModel::default(),
            run_for_s: None,
            stop: None,
            record: None,
            node_name: "swarm_sim".into(),
            swarm_topics: false,
            ros_args: Default::default(),
        }
    }
}

/// What a run did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SimReport {
    /// Simulated time (s).
    pub sim_s: f64,
    /// Wall time (s).
    pub wall_s: f64,
    /// State messages published.
    pub states_published: u64,
    /// Commands received, per vehicle.
    pub commands: Vec<u64>,
    /// Sim time of the first and the last command received, per vehicle (s).
    pub command_span_s: Vec<Option<(f64, f64)>>,
    /// Loop latencies measured from stamped commands (wall ms; sorted).
    pub latency_ms: Vec<f64>,
    /// Closest distance between any two drones seen at the state rate (m).
    pub closest_m: f64,
    /// Messages recorded per topic.
    pub recorded: std::collections::BTreeMap<String, u64>,
}

enum Cmds {
    Plain(Sub<Twist>),
    Stamped(Sub<TwistStamped>),
}

enum States {
    Pose(Pub<PoseStamped>),
    Odom(Pub<Odometry>),
}

fn point(v: Vec3) -> Point {
    Point {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

fn yaw_quaternion(yaw: f64) -> Quaternion {
    Quaternion {
        x: 0.0,
        y: 0.0,
        z: (yaw / 2.0).sin(),
        w: (yaw / 2.0).cos(),
    }
}

/// Percentile `q` (0–1) of sorted values (nearest rank).
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let k = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1;
    sorted[k]
}

/// Called at the state rate with the time, the vehicle ids and their states.
pub type OnState<'a> = dyn FnMut(f64, &[usize], &[Vehicle]) + 'a;

/// Runs the vehicles; `on_state(t, ids, vehicles)` at the state rate (for `states.csv`).
pub fn run(
    cfg: &SimConfig,
    on_state: &mut OnState<'_>,
    log: &mut dyn FnMut(&str),
) -> Result<SimReport, Ros2Error> {
    if cfg.ids.len() != cfg.vehicles.len() || cfg.vehicles.is_empty() {
        return Err(Ros2Error::Config("one id per vehicle, at least one".into()));
    }
    if !(cfg.physics_hz > 0.0
        && cfg.pose_hz > 0.0
        && cfg.pose_hz <= cfg.physics_hz
        && cfg.speed > 0.0
        && cfg.speed.is_finite())
    {
        return Err(Ros2Error::Config(
            "rates must be positive, the state rate at most the physics rate, speed positive"
                .into(),
        ));
    }
    if cfg.swarm_topics
        && cfg
            .vehicles
            .iter()
            .any(|v| matches!(v, Vehicle::Ground { .. }))
    {
        return Err(Ros2Error::Config(
            "swarm topics carry drones only (ground robots keep /robot_i/odom)".into(),
        ));
    }
    let mut bus = Bus::new(
        &cfg.node_name,
        &cfg.ros_args,
        cfg.domain_id,
        cfg.record.as_deref(),
    )?;
    let reliable = qos::ros_default();
    let mut cmds = Vec::new();
    let mut states = Vec::new();
    let swarm: Option<(Pub<PoseArray>, Sub<TwistArray>)> = if cfg.swarm_topics {
        Some((
            bus.publisher("/swarm/poses", reliable.clone())?,
            bus.subscription("/swarm/cmd_vel", qos::sensor_data())?,
        ))
    } else {
        None
    };
    for (id, v) in cfg.ids.iter().zip(&cfg.vehicles) {
        if swarm.is_some() {
            break;
        }
        let ns = match v {
            Vehicle::Drone { .. } => format!("/drone_{id}"),
            Vehicle::Ground { .. } => format!("/robot_{id}"),
        };
        // Commands are read best effort: a stale command is worse than none, and a reliable
        // reader would have old ones repaired and replayed (writers stay reliable, which
        // matches readers of either kind).
        cmds.push(if cfg.stamped {
            Cmds::Stamped(bus.subscription(&format!("{ns}/cmd_vel"), qos::sensor_data())?)
        } else {
            Cmds::Plain(bus.subscription(&format!("{ns}/cmd_vel"), qos::sensor_data())?)
        });
        states.push(match v {
            Vehicle::Drone { .. } => {
                States::Pose(bus.publisher(&format!("{ns}/pose"), reliable.clone())?)
            }
            Vehicle::Ground { .. } => {
                States::Odom(bus.publisher(&format!("{ns}/odom"), reliable.clone())?)
            }
        });
    }
    // Once a wall second: which vehicles are receiving commands (the controller starts a show
    // only when every drone is; DDS matches a topic's two ends separately).
    let vehicles_pub: Pub<StringMsg> = bus.publisher("/swarm/vehicles", reliable.clone())?;
    let mut last_cmd_wall: Vec<Option<Instant>> = vec![None; cfg.vehicles.len()];
    let mut last_report = Instant::now();
    let clock_pub: Option<Pub<Clock>> = if cfg.publish_clock {
        Some(bus.publisher("/clock", qos::clock())?)
    } else {
        None
    };
    let mut vehicles = cfg.vehicles.clone();
    let mut last: Vec<Option<Command>> = vec![None; vehicles.len()];
    let mut counts = vec![0u64; vehicles.len()];
    let mut span: Vec<Option<(f64, f64)>> = vec![None; vehicles.len()];
    let mut latency_ms = Vec::new();
    let dt = 1.0 / cfg.physics_hz;
    let state_every = (cfg.physics_hz / cfg.pose_hz).round().max(1.0) as u64;
    let mut step: u64 = 0;
    let mut published = 0u64;
    let mut closest = f64::INFINITY;
    // When each recent state went out (sim time, wall instant), for loop latencies.
    let mut sent: std::collections::VecDeque<(f64, Instant)> = std::collections::VecDeque::new();
    let wall0 = Instant::now();
    log(&format!(
        "sim: {} vehicles, {} Hz physics, {} Hz state, speed {}×",
        vehicles.len(),
        cfg.physics_hz,
        cfg.pose_hz,
        cfg.speed
    ));
    loop {
        let t = step as f64 * dt;
        if stopped(&cfg.stop) || cfg.run_for_s.is_some_and(|r| t > r) {
            break;
        }
        // Commands that arrived: one array for the fleet, or one topic per vehicle; each
        // stamp (the state it answers) gives one loop latency.
        let mut arrived: Vec<(usize, Twist)> = Vec::new();
        let mut stamps: Vec<f64> = Vec::new();
        if let Some((_, sub)) = &swarm {
            while let Some(m) = sub.take() {
                stamps.push(m.header.stamp.secs());
                arrived.extend(m.twists.into_iter().take(vehicles.len()).enumerate());
            }
        }
        for (k, c) in cmds.iter().enumerate() {
            loop {
                match c {
                    Cmds::Plain(s) => match s.take() {
                        Some(tw) => arrived.push((k, tw)),
                        None => break,
                    },
                    Cmds::Stamped(s) => match s.take() {
                        Some(m) => {
                            stamps.push(m.header.stamp.secs());
                            arrived.push((k, m.twist));
                        }
                        None => break,
                    },
                }
            }
        }
        for s in stamps {
            // The loop's latency: from the wall time the answered state was sent.
            let k = sent.partition_point(|(ts, _)| *ts < s - 1e-9);
            if let Some((ts, at)) = sent.get(k)
                && (ts - s).abs() < 1e-6
            {
                latency_ms.push(at.elapsed().as_secs_f64() * 1e3);
            }
        }
        for (k, tw) in arrived {
            counts[k] += 1;
            last_cmd_wall[k] = Some(Instant::now());
            span[k].get_or_insert((t, t)).1 = t;
            last[k] = Some(Command {
                linear: Vec3::new(tw.linear.x, tw.linear.y, tw.linear.z),
                angular: Vec3::new(tw.angular.x, tw.angular.y, tw.angular.z),
                at_s: t,
            });
        }
        for (v, c) in vehicles.iter_mut().zip(&last) {
            v.step(c.as_ref(), t, dt, &cfg.model);
        }
        step += 1;
        let t = step as f64 * dt;
        if step.is_multiple_of(state_every) {
            let stamp = Time::from_secs(t);
            sent.push_back((stamp.secs(), Instant::now()));
            if sent.len() > 4096 {
                sent.pop_front();
            }
            let header = Header {
                stamp,
                frame_id: "map".into(),
            };
            if let Some((p, _)) = &swarm {
                p.publish(PoseArray {
                    header: header.clone(),
                    poses: vehicles
                        .iter()
                        .map(|v| Pose {
                            position: point(v.position()),
                            orientation: yaw_quaternion(v.yaw()),
                        })
                        .collect(),
                });
                published += vehicles.len() as u64;
            }
            for ((v, s), id) in vehicles.iter().zip(&states).zip(&cfg.ids) {
                let pose = Pose {
                    position: point(v.position()),
                    orientation: yaw_quaternion(v.yaw()),
                };
                match s {
                    States::Pose(p) => {
                        p.publish(PoseStamped {
                            header: header.clone(),
                            pose,
                        });
                    }
                    States::Odom(p) => {
                        let (vx, w) = match v {
                            Vehicle::Ground { v, w, .. } => (*v, *w),
                            Vehicle::Drone { .. } => (0.0, 0.0),
                        };
                        p.publish(Odometry {
                            header: header.clone(),
                            child_frame_id: format!("robot_{id}/base_link"),
                            pose: PoseWithCovariance {
                                pose,
                                ..Default::default()
                            },
                            twist: TwistWithCovariance {
                                twist: Twist {
                                    linear: Point {
                                        x: vx,
                                        ..Point::default()
                                    },
                                    angular: Point {
                                        z: w,
                                        ..Point::default()
                                    },
                                },
                                ..Default::default()
                            },
                        });
                    }
                }
                published += 1;
            }
            if let Some(c) = &clock_pub {
                c.publish(Clock {
                    clock: Time::from_secs(t),
                });
            }
            let pts: Vec<Vec3> = vehicles.iter().map(Vehicle::position).collect();
            if let Some(cp) = aeroswarm_types::spatial::closest_pair(&pts) {
                closest = closest.min(cp.distance_m);
            }
            on_state(t, &cfg.ids, &vehicles);
        }
        if last_report.elapsed() >= Duration::from_secs(1) {
            last_report = Instant::now();
            let commanded: Vec<usize> = cfg
                .ids
                .iter()
                .zip(&last_cmd_wall)
                .filter(|(_, w)| w.is_some_and(|w| w.elapsed() < Duration::from_secs(1)))
                .map(|(id, _)| *id)
                .collect();
            vehicles_pub.publish(StringMsg {
                data: serde_json::json!({"node": cfg.node_name, "ids": cfg.ids,
                    "commanded": commanded, "t": t})
                .to_string(),
            });
        }
        // Keep to the simulated clock: step k is due at k·dt / speed wall seconds.
        let due = Duration::from_secs_f64(step as f64 * dt / cfg.speed);
        let el = wall0.elapsed();
        if due > el {
            std::thread::sleep(due - el);
        }
    }
    latency_ms.sort_by(f64::total_cmp);
    let sim_s = step as f64 * dt;
    let wall_s = wall0.elapsed().as_secs_f64();
    let recorded = bus.finish()?;
    Ok(SimReport {
        sim_s,
        wall_s,
        states_published: published,
        commands: counts,
        command_span_s: span,
        latency_ms,
        closest_m: closest,
        recorded,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_use_the_nearest_rank() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&v, 0.5), 50.0);
        assert_eq!(percentile(&v, 0.99), 99.0);
        assert_eq!(percentile(&v, 1.0), 100.0);
        assert!(percentile(&[], 0.5).is_nan());
    }
}
