//! The whole transition pipeline on one instance given as two CSV files (`x,y,z` header,
//! start then target): exact assignment, quintic trajectories of the given duration, and the
//! continuous-time separation certificate. Prints `seconds certified min_separation_m` on one
//! line, for `bench/compare_pipeline.sh` (the seed's Python port runs the same instance).

use aeroswarm_plan::{
    CertifyLimits, Objective, PhaseInput, PlanInput, PlanLimits, Separation, certify, plan,
};
use aeroswarm_types::Vec3;
use std::time::Instant;

fn read(path: &str) -> Vec<Vec3> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l
                .split(',')
                .map(|x| x.trim().parse().expect("number"))
                .collect();
            Vec3::new(v[0], v[1], v[2])
        })
        .collect()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    assert!(
        args.len() == 4 || args.len() == 5,
        "usage: pipeline START.csv TARGET.csv DURATION_S SAFETY_M [sum_squared|sum_distance]"
    );
    let objective = match args.get(4).map(String::as_str) {
        None | Some("sum_squared") => Objective::SumSquared,
        Some("sum_distance") => Objective::SumDistance,
        Some(o) => panic!("unknown objective {o}"),
    };
    let (start, target) = (read(&args[0]), read(&args[1]));
    let duration: f64 = args[2].parse().expect("duration");
    let safety: f64 = args[3].parse().expect("safety distance");
    let limits = PlanLimits {
        max_speed_horizontal_mps: 1e6,
        max_speed_vertical_mps: 1e6,
        max_accel_mps2: 1e6,
    };
    let t = Instant::now();
    let p = plan(&PlanInput {
        start,
        phases: vec![PhaseInput {
            name: "transition".into(),
            targets: target,
            transition_s: Some(duration),
            hold_s: 0.0,
        }],
        limits,
        // As in the seed: one straight transition, checked but not repaired.
        separation: None,
        bounds: None,
        ground_z_m: None,
        objective,
    })
    .expect("plan");
    let planned = t.elapsed().as_secs_f64();
    let c = certify(
        &p,
        &CertifyLimits {
            separation: Separation::sphere(safety),
            max_speed_horizontal_mps: 1e6,
            max_speed_vertical_mps: 1e6,
            max_accel_mps2: 1e6,
            geofence: None,
            altitude_ceiling_m: f64::INFINITY,
            ground_z_m: None,
        },
    );
    let secs = t.elapsed().as_secs_f64();
    eprintln!("plan {planned:.6} s, certify {:.6} s", secs - planned);
    println!("{secs:.6} {} {:.6}", c.certified, c.min_separation_m);
}
