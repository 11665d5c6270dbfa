use super::*;
use proptest::prelude::*;

fn pts(n: usize, seed: u64, spread: f64, z: f64) -> Vec<Vec3> {
    // A small deterministic generator (splitmix64), so cases are reproducible.
    let mut x = seed;
    let mut next = move || {
        x = x.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = x;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        ((z ^ (z >> 31)) as f64 / u64::MAX as f64) * 2.0 - 1.0
    };
    (0..n)
        .map(|_| Vec3::new(next() * spread, next() * spread, z + next() * spread * 0.3))
        .collect()
}

fn brute(drones: &[Vec3], slots: &[Vec3], obj: Objective) -> (f64, f64) {
    // Best (max, sum_sq) for bottleneck, or best sum for the sums, over all injections.
    fn rec(
        i: usize,
        slots: &[Vec3],
        drones: &[Vec3],
        used: &mut Vec<bool>,
        acc: (f64, f64, f64),
        obj: Objective,
        best: &mut (f64, f64),
    ) {
        if i == slots.len() {
            let key = match obj {
                Objective::SumSquared => (acc.0, 0.0),
                Objective::SumDistance => (acc.1, 0.0),
                Objective::Bottleneck => (acc.2, acc.0),
            };
            if key.0 < best.0 - 1e-12 || ((key.0 - best.0).abs() <= 1e-12 && key.1 < best.1) {
                *best = key;
            }
            return;
        }
        for j in 0..drones.len() {
            if !used[j] {
                used[j] = true;
                let d = (drones[j] - slots[i]).norm();
                rec(
                    i + 1,
                    slots,
                    drones,
                    used,
                    (acc.0 + d * d, acc.1 + d, acc.2.max(d)),
                    obj,
                    best,
                );
                used[j] = false;
            }
        }
    }
    let mut best = (f64::INFINITY, f64::INFINITY);
    rec(
        0,
        slots,
        drones,
        &mut vec![false; drones.len()],
        (0.0, 0.0, 0.0),
        obj,
        &mut best,
    );
    best
}

fn is_injection(a: &Assignment, slots: usize) {
    let mut seen = vec![false; slots];
    let mut count = 0;
    for s in a.slot_of_drone.iter().flatten() {
        assert!(!seen[*s], "slot {s} twice");
        seen[*s] = true;
        count += 1;
    }
    assert_eq!(count, slots, "every slot filled");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn optimal_against_brute_force_for_small_n(n in 1usize..8, extra in 0usize..2, seed in any::<u64>(), k in 1usize..6) {
        let drones = pts(n + extra, seed, 10.0, 0.0);
        let slots = pts(n, seed ^ 0xABCD, 8.0, 5.0);
        for obj in [Objective::SumSquared, Objective::SumDistance, Objective::Bottleneck] {
            let a = Exact { objective: obj, candidates: k }.assign(&drones, &slots).unwrap();
            is_injection(&a, n);
            prop_assert!(a.certificate.optimal, "{obj:?}: {:?}", a.certificate);
            let (best, best2) = brute(&drones, &slots, obj);
            let got = match obj {
                Objective::SumSquared => a.sum_sq_m2,
                Objective::SumDistance => a.sum_m,
                Objective::Bottleneck => a.longest_m,
            };
            prop_assert!((got - best).abs() <= 1e-7 * (1.0 + best), "{obj:?}: got {got}, best {best}");
            if obj == Objective::Bottleneck {
                prop_assert!(a.sum_sq_m2 <= best2 * (1.0 + 1e-7) + 1e-9, "bottleneck tie-break: {} vs {best2}", a.sum_sq_m2);
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]

    /// Against the independent dense solver, on instances up to 300 drones.
    #[test]
    fn optimal_against_the_dense_solver(n in 2usize..300, seed in any::<u64>(), lift in 0.0..60.0f64) {
        let drones = pts(n, seed, 30.0, 0.0);
        let slots = pts(n, seed.rotate_left(17), 20.0, lift);
        for (obj, f) in [(Objective::SumSquared, 2), (Objective::SumDistance, 1)] {
            let a = Exact::new(obj).assign(&drones, &slots).unwrap();
            is_injection(&a, n);
            prop_assert!(a.certificate.optimal);
            let cost: Vec<f64> = slots.iter().flat_map(|s| drones.iter().map(move |d| (s - d).norm().powi(f))).collect();
            let col = dense::dense_min_cost(&cost, n);
            let best: f64 = col.iter().enumerate().map(|(i, &j)| cost[i * n + j]).sum();
            let got = if f == 2 { a.sum_sq_m2 } else { a.sum_m };
            prop_assert!((got - best).abs() <= 1e-9 * best.max(1e-9), "{obj:?}: {got} vs {best}");
            // The sparse graph solver itself, which `Exact` uses above 160 drones.
            let pc = if f == 2 { sparse::PairCost::SquaredDistance } else { sparse::PairCost::Distance };
            let sp = sparse::solve_sparse(&slots, &drones, pc, 8);
            prop_assert!(sp.certificate.optimal);
            prop_assert!((sp.cost - best).abs() <= 1e-9 * best.max(1e-9), "sparse {obj:?}: {} vs {best}", sp.cost);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(8))]

    /// More drones than slots (a gap-fill's shape: the formation's slots as the drones, the
    /// fleet one or a few short as the slots), solved square with padding rows, against the
    /// dense solver on the same problem padded by hand; sizes reach past the multiscale start.
    #[test]
    fn rectangular_problems_padded_square_are_optimal_against_the_dense_solver(
        m in 2usize..520, extra in 1usize..4, seed in any::<u64>(), lift in 0.0..40.0f64,
    ) {
        let n = m + extra;
        let drones = pts(n, seed, 30.0, 0.0);
        let slots = pts(m, seed.rotate_left(17), 20.0, lift);
        let sp = sparse::solve_sparse(&slots, &drones, sparse::PairCost::SquaredDistance, 48);
        prop_assert!(sp.certificate.optimal, "{:?}", sp.certificate);
        let mut used = vec![false; n];
        for &j in &sp.drone_of_slot {
            prop_assert!(!used[j]);
            used[j] = true;
        }
        // Dense reference: rows 0..m the slots, rows m..n zero cost.
        let cost: Vec<f64> = (0..n)
            .flat_map(|i| {
                let (slots, drones) = (&slots, &drones);
                (0..n).map(move |j| if i < m { (slots[i] - drones[j]).norm_squared() } else { 0.0 })
            })
            .collect();
        let col = dense::dense_min_cost(&cost, n);
        let best: f64 = (0..m).map(|i| cost[i * n + col[i]]).sum();
        prop_assert!((sp.cost - best).abs() <= 1e-9 * best.max(1e-9), "sparse {} vs dense {}", sp.cost, best);
    }
}

#[test]
fn no_slots_among_many_drones_is_certified_empty() {
    // Padding makes this all padding rows; the multiscale start must not run on no slots.
    let drones = pts(500, 3, 30.0, 0.0);
    let sp = sparse::solve_sparse(&[], &drones, sparse::PairCost::SquaredDistance, 48);
    assert!(sp.drone_of_slot.is_empty() && sp.cost == 0.0);
    assert!(sp.certificate.optimal, "{:?}", sp.certificate);
}

#[test]
fn more_drones_than_slots_leaves_the_farthest_out() {
    let drones = vec![
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(100.0, 0.0, 0.0),
        Vec3::new(1.0, 0.0, 0.0),
    ];
    let slots = vec![Vec3::new(0.0, 0.0, 5.0), Vec3::new(1.0, 0.0, 5.0)];
    let a = Exact::default().assign(&drones, &slots).unwrap();
    assert_eq!(a.slot_of_drone, vec![Some(0), None, Some(1)]);
    assert!(a.certificate.optimal);
}

#[test]
fn far_starts_below_a_formation_are_still_exact() {
    // A ground grid and a sphere 80 m up: the nearest drones of every slot are the same few,
    // which is why candidates are taken in normalised space and the certificate checks all pairs.
    let drones: Vec<Vec3> = (0..400)
        .map(|i| Vec3::new((i % 20) as f64 * 2.0, (i / 20) as f64 * 2.0, 0.0))
        .collect();
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let slots: Vec<Vec3> = (0..400)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / 400.0;
            let r = (1.0 - z * z).sqrt();
            Vec3::new(
                20.0 + 15.0 * r * (golden * i as f64).cos(),
                20.0 + 15.0 * r * (golden * i as f64).sin(),
                80.0 + 15.0 * z,
            )
        })
        .collect();
    let a = Exact::default().assign(&drones, &slots).unwrap();
    assert!(a.certificate.optimal, "{:?}", a.certificate);
    let cost: Vec<f64> = slots
        .iter()
        .flat_map(|s| drones.iter().map(move |d| (s - d).norm_squared()))
        .collect();
    let col = dense::dense_min_cost(&cost, 400);
    let best: f64 = col
        .iter()
        .enumerate()
        .map(|(i, &j)| cost[i * 400 + j])
        .sum();
    assert!((a.sum_sq_m2 - best).abs() <= 1e-9 * best);
}

#[test]
fn bad_input_is_an_error() {
    let e = Exact::default()
        .assign(&[Vec3::zeros()], &[Vec3::zeros(), Vec3::x()])
        .unwrap_err();
    assert!(matches!(
        e,
        AssignError::TooFewDrones {
            slots: 2,
            drones: 1
        }
    ));
    let e = Exact::default()
        .assign(&[Vec3::new(f64::NAN, 0.0, 0.0)], &[Vec3::zeros()])
        .unwrap_err();
    assert!(matches!(
        e,
        AssignError::NotFinite {
            what: "drone",
            index: 0
        }
    ));
}

#[test]
fn hopcroft_karp_finds_maximum_matchings() {
    assert_eq!(hopcroft_karp(&[vec![0, 1], vec![0], vec![1]], 2), 2);
    assert_eq!(hopcroft_karp(&[vec![0], vec![0], vec![0]], 1), 1);
    assert_eq!(hopcroft_karp(&[vec![1], vec![0, 2], vec![1]], 3), 2);
}

fn dense_best(drones: &[Vec3], slots: &[Vec3]) -> f64 {
    let n = slots.len();
    let cost: Vec<f64> = slots
        .iter()
        .flat_map(|s| drones.iter().map(move |d| (s - d).norm_squared()))
        .collect();
    let col = dense::dense_min_cost(&cost, n);
    col.iter().enumerate().map(|(i, &j)| cost[i * n + j]).sum()
}

#[test]
fn a_folding_transport_between_lattices_is_exact() {
    // The surface of a 10 × 10 × 10 lattice cube (two faces fold onto one side of the panel)
    // onto a flat vertical 22 × 22 panel 30 m away: exact lattices tie everywhere, and the
    // multiscale start (above 400 drones) must carry its potentials across the fold.
    let mut cube: Vec<Vec3> = Vec::new();
    for x in 0..10 {
        for y in 0..10 {
            for z in 0..10 {
                if [x, y, z].iter().any(|&c| c == 0 || c == 9) {
                    cube.push(Vec3::new(
                        x as f64 * 2.0,
                        y as f64 * 2.0,
                        20.0 + z as f64 * 2.0,
                    ));
                }
            }
        }
    }
    cube.truncate(484);
    let panel: Vec<Vec3> = (0..484)
        .map(|i| {
            Vec3::new(
                50.0 + (i % 22) as f64 * 2.0,
                9.0,
                5.0 + (i / 22) as f64 * 2.0,
            )
        })
        .collect();
    for (drones, slots) in [(&cube, &panel), (&panel, &cube)] {
        let a = Exact::default().assign(drones, slots).unwrap();
        is_injection(&a, slots.len());
        assert!(a.certificate.optimal, "{:?}", a.certificate);
        let best = dense_best(drones, slots);
        assert!(
            (a.sum_sq_m2 - best).abs() <= 1e-9 * best,
            "{} vs {best}",
            a.sum_sq_m2
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3))]

    /// Above the multiscale threshold (400), against the dense solver.
    #[test]
    fn multiscale_instances_are_exact(n in 400usize..520, seed in any::<u64>(), lift in 0.0..80.0f64) {
        let drones = pts(n, seed, 30.0, 0.0);
        let slots = pts(n, seed.rotate_left(29), 12.0, lift);
        let a = Exact::default().assign(&drones, &slots).unwrap();
        is_injection(&a, n);
        prop_assert!(a.certificate.optimal);
        let best = dense_best(&drones, &slots);
        prop_assert!((a.sum_sq_m2 - best).abs() <= 1e-9 * best, "{} vs {best}", a.sum_sq_m2);
    }
}
