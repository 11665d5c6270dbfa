//! Skybrush's compiled show, `.skyc`: what Skybrush Live loads to fly a show and Skybrush
//! Viewer plays.
//!
//! The file is a ZIP archive whose `show.json` (version 1) holds, per drone, a trajectory of
//! Bézier segments and a light program, as Skybrush's own loader reads them
//! (skybrush-io/skybrush.js `packages/show-format`, and libskybrush for the light bytecode):
//!
//! - **Frame**: Skybrush's show coordinates are NWU (x north, y west, z up, metres) with no
//!   geographic origin here; aeroswarm's ENU positions are rotated into it (`x = y_enu`,
//!   `y = −x_enu`).
//! - **Trajectory**: `points` `[t, [x, y, z], control]`, the segment ending at a point being
//!   the Bézier curve over the previous point, `control` and this point: cubic with two
//!   control points, a straight line with none. Skybrush's loader takes at most two, so each
//!   planned quintic (rest to rest along a straight line) is split into cubic Hermite pieces,
//!   exact in position and velocity at every knot, as many as keep the position within the
//!   tolerance (the quintic's fourth derivative bounds the error: `|Δ|·360·h⁴/384` for a piece
//!   of `h` of the segment). Knots fall on whole milliseconds (Skybrush Server rounds segment
//!   durations to 1 ms). `takeoffTime` is 0: point times are show times.
//! - **Lights**: a program in libskybrush's bytecode, base64: `SET_COLOR r g b d` shows a
//!   colour for `d`, `FADE_TO_COLOR r g b d` fades to it over `d`, `SET_BLACK d`, `END`;
//!   durations are LEB128 varints in ticks of 20 ms (50 per second), times rounded to ticks
//!   from the show's start so no rounding accumulates.
//!
//! - **Yaw**: with headings, `settings.yawControl` (version 1): `setpoints` `[t, yaw°]`,
//!   yaw in degrees clockwise from the show's x axis (north here; Skybrush Studio's
//!   `sbstudio/model/yaw.py`: "yaw angle … in degrees, CW"), unwrapped, linear between
//!   setpoints as the viewer plays them (skybrush.js `yaw-control.ts`). A turn is sampled
//!   densely enough that the straight lines stay within [`YAW_TOLERANCE_DEG`] of it; their
//!   slopes are chords of the turn, so no faster than it. `validation.maxYawRate` (°/s) is the
//!   plan's limit.
//!
//! The pieces written are not the certified quintics, so what is written is certified again,
//! as pieces, by [`aeroswarm_plan::curves::certify_curves`] — the certificate `aeroswarm import`
//! runs on any `.skyc` ([`read`]) — against the plan's envelope, with the speed and
//! acceleration limits [`ACCEL_SLACK`] wider (what `validation` then says).

use aeroswarm_mission::lights::{Key, Lights};
use aeroswarm_plan::curves::{BezierPiece, Curves, certify_curves};
use aeroswarm_plan::quintic::Quintic;
use aeroswarm_plan::{Certificate, Envelope, Plan};
use aeroswarm_types::Vec3;
use base64::Engine;
use serde_json::json;
use std::io::Write;

pub mod read;

/// How far the written yaw setpoints' straight lines may stray from a planned turn (°).
pub const YAW_TOLERANCE_DEG: f64 = 0.25;

/// Drone `d`'s heading as Skybrush yaw setpoints `[t, yaw°]` (clockwise from north, which is
/// the NWU show's x axis: `90° − ψ_ENU`), or `None` when the plan has no headings.
fn yaw_setpoints(plan: &Plan, d: usize) -> Option<Vec<[f64; 2]>> {
    let track = plan.yaw.get(d)?;
    let deg = |y: f64| 90.0 - y.to_degrees();
    let mut out = vec![[ms(track.first()?.t0), deg(track.first()?.y0)]];
    for s in track {
        if s.y0 != s.y1 {
            let (_, acc) = s.peaks();
            // Linear interpolation strays at most h²·max|ψ''|/8 from the blend.
            let h = (8.0 * YAW_TOLERANCE_DEG.to_radians() / acc.max(1e-12))
                .sqrt()
                .min(s.duration_s / 4.0);
            let n = (s.duration_s / h).ceil().max(1.0) as usize;
            for k in 1..=n {
                // On the millisecond grid, and the yaw there: each line is a chord of the turn.
                let t = ms(s.t0 + s.duration_s * k as f64 / n as f64);
                out.push([t, deg(s.eval(t).0)]);
            }
        } else if s.t1() > out.last().map_or(0.0, |p| p[0]) + 1e-9 {
            out.push([ms(s.t1()), deg(s.y1)]);
        }
    }
    out.dedup_by(|b, a| (b[0] - a[0]).abs() < 1e-9);
    Some(out)
}

/// Light program ticks per second.
pub const TICKS_PER_S: f64 = 50.0;

/// How far above the plan's limits the pieces' speed and acceleration may go (a fraction):
/// cubic pieces cannot follow a quintic's acceleration exactly, and the planner times
/// transitions at the limit.
pub const ACCEL_SLACK: f64 = 0.02;

/// `q` as cubic pieces within `tol_m` of it, no control point below `floor` (so no piece
/// goes below it: a Bézier curve stays in its control points' hull).
pub fn bezier_pieces(q: &Quintic, tol_m: f64, floor: f64) -> Vec<BezierPiece> {
    let (start, end) = (ms(q.t0), ms(q.t1()));
    // Skybrush's loader takes segments of 1 ms to 65.535 s: long holds and transitions are
    // cut into pieces of at most a minute, holds shorter than a millisecond dropped.
    let minutes = ((end - start) / 60.0).ceil().max(1.0) as usize;
    if q.is_hold() {
        let cuts: Vec<f64> = (0..=minutes)
            .map(|i| ms(start + (end - start) * i as f64 / minutes as f64))
            .collect();
        return cuts
            .windows(2)
            .filter(|w| w[1] - w[0] >= 1e-3 - 1e-9)
            .map(|w| BezierPiece::line(w[0], w[1], q.p0, q.p1))
            .collect();
    }
    // Enough pieces for the position (error ≤ |Δ|·360·h⁴/384) and for the acceleration, whose
    // error (≤ |Δ|·30·h²/T²) must stay within ACCEL_SLACK of the quintic's peak (5.77·|Δ|/T²).
    let for_position = (q.path_rate() * 360.0 / 384.0 / tol_m.max(1e-6)).powf(0.25);
    let for_accel = (30.0 / 5.77 / ACCEL_SLACK).sqrt();
    // A turn also in pieces of at most 1/8 rad, where a cubic strays from the arc by about
    // ρ·2⁻¹²/384 (the certificate measures the curves as written either way).
    let for_turn = q.turn.map_or(0.0, |t| 8.0 * t.angle_rad.abs());
    let k = (for_position.max(for_accel).max(for_turn).ceil() as usize).max(minutes);
    // Knots on whole milliseconds, the segment's ends too (the previous piece ended at its
    // start rounded the same way), none closer than half a millisecond to another.
    let mut knots: Vec<f64> = (1..k)
        .map(|i| ms(q.t0 + q.duration_s * i as f64 / k as f64))
        .filter(|&t| t > start + 5e-4 && t < end - 5e-4)
        .collect();
    knots.dedup();
    if end > start + 5e-4 {
        knots.push(end);
    }
    let at = |t: f64| q.eval(t.clamp(q.t0, q.t1()));
    let mut out = Vec::with_capacity(knots.len());
    let mut t0 = start;
    for t1 in knots {
        let (a, va, _) = at(t0);
        let (b, vb, _) = at(t1);
        let h = t1 - t0;
        let above = |mut p: Vec3| {
            p.z = p.z.max(floor);
            p
        };
        // The certificate measures what is written.
        out.push(BezierPiece {
            t0,
            t1,
            ctrl: [a, above(a + va * h / 3.0), above(b - vb * h / 3.0), b],
        });
        t0 = t1;
    }
    out
}

/// Drone `d`'s pieces over the whole plan.
/// Drone `d`'s pieces over the whole plan, each starting where and when the one before ends:
/// a `.skyc` point carries only a segment's end, so this is what a reader sees.
fn drone_pieces(plan: &Plan, d: usize, tol_m: f64, floor: f64) -> Vec<BezierPiece> {
    let mut out: Vec<BezierPiece> = plan.segments[d]
        .iter()
        .flat_map(|q| bezier_pieces(q, tol_m, floor))
        .collect();
    for i in 1..out.len() {
        let (t, p) = (out[i - 1].t1, out[i - 1].ctrl[3]);
        let piece = &mut out[i];
        if piece.at_rest() {
            *piece = BezierPiece::line(t, piece.t1, p, p);
        } else {
            piece.t0 = t;
            piece.ctrl[0] = p;
        }
    }
    out
}

/// ENU to Skybrush's NWU.
fn nwu(p: &Vec3) -> [f64; 3] {
    [p.y, -p.x, p.z]
}

/// `t` rounded to the millisecond.
fn ms(t: f64) -> f64 {
    (t * 1000.0).round() / 1000.0
}

/// Appends `v` as an unsigned LEB128 varint.
fn varint(out: &mut Vec<u8>, mut v: u64) {
    loop {
        let byte = (v & 0x7f) as u8;
        v >>= 7;
        if v == 0 {
            out.push(byte);
            return;
        }
        out.push(byte | 0x80);
    }
}

/// A light track as libskybrush bytecode: black until the first key, each key's colour held
/// (or faded to the next key's) until the next key, `END` after the last.
pub fn light_program(keys: &[Key]) -> Vec<u8> {
    const SET_COLOR: u8 = 0x04;
    const SET_BLACK: u8 = 0x06;
    const FADE_TO_COLOR: u8 = 0x08;
    const END: u8 = 0x00;
    let tick = |t: f64| (t.max(0.0) * TICKS_PER_S).round() as u64;
    let mut out = Vec::new();
    if let Some(first) = keys.first()
        && tick(first.t) > 0
    {
        out.push(SET_BLACK);
        varint(&mut out, tick(first.t));
    }
    for (i, k) in keys.iter().enumerate() {
        let next = keys.get(i + 1);
        let hold = next.map_or(0, |n| tick(n.t).saturating_sub(tick(k.t)));
        out.push(SET_COLOR);
        out.extend(k.rgb);
        match next {
            Some(n) if k.fade => {
                varint(&mut out, 0);
                out.push(FADE_TO_COLOR);
                out.extend(n.rgb);
                varint(&mut out, hold);
            }
            _ => varint(&mut out, hold),
        }
    }
    out.push(END);
    out
}

/// Why a show cannot be written as `.skyc`.
#[derive(Debug, thiserror::Error)]
pub enum SkycError {
    /// The Bézier pieces, as written, do not certify.
    #[error(
        "the Bézier pieces as written do not certify ({count} violations; first: {first}); lower the tolerance"
    )]
    NotCertified {
        /// Violations in all.
        count: usize,
        /// The first, as JSON.
        first: String,
    },
    /// The turns (moving holds) would need more pieces than a `.skyc` may hold.
    #[error(
        "the plan's turns need at least {pieces} Bézier pieces, more than {max} (MAX_SKYC_PIECES)"
    )]
    TooManyPieces {
        /// Pieces the turns alone need.
        pieces: usize,
        /// The limit.
        max: usize,
    },
    /// The archive could not be made.
    #[error("cannot write the .skyc archive: {0}")]
    Write(String),
}

/// A written `.skyc` and how it was certified.
#[derive(Debug, Clone)]
pub struct Skyc {
    /// The ZIP archive.
    pub bytes: Vec<u8>,
    /// Bézier pieces over all drones.
    pub pieces: usize,
    /// The pieces' own certificate, as written.
    pub certificate: Certificate,
}

/// The show as a `.skyc`: the plan's trajectories as Bézier pieces within `tol_m`, certified
/// against `envelope`; lights from `lights` (black without); `cues` as `(name, time)`.
pub fn skyc(
    title: &str,
    plan: &Plan,
    envelope: &Envelope,
    lights: Option<&Lights>,
    cues: &[(String, f64)],
    tol_m: f64,
) -> Result<Skyc, SkycError> {
    let n = plan.segments.len();
    // A turn takes at least 8 pieces a radian ([`bezier_pieces`]): counted before any is made.
    let turning: f64 = plan
        .segments
        .iter()
        .flatten()
        .filter_map(|q| q.turn.map(|t| (8.0 * t.angle_rad.abs()).ceil()))
        .sum();
    let max = aeroswarm_types::limits::MAX_SKYC_PIECES;
    if turning > max as f64 {
        return Err(SkycError::TooManyPieces {
            pieces: turning.min(usize::MAX as f64) as usize,
            max,
        });
    }
    // No piece below the fence's floor (or the lowest point of the plan without a fence).
    let lowest = plan
        .segments
        .iter()
        .flatten()
        .map(Quintic::lowest_z)
        .fold(f64::INFINITY, f64::min);
    let floor = envelope.geofence.map_or(lowest, |f| f.min.z.min(lowest));
    let pieces: Vec<Vec<BezierPiece>> = (0..n)
        .map(|d| drone_pieces(plan, d, tol_m, floor))
        .collect();
    let certificate = certify_written(&pieces, envelope)?;
    let drones: Vec<serde_json::Value> = (0..n)
        .map(|d| {
            let segs = &plan.segments[d];
            let home = segs.first().map_or(Vec3::zeros(), |q| q.p0);
            let land = segs.last().map_or(home, |q| q.p1);
            let t_first = segs.first().map_or(0.0, |q| ms(q.t0));
            let mut points = vec![json!([t_first, nwu(&home), []])];
            for b in &pieces[d] {
                let control: Vec<[f64; 3]> = if b.at_rest() {
                    Vec::new()
                } else {
                    b.ctrl[1..3].iter().map(nwu).collect()
                };
                points.push(json!([b.t1, nwu(&b.ctrl[3]), control]));
            }
            let program = lights
                .and_then(|l| l.drones.get(d))
                .map_or_else(|| light_program(&[]), |keys| light_program(keys));
            let mut drone = json!({
                "type": "generic",
                "settings": {
                    "name": format!("drone_{d}"),
                    "home": nwu(&home),
                    "landAt": nwu(&land),
                    "trajectory": {
                        "version": 1,
                        "takeoffTime": 0.0,
                        "landingTime": segs.last().map_or(0.0, |q| q.t1()),
                        "points": points,
                    },
                    "lights": {
                        "version": 1,
                        "data": base64::engine::general_purpose::STANDARD.encode(program),
                    },
                },
            });
            if let Some(setpoints) = yaw_setpoints(plan, d) {
                drone["settings"]["yawControl"] = json!({ "version": 1, "setpoints": setpoints });
            }
            drone
        })
        .collect();
    let cues: Vec<serde_json::Value> = cues
        .iter()
        .map(|(name, t)| json!({ "name": name, "time": t }))
        .collect();
    let show = json!({
        "version": 1,
        "environment": { "type": "outdoor" },
        "settings": {
            "cues": { "version": 1, "items": cues },
            "validation": {
                "maxAltitude": envelope.altitude_ceiling_m,
                "maxVelocityXY": certificate.limits.max_speed_horizontal_mps,
                "maxVelocityZ": certificate.limits.max_speed_vertical_mps,
                "minDistance": envelope.separation.horizontal_m,
            },
        },
        "meta": { "title": title, "generator": "aeroswarm" },
        "swarm": { "drones": drones },
    });
    let mut show = show;
    if let Some(w) = envelope.max_yaw_rate_rad_s {
        show["settings"]["validation"]["maxYawRate"] = json!(w.to_degrees());
    }
    let bytes = zip_show(&show).map_err(|e| SkycError::Write(e.to_string()))?;
    Ok(Skyc {
        bytes,
        pieces: pieces.iter().map(Vec::len).sum(),
        certificate,
    })
}

/// The pieces as written, certified against `envelope` with the speed and acceleration limits
/// [`ACCEL_SLACK`] wider.
fn certify_written(
    pieces: &[Vec<BezierPiece>],
    envelope: &Envelope,
) -> Result<Certificate, SkycError> {
    let curves = Curves::new(pieces.to_vec()).map_err(|e| SkycError::NotCertified {
        count: 1,
        first: e.to_string(),
    })?;
    let mut wider = envelope.clone();
    wider.max_speed_horizontal_mps *= 1.0 + ACCEL_SLACK;
    wider.max_speed_vertical_mps *= 1.0 + ACCEL_SLACK;
    wider.max_accel_mps2 *= 1.0 + ACCEL_SLACK;
    let c = certify_curves(&curves, &wider);
    if !c.certified {
        return Err(SkycError::NotCertified {
            count: c.violation_count,
            first: c
                .violations
                .first()
                .map(|v| serde_json::to_string(v).unwrap_or_default())
                .unwrap_or_default(),
        });
    }
    Ok(c)
}

/// `show.json` alone in a deflated ZIP archive.
fn zip_show(show: &serde_json::Value) -> Result<Vec<u8>, Box<dyn std::error::Error>> {
    let mut w = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    w.start_file("show.json", opts)?;
    w.write_all(&serde_json::to_vec(show)?)?;
    Ok(w.finish()?.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Every quintic becomes pieces within the tolerance (checked at 1 kHz), continuous,
        /// ending where and when it does, with knots on whole milliseconds.
        #[test]
        fn pieces_follow_the_quintic(
            d in prop::array::uniform3(-120.0..120.0f64),
            dur10 in 10u32..900,
            tol in 0.001f64..0.05,
        ) {
            let q = Quintic { t0: 2.0, duration_s: f64::from(dur10) / 10.0, p0: Vec3::new(1.0, 2.0, 3.0), p1: Vec3::new(1.0, 2.0, 3.0) + Vec3::from(d), turn: None };
            let pieces = bezier_pieces(&q, tol, f64::NEG_INFINITY);
            prop_assert!((pieces.last().unwrap().t1 - q.t1()).abs() < 1e-12);
            let mut worst = 0.0f64;
            let mut end = q.p0;
            for b in &pieces {
                prop_assert!(((b.t1 * 1000.0).round() - b.t1 * 1000.0).abs() < 1e-6);
                prop_assert!((b.ctrl[0] - end).norm() < 1e-9, "continuous");
                for i in 0..=1000 {
                    let t = b.t0 + (b.t1 - b.t0) * f64::from(i) / 1000.0;
                    worst = worst.max((b.eval(t) - q.eval(t).0).norm());
                }
                end = b.ctrl[3];
            }
            prop_assert!(worst <= tol, "worst {worst} > {tol}");
        }
    }

    /// A short segment that starts between milliseconds still gets pieces that each last,
    /// starting where the previous segment's last piece ended (its start rounded).
    #[test]
    fn pieces_start_on_the_rounded_segment_start() {
        for (t0, dur) in [
            (11.4006, 0.01),
            (2.0004, 0.001),
            (5.00049, 0.0011),
            (7.3, 0.2),
        ] {
            let q = Quintic {
                t0,
                duration_s: dur,
                p0: Vec3::zeros(),
                p1: Vec3::new(0.0, 0.0, 5e-5),
                turn: None,
            };
            let pieces = bezier_pieces(&q, 0.01, f64::NEG_INFINITY);
            let mut last = ms(t0);
            for b in &pieces {
                assert!(b.t1 >= last + 5e-4, "{t0} {dur}: {pieces:?}");
                last = b.t1;
            }
            assert_eq!(last, ms(q.t1()));
        }
    }

    #[test]
    fn light_bytecode_is_libskybrush_s() {
        let keys = [
            Key {
                t: 1.0,
                rgb: [255, 0, 0],
                fade: true,
            },
            Key {
                t: 3.0,
                rgb: [0, 0, 255],
                fade: false,
            },
            Key {
                t: 6.0,
                rgb: [0, 0, 0],
                fade: false,
            },
        ];
        let b = light_program(&keys);
        assert_eq!(
            b,
            vec![
                0x06, 50, // black for 1 s
                0x04, 255, 0, 0, 0, 0x08, 0, 0, 255, 100, // red, fade to blue over 2 s
                0x04, 0, 0, 255, 0x96, 0x01, // blue for 3 s (150 ticks)
                0x04, 0, 0, 0, 0, // black
                0x00,
            ]
        );
        let mut v = Vec::new();
        varint(&mut v, 300);
        assert_eq!(v, [0xac, 0x02]);
    }
}
