//! The certificate against hostile `trajectories.json` files: each class of file that once
//! talked `certify` into "certified" (or crashed it) is rebuilt here, and a property test
//! throws random and adversarial files at it and holds every "certified" against an
//! independent dense sampler with exact refinement that evaluates the file's own coefficients.

use aeroswarm_plan::Envelope;
use aeroswarm_plan::certify;
use aeroswarm_plan::certify::{Separation, Violation};
use aeroswarm_plan::file::{DroneFile, FORMAT, FileError, SegmentFile, TrajectoriesFile, VERSION};
use proptest::prelude::*;

fn blend_coefficients(p0: [f64; 3], p1: [f64; 3]) -> [[f64; 6]; 3] {
    let mut c = [[0.0; 6]; 3];
    for ax in 0..3 {
        let d = p1[ax] - p0[ax];
        c[ax] = [p0[ax], 0.0, 0.0, 10.0 * d, -15.0 * d, 6.0 * d];
    }
    c
}

fn seg(t0: f64, duration_s: f64, p0: [f64; 3], p1: [f64; 3]) -> SegmentFile {
    SegmentFile {
        t0,
        duration_s,
        p0,
        p1,
        coefficients: Some(blend_coefficients(p0, p1)),
        turn: None,
    }
}

fn limits(sep: f64, ground: Option<f64>) -> Envelope {
    Envelope {
        separation: Separation::sphere(sep),
        max_speed_horizontal_mps: 1000.0,
        max_speed_vertical_mps: 1000.0,
        max_accel_mps2: 1000.0,
        geofence: None,
        altitude_ceiling_m: 100_000.0,
        ground_z_m: ground,
        altitude_floor_m: None,
        no_fly: None,
        max_yaw_rate_rad_s: None,
        vehicles: None,
    }
}

fn file(drones: Vec<Vec<SegmentFile>>, limits: Envelope) -> TrajectoriesFile {
    let duration_s = drones
        .iter()
        .flatten()
        .map(|s| s.t0 + s.duration_s)
        .fold(0.0, f64::max);
    TrajectoriesFile {
        format: FORMAT.into(),
        version: VERSION,
        frame: "ENU".into(),
        duration_s,
        limits,
        drones: drones
            .into_iter()
            .enumerate()
            .map(|(id, segments)| DroneFile {
                id,
                segments,
                yaw: None,
            })
            .collect(),
        proofs: Vec::new(),
    }
}

/// Parses the file from its JSON text, as `aeroswarm certify` does, and certifies it.
fn certify_text(f: &TrajectoriesFile) -> Result<aeroswarm_plan::Certificate, FileError> {
    let text = serde_json::to_string(f).unwrap();
    let back: TrajectoriesFile = serde_json::from_str(&text).unwrap();
    let (plan, limits) = back.to_plan()?;
    Ok(certify(&plan, &limits))
}

#[test]
fn a_ground_above_the_floor_cannot_exempt_flying_drones() {
    // Drone 0 takes off from the ground and hovers 0.5 m from drone 1, which hovers at 10 m
    // all show. A ground of 100 m once made both "parked" once at rest.
    let drones = vec![
        vec![
            seg(0.0, 1.0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
            seg(1.0, 4.0, [0.0, 0.0, 0.0], [0.0, 0.0, 10.0]),
            seg(5.0, 5.0, [0.0, 0.0, 10.0], [0.0, 0.0, 10.0]),
        ],
        vec![seg(0.0, 10.0, [0.5, 0.0, 10.0], [0.5, 0.0, 10.0])],
    ];
    let f = file(drones.clone(), limits(1.5, Some(100.0)));
    let e = certify_text(&f).unwrap_err();
    assert!(
        e.to_string().contains("`limits.ground_z_m`") && e.to_string().contains("lowest point"),
        "{e}"
    );
    // Called directly (no file check), the ground is still capped at the plan's floor.
    let (plan, _) = file(drones.clone(), limits(1.5, None)).to_plan().unwrap();
    let c = certify(&plan, &limits(1.5, Some(100.0)));
    assert!(!c.certified);
    assert!(
        (c.min_separation_m - 0.5).abs() < 1e-9,
        "{}",
        c.min_separation_m
    );
    // With the real ground (0 m) drone 0 is parked only before it takes off.
    let c = certify_text(&file(drones, limits(1.5, Some(0.0)))).unwrap();
    assert!(!c.certified);
    assert!((c.min_separation_m - 0.5).abs() < 1e-9);
}

#[test]
fn a_drone_sliding_along_the_ground_through_a_parked_one_is_caught() {
    let drones = vec![
        vec![seg(0.0, 6.0, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])],
        vec![
            seg(0.0, 4.0, [-5.0, 0.0, 0.0], [5.0, 0.0, 0.0]),
            seg(4.0, 2.0, [5.0, 0.0, 0.0], [5.0, 0.0, 0.0]),
        ],
        // A third drone parked 1 m from drone 0: both parked, exempt (a ground grid).
        vec![seg(0.0, 6.0, [0.0, 20.0, 0.0], [0.0, 20.0, 0.0])],
        vec![seg(0.0, 6.0, [1.0, 20.0, 0.0], [1.0, 20.0, 0.0])],
    ];
    let c = certify_text(&file(drones, limits(1.5, Some(0.0)))).unwrap();
    assert!(!c.certified);
    assert!(c.min_separation_m < 1e-9, "{}", c.min_separation_m);
    assert!(
        (c.closest_time_s - 2.0).abs() < 1e-6,
        "{}",
        c.closest_time_s
    );
    assert_eq!(c.closest_pair, [0, 1]);
    assert_eq!(c.violation_count, 1, "{:?}", c.violations);
}

#[test]
fn separations_below_the_stated_minimum_are_refused() {
    let drones = vec![
        vec![seg(0.0, 2.0, [0.0, 0.0, 5.0], [0.0, 0.0, 5.0])],
        vec![seg(0.0, 2.0, [0.3, 0.0, 5.0], [0.3, 0.0, 5.0])],
    ];
    for sep in [0.0, 1e-9, 0.009, -1.0] {
        let e = certify_text(&file(drones.clone(), limits(sep, None))).unwrap_err();
        assert!(
            e.to_string().contains("`limits.separation.horizontal_m`")
                && e.to_string().contains("0.01"),
            "{e}"
        );
        // The library refuses them too, whatever the caller.
        let (plan, _) = file(drones.clone(), limits(1.0, None)).to_plan().unwrap();
        let c = certify(&plan, &limits(sep, None));
        assert!(!c.certified);
        assert!(matches!(c.violations[0], Violation::InvalidLimits { .. }));
    }
    // At the minimum the closest distance reported is the real one.
    let c = certify_text(&file(drones, limits(0.01, None))).unwrap();
    assert!(c.certified);
    assert!(
        (c.min_separation_m - 0.3).abs() < 1e-12,
        "{}",
        c.min_separation_m
    );
}

#[test]
fn coefficients_that_disagree_with_p0_p1_are_refused() {
    let mut drones = vec![
        vec![seg(0.0, 4.0, [-5.0, 0.0, 5.0], [5.0, 0.0, 5.0])],
        vec![seg(0.0, 4.0, [0.0, -5.0, 5.0], [0.0, 5.0, 5.0])],
    ];
    // The coefficients of drone 1 on drone 0: checked one way, flown another.
    drones[0][0].coefficients = drones[1][0].coefficients;
    let e = certify_text(&file(drones.clone(), limits(1.5, None))).unwrap_err();
    assert!(
        e.to_string()
            .starts_with("`drones[0].segments[0]`: `coefficients[0][0]`"),
        "{e}"
    );
    // A rounding-sized difference is accepted; a millimetre is not.
    drones[0][0].coefficients = Some(blend_coefficients([-5.0, 0.0, 5.0], [5.0, 0.0, 5.0]));
    drones[0][0].coefficients.as_mut().unwrap()[0][3] += 1e-12;
    assert!(certify_text(&file(drones.clone(), limits(1.5, None))).is_ok());
    drones[0][0].coefficients.as_mut().unwrap()[0][3] += 1e-3;
    assert!(certify_text(&file(drones, limits(1.5, None))).is_err());
}

#[test]
fn frames_unknown_keys_durations_and_times_are_checked() {
    let drones = vec![
        vec![seg(0.0, 2.0, [0.0, 0.0, 5.0], [0.0, 0.0, 5.0])],
        vec![seg(0.0, 2.0, [3.0, 0.0, 5.0], [3.0, 0.0, 5.0])],
    ];
    let good = file(drones.clone(), limits(1.5, None));
    assert!(certify_text(&good).unwrap().certified);
    let mut f = good.clone();
    f.frame = "NED".into();
    assert!(matches!(certify_text(&f), Err(FileError::Frame(_))));
    let mut f = good.clone();
    f.duration_s = 50.0;
    assert!(
        certify_text(&f)
            .unwrap_err()
            .to_string()
            .starts_with("`duration_s`")
    );
    let mut f = file(
        vec![
            vec![seg(-1.0, 3.0, [0.0, 0.0, 5.0], [0.0, 0.0, 5.0])],
            vec![seg(-1.0, 3.0, [3.0, 0.0, 5.0], [3.0, 0.0, 5.0])],
        ],
        limits(1.5, None),
    );
    f.duration_s = 2.0;
    assert!(
        certify_text(&f)
            .unwrap_err()
            .to_string()
            .contains("`t0` must be ≥ 0")
    );
    // Unknown keys anywhere in the limits are a parse error with the key's name.
    let text = serde_json::to_string(&good).unwrap();
    for (from, to) in [
        ("\"ground_z_m\"", "\"ground_z\""),
        (
            "\"max_accel_mps2\"",
            "\"exempt_below_m\":100,\"max_accel_mps2\"",
        ),
        ("\"vertical_m\"", "\"radius_m\":0.1,\"vertical_m\""),
    ] {
        let bad = if text.contains(from) {
            text.replacen(from, to, 1)
        } else {
            text.replacen("\"max_accel_mps2\"", "\"ground_z\":9,\"max_accel_mps2\"", 1)
        };
        let e = serde_json::from_str::<TrajectoriesFile>(&bad).unwrap_err();
        assert!(e.to_string().contains("unknown field"), "{e}");
    }
}

#[test]
fn huge_flights_are_refused_or_bounded() {
    // A 1e8 m flight once asked for 4.8 GB of slices: now beyond the coordinate limit.
    let drones = vec![
        vec![seg(0.0, 10.0, [0.0, 0.0, 5.0], [1e8, 0.0, 5.0])],
        vec![seg(0.0, 10.0, [0.0, 3.0, 5.0], [0.0, 3.0, 5.0])],
    ];
    let e = certify_text(&file(drones, limits(1.5, None))).unwrap_err();
    assert!(e.to_string().contains("±100000 m"), "{e}");
    // At the limit, at the smallest separation: bounded slices, and still exact.
    let drones = vec![
        vec![seg(0.0, 1000.0, [-1e5, 0.0, 5.0], [1e5, 0.0, 5.0])],
        vec![seg(0.0, 1000.0, [0.0, 0.05, 5.0], [0.0, 0.05, 5.0])],
        vec![seg(0.0, 1000.0, [1e5, 1.0, 5.0], [-1e5, 1.0, 5.0])],
    ];
    let c = certify_text(&file(drones.clone(), limits(0.01, None))).unwrap();
    assert!(c.certified, "{:?}", c.violations);
    assert!(
        (c.min_separation_m - 0.05).abs() < 1e-9,
        "{}",
        c.min_separation_m
    );
    let c = certify_text(&file(drones, limits(0.06, None))).unwrap();
    assert!(!c.certified);
    // Times past a day, and segments shorter than a millisecond, are refused.
    let long = vec![
        vec![seg(0.0, 1e6, [0.0, 0.0, 5.0], [0.0, 0.0, 5.0])],
        vec![seg(0.0, 1e6, [3.0, 0.0, 5.0], [3.0, 0.0, 5.0])],
    ];
    assert!(certify_text(&file(long, limits(1.5, None))).is_err());
    let blink = vec![
        vec![seg(0.0, 1e-7, [0.0, 0.0, 5.0], [9.0, 0.0, 5.0])],
        vec![seg(0.0, 1e-7, [3.0, 0.0, 5.0], [3.0, 0.0, 5.0])],
    ];
    let e = certify_text(&file(blink, limits(1.5, None))).unwrap_err();
    assert!(
        e.to_string().contains("`duration_s` must be ≥ 0.001 s"),
        "{e}"
    );
}

#[test]
fn extreme_proof_potentials_neither_panic_nor_hide_an_approach() {
    use aeroswarm_plan::certify::LegProof;
    // A synchronised leg in which drones 0 and 1 swap through each other.
    let drones = vec![
        vec![seg(0.0, 4.0, [-3.0, 0.0, 5.0], [3.0, 0.0, 5.0])],
        vec![seg(0.0, 4.0, [3.0, 0.0, 5.0], [-3.0, 0.0, 5.0])],
        vec![seg(0.0, 4.0, [0.0, 9.0, 5.0], [0.0, 12.0, 5.0])],
    ];
    for v in [-1e14, -1e15, 1e15, -1e300, 1e300] {
        let mut f = file(drones.clone(), limits(1.5, None));
        f.proofs.push(LegProof {
            t0: 0.0,
            duration_s: 4.0,
            start: vec![v; 3],
            goal: vec![v; 3],
        });
        match certify_text(&f) {
            Ok(c) => {
                assert!(!c.certified, "potentials {v}");
                assert!(c.min_separation_m < 1e-9);
            }
            Err(e) => {
                assert!(v.abs() > 1e15, "{v}: {e}");
                assert!(e.to_string().starts_with("`proofs[0]`"), "{e}");
            }
        }
    }
}

/// The independent reference: every pair sampled densely in every window between segment
/// boundaries, each local minimum refined by golden-section search, positions evaluated from
/// the file's `coefficients` (what a vehicle would fly), with its own reading of the parked
/// rule (both drones at rest at the ground, capped at the plan's floor). Returns the smallest
/// clearance found, in units of the separation ellipsoid.
fn sampled_min_clearance(f: &TrajectoriesFile) -> f64 {
    let h = f.limits.separation.horizontal_m;
    let v = f.limits.separation.vertical_m;
    let floor = f
        .drones
        .iter()
        .flat_map(|d| &d.segments)
        .map(|s| s.p0[2].min(s.p1[2]))
        .fold(f64::INFINITY, f64::min);
    let ground = f.limits.ground_z_m.map(|g| g.min(floor));
    let pos = |d: &DroneFile, t: f64| -> [f64; 3] {
        let first = &d.segments[0];
        if t <= first.t0 {
            return first.p0;
        }
        for s in &d.segments {
            if t <= s.t0 + s.duration_s {
                let tau = ((t - s.t0) / s.duration_s).clamp(0.0, 1.0);
                let c = s.coefficients.unwrap();
                return [0, 1, 2].map(|ax| c[ax].iter().rev().fold(0.0, |acc, &ck| acc * tau + ck));
            }
        }
        d.segments.last().unwrap().p1
    };
    // Per drone: parked before this time and after that one (on the ground at rest).
    let rest: Vec<(f64, f64)> = f
        .drones
        .iter()
        .map(|d| {
            let Some(g) = ground else {
                return (f64::NEG_INFINITY, f64::INFINITY);
            };
            let moving: Vec<&SegmentFile> = d.segments.iter().filter(|s| s.p0 != s.p1).collect();
            let first = moving.first().map_or(f64::INFINITY, |s| s.t0);
            let last = moving
                .last()
                .map_or(f64::NEG_INFINITY, |s| s.t0 + s.duration_s);
            (
                if d.segments[0].p0[2] <= g + 1e-6 {
                    first
                } else {
                    f64::NEG_INFINITY
                },
                if d.segments.last().unwrap().p1[2] <= g + 1e-6 {
                    last
                } else {
                    f64::INFINITY
                },
            )
        })
        .collect();
    let parked = |d: &DroneFile, t: f64| t <= rest[d.id].0 || t >= rest[d.id].1;
    let clearance = |a: &DroneFile, b: &DroneFile, t: f64| -> f64 {
        if parked(a, t) && parked(b, t) {
            return f64::INFINITY;
        }
        let (p, q) = (pos(a, t), pos(b, t));
        (((p[0] - q[0]) / h).powi(2) + ((p[1] - q[1]) / h).powi(2) + ((p[2] - q[2]) / v).powi(2))
            .sqrt()
    };
    let mut cuts: Vec<f64> = f
        .drones
        .iter()
        .flat_map(|d| &d.segments)
        .flat_map(|s| [s.t0, s.t0 + s.duration_s])
        .chain([0.0, f.duration_s])
        .collect();
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();
    let mut best = f64::INFINITY;
    for (i, a) in f.drones.iter().enumerate() {
        for b in &f.drones[i + 1..] {
            for w in cuts.windows(2) {
                const M: usize = 96;
                let ts: Vec<f64> = (0..=M)
                    .map(|k| w[0] + (w[1] - w[0]) * k as f64 / M as f64)
                    .collect();
                let cs: Vec<f64> = ts.iter().map(|&t| clearance(a, b, t)).collect();
                for k in 0..=M {
                    best = best.min(cs[k]);
                    let (left, right) = (k.saturating_sub(1), (k + 1).min(M));
                    // A local minimum with a slope on one side at least (a flat stretch, a
                    // hold, needs no refining).
                    let local = cs[k] <= cs[left]
                        && cs[k] <= cs[right]
                        && (cs[k] < cs[left] || cs[k] < cs[right]);
                    if !local || !cs[k].is_finite() {
                        continue;
                    }
                    let (mut lo, mut hi) = (ts[left], ts[right]);
                    let g = (5f64.sqrt() - 1.0) / 2.0;
                    for _ in 0..64 {
                        let (x1, x2) = (hi - g * (hi - lo), lo + g * (hi - lo));
                        if clearance(a, b, x1) <= clearance(a, b, x2) {
                            hi = x2;
                        } else {
                            lo = x1;
                        }
                    }
                    best = best.min(clearance(a, b, 0.5 * (lo + hi)));
                }
            }
        }
    }
    best
}

/// How a generated file is made hostile.
#[derive(Debug, Clone)]
enum Attack {
    None,
    /// One coefficient moved by this much.
    Perturb(f64),
    /// One segment given another drone's coefficients.
    Swap,
    /// The ground set this far above the plan's floor.
    RaiseGround(f64),
    /// `duration_s` off by this much.
    Duration(f64),
    /// A separation from the file's own choice (tiny ones included).
    Separation(f64),
}

fn attack() -> impl Strategy<Value = Attack> {
    prop_oneof![
        4 => Just(Attack::None),
        1 => prop_oneof![Just(1e-13), Just(1e-6), Just(0.5)].prop_map(Attack::Perturb),
        1 => Just(Attack::Swap),
        1 => prop_oneof![Just(1e-9), Just(2.0), Just(50.0)].prop_map(Attack::RaiseGround),
        1 => prop_oneof![Just(1e-9), Just(3.0)].prop_map(Attack::Duration),
        1 => prop_oneof![Just(0.0), Just(1e-9), Just(0.005), Just(0.01), Just(0.3)]
            .prop_map(Attack::Separation),
    ]
}

/// One drone: a start (on the ground, or in the air), then segments that hold or move.
fn drone(scale: f64, long: bool) -> impl Strategy<Value = Vec<SegmentFile>> {
    let dur = if long { 50.0..3000.0f64 } else { 0.5..4.0f64 };
    (
        prop::array::uniform3(-1.0..1.0f64),
        any::<bool>(),
        prop::collection::vec(
            (prop::array::uniform3(-1.0..1.0f64), dur, any::<bool>()),
            1..4,
        ),
        0.0..2.0f64,
    )
        .prop_map(move |(start, on_ground, moves, delay)| {
            let mut p = [
                start[0] * scale,
                start[1] * scale,
                (start[2] + 1.0) * scale * 0.5,
            ];
            if on_ground {
                p[2] = 0.0;
            }
            let mut t = 0.0;
            let mut out = Vec::new();
            if delay > 0.5 {
                out.push(seg(0.0, delay, p, p));
                t = delay;
            }
            for (k, (to, d, hold)) in moves.iter().enumerate() {
                let mut q = if *hold {
                    p
                } else {
                    [to[0] * scale, to[1] * scale, (to[2] + 1.0) * scale * 0.5]
                };
                if on_ground && k + 1 == moves.len() {
                    q[2] = 0.0; // lands back
                }
                out.push(seg(t, *d, p, q));
                t += d;
                p = q;
            }
            out
        })
}

fn hostile_file() -> impl Strategy<Value = (TrajectoriesFile, Attack)> {
    (
        prop_oneof![3 => Just(6.0), 1 => Just(40.0), 1 => Just(5e4)],
        prop::bool::weighted(0.2),
        2usize..6,
        0.5..3.0f64,
        0.5..3.0f64,
        prop::option::of(Just(0.0)),
        attack(),
        any::<u64>(),
    )
        .prop_flat_map(|(scale, long, n, h, v, ground, attack, pick)| {
            prop::collection::vec(drone(scale, long), n).prop_map(move |drones| {
                let mut l = limits(1.0, ground);
                l.separation = Separation {
                    horizontal_m: h,
                    vertical_m: v.max(h),
                };
                let mut f = file(drones, l);
                let d = (pick as usize) % f.drones.len();
                let s = (pick as usize / 7) % f.drones[d].segments.len();
                match attack {
                    Attack::None => {}
                    Attack::Perturb(e) => {
                        f.drones[d].segments[s].coefficients.as_mut().unwrap()
                            [(pick % 3) as usize][(pick % 6) as usize] += e;
                    }
                    Attack::Swap => {
                        let other = (d + 1) % f.drones.len();
                        f.drones[d].segments[s].coefficients =
                            f.drones[other].segments[0].coefficients;
                    }
                    Attack::RaiseGround(e) => {
                        let floor = f
                            .drones
                            .iter()
                            .flat_map(|d| &d.segments)
                            .map(|s| s.p0[2].min(s.p1[2]))
                            .fold(f64::INFINITY, f64::min);
                        f.limits.ground_z_m = Some(floor + e);
                    }
                    Attack::Duration(e) => f.duration_s += e,
                    Attack::Separation(x) => f.limits.separation = Separation::sphere(x),
                }
                (f, attack.clone())
            })
        })
}

proptest! {
    // A fixed budget in CI; `PROPTEST_CASES` raises it for a soak.
    #![proptest_config(ProptestConfig::with_cases(
        std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(400)
    ))]

    /// A file is certified only if the independent sampler finds no pair closer than the
    /// separation; and when the sampler finds a pair within two separations, the certificate's
    /// closest approach is at least as close (it is exact there). Every hostile file is either
    /// refused with a message or certified honestly, never a panic.
    #[test]
    fn certified_only_if_the_sampler_agrees((f, attack) in hostile_file()) {
        match certify_text(&f) {
            Err(e) => {
                let msg = e.to_string();
                prop_assert!(msg.starts_with('`') || msg.starts_with("not an"), "{msg}");
                // Honest files are never refused.
                let honest = match &attack {
                    Attack::None => true,
                    Attack::Perturb(x) | Attack::RaiseGround(x) | Attack::Duration(x) => *x < 1e-8,
                    Attack::Separation(x) => *x >= 0.01,
                    Attack::Swap => false,
                };
                prop_assert!(!honest, "refused an honest file ({attack:?}): {msg}");
            }
            Ok(c) => {
                let reference = sampled_min_clearance(&f);
                // What the file's two representations may differ by (6 coefficients within
                // the stated tolerance), in separations.
                let extent = f.drones.iter().flat_map(|d| &d.segments)
                    .flat_map(|s| s.p0.into_iter().chain(s.p1))
                    .fold(0.0f64, |m, x| m.max(x.abs()));
                let sep = &f.limits.separation;
                let slack = 1e-9 + 12.0 * aeroswarm_plan::file::COEFFICIENT_TOLERANCE
                    * (1.0 + 2.0 * extent) / sep.horizontal_m.min(sep.vertical_m);
                if c.certified {
                    prop_assert!(reference >= 1.0 - slack, "certified, but the sampler finds {reference} ({attack:?})");
                    prop_assert!(c.min_clearance >= 1.0 - 1e-9);
                }
                if reference < 2.0 {
                    prop_assert!(
                        c.min_clearance <= reference + 1e-6 + slack,
                        "closest reported {} but the sampler finds {reference}", c.min_clearance
                    );
                }
                if reference < 1.0 - 1e-6 - slack {
                    prop_assert!(!c.certified);
                }
            }
        }
    }
}

/// Cases found by an adversarial review, each once certified although unsafe (or hung).
#[test]
fn adversarial_review_cases_are_caught() {
    // A leader 0.99 ns (and, on the sweep's path, 0.9 ps) behind its follower at ~530 m/s,
    // 10 mm apart: once treated as one blend (timings equal within 1e-9 s / 1e-12 s), the
    // certificate computed 1.00003 (1.00000004) separations where the truth is 0.99993
    // (0.99999995). Timings must now be exactly equal to share a blend.
    for text in [A_TIMING_OFFSET_LEG, A4_TIMING_OFFSET_SWEEP] {
        let f: TrajectoriesFile = serde_json::from_str(text).unwrap();
        let (plan, limits) = f.to_plan().unwrap();
        let c = certify(&plan, &limits);
        assert!(!c.certified, "{c:?}");
        assert!(c.min_clearance < 1.0, "{}", c.min_clearance);
    }
    // Holds that each start 0.99 µm above the one before (within the continuity slack) climb
    // beside a parked drone: once both counted as parked, nothing was measured.
    let mut climb = Vec::new();
    let mut z = 0.0;
    for k in 0..3000 {
        let p = [0.005, 0.0, z];
        climb.push(seg(k as f64 * 1e-3, 1e-3, p, p));
        z += 0.99e-6;
    }
    let t = 3.0;
    let drones = vec![vec![seg(0.0, t, [0.0; 3], [0.0; 3])], climb];
    let c = certify_text(&file(drones, limits(0.01, Some(0.0)))).unwrap();
    assert!(!c.certified, "{c:?}");
    assert!(c.pairs_checked > 0);
    // Two static drones straddling the world's origin by a hair: the closest-pair report once
    // looped forever.
    let drones = vec![
        vec![seg(0.0, 1.0, [-1e-16, 0.0, 5.0], [-1e-16, 0.0, 5.0])],
        vec![seg(0.0, 1.0, [3.0, 0.0, 5.0], [3.0, 0.0, 5.0])],
    ];
    let c = certify_text(&file(drones, limits(1.0, None))).unwrap();
    assert!(c.certified);
    assert!((c.min_separation_m - 3.0).abs() < 1e-12);
}

/// The adversarial review's files (kept verbatim).
const A_TIMING_OFFSET_LEG: &str = r#"{"format": "aeroswarm-trajectories", "version": 1, "frame": "ENU", "duration_s": 9.40000000099, "limits": {"separation": {"horizontal_m": 0.01, "vertical_m": 0.01}, "max_speed_horizontal_mps": 1000.0, "max_speed_vertical_mps": 1000.0, "max_accel_mps2": 1000.0, "altitude_ceiling_m": 100000.0}, "drones": [{"id": 0, "segments": [{"t0": 9.9e-10, "duration_s": 9.4, "p0": [0.0100003, 0, 10], "p1": [5000.0100003, 0, 10]}]}, {"id": 1, "segments": [{"t0": 0.0, "duration_s": 9.4, "p0": [0, 0, 10], "p1": [5000.0, 0, 10]}]}]}"#;
const A4_TIMING_OFFSET_SWEEP: &str = r#"{"format": "aeroswarm-trajectories", "version": 1, "frame": "ENU", "duration_s": 10.4, "limits": {"separation": {"horizontal_m": 0.01, "vertical_m": 0.01}, "max_speed_horizontal_mps": 1000.0, "max_speed_vertical_mps": 1000.0, "max_accel_mps2": 1000.0, "altitude_ceiling_m": 100000.0}, "drones": [{"id": 0, "segments": [{"t0": 9e-13, "duration_s": 9.4, "p0": [0.0100000004, 0, 10], "p1": [5000.0100000004, 0, 10]}]}, {"id": 1, "segments": [{"t0": 0.0, "duration_s": 9.4, "p0": [0, 0, 10], "p1": [5000.0, 0, 10]}]}, {"id": 2, "segments": [{"t0": 0.0, "duration_s": 10.4, "p0": [0, 500, 10], "p1": [0, 500, 10]}]}]}"#;
