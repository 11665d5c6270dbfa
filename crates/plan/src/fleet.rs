//! Mixed fleets: vehicle types with their own size, separation, downwash and limits, and which
//! type each drone is.
//!
//! A [`Vehicles`] table rides in the [`Envelope`](crate::Envelope), so everything that keeps
//! or checks the envelope sees it: the planner assigns each type only the slots it may take
//! and times each leg by its slowest vehicle, the certificate holds every pair to the
//! separation of its two types and every drone to its type's limits (and a ground robot to the
//! ground), and the simulator's report measures each pair against its own separation.
//!
//! A type's `separation` is what it keeps from every other vehicle: a pair keeps the larger of
//! its two types' on each axis (an ellipsoid per pair, the horizontal and vertical radii taken
//! apart, so a large drone's downwash is kept by whoever flies under it). The envelope's own
//! `separation` is the smallest any pair keeps; [`Vehicles::check`] makes sure of it.

use aeroswarm_types::{Separation, Vec3};
use serde::{Deserialize, Serialize};

pub use aeroswarm_types::limits::MAX_VEHICLE_TYPES;

/// One kind of vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleType {
    /// Name, as the show file spells it.
    pub name: String,
    /// What it keeps from any other vehicle (m): centre distance side by side and one above
    /// the other (its downwash).
    pub separation: Separation,
    /// Its body radius (m), for pictures and the viewer; not a planning limit (the separation
    /// is).
    pub body_radius_m: f64,
    /// Largest horizontal speed (m/s).
    pub max_speed_horizontal_mps: f64,
    /// Largest vertical speed (m/s).
    pub max_speed_vertical_mps: f64,
    /// Largest acceleration (m/s²).
    pub max_accel_mps2: f64,
    /// A ground robot: it never leaves the ground (`ground_z_m` of the envelope).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub ground: bool,
}

impl VehicleType {
    /// The speed and acceleration limits, as the quintic timing takes them.
    pub fn plan_limits(&self) -> crate::PlanLimits {
        crate::PlanLimits {
            max_speed_horizontal_mps: self.max_speed_horizontal_mps,
            max_speed_vertical_mps: self.max_speed_vertical_mps,
            max_accel_mps2: self.max_accel_mps2,
        }
    }
}

/// The fleet's types and the type of each drone (in plan order).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vehicles {
    /// The types.
    pub types: Vec<VehicleType>,
    /// Per drone, its index in `types`.
    pub of_drone: Vec<u16>,
}

/// Pairs of types that keep the same separation, checked together by the certificate.
#[derive(Debug, Clone, PartialEq)]
pub struct PairClass {
    /// The separation its pairs keep.
    pub separation: Separation,
    /// `wants[a * types + b]`: whether the pair of types `a` and `b` keeps it.
    pub wants: Vec<bool>,
    /// Per type, whether any of its pairs is in the class.
    pub involves: Vec<bool>,
    /// Per type, whether it is an anchor: every pair of the class has one (the type whose
    /// own separation is the class's, or both types when neither alone is), so a pass need
    /// only search around the anchors.
    pub anchors: Vec<bool>,
}

impl Vehicles {
    /// The type of drone `d`.
    pub fn type_of(&self, d: usize) -> &VehicleType {
        &self.types[usize::from(self.of_drone[d])]
    }

    /// The separation drones `a` and `b` keep.
    pub fn pair(&self, a: usize, b: usize) -> Separation {
        self.pair_of_types(self.of_drone[a].into(), self.of_drone[b].into())
    }

    /// The separation a vehicle of type `a` and one of type `b` keep: the larger on each axis.
    pub fn pair_of_types(&self, a: usize, b: usize) -> Separation {
        let (sa, sb) = (&self.types[a].separation, &self.types[b].separation);
        Separation {
            horizontal_m: sa.horizontal_m.max(sb.horizontal_m),
            vertical_m: sa.vertical_m.max(sb.vertical_m),
        }
    }

    /// How many drones each type has (entries naming no type are not counted: a table read
    /// from a file is only trusted after [`Vehicles::check`]).
    pub fn counts(&self) -> Vec<usize> {
        let mut c = vec![0; self.types.len()];
        for &t in &self.of_drone {
            if let Some(n) = c.get_mut(usize::from(t)) {
                *n += 1;
            }
        }
        c
    }

    /// The pairs that keep more than `base`, by the separation they keep (types that have no
    /// drone left are not paired). The pairs keeping `base` itself are the envelope's.
    pub fn classes_above(&self, base: &Separation) -> Vec<PairClass> {
        let t = self.types.len();
        let counts = self.counts();
        let mut out: Vec<PairClass> = Vec::new();
        for a in 0..t {
            for b in a..t {
                if counts[a] == 0 || counts[b] == 0 || (a == b && counts[a] < 2) {
                    continue;
                }
                let s = self.pair_of_types(a, b);
                if s == *base {
                    continue;
                }
                let k = match out.iter().position(|c| c.separation == s) {
                    Some(k) => k,
                    None => {
                        out.push(PairClass {
                            separation: s,
                            wants: vec![false; t * t],
                            involves: vec![false; t],
                            anchors: vec![false; t],
                        });
                        out.len() - 1
                    }
                };
                let c = &mut out[k];
                c.wants[a * t + b] = true;
                c.wants[b * t + a] = true;
                c.involves[a] = true;
                c.involves[b] = true;
                let (sa, sb) = (self.types[a].separation, self.types[b].separation);
                match (sa == s, sb == s) {
                    (true, false) => c.anchors[a] = true,
                    (false, true) => c.anchors[b] = true,
                    // Both the class's (a pair of one type), or neither alone.
                    _ => {
                        c.anchors[a] = true;
                        c.anchors[b] = true;
                    }
                }
            }
        }
        out
    }

    /// The table for the drones `ids` (indices into this one), in that order.
    pub fn subset(&self, ids: &[usize]) -> Vehicles {
        Vehicles {
            types: self.types.clone(),
            of_drone: ids.iter().map(|&d| self.of_drone[d]).collect(),
        }
    }

    /// The pair of `points` with the smallest clearance, each pair measured in its own
    /// separation, exactly: point `k` is drone `ids[k]` of this table (all of it when `ids` is
    /// `None`), `base` the envelope's separation (no pair keeps less). `None` with fewer than
    /// two points. The closest pair in `base` bounds every clearance from above; only pairs
    /// within that bound times the widest type's reach are measured again.
    pub fn closest_pair(
        &self,
        points: &[Vec3],
        ids: Option<&[usize]>,
        base: &Separation,
    ) -> Option<aeroswarm_types::separation::ClosestByClearance> {
        let id = |k: usize| ids.map_or(k, |ids| ids[k]);
        let first = base.closest_pair(points)?;
        let own = |a: usize, b: usize| {
            let d = points[a] - points[b];
            (self.pair(id(a), id(b)).clearance(&d), d.norm())
        };
        let (c, dist) = own(first.a, first.b);
        let mut best = aeroswarm_types::separation::ClosestByClearance {
            a: first.a,
            b: first.b,
            distance_m: dist,
            clearance: c,
        };
        // How much farther than in `base` each type's pairs reach.
        let ratio: Vec<f64> = self
            .types
            .iter()
            .map(|t| {
                (t.separation.horizontal_m / base.horizontal_m)
                    .max(t.separation.vertical_m / base.vertical_m)
            })
            .collect();
        if !(c.is_finite() && c > 0.0) || ratio.iter().all(|&r| r == 1.0) {
            return Some(best);
        }
        // A pair with its own clearance below `c` is within `c` times the larger of its two
        // types' ratios in `base`: each point searches as far as its own, so the larger of the
        // pair finds it, and the many small ones search only within `c`, where no other point
        // is (`c` is at most the smallest clearance in `base`).
        let scaled: Vec<Vec3> = points.iter().map(|p| base.scale(p)).collect();
        let grid = aeroswarm_types::spatial::Grid::build(&scaled, c);
        for (i, p) in scaled.iter().enumerate() {
            let r = c * ratio[usize::from(self.of_drone[id(i)])];
            grid.for_each_candidate(p, r, |j| {
                if j == i {
                    return;
                }
                let (a, b) = (i.min(j), i.max(j));
                let (c, dist) = own(a, b);
                if (c, a, b) < (best.clearance, best.a, best.b) {
                    best = aeroswarm_types::separation::ClosestByClearance {
                        a,
                        b,
                        distance_m: dist,
                        clearance: c,
                    };
                }
            });
        }
        Some(best)
    }

    /// Per type, the pair involving one of its drones with the smallest clearance below `cap`
    /// (each pair in its own separation), or `None` when none is that close: point `k` is
    /// drone `ids[k]` of this table. One pass over a grid as wide as `cap` times the widest
    /// separation.
    pub fn closest_per_type(
        &self,
        points: &[Vec3],
        ids: &[usize],
        cap: f64,
    ) -> Vec<Option<aeroswarm_types::separation::ClosestByClearance>> {
        let mut out: Vec<Option<aeroswarm_types::separation::ClosestByClearance>> =
            vec![None; self.types.len()];
        // Each point searches within `cap` times its own type's reach (a pair below `cap` is
        // within the larger of its two), on a grid as fine as the smallest.
        let reach: Vec<f64> = self
            .types
            .iter()
            .map(|t| cap * t.separation.horizontal_m.max(t.separation.vertical_m))
            .collect();
        let finest = reach.iter().copied().fold(f64::INFINITY, f64::min);
        if points.len() < 2 || !(finest.is_finite() && finest > 0.0) {
            return out;
        }
        let grid = aeroswarm_types::spatial::Grid::build(points, finest);
        for (i, p) in points.iter().enumerate() {
            grid.for_each_candidate(p, reach[usize::from(self.of_drone[ids[i]])], |j| {
                // (A pair found from both ends is taken twice: the minimum is the same.)
                if j == i {
                    return;
                }
                let (a, b) = (i.min(j), i.max(j));
                let d = points[a] - points[b];
                let c = self.pair(ids[a], ids[b]).clearance(&d);
                if c >= cap {
                    return;
                }
                for t in [self.of_drone[ids[a]], self.of_drone[ids[b]]] {
                    let slot = &mut out[usize::from(t)];
                    if slot.is_none_or(|o| (c, a, b) < (o.clearance, o.a, o.b)) {
                        *slot = Some(aeroswarm_types::separation::ClosestByClearance {
                            a,
                            b,
                            distance_m: d.norm(),
                            clearance: c,
                        });
                    }
                }
            });
        }
        out
    }

    /// Whether any type is a ground robot.
    pub fn has_ground(&self) -> bool {
        self.types.iter().any(|t| t.ground)
    }

    /// Checks the table against the limits table and against the envelope: every type keeps
    /// at least its separation `base` and at most `fleet`'s speeds and acceleration (so what
    /// the fleet-wide limits say holds for every drone); `drones` is the plan's fleet.
    pub fn check(
        &self,
        base: &Separation,
        fleet: &crate::PlanLimits,
        drones: usize,
    ) -> Result<(), String> {
        use aeroswarm_types::limits::*;
        if self.types.is_empty() || self.types.len() > MAX_VEHICLE_TYPES {
            return Err(format!(
                "needs 1 to {MAX_VEHICLE_TYPES} types (MAX_VEHICLE_TYPES), got {}",
                self.types.len()
            ));
        }
        if self.of_drone.len() != drones {
            return Err(format!(
                "`of_drone` names {} drones, the plan has {drones}",
                self.of_drone.len()
            ));
        }
        if let Some(&t) = self
            .of_drone
            .iter()
            .find(|&&t| usize::from(t) >= self.types.len())
        {
            return Err(format!(
                "`of_drone` names type {t}, there are {}",
                self.types.len()
            ));
        }
        for (i, v) in self.types.iter().enumerate() {
            let at = |m: String| format!("types[{i}] (`{}`): {m}", v.name);
            if v.name.is_empty() || v.name.len() > 64 {
                return Err(at("the name must have 1 to 64 bytes".into()));
            }
            if self.types[..i].iter().any(|o| o.name == v.name) {
                return Err(at("the name is used twice".into()));
            }
            for (what, s, b) in [
                (
                    "separation.horizontal_m",
                    v.separation.horizontal_m,
                    base.horizontal_m,
                ),
                (
                    "separation.vertical_m",
                    v.separation.vertical_m,
                    base.vertical_m,
                ),
            ] {
                if !(s <= MAX_SEPARATION_M && s >= b) {
                    return Err(at(format!(
                        "`{what}` must be within [{b}, {MAX_SEPARATION_M}] m (at least the \
                         envelope's separation), got {s}"
                    )));
                }
            }
            if !(v.body_radius_m >= 0.0 && v.body_radius_m <= MAX_SEPARATION_M) {
                return Err(at(format!(
                    "`body_radius_m` must be within [0, {MAX_SEPARATION_M}] m, got {}",
                    v.body_radius_m
                )));
            }
            for (what, x, max) in [
                (
                    "max_speed_horizontal_mps",
                    v.max_speed_horizontal_mps,
                    MAX_SPEED_MPS.min(fleet.max_speed_horizontal_mps),
                ),
                (
                    "max_speed_vertical_mps",
                    v.max_speed_vertical_mps,
                    MAX_SPEED_MPS.min(fleet.max_speed_vertical_mps),
                ),
                (
                    "max_accel_mps2",
                    v.max_accel_mps2,
                    MAX_ACCEL_MPS2.min(fleet.max_accel_mps2),
                ),
            ] {
                if !(x > 0.0 && x <= max) {
                    return Err(at(format!(
                        "`{what}` must be within (0, {max}] (at most the fleet's), got {x}"
                    )));
                }
            }
        }
        Ok(())
    }
}

/// Which drones may take which slots of a formation in a mixed fleet: the slots fall into
/// groups, each open to a set of types, the sets disjoint; within a group any drone of its
/// types may take any slot (one exact assignment per group).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlotGroups {
    /// Per group, the types whose drones take its slots.
    pub types: Vec<Vec<u16>>,
    /// Per slot, its group.
    pub of_slot: Vec<u16>,
}

impl SlotGroups {
    /// Per type, its group, after checking that the groups split the fleet: the type sets
    /// disjoint, every type with drones in one, and as many slots in each group as drones of
    /// its types.
    pub fn group_of_type(&self, vehicles: &Vehicles) -> Result<Vec<u16>, String> {
        let t = vehicles.types.len();
        let counts = vehicles.counts();
        let mut of_type = vec![u16::MAX; t];
        for (g, types) in self.types.iter().enumerate() {
            for &ty in types {
                let ty = usize::from(ty);
                if ty >= t {
                    return Err(format!("group {g} names type {ty}, there are {t}"));
                }
                if of_type[ty] != u16::MAX {
                    return Err(format!(
                        "type `{}` is in two groups",
                        vehicles.types[ty].name
                    ));
                }
                of_type[ty] = g as u16;
            }
        }
        if let Some(ty) = (0..t).find(|&ty| counts[ty] > 0 && of_type[ty] == u16::MAX) {
            return Err(format!(
                "no slot is open to type `{}`",
                vehicles.types[ty].name
            ));
        }
        let mut slots = vec![0usize; self.types.len()];
        for &g in &self.of_slot {
            match slots.get_mut(usize::from(g)) {
                Some(c) => *c += 1,
                None => return Err(format!("a slot names group {g}, there are {}", slots.len())),
            }
        }
        for (g, types) in self.types.iter().enumerate() {
            let drones: usize = types.iter().map(|&ty| counts[usize::from(ty)]).sum();
            if drones != slots[g] {
                let names: Vec<&str> = types
                    .iter()
                    .map(|&ty| vehicles.types[usize::from(ty)].name.as_str())
                    .collect();
                return Err(format!(
                    "{} slots for `{}`, which has {drones} drones",
                    slots[g],
                    names.join("|")
                ));
            }
        }
        Ok(of_type)
    }

    /// Per group, the smallest limits of its types (each no more than `fleet`'s): what a
    /// motion of the group's slots must keep, whoever takes them.
    pub fn slowest(&self, vehicles: &Vehicles, fleet: crate::PlanLimits) -> Vec<crate::PlanLimits> {
        self.types
            .iter()
            .map(|g| {
                g.iter().fold(fleet, |l, &t| {
                    let t = &vehicles.types[usize::from(t)];
                    crate::PlanLimits {
                        max_speed_horizontal_mps: l
                            .max_speed_horizontal_mps
                            .min(t.max_speed_horizontal_mps),
                        max_speed_vertical_mps: l
                            .max_speed_vertical_mps
                            .min(t.max_speed_vertical_mps),
                        max_accel_mps2: l.max_accel_mps2.min(t.max_accel_mps2),
                    }
                })
            })
            .collect()
    }

    /// Whether every type of slot `k`'s group is a ground robot.
    pub fn on_ground(&self, vehicles: &Vehicles, k: usize) -> bool {
        self.types[usize::from(self.of_slot[k])]
            .iter()
            .all(|&t| vehicles.types[usize::from(t)].ground)
    }

    /// The groups of a formation every slot of which any type may take.
    pub fn open(vehicles: &Vehicles, slots: usize) -> SlotGroups {
        SlotGroups {
            types: vec![(0..vehicles.types.len() as u16).collect()],
            of_slot: vec![0; slots],
        }
    }

    /// The groups of the start layout: each drone's own pad open to its type only.
    pub fn by_type(vehicles: &Vehicles) -> SlotGroups {
        SlotGroups {
            types: (0..vehicles.types.len() as u16).map(|t| vec![t]).collect(),
            of_slot: vehicles.of_drone.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kind(name: &str, h: f64, v: f64) -> VehicleType {
        VehicleType {
            name: name.into(),
            separation: Separation {
                horizontal_m: h,
                vertical_m: v,
            },
            body_radius_m: 0.1,
            max_speed_horizontal_mps: 5.0,
            max_speed_vertical_mps: 2.0,
            max_accel_mps2: 3.0,
            ground: false,
        }
    }

    proptest::proptest! {
        /// The closest pair by each pair's own clearance is the brute-force one.
        #[test]
        fn closest_pair_by_own_clearance_is_exact(
            pts in proptest::collection::vec(
                (proptest::array::uniform3(-20.0f64..20.0), 0u16..3), 2..60),
        ) {
            let v = Vehicles {
                types: vec![kind("a", 1.5, 1.5), kind("b", 6.0, 8.0), kind("c", 2.0, 1.5)],
                of_drone: pts.iter().map(|p| p.1).collect(),
            };
            let points: Vec<Vec3> = pts.iter().map(|p| Vec3::from(p.0)).collect();
            let got = v.closest_pair(&points, None, &Separation::sphere(1.5)).unwrap();
            let mut want = f64::INFINITY;
            for a in 0..points.len() {
                for b in a + 1..points.len() {
                    want = want.min(v.pair(a, b).clearance(&(points[a] - points[b])));
                }
            }
            proptest::prop_assert!((got.clearance - want).abs() <= 1e-12 * want.max(1.0));
            // Per type, the closest pair with one of its drones below a clearance of 2.
            let ids: Vec<usize> = (0..points.len()).collect();
            let per = v.closest_per_type(&points, &ids, 2.0);
            for t in 0..3u16 {
                let mut want = f64::INFINITY;
                for a in 0..points.len() {
                    for b in a + 1..points.len() {
                        if v.of_drone[a] == t || v.of_drone[b] == t {
                            want = want.min(v.pair(a, b).clearance(&(points[a] - points[b])));
                        }
                    }
                }
                match per[usize::from(t)] {
                    Some(c) => proptest::prop_assert!((c.clearance - want).abs() <= 1e-12 * want.max(1.0)),
                    None => proptest::prop_assert!(want >= 2.0, "type {t}: missed {want}"),
                }
            }
        }
    }

    #[test]
    fn pairs_keep_the_larger_radius_on_each_axis_and_classes_group_them() {
        let v = Vehicles {
            types: vec![
                kind("small", 1.5, 1.5),
                kind("big", 6.0, 6.0),
                kind("wide", 3.0, 1.5),
            ],
            of_drone: vec![0, 0, 1, 1, 2],
        };
        assert_eq!(
            v.pair(0, 4),
            Separation {
                horizontal_m: 3.0,
                vertical_m: 1.5
            }
        );
        assert_eq!(v.pair(2, 4), Separation::sphere(6.0));
        let classes = v.classes_above(&Separation::sphere(1.5));
        // big with everyone (6 m), small–wide (3 × 1.5); wide–wide has one drone only.
        assert_eq!(classes.len(), 2);
        assert!(classes[0].wants[1] && classes[0].wants[3] && classes[0].wants[4 + 1]);
        assert!(classes[1].wants[2] && classes[1].wants[6] && !classes[1].wants[8]);
        let fleet = crate::PlanLimits {
            max_speed_horizontal_mps: 5.0,
            max_speed_vertical_mps: 2.0,
            max_accel_mps2: 3.0,
        };
        assert!(v.check(&Separation::sphere(1.5), &fleet, 5).is_ok());
        assert!(v.check(&Separation::sphere(2.0), &fleet, 5).is_err());
        assert!(v.check(&Separation::sphere(1.5), &fleet, 4).is_err());
        let slow = crate::PlanLimits {
            max_speed_horizontal_mps: 4.0,
            ..fleet
        };
        assert!(
            v.check(&Separation::sphere(1.5), &slow, 5).is_err(),
            "a type faster than the fleet"
        );
        assert_eq!(v.subset(&[0, 2, 3, 4]).of_drone, vec![0, 1, 1, 2]);
    }
}
