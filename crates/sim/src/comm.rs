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
                union(&mut parent, i as u32, j);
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
        Shell::build(positions, up, range_m, 0.0).stats(positions)
    }
}

/// [`CommStats::measure`] kept from one call to the next, for a fleet that moves a little
/// between them (the simulator counts the mesh ten times a second).
///
/// A count is built with a skin `s`: pairs closer than `R − s` are linked and pairs farther
/// than `R + s` are not for as long as no drone has moved `s / 2` from where it was, so only
/// the pairs in the shell between are measured again, and connectivity only needs the shell
/// pairs that join parts the sure links leave apart (usually none). The counts are exactly
/// [`CommStats::measure`]'s (a property test moves fleets and compares); the count is rebuilt
/// when a drone has moved too far, a link went up or down, or the range changed.
///
/// A count with a skin costs about twice a plain one (`cargo bench -p aeroswarm-sim --
/// mesh_counts`, 5,000 drones: 4.7 ms against 2.3 ms) and kept counts cost a tenth, so it pays
/// only when it is kept for two counts or more. When the fleet moves more than a quarter of
/// the skin between counts (a show's transitions at speed), it would not be, and the fleet is
/// counted plainly until it slows down.
#[derive(Debug, Default)]
pub struct CommCounter {
    shell: Option<Shell>,
    /// Where the fleet was at the last plain count (empty after a skinned build).
    plain_at: Vec<Vec3>,
}

impl CommCounter {
    /// The counts for `positions` now.
    pub fn stats(&mut self, positions: &[Vec3], up: &[bool], range_m: f64) -> CommStats {
        if let Some(s) = self
            .shell
            .as_mut()
            .filter(|s| s.valid(positions, up, range_m))
        {
            s.kept += 1;
            return s.stats(positions);
        }
        // Same-cell pairs must stay linked: a cell's diagonal (0.883 R) plus the skin within R.
        let skin = (0.05 * range_m).min(1.0);
        // How far a drone moved per count: since the last build (over the counts it was kept
        // for), or since the last plain count. The first count has no history: it is built to
        // be kept, since fleets start at rest (on the ground, or holding a formation); a
        // wrong guess costs one build.
        let per_count = match &self.shell {
            Some(s) => max_move(positions, &s.at) / f64::from(s.kept + 1),
            None if self.plain_at.is_empty() => 0.0,
            None => max_move(positions, &self.plain_at),
        };
        if per_count <= 0.25 * skin {
            self.plain_at.clear();
            let shell = Shell::build(positions, up, range_m, skin);
            let stats = shell.stats(positions);
            self.shell = Some(shell);
            stats
        } else {
            self.shell = None;
            self.plain_at.clear();
            self.plain_at.extend_from_slice(positions);
            CommStats::measure(positions, up, range_m)
        }
    }

    /// Whether the last count was kept or built to be kept (for tests).
    #[cfg(test)]
    fn skinned(&self) -> bool {
        self.shell.is_some()
    }
}

/// The farthest any drone is from where it was (infinite when the fleets differ).
fn max_move(positions: &[Vec3], before: &[Vec3]) -> f64 {
    if positions.len() != before.len() || positions.is_empty() {
        return f64::INFINITY;
    }
    positions
        .par_iter()
        .zip(before)
        .map(|(p, q)| (p - q).norm_squared())
        .reduce(|| 0.0, f64::max)
        .sqrt()
}

/// The mesh counted with a skin (see [`CommCounter`]; skin 0 is an exact count).
#[derive(Debug)]
struct Shell {
    range: f64,
    skin: f64,
    /// Counts kept since the build.
    kept: u32,
    at: Vec<Vec3>,
    up: Vec<bool>,
    /// The drones that are up, in the grid's cell order; everything below is indexed by
    /// this order ("slots").
    ids: Vec<u32>,
    /// Per slot: links sure at the build.
    sure: Vec<u32>,
    /// Per slot, its partners (slots) in the shell: `near[starts[i]..starts[i + 1]]`.
    starts: Vec<u32>,
    near: Vec<u32>,
    /// Shell pairs whose cells the sure links leave in different parts.
    bridges: Vec<(u32, u32)>,
    /// Each slot's cell, and the cells' union–find forest under the sure links.
    cell_of: Vec<u32>,
    parent: Vec<u32>,
}

impl Shell {
    fn valid(&self, positions: &[Vec3], up: &[bool], range_m: f64) -> bool {
        let half2 = 0.25 * self.skin * self.skin;
        self.range == range_m
            && self.skin > 0.0
            && self.up.as_slice() == up
            && self.at.len() == positions.len()
            && positions
                .par_iter()
                .zip(&self.at)
                .all(|(p, q)| (p - q).norm_squared() <= half2)
    }

    fn build(positions: &[Vec3], up: &[bool], range_m: f64, skin: f64) -> Self {
        let live: Vec<u32> = (0..positions.len() as u32)
            .filter(|&i| up[i as usize])
            .collect();
        let pts: Vec<Vec3> = live.iter().map(|&i| positions[i as usize]).collect();
        let mut shell = Shell {
            range: range_m,
            skin,
            kept: 0,
            at: positions.to_vec(),
            up: up.to_vec(),
            ids: Vec::new(),
            sure: Vec::with_capacity(live.len()),
            starts: Vec::with_capacity(live.len() + 1),
            near: Vec::new(),
            bridges: Vec::new(),
            cell_of: Vec::with_capacity(live.len()),
            parent: Vec::new(),
        };
        shell.starts.push(0);
        if pts.is_empty() {
            return shell;
        }
        let cell = (range_m * CELL_OF_RANGE).max(1e-6);
        // Cells from the fleet's own corner: a fleet flat in one axis (a show's plane) is one
        // layer of cells, where from the world's origin it can straddle a border and give
        // every cell twice the neighbour cells to test (a 20,000-drone grid between 19.5 and
        // 20.5 m, 10.2 m cells: a skinned count 31 → 22 ms).
        let origin = pts
            .iter()
            .fold(Vec3::repeat(f64::INFINITY), |m, p| m.inf(p));
        let grid = Grid::build_from(&pts, cell, origin);
        let order = grid.order();
        shell.ids = order.iter().map(|&i| live[i as usize]).collect();
        // In slot order, so that the cells' outputs concatenate into per-slot arrays.
        let mut cells: Vec<(CellKey, &[u32])> = grid.occupied().collect();
        cells.sort_by_key(|(k, _)| grid.span(*k).start);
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
        // Sure within `lo`, never beyond `hi` (squared); box tests with a margin against
        // rounding at cell borders.
        let (lo, hi) = ((range_m - skin).max(0.0).powi(2), (range_m + skin).powi(2));
        let (sure, never) = (lo * (1.0 - 1e-9), hi * (1.0 + 1e-9));
        // Per cell: its members' sure links and shell partners (positions in `order`), and
        // the cells it is surely linked to. Both directions are visited, so each cell owns
        // its members' counts and the work is parallel.
        // Each cell also orders its shell pairs member-major (stable, so that each member's
        // partners keep the grid's order) and counts them per member, so that the cells'
        // outputs only need concatenating.
        type PerCell = (Vec<u32>, Vec<(u32, u32)>, Vec<u32>, Vec<u32>);
        let per_cell: Vec<PerCell> = cells
            .par_iter()
            .enumerate()
            .map(|(me, (k, members))| {
                let mut deg = vec![members.len() as u32 - 1; members.len()];
                // (member, partner slot) for the pairs in the shell.
                let mut near: Vec<(u32, u32)> = Vec::new();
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
                            let nearest = gap(dx).powi(2) + gap(dy).powi(2) + gap(dz).powi(2);
                            let farthest = span(dx).powi(2) + span(dy).powi(2) + span(dz).powi(2);
                            if nearest > never {
                                continue;
                            }
                            if farthest <= sure {
                                deg.iter_mut().for_each(|d| *d += theirs.len() as u32);
                                linked.push(c);
                                continue;
                            }
                            // Each of my points against the other cell's box first: wholly
                            // sure, wholly out, or test its points.
                            let corner = [0, 1, 2].map(|a| origin[a] + other[a] as f64 * cell);
                            let mut any = false;
                            let (bx, by, bz) = (
                                &xs[theirs.clone()],
                                &ys[theirs.clone()],
                                &zs[theirs.clone()],
                            );
                            let mine = (&xs[mine.clone()], &ys[mine.clone()], &zs[mine.clone()]);
                            box_reach(mine, corner, cell, (sure, never), |a, reach| {
                                let n = match reach {
                                    Reach::None => 0,
                                    Reach::All => theirs.len() as u32,
                                    Reach::Some => {
                                        let p = [mine.0[a], mine.1[a], mine.2[a]];
                                        count_against(p, (bx, by, bz), (lo, hi), |j| {
                                            near.push((a as u32, (theirs.start + j) as u32));
                                        })
                                    }
                                };
                                deg[a] += n;
                                any |= n > 0;
                            });
                            if any {
                                linked.push(c);
                            }
                        }
                    }
                }
                near.sort_by_key(|&(a, _)| a);
                let mut per_member = vec![0u32; members.len()];
                for &(a, _) in &near {
                    per_member[a as usize] += 1;
                }
                (deg, near, per_member, linked)
            })
            .collect();
        // Concatenated in slot order, in parallel (rayon's collect keeps the order).
        shell.sure = per_cell
            .par_iter()
            .flat_map_iter(|pc| pc.0.iter().copied())
            .collect();
        shell.cell_of = per_cell
            .par_iter()
            .enumerate()
            .flat_map_iter(|(c, pc)| std::iter::repeat_n(c as u32, pc.0.len()))
            .collect();
        shell.near = per_cell
            .par_iter()
            .flat_map_iter(|pc| pc.1.iter().map(|&(_, j)| j))
            .collect();
        let mut total = 0u32;
        for pc in &per_cell {
            for &n in &pc.2 {
                total += n;
                shell.starts.push(total);
            }
        }
        debug_assert_eq!(shell.starts.len(), shell.sure.len() + 1);
        debug_assert_eq!(total as usize, shell.near.len());
        let mut parent: Vec<u32> = (0..cells.len() as u32).collect();
        for (c, pc) in per_cell.iter().enumerate() {
            for &o in &pc.3 {
                union(&mut parent, c as u32, o);
            }
        }
        // Shell pairs only matter to connectivity where the sure links leave parts apart.
        let parts = (0..cells.len() as u32)
            .filter(|&c| find(&mut parent, c) == c)
            .count();
        if parts > 1 {
            for i in 0..shell.sure.len() {
                let nb = &shell.near[shell.starts[i] as usize..shell.starts[i + 1] as usize];
                for &j in nb {
                    if (j as usize) > i
                        && find(&mut parent, shell.cell_of[i])
                            != find(&mut parent, shell.cell_of[j as usize])
                    {
                        shell.bridges.push((i as u32, j));
                    }
                }
            }
        }
        shell.parent = parent;
        shell
    }

    fn stats(&self, positions: &[Vec3]) -> CommStats {
        let mut degree = vec![0u32; positions.len()];
        if self.ids.is_empty() {
            return CommStats {
                links: 0,
                degree,
                components: 0,
            };
        }
        let r2 = self.range * self.range;
        let pos = |i: u32| positions[self.ids[i as usize] as usize];
        let slot_degree: Vec<u32> = (0..self.ids.len())
            .into_par_iter()
            .with_min_len(1024)
            .map(|i| {
                let p = pos(i as u32);
                let near = &self.near[self.starts[i] as usize..self.starts[i + 1] as usize];
                let linked = near.iter().filter(|&&j| (pos(j) - p).norm_squared() <= r2);
                self.sure[i] + linked.count() as u32
            })
            .collect();
        let mut links = 0usize;
        for (&i, d) in self.ids.iter().zip(slot_degree) {
            degree[i as usize] = d;
            links += d as usize;
        }
        let mut parent = self.parent.clone();
        for &(i, j) in &self.bridges {
            if (pos(i) - pos(j)).norm_squared() <= r2 {
                union(
                    &mut parent,
                    self.cell_of[i as usize],
                    self.cell_of[j as usize],
                );
            }
        }
        let components = (0..parent.len() as u32)
            .filter(|&c| find(&mut parent, c) == c)
            .count();
        CommStats {
            links: links / 2,
            degree,
            components,
        }
    }
}

/// Where a cell's points are all within range of a point, none, or some.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Reach {
    None,
    All,
    Some,
}

/// `each(a, reach)` for each point `(xs[a], ys[a], zs[a])`: whether the box of edge `cell`
/// at `corner` is wholly beyond `√never` of it, wholly within `√sure`, or neither. (One point
/// at a time, not four on the lanes: the branch on the answer follows anyway, so lanes only
/// add the packing.)
#[inline(always)]
fn box_reach(
    (xs, ys, zs): (&[f64], &[f64], &[f64]),
    corner: [f64; 3],
    cell: f64,
    (sure, never): (f64, f64),
    mut each: impl FnMut(usize, Reach),
) {
    for a in 0..xs.len() {
        let p = [xs[a], ys[a], zs[a]];
        let (mut dmin, mut dmax) = (0.0, 0.0);
        for ax in 0..3 {
            let (l, h) = (corner[ax], corner[ax] + cell);
            let out = (l - p[ax]).max(p[ax] - h).max(0.0);
            let spread = (p[ax] - l).abs().max((h - p[ax]).abs());
            dmin += out * out;
            dmax += spread * spread;
        }
        let reach = if dmin > never {
            Reach::None
        } else if dmax <= sure {
            Reach::All
        } else {
            Reach::Some
        };
        each(a, reach);
    }
}

/// How many of the points `(xs[j], ys[j], zs[j])` are within `√lo` of `p`; `shell(j)` for
/// each of the others within `√hi`, in order of `j`. Four points at a time (the squared
/// distances are the scalar expression's, lane by lane): this test is most of a count's
/// work, and the compiler does not vectorise the loop with its two-way branch.
#[inline(always)]
fn count_against(
    p: [f64; 3],
    (xs, ys, zs): (&[f64], &[f64], &[f64]),
    (lo, hi): (f64, f64),
    mut shell: impl FnMut(usize),
) -> u32 {
    use aeroswarm_types::lanes::{F64x4, one};
    use simba::simd::{SimdBool, SimdPartialOrd};
    let d2 = |x: f64, y: f64, z: f64| {
        let (ex, ey, ez) = (x - p[0], y - p[1], z - p[2]);
        ex * ex + ey * ey + ez * ez
    };
    let (px, py, pz) = (one(p[0]), one(p[1]), one(p[2]));
    let (lo4, hi4) = (one(lo), one(hi));
    let quads = xs.len() / 4;
    let mut n = 0u32;
    let four = |v: &[f64]| F64x4::from([v[0], v[1], v[2], v[3]]);
    let chunks = xs
        .chunks_exact(4)
        .zip(ys.chunks_exact(4))
        .zip(zs.chunks_exact(4));
    for (q, ((x, y), z)) in chunks.enumerate() {
        let (ex, ey, ez) = (four(x) - px, four(y) - py, four(z) - pz);
        let e2 = ex * ex + ey * ey + ez * ez;
        let inside = e2.simd_le(lo4).bitmask();
        n += inside.count_ones();
        let mut edge = e2.simd_le(hi4).bitmask() & !inside;
        while edge != 0 {
            shell(4 * q + edge.trailing_zeros() as usize);
            edge &= edge - 1;
        }
    }
    for j in 4 * quads..xs.len() {
        let e2 = d2(xs[j], ys[j], zs[j]);
        if e2 <= lo {
            n += 1;
        } else if e2 <= hi {
            shell(j);
        }
    }
    n
}

/// Joins the sets of `a` and `b` in the union–find forest `p` (the smaller root wins, so the
/// forest does not depend on the order of the unions' sides).
fn union(p: &mut [u32], a: u32, b: u32) {
    let (a, b) = (find(p, a), find(p, b));
    if a != b {
        p[a.max(b) as usize] = a.min(b);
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

    #[test]
    fn a_fast_fleet_is_counted_plainly_and_a_slow_one_kept() {
        let base: Vec<Vec3> = (0..400)
            .map(|i| Vec3::new((i % 20) as f64 * 3.0, (i / 20) as f64 * 3.0, 20.0))
            .collect();
        let up = vec![true; base.len()];
        let at = |shift: f64| -> Vec<Vec3> {
            base.iter()
                .map(|p| p + Vec3::new(shift, 0.0, 0.0))
                .collect()
        };
        // Range 20 m: skin 1 m. The first count, with no history, is built with the skin;
        // at 0.6 m per count that one is not kept and the next ones are plain.
        let mut counter = CommCounter::default();
        for k in 0..6 {
            let pts = at(0.6 * k as f64);
            assert_eq!(
                counter.stats(&pts, &up, 20.0),
                CommStats::measure(&pts, &up, 20.0)
            );
            assert_eq!(counter.skinned(), k == 0, "count {k}");
        }
        // Then it slows to 2 cm per count: the next count is built with the skin and kept.
        for k in 0..6 {
            let pts = at(3.0 + 0.02 * (k + 1) as f64);
            assert_eq!(
                counter.stats(&pts, &up, 20.0),
                CommStats::measure(&pts, &up, 20.0)
            );
            assert!(counter.skinned(), "count {k} after slowing down");
            assert_eq!(
                counter.shell.as_ref().map(|s| s.kept),
                Some(k),
                "kept since the build"
            );
        }
        // A burst of speed drops the skin again after the build it invalidates.
        let mut skinned = Vec::new();
        for k in 0..4 {
            let pts = at(10.0 + 0.9 * k as f64);
            assert_eq!(
                counter.stats(&pts, &up, 20.0),
                CommStats::measure(&pts, &up, 20.0)
            );
            skinned.push(counter.skinned());
        }
        assert_eq!(skinned, [false, false, false, false]);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]
        /// The kept counts equal a fresh count after every move: small moves (the shell is
        /// reused), large ones (rebuilt), drones going down and up.
        #[test]
        fn kept_counts_equal_fresh_ones(
            pts in proptest::collection::vec((-30.0f64..30.0, -30.0f64..30.0, -4.0f64..4.0), 1..200),
            moves in proptest::collection::vec((0usize..200, -1.0f64..1.0, -1.0f64..1.0, 0.0f64..1.0), 1..40),
            range in 2.0f64..20.0,
        ) {
            let mut positions: Vec<Vec3> = pts.iter().map(|&(x, y, z)| Vec3::new(x, y, z)).collect();
            let mut up = vec![true; positions.len()];
            let mut counter = CommCounter::default();
            for (k, &(who, dx, dy, scale)) in moves.iter().enumerate() {
                let n = positions.len();
                // Everyone drifts a little; one drone jumps now and then; one toggles.
                for (i, p) in positions.iter_mut().enumerate() {
                    let w = ((i * 7 + k * 13) % 11) as f64 / 11.0 - 0.5;
                    *p += Vec3::new(dx * w, dy * w, 0.3 * w) * (0.05 * scale * range);
                }
                if k % 5 == 4 {
                    positions[who % n] += Vec3::new(dx, dy, 0.0) * range;
                }
                if k % 7 == 6 {
                    up[who % n] = !up[who % n];
                }
                let kept = counter.stats(&positions, &up, range);
                proptest::prop_assert_eq!(kept, CommStats::measure(&positions, &up, range));
            }
        }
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
