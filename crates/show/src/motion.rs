//! A formation's `motion`, checked: the rigid turn and drift of its hold as the planner's
//! [`Motion`], refused with the place in the file when it cannot be flown within the show's
//! limits — too fast for the speed, acceleration or yaw-rate limits, out of the geofence or
//! the altitude band, or with spare drones parked beside it.

use crate::load::{Ctx, Heading, Limits};
use crate::model::{AxisSpec, MotionSpec};
use aeroswarm_plan::{Motion, PlanLimits};
use aeroswarm_types::Vec3;
use aeroswarm_types::limits::{MAX_COORDINATE_M, MAX_TURN_RAD, MIN_SEGMENT_S};

/// What a motion is checked for: the formation (its key, name and flying points), whether
/// it has spares, its hold and its heading.
pub(crate) struct Ask<'a> {
    pub key: &'a str,
    pub name: &'a str,
    pub spec: &'a MotionSpec,
    pub pattern: &'a [Vec3],
    pub spares: bool,
    pub hold_s: f64,
    pub heading: Option<&'a Heading>,
    /// In a mixed fleet, the vehicle table and which types may take which points.
    pub vehicles: Option<(
        &'a aeroswarm_plan::fleet::Vehicles,
        &'a aeroswarm_plan::fleet::SlotGroups,
    )>,
}

/// The checked motion, or `None` with the errors reported.
pub(crate) fn check(ask: &Ask<'_>, limits: &Limits, cx: &mut Ctx<'_>) -> Option<Motion> {
    let key = format!("{}.motion", ask.key);
    let m = motion_of(ask, &key, cx)?;
    if let Err(e) = m.check() {
        cx.error(&key, format!("formation `{}`: the motion {e}", ask.name));
        return None;
    }
    let mut ok = within_limits(ask, &key, &m, limits, cx);
    ok &= within_bounds(ask, &key, &m, limits, cx);
    ok.then_some(m)
}

/// The spec as a [`Motion`]: one of `degrees`/`rate_dps`, one of `translate`/`velocity`,
/// a duration within the hold, a direction for the axis.
fn motion_of(ask: &Ask<'_>, key: &str, cx: &mut Ctx<'_>) -> Option<Motion> {
    let s = ask.spec;
    if ask.hold_s <= 0.0 {
        cx.error(
            key,
            format!(
                "formation `{}` moves during its hold: give it a `hold`",
                ask.name
            ),
        );
        return None;
    }
    if ask.spares {
        cx.error(
            key,
            format!(
                "formation `{}` has spare drones parked beside it: a moving formation flies the \
                 whole fleet (drop `drones`)",
                ask.name
            ),
        );
        return None;
    }
    let duration = s.duration.unwrap_or(ask.hold_s);
    let rest = ask.hold_s - duration;
    if !(duration.is_finite()
        && duration >= MIN_SEGMENT_S
        && (rest == 0.0 || rest >= MIN_SEGMENT_S))
    {
        cx.error(
            &format!("{key}.duration"),
            format!(
                "must be at least {MIN_SEGMENT_S} s and fit the {} s hold (all of it, or leave at \
                 least {MIN_SEGMENT_S} s still), got {duration}",
                ask.hold_s
            ),
        );
        return None;
    }
    let angle = match (s.degrees, s.rate_dps) {
        (Some(_), Some(_)) => {
            cx.error(
                &format!("{key}.rate_dps"),
                "give `degrees` or `rate_dps`, not both",
            );
            return None;
        }
        (Some(d), None) => d.to_radians(),
        (None, Some(r)) => (r * duration).to_radians(),
        (None, None) => 0.0,
    };
    if !(angle.is_finite() && angle.abs() <= MAX_TURN_RAD) {
        let field = if s.degrees.is_some() {
            "degrees"
        } else {
            "rate_dps"
        };
        cx.error(
            &format!("{key}.{field}"),
            format!(
                "must turn at most {:.0}° over the motion (MAX_TURN_RAD), got {:.1}°",
                MAX_TURN_RAD.to_degrees(),
                angle.to_degrees()
            ),
        );
        return None;
    }
    let translate = match (s.translate, s.velocity) {
        (Some(_), Some(_)) => {
            cx.error(
                &format!("{key}.velocity"),
                "give `translate` or `velocity`, not both",
            );
            return None;
        }
        (Some(t), None) => Vec3::from(t),
        (None, Some(v)) => Vec3::from(v) * duration,
        (None, None) => Vec3::zeros(),
    };
    if !(translate.iter().all(|v| v.is_finite()) && translate.abs().max() <= MAX_COORDINATE_M) {
        let field = if s.translate.is_some() {
            "translate"
        } else {
            "velocity"
        };
        cx.error(
            &format!("{key}.{field}"),
            format!("must move the formation by finite amounts within ±{MAX_COORDINATE_M} m"),
        );
        return None;
    }
    if angle == 0.0 && translate == Vec3::zeros() {
        cx.error(
            key,
            "moves nothing: give `degrees` or `rate_dps`, `translate` or `velocity`",
        );
        return None;
    }
    let axis = match s.axis {
        None => Vec3::z(),
        Some(AxisSpec::Named(a)) => {
            let mut v = Vec3::zeros();
            v[a.index()] = 1.0;
            v
        }
        Some(AxisSpec::Vector(v)) => {
            let v = Vec3::from(v);
            let n = v.norm();
            if !(n.is_finite() && n > 1e-9 && n < 1e9) {
                cx.error(
                    &format!("{key}.axis"),
                    format!("must be a direction, got {v:?}"),
                );
                return None;
            }
            v / n
        }
    };
    let centre = match s.about {
        Some(c)
            if c.iter()
                .all(|v| v.is_finite() && v.abs() <= MAX_COORDINATE_M) =>
        {
            Vec3::from(c)
        }
        Some(c) => {
            cx.error(
                &format!("{key}.about"),
                format!("must be a point within ±{MAX_COORDINATE_M} m, got {c:?}"),
            );
            return None;
        }
        None => ask.pattern.iter().sum::<Vec3>() / ask.pattern.len().max(1) as f64,
    };
    Some(Motion {
        centre,
        axis,
        angle_rad: angle,
        translate_m: translate,
        duration_s: duration,
    })
}

/// Speeds, acceleration and (for headings that face the formation) the yaw rate the motion
/// needs, against the show's limits.
fn within_limits(ask: &Ask<'_>, key: &str, m: &Motion, limits: &Limits, cx: &mut Ctx<'_>) -> bool {
    let l = PlanLimits {
        max_speed_horizontal_mps: limits.max_speed_horizontal_mps,
        max_speed_vertical_mps: limits.max_speed_vertical_mps,
        max_accel_mps2: limits.max_accel_mps2,
    };
    // In a mixed fleet each point within the slowest type that may take it.
    let shortest = match ask.vehicles {
        Some((v, g)) => {
            let slow = g.slowest(v, l);
            m.shortest_each(ask.pattern, |k| slow[usize::from(g.of_slot[k])])
        }
        None => m.shortest_s(ask.pattern, &l),
    };
    let mut ok = true;
    if shortest > m.duration_s * (1.0 + 1e-9) {
        let how = if m.angle_rad != 0.0 {
            format!(
                "turns {:.1}° (at most {:.2}°/s on average within the limits)",
                m.angle_rad.to_degrees(),
                m.angle_rad.abs().to_degrees() / shortest
            )
        } else {
            format!("moves {:.2} m", m.translate_m.norm())
        };
        cx.error_help(
            key,
            format!(
                "formation `{}` {how} in {:.2} s, but the speed and acceleration limits need at \
                 least {shortest:.2} s (the motion peaks at 15/8 of its average rate)",
                ask.name, m.duration_s
            ),
            format!(
                "lengthen the hold (or `motion.duration`) to {:.2} s, or slow the motion",
                shortest
            ),
        );
        ok = false;
    }
    let follows = matches!(
        ask.heading,
        Some(Heading::Centre(_) | Heading::Outward(_) | Heading::Travel)
    );
    let yaw = m.yaw_turn().abs();
    let rate = aeroswarm_plan::quintic::PEAK_VEL * yaw / m.duration_s;
    if follows && rate > limits.max_yaw_rate_rad_s * (1.0 + 1e-9) {
        cx.error(
            key,
            format!(
                "formation `{}` faces its drones along the formation, which turns {:.1}° in {:.2} s: \
                 their headings would turn at up to {:.1}°/s, over max_yaw_rate_deg ({:.1}°/s)",
                ask.name,
                yaw.to_degrees(),
                m.duration_s,
                rate.to_degrees(),
                limits.max_yaw_rate_rad_s.to_degrees()
            ),
        );
        ok = false;
    }
    ok
}

/// Every point's path over the motion within the geofence and the altitude band.
fn within_bounds(ask: &Ask<'_>, key: &str, m: &Motion, limits: &Limits, cx: &mut Ctx<'_>) -> bool {
    for (j, p) in ask.pattern.iter().enumerate() {
        let b = m.segment(0.0, *p).bounds();
        let ground = ask.vehicles.is_some_and(|(v, g)| g.on_ground(v, j));
        let what = if ground && !m.keeps_level() {
            Some(
                "off the ground, where its ground robot stays (turn about the vertical, no \
                  vertical drift)"
                    .to_string(),
            )
        } else if !ground && b.min.z < limits.altitude_floor_m {
            Some(format!(
                "down to z = {:.2} m, below altitude_floor ({} m)",
                b.min.z, limits.altitude_floor_m
            ))
        } else if b.max.z > limits.altitude_ceiling_m {
            Some(format!(
                "up to z = {:.2} m, above altitude_ceiling ({} m)",
                b.max.z, limits.altitude_ceiling_m
            ))
        } else if limits
            .geofence
            .is_some_and(|g| !g.contains(&b.min) || !g.contains(&b.max))
        {
            Some(format!(
                "out of the geofence (its path spans ({:.2}, {:.2}, {:.2}) to ({:.2}, {:.2}, {:.2}))",
                b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z
            ))
        } else {
            None
        };
        if let Some(what) = what {
            cx.error(
                key,
                format!(
                    "formation `{}`: the motion carries point {j} {what}",
                    ask.name
                ),
            );
            return false;
        }
    }
    // The no-fly volumes, along each path's chords less how far they stray from it.
    for (k, v) in limits.no_fly.iter().enumerate() {
        let parts = v.convex_parts();
        for (j, p) in ask.pattern.iter().enumerate() {
            let q = m.segment(0.0, *p);
            let (ss, err) = q.chords(1e-3, 4096);
            let near = ss
                .windows(2)
                .map(|w| {
                    aeroswarm_types::obstacles::path_distance(
                        &parts,
                        q.at_blend(w[0]),
                        q.at_blend(w[1]),
                    )
                    .0 - err
                })
                .fold(f64::INFINITY, f64::min);
            if near < limits.no_fly_clearance_m {
                cx.error(
                    key,
                    format!(
                        "formation `{}`: the motion carries point {j} within {:.2} m of no-fly volume \
                         {k} (`no_fly[{k}]`), closer than its clearance of {} m",
                        ask.name,
                        near.max(0.0),
                        limits.no_fly_clearance_m
                    ),
                );
                return false;
            }
        }
    }
    true
}
