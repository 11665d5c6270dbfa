//! `viewer.html`: one self-contained page (no network fetch at run time) that shows the show in
//! 3D with WebGL2 — orbit, pan, zoom, play, pause, speed, a timeline with the formations'
//! names, trails on demand, and the minimum-separation curve, where a click on its lowest
//! point jumps there and highlights the closest pair.
//!
//! The page carries the show as compact binary arrays (base64 in a JSON block): the plan as
//! its polynomial segments, which the page evaluates per frame exactly as the planner does, or
//! a flight as key frames quantised to 16 bits over the show's box (resolution stated in the
//! page) and interpolated linearly. The page's script is `assets/viewer.js`, written for this
//! project and kept small; there are no third-party libraries.

use std::path::Path;

use base64::Engine;
use serde_json::json;

use crate::VizError;
use crate::colors::colors_for_phase;
use crate::folder::ShowFolder;
use crate::frames::{FrameStream, Source, even_times};
use crate::separation::{SeparationPoint, curve, lowest};

const TEMPLATE: &str = include_str!("../assets/viewer.html");
const SCRIPT: &str = include_str!("../assets/viewer.js");

/// What the page holds.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewerOptions {
    /// Plan or flight.
    pub source: Source,
    /// Points on the separation curve.
    pub curve_samples: usize,
    /// For a flight: at most this many drone-frames are embedded (the key-frame rate drops to
    /// fit; 4 million is about 32 MB of page).
    pub max_drone_frames: usize,
}

impl Default for ViewerOptions {
    fn default() -> Self {
        ViewerOptions {
            source: Source::Plan,
            curve_samples: 1200,
            max_drone_frames: 4_000_000,
        }
    }
}

/// What was written.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewerReport {
    /// Size of the page (bytes).
    pub bytes: usize,
    /// The lowest point of the separation curve.
    pub lowest: Option<SeparationPoint>,
    /// Key frames embedded (flight only).
    pub key_frames: usize,
}

fn b64(bytes: &[u8]) -> String {
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

fn f32s(v: impl IntoIterator<Item = f64>) -> Vec<u8> {
    v.into_iter()
        .flat_map(|x| (x as f32).to_le_bytes())
        .collect()
}

/// The light tracks for the page: per drone the offset of its keys (`u32`, one more than
/// drones), and per key its time (`f64`), colour (three bytes) and whether it fades (a byte).
fn light_tracks(l: &aeroswarm_mission::lights::Lights) -> serde_json::Value {
    let mut offsets = vec![0u32];
    let (mut t, mut rgb, mut fade) = (Vec::new(), Vec::new(), Vec::new());
    for keys in &l.drones {
        for k in keys {
            t.extend(k.t.to_le_bytes());
            rgb.extend(k.rgb);
            fade.push(u8::from(k.fade));
        }
        offsets.push(offsets.last().copied().unwrap_or(0) + keys.len() as u32);
    }
    let offsets: Vec<u8> = offsets.iter().flat_map(|o| o.to_le_bytes()).collect();
    json!({ "offsets": b64(&offsets), "t": b64(&t), "rgb": b64(&rgb), "fade": b64(&fade) })
}

/// A mixed fleet's types for the page: names, dot sizes ([`crate::colors::type_sizes`], within
/// 1–6), colours (by type, from the formation palette) and each drone's type.
fn vehicles(folder: &ShowFolder) -> Option<serde_json::Value> {
    let v = folder
        .limits
        .vehicles
        .as_ref()
        .filter(|v| v.of_drone.len() == folder.drones())?;
    let sizes = crate::colors::type_sizes(v, 6.0);
    Some(json!({
        "names": v.types.iter().map(|t| t.name.as_str()).collect::<Vec<_>>(),
        "sizes": sizes,
        "separations": v
            .types
            .iter()
            .map(|t| [t.separation.horizontal_m, t.separation.vertical_m])
            .collect::<Vec<_>>(),
        "colors": (0..v.types.len()).map(crate::colors::type_color).collect::<Vec<_>>(),
        "of_drone": b64(&v.of_drone.iter().flat_map(|t| t.to_le_bytes()).collect::<Vec<u8>>()),
    }))
}

/// The page's data block.
pub fn viewer_data(
    folder: &ShowFolder,
    opts: &ViewerOptions,
) -> Result<(serde_json::Value, ViewerReport), VizError> {
    let n = folder.drones();
    let (lo, hi) = folder.bounds();
    let mut colors = Vec::with_capacity(folder.phases.len() * n * 3);
    for k in 0..folder.phases.len() {
        colors.extend(colors_for_phase(folder, Some(k)).into_iter().flatten());
    }
    let curve = curve(folder, opts.source, opts.curve_samples)?;
    let low = lowest(&curve);
    let mut key_frames = 0;
    let motion = match opts.source {
        Source::Plan => {
            let mut offsets = Vec::with_capacity(n + 1);
            let mut segs = Vec::new();
            // Turning segments (moving holds): their index and their arc `d, u, w, Θ`.
            let (mut turn_index, mut arcs) = (Vec::<u8>::new(), Vec::new());
            offsets.push(0u32);
            for d in &folder.plan.segments {
                for q in d {
                    if let Some(a) = q.arc() {
                        turn_index.extend(((segs.len() / 8) as u32).to_le_bytes());
                        arcs.extend(a.d.iter().chain(&a.u).chain(&a.w).copied());
                        arcs.push(a.angle);
                    }
                    segs.extend([
                        q.t0,
                        q.duration_s,
                        q.p0.x,
                        q.p0.y,
                        q.p0.z,
                        q.p1.x,
                        q.p1.y,
                        q.p1.z,
                    ]);
                }
                offsets.push((segs.len() / 8) as u32);
            }
            json!({
                "kind": "plan",
                "offsets": b64(&offsets.iter().flat_map(|o| o.to_le_bytes()).collect::<Vec<u8>>()),
                "segments": b64(&f32s(segs)),
                "turns": b64(&turn_index),
                "arcs": b64(&f32s(arcs)),
            })
        }
        Source::Flown => {
            let duration = folder.end_s(Source::Flown);
            let budget = (opts.max_drone_frames / n.max(1)).max(2);
            let count = budget.min((duration * 10.0).ceil() as usize + 1);
            let times = even_times(0.0, duration, count);
            let mut stream = FrameStream::new(folder, Source::Flown, times)?;
            // Quantise over the show's box, widened by 10 m for flights that stray.
            let (qlo, qhi) = (lo.add_scalar(-10.0), hi.add_scalar(10.0));
            let scale = (qhi - qlo) / 65535.0;
            let mut ts = Vec::new();
            let mut pos: Vec<u8> = Vec::new();
            while let Some(f) = stream.next_frame()? {
                if ts.last() == Some(&f.t) {
                    continue;
                }
                ts.push(f.t);
                for p in &f.positions {
                    for a in 0..3 {
                        let q = ((p[a] - qlo[a]) / scale[a]).round().clamp(0.0, 65535.0) as u16;
                        pos.extend(q.to_le_bytes());
                    }
                }
            }
            key_frames = ts.len();
            json!({
                "kind": "flown",
                "times": ts,
                "origin": [qlo.x, qlo.y, qlo.z],
                "scale": [scale.x, scale.y, scale.z],
                "positions": b64(&pos),
            })
        }
    };
    let phases: Vec<_> = folder
        .phases
        .iter()
        .map(|p| {
            json!({
                "name": p.name, "start": p.start_s, "transition": p.transition_s, "hold": p.hold_s,
            })
        })
        .collect();
    // Headings, as the plan's blends: per drone the offset of its pieces, per piece
    // `t0, duration, y0, y1` (rad, ENU).
    let yaw = (!folder.plan.yaw.is_empty()).then(|| {
        let mut offsets = vec![0u32];
        let mut pieces = Vec::new();
        for track in &folder.plan.yaw {
            for s in track {
                pieces.extend([s.t0, s.duration_s, s.y0, s.y1]);
            }
            offsets.push((pieces.len() / 4) as u32);
        }
        json!({
            "offsets": b64(&offsets.iter().flat_map(|o| o.to_le_bytes()).collect::<Vec<u8>>()),
            "pieces": b64(&f32s(pieces)),
        })
    });
    // No-fly volumes as wire-frame lines, clipped to the show's box widened by half its size.
    let volumes = folder.limits.no_fly.as_ref().map(|nf| {
        let pad = ((hi - lo).max() * 0.5).max(10.0);
        let bounds = aeroswarm_types::Aabb {
            min: lo.add_scalar(-pad),
            max: hi.add_scalar(pad),
        };
        let edges = crate::volumes::clipped_edges(&nf.volumes, &bounds);
        b64(&f32s(edges.iter().flatten().flat_map(|p| [p.x, p.y, p.z])))
    });
    let vehicles = vehicles(folder);
    let data = json!({
        "name": folder.name,
        "drones": n,
        "duration": folder.end_s(opts.source),
        "bounds": [[lo.x, lo.y, lo.z], [hi.x, hi.y, hi.z]],
        "separation": folder.limits.separation,
        "ground_z_m": folder.limits.ground_z_m,
        "phases": phases,
        "colors": b64(&colors),
        "lights": folder.lights.as_ref().map(light_tracks),
        "yaw": yaw,
        "volumes": volumes,
        "vehicles": vehicles,
        "motion": motion,
        "curve": {
            "t": curve.iter().map(|c| c.t).collect::<Vec<_>>(),
            "d": curve.iter().map(|c| c.distance_m).collect::<Vec<_>>(),
            "c": curve.iter().map(|c| c.clearance).collect::<Vec<_>>(),
            "a": curve.iter().map(|c| c.pair.0).collect::<Vec<_>>(),
            "b": curve.iter().map(|c| c.pair.1).collect::<Vec<_>>(),
        },
    });
    Ok((
        data,
        ViewerReport {
            bytes: 0,
            lowest: low,
            key_frames,
        },
    ))
}

/// The page for `folder`.
pub fn viewer_html(
    folder: &ShowFolder,
    opts: &ViewerOptions,
) -> Result<(String, ViewerReport), VizError> {
    let (data, mut report) = viewer_data(folder, opts)?;
    // `</` cannot appear inside the JSON block: base64 has no `<`, and names are escaped.
    let data = serde_json::to_string(&data)
        .map_err(|e| VizError::Option(e.to_string()))?
        .replace("</", "<\\/");
    let title = if folder.name.is_empty() {
        "aeroswarm viewer".to_string()
    } else {
        format!("{} · aeroswarm viewer", html_escape(&folder.name))
    };
    let page = fill(
        TEMPLATE,
        &[
            ("{{TITLE}}", &title),
            ("{{DATA}}", &data),
            ("{{SCRIPT}}", SCRIPT),
        ],
    );
    report.bytes = page.len();
    Ok((page, report))
}

/// Writes `viewer.html` to `path` (atomically).
pub fn write_viewer(
    folder: &ShowFolder,
    opts: &ViewerOptions,
    path: &Path,
) -> Result<ViewerReport, VizError> {
    let (page, report) = viewer_html(folder, opts)?;
    aeroswarm_show::io::write_atomic(path, |w| w.write_all(page.as_bytes()))
        .map_err(|e| VizError::io(path, e))?;
    Ok(report)
}

/// Replaces each placeholder in one pass over the template, so text put in (a show's name, the
/// data) is never itself searched for placeholders.
fn fill(template: &str, values: &[(&str, &str)]) -> String {
    let mut out =
        String::with_capacity(template.len() + values.iter().map(|v| v.1.len()).sum::<usize>());
    let mut rest = template;
    while let Some((at, key, value)) = values
        .iter()
        .filter_map(|(k, v)| rest.find(k).map(|i| (i, *k, *v)))
        .min_by_key(|x| x.0)
    {
        out.push_str(&rest[..at]);
        out.push_str(value);
        rest = &rest[at + key.len()..];
    }
    out.push_str(rest);
    out
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn placeholders_are_filled_once_and_never_inside_values() {
        let t = "<t>{{A}}</t><d>{{B}}</d>{{A}}";
        assert_eq!(
            fill(t, &[("{{A}}", "x{{B}}"), ("{{B}}", "y")]),
            "<t>x{{B}}</t><d>y</d>x{{B}}"
        );
    }
}
