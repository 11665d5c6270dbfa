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

/// Reads, certifies and writes; exit 4 when the show does not certify.
pub fn import(file: &Path, o: &ImportOpts) -> Result<()> {
    if let Some(r) = o.csv_rate
        && !(r.is_finite() && r > 0.0 && r <= MAX_RATE_HZ)
    {
        return Err(invalid(format!(
            "error: --csv-rate must be within (0, {MAX_RATE_HZ}] Hz, got {r}"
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
    let envelope = show
        .envelope(&overrides)
        .map_err(|e| invalid(format!("error: {}: {e}", file.display())))?;
    let cert = aeroswarm_plan::curves::certify_curves(&show.curves, &envelope);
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
            writeln!(w, "drone,t,x,y,z")?;
            let steps = ((end - start) * rate).floor() as usize;
            for d in 0..n {
                for k in 0..=steps {
                    let t = (start + k as f64 / rate).min(end);
                    let p = show.curves.position(d, t);
                    writeln!(w, "{d},{t:.3},{:.4},{:.4},{:.4}", p.x, p.y, p.z)?;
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
        },
        "certificate": cert,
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
    let verdict = format!(
        "{} drones, {pieces} Bézier pieces over {:.1} s, against {} m separation: {}; {closest}; peaks {:.2} m/s horizontal, {:.2} m/s vertical, {:.2} m/s²; wrote {}",
        n,
        end - start,
        envelope.separation.horizontal_m,
        if cert.certified {
            "CERTIFIED".to_string()
        } else {
            format!("NOT CERTIFIED ({} violations)", cert.violation_count)
        },
        cert.max_speed_horizontal_mps,
        cert.max_speed_vertical_mps,
        cert.max_accel_mps2,
        o.out.display()
    );
    if !cert.certified {
        let first = cert
            .violations
            .first()
            .map(|v| serde_json::to_string(v).unwrap_or_default())
            .unwrap_or_default();
        return Err(Failure::Uncertified(format!("{verdict}\nfirst violation: {first}")).into());
    }
    println!("{verdict}");
    Ok(())
}
