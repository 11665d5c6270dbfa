//! The show file as written: serde structs that mirror the TOML/JSON layout one to one.
//!
//! These are the raw, unchecked stage. [`crate::load`] turns them into a validated [`crate::Show`].
//! The format is specified in `docs/show-format.md`.

use aeroswarm_patterns::PatternNode;
use serde::{Deserialize, Serialize};

/// The show-file format version this build reads and writes.
pub const FORMAT_VERSION: u32 = 1;

/// A whole show file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShowFile {
    /// Format version; must be [`FORMAT_VERSION`].
    pub version: u32,
    /// Title of the show.
    #[serde(default)]
    pub name: Option<String>,
    /// Number of drones in the fleet.
    pub drones: usize,
    /// Where the drones are before the first formation.
    pub start: StartSpec,
    /// Safety and performance limits.
    #[serde(default)]
    pub limits: LimitsSpec,
    /// How transitions are planned.
    #[serde(default)]
    pub planner: PlannerSpec,
    /// The formations, flown in order.
    pub formations: Vec<FormationSpec>,
    /// A mixed fleet's vehicle types (`[[vehicles]]`), in drone order: the first type's
    /// `count` drones come first. Their counts add up to `drones`. Default: one type, from
    /// `limits`.
    #[serde(default)]
    pub vehicles: Vec<VehicleSpec>,
}

/// One vehicle type of a mixed fleet. Every limit defaults to the show's `limits`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleSpec {
    /// Name, unique in the show (formations' `vehicles` name it).
    pub name: String,
    /// How many drones of this type.
    pub count: usize,
    /// `"air"` (default) or `"ground"` (a ground robot: its slots are on the ground).
    #[serde(default)]
    pub kind: VehicleKind,
    /// Centre distance it keeps from any other vehicle side by side (m); a pair keeps the
    /// larger of its two types'.
    #[serde(default)]
    pub separation: Option<f64>,
    /// Vertical distance it keeps from any other vehicle directly above or below (m): its
    /// downwash; default `separation` (or `limits.min_separation_vertical` when neither is
    /// set).
    #[serde(default)]
    pub separation_vertical: Option<f64>,
    /// Body radius (m), for pictures; default a sixth of its separation.
    #[serde(default)]
    pub body_radius: Option<f64>,
    /// Largest horizontal speed (m/s).
    #[serde(default)]
    pub max_speed_horizontal: Option<f64>,
    /// Largest vertical speed (m/s).
    #[serde(default)]
    pub max_speed_vertical: Option<f64>,
    /// Largest acceleration (m/s²).
    #[serde(default)]
    pub max_acceleration: Option<f64>,
    /// Where this type's drones start (the show's `start` places the others).
    #[serde(default)]
    pub start: Option<StartSpec>,
}

/// Whether a vehicle flies or drives.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VehicleKind {
    /// A drone.
    #[default]
    Air,
    /// A ground robot.
    Ground,
}

/// Which vehicle types may take a formation's points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(
    untagged,
    expecting = "a list with one entry per part of the pattern (a type name or a list of names), \
                 or `{ points = [...] }` with one type name per point"
)]
pub enum FormationVehiclesSpec {
    /// Per top-level part of a `union` or layer of a `stack`, the types that may take its
    /// points.
    Parts(Vec<TypeChoice>),
    /// One type per point, in the order of the pattern's points.
    Points {
        /// The type of each point.
        points: Vec<String>,
    },
}

/// One type, or any of several.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged, expecting = "a vehicle type's name or a list of names")]
pub enum TypeChoice {
    /// This type.
    One(String),
    /// Any of these.
    Any(Vec<String>),
}

impl TypeChoice {
    /// The names.
    pub fn names(&self) -> &[String] {
        match self {
            TypeChoice::One(n) => std::slice::from_ref(n),
            TypeChoice::Any(v) => v,
        }
    }
}

/// Planner settings.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerSpec {
    /// What each transition's assignment minimises; default `sum_squared`.
    #[serde(default)]
    pub objective: ObjectiveSpec,
    /// What a fixed transition duration or a cue that cannot be met safely does; default
    /// `stretch`.
    #[serde(default)]
    pub timing: TimingSpec,
    /// A beat grid (music): cues snap to its beats, and `at = { beat = N }` names one.
    #[serde(default)]
    pub beat: Option<BeatGridSpec>,
}

/// Beats at `offset + k · 60 / bpm` seconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BeatGridSpec {
    /// Beats per minute.
    pub bpm: f64,
    /// When beat 0 falls (s); default 0.
    #[serde(default)]
    pub offset: f64,
}

/// When a formation is reached: seconds, a clock time `"[h:]mm:ss[.fff]"`, or a beat of the
/// grid (`{ beat = N }`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum CueSpec {
    /// Seconds from the start of the show.
    Secs(f64),
    /// `"mm:ss.fff"` or `"h:mm:ss.fff"`.
    Clock(String),
    /// Beat `beat` of `planner.beat`.
    Beat {
        /// The beat's index (0 at the grid's offset).
        beat: f64,
    },
}

/// A fixed `transition` the planner cannot fly as asked within the limits and the separation.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TimingSpec {
    /// Planned as it can be, with a warning that gives the requested and the planned duration.
    #[default]
    Stretch,
    /// An error naming the formation, the requested and the planned duration.
    Strict,
}

/// Assignment objective (see the planner's `Objective`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectiveSpec {
    /// Sum of squared distances (CAPT): straight synchronised paths that do not cross.
    #[default]
    SumSquared,
    /// Sum of distances: total distance flown (the seed's choice).
    SumDistance,
    /// The longest single flight first.
    Bottleneck,
}

/// The start layout.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum StartSpec {
    /// A grid on the ground (or at `origin`'s height), row-major from the north-west corner.
    Grid {
        /// Distance between neighbours (m).
        spacing: f64,
        /// Centre of the grid (m, ENU); default the origin.
        #[serde(default)]
        origin: Option<[f64; 3]>,
        /// Drones per row; default `ceil(sqrt(n))`.
        #[serde(default)]
        columns: Option<u32>,
    },
    /// The seed demo's random start: a normal scatter of `sigma` metres around `centre`, heights
    /// folded to at least `min_altitude`. Deterministic in `seed`.
    Random {
        /// Seed of the generator.
        seed: u64,
        /// Standard deviation per axis (m); default 5 as in the seed.
        #[serde(default)]
        sigma: Option<f64>,
        /// Centre of the scatter (m); default the origin.
        #[serde(default)]
        centre: Option<[f64; 3]>,
        /// Height added to `|z|` (m); default 5 as in the seed.
        #[serde(default)]
        min_altitude: Option<f64>,
    },
    /// Positions from a CSV (`x,y,z`) or JSON file, one per drone in drone order.
    File {
        /// Path relative to the show file.
        file: String,
    },
}

/// Limits; every field has a default fitting a typical outdoor show.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LimitsSpec {
    /// Smallest allowed centre-to-centre distance between drones (m); default 3.
    pub min_separation: f64,
    /// Smallest vertical distance between drones directly above each other (m), for
    /// downwash-aware separation (an ellipsoid taller than wide); default `min_separation`.
    pub min_separation_vertical: Option<f64>,
    /// Largest horizontal speed (m/s); default 10.
    pub max_speed_horizontal: f64,
    /// Largest vertical speed (m/s); default 2.
    pub max_speed_vertical: f64,
    /// Largest acceleration magnitude (m/s²); default 4.
    pub max_acceleration: f64,
    /// Lowest altitude a formation may use (m above the origin); default 2.
    pub altitude_floor: f64,
    /// Highest altitude anything may reach (m); default 120.
    pub altitude_ceiling: f64,
    /// Box nothing may leave; default none.
    pub geofence: Option<GeofenceSpec>,
    /// Obstacles and no-fly volumes (`[[limits.no_fly]]`: `kind = "box"`, `"sphere"`,
    /// `"cylinder"` or `"prism"`); default none.
    pub no_fly: Vec<aeroswarm_types::obstacles::Obstacle>,
    /// Distance every drone's centre keeps from a no-fly volume's surface (m); default half
    /// `min_separation`.
    pub no_fly_clearance: Option<f64>,
    /// Largest yaw rate of the formations' headings (degrees per second); default 45 (PX4's
    /// `MPC_YAWRAUTO_MAX` default). Used only when a formation sets a heading.
    pub max_yaw_rate_deg: f64,
}

impl Default for LimitsSpec {
    fn default() -> Self {
        LimitsSpec {
            min_separation: 3.0,
            min_separation_vertical: None,
            max_speed_horizontal: 10.0,
            max_speed_vertical: 2.0,
            max_acceleration: 4.0,
            altitude_floor: 2.0,
            altitude_ceiling: 120.0,
            geofence: None,
            no_fly: Vec::new(),
            no_fly_clearance: None,
            max_yaw_rate_deg: 45.0,
        }
    }
}

/// An axis-aligned geofence.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeofenceSpec {
    /// South-west-bottom corner (m, ENU).
    pub min: [f64; 3],
    /// North-east-top corner (m, ENU).
    pub max: [f64; 3],
}

/// Seconds, or `"auto"` for the shortest duration the limits allow.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Duration {
    /// A fixed duration (s).
    Secs(f64),
    /// The shortest duration the limits allow.
    Auto,
}

impl Serialize for Duration {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Duration::Secs(v) => s.serialize_f64(*v),
            Duration::Auto => s.serialize_str("auto"),
        }
    }
}

impl<'de> Deserialize<'de> for Duration {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Duration;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a number of seconds or \"auto\"")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Duration, E> {
                Ok(Duration::Secs(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Duration, E> {
                Ok(Duration::Secs(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Duration, E> {
                Ok(Duration::Secs(v as f64))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Duration, E> {
                if v == "auto" {
                    Ok(Duration::Auto)
                } else {
                    Err(E::invalid_value(serde::de::Unexpected::Str(v), &self))
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// Where a formation's pattern is put in the world.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlacementSpec {
    /// Position of the pattern's origin (m, ENU); default `[0, 0, 0]`.
    #[serde(default)]
    pub centre: Option<[f64; 3]>,
    /// Rotation about z (rad).
    #[serde(default)]
    pub yaw: Option<f64>,
    /// Rotation about y (rad).
    #[serde(default)]
    pub pitch: Option<f64>,
    /// Rotation about x (rad).
    #[serde(default)]
    pub roll: Option<f64>,
    /// `yaw` in degrees.
    #[serde(default)]
    pub yaw_deg: Option<f64>,
    /// `pitch` in degrees.
    #[serde(default)]
    pub pitch_deg: Option<f64>,
    /// `roll` in degrees.
    #[serde(default)]
    pub roll_deg: Option<f64>,
    /// Uniform scale (> 0); default 1.
    #[serde(default)]
    pub scale: Option<f64>,
}

/// One formation of the sequence.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FormationSpec {
    /// Name shown in reports and viewers; default `formation N`.
    #[serde(default)]
    pub name: Option<String>,
    /// What the drones draw.
    pub pattern: PatternNode,
    /// Where it is drawn.
    #[serde(default)]
    pub placement: PlacementSpec,
    /// Time to fly here from the previous formation (s, or `"auto"`).
    pub transition: Duration,
    /// Time to hold the formation (s); default 0.
    #[serde(default)]
    pub hold: Option<f64>,
    /// When the drones arrive (the cue): the hold before is lengthened to meet it.
    #[serde(default)]
    pub at: Option<CueSpec>,
    /// One colour for every drone, `#rrggbb`.
    #[serde(default)]
    pub color: Option<String>,
    /// One colour per drone, `#rrggbb`, in the order of the pattern's points.
    #[serde(default)]
    pub colors: Option<Vec<String>>,
    /// Colours by position along an axis of the placed formation (instead of `color` or
    /// `colors`).
    #[serde(default)]
    pub gradient: Option<GradientSpec>,
    /// Colours sampled from a PNG laid over the pattern's own plane (instead of `color`,
    /// `colors` or `gradient`).
    #[serde(default)]
    pub image: Option<ImageColorsSpec>,
    /// How the lights change during the transition here, and effects during the hold.
    #[serde(default)]
    pub light: Option<LightSpec>,
    /// How many of the fleet fly this formation (1 ≤ drones ≤ the fleet); default all. The
    /// others hover in parking slots (`spares`), and the assignment chooses who parks.
    #[serde(default)]
    pub drones: Option<usize>,
    /// Where the drones that do not fly this formation wait.
    #[serde(default)]
    pub spares: Option<SparesSpec>,
    /// Where the drones face while they fly here and hold: a yaw (rad, ENU: 0 east, π/2
    /// north), `"centre"` (towards the formation's centre), `"outward"` or `"travel"` (the
    /// direction they fly here); default: keep the heading they have.
    #[serde(default)]
    pub heading: Option<HeadingSpec>,
    /// A fixed heading in degrees (ENU: 0 east, 90 north), instead of `heading`.
    #[serde(default)]
    pub heading_deg: Option<f64>,
    /// How the formation moves during its hold, as one rigid body: a turn about an axis
    /// and a drift.
    #[serde(default)]
    pub motion: Option<MotionSpec>,
    /// In a mixed fleet, which vehicle types may take which points; default: every flying type
    /// any point.
    #[serde(default)]
    pub vehicles: Option<FormationVehiclesSpec>,
}

/// A formation's `motion`: over the first `duration` of the hold (default all of it) the
/// formation turns about `axis` through `about` by `degrees` (or at `rate_dps` on average)
/// and moves by `translate` (or at `velocity` on average), starting and ending at rest.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionSpec {
    /// The turn's axis: `"x"`, `"y"`, `"z"` (default) or a direction `[x, y, z]`.
    #[serde(default)]
    pub axis: Option<AxisSpec>,
    /// How far it turns (degrees, counter-clockwise seen from the axis' tip).
    #[serde(default)]
    pub degrees: Option<f64>,
    /// Or its average turn rate (degrees per second).
    #[serde(default)]
    pub rate_dps: Option<f64>,
    /// A point of the axis (m, ENU); default the formation's centre.
    #[serde(default)]
    pub about: Option<[f64; 3]>,
    /// How far it moves (m, ENU).
    #[serde(default)]
    pub translate: Option<[f64; 3]>,
    /// Or its average velocity (m/s, ENU).
    #[serde(default)]
    pub velocity: Option<[f64; 3]>,
    /// How long the motion takes (s); default the whole hold.
    #[serde(default)]
    pub duration: Option<f64>,
}

/// An axis by name or as a direction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged, expecting = "\"x\", \"y\", \"z\" or a direction [x, y, z]")]
pub enum AxisSpec {
    /// A world axis.
    Named(Axis),
    /// A direction (normalised).
    Vector([f64; 3]),
}

/// A formation's `heading`: a yaw in radians, or a rule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(
    untagged,
    expecting = "a yaw in radians, or \"centre\", \"outward\" or \"travel\""
)]
pub enum HeadingSpec {
    /// A fixed yaw (rad, ENU).
    Yaw(f64),
    /// A rule.
    Face(Face),
}

/// Where every drone faces, by a rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Face {
    /// Towards the formation's centre (the mean of its points), horizontally.
    #[serde(alias = "center")]
    Centre,
    /// Away from the formation's centre.
    Outward,
    /// The direction the drone flies to the formation.
    Travel,
}

/// An axis of the world frame (ENU).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// East.
    #[default]
    X,
    /// North.
    Y,
    /// Up.
    Z,
}

impl Axis {
    /// The coordinate index (0, 1, 2).
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }
}

/// Colours from `from` at the formation's lowest coordinate along `axis` to `to` at its highest.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GradientSpec {
    /// The axis (`x`, `y` or `z`).
    pub axis: Axis,
    /// Colour at the low end, `#rrggbb`.
    pub from: String,
    /// Colour at the high end, `#rrggbb`.
    pub to: String,
}

/// Colours from the pixels of a PNG image, laid over the pattern's own x–y plane (before
/// `placement` moves it: the pattern's x to the right of the image, its y up the image), so an
/// upright or turned formation keeps the picture the right way round.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImageColorsSpec {
    /// Path of the PNG file, relative to the show file.
    pub path: String,
    /// Width of the image on the pattern (m), centred on the pattern's origin, as a `logo` of
    /// that width lies; default: the image stretched over the points' extent.
    #[serde(default)]
    pub width: Option<f64>,
}

/// How the colours change while the drones fly to a formation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LightTransition {
    /// The new colours as the transition starts.
    #[default]
    Step,
    /// A linear fade over the transition.
    Fade,
    /// A fade eased in and out (smoothstep) over the transition.
    Ease,
    /// The old colours until the drones arrive, then the new ones.
    Hold,
}

/// A formation's light program.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightSpec {
    /// How the colours change during the transition; default `step`.
    #[serde(default)]
    pub transition: LightTransition,
    /// Effects during the hold, in time order, none overlapping.
    #[serde(default)]
    pub effects: Vec<EffectSpec>,
}

/// What an effect does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EffectKind {
    /// The effect's colour and the formation's alternate, half a period each.
    Blink,
    /// A smooth swing to the effect's colour and back, once per period.
    Pulse,
    /// A band of the effect's colour crosses the formation along `axis`.
    Sweep,
}

/// One timed effect of a formation's hold.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EffectSpec {
    /// `blink`, `pulse` or `sweep`.
    pub kind: EffectKind,
    /// When it starts, after the drones arrive (s); default 0.
    #[serde(default)]
    pub start: f64,
    /// How long it lasts (s); it must end within the hold.
    pub duration: f64,
    /// Its colour, `#rrggbb`.
    pub color: String,
    /// Blink or pulse period (s); default 1.
    #[serde(default)]
    pub period: Option<f64>,
    /// Sweep axis; default `x`.
    #[serde(default)]
    pub axis: Option<Axis>,
    /// Sweep band width (m); default 2.
    #[serde(default)]
    pub width: Option<f64>,
}

/// The parking layer for drones a formation does not use: a horizontal grid with its lights
/// off, below the formation (or above it when the floor is in the way) unless placed.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SparesSpec {
    /// Centre of the parking grid (m, ENU); default under the formation's centre.
    #[serde(default)]
    pub centre: Option<[f64; 3]>,
    /// Spacing of the parking grid (m); default 1.5 × `min_separation`, which lets straight
    /// synchronised transitions in and out satisfy CAPT's separation condition.
    #[serde(default)]
    pub spacing: Option<f64>,
}
