//! `aeroswarm fly DIR --mavlink LINK[,LINK...]`: a certified plan flown by real vehicles over
//! MAVLink (offboard streaming, or `--mission` upload).

use std::path::{Path, PathBuf};

use aeroswarm_vehicles::offboard::{self, Autopilot, Fleet, FlyConfig, Policy};
use anyhow::Result;

use crate::cmd::invalid;

/// Firmware.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum AutopilotArg {
    /// PX4 (offboard mode).
    Px4,
    /// ArduPilot Copter (guided mode).
    Ardupilot,
}

/// What to do with a drone that strays or goes silent.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum PolicyArg {
    /// Hold where last seen.
    Hold,
    /// Land where it is.
    Land,
}

/// How `aeroswarm fly` shows the fleet while it flies (on stderr).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum StatusArg {
    /// The table, redrawn in place, on a terminal; one summary line a second otherwise.
    Auto,
    /// The per-drone table every second (redrawn in place on a terminal).
    Table,
    /// One summary line a second.
    Lines,
    /// Nothing until the end.
    Off,
}

/// Flags of `aeroswarm fly`.
#[derive(Debug, Clone, clap::Args)]
pub struct FlyOpts {
    /// One MAVLink link per drone, in drone order (`udpout:HOST:PORT`, ...), system id 1 each.
    #[arg(long, value_delimiter = ',', conflicts_with = "fleet")]
    pub mavlink: Vec<String>,
    /// A fleet file (JSON: `{"links": [...], "vehicles": [{"link": 0, "system_id": 1}, ...]}`)
    /// for several vehicles per link and more than 255 in all.
    #[arg(long)]
    pub fleet: Option<PathBuf>,
    /// Set-point rate (Hz, 2–100).
    #[arg(long, default_value_t = 10.0)]
    pub rate: f64,
    /// Firmware of the vehicles.
    #[arg(long, value_enum, default_value_t = AutopilotArg::Px4)]
    pub autopilot: AutopilotArg,
    /// What to do with a drone that strays or goes silent.
    #[arg(long, value_enum, default_value_t = PolicyArg::Hold)]
    pub policy: PolicyArg,
    /// Largest distance from the plan before the policy applies (m).
    #[arg(long, default_value_t = 2.0)]
    pub max_deviation: f64,
    /// Telemetry silence before the policy applies (s).
    #[arg(long, default_value_t = 2.0)]
    pub silence: f64,
    /// Show seconds per wall second (for rehearsals against simulators).
    #[arg(long, default_value_t = 1.0)]
    pub speedup: f64,
    /// Upload the plan as missions instead of streaming (needs --origin).
    #[arg(long)]
    pub mission: bool,
    /// The show's geographic origin, LAT,LON,ALT[,HEADING]: places missions, turns the show
    /// frame by HEADING into NED for streaming, and places GPS-only telemetry
    /// (GLOBAL_POSITION_INT).
    #[arg(long, value_parser = crate::export_cmd::parse_origin)]
    pub origin: Option<aeroswarm_vehicles::geodetic::Origin>,
    /// Live status on stderr.
    #[arg(long, value_enum, default_value_t = StatusArg::Auto)]
    pub status: StatusArg,
    /// Most drones listed in the status table (those needing attention first).
    #[arg(long, default_value_t = 20)]
    pub status_rows: usize,
}

/// Set on Ctrl-C or SIGTERM: the flight then applies its policy to every vehicle.
fn abort_flag() -> Result<std::sync::Arc<std::sync::atomic::AtomicBool>> {
    let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let f = flag.clone();
    ctrlc::set_handler(move || f.store(true, std::sync::atomic::Ordering::Relaxed))
        .map_err(|e| invalid(format!("error: cannot catch Ctrl-C: {e}")))?;
    Ok(flag)
}

/// `aeroswarm fly DIR ...`.
pub fn fly(dir: &Path, o: &FlyOpts) -> Result<()> {
    for (what, v, max) in [
        ("--max-deviation", o.max_deviation, 1000.0),
        ("--silence", o.silence, 3600.0),
        ("--speedup", o.speedup, 100.0),
    ] {
        if !(v.is_finite() && v > 0.0 && v <= max) {
            return Err(invalid(format!(
                "error: {what} must be within (0, {max}], got {v}"
            )));
        }
    }
    // Never flown on the folder's word: the trajectories are certified again here, and the
    // plan flown is the one certified (with its phases from plan.json, for gap-fill).
    let base = aeroswarm_mission::PlanFolder::new(dir)
        .replannable()
        .map_err(crate::cmd::mission)?;
    let n = base.plan.segments.len();
    let fleet = match (&o.fleet, o.mavlink.is_empty()) {
        (Some(f), _) => crate::cmd::read_json::<Fleet>(f)?,
        (None, false) => Fleet::one_per_link(&o.mavlink),
        (None, true) => {
            return Err(invalid(
                "error: give --mavlink LINK[,LINK...] (one per drone) or --fleet FILE",
            ));
        }
    };
    fleet.check(n).map_err(|e| invalid(format!("error: {e}")))?;
    if o.mission {
        let origin = o
            .origin
            .ok_or_else(|| invalid("error: --mission needs --origin LAT,LON,ALT[,HEADING]"))?;
        let sent = offboard::upload_mission(
            &base.plan,
            &fleet,
            &origin,
            std::time::Duration::from_millis(500),
        )
        .map_err(|e| invalid(format!("error: {e}")))?;
        println!(
            "uploaded missions to {n} vehicles ({} items in all)",
            sent.iter().sum::<usize>()
        );
        return Ok(());
    }
    let cfg = FlyConfig {
        rate_hz: o.rate,
        autopilot: match o.autopilot {
            AutopilotArg::Px4 => Autopilot::Px4,
            AutopilotArg::Ardupilot => Autopilot::ArduPilot,
        },
        policy: match o.policy {
            PolicyArg::Hold => Policy::Hold,
            PolicyArg::Land => Policy::Land,
        },
        max_deviation_m: o.max_deviation,
        silence_s: o.silence,
        speedup: o.speedup,
        lead_in_s: 1.0,
        origin: o.origin,
        abort: Some(abort_flag()?),
    };
    // Gap-fill from the plan folder: the planner replans the others around a lost drone and
    // the result is flown only when certified.
    // The last certified gap-fill and, per trajectory of it, the original drone.
    let mut replanned: Option<(aeroswarm_plan::Plan, Vec<usize>)> = None;
    let mut orig_of: Vec<usize> = (0..n).collect();
    let mut replan = |current: &aeroswarm_plan::Plan, lost: usize, at: f64| {
        let input = aeroswarm_plan::gapfill::ReplanInput {
            lost,
            at_s: at,
            envelope: base.envelope.clone(),
        };
        let r = aeroswarm_plan::gapfill::replan(current, &input).ok()?;
        let cert = aeroswarm_plan::certify(&r.plan, &base.envelope);
        if !cert.certified {
            return None;
        }
        orig_of = r.original_ids.iter().map(|&i| orig_of[i]).collect();
        replanned = Some((r.plan.clone(), orig_of.clone()));
        Some((r.plan, r.original_ids))
    };
    // The plan read back with its phases (gap-fill needs them); the same trajectories.
    let flown = &base.plan;
    let terminal = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let table = match o.status {
        StatusArg::Auto => terminal.then_some(true),
        StatusArg::Table => Some(true),
        StatusArg::Lines => Some(false),
        StatusArg::Off => None,
    };
    // Lines of the table last drawn, to redraw it in place on a terminal.
    let mut drawn = 0usize;
    let (reports, events) = offboard::fly(
        flown,
        &fleet,
        &cfg,
        &mut |t, r| match table {
            Some(true) => {
                let text = aeroswarm_vehicles::status::table(t, r, o.status_rows);
                if terminal && drawn > 0 {
                    // Up to the table's first line, clear to the end of the screen.
                    eprint!("\x1b[{drawn}F\x1b[J");
                }
                drawn = text.lines().count();
                eprint!("{text}");
                if !terminal {
                    eprintln!();
                }
            }
            Some(false) => {
                let handled = r
                    .iter()
                    .filter(|d| d.state != offboard::DroneState::Flying)
                    .count();
                let worst = r.iter().map(|d| d.max_deviation_m).fold(0.0, f64::max);
                eprintln!(
                    "t = {t:6.1} s: {} flying, {handled} handled by policy, worst deviation {worst:.2} m",
                    r.len() - handled
                );
            }
            None => {}
        },
        &mut replan,
    )
    .map_err(|e| invalid(format!("error: {e}")))?;
    for e in &events {
        println!("{e}");
    }
    let folder = aeroswarm_mission::PlanFolder::new(dir);
    let mut log = offboard::FlightLog {
        frame: "NED (MAVLink LOCAL_NED)".into(),
        drones: reports.clone(),
        events,
        replanned: None,
    };
    if let Some((plan, ids)) = &replanned {
        // The plan the fleet finished on, for inspection and for the tests.
        folder
            .write_trajectories_as("fly-replanned.json", plan, &base.envelope)
            .map_err(crate::cmd::mission)?;
        log.replanned = Some(offboard::ReplannedLog {
            file: "fly-replanned.json".into(),
            original_ids: ids.clone(),
        });
    }
    folder
        .write_record("fly.json", &log)
        .map_err(crate::cmd::mission)?;
    for r in &reports {
        if let offboard::DroneState::Handled {
            reason,
            at_s,
            policy,
        } = &r.state
        {
            println!(
                "drone {}: {policy:?} at t = {at_s:.1} s ({reason})",
                r.drone
            );
        }
    }
    let worst = reports
        .iter()
        .map(|r| r.max_deviation_m)
        .fold(0.0, f64::max);
    let handled: Vec<String> = reports
        .iter()
        .filter_map(|r| match &r.state {
            offboard::DroneState::Handled { reason, at_s, .. } => {
                Some(format!("drone {} at t = {at_s:.1} s ({reason})", r.drone))
            }
            offboard::DroneState::Flying => None,
        })
        .collect();
    println!(
        "flew {} of {n} drones to the end over MAVLink: {} set-points sent, worst deviation {worst:.3} m; wrote {}",
        n - handled.len(),
        reports.iter().map(|r| r.setpoints).sum::<usize>(),
        folder.path("fly.json").display()
    );
    if !handled.is_empty() {
        // An operator must not read a flight that lost vehicles as a success.
        return Err(crate::cmd::Failure::Incomplete(format!(
            "error: {} of {n} vehicles did not fly the show to its end: {}",
            handled.len(),
            handled.join("; ")
        ))
        .into());
    }
    Ok(())
}
