//! The controller's ground-robot mode (the second seed's `FormationController` on ROS 2):
//! unicycle robots hold a triangle, line or circle about a formation centre that moves and
//! turns, as a virtual structure. Subscribes `/robot_i/odom` (`nav_msgs/Odometry`) and
//! `/formation_center` (`geometry_msgs/PoseStamped`: position and heading of the formation);
//! publishes `/robot_i/cmd_vel` (`geometry_msgs/Twist`, `linear.x` and `angular.z`) from
//! Kanayama's tracking law, with the centre's velocity and turn rate estimated from successive
//! centre messages as feed-forward. `/formation_command` takes `{"shape": "line", "spacing":
//! 2.0}`; `/swarm/status` says what it did.

use std::path::PathBuf;
use std::time::Duration;

use aeroswarm_control::formation::virtual_structure::unicycle::{Gains, Pose, command};
use aeroswarm_control::formation::virtual_structure::{Frame, reference};
use aeroswarm_coop::formation::{Shape, body};
use aeroswarm_types::Vec3;

use crate::bus::{Bus, NodeClock, Pub, Ros2Error, Stop, Sub, stopped};
use crate::msgs::{Odometry, Point, PoseStamped, Quaternion, StringMsg, Twist};
use crate::qos;

/// Settings of the ground-robot controller.
#[derive(Debug, Clone)]
pub struct GroundConfig {
    /// Robots (`/robot_0` …).
    pub robots: usize,
    /// The shape.
    pub shape: Shape,
    /// Distance between neighbours (m).
    pub spacing_m: f64,
    /// Command rate (Hz).
    pub rate_hz: f64,
    /// DDS domain.
    pub domain_id: u16,
    /// Stop after this long (s).
    pub run_for_s: Option<f64>,
    /// Take time from `/clock`.
    pub use_sim_time: bool,
    /// Record to this MCAP file.
    pub record: Option<PathBuf>,
    /// Set to stop.
    pub stop: Option<Stop>,
    /// The node's `--ros-args`: its name, namespace and remapping rules.
    pub ros_args: crate::rosargs::RosArgs,
}

/// The ground controller's node name (before `__node` remapping).
pub const NODE_NAME: &str = "ground_control";

/// Yaw (rad) of a quaternion (rotation about z).
pub fn yaw_of(q: &Quaternion) -> f64 {
    (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z))
}

/// Parses a ground command: `{"shape": "triangle"|"line"|"circle", "spacing": metres}`.
pub fn parse_ground_command(text: &str) -> Result<(Option<Shape>, Option<f64>), String> {
    let v: serde_json::Value = serde_json::from_str(text)
        .map_err(|e| format!("not JSON at {}:{}: {e}", e.line(), e.column()))?;
    let obj = v.as_object().ok_or("a command is a JSON object")?;
    let shape = match obj.get("shape") {
        None => None,
        Some(s) => Some(
            serde_json::from_value::<Shape>(s.clone())
                .map_err(|_| format!("`shape` must be triangle, line or circle, got {s}"))?,
        ),
    };
    let spacing = match obj.get("spacing") {
        None => None,
        Some(s) => match s.as_f64() {
            Some(x) if x.is_finite() && x > 0.0 && x <= 100.0 => Some(x),
            _ => {
                return Err(format!(
                    "`spacing` must be a positive number of metres (≤ 100), got {s}"
                ));
            }
        },
    };
    if shape.is_none() && spacing.is_none() {
        return Err("give `shape` and/or `spacing`".into());
    }
    Ok((shape, spacing))
}

/// The formation centre as last heard, with rates estimated from the previous message.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Centre {
    frame: Frame,
    at: f64,
}

/// What the run did.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct GroundReport {
    /// Worst distance of a robot from its slot over the last second (m).
    pub last_worst_error_m: f64,
    /// Commands accepted.
    pub commands: usize,
    /// Messages recorded per topic.
    pub recorded: std::collections::BTreeMap<String, u64>,
}

/// Runs the ground-robot controller.
pub fn run(cfg: &GroundConfig, log: &mut dyn FnMut(&str)) -> Result<GroundReport, Ros2Error> {
    if cfg.robots == 0 || !(cfg.rate_hz > 0.0 && cfg.rate_hz <= 100.0) {
        return Err(Ros2Error::Config(
            "at least one robot and a rate within (0, 100] Hz".into(),
        ));
    }
    let mut bus = Bus::new(
        NODE_NAME,
        &cfg.ros_args,
        cfg.domain_id,
        cfg.record.as_deref(),
    )?;
    let reliable = qos::ros_default();
    let mut odom: Vec<Sub<Odometry>> = Vec::new();
    let mut cmd: Vec<Pub<Twist>> = Vec::new();
    for i in 0..cfg.robots {
        odom.push(bus.subscription(&format!("/robot_{i}/odom"), qos::sensor_data())?);
        cmd.push(bus.publisher(&format!("/robot_{i}/cmd_vel"), reliable.clone())?);
    }
    let centre_sub: Sub<PoseStamped> = bus.subscription("/formation_center", reliable.clone())?;
    let commands: Sub<StringMsg> = bus.subscription("/formation_command", reliable.clone())?;
    let status: Pub<StringMsg> = bus.publisher("/swarm/status", reliable.clone())?;
    let mut clock = NodeClock::new(&mut bus, cfg.use_sim_time)?;
    let say = |v: serde_json::Value, log: &mut dyn FnMut(&str)| {
        let text = v.to_string();
        log(&text);
        status.publish(StringMsg { data: text });
    };
    let mut shape = cfg.shape;
    let mut spacing = cfg.spacing_m;
    let mut slots = body(shape, cfg.robots, spacing);
    let gains = Gains::default();
    let mut poses: Vec<Option<Pose>> = vec![None; cfg.robots];
    let mut centre: Option<Centre> = None;
    let mut report = GroundReport::default();
    let mut worst_window: (f64, f64) = (0.0, 0.0);
    say(
        serde_json::json!({"event": "ready", "robots": cfg.robots, "shape": shape, "spacing_m": spacing}),
        log,
    );
    let period = 1.0 / cfg.rate_hz;
    let mut next: Option<f64> = None;
    loop {
        if stopped(&cfg.stop) {
            break;
        }
        let Some(now) = clock.now() else {
            std::thread::sleep(Duration::from_millis(5));
            continue;
        };
        if cfg.run_for_s.is_some_and(|r| now > r) {
            break;
        }
        let due = *next.get_or_insert(now);
        if now < due {
            std::thread::sleep(Duration::from_millis(2));
            continue;
        }
        next = Some(due + period * (((now - due) / period).floor() + 1.0));
        for (i, s) in odom.iter().enumerate() {
            while let Some(o) = s.take() {
                let p = o.pose.pose;
                if [p.position.x, p.position.y, p.orientation.z, p.orientation.w]
                    .iter()
                    .all(|x| x.is_finite())
                {
                    poses[i] = Some(Pose {
                        x: p.position.x,
                        y: p.position.y,
                        theta: yaw_of(&p.orientation),
                    });
                }
            }
        }
        while let Some(c) = centre_sub.take() {
            let p = Vec3::new(c.pose.position.x, c.pose.position.y, 0.0);
            let yaw = yaw_of(&c.pose.orientation);
            if !(p.iter().all(|x| x.is_finite()) && yaw.is_finite()) {
                continue;
            }
            let t = c.header.stamp.secs();
            let (velocity, yaw_rate) = match centre {
                Some(prev) if t > prev.at + 1e-3 => {
                    let dt = t - prev.at;
                    let dyaw = (yaw - prev.frame.yaw + std::f64::consts::PI)
                        .rem_euclid(std::f64::consts::TAU)
                        - std::f64::consts::PI;
                    ((p - prev.frame.centre) / dt, dyaw / dt)
                }
                Some(prev) => (prev.frame.velocity, prev.frame.yaw_rate),
                None => (Vec3::zeros(), 0.0),
            };
            centre = Some(Centre {
                frame: Frame {
                    centre: p,
                    velocity,
                    yaw,
                    yaw_rate,
                    scale: 1.0,
                    scale_rate: 0.0,
                },
                at: t,
            });
        }
        while let Some(m) = commands.take() {
            match parse_ground_command(&m.data) {
                Ok((s, d)) => {
                    shape = s.unwrap_or(shape);
                    spacing = d.unwrap_or(spacing);
                    slots = body(shape, cfg.robots, spacing);
                    report.commands += 1;
                    say(
                        serde_json::json!({"event": "formation", "shape": shape, "spacing_m": spacing}),
                        log,
                    );
                }
                Err(e) => say(
                    serde_json::json!({"event": "rejected", "reason": e, "command": m.data}),
                    log,
                ),
            }
        }
        let Some(c) = centre else { continue };
        let mut worst: f64 = 0.0;
        for (i, (p, b)) in poses.iter().zip(&slots).enumerate() {
            let Some(p) = p else { continue };
            let r = reference(&c.frame, *b);
            worst = worst.max(((r.position.x - p.x).powi(2) + (r.position.y - p.y).powi(2)).sqrt());
            let (v, w) = command(p, &r, &gains);
            cmd[i].publish(Twist {
                linear: Point {
                    x: v,
                    ..Point::default()
                },
                angular: Point {
                    z: w,
                    ..Point::default()
                },
            });
        }
        worst_window.1 = worst_window.1.max(worst);
        if now - worst_window.0 >= 1.0 {
            report.last_worst_error_m = worst_window.1;
            say(
                serde_json::json!({"event": "tracking", "worst_error_m": worst_window.1}),
                log,
            );
            worst_window = (now, 0.0);
        }
    }
    drop(status);
    report.recorded = bus.finish()?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaw_comes_back_from_the_quaternion() {
        for yaw in [-3.0, -1.0, 0.0, 0.5, 2.9] {
            let q = Quaternion {
                x: 0.0,
                y: 0.0,
                z: (yaw / 2.0f64).sin(),
                w: (yaw / 2.0f64).cos(),
            };
            assert!((yaw_of(&q) - yaw).abs() < 1e-12);
        }
    }

    #[test]
    fn ground_commands_parse_or_say_why_not() {
        assert_eq!(
            parse_ground_command(r#"{"shape": "line", "spacing": 2}"#).unwrap(),
            (Some(Shape::Line), Some(2.0))
        );
        for (text, want) in [
            (r#"{"shape": "hexagon"}"#, "`shape` must be"),
            (r#"{"spacing": -1}"#, "`spacing` must be"),
            ("{}", "give `shape`"),
            ("nope", "not JSON"),
        ] {
            let e = parse_ground_command(text).unwrap_err();
            assert!(e.contains(want), "{text}: {e}");
        }
    }
}
