//! Reading a show file and checking it before anything is planned.
//!
//! Two stages, as in ripgrep's flags: serde reads the raw [`ShowFile`] (syntax, types, unknown
//! keys — each error with its line and column), then [`check`] turns it into a [`Show`] whose
//! numbers are known to be usable: every formation has exactly one point per drone, finite,
//! inside the geofence and altitude band, and spaced at least the minimum separation.

use crate::FileAssets;
use crate::diag::{Diagnostic, Severity};
use crate::model::{
    Axis, Duration, EffectKind, FORMAT_VERSION, FormationSpec, LightTransition, ShowFile, StartSpec,
};
use crate::source::{TomlSpans, find_key};
use aeroswarm_patterns::{Transform, formation};
use aeroswarm_types::{Aabb, Vec3, spatial::closest_pair};
use std::path::{Path, PathBuf};

/// Why a show could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ShowError {
    /// The file could not be read.
    #[error("cannot read show file `{}`: {source}", path.display())]
    Io {
        /// The show file.
        path: PathBuf,
        /// What the OS said.
        source: std::io::Error,
    },
    /// The file was read but is not a valid show; every problem found, in file order.
    #[error("{}", .0.iter().map(|d| d.to_string()).collect::<Vec<_>>().join("\n"))]
    Invalid(Vec<Diagnostic>),
}

/// The checked limits of a show, SI units.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Limits {
    /// Smallest centre-to-centre distance (m).
    pub min_separation_m: f64,
    /// Smallest vertical distance directly above another drone (m); ≥ `min_separation_m`
    /// makes the separation a downwash ellipsoid.
    pub min_separation_vertical_m: f64,
    /// Largest horizontal speed (m/s).
    pub max_speed_horizontal_mps: f64,
    /// Largest vertical speed (m/s).
    pub max_speed_vertical_mps: f64,
    /// Largest acceleration (m/s²).
    pub max_accel_mps2: f64,
    /// Lowest formation altitude (m).
    pub altitude_floor_m: f64,
    /// Highest altitude (m).
    pub altitude_ceiling_m: f64,
    /// Box nothing may leave.
    pub geofence: Option<Aabb>,
    /// Obstacles and no-fly volumes.
    pub no_fly: Vec<aeroswarm_types::obstacles::Obstacle>,
    /// Distance every drone's centre keeps from their surfaces (m).
    pub no_fly_clearance_m: f64,
    /// Largest yaw rate of the formations' headings (rad/s).
    pub max_yaw_rate_rad_s: f64,
}

/// One checked formation, points in the world frame (ENU, m).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Formation {
    /// Display name.
    pub name: String,
    /// One target point per drone slot, placed in the world.
    pub points: Vec<Vec3>,
    /// Smallest distance between two points (m).
    pub min_spacing_m: f64,
    /// Time to fly here from the previous formation.
    pub transition: Duration,
    /// Time to hold (s).
    pub hold_s: f64,
    /// RGB colour per point, when the show gives colours (parking slots are off, black).
    pub colors: Option<Vec<[u8; 3]>>,
    /// How the colours change on the way here and the effects of the hold.
    pub light: Light,
    /// When the drones arrive, from the show's cue (s), snapped to the beat grid.
    pub arrive_at_s: Option<f64>,
    /// How many drones fly the pattern: `points[..flying]` are the pattern, the rest parking
    /// slots for the spare drones.
    pub flying: usize,
    /// Where the drones face here; `None` keeps the heading they have.
    pub heading: Option<Heading>,
    /// How the formation moves during its hold; `None` for a still hold.
    pub motion: Option<aeroswarm_plan::Motion>,
    /// In a mixed fleet, which types may take which points.
    pub vehicles: Option<aeroswarm_plan::fleet::SlotGroups>,
}

/// A formation's checked heading.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum Heading {
    /// Every drone at this yaw (rad, ENU: 0 east, counter-clockwise).
    Fixed(f64),
    /// Towards the centre of the pattern (the mean of the flying points), horizontally.
    Centre(Vec3),
    /// Away from that centre.
    Outward(Vec3),
    /// The direction each drone flies to the formation.
    Travel,
}

/// A formation's checked light program.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct Light {
    /// How the colours change during the transition.
    pub transition: LightTransition,
    /// Effects of the hold, in time order, none overlapping.
    pub effects: Vec<Effect>,
}

/// One checked effect.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Effect {
    /// What it does.
    pub kind: EffectKind,
    /// Start after the drones arrive (s).
    pub start_s: f64,
    /// Length (s), ending within the hold.
    pub duration_s: f64,
    /// Its colour.
    pub color: [u8; 3],
    /// Blink or pulse period (s).
    pub period_s: f64,
    /// Sweep axis.
    pub axis: Axis,
    /// Sweep band width (m).
    pub width_m: f64,
}

/// A checked show, ready for the planner.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Show {
    /// Title.
    pub name: String,
    /// Fleet size.
    pub drones: usize,
    /// Start position of every drone (m, ENU).
    pub start: Vec<Vec3>,
    /// Limits.
    pub limits: Limits,
    /// The formations in order.
    pub formations: Vec<Formation>,
    /// A mixed fleet's vehicle types and each drone's type; `None` for one type.
    pub vehicles: Option<aeroswarm_plan::fleet::Vehicles>,
}

/// A loaded show with the warnings its checks raised.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// The show.
    pub show: Show,
    /// Things worth a look that do not stop the show.
    pub warnings: Vec<Diagnostic>,
    /// The file as written.
    pub raw: ShowFile,
}

/// Reads and checks the show file at `path` (TOML, or JSON when it ends in `.json`).
pub fn load(path: &Path) -> Result<Loaded, ShowError> {
    let text = crate::io::read_text(path).map_err(|source| ShowError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    load_str(&text, path, &FileAssets::new(base))
}

/// Whether `path` names a JSON show.
fn is_json(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
}

/// Parses and checks a show from its text; `path` names it in messages and picks the format.
pub fn load_str(text: &str, path: &Path, assets: &FileAssets) -> Result<Loaded, ShowError> {
    let raw = parse(text, path)?;
    let ctx = Ctx {
        text,
        path,
        spans: (!is_json(path)).then(|| TomlSpans::new(text)),
        diags: Vec::new(),
    };
    check(raw, ctx, assets)
}

/// A venue's no-fly volumes on their own, as `aeroswarm import --no-fly FILE` reads them: the
/// keys of a show's `[limits]` that name them (`no_fly_clearance`, `[[no_fly]]`), TOML or JSON.
#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct VolumesFile {
    #[serde(default)]
    no_fly_clearance: Option<f64>,
    #[serde(default)]
    no_fly: Vec<aeroswarm_types::obstacles::Obstacle>,
}

/// The checked volumes of a [`load_volumes`] file.
#[derive(Debug, Clone, PartialEq)]
pub struct Volumes {
    /// The clearance the file gives (m), if any.
    pub clearance_m: Option<f64>,
    /// The volumes, each checked.
    pub volumes: Vec<aeroswarm_types::obstacles::Obstacle>,
}

/// Reads and checks a no-fly volumes file: the clearance within (0, `MAX_SEPARATION_M`], at
/// most `MAX_NO_FLY` volumes, each well formed; errors at the file's line and column.
pub fn load_volumes(path: &Path) -> Result<Volumes, ShowError> {
    use aeroswarm_types::limits::{MAX_NO_FLY, MAX_SEPARATION_M};
    let text = crate::io::read_text(path).map_err(|source| ShowError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let raw: VolumesFile = parse(&text, path)?;
    let mut cx = Ctx {
        text: &text,
        path,
        spans: (!is_json(path)).then(|| TomlSpans::new(&text)),
        diags: Vec::new(),
    };
    if let Some(c) = raw.no_fly_clearance
        && !(c.is_finite() && c > 0.0 && c <= MAX_SEPARATION_M)
    {
        cx.error(
            "no_fly_clearance",
            format!("must be within (0, {MAX_SEPARATION_M}] m, got {c}"),
        );
    }
    if raw.no_fly.is_empty() {
        cx.error("no_fly", "the file names no volume (`[[no_fly]]`)");
    } else if raw.no_fly.len() > MAX_NO_FLY {
        cx.error(
            "no_fly",
            format!(
                "{} volumes, more than {MAX_NO_FLY} (MAX_NO_FLY)",
                raw.no_fly.len()
            ),
        );
    } else {
        for (k, v) in raw.no_fly.iter().enumerate() {
            if let Err(e) = v.check() {
                cx.error(&format!("no_fly[{k}]"), e);
            }
        }
    }
    if !cx.diags.is_empty() {
        return Err(ShowError::Invalid(cx.diags));
    }
    Ok(Volumes {
        clearance_m: raw.no_fly_clearance,
        volumes: raw.no_fly,
    })
}

/// Reads and parses the show file at `path` without checking or building it: syntax, types
/// and unknown keys only (for tools that need the file as written, such as its limits).
pub fn parse_file(path: &Path) -> Result<ShowFile, ShowError> {
    let text = crate::io::read_text(path).map_err(|source| ShowError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse(&text, path)
}

fn parse<T: serde::de::DeserializeOwned>(text: &str, path: &Path) -> Result<T, ShowError> {
    if is_json(path) {
        return serde_json::from_str(text).map_err(|e| {
            let offset = line_col_to_offset(text, e.line(), e.column());
            ShowError::Invalid(vec![
                Diagnostic::error(path, strip_position(&e.to_string())).at_offset(text, offset),
            ])
        });
    }
    toml::from_str(text).map_err(|e| {
        let msg = e.message().trim().to_string();
        let mut offset = e.span().map_or(0, |s| s.start);
        if let Some(span) = e.span() {
            // serde's messages name the key or value at fault; point at it, not at its table.
            if let Some(name) = backticked(&msg) {
                if msg.starts_with("unknown field") {
                    offset = find_key(text, span.clone(), name).unwrap_or(offset);
                } else if msg.starts_with("unknown variant") {
                    offset = text[span.clone()]
                        .find(&format!("\"{name}\""))
                        .map_or(offset, |i| span.start + i);
                }
            }
        }
        ShowError::Invalid(vec![Diagnostic::error(path, msg).at_offset(text, offset)])
    })
}

fn backticked(msg: &str) -> Option<&str> {
    let a = msg.find('`')?;
    let b = msg[a + 1..].find('`')?;
    Some(&msg[a + 1..a + 1 + b])
}

fn strip_position(msg: &str) -> String {
    match msg.rfind(" at line ") {
        Some(i) => msg[..i].to_string(),
        None => msg.to_string(),
    }
}

fn line_col_to_offset(text: &str, line: usize, col: usize) -> usize {
    let mut off = 0;
    for (i, l) in text.split_inclusive('\n').enumerate() {
        if i + 1 == line {
            return off
                + l.char_indices()
                    .nth(col.saturating_sub(1))
                    .map_or(l.len(), |(b, _)| b);
        }
        off += l.len();
    }
    text.len()
}

pub(crate) struct Ctx<'a> {
    text: &'a str,
    path: &'a Path,
    spans: Option<TomlSpans>,
    diags: Vec<Diagnostic>,
}

impl Ctx<'_> {
    fn diag(
        &self,
        severity: Severity,
        key: &str,
        message: String,
        help: Option<String>,
    ) -> Diagnostic {
        let mut d = Diagnostic::error(self.path, message);
        d.severity = severity;
        d.key = Some(key.to_string());
        d.help = help;
        if let Some(off) = self.spans.as_ref().and_then(|s| s.offset(key)) {
            d = d.at_offset(self.text, off);
        }
        d
    }
    /// How many errors have been reported so far.
    pub(crate) fn error_count(&self) -> usize {
        self.diags
            .iter()
            .filter(|d| d.severity == Severity::Error)
            .count()
    }
    pub(crate) fn error(&mut self, key: &str, message: impl Into<String>) {
        let d = self.diag(Severity::Error, key, message.into(), None);
        self.diags.push(d);
    }
    pub(crate) fn error_help(
        &mut self,
        key: &str,
        message: impl Into<String>,
        help: impl Into<String>,
    ) {
        let d = self.diag(Severity::Error, key, message.into(), Some(help.into()));
        self.diags.push(d);
    }
    pub(crate) fn warn(&mut self, key: &str, message: impl Into<String>) {
        let d = self.diag(Severity::Warning, key, message.into(), None);
        self.diags.push(d);
    }
    /// [`Ctx::positive`] and at most `max` (a limit of the table, named in the message).
    pub(crate) fn positive_at_most(&mut self, key: &str, v: f64, max: f64, limit: &str) -> bool {
        if !self.positive(key, v) {
            return false;
        }
        if v > max {
            self.error(key, format!("must be at most {max} ({limit}), got {v}"));
            return false;
        }
        true
    }
    pub(crate) fn positive(&mut self, key: &str, v: f64) -> bool {
        if !v.is_finite() {
            self.error(key, format!("must be a finite number, got {v}"));
            false
        } else if v <= 0.0 {
            self.error(key, format!("must be greater than zero, got {v}"));
            false
        } else {
            true
        }
    }
    fn finite3(&mut self, key: &str, v: [f64; 3]) -> bool {
        match v.iter().position(|c| !c.is_finite()) {
            Some(i) => {
                self.error(
                    &format!("{key}[{i}]"),
                    format!("must be a finite number, got {}", v[i]),
                );
                false
            }
            None => true,
        }
    }
}

fn parse_color(s: &str) -> Option<[u8; 3]> {
    let h = s.strip_prefix('#')?;
    if h.len() != 6 || !h.chars().all(|c| c.is_ascii_hexdigit()) {
        return None;
    }
    let v = u32::from_str_radix(h, 16).ok()?;
    Some([(v >> 16) as u8, (v >> 8) as u8, v as u8])
}

fn check(raw: ShowFile, mut cx: Ctx<'_>, assets: &FileAssets) -> Result<Loaded, ShowError> {
    if raw.version != FORMAT_VERSION {
        cx.error_help(
            "version",
            format!("unsupported show format version {}", raw.version),
            format!("this aeroswarm reads version {FORMAT_VERSION}"),
        );
        return Err(ShowError::Invalid(cx.diags));
    }
    let n = raw.drones;
    if n == 0 {
        cx.error("drones", "a show needs at least one drone, got 0");
    }
    use aeroswarm_types::limits::{
        MAX_ACCEL_MPS2, MAX_COORDINATE_M, MAX_DRONES, MAX_SEPARATION_M, MAX_SPEED_MPS,
        MAX_YAW_RATE_RAD_S, MIN_SEPARATION_M, MIN_SPEED_MPS,
    };
    if n > MAX_DRONES {
        cx.error(
            "drones",
            format!("at most {MAX_DRONES} drones are supported, got {n}"),
        );
    }

    // Limits.
    let l = &raw.limits;
    for (k, v, max, limit) in [
        (
            "limits.max_speed_horizontal",
            l.max_speed_horizontal,
            MAX_SPEED_MPS,
            "MAX_SPEED_MPS",
        ),
        (
            "limits.max_speed_vertical",
            l.max_speed_vertical,
            MAX_SPEED_MPS,
            "MAX_SPEED_MPS",
        ),
        (
            "limits.max_acceleration",
            l.max_acceleration,
            MAX_ACCEL_MPS2,
            "MAX_ACCEL_MPS2",
        ),
        (
            "limits.altitude_ceiling",
            l.altitude_ceiling,
            MAX_COORDINATE_M,
            "MAX_COORDINATE_M",
        ),
    ] {
        if cx.positive_at_most(k, v, max, limit)
            && k != "limits.altitude_ceiling"
            && v < MIN_SPEED_MPS
        {
            cx.error(
                k,
                format!("must be at least {MIN_SPEED_MPS} (MIN_SPEED_MPS), got {v}"),
            );
        }
    }
    if cx.positive("limits.min_separation", l.min_separation)
        && !(MIN_SEPARATION_M..=MAX_SEPARATION_M).contains(&l.min_separation)
    {
        cx.error(
            "limits.min_separation",
            format!(
                "must be within [{MIN_SEPARATION_M}, {MAX_SEPARATION_M}] m \
                 (MIN_SEPARATION_M, MAX_SEPARATION_M), got {}",
                l.min_separation
            ),
        );
    }
    if !l.altitude_floor.is_finite() {
        cx.error(
            "limits.altitude_floor",
            format!("must be a finite number, got {}", l.altitude_floor),
        );
    } else if l.altitude_floor >= l.altitude_ceiling {
        cx.error(
            "limits.altitude_floor",
            format!(
                "must be below altitude_ceiling ({} m), got {} m",
                l.altitude_ceiling, l.altitude_floor
            ),
        );
    }
    let geofence = match &l.geofence {
        Some(g) => {
            let ok =
                cx.finite3("limits.geofence.min", g.min) & cx.finite3("limits.geofence.max", g.max);
            if ok && (0..3).any(|i| g.min[i] >= g.max[i]) {
                let i = (0..3).find(|&i| g.min[i] >= g.max[i]).unwrap_or(0);
                cx.error(
                    "limits.geofence.max",
                    format!(
                        "must exceed min on every axis; axis {} has min {} ≥ max {}",
                        ["x", "y", "z"][i],
                        g.min[i],
                        g.max[i]
                    ),
                );
            }
            Some(Aabb {
                min: Vec3::from(g.min),
                max: Vec3::from(g.max),
            })
        }
        None => None,
    };
    let vertical = l.min_separation_vertical.unwrap_or(l.min_separation);
    if l.min_separation_vertical.is_some() {
        cx.positive_at_most(
            "limits.min_separation_vertical",
            vertical,
            MAX_SEPARATION_M,
            "MAX_SEPARATION_M",
        );
    }
    let no_fly_clearance_m = l.no_fly_clearance.unwrap_or(l.min_separation / 2.0);
    if !(no_fly_clearance_m.is_finite()
        && no_fly_clearance_m > 0.0
        && no_fly_clearance_m <= MAX_SEPARATION_M)
    {
        cx.error(
            "limits.no_fly_clearance",
            format!("must be within (0, {MAX_SEPARATION_M}] m, got {no_fly_clearance_m}"),
        );
    }
    if l.no_fly.len() > aeroswarm_types::limits::MAX_NO_FLY {
        cx.error(
            "limits.no_fly",
            format!(
                "at most {} volumes (MAX_NO_FLY), got {}",
                aeroswarm_types::limits::MAX_NO_FLY,
                l.no_fly.len()
            ),
        );
    } else {
        for (k, v) in l.no_fly.iter().enumerate() {
            if let Err(e) = v.check() {
                cx.error(&format!("limits.no_fly[{k}]"), e);
            }
        }
    }
    let max_yaw_rate_rad_s = l.max_yaw_rate_deg.to_radians();
    if !(l.max_yaw_rate_deg >= 0.1 && max_yaw_rate_rad_s <= MAX_YAW_RATE_RAD_S) {
        cx.error(
            "limits.max_yaw_rate_deg",
            format!(
                "must be within [0.1, {:.0}] °/s (MAX_YAW_RATE_RAD_S), got {}",
                MAX_YAW_RATE_RAD_S.to_degrees(),
                l.max_yaw_rate_deg
            ),
        );
    }
    let limits = Limits {
        min_separation_m: l.min_separation,
        min_separation_vertical_m: vertical,
        max_speed_horizontal_mps: l.max_speed_horizontal,
        max_speed_vertical_mps: l.max_speed_vertical,
        max_accel_mps2: l.max_acceleration,
        altitude_floor_m: l.altitude_floor,
        altitude_ceiling_m: l.altitude_ceiling,
        geofence,
        no_fly: l.no_fly.clone(),
        no_fly_clearance_m,
        max_yaw_rate_rad_s,
    };
    if !cx.diags.is_empty() {
        return Err(ShowError::Invalid(cx.diags));
    }

    let vehicles = crate::fleet::check_vehicles(&raw, &limits, &mut cx);
    if cx.error_count() > 0 {
        return Err(ShowError::Invalid(cx.diags));
    }
    let start = crate::fleet::start_positions(&raw, vehicles.as_ref(), &limits, &mut cx, assets);
    if let (Some(start), Some(v)) = (&start, &vehicles) {
        crate::fleet::check_start_spacing(&raw, start, v, &mut cx);
    }
    if let Some(start) = &start {
        if let Some(g) = &limits.geofence
            && let Some(i) = start.iter().position(|p| !g.contains(p))
        {
            cx.error(
                "start",
                format!(
                    "drone {i} starts at {} outside the geofence",
                    fmt3(&start[i])
                ),
            );
        }
        if let Some(m) = too_near_no_fly(start, &limits) {
            cx.error("start", format!("drone {m}"));
        }
        if let StartSpec::Grid { spacing, .. } = &raw.start
            && *spacing < limits.min_separation_m
        {
            // The certificate exempts only pairs of two parked drones: a drone taking off
            // beside a parked neighbour must keep the separation from it.
            cx.error_help(
                "start.spacing",
                format!(
                    "a ground grid {spacing} m apart is closer than min_separation ({} m): a \
                     drone taking off beside a parked neighbour would break the separation",
                    limits.min_separation_m
                ),
                format!("use spacing ≥ {}", limits.min_separation_m),
            );
        } else if let Some(c) = closest_pair(start)
            && c.distance_m < limits.min_separation_m
        {
            cx.warn(
                "start",
                format!(
                    "drones {} and {} start {:.2} m apart, closer than min_separation ({} m); the planner must take off in order",
                    c.a, c.b, c.distance_m, limits.min_separation_m
                ),
            );
        }
    }

    if raw.formations.is_empty() {
        cx.error("formations", "a show needs at least one formation");
    }
    // Patterns are generated in parallel (the expensive part of loading a large show); the
    // checks that follow run in order, so diagnostics keep the file's order.
    let built: Vec<_> = {
        use rayon::prelude::*;
        raw.formations
            .par_iter()
            .map(|f| formation(&f.pattern, f.drones.unwrap_or(n).clamp(1, n.max(1)), assets))
            .collect()
    };
    let grid = check_grid(&raw, &mut cx);
    let mut formations = Vec::new();
    let mut last_cue: Option<(f64, String)> = None;
    for ((i, f), b) in raw.formations.iter().enumerate().zip(built) {
        let cue = check_cue(i, f, grid, &mut cx);
        if let (Some(at), Some((before, name))) = (cue, &last_cue)
            && at <= *before
        {
            cx.error(
                &format!("formations[{i}].at"),
                format!(
                    "cue {} comes before or at the cue of `{name}` ({})",
                    clock(at),
                    clock(*before)
                ),
            );
        }
        let fleet = Fleet {
            drones: n,
            vehicles: vehicles.as_ref(),
            ground_z: crate::fleet::ground_of(&raw),
        };
        if let Some(fm) = check_formation(i, f, &fleet, &limits, &mut cx, b, assets) {
            if let Some(at) = cue {
                last_cue = Some((at, fm.name.clone()));
            }
            formations.push(Formation {
                arrive_at_s: cue,
                ..fm
            });
        }
    }

    let errors = cx.diags.iter().any(|d| d.severity == Severity::Error);
    if errors {
        return Err(ShowError::Invalid(cx.diags));
    }
    let show = Show {
        name: raw.name.clone().unwrap_or_else(|| {
            cx.path
                .file_stem()
                .map_or("show".into(), |s| s.to_string_lossy().into_owned())
        }),
        drones: n,
        start: start.unwrap_or_default(),
        limits,
        formations,
        vehicles,
    };
    Ok(Loaded {
        show,
        warnings: cx.diags,
        raw,
    })
}

fn fmt3(p: &Vec3) -> String {
    format!("({:.2}, {:.2}, {:.2})", p.x, p.y, p.z)
}

/// The first point within the no-fly clearance of a volume, said as `j at [x, y, z] is d m
/// from limits.no_fly[k] (kind), within the clearance c m` (or `inside limits.no_fly[k]`),
/// with how many points are.
fn too_near_no_fly(points: &[Vec3], limits: &Limits) -> Option<String> {
    let c = limits.no_fly_clearance_m;
    let near = |p: &Vec3| {
        limits
            .no_fly
            .iter()
            .enumerate()
            .map(|(k, v)| (k, v.nearest(*p).1))
            .find(|&(_, d)| d < c)
    };
    let hits: Vec<(usize, (usize, f64))> = points
        .iter()
        .enumerate()
        .filter_map(|(j, p)| near(p).map(|h| (j, h)))
        .collect();
    let &(j, (k, d)) = hits.first()?;
    let v = &limits.no_fly[k];
    let how = if d < 0.0 {
        format!(
            "is inside limits.no_fly[{k}] ({}, {:.2} m deep)",
            v.kind(),
            -d
        )
    } else {
        format!("is {d:.2} m from limits.no_fly[{k}] ({})", v.kind())
    };
    Some(format!(
        "{j} at {} {how}, within the no-fly clearance {c} m ({} of {} points are)",
        fmt3(&points[j]),
        hits.len(),
        points.len()
    ))
}

pub(crate) fn start_positions(
    key: &str,
    s: &StartSpec,
    n: usize,
    min_separation: f64,
    cx: &mut Ctx<'_>,
    assets: &FileAssets,
) -> Option<Vec<Vec3>> {
    use aeroswarm_patterns::Assets;
    match s {
        StartSpec::Grid {
            spacing,
            origin,
            columns,
        } => {
            if !cx.positive(&format!("{key}.spacing"), *spacing) {
                return None;
            }
            let o = origin.unwrap_or([0.0; 3]);
            if !cx.finite3(&format!("{key}.origin"), o) {
                return None;
            }
            if *columns == Some(0) {
                cx.error(&format!("{key}.columns"), "must be at least 1");
                return None;
            }
            let cols = columns
                .map_or_else(|| (n as f64).sqrt().ceil() as usize, |c| c as usize)
                .max(1);
            let rows = n.div_ceil(cols);
            Some(
                (0..n)
                    .map(|i| {
                        let (r, c) = (i / cols, i % cols);
                        Vec3::new(
                            o[0] + (c as f64 - (cols - 1) as f64 / 2.0) * spacing,
                            o[1] + ((rows.max(1) - 1) as f64 / 2.0 - r as f64) * spacing,
                            o[2],
                        )
                    })
                    .collect(),
            )
        }
        StartSpec::Random {
            seed,
            sigma,
            centre,
            min_altitude,
        } => {
            use rand_chacha::rand_core::SeedableRng;
            use rand_distr::{Distribution, StandardNormal};
            let sigma = sigma.unwrap_or(5.0);
            if !cx.positive(&format!("{key}.sigma"), sigma) {
                return None;
            }
            let c = centre.unwrap_or([0.0; 3]);
            if !cx.finite3(&format!("{key}.centre"), c) {
                return None;
            }
            let lift = min_altitude.unwrap_or(5.0);
            if !lift.is_finite() {
                cx.error(
                    &format!("{key}.min_altitude"),
                    format!("must be a finite number, got {lift}"),
                );
                return None;
            }
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(*seed);
            let mut draw = || {
                let mut d = [0.0; 3];
                for v in d.iter_mut() {
                    *v = StandardNormal.sample(&mut rng);
                }
                Vec3::new(
                    c[0] + d[0] * sigma,
                    c[1] + d[1] * sigma,
                    c[2] + (d[2] * sigma).abs() + lift,
                )
            };
            // The seed's scatter can put two drones on top of each other; a draw closer than
            // the separation to an earlier drone is drawn again from the same stream (a seed
            // whose scatter was already apart gives the same start as before).
            let mut cells: std::collections::HashMap<[i64; 3], Vec<usize>> = Default::default();
            let cell_of = |p: &Vec3| {
                [0, 1, 2].map(|a| aeroswarm_types::spatial::cell_coordinate(p[a], min_separation))
            };
            let mut out: Vec<Vec3> = Vec::with_capacity(n);
            for i in 0..n {
                let mut tries = 0;
                let p = loop {
                    let p = draw();
                    let k = cell_of(&p);
                    let close = (0..27).any(|o: i64| {
                        let cell = [k[0] + o % 3 - 1, k[1] + (o / 3) % 3 - 1, k[2] + o / 9 - 1];
                        cells.get(&cell).is_some_and(|js| {
                            js.iter().any(|&j| (out[j] - p).norm() < min_separation)
                        })
                    });
                    if !close {
                        break p;
                    }
                    tries += 1;
                    if tries == 1000 {
                        cx.error(
                            &format!("{key}.sigma"),
                            format!(
                                "a scatter of sigma {sigma} m has no room for drone {i} at \
                                 min_separation ({min_separation} m) from the others; raise sigma"
                            ),
                        );
                        return None;
                    }
                };
                cells.entry(cell_of(&p)).or_default().push(i);
                out.push(p);
            }
            Some(out)
        }
        StartSpec::File { file } => match assets.points(file) {
            Ok(p) if p.len() == n => Some(p.to_vec()),
            Ok(p) => {
                cx.error(
                    &format!("{key}.file"),
                    format!(
                        "`{file}` holds {} positions, but the show has {n} drones",
                        p.len()
                    ),
                );
                None
            }
            Err(e) => {
                cx.error(&format!("{key}.file"), e);
                None
            }
        },
    }
}

/// The fleet a formation is checked for.
struct Fleet<'a> {
    drones: usize,
    vehicles: Option<&'a aeroswarm_plan::fleet::Vehicles>,
    ground_z: Option<f64>,
}

fn check_formation(
    i: usize,
    f: &FormationSpec,
    fleet_of: &Fleet<'_>,
    limits: &Limits,
    cx: &mut Ctx<'_>,
    built: Result<aeroswarm_patterns::Formation, aeroswarm_patterns::PatternError>,
    assets: &FileAssets,
) -> Option<Formation> {
    let key = format!("formations[{i}]");
    let name = f
        .name
        .clone()
        .unwrap_or_else(|| format!("formation {}", i + 1));
    let before = cx.diags.len();
    let fleet = fleet_of.drones;
    let n = match f.drones {
        None => fleet,
        Some(k) if (1..=fleet).contains(&k) => k,
        Some(k) => {
            cx.error(
                &format!("{key}.drones"),
                format!("must be between 1 and the fleet's {fleet} drones, got {k}"),
            );
            fleet
        }
    };
    if fleet_of.vehicles.is_some() && n < fleet {
        cx.error(
            &format!("{key}.drones"),
            "a mixed fleet flies every formation with all its drones (spares are parked by \
             type in no version yet)",
        );
        return None;
    }
    if f.spares.is_some() && n == fleet {
        cx.warn(
            &format!("{key}.spares"),
            "every drone flies this formation, so `spares` has no effect",
        );
    }
    use aeroswarm_types::limits::{MAX_DURATION_S, MIN_SEGMENT_S};
    match f.transition {
        Duration::Secs(s) => {
            let k = format!("{key}.transition");
            if cx.positive_at_most(&k, s, MAX_DURATION_S, "MAX_DURATION_S") && s < MIN_SEGMENT_S {
                cx.error(
                    &k,
                    format!("must be at least {MIN_SEGMENT_S} s (MIN_SEGMENT_S), got {s}"),
                );
            }
        }
        Duration::Auto => {}
    }
    let hold = f.hold.unwrap_or(0.0);
    if hold > 0.0 && hold < MIN_SEGMENT_S {
        cx.error(
            &format!("{key}.hold"),
            format!("must be 0 or at least {MIN_SEGMENT_S} s (MIN_SEGMENT_S), got {hold}"),
        );
    }
    if !hold.is_finite() || hold < 0.0 {
        cx.error(
            &format!("{key}.hold"),
            format!("must be a number of seconds ≥ 0, got {hold}"),
        );
    } else if hold > MAX_DURATION_S {
        cx.error(
            &format!("{key}.hold"),
            format!("must be at most {MAX_DURATION_S} s (MAX_DURATION_S), got {hold}"),
        );
    }
    let sources = [
        ("color", f.color.is_some()),
        ("colors", f.colors.is_some()),
        ("gradient", f.gradient.is_some()),
        ("image", f.image.is_some()),
    ];
    if let Some((second, _)) = sources.iter().filter(|s| s.1).nth(1)
        && *second != "colors"
    {
        cx.error(
            &format!("{key}.{second}"),
            "give one of `color`, `colors`, `gradient` and `image`",
        );
    }
    let gradient = f.gradient.as_ref().and_then(|g| {
        let mut end = |c: &str, k: &str| {
            let rgb = parse_color(c);
            if rgb.is_none() {
                cx.error(
                    &format!("{key}.gradient.{k}"),
                    format!("`{c}` is not a colour of the form #rrggbb"),
                );
            }
            rgb
        };
        Some((g.axis, end(&g.from, "from")?, end(&g.to, "to")?))
    });
    let light = check_light(&key, f, hold, cx);
    let mut colors = match (&f.color, &f.colors) {
        (Some(_), Some(_)) => {
            cx.error(
                &format!("{key}.colors"),
                "give `color` or `colors`, not both",
            );
            None
        }
        (Some(c), None) => match parse_color(c) {
            Some(rgb) => Some(vec![rgb; n]),
            None => {
                cx.error(
                    &format!("{key}.color"),
                    format!("`{c}` is not a colour of the form #rrggbb"),
                );
                None
            }
        },
        (None, Some(list)) => {
            if list.len() != n {
                cx.error(
                    &format!("{key}.colors"),
                    format!("has {} colours for {n} drones", list.len()),
                );
            }
            let mut out = Vec::new();
            for (j, c) in list.iter().enumerate() {
                match parse_color(c) {
                    Some(rgb) => out.push(rgb),
                    None => cx.error(
                        &format!("{key}.colors[{j}]"),
                        format!("`{c}` is not a colour of the form #rrggbb"),
                    ),
                }
            }
            Some(out)
        }
        (None, None) => None,
    };
    let p = &f.placement;
    let place = Transform {
        translate: p.centre,
        yaw: p.yaw,
        pitch: p.pitch,
        roll: p.roll,
        yaw_deg: p.yaw_deg,
        pitch_deg: p.pitch_deg,
        roll_deg: p.roll_deg,
        scale: p.scale,
        mirror: None,
    };
    let resolved = match place.resolve() {
        Ok(r) => Some(r),
        Err(e) => {
            let field = if e.field == "translate" || e.field.starts_with("translate[") {
                e.field.replacen("translate", "centre", 1)
            } else {
                e.field.clone()
            };
            cx.error(&format!("{key}.placement.{field}"), e.message);
            None
        }
    };
    let built = match built {
        Ok(b) => Some(b),
        Err(e) => {
            let at = if e.field.is_empty() {
                format!("{key}.pattern")
            } else {
                format!("{key}.pattern.{}", e.field)
            };
            cx.error(&at, e.message);
            None
        }
    };
    let (Some(resolved), Some(built)) = (resolved, built) else {
        return None;
    };
    if cx.diags.len() > before {
        return None;
    }
    if let Some(spec) = &f.image {
        colors = image_colors(&format!("{key}.image"), spec, &built.points, assets, cx);
    }
    let mut points = built.points;
    resolved.apply(&mut points);
    if let Some((axis, from, to)) = gradient {
        colors = Some(gradient_colors(&points, axis, from, to));
    }
    let pattern_key = format!("{key}.pattern");
    let slot_groups = crate::fleet::slot_groups(
        &key,
        f,
        &name,
        fleet_of.vehicles,
        fleet_of.ground_z,
        &mut points,
        cx,
        assets,
    )?;
    // Ground robots' points lie on the ground, below the floor the flying points keep.
    let on_ground = |j: usize| match (&slot_groups, fleet_of.vehicles) {
        (Some(sg), Some(v)) => sg.types[usize::from(sg.of_slot[j])]
            .iter()
            .all(|&t| v.types[usize::from(t)].ground),
        _ => false,
    };
    if let Some(j) = points.iter().position(|q| !aeroswarm_types::is_finite(q)) {
        cx.error(
            &pattern_key,
            format!("formation `{name}`: point {j} is not finite"),
        );
        return None;
    }
    let far = aeroswarm_types::limits::MAX_COORDINATE_M;
    if let Some(j) = points.iter().position(|q| q.abs().max() > far) {
        cx.error(
            &pattern_key,
            format!(
                "formation `{name}`: point {j} at {} is beyond ±{far} m (MAX_COORDINATE_M)",
                fmt3(&points[j])
            ),
        );
        return None;
    }
    let spacing = built.min_spacing_m * resolved.scale;
    if n >= 2 && spacing < limits.min_separation_m {
        let cp = closest_pair(&points);
        let need = resolved.scale * limits.min_separation_m / spacing;
        cx.error_help(
            &pattern_key,
            format!(
                "formation `{name}` cannot fit {n} drones {} m apart: its closest drones ({}) are {:.3} m apart",
                limits.min_separation_m,
                cp.map_or(String::new(), |c| format!("points {} and {}", c.a, c.b)),
                spacing
            ),
            format!(
                "the smallest scale that fits is {:.3}: set `placement.scale` to at least that (or enlarge the pattern, use fewer drones, or lower limits.min_separation)",
                (need * 1000.0).ceil() / 1000.0
            ),
        );
    }
    let place_key = format!("{key}.placement.centre");
    if let Some(m) = too_near_no_fly(&points, limits) {
        cx.error(&place_key, format!("formation `{name}`: point {m}"));
    }
    if let Some(g) = &limits.geofence {
        let outside: Vec<usize> = (0..n).filter(|&j| !g.contains(&points[j])).collect();
        if let Some(&j) = outside.first() {
            let b = Aabb::from_points(&points).expect("n ≥ 1");
            cx.error(
                &place_key,
                format!(
                    "formation `{name}`: {} of {n} points lie outside the geofence, first point {j} at {}; the formation spans {} to {}",
                    outside.len(),
                    fmt3(&points[j]),
                    fmt3(&b.min),
                    fmt3(&b.max)
                ),
            );
        }
    }
    let (lo, hi) = points
        .iter()
        .enumerate()
        .filter(|&(j, _)| !on_ground(j))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (_, q)| {
            (a.min(q.z), b.max(q.z))
        });
    if lo < limits.altitude_floor_m {
        cx.error_help(
            &place_key,
            format!(
                "formation `{name}` reaches down to z = {lo:.2} m, below altitude_floor ({} m)",
                limits.altitude_floor_m
            ),
            format!(
                "raise `placement.centre` by at least {:.2} m",
                limits.altitude_floor_m - lo
            ),
        );
    }
    if hi > limits.altitude_ceiling_m {
        cx.error_help(
            &place_key,
            format!(
                "formation `{name}` reaches up to z = {hi:.2} m, above altitude_ceiling ({} m)",
                limits.altitude_ceiling_m
            ),
            format!(
                "lower `placement.centre` by at least {:.2} m",
                hi - limits.altitude_ceiling_m
            ),
        );
    }
    if n < fleet {
        let spec = f.spares.clone().unwrap_or_default();
        let spares_key = format!("{key}.spares");
        let step = match spec.spacing {
            Some(v) if !(v.is_finite() && v >= limits.min_separation_m) => {
                cx.error(
                    &format!("{spares_key}.spacing"),
                    format!(
                        "must be at least min_separation ({} m), got {v}",
                        limits.min_separation_m
                    ),
                );
                return None;
            }
            Some(v) => v,
            None => {
                1.5 * limits
                    .min_separation_m
                    .max(limits.min_separation_vertical_m)
            }
        };
        match crate::parking::layout(&points, fleet - n, step, spec.centre, limits) {
            Ok(park) => points.extend(park),
            Err(msg) => {
                let at = if spec.centre.is_some() {
                    format!("{spares_key}.centre")
                } else if f.spares.is_some() {
                    spares_key
                } else {
                    format!("{key}.drones")
                };
                cx.error(&at, format!("formation `{name}`: {msg}"));
                return None;
            }
        }
        if let Some(c) = colors.as_mut() {
            c.resize(fleet, [0, 0, 0]);
        }
    }
    let heading = check_heading(&key, f, &points[..n], cx)?;
    let motion = match &f.motion {
        Some(spec) => Some(crate::motion::check(
            &crate::motion::Ask {
                key: &key,
                name: &name,
                spec,
                pattern: &points[..n],
                spares: n < fleet,
                hold_s: hold,
                heading: heading.as_ref(),
                vehicles: fleet_of.vehicles.zip(slot_groups.as_ref()),
            },
            limits,
            cx,
        )?),
        None => None,
    };
    Some(Formation {
        name,
        points,
        min_spacing_m: spacing,
        transition: f.transition,
        hold_s: hold,
        colors,
        light,
        arrive_at_s: None,
        flying: n,
        heading,
        motion,
        vehicles: slot_groups,
    })
}

/// A formation's `heading` or `heading_deg`, checked, with the centre of its pattern
/// (`pattern`: the flying points) for the rules that face it. `None` on an error (reported).
fn check_heading(
    key: &str,
    f: &FormationSpec,
    pattern: &[Vec3],
    cx: &mut Ctx<'_>,
) -> Option<Option<Heading>> {
    use crate::model::{Face, HeadingSpec};
    let centre = || pattern.iter().sum::<Vec3>() / pattern.len().max(1) as f64;
    let fixed = |field: &str, v: f64, cx: &mut Ctx<'_>| {
        if v.is_finite() && v.abs() <= 1e4 {
            Some(Some(Heading::Fixed(v)))
        } else {
            cx.error(
                &format!("{key}.{field}"),
                format!("must be a finite angle within ±10,000, got {v}"),
            );
            None
        }
    };
    match (f.heading, f.heading_deg) {
        (Some(_), Some(_)) => {
            cx.error(
                &format!("{key}.heading_deg"),
                "give `heading` or `heading_deg`, not both".to_string(),
            );
            None
        }
        (None, None) => Some(None),
        (None, Some(deg)) => fixed("heading_deg", deg, cx).map(|h| {
            h.map(|h| match h {
                Heading::Fixed(v) => Heading::Fixed(v.to_radians()),
                other => other,
            })
        }),
        (Some(HeadingSpec::Yaw(v)), None) => fixed("heading", v, cx),
        (Some(HeadingSpec::Face(face)), None) => Some(Some(match face {
            Face::Centre => Heading::Centre(centre()),
            Face::Outward => Heading::Outward(centre()),
            Face::Travel => Heading::Travel,
        })),
    }
}

/// The beat grid `(period_s, offset_s)` of `planner.beat`, checked.
fn check_grid(raw: &ShowFile, cx: &mut Ctx<'_>) -> Option<(f64, f64)> {
    let g = raw.planner.beat?;
    let mut ok = true;
    // A beat no longer than the longest show: 60 / 86,400 s bpm at the slowest.
    let slowest = 60.0 / aeroswarm_types::limits::MAX_DURATION_S;
    if !(g.bpm.is_finite() && g.bpm >= slowest && g.bpm <= 1000.0) {
        cx.error(
            "planner.beat.bpm",
            format!(
                "must be within [{slowest:.6}, 1000] beats per minute, got {}",
                g.bpm
            ),
        );
        ok = false;
    }
    if !(g.offset.is_finite()
        && g.offset >= 0.0
        && g.offset <= aeroswarm_types::limits::MAX_DURATION_S)
    {
        cx.error(
            "planner.beat.offset",
            format!("must be a number of seconds ≥ 0, got {}", g.offset),
        );
        ok = false;
    }
    ok.then_some((60.0 / g.bpm, g.offset))
}

/// Formation `i`'s cue in seconds, snapped to the beat grid (with a warning when that moves
/// it), or `None` without one (or when it is wrong: the error is recorded).
fn check_cue(
    i: usize,
    f: &FormationSpec,
    grid: Option<(f64, f64)>,
    cx: &mut Ctx<'_>,
) -> Option<f64> {
    use crate::model::CueSpec;
    use aeroswarm_types::limits::MAX_DURATION_S;
    let key = format!("formations[{i}].at");
    let secs = match f.at.as_ref()? {
        CueSpec::Secs(v) => *v,
        CueSpec::Clock(text) => match parse_clock(text) {
            Some(v) => v,
            None => {
                cx.error(
                    &key,
                    format!("`{text}` is not a time of the form mm:ss.fff or h:mm:ss.fff"),
                );
                return None;
            }
        },
        CueSpec::Beat { beat } => {
            let Some((period, offset)) = grid else {
                cx.error(&key, "a cue in beats needs `planner.beat` (bpm and offset)");
                return None;
            };
            if !(beat.is_finite() && *beat >= 0.0 && beat.fract() == 0.0) {
                cx.error(
                    &key,
                    format!("`beat` must be a whole number ≥ 0, got {beat}"),
                );
                return None;
            }
            offset + beat * period
        }
    };
    if !(secs.is_finite() && secs > 0.0 && secs <= MAX_DURATION_S) {
        cx.error(&key, format!("must be a time after the start within {MAX_DURATION_S} s (MAX_DURATION_S), got {secs}"));
        return None;
    }
    let Some((period, offset)) = grid else {
        return Some(secs);
    };
    let k = ((secs - offset) / period).round().max(0.0);
    let snapped = offset + k * period;
    if (snapped - secs).abs() > 1e-6 {
        cx.warn(
            &key,
            format!(
                "cue {} snapped to beat {k} at {}",
                clock(secs),
                clock(snapped)
            ),
        );
    }
    Some(snapped)
}

/// `"mm:ss.fff"`, `"h:mm:ss.fff"` or `"ss.fff"` in seconds (minutes and seconds below 60 after
/// the first field).
fn parse_clock(text: &str) -> Option<f64> {
    let parts: Vec<&str> = text.trim().split(':').collect();
    if parts.is_empty() || parts.len() > 3 || parts.iter().any(|p| p.is_empty()) {
        return None;
    }
    let number = |p: &str| -> Option<f64> {
        p.chars()
            .all(|c| c.is_ascii_digit() || c == '.')
            .then(|| p.parse::<f64>().ok())
            .flatten()
    };
    let (last, rest) = parts.split_last()?;
    let secs = number(last)?;
    if !rest.is_empty() && secs >= 60.0 {
        return None;
    }
    let mut total = 0.0;
    for (k, p) in rest.iter().enumerate() {
        if p.contains('.') {
            return None;
        }
        let v = number(p)?;
        if k > 0 && v >= 60.0 {
            return None;
        }
        total = total * 60.0 + v;
    }
    Some(total * 60.0 + secs)
}

/// Seconds as `m:ss.fff`.
pub fn clock(secs: f64) -> String {
    let ms = (secs * 1000.0).round() as u64;
    format!("{}:{:02}.{:03}", ms / 60_000, (ms / 1000) % 60, ms % 1000)
}

/// Each point's colour from the pixel of `spec`'s image under it, the points in the pattern's
/// own frame (x right, y up the image). A pixel's alpha dims its colour (a transparent pixel
/// is a light off); points beyond the image take the nearest edge pixel. `None` on an error
/// (reported at `key`).
fn image_colors(
    key: &str,
    spec: &crate::model::ImageColorsSpec,
    points: &[Vec3],
    assets: &FileAssets,
    cx: &mut Ctx<'_>,
) -> Option<Vec<[u8; 3]>> {
    use aeroswarm_patterns::Assets;
    let bmp = match assets.bitmap(&spec.path) {
        Ok(b) => b,
        Err(e) => {
            cx.error(&format!("{key}.path"), e);
            return None;
        }
    };
    if bmp.width == 0 || bmp.height == 0 {
        cx.error(&format!("{key}.path"), "the image has no pixels");
        return None;
    }
    let (w, h) = (f64::from(bmp.width), f64::from(bmp.height));
    // Each point as a fraction of the image, `u = ux·x + u0` right and `v = vy·y + v0` down.
    let (ux, u0, vy, v0) = match spec.width {
        Some(width) => {
            let far = 2.0 * aeroswarm_types::limits::MAX_COORDINATE_M;
            if !cx.positive_at_most(&format!("{key}.width"), width, far, "2 × MAX_COORDINATE_M") {
                return None;
            }
            let height = width * h / w;
            (1.0 / width, 0.5, -1.0 / height, 0.5)
        }
        None => {
            let (xl, xh) = extent(points, Axis::X);
            let (yl, yh) = extent(points, Axis::Y);
            let (ux, u0) = if xh > xl {
                (1.0 / (xh - xl), -xl / (xh - xl))
            } else {
                (0.0, 0.5)
            };
            let (vy, v0) = if yh > yl {
                (-1.0 / (yh - yl), yh / (yh - yl))
            } else {
                (0.0, 0.5)
            };
            (ux, u0, vy, v0)
        }
    };
    let pixel = |f: f64, n: u32| ((f * f64::from(n)).floor().max(0.0) as u32).min(n - 1);
    Some(
        points
            .iter()
            .map(|q| {
                let (u, v) = (ux * q.x + u0, vy * q.y + v0);
                let [r, g, b, a] =
                    bmp.rgba[(pixel(v, bmp.height) * bmp.width + pixel(u, bmp.width)) as usize];
                let dim = |c: u8| ((u16::from(c) * u16::from(a) + 127) / 255) as u8;
                [dim(r), dim(g), dim(b)]
            })
            .collect(),
    )
}

/// Each point's colour on the gradient `from` → `to` along `axis` across the points' extent.
fn gradient_colors(points: &[Vec3], axis: Axis, from: [u8; 3], to: [u8; 3]) -> Vec<[u8; 3]> {
    let a = axis.index();
    let (lo, hi) = extent(points, axis);
    points
        .iter()
        .map(|q| {
            let s = if hi > lo {
                (q[a] - lo) / (hi - lo)
            } else {
                0.0
            };
            mix(from, to, s)
        })
        .collect()
}

/// Lowest and highest coordinate of `points` along `axis` (gradients and sweeps span it).
pub fn extent(points: &[Vec3], axis: Axis) -> (f64, f64) {
    let a = axis.index();
    points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), q| {
            (l.min(q[a]), h.max(q[a]))
        })
}

/// `a` blended towards `b` by `s ∈ [0, 1]`, per channel, rounded.
pub fn mix(a: [u8; 3], b: [u8; 3], s: f64) -> [u8; 3] {
    let s = s.clamp(0.0, 1.0);
    let c = |x: u8, y: u8| (f64::from(x) + (f64::from(y) - f64::from(x)) * s).round() as u8;
    [c(a[0], b[0]), c(a[1], b[1]), c(a[2], b[2])]
}

/// The formation's light program, checked: effects within the hold, in order, not
/// overlapping, within the limits table.
fn check_light(key: &str, f: &FormationSpec, hold: f64, cx: &mut Ctx<'_>) -> Light {
    use aeroswarm_types::limits::{MAX_EFFECT_CYCLES, MAX_EFFECTS, MIN_EFFECT_PERIOD_S};
    let Some(spec) = &f.light else {
        return Light::default();
    };
    let lkey = format!("{key}.light.effects");
    if spec.effects.len() > MAX_EFFECTS {
        cx.error(
            &lkey,
            format!(
                "has {} effects, more than {MAX_EFFECTS} (MAX_EFFECTS)",
                spec.effects.len()
            ),
        );
        return Light::default();
    }
    let mut effects = Vec::new();
    let mut end = 0.0;
    for (j, e) in spec.effects.iter().enumerate() {
        let k = format!("{lkey}[{j}]");
        let ok = |v: f64| v.is_finite();
        if !(ok(e.start) && e.start >= 0.0) {
            cx.error(
                &format!("{k}.start"),
                format!("must be a number of seconds ≥ 0, got {}", e.start),
            );
            continue;
        }
        if !(ok(e.duration) && e.duration > 0.0) {
            cx.error(
                &format!("{k}.duration"),
                format!("must be a number of seconds > 0, got {}", e.duration),
            );
            continue;
        }
        if e.start + e.duration > hold + 1e-9 {
            cx.error(
                &format!("{k}.duration"),
                format!(
                    "the effect ends {} s after the drones arrive, after the hold ({hold} s)",
                    e.start + e.duration
                ),
            );
            continue;
        }
        if e.start < end - 1e-9 {
            cx.error(
                &format!("{k}.start"),
                format!(
                    "starts at {} s, before the previous effect ends ({end} s)",
                    e.start
                ),
            );
            continue;
        }
        let Some(color) = parse_color(&e.color) else {
            cx.error(
                &format!("{k}.color"),
                format!("`{}` is not a colour of the form #rrggbb", e.color),
            );
            continue;
        };
        let period = e.period.unwrap_or(1.0);
        let periodic = matches!(e.kind, EffectKind::Blink | EffectKind::Pulse);
        if e.period.is_some() && !periodic {
            cx.error(
                &format!("{k}.period"),
                "only `blink` and `pulse` have a period",
            );
            continue;
        }
        if !(ok(period) && period >= MIN_EFFECT_PERIOD_S) {
            cx.error(
                &format!("{k}.period"),
                format!(
                    "must be at least {MIN_EFFECT_PERIOD_S} s (MIN_EFFECT_PERIOD_S), got {period}"
                ),
            );
            continue;
        }
        if periodic && e.duration / period > MAX_EFFECT_CYCLES {
            cx.error(
                &format!("{k}.period"),
                format!(
                    "{} periods in {} s, more than {MAX_EFFECT_CYCLES} (MAX_EFFECT_CYCLES)",
                    e.duration / period,
                    e.duration
                ),
            );
            continue;
        }
        let sweep = e.kind == EffectKind::Sweep;
        if !sweep && (e.axis.is_some() || e.width.is_some()) {
            cx.error(&k, "only `sweep` has an `axis` and a `width`");
            continue;
        }
        let width = e.width.unwrap_or(2.0);
        if !(ok(width) && width > 0.0 && width <= aeroswarm_types::limits::MAX_COORDINATE_M) {
            cx.error(
                &format!("{k}.width"),
                format!("must be a width in metres > 0, got {width}"),
            );
            continue;
        }
        end = e.start + e.duration;
        effects.push(Effect {
            kind: e.kind,
            start_s: e.start,
            duration_s: e.duration,
            color,
            period_s: period,
            axis: e.axis.unwrap_or_default(),
            width_m: width,
        });
    }
    Light {
        transition: spec.transition,
        effects,
    }
}
