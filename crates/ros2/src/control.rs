//! The swarm controller node (the seed's `SwarmControlNode`): subscribes `/drone_i/pose`
//! (`geometry_msgs/PoseStamped`) and `/formation_command` (`std_msgs/String`, JSON); on a
//! command it samples the pattern, assigns, plans and certifies the transition from where the
//! drones are, publishes `/drone_i/planned_path` (`nav_msgs/Path`), then tracks it with
//! `/drone_i/cmd_vel` (`geometry_msgs/Twist`: planned velocity plus a proportional correction)
//! at the configured rate. `/swarm/status` (`std_msgs/String`, JSON) says what it did, including
//! rejected commands; a bad command never stops the node.
//!
//! A command is the seed's `{"pattern_type": "circle", "scale": 10.0}` or any pattern of the
//! show format under `"pattern"`, with optional `"center": [x, y, z]` (default: the fleet's
//! centroid) and `"transition_s"` (default: the shortest the limits allow).

use std::time::{Duration, Instant};

use aeroswarm_plan::{PhaseInput, PlanInput, PlanLimits, Separation};
use aeroswarm_types::Vec3;
use ros2_client::{Context, ContextOptions, MessageTypeName, Name, NodeName, NodeOptions};

use crate::msgs::{Header, Path, Point, Pose, PoseStamped, StringMsg, Time, Twist};
use crate::qos;

/// Settings of the node.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlConfig {
    /// Drones (`/drone_0` … `/drone_{n-1}`).
    pub drones: usize,
    /// `cmd_vel` rate (Hz; the seed's 10).
    pub rate_hz: f64,
    /// DDS domain (`ROS_DOMAIN_ID`).
    pub domain_id: u16,
    /// Separation the transition is certified against (m).
    pub separation_m: f64,
    /// Speed and acceleration limits.
    pub limits: PlanLimits,
    /// Position gain of the tracking (1/s).
    pub gain: f64,
    /// Stop after this long (s); `None` runs until killed.
    pub run_for_s: Option<f64>,
}

impl Default for ControlConfig {
    fn default() -> Self {
        ControlConfig {
            drones: 4,
            rate_hz: 10.0,
            domain_id: 0,
            separation_m: 1.5,
            limits: PlanLimits {
                max_speed_horizontal_mps: 3.0,
                max_speed_vertical_mps: 2.0,
                max_accel_mps2: 2.0,
            },
            gain: 1.0,
            run_for_s: None,
        }
    }
}

/// Why the node could not start.
#[derive(Debug, thiserror::Error)]
pub enum Ros2Error {
    /// DDS refused something.
    #[error("DDS: {0}")]
    Dds(String),
}

fn dds<E: std::fmt::Debug>(e: E) -> Ros2Error {
    Ros2Error::Dds(format!("{e:?}"))
}

/// A parsed formation command.
#[derive(Debug, Clone, PartialEq)]
pub struct Command {
    /// The pattern (show-format node).
    pub pattern: aeroswarm_patterns::PatternNode,
    /// Where to centre it (m, ENU).
    pub center: Option<Vec3>,
    /// Transition time (s).
    pub transition_s: Option<f64>,
}

/// Parses a `/formation_command` JSON text; errors say what is wrong.
pub fn parse_command(text: &str) -> Result<Command, String> {
    let v: serde_json::Value = serde_json::from_str(text)
        .map_err(|e| format!("not JSON at {}:{}: {e}", e.line(), e.column()))?;
    let obj = v.as_object().ok_or("a command is a JSON object")?;
    let pattern = if let Some(p) = obj.get("pattern") {
        aeroswarm_patterns::PatternNode::from_json(p.clone())?
    } else {
        let kind = obj
            .get("pattern_type")
            .and_then(|k| k.as_str())
            .ok_or("give `pattern_type` (the seed's form) or `pattern` (a show-format pattern)")?;
        let mut m = serde_json::Map::new();
        m.insert("kind".into(), kind.into());
        // The seed's `scale` is the pattern's size: a radius for round shapes, else a scale.
        if let Some(s) = obj.get("scale") {
            let s = s.as_f64().ok_or("`scale` must be a number")?;
            match kind {
                "circle" | "sphere" | "star" | "polygon" | "helix" => {
                    m.insert("radius".into(), s.into());
                }
                _ => {
                    m.insert("scale".into(), s.into());
                }
            }
        }
        aeroswarm_patterns::PatternNode::from_json(serde_json::Value::Object(m))?
    };
    let center = match obj.get("center") {
        None => None,
        Some(c) => {
            let a: Vec<f64> =
                serde_json::from_value(c.clone()).map_err(|_| "`center` must be [x, y, z]")?;
            if a.len() != 3 || a.iter().any(|x| !x.is_finite()) {
                return Err("`center` must be [x, y, z]".into());
            }
            Some(Vec3::new(a[0], a[1], a[2]))
        }
    };
    let transition_s = match obj.get("transition_s") {
        None => None,
        Some(t) => match t.as_f64() {
            Some(t) if t.is_finite() && t > 0.0 => Some(t),
            _ => return Err("`transition_s` must be a positive number".into()),
        },
    };
    Ok(Command {
        pattern,
        center,
        transition_s,
    })
}

/// Plans the transition of the fleet at `start` to `cmd`; the plan and whether it certified.
pub fn plan_command(
    cmd: &Command,
    start: &[Vec3],
    cfg: &ControlConfig,
) -> Result<(aeroswarm_plan::Plan, aeroswarm_plan::Certificate), String> {
    let assets = aeroswarm_show::assets::FileAssets::new(".");
    let f = aeroswarm_patterns::formation(&cmd.pattern, start.len(), &assets)
        .map_err(|e| e.to_string())?;
    let centroid = start.iter().sum::<Vec3>() / start.len().max(1) as f64;
    let pc = f.points.iter().sum::<Vec3>() / f.points.len().max(1) as f64;
    let at = cmd.center.unwrap_or(centroid);
    let targets: Vec<Vec3> = f.points.iter().map(|p| p - pc + at).collect();
    let sep = Separation::sphere(cfg.separation_m);
    let input = PlanInput {
        start: start.to_vec(),
        phases: vec![PhaseInput {
            name: "command".into(),
            targets,
            transition_s: cmd.transition_s,
            hold_s: 0.0,
        }],
        limits: cfg.limits,
        separation: Some(sep),
        bounds: None,
        ground_z_m: None,
        objective: aeroswarm_plan::Objective::SumSquared,
    };
    let plan = aeroswarm_plan::plan(&input).map_err(|e| e.to_string())?;
    let limits = aeroswarm_plan::CertifyLimits {
        separation: sep,
        max_speed_horizontal_mps: cfg.limits.max_speed_horizontal_mps,
        max_speed_vertical_mps: cfg.limits.max_speed_vertical_mps,
        max_accel_mps2: cfg.limits.max_accel_mps2,
        geofence: None,
        altitude_ceiling_m: f64::INFINITY,
        ground_z_m: None,
    };
    let cert = aeroswarm_plan::certify(&plan, &limits);
    Ok((plan, cert))
}

fn stamp(t: f64) -> Header {
    Header {
        stamp: Time::from_secs(t),
        frame_id: "map".into(),
    }
}

/// Runs the node; `log` gets one line per event.
pub fn run(cfg: &ControlConfig, log: &mut dyn FnMut(&str)) -> Result<(), Ros2Error> {
    let ctx = Context::with_options(ContextOptions::new().domain_id(cfg.domain_id)).map_err(dds)?;
    let mut node = ctx
        .new_node(
            NodeName::new("/", "swarm_control").map_err(dds)?,
            NodeOptions::new(),
        )
        .map_err(dds)?;
    let reliable = qos::ros_default();
    let topic = |node: &ros2_client::Node, ns: &str, name: &str, pkg: &str, ty: &str| {
        node.create_topic(
            &Name::new(ns, name).map_err(dds)?,
            MessageTypeName::new(pkg, ty),
            &reliable,
        )
        .map_err(dds)
    };
    let cmd_topic = topic(&node, "/", "formation_command", "std_msgs", "String")?;
    let commands = node
        .create_subscription::<StringMsg>(&cmd_topic, Some(reliable.clone()))
        .map_err(dds)?;
    let status_topic = topic(&node, "/swarm", "status", "std_msgs", "String")?;
    let status = node
        .create_publisher::<StringMsg>(&status_topic, Some(reliable.clone()))
        .map_err(dds)?;
    let mut poses = Vec::new();
    let mut cmd_vel = Vec::new();
    let mut paths = Vec::new();
    for i in 0..cfg.drones {
        let ns = format!("/drone_{i}");
        let t = topic(&node, &ns, "pose", "geometry_msgs", "PoseStamped")?;
        poses.push(
            node.create_subscription::<PoseStamped>(&t, Some(reliable.clone()))
                .map_err(dds)?,
        );
        let t = topic(&node, &ns, "cmd_vel", "geometry_msgs", "Twist")?;
        cmd_vel.push(
            node.create_publisher::<Twist>(&t, Some(reliable.clone()))
                .map_err(dds)?,
        );
        let t = topic(&node, &ns, "planned_path", "nav_msgs", "Path")?;
        paths.push(
            node.create_publisher::<Path>(&t, Some(reliable.clone()))
                .map_err(dds)?,
        );
    }
    let say = |status: &ros2_client::Publisher<StringMsg>,
               v: serde_json::Value,
               log: &mut dyn FnMut(&str)| {
        let text = v.to_string();
        log(&text);
        // A failed publish is reported and the node carries on.
        if let Err(e) = status.publish(StringMsg { data: text }) {
            log(&format!("status publish failed: {e:?}"));
        }
    };
    let clock = Instant::now();
    let period = Duration::from_secs_f64(1.0 / cfg.rate_hz);
    let mut latest: Vec<Option<Vec3>> = vec![None; cfg.drones];
    // The transition being tracked: the plan and when it started (node time).
    let mut active: Option<(aeroswarm_plan::Plan, f64)> = None;
    let mut last_path = f64::NEG_INFINITY;
    say(
        &status,
        serde_json::json!({"event": "ready", "drones": cfg.drones}),
        log,
    );
    loop {
        let now = clock.elapsed().as_secs_f64();
        if cfg.run_for_s.is_some_and(|r| now > r) {
            break;
        }
        for (i, sub) in poses.iter().enumerate() {
            while let Ok(Some((p, _))) = sub.take() {
                latest[i] = Some(Vec3::new(
                    p.pose.position.x,
                    p.pose.position.y,
                    p.pose.position.z,
                ));
            }
        }
        while let Ok(Some((m, _))) = commands.take() {
            let reply = match parse_command(&m.data) {
                Err(e) => serde_json::json!({"event": "rejected", "reason": e, "command": m.data}),
                Ok(cmd) => {
                    if let Some(missing) = latest.iter().position(Option::is_none) {
                        serde_json::json!({"event": "rejected", "reason": format!("no pose from /drone_{missing} yet")})
                    } else {
                        let start: Vec<Vec3> = latest.iter().flatten().copied().collect();
                        match plan_command(&cmd, &start, cfg) {
                            Err(e) => serde_json::json!({"event": "rejected", "reason": e}),
                            Ok((_, cert)) if !cert.certified => serde_json::json!({
                                "event": "rejected", "reason": "the transition is not certified",
                                "min_separation_m": cert.min_separation_m,
                            }),
                            Ok((plan, cert)) => {
                                let msg = serde_json::json!({
                                    "event": "planned", "duration_s": plan.duration_s,
                                    "min_separation_m": cert.min_separation_m, "certified": true,
                                });
                                active = Some((plan, now));
                                last_path = f64::NEG_INFINITY;
                                msg
                            }
                        }
                    }
                }
            };
            say(&status, reply, log);
        }
        if let Some((plan, t0)) = &active {
            let t = now - t0;
            // Paths once a second (late subscribers get them too).
            if now - last_path >= 1.0 {
                last_path = now;
                for (d, publ) in paths.iter().enumerate() {
                    let poses = plan
                        .sample_times(4.0)
                        .into_iter()
                        .map(|s| {
                            let p = plan.sample(d, s).position;
                            PoseStamped {
                                header: stamp(t0 + s),
                                pose: Pose {
                                    position: Point {
                                        x: p.x,
                                        y: p.y,
                                        z: p.z,
                                    },
                                    ..Pose::default()
                                },
                            }
                        })
                        .collect();
                    let _ = publ.publish(Path {
                        header: stamp(now),
                        poses,
                    });
                }
            }
            for (d, publ) in cmd_vel.iter().enumerate() {
                let s = plan.sample(d, t.min(plan.duration_s));
                let here = latest[d].unwrap_or(s.position);
                let v = s.velocity + (s.position - here) * cfg.gain;
                let _ = publ.publish(Twist {
                    linear: Point {
                        x: v.x,
                        y: v.y,
                        z: v.z,
                    },
                    angular: Point::default(),
                });
            }
            if t > plan.duration_s + 5.0 {
                say(&status, serde_json::json!({"event": "arrived"}), log);
                active = None;
            }
        }
        std::thread::sleep(period.saturating_sub(Duration::from_secs_f64(
            (clock.elapsed().as_secs_f64() - now).max(0.0),
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_commands_say_what_is_wrong() {
        let cases = [
            ("{not json", "not JSON at 1:2"),
            ("[1, 2]", "a command is a JSON object"),
            ("{}", "give `pattern_type`"),
            (
                r#"{"pattern_type": "circle", "scale": "big"}"#,
                "`scale` must be a number",
            ),
            (
                r#"{"pattern_type": "circle", "center": [1, 2]}"#,
                "`center` must be [x, y, z]",
            ),
            (
                r#"{"pattern_type": "circle", "transition_s": -1}"#,
                "`transition_s` must be a positive",
            ),
            (r#"{"pattern_type": "no_such_shape"}"#, "no_such_shape"),
        ];
        for (text, want) in cases {
            let e = parse_command(text).unwrap_err();
            assert!(e.contains(want), "{text}: {e}");
        }
    }

    #[test]
    fn the_seeds_command_plans_a_certified_circle_from_where_the_drones_are() {
        let cmd =
            parse_command(r#"{"pattern_type": "circle", "scale": 10.0, "center": [0, 0, 10]}"#)
                .unwrap();
        let start: Vec<Vec3> = (0..8)
            .map(|i| Vec3::new(3.0 * i as f64, 0.0, 5.0))
            .collect();
        let (plan, cert) = plan_command(&cmd, &start, &ControlConfig::default()).unwrap();
        assert!(cert.certified, "{cert:?}");
        for (d, s) in start.iter().enumerate() {
            assert!((plan.sample(d, 0.0).position - s).norm() < 1e-9);
            let end = plan.sample(d, plan.duration_s).position;
            assert!(
                ((end - Vec3::new(0.0, 0.0, 10.0)).norm() - 10.0).abs() < 1e-6,
                "{end:?}"
            );
        }
    }
}
