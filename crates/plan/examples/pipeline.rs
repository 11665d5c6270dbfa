//! The whole transition pipeline on one instance given as two CSV files (`x,y,z` header,
//! start then target): exact assignment, quintic trajectories of the given duration, and the
//! continuous-time separation certificate. Prints `seconds certified min_separation_m` on one
//! line, for `bench/compare_pipeline.sh` (the seed's Python port runs the same instance).

use aeroswarm_plan::{
    Envelope, Objective, PhaseInput, PlanInput, PlanLimits, Separation, certify, plan,
};
use std::time::Instant;

#[path = "common/points.rs"]
mod points;

/// `s` as a number, or an error naming `what`.
fn number(s: &str, what: &str) -> Result<f64, String> {
    s.parse()
        .map_err(|e| format!("{what}: `{s}` is not a number ({e})"))
}

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if !(args.len() == 4 || args.len() == 5) {
        return Err(
            "usage: pipeline START.csv TARGET.csv DURATION_S SAFETY_M [sum_squared|sum_distance]"
                .into(),
        );
    }
    let objective = match args.get(4).map(String::as_str) {
        None | Some("sum_squared") => Objective::SumSquared,
        Some("sum_distance") => Objective::SumDistance,
        Some(o) => {
            return Err(format!(
                "unknown objective `{o}` (sum_squared, sum_distance)"
            ));
        }
    };
    let (start, target) = (points::read(&args[0])?, points::read(&args[1])?);
    let duration = number(&args[2], "DURATION_S")?;
    let safety = number(&args[3], "SAFETY_M")?;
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
            arrive_at_s: None,
            motion: None,
            groups: None,
        }],
        // As in the seed: one straight transition, checked but not repaired.
        envelope: Envelope::new(Separation::sphere(safety), limits),
        check_transitions: false,
        objective,
    })
    .map_err(|e| format!("plan: {e}"))?;
    let planned = t.elapsed().as_secs_f64();
    let c = certify(
        &p,
        &Envelope {
            separation: Separation::sphere(safety),
            max_speed_horizontal_mps: 1e6,
            max_speed_vertical_mps: 1e6,
            max_accel_mps2: 1e6,
            geofence: None,
            altitude_ceiling_m: f64::INFINITY,
            ground_z_m: None,
            altitude_floor_m: None,
            no_fly: None,
            max_yaw_rate_rad_s: None,
            vehicles: None,
        },
    );
    let secs = t.elapsed().as_secs_f64();
    eprintln!("plan {planned:.6} s, certify {:.6} s", secs - planned);
    println!("{secs:.6} {} {:.6}", c.certified, c.min_separation_m);
    Ok(())
}
