//! `metrics.png` / `metrics.svg`: the seed's four panels (mean formation error, minimum
//! inter-drone distance with the safety line, mean speed, cumulative energy) plus the
//! communication load and the safety filter's activity, from a flight's `metrics.csv`. A plan
//! folder without a flight gets the two panels the plan alone defines (distance and speed,
//! sampled from the polynomials) and says which panels need `aeroswarm sim`.

use std::collections::HashMap;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use rayon::prelude::*;

use crate::folder::ShowFolder;
use crate::separation::closest_flying;
use crate::{VizError, draw_err};

/// Panel size in the PNG (px); the figure is 2 × 3 panels.
pub const PANEL: (u32, u32) = (520, 300);

/// Most rows [`plan_metrics`] samples.
pub const PLAN_SAMPLES: usize = 1500;

/// Colour of the safety line.
pub const SAFETY: RGBColor = RGBColor(220, 30, 40);

/// Columns of a metrics table by name, in time order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Metrics {
    /// Time of each row (s).
    pub t: Vec<f64>,
    /// Every other column.
    pub columns: HashMap<String, Vec<f64>>,
    /// Whether the rows come from a flight (else sampled from the plan).
    pub flown: bool,
}

impl Metrics {
    fn col(&self, name: &str) -> Option<&[f64]> {
        self.columns.get(name).map(Vec::as_slice)
    }
}

/// Reads `metrics.csv`.
pub fn read_metrics(path: &Path) -> Result<Metrics, VizError> {
    let csv_err = |line: u64, message: String| VizError::Csv {
        path: path.to_path_buf(),
        line,
        message,
    };
    let mut r = csv::Reader::from_path(path).map_err(|e| csv_err(0, e.to_string()))?;
    let headers: Vec<String> = r
        .headers()
        .map_err(|e| csv_err(1, e.to_string()))?
        .iter()
        .map(str::to_string)
        .collect();
    if headers.first().map(String::as_str) != Some("t") {
        return Err(csv_err(1, "the first column must be `t`".into()));
    }
    let mut m = Metrics {
        flown: true,
        ..Metrics::default()
    };
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); headers.len()];
    for rec in r.records() {
        let rec = rec.map_err(|e| csv_err(e.position().map_or(0, |p| p.line()), e.to_string()))?;
        let line = rec.position().map_or(0, |p| p.line());
        if rec.len() != headers.len() {
            return Err(csv_err(
                line,
                format!("{} fields, the header has {}", rec.len(), headers.len()),
            ));
        }
        for (i, s) in rec.iter().enumerate() {
            let v: f64 = s
                .trim()
                .parse()
                .map_err(|_| csv_err(line, format!("`{}` is not a number: `{s}`", headers[i])))?;
            cols[i].push(v);
        }
    }
    let mut it = headers.into_iter().zip(cols);
    if let Some((_, t)) = it.next() {
        m.t = t;
    }
    m.columns = it.collect();
    Ok(m)
}

/// What the plan alone gives: closest distance and mean speed at `rate` Hz (fewer for long
/// shows: at most [`PLAN_SAMPLES`] rows, more than a panel's width in pixels).
pub fn plan_metrics(folder: &ShowFolder, rate: f64) -> Metrics {
    let rate = rate.min(PLAN_SAMPLES as f64 / folder.plan.duration_s.max(1e-9));
    let times = folder.plan.sample_times(rate);
    let rows: Vec<(f64, f64)> = times
        .par_iter()
        .map(|&t| {
            let n = folder.drones();
            let samples: Vec<_> = (0..n).map(|d| folder.plan.sample(d, t)).collect();
            let pos: Vec<_> = samples.iter().map(|s| s.position).collect();
            let d = closest_flying(&pos, &folder.limits).map_or(f64::INFINITY, |c| c.distance_m);
            let speed = samples.iter().map(|s| s.velocity.norm()).sum::<f64>() / n.max(1) as f64;
            (d, speed)
        })
        .collect();
    let mut columns = HashMap::new();
    columns.insert(
        "min_distance_m".to_string(),
        rows.iter().map(|r| r.0).collect(),
    );
    columns.insert(
        "mean_speed_mps".to_string(),
        rows.iter().map(|r| r.1).collect(),
    );
    Metrics {
        t: times,
        columns,
        flown: false,
    }
}

/// Where the distance panel put things, for checks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layout {
    /// Pixel row of the safety line (figure coordinates).
    pub safety_line_y: i32,
    /// Pixel columns the safety line spans.
    pub safety_line_x: (i32, i32),
    /// Pixel row of distance 0 in the same panel.
    pub zero_y: i32,
}

/// A named line in a colour.
type Series = (String, Vec<(f64, f64)>, RGBColor);

struct Panel<'a> {
    title: &'a str,
    unit: &'a str,
    series: Vec<Series>,
    missing: Option<&'a str>,
}

fn pairs(t: &[f64], v: &[f64], scale: f64) -> Vec<(f64, f64)> {
    t.iter()
        .zip(v)
        .filter(|(_, v)| v.is_finite())
        .map(|(&t, &v)| (t, v * scale))
        .collect()
}

fn panels<'a>(m: &'a Metrics) -> Vec<Panel<'a>> {
    let need = Some("flight data only: run `aeroswarm sim`");
    let s = |name: &str, scale: f64| m.col(name).map(|v| pairs(&m.t, v, scale));
    let mut out = Vec::new();
    let mut series = Vec::new();
    if let Some(v) = s("formation_error_mean_m", 1.0) {
        series.push(("mean".to_string(), v, RGBColor(40, 110, 220)));
    }
    if let Some(v) = s("formation_error_max_m", 1.0) {
        series.push(("worst".to_string(), v, RGBColor(150, 180, 235)));
    }
    out.push(Panel {
        title: "Formation error",
        unit: "m",
        missing: if series.is_empty() { need } else { None },
        series,
    });
    let dist = s("min_distance_m", 1.0).unwrap_or_default();
    out.push(Panel {
        title: "Minimum inter-drone distance",
        unit: "m",
        missing: None,
        series: vec![("closest pair".into(), dist, RGBColor(30, 30, 30))],
    });
    let speed = s("mean_speed_mps", 1.0).unwrap_or_default();
    out.push(Panel {
        title: "Mean speed",
        unit: "m/s",
        missing: None,
        series: vec![("mean".into(), speed, RGBColor(0, 150, 110))],
    });
    let energy = s("energy_j", 1e-3);
    out.push(Panel {
        title: "Cumulative energy",
        unit: "kJ",
        missing: if energy.is_none() { need } else { None },
        series: energy
            .map(|e| vec![("fleet".into(), e, RGBColor(220, 130, 0))])
            .unwrap_or_default(),
    });
    // Bytes per row over the row spacing: the mesh's delivered load in kB/s.
    let comm = m.col("comm_bytes").map(|b| {
        let dt = if m.t.len() > 1 {
            (m.t[m.t.len() - 1] - m.t[0]) / (m.t.len() - 1) as f64
        } else {
            1.0
        };
        pairs(&m.t, b, 1e-3 / dt.max(1e-9))
    });
    out.push(Panel {
        title: "Communication load",
        unit: "kB/s",
        missing: if comm.is_none() { need } else { None },
        series: comm
            .map(|c| vec![("delivered".into(), c, RGBColor(140, 60, 180))])
            .unwrap_or_default(),
    });
    let mut act = Vec::new();
    if let Some(v) = s("safety_active", 1.0) {
        act.push(("safety filter active".to_string(), v, RGBColor(200, 40, 60)));
    }
    if let Some(v) = s("flying", 1.0) {
        act.push(("flying".to_string(), v, RGBColor(90, 90, 90)));
    }
    out.push(Panel {
        title: "Drones flying / filtered",
        unit: "drones",
        missing: if act.is_empty() { need } else { None },
        series: act,
    });
    out
}

fn range(series: &[Series], extra: Option<f64>) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for (_, v, _) in series {
        for &(_, y) in v {
            lo = lo.min(y);
            hi = hi.max(y);
        }
    }
    if let Some(e) = extra {
        lo = lo.min(e);
        hi = hi.max(e);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let lo = lo.min(0.0);
    let pad = ((hi - lo) * 0.08).max(1e-3);
    (lo, hi + pad)
}

fn draw_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    folder: &ShowFolder,
    m: &Metrics,
) -> Result<Layout, VizError> {
    crate::fonts();
    root.fill(&WHITE).map_err(draw_err)?;
    let (title_area, body) = root.split_vertically(40);
    let what = if m.flown { "flight" } else { "plan" };
    title_area
        .titled(
            &format!(
                "{} — performance metrics ({what}, {} drones)",
                if folder.name.is_empty() {
                    "show"
                } else {
                    &folder.name
                },
                folder.drones()
            ),
            ("sans-serif", 20),
        )
        .map_err(draw_err)?;
    let cells = body.split_evenly((3, 2));
    let t_end = m.t.last().copied().unwrap_or(1.0).max(1e-3);
    let sep = folder.limits.separation.horizontal_m;
    let mut layout = Layout {
        safety_line_y: -1,
        safety_line_x: (0, 0),
        zero_y: -1,
    };
    for (i, (cell, p)) in cells.iter().zip(panels(m)).enumerate() {
        let is_dist = i == 1;
        let (lo, hi) = range(&p.series, is_dist.then_some(sep));
        let mut chart = ChartBuilder::on(cell)
            .caption(p.title, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(32)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..t_end, lo..hi)
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc(p.unit)
            .light_line_style(RGBColor(238, 238, 238))
            .max_light_lines(2)
            .draw()
            .map_err(draw_err)?;
        if let Some(msg) = p.missing {
            let (w, h) = cell.dim_in_pixel();
            cell.draw(&Text::new(
                msg,
                (w as i32 / 2 - 130, h as i32 / 2),
                ("sans-serif", 14)
                    .into_font()
                    .color(&RGBColor(120, 120, 120)),
            ))
            .map_err(draw_err)?;
        }
        for (name, pts, color) in p.series {
            chart
                .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                .map_err(draw_err)?
                .label(name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2))
                });
        }
        if is_dist {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(0.0, sep), (t_end, sep)],
                    8,
                    5,
                    SAFETY.stroke_width(2),
                ))
                .map_err(draw_err)?
                .label(format!("separation {}", folder.limits.separation))
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], SAFETY.stroke_width(2))
                });
            let (x0, y) = chart.backend_coord(&(0.0, sep));
            let (x1, _) = chart.backend_coord(&(t_end, sep));
            layout = Layout {
                safety_line_y: y,
                safety_line_x: (x0, x1),
                zero_y: chart.backend_coord(&(0.0, 0.0)).1,
            };
        }
        if p.missing.is_none() {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(200, 200, 200))
                .position(SeriesLabelPosition::UpperRight)
                .label_font(("sans-serif", 12))
                .draw()
                .map_err(draw_err)?;
        }
    }
    root.present().map_err(draw_err)?;
    Ok(layout)
}

/// The metrics of a folder: its flight's, or sampled from its plan at 10 Hz.
pub fn folder_metrics(folder: &ShowFolder) -> Result<Metrics, VizError> {
    match &folder.metrics {
        Some(p) => read_metrics(p),
        None => Ok(plan_metrics(folder, 10.0)),
    }
}

/// Figure size (px).
pub fn figure_size() -> (u32, u32) {
    (PANEL.0 * 2, PANEL.1 * 3 + 40)
}

/// Writes the PNG (atomically) and returns where the safety line went.
pub fn render_png(folder: &ShowFolder, m: &Metrics, path: &Path) -> Result<Layout, VizError> {
    let (w, h) = figure_size();
    let mut buf = vec![0u8; (w * h * 3) as usize];
    let layout = {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        draw_figure(&root, folder, m)?
    };
    aeroswarm_show::io::write_atomic(path, |out| {
        use image::ImageEncoder;
        image::codecs::png::PngEncoder::new(out)
            .write_image(&buf, w, h, image::ExtendedColorType::Rgb8)
            .map_err(std::io::Error::other)
    })
    .map_err(|e| VizError::io(path, e))?;
    Ok(layout)
}

/// Writes the SVG (atomically).
pub fn render_svg(folder: &ShowFolder, m: &Metrics, path: &Path) -> Result<(), VizError> {
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, figure_size()).into_drawing_area();
        draw_figure(&root, folder, m)?;
    }
    aeroswarm_show::io::write_atomic(path, |out| out.write_all(text.as_bytes()))
        .map_err(|e| VizError::io(path, e))
}
