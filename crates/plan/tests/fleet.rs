//! Mixed fleets: the planner keeps each type to its slots and limits, and the certificate
//! holds every pair to the separation of its two types (checked against dense sampling), each
//! drone to its type's limits and ground robots to the ground.

use aeroswarm_plan::fleet::{SlotGroups, VehicleType, Vehicles};
use aeroswarm_plan::{
    Envelope, Objective, PhaseInput, Plan, PlanInput, PlanLimits, Quintic, Repair, Separation,
    Violation, certify, plan,
};
use aeroswarm_types::Vec3;
use proptest::prelude::*;

fn limits() -> PlanLimits {
    PlanLimits {
        max_speed_horizontal_mps: 8.0,
        max_speed_vertical_mps: 3.0,
        max_accel_mps2: 3.0,
    }
}

fn kind(name: &str, h: f64, v: f64, speed: f64) -> VehicleType {
    VehicleType {
        name: name.into(),
        separation: Separation {
            horizontal_m: h,
            vertical_m: v,
        },
        body_radius_m: h / 6.0,
        max_speed_horizontal_mps: speed,
        max_speed_vertical_mps: 3.0,
        max_accel_mps2: 3.0,
        ground: false,
    }
}

fn envelope(vehicles: Option<Vehicles>) -> Envelope {
    Envelope {
        vehicles,
        ..Envelope::new(Separation::sphere(1.5), limits())
    }
}

fn plan_of(segments: Vec<Vec<Quintic>>) -> Plan {
    let duration_s = segments
        .iter()
        .flatten()
        .map(|q| q.t1())
        .fold(0.0, f64::max);
    Plan {
        segments,
        phases: Vec::new(),
        duration_s,
        proofs: Vec::new(),
        yaw: Vec::new(),
    }
}

fn v3(p: [f64; 3]) -> Vec3 {
    Vec3::new(p[0], p[1], p[2])
}

#[test]
fn a_pair_keeping_the_small_separation_but_not_the_large_one_is_refused() {
    // Drone 1 passes 3 m beside drone 0: enough for two show drones (1.5 m), not for a camera
    // drone that keeps 6 m.
    let p = plan_of(vec![
        vec![Quintic::straight(
            0.0,
            20.0,
            v3([0.0, 0.0, 20.0]),
            v3([0.0, 0.0, 20.0]),
        )],
        vec![Quintic::straight(
            0.0,
            20.0,
            v3([-30.0, 3.0, 20.0]),
            v3([30.0, 3.0, 20.0]),
        )],
    ]);
    assert!(certify(&p, &envelope(None)).certified);
    let mixed = Vehicles {
        types: vec![kind("show", 1.5, 1.5, 8.0), kind("camera", 6.0, 8.0, 8.0)],
        of_drone: vec![0, 1],
    };
    let c = certify(&p, &envelope(Some(mixed)));
    assert!(!c.certified);
    assert!((c.min_clearance - 0.5).abs() < 1e-6, "{}", c.min_clearance);
    assert!((c.min_separation_m - 3.0).abs() < 1e-6);
    assert!(matches!(
        c.violations[0],
        Violation::Separation { drones: [0, 1], .. }
    ));
    assert_eq!(c.pair_classes.len(), 1);
    assert_eq!(c.pair_classes[0].types, vec!["show–camera".to_string()]);
    // The downwash: 7 m straight above is too close to a camera drone (8 m vertically).
    let above = plan_of(vec![
        vec![Quintic::straight(
            0.0,
            5.0,
            v3([0.0, 0.0, 20.0]),
            v3([0.0, 0.0, 20.0]),
        )],
        vec![Quintic::straight(
            0.0,
            5.0,
            v3([0.0, 0.0, 27.0]),
            v3([0.0, 0.0, 27.0]),
        )],
    ]);
    let mixed = Vehicles {
        types: vec![kind("show", 1.5, 1.5, 8.0), kind("camera", 6.0, 8.0, 8.0)],
        of_drone: vec![1, 0],
    };
    let c = certify(&above, &envelope(Some(mixed)));
    assert!(!c.certified && (c.min_clearance - 7.0 / 8.0).abs() < 1e-9);
}

#[test]
fn each_drone_keeps_its_own_types_limits_and_a_ground_robot_the_ground() {
    // 20 m in 10 s peaks at 3.75 m/s: within the fleet's 8 m/s, over a rover's 2 m/s.
    let p = plan_of(vec![
        vec![Quintic::straight(
            0.0,
            10.0,
            v3([0.0, 0.0, 0.0]),
            v3([20.0, 0.0, 0.0]),
        )],
        vec![Quintic::straight(
            0.0,
            10.0,
            v3([0.0, 20.0, 10.0]),
            v3([20.0, 20.0, 10.0]),
        )],
    ]);
    let mut rover = kind("rover", 2.0, 2.0, 2.0);
    rover.ground = true;
    let v = Vehicles {
        types: vec![kind("show", 1.5, 1.5, 8.0), rover],
        of_drone: vec![1, 0],
    };
    let mut env = envelope(Some(v.clone()));
    env.ground_z_m = Some(0.0);
    let c = certify(&p, &env);
    assert!(!c.certified);
    let what: Vec<(&str, usize)> = c
        .violations
        .iter()
        .filter_map(|x| match x {
            Violation::Limit { what, drone, .. } => Some((what.as_str(), *drone)),
            _ => None,
        })
        .collect();
    assert_eq!(what, vec![("speed_horizontal", 0)]);
    // The same rover sent up 1 m: off the ground.
    let mut up = p.clone();
    up.segments[0][0].p1.z = 1.0;
    let c = certify(&up, &env);
    assert!(c.violations.iter().any(|x| matches!(
        x,
        Violation::Limit { what, drone: 0, .. } if what == "ground"
    )));
    // A table that names the wrong number of drones, or a type below the envelope's
    // separation, is refused outright.
    let short = Vehicles {
        of_drone: vec![0],
        ..v.clone()
    };
    assert!(!certify(&p, &envelope(Some(short))).certified);
    let mut thin = v;
    thin.types[0].separation = Separation::sphere(1.0);
    let c = certify(&p, &envelope(Some(thin)));
    assert!(!c.certified && c.min_separation_m.is_nan());
}

/// Two formations side by side: slots 0..4 for the cameras, 4..12 for the show drones.
fn two_groups() -> (Vec<Vec3>, Vec<Vec3>, Vehicles, SlotGroups) {
    let start: Vec<Vec3> = (0..12)
        .map(|d| {
            if d < 4 {
                Vec3::new(d as f64 * 8.0, -40.0, 10.0)
            } else {
                Vec3::new((d - 4) as f64 * 2.5, 0.0, 10.0)
            }
        })
        .collect();
    // The cameras' slots are the first four in the file; the show drones' slots after.
    let targets: Vec<Vec3> = (0..12)
        .map(|k| {
            if k < 4 {
                Vec3::new(k as f64 * 8.0, 40.0, 20.0)
            } else {
                Vec3::new((k - 4) as f64 * 2.5, 0.0, 25.0)
            }
        })
        .collect();
    let v = Vehicles {
        types: vec![kind("show", 1.5, 1.5, 8.0), kind("camera", 6.0, 8.0, 3.0)],
        of_drone: (0..12).map(|d| u16::from(d < 4)).collect(),
    };
    let groups = SlotGroups {
        types: vec![vec![1], vec![0]],
        of_slot: (0..12).map(|k| u16::from(k >= 4)).collect(),
    };
    (start, targets, v, groups)
}

#[test]
fn the_planner_gives_each_type_its_slots_times_legs_by_the_slowest_and_staggers_crossings() {
    let (start, targets, v, groups) = two_groups();
    let input = PlanInput {
        start,
        phases: vec![PhaseInput {
            name: "f".into(),
            targets,
            transition_s: None,
            hold_s: 2.0,
            arrive_at_s: None,
            motion: None,
            groups: Some(groups),
        }],
        envelope: envelope(Some(v)),
        check_transitions: true,
        objective: Objective::SumSquared,
    };
    let p = plan(&input).unwrap();
    let ph = &p.phases[0];
    for d in 0..12 {
        let s = ph.slot_of_drone[d];
        assert_eq!(d < 4, s < 4, "drone {d} took slot {s}");
    }
    // The cameras cross the show drones' line at 3 m/s: flown together they pass within the
    // 6 m the cameras keep, so the transition goes one type at a time.
    assert_eq!(ph.repair, Some(Repair::ByType { legs: 2 }));
    let c = certify(&p, &input.envelope);
    assert!(c.certified, "{:?}", c.violations.first());
    // No camera exceeds its 3 m/s, though the fleet may fly 8.
    for d in 0..4 {
        for q in &p.segments[d] {
            assert!(q.peaks().0 <= 3.0 * (1.0 + 1e-9));
        }
    }
    // A group with the wrong number of slots is an error, not a guess.
    let mut bad = input.clone();
    bad.phases[0].groups.as_mut().unwrap().of_slot[4] = 0;
    assert!(plan(&bad).is_err());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    /// Random straight movers of three types (a sphere, a wide ellipsoid, a tall one) with
    /// staggered timings: the certificate's closest clearance, each pair measured in its own
    /// pair's separation, is never above what fine sampling finds and within a centimetre's
    /// worth of it, and a certified plan never dips below 1 at any sample.
    #[test]
    fn per_pair_clearance_agrees_with_fine_sampling(
        moves in prop::collection::vec(
            (prop::array::uniform3(-12.0f64..12.0), prop::array::uniform3(-12.0f64..12.0),
             0.0f64..3.0, 2.0f64..6.0, 0u16..3),
            2..9),
    ) {
        let types = vec![
            kind("a", 1.5, 1.5, 100.0),
            kind("b", 4.0, 2.0, 100.0),
            kind("c", 2.0, 5.0, 100.0),
        ];
        let mut segments = Vec::new();
        let mut of_drone = Vec::new();
        for (p0, p1, t0, dur, ty) in &moves {
            let (a, b) = (v3(*p0), v3(*p1));
            let mut segs = Vec::new();
            if *t0 > 0.0 {
                segs.push(Quintic::straight(0.0, *t0, a, a));
            }
            segs.push(Quintic::straight(*t0, *dur, a, b));
            segments.push(segs);
            of_drone.push(*ty);
        }
        let end = segments.iter().flatten().map(|q| q.t1()).fold(0.0, f64::max);
        for segs in &mut segments {
            let last = *segs.last().unwrap();
            if last.t1() < end - 1e-9 {
                segs.push(Quintic::straight(last.t1(), end - last.t1(), last.p1, last.p1));
            }
        }
        let p = plan_of(segments);
        let v = Vehicles { types, of_drone };
        let mut env = envelope(Some(v.clone()));
        env.max_speed_horizontal_mps = 1000.0;
        env.max_speed_vertical_mps = 1000.0;
        env.max_accel_mps2 = 1000.0;
        for t in &mut env.vehicles.as_mut().unwrap().types {
            t.max_speed_vertical_mps = 1000.0;
            t.max_accel_mps2 = 1000.0;
            t.max_speed_horizontal_mps = 1000.0;
        }
        let c = certify(&p, &env);
        let n = p.segments.len();
        let mut sampled = f64::INFINITY;
        let steps = 8000;
        for k in 0..=steps {
            let t = end * k as f64 / steps as f64;
            let pos: Vec<Vec3> = (0..n).map(|d| p.sample(d, t).position).collect();
            for a in 0..n {
                for b in a + 1..n {
                    sampled = sampled.min(v.pair(a, b).clearance(&(pos[a] - pos[b])));
                }
            }
        }
        // Below two separations the clearance is exact; beyond, only a bound is promised.
        if sampled < 2.0 {
            prop_assert!(c.min_clearance <= sampled + 1e-6, "{} > {sampled}", c.min_clearance);
            prop_assert!(c.min_clearance >= sampled - 0.02, "{} << {sampled}", c.min_clearance);
        }
        if c.certified {
            prop_assert!(sampled >= 1.0 - 1e-6, "certified at a sampled clearance of {sampled}");
        }
        if sampled < 1.0 - 1e-3 {
            prop_assert!(!c.certified);
        }
    }
}
