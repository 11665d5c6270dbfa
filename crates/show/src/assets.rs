//! File-backed pattern data: PNG logos, SVG drawings and point lists, read relative to the show
//! file and cached so a pattern that is measured and then built reads its file once.

use aeroswarm_patterns::{Assets, Bitmap, Drawing};
use aeroswarm_types::Vec3;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::Mutex;

/// Reads assets from files relative to a base folder (the show file's folder).
#[derive(Debug, Default)]
pub struct FileAssets {
    base: PathBuf,
    bitmaps: Mutex<HashMap<String, Arc<Bitmap>>>,
    drawings: Mutex<HashMap<String, Arc<Drawing>>>,
    points: Mutex<HashMap<String, Arc<Vec<Vec3>>>>,
}

impl FileAssets {
    /// Assets relative to `base`.
    pub fn new(base: impl Into<PathBuf>) -> Self {
        FileAssets {
            base: base.into(),
            ..Default::default()
        }
    }

    fn resolve(&self, path: &str) -> PathBuf {
        let p = Path::new(path);
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.base.join(p)
        }
    }
}

fn read_err(path: &Path, e: std::io::Error) -> String {
    match e.kind() {
        std::io::ErrorKind::NotFound => format!("file `{}` not found", path.display()),
        _ => format!("cannot read `{}`: {e}", path.display()),
    }
}

impl Assets for FileAssets {
    fn bitmap(&self, path: &str) -> Result<Arc<Bitmap>, String> {
        if let Some(b) = self
            .bitmaps
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .get(path)
        {
            return Ok(b.clone());
        }
        let full = self.resolve(path);
        let bytes = crate::io::read_bounded(&full, aeroswarm_types::limits::MAX_FILE_BYTES)
            .map_err(|e| read_err(&full, e))?;
        let not_png =
            |e: image::ImageError| format!("`{}` is not a readable PNG image: {e}", full.display());
        // The size is read from the header before any pixel is decoded.
        let mut reader =
            image::ImageReader::with_format(std::io::Cursor::new(&bytes), image::ImageFormat::Png);
        let (w, h) = reader.into_dimensions().map_err(not_png)?;
        let max = aeroswarm_types::limits::MAX_IMAGE_PIXELS;
        if w as u64 * h as u64 > max {
            return Err(format!(
                "`{}` is {w}×{h} pixels, more than the limit of {max} (MAX_IMAGE_PIXELS); \
                 scale it down",
                full.display()
            ));
        }
        reader =
            image::ImageReader::with_format(std::io::Cursor::new(&bytes), image::ImageFormat::Png);
        let img = reader.decode().map_err(not_png)?.to_rgba8();
        let b = Arc::new(Bitmap {
            width: img.width(),
            height: img.height(),
            rgba: img.pixels().map(|p| p.0).collect(),
        });
        self.bitmaps
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .insert(path.to_string(), b.clone());
        Ok(b)
    }

    fn drawing(&self, path: &str) -> Result<Arc<Drawing>, String> {
        if let Some(d) = self
            .drawings
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .get(path)
        {
            return Ok(d.clone());
        }
        let full = self.resolve(path);
        let text = crate::io::read_text(&full).map_err(|e| read_err(&full, e))?;
        let d = Arc::new(parse_svg(&text).map_err(|e| format!("`{}`: {e}", full.display()))?);
        self.drawings
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .insert(path.to_string(), d.clone());
        Ok(d)
    }

    fn points(&self, path: &str) -> Result<Arc<Vec<Vec3>>, String> {
        if let Some(p) = self
            .points
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .get(path)
        {
            return Ok(p.clone());
        }
        let full = self.resolve(path);
        let text = crate::io::read_text(&full).map_err(|e| read_err(&full, e))?;
        let pts = Arc::new(parse_points(&text, &full)?);
        self.points
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .insert(path.to_string(), pts.clone());
        Ok(pts)
    }
}

/// Reads a point list: JSON (`[[x, y, z], ...]` or `[{"x":..,"y":..,"z":..}, ...]`) when the
/// file name ends in `.json`, else CSV with an `x,y,z` header.
pub fn parse_points(text: &str, path: &Path) -> Result<Vec<Vec3>, String> {
    let name = path.display();
    let pts: Vec<Vec3> = if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
    {
        #[derive(serde::Deserialize)]
        #[serde(untagged)]
        enum P {
            Arr([f64; 3]),
            Obj { x: f64, y: f64, z: f64 },
        }
        let v: Vec<P> = serde_json::from_str(text).map_err(|e| {
            format!(
                "{name}:{}:{}: expected a list of [x, y, z] points: {e}",
                e.line(),
                e.column()
            )
        })?;
        v.into_iter()
            .map(|p| match p {
                P::Arr([x, y, z]) | P::Obj { x, y, z } => Vec3::new(x, y, z),
            })
            .collect()
    } else {
        let mut rdr = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let headers = rdr.headers().map_err(|e| format!("{name}: {e}"))?.clone();
        let col = |h: &str| {
            headers
                .iter()
                .position(|x| x.eq_ignore_ascii_case(h))
                .ok_or_else(|| {
                    format!(
                        "{name}:1: the CSV header must name columns x, y and z, found `{}`",
                        headers.iter().collect::<Vec<_>>().join(",")
                    )
                })
        };
        let (cx, cy, cz) = (col("x")?, col("y")?, col("z")?);
        let mut out = Vec::new();
        for rec in rdr.records() {
            let rec = rec.map_err(|e| format!("{name}: {e}"))?;
            let line = rec.position().map_or(0, |p| p.line());
            let get = |i: usize, axis: &str| -> Result<f64, String> {
                let s = rec.get(i).unwrap_or("");
                s.parse::<f64>()
                    .map_err(|_| format!("{name}:{line}: `{axis}` is not a number: `{s}`"))
            };
            out.push(Vec3::new(get(cx, "x")?, get(cy, "y")?, get(cz, "z")?));
        }
        out
    };
    if let Some(i) = pts.iter().position(|p| !aeroswarm_types::is_finite(p)) {
        return Err(format!("{name}: point {i} is not finite"));
    }
    if pts.is_empty() {
        return Err(format!("{name}: holds no points"));
    }
    Ok(pts)
}

/// Flattens every shape of an SVG document (`path`, `polygon`, `polyline`, `line`, `rect`,
/// `circle`, `ellipse`, with their `transform`s) into polylines in user units.
pub fn parse_svg(text: &str) -> Result<Drawing, String> {
    let doc =
        roxmltree::Document::parse(text).map_err(|e| format!("not a valid SVG document: {e}"))?;
    let mut d = Drawing::default();
    for node in doc.descendants().filter(|n| n.is_element()) {
        let mut shapes: Vec<Subpath> = Vec::new();
        let num = |a: &str| {
            node.attribute(a)
                .and_then(|v| v.trim().trim_end_matches("px").parse::<f64>().ok())
                .unwrap_or(0.0)
        };
        match node.tag_name().name() {
            "path" => {
                let Some(data) = node.attribute("d") else {
                    continue;
                };
                shapes.extend(flatten_path(data)?);
            }
            "polygon" | "polyline" => {
                let Some(pts) = node.attribute("points") else {
                    continue;
                };
                let v: Vec<[f64; 2]> = svgtypes::PointsParser::from(pts)
                    .map(|(x, y)| [x, y])
                    .collect();
                if v.len() >= 2 {
                    shapes.push((v, node.tag_name().name() == "polygon"));
                }
            }
            "line" => shapes.push((vec![[num("x1"), num("y1")], [num("x2"), num("y2")]], false)),
            "rect" => {
                let (x, y, w, h) = (num("x"), num("y"), num("width"), num("height"));
                if w > 0.0 && h > 0.0 {
                    shapes.push((vec![[x, y], [x + w, y], [x + w, y + h], [x, y + h]], true));
                }
            }
            "circle" | "ellipse" => {
                let (cx, cy) = (num("cx"), num("cy"));
                let (rx, ry) = if node.tag_name().name() == "circle" {
                    (num("r"), num("r"))
                } else {
                    (num("rx"), num("ry"))
                };
                if rx > 0.0 && ry > 0.0 {
                    let k = 96;
                    let ring = (0..k)
                        .map(|i| {
                            let a = std::f64::consts::TAU * i as f64 / k as f64;
                            [cx + rx * a.cos(), cy + ry * a.sin()]
                        })
                        .collect();
                    shapes.push((ring, true));
                }
            }
            _ => continue,
        }
        // Compose the transforms of the element and its ancestors.
        let mut ts = Vec::new();
        for a in node.ancestors().filter(|a| a.is_element()) {
            if let Some(t) = a.attribute("transform") {
                let t: svgtypes::Transform =
                    t.parse().map_err(|e| format!("bad transform `{t}`: {e}"))?;
                ts.push(t);
            }
        }
        for (mut pts, closed) in shapes {
            for t in &ts {
                for p in pts.iter_mut() {
                    *p = [t.a * p[0] + t.c * p[1] + t.e, t.b * p[0] + t.d * p[1] + t.f];
                }
            }
            d.paths.push((pts, closed));
        }
    }
    if d.paths.is_empty() {
        return Err(
            "the SVG has no path, polygon, polyline, line, rect, circle or ellipse to draw".into(),
        );
    }
    Ok(d)
}

/// A flattened SVG subpath and whether it is closed.
type Subpath = (Vec<[f64; 2]>, bool);

fn flatten_path(data: &str) -> Result<Vec<Subpath>, String> {
    use svgtypes::SimplePathSegment as S;
    const STEPS: usize = 24;
    let mut out: Vec<Subpath> = Vec::new();
    let mut cur: Vec<[f64; 2]> = Vec::new();
    let mut last = [0.0, 0.0];
    let flush = |cur: &mut Vec<[f64; 2]>, closed: bool, out: &mut Vec<Subpath>| {
        if cur.len() >= 2 {
            out.push((std::mem::take(cur), closed));
        } else {
            cur.clear();
        }
    };
    for seg in svgtypes::SimplifyingPathParser::from(data) {
        let seg = seg.map_err(|e| format!("bad path data: {e}"))?;
        match seg {
            S::MoveTo { x, y } => {
                flush(&mut cur, false, &mut out);
                cur.push([x, y]);
                last = [x, y];
            }
            S::LineTo { x, y } => {
                if cur.is_empty() {
                    cur.push(last);
                }
                cur.push([x, y]);
                last = [x, y];
            }
            S::CurveTo {
                x1,
                y1,
                x2,
                y2,
                x,
                y,
            } => {
                if cur.is_empty() {
                    cur.push(last);
                }
                let p0 = last;
                for i in 1..=STEPS {
                    let t = i as f64 / STEPS as f64;
                    let u = 1.0 - t;
                    let b = |a: f64, b1: f64, b2: f64, c: f64| {
                        u * u * u * a + 3.0 * u * u * t * b1 + 3.0 * u * t * t * b2 + t * t * t * c
                    };
                    cur.push([b(p0[0], x1, x2, x), b(p0[1], y1, y2, y)]);
                }
                last = [x, y];
            }
            S::Quadratic { x1, y1, x, y } => {
                if cur.is_empty() {
                    cur.push(last);
                }
                let p0 = last;
                for i in 1..=STEPS {
                    let t = i as f64 / STEPS as f64;
                    let u = 1.0 - t;
                    cur.push([
                        u * u * p0[0] + 2.0 * u * t * x1 + t * t * x,
                        u * u * p0[1] + 2.0 * u * t * y1 + t * t * y,
                    ]);
                }
                last = [x, y];
            }
            S::ClosePath => {
                if let Some(first) = cur.first().copied() {
                    last = first;
                }
                flush(&mut cur, true, &mut out);
            }
        }
    }
    flush(&mut cur, false, &mut out);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn svg_shapes_and_transforms_flatten() {
        let svg = r#"<svg xmlns="http://www.w3.org/2000/svg"><g transform="translate(10,0)">
            <path d="M0 0 L10 0 L10 10 Z"/><rect x="0" y="0" width="5" height="5"/></g>
            <circle cx="0" cy="0" r="2"/></svg>"#;
        let d = parse_svg(svg).unwrap();
        assert_eq!(d.paths.len(), 3);
        assert_eq!(d.paths[0].0[1], [20.0, 0.0]);
        assert!(d.paths[0].1);
        assert!(
            parse_svg("<svg xmlns=\"http://www.w3.org/2000/svg\"><g/></svg>")
                .unwrap_err()
                .contains("no path")
        );
        assert!(parse_svg("<svg").unwrap_err().contains("not a valid SVG"));
    }

    #[test]
    fn point_files_parse_and_report_lines() {
        let p = parse_points("x,y,z\n1,2,3\n4,5,6\n", Path::new("a.csv")).unwrap();
        assert_eq!(p[1], Vec3::new(4.0, 5.0, 6.0));
        let e = parse_points("x,y,z\n1,2,3\n4,oops,6\n", Path::new("a.csv")).unwrap_err();
        assert!(e.contains("a.csv:3") && e.contains("`y`"), "{e}");
        assert!(
            parse_points("a,b\n1,2\n", Path::new("a.csv"))
                .unwrap_err()
                .contains("header")
        );
        let j = parse_points("[[1,2,3],{\"x\":1,\"y\":1,\"z\":1}]", Path::new("p.json")).unwrap();
        assert_eq!(j.len(), 2);
    }
}
