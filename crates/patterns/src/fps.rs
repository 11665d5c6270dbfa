//! Farthest-point sampling: pick `n` of many candidate positions so that the smallest distance
//! between picks is as large as greedy choice can make it (within a factor of two of the best
//! possible). This is the blue-noise method behind text, logos, surfaces and fills.
//!
//! The textbook loop costs `O(n·m)` for `m` candidates. Here each pick only revisits candidates
//! within the current pick radius (found with the spatial grid), and the next pick comes from a
//! max-heap with lazy deletion, so the cost is near `O(m log m)`: 5,000 drones from 80,000
//! candidates take milliseconds, not seconds. Written by hand because it is the product's own core.

use aeroswarm_types::{Aabb, Vec3, spatial::Grid};
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Indices of `n` candidates chosen by farthest-point sampling, starting from the candidate
/// farthest from the centroid (ties: lowest index). Deterministic. Returns every index when
/// `n >= candidates.len()`.
pub fn farthest_point_sample(candidates: &[Vec3], n: usize) -> Vec<usize> {
    let m = candidates.len();
    if n >= m {
        return (0..m).collect();
    }
    if n == 0 {
        return Vec::new();
    }
    let centroid = candidates.iter().fold(Vec3::zeros(), |a, p| a + p) / m as f64;
    let first = (0..m)
        .max_by(|&a, &b| {
            (candidates[a] - centroid)
                .norm_squared()
                .total_cmp(&(candidates[b] - centroid).norm_squared())
                .then(b.cmp(&a))
        })
        .unwrap_or(0);

    let bounds = Aabb::from_points(candidates).expect("non-empty");
    let s = bounds.size();
    let mut dims = [s.x, s.y, s.z];
    dims.sort_by(|a, b| b.total_cmp(a));
    // Cell near the final pick spacing, assuming the candidates span a surface, but no
    // smaller than the bounding volume per half candidate: a surface in a large box (a cube's
    // faces) otherwise gets millions of mostly empty cells, hashed instead of a dense table,
    // and each pick's radius query walks them. The grid only narrows candidates down (the
    // picks are the same whatever the cell); at 20,000 drones on a cube this took the
    // sampling from 2.7 to 1.8 s.
    let face = (dims[0] * dims[1]).max(dims[0] * dims[0] * 1e-4);
    let volume = s.x.max(1e-9) * s.y.max(1e-9) * s.z.max(1e-9);
    let cell = (face / n as f64)
        .sqrt()
        .max((2.0 * volume / m as f64).cbrt())
        .max(bounds.diagonal() * 1e-6)
        .max(1e-9);
    let grid = Grid::build(candidates, cell);

    let mut mind = vec![f64::INFINITY; m];
    let mut picked = Vec::with_capacity(n);
    let mut heap: BinaryHeap<(u64, Reverse<u32>)> = BinaryHeap::with_capacity(m * 2);

    // The first pick updates everyone.
    picked.push(first);
    for (j, p) in candidates.iter().enumerate() {
        mind[j] = (p - candidates[first]).norm();
        heap.push((mind[j].to_bits(), Reverse(j as u32)));
    }
    while picked.len() < n {
        let Some((bits, Reverse(j))) = heap.pop() else {
            break;
        };
        let j = j as usize;
        let d = f64::from_bits(bits);
        if d != mind[j] || d == 0.0 {
            continue; // stale entry, or already picked / a duplicate of a pick
        }
        picked.push(j);
        let pj = candidates[j];
        mind[j] = 0.0;
        // Only candidates closer to the new pick than the pick radius can change.
        grid.for_each_candidate(&pj, d, |k| {
            let dk = (candidates[k] - pj).norm();
            if dk < mind[k] {
                mind[k] = dk;
                heap.push((dk.to_bits(), Reverse(k as u32)));
            }
        });
    }
    picked
}

#[cfg(test)]
mod tests {
    use super::*;
    use aeroswarm_types::spatial::min_spacing;

    /// The plain O(n·m) loop, to check the accelerated one against.
    fn naive(c: &[Vec3], n: usize, first: usize) -> Vec<usize> {
        let mut mind: Vec<f64> = c.iter().map(|p| (p - c[first]).norm()).collect();
        let mut out = vec![first];
        while out.len() < n {
            let j = (0..c.len())
                .max_by(|&a, &b| mind[a].total_cmp(&mind[b]).then(b.cmp(&a)))
                .unwrap();
            out.push(j);
            for k in 0..c.len() {
                mind[k] = mind[k].min((c[k] - c[j]).norm());
            }
        }
        out
    }

    #[test]
    fn matches_the_naive_loop() {
        let c: Vec<Vec3> = (0..40)
            .flat_map(|i| {
                (0..25).map(move |j| Vec3::new(i as f64 * 0.37, (j * j) as f64 * 0.05, 0.0))
            })
            .collect();
        let fast = farthest_point_sample(&c, 60);
        let slow = naive(&c, 60, fast[0]);
        assert_eq!(fast, slow);
    }

    #[test]
    fn spreads_points_on_a_square() {
        let c: Vec<Vec3> = (0..100)
            .flat_map(|i| (0..100).map(move |j| Vec3::new(i as f64 * 0.1, j as f64 * 0.1, 0.0)))
            .collect();
        let picks = farthest_point_sample(&c, 100);
        assert_eq!(picks.len(), 100);
        let pts: Vec<Vec3> = picks.iter().map(|&i| c[i]).collect();
        // 100 points on a 9.9 m square: a perfect lattice spaces them 1.1 m.
        assert!(min_spacing(&pts) > 0.8, "{}", min_spacing(&pts));
    }
}
