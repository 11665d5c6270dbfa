//! The subcommands. Each returns `anyhow::Result`; [`Failure`] marks errors with their exit code.

use aeroswarm_mission::folder::{Binding, Disagreement, PlanFolder, Rechecked};
use aeroswarm_mission::{MissionError, Planned};
use aeroswarm_patterns::{PatternNode, catalog};
use aeroswarm_show::{FileAssets, ShowError, io::write_atomic};
use anyhow::Result;
use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;

/// A failure with a known exit code.
#[derive(Debug)]
pub enum Failure {
    /// Invalid input; the message is complete (diagnostics with positions).
    Invalid(String),
    /// An output could not be written.
    Io(String),
    /// The plan was written, but is not certified.
    Uncertified(String),
    /// A flight ran, but not every vehicle flew the show to its end.
    Incomplete(String),
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::Invalid(m)
            | Failure::Io(m)
            | Failure::Uncertified(m)
            | Failure::Incomplete(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for Failure {}

/// The exit code for an error (see the table in `main.rs`).
pub fn exit_code(e: &anyhow::Error) -> u8 {
    match e.downcast_ref::<Failure>() {
        Some(Failure::Io(_)) => crate::EXIT_IO,
        Some(Failure::Uncertified(_)) => crate::EXIT_UNCERTIFIED,
        Some(Failure::Incomplete(_)) => crate::EXIT_INCOMPLETE,
        _ => crate::EXIT_INVALID,
    }
}

pub fn invalid(msg: impl Into<String>) -> anyhow::Error {
    Failure::Invalid(msg.into()).into()
}

pub fn io_fail(what: &Path, e: std::io::Error) -> anyhow::Error {
    Failure::Io(format!("error: cannot write `{}`: {e}", what.display())).into()
}

/// A mission step's error with its exit code.
pub fn mission(e: MissionError) -> anyhow::Error {
    match e {
        MissionError::Invalid(m) => Failure::Invalid(format!("error: {m}")),
        e @ MissionError::Write { .. } => Failure::Io(format!("error: {e}")),
        MissionError::Uncertified(m) => Failure::Uncertified(format!("error: {m}")),
    }
    .into()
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

/// `aeroswarm pattern --format json`.
#[derive(serde::Serialize)]
struct PatternJson<'a> {
    kind: &'a str,
    drones: usize,
    min_spacing_m: Option<f64>,
    points: Vec<[f64; 3]>,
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
            let v = PatternJson {
                kind,
                drones,
                min_spacing_m: f.min_spacing_m.is_finite().then_some(f.min_spacing_m),
                points: f.points.iter().map(|p| [p.x, p.y, p.z]).collect(),
            };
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

pub fn plan(show: &Path, out: &Path, rate: f64, timings: bool, force: bool) -> Result<()> {
    let clock = std::time::Instant::now();
    check_rate(rate)?;
    let l = load(show)?;
    let budget =
        |plan: &aeroswarm_plan::Plan| output_budget(&[trajectories_csv_bytes(plan, rate)], force);
    let p = plan_loaded(&l, show, out, rate, timings, clock, &budget)?;
    if !p.certificate.certified {
        return Err(Failure::Uncertified(format!(
            "error: the plan is not certified ({} violation(s)); it was written for inspection, but must not be flown",
            p.certificate.violation_count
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

/// The estimated size of `trajectories.csv` for `plan` sampled at `rate` Hz.
pub fn trajectories_csv_bytes(plan: &aeroswarm_plan::Plan, rate: f64) -> (&'static str, u64) {
    (
        "trajectories.csv",
        aeroswarm_mission::folder::trajectories_csv_bytes(plan, rate),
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

/// Plans a loaded show (through `aeroswarm-mission`) into `out` and prints the summary.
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
    // A progress bar on stderr; indicatif draws nothing when stderr is not a terminal.
    let bar = indicatif::ProgressBar::new(l.show.formations.len() as u64 + 1);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{spinner} {elapsed:>4} [{bar:30}] {pos}/{len} {msg}",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    let p = aeroswarm_mission::plan_show(l, show, rate, &mut |name, done, total| {
        bar.set_length(total as u64 + 1);
        bar.set_position(done as u64);
        bar.set_message(format!("planning {name}"));
    })
    .map_err(mission)?;
    bar.finish_and_clear();
    for w in &p.retimed {
        eprintln!("warning: {w}; `planner.timing = \"strict\"` makes this an error");
    }
    for w in &p.missed_cues {
        eprintln!("warning: {w}; `planner.timing = \"strict\"` makes this an error");
    }
    for w in &p.late_headings {
        eprintln!("warning: {w}; `planner.timing = \"strict\"` makes this an error");
    }
    // Everything is checked before the first file is written.
    budget(&p.plan)?;
    let write_clock = std::time::Instant::now();
    PlanFolder::new(out)
        .write_plan_and_lights(
            &p.plan,
            &p.envelope,
            &p.certificate,
            &p.summary,
            rate,
            p.lights.as_ref(),
        )
        .map_err(mission)?;
    if timings {
        eprintln!(
            "timings: load+patterns {load_s:.2} s, assignment {:.2} s, transition checks {:.2} s, \
             trajectories {:.2} s, certificate {:.2} s, write {:.2} s, total {:.2} s",
            p.stats.assign_s,
            p.stats.check_s,
            p.stats.other_s,
            p.certify_s,
            write_clock.elapsed().as_secs_f64(),
            clock.elapsed().as_secs_f64()
        );
    }
    print_planned(&l.show, &p);
    println!(
        "wrote trajectories.csv, trajectories.json, plan.json{} and certificate.json to {}",
        if p.lights.is_some() {
            ", lights.json"
        } else {
            ""
        },
        out.display()
    );
    Ok(p)
}

/// The plan's summary lines and the certificate's verdict.
fn print_planned(s: &aeroswarm_show::Show, p: &Planned) {
    println!(
        "planned `{}`: {} drones, {} formations, {:.1} s",
        s.name,
        s.drones,
        s.formations.len(),
        p.plan.duration_s
    );
    for ph in &p.plan.phases {
        println!(
            "  {:<24} t={:>7.1} s  transition {:>6.1} s  hold {:>5.1} s  longest flight {:>7.2} m",
            ph.name, ph.start_s, ph.transition_s, ph.hold_s, ph.longest_flight_m
        );
    }
    let violations: usize = p
        .summary
        .phases
        .iter()
        .filter_map(|ph| ph.details.as_ref())
        .map(|d| d.limit_violations.len())
        .sum();
    if violations > 0 {
        println!(
            "  warning: {violations} limit violation(s) with the given durations; see plan.json (use transition = \"auto\")"
        );
    }
    let cert = &p.certificate;
    let sep = p.envelope.separation;
    if cert.certified {
        println!(
            "separation CERTIFIED over continuous time: closest {:.3} m (drones {} and {} at t = {:.2} s), limit {sep}",
            cert.min_separation_m, cert.closest_pair[0], cert.closest_pair[1], cert.closest_time_s,
        );
    } else {
        println!(
            "NOT CERTIFIED: {} violation(s); closest {:.3} m (drones {} and {} at t = {:.2} s), limit {sep}; see certificate.json",
            cert.violation_count,
            cert.min_separation_m,
            cert.closest_pair[0],
            cert.closest_pair[1],
            cert.closest_time_s,
        );
    }
    print_classes(cert);
}

/// A mixed fleet's classes of pairs that keep more than the smallest separation, each with
/// its closest approach.
fn print_classes(cert: &aeroswarm_plan::Certificate) {
    for c in &cert.pair_classes {
        if c.min_clearance.is_finite() {
            println!(
                "  {}: closest {:.3} m (drones {} and {} at t = {:.2} s), keeping {}: clearance {:.3}",
                c.types.join(", "),
                c.min_separation_m,
                c.closest_pair[0],
                c.closest_pair[1],
                c.closest_time_s,
                c.separation,
                c.min_clearance
            );
        } else {
            println!(
                "  {}: never within two separations ({})",
                c.types.join(", "),
                c.separation
            );
        }
    }
}

/// `certify --json`: the certificate with how its limits compare with the folder's files.
#[derive(serde::Serialize)]
struct CertifyJson<'a> {
    #[serde(flatten)]
    certificate: &'a aeroswarm_plan::Certificate,
    limits_agree: bool,
    limit_differences: Vec<DifferenceJson<'a>>,
}

/// One limit that differs, and where.
#[derive(serde::Serialize)]
struct DifferenceJson<'a> {
    source: &'a str,
    field: &'a str,
    checked: &'a str,
    other: &'a str,
}

/// Prints a certificate's verdict; the error when it is not certified or when the limits it
/// was checked against are not the plan's.
fn report(cert: &aeroswarm_plan::Certificate, json: bool, disagree: &[Disagreement]) -> Result<()> {
    let agree = disagree.is_empty();
    if json {
        let v = CertifyJson {
            certificate: cert,
            limits_agree: agree,
            limit_differences: disagree
                .iter()
                .flat_map(|d| {
                    d.differences.iter().map(|x| DifferenceJson {
                        source: &d.source,
                        field: x.field,
                        checked: &x.checked,
                        other: &x.other,
                    })
                })
                .collect(),
        };
        // Sorted keys, as every JSON file this tool writes.
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::to_value(&v)?)?
        );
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
        // A mixed fleet: what was checked, class by class.
        if let Some(v) = &cert.limits.vehicles {
            let names: Vec<String> = v
                .types
                .iter()
                .zip(v.counts())
                .map(|(t, c)| format!("{c} {} ({})", t.name, t.separation))
                .collect();
            println!("  vehicle types: {}", names.join(", "));
        }
        print_classes(cert);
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

/// Reads and parses a JSON input file within the size limit, errors with `file:line:column`
/// (fleet files for `fly`).
#[cfg(feature = "mavlink")]
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    aeroswarm_mission::folder::read_json(path).map_err(mission)
}

/// `aeroswarm certify DIR`: re-checks a plan from its `trajectories.json` alone, then compares
/// the limits it was checked against with the plan's other files.
///
/// When `dir` is a plan folder whose trajectories certify against the plan's limits but whose
/// certificate.json belongs to other trajectories (or is missing), a new one bound to these
/// is written.
pub fn certify(dir: &Path, json: bool) -> Result<()> {
    let r: Rechecked = aeroswarm_mission::folder::recheck(dir).map_err(mission)?;
    notes(&r);
    report(&r.certificate, json, &r.disagreements)?;
    // Only a plan folder gets a certificate: a loose file is checked, nothing is written.
    if dir.is_dir() && r.binding != Binding::Bound {
        let path = r.folder.rebind(&r).map_err(mission)?;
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

/// For commands that fly or export a plan: the folder verified by the mission layer
/// (re-certified, limits compared, certificate bound), else exit 4 with the reason.
pub fn verify_folder(dir: &Path) -> Result<Rechecked> {
    let r = PlanFolder::new(dir).verify().map_err(mission)?;
    notes(&r);
    Ok(r)
}

/// What a re-check could not compare, on stderr.
pub fn notes(r: &Rechecked) {
    for n in &r.notes {
        eprintln!("note: {n}");
    }
}

/// `aeroswarm replan DIR --lost D --at T --out DIR2`.
pub fn replan(
    dir: &Path,
    (lost, at): (usize, f64),
    out: &Path,
    rate: f64,
    (keep_hole, timings, force): (bool, bool, bool),
) -> Result<()> {
    check_rate(rate)?;
    let r = aeroswarm_mission::replan::replan_folder(
        &PlanFolder::new(dir),
        (lost, at),
        rate,
        keep_hole,
    )
    .map_err(mission)?;
    output_budget(&[trajectories_csv_bytes(&r.plan, rate)], force)?;
    let write_clock = std::time::Instant::now();
    PlanFolder::new(out)
        .write_plan_and_lights(
            &r.plan,
            &r.envelope,
            &r.certificate,
            &r.summary,
            rate,
            r.lights.as_ref(),
        )
        .map_err(mission)?;
    if timings {
        let t = r.timings;
        eprintln!(
            "timings: read {:.3} s, gap-fill {:.3} s, certificate {:.3} s, write {:.3} s",
            t.read_s,
            t.gapfill_s,
            t.certify_s,
            write_clock.elapsed().as_secs_f64()
        );
    }
    println!(
        "replanned after losing drone {lost} at t = {at:.2} s: {} drones fly on from t = {:.2} s; show ends at {:.1} s",
        r.original_ids.len(),
        r.from_s,
        r.plan.duration_s
    );
    if r.kept_timing {
        println!(
            "  the show's timing kept: {} drone(s) shift to fill the gap, the rest fly their certified trajectories",
            r.moved
        );
    } else {
        println!("  the rest of the show planned again (its legs do not share one timing)");
    }
    println!("wrote {}", out.display());
    report(&r.certificate, false, &[])
}
