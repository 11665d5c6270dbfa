//! `aeroswarm render` and `aeroswarm view`: pictures of a plan or simulation folder.

use std::path::Path;

use aeroswarm_viz::{GifOptions, ShowFolder, Source, ViewerOptions, VizError};
use anyhow::Result;

use crate::cmd::{Failure, invalid};

/// Which positions to draw.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum SourceArg {
    /// The flight (`states.csv`) when the folder has one, else the plan.
    Auto,
    /// The plan's polynomials, exact at every frame.
    Plan,
    /// The flight in `states.csv`.
    Flown,
}

/// Flags of `aeroswarm render`.
#[derive(Debug, Clone, clap::Args)]
pub struct RenderOpts {
    /// Frames per second of show time (the GIF plays in real time).
    #[arg(long, default_value_t = 10.0)]
    pub fps: f64,
    /// Frame size, WIDTHxHEIGHT in pixels.
    #[arg(long, default_value = "640x480", value_parser = parse_size)]
    pub size: (u32, u32),
    /// Trail length in frames (0: no trails).
    #[arg(long, default_value_t = 10)]
    pub trail: usize,
    /// First time to draw (s).
    #[arg(long)]
    pub from: Option<f64>,
    /// Last time to draw (s).
    #[arg(long)]
    pub to: Option<f64>,
    /// Camera orbit speed (degrees per second of show time; 0: fixed camera).
    #[arg(long, default_value_t = 0.0)]
    pub orbit: f64,
    /// Also write metrics.svg.
    #[arg(long)]
    pub svg: bool,
    /// Skip the animation (metrics only).
    #[arg(long)]
    pub no_gif: bool,
    /// Which positions to draw.
    #[arg(long, value_enum, default_value_t = SourceArg::Auto)]
    pub source: SourceArg,
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("`{s}` is not WIDTHxHEIGHT (e.g. 640x480)"))?;
    let n = |v: &str| {
        v.trim()
            .parse::<u32>()
            .map_err(|_| format!("`{v}` in `{s}` is not a whole number of pixels"))
    };
    Ok((n(w)?, n(h)?))
}

fn open(dir: &Path) -> Result<ShowFolder> {
    ShowFolder::open(dir).map_err(fail)
}

/// Maps a picture error to the CLI's exit codes: unwritable outputs are 3, the rest invalid
/// input (1).
fn fail(e: VizError) -> anyhow::Error {
    match e {
        VizError::Io { .. } | VizError::Draw(_) => Failure::Io(format!("error: {e}")).into(),
        e => invalid(format!("error: {e}")),
    }
}

fn source(folder: &ShowFolder, s: SourceArg) -> Source {
    match s {
        SourceArg::Auto => Source::default_for(folder),
        SourceArg::Plan => Source::Plan,
        SourceArg::Flown => Source::Flown,
    }
}

fn bar(len: usize, what: &str) -> indicatif::ProgressBar {
    // indicatif draws nothing when stderr is not a terminal.
    let bar = indicatif::ProgressBar::new(len as u64);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{spinner} {elapsed:>4} [{bar:30}] {pos}/{len} {msg}",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(what.to_string());
    bar
}

/// `aeroswarm render DIR`.
pub fn render(dir: &Path, o: &RenderOpts) -> Result<()> {
    let clock = std::time::Instant::now();
    if !(o.orbit.is_finite() && o.orbit.abs() <= 3600.0) {
        return Err(invalid(format!(
            "error: --orbit must be within ±3600 degrees per second, got {}",
            o.orbit
        )));
    }
    if o.trail > 10_000 {
        return Err(invalid(format!(
            "error: --trail must be at most 10000 frames, got {}",
            o.trail
        )));
    }
    let folder = open(dir)?;
    let src = source(&folder, o.source);
    let opts = GifOptions {
        fps: o.fps,
        size: o.size,
        trail: o.trail,
        from: o.from,
        to: o.to,
        orbit_rad_s: o.orbit.to_radians(),
        source: src,
    };
    // Check the animation's options, and the flight it draws, before writing anything: a
    // truncated states.csv is found here, not after metrics.png is written.
    let total = aeroswarm_viz::animation::frame_times(&folder, &opts)
        .map_err(fail)?
        .len();
    if !o.no_gif
        && src == Source::Flown
        && let Some(states) = &folder.states
    {
        let mut r =
            aeroswarm_viz::frames::StatesReader::open(states, folder.drones()).map_err(fail)?;
        while r.next_frame().map_err(fail)?.is_some() {}
    }
    let m = aeroswarm_viz::plots::folder_metrics(&folder).map_err(fail)?;
    let png = dir.join("metrics.png");
    aeroswarm_viz::plots::render_png(&folder, &m, &png).map_err(fail)?;
    let mut wrote = vec!["metrics.png".to_string()];
    if o.svg {
        aeroswarm_viz::plots::render_svg(&folder, &m, &dir.join("metrics.svg")).map_err(fail)?;
        wrote.push("metrics.svg".into());
    }
    if !o.no_gif {
        let pb = bar(total, "frames");
        let report =
            aeroswarm_viz::render_gif(&folder, &opts, &dir.join("swarm.gif"), &|done, _| {
                pb.set_position(done as u64)
            })
            .map_err(fail)?;
        pb.finish_and_clear();
        wrote.push(format!(
            "swarm.gif ({} frames, {}x{}, {} positions)",
            report.frames,
            o.size.0,
            o.size.1,
            match src {
                Source::Plan => "planned",
                Source::Flown => "flown",
            }
        ));
    }
    println!(
        "wrote {} to {} in {:.1} s",
        wrote.join(", "),
        dir.display(),
        clock.elapsed().as_secs_f64()
    );
    Ok(())
}

/// `aeroswarm view DIR`.
pub fn view(
    dir: &Path,
    source_arg: SourceArg,
    open_browser: bool,
    out: Option<&Path>,
) -> Result<()> {
    let folder = open(dir)?;
    let opts = ViewerOptions {
        source: source(&folder, source_arg),
        ..ViewerOptions::default()
    };
    let path = out.map_or_else(|| dir.join("viewer.html"), Path::to_path_buf);
    let report = aeroswarm_viz::write_viewer(&folder, &opts, &path).map_err(fail)?;
    let low = report.lowest.map_or(String::new(), |l| {
        format!(
            "; closest approach {:.3} m (drones {} and {} at t = {:.2} s, clearance {:.3})",
            l.distance_m, l.pair.0, l.pair.1, l.t, l.clearance
        )
    });
    println!(
        "wrote {} ({:.1} MB, {} drones){low}",
        path.display(),
        report.bytes as f64 / 1e6,
        folder.drones()
    );
    if open_browser {
        open_in_browser(&path);
    }
    Ok(())
}

/// Opens `path` in the default browser when there is one (a failure only warns: the file is
/// written either way).
fn open_in_browser(path: &Path) {
    let opener = if cfg!(target_os = "macos") {
        "open"
    } else if cfg!(target_os = "windows") {
        "explorer"
    } else {
        "xdg-open"
    };
    match std::process::Command::new(opener).arg(path).spawn() {
        Ok(_) => {}
        Err(e) => eprintln!(
            "warning: cannot open a browser ({opener}: {e}); open {} by hand",
            path.display()
        ),
    }
}
