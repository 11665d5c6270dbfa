//! Text as strokes of a Hershey single-stroke font.
//!
//! The Hershey fonts were originally created by Dr. A. V. Hershey while working at the U. S.
//! National Bureau of Standards; the format of the font data was originally created by James Hurt,
//! Cognition, Inc. The glyph data comes from the `vector-text-hershey` crate. Single-stroke fonts
//! suit drones: a stroke is a line of lights, not an outline around an empty letter.

use crate::error::PatternError;
use crate::spec::Align;
use aeroswarm_types::Vec3;
use vector_text_core::Renderer;
use vector_text_hershey::{HersheyFont, HersheyRenderer};

/// The font names `text` accepts.
pub const FONTS: &[&str] = &[
    "romans", "romand", "romant", "romanc", "scripts", "scriptc", "italicc", "greeks", "cyrilc",
    "gotheng",
];

fn font(name: &str) -> Option<HersheyFont> {
    Some(match name {
        "romans" => HersheyFont::Romans,
        "romand" => HersheyFont::Romand,
        "romant" => HersheyFont::Romant,
        "romanc" => HersheyFont::Romanc,
        "scripts" => HersheyFont::Scripts,
        "scriptc" => HersheyFont::Scriptc,
        "italicc" => HersheyFont::Italicc,
        "greeks" => HersheyFont::Greeks,
        "cyrilc" => HersheyFont::Cyrilc,
        "gotheng" => HersheyFont::Gotheng,
        _ => return None,
    })
}

/// Hershey units from the top of a capital to the baseline in the Roman fonts.
const CAP_UNITS: f64 = 21.0;

/// Layout options for [`strokes`].
#[derive(Debug, Clone)]
pub struct TextStyle<'a> {
    /// Font name, one of [`FONTS`].
    pub font: &'a str,
    /// Capital height (m).
    pub height_m: f64,
    /// Gap between letters, as a fraction of the height.
    pub letter_gap: f64,
    /// Distance between baselines, as a multiple of the height.
    pub line_spacing: f64,
    /// Alignment of the lines.
    pub align: Align,
}

/// The strokes of `text` laid out in the xy plane (reading along +x, up is +y), the block
/// centred on the origin. Each stroke is an open polyline.
pub fn strokes(text: &str, style: &TextStyle<'_>) -> Result<Vec<Vec<Vec3>>, PatternError> {
    if font(style.font).is_none() {
        return Err(PatternError::param(
            "font",
            format!("unknown font `{}`; fonts: {}", style.font, FONTS.join(", ")),
        ));
    }
    if text.trim().is_empty() {
        return Err(PatternError::param(
            "text",
            "must have at least one visible character",
        ));
    }
    let unit = style.height_m / CAP_UNITS;
    let gap = style.letter_gap * style.height_m;
    let mut lines: Vec<(Vec<Vec<Vec3>>, f64)> = Vec::new(); // strokes of a line, its width
    for line in text.split('\n') {
        let mut cursor = 0.0;
        let mut line_strokes = Vec::new();
        let mut first = true;
        for ch in line.chars() {
            if ch == ' ' {
                cursor += 0.5 * style.height_m + if first { 0.0 } else { gap };
                first = true;
                continue;
            }
            let glyph = glyph_strokes(ch, style.font)?;
            let (min_x, max_x) = glyph
                .iter()
                .flatten()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                    (a.min(p[0]), b.max(p[0]))
                });
            if !first {
                cursor += gap;
            }
            first = false;
            for s in glyph {
                line_strokes.push(
                    s.iter()
                        // Hershey y points down; the baseline sits at +9 units.
                        .map(|p| {
                            Vec3::new(cursor + (p[0] - min_x) * unit, (9.0 - p[1]) * unit, 0.0)
                        })
                        .collect(),
                );
            }
            cursor += (max_x - min_x) * unit;
        }
        lines.push((line_strokes, cursor));
    }
    let block_width = lines.iter().map(|l| l.1).fold(0.0, f64::max);
    let mut out = Vec::new();
    for (i, (line_strokes, width)) in lines.into_iter().enumerate() {
        let dx = match style.align {
            Align::Left => 0.0,
            Align::Center => (block_width - width) / 2.0,
            Align::Right => block_width - width,
        };
        let dy = -(i as f64) * style.line_spacing * style.height_m;
        for s in line_strokes {
            out.push(
                s.into_iter()
                    .map(|p| p + Vec3::new(dx, dy, 0.0))
                    .collect::<Vec<_>>(),
            );
        }
    }
    // Centre the block on the origin.
    let all: Vec<Vec3> = out.iter().flatten().copied().collect();
    if let Some(b) = aeroswarm_types::Aabb::from_points(&all) {
        let c = b.centre();
        for s in &mut out {
            for p in s.iter_mut() {
                *p -= Vec3::new(c.x, c.y, 0.0);
            }
        }
    }
    Ok(out)
}

/// Strokes of one glyph in raw Hershey units, `[x, y]` with y down.
fn glyph_strokes(ch: char, font_name: &str) -> Result<Vec<Vec<[f64; 2]>>, PatternError> {
    let f = font(font_name).expect("checked by caller");
    let mut buf = [0u8; 4];
    let pts = HersheyRenderer::render_text(ch.encode_utf8(&mut buf), f);
    let mut strokes: Vec<Vec<[f64; 2]>> = Vec::new();
    for p in pts {
        let q = [p.x as f64, p.y as f64];
        if !p.pen || strokes.is_empty() {
            strokes.push(vec![q]);
        } else if let Some(s) = strokes.last_mut() {
            s.push(q);
        }
    }
    strokes.retain(|s| s.len() >= 2);
    if strokes.is_empty() {
        return Err(PatternError::param(
            "text",
            format!("character {ch:?} is not in font `{font_name}`"),
        ));
    }
    Ok(strokes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn style(h: f64) -> TextStyle<'static> {
        TextStyle {
            font: "romans",
            height_m: h,
            letter_gap: 0.3,
            line_spacing: 1.6,
            align: Align::Center,
        }
    }

    #[test]
    fn capital_height_is_the_requested_height() {
        let s = strokes("H", &style(10.0)).unwrap();
        let pts: Vec<Vec3> = s.into_iter().flatten().collect();
        let b = aeroswarm_types::Aabb::from_points(&pts).unwrap();
        assert!((b.size().y - 10.0).abs() < 1e-9, "{}", b.size().y);
    }

    #[test]
    fn unknown_characters_and_fonts_are_errors() {
        assert!(
            strokes("é", &style(5.0))
                .unwrap_err()
                .message
                .contains("not in font")
        );
        let mut st = style(5.0);
        st.font = "comic";
        assert_eq!(strokes("A", &st).unwrap_err().field, "font");
        assert!(strokes("  ", &style(5.0)).is_err());
    }
}
