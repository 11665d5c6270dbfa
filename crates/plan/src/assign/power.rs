//! Threshold queries on weighted points: is there a drone `j` with `|g − s_j|² − v_j < t`?
//!
//! This is the assignment certificate's inner question for squared distances (a row is dual
//! feasible when no drone undercuts its potential), asked for every row in every round. A
//! nearest-neighbour query in the 4-D lifted space answers it too, but it must find the exact
//! minimum, and the lifted coordinate `√(max v − v_j)` makes its search balls wide when the
//! potentials spread (long transports). Here a k-d tree over the 3-D positions keeps, per node,
//! the largest weight below it (refreshed in `O(n)` when the potentials change), so a node is
//! skipped as soon as `dist²(g, box) − max v ≥ t`, and the search stops at the first point
//! under the threshold. Hand-written because the bound needs the per-node weight maximum,
//! which no k-d tree crate keeps.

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
    /// Weights in tree order, and each node's largest.
    w: Vec<f64>,
    wmax: Vec<f64>,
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
        }
    }

    /// Replaces the weights (`v[j]` for point `j`).
    pub fn set_weights(&mut self, v: &[f64]) {
        for (k, &i) in self.perm.iter().enumerate() {
            self.w[k] = v[i as usize];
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
        if self.nodes.is_empty() {
            return false;
        }
        let q = [g.x, g.y, g.z];
        let mut stack: Vec<u32> = Vec::with_capacity(64);
        stack.push(0);
        while let Some(n) = stack.pop() {
            let n = n as usize;
            let node = &self.nodes[n];
            if box_dist2(&q, &node.lo, &node.hi) - self.wmax[n] >= t {
                continue;
            }
            if node.left == 0 {
                for k in node.start as usize..node.end as usize {
                    let p = &self.xyz[k];
                    let (dx, dy, dz) = (q[0] - p[0], q[1] - p[1], q[2] - p[2]);
                    if dx * dx + dy * dy + dz * dz - self.w[k] < t {
                        return true;
                    }
                }
                continue;
            }
            // Nearer child last, so it is searched first.
            let (l, r) = (node.left as usize, node.right as usize);
            let dl = box_dist2(&q, &self.nodes[l].lo, &self.nodes[l].hi) - self.wmax[l];
            let dr = box_dist2(&q, &self.nodes[r].lo, &self.nodes[r].hi) - self.wmax[r];
            if dl <= dr {
                stack.push(r as u32);
                stack.push(l as u32);
            } else {
                stack.push(l as u32);
                stack.push(r as u32);
            }
        }
        false
    }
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
        /// Same answer as checking every point, for thresholds around the true minimum.
        #[test]
        fn threshold_queries_match_brute_force(
            pts in proptest::collection::vec((-20.0f64..20.0, -20.0f64..20.0, -3.0f64..3.0), 1..200),
            ws in proptest::collection::vec(-50.0f64..0.0, 200),
            qs in proptest::collection::vec((-25.0f64..25.0, -25.0f64..25.0, -5.0f64..5.0, -1.0f64..1.0), 1..20),
        ) {
            let points: Vec<Vec3> = pts.iter().map(|&(x, y, z)| Vec3::new(x, y, z)).collect();
            let v = &ws[..points.len()];
            let mut tree = PowerTree::new(&points);
            tree.set_weights(v);
            for &(x, y, z, off) in &qs {
                let g = Vec3::new(x, y, z);
                let best = points
                    .iter()
                    .zip(v)
                    .map(|(s, w)| (g - s).norm_squared() - w)
                    .fold(f64::INFINITY, f64::min);
                for t in [best + off, best, best + 1e-9, best - 1e-9] {
                    prop_assert_eq!(tree.any_below(&g, t), best < t, "t = {}, best = {}", t, best);
                }
            }
        }
    }
}
