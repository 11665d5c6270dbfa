//! Farthest-point sampling: pick `n` of many candidate positions so that the smallest distance
//! between picks is as large as greedy choice can make it (within a factor of two of the best
//! possible). This is the blue-noise method behind text, logos, surfaces and fills.
//!
//! The textbook loop costs `O(n·m)` for `m` candidates. Here each pick only revisits candidates
//! within the current pick radius (found with the spatial grid), and the next pick comes from a
//! max-heap with lazy deletion, so the cost is near `O(m log m)`: 5,000 drones from 80,000
//! candidates take milliseconds, not seconds. Written by hand because it is the product's own core.

use aeroswarm_types::{Aabb, Vec3, spatial::Grid};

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

    let mut picked = Vec::with_capacity(n);
    // The first pick updates everyone.
    picked.push(first);
    let mind: Vec<f64> = candidates
        .iter()
        .map(|p| (p - candidates[first]).norm())
        .collect();
    // The first pick's own key is 0: it only comes up once nothing but duplicates is left.
    let mut heap = MaxHeap::new(mind);
    while picked.len() < n {
        let Some((j, d)) = heap.pop() else {
            break;
        };
        if d == 0.0 {
            break; // only duplicates of picks are left
        }
        picked.push(j);
        let pj = candidates[j];
        // Only candidates closer to the new pick than the pick radius can change.
        grid.for_each_candidate(&pj, d, |k| {
            let dk = (candidates[k] - pj).norm();
            heap.lower(k, dk);
        });
    }
    picked
}

/// A 4-ary max-heap over candidates keyed by their distance to the nearest pick, highest
/// first (ties: lowest index), whose keys only decrease: each candidate sits in it once and
/// moves down when its key drops (four children per node: half the levels of a binary heap,
/// and the children side by side in memory). A heap of pushed copies with lazy deletion (the
/// standard library's) grows by every update and spends most of the sampling popping stale
/// copies.
struct MaxHeap {
    key: Vec<f64>,
    /// Candidates in heap order.
    heap: Vec<u32>,
    /// Each candidate's place in `heap` (`u32::MAX` once popped).
    at: Vec<u32>,
}

impl MaxHeap {
    fn new(key: Vec<f64>) -> MaxHeap {
        let m = key.len();
        let mut h = MaxHeap {
            key,
            heap: (0..m as u32).collect(),
            at: (0..m as u32).collect(),
        };
        for i in (0..m.div_ceil(4)).rev() {
            h.down(i);
        }
        h
    }

    /// Whether candidate `a` goes before `b`.
    fn before(&self, a: u32, b: u32) -> bool {
        let (ka, kb) = (self.key[a as usize], self.key[b as usize]);
        ka > kb || (ka == kb && a < b)
    }

    fn swap(&mut self, i: usize, j: usize) {
        self.heap.swap(i, j);
        self.at[self.heap[i] as usize] = i as u32;
        self.at[self.heap[j] as usize] = j as u32;
    }

    fn down(&mut self, mut i: usize) {
        let n = self.heap.len();
        loop {
            let first = 4 * i + 1;
            let mut best = i;
            for c in first..(first + 4).min(n) {
                if self.before(self.heap[c], self.heap[best]) {
                    best = c;
                }
            }
            if best == i {
                return;
            }
            self.swap(i, best);
            i = best;
        }
    }

    /// The top candidate and its key, removed.
    fn pop(&mut self) -> Option<(usize, f64)> {
        let top = *self.heap.first()?;
        let last = self.heap.len() - 1;
        self.swap(0, last);
        self.heap.pop();
        self.at[top as usize] = u32::MAX;
        self.down(0);
        Some((top as usize, self.key[top as usize]))
    }

    /// Lowers candidate `k`'s key to `v` when `v` is lower (nothing for a popped one).
    fn lower(&mut self, k: usize, v: f64) {
        if self.at[k] == u32::MAX || v >= self.key[k] {
            return;
        }
        self.key[k] = v;
        self.down(self.at[k] as usize);
    }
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
