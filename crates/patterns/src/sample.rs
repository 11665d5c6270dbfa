//! Even sampling of curves by arc length.
//!
//! Curves arrive as polylines (dense for smooth curves, exact for polygons). Points are placed at
//! equal arc length, so spacing along the curve is even however the curve was parameterised:
//! the seed's heart, sampled at equal parameter steps, bunches points at the cusp.

use aeroswarm_types::Vec3;

/// Total length of a polyline (closed: including the segment back to the start).
pub fn polyline_length(vertices: &[Vec3], closed: bool) -> f64 {
    let open: f64 = vertices.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    if closed && vertices.len() > 1 {
        open + (vertices[0] - vertices[vertices.len() - 1]).norm()
    } else {
        open
    }
}

/// The points at the given arc-length positions along a polyline. `stations` must be sorted and
/// within `[0, length]`.
fn at_stations(vertices: &[Vec3], closed: bool, stations: &[f64]) -> Vec<Vec3> {
    let mut seg_vertices: Vec<Vec3> = vertices.to_vec();
    if closed && !vertices.is_empty() {
        seg_vertices.push(vertices[0]);
    }
    let mut out = Vec::with_capacity(stations.len());
    let mut seg = 0usize;
    let mut seg_start = 0.0;
    for &s in stations {
        while seg + 1 < seg_vertices.len() - 1 {
            let len = (seg_vertices[seg + 1] - seg_vertices[seg]).norm();
            if seg_start + len >= s {
                break;
            }
            seg_start += len;
            seg += 1;
        }
        if seg_vertices.len() == 1 {
            out.push(seg_vertices[0]);
            continue;
        }
        let a = seg_vertices[seg];
        let b = seg_vertices[seg + 1];
        let len = (b - a).norm();
        let f = if len > 0.0 {
            ((s - seg_start) / len).clamp(0.0, 1.0)
        } else {
            0.0
        };
        out.push(a + (b - a) * f);
    }
    out
}

/// `n` points at equal arc length along a polyline.
///
/// Closed curves get spacing `L / n` starting at vertex 0; open curves include both ends with
/// spacing `L / (n - 1)` (a single point sits at the middle).
pub fn even_along(vertices: &[Vec3], closed: bool, n: usize) -> Vec<Vec3> {
    if n == 0 || vertices.is_empty() {
        return Vec::new();
    }
    let len = polyline_length(vertices, closed);
    let stations: Vec<f64> = if closed {
        (0..n).map(|k| len * k as f64 / n as f64).collect()
    } else if n == 1 {
        vec![len * 0.5]
    } else {
        (0..n).map(|k| len * k as f64 / (n - 1) as f64).collect()
    };
    at_stations(vertices, closed, &stations)
}

/// `n` points along a closed polygon with a point on every corner (every vertex) when `n` is at
/// least the number of vertices; the rest are shared among the edges in proportion to their
/// length and spaced evenly on each. Fewer points than corners fall back to [`even_along`].
///
/// Anchoring the corners keeps the spacing across a corner from collapsing to `spacing / √2`.
pub fn anchored_polygon(vertices: &[Vec3], n: usize) -> Vec<Vec3> {
    let v = vertices.len();
    if n < v || v < 2 {
        return even_along(vertices, true, n);
    }
    let lengths: Vec<f64> = (0..v)
        .map(|i| (vertices[(i + 1) % v] - vertices[i]).norm())
        .collect();
    let inner = largest_remainder(&lengths, n - v);
    let mut out = Vec::with_capacity(n);
    for i in 0..v {
        let a = vertices[i];
        let b = vertices[(i + 1) % v];
        out.push(a);
        let k = inner[i];
        for j in 1..=k {
            out.push(a + (b - a) * (j as f64 / (k + 1) as f64));
        }
    }
    out
}

/// Splits `total` whole units in proportion to `weights` (Hamilton's largest-remainder method;
/// ties go to the lower index, so the split is deterministic).
pub fn largest_remainder(weights: &[f64], total: usize) -> Vec<usize> {
    let sum: f64 = weights.iter().filter(|w| w.is_finite() && **w > 0.0).sum();
    if weights.is_empty() {
        return Vec::new();
    }
    if sum <= 0.0 {
        let mut out = vec![0; weights.len()];
        for k in 0..total {
            out[k % weights.len()] += 1;
        }
        return out;
    }
    let quotas: Vec<f64> = weights
        .iter()
        .map(|w| {
            if w.is_finite() && *w > 0.0 {
                w / sum * total as f64
            } else {
                0.0
            }
        })
        .collect();
    let mut out: Vec<usize> = quotas.iter().map(|q| q.floor() as usize).collect();
    let given: usize = out.iter().sum();
    let mut order: Vec<usize> = (0..weights.len()).collect();
    order.sort_by(|&a, &b| {
        let ra = quotas[a] - quotas[a].floor();
        let rb = quotas[b] - quotas[b].floor();
        rb.total_cmp(&ra).then(a.cmp(&b))
    });
    for &i in order.iter().cycle().take(total.saturating_sub(given)) {
        out[i] += 1;
    }
    out
}

/// Points every `step` metres along a polyline, both ends included: candidate positions for
/// the farthest-point sampler.
pub fn dense_along(vertices: &[Vec3], closed: bool, step: f64, out: &mut Vec<Vec3>) {
    let len = polyline_length(vertices, closed);
    if vertices.is_empty() {
        return;
    }
    let k = ((len / step).ceil() as usize).max(1);
    let stations: Vec<f64> = (0..=k).map(|i| len * i as f64 / k as f64).collect();
    out.extend(at_stations(vertices, closed, &stations));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn even_spacing_on_a_square() {
        let sq = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(4.0, 0.0, 0.0),
            Vec3::new(4.0, 4.0, 0.0),
            Vec3::new(0.0, 4.0, 0.0),
        ];
        let p = even_along(&sq, true, 8);
        assert_eq!(p.len(), 8);
        for i in 0..8 {
            let d = (p[(i + 1) % 8] - p[i]).norm();
            assert!((d - 2.0).abs() < 1e-12, "{d}");
        }
        let a = anchored_polygon(&sq, 10);
        assert_eq!(a.len(), 10);
        for v in &sq {
            assert!(a.iter().any(|q| (q - v).norm() < 1e-12));
        }
    }

    #[test]
    fn open_curve_includes_both_ends() {
        let l = [Vec3::zeros(), Vec3::new(9.0, 0.0, 0.0)];
        let p = even_along(&l, false, 4);
        assert_eq!(p[0], Vec3::zeros());
        assert!((p[3].x - 9.0).abs() < 1e-12);
        assert!((p[1].x - 3.0).abs() < 1e-12);
        assert_eq!(even_along(&l, false, 1)[0].x, 4.5);
    }

    #[test]
    fn largest_remainder_sums() {
        assert_eq!(largest_remainder(&[1.0, 1.0, 1.0], 10), vec![4, 3, 3]);
        assert_eq!(largest_remainder(&[0.0, 0.0], 3), vec![2, 1]);
        assert_eq!(largest_remainder(&[3.0, 1.0], 4), vec![3, 1]);
    }
}
