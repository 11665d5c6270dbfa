//! Closed-loop behaviour of the simulator: determinism across thread counts, tracking error of
//! each model, the safety filter in a crowd crossing, and failures absorbed by gap-fill.

use aeroswarm_control::safety::SafetyParams;
use aeroswarm_plan::{
    Envelope, Objective, PhaseInput, Plan, PlanInput, PlanLimits, Quintic, Separation, plan,
};
use aeroswarm_sim::faults::{Failure, FailureMode, Faults, Wind};
use aeroswarm_sim::{ControllerKind, DynamicsKind, GapFillOutcome, Report, Sim, SimConfig};
use aeroswarm_types::Vec3;

const LIMITS: PlanLimits = PlanLimits {
    max_speed_horizontal_mps: 6.0,
    max_speed_vertical_mps: 2.5,
    max_accel_mps2: 3.0,
};

/// The tests' envelope: 1.5 m spheres within [`LIMITS`], nothing else bounded.
fn envelope() -> Envelope {
    Envelope::new(Separation::sphere(1.5), LIMITS)
}

/// `n` drones hovering on a 3 m grid at 10 m fly to a ring and then to a sphere, certified.
fn show(n: usize) -> Plan {
    let side = (n as f64).sqrt().ceil() as usize;
    let start: Vec<Vec3> = (0..n)
        .map(|i| Vec3::new((i % side) as f64 * 3.0, (i / side) as f64 * 3.0, 10.0))
        .collect();
    let r = 3.0 * n as f64 / std::f64::consts::TAU + 2.0;
    let ring: Vec<Vec3> = (0..n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            Vec3::new(r * a.cos(), r * a.sin(), 25.0)
        })
        .collect();
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let rs = (n as f64 * 9.0 / (4.0 * std::f64::consts::PI)).sqrt() + 1.0;
    let sphere: Vec<Vec3> = (0..n)
        .map(|i| {
            let y = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let rr = (1.0 - y * y).sqrt();
            let th = golden * i as f64;
            Vec3::new(rr * th.cos() * rs, y * rs, 30.0 + rr * th.sin() * rs)
        })
        .collect();
    let p = plan(&PlanInput {
        start,
        phases: vec![
            PhaseInput {
                name: "ring".into(),
                targets: ring,
                transition_s: None,
                hold_s: 3.0,
                arrive_at_s: None,
                motion: None,
                groups: None,
            },
            PhaseInput {
                name: "sphere".into(),
                targets: sphere,
                transition_s: None,
                hold_s: 3.0,
                arrive_at_s: None,
                motion: None,
                groups: None,
            },
        ],
        envelope: Envelope::new(Separation::sphere(1.5), LIMITS),
        check_transitions: true,
        objective: Objective::SumSquared,
    })
    .expect("plan");
    let cert = aeroswarm_plan::certify(
        &p,
        &aeroswarm_plan::Envelope {
            separation: Separation::sphere(1.5),
            max_speed_horizontal_mps: LIMITS.max_speed_horizontal_mps,
            max_speed_vertical_mps: LIMITS.max_speed_vertical_mps,
            max_accel_mps2: LIMITS.max_accel_mps2,
            geofence: None,
            altitude_ceiling_m: f64::INFINITY,
            ground_z_m: None,
            altitude_floor_m: None,
            no_fly: None,
            max_yaw_rate_rad_s: None,
            vehicles: None,
        },
    );
    assert!(
        cert.certified,
        "test show must be certified: {:?}",
        cert.violations.first()
    );
    p
}

fn run(p: Plan, cfg: SimConfig) -> (Report, Vec<[f64; 6]>) {
    let mut sim = Sim::new(p, cfg).expect("sim");
    let report = sim.run(&mut |_| {}, &mut |_| {});
    let end = sim
        .bodies()
        .iter()
        .map(|b| {
            [
                b.position.x,
                b.position.y,
                b.position.z,
                b.velocity.x,
                b.velocity.y,
                b.velocity.z,
            ]
        })
        .collect();
    (report, end)
}

fn windy() -> Faults {
    Faults {
        gps_sigma_m: 0.2,
        wind: Wind {
            mean: [2.0, -1.0, 0.0],
            gust_sigma: 1.0,
            gust_tau_s: 2.0,
            turbulence_sigma: 0.3,
            ..Wind::default()
        },
        ..Faults::default()
    }
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let p = show(40);
    let cfg = || {
        let mut c = SimConfig::new(envelope());
        c.faults = windy();
        c.seed = 11;
        c
    };
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let four = rayon::ThreadPoolBuilder::new()
        .num_threads(4)
        .build()
        .unwrap();
    let (r1, s1) = one.install(|| run(p.clone(), cfg()));
    let (r4, s4) = four.install(|| run(p.clone(), cfg()));
    assert_eq!(s1, s4, "bit-identical states");
    assert_eq!(r1.closest, r4.closest);
    assert_eq!(r1.metrics["energy_j"], r4.metrics["energy_j"]);
    // And a different seed gives a different run.
    let mut c = cfg();
    c.seed = 12;
    let (_, s5) = one.install(|| run(p.clone(), c));
    assert_ne!(s1, s5);
    // The plain pass (no noise, no filter: chunked by thread count) too, for each model.
    let big = show(300);
    for dynamics in [
        DynamicsKind::point_mass(),
        DynamicsKind::quadrotor(),
        DynamicsKind::Ideal,
    ] {
        let plain = || {
            let mut c = SimConfig::new(envelope());
            c.safety = None;
            c.dynamics = dynamics;
            c.controller = ControllerKind::Pid(Default::default());
            c
        };
        let (a, sa) = one.install(|| run(big.clone(), plain()));
        let (b, sb) = four.install(|| run(big.clone(), plain()));
        assert_eq!(sa, sb, "{dynamics:?}: bit-identical states");
        assert_eq!(a.metrics["energy_j"], b.metrics["energy_j"]);
        // With noise and no filter the blocks carry each drone's held GPS error and
        // turbulence in the chunks' own copies.
        let noisy = || SimConfig {
            faults: windy(),
            ..plain()
        };
        let (a, sa) = one.install(|| run(big.clone(), noisy()));
        let (b, sb) = four.install(|| run(big.clone(), noisy()));
        assert_eq!(sa, sb, "{dynamics:?} with noise: bit-identical states");
        assert_eq!(a.metrics["energy_j"], b.metrics["energy_j"]);
    }
}

#[test]
fn each_model_tracks_the_plan_within_its_bound() {
    let p = show(30);
    // Stated bounds on the worst formation error over the run, calm air.
    for (kind, bound) in [
        (DynamicsKind::Ideal, 1e-9),
        (DynamicsKind::point_mass(), 0.15),
        (DynamicsKind::quadrotor(), 0.35),
    ] {
        let mut cfg = SimConfig::new(envelope());
        cfg.dynamics = kind;
        let (r, _) = run(p.clone(), cfg);
        let worst = r.metrics["formation_error_max_m"].max;
        assert!(
            worst <= bound,
            "{kind:?}: worst error {worst} m > {bound} m"
        );
        assert!(r.separation_kept, "{kind:?}: closest {:?}", r.closest);
        assert!(
            r.final_error_max_m < 0.05,
            "{kind:?}: settles, {}",
            r.final_error_max_m
        );
    }
    // In wind and GPS noise the quadrotor still keeps the separation.
    let mut cfg = SimConfig::new(envelope());
    cfg.faults = windy();
    let (r, _) = run(p.clone(), cfg);
    assert!(r.separation_kept, "windy: {:?}", r.closest);
    assert!(r.metrics["formation_error_max_m"].max < 1.5);
}

#[test]
fn mpc_and_pid_fly_the_plan_too() {
    let p = show(12);
    for (ctl, bound) in [
        (ControllerKind::Mpc(Default::default()), 0.6),
        (ControllerKind::Pid(Default::default()), 3.0),
    ] {
        let mut cfg = SimConfig::new(envelope());
        cfg.dynamics = DynamicsKind::point_mass();
        cfg.controller = ctl;
        let (r, _) = run(p.clone(), cfg);
        let worst = r.metrics["formation_error_max_m"].max;
        assert!(worst <= bound, "{ctl:?}: worst error {worst}");
        assert!(
            r.final_error_max_m < 0.2,
            "{ctl:?}: final {}",
            r.final_error_max_m
        );
    }
}

/// Two groups of drones swap sides straight through each other, 2 m apart within each group:
/// a plan no planner would certify.
fn crossing() -> Plan {
    let mut segments = Vec::new();
    for k in 0..10 {
        let y = k as f64 * 2.0;
        for (x0, x1, dy) in [(-15.0, 15.0, 0.3), (15.0, -15.0, -0.3)] {
            let a = Vec3::new(x0, y, 20.0);
            let b = Vec3::new(x1, y + dy, 20.0);
            segments.push(vec![
                Quintic {
                    t0: 0.0,
                    duration_s: 12.0,
                    p0: a,
                    p1: b,
                    turn: None,
                },
                Quintic {
                    t0: 12.0,
                    duration_s: 4.0,
                    p0: b,
                    p1: b,
                    turn: None,
                },
            ]);
        }
    }
    Plan {
        segments,
        phases: Vec::new(),
        duration_s: 16.0,
        proofs: Vec::new(),
        yaw: Vec::new(),
    }
}

#[test]
fn the_safety_filter_keeps_separation_where_the_plain_controller_collides() {
    for kind in [DynamicsKind::point_mass(), DynamicsKind::quadrotor()] {
        let mut plain = SimConfig::new(envelope());
        plain.dynamics = kind;
        plain.safety = None;
        let (r, _) = run(crossing(), plain);
        assert!(
            r.closest.distance_m < 0.5,
            "{kind:?}: plain controller collides: {:?}",
            r.closest
        );
        let mut safe = SimConfig::new(envelope());
        // Not a certified plan: the filter alone keeps the separation.
        safe.filter_fraction_on_plan = 1.0;
        safe.dynamics = kind;
        safe.safety = Some(SafetyParams {
            separation: Separation::sphere(1.5),
            ..SafetyParams::default()
        });
        safe.faults.wind = Wind {
            mean: [1.0, 0.0, 0.0],
            gust_sigma: 0.5,
            gust_tau_s: 2.0,
            turbulence_sigma: 0.2,
            ..Wind::default()
        };
        let (r, _) = run(crossing(), safe);
        // Stated: within 5 % of the separation despite the step, gusts and turbulence.
        assert!(
            r.closest.distance_m >= 1.5 * 0.95,
            "{kind:?}: filtered closest {:?}",
            r.closest
        );
        assert!(r.metrics["safety_active"].max > 0.0);
    }
}

#[test]
fn failures_mid_show_are_absorbed_by_gap_fill_with_separation_kept() {
    let p = show(60);
    let hold_start = p.phases[0].start_s + p.phases[0].transition_s + 1.0;
    let mut cfg = SimConfig::new(envelope());
    cfg.faults.failures = vec![
        Failure {
            drone: 3,
            at_s: hold_start,
            mode: FailureMode::Land,
        },
        Failure {
            drone: 17,
            at_s: hold_start + 0.5,
            mode: FailureMode::Fall,
        },
        Failure {
            drone: 42,
            at_s: hold_start + 1.0,
            mode: FailureMode::Land,
        },
    ];
    cfg.gapfill = true;
    let (r, _) = run(p, cfg);
    assert_eq!(r.failures.len(), 3);
    for f in &r.failures {
        assert!(
            matches!(
                f.gapfill,
                GapFillOutcome::Replanned {
                    certified: true,
                    violations: 0,
                    ..
                }
            ),
            "{f:?}"
        );
    }
    assert!(r.separation_kept, "{:?}", r.closest);
    assert!(
        r.final_error_max_m < 0.1,
        "the remaining 57 fill the sphere: {}",
        r.final_error_max_m
    );
    assert_eq!(r.metrics["flying"].min, 57.0);
}

#[test]
fn obstacles_are_avoided_in_closed_loop() {
    use aeroswarm_control::obstacles::Obstacle;
    // Four drones 3 m apart fly straight at a 3 m ball; the middle two would go through it.
    let ball = Obstacle::Sphere {
        centre: [0.0, 0.0, 20.0],
        radius: 3.0,
    };
    let count = 4;
    let segments: Vec<Vec<Quintic>> = (0..count)
        .map(|k| {
            let y = -4.5 + 3.0 * k as f64;
            let a = Vec3::new(-20.0, y, 20.0);
            let b = Vec3::new(20.0, y, 20.0);
            vec![
                Quintic {
                    t0: 0.0,
                    duration_s: 14.0,
                    p0: a,
                    p1: b,
                    turn: None,
                },
                Quintic {
                    t0: 14.0,
                    duration_s: 3.0,
                    p0: b,
                    p1: b,
                    turn: None,
                },
            ]
        })
        .collect();
    let p = Plan {
        segments,
        phases: Vec::new(),
        duration_s: 17.0,
        proofs: Vec::new(),
        yaw: Vec::new(),
    };
    let through = (0..=170)
        .flat_map(|k| (0..count).map(move |d| (d, k as f64 * 0.1)))
        .map(|(d, t)| ball.nearest(p.sample(d, t).position).1)
        .fold(f64::INFINITY, f64::min);
    assert!(through < -1.0, "the plan goes through the ball: {through}");
    for kind in [DynamicsKind::point_mass(), DynamicsKind::quadrotor()] {
        let mut cfg = SimConfig::new(envelope());
        cfg.dynamics = kind;
        cfg.filter_fraction_on_plan = 1.0;
        cfg.faults.obstacles = vec![ball.clone()];
        cfg.faults.obstacle_margin_m = 1.0;
        let (r, _) = run(p.clone(), cfg);
        let clearance = r.metrics["obstacle_clearance_m"].min;
        // Stated: the 1 m margin is kept to within 15 % (the middle drones are squeezed
        // between the ball and their neighbours; the constraints are met up to the step).
        assert!(
            clearance >= 0.85,
            "{kind:?}: came within {clearance} m of the ball"
        );
        assert!(r.separation_kept, "{kind:?}: {:?}", r.closest);
    }
}

/// Drone 0's route: east 40 m, then north 30 m, then a hold; the others start near the
/// triangle behind it.
fn route_show(n: usize) -> Plan {
    let a = Vec3::new(0.0, 0.0, 20.0);
    let b = Vec3::new(40.0, 0.0, 20.0);
    let c = Vec3::new(40.0, 30.0, 20.0);
    let mut segments = vec![vec![
        Quintic {
            t0: 0.0,
            duration_s: 20.0,
            p0: a,
            p1: b,
            turn: None,
        },
        Quintic {
            t0: 20.0,
            duration_s: 16.0,
            p0: b,
            p1: c,
            turn: None,
        },
        Quintic {
            t0: 36.0,
            duration_s: 14.0,
            p0: c,
            p1: c,
            turn: None,
        },
    ]];
    let offs =
        aeroswarm_control::formation::leader_follower::offsets("triangle", n - 1, 3.0).unwrap();
    for o in offs {
        let s = a + o + Vec3::new(0.4, -0.3, 0.5);
        segments.push(vec![Quintic {
            t0: 0.0,
            duration_s: 50.0,
            p0: s,
            p1: s,
            turn: None,
        }]);
    }
    Plan {
        segments,
        phases: Vec::new(),
        duration_s: 50.0,
        proofs: Vec::new(),
        yaw: Vec::new(),
    }
}

#[test]
fn leader_follower_keeps_the_triangle_through_loss_latency_and_a_lost_leader() {
    use aeroswarm_sim::Strategy;
    let lf = Strategy::LeaderFollower {
        pattern: "triangle".into(),
        spacing_m: 3.0,
    };
    let mut cfg = SimConfig::new(envelope());
    cfg.strategy = lf.clone();
    cfg.faults.comm.range_m = 60.0;
    cfg.faults.comm.loss = 0.2;
    cfg.faults.comm.latency_s = 0.1;
    let (r, _) = run(route_show(7), cfg);
    assert!(r.separation_kept, "{:?}", r.closest);
    assert!(
        r.final_error_max_m < 0.2,
        "holds the triangle: {}",
        r.final_error_max_m
    );
    // Stated bound while the formation swings round the corner (0.5 rad/s: the rear slots,
    // 6.7 m out, sweep at 3.4 m/s) on 10 Hz messages with 20 % loss and 0.1 s latency.
    assert!(
        r.metrics["formation_error_max_m"].max < 4.0,
        "{:?}",
        r.metrics["formation_error_max_m"]
    );
    assert!(r.promotions.is_empty());

    // The leader lands at 25 s: follower 1 takes over its route and the rest re-form on it.
    let mut cfg = SimConfig::new(envelope());
    cfg.strategy = lf;
    cfg.faults.comm.range_m = 60.0;
    cfg.faults.failures = vec![Failure {
        drone: 0,
        at_s: 25.0,
        mode: FailureMode::Land,
    }];
    let (r, _) = run(route_show(7), cfg);
    assert_eq!(r.promotions.len(), 1);
    assert_eq!(r.promotions[0].1, 1);
    assert!(
        r.final_error_max_m < 0.3,
        "re-formed: {}",
        r.final_error_max_m
    );
    assert!(r.separation_kept, "{:?}", r.closest);
}

#[test]
fn behaviour_based_formation_settles_on_its_slots_over_the_mesh() {
    use aeroswarm_control::formation::behaviour::Weights;
    use aeroswarm_sim::Strategy;
    let mut cfg = SimConfig::new(envelope());
    cfg.dynamics = DynamicsKind::point_mass();
    cfg.strategy = Strategy::Behaviour(Weights {
        min_distance: 2.0,
        ..Weights::default()
    });
    cfg.faults.comm.range_m = 8.0;
    cfg.duration_s = Some(120.0);
    let (r, _) = run(show(30), cfg);
    assert!(r.separation_kept, "{:?}", r.closest);
    // No trajectory feed-forward: it lags in transitions, and settles once the slots stop.
    assert!(r.final_error_max_m < 0.3, "final {}", r.final_error_max_m);
    assert!(r.metrics["comm_links"].max > 0.0);
    assert_eq!(
        r.metrics["comm_bytes"].max,
        r.metrics["comm_delivered"].max * aeroswarm_sim::metrics::STATE_MESSAGE_BYTES as f64
    );
}

#[test]
fn a_spinning_virtual_structure_keeps_the_plans_distances() {
    use aeroswarm_sim::Strategy;
    let p = show(30);
    let mut cfg = SimConfig::new(envelope());
    cfg.dynamics = DynamicsKind::point_mass();
    cfg.strategy = Strategy::VirtualStructure {
        yaw_rate_rad_s: 0.05,
    };
    let (r, end) = run(p.clone(), cfg);
    assert!(r.separation_kept, "{:?}", r.closest);
    assert!(
        r.final_error_max_m < 0.1,
        "on the spinning slots: {}",
        r.final_error_max_m
    );
    // Rigid motion: distances as planned, positions turned about the centroid.
    let t = r.duration_s;
    let planned: Vec<Vec3> = (0..30).map(|d| p.sample(d, t).position).collect();
    let flown: Vec<Vec3> = end.iter().map(|s| Vec3::new(s[0], s[1], s[2])).collect();
    for (a, b) in [(0, 1), (3, 17), (29, 12)] {
        let dp = (planned[a] - planned[b]).norm();
        let df = (flown[a] - flown[b]).norm();
        assert!(
            (dp - df).abs() < 0.1,
            "pair {a}-{b}: planned {dp}, flown {df}"
        );
    }
    assert!((flown[0] - planned[0]).norm() > 1.0, "the frame turned");
}

#[test]
fn the_minimum_distance_metric_is_the_true_closest_pair_at_every_row() {
    // With the filter on, the metric reads the closest pair off its neighbour lists when
    // they hold it; every row must equal a brute-force search over the flying drones.
    for (plan, fraction) in [(crossing(), 1.0), (show(40), 0.9)] {
        let mut cfg = SimConfig::new(envelope());
        cfg.filter_fraction_on_plan = fraction;
        cfg.faults = windy();
        cfg.faults.failures = vec![Failure {
            drone: 3,
            at_s: 2.0,
            mode: FailureMode::Land,
        }];
        cfg.states_every = cfg.metrics_every;
        let mut sim = Sim::new(plan, cfg).expect("sim");
        let mut truth: Vec<f64> = Vec::new();
        let mut rows: Vec<f64> = Vec::new();
        sim.run(
            &mut |s| {
                let pts: Vec<Vec3> = s
                    .bodies
                    .iter()
                    .zip(s.flying)
                    .filter(|(_, f)| **f)
                    .map(|(b, _)| b.position)
                    .collect();
                let d = aeroswarm_types::spatial::closest_pair_brute(&pts)
                    .map_or(f64::INFINITY, |c| c.distance_m);
                truth.push(d);
            },
            &mut |r| rows.push(r.min_distance_m),
        );
        assert_eq!(truth.len(), rows.len());
        assert!(rows.len() > 50);
        for (k, (a, b)) in truth.iter().zip(&rows).enumerate() {
            assert!((a - b).abs() <= 1e-12 * a.max(1.0), "row {k}: {b} vs {a}");
        }
    }
}

/// The mean tracking error of 16 drones holding a grid under GPS noise alone (0.3 m per
/// fix at `rate_hz`), stepped at `dt`, from 4 s to 24 s.
fn gps_error(rate_hz: f64, dt: f64) -> f64 {
    let mut cfg = SimConfig::new(envelope());
    cfg.dynamics = DynamicsKind::point_mass();
    cfg.controller = ControllerKind::Pid(Default::default());
    cfg.safety = None;
    cfg.dt_s = dt;
    cfg.duration_s = Some(24.0);
    cfg.metrics_every = (0.1 / dt).round() as u64;
    cfg.states_every = u64::MAX / 2;
    cfg.faults.gps_sigma_m = 0.3;
    cfg.faults.gps_rate_hz = rate_hz;
    let mut sim = Sim::new(aeroswarm_sim::scenarios::hold_grid(16), cfg).expect("sim");
    let mut errors = Vec::new();
    sim.run(&mut |_| {}, &mut |r| {
        if r.t_s > 4.0 {
            errors.push(r.formation_error_mean_m);
        }
    });
    errors.iter().sum::<f64>() / errors.len() as f64
}

#[test]
fn gps_noise_held_between_fixes_weighs_the_same_at_any_step() {
    // Fixes at 10 Hz: each error holds for 0.1 s whatever the step, so a four times finer
    // step flies the same noise.
    let (coarse, fine) = (gps_error(10.0, 0.01), gps_error(10.0, 0.0025));
    assert!(coarse > 0.005, "the noise moves the drones: {coarse}");
    let ratio = coarse / fine;
    assert!(
        (0.75..1.33).contains(&ratio),
        "10 Hz fixes: {coarse} vs {fine}"
    );
    // A fresh error at every step (a rate above the step's) is white at the step's rate:
    // its effect shrinks with the step (about √4 here), which the held fixes avoid.
    let (coarse, fine) = (gps_error(1e6, 0.01), gps_error(1e6, 0.0025));
    assert!(coarse / fine > 1.4, "per-step noise: {coarse} vs {fine}");
}

/// Two drones hovering 2 m apart, one above the other, for `separation`: the report measures
/// the pair against the show's ellipsoid, not against its horizontal distance alone.
fn stacked_pair(separation: Separation) -> Report {
    let hold = |p: Vec3| {
        vec![Quintic {
            t0: 0.0,
            duration_s: 5.0,
            p0: p,
            p1: p,
            turn: None,
        }]
    };
    let p = Plan {
        segments: vec![
            hold(Vec3::new(0.0, 0.0, 10.0)),
            hold(Vec3::new(0.0, 0.0, 12.0)),
            hold(Vec3::new(4.0, 0.0, 10.0)),
        ],
        phases: Vec::new(),
        duration_s: 5.0,
        proofs: Vec::new(),
        yaw: Vec::new(),
    };
    let mut cfg = SimConfig::new(Envelope::new(separation, LIMITS));
    cfg.dynamics = DynamicsKind::Ideal;
    cfg.safety = None;
    run(p, cfg).0
}

#[test]
fn a_pair_inside_the_downwash_ellipsoid_is_a_violation_in_the_report() {
    let sphere = stacked_pair(Separation::sphere(1.5));
    assert!(sphere.separation_kept, "{:?}", sphere.closest);
    assert!((sphere.closest.distance_m - 2.0).abs() < 1e-9);
    let downwash = stacked_pair(Separation {
        horizontal_m: 1.5,
        vertical_m: 3.0,
    });
    assert!(!downwash.separation_kept, "{:?}", downwash.closest);
    assert_eq!(downwash.closest.drones, [0, 1]);
    assert!((downwash.closest.distance_m - 2.0).abs() < 1e-9);
    assert!((downwash.closest.clearance - 2.0 / 3.0).abs() < 1e-9);
    assert_eq!(downwash.separation.vertical_m, 3.0);
    // The pair side by side (4 m) is farther in clearance than the one above (2 m of 3).
    let flat = stacked_pair(Separation {
        horizontal_m: 4.5,
        vertical_m: 1.0,
    });
    assert_eq!(flat.closest.drones, [0, 2], "{:?}", flat.closest);
}
