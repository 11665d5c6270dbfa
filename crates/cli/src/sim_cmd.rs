//! `aeroswarm sim` and `aeroswarm demo`: plan a show, fly it in the simulator, write the
//! states, metrics and report.

use crate::cmd::{check_rate, invalid, load, plan_loaded};
use aeroswarm_control::mpc::MpcParams;
use aeroswarm_control::pid::PidGains;
use aeroswarm_control::track::TrackGains;
use aeroswarm_mission::Planned;
use aeroswarm_show::FileAssets;
use aeroswarm_sim::{ControllerKind, DynamicsKind, Faults, SimConfig};
use anyhow::Result;
use std::path::{Path, PathBuf};

/// Vehicle model on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Dynamics {
    /// Follows the plan exactly.
    Ideal,
    /// The seed's double integrator (10 m/s, 5 m/s²).
    PointMass,
    /// The 1.5 kg quadrotor with attitude and motor lags, drag and wind.
    Quadrotor,
}

/// Controller on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Control {
    /// Feed-forward tracking of the plan.
    Track,
    /// PID with anti-windup (the seed's gains).
    Pid,
    /// The seed's MPC on a QP solver.
    Mpc,
}

/// Formation strategy on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum StrategyArg {
    /// Every drone flies its certified plan.
    Plan,
    /// Drone 0 flies its plan; the others keep a triangle behind it (seed §3.2).
    LeaderTriangle,
    /// Drone 0 flies its plan; the others keep a line behind it.
    LeaderLine,
    /// Cohesion, separation, alignment and formation keeping over the mesh (seed §3.2).
    Behaviour,
    /// The plan as a rigid frame spinning about its centroid (`--spin` rad/s), distances kept.
    VirtualStructure,
}

/// Settings of a simulation run (the `sim` command's flags).
#[derive(Debug, Clone, clap::Args)]
pub struct SimOpts {
    /// Vehicle model.
    #[arg(long, value_enum, default_value_t = Dynamics::Quadrotor)]
    pub dynamics: Dynamics,
    /// Controller.
    #[arg(long, value_enum, default_value_t = Control::Track)]
    pub controller: Control,
    /// Faults and environment (TOML: failures, GPS noise, wind, links, network, obstacles).
    #[arg(long)]
    pub faults: Option<PathBuf>,
    /// Seed of every random draw.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Simulation step (s).
    #[arg(long, default_value_t = 0.01)]
    pub dt: f64,
    /// Rate of states.csv (Hz).
    #[arg(long, default_value_t = 10.0)]
    pub rate: f64,
    /// Fly without the safety filter (to see what it prevents).
    #[arg(long)]
    pub no_safety: bool,
    /// Formation strategy: the plan, leader-follower behind drone 0's route, behaviours, or the
    /// plan as a spinning virtual structure.
    #[arg(long, value_enum, default_value_t = StrategyArg::Plan)]
    pub strategy: StrategyArg,
    /// Stop at this time (s) instead of 2 s after the show ends.
    #[arg(long)]
    pub until: Option<f64>,
    /// With `--strategy virtual-structure`: the formation frame's spin (rad/s).
    #[arg(long, default_value_t = 0.05)]
    pub spin: f64,
    /// Write outputs even when their estimated size passes the limit (MAX_OUTPUT_BYTES).
    #[arg(long)]
    pub force: bool,
}

fn read_faults(path: &Path, drones: usize) -> Result<Faults> {
    let text = aeroswarm_show::io::read_text(path).map_err(|e| {
        invalid(format!(
            "error: cannot read faults file {}: {e}",
            path.display()
        ))
    })?;
    let f: Faults =
        toml::from_str(&text).map_err(|e| invalid(format!("error: {}: {e}", path.display())))?;
    f.check(drones)
        .map_err(|e| invalid(format!("error: {}: {e}", path.display())))?;
    Ok(f)
}

/// Smallest simulator step (s): 10 kHz, finer than any flight controller's loop.
const MIN_DT_S: f64 = 1e-4;

impl SimOpts {
    /// Checks every flag before anything is planned or written.
    fn check(&self) -> Result<()> {
        check_rate(self.rate)?;
        if !(self.dt.is_finite() && (MIN_DT_S..=0.1).contains(&self.dt)) {
            return Err(invalid(format!(
                "error: --dt must be within [{MIN_DT_S}, 0.1] s, got {}",
                self.dt
            )));
        }
        let max = aeroswarm_types::limits::MAX_DURATION_S;
        if let Some(u) = self.until
            && !(u.is_finite() && u > 0.0 && u <= max)
        {
            return Err(invalid(format!(
                "error: --until must be a time within (0, {max}] s (MAX_DURATION_S), got {u}"
            )));
        }
        if !(self.spin.is_finite() && self.spin.abs() <= 10.0) {
            return Err(invalid(format!(
                "error: --spin must be within ±10 rad/s, got {}",
                self.spin
            )));
        }
        Ok(())
    }

    /// The estimated size of `states.csv` for a flight of `plan`.
    fn states_bytes(&self, plan: &aeroswarm_plan::Plan) -> (&'static str, u64) {
        let until = self.until.unwrap_or(plan.duration_s + 2.0);
        let rows = (until * self.rate.min(1.0 / self.dt)).ceil() as u64 + 1;
        (
            "states.csv",
            rows.saturating_mul(plan.segments.len() as u64)
                .saturating_mul(aeroswarm_mission::flight::STATE_ROW_BYTES),
        )
    }
}

/// `aeroswarm sim SHOW --out DIR ...`: every input (flags, show, faults, output size) is
/// checked before the first file is written.
pub fn sim(show: &Path, out: &Path, o: &SimOpts) -> Result<()> {
    let clock = std::time::Instant::now();
    o.check()?;
    if show.is_dir() {
        return sim_plan_folder(show, out, o);
    }
    let l = load(show)?;
    let faults = match &o.faults {
        Some(f) => Some(read_faults(f, l.show.drones)?),
        None => None,
    };
    let budget = |plan: &aeroswarm_plan::Plan| {
        crate::cmd::output_budget(
            &[
                crate::cmd::trajectories_csv_bytes(plan, o.rate),
                o.states_bytes(plan),
            ],
            o.force,
        )
    };
    let planned = plan_loaded(&l, show, out, o.rate, false, clock, &budget)?;
    fly(planned, out, o, faults)
}

/// `aeroswarm sim PLAN_DIR --out DIR`: the folder's plan flown as it is, once verified.
fn sim_plan_folder(dir: &Path, out: &Path, o: &SimOpts) -> Result<()> {
    let folder = aeroswarm_mission::PlanFolder::new(dir);
    let base = folder.replannable().map_err(crate::cmd::mission)?;
    let faults = match &o.faults {
        Some(f) => Some(read_faults(f, base.plan.segments.len())?),
        None => None,
    };
    crate::cmd::output_budget(&[o.states_bytes(&base.plan)], o.force)?;
    let to = aeroswarm_mission::PlanFolder::new(out);
    folder.copy_plan_to(&to).map_err(crate::cmd::mission)?;
    println!(
        "flying the verified plan of {} ({} drones, {:.1} s)",
        dir.display(),
        base.plan.segments.len(),
        base.plan.duration_s
    );
    let cfg = sim_config(base.envelope, o, faults);
    let report =
        aeroswarm_mission::flight::fly_in_sim(&to, base.plan, cfg).map_err(crate::cmd::mission)?;
    print_report(&report);
    println!(
        "wrote states.csv, metrics.csv and report.json to {}",
        out.display()
    );
    Ok(())
}

/// `aeroswarm demo --out DIR`: the seed's §7 demo, end to end.
pub fn demo(out: &Path, seed: Option<u64>) -> Result<()> {
    let mut text = include_str!("../assets/seed-demo.toml").to_string();
    if let Some(n) = seed {
        // Another random start: the show's own start seed replaced.
        let mut doc: toml::Table =
            toml::from_str(&text).map_err(|e| invalid(format!("error: the embedded demo: {e}")))?;
        if let Some(toml::Value::Table(start)) = doc.get_mut("start") {
            start.insert("seed".into(), toml::Value::Integer(n as i64));
        }
        text = toml::to_string(&doc).map_err(|e| invalid(format!("error: {e}")))?;
    }
    let seed = seed.unwrap_or(0);
    let path = Path::new("seed-demo.toml");
    let l = match aeroswarm_show::load_str(&text, path, &FileAssets::new(".")) {
        Ok(l) => l,
        Err(e) => {
            return Err(invalid(format!(
                "error: the embedded demo does not load: {e:?}"
            )));
        }
    };
    let planned = plan_loaded(
        &l,
        path,
        out,
        10.0,
        false,
        std::time::Instant::now(),
        &|_| Ok(()),
    )?;
    let o = SimOpts {
        dynamics: Dynamics::Quadrotor,
        controller: Control::Track,
        faults: None,
        seed,
        dt: 0.01,
        rate: 10.0,
        no_safety: false,
        strategy: StrategyArg::Plan,
        until: None,
        spin: 0.05,
        force: false,
    };
    fly(planned, out, &o, None)
}

fn fly(planned: Planned, out: &Path, o: &SimOpts, faults: Option<Faults>) -> Result<()> {
    if !planned.certificate.certified {
        return Err(crate::cmd::Failure::Uncertified(format!(
            "error: the plan is not certified ({} violation(s)); it is written to {} for inspection but will not be flown",
            planned.certificate.violation_count,
            out.display()
        ))
        .into());
    }
    o.check()?;
    let cfg = sim_config(planned.envelope.clone(), o, faults);
    let report = aeroswarm_mission::flight::fly_in_sim(
        &aeroswarm_mission::PlanFolder::new(out),
        planned.plan,
        cfg,
    )
    .map_err(crate::cmd::mission)?;
    print_report(&report);
    println!(
        "wrote states.csv, metrics.csv and report.json to {}",
        out.display()
    );
    Ok(())
}

/// The simulator's settings from the flags, within the show's envelope (gap-fill on).
fn sim_config(
    envelope: aeroswarm_plan::Envelope,
    o: &SimOpts,
    faults: Option<Faults>,
) -> SimConfig {
    let spacing = envelope.separation.horizontal_m;
    let mut cfg = SimConfig::new(envelope);
    cfg.dt_s = o.dt;
    cfg.seed = o.seed;
    cfg.dynamics = match o.dynamics {
        Dynamics::Ideal => DynamicsKind::Ideal,
        Dynamics::PointMass => DynamicsKind::point_mass(),
        Dynamics::Quadrotor => DynamicsKind::quadrotor(),
    };
    cfg.controller = match o.controller {
        Control::Track => ControllerKind::Track(TrackGains::default()),
        Control::Pid => ControllerKind::Pid(PidGains::default()),
        Control::Mpc => ControllerKind::Mpc(MpcParams::default()),
    };
    if o.no_safety {
        cfg.safety = None;
    }
    cfg.duration_s = o.until;
    cfg.strategy = match o.strategy {
        StrategyArg::Plan => aeroswarm_sim::Strategy::Plan,
        StrategyArg::VirtualStructure => aeroswarm_sim::Strategy::VirtualStructure {
            yaw_rate_rad_s: o.spin,
        },
        StrategyArg::Behaviour => {
            aeroswarm_sim::Strategy::Behaviour(aeroswarm_control::formation::behaviour::Weights {
                min_distance: 1.3 * spacing,
                ..Default::default()
            })
        }
        StrategyArg::LeaderTriangle | StrategyArg::LeaderLine => {
            aeroswarm_sim::Strategy::LeaderFollower {
                pattern: if o.strategy == StrategyArg::LeaderLine {
                    "line"
                } else {
                    "triangle"
                }
                .into(),
                spacing_m: 2.0 * spacing,
            }
        }
    };
    if let Some(f) = faults {
        cfg.faults = f;
    }
    let per = |hz: f64| ((1.0 / (hz * o.dt)).round() as u64).max(1);
    cfg.states_every = per(o.rate);
    cfg.metrics_every = per(10.0);
    cfg.gapfill = true;
    cfg
}

/// The flight's summary lines.
fn print_report(report: &aeroswarm_sim::Report) {
    println!(
        "simulated {} drones for {:.1} s ({} steps of {} s) in {:.2} s: {:.0} drone-steps/s",
        report.drones,
        report.duration_s,
        report.steps,
        report.dt_s,
        report.wall_s,
        report.drone_steps_per_s
    );
    let err = report.metrics.get("formation_error_mean_m");
    println!(
        "  formation error: mean {:.3} m, worst {:.3} m; closest approach {:.3} m (drones {} and {} at t = {:.2} s, clearance {:.3}), separation {} {}",
        err.map_or(0.0, |s| s.mean),
        report
            .metrics
            .get("formation_error_max_m")
            .map_or(0.0, |s| s.max),
        report.closest.distance_m,
        report.closest.drones[0],
        report.closest.drones[1],
        report.closest.t_s,
        report.closest.clearance,
        if report.types.is_empty() {
            report.separation.to_string()
        } else {
            format!("{} (each pair its types')", report.separation)
        },
        if report.separation_kept {
            "kept"
        } else {
            "VIOLATED"
        }
    );
    // A mixed fleet: each type's closest pair, in the pair's own separation.
    for t in &report.types {
        if t.closest.clearance.is_finite() {
            println!(
                "  {} × {}: closest {:.3} m (drones {} and {} at t = {:.2} s, clearance {:.3} in the pair's separation), worst formation error {:.3} m",
                t.name,
                t.drones,
                t.closest.distance_m,
                t.closest.drones[0],
                t.closest.drones[1],
                t.closest.t_s,
                t.closest.clearance,
                t.error_max_m
            );
        } else {
            println!(
                "  {} × {}: never within two separations, worst formation error {:.3} m",
                t.name, t.drones, t.error_max_m
            );
        }
    }
    for f in &report.failures {
        println!(
            "  drone {} failed ({}) at {:.2} s: {}",
            f.drone, f.mode, f.at_s, f.gapfill
        );
    }
}

/// The second seed's ground formation, offline (`aeroswarm sim --ground`).
#[derive(Debug, Clone, clap::Args)]
pub struct GroundOpts {
    /// Unicycle robots holding a formation about a moving centre (the second seed's
    /// `FormationController`), no show: the same controller as `ros2 control --ground`.
    #[arg(long)]
    pub ground: bool,
    /// Robots (with --ground).
    #[arg(long, default_value_t = 5, requires = "ground")]
    pub robots: usize,
    /// Shape: triangle, line or circle (with --ground).
    #[arg(long, default_value = "triangle", requires = "ground")]
    pub shape: String,
    /// Distance between neighbours (m, with --ground).
    #[arg(long, default_value_t = 2.0, requires = "ground")]
    pub spacing: f64,
    /// Radius of the circle the centre drives (m, with --ground).
    #[arg(long, default_value_t = 15.0, requires = "ground")]
    pub centre_radius: f64,
    /// Speed of the centre (m/s, with --ground).
    #[arg(long, default_value_t = 0.3, requires = "ground")]
    pub centre_speed: f64,
    /// Simulated seconds (with --ground).
    #[arg(long, default_value_t = 90.0, requires = "ground")]
    pub seconds: f64,
}

/// Most robots in a ground run.
pub const MAX_GROUND_ROBOTS: usize = 1_000;

/// `aeroswarm sim --ground --out DIR`: states.csv (10 rows a second per robot), metrics.csv
/// (once a second), report.json, and formation.png with the `viz` feature.
pub fn ground(out: &Path, g: &GroundOpts, rate: f64, force: bool) -> Result<()> {
    use aeroswarm_coop::formation::{GroundRun, Shape, row_starts, run};
    use aeroswarm_types::limits::{MAX_DURATION_S, MAX_SEPARATION_M, MAX_SPEED_MPS};
    let shape: Shape =
        serde_json::from_value(serde_json::Value::String(g.shape.clone())).map_err(|_| {
            invalid(format!(
                "error: --shape must be triangle, line or circle, got `{}`",
                g.shape
            ))
        })?;
    let checks = [
        (
            g.robots >= 1 && g.robots <= MAX_GROUND_ROBOTS,
            format!("--robots within 1–{MAX_GROUND_ROBOTS}"),
        ),
        (
            g.spacing > 0.0 && g.spacing <= MAX_SEPARATION_M,
            format!("--spacing within (0, {MAX_SEPARATION_M}] m"),
        ),
        (
            g.centre_radius >= 0.1 && g.centre_radius <= 100_000.0,
            "--centre-radius within [0.1, 100000] m".into(),
        ),
        (
            g.centre_speed >= 0.0 && g.centre_speed <= MAX_SPEED_MPS,
            format!("--centre-speed within [0, {MAX_SPEED_MPS}] m/s"),
        ),
        (
            g.seconds > 0.0 && g.seconds <= MAX_DURATION_S,
            format!("--seconds within (0, {MAX_DURATION_S}]"),
        ),
    ];
    if let Some((_, why)) = checks.iter().find(|(ok, _)| !ok) {
        return Err(invalid(format!("error: {why}")));
    }
    check_rate(rate)?;
    let rows = (g.seconds * rate).ceil() as u64 * g.robots as u64;
    crate::cmd::output_budget(&[("states.csv", rows.saturating_mul(80))], force)?;
    let every = ((100.0 / rate).round() as usize).max(1);
    let mut states = String::from("t,robot,x,y,z,yaw_rad,v_mps,omega_radps\n");
    let mut metrics = String::from("t,worst_error_m,closest_m,centre_x,centre_y\n");
    let mut closest_all = f64::INFINITY;
    let mut worst_late = 0.0f64;
    let late_from = g.seconds * 2.0 / 3.0;
    let course = GroundRun {
        shape,
        spacing_m: g.spacing,
        radius_m: g.centre_radius,
        speed_mps: g.centre_speed,
        seconds: g.seconds,
    };
    let end = run(&course, &row_starts(g.robots), &mut |s| {
        let pts: Vec<aeroswarm_types::Vec3> = s
            .robots
            .iter()
            .map(|(p, _, _)| aeroswarm_types::Vec3::new(p.x, p.y, 0.0))
            .collect();
        let closest =
            aeroswarm_types::spatial::closest_pair(&pts).map_or(f64::INFINITY, |c| c.distance_m);
        closest_all = closest_all.min(closest);
        if s.t >= late_from {
            worst_late = worst_late.max(s.worst_error_m);
        }
        if s.step % every == 0 {
            for (i, (p, v, om)) in s.robots.iter().enumerate() {
                states.push_str(&format!(
                    "{:.3},{i},{:.4},{:.4},0,{:.4},{:.4},{:.4}\n",
                    s.t, p.x, p.y, p.theta, v, om
                ));
            }
        }
        if s.step % 100 == 0 {
            metrics.push_str(&format!(
                "{:.2},{:.4},{:.4},{:.4},{:.4}\n",
                s.t, s.worst_error_m, closest, s.frame.centre.x, s.frame.centre.y
            ));
        }
    });
    let report = serde_json::json!({
        "robots": g.robots, "shape": shape, "spacing_m": g.spacing,
        "centre": {"radius_m": g.centre_radius, "speed_mps": g.centre_speed},
        "seconds": g.seconds,
        "worst_error_last_third_m": worst_late,
        "closest_m": closest_all,
        "final": end.iter().map(|p| [p.x, p.y, p.theta]).collect::<Vec<_>>(),
    });
    std::fs::create_dir_all(out).map_err(|e| crate::cmd::io_fail(out, e))?;
    for (name, text) in [
        ("states.csv", states),
        ("metrics.csv", metrics),
        ("report.json", serde_json::to_string_pretty(&report)? + "\n"),
    ] {
        let p = out.join(name);
        aeroswarm_show::io::write_atomic(&p, |w| w.write_all(text.as_bytes()))
            .map_err(|e| crate::cmd::io_fail(&p, e))?;
    }
    #[cfg(feature = "viz")]
    {
        let p = out.join("formation.png");
        aeroswarm_viz::coop::ground_png(&out.join("states.csv"), &out.join("metrics.csv"), &p)
            .map_err(|e| invalid(format!("error: {e}")))?;
    }
    println!(
        "{} robots in a {:?} {} m apart about a centre on a {} m circle at {} m/s for {} s: worst error over the last third {:.3} m, closest pair {:.3} m",
        g.robots,
        shape,
        g.spacing,
        g.centre_radius,
        g.centre_speed,
        g.seconds,
        worst_late,
        closest_all
    );
    println!(
        "wrote states.csv, metrics.csv, report.json{} to {}",
        if cfg!(feature = "viz") {
            " and formation.png"
        } else {
            ""
        },
        out.display()
    );
    Ok(())
}
