//! `aeroswarm fly DIR --mavlink LINK[,LINK...]`: a certified plan flown by real vehicles over
//! MAVLink (offboard streaming, or `--mission` upload).

use std::path::{Path, PathBuf};

use aeroswarm_vehicles::offboard::{
    self, AbortPolicy, Autopilot, Fleet, FlyConfig, Policy, Progress, Replanner,
};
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

/// What to do with a drone that strays, goes silent, disarms or leaves offboard.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum PolicyArg {
    /// Hold where last seen.
    Hold,
    /// Land where it is.
    Land,
    /// Return to launch.
    Rtl,
}

/// What every vehicle does when the operator aborts (Ctrl-C, SIGTERM).
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum AbortArg {
    /// The firmware's hold (PX4 hold, ArduCopter brake), confirmed by the mode.
    Hold,
    /// Land in place, confirmed by disarming.
    Land,
    /// A certified plan back to the ground grid, then land (in place if none certifies).
    Return,
    /// The firmware's return to launch, confirmed by the mode.
    Rtl,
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
    /// A fleet file (JSON: `{"links": [...], "vehicles": [{"link": 0, "system_id": 1}, ...]}`;
    /// in a mixed fleet each vehicle also names its `"type"`)
    /// for several vehicles per link and more than 255 in all.
    #[arg(long)]
    pub fleet: Option<PathBuf>,
    /// Set-point rate (Hz, 2–100).
    #[arg(long, default_value_t = 10.0)]
    pub rate: f64,
    /// Seconds the start set-point streams before the switch to offboard (1.2–60; PX4 wants
    /// more than one).
    #[arg(long, default_value_t = aeroswarm_vehicles::offboard::OFFBOARD_STREAM_S)]
    pub lead_in: f64,
    /// Firmware of the vehicles.
    #[arg(long, value_enum, default_value_t = AutopilotArg::Px4)]
    pub autopilot: AutopilotArg,
    /// What to do with a drone that strays, goes silent, disarms or leaves offboard.
    #[arg(long, value_enum, default_value_t = PolicyArg::Hold)]
    pub policy: PolicyArg,
    /// What every vehicle still flying does on Ctrl-C, SIGTERM, or `abort` typed on stdin.
    #[arg(long, value_enum, default_value_t = AbortArg::Land)]
    pub abort: AbortArg,
    /// Fly only if every vehicle passes preflight and confirms its arming (otherwise the others
    /// fly a certified plan without the ones that did not).
    #[arg(long)]
    pub require_all: bool,
    /// Lowest GPS fix type before arming (3: 3D fix; 0: no GPS needed, e.g. motion capture).
    #[arg(long, default_value_t = 3)]
    pub min_gps_fix: u8,
    /// Fewest GPS satellites before arming.
    #[arg(long, default_value_t = 8)]
    pub min_satellites: u8,
    /// Least battery before arming (%; 0: not checked).
    #[arg(long, default_value_t = 60.0)]
    pub min_battery: f64,
    /// Farthest a vehicle may stand from its start, or its home and estimator origin from
    /// where the show puts them (m).
    #[arg(long, default_value_t = 1.5)]
    pub max_start_offset: f64,
    /// Longest wait for preflight telemetry (s).
    #[arg(long, default_value_t = 5.0)]
    pub preflight_timeout: f64,
    /// Longest a mode change, arming or takeoff may take to be confirmed (s).
    #[arg(long, default_value_t = 10.0)]
    pub arm_timeout: f64,
    /// Longest a landing may take to be confirmed by disarming (s).
    #[arg(long, default_value_t = 90.0)]
    pub land_timeout: f64,
    /// Wait for a COMMAND_ACK before sending a command again (s).
    #[arg(long, default_value_t = 0.5)]
    pub ack_timeout: f64,
    /// Sends of a command in all before it counts as unanswered.
    #[arg(long, default_value_t = 5)]
    pub ack_tries: u8,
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

/// Set on Ctrl-C, SIGTERM or the operator's `abort` (a line on stdin: `abort`, `a` or `q`):
/// the flight then applies its abort policy to every vehicle.
fn abort_flag() -> Result<std::sync::Arc<std::sync::atomic::AtomicBool>> {
    use std::sync::atomic::Ordering;
    let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let f = flag.clone();
    ctrlc::set_handler(move || f.store(true, Ordering::Relaxed))
        .map_err(|e| invalid(format!("error: cannot catch Ctrl-C: {e}")))?;
    let f = flag.clone();
    // A reader that ends with stdin (closed or /dev/null) and never holds the flight up.
    std::thread::spawn(move || {
        for line in std::io::stdin().lines() {
            let Ok(line) = line else { return };
            if matches!(line.trim(), "abort" | "a" | "q") {
                f.store(true, Ordering::Relaxed);
            }
        }
    });
    Ok(flag)
}

/// The certified planning a flight needs, from the mission layer.
struct Planner(aeroswarm_mission::flight::FlightPlanner);

impl Replanner for Planner {
    fn lost(
        &mut self,
        current: &aeroswarm_plan::Plan,
        lost: usize,
        at_s: f64,
        at: aeroswarm_types::Vec3,
        descends: bool,
    ) -> offboard::AfterLoss {
        use aeroswarm_mission::flight::Loss;
        match self.0.lost(current, lost, at_s, at, descends) {
            Loss::GapFill(plan, relabel) => offboard::AfterLoss::GapFill(plan, relabel),
            Loss::Continue => offboard::AfterLoss::Continue,
            Loss::Unsafe => offboard::AfterLoss::Unsafe,
        }
    }
    fn landing_clear(
        &mut self,
        at: aeroswarm_types::Vec3,
        others: &[aeroswarm_types::Vec3],
    ) -> bool {
        self.0.landing_clear(at, others)
    }
    fn excluded(
        &mut self,
        plan: &aeroswarm_plan::Plan,
        excluded: &[usize],
    ) -> Option<(
        aeroswarm_plan::Plan,
        Vec<aeroswarm_mission::flight::Relabel>,
    )> {
        self.0.excluded(plan, excluded)
    }
    fn return_to_ground(
        &mut self,
        current: &aeroswarm_plan::Plan,
        at_s: f64,
    ) -> Option<aeroswarm_plan::Plan> {
        self.0.return_to_ground(current, at_s)
    }
}

/// Checks the flags a user types against their documented ranges.
fn check_opts(o: &FlyOpts) -> Result<()> {
    for (what, v, max) in [
        ("--max-deviation", o.max_deviation, 1000.0),
        ("--silence", o.silence, 3600.0),
        ("--speedup", o.speedup, 100.0),
        ("--max-start-offset", o.max_start_offset, 1000.0),
        ("--preflight-timeout", o.preflight_timeout, 600.0),
        ("--arm-timeout", o.arm_timeout, 600.0),
        ("--land-timeout", o.land_timeout, 3600.0),
        ("--ack-timeout", o.ack_timeout, 60.0),
        ("--lead-in", o.lead_in, 60.0),
    ] {
        if !(v.is_finite() && v > 0.0 && v <= max) {
            return Err(invalid(format!(
                "error: {what} must be within (0, {max}], got {v}"
            )));
        }
    }
    if !(o.min_battery.is_finite() && (0.0..=100.0).contains(&o.min_battery)) {
        return Err(invalid(format!(
            "error: --min-battery must be within [0, 100], got {}",
            o.min_battery
        )));
    }
    if o.min_gps_fix > 8 || o.ack_tries == 0 || o.ack_tries > 20 {
        return Err(invalid(
            "error: --min-gps-fix is 0 to 8 and --ack-tries 1 to 20",
        ));
    }
    Ok(())
}

/// The flight's settings from the flags.
fn config(o: &FlyOpts) -> Result<FlyConfig> {
    Ok(FlyConfig {
        rate_hz: o.rate,
        autopilot: match o.autopilot {
            AutopilotArg::Px4 => Autopilot::Px4,
            AutopilotArg::Ardupilot => Autopilot::ArduPilot,
        },
        policy: match o.policy {
            PolicyArg::Hold => Policy::Hold,
            PolicyArg::Land => Policy::Land,
            PolicyArg::Rtl => Policy::Rtl,
        },
        abort_policy: match o.abort {
            AbortArg::Hold => AbortPolicy::Hold,
            AbortArg::Land => AbortPolicy::Land,
            AbortArg::Return => AbortPolicy::Return,
            AbortArg::Rtl => AbortPolicy::Rtl,
        },
        max_deviation_m: o.max_deviation,
        silence_s: o.silence,
        speedup: o.speedup,
        lead_in_s: o.lead_in,
        origin: o.origin,
        require_all: o.require_all,
        preflight: offboard::preflight::Thresholds {
            min_fix_type: o.min_gps_fix,
            min_satellites: o.min_satellites,
            min_battery_pct: o.min_battery,
            max_offset_m: o.max_start_offset,
        },
        preflight_s: o.preflight_timeout,
        commands: offboard::command::Protocol {
            timeout: std::time::Duration::from_secs_f64(o.ack_timeout),
            tries: o.ack_tries,
        },
        arm_timeout_s: o.arm_timeout,
        land_timeout_s: o.land_timeout,
        abort: Some(abort_flag()?),
        lights: None,
    })
}

/// `aeroswarm fly DIR ...`.
pub fn fly(dir: &Path, o: &FlyOpts) -> Result<()> {
    check_opts(o)?;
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
    fleet
        .check_types(base.envelope.vehicles.as_ref())
        .map_err(|e| invalid(format!("error: {e}")))?;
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
    let mut cfg = config(o)?;
    // The light program when the folder has one (`lights.json`, bound to the plan flown).
    cfg.lights = aeroswarm_mission::PlanFolder::new(dir)
        .read_lights(n)
        .map_err(crate::cmd::mission)?;
    let mut planner = Planner(aeroswarm_mission::flight::FlightPlanner::new(
        base.envelope.clone(),
    ));
    let mut show = status_printer(o);
    let flight = offboard::fly(&base.plan, &fleet, &cfg, &mut planner, &mut show)
        .map_err(|e| invalid(format!("error: {e}")))?;
    report(dir, &base.envelope, n, flight)
}

/// Prints the preflight table and the live status on stderr, as `--status` asks.
fn status_printer(o: &FlyOpts) -> impl FnMut(Progress<'_>) + use<> {
    let terminal = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let table = match o.status {
        StatusArg::Auto => terminal.then_some(true),
        StatusArg::Table => Some(true),
        StatusArg::Lines => Some(false),
        StatusArg::Off => None,
    };
    let rows = o.status_rows;
    // Lines of the table last drawn, to redraw it in place on a terminal.
    let mut drawn = 0usize;
    move |p| match (p, table) {
        (Progress::Preflight(checks), _) => {
            eprint!("{}", offboard::preflight::table(checks, rows));
            drawn = 0;
        }
        (Progress::Status(t, r), Some(true)) => {
            let text = aeroswarm_vehicles::status::table(t, r, rows);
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
        (Progress::Status(t, r), Some(false)) => {
            let flying = r
                .iter()
                .filter(|d| d.state == offboard::DroneState::Flying)
                .count();
            let worst = r.iter().map(|d| d.max_deviation_m).fold(0.0, f64::max);
            eprintln!(
                "t = {t:6.1} s: {flying} flying, {} handled or excluded, worst deviation {worst:.2} m",
                r.len() - flying
            );
        }
        (Progress::Status(..), None) => {}
    }
}

/// Writes `fly.json` (and the plan flown when it changed), prints the summary, and fails with
/// exit 5 unless every vehicle flew the show to a confirmed end.
fn report(
    dir: &Path,
    envelope: &aeroswarm_plan::Envelope,
    n: usize,
    flight: offboard::Flight,
) -> Result<()> {
    for e in &flight.events {
        println!("{e}");
    }
    let folder = aeroswarm_mission::PlanFolder::new(dir);
    let mut log = offboard::FlightLog {
        frame: "NED (MAVLink LOCAL_NED)".into(),
        drones: flight.reports.clone(),
        events: flight.events.clone(),
        preflight: flight.preflight.clone(),
        timing: flight.timing.clone(),
        refused: flight.refused.clone(),
        replanned: None,
    };
    if let Some((plan, ids)) = &flight.replanned {
        // The plan the fleet finished on, for inspection and for the tests.
        folder
            .write_trajectories_as("fly-replanned.json", plan, envelope)
            .map_err(crate::cmd::mission)?;
        log.replanned = Some(offboard::ReplannedLog {
            file: "fly-replanned.json".into(),
            original_ids: ids.clone(),
        });
    }
    folder
        .write_record("fly.json", &log)
        .map_err(crate::cmd::mission)?;
    let tm = &flight.timing;
    println!(
        "timing: preflight {:.1} s, arming {:.1} s (slowest vehicle {:.1} s), takeoff {}, landing {:.1} s",
        tm.preflight_s,
        tm.arming_s,
        tm.slowest_arming_s,
        tm.takeoff_s
            .map_or_else(|| "-".to_string(), |t| format!("{t:.1} s")),
        tm.finish_s
    );
    if let Some(why) = &flight.refused {
        return Err(crate::cmd::Failure::Incomplete(format!(
            "error: the flight was refused: {why}; wrote {}",
            folder.path("fly.json").display()
        ))
        .into());
    }
    let incomplete = flight.incomplete();
    let worst = flight
        .reports
        .iter()
        .map(|r| r.max_deviation_m)
        .fold(0.0, f64::max);
    println!(
        "flew {} of {n} drones to a confirmed end over MAVLink: {} set-points sent, worst deviation {worst:.3} m; wrote {}",
        n - incomplete.len(),
        flight.reports.iter().map(|r| r.setpoints).sum::<usize>(),
        folder.path("fly.json").display()
    );
    if !incomplete.is_empty() {
        // An operator must not read a flight that lost vehicles as a success.
        let list: Vec<String> = incomplete
            .iter()
            .map(|(d, why)| format!("drone {d}: {why}"))
            .collect();
        return Err(crate::cmd::Failure::Incomplete(format!(
            "error: {} of {n} vehicles did not fly the show to a confirmed end: {}",
            incomplete.len(),
            list.join("; ")
        ))
        .into());
    }
    Ok(())
}
