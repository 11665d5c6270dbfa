//! Pictures of the coordination scenarios: localization tracks with covariance ellipses and
//! the NEES over time, merged maps beside the ground truth, allocation routes.

use std::path::Path;

use aeroswarm_coop::localization::scenario::Outcome;
use aeroswarm_coop::mapping::Grid;
use aeroswarm_coop::scenarios::{AllocateReport, MapOutput};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::{VizError, draw_err};

/// Colour of robot `i`.
fn robot_color(i: usize) -> RGBColor {
    let c = crate::colors::PALETTE[i % crate::colors::PALETTE.len()];
    RGBColor(c[0], c[1], c[2])
}

fn write_png(path: &Path, buf: &[u8], (w, h): (u32, u32)) -> Result<(), VizError> {
    aeroswarm_show::io::write_atomic(path, |out| {
        use image::ImageEncoder;
        image::codecs::png::PngEncoder::new(out)
            .write_image(buf, w, h, image::ExtendedColorType::Rgb8)
            .map_err(std::io::Error::other)
    })
    .map_err(|e| VizError::io(path, e))
}

fn render(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), VizError>,
) -> Result<(), VizError> {
    crate::fonts();
    let mut buf = vec![0u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        draw(&root)?;
        root.present().map_err(draw_err)?;
    }
    write_png(path, &buf, size)
}

/// `localization.png`: every robot's true track (grey), its distributed estimate (colour) with
/// 3σ position ellipses every 10 s, and the centralised filter's NEES per step against its
/// 95 % band.
pub fn localization_png(
    o: &Outcome,
    robots: usize,
    rate_hz: f64,
    path: &Path,
) -> Result<(), VizError> {
    render(path, (1200, 560), |root| {
        let (left, right) = root.split_horizontally(640);
        let pts = o.tracks.iter().flatten();
        let (mut lo, mut hi) = (
            (f64::INFINITY, f64::INFINITY),
            (f64::NEG_INFINITY, f64::NEG_INFINITY),
        );
        for p in pts {
            lo = (lo.0.min(p.truth[0]), lo.1.min(p.truth[1]));
            hi = (hi.0.max(p.truth[0]), hi.1.max(p.truth[1]));
        }
        if !lo.0.is_finite() {
            (lo, hi) = ((0.0, 0.0), (1.0, 1.0));
        }
        let half = ((hi.0 - lo.0).max(hi.1 - lo.1) / 2.0 + 3.0).max(1.0);
        let c = ((lo.0 + hi.0) / 2.0, (lo.1 + hi.1) / 2.0);
        let mut ch = ChartBuilder::on(&left)
            .caption(
                "Tracks: truth (grey), distributed estimate, 3σ ellipses",
                ("sans-serif", 16),
            )
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(c.0 - half..c.0 + half, c.1 - half..c.1 + half)
            .map_err(draw_err)?;
        ch.configure_mesh()
            .x_desc("x east (m)")
            .y_desc("y north (m)")
            .max_light_lines(1)
            .draw()
            .map_err(draw_err)?;
        for (i, tr) in o.tracks.iter().enumerate() {
            let col = robot_color(i);
            ch.draw_series(LineSeries::new(
                tr.iter().map(|p| (p.truth[0], p.truth[1])),
                RGBColor(170, 170, 170),
            ))
            .map_err(draw_err)?;
            ch.draw_series(LineSeries::new(
                tr.iter().map(|p| (p.distributed[0], p.distributed[1])),
                col,
            ))
            .map_err(draw_err)?;
            for p in tr.iter().step_by(10) {
                // Ellipse axes from the 2×2 covariance's eigenvalues, 3σ.
                let [a, b, d] = p.distributed_cov;
                let tr2 = (a + d) / 2.0;
                let det = (a * d - b * b).max(0.0);
                let disc = (tr2 * tr2 - det).max(0.0).sqrt();
                let (l1, l2) = (tr2 + disc, (tr2 - disc).max(0.0));
                let ang = 0.5 * (2.0 * b).atan2(a - d);
                let (r1, r2) = (3.0 * l1.sqrt(), 3.0 * l2.sqrt());
                let ring: Vec<(f64, f64)> = (0..=36)
                    .map(|k| {
                        let t = k as f64 / 36.0 * std::f64::consts::TAU;
                        let (ex, ey) = (r1 * t.cos(), r2 * t.sin());
                        (
                            p.distributed[0] + ex * ang.cos() - ey * ang.sin(),
                            p.distributed[1] + ex * ang.sin() + ey * ang.cos(),
                        )
                    })
                    .collect();
                ch.draw_series(std::iter::once(PathElement::new(ring, col.mix(0.7))))
                    .map_err(draw_err)?;
            }
        }
        let n = o.nees_central.len().max(1);
        let dt = 1.0 / rate_hz.max(1e-9);
        let t_end = n as f64 * dt;
        let k = 3.0 * robots.max(1) as f64;
        let wh = |z: f64| {
            k * (1.0 - 2.0 / (9.0 * k) + z * (2.0 / (9.0 * k)).sqrt()).powi(3)
                / robots.max(1) as f64
        };
        let (blo, bhi) = (wh(-1.96), wh(1.96));
        let top = o
            .nees_central
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .fold(bhi, f64::max)
            * 1.1;
        let mut nc = ChartBuilder::on(&right)
            .caption(
                format!(
                    "Centralised NEES per step (ANEES {:.2}; RMSE DR {:.2} / EKF {:.2} / CI {:.2} m)",
                    o.anees_central, o.rmse_dead_reckoning_m, o.rmse_central_m, o.rmse_distributed_m
                ),
                ("sans-serif", 14),
            )
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(0.0..t_end, 0.0..top)
            .map_err(draw_err)?;
        nc.configure_mesh()
            .x_desc("time (s)")
            .y_desc("NEES (3 dof)")
            .max_light_lines(1)
            .draw()
            .map_err(draw_err)?;
        nc.draw_series(std::iter::once(Rectangle::new(
            [(0.0, blo), (t_end, bhi)],
            RGBColor(220, 235, 220).filled(),
        )))
        .map_err(draw_err)?;
        nc.draw_series(LineSeries::new(
            o.nees_central
                .iter()
                .enumerate()
                .map(|(i, &v)| (i as f64 * dt, v)),
            RGBColor(40, 90, 200),
        ))
        .map_err(draw_err)?;
        Ok(())
    })
}

fn draw_grid<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    g: &Grid,
    title: &str,
) -> Result<(), VizError> {
    let (w, h) = area.dim_in_pixel();
    area.titled(title, ("sans-serif", 16)).map_err(draw_err)?;
    let top = 26i32;
    let side = (w as i32).min(h as i32 - top).max(1);
    for py in 0..side {
        for px in 0..side {
            let i = px as usize * g.width / side as usize;
            let j = (side - 1 - py) as usize * g.height / side as usize;
            let v = g.data[j * g.width + i];
            let c = if v < 0 {
                RGBColor(150, 150, 160)
            } else {
                let s = (255.0 * (1.0 - v as f64 / 100.0)) as u8;
                RGBColor(s, s, s)
            };
            area.draw_pixel((px, py + top), &c).map_err(draw_err)?;
        }
    }
    Ok(())
}

/// `map.png`: the ground truth, the merge with known transforms and (when estimated) the
/// merge with estimated ones, side by side; unknown is grey.
pub fn map_png(out: &MapOutput, path: &Path) -> Result<(), VizError> {
    let panels = if out.merged_estimated.is_some() { 3 } else { 2 };
    render(path, (420 * panels, 450), |root| {
        let cells = root.split_evenly((1, panels as usize));
        draw_grid(&cells[0], &out.truth, "ground truth")?;
        draw_grid(
            &cells[1],
            &out.merged,
            &format!(
                "merged, known poses ({:.1} % right)",
                100.0 * out.report.accuracy
            ),
        )?;
        if let (Some(m), Some(a)) = (&out.merged_estimated, out.report.accuracy_estimated) {
            draw_grid(
                &cells[2],
                m,
                &format!("merged, estimated poses ({:.1} %)", 100.0 * a),
            )?;
        }
        Ok(())
    })
}

/// `allocation.png`: robots (squares), tasks (dots, size by reward) and each robot's route,
/// for the auction and for CBBA.
pub fn allocation_png(r: &AllocateReport, path: &Path) -> Result<(), VizError> {
    render(path, (1200, 600), |root| {
        let cells = root.split_evenly((1, 2));
        let mut lo = (f64::INFINITY, f64::INFINITY);
        let mut hi = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        for p in r.robots.iter().chain(r.tasks.iter().map(|t| &t.position)) {
            lo = (lo.0.min(p[0]), lo.1.min(p[1]));
            hi = (hi.0.max(p[0]), hi.1.max(p[1]));
        }
        if !lo.0.is_finite() {
            (lo, hi) = ((0.0, 0.0), (1.0, 1.0));
        }
        for (cell, (name, routes)) in cells.iter().zip([
            ("Seed's auction", &r.auction_routes),
            ("CBBA", &r.cbba_routes),
        ]) {
            let mut ch = ChartBuilder::on(cell)
                .caption(name, ("sans-serif", 16))
                .margin(10)
                .x_label_area_size(30)
                .y_label_area_size(40)
                .build_cartesian_2d(lo.0 - 2.0..hi.0 + 2.0, lo.1 - 2.0..hi.1 + 2.0)
                .map_err(draw_err)?;
            ch.configure_mesh()
                .x_desc("x (m)")
                .y_desc("y (m)")
                .max_light_lines(1)
                .draw()
                .map_err(draw_err)?;
            ch.draw_series(r.tasks.iter().map(|t| {
                Circle::new(
                    (t.position[0], t.position[1]),
                    2 + (t.reward / 30.0) as i32,
                    RGBColor(120, 120, 120).filled(),
                )
            }))
            .map_err(draw_err)?;
            for (i, route) in routes.iter().enumerate() {
                let col = robot_color(i);
                let mut pts = vec![(r.robots[i][0], r.robots[i][1])];
                pts.extend(
                    route
                        .iter()
                        .filter_map(|&j| r.tasks.get(j))
                        .map(|t| (t.position[0], t.position[1])),
                );
                ch.draw_series(std::iter::once(PathElement::new(pts, col.stroke_width(2))))
                    .map_err(draw_err)?;
                let p = r.robots[i];
                ch.draw_series(std::iter::once(Rectangle::new(
                    [(p[0] - 1.2, p[1] - 1.2), (p[0] + 1.2, p[1] + 1.2)],
                    col.filled(),
                )))
                .map_err(draw_err)?;
            }
        }
        Ok(())
    })
}

/// `formation.png` of `aeroswarm sim --ground`: every robot's track and the centre's path seen
/// from above, and the worst formation error and the closest pair over time. Read from the
/// run's `states.csv` and `metrics.csv`, so the picture is of what was written.
pub fn ground_png(states: &Path, metrics: &Path, path: &Path) -> Result<(), VizError> {
    let read = |p: &Path| std::fs::read_to_string(p).map_err(|e| VizError::io(p, e));
    let num = |s: &str| s.parse::<f64>().unwrap_or(f64::NAN);
    let mut tracks: Vec<Vec<(f64, f64)>> = Vec::new();
    for line in read(states)?.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let (Some(i), Some(x), Some(y)) = (
            f.get(1).and_then(|v| v.parse::<usize>().ok()),
            f.get(2),
            f.get(3),
        ) else {
            continue;
        };
        if tracks.len() <= i {
            tracks.resize(i + 1, Vec::new());
        }
        tracks[i].push((num(x), num(y)));
    }
    let rows: Vec<Vec<f64>> = read(metrics)?
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(num).collect())
        .filter(|r: &Vec<f64>| r.len() == 5)
        .collect();
    let centre: Vec<(f64, f64)> = rows.iter().map(|r| (r[3], r[4])).collect();
    let (mut lo, mut hi) = (
        (f64::INFINITY, f64::INFINITY),
        (f64::NEG_INFINITY, f64::NEG_INFINITY),
    );
    for &(x, y) in tracks.iter().flatten().chain(&centre) {
        if x.is_finite() && y.is_finite() {
            lo = (lo.0.min(x), lo.1.min(y));
            hi = (hi.0.max(x), hi.1.max(y));
        }
    }
    if !lo.0.is_finite() {
        (lo, hi) = ((0.0, 0.0), (1.0, 1.0));
    }
    // Equal scales in x and y, so the shape looks like the shape.
    let half = ((hi.0 - lo.0).max(hi.1 - lo.1) / 2.0 + 2.0).max(1.0);
    let mid = ((lo.0 + hi.0) / 2.0, (lo.1 + hi.1) / 2.0);
    let t_end = rows.last().map_or(1.0, |r| r[0].max(1.0));
    let e_max = rows
        .iter()
        .map(|r| r[1].max(r[2]))
        .filter(|v| v.is_finite())
        .fold(0.1, f64::max);
    render(path, (1200, 600), |root| {
        let cells = root.split_evenly((1, 2));
        let mut ch = ChartBuilder::on(&cells[0])
            .caption("Tracks (centre dashed grey)", ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(mid.0 - half..mid.0 + half, mid.1 - half..mid.1 + half)
            .map_err(draw_err)?;
        ch.configure_mesh()
            .x_desc("x east (m)")
            .y_desc("y north (m)")
            .max_light_lines(1)
            .draw()
            .map_err(draw_err)?;
        ch.draw_series(DashedLineSeries::new(
            centre.clone(),
            6,
            4,
            RGBColor(140, 140, 140).stroke_width(2),
        ))
        .map_err(draw_err)?;
        for (i, t) in tracks.iter().enumerate() {
            ch.draw_series(std::iter::once(PathElement::new(
                t.clone(),
                robot_color(i).stroke_width(2),
            )))
            .map_err(draw_err)?;
            if let Some(&p) = t.last() {
                ch.draw_series(std::iter::once(Circle::new(p, 4, robot_color(i).filled())))
                    .map_err(draw_err)?;
            }
        }
        let mut ch = ChartBuilder::on(&cells[1])
            .caption("Worst formation error and closest pair", ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(0.0..t_end, 0.0..e_max * 1.05)
            .map_err(draw_err)?;
        ch.configure_mesh()
            .x_desc("t (s)")
            .y_desc("m")
            .draw()
            .map_err(draw_err)?;
        for (k, name, col) in [
            (1, "worst error", RGBColor(200, 40, 40)),
            (2, "closest pair", RGBColor(40, 90, 200)),
        ] {
            ch.draw_series(LineSeries::new(
                rows.iter().map(|r| (r[0], r[k])),
                col.stroke_width(2),
            ))
            .map_err(draw_err)?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], col.stroke_width(2)));
        }
        ch.configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE.mix(0.8))
            .draw()
            .map_err(draw_err)?;
        Ok(())
    })
}
