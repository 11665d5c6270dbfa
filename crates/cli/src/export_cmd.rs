//! `aeroswarm export DIR`: a plan for other tools — Crazyswarm2 trajectories, per-drone CSV,
//! Skybrush `.skyc`, Finale 3D VVIZ,
//! and the show on the map as KML and GeoJSON.

use std::path::{Path, PathBuf};

use aeroswarm_show::io::write_atomic;
use aeroswarm_vehicles::crazyflie;
use aeroswarm_vehicles::export;
use aeroswarm_vehicles::geodetic::{Geodetic, Origin};
use anyhow::Result;

use crate::cmd::{invalid, io_fail};

/// Flags of `aeroswarm export`.
#[derive(Debug, Clone, clap::Args)]
pub struct ExportOpts {
    /// Write Crazyswarm2 trajectory CSVs (`drone_N.csv`, 7th-order pieces) into this folder.
    #[arg(long, value_name = "DIR")]
    pub crazyflie: Option<PathBuf>,
    /// Largest distance (m) a refitted Crazyflie piece may stray from the plan.
    #[arg(long, default_value_t = 0.05)]
    pub tolerance: f64,
    /// Fraction by which a refitted Crazyflie piece's speed and acceleration may exceed the
    /// plan's limits (0 to 1; the separation is certified without a margin).
    #[arg(long, default_value_t = 0.25)]
    pub refit_margin: f64,
    /// Write per-drone CSV (`drone_N.csv`: t,x,y,z,r,g,b, and yaw_deg with headings) into this folder.
    #[arg(long, value_name = "DIR")]
    pub csv: Option<PathBuf>,
    /// Write the show on the map as KML.
    #[arg(long, value_name = "FILE")]
    pub kml: Option<PathBuf>,
    /// Write the show on the map as GeoJSON.
    #[arg(long, value_name = "FILE")]
    pub geojson: Option<PathBuf>,
    /// Geographic origin of the show's (0, 0, 0): LAT,LON,ALT[,HEADING] (degrees, degrees,
    /// metres above the ellipsoid, compass degrees of the show's +y axis).
    #[arg(long, value_parser = parse_origin)]
    pub origin: Option<Origin>,
    /// Sample rate of the CSV, KML and GeoJSON (Hz).
    #[arg(long, default_value_t = 10.0)]
    pub rate: f64,
    /// Write Skybrush's compiled show (`.skyc`: Bézier trajectories in NWU, light programs,
    /// cues) to this file.
    #[arg(long, value_name = "FILE")]
    pub skyc: Option<PathBuf>,
    /// Largest distance (m) a `.skyc` Bézier piece may be from the plan.
    #[arg(long, default_value_t = 0.01)]
    pub skyc_tolerance: f64,
    /// Write Finale 3D's VVIZ drone show (JSON: positions at --rate, headings, colours) to
    /// this file.
    #[arg(long, value_name = "FILE")]
    pub vviz: Option<PathBuf>,
    /// Colour frames per second of the VVIZ file (Hz).
    #[arg(long, default_value_t = 25.0)]
    pub vviz_color_rate: f64,
}

pub fn parse_origin(s: &str) -> Result<Origin, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| {
            x.trim()
                .parse::<f64>()
                .map_err(|_| format!("`{x}` in `{s}` is not a number"))
        })
        .collect::<Result<_, _>>()?;
    if !(v.len() == 3 || v.len() == 4) {
        return Err(format!("`{s}`: give LAT,LON,ALT or LAT,LON,ALT,HEADING"));
    }
    if !(-90.0..=90.0).contains(&v[0]) || !(-180.0..=180.0).contains(&v[1]) {
        return Err(format!(
            "`{s}`: latitude within ±90°, longitude within ±180°"
        ));
    }
    let far = aeroswarm_types::limits::MAX_COORDINATE_M;
    use aeroswarm_types::limits::within_abs;
    if !within_abs(v[2], far) || v.get(3).is_some_and(|h| !within_abs(*h, 360.0)) {
        return Err(format!(
            "`{s}`: altitude within ±{far} m (MAX_COORDINATE_M), heading within ±360°"
        ));
    }
    Ok(Origin {
        at: Geodetic {
            lat_deg: v[0],
            lon_deg: v[1],
            alt_m: v[2],
        },
        heading_deg: v.get(3).copied().unwrap_or(0.0),
    })
}

fn write(path: &Path, text: &str) -> Result<()> {
    write_atomic(path, |w| w.write_all(text.as_bytes())).map_err(|e| io_fail(path, e))
}

/// `aeroswarm export DIR ...`.
pub fn export(dir: &Path, o: &ExportOpts) -> Result<()> {
    crate::cmd::check_rate(o.rate)?;
    if o.crazyflie.is_none()
        && o.csv.is_none()
        && o.kml.is_none()
        && o.geojson.is_none()
        && o.skyc.is_none()
        && o.vviz.is_none()
    {
        return Err(invalid(
            "error: nothing to export: give --crazyflie, --csv, --kml, --geojson, --skyc or --vviz",
        ));
    }
    let max = aeroswarm_types::limits::MAX_RATE_HZ;
    if !(o.vviz_color_rate.is_finite() && o.vviz_color_rate >= 1.0 && o.vviz_color_rate <= max) {
        return Err(invalid(format!(
            "error: --vviz-color-rate must be within [1, {max}] Hz (MAX_RATE_HZ), got {}",
            o.vviz_color_rate
        )));
    }
    if (o.kml.is_some() || o.geojson.is_some()) && o.origin.is_none() {
        return Err(invalid(
            "error: --kml and --geojson need --origin LAT,LON,ALT[,HEADING]",
        ));
    }
    if !(o.refit_margin.is_finite() && (0.0..=1.0).contains(&o.refit_margin)) {
        return Err(invalid(format!(
            "error: --refit-margin must be within [0, 1], got {}",
            o.refit_margin
        )));
    }
    if !(o.tolerance.is_finite() && o.tolerance > 0.0) {
        return Err(invalid(format!(
            "error: --tolerance must be positive, got {}",
            o.tolerance
        )));
    }
    // Exports go to vehicles and their tools: only trajectories certified here are exported.
    let verified = crate::cmd::verify_folder(dir)?;
    // The trajectories exported are the ones just certified; names and colours from plan.json.
    let summary = verified
        .folder
        .read_summary()
        .map_err(crate::cmd::mission)?;
    let plan = &verified.plan;
    let n = plan.segments.len();
    // The light tracks when the folder has them (`lights.json`), else each phase's colours.
    let lights = verified
        .folder
        .read_lights(n)
        .map_err(crate::cmd::mission)?;
    let mut wrote = Vec::new();
    if let Some(cf) = &o.crazyflie {
        // Every drone fitted and the pieces certified first, so a refusal writes nothing.
        let fit = crazyflie::Fit {
            tolerance_m: o.tolerance,
            limit_margin: o.refit_margin,
        };
        let mut all = Vec::with_capacity(n);
        let mut worst = 0.0f64;
        for d in 0..n {
            let (p, err) = crazyflie::pieces(plan, d, &fit, &verified.envelope)
                .map_err(|e| invalid(format!("error: {e}")))?;
            worst = worst.max(err);
            all.push(p);
        }
        let cert = crazyflie::certify_pieces(plan, &all, &verified.envelope, &fit)
            .map_err(|e| crate::cmd::Failure::Uncertified(format!("error: {e}")))?;
        std::fs::create_dir_all(cf).map_err(|e| io_fail(cf, e))?;
        for (d, p) in all.iter().enumerate() {
            write(&cf.join(format!("drone_{d}.csv")), &crazyflie::csv(p))?;
        }
        if let Some(v) = &verified.envelope.vehicles {
            write(&cf.join("types.csv"), &export::types_csv(v))?;
        }
        let most = all.iter().map(Vec::len).max().unwrap_or(0);
        wrote.push(format!(
            "{n} Crazyswarm2 trajectories (at most {most} of {} pieces; worst refit {:.3} m at 1 kHz, {:.4} m over continuous time, certified against {:.4}x the separation; refits peak at {:.2}/{:.2} m/s, {:.2} m/s²) to {}",
            crazyflie::MAX_PIECES,
            worst,
            cert.deviation_m,
            cert.separation_scale,
            cert.refit_peaks.speed_horizontal_mps,
            cert.refit_peaks.speed_vertical_mps,
            cert.refit_peaks.accel_mps2,
            cf.display()
        ));
    }
    let color = |d: usize, t: f64| -> [u8; 3] {
        match &lights {
            Some(l) => l.color_at(d, t),
            None => summary.color_at(d, t).unwrap_or([255, 255, 255]),
        }
    };
    if let Some(path) = &o.vviz {
        let v = aeroswarm_vehicles::vviz::Vviz {
            position_rate_hz: o.rate,
            color_rate_hz: o.vviz_color_rate,
        };
        let bytes = aeroswarm_vehicles::vviz::estimated_bytes(plan, &v);
        let limit = aeroswarm_types::limits::MAX_OUTPUT_BYTES;
        if bytes > limit {
            return Err(invalid(format!(
                "error: the VVIZ file would take about {bytes} bytes, more than {limit} (MAX_OUTPUT_BYTES): lower --rate or --vviz-color-rate"
            )));
        }
        write_atomic(path, |w| {
            aeroswarm_vehicles::vviz::write(w, plan, &color, &v)
        })
        .map_err(|e| io_fail(path, e))?;
        wrote.push(format!(
            "Finale 3D VVIZ show ({n} drones, positions at {} Hz, colours at {} frames/s) to {}",
            o.rate,
            o.vviz_color_rate,
            path.display()
        ));
    }
    if let Some(dir_csv) = &o.csv {
        std::fs::create_dir_all(dir_csv).map_err(|e| io_fail(dir_csv, e))?;
        for d in 0..n {
            write(
                &dir_csv.join(format!("drone_{d}.csv")),
                &export::drone_csv(plan, d, o.rate, &color),
            )?;
        }
        if let Some(v) = &verified.envelope.vehicles {
            write(&dir_csv.join("types.csv"), &export::types_csv(v))?;
        }
        wrote.push(format!("{n} per-drone CSVs to {}", dir_csv.display()));
    }
    if let Some(origin) = &o.origin
        && (o.kml.is_some() || o.geojson.is_some())
    {
        let paths = export::geodetic_paths(plan, origin, o.rate);
        let name = if summary.show.is_empty() {
            "aeroswarm show"
        } else {
            &summary.show
        };
        if let Some(k) = &o.kml {
            write(k, &export::kml(name, &paths))?;
            wrote.push(format!("KML to {}", k.display()));
        }
        if let Some(g) = &o.geojson {
            write(g, &format!("{}\n", export::geojson(name, &paths)))?;
            wrote.push(format!("GeoJSON to {}", g.display()));
        }
    }
    if let Some(path) = &o.skyc {
        if !(o.skyc_tolerance.is_finite() && (1e-4..=1.0).contains(&o.skyc_tolerance)) {
            return Err(invalid(format!(
                "error: --skyc-tolerance must be within 0.0001 to 1 m, got {}",
                o.skyc_tolerance
            )));
        }
        let cues: Vec<(String, f64)> = summary
            .phases
            .iter()
            .map(|p| (p.name.clone(), p.start_s + p.transition_s))
            .collect();
        let title = if summary.show.is_empty() {
            "aeroswarm show"
        } else {
            &summary.show
        };
        let s = aeroswarm_vehicles::skybrush::skyc(
            title,
            plan,
            &verified.envelope,
            lights.as_ref(),
            &cues,
            o.skyc_tolerance,
        )
        .map_err(|e| crate::cmd::Failure::Uncertified(format!("error: {e}")))?;
        write_atomic(path, |w| w.write_all(&s.bytes)).map_err(|e| io_fail(path, e))?;
        wrote.push(format!(
            "Skybrush show ({n} drones, {} Bézier pieces within {} m of the plan, certified as written: closest {:.3} m) to {}",
            s.pieces,
            o.skyc_tolerance,
            s.certificate.min_separation_m,
            path.display()
        ));
    }
    println!("wrote {}", wrote.join("; "));
    Ok(())
}
