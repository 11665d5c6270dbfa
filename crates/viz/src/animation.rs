//! `swarm.gif`: the 3D animation — drones as dots in their formation colours, their targets as
//! rings, fading trails, axes in metres, a title with the show, formation and time, and an
//! optional slow camera orbit. Drawn with plotters' 3D chart into an RGB buffer per frame and
//! encoded with the `gif` crate against one fixed palette.
//!
//! Bounded in time and memory whatever the fleet: frames are rendered in parallel batches
//! from a stream (the plan's polynomials or `states.csv` read frame by frame), memory holds
//! one batch plus the trail window, and at most [`TRAIL_DRONES`] drones draw trails.

use std::collections::VecDeque;
use std::path::Path;

use aeroswarm_types::Vec3;
use plotters::coord::ranged3d::Cartesian3d;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use rayon::prelude::*;

use crate::colors::colors_at;
use crate::folder::ShowFolder;
use crate::frames::{Frame, FrameStream, Source};
use crate::palette;
use crate::{VizError, draw_err};

/// At most this many drones draw trails (every k-th drone beyond it), so a 20,000-drone frame
/// stays cheap.
pub const TRAIL_DRONES: usize = 2000;

/// Background of the animation.
pub const BACKGROUND: RGBColor = RGBColor(12, 12, 12);
/// The no-fly volumes' wire frames (on the palette's 6-level cube: red-orange).
pub const VOLUME: RGBColor = RGBColor(255, 102, 51);

/// What to draw.
#[derive(Debug, Clone, PartialEq)]
pub struct GifOptions {
    /// Frames per second of show time (the GIF plays in real time).
    pub fps: f64,
    /// Width and height (px).
    pub size: (u32, u32),
    /// Trail length in frames (0: none).
    pub trail: usize,
    /// First time (s); default 0.
    pub from: Option<f64>,
    /// Last time (s); default the end of the show.
    pub to: Option<f64>,
    /// Camera orbit speed (rad/s of show time); 0 for a fixed camera.
    pub orbit_rad_s: f64,
    /// Plan or flight.
    pub source: Source,
}

impl Default for GifOptions {
    fn default() -> Self {
        GifOptions {
            fps: 10.0,
            size: (640, 480),
            trail: 10,
            from: None,
            to: None,
            orbit_rad_s: 0.0,
            source: Source::Plan,
        }
    }
}

/// What was written.
#[derive(Debug, Clone, PartialEq)]
pub struct GifReport {
    /// Frames written.
    pub frames: usize,
    /// The time of each frame (s).
    pub times: Vec<f64>,
}

/// The fixed geometry of the animation: a cube around the show (axes to scale) and the camera.
#[derive(Debug, Clone)]
pub struct Scene {
    x: (f64, f64),
    y: (f64, f64),
    z: (f64, f64),
    size: (u32, u32),
    yaw0: f64,
    orbit: f64,
    t0: f64,
    dot: i32,
    /// A mixed fleet: each drone's dot radius (px) by its type, and the legend's lines
    /// (name × count, with the type's radius); empty for one type.
    dots: Vec<i32>,
    legend: Vec<(String, i32)>,
    /// The no-fly volumes' edges, clipped to the cube.
    edges: Vec<[Vec3; 2]>,
}

type Chart<'a, 'b> = ChartContext<
    'a,
    BitMapBackend<'b>,
    Cartesian3d<RangedCoordf64, RangedCoordf64, RangedCoordf64>,
>;

impl Scene {
    /// The scene for `folder` with `opts`.
    pub fn new(folder: &ShowFolder, opts: &GifOptions) -> Scene {
        let (lo, hi) = folder.bounds();
        let c = (lo + hi) / 2.0;
        let half = ((hi - lo).max() / 2.0).max(1.0);
        let zlo = lo.z.min(c.z - half).max(lo.z - 1.0);
        let n = folder.drones();
        let cube = aeroswarm_types::Aabb {
            min: Vec3::new(c.x - half, c.y - half, zlo),
            max: Vec3::new(c.x + half, c.y + half, zlo + 2.0 * half),
        };
        let edges = folder.limits.no_fly.as_ref().map_or_else(Vec::new, |nf| {
            crate::volumes::clipped_edges(&nf.volumes, &cube)
        });
        let dot = match n {
            0..=200 => 4,
            201..=3000 => 2,
            _ => 1,
        } * (opts.size.1 as i32 / 480).max(1);
        let (dots, legend) = match folder
            .limits
            .vehicles
            .as_ref()
            .filter(|v| v.of_drone.len() == n)
        {
            Some(v) => {
                let sizes = crate::colors::type_sizes(v, 4.0);
                let radius = |k: usize| (dot as f64 * sizes[k]).round() as i32;
                (
                    v.of_drone.iter().map(|&t| radius(usize::from(t))).collect(),
                    v.types
                        .iter()
                        .zip(v.counts())
                        .enumerate()
                        .map(|(k, (t, c))| (format!("{} × {c}", t.name), radius(k)))
                        .collect(),
                )
            }
            None => (Vec::new(), Vec::new()),
        };
        Scene {
            edges,
            dots,
            legend,
            x: (c.x - half, c.x + half),
            y: (c.y - half, c.y + half),
            z: (zlo, zlo + 2.0 * half),
            size: opts.size,
            yaw0: 0.6,
            orbit: opts.orbit_rad_s,
            t0: opts.from.unwrap_or(0.0),
            dot,
        }
    }

    fn font(&self, px: u32) -> u32 {
        (px * self.size.1 / 480).max(8)
    }

    fn chart<'a, 'b>(
        &self,
        root: &'a DrawingArea<BitMapBackend<'b>, plotters::coord::Shift>,
        t: f64,
        title: &str,
    ) -> Result<Chart<'a, 'b>, VizError> {
        crate::fonts();
        let mut chart = ChartBuilder::on(root)
            .caption(
                title,
                ("sans-serif", self.font(16))
                    .into_font()
                    .color(&RGBColor(236, 236, 236)),
            )
            .margin(self.font(8))
            // plotters draws y up: ENU (x, y, z) goes in as (x, z, y).
            .build_cartesian_3d(self.x.0..self.x.1, self.z.0..self.z.1, self.y.0..self.y.1)
            .map_err(draw_err)?;
        let yaw = self.yaw0 + self.orbit * (t - self.t0);
        chart.with_projection(|mut pb| {
            pb.yaw = yaw;
            pb.pitch = 0.35;
            pb.scale = 0.8;
            pb.into_matrix()
        });
        Ok(chart)
    }

    /// Where `p` (m, ENU) lands in the frame at time `t` (px), through the same chart as the
    /// drawing — for tests and for callers that annotate frames.
    pub fn project(&self, t: f64, points: &[Vec3]) -> Result<Vec<(i32, i32)>, VizError> {
        let (w, h) = self.size;
        let mut buf = vec![0u8; (w * h * 3) as usize];
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let chart = self.chart(&root, t, " ")?;
        let coord = chart.as_coord_spec();
        Ok(points
            .iter()
            .map(|p| coord.translate(&(p.x, p.z, p.y)))
            .collect())
    }

    /// Radius of a drone's dot (px).
    pub fn dot_radius(&self) -> i32 {
        self.dot
    }
}

/// One frame to draw: positions, trails, targets, colours.
struct Content<'f> {
    frame: &'f Frame,
    trail: Vec<&'f Frame>,
    targets: Vec<Vec3>,
    colors: Vec<[u8; 3]>,
    title: String,
}

fn draw(scene: &Scene, c: &Content<'_>, trail_stride: usize) -> Result<Vec<u8>, VizError> {
    let (w, h) = scene.size;
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&BACKGROUND).map_err(draw_err)?;
        let mut chart = scene.chart(&root, c.frame.t, &c.title)?;
        let fmt = |v: &f64| format!("{v:.0}");
        chart
            .configure_axes()
            .label_style(
                ("sans-serif", scene.font(10))
                    .into_font()
                    .color(&RGBColor(160, 160, 160)),
            )
            .axis_panel_style(RGBColor(26, 26, 26).filled())
            .bold_grid_style(RGBColor(64, 64, 64).stroke_width(1))
            .light_grid_style(RGBColor(38, 38, 38).stroke_width(1))
            .max_light_lines(1)
            .x_labels(5)
            .y_labels(5)
            .z_labels(5)
            .x_formatter(&fmt)
            .y_formatter(&fmt)
            .z_formatter(&fmt)
            .draw()
            .map_err(draw_err)?;
        let dim = |c: [u8; 3], f: f64| {
            RGBColor(
                (c[0] as f64 * f) as u8,
                (c[1] as f64 * f) as u8,
                (c[2] as f64 * f) as u8,
            )
        };
        // No-fly volumes: wire frames under everything else.
        chart
            .draw_series(scene.edges.iter().map(|[a, b]| {
                PathElement::new(
                    vec![(a.x, a.z, a.y), (b.x, b.z, b.y)],
                    VOLUME.stroke_width(1),
                )
            }))
            .map_err(draw_err)?;
        // Targets: thin rings, dimmed.
        chart
            .draw_series(c.targets.iter().zip(&c.colors).map(|(p, &col)| {
                Circle::new(
                    (p.x, p.z, p.y),
                    scene.dot + 2,
                    dim(col, 0.45).stroke_width(1),
                )
            }))
            .map_err(draw_err)?;
        // Trails: oldest to newest, brighter towards the drone.
        if !c.trail.is_empty() {
            let n = c.frame.positions.len();
            for d in (0..n).step_by(trail_stride) {
                let mut pts: Vec<(f64, f64, f64)> = c
                    .trail
                    .iter()
                    .map(|f| f.positions[d])
                    .map(|p| (p.x, p.z, p.y))
                    .collect();
                let p = c.frame.positions[d];
                pts.push((p.x, p.z, p.y));
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        pts,
                        dim(c.colors[d], 0.5).stroke_width(1),
                    )))
                    .map_err(draw_err)?;
            }
        }
        // Drones last, over targets and trails (a mixed fleet's at their types' sizes).
        let radius = |d: usize| scene.dots.get(d).copied().unwrap_or(scene.dot);
        chart
            .draw_series(c.frame.positions.iter().zip(&c.colors).enumerate().map(
                |(d, (p, &col))| {
                    Circle::new(
                        (p.x, p.z, p.y),
                        radius(d),
                        RGBColor(col[0], col[1], col[2]).filled(),
                    )
                },
            ))
            .map_err(draw_err)?;
        // The types' legend, top right: each type's dot and its name with its count.
        let grey = RGBColor(170, 170, 170);
        for (k, (text, r)) in scene.legend.iter().enumerate() {
            let y = scene.font(14) as i32 * (k as i32 + 1) + 4;
            let x = w as i32 - scene.font(120) as i32;
            root.draw(&Circle::new((x, y), *r, grey.filled()))
                .map_err(draw_err)?;
            root.draw(&Text::new(
                text.clone(),
                (x + 10, y - scene.font(10) as i32 / 2),
                ("sans-serif", scene.font(10)).into_font().color(&grey),
            ))
            .map_err(draw_err)?;
        }
        root.draw(&Text::new(
            "axes in metres: x east, y north, z up (ENU)",
            (scene.font(8) as i32, h as i32 - scene.font(16) as i32),
            ("sans-serif", scene.font(10))
                .into_font()
                .color(&RGBColor(160, 160, 160)),
        ))
        .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    Ok(buf)
}

/// The frame times of a render: `fps` per second of show time over `[from, to]`.
pub fn frame_times(folder: &ShowFolder, opts: &GifOptions) -> Result<Vec<f64>, VizError> {
    let end = folder.end_s(opts.source);
    let from = opts.from.unwrap_or(0.0);
    let to = opts.to.unwrap_or(end).min(end);
    if !(opts.fps.is_finite() && opts.fps > 0.0 && opts.fps <= 60.0) {
        return Err(VizError::Option(format!(
            "--fps must be within (0, 60], got {}",
            opts.fps
        )));
    }
    if !(from.is_finite() && to.is_finite() && from >= 0.0 && from < to) {
        return Err(VizError::Option(format!(
            "--from/--to must satisfy 0 ≤ from < to ≤ {end:.1} s (the show's end), got {from} and {to}"
        )));
    }
    let (w, h) = opts.size;
    if !(64..=4096).contains(&w) || !(64..=4096).contains(&h) {
        return Err(VizError::Option(format!(
            "--size must be between 64x64 and 4096x4096, got {w}x{h}"
        )));
    }
    let count = ((to - from) * opts.fps).floor() as usize + 1;
    Ok((0..count).map(|k| from + k as f64 / opts.fps).collect())
}

fn title(folder: &ShowFolder, t: f64) -> String {
    let phase = folder
        .phase_at(t)
        .map_or("start", |k| folder.phases[k].name.as_str());
    if folder.name.is_empty() {
        format!("{phase} · t = {t:.1} s")
    } else {
        format!("{} · {phase} · t = {t:.1} s", folder.name)
    }
}

/// A GIF frame that repaints only what changed since `prev`: the bounding box of the changed
/// pixels, unchanged ones transparent, drawn over the previous frame (the axes and panels
/// stay, which makes the file several times smaller).
fn delta_frame(prev: Option<&[u8]>, idx: &[u8], w: usize, h: usize) -> gif::Frame<'static> {
    let Some(prev) = prev else {
        return gif::Frame::from_indexed_pixels(w as u16, h as u16, idx.to_vec(), None);
    };
    let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
    for y in 0..h {
        let row = y * w..(y + 1) * w;
        let (a, b) = (&prev[row.clone()], &idx[row]);
        if let Some(first) = a.iter().zip(b).position(|(p, q)| p != q) {
            let last = a.iter().zip(b).rposition(|(p, q)| p != q).unwrap_or(first);
            x0 = x0.min(first);
            x1 = x1.max(last + 1);
            y0 = y0.min(y);
            y1 = y + 1;
        }
    }
    if x0 >= x1 {
        (x0, y0, x1, y1) = (0, 0, 1, 1);
    }
    let mut buf = Vec::with_capacity((x1 - x0) * (y1 - y0));
    for y in y0..y1 {
        for x in x0..x1 {
            let k = y * w + x;
            buf.push(if idx[k] == prev[k] {
                palette::TRANSPARENT
            } else {
                idx[k]
            });
        }
    }
    let mut fr = gif::Frame::from_indexed_pixels(
        (x1 - x0) as u16,
        (y1 - y0) as u16,
        buf,
        Some(palette::TRANSPARENT),
    );
    fr.left = x0 as u16;
    fr.top = y0 as u16;
    fr.dispose = gif::DisposalMethod::Keep;
    fr
}

/// Renders `swarm.gif` to `path` (atomically); `progress(done, total)` after every frame.
pub fn render_gif(
    folder: &ShowFolder,
    opts: &GifOptions,
    path: &Path,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<GifReport, VizError> {
    let times = frame_times(folder, opts)?;
    let scene = Scene::new(folder, opts);
    let n = folder.drones();
    let trail_stride = n.div_ceil(TRAIL_DRONES).max(1);
    let total = times.len();
    let (w, h) = opts.size;
    let batch = rayon::current_num_threads().max(1) * 2;
    let delay = (100.0 / opts.fps).round().max(2.0) as u16;
    let mut written = Vec::with_capacity(total);
    // An input error met while streaming (a truncated states.csv) is kept as it is, so it is
    // reported as bad input, not as a failed write.
    let input_error: std::sync::Mutex<Option<VizError>> = std::sync::Mutex::new(None);
    let written_ok = aeroswarm_show::io::write_atomic(path, |out| {
        let io = |e: VizError| {
            let text = e.to_string();
            if let Ok(mut slot) = input_error.lock() {
                slot.get_or_insert(e);
            }
            std::io::Error::other(text)
        };
        let mut enc = gif::Encoder::new(out, w as u16, h as u16, &palette::rgb_table())
            .map_err(std::io::Error::other)?;
        enc.set_repeat(gif::Repeat::Infinite)
            .map_err(std::io::Error::other)?;
        let mut stream = FrameStream::new(folder, opts.source, times.clone()).map_err(io)?;
        let mut window: VecDeque<Frame> = VecDeque::new();
        let mut done = 0;
        let mut prev: Option<Vec<u8>> = None;
        loop {
            // Read one batch (plus the trail window behind it), draw it in parallel, encode
            // it in order.
            let mut fresh = Vec::with_capacity(batch);
            while fresh.len() < batch {
                match stream.next_frame().map_err(io)? {
                    Some(f) => fresh.push(f),
                    None => break,
                }
            }
            if fresh.is_empty() {
                break;
            }
            let start = window.len();
            window.extend(fresh);
            let all: Vec<&Frame> = window.iter().collect();
            let frames: Vec<Vec<u8>> = (start..all.len())
                .into_par_iter()
                .map(|i| {
                    let f = all[i];
                    let content = Content {
                        frame: f,
                        trail: all[i.saturating_sub(opts.trail)..i].to_vec(),
                        targets: folder.targets(f.t),
                        colors: colors_at(folder, f.t),
                        title: title(folder, f.t),
                    };
                    let rgb = draw(&scene, &content, trail_stride)?;
                    let idx = palette::index_image(&rgb);
                    progress(done + i - start + 1, total);
                    Ok(idx)
                })
                .collect::<Result<_, VizError>>()
                .map_err(io)?;
            for (i, idx) in frames.into_iter().enumerate() {
                let mut fr = delta_frame(prev.as_deref(), &idx, w as usize, h as usize);
                fr.delay = delay;
                enc.write_frame(&fr).map_err(std::io::Error::other)?;
                written.push(window[start + i].t);
                prev = Some(idx);
            }
            done += window.len() - start;
            while window.len() > opts.trail {
                window.pop_front();
            }
        }
        Ok(())
    });
    if let Some(e) = input_error.into_inner().ok().flatten() {
        return Err(e);
    }
    written_ok.map_err(|e| VizError::io(path, e))?;
    Ok(GifReport {
        frames: written.len(),
        times: written,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Applies a frame over a canvas as a decoder does (transparent pixels keep the canvas).
    fn compose(canvas: &mut [u8], w: usize, f: &gif::Frame<'_>) {
        for y in 0..f.height as usize {
            for x in 0..f.width as usize {
                let v = f.buffer[y * f.width as usize + x];
                if Some(v) != f.transparent {
                    canvas[(f.top as usize + y) * w + f.left as usize + x] = v;
                }
            }
        }
    }

    proptest! {
        #[test]
        fn delta_frames_rebuild_every_frame(
            frames in proptest::collection::vec(
                proptest::collection::vec(0u8..8, 6 * 5), 1..6),
        ) {
            let (w, h) = (6, 5);
            let mut canvas = vec![0u8; w * h];
            let mut prev: Option<Vec<u8>> = None;
            for f in &frames {
                let d = delta_frame(prev.as_deref(), f, w, h);
                prop_assert!(d.left as usize + d.width as usize <= w);
                prop_assert!(d.top as usize + d.height as usize <= h);
                compose(&mut canvas, w, &d);
                prop_assert_eq!(&canvas, f);
                prev = Some(f.clone());
            }
        }
    }
}
