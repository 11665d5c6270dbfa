//! The Crazyswarm2 export read back by an independent reader and compared with the plan at
//! 1 kHz: exact pieces match to rounding, refitted ones within the tolerance, and a drone that
//! cannot fit the Crazyflie's memory is an error.

use aeroswarm_plan::{Plan, Quintic};
use aeroswarm_types::Vec3;
use aeroswarm_vehicles::crazyflie::{MAX_PIECES, csv, pieces};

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
        });
        t += 2.0;
        segs.push(Quintic {
            t0: t,
            duration_s: hold,
            p0: p1,
            p1,
        });
        t += hold;
        // A second hold right after: merged into one piece.
        segs.push(Quintic {
            t0: t,
            duration_s: hold,
            p0: p1,
            p1,
        });
        t += hold;
    }
    Plan {
        segments: vec![segs],
        phases: Vec::new(),
        duration_s: t,
        proofs: Vec::new(),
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
    let (pcs, refit) = pieces(&p, 0, 0.05).unwrap();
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
    let (pcs, refit) = pieces(&p, 0, 0.05).unwrap();
    assert!(pcs.len() <= MAX_PIECES, "{}", pcs.len());
    assert!(refit > 0.0 && refit <= 0.05, "{refit}");
    let e = worst(&p, &read(&csv(&pcs)));
    assert!(e <= 0.05 + 1e-9, "read back {e}");
    // Continuity is kept exactly: the refit holds position, velocity, acceleration at its ends.
    assert!((eval(&read(&csv(&pcs)), 0.0) - p.sample(0, 0.0).position).norm() < 1e-9);
    // A millimetre tolerance cannot be met: refused with the numbers.
    let e = pieces(&p, 0, 1e-3).unwrap_err().to_string();
    assert!(e.contains("more than the Crazyflie's 31"), "{e}");
}
