//! Turning a [`PatternNode`] and a drone count into exactly that many points.
//!
//! Three sampling methods cover every shape:
//! - closed-form lattices (grid, wedge, triangle, sphere's Fibonacci lattice, circle);
//! - arc length along a curve ([`crate::sample`]): line, polygon, star, rectangle, heart, helix;
//! - farthest-point sampling over dense candidates ([`crate::fps`]): text, logos, SVG drawings,
//!   cube and box surfaces and edges, filled rectangles, point files with more points than drones.

use crate::assets::Assets;
use crate::error::{PatternError, positive};
use crate::fps::farthest_point_sample;
use crate::sample::{
    anchored_polygon, dense_along, even_along, largest_remainder, polyline_length,
};
use crate::spec::{CubeVariant, PatternNode, Shape, Split};
use crate::text::{TextStyle, strokes};
use aeroswarm_types::{Vec3, spatial::min_spacing};
use std::f64::consts::{PI, TAU};

/// How much of a shape there is to share drones over: its curve length and surface area after
/// the node's scale, or a fixed count.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measure {
    /// Length of curves (m).
    pub length_m: f64,
    /// Area of surfaces and fills (m²).
    pub area_m2: f64,
    /// Drones the node needs whatever the budget (point files, counted unions).
    pub fixed: Option<usize>,
}

/// A built formation: its points and the smallest distance between two of them.
#[derive(Debug, Clone, PartialEq)]
pub struct Formation {
    /// Exactly the requested number of points (m, ENU, relative to the pattern origin).
    pub points: Vec<Vec3>,
    /// The smallest distance between two points (m); `+∞` for fewer than two.
    pub min_spacing_m: f64,
}

/// Builds `n` points for `node` and measures their spacing.
pub fn formation(
    node: &PatternNode,
    n: usize,
    assets: &dyn Assets,
) -> Result<Formation, PatternError> {
    let points = build(node, n, assets)?;
    let min_spacing_m = min_spacing(&points);
    Ok(Formation {
        points,
        min_spacing_m,
    })
}

/// Exactly `n` points for `node`, transform applied.
pub fn build(node: &PatternNode, n: usize, assets: &dyn Assets) -> Result<Vec<Vec3>, PatternError> {
    let t = node.transform.resolve()?;
    let mut pts = shape_points(&node.shape, n, assets)?;
    debug_assert_eq!(pts.len(), n, "{} produced a wrong count", node.kind());
    if pts.len() != n {
        return Err(PatternError::node(format!(
            "internal: `{}` produced {} points for {n} drones",
            node.kind(),
            pts.len()
        )));
    }
    if let Some((i, _)) = pts
        .iter()
        .enumerate()
        .find(|(_, p)| !aeroswarm_types::is_finite(p))
    {
        return Err(PatternError::node(format!(
            "point {i} of `{}` is not finite; check its parameters",
            node.kind()
        )));
    }
    t.apply(&mut pts);
    Ok(pts)
}

/// The node's size, for sharing drones inside a union.
pub fn measure(node: &PatternNode, assets: &dyn Assets) -> Result<Measure, PatternError> {
    let t = node.transform.resolve()?;
    // A part with its own `count` needs no size (the sizeless shapes, such as a grid by its
    // spacing, are allowed exactly when counted); a bad parameter still fails when it is built.
    let mut m = match (shape_measure(&node.shape, assets), node.count) {
        (Ok(m), _) => m,
        (Err(_), Some(_)) => Measure::default(),
        (Err(e), None) => return Err(e),
    };
    m.length_m *= t.scale;
    m.area_m2 *= t.scale * t.scale;
    if let Some(c) = node.count {
        m.fixed = Some(c);
    }
    Ok(m)
}

fn or(v: Option<f64>, default: f64, field: &str) -> Result<f64, PatternError> {
    positive(field, v.unwrap_or(default))
}

fn star_vertices(tips: u32, radius: f64, ratio: f64) -> Vec<Vec3> {
    (0..2 * tips)
        .map(|i| {
            let a = PI / 2.0 + PI * i as f64 / tips as f64;
            let r = if i % 2 == 0 { radius } else { radius * ratio };
            Vec3::new(r * a.cos(), r * a.sin(), 0.0)
        })
        .collect()
}

fn polygon_vertices(sides: u32, radius: f64) -> Vec<Vec3> {
    (0..sides)
        .map(|i| {
            let a = PI / 2.0 + TAU * i as f64 / sides as f64;
            Vec3::new(radius * a.cos(), radius * a.sin(), 0.0)
        })
        .collect()
}

fn rectangle_vertices(w: f64, h: f64) -> Vec<Vec3> {
    vec![
        Vec3::new(-w / 2.0, h / 2.0, 0.0),
        Vec3::new(w / 2.0, h / 2.0, 0.0),
        Vec3::new(w / 2.0, -h / 2.0, 0.0),
        Vec3::new(-w / 2.0, -h / 2.0, 0.0),
    ]
}

fn heart_polyline(size: f64, segments: usize) -> Vec<Vec3> {
    (0..segments)
        .map(|k| {
            let t = TAU * k as f64 / segments as f64;
            Vec3::new(
                size * t.sin().powi(3),
                size * (13.0 * t.cos()
                    - 5.0 * (2.0 * t).cos()
                    - 2.0 * (3.0 * t).cos()
                    - (4.0 * t).cos())
                    / 16.0,
                0.0,
            )
        })
        .collect()
}

/// A heart that stays even in Euclidean distance, not only along the curve, and is mirror
/// symmetric for every `n`. The notch is a cusp whose two branches meet tangentially, so points at
/// equal arc length on either side of it nearly touch; instead the right half is sampled from a
/// gap after the notch (where the mirrored pair is one spacing apart) to the bottom tip, and
/// mirrored. An odd `n` puts its extra drone on the tip.
fn heart_points(size: f64, n: usize) -> Vec<Vec3> {
    let segments = (8 * n).max(4096);
    // Right half: t from 0 (notch) to π (tip).
    let half: Vec<Vec3> = heart_polyline(size, 2 * segments)[..=segments].to_vec();
    let mut cum = vec![0.0];
    for w in half.windows(2) {
        cum.push(cum[cum.len() - 1] + (w[1] - w[0]).norm());
    }
    let h = cum[cum.len() - 1];
    let at = |s: f64| -> Vec3 {
        let i = cum.partition_point(|&c| c < s).clamp(1, cum.len() - 1);
        let f = ((s - cum[i - 1]) / (cum[i] - cum[i - 1]).max(1e-300)).clamp(0.0, 1.0);
        half[i - 1] + (half[i] - half[i - 1]) * f
    };
    let tip = half[half.len() - 1];
    let odd = n % 2 == 1;
    let m = n / 2;
    if m == 0 {
        return vec![tip];
    }
    // Largest separation reachable: the widest point of the lobe.
    let widest = (0..=segments)
        .max_by(|&a, &b| half[a].x.total_cmp(&half[b].x))
        .unwrap_or(0);
    let s_wide = cum[widest];
    if m == 1 {
        let mut out = vec![at(s_wide), Vec3::new(-at(s_wide).x, at(s_wide).y, 0.0)];
        if odd {
            out.push(tip);
        }
        return out;
    }
    // Bisection for where a monotone separation first reaches `want`.
    let solve = |lo: f64, hi: f64, want: f64, sep: &dyn Fn(f64) -> f64| {
        let (mut a, mut b) = (lo, hi);
        if sep(a) >= want {
            return a;
        }
        if sep(b) < want {
            return b;
        }
        for _ in 0..60 {
            let mid = 0.5 * (a + b);
            if sep(mid) >= want { b = mid } else { a = mid }
        }
        b
    };
    let mirror_sep = |s: f64| 2.0 * at(s).x.abs();
    let mut d = h / m as f64;
    let (mut g, mut e) = (0.0, h);
    for _ in 0..30 {
        g = solve(0.0, s_wide, d, &mirror_sep);
        // The tip is a cusp too: the last pair must be a spacing apart from each other and,
        // when n is odd, from the drone on the tip.
        let from_mirror = solve(0.0, h - s_wide, d, &|u: f64| mirror_sep(h - u));
        e = if odd {
            h - from_mirror.max(solve(0.0, h - s_wide, d, &|u: f64| {
                (at(h - u) - tip).norm()
            }))
        } else {
            h - from_mirror
        };
        let next = (e - g) / (m - 1) as f64;
        if (next - d).abs() < 1e-9 * h {
            break;
        }
        d = 0.5 * (d + next);
    }
    let mut out = Vec::with_capacity(n);
    for k in 0..m {
        let p = at(g + (e - g) * k as f64 / (m - 1) as f64);
        out.push(p);
        out.push(Vec3::new(-p.x, p.y, p.z));
    }
    if odd {
        out.push(tip);
    }
    out
}

fn polygon_sides(sides: Option<u32>) -> Result<u32, PatternError> {
    let s = sides.unwrap_or(6);
    if s < 3 {
        return Err(PatternError::param(
            "sides",
            format!("must be at least 3, got {s}"),
        ));
    }
    corners("sides", s as u64)?;
    Ok(s)
}

/// Corner counts are bounded before any corner is made (a drone sits on every corner).
fn corners(field: &str, n: u64) -> Result<(), PatternError> {
    use aeroswarm_types::limits::MAX_PATTERN_CORNERS;
    if n > MAX_PATTERN_CORNERS {
        return Err(PatternError::param(
            field,
            format!("must be at most {MAX_PATTERN_CORNERS} (MAX_PATTERN_CORNERS), got {n}"),
        ));
    }
    Ok(())
}

/// Most candidate points a sampler builds for one pattern: past it the candidate step widens
/// (the candidates stay even, only fewer), so a thin box or a huge drawing costs bounded
/// time and memory.
const MAX_CANDIDATES: f64 = 1_000_000.0;

fn star_params(points: Option<u32>, ratio: Option<f64>) -> Result<(u32, f64), PatternError> {
    let p = points.unwrap_or(5);
    if p < 2 {
        return Err(PatternError::param(
            "points",
            format!("must be at least 2, got {p}"),
        ));
    }
    // Two corners per point (a tip and a notch).
    corners("points", 2 * p as u64)?;
    let r = positive("inner_ratio", ratio.unwrap_or(0.4))?;
    if r >= 1.0 {
        return Err(PatternError::param(
            "inner_ratio",
            format!("must be below 1, got {r}"),
        ));
    }
    Ok((p, r))
}

fn box_size(size: Option<[f64; 3]>) -> Result<[f64; 3], PatternError> {
    let s = size.unwrap_or([20.0, 10.0, 10.0]);
    for (i, c) in s.iter().enumerate() {
        positive(&format!("size[{i}]"), *c)?;
    }
    Ok(s)
}

/// The 12 edges of a box centred on the origin.
fn box_edges(s: [f64; 3]) -> Vec<[Vec3; 2]> {
    let h = Vec3::new(s[0] / 2.0, s[1] / 2.0, s[2] / 2.0);
    let corner = |i: usize| {
        Vec3::new(
            if i & 1 == 0 { -h.x } else { h.x },
            if i & 2 == 0 { -h.y } else { h.y },
            if i & 4 == 0 { -h.z } else { h.z },
        )
    };
    let mut e = Vec::new();
    for i in 0..8 {
        for bit in [1, 2, 4] {
            if i & bit == 0 {
                e.push([corner(i), corner(i | bit)]);
            }
        }
    }
    e
}

/// Grid candidates over the six faces of a box, every `step` metres.
fn box_surface_candidates(s: [f64; 3], step: f64) -> Vec<Vec3> {
    let mut out = Vec::new();
    let count = |step: f64| {
        (0..3)
            .map(|a| {
                2.0 * ((s[(a + 1) % 3] / step).ceil() + 1.0)
                    * ((s[(a + 2) % 3] / step).ceil() + 1.0)
            })
            .sum::<f64>()
    };
    let mut step = step;
    while count(step) > MAX_CANDIDATES {
        step *= (count(step) / MAX_CANDIDATES).sqrt().max(1.01);
    }
    let h = [s[0] / 2.0, s[1] / 2.0, s[2] / 2.0];
    for axis in 0..3 {
        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
        let nu = ((s[u] / step).ceil() as usize).max(1);
        let nv = ((s[v] / step).ceil() as usize).max(1);
        for sign in [-1.0, 1.0] {
            for i in 0..=nu {
                for j in 0..=nv {
                    let mut p = [0.0; 3];
                    p[axis] = sign * h[axis];
                    p[u] = -h[u] + s[u] * i as f64 / nu as f64;
                    p[v] = -h[v] + s[v] * j as f64 / nv as f64;
                    out.push(Vec3::new(p[0], p[1], p[2]));
                }
            }
        }
    }
    out
}

/// Candidate spacing for farthest-point sampling: ten candidates per pick along curves, sixteen
/// per pick over areas, so picks land within a few percent of even.
fn curve_step(length: f64, n: usize) -> f64 {
    (length / (10.0 * n.max(1) as f64)).max(length * 1e-6)
}
fn area_step(area: f64, n: usize) -> f64 {
    ((area / n.max(1) as f64).sqrt() / 4.0).max(area.sqrt() * 1e-5)
}

fn pick(candidates: &[Vec3], n: usize, what: &str) -> Result<Vec<Vec3>, PatternError> {
    if candidates.len() < n {
        return Err(PatternError::node(format!(
            "`{what}` offers only {} distinct places for {n} drones",
            candidates.len()
        )));
    }
    Ok(farthest_point_sample(candidates, n)
        .into_iter()
        .map(|i| candidates[i])
        .collect())
}

/// `n` points along curve candidates given in walk order (see [`crate::poisson`]).
fn pick_along(candidates: &[Vec3], n: usize, what: &str) -> Result<Vec<Vec3>, PatternError> {
    if candidates.len() < n {
        return Err(PatternError::node(format!(
            "`{what}` offers only {} distinct places for {n} drones",
            candidates.len()
        )));
    }
    Ok(crate::poisson::walk_sample(candidates, n)
        .into_iter()
        .map(|i| candidates[i])
        .collect())
}

/// `n` points over area candidates: the better (wider minimum spacing) of farthest-point
/// sampling and the row-by-row Poisson walk.
fn pick_area(candidates: &[Vec3], n: usize, what: &str) -> Result<Vec<Vec3>, PatternError> {
    let (a, b) = rayon::join(
        || pick(candidates, n, what),
        || pick_along(candidates, n, what),
    );
    let (a, b) = (a?, b?);
    Ok(if min_spacing(&b) > min_spacing(&a) {
        b
    } else {
        a
    })
}

fn text_strokes(shape: &Shape) -> Result<Vec<Vec<Vec3>>, PatternError> {
    let Shape::Text {
        text,
        height,
        spacing,
        line_spacing,
        align,
        font,
    } = shape
    else {
        unreachable!("text_strokes called on another shape")
    };
    let style = TextStyle {
        font: font.as_deref().unwrap_or("romans"),
        height_m: or(*height, 5.0, "height")?,
        letter_gap: match spacing {
            Some(s) if !s.is_finite() || *s < 0.0 => {
                return Err(PatternError::param(
                    "spacing",
                    format!("must be ≥ 0, got {s}"),
                ));
            }
            Some(s) => *s,
            None => 0.3,
        },
        line_spacing: or(*line_spacing, 1.6, "line_spacing")?,
        align: align.unwrap_or_default(),
    };
    strokes(text, &style)
}

fn parse_hex(color: &str) -> Option<[u8; 3]> {
    let h = color.strip_prefix('#')?;
    if h.len() != 6 {
        return None;
    }
    let v = u32::from_str_radix(h, 16).ok()?;
    Some([(v >> 16) as u8, (v >> 8) as u8, v as u8])
}

/// Pixel centres (in metres, centred, y up) of the pixels a logo keeps, with `sub × sub`
/// sub-samples per pixel.
fn logo_candidates(
    shape: &Shape,
    assets: &dyn Assets,
    sub: usize,
) -> Result<(Vec<Vec3>, usize, f64), PatternError> {
    let Shape::Logo {
        image,
        width,
        threshold,
        color,
        tolerance,
    } = shape
    else {
        unreachable!("logo_candidates called on another shape")
    };
    let bmp = assets
        .bitmap(image)
        .map_err(|e| PatternError::param("image", e))?;
    let width_m = or(*width, 20.0, "width")?;
    let thr = threshold.unwrap_or(0.5);
    if !(0.0..=1.0).contains(&thr) {
        return Err(PatternError::param(
            "threshold",
            format!("must be within 0–1, got {thr}"),
        ));
    }
    let target = match color {
        Some(c) => Some(parse_hex(c).ok_or_else(|| {
            PatternError::param(
                "color",
                format!("`{c}` is not a colour of the form #rrggbb"),
            )
        })?),
        None => None,
    };
    let tol = tolerance.unwrap_or(60.0);
    if !tol.is_finite() || tol < 0.0 {
        return Err(PatternError::param(
            "tolerance",
            format!("must be ≥ 0, got {tol}"),
        ));
    }
    if bmp.width == 0 || bmp.height == 0 {
        return Err(PatternError::param("image", "the image has no pixels"));
    }
    let px = width_m / bmp.width as f64;
    // A large image is read a pixel in `f` each way (blocks of f×f pixels stand for their
    // corner), so the candidates stay within MAX_CANDIDATES however large the image.
    let pixels = bmp.width as f64 * bmp.height as f64;
    let f = ((pixels / MAX_CANDIDATES).sqrt().ceil() as usize).max(1);
    let mut kept = Vec::new();
    for y in (0..bmp.height).step_by(f) {
        for x in (0..bmp.width).step_by(f) {
            let [r, g, b, a] = bmp.rgba[(y * bmp.width + x) as usize];
            if a < 128 {
                continue;
            }
            let keep = match target {
                Some(t) => {
                    let d = ((r as f64 - t[0] as f64).powi(2)
                        + (g as f64 - t[1] as f64).powi(2)
                        + (b as f64 - t[2] as f64).powi(2))
                    .sqrt();
                    d <= tol
                }
                None => {
                    let lum = (0.2126 * r as f64 + 0.7152 * g as f64 + 0.0722 * b as f64) / 255.0;
                    lum < thr
                }
            };
            if keep {
                kept.push((x, y));
            }
        }
    }
    if kept.is_empty() {
        return Err(PatternError::param(
            "image",
            format!(
                "no pixel of `{image}` is selected ({}); adjust `threshold` or `color`",
                match color {
                    Some(c) => format!("none within {tol} of {c}"),
                    None => format!("none darker than {thr}"),
                }
            ),
        ));
    }
    let mut out = Vec::with_capacity(kept.len() * sub * sub);
    let (w2, h2) = (bmp.width as f64 / 2.0, bmp.height as f64 / 2.0);
    for &(x, y) in &kept {
        for i in 0..sub {
            for j in 0..sub {
                let fx = x as f64 + f as f64 * (i as f64 + 0.5) / sub as f64;
                let fy = y as f64 + f as f64 * (j as f64 + 0.5) / sub as f64;
                out.push(Vec3::new((fx - w2) * px, (h2 - fy) * px, 0.0));
            }
        }
    }
    Ok((out, kept.len(), px * px * (f * f * kept.len()) as f64))
}

/// A polyline and whether it is closed.
type Path = (Vec<Vec3>, bool);

/// An SVG drawing's paths scaled to `width` metres, y up, centred on the origin.
fn svg_paths(shape: &Shape, assets: &dyn Assets) -> Result<(Vec<Path>, bool), PatternError> {
    let Shape::Svg { file, width, fill } = shape else {
        unreachable!("svg_paths called on another shape")
    };
    let d = assets
        .drawing(file)
        .map_err(|e| PatternError::param("file", e))?;
    let width_m = or(*width, 20.0, "width")?;
    let all: Vec<Vec3> = d
        .paths
        .iter()
        .flat_map(|(p, _)| p.iter().map(|q| Vec3::new(q[0], -q[1], 0.0)))
        .collect();
    let b = aeroswarm_types::Aabb::from_points(&all)
        .ok_or_else(|| PatternError::param("file", format!("`{file}` has no path to draw")))?;
    let span = b.size().x.max(b.size().y);
    if span <= 0.0 {
        return Err(PatternError::param(
            "file",
            format!("`{file}`'s paths have no extent"),
        ));
    }
    let k = width_m / b.size().x.max(span * 1e-9);
    let c = b.centre();
    let paths = d
        .paths
        .iter()
        .map(|(p, closed)| {
            (
                p.iter()
                    .map(|q| (Vec3::new(q[0], -q[1], 0.0) - c) * k)
                    .collect(),
                *closed,
            )
        })
        .collect();
    Ok((paths, fill.unwrap_or(false)))
}

/// Even-odd inside test against closed polylines in the xy plane.
fn inside(p: &Vec3, rings: &[&Vec<Vec3>]) -> bool {
    let mut odd = false;
    for ring in rings {
        let n = ring.len();
        for i in 0..n {
            let a = ring[i];
            let b = ring[(i + 1) % n];
            if (a.y > p.y) != (b.y > p.y) {
                let x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
                if x > p.x {
                    odd = !odd;
                }
            }
        }
    }
    odd
}

fn ring_area(r: &[Vec3]) -> f64 {
    let n = r.len();
    (0..n)
        .map(|i| r[i].x * r[(i + 1) % n].y - r[(i + 1) % n].x * r[i].y)
        .sum::<f64>()
        .abs()
        / 2.0
}

fn fill_candidates(rings: &[&Vec<Vec3>], step: f64) -> Vec<Vec3> {
    let all: Vec<Vec3> = rings.iter().flat_map(|r| r.iter().copied()).collect();
    let Some(b) = aeroswarm_types::Aabb::from_points(&all) else {
        return Vec::new();
    };
    let count = |step: f64| ((b.size().x / step).ceil() + 1.0) * ((b.size().y / step).ceil() + 1.0);
    let mut step = step;
    while count(step) > MAX_CANDIDATES {
        step *= (count(step) / MAX_CANDIDATES).sqrt().max(1.01);
    }
    let nx = ((b.size().x / step).ceil() as usize).max(1);
    let ny = ((b.size().y / step).ceil() as usize).max(1);
    let mut out = Vec::new();
    for i in 0..=nx {
        for j in 0..=ny {
            let p = Vec3::new(
                b.min.x + b.size().x * i as f64 / nx as f64,
                b.min.y + b.size().y * j as f64 / ny as f64,
                0.0,
            );
            if inside(&p, rings) {
                out.push(p);
            }
        }
    }
    out
}

fn shape_measure(shape: &Shape, assets: &dyn Assets) -> Result<Measure, PatternError> {
    let curve = |l: f64| Measure {
        length_m: l,
        ..Default::default()
    };
    let area = |a: f64| Measure {
        area_m2: a,
        ..Default::default()
    };
    let needs_count = |what: &str| {
        Err(PatternError::node(format!(
            "a `{what}` inside a union or stack needs its own `count` (its size grows with the number of drones)"
        )))
    };
    Ok(match shape {
        Shape::Line { length, spacing } => {
            if spacing.is_some() {
                return needs_count("line with `spacing`");
            }
            curve(or(*length, 10.0, "length")?)
        }
        Shape::Wedge { .. } => return needs_count("wedge"),
        Shape::Triangle { .. } => return needs_count("triangle"),
        Shape::Circle { radius } => curve(TAU * or(*radius, 10.0, "radius")?),
        Shape::Polygon { sides, radius } => {
            let v = polygon_vertices(polygon_sides(*sides)?, or(*radius, 10.0, "radius")?);
            curve(polyline_length(&v, true))
        }
        Shape::Star {
            points,
            radius,
            inner_ratio,
        } => {
            let (p, r) = star_params(*points, *inner_ratio)?;
            curve(polyline_length(
                &star_vertices(p, or(*radius, 10.0, "radius")?, r),
                true,
            ))
        }
        Shape::Grid { spacing, width, .. } => match (spacing, width) {
            (None, Some(w)) => {
                let w = positive("width", *w)?;
                area(w * w)
            }
            _ => return needs_count("grid with `spacing`"),
        },
        Shape::Rectangle {
            width,
            height,
            fill,
        } => {
            let (w, h) = (or(*width, 20.0, "width")?, or(*height, 10.0, "height")?);
            if fill.unwrap_or(false) {
                area(w * h)
            } else {
                curve(2.0 * (w + h))
            }
        }
        Shape::Heart { size } => curve(polyline_length(
            &heart_polyline(or(*size, 10.0, "size")?, 4096),
            true,
        )),
        Shape::Sphere { radius } => {
            let r = or(*radius, 10.0, "radius")?;
            area(4.0 * PI * r * r)
        }
        Shape::Helix {
            radius,
            height,
            turns,
        } => {
            let (r, h, t) = (
                or(*radius, 5.0, "radius")?,
                or(*height, 10.0, "height")?,
                or(*turns, 3.0, "turns")?,
            );
            curve(((TAU * r * t).powi(2) + h * h).sqrt())
        }
        Shape::Cube { size, variant } => {
            let a = or(*size, 10.0, "size")?;
            match variant.unwrap_or_default() {
                CubeVariant::Surface => area(6.0 * a * a),
                CubeVariant::Edges => curve(12.0 * a),
            }
        }
        Shape::Box { size, variant } => {
            let s = box_size(*size)?;
            match variant.unwrap_or_default() {
                CubeVariant::Surface => area(2.0 * (s[0] * s[1] + s[1] * s[2] + s[0] * s[2])),
                CubeVariant::Edges => curve(4.0 * (s[0] + s[1] + s[2])),
            }
        }
        Shape::Text { .. } => curve(
            text_strokes(shape)?
                .iter()
                .map(|s| polyline_length(s, false))
                .sum(),
        ),
        Shape::Logo { .. } => area(logo_candidates(shape, assets, 1)?.2),
        Shape::Svg { .. } => {
            let (paths, fill) = svg_paths(shape, assets)?;
            if fill {
                let rings: Vec<&Vec<Vec3>> = paths.iter().map(|(p, _)| p).collect();
                let a: f64 = rings.iter().map(|r| ring_area(r)).sum();
                area(a)
            } else {
                curve(paths.iter().map(|(p, c)| polyline_length(p, *c)).sum())
            }
        }
        Shape::Points { file } => {
            let pts = assets
                .points(file)
                .map_err(|e| PatternError::param("file", e))?;
            Measure {
                fixed: Some(pts.len()),
                ..Default::default()
            }
        }
        Shape::Union { parts, split } => group_measure(parts, *split, "parts", assets)?,
        Shape::Stack { layers, split, .. } => group_measure(layers, *split, "layers", assets)?,
    })
}

fn group_measure(
    parts: &[PatternNode],
    split: Option<Split>,
    key: &str,
    assets: &dyn Assets,
) -> Result<Measure, PatternError> {
    let mut m = Measure::default();
    let mut fixed = 0usize;
    let mut all_fixed = true;
    for (i, p) in parts.iter().enumerate() {
        let pm = measure(p, assets).map_err(|e| e.within(&format!("{key}[{i}]")))?;
        m.length_m += pm.length_m;
        m.area_m2 += pm.area_m2;
        match pm.fixed {
            Some(c) => fixed += c,
            None => all_fixed = false,
        }
    }
    if all_fixed || split == Some(Split::Count) {
        m.fixed = Some(fixed);
    }
    Ok(m)
}

/// Shares `n` drones among `parts` (see [`Split`]).
pub fn split_budget(
    parts: &[PatternNode],
    split: Split,
    n: usize,
    key: &str,
    assets: &dyn Assets,
) -> Result<Vec<usize>, PatternError> {
    if parts.is_empty() {
        return Err(PatternError::param(key, "needs at least one part"));
    }
    let measures = parts
        .iter()
        .enumerate()
        .map(|(i, p)| measure(p, assets).map_err(|e| e.within(&format!("{key}[{i}]"))))
        .collect::<Result<Vec<_>, _>>()?;
    let fixed: usize = measures.iter().filter_map(|m| m.fixed).sum();
    if split == Split::Count {
        if let Some(i) = measures.iter().position(|m| m.fixed.is_none()) {
            return Err(PatternError::param(
                format!("{key}[{i}]"),
                "`split = \"count\"` needs a `count` on every part",
            ));
        }
        if fixed != n {
            return Err(PatternError::param(
                key,
                format!("the parts' counts add up to {fixed}, but the formation has {n} drones"),
            ));
        }
    }
    if fixed > n {
        return Err(PatternError::param(
            key,
            format!("the parts' counts add up to {fixed}, more than the formation's {n} drones"),
        ));
    }
    let free = n - fixed;
    let shared: Vec<usize> = (0..parts.len())
        .filter(|&i| measures[i].fixed.is_none())
        .collect();
    if shared.is_empty() && free > 0 {
        return Err(PatternError::param(
            key,
            format!("the parts' counts add up to {fixed}, but the formation has {n} drones"),
        ));
    }
    // One spacing s for every shared part: Σ L/s + Σ A/s² = free. With u = 1/s this is the
    // quadratic A·u² + L·u − free = 0.
    let l: f64 = shared.iter().map(|&i| measures[i].length_m).sum();
    let a: f64 = shared.iter().map(|&i| measures[i].area_m2).sum();
    let u = if a > 0.0 {
        (-l + (l * l + 4.0 * a * free as f64).sqrt()) / (2.0 * a)
    } else if l > 0.0 {
        free as f64 / l
    } else {
        0.0
    };
    let weights: Vec<f64> = shared
        .iter()
        .map(|&i| measures[i].length_m * u + measures[i].area_m2 * u * u)
        .collect();
    let counts = largest_remainder(&weights, free);
    let mut out: Vec<usize> = measures.iter().map(|m| m.fixed.unwrap_or(0)).collect();
    for (k, &i) in shared.iter().enumerate() {
        out[i] = counts[k];
    }
    Ok(out)
}

fn shape_points(shape: &Shape, n: usize, assets: &dyn Assets) -> Result<Vec<Vec3>, PatternError> {
    if n == 0 {
        // Still check the parameters, so a bad spec fails however many drones it gets.
        if !matches!(
            shape,
            Shape::Wedge { .. } | Shape::Triangle { .. } | Shape::Grid { .. } | Shape::Line { .. }
        ) {
            shape_measure(shape, assets)?;
        }
        return Ok(Vec::new());
    }
    Ok(match shape {
        Shape::Line { length, spacing } => {
            let len = match spacing {
                Some(s) => positive("spacing", *s)? * (n.saturating_sub(1)) as f64,
                None => or(*length, 10.0, "length")?,
            };
            if n == 1 {
                vec![Vec3::zeros()]
            } else {
                even_along(
                    &[
                        Vec3::new(-len / 2.0, 0.0, 0.0),
                        Vec3::new(len / 2.0, 0.0, 0.0),
                    ],
                    false,
                    n,
                )
            }
        }
        Shape::Wedge {
            spacing,
            half_angle,
            half_angle_deg,
        } => {
            let s = or(*spacing, 2.0, "spacing")?;
            let h = match (half_angle, half_angle_deg) {
                (Some(_), Some(_)) => {
                    return Err(PatternError::param(
                        "half_angle_deg",
                        "give `half_angle` or `half_angle_deg`, not both",
                    ));
                }
                (Some(r), None) => *r,
                (None, Some(d)) => d.to_radians(),
                (None, None) => PI / 4.0,
            };
            if !(h > 0.0 && h < PI / 2.0) {
                return Err(PatternError::param(
                    "half_angle",
                    format!("must be between 0 and π/2, got {h}"),
                ));
            }
            (0..n)
                .map(|i| {
                    if i == 0 {
                        return Vec3::zeros();
                    }
                    let rank = i.div_ceil(2) as f64;
                    let side = if i % 2 == 1 { 1.0 } else { -1.0 };
                    Vec3::new(-rank * s * h.cos(), side * rank * s * h.sin(), 0.0)
                })
                .collect()
        }
        Shape::Triangle { spacing } => {
            let s = or(*spacing, 2.0, "spacing")?;
            let mut out = Vec::with_capacity(n);
            let mut row = 0usize;
            while out.len() < n {
                for c in 0..=row {
                    if out.len() == n {
                        break;
                    }
                    out.push(Vec3::new(
                        -(row as f64) * s,
                        (c as f64 - row as f64 / 2.0) * s,
                        0.0,
                    ));
                }
                row += 1;
            }
            out
        }
        Shape::Circle { radius } => {
            let r = or(*radius, 10.0, "radius")?;
            (0..n)
                .map(|k| {
                    let a = PI / 2.0 + TAU * k as f64 / n as f64;
                    Vec3::new(r * a.cos(), r * a.sin(), 0.0)
                })
                .collect()
        }
        Shape::Polygon { sides, radius } => anchored_polygon(
            &polygon_vertices(polygon_sides(*sides)?, or(*radius, 10.0, "radius")?),
            n,
        ),
        Shape::Star {
            points,
            radius,
            inner_ratio,
        } => {
            let (p, r) = star_params(*points, *inner_ratio)?;
            anchored_polygon(&star_vertices(p, or(*radius, 10.0, "radius")?, r), n)
        }
        Shape::Grid {
            spacing,
            width,
            columns,
        } => {
            let cols = match columns {
                Some(0) => return Err(PatternError::param("columns", "must be at least 1")),
                Some(c) => *c as usize,
                None => (n as f64).sqrt().ceil() as usize,
            }
            .min(n);
            let s = match (spacing, width) {
                (Some(_), Some(_)) => {
                    return Err(PatternError::param(
                        "width",
                        "give `spacing` or `width`, not both",
                    ));
                }
                (Some(s), None) => positive("spacing", *s)?,
                (None, Some(w)) => {
                    let w = positive("width", *w)?;
                    if cols > 1 { w / (cols - 1) as f64 } else { w }
                }
                (None, None) => 2.0,
            };
            let rows = n.div_ceil(cols);
            let mut out = Vec::with_capacity(n);
            for r in 0..rows {
                let in_row = if r + 1 == rows { n - r * cols } else { cols };
                for j in 0..in_row {
                    out.push(Vec3::new(
                        (j as f64 - (in_row - 1) as f64 / 2.0) * s,
                        ((rows - 1) as f64 / 2.0 - r as f64) * s,
                        0.0,
                    ));
                }
            }
            out
        }
        Shape::Rectangle {
            width,
            height,
            fill,
        } => {
            let (w, h) = (or(*width, 20.0, "width")?, or(*height, 10.0, "height")?);
            if fill.unwrap_or(false) {
                let step = area_step(w * h, n);
                let ring = rectangle_vertices(w, h);
                let mut c = fill_candidates(&[&ring], step);
                // The boundary belongs to the area too.
                dense_along(&ring, true, step, &mut c);
                pick_area(&c, n, "rectangle")?
            } else {
                anchored_polygon(&rectangle_vertices(w, h), n)
            }
        }
        Shape::Heart { size } => {
            let s = or(*size, 10.0, "size")?;
            heart_points(s, n)
        }
        Shape::Sphere { radius } => {
            let r = or(*radius, 10.0, "radius")?;
            let golden = PI * (3.0 - 5f64.sqrt());
            (0..n)
                .map(|i| {
                    let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
                    let rho = (1.0 - z * z).max(0.0).sqrt();
                    let th = golden * i as f64;
                    Vec3::new(r * rho * th.cos(), r * rho * th.sin(), r * z)
                })
                .collect()
        }
        Shape::Helix {
            radius,
            height,
            turns,
        } => {
            let (r, h, t) = (
                or(*radius, 5.0, "radius")?,
                or(*height, 10.0, "height")?,
                or(*turns, 3.0, "turns")?,
            );
            // A helix has constant speed in its parameter, so equal steps are equal arc length.
            (0..n)
                .map(|k| {
                    let u = if n == 1 {
                        0.5
                    } else {
                        k as f64 / (n - 1) as f64
                    };
                    let a = TAU * t * u;
                    Vec3::new(r * a.cos(), r * a.sin(), -h / 2.0 + h * u)
                })
                .collect()
        }
        Shape::Cube { size, variant } => {
            let a = or(*size, 10.0, "size")?;
            box_points([a, a, a], variant.unwrap_or_default(), n)?
        }
        Shape::Box { size, variant } => {
            box_points(box_size(*size)?, variant.unwrap_or_default(), n)?
        }
        Shape::Text { .. } => {
            let st = text_strokes(shape)?;
            let len: f64 = st.iter().map(|s| polyline_length(s, false)).sum();
            let step = curve_step(len, n);
            let mut c = Vec::new();
            for s in &st {
                dense_along(s, false, step, &mut c);
            }
            pick_along(&c, n, "text")?
        }
        Shape::Logo { .. } => {
            let (_, kept, _) = logo_candidates(shape, assets, 1)?;
            // At least 16 candidates per drone, up to 8×8 sub-samples per pixel.
            let sub = ((16.0 * n as f64 / kept as f64).sqrt().ceil() as usize).clamp(1, 8);
            let (c, _, _) = logo_candidates(shape, assets, sub)?;
            pick_area(&c, n, "logo")?
        }
        Shape::Svg { .. } => {
            let (paths, fill) = svg_paths(shape, assets)?;
            let mut c;
            if fill {
                let rings: Vec<&Vec<Vec3>> = paths.iter().map(|(p, _)| p).collect();
                let a: f64 = rings.iter().map(|r| ring_area(r)).sum();
                let len: f64 = paths.iter().map(|(p, _)| polyline_length(p, true)).sum();
                // A drawing that encloses nothing (a single line) has no inside to fill.
                if a.is_nan() || a <= 1e-9 * len * len {
                    return Err(PatternError::param(
                        "fill",
                        "the drawing encloses no area (its paths are lines); use fill = false",
                    ));
                }
                let step = area_step(a, n).max(len / MAX_CANDIDATES);
                c = fill_candidates(&rings, step);
                for (p, _) in &paths {
                    dense_along(p, true, step, &mut c);
                }
                pick_area(&c, n, "svg")?
            } else {
                let len: f64 = paths.iter().map(|(p, cl)| polyline_length(p, *cl)).sum();
                let step = curve_step(len, n);
                c = Vec::new();
                for (p, cl) in &paths {
                    dense_along(p, *cl, step, &mut c);
                }
                pick_along(&c, n, "svg")?
            }
        }
        Shape::Points { file } => {
            let pts = assets
                .points(file)
                .map_err(|e| PatternError::param("file", e))?;
            if pts.len() < n {
                return Err(PatternError::param(
                    "file",
                    format!(
                        "`{file}` holds {} points, fewer than the {n} drones",
                        pts.len()
                    ),
                ));
            }
            if pts.len() == n {
                pts.to_vec()
            } else {
                pick(&pts, n, "points")?
            }
        }
        Shape::Union { parts, split } => {
            let counts = split_budget(parts, split.unwrap_or_default(), n, "parts", assets)?;
            let mut out = Vec::with_capacity(n);
            for (i, (p, c)) in parts.iter().zip(counts).enumerate() {
                out.extend(build(p, c, assets).map_err(|e| e.within(&format!("parts[{i}]")))?);
            }
            out
        }
        Shape::Stack { layers, gap, split } => {
            let g = or(*gap, 5.0, "gap")?;
            let counts = split_budget(layers, split.unwrap_or_default(), n, "layers", assets)?;
            let mut out = Vec::with_capacity(n);
            let mid = (layers.len() as f64 - 1.0) / 2.0;
            for (i, (p, c)) in layers.iter().zip(counts).enumerate() {
                let dz = (i as f64 - mid) * g;
                out.extend(
                    build(p, c, assets)
                        .map_err(|e| e.within(&format!("layers[{i}]")))?
                        .into_iter()
                        .map(|q| q + Vec3::new(0.0, 0.0, dz)),
                );
            }
            out
        }
    })
}

fn box_points(s: [f64; 3], variant: CubeVariant, n: usize) -> Result<Vec<Vec3>, PatternError> {
    match variant {
        CubeVariant::Surface => {
            let area = 2.0 * (s[0] * s[1] + s[1] * s[2] + s[0] * s[2]);
            pick_area(&box_surface_candidates(s, area_step(area, n)), n, "box")
        }
        CubeVariant::Edges => {
            let step = curve_step(4.0 * (s[0] + s[1] + s[2]), n);
            let mut c = Vec::new();
            for [a, b] in box_edges(s) {
                dense_along(&[a, b], false, step, &mut c);
            }
            pick_along(&c, n, "box")
        }
    }
}
