//! Gap-fill of a plan folder: the rest of the show replanned without a lost drone, within the
//! folder's envelope, certified against it, with the `plan.json` of the result.

use crate::MissionError;
use crate::folder::{Lost, PlanFolder, PlanSummary};
use aeroswarm_plan::gapfill::ReplanInput;
use aeroswarm_plan::{Certificate, Envelope, Plan};

/// A replanned show, not yet written.
#[derive(Debug, Clone)]
pub struct Replanned {
    /// The new plan over the whole show (unchanged before `from_s`).
    pub plan: Plan,
    /// The envelope it keeps.
    pub envelope: Envelope,
    /// Its certificate.
    pub certificate: Certificate,
    /// Its `plan.json`.
    pub summary: PlanSummary,
    /// Original drone id of each drone in `plan`.
    pub original_ids: Vec<usize>,
    /// When the replanned part starts (s).
    pub from_s: f64,
    /// Whether the rest keeps the original timeline (see [`aeroswarm_plan::gapfill::Replanned`]).
    pub kept_timing: bool,
    /// How many drones fly another drone's slot after `from_s`.
    pub moved: usize,
    /// Where the time went.
    pub timings: ReplanTimings,
    /// The light tracks, when the folder had them and the drones follow its trajectories.
    pub lights: Option<crate::lights::Lights>,
}

/// Wall time of each step of [`replan_folder`] (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplanTimings {
    /// Reading the folder (parse, SHA-256 binding, limits, phases).
    pub read_s: f64,
    /// The gap-fill itself.
    pub gapfill_s: f64,
    /// Certifying the whole new plan.
    pub certify_s: f64,
}

/// Replans the verified plan in `folder` after losing drone `lost` at `at_s`; `rate` is the
/// sample rate the result will be written at; with `keep_hole` nobody changes slot.
pub fn replan_folder(
    folder: &PlanFolder,
    (lost, at_s): (usize, f64),
    rate: f64,
    keep_hole: bool,
) -> Result<Replanned, MissionError> {
    let clock = std::time::Instant::now();
    // The folder's certificate is taken at its word here (and must be bound to its
    // trajectories): the new plan is certified whole below, the flown part included, and that
    // certificate alone decides whether it may fly.
    let base = folder.replannable_claimed()?;
    let read_s = clock.elapsed().as_secs_f64();
    let input = ReplanInput {
        keep_hole,
        ..ReplanInput::new(lost, at_s, base.envelope.clone())
    };
    let r = aeroswarm_plan::gapfill::replan(&base.plan, &input)
        .map_err(|e| MissionError::Invalid(e.to_string()))?;
    let gapfill_s = clock.elapsed().as_secs_f64() - read_s;
    // The envelope of the new plan: a mixed fleet's table follows the drones that fly on.
    let envelope = base.envelope.for_drones(&r.original_ids);
    let certificate = match &r.certificate {
        Some(c) => c.clone(),
        None => aeroswarm_plan::certify(&r.plan, &envelope),
    };
    let certify_s = clock.elapsed().as_secs_f64() - read_s - gapfill_s;
    // Ids in the original fleet, through any earlier replan.
    let original_ids: Vec<usize> = match &base.summary.original_ids {
        Some(before) => {
            let n = base.plan.segments.len();
            let mut seen = before.clone();
            seen.sort_unstable();
            seen.dedup();
            if before.len() != n || seen.len() != n {
                return Err(MissionError::Invalid(format!(
                    "{}: `original_ids` must name {n} distinct drones, one per trajectory",
                    folder.path("plan.json").display()
                )));
            }
            r.original_ids.iter().map(|&k| before[k]).collect()
        }
        None => r.original_ids.clone(),
    };
    // Each drone shows the light track of the slot it flies (none when the rest was planned
    // again: no drone follows an original trajectory).
    let lights = match folder.read_lights(base.plan.segments.len())? {
        Some(l) if !r.follows.is_empty() => Some(l.followed(&r.original_ids, &r.follows)),
        _ => None,
    };
    let summary = PlanSummary {
        drones: r.original_ids.len(),
        duration_s: r.plan.duration_s,
        samples_per_drone: r.plan.sample_times(rate).len(),
        rate_hz: rate,
        certified: certificate.certified,
        phases: r
            .plan
            .phases
            .iter()
            .map(crate::folder::PhaseSummary::timing)
            .collect(),
        original_ids: Some(original_ids.clone()),
        lost: Some(Lost {
            drone: lost,
            at_s,
            replanned_from_s: r.from_s,
        }),
        limits: crate::folder::RecordedLimits {
            vehicles: envelope.vehicles.clone(),
            ..base.summary.limits
        },
        ..base.summary
    };
    Ok(Replanned {
        plan: r.plan,
        envelope,
        certificate,
        summary,
        original_ids,
        from_s: r.from_s,
        kept_timing: r.kept_timing,
        moved: r.moved,
        timings: ReplanTimings {
            read_s,
            gapfill_s,
            certify_s,
        },
        lights,
    })
}
