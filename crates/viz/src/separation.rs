//! The minimum-separation curve: at each sample time, the closest pair of flying drones and
//! their distance, exact at the sample (spatial-grid closest pair, not a sampled subset of
//! pairs). The plan's curve also carries the certificate's exact closest approach, which falls
//! between samples in general.

use aeroswarm_types::Vec3;
use aeroswarm_types::spatial::closest_pair;
use rayon::prelude::*;

use crate::VizError;
use crate::folder::ShowFolder;
use crate::frames::{FrameStream, Source};

/// One point of the curve.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SeparationPoint {
    /// Time (s).
    pub t: f64,
    /// Distance of the closest pair (m); infinite with fewer than two flying drones.
    pub distance_m: f64,
    /// The pair (smaller index first).
    pub pair: (usize, usize),
}

/// The closest pair among drones that fly: with a ground level, drones resting on it (within
/// 5 cm) are parked and exempt, as in the certificate.
pub fn closest_flying(positions: &[Vec3], ground_z_m: Option<f64>) -> Option<SeparationPoint> {
    let (pts, ids): (Vec<Vec3>, Vec<usize>) = match ground_z_m {
        None => (positions.to_vec(), (0..positions.len()).collect()),
        Some(g) => positions
            .iter()
            .enumerate()
            .filter(|(_, p)| p.z > g + 0.05)
            .map(|(i, p)| (*p, i))
            .unzip(),
    };
    let c = closest_pair(&pts)?;
    let (a, b) = (ids[c.a], ids[c.b]);
    Some(SeparationPoint {
        t: 0.0,
        distance_m: c.distance_m,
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
    let ground = folder.limits.ground_z_m;
    let mut out: Vec<SeparationPoint> = match source {
        Source::Plan => times
            .par_iter()
            .map(|&t| {
                let p = folder.planned(t);
                closest_flying(&p, ground).map(|c| SeparationPoint { t, ..c })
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
                if let Some(c) = closest_flying(&f.positions, ground) {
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
                pair: (a.min(b), a.max(b)),
            },
        );
    }
    Ok(out)
}

/// The lowest point of a curve (the first of equals).
pub fn lowest(curve: &[SeparationPoint]) -> Option<SeparationPoint> {
    curve
        .iter()
        .copied()
        .reduce(|a, b| if b.distance_m < a.distance_m { b } else { a })
}
