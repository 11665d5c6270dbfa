//! Drone colours: each drone shows its light track's colour (`lights.json`), or, in a folder
//! without one, the colour its current formation gives it (through the assignment, as
//! `plan.json` lists them), or the formation's colour from a fixed palette when the show gives
//! none. Parked drones are off (black in the show) and drawn dim grey so they
//! stay visible on a dark background.

use crate::folder::ShowFolder;

/// Colours for formations without their own, in formation order (colour-blind-safe, Okabe–Ito).
pub const PALETTE: [[u8; 3]; 8] = [
    [86, 180, 233],
    [230, 159, 0],
    [0, 158, 115],
    [240, 228, 66],
    [0, 114, 178],
    [213, 94, 0],
    [204, 121, 167],
    [220, 220, 220],
];

/// How an "off" (black) drone is drawn.
pub const OFF: [u8; 3] = [70, 70, 78];

/// Before the first formation starts.
pub const BEFORE: [u8; 3] = [200, 200, 200];

/// Colour of vehicle type `k` of a mixed fleet: the palette backwards from its last colour
/// but one (so the first types differ from the first formations' colours, and none is the
/// near-white of the parked and the unlit).
pub fn type_color(k: usize) -> [u8; 3] {
    let m = PALETTE.len() - 1;
    PALETTE[m - 1 - k % m]
}

/// Each type's dot size against the smallest type's: the ratio of their body radii, within
/// 1 and `most` (the viewer and the GIF draw a mixed fleet's drones at these).
pub fn type_sizes(v: &aeroswarm_plan::fleet::Vehicles, most: f64) -> Vec<f64> {
    let smallest = v
        .types
        .iter()
        .map(|t| t.body_radius_m)
        .filter(|&r| r > 0.0)
        .fold(f64::INFINITY, f64::min);
    v.types
        .iter()
        .map(|t| {
            if smallest.is_finite() && t.body_radius_m > 0.0 {
                (t.body_radius_m / smallest).clamp(1.0, most)
            } else {
                1.0
            }
        })
        .collect()
}

/// The colour of formation `k` when it gives none.
pub fn formation_color(k: usize) -> [u8; 3] {
    PALETTE[k % PALETTE.len()]
}

/// Every drone's colour in formation `k` (`None`: before the first formation).
pub fn colors_for_phase(folder: &ShowFolder, k: Option<usize>) -> Vec<[u8; 3]> {
    let n = folder.drones();
    let Some(k) = k else {
        return vec![BEFORE; n];
    };
    match &folder.phases[k].colors {
        Some(c) => c
            .iter()
            .map(|&c| if c == [0, 0, 0] { OFF } else { c })
            .collect(),
        None => vec![formation_color(k); n],
    }
}

/// Every drone's colour at `t`: its light track's when the folder has them, else its phase's.
pub fn colors_at(folder: &ShowFolder, t: f64) -> Vec<[u8; 3]> {
    match &folder.lights {
        Some(l) => (0..folder.drones())
            .map(|d| match l.color_at(d, t) {
                [0, 0, 0] => OFF,
                c => c,
            })
            .collect(),
        None => colors_for_phase(folder, folder.phase_at(t)),
    }
}
