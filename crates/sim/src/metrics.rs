//! Per-step metrics (the seed's §7 panels and §9.2 performance monitor) and the run's report.

use serde::Serialize;

/// One row of `metrics.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct MetricRow {
    /// Time (s).
    pub t_s: f64,
    /// Mean distance of the flying drones from their references (m).
    pub formation_error_mean_m: f64,
    /// Largest such distance (m).
    pub formation_error_max_m: f64,
    /// Smallest distance between two flying drones (m).
    pub min_distance_m: f64,
    /// Mean speed of the flying drones (m/s).
    pub mean_speed_mps: f64,
    /// Energy spent by the fleet so far (J for the quadrotor; kg·m²/s³·s effort otherwise).
    pub energy_j: f64,
    /// Radio links in the communication graph.
    pub comm_links: usize,
    /// Messages delivered since the previous row.
    pub comm_delivered: u64,
    /// Messages lost since the previous row.
    pub comm_lost: u64,
    /// Bytes delivered since the previous row (each state message is
    /// [`STATE_MESSAGE_BYTES`]: id, stamp, position and velocity).
    pub comm_bytes: u64,
    /// Connected components of the flying fleet's graph.
    pub comm_components: usize,
    /// Drones whose safety filter changed their command at this step.
    pub safety_active: usize,
    /// Wall time of the control step (controllers and filter) for the whole fleet (ms).
    pub compute_ms: f64,
    /// Drones still flying the show.
    pub flying: usize,
    /// Smallest clearance of a flying drone from an obstacle surface (m; infinite without
    /// obstacles).
    pub obstacle_clearance_m: f64,
}

/// Size of one state message on the mesh: a u32 id, an f64 stamp, position and velocity as
/// six f64 (the payload of a ROS 2 `PoseStamped` + `Twist` pair is larger; this is the floor).
pub const STATE_MESSAGE_BYTES: u64 = 4 + 8 + 6 * 8;

/// The names of `metrics.csv`'s columns, in order.
pub const COLUMNS: [&str; 15] = [
    "t",
    "formation_error_mean_m",
    "formation_error_max_m",
    "min_distance_m",
    "mean_speed_mps",
    "energy_j",
    "comm_links",
    "comm_delivered",
    "comm_lost",
    "comm_bytes",
    "comm_components",
    "safety_active",
    "compute_ms",
    "flying",
    "obstacle_clearance_m",
];

impl MetricRow {
    /// The row as CSV fields in [`COLUMNS`] order.
    pub fn csv(&self) -> String {
        format!(
            "{:.3},{:.6},{:.6},{:.6},{:.6},{:.3},{},{},{},{},{},{},{:.4},{},{:.6}",
            self.t_s,
            self.formation_error_mean_m,
            self.formation_error_max_m,
            self.min_distance_m,
            self.mean_speed_mps,
            self.energy_j,
            self.comm_links,
            self.comm_delivered,
            self.comm_lost,
            self.comm_bytes,
            self.comm_components,
            self.safety_active,
            self.compute_ms,
            self.flying,
            self.obstacle_clearance_m
        )
    }
}

/// Mean, standard deviation, minimum and maximum of a series.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Stats {
    /// Mean.
    pub mean: f64,
    /// Population standard deviation.
    pub std: f64,
    /// Minimum.
    pub min: f64,
    /// Maximum.
    pub max: f64,
}

impl Stats {
    /// Of the finite values of `v`; `None` when there are none.
    pub fn of(v: impl Iterator<Item = f64>) -> Option<Stats> {
        let xs: Vec<f64> = v.filter(|x| x.is_finite()).collect();
        if xs.is_empty() {
            return None;
        }
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n;
        Some(Stats {
            mean,
            std: var.sqrt(),
            min: xs.iter().copied().fold(f64::INFINITY, f64::min),
            max: xs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        })
    }
}

/// What happened when a drone failed.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct FailureEvent {
    /// The drone.
    pub drone: usize,
    /// When (s).
    pub at_s: f64,
    /// `fall` or `land`.
    pub mode: String,
    /// What the gap-fill did.
    pub gapfill: GapFillOutcome,
}

/// What the gap-fill did when a drone failed.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum GapFillOutcome {
    /// Gap-fill is off: the drone's slot stays empty.
    Off,
    /// The drone was not in the plan any more (an earlier replan had dropped it).
    NotInPlan,
    /// The rest of the show was replanned from `from_s` and certified against the envelope
    /// (geofence and ceiling included); `certified` false with the count when it is not.
    Replanned {
        /// When the new plan takes over (s).
        from_s: f64,
        /// Whether the new plan is certified.
        certified: bool,
        /// Its violations (0 when certified).
        violations: usize,
    },
    /// No replan could be made; the slot stays empty.
    Failed {
        /// Why.
        reason: String,
    },
}

impl std::fmt::Display for GapFillOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            GapFillOutcome::Off => write!(f, "gap-fill off"),
            GapFillOutcome::NotInPlan => write!(f, "not in the plan"),
            GapFillOutcome::Replanned {
                from_s,
                certified: true,
                ..
            } => write!(f, "replanned from {from_s:.2} s, certified"),
            GapFillOutcome::Replanned {
                from_s, violations, ..
            } => write!(
                f,
                "replanned from {from_s:.2} s, NOT certified ({violations} violations)"
            ),
            GapFillOutcome::Failed { reason } => write!(f, "no replan: {reason}"),
        }
    }
}

/// The closest approach of the run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Closest {
    /// Centre distance of the pair with the smallest clearance (m); for a sphere the smallest
    /// distance. Infinite (written `null`) when fewer than two drones flew.
    #[serde(deserialize_with = "null_is_infinite")]
    pub distance_m: f64,
    /// Their clearance in the show's separation (≥ 1 kept; a pair one above the other inside
    /// a downwash ellipsoid is below 1 even when farther apart than `horizontal_m`).
    #[serde(deserialize_with = "null_is_infinite")]
    pub clearance: f64,
    /// When (s).
    pub t_s: f64,
    /// The pair.
    pub drones: [usize; 2],
}

/// `report.json`.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Report {
    /// Fleet size.
    pub drones: usize,
    /// Steps simulated.
    pub steps: u64,
    /// Step (s).
    pub dt_s: f64,
    /// Simulated time (s).
    pub duration_s: f64,
    /// Wall time of the run (s).
    pub wall_s: f64,
    /// Drone-steps per wall second.
    pub drone_steps_per_s: f64,
    /// Model, controller, filter, seed.
    pub setup: serde_json::Value,
    /// The separation the show asks for (sphere or downwash ellipsoid).
    pub separation: aeroswarm_types::Separation,
    /// Closest approach between flying drones.
    pub closest: Closest,
    /// Whether the flying drones always kept the separation (clearance ≥ 1).
    pub separation_kept: bool,
    /// Statistics of every metric column (the seed's performance monitor).
    pub metrics: std::collections::BTreeMap<String, Stats>,
    /// Largest formation error at the end of the run (m).
    pub final_error_max_m: f64,
    /// Failures and what the gap-fill did.
    pub failures: Vec<FailureEvent>,
    /// Leader–follower: `(time s, new leader)` each time a lost leader was replaced.
    pub promotions: Vec<(f64, usize)>,
    /// A mixed fleet's metrics per vehicle type (`closest` is then each pair in its own
    /// separation).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub types: Vec<TypeMetrics>,
}

/// One vehicle type's share of a run.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct TypeMetrics {
    /// The type's name.
    pub name: String,
    /// How many drones of it flew.
    pub drones: usize,
    /// The closest approach of a pair with one of its drones, in the pair's own separation,
    /// below a clearance of 2 (`clearance` infinite when none came that close).
    pub closest: Closest,
    /// Its largest formation error over the run (m).
    pub error_max_m: f64,
    /// Its largest formation error at the end (m).
    pub final_error_max_m: f64,
}

/// A named numeric column of [`MetricRow`].
type Column = (&'static str, fn(&MetricRow) -> f64);

/// The report's per-column statistics of `rows`.
pub fn column_stats(rows: &[MetricRow]) -> std::collections::BTreeMap<String, Stats> {
    let cols: [Column; 14] = [
        ("formation_error_mean_m", |r| r.formation_error_mean_m),
        ("formation_error_max_m", |r| r.formation_error_max_m),
        ("min_distance_m", |r| r.min_distance_m),
        ("mean_speed_mps", |r| r.mean_speed_mps),
        ("energy_j", |r| r.energy_j),
        ("comm_links", |r| r.comm_links as f64),
        ("comm_delivered", |r| r.comm_delivered as f64),
        ("comm_lost", |r| r.comm_lost as f64),
        ("comm_bytes", |r| r.comm_bytes as f64),
        ("comm_components", |r| r.comm_components as f64),
        ("safety_active", |r| r.safety_active as f64),
        ("compute_ms", |r| r.compute_ms),
        ("flying", |r| r.flying as f64),
        ("obstacle_clearance_m", |r| r.obstacle_clearance_m),
    ];
    cols.iter()
        .filter_map(|(name, f)| Stats::of(rows.iter().map(f)).map(|s| (name.to_string(), s)))
        .collect()
}

/// JSON writes an infinite number as `null`; read back, `null` is `+∞`.
fn null_is_infinite<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(<Option<f64> as serde::Deserialize>::deserialize(d)?.unwrap_or(f64::INFINITY))
}
