//! Criterion benchmarks of the planner's hot paths: exact assignment and the separation
//! certificate, on a ground grid lifting into a sphere. Compare runs with each other (ratios),
//! not against absolute numbers: the machines are shared. `cargo bench -p aeroswarm-plan`.

use aeroswarm_plan::assign::{Assigner, Exact};
use aeroswarm_plan::{Envelope, PhaseInput, PlanInput, PlanLimits, Separation, certify, plan};
use aeroswarm_types::Vec3;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};

fn grid(n: usize) -> Vec<Vec3> {
    let cols = (n as f64).sqrt().ceil() as usize;
    (0..n)
        .map(|i| Vec3::new((i % cols) as f64 * 2.5, (i / cols) as f64 * 2.5, 0.0))
        .collect()
}

fn sphere(n: usize) -> Vec<Vec3> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let r = (n as f64 * 6.0 / (4.0 * std::f64::consts::PI)).sqrt();
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let q = (1.0 - z * z).sqrt();
            Vec3::new(
                r * q * (golden * i as f64).cos(),
                r * q * (golden * i as f64).sin(),
                80.0 + r * z,
            )
        })
        .collect()
}

fn bench_assignment(c: &mut Criterion) {
    let mut g = c.benchmark_group("assign_grid_to_sphere");
    g.sample_size(10);
    for n in [1000usize, 5000] {
        let (d, s) = (grid(n), sphere(n));
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| Exact::default().assign(&d, &s).expect("assign"))
        });
    }
    g.finish();
}

fn bench_certificate(c: &mut Criterion) {
    let mut g = c.benchmark_group("certify_transition");
    g.sample_size(10);
    for n in [1000usize, 5000] {
        let limits = PlanLimits {
            max_speed_horizontal_mps: 10.0,
            max_speed_vertical_mps: 3.0,
            max_accel_mps2: 4.0,
        };
        let p = plan(&PlanInput {
            start: grid(n)
                .into_iter()
                .map(|p| p + Vec3::new(0.0, 0.0, 10.0))
                .collect(),
            phases: vec![PhaseInput {
                name: "sphere".into(),
                targets: sphere(n),
                transition_s: None,
                hold_s: 0.0,
                arrive_at_s: None,
                motion: None,
                groups: None,
            }],
            envelope: Envelope::new(Separation::sphere(1.5), limits),
            check_transitions: false,
            objective: aeroswarm_plan::Objective::SumSquared,
        })
        .expect("plan");
        let cl = Envelope {
            separation: Separation::sphere(1.5),
            max_speed_horizontal_mps: 10.0,
            max_speed_vertical_mps: 3.0,
            max_accel_mps2: 4.0,
            geofence: None,
            altitude_ceiling_m: 1e4,
            ground_z_m: None,
            altitude_floor_m: None,
            no_fly: None,
            max_yaw_rate_rad_s: None,
            vehicles: None,
        };
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| certify(&p, &cl))
        });
    }
    g.finish();
}

criterion_group!(benches, bench_assignment, bench_certificate);
criterion_main!(benches);
