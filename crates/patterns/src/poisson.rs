//! Greedy Poisson-disk placement along an ordered walk of candidates, with the radius found by
//! bisection so that exactly `n` points come out.
//!
//! For a fixed radius `r`, candidates are taken in walk order (along each stroke, or row by row
//! over an area) and kept when no kept point is within `r`. Along a curve this places points
//! exactly `r` apart, so the spacing is the ideal `L / n` up to the ends of strokes; farthest-
//! point sampling, by contrast, halves intervals and leaves gaps of two sizes, one twice the other.
//! The largest `r` that still keeps at least `n` points is found by bisection, and any surplus
//! is dropped evenly along the walk (dropping points never brings two closer).

use aeroswarm_types::{Aabb, Vec3};
use rustc_hash::FxHashMap;

/// Kept points by cell of side `r`: a dense table of list heads over the candidates' box when
/// it has at most a few cells per candidate (no hashing in the hot loop; the walk spends
/// nearly all its time asking for the 27 cells around a candidate), else a hash map.
enum Cells {
    Dense {
        lo: [i64; 3],
        dims: [i64; 3],
        head: Vec<u32>,
    },
    Hash(FxHashMap<[i64; 3], u32>),
}

const NONE: u32 = u32::MAX;

impl Cells {
    fn new(b: &Aabb, r: f64, m: usize) -> Cells {
        let key = |v: f64| aeroswarm_types::spatial::cell_coordinate(v, r);
        let lo = [key(b.min.x), key(b.min.y), key(b.min.z)];
        // Saturating: a drawing whose extent dwarfs the radius (an SVG spanning 1e20 units
        // with details of 1) has keys at the ends of i64 (the fuzzer found the overflow).
        let dims = [
            key(b.max.x).saturating_sub(lo[0]).saturating_add(1),
            key(b.max.y).saturating_sub(lo[1]).saturating_add(1),
            key(b.max.z).saturating_sub(lo[2]).saturating_add(1),
        ];
        let total = dims.iter().map(|&d| d.max(1) as u128).product::<u128>();
        if total <= 4 * m as u128 + 4096 {
            Cells::Dense {
                lo,
                dims,
                head: vec![NONE; total as usize],
            }
        } else {
            Cells::Hash(FxHashMap::default())
        }
    }

    fn slot(lo: &[i64; 3], dims: &[i64; 3], k: [i64; 3]) -> Option<usize> {
        let (x, y, z) = (
            k[0].saturating_sub(lo[0]),
            k[1].saturating_sub(lo[1]),
            k[2].saturating_sub(lo[2]),
        );
        if x < 0 || y < 0 || z < 0 || x >= dims[0] || y >= dims[1] || z >= dims[2] {
            return None;
        }
        Some(((x * dims[1] + y) * dims[2] + z) as usize)
    }

    /// The first kept point of cell `k` (then follow `next`).
    fn first(&self, k: [i64; 3]) -> u32 {
        match self {
            Cells::Dense { lo, dims, head } => Self::slot(lo, dims, k).map_or(NONE, |i| head[i]),
            Cells::Hash(h) => h.get(&k).copied().unwrap_or(NONE),
        }
    }

    /// Makes `i` the first kept point of cell `k`, returning the previous first.
    fn push(&mut self, k: [i64; 3], i: u32) -> u32 {
        match self {
            Cells::Dense { lo, dims, head } => {
                let s = Self::slot(lo, dims, k).expect("candidates lie in their box");
                std::mem::replace(&mut head[s], i)
            }
            Cells::Hash(h) => h.insert(k, i).unwrap_or(NONE),
        }
    }
}

fn place(candidates: &[Vec3], b: &Aabb, r: f64, stop_after: usize) -> Vec<usize> {
    let mut cells = Cells::new(b, r, candidates.len());
    let key = |p: &Vec3| {
        [
            aeroswarm_types::spatial::cell_coordinate(p.x, r),
            aeroswarm_types::spatial::cell_coordinate(p.y, r),
            aeroswarm_types::spatial::cell_coordinate(p.z, r),
        ]
    };
    let r2 = r * r;
    // `next[i]`: the kept point after candidate `i` in its cell's list.
    let mut next = vec![NONE; candidates.len()];
    let mut kept = Vec::new();
    'next: for (i, p) in candidates.iter().enumerate() {
        let k = key(p);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let mut j = cells.first([k[0] + dx, k[1] + dy, k[2] + dz]);
                    while j != NONE {
                        if (candidates[j as usize] - p).norm_squared() < r2 {
                            continue 'next;
                        }
                        j = next[j as usize];
                    }
                }
            }
        }
        next[i] = cells.push(k, i as u32);
        kept.push(i);
        if kept.len() > stop_after {
            break;
        }
    }
    kept
}

/// Indices of exactly `n` candidates (fewer only if there are fewer candidates), spaced as widely
/// as the greedy walk allows. Deterministic.
pub fn walk_sample(candidates: &[Vec3], n: usize) -> Vec<usize> {
    let m = candidates.len();
    if n >= m {
        return (0..m).collect();
    }
    if n == 0 {
        return Vec::new();
    }
    let Some(b) = Aabb::from_points(candidates) else {
        return Vec::new();
    };
    let diag = b.diagonal();
    if diag == 0.0 {
        return (0..n).collect();
    }
    // count(r) ≥ n at lo, < n at hi. Counting stops early once it passes a generous surplus,
    // since only "enough or not" matters during the search. The count falls roughly as a power
    // of r (r⁻¹ on curves, r⁻² on areas), so the next radius is interpolated in log–log space
    // between the bracket's ends (a dozen trials instead of thirty bisections); every other
    // step bisects, which keeps the bracket shrinking when interpolation stalls.
    let surplus = n + n / 4 + 8;
    let (mut lo, mut hi) = (0.0, diag * 1.000_001);
    let (mut c_lo, mut c_hi) = (m as f64, 0.0);
    let mut best: Vec<usize> = (0..m).collect();
    for step in 0..80 {
        if hi - lo <= hi * 1e-5 {
            break;
        }
        let mid = if step % 2 == 0 && lo > 0.0 && c_hi >= 1.0 && c_lo > c_hi {
            let t = (c_lo.ln() - (n as f64).ln()) / (c_lo.ln() - c_hi.ln());
            let r = (lo.ln() + t * (hi.ln() - lo.ln())).exp();
            r.clamp(lo + 0.02 * (hi - lo), hi - 0.02 * (hi - lo))
        } else if lo == 0.0 {
            // No radius known to give enough yet: shrink geometrically.
            hi / 2.0
        } else {
            0.5 * (lo + hi)
        };
        let kept = place(candidates, &b, mid, surplus);
        if kept.len() >= n {
            lo = mid;
            c_lo = kept.len() as f64;
            best = kept;
        } else {
            hi = mid;
            c_hi = kept.len() as f64;
        }
    }
    if best.len() > surplus {
        // The set at `lo` was cut short; recompute it in full.
        best = place(candidates, &b, lo, usize::MAX);
    }
    let extra = best.len() - n;
    if extra > 0 {
        // Drop `extra` points spread evenly along the walk.
        let drop: std::collections::BTreeSet<usize> = (0..extra)
            .map(|k| ((2 * k + 1) * best.len()) / (2 * extra))
            .collect();
        let mut out: Vec<usize> = best
            .iter()
            .enumerate()
            .filter(|(i, _)| !drop.contains(i))
            .map(|(_, &c)| c)
            .collect();
        // Rounding can collide two drop positions; trim from the end if so.
        out.truncate(n);
        return out;
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use aeroswarm_types::spatial::min_spacing;

    #[test]
    fn a_line_gets_the_ideal_spacing() {
        let c: Vec<Vec3> = (0..=10_000)
            .map(|i| Vec3::new(i as f64 * 0.01, 0.0, 0.0))
            .collect();
        for n in [2usize, 3, 7, 10, 33, 100] {
            let k = walk_sample(&c, n);
            assert_eq!(k.len(), n);
            let pts: Vec<Vec3> = k.iter().map(|&i| c[i]).collect();
            let ideal = 100.0 / (n - 1) as f64;
            assert!(
                min_spacing(&pts) > 0.97 * ideal,
                "n={n}: {} vs {ideal}",
                min_spacing(&pts)
            );
        }
    }
}
