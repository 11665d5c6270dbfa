//! Map merging against ground truth: known transforms (rotated ones too) reproduce the world
//! where robots looked and leave the rest unknown; unknown transforms are recovered from the
//! maps.

use aeroswarm_coop::mapping::{Grid, LogOdds, Pose2, cast_scan, merge_known, register};

/// A 24 m × 24 m world at 0.1 m: outer walls, an inner wall with a door, two pillars, and a
/// closed room in the corner that no beam can enter.
fn world() -> Grid {
    let mut g = Grid::unknown(
        240,
        240,
        0.1,
        Pose2 {
            x: -12.0,
            y: -12.0,
            theta: 0.0,
        },
    );
    for j in 0..240 {
        for i in 0..240 {
            let wall = i < 2 || j < 2 || i >= 238 || j >= 238
                || (i == 120 && !(100..130).contains(&j))
                || ((60..75).contains(&i) && (160..175).contains(&j))
                || ((170..180).contains(&i) && (40..60).contains(&j))
                // the closed room: walls around [200, 236) × [200, 236)
                || ((i == 200 || i == 201) && j >= 200) || ((j == 200 || j == 201) && i >= 200);
            g.data[j * 240 + i] = if wall { 100 } else { 0 };
        }
    }
    g
}

/// Robot `start`'s map in its own frame, from sweeps at `poses` (world).
fn local_map(world: &Grid, start: Pose2, poses: &[Pose2]) -> Grid {
    let frame = Grid::unknown(
        400,
        400,
        0.1,
        Pose2 {
            x: -20.0,
            y: -20.0,
            theta: 0.0,
        },
    );
    let mut m = LogOdds::new(frame);
    let inv = start.inverse();
    for p in poses {
        let scan = cast_scan(world, *p, 720, 12.0);
        m.integrate(inv.compose(p), &scan);
    }
    m.to_grid()
}

fn poses(points: &[(f64, f64)]) -> Vec<Pose2> {
    points
        .iter()
        .map(|&(x, y)| Pose2 { x, y, theta: 0.3 })
        .collect()
}

#[test]
fn known_transforms_reproduce_the_world_and_unknown_stays_unknown() {
    let w = world();
    let ta = Pose2 {
        x: -6.0,
        y: -6.0,
        theta: 0.0,
    };
    let tb = Pose2 {
        x: 5.0,
        y: 3.0,
        theta: 0.7,
    };
    let a = local_map(&w, ta, &poses(&[(-6.0, -6.0), (-6.0, 5.0), (-2.0, 0.0)]));
    let b = local_map(&w, tb, &poses(&[(5.0, 3.0), (6.0, -6.0), (3.0, 8.0)]));
    let frame = Grid::unknown(240, 240, 0.1, w.origin);
    let merged = merge_known(&[(&a, ta), (&b, tb)], &frame);
    let (mut known, mut right) = (0, 0);
    for k in 0..merged.data.len() {
        let v = merged.data[k];
        if v < 0 {
            continue;
        }
        known += 1;
        if (v >= 50) == (w.data[k] >= 50) {
            right += 1;
        }
    }
    let acc = right as f64 / known as f64;
    assert!(known > 20_000, "{known} cells known");
    assert!(acc > 0.95, "cell accuracy {acc}");
    // Inside the closed room nothing was seen: unknown, not free.
    for j in 210..235 {
        for i in 210..235 {
            assert_eq!(merged.data[j * 240 + i], -1, "cell ({i}, {j})");
        }
    }
    // Each robot alone knows less than the merge.
    let alone = merge_known(&[(&a, ta)], &frame);
    let known_a = alone.data.iter().filter(|&&v| v >= 0).count();
    assert!(known > known_a + 5000, "{known} vs {known_a}");
}

#[test]
fn unknown_transforms_are_recovered_from_the_maps() {
    let w = world();
    let ta = Pose2 {
        x: -4.0,
        y: -5.0,
        theta: 0.0,
    };
    let tb = Pose2 {
        x: 2.0,
        y: 1.0,
        theta: 1.1,
    };
    let shared = [(-4.0, -5.0), (-1.0, 2.0), (4.0, -4.0)];
    let a = local_map(&w, ta, &poses(&shared));
    let b = local_map(&w, tb, &poses(&[(2.0, 1.0), (4.0, -4.0), (-1.0, 2.0)]));
    let reg = register(&a, &b, 10.0);
    let (est, conf) = (reg.transform, reg.confidence);
    let truth = ta.inverse().compose(&tb);
    let dth = aeroswarm_coop::localization::model::wrap(est.theta - truth.theta)
        .abs()
        .to_degrees();
    let dxy = ((est.x - truth.x).powi(2) + (est.y - truth.y).powi(2)).sqrt();
    assert!(
        dth < 1.5 && dxy < 0.25,
        "estimated {est:?}, truth {truth:?} ({dth}°, {dxy} m)"
    );
    assert!(conf > 0.6, "confidence {conf}");
    assert!(reg.runner_up < 0.9, "a clear winner: {reg:?}");
}
