//! A mixed fleet in the show file: the `[[vehicles]]` types, where each type starts, and
//! which types may take which points of a formation (`vehicles` of a formation), checked with
//! `file:line:column` like every other key.

use crate::load::{Ctx, Limits};
use crate::model::{FormationSpec, FormationVehiclesSpec, ShowFile, StartSpec, VehicleKind};
use aeroswarm_plan::fleet::{MAX_VEHICLE_TYPES, SlotGroups, VehicleType, Vehicles};
use aeroswarm_types::{Separation, Vec3};

/// The vehicle table of a show as written (no checks: [`check_vehicles`] makes sure the values
/// are usable), `None` without `[[vehicles]]`. Drones are numbered type by type, in the file's
/// order. Shared by the loader and the mission layer's envelope, so both see the same table.
pub fn vehicles_of(raw: &ShowFile) -> Option<Vehicles> {
    if raw.vehicles.is_empty() {
        return None;
    }
    let l = &raw.limits;
    let base_v = l.min_separation_vertical.unwrap_or(l.min_separation);
    let types = raw
        .vehicles
        .iter()
        .map(|v| {
            let h = v.separation.unwrap_or(l.min_separation);
            let vert = v.separation_vertical.unwrap_or(h.max(base_v));
            VehicleType {
                name: v.name.clone(),
                separation: Separation {
                    horizontal_m: h,
                    vertical_m: vert,
                },
                body_radius_m: v.body_radius.unwrap_or(h / 6.0),
                max_speed_horizontal_mps: v.max_speed_horizontal.unwrap_or(l.max_speed_horizontal),
                max_speed_vertical_mps: v.max_speed_vertical.unwrap_or(l.max_speed_vertical),
                max_accel_mps2: v.max_acceleration.unwrap_or(l.max_acceleration),
                ground: v.kind == VehicleKind::Ground,
            }
        })
        .collect();
    let of_drone = raw
        .vehicles
        .iter()
        .enumerate()
        .flat_map(|(t, v)| std::iter::repeat_n(t as u16, v.count.min(raw.drones)))
        .take(raw.drones)
        .collect();
    Some(Vehicles { types, of_drone })
}

/// The ground of a show: the height its start grid stands on (it takes off and lands there);
/// none for another start.
pub fn ground_of(raw: &ShowFile) -> Option<f64> {
    match &raw.start {
        StartSpec::Grid { origin, .. } => Some(origin.map_or(0.0, |o| o[2])),
        _ => None,
    }
}

/// Checks `[[vehicles]]` against the show's limits: every type's separation at least the
/// show's, its speeds and acceleration within the show's, names unique, counts adding up to
/// the fleet. `None` without vehicles or on an error (reported).
pub(crate) fn check_vehicles(
    raw: &ShowFile,
    limits: &Limits,
    cx: &mut Ctx<'_>,
) -> Option<Vehicles> {
    use aeroswarm_types::limits::{MAX_SEPARATION_M, MIN_SPEED_MPS};
    if raw.vehicles.is_empty() {
        return None;
    }
    let errors = cx.error_count();
    if raw.vehicles.len() > MAX_VEHICLE_TYPES {
        cx.error(
            "vehicles",
            format!(
                "at most {MAX_VEHICLE_TYPES} vehicle types (MAX_VEHICLE_TYPES), got {}",
                raw.vehicles.len()
            ),
        );
        return None;
    }
    use aeroswarm_types::limits::MAX_DRONES;
    if let Some(i) = raw.vehicles.iter().position(|v| v.count > MAX_DRONES) {
        cx.error(
            &format!("vehicles[{i}].count"),
            format!(
                "at most {MAX_DRONES} drones (MAX_DRONES), got {}",
                raw.vehicles[i].count
            ),
        );
        return None;
    }
    // No overflow: at most MAX_VEHICLE_TYPES counts of at most MAX_DRONES each.
    let total: usize = raw.vehicles.iter().map(|v| v.count).sum();
    if total != raw.drones {
        cx.error(
            "vehicles",
            format!(
                "the types' counts add up to {total}, but the show has {} drones",
                raw.drones
            ),
        );
    }
    let table = vehicles_of(raw)?;
    for (i, (v, t)) in raw.vehicles.iter().zip(&table.types).enumerate() {
        let key = format!("vehicles[{i}]");
        if v.name.is_empty() || v.name.len() > 64 || v.name.contains('|') {
            cx.error(
                &format!("{key}.name"),
                "a type's name needs 1 to 64 bytes, without `|`",
            );
        } else if raw.vehicles[..i].iter().any(|o| o.name == v.name) {
            cx.error(
                &format!("{key}.name"),
                format!("`{}` names two types", v.name),
            );
        }
        if v.count == 0 {
            cx.error(&format!("{key}.count"), "a type needs at least one drone");
        }
        for (field, value, least) in [
            (
                "separation",
                t.separation.horizontal_m,
                limits.min_separation_m,
            ),
            (
                "separation_vertical",
                t.separation.vertical_m,
                limits.min_separation_vertical_m,
            ),
        ] {
            if !(value >= least && value <= MAX_SEPARATION_M) {
                cx.error_help(
                    &format!("{key}.{field}"),
                    format!(
                        "must be within [{least}, {MAX_SEPARATION_M}] m, got {value}: a type \
                         keeps at least the show's separation"
                    ),
                    "lower `limits.min_separation` (or `min_separation_vertical`) to the \
                     smallest type's",
                );
            }
        }
        let body = t.body_radius_m;
        if !(body >= 0.0 && 2.0 * body <= t.separation.horizontal_m.min(t.separation.vertical_m)) {
            cx.error(
                &format!("{key}.body_radius"),
                format!(
                    "must be within [0, {}] m (half the type's separation: two bodies must \
                     not touch at the separation), got {body}",
                    t.separation.horizontal_m.min(t.separation.vertical_m) / 2.0
                ),
            );
        }
        for (field, value, most) in [
            (
                "max_speed_horizontal",
                t.max_speed_horizontal_mps,
                limits.max_speed_horizontal_mps,
            ),
            (
                "max_speed_vertical",
                t.max_speed_vertical_mps,
                limits.max_speed_vertical_mps,
            ),
            ("max_acceleration", t.max_accel_mps2, limits.max_accel_mps2),
        ] {
            if !(value >= MIN_SPEED_MPS && value <= most) {
                cx.error(
                    &format!("{key}.{field}"),
                    format!(
                        "must be within [{MIN_SPEED_MPS}, {most}] (at most the show's \
                         `limits.{field}`), got {value}"
                    ),
                );
            }
        }
        if t.ground && ground_of(raw).is_none() {
            cx.error(
                &format!("{key}.kind"),
                "ground robots need a ground: the show's `start` must be a grid",
            );
        }
    }
    (cx.error_count() == errors).then_some(table)
}

/// Where every drone starts: the show's `start` places the drones of the types without their
/// own `start`, in drone order, and each type with one its own drones. Ground robots must start
/// on the ground.
pub(crate) fn start_positions(
    raw: &ShowFile,
    vehicles: Option<&Vehicles>,
    limits: &Limits,
    cx: &mut Ctx<'_>,
    assets: &crate::FileAssets,
) -> Option<Vec<Vec3>> {
    let n = raw.drones;
    let sep = limits.min_separation_m;
    let Some(v) = vehicles else {
        return crate::load::start_positions("start", &raw.start, n, sep, cx, assets);
    };
    let own = |t: usize| raw.vehicles[t].start.as_ref();
    let counts = v.counts();
    let shared: usize = (0..counts.len())
        .filter(|&t| own(t).is_none())
        .map(|t| counts[t])
        .sum();
    let mut common = if shared > 0 {
        crate::load::start_positions("start", &raw.start, shared, sep, cx, assets)?.into_iter()
    } else {
        Vec::new().into_iter()
    };
    let mut per_type: Vec<Option<std::vec::IntoIter<Vec3>>> = Vec::new();
    for (t, &c) in counts.iter().enumerate() {
        per_type.push(match own(t) {
            Some(s) => {
                let key = format!("vehicles[{t}].start");
                let sep_t = v.types[t].separation.horizontal_m;
                Some(crate::load::start_positions(&key, s, c, sep_t, cx, assets)?.into_iter())
            }
            None => None,
        });
    }
    let mut out = Vec::with_capacity(n);
    for &t in &v.of_drone {
        let t = usize::from(t);
        let p = match &mut per_type[t] {
            Some(it) => it.next(),
            None => common.next(),
        }?;
        out.push(p);
    }
    let ground = ground_of(raw);
    for (t, ty) in v.types.iter().enumerate() {
        let first = v.of_drone.iter().position(|&x| usize::from(x) == t);
        if let (true, Some(g), Some(d)) = (ty.ground, ground, first)
            && v.of_drone
                .iter()
                .zip(&out)
                .any(|(&x, p)| usize::from(x) == t && (p.z - g).abs() > 1e-6)
        {
            let key = if own(t).is_some() {
                format!("vehicles[{t}].start")
            } else {
                "start".to_string()
            };
            cx.error(
                &key,
                format!(
                    "ground robots of `{}` (from drone {d}) must start on the ground (z = {g} m)",
                    ty.name
                ),
            );
            return None;
        }
    }
    Some(out)
}

/// The first pair of start positions closer than their two types keep, as an error at
/// `start` (or the type's own start): a drone taking off beside a parked neighbour of a larger
/// type would break the larger separation.
pub(crate) fn check_start_spacing(raw: &ShowFile, start: &[Vec3], v: &Vehicles, cx: &mut Ctx<'_>) {
    let need = |a: usize, b: usize| v.pair(a, b);
    let reach = |d: usize| {
        let s = &v.type_of(d).separation;
        s.horizontal_m.max(s.vertical_m)
    };
    if let Some((a, b, d)) = too_close(start, reach, &need) {
        let t = usize::from(v.of_drone[a].max(v.of_drone[b]));
        let key = if raw.vehicles[t].start.is_some() {
            format!("vehicles[{t}].start")
        } else {
            "start".to_string()
        };
        let s = need(a, b);
        cx.error(
            &key,
            format!(
                "drones {a} ({}) and {b} ({}) start {d:.2} m apart, closer than the {} m they \
                 keep: one taking off beside the other would break it",
                v.type_of(a).name,
                v.type_of(b).name,
                s.horizontal_m
            ),
        );
    }
}

/// A pair `(a, b, distance)` of `points` with a clearance below 1 under `need(a, b)` (the
/// first found around the first point that has one); `reach_of(k)` bounds the distance at which
/// point `k` can be too close to another (its own widest separation).
fn too_close(
    points: &[Vec3],
    reach_of: impl Fn(usize) -> f64,
    need: &dyn Fn(usize, usize) -> Separation,
) -> Option<(usize, usize, f64)> {
    // Each point searches as far as its own widest separation: a pair too close is within the
    // larger of its two points' reach, so the larger finds it; on a grid as fine as the
    // smallest reach, a few large vehicles cost their own neighbours, not a pass over every
    // pair of small ones within the largest reach.
    let finest = (0..points.len())
        .map(&reach_of)
        .fold(f64::INFINITY, f64::min);
    if !(finest.is_finite() && finest > 0.0) {
        return None;
    }
    let grid = aeroswarm_types::spatial::Grid::build(points, finest);
    // The first point (in order) with a pair too close gives the answer: a valid set costs
    // each point its few neighbours within its own reach (they keep it apart), an invalid one
    // stops there.
    for (i, p) in points.iter().enumerate() {
        let mut found: Option<(usize, usize, f64)> = None;
        grid.for_each_candidate(p, reach_of(i), |j| {
            if j == i {
                return;
            }
            let (a, b) = (i.min(j), i.max(j));
            let d = points[b] - points[a];
            if need(a, b).clearance(&d) < 1.0 && found.is_none_or(|f| (a, b) < (f.0, f.1)) {
                found = Some((a, b, d.norm()));
            }
        });
        if found.is_some() {
            return found;
        }
    }
    None
}

/// A formation's slot groups in a mixed fleet, from its `vehicles` key: ground robots' points
/// moved onto the ground, and the points checked against the separations of the types that may
/// take them. `Some(None)` for a fleet of one type, `None` on an error (reported).
#[allow(clippy::too_many_arguments)]
pub(crate) fn slot_groups(
    key: &str,
    f: &FormationSpec,
    name: &str,
    vehicles: Option<&Vehicles>,
    ground_z: Option<f64>,
    points: &mut [Vec3],
    cx: &mut Ctx<'_>,
    assets: &crate::FileAssets,
) -> Option<Option<SlotGroups>> {
    let vkey = format!("{key}.vehicles");
    let Some(v) = vehicles else {
        if f.vehicles.is_some() {
            cx.error(&vkey, "the show has no `[[vehicles]]` types to name");
            return None;
        }
        return Some(None);
    };
    if f.drones.is_some_and(|k| k < v.of_drone.len()) {
        cx.error(
            &format!("{key}.drones"),
            "a mixed fleet flies every formation with all its drones (spares are parked by \
             type in no version yet)",
        );
        return None;
    }
    let n = points.len();
    let index = |name: &str| v.types.iter().position(|t| t.name == name);
    let known = || {
        v.types
            .iter()
            .map(|t| format!("`{}`", t.name))
            .collect::<Vec<_>>()
            .join(", ")
    };
    // Per point, its choice of types (sorted type indices).
    let mut choice_of: Vec<Vec<u16>> = Vec::with_capacity(n);
    let resolve = |names: &[String], at: &str, cx: &mut Ctx<'_>| -> Option<Vec<u16>> {
        let mut out = Vec::new();
        for nm in names {
            match index(nm) {
                Some(t) => out.push(t as u16),
                None => {
                    cx.error(
                        at,
                        format!("no vehicle type `{nm}` (the types: {})", known()),
                    );
                    return None;
                }
            }
        }
        if out.is_empty() {
            cx.error(at, "names no type");
            return None;
        }
        out.sort_unstable();
        out.dedup();
        Some(out)
    };
    match &f.vehicles {
        None => {
            if let Some(g) = v.types.iter().find(|t| t.ground) {
                cx.error(
                    &vkey,
                    format!(
                        "the fleet has ground robots (`{}`): say which points they take (one \
                         entry per part of the pattern, or `{{ points = [...] }}`)",
                        g.name
                    ),
                );
                return None;
            }
            choice_of = vec![(0..v.types.len() as u16).collect(); n];
        }
        Some(FormationVehiclesSpec::Points { points: names }) => {
            if names.len() != n {
                cx.error(
                    &format!("{vkey}.points"),
                    format!("names {} types for {n} points", names.len()),
                );
                return None;
            }
            for (j, nm) in names.iter().enumerate() {
                choice_of.push(resolve(
                    std::slice::from_ref(nm),
                    &format!("{vkey}.points[{j}]"),
                    cx,
                )?);
            }
        }
        Some(FormationVehiclesSpec::Parts(parts)) => {
            let counts = part_counts(&f.pattern, n, assets);
            let Some(counts) = counts.filter(|c| c.len() == parts.len()) else {
                cx.error(
                    &vkey,
                    format!(
                        "one entry per part of the pattern: the pattern is {}, the list has {} \
                         entries",
                        match part_counts(&f.pattern, n, assets) {
                            Some(c) => format!("a `{}` of {} parts", f.pattern.kind(), c.len()),
                            None => format!("a `{}`, which has no parts", f.pattern.kind()),
                        },
                        parts.len()
                    ),
                );
                return None;
            };
            for (j, (c, part)) in counts.iter().zip(parts).enumerate() {
                let ch = resolve(part.names(), &format!("{vkey}[{j}]"), cx)?;
                choice_of.extend(std::iter::repeat_n(ch, *c));
            }
        }
    }
    // Groups: the distinct choices, which must not share a type.
    let mut groups: Vec<Vec<u16>> = Vec::new();
    let mut of_slot = Vec::with_capacity(n);
    for ch in &choice_of {
        let g = match groups.iter().position(|g| g == ch) {
            Some(g) => g,
            None => {
                if let Some(o) = groups.iter().find(|g| g.iter().any(|t| ch.contains(t))) {
                    let names = |s: &[u16]| {
                        s.iter()
                            .map(|&t| v.types[usize::from(t)].name.as_str())
                            .collect::<Vec<_>>()
                            .join("|")
                    };
                    cx.error(
                        &vkey,
                        format!(
                            "`{}` and `{}` share a type: choices of types must be the same or \
                             have none in common (each is one assignment)",
                            names(o),
                            names(ch)
                        ),
                    );
                    return None;
                }
                groups.push(ch.clone());
                groups.len() - 1
            }
        };
        of_slot.push(g as u16);
    }
    for g in &groups {
        let ground = g
            .iter()
            .filter(|&&t| v.types[usize::from(t)].ground)
            .count();
        if ground != 0 && ground != g.len() {
            cx.error(
                &vkey,
                "a choice mixes ground robots and drones; give them separate parts",
            );
            return None;
        }
    }
    let sg = SlotGroups {
        types: groups,
        of_slot,
    };
    if let Err(e) = sg.group_of_type(v) {
        cx.error_help(
            &vkey,
            format!("formation `{name}`: {e}"),
            "give the parts `count`s that match the fleet's types",
        );
        return None;
    }
    // Ground robots hold their points on the ground.
    if let Some(g) = ground_z {
        for (p, &grp) in points.iter_mut().zip(&sg.of_slot) {
            if sg.types[usize::from(grp)]
                .iter()
                .all(|&t| v.types[usize::from(t)].ground)
            {
                p.z = g;
            }
        }
    }
    // The largest separation any type of a group keeps, per axis: a point's bound.
    let widest: Vec<Separation> = sg
        .types
        .iter()
        .map(|g| {
            g.iter().fold(Separation::sphere(0.0), |s, &t| {
                let ts = &v.types[usize::from(t)].separation;
                Separation {
                    horizontal_m: s.horizontal_m.max(ts.horizontal_m),
                    vertical_m: s.vertical_m.max(ts.vertical_m),
                }
            })
        })
        .collect();
    let need = |a: usize, b: usize| {
        let (x, y) = (
            &widest[usize::from(sg.of_slot[a])],
            &widest[usize::from(sg.of_slot[b])],
        );
        Separation {
            horizontal_m: x.horizontal_m.max(y.horizontal_m),
            vertical_m: x.vertical_m.max(y.vertical_m),
        }
    };
    let reach = |k: usize| {
        let s = &widest[usize::from(sg.of_slot[k])];
        s.horizontal_m.max(s.vertical_m)
    };
    if let Some((a, b, d)) = too_close(points, reach, &need) {
        cx.error_help(
            &format!("{key}.pattern"),
            format!(
                "formation `{name}`: points {a} and {b} are {d:.3} m apart, closer than the types \
                 that may take them keep ({} m side by side, {} m above each other)",
                need(a, b).horizontal_m,
                need(a, b).vertical_m
            ),
            "enlarge the pattern or its part for the larger vehicles",
        );
        return None;
    }
    Some(Some(sg))
}

/// Per top-level part of a `union` or layer of a `stack`, how many of the `n` points it takes
/// (the patterns crate's own split, so the same as the points it builds); `None` for a pattern
/// without parts.
fn part_counts(
    node: &aeroswarm_patterns::PatternNode,
    n: usize,
    assets: &crate::FileAssets,
) -> Option<Vec<usize>> {
    use aeroswarm_patterns::Shape;
    let (parts, split, key) = match &node.shape {
        Shape::Union { parts, split } => (parts, split, "parts"),
        Shape::Stack { layers, split, .. } => (layers, split, "layers"),
        _ => return None,
    };
    aeroswarm_patterns::generate::split_budget(parts, split.unwrap_or_default(), n, key, assets)
        .ok()
}
