//! Exact assignment without an `n × n` matrix: shortest augmenting paths (Dijkstra with
//! potentials) on a sparse candidate graph, then a dual certificate over **all** pairs.
//!
//! 1. Candidates: each formation slot is linked to its `k` nearest drones, found with a k-d tree
//!    ([`PowerTree`] with zero weights) after both point sets are centred and scaled to unit RMS radius. For the squared-distance
//!    cost that normalisation changes no assignment's rank (the cost differs from
//!    `−2·Σ sᵢ·g_σ(i)` by a constant, and a translation or a positive scale of either set only adds
//!    a constant or multiplies the sum), so the nearest in normalised space are the likely partners
//!    even when the drones start far below the formation.
//! 2. Solve: rows are slots, columns are drones (`n_drones ≥ n_slots`). Each free row is joined by
//!    a shortest augmenting path in reduced costs `c − u − v ≥ 0`, searched with a binary heap that
//!    stops at the first free column, so the work stays local.
//! 3. Certify: with the final potentials, every pair must satisfy `c_ij − u_i − v_j ≥ −tol`,
//!    free drones `v_j = 0`, and matched pairs are tight, which proves optimality over the full
//!    problem (LP duality). The check streams over all pairs in parallel with no matrix in memory;
//!    violated pairs are added to the graph and the solve resumes until none remain.

use super::power::PowerTree;
use aeroswarm_types::Vec3;
use rayon::prelude::*;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// The pair cost used by the solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PairCost {
    /// `|s − g|²` (m²): CAPT's objective.
    SquaredDistance,
    /// `|s − g|` (m): total distance flown.
    Distance,
    /// `|s − g|²`, plus a penalty larger than any whole assignment's cost for pairs farther
    /// than `limit_m`: the sum of squares among assignments whose longest flight is `limit_m`.
    CappedSquared {
        /// Longest allowed flight (m).
        limit_m: f64,
        /// Added to pairs beyond the limit (m²): more than any assignment's whole cost, and no
        /// more, so the potentials keep their precision.
        penalty_m2: f64,
    },
}

impl PairCost {
    fn eval(self, a: &Vec3, b: &Vec3) -> f64 {
        let d2 = (a - b).norm_squared();
        match self {
            PairCost::SquaredDistance => d2,
            PairCost::Distance => d2.sqrt(),
            PairCost::CappedSquared {
                limit_m,
                penalty_m2,
            } => {
                if d2 <= limit_m * limit_m * (1.0 + 1e-9) {
                    d2
                } else {
                    d2 + penalty_m2
                }
            }
        }
    }
}

/// What the solver proved.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DualCertificate {
    /// True when no pair violates the dual constraints by more than the tolerance.
    pub optimal: bool,
    /// The most negative reduced cost over all pairs (0 when none is negative).
    pub worst_reduced_cost: f64,
    /// Upper bound on `cost − optimum` implied by the dual: the assignment's total reduced cost
    /// plus `n ·` the worst dual violation (at least the tolerance).
    pub gap_bound: f64,
    /// The tolerance used for the check.
    pub tolerance: f64,
    /// Certify-and-extend rounds.
    pub rounds: usize,
    /// Edges in the final sparse graph.
    pub edges: usize,
}

/// A solved assignment.
#[derive(Debug, Clone, PartialEq)]
pub struct Solved {
    /// `drone_of_slot[i]`: the drone (column) that flies to slot (row) `i`.
    pub drone_of_slot: Vec<usize>,
    /// Total cost.
    pub cost: f64,
    /// The optimality proof.
    pub certificate: DualCertificate,
}

struct Graph {
    adj: Vec<Vec<(u32, f64)>>,
}

impl Graph {
    fn edges(&self) -> usize {
        self.adj.iter().map(Vec::len).sum()
    }
}

/// Centroid and RMS radius about it (1 for a single point or none).
fn centre_rms(p: &[Vec3]) -> (Vec3, f64) {
    let n = p.len().max(1) as f64;
    let c = p.iter().fold(Vec3::zeros(), |a, q| a + q) / n;
    let rms = (p.iter().map(|q| (q - c).norm_squared()).sum::<f64>() / n).sqrt();
    (c, if rms > 0.0 { rms } else { 1.0 })
}

fn normalise(p: &[Vec3]) -> Vec<[f64; 3]> {
    let (c, rms) = centre_rms(p);
    p.iter()
        .map(|q| {
            let r = (q - c) * (1.0 / rms);
            [r.x, r.y, r.z]
        })
        .collect()
}

/// Morton (Z-order) code of a point in roughly `[-4, 4]³`, 21 bits per axis.
fn morton(p: &[f64; 3]) -> u64 {
    let spread = |v: f64| {
        let q = (((v + 4.0) / 8.0).clamp(0.0, 1.0) * ((1u64 << 21) - 1) as f64) as u64;
        let mut x = q & 0x1f_ffff;
        x = (x | (x << 32)) & 0x1f00000000ffff;
        x = (x | (x << 16)) & 0x1f0000ff0000ff;
        x = (x | (x << 8)) & 0x100f00f00f00f00f;
        x = (x | (x << 4)) & 0x10c30c30c30c30c3;
        (x | (x << 2)) & 0x1249249249249249
    };
    spread(p[0]) | (spread(p[1]) << 1) | (spread(p[2]) << 2)
}

fn candidates(slots: &[Vec3], drones: &[Vec3], k: usize, cost: PairCost) -> Graph {
    let ns = normalise(slots);
    let nd = normalise(drones);
    let as_vec = |p: &[[f64; 3]]| p.iter().map(|&q| Vec3::from(q)).collect::<Vec<_>>();
    let (vs, vd) = (as_vec(&ns), as_vec(&nd));
    // Plain k nearest neighbours: a power tree with every weight 0.
    let tree = PowerTree::new(&vd);
    let k = k.min(drones.len());
    let mut adj: Vec<Vec<(u32, f64)>> = vs
        .par_iter()
        .map_init(Vec::new, |out, q| {
            tree.k_best(q, k, out);
            out.iter().map(|&(_, j)| (j, 0.0)).collect()
        })
        .collect();
    // And every drone to its nearest slots, so no drone is out of reach.
    let slot_tree = PowerTree::new(&vs);
    let back = k.min(slots.len()).min(8);
    let reverse: Vec<Vec<u32>> = vd
        .par_iter()
        .map_init(Vec::new, |out, q| {
            slot_tree.k_best(q, back, out);
            out.iter().map(|&(_, i)| i).collect()
        })
        .collect();
    for (j, rows) in reverse.into_iter().enumerate() {
        for i in rows {
            adj[i as usize].push((j as u32, 0.0));
        }
    }
    // And one perfect matching (slots and drones paired in Morton order of their normalised
    // positions), so the graph always has one: the auction then cannot start a price war.
    if ns.len() == nd.len() {
        let order = |p: &[[f64; 3]]| {
            let mut idx: Vec<usize> = (0..p.len()).collect();
            idx.sort_by_key(|&i| (morton(&p[i]), i));
            idx
        };
        for (i, j) in order(&ns).into_iter().zip(order(&nd)) {
            adj[i].push((j as u32, 0.0));
        }
    }
    adj.par_iter_mut().enumerate().for_each(|(i, row)| {
        row.sort_by_key(|e| e.0);
        row.dedup_by_key(|e| e.0);
        for e in row.iter_mut() {
            e.1 = cost.eval(&slots[i], &drones[e.0 as usize]);
        }
    });
    Graph { adj }
}

struct Solver<'a> {
    slots: &'a [Vec3],
    drones: &'a [Vec3],
    cost: PairCost,
    /// Rows: the slots, then (a rectangular problem made square) rows of zero cost to every
    /// drone, one per drone left over; a drone matched to one of those is left unassigned.
    rows: usize,
    g: Graph,
    u: Vec<f64>,
    v: Vec<f64>,
    col_of: Vec<u32>, // per row
    row_of: Vec<u32>, // per column
    // Dijkstra scratch.
    dist: Vec<f64>,
    pred: Vec<u32>,
    touched: Vec<u32>,
    done: Vec<bool>,
}

const FREE: u32 = u32::MAX;

impl Solver<'_> {
    fn reduced(&self, i: usize, j: usize, c: f64) -> f64 {
        c - self.u[i] - self.v[j]
    }

    /// The cost of row `i` and drone `j` (0 for a padding row).
    fn cost_of(&self, i: usize, j: usize) -> f64 {
        if i < self.slots.len() {
            self.cost.eval(&self.slots[i], &self.drones[j])
        } else {
            0.0
        }
    }

    /// Joins free row `i0` by a shortest augmenting path; false if no free column is reachable.
    fn augment(&mut self, i0: usize) -> bool {
        let mut heap: BinaryHeap<(Reverse<u64>, u32)> = BinaryHeap::new();
        let mut scanned: Vec<u32> = Vec::new();
        for &(j, c) in &self.g.adj[i0] {
            let d = self.reduced(i0, j as usize, c).max(0.0);
            if d < self.dist[j as usize] {
                if self.dist[j as usize] == f64::INFINITY {
                    self.touched.push(j);
                }
                self.dist[j as usize] = d;
                self.pred[j as usize] = i0 as u32;
                heap.push((Reverse(d.to_bits()), j));
            }
        }
        let mut end = FREE;
        let mut big_d = 0.0;
        while let Some((Reverse(bits), j)) = heap.pop() {
            let d = f64::from_bits(bits);
            let ju = j as usize;
            if self.done[ju] || d > self.dist[ju] {
                continue;
            }
            self.done[ju] = true;
            scanned.push(j);
            if self.row_of[ju] == FREE {
                end = j;
                big_d = d;
                break;
            }
            let r = self.row_of[ju] as usize;
            for idx in 0..self.g.adj[r].len() {
                let (j2, c) = self.g.adj[r][idx];
                let j2u = j2 as usize;
                if self.done[j2u] {
                    continue;
                }
                let nd = d + self.reduced(r, j2u, c).max(0.0);
                if nd < self.dist[j2u] {
                    if self.dist[j2u] == f64::INFINITY {
                        self.touched.push(j2);
                    }
                    self.dist[j2u] = nd;
                    self.pred[j2u] = r as u32;
                    heap.push((Reverse(nd.to_bits()), j2));
                }
            }
        }
        let found = end != FREE;
        if found {
            // Potentials: keep matched edges tight and all reduced costs non-negative.
            self.u[i0] += big_d;
            for &j in &scanned {
                let ju = j as usize;
                if j == end {
                    continue;
                }
                let delta = big_d - self.dist[ju];
                self.v[ju] -= delta;
                let r = self.row_of[ju] as usize;
                self.u[r] += delta;
            }
            // Flip the path.
            let mut j = end;
            loop {
                let i = self.pred[j as usize];
                let prev = self.col_of[i as usize];
                self.col_of[i as usize] = j;
                self.row_of[j as usize] = i;
                if i as usize == i0 {
                    break;
                }
                j = prev;
            }
        }
        for &j in &self.touched {
            self.dist[j as usize] = f64::INFINITY;
            self.done[j as usize] = false;
        }
        self.touched.clear();
        found
    }

    /// Forward auction with ε-scaling on the sparse graph (square problems only), to reach
    /// near-optimal prices quickly: shortest augmenting paths alone walk long chains when the
    /// two point sets have different densities (a ground grid to a sphere), while the auction
    /// moves every row at once. Leaves `v = −price` and `u` the row minima, so reduced costs
    /// are non-negative, and keeps only the matches that are tight; `false` if it gave up (a
    /// price war on a graph without a perfect matching), leaving the solver untouched.
    fn auction(&mut self, eps_start_frac: f64, tight: f64) -> bool {
        let m = self.rows;
        // The penalty of capped costs would swamp the ε schedule; those use augmenting paths.
        if m != self.drones.len() || m < 2 || matches!(self.cost, PairCost::CappedSquared { .. }) {
            return false;
        }
        let c_max = self
            .g
            .adj
            .iter()
            .flatten()
            .map(|e| e.1)
            .fold(0.0, f64::max)
            .max(1e-300);
        // Warm start from the current potentials (prices are −v).
        let mut price: Vec<f64> = self.v.iter().map(|v| -v).collect();
        let mut owner = vec![FREE; m];
        let mut col_of = vec![FREE; m];
        let mut eps = c_max * eps_start_frac;
        // Stop at ε = 1e-6 of the largest cost: the auction is here for prices, not for the
        // matching (only tight pairs are kept and augmenting paths finish the rest, cheaply
        // from those prices); its last ε phases cost the most on lattices, where costs tie.
        // Measured on a 20,000-drone show's five transitions: 1e-10 → 1e-6 took the total
        // from 23.4 s to 18.1 s.
        let eps_min = c_max * 1e-6;
        let bid_cap = 400 * m + 10_000;
        loop {
            owner.iter_mut().for_each(|o| *o = FREE);
            col_of.iter_mut().for_each(|o| *o = FREE);
            let mut queue: std::collections::VecDeque<u32> = (0..m as u32).collect();
            let mut bids = 0usize;
            while let Some(i) = queue.pop_front() {
                bids += 1;
                if bids > bid_cap {
                    return false;
                }
                let iu = i as usize;
                let (mut j1, mut w1, mut w2) = (FREE, f64::NEG_INFINITY, f64::NEG_INFINITY);
                for &(j, c) in &self.g.adj[iu] {
                    let w = -c - price[j as usize];
                    if w > w1 {
                        w2 = w1;
                        w1 = w;
                        j1 = j;
                    } else if w > w2 {
                        w2 = w;
                    }
                }
                if j1 == FREE {
                    return false;
                }
                if w2 == f64::NEG_INFINITY {
                    w2 = w1 - c_max;
                }
                let ju = j1 as usize;
                price[ju] += w1 - w2 + eps;
                if price[ju] > 1e4 * c_max {
                    return false; // a price war: the sparse graph cannot match everyone
                }
                let prev = owner[ju];
                if prev != FREE {
                    col_of[prev as usize] = FREE;
                    queue.push_back(prev);
                }
                owner[ju] = i;
                col_of[iu] = j1;
            }
            if eps <= eps_min {
                break;
            }
            eps = (eps / 6.0).max(eps_min);
        }
        for (v, p) in self.v.iter_mut().zip(&price) {
            *v = -p;
        }
        for i in 0..m {
            self.u[i] = self.g.adj[i]
                .iter()
                .map(|&(j, c)| c - self.v[j as usize])
                .fold(f64::INFINITY, f64::min);
        }
        self.col_of.iter_mut().for_each(|x| *x = FREE);
        self.row_of.iter_mut().for_each(|x| *x = FREE);
        for (i, &j) in col_of.iter().enumerate() {
            let j = j as usize;
            let c = self.cost_of(i, j);
            if c - self.u[i] - self.v[j] <= tight {
                self.col_of[i] = j as u32;
                self.row_of[j] = i as u32;
            }
        }
        true
    }

    fn add_edge(&mut self, i: usize, j: usize) {
        if let Err(pos) = self.g.adj[i].binary_search_by_key(&(j as u32), |e| e.0) {
            let c = self.cost_of(i, j);
            self.g.adj[i].insert(pos, (j as u32, c));
        }
    }

    fn link_all(&mut self, i: usize) {
        self.g.adj[i] = (0..self.drones.len())
            .map(|j| (j as u32, self.cost_of(i, j)))
            .collect();
    }

    /// Augments every free row; rows that cannot reach a free column get every edge.
    fn solve_free_rows(&mut self) {
        for i in 0..self.rows {
            if self.col_of[i] != FREE {
                continue;
            }
            if !self.augment(i) {
                // No free drone is reachable in the sparse graph: link the row to the free
                // drones cheapest for it (in reduced cost), which makes an augmenting path.
                let mut free: Vec<(f64, usize)> = (0..self.drones.len())
                    .filter(|&j| self.row_of[j] == FREE)
                    .map(|j| (self.cost_of(i, j) - self.v[j], j))
                    .collect();
                let take = 8.min(free.len());
                free.select_nth_unstable_by(take.saturating_sub(1), |a, b| a.0.total_cmp(&b.0));
                for &(_, j) in &free[..take] {
                    self.add_edge(i, j);
                }
                self.u[i] = self.g.adj[i]
                    .iter()
                    .map(|&(j, c)| c - self.v[j as usize])
                    .fold(f64::INFINITY, f64::min);
                if !self.augment(i) {
                    self.link_all(i);
                    self.u[i] = self.g.adj[i]
                        .iter()
                        .map(|&(j, c)| c - self.v[j as usize])
                        .fold(f64::INFINITY, f64::min);
                    let ok = self.augment(i);
                    debug_assert!(
                        ok,
                        "a row linked to every drone always reaches a free drone"
                    );
                }
            }
        }
    }
}

/// Per row with a violated dual constraint: the row, the columns to add, its worst reduced cost.
type Violations = Vec<(usize, Vec<usize>, f64)>;

/// Pairs whose reduced cost `c_ij − u_i − v_j` is below `−tol`, over **all** pairs.
///
/// For squared distances this needs no scan of all pairs: whether some drone has
/// `|g_i − s_j|² − v_j < u_i − tol/2` is a threshold query on a k-d tree over the drones
/// carrying their largest potential per node ([`PowerTree`]), and only rows that fail it ask
/// the same tree for their `k` most negative reduced costs: the whole certificate costs about
/// `O(n log n)`. `rows` limits the check to those rows (see the caller for when that is
/// enough). Other costs stream over all pairs in parallel.
fn find_violations(
    s: &Solver<'_>,
    tol: f64,
    rows: Option<&[usize]>,
    power: Option<&PowerTree>,
) -> Violations {
    let (slots, drones, u, v) = (s.slots, s.drones, &s.u, &s.v);
    let m = slots.len();
    let all: Vec<usize>;
    let rows = match rows {
        Some(r) => r,
        None => {
            all = (0..m).collect();
            &all
        }
    };
    const ADD: usize = 48;
    if let (PairCost::SquaredDistance, Some(power)) = (s.cost, power) {
        // A row is suspect when some drone undercuts its potential by tol/2 (an exact
        // threshold query on the weighted tree; rounding there is ~1e-11 against ~1e-8 m²
        // for a show). Only suspect rows pay for a k-best query, with exact reduced costs.
        let suspects: Vec<usize> = rows
            .par_iter()
            .copied()
            .filter(|&i| power.any_below(&slots[i], u[i] - tol / 2.0))
            .collect();
        if suspects.is_empty() {
            return Vec::new();
        }
        return suspects
            .par_iter()
            .filter_map(|&i| {
                let g = &slots[i];
                let reduced = |j: usize| (g - drones[j]).norm_squared() - u[i] - v[j];
                let mut best = Vec::new();
                power.k_best(g, ADD.min(drones.len()), &mut best);
                let near: Vec<usize> = best.iter().map(|&(_, j)| j as usize).collect();
                let worst = near
                    .iter()
                    .map(|&j| reduced(j))
                    .fold(f64::INFINITY, f64::min);
                if worst >= -tol {
                    return None;
                }
                let add = near.into_iter().filter(|&j| reduced(j) < -tol).collect();
                Some((i, add, worst))
            })
            .collect();
    }
    rows.par_iter()
        .filter_map(|&i| {
            let mut worst_row: Vec<(f64, usize)> = Vec::new();
            for (j, d) in drones.iter().enumerate() {
                let r = s.cost.eval(&slots[i], d) - u[i] - v[j];
                if r < -tol {
                    worst_row.push((r, j));
                }
            }
            if worst_row.is_empty() {
                return None;
            }
            worst_row.sort_by(|a, b| a.0.total_cmp(&b.0));
            let w = worst_row[0].0;
            Some((i, worst_row.into_iter().take(ADD).map(|e| e.1).collect(), w))
        })
        .collect()
}

/// Most edges the padding rows of a rectangular problem may add (one row per drone over the
/// slots, each linked to every drone: 16 bytes an edge, so 32 MB); beyond, the rectangular
/// problem is solved as it is. A gap-fill (one to a few drones short) is far below.
const PAD_MAX_EDGES: usize = 2_000_000;

/// Below this size the multiscale start costs more than it saves.
const MULTISCALE_MIN: usize = 400;

/// Every eighth slot and drone in Morton order of their normalised positions: a spatially
/// even subsample.
fn subsample(p: &[Vec3]) -> Vec<usize> {
    let np = normalise(p);
    let mut idx: Vec<usize> = (0..p.len()).collect();
    idx.sort_by_key(|&i| (morton(&np[i]), i));
    idx.into_iter().step_by(8).collect()
}

/// What the exact solution of a subsample says about the full problem.
struct Coarse {
    /// Drone potentials `v ≤ 0`, spread to every drone.
    v: Vec<f64>,
    /// The subsample's slots.
    slots: Vec<Vec3>,
    /// For each subsample slot, the position of its subsample drone.
    image: Vec<Vec3>,
}

/// Solves a spread subsample exactly and carries its answer to the full problem.
fn coarse_potentials(slots: &[Vec3], drones: &[Vec3], k: usize) -> Coarse {
    let si = subsample(slots);
    let di = subsample(drones);
    let c = si.len().min(di.len());
    let cs: Vec<Vec3> = si[..c].iter().map(|&i| slots[i]).collect();
    let cd: Vec<Vec3> = di[..c].iter().map(|&j| drones[j]).collect();
    let coarse = solve_inner(&cs, &cd, PairCost::SquaredDistance, k);
    // Every drone's potential is the c-transform of the subsample's slot potentials,
    // `v(s) = min_c |g_c − s|² − u_c`: dual feasible against every sampled slot by
    // construction, and right on both sides of a fold of the transport (two faces of a box onto
    // one panel), where extending a neighbouring sampled drone's potential along its gradient
    // takes the wrong branch. A dense pass over the subsample (n/8 slots per drone) is cheaper
    // here than tree queries, whose balls cover most of the subsample.
    let (cu, _) = &coarse.1;
    let mut v: Vec<f64> = drones
        .par_iter()
        .map(|d| {
            cs.iter()
                .zip(cu)
                .map(|(g, u)| (g - d).norm_squared() - u)
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let top = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    v.iter_mut().for_each(|x| *x -= top);
    let image = coarse.0.drone_of_slot.iter().map(|&j| cd[j]).collect();
    Coarse {
        v,
        slots: cs,
        image,
    }
}

/// Adds, for every slot, the drones near where the subsample sends the subsample slots around
/// it. Potentials carried from a coarse level can be off by more than the spread of a slot's
/// nearest candidates when flights are long and the transport folds (two faces of a cube onto
/// one panel): the coarse *map* still points at the right region, so its image is searched
/// directly.
fn mapped_candidates(g: &mut Graph, slots: &[Vec3], drones: &[Vec3], coarse: &Coarse) {
    const AROUND: usize = 4;
    const NEAR_IMAGE: usize = 16;
    let coarse_tree = PowerTree::new(&coarse.slots);
    let drone_tree = PowerTree::new(drones);
    let around = AROUND.min(coarse.slots.len());
    let near = NEAR_IMAGE.min(drones.len());
    g.adj.par_iter_mut().enumerate().for_each_init(
        || (Vec::new(), Vec::new()),
        |(cs, ds), (i, row)| {
            let q = &slots[i];
            coarse_tree.k_best(q, around, cs);
            for &(_, c) in cs.iter() {
                drone_tree.k_best(&coarse.image[c as usize], near, ds);
                for &(_, j) in ds.iter() {
                    if let Err(pos) = row.binary_search_by_key(&j, |e| e.0) {
                        row.insert(pos, (j, (q - drones[j as usize]).norm_squared()));
                    }
                }
            }
        },
    );
}

/// Adds, for every slot, the `k` drones with the smallest `c_ij − v_j` (power tree).
fn lifted_candidates(g: &mut Graph, slots: &[Vec3], drones: &[Vec3], v: &[f64], k: usize) {
    let mut tree = PowerTree::new(drones);
    tree.set_weights(v);
    let k = k.min(drones.len());
    g.adj
        .par_iter_mut()
        .enumerate()
        .for_each_init(Vec::new, |out, (i, row)| {
            let q = &slots[i];
            tree.k_best(q, k, out);
            for &(_, j) in out.iter() {
                if let Err(pos) = row.binary_search_by_key(&j, |e| e.0) {
                    row.insert(pos, (j, (q - drones[j as usize]).norm_squared()));
                }
            }
        });
}

/// Minimum-cost assignment of every slot to a distinct drone (`drones.len() ≥ slots.len()`),
/// exact over all pairs and certified by duality. `k` is the initial candidates per slot.
pub fn solve(slots: &[Vec3], drones: &[Vec3], cost: PairCost, k: usize) -> Solved {
    solve_with_duals(slots, drones, cost, k).0
}

/// [`solve`], with the dual potentials behind its certificate: `(u per slot, v per drone)`,
/// `c_ij − u_i − v_j ≥ −tolerance` for every pair and near zero on the matched ones.
pub fn solve_with_duals(slots: &[Vec3], drones: &[Vec3], cost: PairCost, k: usize) -> WithDuals {
    if slots.len() == drones.len() && slots.len() <= DENSE_MAX {
        return solve_dense(slots, drones, cost);
    }
    solve_inner(slots, drones, cost, k)
}

/// [`solve`] on the sparse graph whatever the size (the tests hold it against the dense solver).
pub fn solve_sparse(slots: &[Vec3], drones: &[Vec3], cost: PairCost, k: usize) -> Solved {
    solve_inner(slots, drones, cost, k).0
}

/// A solved assignment with its dual potentials `(u per slot, v per drone)`.
pub type WithDuals = (Solved, (Vec<f64>, Vec<f64>));

/// Up to this size a dense matrix (≤ 200 KB) and the `O(n³)` solver beat building the sparse
/// graph and its k-d trees.
const DENSE_MAX: usize = 160;

/// How far below zero a reduced cost may be and still count as dual feasible: relative to the
/// largest squared coordinate, so that the check is about geometry, not units.
fn dual_tolerance(slots: &[Vec3], drones: &[Vec3], cost: PairCost) -> f64 {
    let scale = slots
        .iter()
        .chain(drones)
        .map(|p| p.norm_squared())
        .fold(1.0, f64::max);
    match cost {
        PairCost::SquaredDistance => 1e-12 * scale,
        PairCost::CappedSquared { penalty_m2, .. } => 1e-13 * penalty_m2.max(scale),
        PairCost::Distance => 1e-12 * scale.sqrt(),
    }
}

/// Small square instances: the dense solver, certified by the same dual check over all pairs.
fn solve_dense(slots: &[Vec3], drones: &[Vec3], cost: PairCost) -> WithDuals {
    let n = slots.len();
    let c: Vec<f64> = slots
        .iter()
        .flat_map(|s| drones.iter().map(move |d| cost.eval(s, d)))
        .collect();
    let (col, u, v) = super::dense::dense_with_duals(&c, n);
    let tolerance = dual_tolerance(slots, drones, cost);
    let worst = (0..n * n)
        .map(|k| c[k] - u[k / n] - v[k % n])
        .fold(0.0, f64::min);
    let slack: f64 = (0..n)
        .map(|i| (c[i * n + col[i]] - u[i] - v[col[i]]).max(0.0))
        .sum();
    (
        Solved {
            cost: (0..n).map(|i| c[i * n + col[i]]).sum(),
            drone_of_slot: col,
            certificate: DualCertificate {
                optimal: worst >= -tolerance && slack <= n as f64 * tolerance,
                worst_reduced_cost: worst,
                gap_bound: slack + n as f64 * (-worst).max(tolerance),
                tolerance,
                rounds: 1,
                edges: n * n,
            },
        },
        (u, v),
    )
}

fn solve_inner(slots: &[Vec3], drones: &[Vec3], cost: PairCost, k: usize) -> WithDuals {
    let m = slots.len();
    let n = drones.len();
    assert!(n >= m, "need at least as many drones as slots");
    // Multiscale start (square squared-distance problems): solve a spread subsample exactly,
    // carry its slot potentials to every drone (their c-transform), and take candidates by
    // reduced cost under those potentials. The potentials of a squared-distance assignment
    // vary smoothly, so the coarse ones already point each slot at its likely partners.
    // More drones than slots (a gap-fill, where the formation's slots play the drones and
    // the fleet, one short, the slots): padding rows of zero cost to every drone make it square,
    // so the auction applies; a drone matched to a padding row stays unassigned. Without
    // them, shortest augmenting paths from zero potentials walked long chains (a 5,000-drone
    // show's gap-fill took minutes).
    let pad = if 0 < m && m < n && (n - m).saturating_mul(n) <= PAD_MAX_EDGES {
        n - m
    } else {
        0
    };
    // (Slots, not drones, set the size: with no slot or a few, a subsample has nothing to say.)
    let coarse_v =
        if cost == PairCost::SquaredDistance && (m == n || pad > 0) && m >= MULTISCALE_MIN {
            Some(coarse_potentials(slots, drones, k))
        } else {
            None
        };
    // With coarse potentials the slots' likely partners come from them (by reduced cost, and
    // around the coarse map's image); a few plain nearest neighbours are enough beside them,
    // and fewer edges make every auction bid cheaper. Measured on the 20,000-drone show's six
    // transitions: plain 48 → 8 and reduced-cost 48 → 32 took 23.4 to 19.7 s of CPU.
    let plain = if coarse_v.is_some() { 8 } else { k };
    let mut g = candidates(slots, drones, plain.max(1), cost);
    let v0 = match &coarse_v {
        Some(c) => {
            lifted_candidates(&mut g, slots, drones, &c.v, (2 * k / 3).max(1));
            mapped_candidates(&mut g, slots, drones, c);
            c.v.clone()
        }
        None => vec![0.0; n],
    };
    let rows = m + pad;
    g.adj
        .extend((0..pad).map(|_| (0..n as u32).map(|j| (j, 0.0)).collect::<Vec<_>>()));
    let mut s = Solver {
        slots,
        drones,
        cost,
        rows,
        u: g.adj
            .iter()
            .map(|row| {
                row.iter()
                    .map(|&(j, c)| c - v0[j as usize])
                    .fold(f64::INFINITY, f64::min)
            })
            .collect(),
        g,
        v: v0,
        col_of: vec![FREE; rows],
        row_of: vec![FREE; n],
        dist: vec![f64::INFINITY; n],
        pred: vec![FREE; n],
        touched: Vec::new(),
        done: vec![false; n],
    };
    for (i, u) in s.u.iter_mut().enumerate() {
        if !u.is_finite() {
            *u = 0.0;
            let _ = i;
        }
    }
    let tolerance = dual_tolerance(slots, drones, cost);
    // Near-optimal prices by auction where it applies; else a greedy start: a row takes its
    // tight column when that column is free.
    let auctioned = s.auction(if coarse_v.is_some() { 1e-3 } else { 1.0 / 8.0 }, tolerance);
    for i in (0..m).filter(|_| !auctioned) {
        let tight = s.g.adj[i].iter().find(|&&(j, c)| {
            s.row_of[j as usize] == FREE && (c - s.u[i] - s.v[j as usize]).abs() <= 0.0
        });
        if let Some(&(j, _)) = tight {
            s.col_of[i] = j;
            s.row_of[j as usize] = i as u32;
        }
    }
    s.solve_free_rows();

    let mut rounds = 0;
    // The potentials at the last check and the rows it found violated. Augmenting paths only
    // raise row potentials and lower column ones, and the repairs below only lower row
    // potentials, so between checks a reduced cost can only fall below zero on a row whose
    // potential rose: the next check needs only those rows and the ones found violated
    // (the auction moves prices both ways: a full check follows it).
    let mut last: Option<(Vec<f64>, Vec<f64>, Vec<usize>)> = None;
    let mut power = (cost == PairCost::SquaredDistance).then(|| PowerTree::new(drones));
    let worst = loop {
        rounds += 1;
        let recheck: Option<Vec<usize>> = last.as_ref().and_then(|(u0, v0, bad)| {
            if s.v.iter().zip(v0).any(|(v, v0)| v > v0) {
                return None;
            }
            let mut rows: Vec<usize> = (0..m).filter(|&i| s.u[i] > u0[i]).collect();
            rows.extend(bad);
            rows.sort_unstable();
            rows.dedup();
            Some(rows)
        });
        if let Some(p) = power.as_mut() {
            p.set_weights(&s.v);
        }
        let violations = find_violations(&s, tolerance, recheck.as_deref(), power.as_ref());
        last = Some((
            s.u.clone(),
            s.v.clone(),
            violations.iter().map(|v| v.0).collect(),
        ));
        // Free drones must have v = 0 (they may stay unassigned at no cost).
        let free_bad = (0..n).any(|j| s.row_of[j] == FREE && s.v[j] < -tolerance);
        let worst = violations.iter().map(|v| v.2).fold(0.0, f64::min);
        if violations.is_empty() && !free_bad {
            break worst;
        }
        if rounds > 50 {
            break worst.min(-tolerance * 2.0);
        }
        if free_bad {
            // Rectangular and unbalanced: restart the potentials on the grown graph.
            for (i, vs, _) in &violations {
                for &j in vs {
                    s.add_edge(*i, j);
                }
            }
            s.v.iter_mut().for_each(|x| *x = 0.0);
            for i in 0..m {
                s.u[i] = s.g.adj[i].iter().map(|e| e.1).fold(f64::INFINITY, f64::min);
            }
            s.col_of.iter_mut().for_each(|x| *x = FREE);
            s.row_of.iter_mut().for_each(|x| *x = FREE);
            s.solve_free_rows();
            continue;
        }
        if auctioned && violations.len() * 2 > m {
            // Most rows violated: grow the graph and auction again from the current prices.
            // Fewer are repaired by augmenting paths (a box onto a panel at 20,000 drones:
            // 2,300 rows in 2.4 s by paths, 7.5 s by a new auction).
            for (i, vs, _) in &violations {
                for &j in vs {
                    s.add_edge(*i, j);
                }
            }
            let saved = (s.u.clone(), s.v.clone(), s.col_of.clone(), s.row_of.clone());
            if s.auction(1e-4, tolerance) {
                s.solve_free_rows();
                continue;
            }
            (s.u, s.v, s.col_of, s.row_of) = saved;
        }
        for (i, vs, _) in &violations {
            for &j in vs {
                s.add_edge(*i, j);
            }
            // Lower u_i to restore dual feasibility on the row; if its match is no longer tight,
            // release it and join it again.
            let i = *i;
            s.u[i] = s.g.adj[i]
                .iter()
                .map(|&(j, c)| c - s.v[j as usize])
                .fold(f64::INFINITY, f64::min);
            let j = s.col_of[i];
            if j != FREE {
                let c = s.cost.eval(&slots[i], &drones[j as usize]);
                if c - s.u[i] - s.v[j as usize] > tolerance {
                    s.col_of[i] = FREE;
                    s.row_of[j as usize] = FREE;
                }
            }
        }
        s.solve_free_rows();
    };
    // Back to the rectangular problem: shift the potentials by the padding rows' (largest)
    // potential, which leaves every real pair's reduced cost as it was; the padding rows'
    // dual constraints `0 − u_d − v_j ≥ 0` then say `v_j ≤ 0` for every drone, and a drone
    // a padding row took is free and must have `v_j = 0` (checked below with the others).
    let mut pad_ok = true;
    if pad > 0 {
        let top = s.u[m..].iter().copied().fold(f64::NEG_INFINITY, f64::max);
        s.u.truncate(m);
        s.u.iter_mut().for_each(|u| *u -= top);
        s.v.iter_mut().for_each(|v| *v += top);
        for j in 0..n {
            if s.row_of[j] as usize >= m {
                s.row_of[j] = FREE;
            }
        }
        s.col_of.truncate(m);
        pad_ok = s.v.iter().all(|&v| v <= tolerance);
    }
    let total: f64 = (0..m)
        .map(|i| cost.eval(&slots[i], &drones[s.col_of[i] as usize]))
        .sum();
    // Complementary slackness: the gap between this assignment and the dual bound is the sum
    // of its pairs' reduced costs, plus what dual infeasibility could hide.
    let slack: f64 = (0..m)
        .map(|i| {
            let j = s.col_of[i] as usize;
            (cost.eval(&slots[i], &drones[j]) - s.u[i] - s.v[j]).max(0.0)
        })
        .sum();
    let free_ok = (0..n).all(|j| s.row_of[j] != FREE || s.v[j] >= -tolerance);
    let gap_bound = slack + m as f64 * (-worst).max(tolerance);
    let optimal = worst >= -tolerance && free_ok && pad_ok && slack <= m as f64 * tolerance;
    let potentials = (s.u.clone(), s.v.clone());
    (
        Solved {
            drone_of_slot: s.col_of.iter().map(|&j| j as usize).collect(),
            cost: total,
            certificate: DualCertificate {
                optimal,
                worst_reduced_cost: worst.min(0.0),
                gap_bound,
                tolerance,
                rounds,
                edges: s.g.edges(),
            },
        },
        potentials,
    )
}
