//! `aeroswarm ros2 coop localize|map|allocate` (coordination on live topics) and `aeroswarm
//! ros2 play localize|map|allocate SCENARIO` (a scenario's sensor streams): parsing and
//! printing only; the nodes are `aeroswarm_ros2::coop`.

use std::path::PathBuf;

use aeroswarm_coop::allocation::Score;
use aeroswarm_coop::localization::model::ProcessNoise;
use aeroswarm_coop::mapping::grid::Pose2;
use aeroswarm_ros2::coop::{self, CoopConfig, Team};
use anyhow::Result;

use crate::cmd::invalid;
use crate::coop_cmd::Kind;

/// `aeroswarm ros2 coop`: flags of one kind are refused by the others.
#[derive(Debug, Clone, clap::Args)]
pub struct CoopArgs {
    /// What to run.
    #[arg(value_enum)]
    pub kind: Kind,
    /// Robots in the team (/robot_0 ... /robot_{N-1}; at most 1000).
    #[arg(long)]
    pub robots: usize,
    /// The robots this node runs, as numbers and ranges (`0-4,7`); default all
    /// (localize, allocate).
    #[arg(long, value_delimiter = ',')]
    pub host: Vec<String>,
    /// Localize: odometry noise as speed (m/s), yaw rate (rad/s) and slip (m/√s), 1σ
    /// [default: 0.05,0.02,0.01].
    #[arg(long, value_delimiter = ',', num_args = 1)]
    pub odometry_noise: Option<Vec<f64>>,
    /// Localize: Mahalanobis gate probability, in (0, 1), or 1 for no gate [default: 0.999].
    #[arg(long)]
    pub gate: Option<f64>,
    /// Localize: how long a step waits for its measurements and the neighbours' estimates (s)
    /// [default: 0.5].
    #[arg(long)]
    pub wait: Option<f64>,
    /// Map: a robot's start pose in the common frame as x,y,theta (m, m, rad), once per robot
    /// in order; only robot 0's (or none) estimates the others' from the maps.
    #[arg(long, allow_negative_numbers = true)]
    pub init_pose: Vec<String>,
    /// Map: side of every map (m) [default: 48].
    #[arg(long)]
    pub map_size: Option<f64>,
    /// Map: cell size (m) [default: 0.1].
    #[arg(long)]
    pub resolution: Option<f64>,
    /// Map: largest offset the pose estimate searches (m) [default: 15].
    #[arg(long)]
    pub search: Option<f64>,
    /// Allocate: most tasks a robot takes [default: 6].
    #[arg(long)]
    pub bundle: Option<usize>,
    /// Allocate: radio range (m) [default: 60].
    #[arg(long)]
    pub range: Option<f64>,
    /// Allocate: time-discounted score, discount per second of travel [default: 0.98].
    #[arg(long)]
    pub lambda: Option<f64>,
    /// Allocate: travel speed for the score (m/s) [default: 2].
    #[arg(long)]
    pub speed: Option<f64>,
    /// Allocate: consensus messages every this long (s) [default: 0.1].
    #[arg(long)]
    pub period: Option<f64>,
    /// Allocate: a robot silent this long is taken as failed (s) [default: 2].
    #[arg(long)]
    pub silence: Option<f64>,
    /// Stop after this many seconds.
    #[arg(long, default_value_t = 3600.0)]
    pub run_for: f64,
    /// Record what the node sends and takes (MCAP).
    #[arg(long)]
    pub record: Option<PathBuf>,
}

/// `aeroswarm ros2 play`.
#[derive(Debug, Clone, clap::Args)]
pub struct PlayArgs {
    /// Which scenario.
    #[arg(value_enum)]
    pub kind: Kind,
    /// The scenario file (TOML, as `aeroswarm coop` reads it).
    pub scenario: PathBuf,
    /// Simulated seconds per wall second (0.001 to 1000).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Wait this long for every stream to have a subscriber before playing (s).
    #[arg(long, default_value_t = 10.0)]
    pub wait: f64,
    /// Allocate: the scenario's new tasks arrive this long after the first (s).
    #[arg(long, default_value_t = 10.0)]
    pub arrive_after: f64,
    /// Stop after this many seconds.
    #[arg(long, default_value_t = 3600.0)]
    pub run_for: f64,
    /// Record what is published (MCAP).
    #[arg(long)]
    pub record: Option<PathBuf>,
}

/// `0-4,7` as robot numbers.
fn robots_list(items: &[String]) -> Result<Vec<usize>> {
    let mut out = Vec::new();
    for it in items {
        let bad = || {
            invalid(format!(
                "error: --host: `{it}` is not a robot number or range (`0-4`)"
            ))
        };
        let (a, b) = match it.split_once('-') {
            Some((a, b)) => (a.trim().parse::<usize>(), b.trim().parse::<usize>()),
            None => (it.trim().parse::<usize>(), it.trim().parse::<usize>()),
        };
        let (a, b) = (a.map_err(|_| bad())?, b.map_err(|_| bad())?);
        if a > b || b >= coop::MAX_ROBOTS {
            return Err(bad());
        }
        out.extend(a..=b);
    }
    Ok(out)
}

fn pose(text: &str) -> Result<Pose2> {
    let v: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| invalid(format!("error: --init-pose `{text}`: give x,y,theta")))?;
    match v[..] {
        [x, y, theta] if v.iter().all(|c| c.is_finite()) => Ok(Pose2 { x, y, theta }),
        _ => Err(invalid(format!(
            "error: --init-pose `{text}`: give x,y,theta"
        ))),
    }
}

/// Refuses the flags of other kinds.
fn only(kind: Kind, a: &CoopArgs) -> Result<()> {
    let given = |set: &[(&str, bool)], k: Kind| -> Result<()> {
        if std::mem::discriminant(&k) != std::mem::discriminant(&kind)
            && let Some((flag, _)) = set.iter().find(|(_, g)| *g)
        {
            return Err(invalid(format!(
                "error: {flag} is a flag of `ros2 coop {}`, not of `ros2 coop {}`",
                format!("{k:?}").to_lowercase(),
                format!("{kind:?}").to_lowercase()
            )));
        }
        Ok(())
    };
    given(
        &[
            ("--odometry-noise", a.odometry_noise.is_some()),
            ("--gate", a.gate.is_some()),
            ("--wait", a.wait.is_some()),
        ],
        Kind::Localize,
    )?;
    given(
        &[
            ("--init-pose", !a.init_pose.is_empty()),
            ("--map-size", a.map_size.is_some()),
            ("--resolution", a.resolution.is_some()),
            ("--search", a.search.is_some()),
        ],
        Kind::Map,
    )?;
    given(
        &[
            ("--bundle", a.bundle.is_some()),
            ("--range", a.range.is_some()),
            ("--lambda", a.lambda.is_some()),
            ("--speed", a.speed.is_some()),
            ("--period", a.period.is_some()),
            ("--silence", a.silence.is_some()),
        ],
        Kind::Allocate,
    )?;
    if matches!(kind, Kind::Map) && !a.host.is_empty() {
        return Err(invalid(
            "error: --host is for localize and allocate: one map node maps every robot",
        ));
    }
    Ok(())
}

/// Runs `aeroswarm ros2 coop`.
pub fn run(
    a: &CoopArgs,
    common: CoopConfig,
    within: &dyn Fn(&str, f64, f64, f64) -> Result<()>,
) -> Result<()> {
    only(a.kind, a)?;
    within(
        "--run-for",
        a.run_for,
        0.0,
        aeroswarm_types::limits::MAX_DURATION_S,
    )?;
    let fail = |e: aeroswarm_ros2::bus::Ros2Error| invalid(format!("error: {e}"));
    let team = Team::new(a.robots, &robots_list(&a.host)?).map_err(fail)?;
    let mut say = |l: &str| crate::ros2_cmd::print_line(l);
    match a.kind {
        Kind::Localize => {
            let n = a
                .odometry_noise
                .clone()
                .unwrap_or_else(|| vec![0.05, 0.02, 0.01]);
            let [speed_mps, yaw_rate_rad_s, slip_m] = n[..] else {
                return Err(invalid("error: --odometry-noise: give speed,yaw_rate,slip"));
            };
            for (what, v) in [
                ("speed", speed_mps),
                ("yaw rate", yaw_rate_rad_s),
                ("slip", slip_m),
            ] {
                within(&format!("--odometry-noise {what}"), v, 0.0, 100.0)?;
            }
            let gate = a.gate.unwrap_or(0.999);
            within("--gate", gate, 0.0, 1.0)?;
            let wait = a.wait.unwrap_or(0.5);
            within("--wait", wait, 0.0, 60.0)?;
            let cfg = coop::localize::LocalizeConfig {
                coop: common,
                team,
                noise: ProcessNoise {
                    speed_mps,
                    yaw_rate_rad_s,
                    slip_m,
                },
                gate: (gate < 1.0).then_some(gate),
                wait_s: wait,
            };
            coop::localize::run(&cfg, &mut say).map_err(fail)?;
        }
        Kind::Map => {
            let cfg = coop::map::MapConfig {
                coop: common,
                robots: a.robots,
                size_m: a.map_size.unwrap_or(48.0),
                resolution_m: a.resolution.unwrap_or(0.1),
                init_poses: a.init_pose.iter().map(|p| pose(p)).collect::<Result<_>>()?,
                search_m: a.search.unwrap_or(15.0),
                publish_period_s: 1.0,
            };
            within("--search", cfg.search_m, 0.0, 1000.0)?;
            coop::map::run(&cfg, &mut say).map_err(fail)?;
        }
        Kind::Allocate => {
            let lambda = a.lambda.unwrap_or(0.98);
            let speed_mps = a.speed.unwrap_or(2.0);
            within("--lambda", lambda, 0.0, 1.0)?;
            within("--speed", speed_mps, 0.0, 1000.0)?;
            let bundle = a.bundle.unwrap_or(6);
            if bundle == 0 || bundle > 100 {
                return Err(invalid(format!(
                    "error: --bundle must be 1 to 100, got {bundle}"
                )));
            }
            let cfg = coop::allocate::AllocateConfig {
                coop: common,
                team,
                score: Score::TimeDiscounted { lambda, speed_mps },
                bundle,
                range_m: a.range.unwrap_or(60.0),
                period_s: a.period.unwrap_or(0.1),
                silence_s: a.silence.unwrap_or(2.0),
            };
            within("--range", cfg.range_m, 0.0, 1e6)?;
            within("--period", cfg.period_s, 0.001, 10.0)?;
            within("--silence", cfg.silence_s, 0.0, 600.0)?;
            let r = coop::allocate::run(&cfg, &mut say).map_err(fail)?;
            let total: f64 = r.won.iter().flat_map(|(_, w)| w).map(|(_, b)| b).sum();
            say(&format!(
                "coop allocate: {} consensus messages sent, {} heard; {} tasks, won here worth {total:.4}; failed robots {:?}",
                r.sent, r.heard, r.tasks, r.failed
            ));
        }
    }
    Ok(())
}

/// Runs `aeroswarm ros2 play`.
pub fn play(
    a: &PlayArgs,
    common: CoopConfig,
    within: &dyn Fn(&str, f64, f64, f64) -> Result<()>,
) -> Result<()> {
    within("--speed", a.speed, 1e-3, 1000.0)?;
    within("--wait", a.wait, 0.0, 3600.0)?;
    within(
        "--arrive-after",
        a.arrive_after,
        0.0,
        aeroswarm_types::limits::MAX_DURATION_S,
    )?;
    within(
        "--run-for",
        a.run_for,
        0.0,
        aeroswarm_types::limits::MAX_DURATION_S,
    )?;
    let cfg = coop::play::PlayConfig {
        coop: common,
        speed: a.speed,
        wait_s: a.wait,
        arrive_after_s: a.arrive_after,
    };
    let fail = |e: aeroswarm_ros2::bus::Ros2Error| {
        invalid(format!("error: {}: {e}", a.scenario.display()))
    };
    let mut say = |l: &str| crate::ros2_cmd::print_line(l);
    let sent = match a.kind {
        Kind::Localize => {
            let s: aeroswarm_coop::localization::scenario::Scenario =
                crate::coop_cmd::read(&a.scenario)?;
            if s.robots > coop::MAX_ROBOTS {
                return Err(invalid(format!(
                    "error: {}: at most {} robots on ROS 2",
                    a.scenario.display(),
                    coop::MAX_ROBOTS
                )));
            }
            coop::play::localize(&cfg, &s, &mut say).map_err(fail)?
        }
        Kind::Map => {
            let s: aeroswarm_coop::scenarios::MapScenario = crate::coop_cmd::read(&a.scenario)?;
            coop::play::map(&cfg, &s, &mut say).map_err(fail)?
        }
        Kind::Allocate => {
            let s: aeroswarm_coop::scenarios::AllocateScenario =
                crate::coop_cmd::read(&a.scenario)?;
            coop::play::allocate(&cfg, &s, &mut say).map_err(fail)?
        }
    };
    say(&format!("play: {sent} messages published"));
    Ok(())
}
