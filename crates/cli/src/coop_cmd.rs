//! `aeroswarm coop localize|map|allocate SCENARIO --out DIR`: runs a coordination scenario
//! file and writes `report.json` and a picture (and, for localization, `tracks.csv`).

use std::path::Path;

use aeroswarm_show::io::write_atomic;
use anyhow::Result;
use serde::de::DeserializeOwned;

use crate::cmd::{invalid, io_fail};

/// Which coordination problem.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum Kind {
    /// Cooperative localization (`aeroswarm coop` writes `localization.png`, `tracks.csv`).
    Localize,
    /// Mapping and map merging (`aeroswarm coop` writes `map.png`).
    Map,
    /// Task allocation (`aeroswarm coop` writes `allocation.png`).
    Allocate,
}

/// Reads a TOML scenario; errors name `file:line:column`.
pub(crate) fn read<T: DeserializeOwned>(path: &Path) -> Result<T> {
    let text = aeroswarm_show::io::read_text(path)
        .map_err(|e| invalid(format!("error: cannot read `{}`: {e}", path.display())))?;
    toml::from_str(&text).map_err(|e| {
        let (line, col) = e.span().map_or((1, 1), |s| {
            let before = &text[..s.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let col = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
            (line, col)
        });
        invalid(format!(
            "error: {}:{line}:{col}: {}",
            path.display(),
            e.message()
        ))
    })
}

fn write_json(path: &Path, v: &impl serde::Serialize) -> Result<()> {
    write_atomic(path, |w| {
        serde_json::to_writer_pretty(&mut *w, v)?;
        w.write_all(b"\n")
    })
    .map_err(|e| io_fail(path, e))
}

#[cfg(feature = "viz")]
fn picture(r: Result<(), aeroswarm_viz::VizError>) -> Result<()> {
    r.map_err(|e| crate::cmd::Failure::Io(format!("error: {e}")).into())
}

/// Runs `kind` from `scenario` into `out`.
pub fn coop(kind: Kind, scenario: &Path, out: &Path) -> Result<()> {
    std::fs::create_dir_all(out).map_err(|e| io_fail(out, e))?;
    let bad = |e: &dyn std::fmt::Display| invalid(format!("error: {}: {e}", scenario.display()));
    match kind {
        Kind::Localize => {
            let s: aeroswarm_coop::localization::scenario::Scenario = read(scenario)?;
            let o = s.run().map_err(|e| bad(&e))?;
            let mut report = serde_json::to_value(&o)?;
            if let Some(m) = report.as_object_mut() {
                m.remove("tracks");
                m.remove("nees_central");
                m.insert("scenario".into(), serde_json::to_value(&s)?);
            }
            write_json(&out.join("report.json"), &report)?;
            let csv = out.join("tracks.csv");
            write_atomic(&csv, |w| {
                w.write_all(b"robot,t,x,y,dr_x,dr_y,ekf_x,ekf_y,ci_x,ci_y,ci_sxx,ci_sxy,ci_syy\n")?;
                for (i, tr) in o.tracks.iter().enumerate() {
                    for p in tr {
                        writeln!(
                            w,
                            "{i},{:.1},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.6},{:.6},{:.6}",
                            p.t, p.truth[0], p.truth[1], p.dead_reckoning[0], p.dead_reckoning[1],
                            p.central[0], p.central[1], p.distributed[0], p.distributed[1],
                            p.distributed_cov[0], p.distributed_cov[1], p.distributed_cov[2]
                        )?;
                    }
                }
                Ok(())
            })
            .map_err(|e| io_fail(&csv, e))?;
            #[cfg(feature = "viz")]
            picture(aeroswarm_viz::coop::localization_png(
                &o,
                s.robots,
                s.rate_hz,
                &out.join("localization.png"),
            ))?;
            println!(
                "localized {} robots for {} s in {:.2} s ({:.1}x real time): RMSE dead reckoning {:.3} m, centralised EKF {:.3} m, distributed CI {:.3} m; ANEES {:.2} / {:.2}; gated {} + {} of {} measurements ({} outliers injected)",
                s.robots,
                s.duration_s,
                o.wall_s,
                s.duration_s / o.wall_s.max(1e-9),
                o.rmse_dead_reckoning_m,
                o.rmse_central_m,
                o.rmse_distributed_m,
                o.anees_central,
                o.anees_distributed,
                o.rejected_central,
                o.rejected_distributed,
                o.measurements,
                o.outliers
            );
        }
        Kind::Map => {
            let s: aeroswarm_coop::scenarios::MapScenario = read(scenario)?;
            let o = s.run().map_err(|e| bad(&e))?;
            write_json(&out.join("report.json"), &o.report)?;
            #[cfg(feature = "viz")]
            picture(aeroswarm_viz::coop::map_png(&o, &out.join("map.png")))?;
            let est = o.report.estimates.iter().map(|e| {
                format!(
                    "robot {}: {:.3} m, {:.2}° off (confidence {:.2})",
                    e.robot, e.error_m, e.error_deg, e.confidence
                )
            });
            println!(
                "merged {} maps: {} cells known, {:.1} % right; unseen cells kept unknown: {:.1} %{}",
                s.robots.len(),
                o.report.known_cells,
                100.0 * o.report.accuracy,
                100.0 * o.report.unknown_kept,
                est.map(|e| format!("; estimated {e}")).collect::<String>()
            );
        }
        Kind::Allocate => {
            let s: aeroswarm_coop::scenarios::AllocateScenario = read(scenario)?;
            let r = s.run().map_err(|e| bad(&e))?;
            write_json(&out.join("report.json"), &r)?;
            #[cfg(feature = "viz")]
            picture(aeroswarm_viz::coop::allocation_png(
                &r,
                &out.join("allocation.png"),
            ))?;
            println!(
                "allocated {} tasks to {} robots: auction net reward {:.1}; CBBA score {:.1} in {} rounds ({} messages); one task each: CBBA {:.1} % of optimum",
                r.tasks.len(),
                r.robots.len(),
                r.auction["net_reward"].as_f64().unwrap_or(f64::NAN),
                r.cbba["total"].as_f64().unwrap_or(f64::NAN),
                r.cbba["rounds"],
                r.cbba["messages"],
                100.0 * r.one_each["ratio"].as_f64().unwrap_or(f64::NAN)
            );
        }
    }
    Ok(())
}
