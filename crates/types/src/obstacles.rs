//! Obstacles and no-fly volumes (m, ENU): balls, axis-aligned boxes, vertical cylinders and
//! polygons extruded in z. One type for everyone who needs them: the show file names them, the
//! certificate keeps every drone's path a clearance away from them, the simulator's safety
//! filter and potential field push away from their surfaces, and the pictures draw them.
//!
//! Every distance is to the surface. A cylinder or a prism is a product of a planar shape and
//! a height interval, so its distance is `√(d_plane² + d_z²)`, exact. Along a straight path the
//! distance to a convex shape is a convex function of the path parameter, so its minimum is
//! found by golden-section search and bounded below by the path's length times the final
//! bracket; a polygon that is not convex is cut into triangles (ear clipping), each convex.

use crate::Vec3;

/// Most corners of a prism's polygon.
pub const MAX_POLYGON_VERTICES: usize = 1_000;

/// An obstacle or no-fly volume (m, ENU).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Obstacle {
    /// A ball.
    Sphere {
        /// Centre.
        centre: [f64; 3],
        /// Radius (> 0).
        radius: f64,
    },
    /// An axis-aligned box.
    Box {
        /// Lower corner.
        min: [f64; 3],
        /// Upper corner.
        max: [f64; 3],
    },
    /// A vertical cylinder from `z[0]` to `z[1]`.
    Cylinder {
        /// Centre of its circle (x, y).
        centre: [f64; 2],
        /// Radius (> 0).
        radius: f64,
        /// Bottom and top.
        z: [f64; 2],
    },
    /// A simple polygon (x, y corners, in order, either way round) extruded from `z[0]` to
    /// `z[1]`.
    Prism {
        /// Corners (at least 3, at most [`MAX_POLYGON_VERTICES`]).
        polygon: Vec<[f64; 2]>,
        /// Bottom and top.
        z: [f64; 2],
    },
}

fn v3(a: [f64; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

type P2 = [f64; 2];

fn sub(a: P2, b: P2) -> P2 {
    [a[0] - b[0], a[1] - b[1]]
}

fn cross(a: P2, b: P2) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

fn dot(a: P2, b: P2) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// The nearest point of segment `ab` to `p` (2D).
fn nearest_on_edge(p: P2, a: P2, b: P2) -> P2 {
    let ab = sub(b, a);
    let l = dot(ab, ab);
    let s = if l > 0.0 {
        (dot(sub(p, a), ab) / l).clamp(0.0, 1.0)
    } else {
        0.0
    };
    [a[0] + ab[0] * s, a[1] + ab[1] * s]
}

fn dist2(a: P2, b: P2) -> f64 {
    let d = sub(a, b);
    d[0].hypot(d[1])
}

/// Whether `p` is inside the polygon (even-odd rule; the boundary counts as inside).
fn inside_polygon(p: P2, poly: &[P2]) -> bool {
    let mut inside = false;
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        if dist2(nearest_on_edge(p, a, b), p) == 0.0 {
            return true;
        }
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if p[0] < x {
                inside = !inside;
            }
        }
    }
    inside
}

/// The nearest point of the polygon's boundary to `p`, and its distance.
fn nearest_on_boundary(p: P2, poly: &[P2]) -> (P2, f64) {
    let mut best = (poly[0], f64::INFINITY);
    for i in 0..poly.len() {
        let q = nearest_on_edge(p, poly[i], poly[(i + 1) % poly.len()]);
        let d = dist2(q, p);
        if d < best.1 {
            best = (q, d);
        }
    }
    best
}

/// Twice the signed area (positive counter-clockwise).
fn area2(poly: &[P2]) -> f64 {
    (0..poly.len())
        .map(|i| cross(poly[i], poly[(i + 1) % poly.len()]))
        .sum()
}

/// The polygon as triangles (ear clipping), for a simple polygon.
fn triangles(poly: &[P2]) -> Vec<[P2; 3]> {
    let mut v: Vec<P2> = poly.to_vec();
    if area2(&v) < 0.0 {
        v.reverse();
    }
    let mut out = Vec::with_capacity(v.len().saturating_sub(2));
    while v.len() > 3 {
        let n = v.len();
        let ear = (0..n).find(|&i| {
            let (a, b, c) = (v[(i + n - 1) % n], v[i], v[(i + 1) % n]);
            if cross(sub(b, a), sub(c, b)) <= 0.0 {
                return false;
            }
            // No other corner inside the triangle.
            v.iter().all(|&p| {
                p == a
                    || p == b
                    || p == c
                    || !(cross(sub(b, a), sub(p, a)) >= 0.0
                        && cross(sub(c, b), sub(p, b)) >= 0.0
                        && cross(sub(a, c), sub(p, c)) >= 0.0)
            })
        });
        // A simple polygon always has an ear; without one (degenerate input) cut anywhere.
        let i = ear.unwrap_or(0);
        out.push([v[(i + n - 1) % n], v[i], v[(i + 1) % n]]);
        v.remove(i);
    }
    if v.len() == 3 {
        out.push([v[0], v[1], v[2]]);
    }
    out
}

/// Whether segments `ab` and `cd` meet at all: cross, touch, or overlap.
fn segments_meet(a: P2, b: P2, c: P2, d: P2) -> bool {
    let o = |p: P2, q: P2, r: P2| cross(sub(q, p), sub(r, p));
    let (d1, d2, d3, d4) = (o(c, d, a), o(c, d, b), o(a, b, c), o(a, b, d));
    if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
        return true;
    }
    // An end on the other segment.
    let on = |p: P2, q: P2, r: P2| {
        o(p, q, r) == 0.0
            && r[0] >= p[0].min(q[0])
            && r[0] <= p[0].max(q[0])
            && r[1] >= p[1].min(q[1])
            && r[1] <= p[1].max(q[1])
    };
    on(c, d, a) || on(c, d, b) || on(a, b, c) || on(a, b, d)
}

impl Obstacle {
    /// The nearest point of the surface to `p`, and the signed clearance (negative inside).
    pub fn nearest(&self, p: Vec3) -> (Vec3, f64) {
        match self {
            Obstacle::Sphere { centre, radius } => {
                let c = v3(*centre);
                let d = p - c;
                let n = d.norm();
                let dir = if n > 1e-12 {
                    d / n
                } else {
                    Vec3::new(0.0, 0.0, 1.0)
                };
                (c + dir * *radius, n - radius)
            }
            Obstacle::Box { min, max } => {
                let (lo, hi) = (v3(*min), v3(*max));
                let q = Vec3::new(
                    p.x.clamp(lo.x, hi.x),
                    p.y.clamp(lo.y, hi.y),
                    p.z.clamp(lo.z, hi.z),
                );
                if q != p {
                    return (q, (p - q).norm());
                }
                // Inside: the nearest face.
                let mut best = (q, f64::INFINITY);
                for ax in 0..3 {
                    for (face, depth) in [(lo[ax], p[ax] - lo[ax]), (hi[ax], hi[ax] - p[ax])] {
                        if depth < best.1 {
                            let mut f = p;
                            f[ax] = face;
                            best = (f, depth);
                        }
                    }
                }
                (best.0, -best.1)
            }
            Obstacle::Cylinder { centre, radius, z } => {
                let off = [p.x - centre[0], p.y - centre[1]];
                let r = off[0].hypot(off[1]);
                let dir = if r > 1e-12 {
                    [off[0] / r, off[1] / r]
                } else {
                    [1.0, 0.0]
                };
                let rim = |k: f64| [centre[0] + dir[0] * k, centre[1] + dir[1] * k];
                let plane = if r > *radius {
                    (rim(*radius), r - radius)
                } else {
                    ([p.x, p.y], -(radius - r))
                };
                self.prism_like(p, plane, z, || (rim(*radius), radius - r))
            }
            Obstacle::Prism { polygon, z } => {
                let q = [p.x, p.y];
                let (edge, d) = nearest_on_boundary(q, polygon);
                let plane = if inside_polygon(q, polygon) {
                    (q, -d)
                } else {
                    (edge, d)
                };
                self.prism_like(p, plane, z, || (edge, d))
            }
        }
    }

    /// Nearest point and clearance of a product of a planar shape and `[z0, z1]`: `plane` is
    /// the planar nearest point and signed planar distance, `wall` the nearest point of the
    /// planar boundary and its distance (used inside).
    fn prism_like(
        &self,
        p: Vec3,
        plane: (P2, f64),
        z: &[f64; 2],
        wall: impl Fn() -> (P2, f64),
    ) -> (Vec3, f64) {
        let (q, d) = plane;
        let zc = p.z.clamp(z[0], z[1]);
        if d > 0.0 || zc != p.z {
            let n = Vec3::new(
                if d > 0.0 { q[0] } else { p.x },
                if d > 0.0 { q[1] } else { p.y },
                zc,
            );
            return (n, (p - n).norm());
        }
        // Inside: the nearest of the walls, the bottom and the top.
        let (w, wd) = wall();
        let mut best = (Vec3::new(w[0], w[1], p.z), wd);
        for (face, depth) in [(z[0], p.z - z[0]), (z[1], z[1] - p.z)] {
            if depth < best.1 {
                best = (Vec3::new(p.x, p.y, face), depth);
            }
        }
        (best.0, -best.1)
    }

    /// Distance from `p` to the obstacle (0 inside).
    pub fn distance(&self, p: Vec3) -> f64 {
        self.nearest(p).1.max(0.0)
    }

    /// The smallest distance from the obstacle of any point of the straight path `a → b`: a
    /// proven lower bound, the parameter `s ∈ [0, 1]` where it is reached, and the distance
    /// there (the bound within 1e-9 m of it).
    pub fn path_distance(&self, a: Vec3, b: Vec3) -> (f64, f64, f64) {
        path_distance(&self.convex_parts(), a, b)
    }

    /// The obstacle as convex parts (itself, or a polygon's triangles): what
    /// [`path_distance`] takes, cut once for many paths.
    pub fn convex_parts(&self) -> Vec<Obstacle> {
        match self {
            Obstacle::Prism { polygon, z } if !is_convex(polygon) => triangles(polygon)
                .into_iter()
                .map(|t| Obstacle::Prism {
                    polygon: t.to_vec(),
                    z: *z,
                })
                .collect(),
            _ => vec![self.clone()],
        }
    }

    /// Checks the shape; the message names what is wrong.
    pub fn check(&self) -> Result<(), String> {
        use crate::limits::MAX_COORDINATE_M;
        let fin = |v: &[f64]| {
            v.iter()
                .all(|x| x.is_finite() && x.abs() <= MAX_COORDINATE_M)
        };
        let z_ok = |z: &[f64; 2]| fin(z) && z[0] < z[1];
        match self {
            Obstacle::Sphere { centre, radius } => {
                if !(fin(centre) && radius.is_finite() && *radius > 0.0) {
                    return Err(format!(
                        "a sphere needs a centre within ±{MAX_COORDINATE_M} m and a radius > 0"
                    ));
                }
            }
            Obstacle::Box { min, max } => {
                if !(fin(min) && fin(max) && (0..3).all(|i| min[i] < max[i])) {
                    return Err(format!(
                        "a box needs corners within ±{MAX_COORDINATE_M} m with min < max on every axis"
                    ));
                }
            }
            Obstacle::Cylinder { centre, radius, z } => {
                if !(fin(centre) && radius.is_finite() && *radius > 0.0 && z_ok(z)) {
                    return Err(format!(
                        "a cylinder needs a centre within ±{MAX_COORDINATE_M} m, a radius > 0 and z = [bottom, top] with bottom < top"
                    ));
                }
            }
            Obstacle::Prism { polygon, z } => {
                if polygon.len() < 3 || polygon.len() > MAX_POLYGON_VERTICES {
                    return Err(format!(
                        "a prism's polygon needs 3 to {MAX_POLYGON_VERTICES} corners, got {}",
                        polygon.len()
                    ));
                }
                if !(polygon.iter().all(|c| fin(c)) && z_ok(z)) {
                    return Err(format!(
                        "a prism needs corners within ±{MAX_COORDINATE_M} m and z = [bottom, top] with bottom < top"
                    ));
                }
                // Simple: no corner twice, no edge folding back on the one before, and no two
                // edges that are not neighbours meeting anywhere (a convexity test and the
                // inside test are only sound for such a polygon).
                let n = polygon.len();
                for i in 0..n {
                    let (a, b, c) = (polygon[i], polygon[(i + 1) % n], polygon[(i + 2) % n]);
                    if polygon[i + 1..].contains(&a) {
                        return Err(format!("a prism's polygon repeats corner {i}"));
                    }
                    if cross(sub(b, a), sub(c, b)) == 0.0 && dot(sub(b, a), sub(c, b)) < 0.0 {
                        return Err(format!(
                            "a prism's polygon folds back on itself at corner {}",
                            (i + 1) % n
                        ));
                    }
                    for j in i + 2..n {
                        if i == 0 && j == n - 1 {
                            continue;
                        }
                        let (c, d) = (polygon[j], polygon[(j + 1) % n]);
                        if segments_meet(a, b, c, d) {
                            return Err(format!(
                                "a prism's polygon crosses or touches itself (edges {i} and {j})"
                            ));
                        }
                    }
                }
                if area2(polygon).abs() == 0.0 {
                    return Err("a prism's polygon has no area".into());
                }
            }
        }
        Ok(())
    }

    /// The axis-aligned box around the obstacle.
    pub fn bounds(&self) -> crate::Aabb {
        let (min, max) = match self {
            Obstacle::Sphere { centre, radius } => (
                v3(*centre) - Vec3::repeat(*radius),
                v3(*centre) + Vec3::repeat(*radius),
            ),
            Obstacle::Box { min, max } => (v3(*min), v3(*max)),
            Obstacle::Cylinder { centre, radius, z } => (
                Vec3::new(centre[0] - radius, centre[1] - radius, z[0]),
                Vec3::new(centre[0] + radius, centre[1] + radius, z[1]),
            ),
            Obstacle::Prism { polygon, z } => {
                let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
                for c in polygon {
                    for i in 0..2 {
                        lo[i] = lo[i].min(c[i]);
                        hi[i] = hi[i].max(c[i]);
                    }
                }
                (Vec3::new(lo[0], lo[1], z[0]), Vec3::new(hi[0], hi[1], z[1]))
            }
        };
        crate::Aabb { min, max }
    }

    /// What it is, for messages: `box`, `cylinder`, …
    pub fn kind(&self) -> &'static str {
        match self {
            Obstacle::Sphere { .. } => "sphere",
            Obstacle::Box { .. } => "box",
            Obstacle::Cylinder { .. } => "cylinder",
            Obstacle::Prism { .. } => "prism",
        }
    }
}

/// [`Obstacle::path_distance`] of the union of convex `parts`.
pub fn path_distance(parts: &[Obstacle], a: Vec3, b: Vec3) -> (f64, f64, f64) {
    let mut best = (f64::INFINITY, 0.0, f64::INFINITY);
    for c in parts {
        let f = |s: f64| c.distance(a + (b - a) * s);
        let (s, v) = golden(&f);
        // The bracket is below 1e-12 of the path: the distance is 1-Lipschitz in space.
        let lower = (v - (b - a).norm() * 1e-12 - 1e-12).max(0.0);
        if lower < best.0 {
            best = (lower, s, v);
        }
    }
    best
}

/// Whether the polygon is convex (every turn the same way).
fn is_convex(poly: &[P2]) -> bool {
    let n = poly.len();
    let turns: Vec<f64> = (0..n)
        .map(|i| {
            cross(
                sub(poly[(i + 1) % n], poly[i]),
                sub(poly[(i + 2) % n], poly[(i + 1) % n]),
            )
        })
        .collect();
    turns.iter().all(|&t| t >= 0.0) || turns.iter().all(|&t| t <= 0.0)
}

/// The minimum of a convex function on `[0, 1]` by golden-section search: `(s, f(s))`.
fn golden(f: &impl Fn(f64) -> f64) -> (f64, f64) {
    const R: f64 = 0.618_033_988_749_895;
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    let (mut x1, mut x2) = (hi - R * (hi - lo), lo + R * (hi - lo));
    let (mut f1, mut f2) = (f(x1), f(x2));
    while hi - lo > 1e-12 {
        if f1 <= f2 {
            hi = x2;
            (x2, f2) = (x1, f1);
            x1 = hi - R * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            (x1, f1) = (x2, f2);
            x2 = lo + R * (hi - lo);
            f2 = f(x2);
        }
    }
    let mut best = if f1 <= f2 { (x1, f1) } else { (x2, f2) };
    for s in [0.0, 1.0] {
        let v = f(s);
        if v < best.1 {
            best = (s, v);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn shapes() -> Vec<Obstacle> {
        vec![
            Obstacle::Sphere {
                centre: [0.0, 0.0, 10.0],
                radius: 2.0,
            },
            Obstacle::Box {
                min: [0.0, 0.0, 0.0],
                max: [2.0, 4.0, 6.0],
            },
            Obstacle::Cylinder {
                centre: [1.0, -2.0],
                radius: 1.5,
                z: [0.0, 8.0],
            },
            // An L: not convex.
            Obstacle::Prism {
                polygon: vec![
                    [0.0, 0.0],
                    [4.0, 0.0],
                    [4.0, 1.0],
                    [1.0, 1.0],
                    [1.0, 3.0],
                    [0.0, 3.0],
                ],
                z: [2.0, 5.0],
            },
        ]
    }

    #[test]
    fn nearest_points_and_clearances() {
        let [s, b, c, l] = shapes().try_into().unwrap();
        let (q, d) = s.nearest(Vec3::new(5.0, 0.0, 10.0));
        assert!((q - Vec3::new(2.0, 0.0, 10.0)).norm() < 1e-12 && (d - 3.0).abs() < 1e-12);
        assert_eq!(
            b.nearest(Vec3::new(3.0, 1.0, 1.0)),
            (Vec3::new(2.0, 1.0, 1.0), 1.0)
        );
        let (q, d) = b.nearest(Vec3::new(1.8, 2.0, 3.0));
        assert!((q - Vec3::new(2.0, 2.0, 3.0)).norm() < 1e-12 && (d + 0.2).abs() < 1e-12);
        // Beside, above and inside the cylinder.
        let (q, d) = c.nearest(Vec3::new(4.5, -2.0, 3.0));
        assert!((q - Vec3::new(2.5, -2.0, 3.0)).norm() < 1e-12 && (d - 2.0).abs() < 1e-12);
        assert!((c.nearest(Vec3::new(1.0, -2.0, 11.0)).1 - 3.0).abs() < 1e-12);
        assert!((c.nearest(Vec3::new(1.5, -2.0, 4.0)).1 + 1.0).abs() < 1e-12);
        // The L's notch is outside it; its arm inside.
        assert!((l.nearest(Vec3::new(2.0, 2.0, 3.0)).1 - 1.0).abs() < 1e-12);
        assert!((l.nearest(Vec3::new(0.5, 2.0, 3.0)).1 + 0.5).abs() < 1e-12);
        assert!((l.nearest(Vec3::new(0.5, 2.0, 7.0)).1 - 2.0).abs() < 1e-12);
    }

    #[test]
    fn bad_shapes_are_named() {
        for (o, want) in [
            (
                Obstacle::Sphere {
                    centre: [0.0; 3],
                    radius: 0.0,
                },
                "radius > 0",
            ),
            (
                Obstacle::Box {
                    min: [0.0; 3],
                    max: [1.0, 0.0, 1.0],
                },
                "min < max",
            ),
            (
                Obstacle::Cylinder {
                    centre: [0.0; 2],
                    radius: 1.0,
                    z: [3.0, 1.0],
                },
                "bottom < top",
            ),
            (
                Obstacle::Prism {
                    polygon: vec![[0.0, 0.0], [1.0, 1.0]],
                    z: [0.0, 1.0],
                },
                "3 to 1000 corners",
            ),
            (
                Obstacle::Prism {
                    polygon: vec![[0.0, 0.0], [2.0, 2.0], [2.0, 0.0], [0.0, 2.0]],
                    z: [0.0, 1.0],
                },
                "crosses or touches itself",
            ),
            (
                Obstacle::Prism {
                    polygon: vec![[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]],
                    z: [0.0, 1.0],
                },
                "folds back",
            ),
            (
                Obstacle::Sphere {
                    centre: [f64::NAN, 0.0, 0.0],
                    radius: 1.0,
                },
                "within",
            ),
            // Found in review: edges overlapping along x = 5 (convex by the turn test, yet not
            // convex), a triangle wound twice (no inside by the even-odd rule), a fold.
            (
                Obstacle::Prism {
                    polygon: vec![
                        [5.0, 6.0],
                        [5.0, 3.0],
                        [6.0, 4.0],
                        [5.0, 4.0],
                        [0.0, 3.0],
                        [5.0, 0.0],
                    ],
                    z: [0.0, 10.0],
                },
                "touches itself",
            ),
            (
                Obstacle::Prism {
                    polygon: vec![
                        [0.0, 0.0],
                        [10.0, 0.0],
                        [0.0, 10.0],
                        [0.0, 0.0],
                        [10.0, 0.0],
                        [0.0, 10.0],
                    ],
                    z: [0.0, 10.0],
                },
                "repeats corner 0",
            ),
            (
                Obstacle::Prism {
                    polygon: vec![[0.0, 0.0], [4.0, 0.0], [2.0, 0.0], [2.0, 3.0]],
                    z: [0.0, 1.0],
                },
                "folds back",
            ),
        ] {
            let e = o.check().unwrap_err();
            assert!(e.contains(want), "{o:?}: {e}");
        }
        for o in shapes() {
            o.check().unwrap();
        }
    }

    proptest! {
        /// Along any straight path the proven lower bound is below every sampled distance and
        /// within 1e-6 m of the smallest (the distance is attained where it says).
        #[test]
        fn path_distance_is_the_minimum(
            a in prop::array::uniform3(-8.0..8.0f64),
            b in prop::array::uniform3(-8.0..8.0f64),
            which in 0usize..4,
        ) {
            let o = &shapes()[which];
            let (a, b) = (Vec3::from(a), Vec3::from(b));
            let (lower, s, at) = o.path_distance(a, b);
            prop_assert!((o.distance(a + (b - a) * s) - at).abs() < 1e-12);
            prop_assert!(lower <= at && at - lower < 1e-9);
            let mut sampled = f64::INFINITY;
            for i in 0..=4000 {
                let d = o.distance(a + (b - a) * (f64::from(i) / 4000.0));
                prop_assert!(d >= lower - 1e-12, "{d} below the bound {lower}");
                sampled = sampled.min(d);
            }
            prop_assert!(at <= sampled + 1e-6, "{at} above the sampled {sampled}");
        }

        /// Signed clearance: negative exactly inside (as sampled against the shape's own
        /// definition), and the nearest point is that far away.
        #[test]
        fn nearest_is_consistent(p in prop::array::uniform3(-8.0..12.0f64), which in 0usize..4) {
            let o = &shapes()[which];
            let p = Vec3::from(p);
            let (q, d) = o.nearest(p);
            prop_assert!(((p - q).norm() - d.abs()).abs() < 1e-9);
            let inside = match o {
                Obstacle::Sphere { centre, radius } => (p - v3(*centre)).norm() < *radius,
                Obstacle::Box { min, max } => (0..3).all(|i| p[i] > min[i] && p[i] < max[i]),
                Obstacle::Cylinder { centre, radius, z } => {
                    (p.x - centre[0]).hypot(p.y - centre[1]) < *radius && p.z > z[0] && p.z < z[1]
                }
                Obstacle::Prism { polygon, z } => {
                    inside_polygon([p.x, p.y], polygon) && p.z > z[0] && p.z < z[1]
                }
            };
            if d.abs() > 1e-9 {
                prop_assert_eq!(inside, d < 0.0);
            }
        }
    }
}
