//! A uniform grid over a point set, for neighbour queries and the closest pair.
//!
//! Written here rather than taken from a k-d tree crate because the same bucketing is the broad
//! phase of the planner's separation certificate and of the simulator's neighbour search, and
//! because a grid whose cell size matches the query radius is the fastest structure for the
//! fixed-radius queries those need. Buckets are filled in index order, so every query visits
//! candidates in a deterministic order.

use crate::Vec3;
// The grid's lookups are the inner loop of the certificate's broad phase: a fast non-keyed
// hash (FxHash) instead of SipHash, since cell keys are not attacker-controlled.
use rustc_hash::FxHashMap as HashMap;

/// Integer coordinates of a grid cell.
pub type CellKey = [i64; 3];

/// A uniform grid of cubic cells over a fixed set of points.
#[derive(Debug, Clone)]
pub struct Grid {
    cell_m: f64,
    /// Where cell `[0, 0, 0]` starts.
    origin: Vec3,
    /// Point indices sorted by cell (by key, then by index).
    order: Vec<u32>,
    /// Where each occupied cell's points sit in `order`.
    index: CellIndex,
}

/// Cells whose bounding box holds at most this many cells per point (plus a constant) get a
/// dense table: a lookup is then an array index instead of a hash probe, the inner step of
/// every neighbour query. Sparser sets (a few points spread far apart) keep a hash map.
const DENSE_CELLS_PER_POINT: u128 = 8;
const DENSE_CELLS_EXTRA: u128 = 4096;

#[derive(Debug, Clone)]
enum CellIndex {
    /// For each occupied cell, the range of `order` holding its points.
    Hash(HashMap<CellKey, (u32, u32)>),
    /// Every cell of the box `lo ..= lo + dims − 1`, x-major: cell `c`'s points are
    /// `order[starts[c] .. starts[c + 1]]`.
    Dense {
        lo: CellKey,
        dims: [i64; 3],
        starts: Vec<u32>,
    },
}

impl Grid {
    /// Buckets `points` into cubes of edge `cell_m` metres (must be finite and > 0).
    pub fn build(points: &[Vec3], cell_m: f64) -> Self {
        Self::build_from(points, cell_m, Vec3::zeros())
    }

    /// [`Grid::build`] with cell `[0, 0, 0]` starting at `origin` instead of the world's
    /// origin: at the fleet's corner, a fleet flat in one axis lies in one layer of cells
    /// instead of straddling a border wherever it happens to fly.
    pub fn build_from(points: &[Vec3], cell_m: f64, origin: Vec3) -> Self {
        assert!(
            cell_m.is_finite() && cell_m > 0.0,
            "grid cell size must be positive and finite, got {cell_m}"
        );
        let keys: Vec<CellKey> = points.iter().map(|p| key_of(p, origin, cell_m)).collect();
        let mut lo = [i64::MAX; 3];
        let mut hi = [i64::MIN; 3];
        for k in &keys {
            for a in 0..3 {
                lo[a] = lo[a].min(k[a]);
                hi[a] = hi[a].max(k[a]);
            }
        }
        let dims = [0, 1, 2].map(|a| hi[a].saturating_sub(lo[a]).saturating_add(1).max(1));
        let total = dims.iter().map(|&d| d as u128).product::<u128>();
        if !keys.is_empty()
            && total <= DENSE_CELLS_PER_POINT * points.len() as u128 + DENSE_CELLS_EXTRA
        {
            // Counting sort by linear cell index: stable, so each cell lists its points in
            // index order, the same `order` as sorting by (key, index).
            let linear = |k: &CellKey| dense_slot(&lo, &dims, *k).unwrap_or(0);
            let mut starts = vec![0u32; total as usize + 1];
            for k in &keys {
                starts[linear(k) + 1] += 1;
            }
            for c in 0..total as usize {
                starts[c + 1] += starts[c];
            }
            let mut next = starts.clone();
            let mut order = vec![0u32; points.len()];
            for (i, k) in keys.iter().enumerate() {
                let c = linear(k);
                order[next[c] as usize] = i as u32;
                next[c] += 1;
            }
            return Grid {
                cell_m,
                origin,
                order,
                index: CellIndex::Dense { lo, dims, starts },
            };
        }
        let mut order: Vec<u32> = (0..points.len() as u32).collect();
        order.sort_by_key(|&i| (keys[i as usize], i));
        let mut cells = HashMap::default();
        cells.reserve(order.len() / 2);
        let mut start = 0usize;
        while start < order.len() {
            let k = keys[order[start] as usize];
            let mut end = start + 1;
            while end < order.len() && keys[order[end] as usize] == k {
                end += 1;
            }
            cells.insert(k, (start as u32, end as u32));
            start = end;
        }
        Grid {
            cell_m,
            origin,
            order,
            index: CellIndex::Hash(cells),
        }
    }

    /// Edge length of a cell (m).
    pub fn cell_m(&self) -> f64 {
        self.cell_m
    }

    /// The cell holding `p`.
    pub fn key(&self, p: &Vec3) -> CellKey {
        key_of(p, self.origin, self.cell_m)
    }

    /// Where cell `[0, 0, 0]` starts (m).
    pub fn origin(&self) -> Vec3 {
        self.origin
    }

    /// Indices of the points bucketed in cell `k`, in ascending order.
    #[inline]
    pub fn cell(&self, k: CellKey) -> &[u32] {
        &self.order[self.span(k)]
    }

    /// Every point index, sorted by cell: [`Grid::cell`] and [`Grid::occupied`] hand out
    /// slices of it, and [`Grid::span`] says where.
    pub fn order(&self) -> &[u32] {
        &self.order
    }

    /// Where cell `k`'s points sit in [`Grid::order`] (an empty range for an empty cell).
    #[inline]
    pub fn span(&self, k: CellKey) -> std::ops::Range<usize> {
        let range = match &self.index {
            CellIndex::Hash(cells) => cells.get(&k).copied(),
            CellIndex::Dense { lo, dims, starts } => {
                dense_slot(lo, dims, k).map(|c| (starts[c], starts[c + 1]))
            }
        };
        range.map_or(0..0, |(s, e)| s as usize..e as usize)
    }

    /// Number of occupied cells.
    fn occupied_count(&self) -> usize {
        match &self.index {
            CellIndex::Hash(cells) => cells.len(),
            // Never more than the points.
            CellIndex::Dense { .. } => self.order.len(),
        }
    }

    /// Calls `f` with the index of every point whose cell intersects the cube of half-width
    /// `radius` around `p`: a superset of the points within `radius` of `p`.
    pub fn for_each_candidate(&self, p: &Vec3, radius: f64, mut f: impl FnMut(usize)) {
        let lo = key_of(&p.add_scalar(-radius), self.origin, self.cell_m);
        let hi = key_of(&p.add_scalar(radius), self.origin, self.cell_m);
        let span = (0..3)
            .map(|i| (hi[i] - lo[i] + 1) as u128)
            .product::<u128>();
        if span as usize > self.occupied_count() {
            // The query box covers more cells than are occupied: walk the occupied ones.
            for (k, members) in self.occupied() {
                if (0..3).all(|i| k[i] >= lo[i] && k[i] <= hi[i]) {
                    for &j in members {
                        f(j as usize);
                    }
                }
            }
            return;
        }
        for x in lo[0]..=hi[0] {
            for y in lo[1]..=hi[1] {
                // One z-run of cells is contiguous in the dense table.
                if let CellIndex::Dense {
                    lo: l,
                    dims,
                    starts,
                } = &self.index
                {
                    let (z0, z1) = (lo[2].max(l[2]), hi[2].min(l[2] + dims[2] - 1));
                    if let (Some(a), Some(b)) = (
                        dense_slot(l, dims, [x, y, z0]),
                        dense_slot(l, dims, [x, y, z1]),
                    ) && a <= b
                    {
                        for &j in &self.order[starts[a] as usize..starts[b + 1] as usize] {
                            f(j as usize);
                        }
                    }
                    continue;
                }
                for z in lo[2]..=hi[2] {
                    for &j in self.cell([x, y, z]) {
                        f(j as usize);
                    }
                }
            }
        }
    }

    /// Calls `f(i, j)` once for every pair of points in the same or in neighbouring cells
    /// (each cell with itself and its 13 neighbours that come after it): every pair closer
    /// than one cell edge, and some farther. Order: by occupied cell, in no particular order.
    pub fn for_each_neighbour_pair(&self, mut f: impl FnMut(u32, u32)) {
        for (k, members) in self.occupied() {
            for (x, &i) in members.iter().enumerate() {
                for &j in &members[x + 1..] {
                    f(i, j);
                }
            }
            for off in FORWARD {
                let other = self.cell([k[0] + off[0], k[1] + off[1], k[2] + off[2]]);
                for &i in members {
                    for &j in other {
                        f(i, j);
                    }
                }
            }
        }
    }

    /// Occupied cells, in no particular order.
    pub fn occupied(&self) -> Box<dyn Iterator<Item = (CellKey, &[u32])> + '_> {
        match &self.index {
            CellIndex::Hash(cells) => Box::new(
                cells
                    .iter()
                    .map(|(k, &(s, e))| (*k, &self.order[s as usize..e as usize])),
            ),
            CellIndex::Dense { lo, dims, starts } => {
                let (lo, dims) = (*lo, *dims);
                Box::new(
                    starts
                        .windows(2)
                        .enumerate()
                        .filter(|(_, w)| w[0] < w[1])
                        .map(move |(c, w)| {
                            let c = c as i64;
                            let z = c % dims[2];
                            let y = (c / dims[2]) % dims[1];
                            let x = c / (dims[2] * dims[1]);
                            (
                                [lo[0] + x, lo[1] + y, lo[2] + z],
                                &self.order[w[0] as usize..w[1] as usize],
                            )
                        }),
                )
            }
        }
    }
}

/// Where cell `k` sits in a dense table over `lo ..= lo + dims − 1` (x-major), if inside.
#[inline]
fn dense_slot(lo: &CellKey, dims: &[i64; 3], k: CellKey) -> Option<usize> {
    let (x, y, z) = (k[0] - lo[0], k[1] - lo[1], k[2] - lo[2]);
    if x < 0 || y < 0 || z < 0 || x >= dims[0] || y >= dims[1] || z >= dims[2] {
        return None;
    }
    Some(((x * dims[1] + y) * dims[2] + z) as usize)
}

/// Cell coordinates are clamped to ±2⁶⁰ so that a neighbour's key (±1) and a span of keys
/// never overflow, however far a point lies in cells: clamped points share the outermost
/// cells, which only makes the neighbour sets larger (they are supersets by contract).
pub const KEY_LIMIT: f64 = (1u64 << 60) as f64;

/// The cell coordinate of `x` for cells of edge `cell`, clamped to ±[`KEY_LIMIT`].
pub fn cell_coordinate(x: f64, cell: f64) -> i64 {
    (x / cell).floor().clamp(-KEY_LIMIT, KEY_LIMIT) as i64
}

fn key_of(p: &Vec3, origin: Vec3, cell_m: f64) -> CellKey {
    // With the origin at zero, `p − 0` is `p` exactly: the same cells as before origins.
    let d = p - origin;
    [
        cell_coordinate(d.x, cell_m),
        cell_coordinate(d.y, cell_m),
        cell_coordinate(d.z, cell_m),
    ]
}

/// The two closest points of a set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosestPair {
    /// Their distance (m).
    pub distance_m: f64,
    /// The smaller index of the pair.
    pub a: usize,
    /// The larger index of the pair.
    pub b: usize,
}

/// The exact closest pair of `points` (ties broken by the smallest `(a, b)`), or `None` when
/// there are fewer than two points. Expected cost near `O(n)` for spread-out sets.
///
/// The grid's cell size starts at an estimate of the typical spacing (or, when smaller, the
/// closest distance between neighbours along the longest axis) and doubles until some pair
/// shares neighbouring cells; the best pair found then is exact, because any closer pair is
/// within one cell of each other.
pub fn closest_pair(points: &[Vec3]) -> Option<ClosestPair> {
    let n = points.len();
    if n < 2 {
        return None;
    }
    let bounds = crate::Aabb::from_points(points)?;
    let diag = bounds.diagonal();
    if !(diag.is_finite()) {
        return None;
    }
    if diag == 0.0 {
        return Some(ClosestPair {
            distance_m: 0.0,
            a: 0,
            b: 1,
        });
    }
    // The typical spacing of n points spread over the box's largest face.
    let s = bounds.size();
    let mut dims = [s.x, s.y, s.z];
    dims.sort_by(|a, b| b.total_cmp(a));
    // ... or through its volume, for solid sets: the larger estimate is the nearer one (a
    // cell much smaller than the spacing finds no pair and costs a rebuild).
    // (Both written relative to the largest side, so that huge coordinates do not overflow.)
    let (d0, n) = (dims[0], n as f64);
    let by_face = d0 * ((dims[1] / d0).max(1e-6) / n).sqrt();
    let by_volume = d0 * ((dims[1] / d0) * (dims[2] / d0) / n).cbrt();
    // An upper bound on the closest distance from the points themselves: neighbours in order
    // along the box's longest axis. Never larger than the true closest pair's cell needs, and
    // not fooled by one point far from the rest (which spreads the box, and so the estimate,
    // over empty space: every point of the bulk would share a few cells).
    let axis = (0..3).max_by(|&a, &b| s[a].total_cmp(&s[b])).unwrap_or(0);
    let mut order: Vec<u32> = (0..points.len() as u32).collect();
    order.sort_unstable_by(|&i, &j| points[i as usize][axis].total_cmp(&points[j as usize][axis]));
    let upper = order
        .windows(2)
        .map(|w| (points[w[0] as usize] - points[w[1] as usize]).norm())
        .fold(f64::INFINITY, f64::min);
    let mut cell = by_face.max(by_volume).min(upper).max(diag * 1e-9);
    loop {
        // At the last size, cells start at the box's corner: a cell as wide as the whole box
        // then puts every pair in neighbouring cells. (From the world's origin it need not:
        // points at −1e-16 and 3 in cells of 3 fall in cells −1 and 1, and the doubling,
        // capped at the box, never ended.)
        let grid = if cell >= diag {
            Grid::build_from(points, cell, bounds.min)
        } else {
            Grid::build(points, cell)
        };
        let mut best: Option<ClosestPair> = None;
        let mut consider = |i: u32, j: u32| {
            let (i, j) = (i.min(j), i.max(j));
            let d = (points[i as usize] - points[j as usize]).norm();
            let cand = ClosestPair {
                distance_m: d,
                a: i as usize,
                b: j as usize,
            };
            best = Some(match best {
                None => cand,
                Some(b) => better(b, cand),
            });
        };
        grid.for_each_neighbour_pair(&mut consider);
        if let Some(b) = best
            && b.distance_m <= cell
        {
            return Some(b);
        }
        cell = (cell * 2.0).min(diag);
    }
}

/// The 13 neighbour offsets lexicographically after `(0, 0, 0)`: with the cell itself, every
/// pair of neighbouring cells once.
const FORWARD: [[i64; 3]; 13] = {
    let mut out = [[0i64; 3]; 13];
    let mut k = 0;
    let mut dx = -1;
    while dx <= 1 {
        let mut dy = -1;
        while dy <= 1 {
            let mut dz = -1;
            while dz <= 1 {
                if dx > 0 || (dx == 0 && (dy > 0 || (dy == 0 && dz > 0))) {
                    out[k] = [dx, dy, dz];
                    k += 1;
                }
                dz += 1;
            }
            dy += 1;
        }
        dx += 1;
    }
    out
};

fn better(x: ClosestPair, y: ClosestPair) -> ClosestPair {
    if (y.distance_m, y.a, y.b) < (x.distance_m, x.a, x.b) {
        y
    } else {
        x
    }
}

/// The closest pair by checking every pair: `O(n²)`, for tests and tiny sets.
pub fn closest_pair_brute(points: &[Vec3]) -> Option<ClosestPair> {
    let mut best: Option<ClosestPair> = None;
    for i in 0..points.len() {
        for j in i + 1..points.len() {
            let cand = ClosestPair {
                distance_m: (points[i] - points[j]).norm(),
                a: i,
                b: j,
            };
            best = Some(match best {
                None => cand,
                Some(b) => better(b, cand),
            });
        }
    }
    best
}

/// The smallest distance between two points of the set, `+∞` for fewer than two points.
pub fn min_spacing(points: &[Vec3]) -> f64 {
    closest_pair(points).map_or(f64::INFINITY, |c| c.distance_m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn pts() -> impl Strategy<Value = Vec<Vec3>> {
        prop::collection::vec(
            (
                -50.0..50.0f64,
                -50.0..50.0f64,
                prop_oneof![Just(0.0), -5.0..5.0f64],
            )
                .prop_map(|(x, y, z)| Vec3::new(x, y, z)),
            0..120,
        )
    }

    #[test]
    fn one_far_point_does_not_hide_the_closest_pair_of_the_bulk() {
        // A 30 × 30 grid 2.9 m apart with one point 5 km away and one pair 1 m apart.
        let mut p: Vec<Vec3> = (0..900)
            .map(|i| Vec3::new(2.9 * (i % 30) as f64, 2.9 * (i / 30) as f64, 20.0))
            .collect();
        p.push(Vec3::new(5000.0, 5000.0, 20.0));
        p[437].x += 1.9;
        let fast = closest_pair(&p).unwrap();
        assert_eq!(Some(fast), closest_pair_brute(&p));
        assert_eq!((fast.a, fast.b), (437, 438));
        assert!((fast.distance_m - 1.0).abs() < 1e-9);
    }

    proptest! {
        #[test]
        fn grid_closest_pair_matches_brute_force(p in pts()) {
            let fast = closest_pair(&p);
            let slow = closest_pair_brute(&p);
            match (fast, slow) {
                (None, None) => {}
                (Some(f), Some(s)) => prop_assert!((f.distance_m - s.distance_m).abs() < 1e-12),
                other => prop_assert!(false, "mismatch {other:?}"),
            }
        }

        #[test]
        fn candidates_cover_the_ball(
            p in pts(),
            r in 0.1..30.0f64,
            cell in 0.5..20.0f64,
            origin in (-50.0..50.0f64, -50.0..50.0f64, -50.0..50.0f64),
        ) {
            prop_assume!(!p.is_empty());
            let origin = Vec3::new(origin.0, origin.1, origin.2);
            for g in [Grid::build(&p, cell), Grid::build_from(&p, cell, origin)] {
                let q = p[0];
                let mut seen = vec![false; p.len()];
                g.for_each_candidate(&q, r, |j| seen[j] = true);
                for (j, pj) in p.iter().enumerate() {
                    if (pj - q).norm() <= r {
                        prop_assert!(seen[j]);
                    }
                    // Every point sits in the cell its key names, from the grid's origin.
                    let k = g.key(pj);
                    prop_assert!(g.cell(k).contains(&(j as u32)));
                    for a in 0..3 {
                        let low = g.origin()[a] + k[a] as f64 * cell;
                        prop_assert!(pj[a] >= low - 1e-9 && pj[a] < low + cell + 1e-9);
                    }
                }
            }
        }
    }

    #[test]
    fn dense_and_hashed_grids_agree() {
        // A compact lattice gets the dense table; the same points plus one far outlier a hash
        // map. Same cells, same order, same candidates, same neighbour pairs.
        let pts: Vec<Vec3> = (0..500)
            .map(|i| {
                Vec3::new(
                    (i % 10) as f64 * 1.3,
                    ((i / 10) % 10) as f64 * 0.7,
                    (i / 100) as f64,
                )
            })
            .collect();
        let mut far = pts.clone();
        far.push(Vec3::new(1e7, -1e7, 3e6));
        let (d, h) = (Grid::build(&pts, 1.1), Grid::build(&far, 1.1));
        assert!(matches!(d.index, CellIndex::Dense { .. }));
        assert!(matches!(h.index, CellIndex::Hash(_)));
        for p in &pts {
            let k = d.key(p);
            assert_eq!(d.cell(k), h.cell(k));
            let (mut a, mut b) = (Vec::new(), Vec::new());
            d.for_each_candidate(p, 2.5, |j| a.push(j));
            h.for_each_candidate(p, 2.5, |j| b.push(j));
            b.retain(|&j| j < pts.len());
            a.sort_unstable();
            b.sort_unstable();
            assert_eq!(a, b);
        }
        let pairs = |g: &Grid| {
            let mut v = Vec::new();
            g.for_each_neighbour_pair(|i, j| v.push((i.min(j), i.max(j))));
            v.sort_unstable();
            v
        };
        assert_eq!(pairs(&d), pairs(&h));
        let mut cells: Vec<_> = d.occupied().map(|(k, m)| (k, m.to_vec())).collect();
        let mut hashed: Vec<_> = h.occupied().map(|(k, m)| (k, m.to_vec())).collect();
        hashed.retain(|(_, m)| m[0] < pts.len() as u32);
        cells.sort();
        hashed.sort();
        assert_eq!(cells, hashed);
    }

    #[test]
    fn huge_coordinates_find_their_pair() {
        // A sphere of radius 1.5e146 (a fuzzed show command): spacing near 1e146, squares
        // still finite.
        for n in [2usize, 3, 5, 20, 100] {
            let pts: Vec<Vec3> = (0..n)
                .map(|i| {
                    let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
                    let r = (1.0 - z * z).sqrt();
                    let a = i as f64 * 2.399963;
                    Vec3::new(r * a.cos(), r * a.sin(), z) * 1.4597417090278656e146
                })
                .collect();
            let fast = closest_pair(&pts).unwrap();
            let slow = closest_pair_brute(&pts).unwrap();
            assert_eq!(fast.distance_m, slow.distance_m, "n = {n}");
        }
    }

    #[test]
    fn duplicates_and_collinear() {
        let p = vec![Vec3::zeros(); 3];
        assert_eq!(closest_pair(&p).unwrap().distance_m, 0.0);
        // Two points straddling the world's origin by a hair, a whole box apart: the last,
        // box-wide cells must hold them as neighbours (this once looped forever).
        let straddle = [Vec3::new(-1e-16, 0.0, 0.0), Vec3::new(3.0, 0.0, 0.0)];
        assert_eq!(closest_pair(&straddle).unwrap().distance_m, 3.0);
        let line: Vec<Vec3> = (0..1000)
            .map(|i| Vec3::new(i as f64 * 0.5, 0.0, 0.0))
            .collect();
        assert!((min_spacing(&line) - 0.5).abs() < 1e-12);
        assert_eq!(min_spacing(&line[..1]), f64::INFINITY);
    }
}
