//! Merging robots' maps into one, with known transforms ([`merge_known`]) or transforms
//! estimated from the maps themselves ([`register`]).

use rayon::prelude::*;

use super::grid::{Grid, Pose2, logit};

/// Fuses `maps` into `frame`'s geometry. Each map comes with the transform from its own world
/// frame into the common one (a robot's map is drawn in its own start frame). Per output cell:
/// the sum of the log-odds of every map that knows the cell; unknown where none does.
pub fn merge_known(maps: &[(&Grid, Pose2)], frame: &Grid) -> Grid {
    let inv: Vec<Pose2> = maps.iter().map(|(_, t)| t.inverse()).collect();
    let mut out = frame.clone();
    out.data = (0..frame.width * frame.height)
        .into_par_iter()
        .map(|k| {
            let (x, y) = frame.centre(k % frame.width, k / frame.width);
            let mut sum = 0.0f32;
            let mut known = false;
            for ((g, _), t) in maps.iter().zip(&inv) {
                let (lx, ly) = t.apply(x, y);
                if let Some(l) = logit(g.at(lx, ly)) {
                    sum += l;
                    known = true;
                }
            }
            if known {
                (100.0 / (1.0 + (-sum).exp())).round() as i8
            } else {
                -1
            }
        })
        .collect();
    out
}

/// Occupied cell centres of a grid (world coordinates of its frame).
fn occupied(g: &Grid, stride: usize) -> Vec<(f64, f64)> {
    let mut pts = Vec::new();
    for j in (0..g.height).step_by(stride) {
        for i in (0..g.width).step_by(stride) {
            if g.data[j * g.width + i] >= 65 {
                pts.push(g.centre(i, j));
            }
        }
    }
    pts
}

/// Estimates the transform that takes map `b`'s frame into map `a`'s, from the maps alone:
/// a correlation search over rotation (1° steps) and translation (one cell steps) that scores
/// how many of `b`'s occupied cells land on or next to an occupied cell of `a`, coarse to fine
/// (a 4× coarser pass over every rotation, then a full-resolution pass around the best).
/// Returns the transform and a confidence in `[0, 1]`: the share of `b`'s occupied cells that
/// agree at the answer, less those that fall in `a`'s free space.
pub fn register(a: &Grid, b: &Grid, max_shift_m: f64) -> (Pose2, f64) {
    // `a`'s occupied cells, dilated by one cell, as a lookup.
    let mut near = vec![false; a.width * a.height];
    for j in 0..a.height {
        for i in 0..a.width {
            if a.data[j * a.width + i] >= 65 {
                for dj in -1i64..=1 {
                    for di in -1i64..=1 {
                        let (ii, jj) = (i as i64 + di, j as i64 + dj);
                        if ii >= 0 && jj >= 0 && (ii as usize) < a.width && (jj as usize) < a.height
                        {
                            near[jj as usize * a.width + ii as usize] = true;
                        }
                    }
                }
            }
        }
    }
    // Score: b's walls on (or next to) a's walls count for, b's walls in a's known free space
    // against — without the penalty a symmetric room matches itself turned half way round.
    let hits = |pts: &[(f64, f64)], t: Pose2| -> i64 {
        pts.iter()
            .map(|&(x, y)| {
                let (wx, wy) = t.apply(x, y);
                match a.cell_of(wx, wy) {
                    Some((i, j)) if near[j * a.width + i] => 1,
                    Some((i, j)) if (0..35).contains(&a.data[j * a.width + i]) => -1,
                    _ => 0,
                }
            })
            .sum()
    };
    let res = a.resolution;
    let search =
        |pts: &[(f64, f64)], thetas: Vec<f64>, centre: (f64, f64), half: f64, step: f64| {
            let n = (half / step).ceil() as i64;
            thetas
                .par_iter()
                .map(|&th| {
                    let mut best = (i64::MIN, Pose2::default());
                    for iy in -n..=n {
                        for ix in -n..=n {
                            let t = Pose2 {
                                x: centre.0 + ix as f64 * step,
                                y: centre.1 + iy as f64 * step,
                                theta: th,
                            };
                            let h = hits(pts, t);
                            if h > best.0 {
                                best = (h, t);
                            }
                        }
                    }
                    best
                })
                .reduce(
                    || (i64::MIN, Pose2::default()),
                    |p, q| if q.0 > p.0 { q } else { p },
                )
        };
    let coarse_pts = occupied(b, 4);
    let deg = std::f64::consts::PI / 180.0;
    let thetas: Vec<f64> = (0..360).map(|k| k as f64 * deg).collect();
    let (_, c) = search(&coarse_pts, thetas, (0.0, 0.0), max_shift_m, 4.0 * res);
    let fine_pts = occupied(b, 1);
    let thetas: Vec<f64> = (-20..=20).map(|k| c.theta + k as f64 * 0.1 * deg).collect();
    let (h, f) = search(&fine_pts, thetas, (c.x, c.y), 6.0 * res, res / 2.0);
    let conf = if fine_pts.is_empty() {
        0.0
    } else {
        (h.max(0) as f64 / fine_pts.len() as f64).min(1.0)
    };
    (f, conf)
}
