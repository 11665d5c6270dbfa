//! Headings: every drone's yaw over the show, planned as a smooth profile within a yaw-rate
//! limit, and checked against that limit.
//!
//! Yaw is in radians in the world frame (ENU, REP 103): 0 faces east, π/2 north,
//! counter-clockwise seen from above. A track is *unwrapped* (it may leave `(−π, π]`; turns take
//! the shorter way round), so it is continuous and its rate is its derivative. Each piece is a
//! rest-to-rest minimum-jerk blend, like the position segments: the rate peaks at
//! `15/8 · |Δψ| / T` at the middle, so the shortest turn of `Δψ` within a rate limit `ω` takes
//! `T = 15/8 · |Δψ| / ω`, and yaw, rate and yaw acceleration are continuous.
//!
//! A formation's heading ([`Heading`]) is a fixed yaw, facing its centre, facing away from it,
//! or facing the way the drone travels to it. Turns for the first three fill the transition
//! (at least the shortest turn; a turn that cannot end by the arrival ends later, and
//! [`YawPlan::lags`] says by how much). A drone that faces its travel turns before it leaves:
//! in the hold before, as late as the turn allows.
//!
//! Yaw does not move a drone's centre, so it changes nothing the separation certificate proves;
//! [`check`] proves the rate limit and that every track is a continuous profile over the show.

use crate::quintic::{PEAK_ACC, PEAK_VEL};
use crate::timeline::Plan;
use aeroswarm_types::Vec3;
use aeroswarm_types::limits::MIN_SEGMENT_S;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// One rest-to-rest turn (or, with `y0 == y1`, a steady heading) from `y0` at `t0` to `y1`
/// at `t0 + duration_s`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct YawSegment {
    /// Start time (s).
    pub t0: f64,
    /// Duration (s, > 0).
    pub duration_s: f64,
    /// Yaw at the start (rad, ENU, unwrapped).
    pub y0: f64,
    /// Yaw at the end (rad, ENU, unwrapped).
    pub y1: f64,
}

impl YawSegment {
    /// End time (s).
    pub fn t1(&self) -> f64 {
        self.t0 + self.duration_s
    }

    /// Yaw (rad), yaw rate (rad/s) and yaw acceleration (rad/s²) at `t` (clamped to the piece).
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        let d = self.y1 - self.y0;
        if d == 0.0 {
            return (self.y0, 0.0, 0.0);
        }
        let tt = self.duration_s;
        let tau = ((t - self.t0) / tt).clamp(0.0, 1.0);
        let s = tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau);
        let ds = 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / tt;
        let dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (tt * tt);
        (self.y0 + d * s, d * ds, d * dds)
    }

    /// Peak yaw rate (rad/s) and yaw acceleration (rad/s²).
    pub fn peaks(&self) -> (f64, f64) {
        let d = (self.y1 - self.y0).abs();
        (
            PEAK_VEL * d / self.duration_s,
            PEAK_ACC * d / (self.duration_s * self.duration_s),
        )
    }

    /// The same blend as polynomial coefficients in `τ = (t − t0) / duration_s`, `[c0, …, c5]`.
    pub fn coefficients(&self) -> [f64; 6] {
        let d = self.y1 - self.y0;
        [self.y0, 0.0, 0.0, 10.0 * d, -15.0 * d, 6.0 * d]
    }
}

/// Where a formation's drones face while they fly to it and hold it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "face", rename_all = "snake_case")]
pub enum Heading {
    /// One yaw for every drone (rad, ENU).
    Fixed {
        /// The yaw (rad).
        yaw_rad: f64,
    },
    /// Towards a point, horizontally (a drone within 1 cm of it keeps its heading).
    Centre {
        /// The point (m, ENU).
        centre: [f64; 3],
    },
    /// Away from a point, horizontally.
    Outward {
        /// The point (m, ENU).
        centre: [f64; 3],
    },
    /// The horizontal direction from where the drone starts the transition to where it
    /// arrives, from before it leaves to the end of the hold (a drone that moves less than
    /// 1 cm horizontally keeps its heading).
    Travel,
}

/// Every drone's yaw over a plan, and how late each phase's turns end.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct YawPlan {
    /// `tracks[d]`: drone `d`'s pieces in time order, covering `[0, duration]`.
    pub tracks: Vec<Vec<YawSegment>>,
    /// Per phase of the plan: the longest any drone's turn ends after it was wanted (s; 0
    /// when every drone faces its heading on time: by the arrival, or by the departure for
    /// [`Heading::Travel`]).
    pub lags: Vec<f64>,
    /// Per phase: the longest turn any drone makes for it (s), the shortest the rate allows.
    pub longest_turn_s: Vec<f64>,
}

/// Why headings could not be planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum YawError {
    /// The rate limit is not a positive finite number.
    #[error("the yaw-rate limit must be positive and finite, got {0} rad/s")]
    Rate(f64),
    /// A heading per phase was expected.
    #[error("{given} headings for {phases} phases")]
    Count {
        /// Headings given.
        given: usize,
        /// Phases in the plan.
        phases: usize,
    },
    /// A fixed heading or centre that is not a finite number.
    #[error("phase {phase}: the heading is not a finite number")]
    NotFinite {
        /// The phase.
        phase: usize,
    },
    /// The turns run past the end of the show.
    #[error(
        "drone {drone} is still turning for phase {phase} `{name}` when the show ends \
         ({end_s:.2} s > {duration_s:.2} s): lengthen the holds after it or raise the yaw-rate limit"
    )]
    PastEnd {
        /// The drone.
        drone: usize,
        /// The phase.
        phase: usize,
        /// Its name.
        name: String,
        /// When the turn would end (s).
        end_s: f64,
        /// The show's end (s).
        duration_s: f64,
    },
    /// Headings that follow a turning formation would turn faster than the limit.
    #[error(
        "phase {phase} `{name}`: the drones face the formation, which turns {turn_deg:.1}° about \
         the vertical in {duration_s:.2} s; their headings would turn at up to {rate_deg_s:.1}°/s, \
         over the yaw-rate limit of {limit_deg_s:.1}°/s: lengthen the motion or raise the limit"
    )]
    FollowTooFast {
        /// The phase.
        phase: usize,
        /// Its name.
        name: String,
        /// The formation's turn (°).
        turn_deg: f64,
        /// The motion's duration (s).
        duration_s: f64,
        /// The peak yaw rate following it needs (°/s).
        rate_deg_s: f64,
        /// The limit (°/s).
        limit_deg_s: f64,
    },
}

/// `a − b` wrapped into `(−π, π]`: the shorter turn from `b` to `a`.
pub fn wrap_difference(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(2.0 * PI);
    if d > PI { d - 2.0 * PI } else { d }
}

/// Below this horizontal distance (m) a drone has no direction to face.
const NO_DIRECTION_M: f64 = 0.01;

/// Plans every drone's yaw: `headings[k]` for `plan.phases[k]` (`None`: keep the heading),
/// within `max_rate_rad_s`, starting from `start_yaw_rad` (`None`: each drone starts facing
/// its first heading, as show drones are set out on the ground).
pub fn plan_yaw(
    plan: &Plan,
    headings: &[Option<Heading>],
    start_yaw_rad: Option<f64>,
    max_rate_rad_s: f64,
) -> Result<YawPlan, YawError> {
    if !(max_rate_rad_s.is_finite() && max_rate_rad_s > 0.0) {
        return Err(YawError::Rate(max_rate_rad_s));
    }
    if headings.len() != plan.phases.len() {
        return Err(YawError::Count {
            given: headings.len(),
            phases: plan.phases.len(),
        });
    }
    for (phase, h) in headings.iter().enumerate() {
        let finite = match h {
            Some(Heading::Fixed { yaw_rad }) => yaw_rad.is_finite(),
            Some(Heading::Centre { centre } | Heading::Outward { centre }) => {
                centre.iter().all(|v| v.is_finite())
            }
            _ => true,
        };
        if !finite || start_yaw_rad.is_some_and(|y| !y.is_finite()) {
            return Err(YawError::NotFinite { phase });
        }
    }
    let mut out = YawPlan {
        tracks: Vec::with_capacity(plan.segments.len()),
        lags: vec![0.0; plan.phases.len()],
        longest_turn_s: vec![0.0; plan.phases.len()],
    };
    for d in 0..plan.segments.len() {
        let first = || {
            headings
                .iter()
                .enumerate()
                .find_map(|(k, h)| h.as_ref().and_then(|h| target(plan, k, d, h)))
        };
        let start = start_yaw_rad.map(|y| wrap_difference(y, 0.0));
        let state = Resume {
            track: Vec::new(),
            yaw: start.or_else(first).unwrap_or(0.0),
            free_s: 0.0,
            from_phase: 0,
        };
        let track = drone_track(plan, headings, d, state, max_rate_rad_s, &mut out)?;
        out.tracks.push(track);
    }
    Ok(out)
}

/// The headings of a plan's phases.
pub fn headings_of(plan: &Plan) -> Vec<Option<Heading>> {
    plan.phases.iter().map(|p| p.heading).collect()
}

/// Headings after a gap-fill: `plan` is the new plan from `from_s` on, `keep[k]` the original
/// drone that is its drone `k`, `original` the original tracks. Each drone keeps its own
/// headings up to `from_s` (a turn under way is finished); the phases starting from then are
/// planned again for its new path with the phases' headings ([`headings_of`]), within
/// `max_rate_rad_s`. Empty when the original had no headings.
pub fn continued(
    original: &[Vec<YawSegment>],
    keep: &[usize],
    plan: &Plan,
    from_s: f64,
    max_rate_rad_s: Option<f64>,
) -> Result<YawPlan, YawError> {
    let (Some(rate), false) = (max_rate_rad_s, original.is_empty()) else {
        return Ok(YawPlan::default());
    };
    if !(rate.is_finite() && rate > 0.0) {
        return Err(YawError::Rate(rate));
    }
    let headings = headings_of(plan);
    let mut out = YawPlan {
        tracks: Vec::with_capacity(keep.len()),
        lags: vec![0.0; plan.phases.len()],
        longest_turn_s: vec![0.0; plan.phases.len()],
    };
    let from_phase = plan
        .phases
        .iter()
        .position(|p| p.start_s >= from_s - 1e-9)
        .unwrap_or(plan.phases.len());
    for (k, &d) in keep.iter().enumerate() {
        let mut track: Vec<YawSegment> = original[d]
            .iter()
            .take_while(|s| s.t0 < from_s || s.t0 == 0.0)
            .copied()
            .collect();
        // A steady heading ends at `from_s` (a turn under way runs to its end).
        if let Some(last) = track.last_mut().filter(|s| s.y0 == s.y1) {
            last.duration_s = (from_s - last.t0).max(MIN_SEGMENT_S).min(last.duration_s);
        }
        let (free_s, yaw) = track.last().map_or((0.0, 0.0), |s| (s.t1(), s.y1));
        let state = Resume {
            track,
            yaw,
            free_s,
            from_phase,
        };
        let track = drone_track(plan, &headings, k, state, rate, &mut out)?;
        out.tracks.push(track);
    }
    Ok(out)
}

/// Where a drone's track goes on from: the pieces so far, the heading and the time they end
/// at, and the first phase still to plan.
struct Resume {
    track: Vec<YawSegment>,
    yaw: f64,
    free_s: f64,
    from_phase: usize,
}

/// Where drone `d` should face for `heading` in phase `k`, or `None` to keep its heading.
fn target(plan: &Plan, k: usize, d: usize, heading: &Heading) -> Option<f64> {
    let ph = &plan.phases[k];
    let from = plan.sample(d, ph.start_s).position;
    let to = plan.sample(d, ph.start_s + ph.transition_s).position;
    let towards = |v: Vec3| (v.xy().norm() >= NO_DIRECTION_M).then(|| v.y.atan2(v.x));
    match *heading {
        // Wrapped: a fixed heading far beyond a turn is the same direction.
        Heading::Fixed { yaw_rad } => Some(wrap_difference(yaw_rad, 0.0)),
        Heading::Centre { centre } => towards(Vec3::from(centre) - to),
        Heading::Outward { centre } => towards(to - Vec3::from(centre)),
        Heading::Travel => towards(to - from),
    }
}

/// One drone's track: a turn per phase (from `state.from_phase` on) whose heading differs from
/// the current one, steady pieces between, after the pieces `state` already has.
fn drone_track(
    plan: &Plan,
    headings: &[Option<Heading>],
    d: usize,
    state: Resume,
    rate: f64,
    out: &mut YawPlan,
) -> Result<Vec<YawSegment>, YawError> {
    let Resume {
        mut track,
        mut yaw,
        mut free_s,
        from_phase,
    } = state;
    // When the drones reached the formation before (a turn never starts before it).
    let mut arrived_s = from_phase.checked_sub(1).map_or(0.0, |k| {
        plan.phases[k].start_s + plan.phases[k].transition_s
    });
    for (k, heading) in headings.iter().enumerate().skip(from_phase) {
        let ph = &plan.phases[k];
        let (leave_s, arrive_s) = (ph.start_s, ph.start_s + ph.transition_s);
        let goal = heading.as_ref().and_then(|h| target(plan, k, d, h));
        let turn = goal.map(|g| wrap_difference(g, yaw)).unwrap_or(0.0);
        if turn.abs() > 1e-12 {
            let need = PEAK_VEL * turn.abs() / rate;
            let (wanted_start, due) = match heading {
                Some(Heading::Travel) => (leave_s - need, leave_s),
                _ => (leave_s, leave_s + ph.transition_s.max(need)),
            };
            // No piece shorter than a file allows: a turn too small for one takes that long
            // (slower), started that much earlier where the steady piece before has room, so
            // it still ends when due.
            // (A nanosecond over, so that `end - begin` rounded at show times up to a day
            // never falls below it.)
            let dur = need.max(MIN_SEGMENT_S + 1e-9);
            let mut begin = (wanted_start.max(free_s).max(arrived_s) - (dur - need)).max(free_s);
            // Nor a steady piece that short: start that little earlier.
            if begin - free_s < MIN_SEGMENT_S {
                begin = free_s;
            }
            let end = (begin + dur).max(due);
            let deadline = if matches!(heading, Some(Heading::Travel)) {
                leave_s
            } else {
                arrive_s
            };
            if end > plan.duration_s + 1e-9 {
                return Err(YawError::PastEnd {
                    drone: d,
                    phase: k,
                    name: ph.name.clone(),
                    end_s: end,
                    duration_s: plan.duration_s,
                });
            }
            if begin > free_s {
                track.push(steady(free_s, begin, yaw));
            }
            track.push(YawSegment {
                t0: begin,
                duration_s: end - begin,
                y0: yaw,
                y1: yaw + turn,
            });
            out.lags[k] = out.lags[k].max(end - deadline);
            out.longest_turn_s[k] = out.longest_turn_s[k].max(need);
            yaw += turn;
            free_s = end;
        }
        arrived_s = arrived_s.max(arrive_s);
        follow_motion(ph, k, heading, (&mut track, &mut yaw, &mut free_s), rate)?;
    }
    match track.last_mut() {
        // A last turn ending within a millisecond of the show's end is stretched to it (a
        // slower turn) rather than followed by a piece too short for a file.
        Some(last) if plan.duration_s - free_s < MIN_SEGMENT_S => {
            last.duration_s = (plan.duration_s - last.t0).max(last.duration_s);
        }
        _ => track.push(steady(free_s, plan.duration_s.max(free_s), yaw)),
    }
    Ok(track)
}

/// A heading that faces the formation (its centre, away from it, or the way it flew) turns
/// with the formation's motion about the vertical ([`crate::motion::Motion::yaw_turn`]), with
/// the same blend over the same time, so it keeps facing the same way relative to it. A fixed
/// heading stays fixed; a turn still under way delays the follow, which then ends on time.
fn follow_motion(
    ph: &crate::timeline::Phase,
    k: usize,
    heading: &Option<Heading>,
    (track, yaw, free_s): (&mut Vec<YawSegment>, &mut f64, &mut f64),
    rate: f64,
) -> Result<(), YawError> {
    let (Some(m), Some(Heading::Centre { .. } | Heading::Outward { .. } | Heading::Travel)) =
        (ph.motion, heading)
    else {
        return Ok(());
    };
    let turn = m.yaw_turn();
    let start = ph.start_s + ph.transition_s;
    let end = start + m.duration_s;
    if turn == 0.0 || end - *free_s < MIN_SEGMENT_S {
        return Ok(());
    }
    let begin = if start - *free_s < MIN_SEGMENT_S {
        *free_s
    } else {
        start.max(*free_s)
    };
    let need = PEAK_VEL * turn.abs() / (end - begin);
    if need > rate * (1.0 + 1e-9) {
        return Err(YawError::FollowTooFast {
            phase: k,
            name: ph.name.clone(),
            turn_deg: turn.to_degrees(),
            duration_s: m.duration_s,
            rate_deg_s: need.to_degrees(),
            limit_deg_s: rate.to_degrees(),
        });
    }
    if begin > *free_s {
        track.push(steady(*free_s, begin, *yaw));
    }
    track.push(YawSegment {
        t0: begin,
        duration_s: end - begin,
        y0: *yaw,
        y1: *yaw + turn,
    });
    *yaw += turn;
    *free_s = end;
    Ok(())
}

fn steady(t0: f64, t1: f64, yaw: f64) -> YawSegment {
    YawSegment {
        t0,
        duration_s: t1 - t0,
        y0: yaw,
        y1: yaw,
    }
}

/// Yaw (rad), yaw rate (rad/s) and yaw acceleration (rad/s²) of a track at `t` (before its
/// first piece its start, after its last its end).
pub fn sample(track: &[YawSegment], t: f64) -> (f64, f64, f64) {
    if track.is_empty() {
        return (0.0, 0.0, 0.0);
    }
    let i = track.partition_point(|s| s.t1() < t).min(track.len() - 1);
    track[i].eval(t)
}

/// The yaw tracks of the drones kept (`keep[k]`: original index of new drone `k`) when they
/// fly their own trajectories unchanged (drones left out before takeoff).
pub fn kept(tracks: &[Vec<YawSegment>], keep: &[usize]) -> Vec<Vec<YawSegment>> {
    if tracks.is_empty() {
        return Vec::new();
    }
    keep.iter().map(|&d| tracks[d].clone()).collect()
}

/// Largest yaw a track may carry (rad): bounds the unwrapping a file can ask for, far beyond
/// any real show (1,000 full turns).
pub const MAX_YAW_RAD: f64 = 2000.0 * PI;

/// What [`check`] found wrong with one track: the drone, the piece and what.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct YawProblem {
    /// The drone.
    pub drone: usize,
    /// Start of the piece (s).
    pub time_s: f64,
    /// `yaw_rate` (with `value` and `limit`), or `yaw_track` (not a continuous profile over
    /// the show: `message` says where).
    pub what: String,
    /// The peak rate reached (rad/s), for `yaw_rate`.
    pub value: f64,
    /// The limit (rad/s), for `yaw_rate`.
    pub limit: f64,
    /// What is wrong, for `yaw_track`.
    pub message: String,
}

/// Checks yaw tracks over a show of `duration_s` with `drones` drones against `max_rate`
/// (rad/s): one track per drone, pieces finite within [`MAX_YAW_RAD`], positive durations, in
/// time order from 0 to the end, each at least `MIN_SEGMENT_S` long and starting where the one
/// before ends (1 ns; the slack cannot add up to a jump: yaw must match to rounding, 1e-12
/// relative, and a track has at most one piece per millisecond), and every peak rate within
/// the limit. Returns the peak rate found and the problems.
pub fn check(
    tracks: &[Vec<YawSegment>],
    drones: usize,
    duration_s: f64,
    max_rate: f64,
) -> (f64, Vec<YawProblem>) {
    let mut problems = Vec::new();
    let mut peak = 0.0f64;
    let bad = |drone: usize, time_s: f64, message: String| YawProblem {
        drone,
        time_s,
        what: "yaw_track".into(),
        value: 0.0,
        limit: 0.0,
        message,
    };
    if tracks.len() != drones {
        problems.push(bad(
            0,
            0.0,
            format!("{} yaw tracks for {drones} drones", tracks.len()),
        ));
        return (peak, problems);
    }
    for (d, track) in tracks.iter().enumerate() {
        let (mut t, mut y) = (0.0f64, track.first().map_or(0.0, |s| s.y0));
        if track.is_empty() {
            problems.push(bad(d, 0.0, "no pieces".into()));
            continue;
        }
        for (i, s) in track.iter().enumerate() {
            let finite = [s.t0, s.duration_s, s.y0, s.y1]
                .iter()
                .all(|v| v.is_finite())
                && s.y0.abs() <= MAX_YAW_RAD
                && s.y1.abs() <= MAX_YAW_RAD;
            let problem = if !finite {
                Some(format!(
                    "piece {i}: values must be finite, yaw within ±{MAX_YAW_RAD:.0} rad"
                ))
            } else if s.duration_s < MIN_SEGMENT_S && !(track.len() == 1 && s.y0 == s.y1) {
                Some(format!(
                    "piece {i}: duration {} s is below {MIN_SEGMENT_S} s (MIN_SEGMENT_S)",
                    s.duration_s
                ))
            } else if (s.t0 - t).abs() > 1e-9 {
                Some(format!(
                    "piece {i} starts at {} s, the one before ends at {t} s",
                    s.t0
                ))
            } else if (s.y0 - y).abs() > 1e-12 * (1.0 + y.abs()) {
                Some(format!(
                    "piece {i} starts at yaw {} rad, the one before ends at {y}",
                    s.y0
                ))
            } else {
                None
            };
            if let Some(m) = problem {
                problems.push(bad(d, s.t0, m));
                break;
            }
            if s.duration_s > 0.0 {
                let (r, _) = s.peaks();
                peak = peak.max(r);
                if r > max_rate * (1.0 + 1e-9) {
                    problems.push(YawProblem {
                        drone: d,
                        time_s: s.t0,
                        what: "yaw_rate".into(),
                        value: r,
                        limit: max_rate,
                        message: String::new(),
                    });
                }
            }
            (t, y) = (s.t1(), s.y1);
        }
        if problems.last().is_none_or(|p| p.drone != d) && (t - duration_s).abs() > 1e-6 {
            problems.push(bad(
                d,
                t,
                format!("the track ends at {t} s, the show at {duration_s} s"),
            ));
        }
    }
    (peak, problems)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_takes_the_shorter_way() {
        assert!((wrap_difference(0.1, 2.0 * PI - 0.1) - 0.2).abs() < 1e-12);
        assert!((wrap_difference(-PI + 0.1, PI - 0.1) - 0.2).abs() < 1e-12);
        assert!((wrap_difference(PI, 0.0) - PI).abs() < 1e-12);
        assert!((wrap_difference(-0.5, 0.5) + 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_turn_peaks_at_its_bound() {
        let s = YawSegment {
            t0: 1.0,
            duration_s: 2.0,
            y0: 0.0,
            y1: 1.0,
        };
        let (r, _) = s.peaks();
        let (_, mid, _) = s.eval(2.0);
        assert!((r - mid).abs() < 1e-12);
        let sampled = (0..=2000)
            .map(|i| s.eval(1.0 + i as f64 * 1e-3).1.abs())
            .fold(0.0, f64::max);
        assert!((sampled - r).abs() < 1e-9);
        assert_eq!(s.eval(0.0).0, 0.0);
        assert_eq!(s.eval(5.0).0, 1.0);
    }
}
