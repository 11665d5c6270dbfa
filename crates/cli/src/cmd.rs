//! The subcommands. Each returns `anyhow::Result`; [`Failure`] marks errors with their exit code.

use aeroswarm_patterns::{PatternNode, catalog};
use aeroswarm_plan::{PhaseInput, PlanInput, PlanLimits};
use aeroswarm_show::model::ObjectiveSpec;
use aeroswarm_show::{Duration, FileAssets, ShowError, io::write_atomic};
use anyhow::Result;
use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

/// A failure with a known exit code.
#[derive(Debug)]
pub enum Failure {
    /// Invalid input; the message is complete (diagnostics with positions).
    Invalid(String),
    /// An output could not be written.
    Io(String),
    /// The plan was written, but is not certified.
    Uncertified(String),
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::Invalid(m) | Failure::Io(m) | Failure::Uncertified(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for Failure {}

/// The exit code for an error (see the table in `main.rs`).
pub fn exit_code(e: &anyhow::Error) -> u8 {
    match e.downcast_ref::<Failure>() {
        Some(Failure::Io(_)) => crate::EXIT_IO,
        Some(Failure::Uncertified(_)) => crate::EXIT_UNCERTIFIED,
        _ => crate::EXIT_INVALID,
    }
}

pub fn invalid(msg: impl Into<String>) -> anyhow::Error {
    Failure::Invalid(msg.into()).into()
}

pub fn io_fail(what: &Path, e: std::io::Error) -> anyhow::Error {
    Failure::Io(format!("error: cannot write `{}`: {e}", what.display())).into()
}

/// Output format of `aeroswarm pattern`.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum Format {
    /// `x,y,z` rows with a header.
    Csv,
    /// `{"kind": ..., "drones": n, "min_spacing_m": s, "points": [[x, y, z], ...]}`.
    Json,
}

pub fn patterns(only: Option<&str>) -> Result<()> {
    let mut out = String::new();
    let kinds: Vec<&catalog::Kind> = match only {
        Some(k) => vec![catalog::kind(k).ok_or_else(|| {
            invalid(format!(
                "error: unknown pattern kind `{k}`; kinds: {}",
                catalog::kind_names().join(", ")
            ))
        })?],
        None => catalog::KINDS.iter().collect(),
    };
    for k in kinds {
        let _ = writeln!(out, "{:<10} {}", k.name, k.doc);
        for p in k.params {
            let _ = writeln!(
                out,
                "    {:<13} {:<18} default {:<14} {}",
                p.name, p.ty, p.default, p.doc
            );
        }
    }
    let _ = writeln!(out, "\nEvery pattern also takes:");
    for p in catalog::NODE_PARAMS {
        let _ = writeln!(
            out,
            "    {:<13} {:<18} default {:<14} {}",
            p.name, p.ty, p.default, p.doc
        );
    }
    let _ = writeln!(
        out,
        "\nLengths are metres, angles radians (or the _deg twins); planar patterns lie in the xy plane (ENU)."
    );
    print!("{out}");
    Ok(())
}

/// Parses `key=value`, the value in TOML syntax or a bare string.
fn parse_set(s: &str) -> Result<(String, toml::Value)> {
    let (k, v) = s
        .split_once('=')
        .ok_or_else(|| invalid(format!("error: `--set {s}`: expected KEY=VALUE")))?;
    let v = v.trim();
    let parsed = match toml::from_str::<toml::Table>(&format!("v = {v}")) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(v.into())),
        Err(_) => toml::Value::String(v.to_string()),
    };
    Ok((k.trim().to_string(), parsed))
}

pub fn pattern(
    kind: &str,
    drones: usize,
    sets: &[String],
    format: Format,
    out: Option<&Path>,
) -> Result<()> {
    let max = aeroswarm_types::limits::MAX_DRONES;
    if drones == 0 || drones > max {
        return Err(invalid(format!(
            "error: -n must be within 1..={max} drones (MAX_DRONES), got {drones}"
        )));
    }
    let mut map = toml::Table::new();
    map.insert("kind".into(), kind.into());
    for s in sets {
        let (k, v) = parse_set(s)?;
        map.insert(k, v);
    }
    let node = PatternNode::from_value(toml::Value::Table(map))
        .map_err(|e| invalid(format!("error: {e}")))?;
    let assets = FileAssets::new(".");
    let f = aeroswarm_patterns::formation(&node, drones, &assets)
        .map_err(|e| invalid(format!("error: {e}")))?;
    let mut text = String::new();
    match format {
        Format::Csv => {
            text.push_str("x,y,z\n");
            for p in &f.points {
                let _ = writeln!(text, "{},{},{}", p.x, p.y, p.z);
            }
        }
        Format::Json => {
            let v = serde_json::json!({
                "kind": kind,
                "drones": drones,
                "min_spacing_m": if f.min_spacing_m.is_finite() { Some(f.min_spacing_m) } else { None },
                "points": f.points.iter().map(|p| [p.x, p.y, p.z]).collect::<Vec<_>>(),
            });
            text = serde_json::to_string_pretty(&v)? + "\n";
        }
    }
    match out {
        Some(path) => {
            write_atomic(path, |w| w.write_all(text.as_bytes())).map_err(|e| io_fail(path, e))?;
            eprintln!(
                "wrote {drones} points of `{kind}` to {} (min spacing {:.3} m)",
                path.display(),
                f.min_spacing_m
            );
        }
        None => {
            std::io::stdout()
                .write_all(text.as_bytes())
                .map_err(|e| io_fail(Path::new("<stdout>"), e))?;
        }
    }
    Ok(())
}

pub fn load(show: &Path) -> Result<aeroswarm_show::Loaded> {
    match aeroswarm_show::load(show) {
        Ok(l) => {
            for w in &l.warnings {
                eprintln!("{w}");
            }
            Ok(l)
        }
        Err(ShowError::Invalid(diags)) => {
            let n = diags
                .iter()
                .filter(|d| d.severity == aeroswarm_show::Severity::Error)
                .count();
            let mut msg: String = diags.iter().map(|d| format!("{d}\n")).collect();
            let _ = write!(
                msg,
                "{} invalid: {n} error{}",
                show.display(),
                if n == 1 { "" } else { "s" }
            );
            Err(invalid(msg))
        }
        Err(e @ ShowError::Io { .. }) => Err(invalid(format!("error: {e}"))),
    }
}

pub fn validate(show: &Path) -> Result<()> {
    let l = load(show)?;
    let s = &l.show;
    println!(
        "{}: valid — {} drones, {} formations, min separation {} m",
        show.display(),
        s.drones,
        s.formations.len(),
        s.limits.min_separation_m
    );
    for f in &s.formations {
        let spares = f.points.len() - f.flying;
        if spares > 0 {
            println!(
                "  {:<24} min spacing {:>8.3} m  ({} flying, {spares} parked)",
                f.name, f.min_spacing_m, f.flying
            );
        } else {
            println!("  {:<24} min spacing {:>8.3} m", f.name, f.min_spacing_m);
        }
    }
    Ok(())
}

/// A plan made from a show, with what the simulator needs to fly and replan it.
pub struct Planned {
    /// The plan.
    pub plan: aeroswarm_plan::Plan,
    /// What it was planned from.
    pub input: PlanInput,
    /// Whether it is certified.
    pub certified: bool,
    /// Violations when it is not.
    pub violations: usize,
}

pub fn plan(show: &Path, out: &Path, rate: f64, timings: bool, force: bool) -> Result<()> {
    let clock = std::time::Instant::now();
    check_rate(rate)?;
    let l = load(show)?;
    let budget =
        |plan: &aeroswarm_plan::Plan| output_budget(&[trajectories_csv_bytes(plan, rate)], force);
    let p = plan_loaded(&l, show, out, rate, timings, clock, &budget)?;
    if !p.certified {
        return Err(Failure::Uncertified(format!(
            "error: the plan is not certified ({} violation(s)); it was written for inspection, but must not be flown",
            p.violations
        ))
        .into());
    }
    Ok(())
}

pub fn check_rate(rate: f64) -> Result<()> {
    let max = aeroswarm_types::limits::MAX_RATE_HZ;
    if !(rate.is_finite() && rate > 0.0 && rate <= max) {
        return Err(invalid(format!(
            "error: --rate must be within (0, {max}] Hz (MAX_RATE_HZ), got {rate}"
        )));
    }
    Ok(())
}

/// Bytes a `trajectories.csv` row takes at most, near enough: `drone,t,x,y,z,vx,vy,vz` with
/// four decimals.
const TRAJECTORY_ROW_BYTES: u64 = 80;

/// The estimated size of `trajectories.csv` for `plan` sampled at `rate` Hz.
pub fn trajectories_csv_bytes(plan: &aeroswarm_plan::Plan, rate: f64) -> (&'static str, u64) {
    let samples = (plan.duration_s * rate).ceil() as u64 + 1;
    (
        "trajectories.csv",
        samples
            .saturating_mul(plan.segments.len() as u64)
            .saturating_mul(TRAJECTORY_ROW_BYTES),
    )
}

/// Refuses, before anything is written, outputs whose estimated total passes
/// [`MAX_OUTPUT_BYTES`](aeroswarm_types::limits::MAX_OUTPUT_BYTES) unless `force`.
pub fn output_budget(outputs: &[(&'static str, u64)], force: bool) -> Result<()> {
    let max = aeroswarm_types::limits::MAX_OUTPUT_BYTES;
    let total: u64 = outputs.iter().map(|o| o.1).fold(0, u64::saturating_add);
    if total > max && !force {
        let parts: Vec<String> = outputs
            .iter()
            .map(|(name, b)| format!("{name} ≈ {:.1} GB", *b as f64 / 1e9))
            .collect();
        return Err(invalid(format!(
            "error: the outputs would take about {:.1} GB ({}), more than the limit of {:.1} GB \
             (MAX_OUTPUT_BYTES); lower --rate, or pass --force to write them anyway",
            total as f64 / 1e9,
            parts.join(", "),
            max as f64 / 1e9
        )));
    }
    Ok(())
}

/// Plans a loaded show into `out` (the four plan files) and prints the summary.
pub fn plan_loaded(
    l: &aeroswarm_show::Loaded,
    show: &Path,
    out: &Path,
    rate: f64,
    timings: bool,
    clock: std::time::Instant,
    budget: &dyn Fn(&aeroswarm_plan::Plan) -> Result<()>,
) -> Result<Planned> {
    let load_s = clock.elapsed().as_secs_f64();
    let s = &l.show;
    // A start layout on the ground (a grid at ground level) takes off and lands.
    let ground_z = show_ground(&l.raw);
    let input = PlanInput {
        start: s.start.clone(),
        phases: s
            .formations
            .iter()
            .map(|f| PhaseInput {
                name: f.name.clone(),
                targets: f.points.clone(),
                transition_s: match f.transition {
                    Duration::Secs(v) => Some(v),
                    Duration::Auto => None,
                },
                hold_s: f.hold_s,
            })
            .collect(),
        limits: PlanLimits {
            max_speed_horizontal_mps: s.limits.max_speed_horizontal_mps,
            max_speed_vertical_mps: s.limits.max_speed_vertical_mps,
            max_accel_mps2: s.limits.max_accel_mps2,
        },
        separation: Some(aeroswarm_plan::Separation {
            horizontal_m: s.limits.min_separation_m,
            vertical_m: s.limits.min_separation_vertical_m,
        }),
        bounds: {
            let g = s.limits.geofence.unwrap_or(aeroswarm_types::Aabb {
                min: aeroswarm_types::Vec3::new(f64::MIN / 4.0, f64::MIN / 4.0, f64::MIN / 4.0),
                max: aeroswarm_types::Vec3::new(f64::MAX / 4.0, f64::MAX / 4.0, f64::MAX / 4.0),
            });
            let mut b = g;
            b.min.z = b.min.z.max(s.limits.altitude_floor_m);
            b.max.z = b.max.z.min(s.limits.altitude_ceiling_m);
            Some(b)
        },
        ground_z_m: ground_z,
        objective: match l.raw.planner.objective {
            ObjectiveSpec::SumSquared => aeroswarm_plan::Objective::SumSquared,
            ObjectiveSpec::SumDistance => aeroswarm_plan::Objective::SumDistance,
            ObjectiveSpec::Bottleneck => aeroswarm_plan::Objective::Bottleneck,
        },
    };
    // A progress bar on stderr; indicatif draws nothing when stderr is not a terminal.
    let bar = indicatif::ProgressBar::new(input.phases.len() as u64 + 1);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{spinner} {elapsed:>4} [{bar:30}] {pos}/{len} {msg}",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    let (p, stats) = aeroswarm_plan::plan_with_progress(&input, &mut |name, done, total| {
        bar.set_length(total as u64 + 1);
        bar.set_position(done as u64);
        bar.set_message(format!("planning {name}"));
    })
    .map_err(|e| invalid(format!("error: {e}")))?;
    bar.set_message("certifying the whole show");
    bar.set_position(bar.length().unwrap_or(1).saturating_sub(1));
    let lim = &s.limits;
    let cert_limits = show_certify_limits(&l.raw);
    let cert_clock = std::time::Instant::now();
    let cert = aeroswarm_plan::certify(&p, &cert_limits);
    let cert_s = cert_clock.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let phases: Vec<serde_json::Value> = p
        .phases
        .iter()
        .map(|ph| {
            let min_spacing = ph.formation.map(|i| s.formations[i].min_spacing_m);
            let parked: Option<Vec<usize>> = ph.formation.map(|i| {
                let flying = s.formations[i].flying;
                (0..ph.slot_of_drone.len())
                    .filter(|&d| ph.slot_of_drone[d] >= flying)
                    .collect()
            });
            // Each drone's colour in this formation (`#rrggbb`), through the assignment; parked
            // drones are off (black). Absent when the show gives no colours.
            let colors: Option<Vec<String>> = ph.formation.and_then(|i| {
                s.formations[i].colors.as_ref().map(|c| {
                    ph.slot_of_drone
                        .iter()
                        .map(|&slot| {
                            let [r, g, b] = c.get(slot).copied().unwrap_or([0, 0, 0]);
                            format!("#{r:02x}{g:02x}{b:02x}")
                        })
                        .collect()
                })
            });
            let mut v = Vec::new();
            if ph.peak_speed_horizontal_mps > lim.max_speed_horizontal_mps * (1.0 + 1e-9) {
                v.push(format!(
                    "horizontal speed {:.2} m/s > {}",
                    ph.peak_speed_horizontal_mps, lim.max_speed_horizontal_mps
                ));
            }
            if ph.peak_speed_vertical_mps > lim.max_speed_vertical_mps * (1.0 + 1e-9) {
                v.push(format!(
                    "vertical speed {:.2} m/s > {}",
                    ph.peak_speed_vertical_mps, lim.max_speed_vertical_mps
                ));
            }
            if ph.peak_accel_mps2 > lim.max_accel_mps2 * (1.0 + 1e-9) {
                v.push(format!(
                    "acceleration {:.2} m/s² > {}",
                    ph.peak_accel_mps2, lim.max_accel_mps2
                ));
            }
            serde_json::json!({
                "name": ph.name,
                "start_s": ph.start_s,
                "transition_s": ph.transition_s,
                "hold_s": ph.hold_s,
                "min_spacing_m": min_spacing,
                "parked_drones": parked,
                "colors": colors,
                "assignment": ph.objective,
                "assignment_optimal": ph.assignment_optimal,
                "cost_sum_sq_m2": ph.cost_sum_sq_m2,
                "longest_flight_m": ph.longest_flight_m,
                "peak_speed_horizontal_mps": ph.peak_speed_horizontal_mps,
                "peak_speed_vertical_mps": ph.peak_speed_vertical_mps,
                "peak_accel_mps2": ph.peak_accel_mps2,
                "limit_violations": v,
                "legs": ph.legs,
                "repair": ph.repair,
                "transition_certified": ph.transition_certified,
                "formation": ph.formation,
            })
        })
        .collect();
    let violations: usize = phases
        .iter()
        .map(|p| p["limit_violations"].as_array().map_or(0, Vec::len))
        .sum();
    let summary = serde_json::json!({
        "format": "aeroswarm-plan",
        "version": 1,
        "show": s.name,
        "source": show.display().to_string(),
        "frame": "ENU (x east, y north, z up), metres, seconds",
        "drones": s.drones,
        "formations": s.formations.len(),
        "duration_s": p.duration_s,
        "rate_hz": rate,
        "samples_per_drone": p.sample_times(rate).len(),
        "planner": "exact assignment + synchronised straight quintics, certified per transition, repaired by expand-capt-contract",
        "certified": cert.certified,
        "limits": lim,
        "repair_bounds": input.bounds,
        "ground_z_m": ground_z,
        "phases": phases,
    });
    // Everything is checked before the first file is written.
    budget(&p)?;
    let write_clock = std::time::Instant::now();
    write_plan_files(out, &p, &cert_limits, &cert, rate, summary)?;
    if timings {
        eprintln!(
            "timings: load+patterns {load_s:.2} s, assignment {:.2} s, transition checks {:.2} s, \
             trajectories {:.2} s, certificate {cert_s:.2} s, write {:.2} s, total {:.2} s",
            stats.assign_s,
            stats.check_s,
            stats.other_s,
            write_clock.elapsed().as_secs_f64(),
            clock.elapsed().as_secs_f64()
        );
    }

    println!(
        "planned `{}`: {} drones, {} formations, {:.1} s",
        s.name,
        s.drones,
        s.formations.len(),
        p.duration_s
    );
    for ph in &p.phases {
        println!(
            "  {:<24} t={:>7.1} s  transition {:>6.1} s  hold {:>5.1} s  longest flight {:>7.2} m",
            ph.name, ph.start_s, ph.transition_s, ph.hold_s, ph.longest_flight_m
        );
    }
    if violations > 0 {
        println!(
            "  warning: {violations} limit violation(s) with the given durations; see plan.json (use transition = \"auto\")"
        );
    }
    if cert.certified {
        println!(
            "separation CERTIFIED over continuous time: closest {:.3} m (drones {} and {} at t = {:.2} s), limit {} m",
            cert.min_separation_m,
            cert.closest_pair[0],
            cert.closest_pair[1],
            cert.closest_time_s,
            lim.min_separation_m
        );
    } else {
        println!(
            "NOT CERTIFIED: {} violation(s); closest {:.3} m (drones {} and {} at t = {:.2} s), limit {} m; see certificate.json",
            cert.violation_count,
            cert.min_separation_m,
            cert.closest_pair[0],
            cert.closest_pair[1],
            cert.closest_time_s,
            lim.min_separation_m
        );
    }
    println!(
        "wrote trajectories.csv, trajectories.json, plan.json and certificate.json to {}",
        out.display()
    );
    Ok(Planned {
        plan: p,
        input,
        certified: cert.certified,
        violations: cert.violation_count,
    })
}

/// Limits that another description of the plan (`plan.json`, the show, `certificate.json`)
/// gives differently from the ones certified against.
pub struct Disagreement {
    /// Where the other description is.
    pub source: String,
    /// What differs.
    pub differences: Vec<aeroswarm_plan::LimitDifference>,
}

/// Prints a certificate's verdict; the error when it is not certified or when the limits it
/// was checked against are not the plan's.
fn report(cert: &aeroswarm_plan::Certificate, json: bool, disagree: &[Disagreement]) -> Result<()> {
    let agree = disagree.is_empty();
    if json {
        let mut v = serde_json::to_value(cert)?;
        v["limits_agree"] = agree.into();
        v["limit_differences"] = disagree
            .iter()
            .flat_map(|d| {
                d.differences.iter().map(|x| {
                    serde_json::json!({
                        "source": d.source, "field": x.field, "checked": x.checked, "other": x.other,
                    })
                })
            })
            .collect();
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else if cert.certified {
        println!(
            "{}: closest {:.3} m (drones {} and {} at t = {:.2} s); peaks {:.2} m/s horizontal, {:.2} m/s vertical, {:.2} m/s²",
            if agree {
                "CERTIFIED"
            } else {
                "CERTIFIED AGAINST OTHER LIMITS"
            },
            cert.min_separation_m,
            cert.closest_pair[0],
            cert.closest_pair[1],
            cert.closest_time_s,
            cert.max_speed_horizontal_mps,
            cert.max_speed_vertical_mps,
            cert.max_accel_mps2
        );
    } else {
        println!(
            "NOT CERTIFIED: {} violation(s); closest {:.3} m (drones {} and {} at t = {:.2} s)",
            cert.violation_count,
            cert.min_separation_m,
            cert.closest_pair[0],
            cert.closest_pair[1],
            cert.closest_time_s
        );
        for v in cert.violations.iter().take(10) {
            println!("  {}", serde_json::to_string(v)?);
        }
    }
    if !json {
        for d in disagree {
            for x in &d.differences {
                println!(
                    "  limits differ: `{}` is {} in trajectories.json but {} in {}",
                    x.field, x.checked, x.other, d.source
                );
            }
        }
    }
    if !cert.certified {
        return Err(Failure::Uncertified(format!(
            "error: not certified ({} violation(s)); do not fly this plan",
            cert.violation_count
        ))
        .into());
    }
    if !agree {
        return Err(Failure::Uncertified(
            "error: certified only against limits that differ from the plan's (listed above); \
             do not fly this plan: re-plan it from its show"
                .into(),
        )
        .into());
    }
    Ok(())
}

/// `aeroswarm limits`: the limits table, as `docs/show-format.md` prints it.
pub fn limits() -> Result<()> {
    println!("| limit | value | bounds |");
    println!("|---|---|---|");
    for l in aeroswarm_types::limits::table() {
        println!("| `{}` | {} | {} |", l.name, l.value, l.what);
    }
    Ok(())
}

/// Reads and parses a JSON input file within the size limit, errors with `file:line:column`.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let text = aeroswarm_show::io::read_text(path)
        .map_err(|e| invalid(format!("error: cannot read `{}`: {e}", path.display())))?;
    parse_json(path, text.as_bytes())
}

/// Parses the JSON `bytes` read from `path`, errors with `file:line:column`.
fn parse_json<T: serde::de::DeserializeOwned>(path: &Path, bytes: &[u8]) -> Result<T> {
    serde_json::from_slice(bytes).map_err(|e| {
        invalid(format!(
            "error: {}:{}:{}: {e}",
            path.display(),
            e.line(),
            e.column()
        ))
    })
}

/// The limits a show is planned and certified against, from the file as written (a loaded
/// show's limits are these, checked): the one place they are built from a show.
pub fn show_certify_limits(raw: &aeroswarm_show::ShowFile) -> aeroswarm_plan::CertifyLimits {
    let lim = &raw.limits;
    aeroswarm_plan::CertifyLimits {
        separation: aeroswarm_plan::Separation {
            horizontal_m: lim.min_separation,
            vertical_m: lim.min_separation_vertical.unwrap_or(lim.min_separation),
        },
        max_speed_horizontal_mps: lim.max_speed_horizontal,
        max_speed_vertical_mps: lim.max_speed_vertical,
        max_accel_mps2: lim.max_acceleration,
        geofence: lim.geofence.as_ref().map(|g| aeroswarm_types::Aabb {
            min: aeroswarm_types::Vec3::from(g.min),
            max: aeroswarm_types::Vec3::from(g.max),
        }),
        altitude_ceiling_m: lim.altitude_ceiling,
        ground_z_m: show_ground(raw),
    }
}

/// Ground level of a show that starts on a grid (it takes off and lands there), else none.
fn show_ground(raw: &aeroswarm_show::ShowFile) -> Option<f64> {
    match &raw.start {
        aeroswarm_show::model::StartSpec::Grid { origin, .. } => Some(origin.map_or(0.0, |o| o[2])),
        _ => None,
    }
}

/// The show's limits as `plan.json` records them.
#[derive(serde::Deserialize)]
struct RecordedLimits {
    min_separation_m: f64,
    min_separation_vertical_m: f64,
    max_speed_horizontal_mps: f64,
    max_speed_vertical_mps: f64,
    max_accel_mps2: f64,
    altitude_ceiling_m: f64,
    geofence: Option<aeroswarm_types::Aabb>,
}

/// Compares the limits certified against with every other description of the plan found
/// beside it: `plan.json` (and the show it names, when that file is still there) and the
/// limits `certificate.json` says it used.
fn disagreements(
    folder: &Path,
    limits: &aeroswarm_plan::CertifyLimits,
) -> Result<Vec<Disagreement>> {
    let mut out = Vec::new();
    let mut add = |source: String, other: &aeroswarm_plan::CertifyLimits| {
        let differences = limits.differences(other);
        if !differences.is_empty() {
            out.push(Disagreement {
                source,
                differences,
            });
        }
    };
    let plan_path = folder.join("plan.json");
    if plan_path.exists() {
        let summary: serde_json::Value = read_json(&plan_path)?;
        let recorded: RecordedLimits = serde_json::from_value(summary["limits"].clone())
            .map_err(|e| invalid(format!("error: {}: `limits`: {e}", plan_path.display())))?;
        add(
            "plan.json".into(),
            &aeroswarm_plan::CertifyLimits {
                separation: aeroswarm_plan::Separation {
                    horizontal_m: recorded.min_separation_m,
                    vertical_m: recorded.min_separation_vertical_m,
                },
                max_speed_horizontal_mps: recorded.max_speed_horizontal_mps,
                max_speed_vertical_mps: recorded.max_speed_vertical_mps,
                max_accel_mps2: recorded.max_accel_mps2,
                geofence: recorded.geofence,
                altitude_ceiling_m: recorded.altitude_ceiling_m,
                ground_z_m: summary["ground_z_m"].as_f64(),
            },
        );
        // The show as written is enough for its limits (its formations need not be built).
        if let Some(show) = summary["source"].as_str().map(Path::new)
            && show.is_file()
            && let Ok(raw) = aeroswarm_show::parse_file(show)
        {
            add(
                format!("the show `{}`", show.display()),
                &show_certify_limits(&raw),
            );
        }
    }
    let cert_path = folder.join("certificate.json");
    if cert_path.exists() {
        let cert: serde_json::Value = read_json(&cert_path)?;
        match serde_json::from_value::<aeroswarm_plan::CertifyLimits>(cert["limits"].clone()) {
            Ok(used) => add("certificate.json".into(), &used),
            Err(e) => {
                return Err(invalid(format!(
                    "error: {}: `limits`: {e} (a certificate must say what it certified against)",
                    cert_path.display()
                )));
            }
        }
    }
    Ok(out)
}

/// Re-checks a plan folder (or a `trajectories.json`) from its trajectories: the certificate
/// and how the limits it used compare with the plan's other files.
fn recheck(dir: &Path) -> Result<Rechecked> {
    let path = if dir.is_dir() {
        dir.join("trajectories.json")
    } else {
        dir.to_path_buf()
    };
    let bytes = aeroswarm_show::io::read_bounded(&path, aeroswarm_types::limits::MAX_FILE_BYTES)
        .map_err(|e| invalid(format!("error: cannot read `{}`: {e}", path.display())))?;
    let sha256 = sha256_hex(&bytes);
    aeroswarm_plan::file::precheck(&bytes)
        .map_err(|e| invalid(format!("error: {}: {e}", path.display())))?;
    let file: aeroswarm_plan::file::TrajectoriesFile = parse_json(&path, &bytes)?;
    let (plan, limits) = file
        .to_plan()
        .map_err(|e| invalid(format!("error: {}: {e}", path.display())))?;
    let cert = aeroswarm_plan::certify(&plan, &limits);
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let disagree = disagreements(folder, &limits)?;
    let cert_path = folder.join("certificate.json");
    let binding = if cert_path.exists() {
        let v: serde_json::Value = read_json(&cert_path)?;
        match v["trajectories_sha256"].as_str() {
            Some(h) if h == sha256 => Binding::Bound,
            Some(h) => Binding::Other(h.to_string()),
            None => Binding::Other("none".into()),
        }
    } else {
        Binding::Missing
    };
    Ok(Rechecked {
        cert,
        disagree,
        sha256,
        binding,
        folder: folder.to_path_buf(),
    })
}

/// What [`recheck`] found.
struct Rechecked {
    cert: aeroswarm_plan::Certificate,
    disagree: Vec<Disagreement>,
    /// SHA-256 of the trajectories.json checked.
    sha256: String,
    /// Whether the folder's certificate.json is the one of these trajectories.
    binding: Binding,
    folder: PathBuf,
}

/// How a folder's certificate.json relates to its trajectories.json.
#[derive(Debug, Clone, PartialEq)]
enum Binding {
    /// It records their SHA-256.
    Bound,
    /// It records another hash (or none): it was made for other trajectories.
    Other(String),
    /// There is none.
    Missing,
}

/// Lower-case hexadecimal SHA-256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// `aeroswarm certify DIR`: re-checks a plan from its `trajectories.json` alone, then compares
/// the limits it was checked against with the plan's other files.
///
/// When `dir` is a plan folder whose trajectories certify against the plan's limits but whose
/// certificate.json belongs to other trajectories (or is missing), a new one bound to these
/// is written.
pub fn certify(dir: &Path, json: bool) -> Result<()> {
    let r = recheck(dir)?;
    report(&r.cert, json, &r.disagree)?;
    // Only a plan folder gets a certificate: a loose file is checked, nothing is written.
    if dir.is_dir() && r.binding != Binding::Bound {
        let path = r.folder.join("certificate.json");
        write_atomic(&path, |w| {
            let mut v = serde_json::to_value(&r.cert)?;
            v["trajectories_sha256"] = r.sha256.clone().into();
            serde_json::to_writer_pretty(&mut *w, &v)?;
            w.write_all(b"\n")
        })
        .map_err(|e| io_fail(&path, e))?;
        if !json {
            println!(
                "wrote {} for these trajectories (sha256 {})",
                path.display(),
                &r.sha256[..16]
            );
        }
    }
    Ok(())
}

/// For commands that fly or export a plan: the folder's trajectories are certified again here
/// (a `certified: true` in `certificate.json` is a claim, not a proof), against limits that
/// agree with `plan.json`; otherwise exit 4 with the reason.
pub fn verify_folder(dir: &Path) -> Result<aeroswarm_plan::Certificate> {
    let Rechecked {
        cert,
        disagree,
        sha256,
        binding,
        ..
    } = recheck(dir)?;
    if !cert.certified {
        return Err(Failure::Uncertified(format!(
            "error: {}: the trajectories are not certified ({} violation(s)); they must not be \
             flown or exported (run `aeroswarm certify {}` for the list)",
            dir.display(),
            cert.violation_count,
            dir.display()
        ))
        .into());
    }
    if let Some(d) = disagree.first() {
        let x = &d.differences[0];
        return Err(Failure::Uncertified(format!(
            "error: {}: trajectories.json was certified with `{}` = {} but {} says {}; run \
             `aeroswarm certify {}`",
            dir.display(),
            x.field,
            x.checked,
            d.source,
            x.other,
            dir.display()
        ))
        .into());
    }
    if binding != Binding::Bound {
        let found = match &binding {
            Binding::Other(h) => format!("one for other trajectories (sha256 {h})"),
            _ => "none".into(),
        };
        return Err(Failure::Uncertified(format!(
            "error: {}: certificate.json is not the certificate of this trajectories.json \
             (sha256 {sha256}; found {found}); run `aeroswarm certify {}`",
            dir.display(),
            dir.display()
        ))
        .into());
    }
    Ok(cert)
}

/// Writes a plan's four files into `out`: `trajectories.csv` (sampled at `rate` Hz),
/// `trajectories.json`, `plan.json` (`summary`) and `certificate.json`, each atomically.
fn write_plan_files(
    out: &Path,
    plan: &aeroswarm_plan::Plan,
    limits: &aeroswarm_plan::CertifyLimits,
    cert: &aeroswarm_plan::Certificate,
    rate: f64,
    summary: serde_json::Value,
) -> Result<()> {
    std::fs::create_dir_all(out).map_err(|e| io_fail(out, e))?;
    // The old certificate goes first and the new one is written last, bound to the bytes of
    // the trajectories.json written before it: no failure in between can leave a certificate
    // beside trajectories it did not certify.
    let cert_path = out.join("certificate.json");
    match std::fs::remove_file(&cert_path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(io_fail(&cert_path, e)),
        _ => {}
    }
    let times = plan.sample_times(rate);
    let csv_path = out.join("trajectories.csv");
    write_atomic(&csv_path, |w| {
        use aeroswarm_types::fixed;
        use rayon::prelude::*;
        w.write_all(b"drone,t,x,y,z,vx,vy,vz\n")?;
        // Rows formatted in parallel, a block of drones at a time, and written in order; a
        // block holds at most about 64 MB of text, so memory stays bounded at any rate.
        let n = plan.segments.len();
        let per_drone = (times.len() as u64 * TRAJECTORY_ROW_BYTES).max(1);
        let block_len = ((64u64 << 20) / per_drone).clamp(1, 1024) as usize;
        for block in (0..n).collect::<Vec<_>>().chunks(block_len) {
            let texts: Vec<Vec<u8>> = block
                .par_iter()
                .map(|&d| {
                    let mut b = Vec::with_capacity(times.len() * 64);
                    for &t in &times {
                        let q = plan.sample(d, t);
                        fixed::push_u64(&mut b, d as u64);
                        for v in [
                            t,
                            q.position.x,
                            q.position.y,
                            q.position.z,
                            q.velocity.x,
                            q.velocity.y,
                            q.velocity.z,
                        ] {
                            b.push(b',');
                            fixed::push(&mut b, v, 4);
                        }
                        b.push(b'\n');
                    }
                    b
                })
                .collect();
            for t in texts {
                w.write_all(&t)?;
            }
        }
        Ok(())
    })
    .map_err(|e| io_fail(&csv_path, e))?;
    let traj_path = out.join("trajectories.json");
    let traj = aeroswarm_plan::file::TrajectoriesFile::from_plan(plan, limits);
    let mut traj_bytes = serde_json::to_vec(&traj).map_err(|e| io_fail(&traj_path, e.into()))?;
    traj_bytes.push(b'\n');
    write_atomic(&traj_path, |w| w.write_all(&traj_bytes)).map_err(|e| io_fail(&traj_path, e))?;
    let traj_sha256 = sha256_hex(&traj_bytes);
    let json_path = out.join("plan.json");
    write_atomic(&json_path, |w| {
        serde_json::to_writer_pretty(&mut *w, &summary)?;
        w.write_all(b"\n")
    })
    .map_err(|e| io_fail(&json_path, e))?;
    write_atomic(&cert_path, |w| {
        let mut v = serde_json::to_value(cert)?;
        v["trajectories_sha256"] = traj_sha256.clone().into();
        v["repairs"] = serde_json::Value::Array(
            plan.phases
                .iter()
                .filter_map(|ph| {
                    ph.repair
                        .as_ref()
                        .map(|r| serde_json::json!({ "formation": ph.name, "repair": r }))
                })
                .collect(),
        );
        serde_json::to_writer_pretty(&mut *w, &v)?;
        w.write_all(b"\n")
    })
    .map_err(|e| io_fail(&cert_path, e))?;
    Ok(())
}

/// A plan folder read back for gap-fill replanning: the plan with its phases, the limits it
/// was certified against, what a replan needs (limits, separation, bounds, ground) with the
/// loss left to fill in, and `plan.json` itself.
pub struct Replannable {
    /// The plan, phases included.
    pub plan: aeroswarm_plan::Plan,
    /// Its certificate limits.
    pub limits: aeroswarm_plan::CertifyLimits,
    /// A replan request for drone 0 at t = 0: set `lost` and `at_s`.
    pub input: aeroswarm_plan::gapfill::ReplanInput,
    /// `plan.json`.
    pub summary: serde_json::Value,
}

/// Reads `dir` for [`replan`] and for gap-fill during `aeroswarm fly`.
pub fn load_replannable(dir: &Path) -> Result<Replannable> {
    let (tp, pp) = (dir.join("trajectories.json"), dir.join("plan.json"));
    let bytes = aeroswarm_show::io::read_bounded(&tp, aeroswarm_types::limits::MAX_FILE_BYTES)
        .map_err(|e| invalid(format!("error: cannot read `{}`: {e}", tp.display())))?;
    let cert: serde_json::Value = read_json(&dir.join("certificate.json"))?;
    if cert["trajectories_sha256"].as_str() != Some(sha256_hex(&bytes).as_str()) {
        return Err(Failure::Uncertified(format!(
            "error: {}: certificate.json is not the certificate of this trajectories.json; \
             run `aeroswarm certify {}`",
            dir.display(),
            dir.display()
        ))
        .into());
    }
    aeroswarm_plan::file::precheck(&bytes)
        .map_err(|e| invalid(format!("error: {}: {e}", tp.display())))?;
    let file: aeroswarm_plan::file::TrajectoriesFile = parse_json(&tp, &bytes)?;
    let summary: serde_json::Value = read_json(&pp)?;
    let (mut plan, mut limits) = file
        .to_plan()
        .map_err(|e| invalid(format!("error: {}: {e}", tp.display())))?;
    let bad = |what: &str| {
        invalid(format!(
            "error: {}: `{what}` is missing or malformed",
            pp.display()
        ))
    };
    let phases = summary["phases"].as_array().ok_or_else(|| bad("phases"))?;
    for ph in phases {
        let num = |k: &str| ph[k].as_f64().ok_or_else(|| bad(&format!("phases[].{k}")));
        plan.phases.push(aeroswarm_plan::Phase {
            name: ph["name"]
                .as_str()
                .ok_or_else(|| bad("phases[].name"))?
                .to_string(),
            start_s: num("start_s")?,
            transition_s: num("transition_s")?,
            hold_s: num("hold_s")?,
            slot_of_drone: Vec::new(),
            objective: aeroswarm_plan::assign::Objective::SumSquared,
            assignment_optimal: true,
            cost_sum_sq_m2: 0.0,
            longest_flight_m: 0.0,
            peak_speed_horizontal_mps: 0.0,
            peak_speed_vertical_mps: 0.0,
            peak_accel_mps2: 0.0,
            legs: 1,
            repair: None,
            transition_certified: None,
            formation: ph["formation"].as_u64().map(|f| f as usize),
        });
    }
    let bounds: Option<aeroswarm_types::Aabb> =
        serde_json::from_value(summary["repair_bounds"].clone()).unwrap_or(None);
    let ground: Option<f64> = summary["ground_z_m"].as_f64();
    limits.ground_z_m = ground;
    let input = aeroswarm_plan::gapfill::ReplanInput {
        lost: 0,
        at_s: 0.0,
        limits: PlanLimits {
            max_speed_horizontal_mps: limits.max_speed_horizontal_mps,
            max_speed_vertical_mps: limits.max_speed_vertical_mps,
            max_accel_mps2: limits.max_accel_mps2,
        },
        separation: limits.separation,
        bounds,
        ground_z_m: ground,
    };
    Ok(Replannable {
        plan,
        limits,
        input,
        summary,
    })
}

/// `aeroswarm replan DIR --lost D --at T --out DIR2`.
pub fn replan(dir: &Path, lost: usize, at: f64, out: &Path, rate: f64) -> Result<()> {
    if !(rate.is_finite() && rate > 0.0 && rate <= 1000.0) {
        return Err(invalid(format!(
            "error: --rate must be within (0, 1000] Hz, got {rate}"
        )));
    }
    let Replannable {
        plan,
        limits,
        mut input,
        summary,
    } = load_replannable(dir)?;
    input.lost = lost;
    input.at_s = at;
    let r = aeroswarm_plan::gapfill::replan(&plan, &input)
        .map_err(|e| invalid(format!("error: {e}")))?;
    let mut new_summary = summary.clone();
    new_summary["drones"] = serde_json::json!(r.original_ids.len());
    new_summary["original_ids"] = serde_json::json!(r.original_ids);
    new_summary["lost"] =
        serde_json::json!({ "drone": lost, "at_s": at, "replanned_from_s": r.from_s });
    new_summary["duration_s"] = serde_json::json!(r.plan.duration_s);
    new_summary["phases"] = serde_json::Value::Array(
        r.plan
            .phases
            .iter()
            .map(|ph| {
                serde_json::json!({
                    "name": ph.name, "start_s": ph.start_s, "transition_s": ph.transition_s, "hold_s": ph.hold_s,
                    "legs": ph.legs, "repair": ph.repair, "transition_certified": ph.transition_certified,
                    "formation": ph.formation,
                })
            })
            .collect(),
    );
    let cert = aeroswarm_plan::certify(&r.plan, &limits);
    write_plan_files(out, &r.plan, &limits, &cert, rate, new_summary)?;
    println!(
        "replanned after losing drone {lost} at t = {at:.2} s: {} drones fly on from t = {:.2} s; show ends at {:.1} s",
        r.original_ids.len(),
        r.from_s,
        r.plan.duration_s
    );
    println!("wrote {}", out.display());
    report(&cert, false, &[])
}
