//! Criterion benchmarks of the simulator's hot paths: a whole step in the seed's setting and
//! with everything on, whole runs in blocks of steps against single steps, the mesh counts (fresh and kept), the safety filter, and one MPC
//! solve. Throughputs are in drones, so criterion prints drone-steps per second. Compare runs
//! with each other (ratios), not against absolute numbers: the machines are shared.
//! `cargo bench -p aeroswarm-sim`; `bench/compare_sim.sh` runs the Python peer beside it.

use aeroswarm_control::mpc::{Mpc, MpcParams, Preview};
use aeroswarm_control::safety::{Neighbour, SafetyParams, filter};
use aeroswarm_control::{Measured, Reference};
use aeroswarm_sim::Sim;
use aeroswarm_sim::comm::{CommCounter, CommStats};
use aeroswarm_sim::scenarios::{Setting, config, hold_grid};
use aeroswarm_types::Vec3;
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use std::sync::Arc;

fn bench_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("sim_step");
    g.sample_size(20);
    for (name, setting, n) in [
        ("seed", Setting::Seed, 1000usize),
        ("full", Setting::Full, 1000),
        ("full", Setting::Full, 5000),
    ] {
        // Past the first transition, into the hold (the steady state of a show's formation).
        let mut sim = Sim::new(hold_grid(n), config(setting, u64::MAX / 4)).expect("sim");
        for _ in 0..250 {
            sim.step();
        }
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(BenchmarkId::new(name, n), &n, |b, _| b.iter(|| sim.step()));
    }
    g.finish();
}

/// Whole runs of 2,000 steps in the seed's setting, which [`Sim::run`] advances in blocks of
/// steps (no coupling between drones), against the same steps one call at a time.
fn bench_blocks(c: &mut Criterion) {
    let mut g = c.benchmark_group("sim_2000_steps");
    g.sample_size(10);
    for n in [100usize, 1000] {
        g.throughput(Throughput::Elements((n * 2000) as u64));
        let fresh = || Sim::new(hold_grid(n), config(Setting::Seed, 2000)).expect("sim");
        g.bench_with_input(BenchmarkId::new("blocks", n), &n, |b, _| {
            b.iter_batched(
                fresh,
                |mut sim| sim.run(&mut |_| {}, &mut |_| {}),
                criterion::BatchSize::LargeInput,
            )
        });
        g.bench_with_input(BenchmarkId::new("single_steps", n), &n, |b, _| {
            b.iter_batched(
                fresh,
                |mut sim| {
                    for _ in 0..2000 {
                        sim.step();
                    }
                },
                criterion::BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

fn bench_mesh(c: &mut Criterion) {
    let mut g = c.benchmark_group("mesh_counts");
    g.sample_size(20);
    let n = 5000;
    let side = (n as f64).sqrt().ceil() as usize;
    let base: Vec<Vec3> = (0..n)
        .map(|i| Vec3::new((i % side) as f64 * 3.0, (i / side) as f64 * 3.0, 20.0))
        .collect();
    let up = vec![true; n];
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("fresh_5000", |b| {
        b.iter(|| CommStats::measure(&base, &up, 20.0))
    });
    // Kept: the fleet jitters by centimetres between counts, as it does between rows.
    let mut counter = CommCounter::default();
    let mut k = 0u64;
    g.bench_function("kept_5000", |b| {
        b.iter(|| {
            k += 1;
            let wobble = 0.02 * ((k % 7) as f64 - 3.0);
            let pts: Vec<Vec3> = base
                .iter()
                .map(|p| p + Vec3::new(wobble, 0.0, 0.0))
                .collect();
            counter.stats(&pts, &up, 20.0)
        })
    });
    // Moving: the fleet flies 6 m/s between counts at 10 Hz (0.6 m, past the skin's half),
    // so no count can be kept.
    let mut counter = CommCounter::default();
    let mut k = 0u64;
    g.bench_function("moving_5000", |b| {
        b.iter(|| {
            k += 1;
            let shift = Vec3::new(0.6 * k as f64, 0.0, 0.0);
            let pts: Vec<Vec3> = base.iter().map(|p| p + shift).collect();
            counter.stats(&pts, &up, 20.0)
        })
    });
    g.finish();
}

fn bench_filter(c: &mut Criterion) {
    let params = SafetyParams::default();
    // Four neighbours closing in from the sides, one of them binding.
    let nbs: Vec<Neighbour> = [(1.8, 0.0), (-2.5, 0.0), (0.0, 2.2), (0.0, -3.0)]
        .iter()
        .map(|&(x, y)| Neighbour {
            position: Vec3::new(x, y, 0.0),
            velocity: Vec3::new(-x, -y, 0.0) * 0.5,
            accel_max: 5.0,
            keep_m: 1.5,
        })
        .collect();
    let mut rows = Vec::new();
    c.bench_function("safety_filter_4_neighbours", |b| {
        b.iter(|| {
            filter(
                &params,
                Vec3::zeros(),
                Vec3::new(0.5, 0.0, 0.0),
                Vec3::new(2.0, 1.0, 0.0),
                &nbs,
                &mut rows,
            )
        })
    });
}

fn bench_mpc(c: &mut Criterion) {
    let preview: Preview = Arc::new(|_, t| Reference {
        position: Vec3::new(5.0 * (0.2 * t).cos(), 5.0 * (0.2 * t).sin(), 10.0),
        velocity: Vec3::zeros(),
        acceleration: Vec3::zeros(),
    });
    let mut mpc = Mpc::new(1, MpcParams::default(), preview).expect("mpc");
    let mut t = 0.0f64;
    c.bench_function("mpc_solve_one_drone", |b| {
        b.iter(|| {
            t += 0.1;
            let x = Measured {
                position: Vec3::new((t * 0.3).sin(), (t * 0.7).cos(), 9.5),
                velocity: Vec3::new(0.2, -0.1, 0.0),
            };
            mpc.command_at(0, &x, t)
        })
    });
}

criterion_group!(
    benches,
    bench_step,
    bench_blocks,
    bench_mesh,
    bench_filter,
    bench_mpc
);
criterion_main!(benches);
