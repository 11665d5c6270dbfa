//! `aeroswarm import FILE.skyc --out DIR`: a Skybrush compiled show read back and checked by
//! aeroswarm's certificate (separation over continuous time, speed, acceleration, ceiling),
//! against the limits the file claims or the user's.

use std::path::{Path, PathBuf};

use aeroswarm_show::io::{read_bounded, write_atomic};
use aeroswarm_types::limits::{MAX_FILE_BYTES, MAX_OUTPUT_BYTES, MAX_RATE_HZ};
use aeroswarm_vehicles::skybrush::read::{Overrides, read_skyc};
use anyhow::Result;

use crate::cmd::{Failure, invalid, io_fail};

/// Flags of `aeroswarm import`.
#[derive(Debug, Clone, clap::Args)]
pub struct ImportOpts {
    /// Output folder: `import.json` (the verdict and the certificate), `lights.json`, and with
    /// `--csv-rate` `positions.csv`.
    #[arg(long)]
    pub out: PathBuf,
    /// Separation to certify against (m; default the file's `minDistance`).
    #[arg(long)]
    pub separation: Option<f64>,
    /// Vertical separation (m) for a downwash ellipsoid (default `--separation`).
    #[arg(long)]
    pub separation_vertical: Option<f64>,
    /// Largest horizontal speed (m/s; default the file's `maxVelocityXY`).
    #[arg(long)]
    pub max_speed_horizontal: Option<f64>,
    /// Largest vertical speed (m/s; default the file's `maxVelocityZ`).
    #[arg(long)]
    pub max_speed_vertical: Option<f64>,
    /// Largest acceleration (m/s²; default 4).
    #[arg(long)]
    pub max_accel: Option<f64>,
    /// Highest altitude (m; default the file's `maxAltitude`).
    #[arg(long)]
    pub ceiling: Option<f64>,
    /// Largest yaw rate of the drones' `yawControl` (°/s; default the file's `maxYawRate`).
    #[arg(long)]
    pub max_yaw_rate: Option<f64>,
    /// No-fly volumes to keep every drone from: a TOML or JSON file with a show's
    /// `no_fly_clearance` (m; default half the separation) and `[[no_fly]]` volumes.
    #[arg(long, value_name = "FILE")]
    pub no_fly: Option<PathBuf>,
    /// Check two drones at rest on the ground (the show's lowest point) against each other too.
    #[arg(long)]
    pub no_ground: bool,
    /// Write `positions.csv` (`drone,t,x,y,z`, ENU) sampled at this rate (Hz).
    #[arg(long)]
    pub csv_rate: Option<f64>,
    /// Write outputs even when their estimated size passes the limit (MAX_OUTPUT_BYTES).
    #[arg(long)]
    pub force: bool,
}

/// A yaw track's value at `t` (rad), linear between setpoints and held outside them, as
/// Skybrush's player does.
fn yaw_at(sp: &[(f64, f64)], t: f64) -> f64 {
    let k = sp.partition_point(|s| s.0 <= t);
    match (k.checked_sub(1).and_then(|i| sp.get(i)), sp.get(k)) {
        (Some(a), Some(b)) if b.0 > a.0 => a.1 + (b.1 - a.1) * (t - a.0) / (b.0 - a.0),
        (Some(a), _) => a.1,
        (None, Some(b)) => b.1,
        (None, None) => 0.0,
    }
}

/// Reads, certifies and writes; exit 4 when the show does not certify.
pub fn import(file: &Path, o: &ImportOpts) -> Result<()> {
    if let Some(r) = o.csv_rate
        && !(r.is_finite() && r > 0.0 && r <= MAX_RATE_HZ)
    {
        return Err(invalid(format!(
            "error: --csv-rate must be within (0, {MAX_RATE_HZ}] Hz, got {r}"
        )));
    }
    if let Some(r) = o.max_yaw_rate
        && !(r >= 0.1 && r <= aeroswarm_types::limits::MAX_YAW_RATE_RAD_S.to_degrees())
    {
        return Err(invalid(format!(
            "error: --max-yaw-rate must be within [0.1, 3600] °/s, got {r}"
        )));
    }
    let bytes = read_bounded(file, MAX_FILE_BYTES)
        .map_err(|e| invalid(format!("error: cannot read `{}`: {e}", file.display())))?;
    let show = read_skyc(&bytes).map_err(|e| invalid(format!("error: {}: {e}", file.display())))?;
    let overrides = Overrides {
        separation: o.separation.or(show.validation.min_distance).map(|h| {
            aeroswarm_plan::Separation {
                horizontal_m: h,
                vertical_m: o.separation_vertical.unwrap_or(h),
            }
        }),
        max_speed_horizontal_mps: o.max_speed_horizontal,
        max_speed_vertical_mps: o.max_speed_vertical,
        max_accel_mps2: o.max_accel,
        ceiling_m: o.ceiling,
        no_ground: o.no_ground,
    };
    let mut envelope = show
        .envelope(&overrides)
        .map_err(|e| invalid(format!("error: {}: {e}", file.display())))?;
    if let Some(path) = &o.no_fly {
        let v = aeroswarm_show::load_volumes(path).map_err(|e| match e {
            aeroswarm_show::ShowError::Io { path, source } => {
                invalid(format!("error: cannot read `{}`: {source}", path.display()))
            }
            invalid_file => invalid(invalid_file.to_string()),
        })?;
        envelope.no_fly = Some(aeroswarm_plan::envelope::NoFly {
            clearance_m: v
                .clearance_m
                .unwrap_or(envelope.separation.horizontal_m / 2.0),
            volumes: v.volumes,
        });
    }
    let cert = aeroswarm_plan::curves::certify_curves(&show.curves, &envelope);
    let yaw = show.yaw_check(o.max_yaw_rate);
    let certified = cert.certified && yaw.violations.is_empty();
    let (start, end) = show.curves.span();
    let n = show.curves.len();
    let pieces: usize = (0..n).map(|d| show.curves.pieces(d).len()).sum();
    if let Some(rate) = o.csv_rate {
        let steps = (((end - start) * rate).floor() as u64).saturating_add(1);
        // A row is at most ~60 bytes: `drone,t,x,y,z` with 4 decimals.
        let bytes = steps.saturating_mul(n as u64).saturating_mul(60);
        if bytes > MAX_OUTPUT_BYTES && !o.force {
            return Err(invalid(format!(
                "error: positions.csv would take about {bytes} bytes, more than {MAX_OUTPUT_BYTES} (MAX_OUTPUT_BYTES): lower --csv-rate or give --force"
            )));
        }
    }
    std::fs::create_dir_all(&o.out).map_err(|e| io_fail(&o.out, e))?;
    if let Some(rate) = o.csv_rate {
        let csv = o.out.join("positions.csv");
        write_atomic(&csv, |w| {
            let with_yaw = show.yaw.iter().any(Option::is_some);
            writeln!(w, "drone,t,x,y,z{}", if with_yaw { ",yaw_deg" } else { "" })?;
            let steps = ((end - start) * rate).floor() as usize;
            for d in 0..n {
                for k in 0..=steps {
                    let t = (start + k as f64 / rate).min(end);
                    let p = show.curves.position(d, t);
                    write!(w, "{d},{t:.3},{:.4},{:.4},{:.4}", p.x, p.y, p.z)?;
                    if with_yaw {
                        match &show.yaw[d] {
                            Some(sp) => write!(w, ",{:.3}", yaw_at(sp, t).to_degrees())?,
                            None => write!(w, ",")?,
                        }
                    }
                    writeln!(w)?;
                }
            }
            Ok(())
        })
        .map_err(|e| io_fail(&csv, e))?;
    }
    let lights = o.out.join("lights.json");
    write_atomic(&lights, |w| {
        serde_json::to_writer(&mut *w, &show.lights)?;
        writeln!(w)
    })
    .map_err(|e| io_fail(&lights, e))?;
    // The verdict last: a folder whose import.json is there is complete.
    let summary = serde_json::json!({
        "format": "aeroswarm-import",
        "version": 1,
        "source": file.display().to_string(),
        "source_sha256": aeroswarm_mission::folder::sha256_hex(&bytes),
        "title": show.title,
        "drones": n,
        "names": show.names,
        "pieces": pieces,
        "span_s": [start, end],
        "cues": show.cues,
        "claimed": {
            "min_distance_m": show.validation.min_distance,
            "max_velocity_xy_mps": show.validation.max_velocity_xy,
            "max_velocity_z_mps": show.validation.max_velocity_z,
            "max_altitude_m": show.validation.max_altitude,
            "max_yaw_rate_deg_s": show.validation.max_yaw_rate,
        },
        "no_fly": envelope.no_fly.as_ref().map(|nf| serde_json::json!({
            "file": o.no_fly.as_ref().map(|p| p.display().to_string()),
            "clearance_m": nf.clearance_m,
            "volumes": nf.volumes.len(),
        })),
        "certified": certified,
        "certificate": cert,
        "yaw": yaw,
    });
    let path = o.out.join("import.json");
    write_atomic(&path, |w| {
        serde_json::to_writer_pretty(&mut *w, &summary)?;
        writeln!(w)
    })
    .map_err(|e| io_fail(&path, e))?;
    let closest = if cert.min_separation_m.is_finite() {
        format!(
            "closest {:.3} m (drones {} and {} at t = {:.2} s)",
            cert.min_separation_m, cert.closest_pair[0], cert.closest_pair[1], cert.closest_time_s
        )
    } else {
        "no pair within two separations".into()
    };
    let yaw_text = match (yaw.drones, yaw.limit_deg_s) {
        (0, _) => String::new(),
        (k, Some(l)) => format!(
            "; yaw of {k} drones at most {:.2}°/s against {l:.2}°/s{}",
            yaw.peak_deg_s,
            if yaw.violations.is_empty() {
                ""
            } else {
                ": TOO FAST"
            }
        ),
        (k, None) => format!(
            "; yaw of {k} drones at most {:.2}°/s (no limit: give --max-yaw-rate)",
            yaw.peak_deg_s
        ),
    };
    let verdict = format!(
        "{} drones, {pieces} Bézier pieces over {:.1} s, against {} m separation: {}; {closest}; peaks {:.2} m/s horizontal, {:.2} m/s vertical, {:.2} m/s²{yaw_text}; wrote {}",
        n,
        end - start,
        envelope.separation.horizontal_m,
        if certified {
            "CERTIFIED".to_string()
        } else {
            format!(
                "NOT CERTIFIED ({} violations)",
                cert.violation_count + yaw.violations.len()
            )
        },
        cert.max_speed_horizontal_mps,
        cert.max_speed_vertical_mps,
        cert.max_accel_mps2,
        o.out.display()
    );
    if !certified {
        let first = match (cert.violations.first(), yaw.violations.first()) {
            (Some(v), _) => serde_json::to_string(v).unwrap_or_default(),
            (None, Some((d, t, r))) => format!(
                "drone {d} turns at {r:.2}°/s from t = {t:.3} s (yawControl), above {}°/s",
                yaw.limit_deg_s.unwrap_or(f64::NAN)
            ),
            (None, None) => String::new(),
        };
        return Err(Failure::Uncertified(format!("{verdict}\nfirst violation: {first}")).into());
    }
    println!("{verdict}");
    Ok(())
}
