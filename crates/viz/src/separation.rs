//! The minimum-separation curve: at each sample time, the pair of flying drones with the
//! smallest clearance in the show's separation, exact at the sample (spatial-grid closest pair,
//! not a sampled subset of pairs). For a downwash ellipsoid that pair is the closest one with
//! heights scaled by `horizontal / vertical` (where the ellipsoid is a sphere), so a pair one
//! above the other inside the ellipsoid is found even when a pair side by side is nearer in
//! metres; in a mixed fleet every pair is measured in its own types' separation. The plan's
//! curve also carries the certificate's exact closest approach, which falls
//! between samples in general.

use aeroswarm_plan::Envelope;
use aeroswarm_types::Vec3;
use rayon::prelude::*;

use crate::VizError;
use crate::folder::ShowFolder;
use crate::frames::{FrameStream, Source};

/// One point of the curve.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SeparationPoint {
    /// Time (s).
    pub t: f64,
    /// Centre distance of the pair (m); infinite with fewer than two flying drones.
    pub distance_m: f64,
    /// Its clearance (≥ 1 keeps the separation; `distance_m / horizontal_m` for a sphere).
    pub clearance: f64,
    /// The pair (smaller index first).
    pub pair: (usize, usize),
}

/// The pair with the smallest clearance among drones that fly: with a ground level, drones
/// resting on it (within 5 cm) are parked and exempt, as in the certificate.
/// In a mixed fleet (`limits.vehicles`) each pair is measured in its own separation.
pub fn closest_flying(positions: &[Vec3], limits: &Envelope) -> Option<SeparationPoint> {
    let (ground_z_m, sep) = (limits.ground_z_m, &limits.separation);
    let (pts, ids): (Vec<Vec3>, Vec<usize>) = match ground_z_m {
        None => (positions.to_vec(), (0..positions.len()).collect()),
        Some(g) => positions
            .iter()
            .enumerate()
            .filter(|(_, p)| p.z > g + 0.05)
            .map(|(i, p)| (*p, i))
            .unzip(),
    };
    let c = match &limits.vehicles {
        Some(v) if v.of_drone.len() == positions.len() => v.closest_pair(&pts, Some(&ids), sep)?,
        _ => sep.closest_pair(&pts)?,
    };
    let (a, b) = (ids[c.a], ids[c.b]);
    Some(SeparationPoint {
        t: 0.0,
        distance_m: c.distance_m,
        clearance: c.clearance,
        pair: (a.min(b), a.max(b)),
    })
}

/// The curve at `samples` evenly spaced times over the show (at most one per recorded frame
/// for a flight), plus, for the plan, the certificate's closest approach.
pub fn curve(
    folder: &ShowFolder,
    source: Source,
    samples: usize,
) -> Result<Vec<SeparationPoint>, VizError> {
    let duration = folder.end_s(source);
    let times = crate::frames::even_times(0.0, duration, samples.max(2));
    let limits = &folder.limits;
    let mut out: Vec<SeparationPoint> = match source {
        Source::Plan => times
            .par_iter()
            .map(|&t| {
                let p = folder.planned(t);
                closest_flying(&p, limits).map(|c| SeparationPoint { t, ..c })
            })
            .flatten()
            .collect(),
        Source::Flown => {
            let mut stream = FrameStream::new(folder, source, times)?;
            let mut out: Vec<SeparationPoint> = Vec::new();
            while let Some(f) = stream.next_frame()? {
                if out.last().is_some_and(|l| l.t == f.t) {
                    continue;
                }
                if let Some(c) = closest_flying(&f.positions, limits) {
                    out.push(SeparationPoint { t: f.t, ..c });
                }
            }
            out
        }
    };
    if source == Source::Plan
        && let Some(c) = folder.closest
    {
        let k = out.partition_point(|p| p.t < c.time_s);
        let (a, b) = c.pair;
        out.insert(
            k,
            SeparationPoint {
                t: c.time_s,
                distance_m: c.distance_m,
                clearance: c.clearance,
                pair: (a.min(b), a.max(b)),
            },
        );
    }
    Ok(out)
}

/// The lowest point of a curve, by clearance (the first of equals).
pub fn lowest(curve: &[SeparationPoint]) -> Option<SeparationPoint> {
    curve
        .iter()
        .copied()
        .reduce(|a, b| if b.clearance < a.clearance { b } else { a })
}
