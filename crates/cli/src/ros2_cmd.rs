//! `aeroswarm ros2 control|sim|agent|bridge` and `aeroswarm launch`: the ROS 2 nodes over DDS
//! (`ROS_DOMAIN_ID` selects the domain), each stopped cleanly by Ctrl-C (recordings are
//! finished, not left half written).

use std::ffi::OsString;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use aeroswarm_ros2::bridge::{self, BridgeConfig, BridgedTopic};
use aeroswarm_ros2::control::{self, ControlConfig};
use aeroswarm_ros2::rosargs::{self, NodeNames, Param, ParamValue, RosArgs};
use aeroswarm_ros2::sim::{self, SimConfig, percentile};
use aeroswarm_ros2::vehicle::Vehicle;
use aeroswarm_show::io::write_atomic;
use aeroswarm_types::Vec3;
use anyhow::Result;

use crate::cmd::{invalid, io_fail};

/// The ROS 2 nodes.
#[derive(Debug, Clone, clap::Subcommand)]
pub enum Ros2Cmd {
    /// The swarm controller: formation commands (or a planned show) in, certified
    /// transitions and cmd_vel out.
    Control {
        /// Fly this plan folder (from `aeroswarm plan`), gap-filling dropped drones.
        #[arg(long)]
        plan: Option<PathBuf>,
        /// Drones (/drone_0 ... /drone_{N-1}); with --plan, the plan's.
        #[arg(long, default_value_t = 4)]
        drones: usize,
        /// cmd_vel rate (Hz).
        #[arg(long, default_value_t = 10.0)]
        rate: f64,
        /// Separation to certify transitions against (m); with --plan, the plan's.
        #[arg(long, default_value_t = 1.5)]
        separation: f64,
        /// Vertical separation (m), for a downwash ellipsoid taller than wide; default
        /// `--separation`. With --plan, the plan's.
        #[arg(long)]
        separation_vertical: Option<f64>,
        /// A drone silent this long is dropped (s).
        #[arg(long, default_value_t = 1.5)]
        pose_timeout: f64,
        /// With --plan: give up (exit 5, saying what it waited for) when the show has not
        /// started this long after the node's first control period (s). Default: wait until
        /// stopped.
        #[arg(long)]
        start_timeout: Option<f64>,
        /// Geofence half-width around the origin (m, horizontal) for commands.
        #[arg(long, default_value_t = 100.0)]
        fence: f64,
        /// Geofence ceiling for commands (m).
        #[arg(long, default_value_t = 60.0)]
        ceiling: f64,
        /// No formation slot below this height (m).
        #[arg(long, default_value_t = 1.0)]
        floor: f64,
        /// Ground robots (/robot_i/odom in, unicycle cmd_vel out) about /formation_center.
        #[arg(long)]
        ground: bool,
        /// One /swarm/poses (PoseArray) in and one /swarm/cmd_vel (aeroswarm/TwistArray) out for
        /// all drones, instead of per-drone topics (for fleets of hundreds; no planned_path).
        #[arg(long, conflicts_with = "ground")]
        swarm_topics: bool,
        /// Ground formation: triangle, line or circle.
        #[arg(long, default_value = "triangle")]
        shape: String,
        /// Ground formation spacing (m).
        #[arg(long, default_value_t = 2.0)]
        spacing: f64,
        #[command(flatten)]
        common: Common,
    },
    /// The simulator as a node: vehicles publish /drone_i/pose (or /robot_i/odom) and follow
    /// /…/cmd_vel; publishes /clock.
    Sim {
        /// Start the drones where this plan folder starts.
        #[arg(long)]
        plan: Option<PathBuf>,
        /// Without --plan: this many vehicles on a grid.
        #[arg(long, default_value_t = 4)]
        drones: usize,
        /// Grid spacing (m).
        #[arg(long, default_value_t = 3.0)]
        spacing: f64,
        /// Grid height (m).
        #[arg(long, default_value_t = 5.0)]
        height: f64,
        /// Simulated seconds per wall second.
        #[arg(long, default_value_t = 1.0)]
        speed: f64,
        /// State messages per simulated second.
        #[arg(long, default_value_t = 50.0)]
        pose_rate: f64,
        /// Write states.csv and ros2-report.json (this simulator's summary: not the schema of
        /// `aeroswarm sim`'s report.json, so not under its name) here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Ground robots (unicycles on /robot_i/...) instead of drones.
        #[arg(long)]
        ground: bool,
        /// One /swarm/poses (PoseArray) out and one /swarm/cmd_vel (aeroswarm/TwistArray) in for
        /// all drones, instead of per-drone topics.
        #[arg(long, conflicts_with = "ground")]
        swarm_topics: bool,
        /// What flies the drones' velocity loop: the simulator's point mass or quadrotor.
        #[arg(long, value_enum, default_value_t = VehicleDynamics::PointMass)]
        dynamics: VehicleDynamics,
        #[command(flatten)]
        common: Common,
    },
    /// One drone's onboard side as its own participant: publishes its pose, executes cmd_vel.
    Agent {
        /// Drone id (/drone_ID).
        #[arg(long)]
        id: usize,
        /// Start where drone ID starts in this plan folder.
        #[arg(long, conflicts_with = "start")]
        plan: Option<PathBuf>,
        /// Start here (x,y,z m ENU).
        // Three values, checked where they are used: clap counts `num_args` before it splits
        // on commas, so `num_args = 3` refused the documented `--start 1,2,3`.
        #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
        start: Vec<f64>,
        /// Pose messages per second.
        #[arg(long, default_value_t = 50.0)]
        pose_rate: f64,
        /// What flies the drone's velocity loop: the simulator's point mass or quadrotor.
        #[arg(long, value_enum, default_value_t = VehicleDynamics::PointMass)]
        dynamics: VehicleDynamics,
        #[command(flatten)]
        common: Common,
    },
    /// Coordination on live topics: the distributed localization filter (odom, relative
    /// measurements and fixes in, swarm_pose out), mapping and map merging (scan and pose in,
    /// map and /swarm/map out), or CBBA over the network (/swarm/tasks in, /swarm/task out).
    Coop(crate::ros2_coop_cmd::CoopArgs),
    /// Play a coordination scenario of `aeroswarm coop` as its robots' sensor streams (and
    /// the ground truth), for the `coop` nodes.
    Play(crate::ros2_coop_cmd::PlayArgs),
    /// Forward topics between two DDS domains (one participant in each): from a ROS 2
    /// `domain_bridge` file (directions, remaps, QoS per topic), or A to B with --topics.
    Bridge {
        /// A `domain_bridge` configuration file (YAML: from_domain, to_domain, topics).
        #[arg(conflicts_with_all = ["from", "to", "topics"], required_unless_present_all = ["from", "to", "topics"])]
        file: Option<PathBuf>,
        /// Domain A.
        #[arg(long)]
        from: Option<u16>,
        /// Domain B.
        #[arg(long)]
        to: Option<u16>,
        /// Topics A to B as NAME:TYPE (`/chatter:std_msgs/msg/String`), comma-separated; the
        /// QoS is the source writers'.
        #[arg(long, value_delimiter = ',')]
        topics: Vec<String>,
        /// Stop after this many seconds.
        #[arg(long)]
        run_for: Option<f64>,
        /// Record what is forwarded (MCAP).
        #[arg(long)]
        record: Option<PathBuf>,
    },
}

/// Flags every node has.
#[derive(Debug, Clone, clap::Args)]
pub struct Common {
    /// Stop after this many seconds (sim time with --use-sim-time or for `sim`).
    #[arg(long)]
    run_for: Option<f64>,
    /// Record every message the node sends or takes to this MCAP file.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Take time from /clock (ROS use_sim_time).
    #[arg(long)]
    use_sim_time: bool,
    /// cmd_vel as geometry_msgs/TwistStamped, stamped with the pose it answers.
    #[arg(long)]
    stamped: bool,
    /// Start no ROS 2 parameter services (rclcpp's `start_parameter_services(false)`): twelve
    /// DDS endpoints fewer for every other participant to discover, for fleets of node
    /// processes on one machine (examples/ros2/fifty.launch.toml).
    #[arg(long)]
    no_parameter_services: bool,
}

fn domain() -> Result<u16> {
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(v) if !v.is_empty() => v
            .parse::<u16>()
            .ok()
            .filter(|d| *d <= 232)
            .ok_or_else(|| invalid(format!("error: ROS_DOMAIN_ID must be 0–232, got `{v}`"))),
        _ => Ok(0),
    }
}

/// A stop flag set by Ctrl-C (SIGINT) or SIGTERM.
fn stop_flag() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    ctrlc::set_handler(move || s.store(true, Ordering::Relaxed))
        .map_err(|e| invalid(format!("error: cannot catch Ctrl-C: {e}")))?;
    Ok(stop)
}

/// Checks a flag's number against `[lo, hi]` (`lo` itself excluded when it is 0): every
/// number a user types has a limit, said in the message.
fn within(what: &str, x: f64, lo: f64, hi: f64) -> Result<()> {
    let above = if lo == 0.0 { x > 0.0 } else { x >= lo };
    if x.is_finite() && above && x <= hi {
        Ok(())
    } else {
        let from = if lo == 0.0 {
            "(0".to_string()
        } else {
            format!("[{lo}")
        };
        Err(invalid(format!(
            "error: {what} must be within {from}, {hi}], got {x}"
        )))
    }
}

/// The simulator's model under the ROS 2 vehicles' velocity loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum VehicleDynamics {
    /// A point mass within the vehicle's speed and acceleration limits.
    PointMass,
    /// The 1.5 kg quadrotor of `aeroswarm sim` (attitude and thrust lags, drag).
    Quadrotor,
}

impl VehicleDynamics {
    /// The vehicle model with this backend.
    fn model(self) -> aeroswarm_ros2::vehicle::DroneModel {
        let m = aeroswarm_ros2::vehicle::DroneModel::default();
        match self {
            VehicleDynamics::PointMass => m,
            VehicleDynamics::Quadrotor => aeroswarm_ros2::vehicle::DroneModel {
                dynamics: aeroswarm_sim::DynamicsKind::quadrotor(),
                ..m
            },
        }
    }
}

/// Where each drone of a verified plan starts, and the heading it starts with (rad, ENU; east
/// when the plan has none).
fn plan_starts(dir: &Path) -> Result<Vec<(Vec3, f64)>> {
    let r = aeroswarm_mission::PlanFolder::new(dir)
        .verify()
        .map_err(crate::cmd::mission)?;
    Ok((0..r.plan.segments.len())
        .map(|d| {
            let yaw = r
                .plan
                .yaw
                .get(d)
                .map_or(0.0, |t| aeroswarm_plan::yaw::sample(t, 0.0).0);
            (r.plan.sample(d, 0.0).position, yaw)
        })
        .collect())
}

/// What the coordination nodes and the player share.
fn coop_config(
    ros_args: &RosArgs,
    domain_id: u16,
    run_for_s: f64,
    record: &Option<PathBuf>,
    stop: Arc<AtomicBool>,
) -> aeroswarm_ros2::coop::CoopConfig {
    aeroswarm_ros2::coop::CoopConfig {
        ros_args: ros_args.clone(),
        domain_id,
        run_for_s,
        record: record.clone(),
        stop: Some(stop),
    }
}

pub(crate) fn print_line(line: &str) {
    println!("{line}");
    let _ = std::io::stdout().flush();
}

/// Runs a node with its ROS arguments (names, namespace, remapping).
pub fn ros2(c: &Ros2Cmd, ros_args: &RosArgs) -> Result<()> {
    let domain_id = domain()?;
    let mut ros_args = ros_args.clone();
    if let Ros2Cmd::Control { common, .. }
    | Ros2Cmd::Sim { common, .. }
    | Ros2Cmd::Agent { common, .. } = c
    {
        ros_args.no_parameter_services = common.no_parameter_services;
    }
    let ros_args = &ros_args;
    let stop = stop_flag()?;
    match c {
        Ros2Cmd::Control {
            plan,
            drones,
            rate,
            separation,
            separation_vertical,
            pose_timeout,
            start_timeout,
            fence,
            ceiling,
            floor,
            ground,
            swarm_topics,
            shape,
            spacing,
            common,
        } => {
            if *ground {
                within("--spacing", *spacing, 0.0, 1000.0)?;
                let shape: aeroswarm_coop::formation::Shape = serde_json::from_value(
                    serde_json::Value::String(shape.clone()),
                )
                .map_err(|_| {
                    invalid(format!(
                        "error: --shape must be triangle, line or circle, got `{shape}`"
                    ))
                })?;
                let cfg = aeroswarm_ros2::ground::GroundConfig {
                    ros_args: ros_args.clone(),
                    robots: *drones,
                    shape,
                    spacing_m: *spacing,
                    rate_hz: *rate,
                    domain_id,
                    run_for_s: common.run_for,
                    use_sim_time: common.use_sim_time,
                    record: common.record.clone(),
                    stop: Some(stop),
                };
                let r = aeroswarm_ros2::ground::run(&cfg, &mut |l| print_line(l))
                    .map_err(|e| invalid(format!("error: {e}")))?;
                print_line(&format!(
                    "ground control: {} commands, worst error over the last second {:.3} m",
                    r.commands, r.last_worst_error_m
                ));
                if common.record.is_some() {
                    print_line(&format!("recorded: {}", serde_json::json!(r.recorded)));
                }
                return Ok(());
            }
            if *drones == 0 || !(rate.is_finite() && *rate > 0.0 && *rate <= 100.0) {
                return Err(invalid(
                    "error: --drones must be positive, --rate within (0, 100] Hz",
                ));
            }
            let separation = aeroswarm_types::Separation {
                horizontal_m: *separation,
                vertical_m: separation_vertical.unwrap_or(*separation),
            };
            for (flag, v) in [
                ("--separation", separation.horizontal_m),
                ("--separation-vertical", separation.vertical_m),
            ] {
                within(
                    flag,
                    v,
                    aeroswarm_types::limits::MIN_SEPARATION_M,
                    aeroswarm_types::limits::MAX_SEPARATION_M,
                )?;
            }
            within("--pose-timeout", *pose_timeout, 0.0, 3600.0)?;
            if let Some(t) = start_timeout {
                within("--start-timeout", *t, 0.0, 86_400.0)?;
            }
            within(
                "--fence",
                *fence,
                0.0,
                aeroswarm_types::limits::MAX_COORDINATE_M,
            )?;
            within(
                "--ceiling",
                *ceiling,
                0.0,
                aeroswarm_types::limits::MAX_COORDINATE_M,
            )?;
            let mut cfg = ControlConfig {
                ros_args: ros_args.clone(),
                drones: *drones,
                rate_hz: *rate,
                domain_id,
                envelope: ControlConfig::default()
                    .envelope
                    .with_separation(separation)
                    .within(aeroswarm_types::Aabb {
                        min: Vec3::new(-fence, -fence, 0.0),
                        max: Vec3::new(*fence, *fence, *ceiling),
                    }),
                run_for_s: common.run_for,
                altitude_floor_m: *floor,
                pose_timeout_s: *pose_timeout,
                start_timeout_s: *start_timeout,
                use_sim_time: common.use_sim_time,
                stamped: common.stamped,
                record: common.record.clone(),
                stop: Some(stop),
                swarm_topics: *swarm_topics,
                ..ControlConfig::default()
            };
            let report = match plan {
                None => control::run(&cfg, None, &mut |l| print_line(l)),
                Some(dir) => {
                    let base = aeroswarm_mission::PlanFolder::new(dir)
                        .replannable()
                        .map_err(crate::cmd::mission)?;
                    cfg.drones = base.plan.segments.len();
                    cfg.envelope = base.envelope.clone();
                    // A show takes off and lands: its floor is its ground.
                    cfg.altitude_floor_m =
                        base.envelope.ground_z_m.unwrap_or(f64::NEG_INFINITY) - 0.5;
                    // Each drone of the plan being flown as one of the folder's (a mixed
                    // fleet's table follows the drones through every gap-fill).
                    let mut ids: Vec<usize> = (0..cfg.drones).collect();
                    let mut replan = |current: &aeroswarm_plan::Plan, lost: usize, at: f64| {
                        let envelope = base.envelope.for_drones(&ids);
                        let input =
                            aeroswarm_plan::gapfill::ReplanInput::new(lost, at, envelope.clone());
                        let r = aeroswarm_plan::gapfill::replan(current, &input).ok()?;
                        let certified = match &r.certificate {
                            Some(c) => c.certified,
                            None => {
                                aeroswarm_plan::certify(
                                    &r.plan,
                                    &envelope.for_drones(&r.original_ids),
                                )
                                .certified
                            }
                        };
                        if certified {
                            ids = r.original_ids.iter().map(|&k| ids[k]).collect();
                        }
                        certified.then_some((r.plan, r.original_ids))
                    };
                    control::run(&cfg, Some((base.plan.clone(), &mut replan)), &mut |l| {
                        print_line(l)
                    })
                }
            }
            .map_err(|e| invalid(format!("error: {e}")))?;
            print_line(&format!(
                "control report: {}",
                serde_json::json!({"poses": report.poses, "pose_span_s": report.pose_span_s,
                    "commands_sent": report.commands_sent})
            ));
            print_line(&format!(
                "control: {} planned, {} rejected, dropped {:?}, closest observed {:.3} m (clearance {:.3}){}",
                report.planned,
                report.rejected,
                report.dropped,
                report.observed_closest_m,
                report.observed_min_clearance,
                if report.show_finished {
                    format!(
                        ", show finished (end error {:.3} m)",
                        report.show_end_error_m
                    )
                } else {
                    String::new()
                }
            ));
            if common.record.is_some() {
                print_line(&format!("recorded: {}", serde_json::json!(report.recorded)));
            }
            match report.start_timed_out {
                Some(why) => Err(crate::cmd::Failure::Incomplete(format!(
                    "error: the show did not start within --start-timeout: {why}"
                ))
                .into()),
                None => Ok(()),
            }
        }
        Ros2Cmd::Sim {
            plan,
            drones,
            spacing,
            height,
            speed,
            pose_rate,
            out,
            ground,
            swarm_topics,
            dynamics,
            common,
        } => {
            within("--speed", *speed, 1e-3, 1000.0)?;
            let model = dynamics.model();
            within(
                "--pose-rate",
                *pose_rate,
                1e-3,
                aeroswarm_types::limits::MAX_RATE_HZ,
            )?;
            within("--spacing", *spacing, 0.0, 1000.0)?;
            let starts = match plan {
                Some(dir) => plan_starts(dir)?,
                None => {
                    if *drones == 0 {
                        return Err(invalid("error: --drones must be positive"));
                    }
                    let side = (*drones as f64).sqrt().ceil() as usize;
                    (0..*drones)
                        .map(|i| {
                            (
                                Vec3::new(
                                    (i % side) as f64 * spacing,
                                    (i / side) as f64 * spacing,
                                    *height,
                                ),
                                0.0,
                            )
                        })
                        .collect()
                }
            };
            let vehicles = starts
                .iter()
                .map(|(p, yaw)| {
                    if *ground {
                        Vehicle::Ground {
                            pose: aeroswarm_control::formation::virtual_structure::unicycle::Pose {
                                x: p.x,
                                y: p.y,
                                theta: 0.0,
                            },
                            v: 0.0,
                            w: 0.0,
                        }
                    } else {
                        Vehicle::drone_facing(*p, *yaw, &model.dynamics)
                    }
                })
                .collect();
            let cfg = SimConfig {
                ros_args: ros_args.clone(),
                domain_id,
                speed: *speed,
                pose_hz: *pose_rate,
                physics_hz: pose_rate.max(100.0),
                stamped: common.stamped,
                run_for_s: common.run_for,
                stop: Some(stop),
                record: common.record.clone(),
                swarm_topics: *swarm_topics,
                model,
                ..SimConfig::new(vehicles)
            };
            run_sim(&cfg, out.as_deref())
        }
        Ros2Cmd::Agent {
            id,
            plan,
            start,
            pose_rate,
            dynamics,
            common,
        } => {
            within(
                "--pose-rate",
                *pose_rate,
                1e-3,
                aeroswarm_types::limits::MAX_RATE_HZ,
            )?;
            let model = dynamics.model();
            let at = match (plan, start.as_slice()) {
                (Some(dir), _) => *plan_starts(dir)?.get(*id).ok_or_else(|| {
                    invalid(format!(
                        "error: {}: the plan has no drone {id}",
                        dir.display()
                    ))
                })?,
                (None, [x, y, z]) if [x, y, z].iter().all(|v| v.is_finite()) => {
                    (Vec3::new(*x, *y, *z), 0.0)
                }
                _ => return Err(invalid("error: give --plan DIR or --start x,y,z")),
            };
            let cfg = SimConfig {
                ros_args: ros_args.clone(),
                ids: vec![*id],
                domain_id,
                pose_hz: *pose_rate,
                physics_hz: pose_rate.max(100.0),
                publish_clock: false,
                stamped: common.stamped,
                run_for_s: common.run_for,
                stop: Some(stop),
                record: common.record.clone(),
                node_name: format!("drone_{id}_agent"),
                model,
                ..SimConfig::new(vec![Vehicle::drone_facing(at.0, at.1, &model.dynamics)])
            };
            run_sim(&cfg, None)
        }
        Ros2Cmd::Coop(args) => {
            let common = coop_config(ros_args, domain_id, args.run_for, &args.record, stop);
            crate::ros2_coop_cmd::run(args, common, &within)
        }
        Ros2Cmd::Play(args) => {
            let common = coop_config(ros_args, domain_id, args.run_for, &args.record, stop);
            crate::ros2_coop_cmd::play(args, common, &within)
        }
        Ros2Cmd::Bridge {
            file,
            from,
            to,
            topics,
            run_for,
            record,
        } => {
            let spec = match (file, from, to) {
                (Some(f), _, _) => {
                    bridge::read_bridge_file(f).map_err(|e| invalid(format!("error: {e}")))?
                }
                (None, Some(from), Some(to)) => bridge::BridgeFile {
                    from: *from,
                    to: *to,
                    topics: topics
                        .iter()
                        .map(|t| BridgedTopic::parse(t))
                        .collect::<Result<Vec<_>, _>>()
                        .map_err(|e| invalid(format!("error: --topics: {e}")))?,
                },
                _ => {
                    return Err(invalid(
                        "error: give a bridge file, or --from, --to and --topics",
                    ));
                }
            };
            if spec.from > 232 || spec.to > 232 {
                return Err(invalid("error: domains are 0–232"));
            }
            let cfg = BridgeConfig {
                from: spec.from,
                to: spec.to,
                topics: spec.topics,
                run_for_s: *run_for,
                stop: Some(stop),
                record: record.clone(),
            };
            let r = bridge::run(&cfg, &mut |l| print_line(l))
                .map_err(|e| invalid(format!("error: {e}")))?;
            print_line(&format!(
                "bridge: forwarded {:?} ({} big-endian samples skipped, {} of its own not sent back)",
                r.forwarded, r.skipped, r.own
            ));
            Ok(())
        }
    }
}

fn run_sim(cfg: &SimConfig, out: Option<&Path>) -> Result<()> {
    let mut rows: Vec<String> = Vec::new();
    let keep = out.is_some();
    let report = sim::run(
        cfg,
        &mut |t, ids, vs| {
            if !keep {
                return;
            }
            for (id, v) in ids.iter().zip(vs) {
                let (p, u) = (v.position(), v.velocity());
                rows.push(format!(
                    "{id},{t:.3},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},0,0,{:.5}",
                    p.x,
                    p.y,
                    p.z,
                    u.x,
                    u.y,
                    u.z,
                    v.yaw()
                ));
            }
        },
        &mut |l| print_line(l),
    )
    .map_err(|e| invalid(format!("error: {e}")))?;
    let lat = &report.latency_ms;
    let summary = serde_json::json!({
        "sim_s": report.sim_s,
        "wall_s": report.wall_s,
        "states_published": report.states_published,
        "commands_received": report.commands.iter().sum::<u64>(),
        "commands_per_vehicle": report.commands,
        "command_span_s": report.command_span_s,
        "closest_m": report.closest_m,
        "loop_latency_ms": if lat.is_empty() { serde_json::Value::Null } else {
            serde_json::json!({"p50": percentile(lat, 0.5), "p99": percentile(lat, 0.99), "n": lat.len()})
        },
        "recorded": report.recorded,
    });
    if let Some(dir) = out {
        std::fs::create_dir_all(dir).map_err(|e| io_fail(dir, e))?;
        let states = dir.join("states.csv");
        write_atomic(&states, |w| {
            writeln!(w, "drone,t,x,y,z,vx,vy,vz,roll,pitch,yaw")?;
            for r in &rows {
                writeln!(w, "{r}")?;
            }
            Ok(())
        })
        .map_err(|e| io_fail(&states, e))?;
        let rp = dir.join("ros2-report.json");
        write_atomic(&rp, |w| {
            serde_json::to_writer_pretty(&mut *w, &summary)?;
            writeln!(w)
        })
        .map_err(|e| io_fail(&rp, e))?;
    }
    print_line(&format!("sim: {summary}"));
    if cfg.record.is_some() {
        print_line(&format!("recorded: {}", serde_json::json!(report.recorded)));
    }
    Ok(())
}

/// `aeroswarm launch FILE`: starts the nodes of a launch file, supervises them, stops them all
/// on Ctrl-C.
pub fn launch(file: &Path, grace_s: f64) -> Result<()> {
    within("--grace", grace_s, 0.0, 3600.0)?;
    let plan = aeroswarm_ros2::launch::load(file).map_err(|d| invalid(d.to_string()))?;
    let stop = stop_flag()?;
    let exe = std::env::current_exe().map_err(|e| invalid(format!("error: {e}")))?;
    let outcome = aeroswarm_ros2::launch::supervise(
        &exe,
        &plan,
        &Some(stop),
        std::time::Duration::from_secs_f64(grace_s),
        &mut |l| print_line(l),
    )
    .map_err(|e| invalid(format!("error: launch: {e}")))?;
    let failed: Vec<&(String, Option<i32>)> = outcome
        .exits
        .iter()
        .filter(|(_, c)| *c != Some(0) && *c != Some(130))
        .collect();
    print_line(&format!(
        "launch: stopped ({}); {} nodes, {} restarts, {} ended with an error",
        outcome.reason,
        outcome.exits.len(),
        outcome.restarts,
        failed.len()
    ));
    match outcome.failed_required {
        Some((name, code)) => Err(invalid(format!(
            "error: launch: required node `{name}` failed ({})",
            code.map_or("killed by a signal".into(), |c| format!("exit code {c}"))
        ))),
        None => Ok(()),
    }
}

/// `argv` with its `--ros-args` blocks taken out and their parameters given as the node's own
/// flags (`-p rate:=20` is `--rate=20`, `use_sim_time:=true` is `--use-sim-time`), so they pass
/// the same checks; and the ROS arguments, for the node's names. Only `aeroswarm ros2 NODE`
/// takes ROS arguments; any other command's arguments are left to its own parsing.
pub fn take_ros_args(argv: Vec<OsString>) -> Result<(Vec<OsString>, RosArgs)> {
    let is_node = argv.get(1).is_some_and(|a| a == "ros2");
    if !is_node {
        if argv.iter().any(|a| a == "--ros-args") {
            return Err(invalid(
                "error: --ros-args is for the ROS 2 nodes (aeroswarm ros2 control|sim|agent|coop)",
            ));
        }
        return Ok((argv, RosArgs::default()));
    }
    let text: Vec<String> = argv
        .iter()
        .map(|a| {
            a.to_str()
                .map(String::from)
                .ok_or_else(|| invalid(format!("error: argument {a:?} is not UTF-8 text")))
        })
        .collect::<Result<_>>()?;
    let (mut own, ros) = rosargs::split(text).map_err(|e| invalid(format!("error: {e}")))?;
    for w in &ros.warnings {
        eprintln!("warning: {w}");
    }
    let mut ros = ros;
    if ros.is_empty() {
        ros.settings = node_settings(own.get(2).map_or("", String::as_str), &own);
        return Ok((own.into_iter().map(OsString::from).collect(), ros));
    }
    let node = own.get(2).cloned().unwrap_or_default();
    if node == "bridge" {
        return Err(invalid(
            "error: --ros-args is for the ROS 2 nodes (aeroswarm ros2 control|sim|agent|coop); \
             the bridge's topics are named in its file or --topics",
        ));
    }
    let names = NodeNames::new(&default_node_name(&node, &own), &ros);
    let params = names
        .parameters(&ros)
        .map_err(|e| invalid(format!("error: {e}")))?;
    let flags = parameter_flags(&node, &params, &own)?;
    // Before a `--`, after which clap takes everything as positional.
    let at = own.iter().position(|a| a == "--").unwrap_or(own.len());
    own.splice(at..at, flags);
    ros.settings = node_settings(&node, &own);
    Ok((own.into_iter().map(OsString::from).collect(), ros))
}

/// The settings of `aeroswarm ros2 NODE` as `argv` leaves them: every flag and argument, given
/// or default, under its parameter name (the flag's, `run_for` for `--run-for`), typed as rcl
/// types a `-p` value; what the node offers read-only through the ROS 2 parameter services.
/// Empty when `argv` does not parse (clap then reports the error itself).
fn node_settings(node: &str, argv: &[String]) -> Vec<Param> {
    use clap::CommandFactory;
    let cli = crate::Cli::command();
    let Some(cmd) = cli
        .find_subcommand("ros2")
        .and_then(|r| r.find_subcommand(node))
    else {
        return Vec::new();
    };
    let Ok(m) = crate::Cli::command().try_get_matches_from(argv) else {
        return Vec::new();
    };
    let Some(sub) = m
        .subcommand_matches("ros2")
        .and_then(|r| r.subcommand_matches(node))
    else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for a in cmd.get_arguments() {
        let id = a.get_id().as_str();
        if id == "help" || id == "version" {
            continue;
        }
        // Typed by what the flag reads: a number the flag reads as f64 is a double even when
        // written `300`, an integer flag an integer, anything else (text, paths, choices)
        // text as given — never re-read by rcl's rules (`--host 010` is robots "010").
        let parser = a.get_value_parser().type_id();
        let of = |t: std::any::TypeId| parser == t;
        use std::any::TypeId;
        let typed = |t: &str| {
            let text = || ParamValue::String(t.to_string());
            if of(TypeId::of::<f64>()) {
                t.parse::<f64>().map_or_else(|_| text(), ParamValue::Double)
            } else if [
                TypeId::of::<usize>(),
                TypeId::of::<u64>(),
                TypeId::of::<u32>(),
                TypeId::of::<u16>(),
                TypeId::of::<u8>(),
                TypeId::of::<i64>(),
                TypeId::of::<i32>(),
            ]
            .into_iter()
            .any(of)
            {
                t.parse::<i64>().map_or_else(|_| text(), ParamValue::Int)
            } else if of(TypeId::of::<bool>()) {
                t.parse::<bool>().map_or_else(|_| text(), ParamValue::Bool)
            } else {
                text()
            }
        };
        let value = if matches!(a.get_action(), clap::ArgAction::SetTrue) {
            ParamValue::Bool(sub.get_flag(id))
        } else if let Some(raw) = sub.get_raw(id) {
            let items: Vec<String> = raw.map(|v| v.to_string_lossy().into_owned()).collect();
            let many = a.get_value_delimiter().is_some()
                || a.get_num_args().is_some_and(|n| n.max_values() > 1)
                || matches!(a.get_action(), clap::ArgAction::Append);
            match (many, items.as_slice()) {
                (false, [one]) => typed(one),
                _ => ParamValue::Array(items.iter().map(|i| typed(i)).collect()),
            }
        } else {
            continue;
        };
        out.push(Param {
            node: None,
            name: id.to_string(),
            value,
        });
    }
    out
}

/// The node's name before `__node`: what `Bus::new` is given for it, read from its own flags
/// as clap reads them (`--id=3` or `--id 3`, flags in any order).
fn default_node_name(node: &str, argv: &[String]) -> String {
    use clap::CommandFactory;
    let m = crate::Cli::command()
        .ignore_errors(true)
        .try_get_matches_from(argv)
        .ok();
    let sub = m
        .as_ref()
        .and_then(|m| m.subcommand_matches("ros2"))
        .and_then(|r| r.subcommand_matches(node));
    let flag = |id: &str| sub.is_some_and(|s| s.get_flag(id));
    match node {
        "control" if flag("ground") => aeroswarm_ros2::ground::NODE_NAME.into(),
        "control" => control::NODE_NAME.into(),
        "agent" => format!(
            "drone_{}_agent",
            sub.and_then(|s| s.get_one::<usize>("id"))
                .copied()
                .unwrap_or_default()
        ),
        "play" => aeroswarm_ros2::coop::play::NODE_NAME.into(),
        "coop" => format!(
            "coop_{}",
            sub.and_then(|s| s.get_one::<crate::coop_cmd::Kind>("kind"))
                .map(|k| format!("{k:?}").to_lowercase())
                .unwrap_or_default()
        ),
        _ => "swarm_sim".into(),
    }
}

/// The command-line flags that stand for `params` on `aeroswarm ros2 NODE`.
fn parameter_flags(node: &str, params: &[Param], argv: &[String]) -> Result<Vec<String>> {
    use clap::CommandFactory;
    let cli = crate::Cli::command();
    let sub = cli
        .find_subcommand("ros2")
        .and_then(|r| r.find_subcommand(node))
        .ok_or_else(|| invalid(format!("error: no ROS 2 node `{node}`")))?;
    // The last value of each parameter wins (files first, then -p), as in rclcpp.
    let mut last: Vec<&Param> = Vec::new();
    for p in params {
        last.retain(|q| q.name != p.name);
        last.push(p);
    }
    let mut out = Vec::new();
    for p in last {
        let long = p.name.replace('_', "-");
        let arg = sub
            .get_arguments()
            .find(|a| a.get_long() == Some(long.as_str()))
            .ok_or_else(|| {
                let known: Vec<String> = sub
                    .get_arguments()
                    .filter_map(|a| a.get_long())
                    .filter(|l| *l != "help")
                    .map(|l| l.replace('-', "_"))
                    .collect();
                invalid(format!(
                    "error: `ros2 {node}` has no parameter `{}`; its parameters are {}",
                    p.name,
                    known.join(", ")
                ))
            })?;
        let flag = format!("--{long}");
        if argv
            .iter()
            .any(|a| *a == flag || a.starts_with(&format!("{flag}=")))
        {
            return Err(invalid(format!(
                "error: parameter `{}` and {flag} are both given: give one",
                p.name
            )));
        }
        let switch = matches!(arg.get_action(), clap::ArgAction::SetTrue);
        match (&p.value, switch) {
            (ParamValue::Bool(true), true) => out.push(flag),
            (ParamValue::Bool(false), true) => {}
            (_, true) => {
                return Err(invalid(format!(
                    "error: parameter `{}` is a switch: give true or false",
                    p.name
                )));
            }
            // A list goes as one token per item where the flag takes several (`--start 1 2 3`),
            // as one comma-separated token where it splits on commas; a value as
            // `--flag=value`, so a negative number is not read as a flag.
            (ParamValue::Array(items), false)
                if arg.get_num_args().is_some_and(|n| {
                    n.min_values() > 1
                        || (n.max_values() > 1 && arg.get_value_delimiter().is_none())
                }) =>
            {
                out.push(flag);
                out.extend(items.iter().map(flag_value));
            }
            (v, false) => out.push(format!("{flag}={}", flag_value(v))),
        }
    }
    Ok(out)
}

/// A parameter's value as a flag's text (arrays comma-separated, as the flags take them).
fn flag_value(v: &ParamValue) -> String {
    match v {
        ParamValue::Bool(b) => b.to_string(),
        ParamValue::Int(i) => i.to_string(),
        ParamValue::Double(d) => d.to_string(),
        ParamValue::String(s) => s.clone(),
        ParamValue::Array(a) => a.iter().map(flag_value).collect::<Vec<_>>().join(","),
    }
}
