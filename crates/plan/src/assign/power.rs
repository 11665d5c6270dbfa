//! Queries on weighted points: is there a drone `j` with `|g − s_j|² − v_j < t`, and which
//! `k` drones have the smallest `|g − s_j|² − v_j`?
//!
//! These are the assignment's inner questions for squared distances (a row is dual feasible
//! when no drone undercuts its potential; a slot's likely partners are the drones cheapest in
//! reduced cost), asked for every row. A nearest-neighbour query in a 4-D space lifted by
//! `√(max v − v_j)` answers them too, but the lifted coordinate makes its search balls wide
//! when the potentials spread (long transports). Here a k-d tree over the 3-D positions keeps,
//! per node, the largest weight below it (refreshed in `O(n)` when the potentials change), with
//! the weights' best quadratic fit moved into the query point (see [`PowerTree`]), so a node
//! is skipped as soon as its bound cannot beat the threshold or the current `k`-th value.
//! Hand-written because the bound needs the per-node weight maximum, which no k-d tree crate
//! keeps (the commit that introduced it has the figures against kiddo's lifted and plain
//! trees). With zero weights it is a plain k-d tree: the bottleneck assignment's nearest and
//! radius queries use it too, so the planner has one k-d tree.

use aeroswarm_types::Vec3;

/// Points per leaf.
const LEAF: usize = 16;

#[derive(Debug, Clone)]
struct Node {
    lo: [f64; 3],
    hi: [f64; 3],
    /// The node's points: `perm[start..end]`.
    start: u32,
    end: u32,
    /// Children (0 for a leaf: the root is never a child).
    left: u32,
    right: u32,
}

/// A k-d tree over fixed positions with weights that can be replaced.
#[derive(Debug, Clone)]
pub struct PowerTree {
    nodes: Vec<Node>,
    /// Point coordinates in tree order.
    xyz: Vec<[f64; 3]>,
    /// Original index of each point in tree order.
    perm: Vec<u32>,
    /// Weights in tree order less their affine fit, and each node's largest.
    w: Vec<f64>,
    wmax: Vec<f64>,
    /// The fit `v_j ≈ (1 − beta)·|s_j|² + 2·shift·s_j + offset`. A transport's potentials grow
    /// almost linearly across the drones, and curve where it shrinks or grows the formation,
    /// so a node's largest raw weight says little about its points and the bounds would be
    /// loose. Since `|g − s|² − v = beta·|s − q|² − r − K` with `q = (g + shift)/beta`,
    /// `K = |g + shift|²/beta − |g|² + offset` and `r` the fit's residual, queries run at `q`
    /// on the residual weights with every squared distance times `beta > 0`: exact for any
    /// fit, and the bounds stay tight.
    beta: f64,
    shift: [f64; 3],
    offset: f64,
}

impl PowerTree {
    /// A tree over `points` (all weights 0 until [`PowerTree::set_weights`]).
    pub fn new(points: &[Vec3]) -> Self {
        let mut perm: Vec<u32> = (0..points.len() as u32).collect();
        let mut nodes = Vec::with_capacity(2 * points.len() / LEAF + 2);
        if !points.is_empty() {
            build(points, &mut perm, 0, points.len(), &mut nodes);
        }
        let xyz = perm
            .iter()
            .map(|&i| {
                let p = points[i as usize];
                [p.x, p.y, p.z]
            })
            .collect();
        let n = points.len();
        PowerTree {
            wmax: vec![0.0; nodes.len()],
            nodes,
            xyz,
            perm,
            w: vec![0.0; n],
            beta: 1.0,
            shift: [0.0; 3],
            offset: 0.0,
        }
    }

    /// Replaces the weights (`v[j]` for point `j`).
    pub fn set_weights(&mut self, v: &[f64]) {
        let (beta, shift, offset) = quadratic_fit(&self.xyz, &self.perm, v);
        (self.beta, self.shift, self.offset) = (beta, shift, offset);
        for (k, &i) in self.perm.iter().enumerate() {
            let p = &self.xyz[k];
            let fit = (1.0 - beta) * (p[0] * p[0] + p[1] * p[1] + p[2] * p[2])
                + 2.0 * (shift[0] * p[0] + shift[1] * p[1] + shift[2] * p[2])
                + offset;
            self.w[k] = v[i as usize] - fit;
        }
        // Children come after their parent: fill from the back.
        for n in (0..self.nodes.len()).rev() {
            let node = &self.nodes[n];
            self.wmax[n] = if node.left == 0 {
                self.w[node.start as usize..node.end as usize]
                    .iter()
                    .copied()
                    .fold(f64::NEG_INFINITY, f64::max)
            } else {
                self.wmax[node.left as usize].max(self.wmax[node.right as usize])
            };
        }
    }

    /// Whether some point `j` has `|g − s_j|² − v_j < t`.
    pub fn any_below(&self, g: &Vec3, t: f64) -> bool {
        let mut found = false;
        self.visit_below(g, t, &mut |_| {
            found = true;
            false
        });
        found
    }

    /// Every point `j` with `|g − s_j|² − v_j < t`, appended to `out` (original indices, in no
    /// particular order). With all weights 0 this is the points strictly within `√t` of `g`.
    pub fn all_below(&self, g: &Vec3, t: f64, out: &mut Vec<u32>) {
        self.visit_below(g, t, &mut |j| {
            out.push(j);
            true
        });
    }

    /// Calls `each(j)` for the points `j` with `|g − s_j|² − v_j < t`, nearest subtrees first,
    /// until it returns false.
    fn visit_below(&self, g: &Vec3, t: f64, each: &mut dyn FnMut(u32) -> bool) {
        if self.nodes.is_empty() {
            return;
        }
        let (q, k) = self.moved(g);
        let t = t + k;
        let mut stack: Vec<(f64, u32)> = Vec::with_capacity(64);
        stack.push((f64::NEG_INFINITY, 0));
        while let Some((bound, n)) = stack.pop() {
            if bound >= t {
                continue;
            }
            let node = &self.nodes[n as usize];
            if node.left == 0 {
                for k in node.start as usize..node.end as usize {
                    let p = &self.xyz[k];
                    let (dx, dy, dz) = (q[0] - p[0], q[1] - p[1], q[2] - p[2]);
                    if self.beta * (dx * dx + dy * dy + dz * dz) - self.w[k] < t
                        && !each(self.perm[k])
                    {
                        return;
                    }
                }
                continue;
            }
            // Nearer child last, so it is searched first.
            self.push_children(&q, node, &mut stack);
        }
    }
}

impl PowerTree {
    /// The `k` points with the smallest `|g − s_j|² − v_j`, as `(value, j)` in increasing
    /// order (ties by index), into `out` (cleared first). With all weights 0 this is the `k`
    /// nearest neighbours. A node is skipped once `dist²(g, box) − max v` cannot beat the
    /// current `k`-th value.
    pub fn k_best(&self, g: &Vec3, k: usize, out: &mut Vec<(f64, u32)>) {
        out.clear();
        if self.nodes.is_empty() || k == 0 {
            return;
        }
        let (q, lifted_by) = self.moved(g);
        let k_best = k;
        let worse = |a: &(f64, u32), b: &(f64, u32)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
        let mut stack: Vec<(f64, u32)> = Vec::with_capacity(64);
        stack.push((f64::NEG_INFINITY, 0));
        while let Some((bound, n)) = stack.pop() {
            if out.len() == k_best && bound > out[k_best - 1].0 {
                continue;
            }
            let n = n as usize;
            let node = &self.nodes[n];
            if node.left == 0 {
                for i in node.start as usize..node.end as usize {
                    let p = &self.xyz[i];
                    let (dx, dy, dz) = (q[0] - p[0], q[1] - p[1], q[2] - p[2]);
                    let e = (
                        self.beta * (dx * dx + dy * dy + dz * dz) - self.w[i],
                        self.perm[i],
                    );
                    if out.len() == k_best {
                        if worse(&e, &out[k_best - 1]).is_ge() {
                            continue;
                        }
                        out.pop();
                    }
                    let at = out.partition_point(|x| worse(x, &e).is_lt());
                    out.insert(at, e);
                }
                continue;
            }
            self.push_children(&q, node, &mut stack);
        }
        for e in out.iter_mut() {
            e.0 -= lifted_by;
        }
    }

    /// Pushes an inner node's children with their bounds, the nearer last so that it is
    /// searched first.
    fn push_children(&self, q: &[f64; 3], node: &Node, stack: &mut Vec<(f64, u32)>) {
        let bound = |c: usize| {
            self.beta * box_dist2(q, &self.nodes[c].lo, &self.nodes[c].hi) - self.wmax[c]
        };
        let (l, r) = (node.left, node.right);
        let (dl, dr) = (bound(l as usize), bound(r as usize));
        if dl <= dr {
            stack.push((dr, r));
            stack.push((dl, l));
        } else {
            stack.push((dl, l));
            stack.push((dr, r));
        }
    }

    /// The query point moved by the fit, and the constant `K` the residual values exceed the
    /// true ones by.
    fn moved(&self, g: &Vec3) -> ([f64; 3], f64) {
        let (b, d) = (self.beta, self.shift);
        let h = [g.x + d[0], g.y + d[1], g.z + d[2]];
        let k = (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]) / b - g.norm_squared() + self.offset;
        ([h[0] / b, h[1] / b, h[2] / b], k)
    }
}

/// A fit `v_j ≈ α·|s_j|² + 2·shift·s_j + offset` over the points (`xyz` in tree order, `perm`
/// to the original index), as `(beta = 1 − α, shift, offset)`. Two least-squares fits are
/// tried, with and without the `|s|²` term (`α` kept ≤ 0.9 so that `beta` stays well above 0),
/// and the one whose residuals spread least relative to `beta` is kept: on a sphere `|s|²` is
/// nearly constant, and a free `α` there would only weaken the distance term. Any fit is exact;
/// only the bounds' tightness depends on it.
fn quadratic_fit(xyz: &[[f64; 3]], perm: &[u32], v: &[f64]) -> (f64, [f64; 3], f64) {
    let n = xyz.len();
    let none = (1.0, [0.0; 3], 0.0);
    if n < 5 {
        return none;
    }
    let mut c = [0.0; 3];
    for p in xyz {
        for a in 0..3 {
            c[a] += p[a] / n as f64;
        }
    }
    // Centred features (|s̃|², s̃, 1) for conditioning.
    let centred = |p: &[f64; 3]| [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
    let mut a = nalgebra::SMatrix::<f64, 5, 5>::zeros();
    let mut b = nalgebra::SVector::<f64, 5>::zeros();
    for (k, p) in xyz.iter().enumerate() {
        let s = centred(p);
        let f = nalgebra::SVector::<f64, 5>::new(
            s[0] * s[0] + s[1] * s[1] + s[2] * s[2],
            s[0],
            s[1],
            s[2],
            1.0,
        );
        a += f * f.transpose();
        b += f * v[perm[k] as usize];
    }
    let solve = |with_square: bool| -> Option<[f64; 5]> {
        let x: Vec<f64> = if with_square {
            let eps = 1e-12 * a.trace().max(f64::MIN_POSITIVE);
            (a.pseudo_inverse(eps).ok()? * b).iter().copied().collect()
        } else {
            let a4 = a.fixed_view::<4, 4>(1, 1).into_owned();
            let b4 = b.fixed_rows::<4>(1).into_owned();
            let eps = 1e-12 * a4.trace().max(f64::MIN_POSITIVE);
            std::iter::once(0.0)
                .chain((a4.pseudo_inverse(eps).ok()? * b4).iter().copied())
                .collect()
        };
        x.iter()
            .all(|e| e.is_finite())
            .then(|| [x[0].clamp(-1.0, 0.9), x[1], x[2], x[3], x[4]])
    };
    // Spread of the residuals over beta (how loose the node bounds are).
    let looseness = |x: &[f64; 5]| {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for (k, p) in xyz.iter().enumerate() {
            let s = centred(p);
            let fit = x[0] * (s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
                + x[1] * s[0]
                + x[2] * s[1]
                + x[3] * s[2]
                + x[4];
            let r = v[perm[k] as usize] - fit;
            lo = lo.min(r);
            hi = hi.max(r);
        }
        (hi - lo) / (1.0 - x[0])
    };
    let best = [solve(true), solve(false)]
        .into_iter()
        .flatten()
        .min_by(|x, y| looseness(x).total_cmp(&looseness(y)));
    let Some([alpha, l0, l1, l2, m]) = best else {
        return none;
    };
    // v ≈ α|s − c|² + l·(s − c) + m = α|s|² + (l − 2αc)·s + (α|c|² − l·c + m).
    let l = [l0, l1, l2];
    let shift = [
        (l[0] - 2.0 * alpha * c[0]) / 2.0,
        (l[1] - 2.0 * alpha * c[1]) / 2.0,
        (l[2] - 2.0 * alpha * c[2]) / 2.0,
    ];
    let cc = c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
    let offset = alpha * cc - (l[0] * c[0] + l[1] * c[1] + l[2] * c[2]) + m;
    (1.0 - alpha, shift, offset)
}

fn box_dist2(q: &[f64; 3], lo: &[f64; 3], hi: &[f64; 3]) -> f64 {
    let mut d = 0.0;
    for a in 0..3 {
        let e = (lo[a] - q[a]).max(q[a] - hi[a]).max(0.0);
        d += e * e;
    }
    d
}

/// Builds the node over `perm[start..end]` and its subtree; returns its index.
fn build(
    points: &[Vec3],
    perm: &mut [u32],
    start: usize,
    end: usize,
    nodes: &mut Vec<Node>,
) -> u32 {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for &i in &perm[start..end] {
        let p = points[i as usize];
        for (a, c) in [p.x, p.y, p.z].into_iter().enumerate() {
            lo[a] = lo[a].min(c);
            hi[a] = hi[a].max(c);
        }
    }
    let me = nodes.len();
    nodes.push(Node {
        lo,
        hi,
        start: start as u32,
        end: end as u32,
        left: 0,
        right: 0,
    });
    if end - start > LEAF {
        // Split at the median of the widest axis.
        let axis = (0..3)
            .max_by(|&a, &b| (hi[a] - lo[a]).total_cmp(&(hi[b] - lo[b])))
            .unwrap_or(0);
        let mid = start + (end - start) / 2;
        let coord = |i: &u32| {
            let p = points[*i as usize];
            [p.x, p.y, p.z][axis]
        };
        perm[start..end].select_nth_unstable_by(mid - start, |a, b| {
            coord(a).total_cmp(&coord(b)).then(a.cmp(b))
        });
        let left = build(points, perm, start, mid, nodes);
        let right = build(points, perm, mid, end, nodes);
        nodes[me].left = left;
        nodes[me].right = right;
    }
    me as u32
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        /// Same answers as checking every point, for thresholds around the true minimum and
        /// for the `k` best, with weights that are nearly quadratic (as a transport's
        /// potentials are, curved more than the fit may take or less) or not at all, and on
        /// flat sets.
        #[test]
        fn queries_match_brute_force(
            pts in proptest::collection::vec((-20.0f64..20.0, -20.0f64..20.0, -3.0f64..3.0), 1..200),
            ws in proptest::collection::vec(-50.0f64..0.0, 200),
            slope in (-30.0f64..30.0, -30.0f64..30.0, -30.0f64..30.0),
            curve in -0.5f64..1.5,
            flat in any::<bool>(),
            qs in proptest::collection::vec((-25.0f64..25.0, -25.0f64..25.0, -5.0f64..5.0, -1.0f64..1.0), 1..20),
        ) {
            let points: Vec<Vec3> = pts
                .iter()
                .map(|&(x, y, z)| Vec3::new(x, y, if flat { 1.0 } else { z }))
                .collect();
            let v: Vec<f64> = points
                .iter()
                .zip(&ws)
                .map(|(p, w)| w + curve * p.norm_squared() + slope.0 * p.x + slope.1 * p.y + slope.2 * p.z)
                .collect();
            let mut tree = PowerTree::new(&points);
            tree.set_weights(&v);
            let mut out = Vec::new();
            for &(x, y, z, off) in &qs {
                let g = Vec3::new(x, y, z);
                let value = |j: usize| (g - points[j]).norm_squared() - v[j];
                let mut all: Vec<f64> = (0..points.len()).map(value).collect();
                all.sort_by(f64::total_cmp);
                let best = all[0];
                let slack = 1e-9 * (1.0 + best.abs());
                for t in [best + off, best + 2.0 * slack, best - 2.0 * slack] {
                    prop_assert_eq!(tree.any_below(&g, t), best < t, "t = {}, best = {}", t, best);
                }
                // Every point below a threshold, none missed and none extra (away from ties).
                let t = best + 10.0 * off.abs() + 1.0;
                let mut below = Vec::new();
                tree.all_below(&g, t, &mut below);
                below.sort_unstable();
                let want: Vec<u32> = (0..points.len() as u32)
                    .filter(|&j| value(j as usize) < t - slack)
                    .collect();
                prop_assert!(want.iter().all(|j| below.binary_search(j).is_ok()), "missed some of {:?}", want);
                prop_assert!(below.iter().all(|&j| value(j as usize) < t + slack), "{:?}", below);
                for k in [1usize, 5, 48, 300] {
                    tree.k_best(&g, k, &mut out);
                    let k = k.min(points.len());
                    prop_assert_eq!(out.len(), k);
                    // Distinct points, each reported with its value, none worse than the k-th.
                    let mut ids: Vec<u32> = out.iter().map(|e| e.1).collect();
                    ids.sort_unstable();
                    ids.dedup();
                    prop_assert_eq!(ids.len(), k);
                    for &(val, j) in &out {
                        prop_assert!((val - value(j as usize)).abs() <= slack, "{} vs {}", val, value(j as usize));
                        prop_assert!(value(j as usize) <= all[k - 1] + slack);
                    }
                }
            }
        }
    }
}
