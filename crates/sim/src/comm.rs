//! The communication graph: drones within radio range of each other, found on the spatial
//! grid in `O(n)` per update (the seed rebuilds an `n × n` adjacency matrix), connectivity by
//! an iterative union–find (the seed's recursive DFS overflows the stack on large fleets), and
//! message counters.
//!
//! Two forms: [`CommGraph`] lists every drone's neighbours (the strategies that act on what
//! the mesh delivers need them); [`CommStats`] only counts links per drone and components,
//! without looking at most pairs: on cells of a little over half the range, every pair in one
//! cell is linked and whole pairs of cells are linked or not by their boxes alone, so only the
//! pairs of cells straddling the range are tested drone by drone, and connectivity is a
//! union–find over cells.

use aeroswarm_types::Vec3;
use aeroswarm_types::spatial::{CellKey, Grid};
use rayon::prelude::*;

/// Neighbour lists of the drones that are up.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CommGraph {
    /// `neighbours[i]`: drones within range of `i`, in the grid's (deterministic) order.
    pub neighbours: Vec<Vec<u32>>,
}

impl CommGraph {
    /// The graph over `positions` with `range_m`; drones with `up[i] == false` have no links.
    pub fn build(positions: &[Vec3], up: &[bool], range_m: f64) -> Self {
        let grid = Grid::build(positions, range_m.max(1e-6));
        let r2 = range_m * range_m;
        let neighbours = (0..positions.len())
            .into_par_iter()
            .map(|i| {
                if !up[i] {
                    return Vec::new();
                }
                let mut v = Vec::new();
                grid.for_each_candidate(&positions[i], range_m, |j| {
                    if j != i && up[j] && (positions[i] - positions[j]).norm_squared() <= r2 {
                        v.push(j as u32);
                    }
                });
                // The grid visits cells and their points in a fixed order, so the lists are
                // deterministic without sorting.
                v
            })
            .collect();
        CommGraph { neighbours }
    }

    /// Undirected links.
    pub fn edges(&self) -> usize {
        self.neighbours.iter().map(Vec::len).sum::<usize>() / 2
    }

    /// The counts of [`CommStats`], read off the lists (drones `up` as built).
    pub fn stats(&self, up: &[bool]) -> CommStats {
        CommStats {
            links: self.edges(),
            degree: self.neighbours.iter().map(|v| v.len() as u32).collect(),
            components: self.components(up),
        }
    }

    /// Connected components among the drones in `members` (union–find, iterative).
    pub fn components(&self, members: &[bool]) -> usize {
        let n = self.neighbours.len();
        let mut parent: Vec<u32> = (0..n as u32).collect();
        for (i, nb) in self.neighbours.iter().enumerate() {
            for &j in nb {
                let (a, b) = (find(&mut parent, i as u32), find(&mut parent, j));
                if a != b {
                    parent[a.max(b) as usize] = a.min(b);
                }
            }
        }
        (0..n)
            .filter(|&i| members[i] && find(&mut parent, i as u32) == i as u32)
            .count()
    }
}

/// Link counts and connectivity of the mesh, without the neighbour lists.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CommStats {
    /// Undirected links.
    pub links: usize,
    /// Links of each drone (0 for drones that are down).
    pub degree: Vec<u32>,
    /// Connected components among the drones that are up.
    pub components: usize,
}

/// Cell edge as a fraction of the range: over ½, so that cells three apart never link, and
/// under 1/√3, so that a cell's diagonal is shorter than the range.
const CELL_OF_RANGE: f64 = 0.51;

impl CommStats {
    /// Counts over `positions` with `range_m` (the same links as [`CommGraph::build`]).
    pub fn measure(positions: &[Vec3], up: &[bool], range_m: f64) -> Self {
        let live: Vec<u32> = (0..positions.len() as u32)
            .filter(|&i| up[i as usize])
            .collect();
        let pts: Vec<Vec3> = live.iter().map(|&i| positions[i as usize]).collect();
        let mut degree = vec![0u32; positions.len()];
        if pts.is_empty() {
            return CommStats {
                links: 0,
                degree,
                components: 0,
            };
        }
        let cell = (range_m * CELL_OF_RANGE).max(1e-6);
        let grid = Grid::build(&pts, cell);
        let cells: Vec<(CellKey, &[u32])> = grid.occupied().collect();
        let order = grid.order();
        // Coordinates in the grid's cell order, one array per axis, so that testing a point
        // against a cell's points is a contiguous loop the compiler vectorises; a cell is
        // found by the grid's own index (a dense table for compact fleets) and named by the
        // ordinal stored at its first position.
        let spans: Vec<std::ops::Range<usize>> = cells.iter().map(|(k, _)| grid.span(*k)).collect();
        let mut cell_at = vec![u32::MAX; order.len()];
        for (c, span) in spans.iter().enumerate() {
            cell_at[span.start] = c as u32;
        }
        let xs: Vec<f64> = order.iter().map(|&i| pts[i as usize].x).collect();
        let ys: Vec<f64> = order.iter().map(|&i| pts[i as usize].y).collect();
        let zs: Vec<f64> = order.iter().map(|&i| pts[i as usize].z).collect();
        let r2 = range_m * range_m;
        // Box distances with a margin against rounding at cell borders.
        let (sure, never) = (r2 * (1.0 - 1e-9), r2 * (1.0 + 1e-9));
        // Per cell: its members' degrees and the cells it links to (both directions are
        // visited, so each cell owns its members' counts and the work is parallel).
        let per_cell: Vec<(Vec<u32>, Vec<u32>)> = cells
            .par_iter()
            .enumerate()
            .map(|(me, (k, members))| {
                let mut deg = vec![members.len() as u32 - 1; members.len()];
                let mut linked = Vec::new();
                let mine = spans[me].clone();
                for dx in -2i64..=2 {
                    for dy in -2i64..=2 {
                        for dz in -2i64..=2 {
                            if (dx, dy, dz) == (0, 0, 0) {
                                continue;
                            }
                            let other = [k[0] + dx, k[1] + dy, k[2] + dz];
                            let theirs = grid.span(other);
                            if theirs.is_empty() {
                                continue;
                            }
                            let c = cell_at[theirs.start];
                            let gap = |d: i64| ((d.abs() - 1).max(0) as f64) * cell;
                            let span = |d: i64| ((d.abs() + 1) as f64) * cell;
                            let near = gap(dx).powi(2) + gap(dy).powi(2) + gap(dz).powi(2);
                            let far = span(dx).powi(2) + span(dy).powi(2) + span(dz).powi(2);
                            if near > never {
                                continue;
                            }
                            if far <= sure {
                                deg.iter_mut().for_each(|d| *d += theirs.len() as u32);
                                linked.push(c);
                                continue;
                            }
                            // Each of my points against the other cell's box first: wholly
                            // in range, wholly out, or test its points.
                            let lo = other.map(|x| x as f64 * cell);
                            let mut any = false;
                            for (a, m) in mine.clone().enumerate() {
                                let p = [xs[m], ys[m], zs[m]];
                                let (mut dmin, mut dmax) = (0.0, 0.0);
                                for ax in 0..3 {
                                    let (l, h) = (lo[ax], lo[ax] + cell);
                                    let out = (l - p[ax]).max(p[ax] - h).max(0.0);
                                    let spread = (p[ax] - l).abs().max((h - p[ax]).abs());
                                    dmin += out * out;
                                    dmax += spread * spread;
                                }
                                let n = if dmin > never {
                                    0
                                } else if dmax <= sure {
                                    theirs.len() as u32
                                } else {
                                    let (bx, by, bz) = (
                                        &xs[theirs.clone()],
                                        &ys[theirs.clone()],
                                        &zs[theirs.clone()],
                                    );
                                    let mut n = 0u32;
                                    for j in 0..bx.len() {
                                        let (ex, ey, ez) =
                                            (bx[j] - p[0], by[j] - p[1], bz[j] - p[2]);
                                        n += u32::from(ex * ex + ey * ey + ez * ez <= r2);
                                    }
                                    n
                                };
                                deg[a] += n;
                                any |= n > 0;
                            }
                            if any {
                                linked.push(c);
                            }
                        }
                    }
                }
                (deg, linked)
            })
            .collect();
        let mut parent: Vec<u32> = (0..cells.len() as u32).collect();
        let mut links = 0usize;
        for (c, ((_, members), (deg, linked))) in cells.iter().zip(&per_cell).enumerate() {
            for (&i, &d) in members.iter().zip(deg) {
                degree[live[i as usize] as usize] = d;
                links += d as usize;
            }
            for &o in linked {
                let (a, b) = (find(&mut parent, c as u32), find(&mut parent, o));
                if a != b {
                    parent[a.max(b) as usize] = a.min(b);
                }
            }
        }
        let components = (0..cells.len() as u32)
            .filter(|&c| find(&mut parent, c) == c)
            .count();
        CommStats {
            links: links / 2,
            degree,
            components,
        }
    }
}

/// The root of `x` in the union–find forest `p`, halving the path on the way.
fn find(p: &mut [u32], mut x: u32) -> u32 {
    while p[x as usize] != x {
        p[x as usize] = p[p[x as usize] as usize];
        x = p[x as usize];
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn connectivity_of_known_graphs() {
        // A chain 10 m apart with 12 m range: connected; remove the middle: two parts.
        let chain: Vec<Vec3> = (0..5)
            .map(|i| Vec3::new(i as f64 * 10.0, 0.0, 0.0))
            .collect();
        let all = vec![true; 5];
        let g = CommGraph::build(&chain, &all, 12.0);
        assert_eq!(g.edges(), 4);
        assert_eq!(g.components(&all), 1);
        let mut up = all.clone();
        up[2] = false;
        let g = CommGraph::build(&chain, &up, 12.0);
        assert_eq!(g.components(&up), 2);
        // Range shorter than the spacing: every drone alone.
        let g = CommGraph::build(&chain, &all, 9.0);
        assert_eq!((g.edges(), g.components(&all)), (0, 5));
        // A 100 000-drone line: no recursion, no stack overflow.
        let line: Vec<Vec3> = (0..100_000)
            .map(|i| Vec3::new(i as f64, 0.0, 0.0))
            .collect();
        let up = vec![true; line.len()];
        assert_eq!(CommGraph::build(&line, &up, 1.5).components(&up), 1);
        assert_eq!(CommStats::measure(&line, &up, 1.5).components, 1);
        let s = CommStats::measure(&chain, &all, 12.0);
        assert_eq!((s.links, s.components), (4, 1));
        assert_eq!(s.degree, vec![1, 2, 2, 2, 1]);
        let mut up = all.clone();
        up[2] = false;
        let s = CommStats::measure(&chain, &up, 12.0);
        assert_eq!((s.links, s.components, s.degree[2]), (2, 2, 0));
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(200))]
        /// The counting form agrees with the lists: links, each drone's degree, components.
        #[test]
        fn stats_agree_with_the_lists(
            pts in proptest::collection::vec((-40.0f64..40.0, -40.0f64..40.0, -5.0f64..5.0), 1..300),
            downs in proptest::collection::vec(proptest::bool::weighted(0.1), 300),
            range in 1.0f64..25.0,
            lattice in proptest::bool::ANY,
        ) {
            // Half the cases on a lattice whose spacing divides the range, to hit distances
            // exactly at the range and points on cell borders.
            let positions: Vec<Vec3> = pts
                .iter()
                .map(|&(x, y, z)| {
                    if lattice {
                        let s = range / 4.0;
                        Vec3::new((x / s).round() * s, (y / s).round() * s, (z / s).round() * s)
                    } else {
                        Vec3::new(x, y, z)
                    }
                })
                .collect();
            let up: Vec<bool> = (0..positions.len()).map(|i| !downs[i]).collect();
            let lists = CommGraph::build(&positions, &up, range).stats(&up);
            proptest::prop_assert_eq!(CommStats::measure(&positions, &up, range), lists);
        }
    }
}
