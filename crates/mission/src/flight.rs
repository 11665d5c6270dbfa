//! A certified plan flown in the simulator, the flight written into its plan folder:
//! `states.csv` (`drone,t,x,y,z,vx,vy,vz,roll,pitch,yaw`), `metrics.csv` (the columns of
//! [`aeroswarm_sim::metrics::COLUMNS`]) and `report.json` ([`aeroswarm_sim::Report`]).

use crate::MissionError;
use crate::folder::PlanFolder;
use aeroswarm_plan::Plan;
use aeroswarm_show::io::write_atomic;
use aeroswarm_sim::{MetricRow, Report, Sim, SimConfig};
use std::io::Write;

/// Bytes a `states.csv` row takes at most, near enough.
pub const STATE_ROW_BYTES: u64 = 110;

/// Flies `plan` with `cfg` and writes the flight into `folder`, each file through a temporary
/// file renamed into place (`states.csv` streams as the simulator runs).
pub fn fly_in_sim(folder: &PlanFolder, plan: Plan, cfg: SimConfig) -> Result<Report, MissionError> {
    let mut sim = Sim::new(plan, cfg).map_err(|e| MissionError::Invalid(e.to_string()))?;
    let mut rows: Vec<MetricRow> = Vec::new();
    let states = folder.path("states.csv");
    let mut report: Option<Report> = None;
    write_atomic(&states, |w| {
        let mut w = std::io::BufWriter::new(w);
        writeln!(w, "drone,t,x,y,z,vx,vy,vz,roll,pitch,yaw")?;
        let mut err: Option<std::io::Error> = None;
        let r = sim.run(
            &mut |s| {
                if let Err(e) = w.write_all(&state_rows(s)) {
                    err.get_or_insert(e);
                }
            },
            &mut |row| rows.push(*row),
        );
        report = Some(r);
        match err {
            Some(e) => Err(e),
            None => w.flush(),
        }
    })
    .map_err(|e| MissionError::write(&states, e))?;
    // `write_atomic` runs the closure (which sets the report) before it can succeed.
    let report =
        report.ok_or_else(|| MissionError::Invalid("the simulation did not run".into()))?;
    let metrics = folder.path("metrics.csv");
    write_atomic(&metrics, |w| {
        writeln!(w, "{}", aeroswarm_sim::metrics::COLUMNS.join(","))?;
        for r in &rows {
            writeln!(w, "{}", r.csv())?;
        }
        Ok(())
    })
    .map_err(|e| MissionError::write(&metrics, e))?;
    let rp = folder.path("report.json");
    write_atomic(&rp, |w| {
        serde_json::to_writer_pretty(&mut *w, &report)?;
        writeln!(w)
    })
    .map_err(|e| MissionError::write(&rp, e))?;
    Ok(report)
}

/// One snapshot's rows of `states.csv`.
fn state_rows(s: &aeroswarm_sim::Snapshot<'_>) -> Vec<u8> {
    use aeroswarm_types::fixed;
    let mut row: Vec<u8> = Vec::with_capacity(s.bodies.len() * 96);
    for (d, b) in s.bodies.iter().enumerate() {
        let (p, v, a) = (b.position, b.velocity, b.attitude);
        fixed::push_u64(&mut row, d as u64);
        row.push(b',');
        fixed::push(&mut row, s.t_s, 3);
        for x in [p.x, p.y, p.z, v.x, v.y, v.z] {
            row.push(b',');
            fixed::push(&mut row, x, 4);
        }
        for x in [a.x, a.y, a.z] {
            row.push(b',');
            fixed::push(&mut row, x, 5);
        }
        row.push(b'\n');
    }
    row
}
