//! `aeroswarm`: the command line. Glue only — parsing flags, calling the mission layer
//! (`aeroswarm-mission`) and the adapters, printing, and turning errors into exit codes. The
//! adapters are cargo features, all on by default: `viz` (`render`, `view`, the coordination
//! figures), `mavlink` (`fly`) and `ros2` (`ros2`, `launch`).
//!
//! | code | meaning |
//! |------|---------|
//! | 0 | success |
//! | 1 | invalid input: a file that does not check, or a flag beyond its limit |
//! | 2 | usage error (clap) |
//! | 3 | an output could not be written |
//! | 4 | not certified: a plan written for inspection only, or trajectories that `certify`, `fly` and `export` refuse |
//! | 5 | `fly`: not every vehicle flew the show to a confirmed landing (listed), or the start was refused |

mod cmd;
mod coop_cmd;
mod export_cmd;
#[cfg(feature = "mavlink")]
mod fly_cmd;
mod import_cmd;
#[cfg(feature = "ros2")]
mod ros2_cmd;
#[cfg(feature = "ros2")]
mod ros2_coop_cmd;
mod sim_cmd;
#[cfg(feature = "viz")]
mod viz_cmd;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// Exit code for invalid input.
pub const EXIT_INVALID: u8 = 1;
/// Exit code when an output could not be written.
pub const EXIT_IO: u8 = 3;
/// Exit code when a plan was written but could not be certified.
pub const EXIT_UNCERTIFIED: u8 = 4;
/// Exit code when a flight ran but not every vehicle flew the show to its end.
pub const EXIT_INCOMPLETE: u8 = 5;

#[derive(Parser)]
#[command(name = "aeroswarm", version, about = "Design, validate and plan drone-swarm shows.", long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// List the pattern kinds and their parameters.
    Patterns {
        /// Show only this kind.
        kind: Option<String>,
    },
    /// Write the points of one pattern (CSV header `x,y,z`, or JSON).
    Pattern {
        /// Pattern kind (see `aeroswarm patterns`).
        kind: String,
        /// Number of drones.
        #[arg(long, short = 'n')]
        drones: usize,
        /// A parameter, `key=value` (TOML value syntax; bare words are strings). Repeatable.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Output format.
        #[arg(long, value_enum, default_value_t = cmd::Format::Csv)]
        format: cmd::Format,
        /// Output file (default: standard output).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Check a show file; exit 0 if valid, 1 with diagnostics if not.
    Validate {
        /// The show file (TOML, or JSON when it ends in .json).
        show: PathBuf,
    },
    /// Validate a show and plan its transitions into DIR.
    Plan {
        /// The show file.
        show: PathBuf,
        /// Output folder (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Sample rate of trajectories.csv (Hz).
        #[arg(long, default_value_t = 10.0)]
        rate: f64,
        /// Print where the time went (load, assignment, checks, certificate, writing) on stderr.
        #[arg(long)]
        timings: bool,
        /// Write trajectories.csv even when its estimated size passes the limit (MAX_OUTPUT_BYTES).
        #[arg(long)]
        force: bool,
    },
    /// Replan the rest of a show after losing a drone, and certify it.
    Replan {
        /// The plan folder (from `aeroswarm plan`).
        dir: PathBuf,
        /// The drone lost (0-based, as in the plan).
        #[arg(long)]
        lost: usize,
        /// When it is lost (s).
        #[arg(long)]
        at: f64,
        /// Output folder for the new plan.
        #[arg(long)]
        out: PathBuf,
        /// Sample rate of trajectories.csv (Hz).
        #[arg(long, default_value_t = 10.0)]
        rate: f64,
        /// Leave the lost drone's slot empty in every formation (nobody changes slot) instead
        /// of moving the hole where the assignment of the others is cheapest.
        #[arg(long)]
        keep_hole: bool,
        /// Print where the time went (read, gap-fill, certificate, write) on stderr.
        #[arg(long)]
        timings: bool,
        /// Write outputs even when their estimated size passes the limit (MAX_OUTPUT_BYTES).
        #[arg(long)]
        force: bool,
    },
    /// Plan a show and fly it in the simulator: states.csv, metrics.csv, report.json in DIR.
    Sim {
        /// The show file, or a plan folder (from `aeroswarm plan`) to fly as planned: it is
        /// verified first (re-certified, its certificate bound to its trajectories).
        #[arg(required_unless_present = "ground", conflicts_with = "ground")]
        show: Option<PathBuf>,
        /// Output folder (the plan's files are written there too).
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        opts: sim_cmd::SimOpts,
        #[command(flatten)]
        ground: sim_cmd::GroundOpts,
    },
    /// The seed's demo end to end: 20 drones from a random scatter through grid, circle, star,
    /// heart and sphere — planned, certified, flown with the quadrotor model, reported.
    Demo {
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Seed of the random start scatter and of the simulation's random draws (default:
        /// the embedded show's start, seed 7, and draws seeded 0).
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Draw a plan or simulation folder: DIR/swarm.gif (3D animation) and DIR/metrics.png.
    #[cfg(feature = "viz")]
    Render {
        /// The folder (from `aeroswarm plan`, `sim` or `demo`).
        dir: PathBuf,
        #[command(flatten)]
        opts: viz_cmd::RenderOpts,
    },
    /// Write DIR/viewer.html: the show in 3D in any browser, offline, with the separation curve.
    #[cfg(feature = "viz")]
    View {
        /// The folder (from `aeroswarm plan`, `sim` or `demo`).
        dir: PathBuf,
        /// Which positions to show.
        #[arg(long, value_enum, default_value_t = viz_cmd::SourceArg::Auto)]
        source: viz_cmd::SourceArg,
        /// Open the page in the default browser.
        #[arg(long)]
        open: bool,
        /// Where to write the page (default DIR/viewer.html).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Run a coordination scenario (cooperative localization, map merging, task allocation)
    /// and write DIR/report.json and a picture.
    Coop {
        /// Which scenario.
        #[arg(value_enum)]
        kind: coop_cmd::Kind,
        /// The scenario file (TOML; see docs/coordination.md).
        scenario: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
    },
    /// Fly a certified plan with real vehicles over MAVLink (PX4 offboard / ArduPilot guided).
    #[cfg(feature = "mavlink")]
    Fly {
        /// The plan folder.
        dir: PathBuf,
        #[command(flatten)]
        opts: fly_cmd::FlyOpts,
    },
    /// Run a ROS 2 node over DDS (`ROS_DOMAIN_ID` selects the domain).
    #[cfg(feature = "ros2")]
    Ros2 {
        #[command(subcommand)]
        node: ros2_cmd::Ros2Cmd,
    },
    /// Start a swarm of ROS 2 nodes from a launch file (TOML), supervise them, stop them all on
    /// Ctrl-C.
    #[cfg(feature = "ros2")]
    Launch {
        /// The launch file.
        file: PathBuf,
        /// Seconds the nodes get to stop before they are killed.
        #[arg(long, default_value_t = 5.0)]
        grace: f64,
    },
    /// Export a plan for other tools: Crazyswarm2 trajectories, per-drone CSV, KML, GeoJSON.
    Export {
        /// The plan folder.
        dir: PathBuf,
        #[command(flatten)]
        opts: export_cmd::ExportOpts,
    },
    /// Check a Skybrush compiled show (.skyc) with aeroswarm's certificate: exit 0 if
    /// certified, 4 if not.
    Import {
        /// The .skyc file.
        file: PathBuf,
        #[command(flatten)]
        opts: import_cmd::ImportOpts,
    },
    /// Print the limits table: the bound of every size a file or flag can carry.
    Limits,
    /// Re-check a plan from its trajectories.json alone: exit 0 if certified, 4 if not.
    Certify {
        /// A plan folder (or its trajectories.json).
        dir: PathBuf,
        /// Print the whole certificate as JSON.
        #[arg(long)]
        json: bool,
    },
}

fn main() -> ExitCode {
    // The libraries (RustDDS above all) report through `log`: `RUST_LOG=rustdds=info` shows
    // discovery as it happens, the first thing to read when a fleet does not come up. Silent
    // unless asked, so the CLI's own output stays what the docs show.
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("off"))
        .format_timestamp_micros()
        .init();
    // ROS 2 nodes take `--ros-args ...` as any ROS node does (a stock `ros2 launch` appends
    // them); they are taken out before the flags are parsed.
    #[cfg(feature = "ros2")]
    let (cli, ros_args) = match ros2_cmd::take_ros_args(std::env::args_os().collect()) {
        Ok((argv, ros)) => (Cli::parse_from(argv), ros),
        Err(e) => {
            eprintln!("{e:#}");
            return ExitCode::from(cmd::exit_code(&e));
        }
    };
    #[cfg(not(feature = "ros2"))]
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Patterns { kind } => cmd::patterns(kind.as_deref()),
        Command::Pattern {
            kind,
            drones,
            set,
            format,
            out,
        } => cmd::pattern(&kind, drones, &set, format, out.as_deref()),
        Command::Validate { show } => cmd::validate(&show),
        Command::Plan {
            show,
            out,
            rate,
            timings,
            force,
        } => cmd::plan(&show, &out, rate, timings, force),
        Command::Certify { dir, json } => cmd::certify(&dir, json),
        Command::Limits => cmd::limits(),
        Command::Coop {
            kind,
            scenario,
            out,
        } => coop_cmd::coop(kind, &scenario, &out),
        Command::Export { dir, opts } => export_cmd::export(&dir, &opts),
        Command::Import { file, opts } => import_cmd::import(&file, &opts),
        #[cfg(feature = "mavlink")]
        Command::Fly { dir, opts } => fly_cmd::fly(&dir, &opts),
        #[cfg(feature = "ros2")]
        Command::Ros2 { node } => ros2_cmd::ros2(&node, &ros_args),
        #[cfg(feature = "ros2")]
        Command::Launch { file, grace } => ros2_cmd::launch(&file, grace),
        #[cfg(feature = "viz")]
        Command::Render { dir, opts } => viz_cmd::render(&dir, &opts),
        #[cfg(feature = "viz")]
        Command::View {
            dir,
            source,
            open,
            out,
        } => viz_cmd::view(&dir, source, open, out.as_deref()),
        Command::Sim {
            show,
            out,
            opts,
            ground,
        } => match show {
            Some(show) => sim_cmd::sim(&show, &out, &opts),
            None => sim_cmd::ground(&out, &ground, opts.rate, opts.force),
        },
        Command::Demo { out, seed } => sim_cmd::demo(&out, seed),
        Command::Replan {
            dir,
            lost,
            at,
            out,
            rate,
            keep_hole,
            timings,
            force,
        } => cmd::replan(&dir, (lost, at), &out, rate, (keep_hole, timings, force)),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            match e.downcast_ref::<cmd::Failure>() {
                // Diagnostics are already formatted with their positions.
                Some(
                    cmd::Failure::Invalid(msg)
                    | cmd::Failure::Uncertified(msg)
                    | cmd::Failure::Incomplete(msg)
                    | cmd::Failure::Io(msg),
                ) => {
                    eprintln!("{msg}")
                }
                _ => eprintln!("error: {e:#}"),
            }
            ExitCode::from(cmd::exit_code(&e))
        }
    }
}
