//! Headings planned over real plans: every track is a continuous profile within the rate
//! limit, each drone faces what its formation asks when it is on time, and the certificate
//! catches a track that breaks the limit or jumps.

use aeroswarm_plan::yaw::{Heading, YawSegment, check, plan_yaw, sample, wrap_difference};
use aeroswarm_plan::{
    Envelope, Objective, PhaseInput, PlanInput, PlanLimits, Separation, Violation,
};
use aeroswarm_types::Vec3;
use proptest::prelude::*;

fn limits() -> PlanLimits {
    PlanLimits {
        max_speed_horizontal_mps: 8.0,
        max_speed_vertical_mps: 3.0,
        max_accel_mps2: 4.0,
    }
}

/// Three drones in a row flying to `k` random formations of three points 4 m apart.
fn a_plan(offsets: &[(f64, f64, f64)], holds: &[f64]) -> aeroswarm_plan::Plan {
    let start = (0..3)
        .map(|i| Vec3::new(4.0 * i as f64, 0.0, 10.0))
        .collect();
    let phases = offsets
        .iter()
        .zip(holds)
        .enumerate()
        .map(|(k, (&(x, y, a), &hold_s))| PhaseInput {
            name: format!("f{k}"),
            targets: (0..3)
                .map(|i| {
                    let r = 4.0 * i as f64;
                    Vec3::new(x + r * a.cos(), y + r * a.sin(), 10.0)
                })
                .collect(),
            transition_s: None,
            hold_s,
            arrive_at_s: None,
            motion: None,
            groups: None,
        })
        .collect();
    aeroswarm_plan::plan(&PlanInput {
        start,
        phases,
        envelope: Envelope::new(Separation::sphere(1.0), limits()),
        check_transitions: false,
        objective: Objective::SumSquared,
    })
    .unwrap()
}

fn heading(kind: u8, value: f64) -> Option<Heading> {
    match kind {
        0 => None,
        1 => Some(Heading::Fixed { yaw_rad: value }),
        2 => Some(Heading::Centre {
            centre: [value, -value, 0.0],
        }),
        3 => Some(Heading::Outward {
            centre: [value, value, 0.0],
        }),
        _ => Some(Heading::Travel),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn headings_are_smooth_within_the_rate_and_on_target_when_on_time(
        offsets in prop::collection::vec((-30.0..30.0f64, -30.0..30.0f64, -3.2..3.2f64), 1..5),
        holds in prop::collection::vec(0.0..8.0f64, 5),
        kinds in prop::collection::vec((0u8..5, -7.0..7.0f64), 5),
        rate_deg in 10.0..400.0f64,
    ) {
        let plan = a_plan(&offsets, &holds[..offsets.len()]);
        let rate = rate_deg.to_radians();
        // Phase 0 is the first formation (the plan does not start on a ground grid).
        let headings: Vec<Option<Heading>> = (0..plan.phases.len())
            .map(|k| kinds.get(k).and_then(|&(kind, v)| heading(kind, v)))
            .collect();
        let Ok(y) = plan_yaw(&plan, &headings, Some(0.3), rate) else {
            // Only a turn that runs past the end may be refused; then the last hold is short.
            return Ok(());
        };
        let (peak, problems) = check(&y.tracks, 3, plan.duration_s, rate);
        prop_assert!(problems.is_empty(), "{problems:?}");
        prop_assert!(peak <= rate * (1.0 + 1e-9));
        for (d, track) in y.tracks.iter().enumerate() {
            prop_assert_eq!(track[0].y0, 0.3);
            // Sampled finely, the track never moves faster than the limit.
            let n = 4000;
            let mut prev = sample(track, 0.0).0;
            for i in 1..=n {
                let t = plan.duration_s * i as f64 / n as f64;
                let (yaw, r, _) = sample(track, t);
                prop_assert!(r.abs() <= rate * (1.0 + 1e-9));
                let dt = plan.duration_s / n as f64;
                prop_assert!((yaw - prev).abs() <= rate * dt * (1.0 + 1e-6) + 1e-12);
                prev = yaw;
            }
            // A phase whose turns were on time faces its target from the arrival to the end
            // of the hold.
            for (k, ph) in plan.phases.iter().enumerate() {
                let Some(h) = &headings[k] else { continue };
                if y.lags[k] > 1e-9 {
                    continue;
                }
                let at = ph.start_s + ph.transition_s;
                let here = plan.sample(d, at).position;
                let from = plan.sample(d, ph.start_s).position;
                let want = match *h {
                    Heading::Fixed { yaw_rad } => Some(yaw_rad),
                    Heading::Centre { centre } => {
                        let v = Vec3::from(centre) - here;
                        (v.xy().norm() >= 0.01).then(|| v.y.atan2(v.x))
                    }
                    Heading::Outward { centre } => {
                        let v = here - Vec3::from(centre);
                        (v.xy().norm() >= 0.01).then(|| v.y.atan2(v.x))
                    }
                    Heading::Travel => {
                        let v = here - from;
                        (v.xy().norm() >= 0.01).then(|| v.y.atan2(v.x))
                    }
                };
                let Some(want) = want else { continue };
                let next = plan.phases.get(k + 1).map_or(plan.duration_s, |n| n.start_s);
                // Travel faces its direction from the departure on.
                let from_t = if matches!(h, Heading::Travel) { ph.start_s } else { at };
                for t in [from_t, 0.5 * (from_t + next)] {
                    if headings.get(k + 1).is_some_and(|h| matches!(h, Some(Heading::Travel))) && t > from_t {
                        continue; // the next formation may turn in this hold
                    }
                    let got = sample(track, t).0;
                    prop_assert!(wrap_difference(got, want).abs() < 1e-6,
                        "drone {d} phase {k} at {t}: {got} vs {want}");
                }
            }
        }
    }
}

/// A track that turns too fast or jumps is refused by the certificate, with the drone named.
#[test]
fn the_certificate_checks_the_tracks() {
    let mut plan = a_plan(&[(10.0, 5.0, 0.5)], &[4.0]);
    let mut env = Envelope::new(Separation::sphere(1.0), limits());
    env.max_yaw_rate_rad_s = Some(1.0);
    let y = plan_yaw(&plan, &[Some(Heading::Travel)], None, 1.0).unwrap();
    plan.yaw = y.tracks;
    let c = aeroswarm_plan::certify(&plan, &env);
    assert!(c.certified, "{:?}", c.violations);
    assert!(c.max_yaw_rate_rad_s.unwrap() <= 1.0 + 1e-9);

    let mut fast = plan.clone();
    let d = plan.duration_s;
    fast.yaw[1] = vec![
        YawSegment {
            t0: 0.0,
            duration_s: 1.0,
            y0: 0.0,
            y1: 3.0,
        },
        YawSegment {
            t0: 1.0,
            duration_s: d - 1.0,
            y0: 3.0,
            y1: 3.0,
        },
    ];
    let c = aeroswarm_plan::certify(&fast, &env);
    assert!(!c.certified);
    assert!(
        matches!(&c.violations[..], [Violation::Limit { what, drone: 1, .. }] if what == "yaw_rate")
    );

    let mut jump = plan.clone();
    jump.yaw[2] = vec![
        YawSegment {
            t0: 0.0,
            duration_s: 1.0,
            y0: 0.0,
            y1: 0.0,
        },
        YawSegment {
            t0: 1.0,
            duration_s: d - 1.0,
            y0: 1.0,
            y1: 1.0,
        },
    ];
    let c = aeroswarm_plan::certify(&jump, &env);
    assert!(
        matches!(&c.violations[..], [Violation::Yaw { drone: 2, .. }]),
        "{:?}",
        c.violations
    );

    let mut none = plan.clone();
    none.yaw.pop();
    assert!(!aeroswarm_plan::certify(&none, &env).certified);
    env.max_yaw_rate_rad_s = None;
    assert!(!aeroswarm_plan::certify(&plan, &env).certified);
}
