//! The GIF's one fixed palette: a 6×6×6 colour cube (216 entries), a 39-step grey ramp, and
//! one transparent entry that later frames use for pixels that did not change.
//!
//! Written here rather than quantised per frame (NeuQuant, median cut) because a fixed table
//! is deterministic, costs one table lookup per pixel, and keeps colours from flickering
//! between frames; a drone's colour is off by at most half a cube step (26 per channel).

/// Cube levels per channel.
const LEVELS: [u8; 6] = [0, 51, 102, 153, 204, 255];

/// Grey ramp entries after the cube.
const GREYS: usize = 39;

/// The transparent index (the last entry).
pub const TRANSPARENT: u8 = 255;

/// The palette as `r, g, b` bytes (256 entries).
pub fn rgb_table() -> Vec<u8> {
    let mut t = Vec::with_capacity(256 * 3);
    for r in LEVELS {
        for g in LEVELS {
            for b in LEVELS {
                t.extend([r, g, b]);
            }
        }
    }
    for k in 0..GREYS {
        let v = (k * 255 / (GREYS - 1)) as u8;
        t.extend([v, v, v]);
    }
    t.extend([0, 0, 0]);
    t
}

fn cube(v: u8) -> usize {
    (v as usize * 5 + 127) / 255
}

/// The palette index of one colour: the grey ramp for near-greys (which the cube renders
/// coarsely), else the nearest cube entry.
pub fn index_of(r: u8, g: u8, b: u8) -> u8 {
    let (lo, hi) = (r.min(g).min(b), r.max(g).max(b));
    if hi - lo <= 6 {
        let v = (r as usize + g as usize + b as usize) / 3;
        return (216 + (v * (GREYS - 1) + 127) / 255) as u8;
    }
    (cube(r) * 36 + cube(g) * 6 + cube(b)) as u8
}

/// Indexes an RGB image.
pub fn index_image(rgb: &[u8]) -> Vec<u8> {
    rgb.chunks_exact(3)
        .map(|p| index_of(p[0], p[1], p[2]))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn every_colour_maps_within_half_a_step(r: u8, g: u8, b: u8) {
            let t = rgb_table();
            let i = index_of(r, g, b) as usize;
            prop_assert!(i != TRANSPARENT as usize);
            for (c, v) in [r, g, b].into_iter().enumerate() {
                let got = t[3 * i + c] as i32;
                prop_assert!((got - v as i32).abs() <= 26, "{v} -> {got}");
            }
        }
    }

    #[test]
    fn table_has_256_entries_and_exact_primaries() {
        let t = rgb_table();
        assert_eq!(t.len(), 256 * 3);
        let i = index_of(255, 0, 0) as usize;
        assert_eq!(&t[3 * i..3 * i + 3], &[255, 0, 0]);
        let g = index_of(128, 128, 128) as usize;
        assert!((216..255).contains(&g));
    }
}
