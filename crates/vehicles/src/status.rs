//! The live per-drone status table of `aeroswarm fly`: one row per drone (link and system id,
//! state, armed, mode, telemetry age and source, deviation now and worst, set-points sent),
//! the drones that need attention first — taken out by the policy, then silent, then not
//! armed, then by deviation — and at most `max_rows` rows, the rest summed up in one line, so
//! a fleet of thousands fits a terminal.

use std::fmt::Write as _;

use crate::offboard::{DroneReport, DroneState};
use crate::telemetry::PositionSource;

/// Telemetry older than this (wall s) counts as late in the table.
const LATE_S: f64 = 0.5;

/// Flying, and not heard lately (or never).
fn late(r: &DroneReport) -> bool {
    r.state == DroneState::Flying && r.telemetry_age_s.is_none_or(|a| a > LATE_S)
}

fn attention(r: &DroneReport) -> (u8, f64) {
    let rank = if r.state != DroneState::Flying {
        0
    } else if late(r) {
        1
    } else if r.armed != Some(true) {
        2
    } else {
        3
    };
    (rank, -r.deviation_m.unwrap_or(r.max_deviation_m))
}

fn opt<T>(v: Option<T>, f: impl Fn(T) -> String) -> String {
    v.map_or_else(|| "-".into(), f)
}

/// The table at show time `t`, ending in a newline.
pub fn table(t: f64, reports: &[DroneReport], max_rows: usize) -> String {
    let handled = reports
        .iter()
        .filter(|r| matches!(r.state, DroneState::Handled { .. }))
        .count();
    let excluded = reports
        .iter()
        .filter(|r| matches!(r.state, DroneState::Excluded { .. }))
        .count();
    let late = reports.iter().filter(|r| late(r)).count();
    let worst = reports
        .iter()
        .map(|r| r.max_deviation_m)
        .fold(0.0, f64::max);
    let mut out = String::new();
    let _ = writeln!(
        out,
        "t = {t:7.1} s | {} drones: {} flying, {handled} handled by policy, {late} late, {excluded} excluded | worst deviation {worst:.2} m",
        reports.len(),
        reports.len() - handled - excluded
    );
    let _ = writeln!(
        out,
        "{:>6} {:>9} {:<8} {:<5} {:<9} {:>6} {:<6} {:>6} {:>6} {:>8}  note",
        "drone", "link:sys", "state", "armed", "mode", "age s", "pos", "dev m", "max m", "set-pts"
    );
    let mut order: Vec<&DroneReport> = reports.iter().collect();
    order.sort_by(|a, b| {
        attention(a)
            .partial_cmp(&attention(b))
            .unwrap_or(std::cmp::Ordering::Equal)
            .then(a.drone.cmp(&b.drone))
    });
    for r in order.iter().take(max_rows) {
        let (state, note) = match &r.state {
            DroneState::Flying => (
                "flying".to_string(),
                match &r.finish {
                    Some(f) => f.to_string(),
                    None => r.last_text.clone().unwrap_or_default(),
                },
            ),
            DroneState::Excluded { reason } => ("excluded".to_string(), reason.clone()),
            DroneState::Aborted { at_s, policy } => (
                "aborted".to_string(),
                format!("at {at_s:.1} s: {policy:?}").to_lowercase(),
            ),
            DroneState::Handled {
                reason,
                at_s,
                policy,
            } => (
                format!("{policy:?}").to_lowercase(),
                format!("at {at_s:.1} s: {reason}"),
            ),
        };
        let _ = writeln!(
            out,
            "{:>6} {:>9} {:<8} {:<5} {:<9} {:>6} {:<6} {:>6} {:>6.2} {:>8}  {}",
            r.drone,
            format!("{}:{}", r.link, r.system_id),
            state,
            opt(r.armed, |a| if a { "yes".into() } else { "no".into() }),
            r.mode.as_deref().unwrap_or("-"),
            opt(r.telemetry_age_s, |a| format!("{a:.1}")),
            opt(r.position_source, |s| match s {
                PositionSource::Local => "local".into(),
                PositionSource::Global => "gps".into(),
            }),
            opt(r.deviation_m, |d| format!("{d:.2}")),
            r.max_deviation_m,
            r.setpoints,
            note
        );
    }
    if reports.len() > max_rows {
        let rest = &order[max_rows..];
        let worst_rest = rest.iter().map(|r| r.max_deviation_m).fold(0.0, f64::max);
        let _ = writeln!(
            out,
            "   ... {} more drones, all flying with fresh telemetry, worst deviation {worst_rest:.2} m",
            rest.len()
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::offboard::Policy;

    fn report(drone: usize) -> DroneReport {
        DroneReport {
            drone,
            link: drone / 3,
            system_id: (drone % 3 + 1) as u8,
            setpoints: 100 + drone,
            telemetry: 50,
            local_positions: 40,
            global_positions: 0,
            heartbeats: 10,
            position_source: Some(PositionSource::Local),
            telemetry_age_s: Some(0.05),
            armed: Some(true),
            mode: Some("offboard".into()),
            deviation_m: Some(0.01 * drone as f64),
            max_deviation_m: 0.02 * drone as f64,
            armed_after_s: Some(2.0),
            state: DroneState::Flying,
            finish: None,
            last_text: None,
        }
    }

    #[test]
    fn the_drones_that_need_attention_come_first_and_the_rest_are_summed_up() {
        let mut rs: Vec<DroneReport> = (0..10).map(report).collect();
        rs[2].state = DroneState::Handled {
            reason: "no telemetry for 1.0 s".into(),
            at_s: 12.5,
            policy: Policy::Land,
        };
        rs[5].telemetry_age_s = Some(3.0);
        rs[7].armed = Some(false);
        rs[8].position_source = Some(PositionSource::Global);
        let text = table(20.0, &rs, 5);
        let lines: Vec<&str> = text.lines().collect();
        assert!(lines[0].contains("10 drones: 9 flying, 1 handled by policy, 1 late"));
        assert!(lines[0].contains("worst deviation 0.18 m"));
        assert!(lines[1].contains("link:sys") && lines[1].contains("armed"));
        let first = |l: &str| {
            l.split_whitespace()
                .next()
                .unwrap()
                .parse::<usize>()
                .unwrap()
        };
        // Handled, late, unarmed, then by deviation now (9 then 8).
        let rows: Vec<usize> = lines[2..7].iter().map(|l| first(l)).collect();
        assert_eq!(rows, vec![2, 5, 7, 9, 8]);
        assert!(lines[2].contains("land") && lines[2].contains("at 12.5 s: no telemetry"));
        assert!(lines[2].contains("0:3"));
        assert!(lines[3].contains("3.0"));
        assert!(lines[4].contains(" no "));
        assert!(lines[6].contains("gps"));
        assert_eq!(lines.len(), 8);
        assert!(lines[7].contains("5 more drones"));
        // Everyone fits: no summary line.
        assert_eq!(table(20.0, &rs, 100).lines().count(), 12);
    }

    #[test]
    fn a_drone_never_heard_shows_dashes() {
        let mut r = report(0);
        r.telemetry_age_s = None;
        r.armed = None;
        r.mode = None;
        r.position_source = None;
        r.deviation_m = None;
        let text = table(0.0, &[r], 10);
        let row = text.lines().nth(2).unwrap();
        assert_eq!(row.split_whitespace().filter(|w| *w == "-").count(), 5);
        assert!(text.lines().next().unwrap().contains("1 late"));
    }
}
