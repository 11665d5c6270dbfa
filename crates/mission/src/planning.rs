//! A loaded show planned and certified: the show's envelope, the planner's input, the plan,
//! its certificate and the typed summary `plan.json` holds.

use crate::MissionError;
use crate::folder::{PhaseDetails, PhaseSummary, PlanSummary, RecordedLimits};
use aeroswarm_plan::{Certificate, Envelope, PhaseInput, Plan, PlanInput, Separation, Stats};
use aeroswarm_show::model::{ObjectiveSpec, TimingSpec};
use aeroswarm_show::{Duration, Loaded, ShowFile};
use aeroswarm_types::{Aabb, Vec3};
use std::path::Path;
use std::time::Instant;

/// The safety envelope of a show, from the file as written (a loaded show's limits are these
/// values, checked): the one place an envelope is built from a show, for planning, for the
/// certificate and for comparing a plan folder with the show it names.
pub fn envelope_of(raw: &ShowFile) -> Envelope {
    let lim = &raw.limits;
    Envelope {
        separation: Separation {
            horizontal_m: lim.min_separation,
            vertical_m: lim.min_separation_vertical.unwrap_or(lim.min_separation),
        },
        max_speed_horizontal_mps: lim.max_speed_horizontal,
        max_speed_vertical_mps: lim.max_speed_vertical,
        max_accel_mps2: lim.max_acceleration,
        geofence: lim.geofence.as_ref().map(|g| Aabb {
            min: Vec3::from(g.min),
            max: Vec3::from(g.max),
        }),
        altitude_ceiling_m: lim.altitude_ceiling,
        ground_z_m: aeroswarm_show::fleet::ground_of(raw),
        altitude_floor_m: Some(lim.altitude_floor),
        no_fly: (!lim.no_fly.is_empty()).then(|| aeroswarm_plan::envelope::NoFly {
            clearance_m: lim.no_fly_clearance.unwrap_or(lim.min_separation / 2.0),
            volumes: lim.no_fly.clone(),
        }),
        max_yaw_rate_rad_s: headed(raw).then(|| lim.max_yaw_rate_deg.to_radians()),
        vehicles: aeroswarm_show::fleet::vehicles_of(raw),
    }
}

/// Whether any formation of the show sets a heading (then the plan carries headings and the
/// envelope their rate limit).
fn headed(raw: &ShowFile) -> bool {
    raw.formations
        .iter()
        .any(|f| f.heading.is_some() || f.heading_deg.is_some())
}

/// Each phase's heading from its show formation ([`aeroswarm_plan::Phase::formation`];
/// takeoff and landing keep the heading).
pub fn set_headings(l: &Loaded, plan: &mut Plan) {
    use aeroswarm_plan::yaw::Heading as H;
    use aeroswarm_show::Heading;
    for ph in &mut plan.phases {
        ph.heading = ph
            .formation
            .and_then(|i| l.show.formations.get(i))
            .and_then(|f| f.heading)
            .map(|h| match h {
                Heading::Fixed(yaw_rad) => H::Fixed { yaw_rad },
                Heading::Centre(c) => H::Centre { centre: c.into() },
                Heading::Outward(c) => H::Outward { centre: c.into() },
                Heading::Travel => H::Travel,
            });
    }
}

/// Every drone's heading for a loaded show's plan (its phases' headings, [`set_headings`]),
/// within the show's yaw-rate limit: empty when no formation sets one.
pub fn plan_headings(
    l: &Loaded,
    plan: &Plan,
) -> Result<aeroswarm_plan::yaw::YawPlan, MissionError> {
    if !headed(&l.raw) {
        return Ok(Default::default());
    }
    let headings = aeroswarm_plan::yaw::headings_of(plan);
    aeroswarm_plan::yaw::plan_yaw(plan, &headings, None, l.show.limits.max_yaw_rate_rad_s)
        .map_err(|e| MissionError::Invalid(e.to_string()))
}

/// What the planner gets for a loaded show: its start, formations, envelope and objective.
pub fn plan_input(l: &Loaded) -> PlanInput {
    PlanInput {
        start: l.show.start.clone(),
        phases: l
            .show
            .formations
            .iter()
            .map(|f| PhaseInput {
                name: f.name.clone(),
                targets: f.points.clone(),
                transition_s: match f.transition {
                    Duration::Secs(v) => Some(v),
                    Duration::Auto => None,
                },
                hold_s: f.hold_s,
                arrive_at_s: f.arrive_at_s,
                motion: f.motion,
                groups: f.vehicles.clone(),
            })
            .collect(),
        envelope: envelope_of(&l.raw),
        check_transitions: true,
        objective: match l.raw.planner.objective {
            ObjectiveSpec::SumSquared => aeroswarm_plan::Objective::SumSquared,
            ObjectiveSpec::SumDistance => aeroswarm_plan::Objective::SumDistance,
            ObjectiveSpec::Bottleneck => aeroswarm_plan::Objective::Bottleneck,
        },
    }
}

/// A fixed transition planned for another duration than the show asked: longer where the
/// limits and the separation needed it, or re-timed by a repair.
#[derive(Debug, Clone, PartialEq)]
pub struct Retimed {
    /// The formation.
    pub formation: String,
    /// What the show asked for (s).
    pub requested_s: f64,
    /// What the planner flies, within the limits and the separation (s).
    pub planned_s: f64,
}

impl std::fmt::Display for Retimed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "formation `{}`: transition {} s requested, {:.2} s planned (what the planner found safe within the limits and the separation)",
            self.formation, self.requested_s, self.planned_s
        )
    }
}

/// A formation not reached on its cue: too soon after the one before for the limits and the
/// separation (or, starting in the air, nothing to wait in before the first).
#[derive(Debug, Clone, PartialEq)]
pub struct MissedCue {
    /// The formation.
    pub formation: String,
    /// When the show asked the drones to arrive (s).
    pub cue_s: f64,
    /// When they arrive (s).
    pub arrival_s: f64,
}

impl std::fmt::Display for MissedCue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let late = self.arrival_s > self.cue_s;
        write!(
            f,
            "formation `{}`: cue {} ({:.3} s), reached at {} ({:.3} s{})",
            self.formation,
            aeroswarm_show::clock(self.cue_s),
            self.cue_s,
            aeroswarm_show::clock(self.arrival_s),
            self.arrival_s,
            if late {
                ", the earliest the limits and the separation allow"
            } else {
                "; a show that starts in the air cannot wait before its first formation"
            }
        )
    }
}

/// A formation whose drones face their heading later than wanted (after the arrival, or for
/// `travel` after they leave): the turn is longer than the yaw-rate limit allows in time.
#[derive(Debug, Clone, PartialEq)]
pub struct LateHeading {
    /// The formation.
    pub formation: String,
    /// How late the last drone faces its heading (s).
    pub late_s: f64,
    /// The longest turn any drone makes for it at the yaw-rate limit (s).
    pub turn_s: f64,
}

impl std::fmt::Display for LateHeading {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "formation `{}`: heading reached {:.2} s late (the longest turn takes {:.2} s at \
             `limits.max_yaw_rate_deg`; lengthen the transition or the hold before, or raise \
             the limit)",
            self.formation, self.late_s, self.turn_s
        )
    }
}

/// The formations whose headings are reached late (beyond a millisecond).
fn late_headings(l: &Loaded, plan: &Plan, lags: &[f64], turns: &[f64]) -> Vec<LateHeading> {
    plan.phases
        .iter()
        .enumerate()
        .filter_map(|(k, ph)| {
            let f = &l.show.formations[ph.formation?];
            let late_s = *lags.get(k)?;
            (late_s > 1e-3).then(|| LateHeading {
                formation: f.name.clone(),
                late_s,
                turn_s: turns.get(k).copied().unwrap_or(0.0),
            })
        })
        .collect()
}

/// A show planned and certified, not yet written.
#[derive(Debug, Clone)]
pub struct Planned {
    /// Fixed transitions planned for another duration than asked (warnings; an error with
    /// `timing = "strict"`).
    pub retimed: Vec<Retimed>,
    /// Cues not met (warnings; an error with `timing = "strict"`).
    pub missed_cues: Vec<MissedCue>,
    /// Headings reached late: turns the yaw-rate limit cannot fit in their transition
    /// (warnings; an error with `timing = "strict"`).
    pub late_headings: Vec<LateHeading>,
    /// The plan.
    pub plan: Plan,
    /// The envelope it was planned within and certified against.
    pub envelope: Envelope,
    /// The certificate of the whole plan over continuous time.
    pub certificate: Certificate,
    /// What `plan.json` says.
    pub summary: PlanSummary,
    /// Where the planner's time went.
    pub stats: Stats,
    /// Seconds the certificate took.
    pub certify_s: f64,
    /// Every drone's light track, when the show gives colours (`lights.json`).
    pub lights: Option<crate::lights::Lights>,
}

/// What a planned show's `plan.json` calls its planner.
const PLANNER: &str = "exact assignment + synchronised straight quintics, certified per transition, repaired by expand-capt-contract or a detour round no-fly volumes";

/// Plans and certifies `l` (read from `source`, which `plan.json` names); `rate` is the
/// sample rate `trajectories.csv` will be written at. `progress(name, done, total)` is called
/// as formations are planned.
pub fn plan_show(
    l: &Loaded,
    source: &Path,
    rate: f64,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<Planned, MissionError> {
    let input = plan_input(l);
    let (mut plan, stats) = aeroswarm_plan::plan_with_progress(&input, progress)
        .map_err(|e| MissionError::Invalid(e.to_string()))?;
    set_headings(l, &mut plan);
    let headings = plan_headings(l, &plan)
        .map_err(|e| MissionError::Invalid(format!("{}: {e}", source.display())))?;
    plan.yaw = headings.tracks;
    let late_headings = late_headings(l, &plan, &headings.lags, &headings.longest_turn_s);
    let envelope = input.envelope;
    let clock = Instant::now();
    let certificate = aeroswarm_plan::certify(&plan, &envelope);
    let certify_s = clock.elapsed().as_secs_f64();
    let s = &l.show;
    let summary = PlanSummary {
        format: PlanSummary::FORMAT.into(),
        version: PlanSummary::VERSION,
        show: s.name.clone(),
        source: source.display().to_string(),
        frame: "ENU (x east, y north, z up), metres, seconds".into(),
        drones: s.drones,
        formations: s.formations.len(),
        duration_s: plan.duration_s,
        rate_hz: rate,
        samples_per_drone: plan.sample_times(rate).len(),
        planner: PLANNER.into(),
        certified: certificate.certified,
        limits: RecordedLimits::from(&envelope),
        repair_bounds: envelope.repair_bounds(),
        ground_z_m: envelope.ground_z_m,
        phases: plan
            .phases
            .iter()
            .enumerate()
            .map(|(k, ph)| {
                let mut s = phase_summary(l, ph, &envelope);
                if let Some(d) = s.details.as_mut() {
                    d.heading_late_s = headings.lags.get(k).copied().filter(|&v| v > 1e-6);
                }
                s
            })
            .collect(),
        original_ids: None,
        lost: None,
    };
    let retimed = retimed(l, &plan);
    let missed_cues = missed_cues(l, &plan);
    if l.raw.planner.timing == TimingSpec::Strict
        && !(retimed.is_empty() && missed_cues.is_empty() && late_headings.is_empty())
    {
        let list: Vec<String> = retimed
            .iter()
            .map(ToString::to_string)
            .chain(missed_cues.iter().map(ToString::to_string))
            .chain(late_headings.iter().map(ToString::to_string))
            .collect();
        return Err(MissionError::Invalid(format!(
            "{}: `planner.timing = \"strict\"`: {}",
            source.display(),
            list.join("; ")
        )));
    }
    let lights = crate::lights::compile(l, &plan)
        .map_err(|e| MissionError::Invalid(format!("{}: {e}", source.display())))?;
    Ok(Planned {
        lights,
        missed_cues,
        retimed,
        late_headings,
        plan,
        envelope,
        certificate,
        summary,
        stats,
        certify_s,
    })
}

/// The formations not reached on their cue (beyond a millisecond).
fn missed_cues(l: &Loaded, plan: &Plan) -> Vec<MissedCue> {
    plan.phases
        .iter()
        .filter_map(|ph| {
            let f = &l.show.formations[ph.formation?];
            let cue_s = f.arrive_at_s?;
            let arrival_s = ph.start_s + ph.transition_s;
            ((arrival_s - cue_s).abs() > 1e-3).then(|| MissedCue {
                formation: f.name.clone(),
                cue_s,
                arrival_s,
            })
        })
        .collect()
}

/// The formations whose fixed transition was planned for another duration than asked (beyond
/// a microsecond's rounding).
fn retimed(l: &Loaded, plan: &Plan) -> Vec<Retimed> {
    plan.phases
        .iter()
        .filter_map(|ph| {
            let f = &l.show.formations[ph.formation?];
            match f.transition {
                Duration::Secs(r) if (ph.transition_s - r).abs() > 1e-6 => Some(Retimed {
                    formation: f.name.clone(),
                    requested_s: r,
                    planned_s: ph.transition_s,
                }),
                _ => None,
            }
        })
        .collect()
}

/// One phase as `plan.json` lists it: timing, assignment, peaks against the limits, the
/// parked drones and each drone's colour.
fn phase_summary(l: &Loaded, ph: &aeroswarm_plan::Phase, env: &Envelope) -> PhaseSummary {
    let formation = ph.formation.map(|i| &l.show.formations[i]);
    let parked = formation.map(|f| {
        (0..ph.slot_of_drone.len())
            .filter(|&d| ph.slot_of_drone[d] >= f.flying)
            .collect()
    });
    // Each drone's colour in this formation (`#rrggbb`), through the assignment; parked drones
    // are off (black). Absent when the show gives no colours.
    let colors = formation.and_then(|f| {
        f.colors.as_ref().map(|c| {
            ph.slot_of_drone
                .iter()
                .map(|&slot| {
                    let [r, g, b] = c.get(slot).copied().unwrap_or([0, 0, 0]);
                    format!("#{r:02x}{g:02x}{b:02x}")
                })
                .collect()
        })
    });
    PhaseSummary {
        details: Some(PhaseDetails {
            min_spacing_m: formation.map(|f| f.min_spacing_m),
            requested_transition_s: formation.and_then(|f| match f.transition {
                Duration::Secs(v) => Some(v),
                Duration::Auto => None,
            }),
            cue_s: formation.and_then(|f| f.arrive_at_s),
            heading_late_s: None,
            parked_drones: parked,
            colors,
            assignment: ph.objective,
            assignment_optimal: ph.assignment_optimal,
            cost_sum_sq_m2: ph.cost_sum_sq_m2,
            longest_flight_m: ph.longest_flight_m,
            peak_speed_horizontal_mps: ph.peak_speed_horizontal_mps,
            peak_speed_vertical_mps: ph.peak_speed_vertical_mps,
            peak_accel_mps2: ph.peak_accel_mps2,
            limit_violations: limit_violations(ph, env),
        }),
        ..PhaseSummary::timing(ph)
    }
}

/// The phase's peaks above the envelope's limits, as sentences (durations the show fixed can
/// be too short for its limits; `auto` ones never are).
fn limit_violations(ph: &aeroswarm_plan::Phase, env: &Envelope) -> Vec<String> {
    let mut v = Vec::new();
    let over = |peak: f64, limit: f64| peak > limit * (1.0 + 1e-9);
    if over(ph.peak_speed_horizontal_mps, env.max_speed_horizontal_mps) {
        v.push(format!(
            "horizontal speed {:.2} m/s > {}",
            ph.peak_speed_horizontal_mps, env.max_speed_horizontal_mps
        ));
    }
    if over(ph.peak_speed_vertical_mps, env.max_speed_vertical_mps) {
        v.push(format!(
            "vertical speed {:.2} m/s > {}",
            ph.peak_speed_vertical_mps, env.max_speed_vertical_mps
        ));
    }
    if over(ph.peak_accel_mps2, env.max_accel_mps2) {
        v.push(format!(
            "acceleration {:.2} m/s² > {}",
            ph.peak_accel_mps2, env.max_accel_mps2
        ));
    }
    v
}
