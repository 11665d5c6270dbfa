//! Travel along real paths: shortest 8-connected paths through an occupancy grid (cells at 50 %
//! or more, and optionally unknown ones, are walls), as distance fields from every task,
//! computed once in parallel. A robot's cost to a task is then the length of the path it would
//! drive, not the straight line through a wall.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};

use rayon::prelude::*;

use super::{P2, Travel};
use crate::mapping::Grid;

/// Distance fields through `grid` to a fixed set of destinations.
#[derive(Debug, Clone)]
pub struct GridPaths {
    grid: Grid,
    fields: Vec<Vec<f32>>,
    index: HashMap<(u64, u64), usize>,
}

fn key(p: P2) -> (u64, u64) {
    (p.x.to_bits(), p.y.to_bits())
}

impl GridPaths {
    /// Fields to every point of `destinations` (task positions) through `grid`.
    pub fn new(grid: &Grid, destinations: &[P2], unknown_is_wall: bool) -> GridPaths {
        let blocked: Vec<bool> = grid
            .data
            .iter()
            .map(|&v| v >= 50 || (unknown_is_wall && v < 0))
            .collect();
        let fields = destinations
            .par_iter()
            .map(|&d| dijkstra(grid, &blocked, d))
            .collect();
        let index = destinations
            .iter()
            .enumerate()
            .map(|(i, &d)| (key(d), i))
            .collect();
        GridPaths {
            grid: grid.clone(),
            fields,
            index,
        }
    }
}

/// Path length (m) from every cell to `to`'s cell; infinite where no path is.
fn dijkstra(g: &Grid, blocked: &[bool], to: P2) -> Vec<f32> {
    let n = g.width * g.height;
    let mut dist = vec![f32::INFINITY; n];
    let Some((i, j)) = g.cell_of(to.x, to.y) else {
        return dist;
    };
    let r = g.resolution as f32;
    let diag = r * std::f32::consts::SQRT_2;
    let start = j * g.width + i;
    dist[start] = 0.0;
    // Non-negative floats order like their bit patterns.
    let mut heap = BinaryHeap::from([Reverse((0u32, start))]);
    while let Some(Reverse((dbits, k))) = heap.pop() {
        let d = f32::from_bits(dbits);
        if d > dist[k] {
            continue;
        }
        let (ci, cj) = ((k % g.width) as i64, (k / g.width) as i64);
        for (di, dj) in [
            (-1, 0),
            (1, 0),
            (0, -1),
            (0, 1),
            (-1, -1),
            (-1, 1),
            (1, -1),
            (1, 1),
        ] {
            let (ni, nj) = (ci + di, cj + dj);
            if ni < 0 || nj < 0 || ni >= g.width as i64 || nj >= g.height as i64 {
                continue;
            }
            let m = nj as usize * g.width + ni as usize;
            if blocked[m] {
                continue;
            }
            // No corner cutting: a diagonal step needs both side cells open.
            if di != 0 && dj != 0 {
                let a = cj as usize * g.width + ni as usize;
                let b = nj as usize * g.width + ci as usize;
                if blocked[a] || blocked[b] {
                    continue;
                }
            }
            let nd = d + if di != 0 && dj != 0 { diag } else { r };
            if nd < dist[m] {
                dist[m] = nd;
                heap.push(Reverse((nd.to_bits(), m)));
            }
        }
    }
    dist
}

impl Travel for GridPaths {
    /// The path length from `a` to `b`; `b` must be one of the destinations (else, and off the
    /// grid, the straight line).
    fn distance(&self, a: P2, b: P2) -> f64 {
        match (self.index.get(&key(b)), self.grid.cell_of(a.x, a.y)) {
            (Some(&f), Some((i, j))) => self.fields[f][j * self.grid.width + i] as f64,
            _ => (a - b).norm(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mapping::Pose2;

    #[test]
    fn paths_go_round_walls() {
        // 10 m × 10 m at 0.1 m, a wall at x = 5 m from y = 0 to 8 m.
        let mut g = Grid::unknown(100, 100, 0.1, Pose2::default());
        for (k, v) in g.data.iter_mut().enumerate() {
            let (i, j) = (k % 100, k / 100);
            *v = if i == 50 && j < 80 { 100 } else { 0 };
        }
        let to = P2::new(7.05, 1.05);
        let paths = GridPaths::new(&g, &[to], false);
        let from = P2::new(3.05, 1.05);
        let straight = (to - from).norm();
        let d = paths.distance(from, to);
        // Up to the gap above y = 8 m and back down: about 2 × 7 m + 4 m.
        assert!(d > 3.0 * straight, "{d} vs {straight}");
        assert!((d - 17.0).abs() < 1.5, "{d}");
        // Same side of the wall: nearly straight (8-connected paths are within 8 %).
        let near = P2::new(7.05, 5.05);
        assert!((paths.distance(near, to) - 4.0).abs() < 0.35);
        // Walled in: unreachable.
        let mut shut = g.clone();
        for (k, v) in shut.data.iter_mut().enumerate() {
            if k % 100 == 50 {
                *v = 100;
            }
        }
        let p = GridPaths::new(&shut, &[to], false);
        assert!(p.distance(from, to).is_infinite());
    }
}
