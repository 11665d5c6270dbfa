//! Gap-fill replanning: a drone is lost mid-show (or must land); the rest of the show is planned
//! again for the remaining fleet, from where it is, and certified.
//!
//! The fleet first finishes the leg it is flying (every leg ends at rest, so the replanned
//! trajectories join without a jump in velocity); from there each remaining formation is flown
//! by the remaining drones, the optimal assignment deciding which slot stays empty, with the
//! same certify-and-repair as any transition. Formation targets are read back from the original
//! plan (where its drones stood at the end of each transition), so replanning needs only the plan.

use crate::envelope::Envelope;
use crate::quintic::Quintic;
use crate::timeline::{Phase, PhaseInput, Plan, PlanError, PlanInput, plan};
use aeroswarm_types::Vec3;

mod slots;

/// What a replan needs besides the original plan.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplanInput {
    /// The drone lost (index in the original plan).
    pub lost: usize,
    /// When it is lost (s).
    pub at_s: f64,
    /// The original show's envelope: the rest is planned within it (repairs within its
    /// bounds, the landing on its ground) and certified against it.
    pub envelope: Envelope,
    /// Drones standing still outside the plan (excluded before takeoff, on their pads): no
    /// formation slot within their separation is used, and no drone lands on top of them.
    pub parked: Vec<Vec3>,
    /// Leave the lost drone's slot empty in every formation instead of moving the hole where
    /// the assignment of the others is cheapest: nobody changes slot (the original's own
    /// certified trajectories, less one).
    pub keep_hole: bool,
}

impl ReplanInput {
    /// Losing `lost` at `at_s` within `envelope`, nobody parked.
    pub fn new(lost: usize, at_s: f64, envelope: Envelope) -> ReplanInput {
        ReplanInput {
            lost,
            at_s,
            envelope,
            parked: Vec::new(),
            keep_hole: false,
        }
    }
}

/// The replanned show: the remaining drones' trajectories (index `k` is original drone
/// `original_ids[k]`) and the time the new plan takes over.
#[derive(Debug, Clone, PartialEq)]
pub struct Replanned {
    /// The new plan, over the whole show (unchanged before `from_s`).
    pub plan: Plan,
    /// Original drone id of each drone in `plan`.
    pub original_ids: Vec<usize>,
    /// When the replanned part starts (s): the end of the leg flying at the loss.
    pub from_s: f64,
    /// Whether the rest keeps the original timeline (cue times and end): the drones fly the
    /// original trajectories slot for slot and only the hole moves. Otherwise the rest was
    /// planned again from scratch.
    pub kept_timing: bool,
    /// How many drones fly another drone's slot at some point after `from_s`.
    pub moved: usize,
    /// Whose original trajectory each drone flies (index in the original plan), from each
    /// time on: `(from_s, …)` first, then a change at the start of each leg the hole moves in.
    /// Empty when the rest was planned again (no drone follows an original trajectory).
    pub follows: Vec<(f64, Vec<usize>)>,
    /// The certificate of `plan` against the input's envelope, when the gap-fill made it
    /// (keeping the timeline, it certifies its result to know whether a move of the hole is
    /// safe); `None` when the caller has to certify.
    pub certificate: Option<crate::Certificate>,
}

/// Why a replan failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReplanError {
    /// The lost drone is not in the plan.
    #[error("drone {0} is not in the plan ({1} drones)")]
    NoSuchDrone(usize, usize),
    /// The time is outside the show.
    #[error("time {0} s is outside the show (0 to {1} s)")]
    BadTime(f64, f64),
    /// The loss falls in the takeoff or the landing, which the fleet completes as planned.
    #[error("t = {0} s is during the {1}; replanning starts after takeoff and ends before landing")]
    GroundPhase(f64, String),
    /// Planning the rest failed.
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// The rest's headings could not be planned.
    #[error(transparent)]
    Yaw(#[from] crate::yaw::YawError),
}

/// The landing added after the replanned formations: `groups` layers straight down.
fn landing_phase(start_s: f64, transition_s: f64, groups: usize, n: usize) -> Phase {
    Phase {
        legs: groups,
        repair: Some(crate::repair::Repair::StaggeredLanding { groups }),
        ..Phase::timed("landing", start_s, transition_s, 0.0, n)
    }
}

/// Drops the formation slots a parked drone would be too close to, as long as enough slots
/// are left for the `flying` drones; before a landing (straight down from the last slots) also
/// the slots above a parked drone.
fn avoid_parked(
    phases: &mut [PhaseInput],
    parked: &[Vec3],
    envelope: &Envelope,
    flying: usize,
    lands: bool,
) {
    if parked.is_empty() {
        return;
    }
    let sep = &envelope.separation;
    let last = phases.len().saturating_sub(1);
    for (i, ph) in phases.iter_mut().enumerate() {
        let descends = lands && i == last;
        let free: Vec<Vec3> = ph
            .targets
            .iter()
            .copied()
            .filter(|t| {
                parked.iter().all(|p| {
                    let d = t - p;
                    sep.kept(&d) && (!descends || d.xy().norm() >= sep.horizontal_m)
                })
            })
            .collect();
        if free.len() >= flying {
            ph.targets = free;
        }
    }
}

/// Replans `original` after losing `input.lost` at `input.at_s`. Phases of the original plan
/// name what remains: every phase with a `formation` index is flown again; a final `landing`
/// returns the fleet to the ground.
pub fn replan(original: &Plan, input: &ReplanInput) -> Result<Replanned, ReplanError> {
    let n = original.segments.len();
    if input.lost >= n {
        return Err(ReplanError::NoSuchDrone(input.lost, n));
    }
    check_time(original, input.at_s)?;
    if input.parked.is_empty()
        && let Some(r) = on_the_timeline(original, input)
    {
        return Ok(r);
    }
    continue_show(original, input, Some(input.lost), Rest::Show)
}

/// The gap-fill that keeps the show's timeline ([`slots`]), certified. Moving the hole keeps
/// every assignment optimal, but CAPT's argument leaves the pairs that are close at a leg's
/// start or end to be measured, and a new pairing of those can come too close: each leg with a
/// violation then keeps its hole where it was, down to no move at all, which flies a subset of
/// the original's certified trajectories.
fn on_the_timeline(original: &Plan, input: &ReplanInput) -> Option<Replanned> {
    let at = (input.lost, leg_end(original, input.at_s, input.lost));
    // Keeping the hole: every leg frozen.
    // In a mixed fleet nobody changes slot: the hole could move only within a type.
    let mut frozen: Vec<f64> = if input.keep_hole || input.envelope.vehicles.is_some() {
        original
            .segments
            .first()
            .map_or_else(Vec::new, |s| s.iter().map(|q| q.t0).collect())
    } else {
        Vec::new()
    };
    loop {
        let (mut r, shifted) = slots::follow_slots(original, at, &input.envelope, &frozen)?;
        let cert = crate::certify(&r.plan, &input.envelope.for_drones(&r.original_ids));
        if cert.certified {
            r.certificate = Some(cert);
            return Some(r);
        }
        if shifted.is_empty() {
            // Not even the original's own trajectories certify: plan the rest again instead.
            return None;
        }
        let when = |v: &crate::Violation| match v {
            crate::Violation::Separation { time_s, .. }
            | crate::Violation::Limit { time_s, .. }
            | crate::Violation::Geofence { time_s, .. }
            | crate::Violation::NoFly { time_s, .. }
            | crate::Violation::Yaw { time_s, .. } => Some(*time_s),
            crate::Violation::InvalidLimits { .. } => None,
        };
        let times: Option<Vec<f64>> = cert.violations.iter().map(when).collect();
        let bad: Vec<f64> = match times {
            Some(times) if cert.violations.len() == cert.violation_count => shifted
                .iter()
                .filter(|(t0, t1)| times.iter().any(|t| t >= t0 && t <= t1))
                .map(|&(t0, _)| t0)
                .collect(),
            _ => Vec::new(),
        };
        // A violation outside the moved legs (or one not placed in time): no move at all.
        let freeze = if bad.is_empty() {
            shifted.iter().map(|&(t0, _)| t0).collect()
        } else {
            bad
        };
        frozen.extend(freeze);
    }
}

/// A loss at `at_s` can be replanned: within the show, not during the takeoff or the landing.
fn check_time(original: &Plan, at_s: f64) -> Result<(), ReplanError> {
    if !(at_s >= 0.0 && at_s <= original.duration_s) {
        return Err(ReplanError::BadTime(at_s, original.duration_s));
    }
    if let Some(ph) = original.phases.iter().find(|p| {
        (p.name == "takeoff" || p.name == "landing")
            && at_s >= p.start_s
            && at_s < p.start_s + p.transition_s
    }) {
        return Err(ReplanError::GroundPhase(at_s, ph.name.clone()));
    }
    Ok(())
}

/// The end of the leg flying at `at_s`. Every leg is shared by the whole fleet, so it ends at
/// the same time for all: read from a drone other than `lost`.
fn leg_end(original: &Plan, at_s: f64, lost: usize) -> f64 {
    let probe = usize::from(lost == 0);
    let segs = &original.segments[probe.min(original.segments.len() - 1)];
    let k = segs.partition_point(|q| q.t1() <= at_s).min(segs.len() - 1);
    segs[k].t1()
}

/// An aborted show brought home from `at_s`: every drone finishes the leg it is flying, then
/// flies back above the ground grid (where the takeoff ended, or to the show's start when it
/// has no takeoff), the assignment choosing who goes to which pad, then lands straight down
/// layer by layer when the show has a ground. Certify the result like any plan.
pub fn return_to_ground(
    original: &Plan,
    at_s: f64,
    envelope: &Envelope,
    parked: &[Vec3],
) -> Result<Replanned, ReplanError> {
    let input = ReplanInput {
        parked: parked.to_vec(),
        ..ReplanInput::new(usize::MAX, at_s, envelope.clone())
    };
    continue_show(original, &input, None, Rest::Home)
}

/// What is flown after the leg in progress.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Rest {
    /// The show's remaining formations, then its landing.
    Show,
    /// Back above the ground grid, then down.
    Home,
}

/// The show from `at_s` on without `lost`: the leg in progress finished as planned, then
/// `rest`, planned and repaired within `envelope`.
fn continue_show(
    original: &Plan,
    input: &ReplanInput,
    lost: Option<usize>,
    rest_kind: Rest,
) -> Result<Replanned, ReplanError> {
    let n = original.segments.len();
    let lost = lost.unwrap_or(usize::MAX);
    check_time(original, input.at_s)?;
    let keep: Vec<usize> = (0..n).filter(|&d| d != lost).collect();
    let from_s = leg_end(original, input.at_s, lost);
    // What the rest keeps: a mixed fleet's table for the drones that fly on, each back to a
    // slot of its own type (the lost drone's slot stays empty).
    let envelope = input.envelope.for_drones(&keep);
    let typed = envelope
        .vehicles
        .as_ref()
        .map(crate::fleet::SlotGroups::by_type);
    let slot_drones: Vec<usize> = if typed.is_some() {
        keep.clone()
    } else {
        (0..n).collect()
    };
    let mut segments: Vec<Vec<Quintic>> = keep
        .iter()
        .map(|&d| {
            original.segments[d]
                .iter()
                .filter(|q| q.t0 < from_s - 1e-9)
                .copied()
                .collect()
        })
        .collect();
    let start: Vec<Vec3> = keep
        .iter()
        .map(|&d| original.sample(d, from_s).position)
        .collect();

    // What is left to fly: formations whose transition ends after `from_s`, then the landing.
    // What was flown (phases whose transition ended by `from_s`) stays in the plan as it was,
    // holds cut at `from_s`, so a replan of this replan still knows the takeoff.
    let mut flown: Vec<Phase> = Vec::new();
    let mut formations: Vec<Option<usize>> = Vec::new();
    let mut phases = Vec::new();
    let mut lands = false;
    for ph in &original.phases {
        if rest_kind == Rest::Home {
            let end = ph.start_s + ph.transition_s;
            if end <= from_s + 1e-9 {
                let mut kept = ph.clone();
                kept.hold_s = kept.hold_s.min(from_s - end).max(0.0);
                // A motion cut short is the rest's to fly (or flown): not this record's.
                if kept
                    .motion
                    .is_some_and(|m| m.duration_s > kept.hold_s + 1e-9)
                {
                    kept.motion = None;
                }
                flown.push(kept);
            }
            continue;
        }
        let end = ph.start_s + ph.transition_s;
        if ph.name == "landing" {
            lands = ph.start_s + 1e-9 >= from_s || end > from_s;
            continue;
        }
        if end <= from_s + 1e-9 {
            let mut kept = ph.clone();
            kept.hold_s = kept.hold_s.min(from_s - end).max(0.0);
            // A motion cut short is the rest's to fly (or flown): not this record's.
            if kept
                .motion
                .is_some_and(|m| m.duration_s > kept.hold_s + 1e-9)
            {
                kept.motion = None;
            }
            flown.push(kept);
        }
        if ph.name == "takeoff" {
            continue;
        }
        if end <= from_s + 1e-9 && end + ph.hold_s <= from_s + 1e-9 {
            continue;
        }
        formations.push(ph.formation);
        // The formation's motion is flown again when it is still to come (the loss during the
        // transition); one under way at the loss is finished by the leg in progress, and the
        // rest of the hold is where it left the formation.
        let pending = from_s <= end + 1e-9;
        let at = if pending { end } else { from_s };
        let targets: Vec<Vec3> = slot_drones
            .iter()
            .map(|&d| original.sample(d, at).position)
            .collect();
        let hold = if end <= from_s + 1e-9 {
            (end + ph.hold_s - from_s).max(0.0)
        } else {
            ph.hold_s
        };
        phases.push(PhaseInput {
            name: ph.name.clone(),
            targets,
            transition_s: None,
            hold_s: hold,
            arrive_at_s: None,
            motion: ph.motion.filter(|_| pending),
            groups: typed.clone(),
        });
    }
    if rest_kind == Rest::Home {
        // Above the pads: where the takeoff ended, or the show's start without one.
        let above = original
            .phases
            .iter()
            .find(|p| p.name == "takeoff")
            .map_or(0.0, |p| p.start_s + p.transition_s);
        formations.push(None);
        phases.push(PhaseInput {
            name: "return".into(),
            targets: slot_drones
                .iter()
                .map(|&d| original.sample(d, above).position)
                .collect(),
            transition_s: None,
            hold_s: 0.0,
            arrive_at_s: None,
            motion: None,
            groups: typed.clone(),
        });
        lands = true;
    }
    // A mixed fleet keeps every slot of its own (dropping some would leave a type short):
    // the certificate with the parked drones decides.
    if typed.is_none() {
        avoid_parked(
            &mut phases,
            &input.parked,
            &input.envelope,
            keep.len(),
            lands,
        );
    }
    let mut rest = plan(&PlanInput {
        start: start.clone(),
        phases,
        // The rest starts in the air: no takeoff, so no ground (but for ground robots, who
        // keep to it); the landing is added below.
        envelope: Envelope {
            ground_z_m: envelope
                .ground_z_m
                .filter(|_| envelope.vehicles.as_ref().is_some_and(|v| v.has_ground())),
            ..envelope.clone()
        },
        check_transitions: true,
        objective: crate::assign::Objective::SumSquared,
    })?;
    let mut landing: Option<Phase> = None;
    if lands && let Some(g) = input.envelope.ground_z_m {
        // Descend from the layered slots above the ground grid, lowest layer first, each drone
        // straight down (the layering keeps the descents apart, as at takeoff).
        let end = rest.duration_s;
        // Lost during the last approach, nothing is left to fly before the descent: the
        // drones are where that approach ends.
        let pos: Vec<Vec3> = (0..keep.len())
            .map(|d| {
                if rest.segments[d].is_empty() {
                    start[d]
                } else {
                    rest.sample(d, end).position
                }
            })
            .collect();
        let mut layers: Vec<f64> = pos.iter().map(|p| p.z).collect();
        layers.sort_by(f64::total_cmp);
        layers.dedup_by(|a, b| (*a - *b).abs() < 1e-6);
        let mut t = end;
        let mut cur = pos;
        let groups = layers.len();
        for z in layers {
            let next: Vec<Vec3> = cur
                .iter()
                .map(|p| {
                    if (p.z - z).abs() < 1e-6 {
                        Vec3::new(p.x, p.y, g)
                    } else {
                        *p
                    }
                })
                .collect();
            let dur = cur
                .iter()
                .zip(&next)
                .map(|(a, b)| {
                    crate::quintic::min_duration(
                        b - a,
                        input.envelope.max_speed_horizontal_mps,
                        input.envelope.max_speed_vertical_mps,
                        input.envelope.max_accel_mps2,
                    )
                })
                .fold(0.1, f64::max);
            let dur = (dur * 10.0).ceil() / 10.0;
            for (d, segs) in rest.segments.iter_mut().enumerate() {
                segs.push(Quintic {
                    t0: t,
                    duration_s: dur,
                    p0: cur[d],
                    p1: next[d],
                    turn: None,
                });
            }
            t += dur;
            cur = next;
        }
        landing = Some(landing_phase(end, t - end, groups, keep.len()));
        rest.duration_s = t;
    }
    for (d, segs) in rest.segments.into_iter().enumerate() {
        segments[d].extend(segs.into_iter().map(|mut q| {
            q.t0 += from_s;
            q
        }));
    }
    let duration_s = segments
        .iter()
        .flatten()
        .map(|q| q.t1())
        .fold(0.0, f64::max);
    // The replanned phases fly the original formations: their indices, not the replan's.
    let mut phases = flown;
    for (mut p, formation) in rest.phases.into_iter().zip(formations) {
        p.start_s += from_s;
        p.formation = formation;
        // The formation's heading, as the original phase flying to it had.
        p.heading = original
            .phases
            .iter()
            .find(|o| o.formation.is_some() && o.formation == formation)
            .and_then(|o| o.heading);
        phases.push(p);
    }
    if let Some(mut l) = landing {
        l.start_s += from_s;
        phases.push(l);
    }
    let mut proofs = rest.proofs;
    for p in &mut proofs {
        p.t0 += from_s;
    }
    let mut plan = Plan {
        segments,
        phases,
        yaw: Vec::new(),
        duration_s,
        proofs,
    };
    // Headings planned again from the loss on, for the rest as planned now.
    plan.yaw = crate::yaw::continued(
        &original.yaw,
        &keep,
        &plan,
        from_s,
        input.envelope.max_yaw_rate_rad_s,
    )?
    .tracks;
    Ok(Replanned {
        plan,
        original_ids: keep,
        from_s,
        kept_timing: false,
        moved: 0,
        follows: Vec::new(),
        certificate: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::certify::Separation;
    use crate::motion::Motion;
    use crate::timeline::PlanLimits;
    use std::f64::consts::PI;

    /// Twelve drones fly to a ring that turns a third round in its hold, then to a line.
    fn turning_show() -> (Plan, Envelope) {
        let ring = |n: usize, r: f64, z: f64| -> Vec<Vec3> {
            (0..n)
                .map(|i| {
                    let a = 2.0 * PI * i as f64 / n as f64;
                    Vec3::new(r * a.cos(), r * a.sin(), z)
                })
                .collect()
        };
        let envelope = Envelope::new(
            Separation::sphere(1.5),
            PlanLimits {
                max_speed_horizontal_mps: 8.0,
                max_speed_vertical_mps: 3.0,
                max_accel_mps2: 4.0,
            },
        );
        let phase = |name: &str, targets: Vec<Vec3>, motion: Option<Motion>| PhaseInput {
            name: name.into(),
            targets,
            transition_s: None,
            hold_s: 12.0,
            arrive_at_s: None,
            motion,
            groups: None,
        };
        let spin = Motion {
            centre: Vec3::new(0.0, 0.0, 20.0),
            axis: Vec3::z(),
            angle_rad: 2.0 * PI / 3.0,
            translate_m: Vec3::zeros(),
            duration_s: 10.0,
        };
        let input = PlanInput {
            start: ring(12, 6.0, 10.0),
            phases: vec![
                phase("ring", ring(12, 8.0, 20.0), Some(spin)),
                phase(
                    "line",
                    (0..12)
                        .map(|i| Vec3::new(3.0 * i as f64 - 16.5, 5.0, 15.0))
                        .collect(),
                    None,
                ),
            ],
            envelope: envelope.clone(),
            check_transitions: true,
            objective: crate::assign::Objective::SumSquared,
        };
        (plan(&input).unwrap(), envelope)
    }

    /// Planned again from scratch (a drone parked far away forces it), a loss before the
    /// turning hold flies the turn again, and a loss during it continues from where the turn
    /// leaves the formation: continuous, and certified either way.
    #[test]
    fn a_replan_keeps_the_turning_hold_and_joins_where_it_leaves_the_fleet() {
        let (original, envelope) = turning_show();
        let ring = original
            .phases
            .iter()
            .find(|p| p.name == "ring")
            .unwrap()
            .clone();
        let arrive = ring.start_s + ring.transition_s;
        for (at, turns) in [(ring.start_s + 1.0, true), (arrive + 4.0, false)] {
            let input = ReplanInput {
                parked: vec![Vec3::new(500.0, 500.0, 0.0)],
                ..ReplanInput::new(3, at, envelope.clone())
            };
            let r = replan(&original, &input).unwrap();
            assert!(!r.kept_timing);
            let c = crate::certify(&r.plan, &envelope);
            assert!(c.certified, "lost at {at}: {:?}", c.violations);
            let turning = r.plan.segments[0]
                .iter()
                .any(|q| q.turn.is_some() && q.t0 >= r.from_s - 1e-9);
            assert_eq!(turning, turns, "lost at {at}");
            for (k, segs) in r.plan.segments.iter().enumerate() {
                for w in segs.windows(2) {
                    assert!(
                        (w[1].p0 - w[0].p1).norm() < 1e-9,
                        "drone {k} jumps at {}",
                        w[1].t0
                    );
                }
            }
            if turns {
                // The ring turns as before: its drones a third of a turn on over the motion.
                let ph = r.plan.phases.iter().rfind(|p| p.name == "ring").unwrap();
                let t0 = ph.start_s + ph.transition_s;
                let m = ph.motion.unwrap();
                for d in 0..r.plan.segments.len() {
                    let a = r.plan.sample(d, t0).position;
                    assert!((r.plan.sample(d, t0 + 10.0).position - m.end(a)).norm() < 1e-9);
                }
            }
        }
    }
}
