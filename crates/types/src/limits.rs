//! The limits table: the largest (or smallest) value of every size a user can type or a file can
//! carry, in one place, so that each parser refuses what the pipeline behind it cannot do with
//! an error that names the limit, instead of exhausting memory or time later.
//!
//! The same table is printed in `docs/show-format.md` ("Limits") and by `aeroswarm limits`;
//! a test checks that the document lists every entry of [`TABLE`] with its value.

/// Most drones in one show, pattern or trajectory file.
pub const MAX_DRONES: usize = 100_000;
/// Most points a pattern parameter may ask for (a star's `points`, a polygon's `sides`, a
/// text's characters): a drone sits on every corner, so more corners than drones is an error
/// anyway; this bounds the work before the count is known.
pub const MAX_PATTERN_CORNERS: u64 = 100_000;
/// Largest absolute coordinate or size in a show, pattern or trajectory file (m): 100 km, far
/// beyond any show's local ENU frame, small enough that squared distances stay exact to a
/// micrometre.
pub const MAX_COORDINATE_M: f64 = 100_000.0;
/// Smallest separation a plan may be certified with (m): below a centimetre the continuous
/// check's tolerances (1 µm in position, 1 µs in time) stop being small against it.
pub const MIN_SEPARATION_M: f64 = 0.01;
/// Largest separation (m).
pub const MAX_SEPARATION_M: f64 = 1_000.0;
/// Largest speed limit (m/s) a show or plan may declare.
pub const MAX_SPEED_MPS: f64 = 1_000.0;
/// Smallest speed limit (m/s) and acceleration limit (m/s²) a show may declare: below them a
/// show's automatic durations run past [`MAX_DURATION_S`] for any real distance.
pub const MIN_SPEED_MPS: f64 = 0.01;
/// Largest acceleration limit (m/s²).
pub const MAX_ACCEL_MPS2: f64 = 1_000.0;
/// Longest show, transition or hold, and latest time in a trajectory file (s): one day.
pub const MAX_DURATION_S: f64 = 86_400.0;
/// Shortest segment in a trajectory file and shortest explicit transition (s).
pub const MIN_SEGMENT_S: f64 = 1e-3;
/// Most polynomial segments in one trajectory file, over all drones.
pub const MAX_SEGMENTS: usize = 2_000_000;
/// Largest absolute proof potential in a trajectory file (scaled m²).
pub const MAX_POTENTIAL: f64 = 1e15;
/// Most bytes read from one input file (show, trajectories, faults, fleet, launch, asset).
pub const MAX_FILE_BYTES: u64 = 1 << 30;
/// Most pixels in a PNG asset (width × height).
pub const MAX_IMAGE_PIXELS: u64 = 16_000_000;
/// Highest output sample rate (Hz) for `plan --rate` and the simulator's outputs.
pub const MAX_RATE_HZ: f64 = 1_000.0;
/// Largest output a command writes without `--force` (bytes, estimated before writing).
pub const MAX_OUTPUT_BYTES: u64 = 8 << 30;
/// Largest ROS 2 parameters file (`--ros-args --params-file`) or bridge file (bytes).
pub const MAX_ROS_FILE_BYTES: u64 = 1 << 20;
/// Deepest nesting of maps and lists in a ROS 2 parameters or bridge file.
pub const MAX_YAML_DEPTH: usize = 32;
/// Light effects per formation (`light.effects`).
pub const MAX_EFFECTS: usize = 16;
/// Shortest blink or pulse period (s).
pub const MIN_EFFECT_PERIOD_S: f64 = 0.05;
/// Most periods one blink or pulse effect may run (`duration / period`).
pub const MAX_EFFECT_CYCLES: f64 = 2_000.0;
/// Most light keys of one drone (`lights.json`), checked when the program is compiled.
pub const MAX_LIGHT_KEYS: usize = 20_000;
/// Most light keys of the whole fleet.
pub const MAX_LIGHT_KEYS_TOTAL: usize = 20_000_000;
/// Largest angle a moving hold turns a formation through (rad): a hundred turns
/// (`motion.degrees`, `rate_dps` times the duration, and a segment's `turn.angle_rad`).
pub const MAX_TURN_RAD: f64 = 200.0 * std::f64::consts::PI;
/// Most obstacles and no-fly volumes of a show (`limits.no_fly`).
pub const MAX_NO_FLY: usize = 1_000;
/// Most vehicle types of a mixed fleet (`[[vehicles]]`; the certificate's pair table is
/// types², checked once per certificate).
pub const MAX_VEHICLE_TYPES: usize = 64;
/// Largest yaw-rate limit (rad/s, ten turns a second): `limits.max_yaw_rate_deg`, and the
/// `max_yaw_rate_rad_s` a plan file may carry.
pub const MAX_YAW_RATE_RAD_S: f64 = 20.0 * std::f64::consts::PI;
/// Most Bézier pieces of an imported `.skyc` show, over all drones.
pub const MAX_SKYC_PIECES: usize = 10_000_000;
/// Most light-program instructions run for one drone of an imported `.skyc` (loops and jumps
/// included).
pub const MAX_LIGHT_STEPS: usize = 1_000_000;
/// Most light-program instructions run for a whole imported `.skyc`.
pub const MAX_LIGHT_STEPS_TOTAL: usize = 50_000_000;
/// Largest `show.json` inside a `.skyc` (bytes, uncompressed).
pub const MAX_SKYC_JSON_BYTES: u64 = 512 << 20;

/// True when `v` is a number within `±max` (NaN is not).
pub fn within_abs(v: f64, max: f64) -> bool {
    v.is_finite() && v.abs() <= max
}

/// One row of the limits table: name, value as printed, what it bounds.
pub struct Limit {
    /// The constant's name.
    pub name: &'static str,
    /// Its value, as the docs print it.
    pub value: String,
    /// What it bounds.
    pub what: &'static str,
}

/// Every limit above, for `aeroswarm limits` and the docs test.
pub fn table() -> Vec<Limit> {
    let row = |name, value: String, what| Limit { name, value, what };
    vec![
        row(
            "MAX_DRONES",
            MAX_DRONES.to_string(),
            "drones in a show, pattern or trajectory file",
        ),
        row(
            "MAX_PATTERN_CORNERS",
            MAX_PATTERN_CORNERS.to_string(),
            "a star's points, a polygon's sides, a text's characters",
        ),
        row(
            "MAX_COORDINATE_M",
            fmt(MAX_COORDINATE_M),
            "absolute coordinate or size in any file (m)",
        ),
        row(
            "MIN_SEPARATION_M",
            fmt(MIN_SEPARATION_M),
            "smallest separation (m)",
        ),
        row(
            "MAX_SEPARATION_M",
            fmt(MAX_SEPARATION_M),
            "largest separation (m)",
        ),
        row(
            "MAX_SPEED_MPS",
            fmt(MAX_SPEED_MPS),
            "largest speed limit (m/s)",
        ),
        row(
            "MIN_SPEED_MPS",
            fmt(MIN_SPEED_MPS),
            "smallest speed (m/s) and acceleration (m/s²) limit of a show",
        ),
        row(
            "MAX_ACCEL_MPS2",
            fmt(MAX_ACCEL_MPS2),
            "largest acceleration limit (m/s²)",
        ),
        row(
            "MAX_DURATION_S",
            fmt(MAX_DURATION_S),
            "longest show, transition, hold, simulated time (s)",
        ),
        row(
            "MIN_SEGMENT_S",
            fmt(MIN_SEGMENT_S),
            "shortest trajectory segment or explicit transition (s)",
        ),
        row(
            "MAX_SEGMENTS",
            MAX_SEGMENTS.to_string(),
            "segments in a trajectory file",
        ),
        row(
            "MAX_POTENTIAL",
            fmt(MAX_POTENTIAL),
            "absolute proof potential (scaled m²)",
        ),
        row(
            "MAX_FILE_BYTES",
            MAX_FILE_BYTES.to_string(),
            "bytes read from one input file",
        ),
        row(
            "MAX_IMAGE_PIXELS",
            MAX_IMAGE_PIXELS.to_string(),
            "pixels in a PNG asset",
        ),
        row("MAX_RATE_HZ", fmt(MAX_RATE_HZ), "output sample rate (Hz)"),
        row(
            "MAX_OUTPUT_BYTES",
            MAX_OUTPUT_BYTES.to_string(),
            "estimated output size without --force (bytes)",
        ),
        row(
            "MAX_ROS_FILE_BYTES",
            MAX_ROS_FILE_BYTES.to_string(),
            "ROS 2 parameters or bridge file (bytes)",
        ),
        row(
            "MAX_YAML_DEPTH",
            MAX_YAML_DEPTH.to_string(),
            "nesting of maps and lists in a ROS 2 parameters or bridge file",
        ),
        row(
            "MAX_EFFECTS",
            MAX_EFFECTS.to_string(),
            "light effects of one formation",
        ),
        row(
            "MIN_EFFECT_PERIOD_S",
            fmt(MIN_EFFECT_PERIOD_S),
            "shortest blink or pulse period (s)",
        ),
        row(
            "MAX_EFFECT_CYCLES",
            fmt(MAX_EFFECT_CYCLES),
            "periods of one blink or pulse (duration / period)",
        ),
        row(
            "MAX_LIGHT_KEYS",
            MAX_LIGHT_KEYS.to_string(),
            "light keys of one drone",
        ),
        row(
            "MAX_LIGHT_KEYS_TOTAL",
            MAX_LIGHT_KEYS_TOTAL.to_string(),
            "light keys of the fleet",
        ),
        row(
            "MAX_NO_FLY",
            MAX_NO_FLY.to_string(),
            "obstacles and no-fly volumes of a show",
        ),
        row(
            "MAX_VEHICLE_TYPES",
            MAX_VEHICLE_TYPES.to_string(),
            "vehicle types of a mixed fleet",
        ),
        row(
            "MAX_YAW_RATE_RAD_S",
            format!("{MAX_YAW_RATE_RAD_S:.4} rad/s (3,600°/s)"),
            "largest yaw-rate limit",
        ),
        row(
            "MAX_TURN_RAD",
            format!("{MAX_TURN_RAD:.4} rad (36,000°)"),
            "largest turn of a moving hold or a turning segment",
        ),
        row(
            "MAX_POLYGON_VERTICES",
            crate::obstacles::MAX_POLYGON_VERTICES.to_string(),
            "corners of a no-fly prism's polygon",
        ),
        row(
            "MAX_SKYC_PIECES",
            MAX_SKYC_PIECES.to_string(),
            "Bézier pieces of an imported .skyc show",
        ),
        row(
            "MAX_LIGHT_STEPS",
            MAX_LIGHT_STEPS.to_string(),
            "light-program instructions run per drone of a .skyc",
        ),
        row(
            "MAX_LIGHT_STEPS_TOTAL",
            MAX_LIGHT_STEPS_TOTAL.to_string(),
            "light-program instructions run for a whole .skyc",
        ),
        row(
            "MAX_SKYC_JSON_BYTES",
            MAX_SKYC_JSON_BYTES.to_string(),
            "show.json inside a .skyc (bytes, uncompressed)",
        ),
    ]
}

fn fmt(v: f64) -> String {
    if v != 0.0 && (v.abs() >= 1e7 || v.abs() < 1e-2) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}
