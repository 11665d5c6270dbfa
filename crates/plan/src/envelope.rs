//! The safety envelope: everything a plan must keep — the separation (sphere or downwash
//! ellipsoid), speed and acceleration limits, the geofence, the altitude ceiling and floor, and
//! the ground a show takes off from.
//!
//! One type from the show file to the vehicles: the planner plans within it, the certificate
//! checks against it (and records it), gap-fill replans within it, and the simulator, viewer
//! and ROS 2 controller read their limits from it. It is built from a show in one place
//! (`aeroswarm-mission`) and read back from a plan folder's files only after [`Envelope::check`].

use crate::timeline::PlanLimits;
use aeroswarm_types::{Aabb, Separation, Vec3};
use serde::{Deserialize, Serialize};

/// What a plan keeps and its certificate checks against.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Envelope {
    /// Pairwise separation.
    pub separation: Separation,
    /// Largest horizontal speed (m/s).
    pub max_speed_horizontal_mps: f64,
    /// Largest vertical speed (m/s).
    pub max_speed_vertical_mps: f64,
    /// Largest acceleration (m/s²).
    pub max_accel_mps2: f64,
    /// Box nothing may leave.
    pub geofence: Option<Aabb>,
    /// Highest altitude (m); `+∞` (written `null`) for none.
    #[serde(deserialize_with = "null_is_infinite")]
    pub altitude_ceiling_m: f64,
    /// Ground level (m): a drone at rest on the ground before its first move or after its
    /// last is parked, and a pair of two parked drones is not checked (ground grids are denser
    /// than the flying separation); a pair with one drone parked is. The certificate never
    /// takes the ground above the plan's own floor (its lowest point), so no value here can
    /// exempt a drone in the air. `None`: every pair is checked all the time.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground_z_m: Option<f64>,
    /// Lowest altitude a repair may route through (m). A planning bound, not a safety limit:
    /// takeoff and landing pass below it, so the certificate does not check it, and
    /// `trajectories.json` does not carry it (`plan.json` does).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub altitude_floor_m: Option<f64>,
    /// Volumes no drone may come within a clearance of (obstacles, no-fly zones).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub no_fly: Option<NoFly>,
    /// Largest yaw rate of a planned heading (rad/s), when the plan carries headings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_yaw_rate_rad_s: Option<f64>,
    /// A mixed fleet's vehicle types and the type of each drone ([`crate::fleet`]): per-pair
    /// separations and per-drone limits on top of the fleet-wide ones above.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vehicles: Option<crate::fleet::Vehicles>,
}

/// Obstacles and no-fly volumes, and how far every drone's centre stays from their surfaces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoFly {
    /// Smallest distance of a drone's centre from any volume's surface (m).
    pub clearance_m: f64,
    /// The volumes.
    pub volumes: Vec<aeroswarm_types::obstacles::Obstacle>,
}

impl Envelope {
    /// `separation` and `limits` with nothing else bounded: no geofence, no ceiling, no floor,
    /// no ground.
    pub fn new(separation: Separation, limits: PlanLimits) -> Self {
        Envelope {
            separation,
            max_speed_horizontal_mps: limits.max_speed_horizontal_mps,
            max_speed_vertical_mps: limits.max_speed_vertical_mps,
            max_accel_mps2: limits.max_accel_mps2,
            geofence: None,
            altitude_ceiling_m: f64::INFINITY,
            ground_z_m: None,
            altitude_floor_m: None,
            no_fly: None,
            max_yaw_rate_rad_s: None,
            vehicles: None,
        }
    }

    /// These limits inside `geofence` (replacing any other; the ceiling is left as it is).
    pub fn within(self, geofence: Aabb) -> Self {
        Envelope {
            geofence: Some(geofence),
            ..self
        }
    }

    /// These limits with another separation.
    pub fn with_separation(self, separation: Separation) -> Self {
        Envelope { separation, ..self }
    }

    /// These limits with every separation (the envelope's and, in a mixed fleet, each type's)
    /// times `k`: what a plan must keep for pieces that stray from it (`k ≥ 1`).
    pub fn separations_scaled_by(&self, k: f64) -> Envelope {
        let mut e = self.clone().with_separation(self.separation.scaled_by(k));
        if let Some(v) = e.vehicles.as_mut() {
            for t in &mut v.types {
                t.separation = t.separation.scaled_by(k);
            }
        }
        e
    }

    /// The speed and acceleration limits, as the quintic timing takes them.
    pub fn plan_limits(&self) -> PlanLimits {
        PlanLimits {
            max_speed_horizontal_mps: self.max_speed_horizontal_mps,
            max_speed_vertical_mps: self.max_speed_vertical_mps,
            max_accel_mps2: self.max_accel_mps2,
        }
    }

    /// Drone `d`'s speed and acceleration limits: its type's in a mixed fleet.
    pub fn limits_of(&self, d: usize) -> PlanLimits {
        match &self.vehicles {
            Some(v) if d < v.of_drone.len() => v.type_of(d).plan_limits(),
            _ => self.plan_limits(),
        }
    }

    /// The smallest speed and acceleration limits of any drone (its type's in a mixed fleet):
    /// what a motion the whole formation flies together must keep.
    pub fn slowest_limits(&self) -> PlanLimits {
        let mut l = self.plan_limits();
        if let Some(v) = &self.vehicles {
            for t in &v.types {
                l.max_speed_horizontal_mps =
                    l.max_speed_horizontal_mps.min(t.max_speed_horizontal_mps);
                l.max_speed_vertical_mps = l.max_speed_vertical_mps.min(t.max_speed_vertical_mps);
                l.max_accel_mps2 = l.max_accel_mps2.min(t.max_accel_mps2);
            }
        }
        l
    }

    /// The separation drones `a` and `b` keep: their types' in a mixed fleet.
    pub fn pair_separation(&self, a: usize, b: usize) -> Separation {
        match &self.vehicles {
            Some(v) if a.max(b) < v.of_drone.len() => v.pair(a, b),
            _ => self.separation,
        }
    }

    /// Whether drone `d` is a ground robot.
    pub fn is_ground(&self, d: usize) -> bool {
        self.vehicles
            .as_ref()
            .is_some_and(|v| d < v.of_drone.len() && v.type_of(d).ground)
    }

    /// These limits for a plan of the drones `ids` (indices into this envelope's fleet, in the
    /// new plan's order, as a gap-fill's `original_ids`): a mixed fleet's table follows them.
    pub fn for_drones(&self, ids: &[usize]) -> Envelope {
        Envelope {
            vehicles: self.vehicles.as_ref().map(|v| {
                v.subset(
                    &ids.iter()
                        .copied()
                        .filter(|&d| d < v.of_drone.len())
                        .collect::<Vec<_>>(),
                )
            }),
            ..self.clone()
        }
    }

    /// Where repairs may take drones: the geofence (unbounded without one) between the
    /// altitude floor and the ceiling; `None` when none of the three bounds anything.
    pub fn repair_bounds(&self) -> Option<Aabb> {
        if self.geofence.is_none()
            && self.altitude_floor_m.is_none()
            && self.altitude_ceiling_m == f64::INFINITY
        {
            return None;
        }
        let far = f64::MAX / 4.0;
        let mut b = self.geofence.unwrap_or(Aabb {
            min: Vec3::new(-far, -far, -far),
            max: Vec3::new(far, far, far),
        });
        if let Some(floor) = self.altitude_floor_m {
            b.min.z = b.min.z.max(floor);
        }
        b.max.z = b.max.z.min(self.altitude_ceiling_m);
        Some(b)
    }

    /// The part the certificate checks (and `trajectories.json` records): without the floor.
    pub fn certified_part(&self) -> Envelope {
        Envelope {
            altitude_floor_m: None,
            ..self.clone()
        }
    }
}

/// A limit that cannot be certified against: which field and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`limits.{field}`: {message}")]
pub struct LimitError {
    /// The field, as in `trajectories.json` (`separation.horizontal_m`).
    pub field: &'static str,
    /// What is wrong, with the limit it breaks.
    pub message: String,
}

impl Envelope {
    /// Checks every limit against [`aeroswarm_types::limits`]: separations within
    /// [`MIN_SEPARATION_M`](aeroswarm_types::limits::MIN_SEPARATION_M)`..=`
    /// [`MAX_SEPARATION_M`](aeroswarm_types::limits::MAX_SEPARATION_M), speeds and the
    /// acceleration positive and finite, the geofence finite with `min ≤ max`, the ground finite;
    /// the ceiling may be `+∞` (no ceiling) but not NaN.
    pub fn check(&self) -> Result<(), LimitError> {
        use aeroswarm_types::limits::*;
        let err = |field, message: String| Err(LimitError { field, message });
        for (field, v) in [
            ("separation.horizontal_m", self.separation.horizontal_m),
            ("separation.vertical_m", self.separation.vertical_m),
        ] {
            if !(MIN_SEPARATION_M..=MAX_SEPARATION_M).contains(&v) {
                return err(
                    field,
                    format!("must be within [{MIN_SEPARATION_M}, {MAX_SEPARATION_M}] m, got {v}"),
                );
            }
        }
        for (field, v, max) in [
            (
                "max_speed_horizontal_mps",
                self.max_speed_horizontal_mps,
                MAX_SPEED_MPS,
            ),
            (
                "max_speed_vertical_mps",
                self.max_speed_vertical_mps,
                MAX_SPEED_MPS,
            ),
            ("max_accel_mps2", self.max_accel_mps2, MAX_ACCEL_MPS2),
        ] {
            if !(v > 0.0 && v <= max) {
                return err(field, format!("must be within (0, {max}], got {v}"));
            }
        }
        if let Some(g) = &self.geofence {
            for (field, c) in [("geofence.min", &g.min), ("geofence.max", &g.max)] {
                if c.iter().any(|v| !within_abs(*v, MAX_COORDINATE_M)) {
                    return err(
                        field,
                        format!("coordinates must be finite and within ±{MAX_COORDINATE_M} m"),
                    );
                }
            }
            if (0..3).any(|i| g.min[i] > g.max[i]) {
                return err("geofence", "`min` must not exceed `max` on any axis".into());
            }
        }
        if self.altitude_ceiling_m.is_nan() {
            return err("altitude_ceiling_m", "must be a number".into());
        }
        if let Some(nf) = &self.no_fly {
            if !(nf.clearance_m.is_finite()
                && nf.clearance_m > 0.0
                && nf.clearance_m <= MAX_SEPARATION_M)
            {
                return err(
                    "no_fly.clearance_m",
                    format!(
                        "must be within (0, {MAX_SEPARATION_M}] m, got {}",
                        nf.clearance_m
                    ),
                );
            }
            if nf.volumes.len() > MAX_NO_FLY {
                return err(
                    "no_fly.volumes",
                    format!(
                        "at most {MAX_NO_FLY} (MAX_NO_FLY), got {}",
                        nf.volumes.len()
                    ),
                );
            }
            if let Some(m) = nf.volumes.iter().find_map(|v| v.check().err()) {
                return err("no_fly.volumes", m);
            }
        }
        if let Some(w) = self.max_yaw_rate_rad_s
            && !(w > 0.0 && w <= MAX_YAW_RATE_RAD_S)
        {
            return err(
                "max_yaw_rate_rad_s",
                format!("must be within (0, {MAX_YAW_RATE_RAD_S}] rad/s, got {w}"),
            );
        }
        if let Some(v) = &self.vehicles {
            v.check(&self.separation, &self.plan_limits(), v.of_drone.len())
                .map_err(|message| LimitError {
                    field: "vehicles",
                    message,
                })?;
            if v.has_ground() && self.ground_z_m.is_none() {
                return err("vehicles", "ground robots need `ground_z_m`".into());
            }
        }
        for (field, v) in [
            ("ground_z_m", self.ground_z_m),
            ("altitude_floor_m", self.altitude_floor_m),
        ] {
            if let Some(v) = v
                && !within_abs(v, MAX_COORDINATE_M)
            {
                return err(
                    field,
                    format!("must be finite and within ±{MAX_COORDINATE_M} m, got {v}"),
                );
            }
        }
        Ok(())
    }
}

/// One limit on which two descriptions of the same plan disagree.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LimitDifference {
    /// The field, as in `trajectories.json`.
    pub field: &'static str,
    /// Its value in the limits certified against.
    pub checked: String,
    /// Its value in the other description.
    pub other: String,
}

impl Envelope {
    /// Every field on which `other` (the limits in `plan.json`, the show, or those a
    /// `certificate.json` says it used) differs from these, to 1e-9 relative: a certificate
    /// says nothing about limits it was not checked against.
    pub fn differences(&self, other: &Envelope) -> Vec<LimitDifference> {
        // Equal, or both finite and within the tolerance: an infinite ceiling (`null`) never
        // agrees with a finite one.
        let same = |a: f64, b: f64| {
            a == b
                || (a.is_finite()
                    && b.is_finite()
                    && (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0))
        };
        let text = |v: Option<f64>| v.map_or("none".to_string(), |v| format!("{v}"));
        let mut out = Vec::new();
        let mut num = |field, a: f64, b: f64| {
            if !same(a, b) {
                out.push(LimitDifference {
                    field,
                    checked: text(Some(a)),
                    other: text(Some(b)),
                });
            }
        };
        num(
            "separation.horizontal_m",
            self.separation.horizontal_m,
            other.separation.horizontal_m,
        );
        num(
            "separation.vertical_m",
            self.separation.vertical_m,
            other.separation.vertical_m,
        );
        num(
            "max_speed_horizontal_mps",
            self.max_speed_horizontal_mps,
            other.max_speed_horizontal_mps,
        );
        num(
            "max_speed_vertical_mps",
            self.max_speed_vertical_mps,
            other.max_speed_vertical_mps,
        );
        num("max_accel_mps2", self.max_accel_mps2, other.max_accel_mps2);

        num(
            "altitude_ceiling_m",
            self.altitude_ceiling_m,
            other.altitude_ceiling_m,
        );
        let boxed = |g: &Option<Aabb>| {
            g.map_or("none".to_string(), |g| {
                format!(
                    "[{}, {}, {}]..[{}, {}, {}]",
                    g.min.x, g.min.y, g.min.z, g.max.x, g.max.y, g.max.z
                )
            })
        };
        let fences_agree = match (&self.geofence, &other.geofence) {
            (None, None) => true,
            (Some(a), Some(b)) => {
                (0..3).all(|i| same(a.min[i], b.min[i]) && same(a.max[i], b.max[i]))
            }
            _ => false,
        };
        if !fences_agree {
            out.push(LimitDifference {
                field: "geofence",
                checked: boxed(&self.geofence),
                other: boxed(&other.geofence),
            });
        }
        let yaw_rates_agree = match (self.max_yaw_rate_rad_s, other.max_yaw_rate_rad_s) {
            (None, None) => true,
            (Some(a), Some(b)) => same(a, b),
            _ => false,
        };
        if !yaw_rates_agree {
            out.push(LimitDifference {
                field: "max_yaw_rate_rad_s",
                checked: text(self.max_yaw_rate_rad_s),
                other: text(other.max_yaw_rate_rad_s),
            });
        }
        let grounds_agree = match (self.ground_z_m, other.ground_z_m) {
            (None, None) => true,
            (Some(a), Some(b)) => same(a, b),
            _ => false,
        };
        if !grounds_agree {
            out.push(LimitDifference {
                field: "ground_z_m",
                checked: text(self.ground_z_m),
                other: text(other.ground_z_m),
            });
        }
        // The vehicle table compared exactly, as written, like the volumes; said by its first
        // difference (a type's values, or a drone's type).
        if self.vehicles != other.vehicles {
            let (checked, other) = vehicles_difference(&self.vehicles, &other.vehicles);
            out.push(LimitDifference {
                field: "vehicles",
                checked,
                other,
            });
        }
        // The volumes compared exactly, as written: a certificate of other volumes says
        // nothing about these.
        if self.no_fly != other.no_fly {
            let show =
                |n: &Option<NoFly>| n.as_ref().map_or("none".to_string(), |n| format!("{n:?}"));
            out.push(LimitDifference {
                field: "no_fly",
                checked: show(&self.no_fly),
                other: show(&other.no_fly),
            });
        }
        out
    }
}

/// The first place two vehicle tables differ, as each says it: the number of types, a
/// type's values, or a drone's type.
fn vehicles_difference(
    a: &Option<crate::fleet::Vehicles>,
    b: &Option<crate::fleet::Vehicles>,
) -> (String, String) {
    use crate::fleet::{VehicleType, Vehicles};
    let kind = |t: &VehicleType| {
        format!(
            "`{}`: separation {}, body {} m, {}/{} m/s, {} m/s²{}",
            t.name,
            t.separation,
            t.body_radius_m,
            t.max_speed_horizontal_mps,
            t.max_speed_vertical_mps,
            t.max_accel_mps2,
            if t.ground { ", ground" } else { "" }
        )
    };
    let whole = |v: &Vehicles| {
        let names: Vec<String> = v
            .types
            .iter()
            .zip(v.counts())
            .map(|(t, c)| format!("{c} {}", t.name))
            .collect();
        format!("{} types ({})", v.types.len(), names.join(", "))
    };
    let of = |v: &Vehicles, d: usize| match v.of_drone.get(d) {
        Some(&t) => match v.types.get(usize::from(t)) {
            Some(ty) => format!("drone {d} is a `{}`", ty.name),
            None => format!("drone {d} is of type {t}, which is not in the table"),
        },
        None => format!("no drone {d} ({} drones)", v.of_drone.len()),
    };
    match (a, b) {
        (Some(x), Some(y)) => {
            if x.types.len() != y.types.len() {
                return (whole(x), whole(y));
            }
            if let Some(k) = (0..x.types.len()).find(|&k| x.types[k] != y.types[k]) {
                return (
                    format!("type {k} {}", kind(&x.types[k])),
                    format!("type {k} {}", kind(&y.types[k])),
                );
            }
            let n = x.of_drone.len().max(y.of_drone.len());
            let d = (0..n)
                .find(|&d| x.of_drone.get(d) != y.of_drone.get(d))
                .unwrap_or(0);
            (of(x, d), of(y, d))
        }
        (Some(x), None) => (whole(x), "none".into()),
        (None, Some(y)) => ("none".into(), whole(y)),
        (None, None) => ("none".into(), "none".into()),
    }
}

/// Reads a number that JSON writes as `null` when it is infinite (serde_json writes every
/// non-finite number as `null`): `null` is `+∞`.
pub(crate) fn null_is_infinite<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
}
