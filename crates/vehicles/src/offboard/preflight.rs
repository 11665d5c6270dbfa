//! Preflight: before anything is armed, each vehicle's GPS (`GPS_RAW_INT` fix type and
//! satellites), estimator (`ESTIMATOR_STATUS` flags from PX4; ArduPilot reports its EKF in
//! `SYS_STATUS`'s AHRS health bit, since `EKF_STATUS_REPORT` is in the ardupilotmega dialect
//! this build does not compile), battery (`SYS_STATUS`, else `BATTERY_STATUS`), where it
//! stands against its pad (the plan's start), and its home (`HOME_POSITION`) and estimator
//! origin (`GPS_GLOBAL_ORIGIN`) against the show's origin, each checked against a threshold;
//! a table per vehicle, and the reasons a vehicle may not fly.

use std::fmt::Write as _;

use aeroswarm_types::Vec3;
use mavlink::common::{EstimatorStatusFlags as E, MavSysStatusSensor as S};

use crate::geodetic::Origin;
use crate::telemetry::Telemetry;

/// What a vehicle must show before it is armed.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Thresholds {
    /// Lowest `GPS_FIX_TYPE` (3: 3D fix; 0: no GPS needed, for motion-capture flights).
    pub min_fix_type: u8,
    /// Fewest satellites (with a GPS requirement).
    pub min_satellites: u8,
    /// Least battery left (%; 0: not checked).
    pub min_battery_pct: f64,
    /// Farthest a vehicle may stand from its pad, and its home or estimator origin from where
    /// the show puts them (m).
    pub max_offset_m: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds {
            min_fix_type: 3,
            min_satellites: 8,
            min_battery_pct: 60.0,
            max_offset_m: 1.5,
        }
    }
}

/// One vehicle's preflight, as shown and logged.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Check {
    /// The drone.
    pub drone: usize,
    /// Heard at all.
    pub heard: bool,
    /// GPS fix type and satellites.
    pub gps: Option<(u8, u8)>,
    /// Battery left (%).
    pub battery_pct: Option<f64>,
    /// Estimator healthy (`None`: it did not say).
    pub estimator_ok: Option<bool>,
    /// Distance from its pad (m), by its local position.
    pub pad_offset_m: Option<f64>,
    /// Distance of its GPS position from its pad (m), with the show's origin.
    pub gps_offset_m: Option<f64>,
    /// Distance of its home from its pad (m).
    pub home_offset_m: Option<f64>,
    /// Distance of its estimator origin from where the fleet puts it (m).
    pub origin_offset_m: Option<f64>,
    /// The show's heading as this vehicle's GPS sees it, minus the heading given (degrees;
    /// pads far enough from the origin only).
    pub heading_error_deg: Option<f64>,
    /// Why it may not fly (empty: it may).
    pub problems: Vec<String>,
}

impl Check {
    /// No problems.
    pub fn passed(&self) -> bool {
        self.problems.is_empty()
    }
}

/// Pads closer to the origin than this give no heading (a metre of GPS noise is a large angle).
const HEADING_MIN_RADIUS_M: f64 = 10.0;

/// The heading estimate of the estimator status flags: attitude, horizontal velocity and
/// relative position, and no GPS glitch or accelerometer error.
fn estimator_ok(tm: &Telemetry, needs_gps: bool) -> Option<bool> {
    if let Some(f) = tm.estimator {
        let mut need =
            E::ESTIMATOR_ATTITUDE | E::ESTIMATOR_VELOCITY_HORIZ | E::ESTIMATOR_POS_HORIZ_REL;
        if needs_gps {
            need |= E::ESTIMATOR_POS_HORIZ_ABS;
        }
        let bad = E::ESTIMATOR_GPS_GLITCH | E::ESTIMATOR_ACCEL_ERROR;
        return Some(f.contains(need) && !f.intersects(bad));
    }
    tm.sensors
        .filter(|s| s.present.contains(S::MAV_SYS_STATUS_AHRS))
        .map(|s| !s.failing(S::MAV_SYS_STATUS_AHRS))
}

/// Whether the vehicle has said everything preflight reads (so gathering may stop early).
pub fn complete(tm: &Telemetry, thr: &Thresholds, origin: Option<&Origin>) -> bool {
    let gps = thr.min_fix_type == 0 || tm.gps.is_some();
    let battery = thr.min_battery_pct <= 0.0 || tm.battery_pct.is_some();
    let place = origin.is_none()
        || thr.min_fix_type == 0
        || (tm.home.is_some() && tm.ekf_origin.is_some() && tm.global_position.is_some());
    tm.heartbeats > 0
        && tm.position.is_some()
        && gps
        && battery
        && place
        && estimator_ok(tm, thr.min_fix_type > 0).is_some()
}

/// Drone `d`'s preflight from its telemetry: `pad` is where the plan starts it, `local_origin`
/// where the fleet puts its `LOCAL_NED` origin (show frame).
pub fn evaluate(
    d: usize,
    tm: &Telemetry,
    pad: Vec3,
    local_origin: Vec3,
    origin: Option<&Origin>,
    thr: &Thresholds,
) -> Check {
    let mut problems = Vec::new();
    let heard = tm.heartbeats > 0;
    if !heard {
        problems.push("never heard (no HEARTBEAT)".to_string());
    }
    let gps = tm.gps.map(|g| (g.fix_type, g.satellites));
    if thr.min_fix_type > 0 {
        match gps {
            None => problems.push("no GPS_RAW_INT".into()),
            Some((fix, sats)) if fix < thr.min_fix_type || sats < thr.min_satellites => problems
                .push(format!(
                    "GPS fix type {fix} with {sats} satellites (needs type {} and {})",
                    thr.min_fix_type, thr.min_satellites
                )),
            Some(_) => {}
        }
    }
    if thr.min_battery_pct > 0.0 {
        match tm.battery_pct {
            None => problems.push("battery not reported".into()),
            Some(b) if b < thr.min_battery_pct => problems.push(format!(
                "battery {b:.0} % (needs {:.0} %)",
                thr.min_battery_pct
            )),
            Some(_) => {}
        }
    }
    let est = estimator_ok(tm, thr.min_fix_type > 0);
    match est {
        None => problems.push("no estimator status (ESTIMATOR_STATUS or SYS_STATUS AHRS)".into()),
        Some(false) => problems.push("estimator unhealthy".into()),
        Some(true) => {}
    }
    let horizontal = |a: Vec3, b: Vec3| ((a - b).xy()).norm();
    let pad_offset = tm.position.map(|(p, _)| (p - pad).norm());
    let gps_offset = tm.global_position.map(|(p, _)| (p - pad).norm());
    let home_offset = origin
        .zip(tm.home)
        .map(|(o, h)| horizontal(o.to_local(&h), pad));
    let origin_offset = origin
        .zip(tm.ekf_origin)
        .map(|(o, e)| horizontal(o.to_local(&e), local_origin));
    for (what, v) in [
        ("stands", pad_offset),
        ("GPS puts it", gps_offset),
        ("its home is", home_offset),
    ] {
        if let Some(x) = v.filter(|&x| x > thr.max_offset_m) {
            problems.push(format!(
                "{what} {x:.2} m from its pad (limit {} m)",
                thr.max_offset_m
            ));
        }
    }
    if pad_offset.is_none() {
        problems.push("no position".into());
    }
    // A vehicle to be armed stands disarmed on the ground.
    if tm.armed == Some(true) {
        problems.push("already armed".into());
    }
    if tm
        .landed
        .is_some_and(|l| l != mavlink::common::MavLandedState::MAV_LANDED_STATE_ON_GROUND)
    {
        problems.push("not on the ground (EXTENDED_SYS_STATE)".into());
    }
    // With a place on the Earth, what places the vehicle must be there to check.
    if origin.is_some() && thr.min_fix_type > 0 {
        for (missing, what) in [
            (tm.global_position.is_none(), "no GLOBAL_POSITION_INT"),
            (tm.home.is_none(), "no HOME_POSITION"),
            (tm.ekf_origin.is_none(), "no GPS_GLOBAL_ORIGIN"),
        ] {
            if missing {
                problems.push(what.into());
            }
        }
    }
    if let Some(x) = origin_offset.filter(|&x| x > thr.max_offset_m) {
        problems.push(format!(
            "its estimator origin is {x:.2} m from where the fleet puts it (limit {} m)",
            thr.max_offset_m
        ));
    }
    let heading_error = tm.global_position.and_then(|(p, _)| {
        (pad.xy().norm() >= HEADING_MIN_RADIUS_M).then(|| {
            let e = (p.y.atan2(p.x) - pad.y.atan2(pad.x)).to_degrees();
            // Show angles run anticlockwise, compass headings clockwise.
            -((e + 540.0) % 360.0 - 180.0)
        })
    });
    Check {
        drone: d,
        heard,
        gps,
        battery_pct: tm.battery_pct,
        estimator_ok: est,
        pad_offset_m: pad_offset,
        gps_offset_m: gps_offset,
        home_offset_m: home_offset,
        origin_offset_m: origin_offset,
        heading_error_deg: heading_error,
        problems,
    }
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{x:.digits$}"))
}

/// The preflight table: a summary line, then the failing vehicles first, at most `max_rows`.
pub fn table(checks: &[Check], max_rows: usize) -> String {
    let failed = checks.iter().filter(|c| !c.passed()).count();
    let mut out = String::new();
    let _ = writeln!(
        out,
        "preflight: {} of {} vehicles ready, {failed} refused",
        checks.len() - failed,
        checks.len()
    );
    let _ = writeln!(
        out,
        "{:>6} {:>5} {:>4} {:>6} {:>4} {:>7} {:>7} {:>7} {:>7} {:>6}  problems",
        "drone", "fix", "sats", "batt%", "ekf", "pad m", "gps m", "home m", "orig m", "hdg°"
    );
    let mut order: Vec<&Check> = checks.iter().collect();
    order.sort_by_key(|c| (c.passed(), c.drone));
    for c in order.iter().take(max_rows) {
        let (fix, sats) = c.gps.map_or(("-".into(), "-".into()), |(f, s)| {
            (f.to_string(), s.to_string())
        });
        let ekf = match c.estimator_ok {
            Some(true) => "ok",
            Some(false) => "BAD",
            None => "-",
        };
        let _ = writeln!(
            out,
            "{:>6} {:>5} {:>4} {:>6} {:>4} {:>7} {:>7} {:>7} {:>7} {:>6}  {}",
            c.drone,
            fix,
            sats,
            opt(c.battery_pct, 0),
            ekf,
            opt(c.pad_offset_m, 2),
            opt(c.gps_offset_m, 2),
            opt(c.home_offset_m, 2),
            opt(c.origin_offset_m, 2),
            opt(c.heading_error_deg, 1),
            if c.passed() {
                "ready".to_string()
            } else {
                c.problems.join("; ")
            }
        );
    }
    if checks.len() > max_rows {
        let _ = writeln!(out, "  … {} more", checks.len() - max_rows);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geodetic::Geodetic;
    use crate::telemetry::{GpsFix, Sensors};
    use std::time::Instant;

    fn ready(origin: &Origin, pad: Vec3) -> Telemetry {
        let now = Instant::now();
        Telemetry {
            heartbeats: 3,
            position: Some((pad, now)),
            global_position: Some((pad, now)),
            gps: Some(GpsFix {
                fix_type: 3,
                satellites: 14,
            }),
            battery_pct: Some(96.0),
            estimator: Some(
                E::ESTIMATOR_ATTITUDE
                    | E::ESTIMATOR_VELOCITY_HORIZ
                    | E::ESTIMATOR_POS_HORIZ_REL
                    | E::ESTIMATOR_POS_HORIZ_ABS,
            ),
            home: Some(origin.to_geodetic(pad)),
            ekf_origin: Some(origin.at),
            ..Telemetry::default()
        }
    }

    fn origin() -> Origin {
        Origin {
            at: Geodetic {
                lat_deg: 47.3977,
                lon_deg: 8.5456,
                alt_m: 488.0,
            },
            heading_deg: 0.0,
        }
    }

    #[test]
    fn a_ready_vehicle_passes_and_each_fault_is_named() {
        let o = origin();
        let pad = Vec3::new(12.0, -6.0, 0.0);
        let thr = Thresholds::default();
        let tm = ready(&o, pad);
        assert!(complete(&tm, &thr, Some(&o)));
        let c = evaluate(4, &tm, pad, Vec3::zeros(), Some(&o), &thr);
        assert!(c.passed(), "{:?}", c.problems);
        assert!(c.heading_error_deg.unwrap().abs() < 0.01);
        type Fault = fn(&mut Telemetry);
        let cases: [(Fault, &str); 11] = [
            (|t| t.armed = Some(true), "already armed"),
            (|t| t.home = None, "no HOME_POSITION"),
            (
                |t| t.landed = Some(mavlink::common::MavLandedState::MAV_LANDED_STATE_IN_AIR),
                "not on the ground",
            ),
            (|t| t.heartbeats = 0, "never heard"),
            (
                |t| {
                    t.gps = Some(GpsFix {
                        fix_type: 1,
                        satellites: 3,
                    })
                },
                "GPS fix type 1 with 3 satellites",
            ),
            (|t| t.gps = None, "no GPS_RAW_INT"),
            (|t| t.battery_pct = Some(41.0), "battery 41 % (needs 60 %)"),
            (
                |t| t.estimator = Some(E::ESTIMATOR_ATTITUDE | E::ESTIMATOR_GPS_GLITCH),
                "estimator unhealthy",
            ),
            (
                |t| t.position = t.position.map(|(p, at)| (p + Vec3::new(3.0, 0.0, 0.0), at)),
                "stands 3.00 m from its pad",
            ),
            (
                |t| t.ekf_origin = Some(origin().to_geodetic(Vec3::new(0.0, 20.0, 0.0))),
                "estimator origin is 20.00 m",
            ),
            (
                |t| t.home = Some(origin().to_geodetic(Vec3::new(5.0, 5.0, 0.0))),
                "its home is",
            ),
        ];
        for (fault, says) in cases {
            let mut t = ready(&o, pad);
            fault(&mut t);
            let c = evaluate(4, &t, pad, Vec3::zeros(), Some(&o), &thr);
            assert!(
                c.problems.iter().any(|p| p.contains(says)),
                "{says}: {:?}",
                c.problems
            );
        }
        // ArduPilot: no ESTIMATOR_STATUS, the AHRS bit of SYS_STATUS instead.
        let mut t = ready(&o, pad);
        t.estimator = None;
        let ahrs = S::MAV_SYS_STATUS_AHRS;
        t.sensors = Some(Sensors {
            present: ahrs,
            enabled: ahrs,
            health: S::empty(),
        });
        assert_eq!(
            evaluate(4, &t, pad, Vec3::zeros(), Some(&o), &thr).estimator_ok,
            Some(false)
        );
        t.sensors = Some(Sensors {
            present: ahrs,
            enabled: ahrs,
            health: ahrs,
        });
        assert!(evaluate(4, &t, pad, Vec3::zeros(), Some(&o), &thr).passed());
    }

    #[test]
    fn a_show_turned_by_the_wrong_heading_is_seen_in_the_gps_positions() {
        // The vehicles stand where a show headed 10° would put them; the show says 0°.
        let o = origin();
        let turned = Origin {
            heading_deg: 10.0,
            ..o
        };
        let pad = Vec3::new(30.0, 0.0, 0.0);
        let mut t = ready(&o, pad);
        let real = turned.to_local(&o.to_geodetic(pad));
        let seen = o.to_local(&turned.to_geodetic(pad));
        assert!((real - seen).norm() > 1.0);
        t.global_position = Some((seen, Instant::now()));
        let c = evaluate(0, &t, pad, Vec3::zeros(), Some(&o), &Thresholds::default());
        assert!(
            (c.heading_error_deg.unwrap().abs() - 10.0).abs() < 0.1,
            "{c:?}"
        );
        assert!(c.problems.iter().any(|p| p.contains("GPS puts it")));
        let table = table(&[c], 10);
        assert!(
            table.contains("0 of 1 vehicles ready, 1 refused"),
            "{table}"
        );
    }
}
