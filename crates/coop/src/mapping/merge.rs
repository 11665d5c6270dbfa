//! Merging robots' maps into one, with known transforms ([`merge_known`]) or transforms
//! estimated from the maps themselves ([`register`]).

use rayon::prelude::*;

use super::grid::{Grid, Pose2, logit};

/// Fuses `maps` into `frame`'s geometry. Each map comes with the transform from its own world
/// frame into the common one (a robot's map is drawn in its own start frame). Per output cell:
/// the sum of the log-odds of every map that knows the cell; unknown where none does.
pub fn merge_known(maps: &[(&Grid, Pose2)], frame: &Grid) -> Grid {
    // One rigid transform per map from the output grid's local metres to the map's local
    // metres (`map.origin⁻¹ ∘ t⁻¹ ∘ frame.origin`), so a cell costs four multiplies, not three
    // rounds of sines and cosines.
    let local: Vec<(&Grid, [f64; 6])> = maps
        .iter()
        .map(|(g, t)| {
            let p = g
                .origin
                .inverse()
                .compose(&t.inverse().compose(&frame.origin));
            let (s, c) = p.theta.sin_cos();
            (*g, [c, -s, s, c, p.x, p.y])
        })
        .collect();
    // Log-odds of every occupancy percentage, looked up rather than taken per cell.
    let table: Vec<f32> = (0..=100i8).map(|v| logit(v).unwrap_or(0.0)).collect();
    let r = frame.resolution;
    let mut out = frame.clone();
    out.data = (0..frame.width * frame.height)
        .into_par_iter()
        .map(|k| {
            let (fx, fy) = (
                ((k % frame.width) as f64 + 0.5) * r,
                ((k / frame.width) as f64 + 0.5) * r,
            );
            let mut sum = 0.0f32;
            let mut known = false;
            for (g, m) in &local {
                let lx = m[0] * fx + m[1] * fy + m[4];
                let ly = m[2] * fx + m[3] * fy + m[5];
                let (i, j) = ((lx / g.resolution).floor(), (ly / g.resolution).floor());
                if i < 0.0 || j < 0.0 || i >= g.width as f64 || j >= g.height as f64 {
                    continue;
                }
                let v = g.data[j as usize * g.width + i as usize];
                if v >= 0 {
                    sum += table[v.min(100) as usize];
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
/// a correlation search over rotation and translation that scores `b`'s walls landing on `a`'s
/// walls against walls in free space, coarse to fine (every 2° at 4-cell steps, then 0.2° and
/// half-cell steps around the six best distinct candidates).
/// Returns the transform, a confidence and how close the best clearly different answer came.
pub fn register(a: &Grid, b: &Grid, max_shift_m: f64) -> Registration {
    // `a`'s occupied cells dilated by `r` cells, as a lookup: the coarse pass steps 4 cells at
    // a time and needs a 2-cell tolerance to see a match at all; the fine pass uses 1.
    let dilate = |r: i64| {
        let mut near = vec![false; a.width * a.height];
        for j in 0..a.height {
            for i in 0..a.width {
                if a.data[j * a.width + i] >= 65 {
                    for dj in -r..=r {
                        for di in -r..=r {
                            let (ii, jj) = (i as i64 + di, j as i64 + dj);
                            if ii >= 0
                                && jj >= 0
                                && (ii as usize) < a.width
                                && (jj as usize) < a.height
                            {
                                near[jj as usize * a.width + ii as usize] = true;
                            }
                        }
                    }
                }
            }
        }
        near
    };
    let coarse_near = dilate(2);
    let fine_near = dilate(1);
    // Score: b's walls on (or next to) a's walls count for, b's walls in a's known free space
    // against, and b's free space on a's walls against — without the penalties a symmetric
    // room matches itself turned half way round, and a corridor matches itself slid along.
    let hits = |near: &[bool], pts: &[(f64, f64, bool)], t: Pose2| -> i64 {
        pts.iter()
            .map(|&(x, y, wall)| {
                let (wx, wy) = t.apply(x, y);
                let Some((i, j)) = a.cell_of(wx, wy) else {
                    return 0;
                };
                let k = j * a.width + i;
                match (wall, near[k], a.data[k]) {
                    (true, true, _) => 1,
                    (true, false, v) if (0..35).contains(&v) => -1,
                    (false, _, v) if v >= 65 => -1,
                    _ => 0,
                }
            })
            .sum()
    };
    let res = a.resolution;
    // The best translation for each rotation in a window, scanned in parallel over rotations.
    let search = |near: &[bool],
                  pts: &[(f64, f64, bool)],
                  thetas: &[f64],
                  centre: (f64, f64),
                  half: f64,
                  step: f64|
     -> Vec<(i64, Pose2)> {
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
                        let h = hits(near, pts, t);
                        if h > best.0 {
                            best = (h, t);
                        }
                    }
                }
                best
            })
            .collect()
    };
    let sample = |stride: usize, free_stride: usize| -> Vec<(f64, f64, bool)> {
        let mut v: Vec<(f64, f64, bool)> = occupied(b, stride)
            .into_iter()
            .map(|(x, y)| (x, y, true))
            .collect();
        for j in (0..b.height).step_by(free_stride) {
            for i in (0..b.width).step_by(free_stride) {
                if (0..35).contains(&b.data[j * b.width + i]) {
                    let (x, y) = b.centre(i, j);
                    v.push((x, y, false));
                }
            }
        }
        v
    };
    // Coarse: every 2°, 4-cell steps. Its grid can straddle the true peak while a symmetric
    // impostor lands squarely, so the best few distinct candidates all go to the fine pass.
    let coarse_pts = sample(4, 16);
    let deg = std::f64::consts::PI / 180.0;
    let thetas: Vec<f64> = (0..180).map(|k| 2.0 * k as f64 * deg).collect();
    let mut coarse = search(
        &coarse_near,
        &coarse_pts,
        &thetas,
        (0.0, 0.0),
        max_shift_m,
        4.0 * res,
    );
    coarse.sort_by_key(|p| std::cmp::Reverse(p.0));
    let mut picks: Vec<Pose2> = Vec::new();
    for (_, c) in coarse {
        let distinct = picks.iter().all(|p| {
            let dth = (p.theta - c.theta).sin().abs().asin();
            dth > 5.0 * deg || ((p.x - c.x).powi(2) + (p.y - c.y).powi(2)).sqrt() > 1.0
        });
        if distinct {
            picks.push(c);
        }
        if picks.len() == 6 {
            break;
        }
    }
    let fine_pts = sample(1, 4);
    let walls = fine_pts.iter().filter(|p| p.2).count();
    let mut refined: Vec<(i64, Pose2)> = picks
        .iter()
        .map(|c| {
            let thetas: Vec<f64> = (-12..=12).map(|k| c.theta + k as f64 * 0.2 * deg).collect();
            search(
                &fine_near,
                &fine_pts,
                &thetas,
                (c.x, c.y),
                6.0 * res,
                res / 2.0,
            )
            .into_iter()
            .max_by_key(|x| x.0)
            .unwrap_or((i64::MIN, *c))
        })
        .collect();
    refined.sort_by_key(|p| std::cmp::Reverse(p.0));
    let Some(&(h, f)) = refined.first() else {
        return Registration {
            transform: Pose2::default(),
            confidence: 0.0,
            runner_up: 0.0,
        };
    };
    // The best answer far from this one (a mirror image in a symmetric room, say).
    let other = refined
        .iter()
        .find(|(_, p)| {
            crate::localization::model::wrap(p.theta - f.theta).abs() > 5.0 * deg
                || ((p.x - f.x).powi(2) + (p.y - f.y).powi(2)).sqrt() > 1.0
        })
        .map_or(0, |x| x.0);
    let confidence = if walls == 0 {
        0.0
    } else {
        (h.max(0) as f64 / walls as f64).min(1.0)
    };
    Registration {
        transform: f,
        confidence,
        runner_up: if h > 0 {
            other.max(0) as f64 / h as f64
        } else {
            1.0
        },
    }
}

/// The answer of [`register`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Registration {
    /// The transform taking `b`'s frame into `a`'s.
    pub transform: Pose2,
    /// Share of `b`'s walls that agree at the answer, less the disagreements (0–1).
    pub confidence: f64,
    /// The score of the best clearly different answer over this one's (0–1): near 1 means
    /// the maps fit two ways (a symmetric world) and the answer should not be trusted.
    pub runner_up: f64,
}
