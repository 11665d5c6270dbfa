//! The Crazyswarm2 export read back by an independent reader and compared with the plan at
//! 1 kHz: exact pieces match to rounding, refitted ones within the tolerance, and a drone that
//! cannot fit the Crazyflie's memory is an error.

use aeroswarm_plan::{Plan, Quintic};
use aeroswarm_types::Vec3;
use aeroswarm_vehicles::crazyflie::{Fit, MAX_PIECES, bounds, certify_pieces, csv, pieces};

/// Reads the CSV as Crazyswarm2's `uav_trajectory.py` does: a header, then rows of a duration
/// and 32 coefficients; evaluates by plain powers (not Horner), independently of the writer.
fn read(text: &str) -> Vec<(f64, Vec<f64>)> {
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    assert_eq!(header.split(',').count(), 33);
    assert!(header.starts_with("Duration,x^0,x^1"));
    lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|s| s.parse().unwrap()).collect();
            assert_eq!(v.len(), 33);
            (v[0], v[1..].to_vec())
        })
        .collect()
}

fn eval(rows: &[(f64, Vec<f64>)], t: f64) -> Vec3 {
    let mut start = 0.0;
    for (k, (dur, c)) in rows.iter().enumerate() {
        if t <= start + dur || k + 1 == rows.len() {
            let tau = (t - start).min(*dur);
            let ax = |a: usize| {
                (0..8)
                    .map(|i| c[8 * a + i] * tau.powi(i as i32))
                    .sum::<f64>()
            };
            return Vec3::new(ax(0), ax(1), ax(2));
        }
        start += dur;
    }
    Vec3::zeros()
}

/// One drone flying `legs` transitions of `hop` metres back and forth, with holds between.
fn plan(legs: usize, hold: f64, hop: f64) -> Plan {
    let (a, b) = (
        Vec3::new(0.0, 0.0, 1.0),
        Vec3::new(0.0, 0.0, 1.0) + Vec3::new(0.6, -0.4, 0.7).normalize() * hop,
    );
    let mut segs = Vec::new();
    let mut t = 0.0;
    for k in 0..legs {
        let (p0, p1) = if k % 2 == 0 { (a, b) } else { (b, a) };
        segs.push(Quintic {
            t0: t,
            duration_s: 2.0,
            p0,
            p1,
            turn: None,
        });
        t += 2.0;
        segs.push(Quintic {
            t0: t,
            duration_s: hold,
            p0: p1,
            p1,
            turn: None,
        });
        t += hold;
        // A second hold right after: merged into one piece.
        segs.push(Quintic {
            t0: t,
            duration_s: hold,
            p0: p1,
            p1,
            turn: None,
        });
        t += hold;
    }
    Plan {
        segments: vec![segs],
        phases: Vec::new(),
        duration_s: t,
        proofs: Vec::new(),
        yaw: Vec::new(),
    }
}

fn worst(p: &Plan, rows: &[(f64, Vec<f64>)]) -> f64 {
    let steps = (p.duration_s * 1000.0) as usize;
    (0..=steps)
        .map(|k| {
            let t = k as f64 / 1000.0;
            (eval(rows, t) - p.sample(0, t).position).norm()
        })
        .fold(0.0, f64::max)
}

#[test]
fn exact_pieces_match_the_plan_at_1khz() {
    let p = plan(5, 1.0, 4.0);
    let (pcs, refit) = pieces(&p, 0, &fit(0.05), &envelope(1.0)).unwrap();
    assert_eq!(pcs.len(), 10, "5 legs and 5 merged holds");
    assert_eq!(refit, 0.0);
    let rows = read(&csv(&pcs));
    let e = worst(&p, &rows);
    assert!(e < 1e-6, "{e}");
}

#[test]
fn too_many_pieces_are_refitted_within_tolerance_or_refused() {
    // 20 small hops (0.3 m, a light-show shimmer): 40 pieces, over the Crazyflie's 31; a short
    // hold refits into its hop within centimetres.
    let p = plan(20, 0.25, 0.3);
    let (pcs, refit) = pieces(&p, 0, &fit(0.05), &envelope(1.0)).unwrap();
    assert!(pcs.len() <= MAX_PIECES, "{}", pcs.len());
    assert!(refit > 0.0 && refit <= 0.05, "{refit}");
    let e = worst(&p, &read(&csv(&pcs)));
    assert!(e <= 0.05 + 1e-9, "read back {e}");
    // Continuity is kept exactly: the refit holds position, velocity, acceleration at its ends.
    assert!((eval(&read(&csv(&pcs)), 0.0) - p.sample(0, 0.0).position).norm() < 1e-9);
    // A millimetre tolerance cannot be met: refused with the numbers.
    let e = pieces(&p, 0, &fit(1e-3), &envelope(1.0))
        .unwrap_err()
        .to_string();
    assert!(e.contains("more than the Crazyflie's 31"), "{e}");
}

/// The hopping drone beside a second one parked `gap` metres to the side of its path.
fn pair(gap: f64) -> Plan {
    let mut p = plan(20, 0.25, 0.3);
    let beside = Vec3::new(gap, 0.0, 1.0);
    p.segments.push(vec![Quintic {
        t0: 0.0,
        duration_s: p.duration_s,
        p0: beside,
        p1: beside,
        turn: None,
    }]);
    p
}

fn fit(tolerance_m: f64) -> Fit {
    Fit {
        tolerance_m,
        limit_margin: 0.0,
    }
}

fn envelope(sep: f64) -> aeroswarm_plan::Envelope {
    aeroswarm_plan::Envelope::new(
        aeroswarm_types::Separation::sphere(sep),
        aeroswarm_plan::PlanLimits {
            max_speed_horizontal_mps: 10.0,
            max_speed_vertical_mps: 10.0,
            max_accel_mps2: 10.0,
        },
    )
}

#[test]
fn the_continuous_time_bound_holds_between_the_samples() {
    let p = plan(20, 0.25, 0.3);
    let (pcs, refit) = pieces(&p, 0, &fit(0.05), &envelope(1.0)).unwrap();
    let b = bounds(&p, 0, &pcs, 10.0);
    // Sampled ten times finer than the bound's own samples, the refit never exceeds it.
    let rows = read(&csv(&pcs));
    let steps = (p.duration_s * 10_000.0) as usize;
    let fine = (0..=steps)
        .map(|k| {
            (eval(&rows, k as f64 / 10_000.0) - p.sample(0, k as f64 / 10_000.0).position).norm()
        })
        .fold(0.0, f64::max);
    assert!(fine <= b.deviation_m + 1e-9, "{fine} > {}", b.deviation_m);
    assert!(
        b.deviation_m >= refit && b.deviation_m < refit + 1e-3,
        "{refit} {}",
        b.deviation_m
    );
    assert!(b.speed_horizontal_mps > 0.0 && b.accel_mps2 > 0.0);
}

#[test]
fn refitted_pieces_are_certified_against_the_separation_enlarged_by_their_bound() {
    // A neighbour placed so that the plan keeps 2.002 m from it: certified against 2 m, but
    // not once the refitted drone may stray a few millimetres towards it.
    let sep = 2.0;
    let closest = |g: f64| aeroswarm_plan::certify(&pair(g), &envelope(sep)).min_separation_m;
    let mut tight = 2.35;
    for _ in 0..3 {
        tight -= closest(tight) - 2.002;
    }
    assert!((closest(tight) - 2.002).abs() < 1e-4, "{}", closest(tight));
    for (gap, ok) in [(tight, false), (2.6, true)] {
        let p = pair(gap);
        let env = envelope(sep);
        assert!(
            aeroswarm_plan::certify(&p, &env).certified,
            "the plan itself certifies at {gap}"
        );
        let pcs: Vec<_> = (0..2)
            .map(|d| pieces(&p, d, &fit(0.05), &env).unwrap().0)
            .collect();
        let refitted: Vec<bool> = pcs.iter().map(|ps| ps.iter().any(|q| q.refitted)).collect();
        assert_eq!(refitted, [true, false]);
        let r = certify_pieces(&p, &pcs, &env, &fit(0.05));
        match (ok, r) {
            (true, Ok(c)) => assert!(c.separation_scale > 1.0 && c.deviation_m > 0.0),
            (false, Err(e)) => assert!(e.to_string().contains("lower --tolerance"), "{e}"),
            (ok, r) => panic!("gap {gap}: expected ok = {ok}, got {r:?}"),
        }
    }
    // A limit the pieces break is named.
    let p = pair(5.0);
    let mut env = envelope(sep);
    env.max_accel_mps2 = 0.3;
    let pcs: Vec<_> = (0..2)
        .map(|d| pieces(&p, d, &fit(0.05), &envelope(sep)).unwrap().0)
        .collect();
    let e = certify_pieces(&p, &pcs, &env, &fit(0.05))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("drone 0: the exported pieces reach acceleration"),
        "{e}"
    );
}

#[test]
fn a_drone_parked_on_the_ground_is_never_refitted() {
    // The ground where one end of the hops holds (as if it were the pads): the free fit merges
    // holds there into hops; with them pinned no refit within the tolerance is left, so the
    // export is refused rather than move a parked drone.
    let p = plan(20, 0.25, 0.3);
    let (free, _) = pieces(&p, 0, &fit(0.05), &envelope(1.0)).unwrap();
    assert!(free.iter().any(|q| q.refitted), "the free fit refits");
    let grounded = aeroswarm_plan::Envelope {
        ground_z_m: Some(p.segments[0][0].p1.z),
        ..envelope(1.0)
    };
    let e = pieces(&p, 0, &fit(0.05), &grounded)
        .unwrap_err()
        .to_string();
    assert!(e.contains("more than the Crazyflie's 31"), "{e}");
}

/// The yaw column of a read-back piece list at `t`.
fn eval_yaw(rows: &[(f64, Vec<f64>)], t: f64) -> f64 {
    let mut start = 0.0;
    for (k, (dur, c)) in rows.iter().enumerate() {
        if t <= start + dur || k + 1 == rows.len() {
            let tau = (t - start).min(*dur);
            return (0..8).map(|i| c[24 + i] * tau.powi(i as i32)).sum();
        }
        start += dur;
    }
    0.0
}

/// A plan with headings: the yaw column carries them exactly (cut where each turn starts,
/// re-expanded), positions stay on the plan, and the pieces still fit the Crazyflie.
#[test]
fn headings_ride_in_the_yaw_column() {
    use aeroswarm_plan::yaw::YawSegment;
    let mut p = plan(4, 1.5, 4.0);
    let d = p.duration_s;
    // A turn across the first transition, one starting inside a hold, and one inside the
    // third transition (a moving segment is cut there).
    p.yaw = vec![vec![
        YawSegment {
            t0: 0.0,
            duration_s: 2.0,
            y0: 0.0,
            y1: 1.0,
        },
        YawSegment {
            t0: 2.0,
            duration_s: 1.0,
            y0: 1.0,
            y1: 1.0,
        },
        YawSegment {
            t0: 3.0,
            duration_s: 2.5,
            y0: 1.0,
            y1: -2.0,
        },
        YawSegment {
            t0: 5.5,
            duration_s: 7.0,
            y0: -2.0,
            y1: -2.0,
        },
        YawSegment {
            t0: 12.5,
            duration_s: 1.0,
            y0: -2.0,
            y1: 0.5,
        },
        YawSegment {
            t0: 13.5,
            duration_s: d - 13.5,
            y0: 0.5,
            y1: 0.5,
        },
    ]];
    let (pcs, _) = pieces(&p, 0, &fit(0.05), &envelope(1.0)).unwrap();
    assert!(pcs.len() <= MAX_PIECES && pcs.len() > 8, "{}", pcs.len());
    let rows = read(&csv(&pcs));
    let (mut yaw_err, steps) = (0.0f64, (d * 1000.0) as usize);
    for k in 0..=steps {
        let t = k as f64 / 1000.0;
        let want = aeroswarm_plan::yaw::sample(&p.yaw[0], t).0;
        yaw_err = yaw_err.max((eval_yaw(&rows, t) - want).abs());
    }
    assert!(yaw_err < 1e-9, "yaw off by {yaw_err} rad");
    let e = worst(&p, &rows);
    assert!(e < 1e-6, "positions off by {e} m");
}

/// A turn that ends where it started (its translation cancels the arc), then a hold: the turn
/// is flown, not merged into the hold as a hover, and its pieces follow the arc.
#[test]
fn a_turn_that_ends_where_it_started_is_flown_not_merged_into_a_hold() {
    let p0 = Vec3::new(100.0, 0.0, 20.0);
    let turn = aeroswarm_plan::quintic::Turn {
        centre: Vec3::new(0.0, 0.0, 20.0),
        axis: Vec3::z(),
        angle_rad: 0.7,
    };
    let segments = vec![vec![
        Quintic::straight(0.0, 2.0, p0, p0),
        Quintic {
            t0: 2.0,
            duration_s: 40.0,
            p0,
            p1: p0,
            turn: Some(turn),
        },
        Quintic::straight(42.0, 3.0, p0, p0),
    ]];
    let p = Plan {
        segments,
        phases: Vec::new(),
        duration_s: 45.0,
        proofs: Vec::new(),
        yaw: Vec::new(),
    };
    // The plan flies a loop away from p0 and back.
    assert!((p.sample(0, 22.0).position - p0).norm() > 5.0);
    let mut env = envelope(1.0);
    env.max_speed_horizontal_mps = 100.0;
    env.max_accel_mps2 = 100.0;
    let (pcs, _) = pieces(&p, 0, &fit(0.05), &env).unwrap();
    let rows = read(&csv(&pcs));
    let e = worst(&p, &rows);
    assert!(e < 0.05, "the pieces stray {e} m from the turn");
    assert!(
        pcs.iter().any(|pc| pc.refitted),
        "a turn's pieces are refits"
    );
}
