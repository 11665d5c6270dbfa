//! The communication graph: drones within radio range of each other, found on the spatial
//! grid in `O(n)` per update (the seed rebuilds an `n × n` adjacency matrix), connectivity by
//! an iterative union–find (the seed's recursive DFS overflows the stack on large fleets), and
//! message counters.

use aeroswarm_types::Vec3;
use aeroswarm_types::spatial::Grid;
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

    /// Connected components among the drones in `members` (union–find, iterative).
    pub fn components(&self, members: &[bool]) -> usize {
        let n = self.neighbours.len();
        let mut parent: Vec<u32> = (0..n as u32).collect();
        fn find(p: &mut [u32], mut x: u32) -> u32 {
            while p[x as usize] != x {
                p[x as usize] = p[p[x as usize] as usize];
                x = p[x as usize];
            }
            x
        }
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
    }
}
