//! The show timeline: per drone, a sequence of quintic transitions and holds.

use crate::assign::{Assigner, Duals, Exact, Objective};
use crate::certify::{LegProof, Separation, certify};
use crate::envelope::Envelope;
use crate::quintic::{Quintic, min_duration};
use crate::repair::Repair;
use aeroswarm_types::{Aabb, Vec3};
use serde::Serialize;
use std::time::Instant;

/// Limits the trajectories must respect (SI).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlanLimits {
    /// Largest horizontal speed (m/s).
    pub max_speed_horizontal_mps: f64,
    /// Largest vertical speed (m/s).
    pub max_speed_vertical_mps: f64,
    /// Largest acceleration (m/s²).
    pub max_accel_mps2: f64,
}

/// One formation to fly to.
#[derive(Debug, Clone, PartialEq)]
pub struct PhaseInput {
    /// Display name.
    pub name: String,
    /// Target slots (m, ENU), one per drone.
    pub targets: Vec<Vec3>,
    /// Transition duration (s); `None` for the shortest the limits allow.
    pub transition_s: Option<f64>,
    /// Hold time after arriving (s).
    pub hold_s: f64,
    /// When the drones must arrive (s, a show's cue): when they would be early, the hold
    /// before is lengthened (everyone waits where the previous phase left them). A cue that
    /// comes too soon is not met; the phase's arrival says by how much.
    pub arrive_at_s: Option<f64>,
    /// A rigid motion over the first part of the hold ([`crate::motion`]): the next
    /// transition starts from where it leaves the formation.
    pub motion: Option<crate::motion::Motion>,
    /// In a mixed fleet (the envelope's `vehicles`), which types may take which slots;
    /// `None`: any type any slot.
    pub groups: Option<crate::fleet::SlotGroups>,
}

impl PhaseInput {
    /// Where the formation's slots are when the phase ends: moved by its motion, if any.
    pub fn end_targets(&self) -> std::borrow::Cow<'_, [Vec3]> {
        match &self.motion {
            Some(m) => self.targets.iter().map(|&p| m.end(p)).collect(),
            None => std::borrow::Cow::Borrowed(&self.targets),
        }
    }
}

/// Everything the planner needs.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanInput {
    /// Start position of each drone (m, ENU).
    pub start: Vec<Vec3>,
    /// Formations in order.
    pub phases: Vec<PhaseInput>,
    /// What the plan keeps: limits, separation, geofence, ceiling and floor (repairs stay
    /// within [`Envelope::repair_bounds`]), and the ground (when every drone starts on it,
    /// the plan takes off in staggered groups and lands back on the start layout at the end).
    pub envelope: Envelope,
    /// Certify and repair each transition against the envelope. Off only to time the bare
    /// assignment and timing (benchmarks); a plan for flight always checks.
    pub check_transitions: bool,
    /// What each transition's assignment minimises. Repairs always use the sum of squares,
    /// whose optimum CAPT's separation guarantee is about.
    pub objective: Objective,
}

/// What the planner did for one formation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Phase {
    /// Display name.
    pub name: String,
    /// Transition start (s).
    pub start_s: f64,
    /// Transition duration (s).
    pub transition_s: f64,
    /// Hold duration (s).
    pub hold_s: f64,
    /// `slot_of_drone[d]`: which target slot drone `d` flies to.
    pub slot_of_drone: Vec<usize>,
    /// What the assignment minimised.
    pub objective: Objective,
    /// Whether the assignment is proven optimal (dual certificate over all pairs).
    pub assignment_optimal: bool,
    /// Sum of squared flight distances (m²).
    pub cost_sum_sq_m2: f64,
    /// Longest flight (m).
    pub longest_flight_m: f64,
    /// Peak horizontal speed, vertical speed, acceleration over the transition.
    pub peak_speed_horizontal_mps: f64,
    /// Peak vertical speed (m/s).
    pub peak_speed_vertical_mps: f64,
    /// Peak acceleration (m/s²).
    pub peak_accel_mps2: f64,
    /// Synchronised straight legs the transition flies (1 unless repaired).
    pub legs: usize,
    /// The repair applied, when the direct transition was not certified.
    pub repair: Option<Repair>,
    /// Whether the transition alone is certified (`None` when no separation was given).
    pub transition_certified: Option<bool>,
    /// Index of the show formation this phase flies to; `None` for takeoff and landing.
    pub formation: Option<usize>,
    /// Where the drones face for this phase ([`crate::yaw`]); `None` keeps the heading. Kept
    /// by gap-fill so the rest's headings are planned again for the drones' new paths.
    pub heading: Option<crate::yaw::Heading>,
    /// The formation's motion over the start of its hold; kept by gap-fill, which flies it
    /// again when the loss comes before it.
    pub motion: Option<crate::motion::Motion>,
}

impl Phase {
    /// A phase known by its timing alone (read back from `plan.json`, or added by gap-fill):
    /// every drone keeps its index as its slot, one leg, no assignment figures, no repair.
    pub fn timed(
        name: impl Into<String>,
        start_s: f64,
        transition_s: f64,
        hold_s: f64,
        drones: usize,
    ) -> Phase {
        Phase {
            name: name.into(),
            start_s,
            transition_s,
            hold_s,
            slot_of_drone: (0..drones).collect(),
            objective: Objective::SumSquared,
            assignment_optimal: true,
            cost_sum_sq_m2: 0.0,
            longest_flight_m: 0.0,
            peak_speed_horizontal_mps: 0.0,
            peak_speed_vertical_mps: 0.0,
            peak_accel_mps2: 0.0,
            legs: 1,
            repair: None,
            transition_certified: None,
            formation: None,
            heading: None,
            motion: None,
        }
    }
}

/// A planned show: per drone, its segments in time order, covering `[0, duration_s]`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Plan {
    /// `segments[d]`: drone `d`'s transitions and holds.
    pub segments: Vec<Vec<Quintic>>,
    /// One entry per formation.
    pub phases: Vec<Phase>,
    /// End of the show (s).
    pub duration_s: f64,
    /// Optimality proofs of the synchronised legs' assignments, which let the certificate
    /// settle those legs by CAPT's argument (checked there, never trusted; `trajectories.json`
    /// carries them as `proofs`).
    #[serde(skip)]
    pub proofs: Vec<LegProof>,
    /// Every drone's heading over the show ([`crate::yaw`]), one track per drone; empty when
    /// the show plans no headings (consumers then leave yaw to the vehicle).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub yaw: Vec<Vec<crate::yaw::YawSegment>>,
}

/// Why a plan could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// A phase's target count differs from the fleet.
    #[error("formation `{name}` has {targets} slots for {drones} drones")]
    CountMismatch {
        /// Formation name.
        name: String,
        /// Its number of slots.
        targets: usize,
        /// The fleet size.
        drones: usize,
    },
    /// A limit is not a positive finite number.
    #[error("limit `{0}` must be a positive finite number")]
    BadLimit(&'static str),
    /// The assignment failed.
    #[error("formation `{0}`: {1}")]
    Assign(String, crate::assign::AssignError),
    /// A duration is not a positive finite number.
    #[error("formation `{0}`: transition and hold must be finite, transition > 0, hold ≥ 0")]
    BadDuration(String),
    /// The show would last longer than the limits table allows.
    #[error(
        "formation `{name}`: the show would already last {at_s:.3e} s, more than the limit of {} s \
         (MAX_DURATION_S); shorten transitions and holds or raise the speed and acceleration limits",
        aeroswarm_types::limits::MAX_DURATION_S
    )]
    TooLong {
        /// The formation whose leg passes the limit.
        name: String,
        /// When that leg would end (s).
        at_s: f64,
    },
    /// A mixed fleet's table, or a formation's slot groups, do not fit the fleet.
    #[error("formation `{name}`: {message}")]
    Vehicles {
        /// Formation name (`fleet` for the table itself).
        name: String,
        /// What is wrong.
        message: String,
    },
    /// A formation's motion cannot be flown.
    #[error("formation `{name}`: its motion {message}")]
    BadMotion {
        /// Formation name.
        name: String,
        /// What is wrong.
        message: String,
    },
}

/// Where the planner spent its time (wall seconds; for `--timings` and the scale benchmark,
/// never written to plan files, which stay deterministic).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Stats {
    /// Assignments, the repairs' included.
    pub assign_s: f64,
    /// Certificates of single transitions (direct attempts and repairs).
    pub check_s: f64,
    /// Everything else: durations, trajectories, expansion, takeoff groups.
    pub other_s: f64,
}

/// One sampled state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Position (m, ENU).
    pub position: Vec3,
    /// Velocity (m/s, ENU).
    pub velocity: Vec3,
    /// Acceleration (m/s², ENU).
    pub acceleration: Vec3,
}

/// A synchronised straight leg: every drone flies from `from[d]` to `to[d]` over the same time.
pub(crate) struct Leg {
    pub(crate) from: Vec<Vec3>,
    pub(crate) to: Vec<Vec3>,
    pub(crate) duration_s: f64,
}

/// A phase's motion can be flown: valid, within the hold (the still part after it either
/// none or at least a file's shortest segment), and slow enough for the limits.
fn check_motion(
    ph: &PhaseInput,
    m: &crate::motion::Motion,
    envelope: &Envelope,
) -> Result<(), PlanError> {
    let bad = |message: String| PlanError::BadMotion {
        name: ph.name.clone(),
        message,
    };
    m.check().map_err(bad)?;
    let rest = ph.hold_s - m.duration_s;
    if !(rest == 0.0 || rest >= aeroswarm_types::limits::MIN_SEGMENT_S) {
        return Err(bad(format!(
            "lasts {} s, which does not fit the {} s hold",
            m.duration_s, ph.hold_s
        )));
    }
    // In a mixed fleet each slot within the slowest type that may take it, and ground robots'
    // slots on the ground.
    let l = envelope.plan_limits();
    let shortest = match (&envelope.vehicles, &ph.groups) {
        (Some(v), Some(g)) if g.of_slot.len() == ph.targets.len() => {
            let slow = g.slowest(v, l);
            if !m.keeps_level() && (0..ph.targets.len()).any(|k| g.on_ground(v, k)) {
                return Err(bad("would lift ground robots off the ground".into()));
            }
            m.shortest_each(&ph.targets, |k| slow[usize::from(g.of_slot[k])])
        }
        _ => m.shortest_s(&ph.targets, &envelope.slowest_limits()),
    };
    if shortest > m.duration_s * (1.0 + 1e-9) {
        return Err(bad(format!(
            "needs at least {shortest:.2} s within the speed and acceleration limits, not {} s",
            m.duration_s
        )));
    }
    Ok(())
}

/// The shortest leg from `from` to `to` within every drone's limits (`envelope.limits_of`):
/// the slowest vehicle of a mixed fleet sets the leg's duration.
fn auto_duration(from: &[Vec3], to: &[Vec3], envelope: &Envelope) -> f64 {
    let t = from
        .iter()
        .zip(to)
        .enumerate()
        .map(|(d, (a, b))| {
            let l = envelope.limits_of(d);
            min_duration(
                b - a,
                l.max_speed_horizontal_mps,
                l.max_speed_vertical_mps,
                l.max_accel_mps2,
            )
        })
        .fold(0.0, f64::max);
    // Round up to a tenth of a second so timelines stay readable.
    ((t * 10.0).ceil() / 10.0).max(0.1)
}

fn leg_segments(legs: &[Leg], t0: f64) -> Vec<Vec<Quintic>> {
    let n = legs.first().map_or(0, |l| l.from.len());
    let mut out = vec![Vec::with_capacity(legs.len()); n];
    let mut t = t0;
    for leg in legs {
        for (d, segs) in out.iter_mut().enumerate() {
            segs.push(Quintic {
                t0: t,
                duration_s: leg.duration_s,
                p0: leg.from[d],
                p1: leg.to[d],
                turn: None,
            });
        }
        t += leg.duration_s;
    }
    out
}

fn legs_certified(legs: &[Leg], t0: f64, limits: &Envelope, proof: Option<&LegProof>) -> bool {
    let segments = leg_segments(legs, t0);
    let end = t0 + legs.iter().map(|l| l.duration_s).sum::<f64>();
    let mini = Plan {
        segments,
        phases: Vec::new(),
        duration_s: end,
        proofs: proof.into_iter().cloned().collect(),
        yaw: Vec::new(),
    };
    certify(&mini, limits).certified
}

/// The proof of a synchronised leg whose drone `d` flies from the assignment's drone
/// `drone_of(d)` to slot `slot_of_drone[d]`: its potentials in the separation's scaled space.
/// The assignment ran in the metric of [`assign_scaled`] (z stretched by `h/v`), which is the
/// scaled space times `h`, so potentials divide by `h²`.
fn leg_proof(
    duals: &Duals,
    drone_of: impl Fn(usize) -> usize,
    slot_of_drone: &[usize],
    sep: &Separation,
    t0: f64,
    duration_s: f64,
) -> LegProof {
    let h2 = sep.horizontal_m * sep.horizontal_m;
    LegProof {
        t0,
        duration_s,
        start: (0..slot_of_drone.len())
            .map(|d| duals.drone[drone_of(d)] / h2)
            .collect(),
        goal: slot_of_drone.iter().map(|&s| duals.slot[s] / h2).collect(),
    }
}

/// `p` (for the leg `from[d] → to[d]`) carried to the leg `ca + Ka·(from − ca) → cb +
/// Kb·(to − cb)`, where `ka·kb` is one `λ` on every axis on which both sets have extent (what
/// [`same_optimum`] checks). In scaled coordinates, with `ã = a − ca`, `b̃ = b − cb` and
/// `D = ca − cb`, each axis' squared difference becomes `λ·(ã − b̃ + D)²` plus
/// `(ka² − λ)ã² + 2(ka − λ)ãD + (1 − λ)D²` (a function of the start) plus
/// `(kb² − λ)b̃² − 2(kb − λ)b̃D` (of the goal), since the cross term `−2(ka·kb − λ)ãb̃`
/// vanishes; so the potentials scale by `λ` and take those two terms.
#[allow(clippy::too_many_arguments)]
fn expanded_proof(
    p: &LegProof,
    from: &[Vec3],
    to: &[Vec3],
    (ca, ka): (Vec3, Vec3),
    (cb, kb): (Vec3, Vec3),
    sep: &Separation,
    t0: f64,
    duration_s: f64,
) -> LegProof {
    let sc = |q: &Vec3| {
        Vec3::new(
            q.x / sep.horizontal_m,
            q.y / sep.horizontal_m,
            q.z / sep.vertical_m,
        )
    };
    let extent = |pts: &[Vec3], ax: usize| {
        let (lo, hi) = pts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), q| {
                (l.min(q[ax]), h.max(q[ax]))
            });
        hi - lo > 0.0
    };
    let lambda = (0..3)
        .find(|&ax| extent(from, ax) && extent(to, ax))
        .map_or(1.0, |ax| ka[ax] * kb[ax]);
    let (sa, sb) = (sc(&ca), sc(&cb));
    let dd = sa - sb;
    let f = |a: &Vec3| {
        let t = sc(a) - sa;
        (0..3)
            .map(|x| {
                (ka[x] * ka[x] - lambda) * t[x] * t[x]
                    + 2.0 * (ka[x] - lambda) * t[x] * dd[x]
                    + (1.0 - lambda) * dd[x] * dd[x]
            })
            .sum::<f64>()
    };
    let g = |b: &Vec3| {
        let t = sc(b) - sb;
        (0..3)
            .map(|x| (kb[x] * kb[x] - lambda) * t[x] * t[x] - 2.0 * (kb[x] - lambda) * t[x] * dd[x])
            .sum::<f64>()
    };
    LegProof {
        t0,
        duration_s,
        start: p
            .start
            .iter()
            .zip(from)
            .map(|(v, a)| lambda * v + f(a))
            .collect(),
        goal: p
            .goal
            .iter()
            .zip(to)
            .map(|(v, b)| lambda * v + g(b))
            .collect(),
    }
}

/// Assignment in the separation's metric (z scaled for a downwash ellipsoid), so CAPT's
/// guarantee holds in that metric.
fn assign_scaled(
    from: &[Vec3],
    to: &[Vec3],
    sep: Option<Separation>,
    objective: Objective,
) -> Result<crate::assign::Assignment, crate::assign::AssignError> {
    let solver = Exact::new(objective);
    match sep {
        Some(s) if s.vertical_m != s.horizontal_m => {
            let k = s.horizontal_m / s.vertical_m;
            let sc = |p: &[Vec3]| {
                p.iter()
                    .map(|q| Vec3::new(q.x, q.y, q.z * k))
                    .collect::<Vec<_>>()
            };
            solver.assign(&sc(from), &sc(to))
        }
        _ => solver.assign(from, to),
    }
}

/// A transition's slots per drone and the assignment behind them, or why there are none.
type SlotsResult = Result<(Vec<usize>, crate::assign::Assignment), crate::assign::AssignError>;

/// For each drone, its slot. With more slots than drones (after a loss) the optimal assignment
/// decides which slots stay empty: slots and drones swap roles in the solver.
fn slots_for(
    from: &[Vec3],
    targets: &[Vec3],
    sep: Option<Separation>,
    objective: Objective,
) -> Result<(Vec<usize>, crate::assign::Assignment), crate::assign::AssignError> {
    if targets.len() == from.len() {
        let a = assign_scaled(from, targets, sep, objective)?;
        let slots = a
            .slot_of_drone
            .iter()
            .map(|s| s.expect("equal counts fill every slot"))
            .collect();
        return Ok((slots, a));
    }
    let a = assign_scaled(targets, from, sep, objective)?;
    let mut slots = vec![usize::MAX; from.len()];
    for (target, d) in a.slot_of_drone.iter().enumerate() {
        if let Some(d) = d {
            slots[*d] = target;
        }
    }
    Ok((slots, a))
}

/// Which group each drone and each slot of a transition is in, in a mixed fleet.
struct Typed {
    drone_group: Vec<u16>,
    slot_group: Vec<u16>,
    groups: usize,
}

/// The groups of phase `ph` for the fleet `v` (the phase's own, or every type any slot),
/// checked against the fleet.
fn typed_for(ph: &PhaseInput, v: &crate::fleet::Vehicles) -> Result<Typed, PlanError> {
    let open;
    let sg = match &ph.groups {
        Some(g) => g,
        None => {
            open = crate::fleet::SlotGroups::open(v, ph.targets.len());
            &open
        }
    };
    let bad = |message: String| PlanError::Vehicles {
        name: ph.name.clone(),
        message,
    };
    if sg.of_slot.len() != ph.targets.len() {
        return Err(bad(format!(
            "{} slot groups for {} slots",
            sg.of_slot.len(),
            ph.targets.len()
        )));
    }
    let of_type = sg.group_of_type(v).map_err(bad)?;
    Ok(Typed {
        drone_group: v
            .of_drone
            .iter()
            .map(|&t| of_type[usize::from(t)])
            .collect(),
        slot_group: sg.of_slot.clone(),
        groups: sg.types.len(),
    })
}

/// [`slots_for`] in each group of a mixed fleet on its own: the drones of a group's types take
/// its slots by one exact assignment per group. The potentials are each group's, in the
/// fleet's indices: they prove no swap within a group helps, not across groups (where the
/// types forbid swaps), so the certificate measures a leg with several groups pair by pair
/// unless the potentials happen to hold for every pair.
fn slots_in_groups(
    from: &[Vec3],
    targets: &[Vec3],
    sep: Option<Separation>,
    objective: Objective,
    typed: Option<&Typed>,
) -> SlotsResult {
    let Some(ty) = typed else {
        return slots_for(from, targets, sep, objective);
    };
    let n = from.len();
    let mut slots = vec![usize::MAX; n];
    let mut merged: Option<crate::assign::Assignment> = None;
    let mut duals = Duals {
        slot: vec![0.0; targets.len()],
        drone: vec![0.0; n],
    };
    let mut all_duals = true;
    for g in 0..ty.groups as u16 {
        let ds: Vec<usize> = (0..n).filter(|&d| ty.drone_group[d] == g).collect();
        let ss: Vec<usize> = (0..targets.len())
            .filter(|&k| ty.slot_group[k] == g)
            .collect();
        if ds.is_empty() && ss.is_empty() {
            continue;
        }
        let f: Vec<Vec3> = ds.iter().map(|&d| from[d]).collect();
        let t: Vec<Vec3> = ss.iter().map(|&k| targets[k]).collect();
        let (local, a) = slots_for(&f, &t, sep, objective)?;
        for (i, &d) in ds.iter().enumerate() {
            slots[d] = ss[local[i]];
        }
        match &a.duals {
            Some(du) if du.drone.len() == ds.len() && du.slot.len() == ss.len() => {
                for (i, &d) in ds.iter().enumerate() {
                    duals.drone[d] = du.drone[i];
                }
                for (i, &k) in ss.iter().enumerate() {
                    duals.slot[k] = du.slot[i];
                }
            }
            _ => all_duals = false,
        }
        merged = Some(match merged {
            None => a,
            Some(m) => {
                let (c, o) = (&m.certificate, &a.certificate);
                crate::assign::Assignment {
                    slot_of_drone: Vec::new(),
                    objective: m.objective,
                    sum_sq_m2: m.sum_sq_m2 + a.sum_sq_m2,
                    sum_m: m.sum_m + a.sum_m,
                    longest_m: m.longest_m.max(a.longest_m),
                    certificate: crate::assign::DualCertificate {
                        optimal: c.optimal && o.optimal,
                        worst_reduced_cost: c.worst_reduced_cost.min(o.worst_reduced_cost),
                        gap_bound: c.gap_bound + o.gap_bound,
                        tolerance: c.tolerance.max(o.tolerance),
                        rounds: c.rounds.max(o.rounds),
                        edges: c.edges + o.edges,
                    },
                    duals: None,
                }
            }
        });
    }
    let mut a = merged.ok_or(crate::assign::AssignError::TooFewDrones {
        slots: targets.len(),
        drones: n,
    })?;
    a.slot_of_drone = slots.iter().map(|&s| Some(s)).collect();
    a.duals = all_duals.then_some(duals);
    Ok((slots, a))
}

/// A mixed fleet's transition from `from` to `to` flown one group of types at a time, the
/// others holding where they are: the groups of the widest vehicles first, or else last; the
/// first order whose legs certify (from `t0`, against `limits`), or `None`.
fn by_group(
    from: &[Vec3],
    to: &[Vec3],
    ty: &Typed,
    envelope: &Envelope,
    t0: f64,
    limits: &Envelope,
) -> Option<Vec<Leg>> {
    let v = envelope.vehicles.as_ref()?;
    if ty.groups < 2 {
        return None;
    }
    // Each group's widest separation (over its drones' types), to order the groups by.
    let mut widest = vec![0.0f64; ty.groups];
    for (d, &g) in ty.drone_group.iter().enumerate() {
        let s = &v.type_of(d).separation;
        widest[usize::from(g)] = widest[usize::from(g)].max(s.horizontal_m.max(s.vertical_m));
    }
    let mut order: Vec<usize> = (0..ty.groups).collect();
    order.sort_by(|&a, &b| widest[b].total_cmp(&widest[a]).then(a.cmp(&b)));
    for attempt in 0..2 {
        if attempt == 1 {
            order.reverse();
        }
        let mut cur = from.to_vec();
        let mut legs = Vec::new();
        for &g in &order {
            let next: Vec<Vec3> = (0..cur.len())
                .map(|d| {
                    if usize::from(ty.drone_group[d]) == g {
                        to[d]
                    } else {
                        cur[d]
                    }
                })
                .collect();
            if next == cur {
                continue;
            }
            legs.push(Leg {
                duration_s: auto_duration(&cur, &next, envelope),
                from: std::mem::replace(&mut cur, next.clone()),
                to: next,
            });
        }
        if legs.len() >= 2 && legs_certified(&legs, t0, limits, None) {
            return Some(legs);
        }
    }
    None
}

fn scaled_spacing(p: &[Vec3], sep: &Separation) -> f64 {
    let q: Vec<Vec3> = p
        .iter()
        .map(|v| {
            Vec3::new(
                v.x / sep.horizontal_m,
                v.y / sep.horizontal_m,
                v.z / sep.vertical_m,
            )
        })
        .collect();
    aeroswarm_types::spatial::min_spacing(&q)
}

/// `p` scaled by `k` about a centre chosen so that the result stays inside `bounds`: the
/// centroid where it fits, else a centre shifted towards the room there is, and on an axis
/// where even that cannot fit, a smaller factor on that axis alone (scaling each axis by a
/// factor ≥ 1 still only moves drones apart). A flat axis keeps its value, so a formation on
/// the ground stays on the ground. Returns the points, the factor per axis and the centre.
fn expanded(p: &[Vec3], k: f64, bounds: Option<&Aabb>) -> (Vec<Vec3>, Vec3, Vec3) {
    let mut c = p.iter().fold(Vec3::zeros(), |a, q| a + q) / p.len().max(1) as f64;
    let mut ks = Vec3::new(k, k, k);
    if let (Some(b), Some(bb)) = (bounds, Aabb::from_points(p))
        && k > 1.0
    {
        for ax in 0..3 {
            let size = bb.max[ax] - bb.min[ax];
            if size <= 0.0 || bb.min[ax] < b.min[ax] || bb.max[ax] > b.max[ax] {
                continue;
            }
            let kx = k.min((b.max[ax] - b.min[ax]) / size).max(1.0);
            ks[ax] = kx;
            if kx > 1.0 {
                // c(1 − k) + k·lo ≥ B.lo and c(1 − k) + k·hi ≤ B.hi.
                let upper = (kx * bb.min[ax] - b.min[ax]) / (kx - 1.0);
                let lower = (kx * bb.max[ax] - b.max[ax]) / (kx - 1.0);
                c[ax] = c[ax].clamp(lower.min(upper), upper.max(lower));
            }
        }
    }
    (
        p.iter().map(|q| c + (q - c).component_mul(&ks)).collect(),
        ks,
        c,
    )
}

/// Whether the optimal sum-of-squares assignment between `a` and `b` stays optimal after
/// scaling them per axis by `ka` and `kb` (about any centres): for a square problem the cost
/// is a constant minus `2 Σ_axis ka·kb·Σ_i (a_i − ā)(b_σ(i) − b̄)`, so when `ka·kb` is the same
/// on every axis where both sets have extent, the minimisers are the same permutations.
fn same_optimum(a: &[Vec3], b: &[Vec3], ka: &Vec3, kb: &Vec3) -> bool {
    if a.len() != b.len() {
        return false;
    }
    let (Some(ba), Some(bb)) = (Aabb::from_points(a), Aabb::from_points(b)) else {
        return true;
    };
    let mut lambda: Option<f64> = None;
    for ax in 0..3 {
        if ba.max[ax] - ba.min[ax] <= 0.0 || bb.max[ax] - bb.min[ax] <= 0.0 {
            continue;
        }
        let l = ka[ax] * kb[ax];
        match lambda {
            None => lambda = Some(l),
            Some(m) if (m - l).abs() <= 1e-12 * m => {}
            Some(_) => return false,
        }
    }
    true
}

/// Groups of the start layout in which every two drones are at least `need` (scaled) apart:
/// greedy colouring in index order over the spatial grid, so deterministic.
/// In a mixed fleet each pair is measured in its own separation's space (`envelope`'s pair
/// separation), so a large vehicle's neighbours climb in other groups.
fn takeoff_groups(
    start: &[Vec3],
    sep: &Separation,
    envelope: &Envelope,
    need: f64,
) -> (Vec<usize>, usize) {
    // How much farther than `need` (in `sep`'s space) a pair of larger types can need.
    let widest = envelope.vehicles.as_ref().map_or(1.0, |v| {
        v.types
            .iter()
            .map(|t| {
                (t.separation.horizontal_m / sep.horizontal_m)
                    .max(t.separation.vertical_m / sep.vertical_m)
            })
            .fold(1.0, f64::max)
    });
    let close = |i: usize, j: usize| match &envelope.vehicles {
        Some(_) => {
            envelope
                .pair_separation(i, j)
                .clearance(&(start[i] - start[j]))
                < need
        }
        None => false,
    };
    let sc: Vec<Vec3> = start
        .iter()
        .map(|p| {
            Vec3::new(
                p.x / sep.horizontal_m,
                p.y / sep.horizontal_m,
                p.z / sep.vertical_m,
            )
        })
        .collect();
    let reach = need * widest;
    let grid = aeroswarm_types::spatial::Grid::build(&sc, reach.max(1e-9));
    let mut group = vec![usize::MAX; sc.len()];
    let mut count = 0;
    for i in 0..sc.len() {
        let mut used = Vec::new();
        grid.for_each_candidate(&sc[i], reach, |j| {
            if group[j] != usize::MAX && ((sc[i] - sc[j]).norm() < need || close(i, j)) {
                used.push(group[j]);
            }
        });
        let g = (0..).find(|g| !used.contains(g)).unwrap_or(0);
        group[i] = g;
        count = count.max(g + 1);
    }
    (group, count)
}

/// One leg per group, in `order`: that group's drones move vertically to `z_of_group[g]` (or to
/// `ground` when landing) while the others hold.
fn vertical_legs(
    from: &[Vec3],
    group: &[usize],
    order: &[usize],
    z: &dyn Fn(usize) -> f64,
    envelope: &Envelope,
) -> Vec<Leg> {
    let mut cur = from.to_vec();
    let mut legs = Vec::new();
    for &g in order {
        let next: Vec<Vec3> = cur
            .iter()
            .enumerate()
            .map(|(d, p)| {
                if group[d] == g && !envelope.is_ground(d) {
                    Vec3::new(p.x, p.y, z(d))
                } else {
                    *p
                }
            })
            .collect();
        legs.push(Leg {
            duration_s: auto_duration(&cur, &next, envelope),
            from: cur,
            to: next.clone(),
        });
        cur = next;
    }
    legs
}

fn vertical_phase(
    name: &str,
    legs: &[Leg],
    t: f64,
    n: usize,
    segments: &mut [Vec<Quintic>],
) -> Phase {
    let (mut ph_v, mut ph_a, mut longest) = (0.0f64, 0.0f64, 0.0f64);
    for (d, segs) in leg_segments(legs, t).into_iter().enumerate() {
        for q in segs {
            let (_, v, a) = q.peaks();
            ph_v = ph_v.max(v);
            ph_a = ph_a.max(a);
            longest = longest.max((q.p1 - q.p0).norm());
            segments[d].push(q);
        }
    }
    Phase {
        name: name.into(),
        start_s: t,
        transition_s: legs.iter().map(|l| l.duration_s).sum(),
        hold_s: 0.0,
        slot_of_drone: (0..n).collect(),
        objective: Objective::SumSquared,
        assignment_optimal: true,
        cost_sum_sq_m2: 0.0,
        longest_flight_m: longest,
        peak_speed_horizontal_mps: 0.0,
        peak_speed_vertical_mps: ph_v,
        peak_accel_mps2: ph_a,
        legs: legs.len(),
        repair: Some(if name == "takeoff" {
            Repair::StaggeredTakeoff { groups: legs.len() }
        } else {
            Repair::StaggeredLanding { groups: legs.len() }
        }),
        transition_certified: None,
        formation: None,
        heading: None,
        motion: None,
    }
}

/// Plans every transition of the show.
///
/// With a separation given, each transition is certified on its own; one that fails is
/// repaired by **expand–CAPT–contract**: both formations are scaled about their centroids until
/// every two drones are more than `√2` separations apart, which by CAPT (Turpin, Michael &
/// Kumar 2014) makes the optimal synchronised straight transition between the scaled
/// formations collision-free; scaling a formation about its centroid only moves drones apart
/// (on the way out) or brings them back to a spacing that was already safe (on the way in).
/// The repaired transition is certified again.
pub fn plan(input: &PlanInput) -> Result<Plan, PlanError> {
    plan_with_progress(input, &mut |_, _, _| {}).map(|(p, _)| p)
}

/// [`plan`], calling `progress(name, done, total)` as each transition starts (for progress bars;
/// the planner itself prints nothing), and reporting where the time went.
pub fn plan_with_progress(
    input: &PlanInput,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<(Plan, Stats), PlanError> {
    let started = Instant::now();
    let mut stats = Stats::default();
    let l = input.envelope.plan_limits();
    for (name, v) in [
        ("max_speed_horizontal", l.max_speed_horizontal_mps),
        ("max_speed_vertical", l.max_speed_vertical_mps),
        ("max_acceleration", l.max_accel_mps2),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(PlanError::BadLimit(name));
        }
    }
    let n = input.start.len();
    let vehicles = input.envelope.vehicles.as_ref();
    if let Some(v) = vehicles {
        v.check(&input.envelope.separation, &l, n)
            .map_err(|message| PlanError::Vehicles {
                name: "fleet".into(),
                message,
            })?;
    }
    let separation = input.check_transitions.then_some(input.envelope.separation);
    let bounds = input.envelope.repair_bounds();
    let check = input
        .check_transitions
        .then(|| input.envelope.certified_part());
    let mut pos = input.start.clone();
    let mut segments: Vec<Vec<Quintic>> = vec![Vec::new(); n];
    let mut phases = Vec::new();
    let mut proofs = Vec::new();
    let mut t = 0.0;
    let need = 1.05 * std::f64::consts::SQRT_2;
    // Staggered takeoff when everyone starts on the ground: groups whose members are CAPT-far
    // apart climb one after the other to their own layer, the first group highest, so no climb
    // passes through an occupied layer; the layers are spaced so that neighbours in different
    // groups are CAPT-far apart too, and the layered fleet can fly to any formation.
    let mut all_phases: Vec<PhaseInput> = input.phases.clone();
    let mut landing: Option<(Vec<usize>, usize, f64)> = None;
    if let (Some(g), Some(sep)) = (input.envelope.ground_z_m, separation)
        && n > 0
        && input.start.iter().all(|p| p.z <= g + 1e-6)
    {
        let (group, m) = takeoff_groups(&input.start, &sep, &input.envelope, need);
        let g_min = scaled_spacing(&input.start, &sep).min(need);
        let gap = (need * need - g_min * g_min).max(0.0).sqrt() * sep.vertical_m * 1.02 + 1e-3;
        let base = bounds.map_or(g + 2.0 * sep.vertical_m, |b| {
            b.min.z.max(g + sep.vertical_m)
        });
        let layer = move |k: usize| base + (m - 1 - k) as f64 * gap.max(0.0);
        let order: Vec<usize> = (0..m).collect();
        let legs = vertical_legs(&pos, &group, &order, &|d| layer(group[d]), &input.envelope);
        phases.push(vertical_phase("takeoff", &legs, t, n, &mut segments));
        t += legs.iter().map(|l| l.duration_s).sum::<f64>();
        pos = legs.last().map_or(pos, |l| l.to.clone());
        // Land back on the start layout: fly to the layered slots above it, then descend,
        // lowest layer first.
        // Ground robots drive back onto their own start.
        let above: Vec<Vec3> = input
            .start
            .iter()
            .enumerate()
            .map(|(d, p)| {
                if input.envelope.is_ground(d) {
                    *p
                } else {
                    Vec3::new(p.x, p.y, layer(group[d]))
                }
            })
            .collect();
        all_phases.push(PhaseInput {
            name: "landing approach".into(),
            targets: above,
            transition_s: None,
            hold_s: 0.0,
            arrive_at_s: None,
            motion: None,
            // In a mixed fleet each type lands on its own pads.
            groups: input
                .envelope
                .vehicles
                .as_ref()
                .map(crate::fleet::SlotGroups::by_type),
        });
        landing = Some((group, m, g));
    }
    // Every transition's direct assignment depends only on two point *sets*: where the fleet
    // is (the previous formation's slots, whatever the permutation) and where it goes. So the
    // assignments are solved up front, in parallel across transitions (the solver's auction
    // is sequential; two transitions keep two cores busy), and composed with the previous
    // slots in the loop below. A phase after one with spare slots (more slots than drones)
    // starts from a subset chosen by that assignment, so it is solved in the loop instead.
    // Motions are checked before anything moves a point with them.
    for ph in &all_phases {
        if let Some(m) = &ph.motion {
            check_motion(ph, m, &input.envelope)?;
        }
    }
    let clock = Instant::now();
    let pre: Vec<Option<SlotsResult>> = {
        use rayon::prelude::*;
        (0..all_phases.len())
            .into_par_iter()
            .map(|k| {
                let ends;
                let from: &[Vec3] = if k == 0 {
                    &pos
                } else if all_phases[k - 1].targets.len() == n {
                    ends = all_phases[k - 1].end_targets();
                    &ends
                } else {
                    return None;
                };
                // A mixed fleet's groups follow the drones, not the slots they sit on.
                if all_phases[k].targets.len() < n || vehicles.is_some() {
                    return None;
                }
                Some(slots_for(
                    from,
                    &all_phases[k].targets,
                    separation,
                    input.objective,
                ))
            })
            .collect()
    };
    stats.assign_s += clock.elapsed().as_secs_f64();
    let mut prev_slot: Vec<usize> = (0..n).collect();
    let mut pre = pre.into_iter();
    for (index, ph) in all_phases.iter().enumerate() {
        progress(&ph.name, index, all_phases.len());
        let solved = pre.next().flatten();
        if ph.targets.len() < n {
            return Err(PlanError::CountMismatch {
                name: ph.name.clone(),
                targets: ph.targets.len(),
                drones: n,
            });
        }
        if !(ph.hold_s.is_finite() && ph.hold_s >= 0.0)
            || ph.transition_s.is_some_and(|d| !(d.is_finite() && d > 0.0))
        {
            return Err(PlanError::BadDuration(ph.name.clone()));
        }
        let typed = match vehicles {
            Some(v) if ph.targets.len() == n => Some(typed_for(ph, v)?),
            Some(_) => {
                return Err(PlanError::Vehicles {
                    name: ph.name.clone(),
                    message: format!(
                        "a mixed fleet needs one slot per drone, got {} slots for {n} drones",
                        ph.targets.len()
                    ),
                });
            }
            None => None,
        };
        // `drone_of[d]`: drone d's index in the assignment (the previous slot it sits on, when
        // the assignment was solved up front between slot sets).
        let (mut slot_of_drone, a, drone_of) = match solved {
            // Drone d sits on the previous formation's slot prev_slot[d].
            Some(r) => {
                let (slots, a) = r.map_err(|e| PlanError::Assign(ph.name.clone(), e))?;
                (
                    prev_slot.iter().map(|&s| slots[s]).collect::<Vec<_>>(),
                    a,
                    prev_slot.clone(),
                )
            }
            None => {
                let clock = Instant::now();
                let (slots, a) = slots_in_groups(
                    &pos,
                    &ph.targets,
                    separation,
                    input.objective,
                    typed.as_ref(),
                )
                .map_err(|e| PlanError::Assign(ph.name.clone(), e))?;
                stats.assign_s += clock.elapsed().as_secs_f64();
                (slots, a, (0..n).collect())
            }
        };
        let mut goal: Vec<Vec3> = slot_of_drone.iter().map(|&s| ph.targets[s]).collect();
        let dur = ph
            .transition_s
            .unwrap_or_else(|| auto_duration(&pos, &goal, &input.envelope));
        let mut legs = vec![Leg {
            from: pos.clone(),
            to: goal.clone(),
            duration_s: dur,
        }];
        // The assignment's potentials prove the direct leg CAPT-ordered (square problems only:
        // with spare slots the solver's roles are swapped).
        let direct_proof = match (&a.duals, separation) {
            (Some(duals), Some(sep)) if ph.targets.len() == n => Some(leg_proof(
                duals,
                |d| drone_of[d],
                &slot_of_drone,
                &sep,
                t,
                dur,
            )),
            _ => None,
        };
        let mut proof = direct_proof.clone();
        let mut repair = None;
        let mut certified = None;
        if let (Some(lim), Some(sep)) = (&check, separation) {
            let clock = Instant::now();
            let mut ok = legs_certified(&legs, t, lim, direct_proof.as_ref());
            // A mixed fleet whose types' paths cross: one group of types at a time.
            if let (false, Some(ty)) = (ok, &typed)
                && let Some(by_type) = by_group(&pos, &goal, ty, &input.envelope, t, lim)
            {
                repair = Some(Repair::ByType {
                    legs: by_type.len(),
                });
                legs = by_type;
                proof = None;
                ok = true;
            }
            stats.check_s += clock.elapsed().as_secs_f64();
            certified = Some(ok);
            if !ok {
                let need = 1.05 * std::f64::consts::SQRT_2;
                let ka = (need / scaled_spacing(&pos, &sep)).max(1.0);
                let kb = (need / scaled_spacing(&ph.targets, &sep)).max(1.0);
                if ka.is_finite() && kb.is_finite() {
                    let (mut a2, ka3, ca) = expanded(&pos, ka, bounds.as_ref());
                    let (mut b2_slots, kb3, cb) = expanded(&ph.targets, kb, bounds.as_ref());
                    // Ground robots stay on the ground: expanded across it only.
                    if let Some(v) = vehicles {
                        for (d, p) in a2.iter_mut().enumerate() {
                            if input.envelope.is_ground(d) {
                                p.z = pos[d].z;
                            }
                        }
                        if let Some(g) = &ph.groups {
                            for (k, p) in b2_slots.iter_mut().enumerate() {
                                if g.on_ground(v, k) {
                                    p.z = ph.targets[k].z;
                                }
                            }
                        }
                    }
                    // Scaling both formations alike keeps the direct assignment optimal (the
                    // metric's z factor applies to both, so the test is unchanged by it).
                    let reused = input.objective == Objective::SumSquared
                        && same_optimum(&pos, &ph.targets, &ka3, &kb3);
                    let (slots, resolved) = if reused {
                        (slot_of_drone.clone(), None)
                    } else {
                        let clock = Instant::now();
                        let (slots, a2nd) = slots_in_groups(
                            &a2,
                            &b2_slots,
                            separation,
                            Objective::SumSquared,
                            typed.as_ref(),
                        )
                        .map_err(|e| PlanError::Assign(ph.name.clone(), e))?;
                        stats.assign_s += clock.elapsed().as_secs_f64();
                        (slots, Some(a2nd))
                    };
                    let b2: Vec<Vec3> = slots.iter().map(|&s| b2_slots[s]).collect();
                    let g2: Vec<Vec3> = slots.iter().map(|&s| ph.targets[s]).collect();
                    let mut rl = Vec::new();
                    if ka > 1.0 {
                        rl.push(Leg {
                            duration_s: auto_duration(&pos, &a2, &input.envelope),
                            from: pos.clone(),
                            to: a2.clone(),
                        });
                    }
                    rl.push(Leg {
                        duration_s: auto_duration(&a2, &b2, &input.envelope),
                        from: a2.clone(),
                        to: b2.clone(),
                    });
                    if kb > 1.0 {
                        rl.push(Leg {
                            duration_s: auto_duration(&b2, &g2, &input.envelope),
                            from: b2,
                            to: g2.clone(),
                        });
                    }
                    // CAPT's theorem covers the middle leg when both scaled formations are
                    // √2 separations apart (the scaling legs only move drones apart, or back to
                    // a spacing that was safe), so the per-transition check is needed only when
                    // the bounds limited the scaling; the whole plan is certified at the end.
                    let by_theorem = scaled_spacing(&a2, &sep) >= std::f64::consts::SQRT_2
                        && scaled_spacing(&b2_slots, &sep) >= std::f64::consts::SQRT_2
                        && scaled_spacing(&pos, &sep) >= 1.0
                        && scaled_spacing(&ph.targets, &sep) >= 1.0;
                    // The middle leg's proof: the direct one carried through the expansion,
                    // or the second assignment's own.
                    let mid = usize::from(ka > 1.0);
                    let (t_mid, dur_mid) = (
                        t + rl[..mid].iter().map(|l| l.duration_s).sum::<f64>(),
                        rl[mid].duration_s,
                    );
                    proof = match (&resolved, &direct_proof) {
                        (None, Some(p)) => Some(expanded_proof(
                            p,
                            &pos,
                            &goal,
                            (ca, ka3),
                            (cb, kb3),
                            &sep,
                            t_mid,
                            dur_mid,
                        )),
                        (Some(a2nd), _) if b2_slots.len() == n => a2nd
                            .duals
                            .as_ref()
                            .map(|d| leg_proof(d, |i| i, &slots, &sep, t_mid, dur_mid)),
                        _ => None,
                    };
                    let clock = Instant::now();
                    // The theorem is about the drones alone: with no-fly volumes the legs are
                    // certified against them too.
                    // Nor does it hold across the types of a mixed fleet (who may swap with
                    // whom, and their separations, differ).
                    let by_theorem =
                        by_theorem && input.envelope.no_fly.is_none() && vehicles.is_none();
                    let ok2 = by_theorem || legs_certified(&rl, t, lim, proof.as_ref());
                    stats.check_s += clock.elapsed().as_secs_f64();
                    repair = Some(Repair::ExpandCaptContract {
                        expand_start: ka,
                        expand_target: kb,
                        certified: ok2,
                    });
                    certified = Some(ok2);
                    legs = rl;
                    slot_of_drone = slots;
                    goal = g2;
                }
            }
        }
        // Still not certified with no-fly volumes about: a detour around those in the way.
        if certified == Some(false)
            && let Some(lim) = &check
        {
            let clock = Instant::now();
            for d in crate::detour::candidates(
                &legs,
                &input.envelope,
                bounds.as_ref(),
                &input.envelope.slowest_limits(),
            ) {
                // The transition moved keeps its proof, later by the shifting leg.
                let mut p = proof.clone();
                if let Some(p) = p.as_mut() {
                    p.t0 += d.legs[0].duration_s;
                }
                if legs_certified(&d.legs, t, lim, p.as_ref()) {
                    let r3 = |v: f64| (v * 1000.0).round() / 1000.0 + 0.0;
                    repair = Some(Repair::Detour {
                        shift_m: [r3(d.shift.x), r3(d.shift.y), r3(d.shift.z)],
                    });
                    certified = Some(true);
                    legs = d.legs;
                    proof = p;
                    break;
                }
            }
            stats.check_s += clock.elapsed().as_secs_f64();
        }
        let total: f64 = legs.iter().map(|l| l.duration_s).sum();
        // A cue: wait where the previous phase ended (its hold lengthened) so as to arrive on
        // it. Legs and checks are relative to the transition's start, so only their times move.
        let wait = ph.arrive_at_s.map_or(0.0, |at| at - (t + total)).max(0.0);
        if let Some(prev) = phases
            .last_mut()
            .filter(|_| wait >= aeroswarm_types::limits::MIN_SEGMENT_S)
        {
            for (d, segs) in segments.iter_mut().enumerate() {
                segs.push(Quintic {
                    t0: t,
                    duration_s: wait,
                    p0: pos[d],
                    p1: pos[d],
                    turn: None,
                });
            }
            prev.hold_s += wait;
            t += wait;
            if let Some(p) = proof.as_mut() {
                p.t0 += wait;
            }
        }
        let (mut ph_h, mut ph_v, mut ph_a) = (0.0f64, 0.0f64, 0.0f64);
        let leg_segs = leg_segments(&legs, t);
        for (d, segs) in leg_segs.into_iter().enumerate() {
            for q in segs {
                let (h, v, a) = q.peaks();
                ph_h = ph_h.max(h);
                ph_v = ph_v.max(v);
                ph_a = ph_a.max(a);
                segments[d].push(q);
            }
            let mut at = (t + total, goal[d]);
            let mut still = ph.hold_s;
            if let Some(m) = &ph.motion {
                let q = m.segment(at.0, at.1);
                at = (q.t1(), q.p1);
                still -= m.duration_s;
                segments[d].push(q);
            }
            if still > 0.0 {
                segments[d].push(Quintic::straight(at.0, still, at.1, at.1));
            }
        }
        let (cost, longest) = (0..n).fold((0.0, 0.0f64), |(c, m), d| {
            let dist = (goal[d] - pos[d]).norm();
            (c + dist * dist, m.max(dist))
        });
        prev_slot.clone_from(&slot_of_drone);
        proofs.extend(proof);
        phases.push(Phase {
            name: ph.name.clone(),
            start_s: t,
            transition_s: total,
            hold_s: ph.hold_s,
            slot_of_drone,
            objective: a.objective,
            assignment_optimal: a.certificate.optimal,
            cost_sum_sq_m2: cost,
            longest_flight_m: longest,
            peak_speed_horizontal_mps: ph_h,
            peak_speed_vertical_mps: ph_v,
            peak_accel_mps2: ph_a,
            legs: legs.len(),
            repair,
            transition_certified: certified,
            formation: (index < input.phases.len()).then_some(index),
            heading: None,
            motion: ph.motion,
        });
        t += total + ph.hold_s;
        if t > aeroswarm_types::limits::MAX_DURATION_S {
            return Err(PlanError::TooLong {
                name: ph.name.clone(),
                at_s: t,
            });
        }
        pos = match &ph.motion {
            Some(m) => goal.iter().map(|&p| m.end(p)).collect(),
            None => goal,
        };
    }
    if let Some((group, m, g)) = landing {
        // Drone d now sits above start slot s = slot_of_drone[d]; it descends with s's group.
        let slot_of = phases
            .last()
            .map(|p: &Phase| p.slot_of_drone.clone())
            .unwrap_or_default();
        let slot_group: Vec<usize> = slot_of.iter().map(|&s| group[s]).collect();
        let order: Vec<usize> = (0..m).rev().collect();
        let legs = vertical_legs(&pos, &slot_group, &order, &|_| g, &input.envelope);
        phases.push(vertical_phase("landing", &legs, t, n, &mut segments));
        t += legs.iter().map(|l| l.duration_s).sum::<f64>();
    }
    stats.other_s = (started.elapsed().as_secs_f64() - stats.assign_s - stats.check_s).max(0.0);
    Ok((
        Plan {
            segments,
            phases,
            duration_s: t,
            proofs,
            yaw: Vec::new(),
        },
        stats,
    ))
}

impl Plan {
    /// Drone `d`'s state at time `t` (before the first segment: its start; after the last: its
    /// final position at rest).
    #[inline]
    pub fn sample(&self, d: usize, t: f64) -> Sample {
        let segs = &self.segments[d];
        let i = segs
            .partition_point(|q| q.t1() < t)
            .min(segs.len().saturating_sub(1));
        let (position, velocity, acceleration) = segs[i].eval(t);
        Sample {
            position,
            velocity,
            acceleration,
        }
    }

    /// Sample times from 0 to the end at `rate_hz`, the end included.
    pub fn sample_times(&self, rate_hz: f64) -> Vec<f64> {
        let steps = (self.duration_s * rate_hz).round() as usize;
        let mut ts: Vec<f64> = (0..=steps)
            .map(|k| k as f64 / rate_hz)
            .filter(|&t| t < self.duration_s - 1e-9)
            .collect();
        ts.push(self.duration_s);
        ts
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> PlanLimits {
        PlanLimits {
            max_speed_horizontal_mps: 10.0,
            max_speed_vertical_mps: 2.0,
            max_accel_mps2: 4.0,
        }
    }

    #[test]
    fn auto_duration_meets_the_limits_and_holds_keep_position() {
        let start = vec![Vec3::zeros(), Vec3::new(5.0, 0.0, 0.0)];
        let targets = vec![Vec3::new(5.0, 0.0, 20.0), Vec3::new(0.0, 0.0, 20.0)];
        let p = plan(&PlanInput {
            start,
            phases: vec![PhaseInput {
                name: "up".into(),
                targets,
                transition_s: None,
                hold_s: 2.0,
                arrive_at_s: None,
                motion: None,
                groups: None,
            }],
            envelope: Envelope::new(Separation::sphere(1.0), limits()),
            check_transitions: false,
            objective: Objective::SumSquared,
        })
        .unwrap();
        let ph = &p.phases[0];
        // Vertical speed binds: 1.875 · 20 / 2 = 18.75 s.
        assert!((ph.transition_s - 18.8).abs() < 1e-9, "{}", ph.transition_s);
        assert!(ph.peak_speed_vertical_mps <= 2.0);
        // Straight up is cheaper than crossing: drone 0 keeps its column.
        assert_eq!(ph.slot_of_drone, vec![1, 0]);
        let s = p.sample(0, p.duration_s - 1.0);
        assert_eq!(s.position, Vec3::new(0.0, 0.0, 20.0));
        assert_eq!(s.velocity, Vec3::zeros());
        assert_eq!(
            p.sample_times(10.0).len(),
            (p.duration_s * 10.0).round() as usize + 1
        );
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(40))]
        /// The shortcut that skips the repair's second assignment is sound: when
        /// `same_optimum` says so, the direct assignment costs exactly the optimum of the
        /// scaled problem.
        #[test]
        fn uniform_expansion_keeps_the_assignment_optimal(
            a in proptest::collection::vec((-20.0f64..20.0, -20.0f64..20.0, 0.0f64..20.0), 2..30),
            shift in (-50.0f64..50.0, -50.0f64..50.0, 0.0f64..30.0),
            ka in 1.0f64..3.0,
            kb in 1.0f64..3.0,
        ) {
            let a: Vec<Vec3> = a.iter().map(|&(x, y, z)| Vec3::new(x, y, z)).collect();
            // b: a rotated and shifted copy in a different order, so the optimum is not trivial.
            let b: Vec<Vec3> = a
                .iter()
                .rev()
                .map(|p| Vec3::new(p.y + shift.0, -p.x + shift.1, p.z * 0.5 + shift.2))
                .collect();
            let (a2, ka3, _) = expanded(&a, ka, None);
            let (b2, kb3, _) = expanded(&b, kb, None);
            let (direct, _) = slots_for(&a, &b, None, Objective::SumSquared).unwrap();
            let (scaled, _) = slots_for(&a2, &b2, None, Objective::SumSquared).unwrap();
            let cost = |s: &[usize]| -> f64 {
                s.iter().enumerate().map(|(d, &t)| (a2[d] - b2[t]).norm_squared()).sum()
            };
            // Without bounds both expansions are uniform, so their per-axis products agree.
            proptest::prop_assert!(same_optimum(&a, &b, &ka3, &kb3));
            let (c1, c2) = (cost(&direct), cost(&scaled));
            proptest::prop_assert!((c1 - c2).abs() <= 1e-9 * c2.max(1.0), "{c1} vs {c2}");
        }
    }

    #[test]
    fn a_rotating_hold_turns_the_formation_rigidly_and_the_next_leg_starts_where_it_ends() {
        use std::f64::consts::PI;
        let ring = |n: usize, r: f64, z: f64| -> Vec<Vec3> {
            (0..n)
                .map(|i| {
                    let a = 2.0 * PI * i as f64 / n as f64;
                    Vec3::new(r * a.cos(), r * a.sin(), z)
                })
                .collect()
        };
        let spin = crate::motion::Motion {
            centre: Vec3::new(0.0, 0.0, 20.0),
            axis: Vec3::z(),
            angle_rad: PI / 3.0,
            translate_m: Vec3::new(0.0, 0.0, 2.0),
            duration_s: 12.0,
        };
        let input = PlanInput {
            start: ring(12, 6.0, 10.0),
            phases: vec![
                PhaseInput {
                    name: "ring".into(),
                    targets: ring(12, 8.0, 20.0),
                    transition_s: None,
                    hold_s: 15.0,
                    arrive_at_s: None,
                    motion: Some(spin),
                    groups: None,
                },
                PhaseInput {
                    name: "line".into(),
                    targets: (0..12)
                        .map(|i| Vec3::new(3.0 * i as f64 - 16.5, 5.0, 15.0))
                        .collect(),
                    transition_s: None,
                    hold_s: 1.0,
                    arrive_at_s: None,
                    motion: None,
                    groups: None,
                },
            ],
            envelope: Envelope::new(Separation::sphere(1.5), limits()),
            check_transitions: true,
            objective: Objective::SumSquared,
        };
        let p = plan(&input).unwrap();
        let ph = &p.phases[0];
        let (t0, t1) = (
            ph.start_s + ph.transition_s,
            ph.start_s + ph.transition_s + 12.0,
        );
        for d in 0..12 {
            let (a, b) = (p.sample(d, t0).position, p.sample(d, t1).position);
            // A sixth of a turn about the centre, 2 m up; then 3 s still; the next leg starts
            // there at rest.
            assert!((b - spin.end(a)).norm() < 1e-9);
            assert!((p.sample(d, t1 + 3.0).position - b).norm() < 1e-12);
            assert!(p.sample(d, t1).velocity.norm() < 1e-12);
            let mid = p.sample(d, 0.5 * (t0 + t1));
            assert!(((mid.position - spin.centre).xy().norm() - 8.0).abs() < 1e-9);
            assert!(mid.velocity.norm() > 0.5);
        }
        let c = crate::certify(&p, &input.envelope);
        assert!(c.certified, "{:?}", c.violations);
        // Too fast for the limits: refused with the shortest duration.
        let mut fast = input.clone();
        fast.phases[0].motion = Some(crate::motion::Motion {
            angle_rad: 20.0 * PI,
            ..spin
        });
        let e = plan(&fast).unwrap_err().to_string();
        assert!(e.contains("`ring`") && e.contains("needs at least"), "{e}");
        // Headings that face the centre turn with the ring; a fixed one does not.
        let mut p2 = p.clone();
        p2.phases[0].heading = Some(crate::yaw::Heading::Centre {
            centre: [0.0, 0.0, 20.0],
        });
        let y = crate::yaw::plan_yaw(&p2, &crate::yaw::headings_of(&p2), None, 1.0).unwrap();
        for d in 0..12 {
            let (ya, _, _) = crate::yaw::sample(&y.tracks[d], t0 + 0.01);
            let (yb, _, _) = crate::yaw::sample(&y.tracks[d], t1);
            assert!((yb - ya - PI / 3.0).abs() < 1e-6, "{ya} → {yb}");
            let at = p2.sample(d, 0.5 * (t0 + t1)).position;
            let (ym, _, _) = crate::yaw::sample(&y.tracks[d], 0.5 * (t0 + t1));
            let towards = (-at.y).atan2(-at.x);
            assert!(crate::yaw::wrap_difference(ym, towards).abs() < 1e-6);
        }
        let slow = crate::yaw::plan_yaw(&p2, &crate::yaw::headings_of(&p2), None, 0.1);
        assert!(
            matches!(slow, Err(crate::yaw::YawError::FollowTooFast { .. })),
            "{slow:?}"
        );
    }

    #[test]
    fn anisotropic_expansion_is_not_taken_for_granted() {
        let a = vec![Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 1.0)];
        let b = vec![Vec3::new(0.0, 1.0, 0.0), Vec3::new(1.0, 1.0, 2.0)];
        let uniform = Vec3::new(2.0, 2.0, 2.0);
        let clipped = Vec3::new(2.0, 2.0, 1.0);
        assert!(same_optimum(&a, &b, &uniform, &uniform));
        assert!(!same_optimum(&a, &b, &uniform, &clipped));
        // An axis flat in one set does not count.
        let flat = vec![Vec3::new(0.0, 1.0, 0.0), Vec3::new(1.0, 1.0, 0.0)];
        assert!(same_optimum(&a, &flat, &uniform, &clipped));
    }

    /// Every leg the planner proves is settled by the theorem — the direct legs, the middle
    /// legs of repairs whose assignment was carried through a uniform expansion, and those
    /// whose bounds made the expansion uneven (a second assignment) — with the sweep's answer.
    #[test]
    fn the_planners_proofs_check_and_agree_with_the_sweep() {
        let grid = |n: usize, s: f64, z: f64, yaw: f64| -> Vec<Vec3> {
            (0..n)
                .map(|i| {
                    let (x, y) = ((i % 10) as f64 * s - 7.0, (i / 10) as f64 * s - 7.0);
                    // Tilted by `yaw / 4` about x, so that it has extent on z when yaw ≠ 0.
                    let (c, sn) = ((yaw / 4.0).cos(), (yaw / 4.0).sin());
                    let (y, dz) = (y * c, y * sn);
                    Vec3::new(
                        x * yaw.cos() - y * yaw.sin(),
                        x * yaw.sin() + y * yaw.cos(),
                        z + dz,
                    )
                })
                .collect()
        };
        let sphere: Vec<Vec3> = (0..100)
            .map(|i| {
                let z = 1.0 - 2.0 * (i as f64 + 0.5) / 100.0;
                let (r, th) = ((1.0 - z * z).sqrt(), 2.399_963 * i as f64);
                Vec3::new(5.2 * r * th.cos(), 5.2 * r * th.sin(), 30.0 + 5.2 * z)
            })
            .collect();
        let phase = |name: &str, targets: Vec<Vec3>| PhaseInput {
            name: name.into(),
            targets,
            transition_s: None,
            hold_s: 2.0,
            arrive_at_s: None,
            motion: None,
            groups: None,
        };
        let sep = Separation::sphere(1.5);
        for bounds in [
            None,
            // Little room on z: the sphere's expansion is capped there, so uneven.
            Some(Aabb {
                min: Vec3::new(-200.0, -200.0, 24.0),
                max: Vec3::new(200.0, 200.0, 38.0),
            }),
        ] {
            let input = PlanInput {
                start: grid(100, 1.55, 10.0, 0.0),
                phases: vec![
                    phase("sphere", sphere.clone()),
                    phase("grid", grid(100, 1.55, 20.0, 2.0)),
                ],
                envelope: Envelope {
                    geofence: bounds,
                    ..Envelope::new(sep, limits())
                },
                check_transitions: true,
                objective: Objective::SumSquared,
            };
            let p = plan(&input).unwrap();
            let repairs: Vec<_> = p.phases.iter().map(|ph| ph.repair).collect();
            assert!(repairs.iter().all(Option::is_some), "{repairs:?}");
            assert_eq!(p.proofs.len(), 2, "one proven leg per transition");
            let l = Envelope {
                separation: sep,
                max_speed_horizontal_mps: 10.0,
                max_speed_vertical_mps: 2.0,
                max_accel_mps2: 4.0,
                geofence: None,
                altitude_ceiling_m: f64::INFINITY,
                ground_z_m: None,
                altitude_floor_m: None,
                no_fly: None,
                max_yaw_rate_rad_s: None,
                vehicles: None,
            };
            let fast = certify(&p, &l);
            let swept = crate::certify::certify_with(&p, &l, false);
            let mut bare = p.clone();
            bare.proofs.clear();
            let without = certify(&bare, &l);
            assert_eq!(
                fast.legs_by_theorem - without.legs_by_theorem,
                p.proofs.len(),
                "every proof checks ({bounds:?})"
            );
            assert!(fast.certified && swept.certified);
            assert!((fast.min_clearance - swept.min_clearance).abs() < 1e-9);
        }
    }

    #[test]
    fn mismatched_counts_are_errors() {
        let e = plan(&PlanInput {
            start: vec![Vec3::zeros()],
            phases: vec![PhaseInput {
                name: "x".into(),
                targets: vec![],
                transition_s: Some(1.0),
                hold_s: 0.0,
                arrive_at_s: None,
                motion: None,
                groups: None,
            }],
            envelope: Envelope::new(Separation::sphere(1.0), limits()),
            check_transitions: false,
            objective: Objective::SumSquared,
        })
        .unwrap_err();
        assert!(matches!(e, PlanError::CountMismatch { .. }));
    }
}
