//! Cooperative localization against the truth: convergence with perfect sensors, consistency
//! (NEES) across seeds, gating of injected outliers, and both filters beating dead reckoning.

use aeroswarm_coop::localization::model::ProcessNoise;
use aeroswarm_coop::localization::scenario::{Relative, Scenario};

fn small(seed: u64) -> Scenario {
    Scenario {
        robots: 8,
        duration_s: 60.0,
        seed,
        ..Scenario::default()
    }
}

/// Wilson–Hilferty approximation of the χ² quantile with `k` degrees of freedom.
fn chi2(k: f64, z: f64) -> f64 {
    k * (1.0 - 2.0 / (9.0 * k) + z * (2.0 / (9.0 * k)).sqrt()).powi(3)
}

#[test]
fn with_perfect_sensors_both_filters_converge_to_the_truth() {
    for relative in [Relative::RangeBearing, Relative::RelativePosition] {
        let s = Scenario {
            odometry: ProcessNoise {
                speed_mps: 1e-4,
                yaw_rate_rad_s: 1e-5,
                slip_m: 1e-5,
            },
            range_sigma_m: 1e-3,
            bearing_sigma_rad: 1e-4,
            fix_sigma_m: 1e-2,
            loss: 0.0,
            init_sigma_m: 1.0,
            // With metres of initial error and millimetre noise, the first innovations are
            // hundreds of sigmas: nothing to gate here.
            gate: None,
            duration_s: 120.0,
            relative,
            ..small(3)
        };
        let o = s.run().unwrap();
        let last_err =
            |pick: fn(&aeroswarm_coop::localization::scenario::TrackPoint) -> [f64; 2]| {
                o.tracks
                    .iter()
                    .map(|tr| {
                        let p = tr.last().unwrap();
                        let e = pick(p);
                        ((e[0] - p.truth[0]).powi(2) + (e[1] - p.truth[1]).powi(2)).sqrt()
                    })
                    .fold(0.0, f64::max)
            };
        let c = last_err(|p| p.central);
        let d = last_err(|p| p.distributed);
        let dr = last_err(|p| p.dead_reckoning);
        assert!(c < 0.01, "{relative:?}: central off by {c} m at the end");
        // Covariance intersection throws information away to stay safe: it converges more
        // slowly (about 9 cm worst case after 120 s here, against under 1 cm centralised).
        assert!(
            d < 0.15,
            "{relative:?}: distributed off by {d} m at the end"
        );
        assert!(dr > 0.3, "dead reckoning keeps its initial error ({dr} m)");
    }
}

#[test]
fn nees_is_consistent_across_seeds_and_ci_is_conservative() {
    let runs: Vec<_> = (0..12).map(|seed| small(seed).run().unwrap()).collect();
    // The average NEES over runs and robots (3 dof × 8 robots × 12 runs) within its 95 % χ²
    // band, overall and at most steps (successive steps are correlated, so not all).
    let k = 3.0 * 8.0 * runs.len() as f64;
    let (lo, hi) = (chi2(k, -1.96) / (k / 3.0), chi2(k, 1.96) / (k / 3.0));
    let steps = runs[0].nees_central.len();
    let inside = (0..steps)
        .filter(|&t| {
            let a = runs.iter().map(|r| r.nees_central[t]).sum::<f64>() / runs.len() as f64;
            a >= lo && a <= hi
        })
        .count();
    assert!(
        inside as f64 >= 0.6 * steps as f64,
        "only {inside} of {steps} steps inside [{lo:.2}, {hi:.2}]"
    );
    let anees_c = runs.iter().map(|r| r.anees_central).sum::<f64>() / runs.len() as f64;
    let anees_d = runs.iter().map(|r| r.anees_distributed).sum::<f64>() / runs.len() as f64;
    assert!(
        (lo..hi).contains(&anees_c),
        "central ANEES {anees_c} outside [{lo:.2}, {hi:.2}]"
    );
    assert!(
        anees_d < hi,
        "distributed ANEES {anees_d}: CI must not be overconfident"
    );
    for r in &runs {
        assert!(r.rmse_central_m < r.rmse_distributed_m * 1.05, "{r:?}");
        assert!(
            r.rmse_distributed_m < r.rmse_dead_reckoning_m,
            "{} vs {}",
            r.rmse_distributed_m,
            r.rmse_dead_reckoning_m
        );
    }
}

#[test]
fn gating_rejects_injected_outliers() {
    let with = Scenario {
        outlier_probability: 0.05,
        ..small(5)
    };
    let gated = with.run().unwrap();
    let open = Scenario {
        gate: None,
        ..with.clone()
    }
    .run()
    .unwrap();
    let clean = small(5).run().unwrap();
    assert!(gated.outliers > 100, "{}", gated.outliers);
    // Nearly every outlier is caught, and few good measurements are lost with it.
    assert!(
        gated.rejected_central as f64 >= 0.9 * gated.outliers as f64,
        "{} of {}",
        gated.rejected_central,
        gated.outliers
    );
    assert!((gated.rejected_central as f64) < 1.2 * gated.outliers as f64 + 20.0);
    assert!(
        gated.rmse_central_m < 1.5 * clean.rmse_central_m,
        "{} vs clean {}",
        gated.rmse_central_m,
        clean.rmse_central_m
    );
    assert!(
        open.rmse_central_m > 2.0 * gated.rmse_central_m,
        "ungated {} vs gated {}",
        open.rmse_central_m,
        gated.rmse_central_m
    );
}

#[test]
fn same_seed_same_run_and_bad_scenarios_are_named() {
    let a = small(9).run().unwrap();
    let b = small(9).run().unwrap();
    assert_eq!(a.rmse_central_m, b.rmse_central_m);
    assert_eq!(a.tracks, b.tracks);
    let cases = [
        (
            Scenario {
                robots: 0,
                ..Scenario::default()
            },
            "robots",
        ),
        (
            Scenario {
                rate_hz: 0.0,
                ..Scenario::default()
            },
            "rate_hz",
        ),
        (
            Scenario {
                loss: 1.0,
                ..Scenario::default()
            },
            "loss",
        ),
        (
            Scenario {
                gate: Some(1.5),
                ..Scenario::default()
            },
            "gate",
        ),
    ];
    for (s, want) in cases {
        let e = s.run().unwrap_err().to_string();
        assert!(e.contains(want), "{e}");
    }
}

/// A measurement or neighbour with a number that is not finite (from a network, say) never
/// passes the gate, so it cannot turn the estimate into NaN — even with the gate open.
#[test]
fn a_non_finite_measurement_or_neighbour_is_rejected_not_fused() {
    use aeroswarm_coop::localization::distributed::LocalFilter;
    use aeroswarm_coop::localization::model::{Cov, Measurement, State};
    use nalgebra::Matrix2;
    let x = State::from([0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let p = Cov::identity() * 0.1;
    let r = Matrix2::identity() * 0.01;
    let neighbour = (
        State::from([5.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        Cov::identity() * 0.1,
    );
    for gate in [9.21, f64::INFINITY] {
        let mut f = LocalFilter::new(x, p, ProcessNoise::default(), gate);
        let bad = [
            (
                Measurement::RangeBearing {
                    target: 1,
                    z: [f64::NAN, 0.0],
                },
                Some(neighbour),
            ),
            (
                Measurement::Fix {
                    z: [f64::INFINITY, 0.0],
                },
                None,
            ),
            (
                Measurement::RangeBearing {
                    target: 1,
                    z: [5.0, 0.0],
                },
                Some((
                    State::from([f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]),
                    Cov::identity(),
                )),
            ),
        ];
        for (m, nb) in bad {
            assert!(!f.update(&m, &r, nb.as_ref()), "{m:?} with gate {gate}");
        }
        assert_eq!(f.rejected, 3);
        assert!(f.x.iter().all(|v| v.is_finite()) && f.p.iter().all(|v| v.is_finite()));
    }
}
