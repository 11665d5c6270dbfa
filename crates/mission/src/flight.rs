//! A certified plan flown in the simulator, the flight written into its plan folder:
//! `states.csv` (`drone,t,x,y,z,vx,vy,vz,roll,pitch,yaw`), `metrics.csv` (the columns of
//! [`aeroswarm_sim::metrics::COLUMNS`]) and `report.json` ([`aeroswarm_sim::Report`]).

use crate::MissionError;
use crate::folder::PlanFolder;
use aeroswarm_plan::Plan;
use aeroswarm_show::io::write_atomic;
use aeroswarm_sim::{MetricRow, Report, Sim, SimConfig};
use aeroswarm_types::Vec3;
use std::io::Write;

/// Bytes a `states.csv` row takes at most, near enough.
pub const STATE_ROW_BYTES: u64 = 110;

/// Flies `plan` with `cfg` and writes the flight into `folder`, each file through a temporary
/// file renamed into place (`states.csv` streams as the simulator runs).
pub fn fly_in_sim(folder: &PlanFolder, plan: Plan, cfg: SimConfig) -> Result<Report, MissionError> {
    let mut sim = Sim::new(plan, cfg).map_err(|e| MissionError::Invalid(e.to_string()))?;
    let mut rows: Vec<MetricRow> = Vec::new();
    let states = folder.path("states.csv");
    let mut report: Option<Report> = None;
    write_atomic(&states, |w| {
        let mut w = std::io::BufWriter::new(w);
        writeln!(w, "drone,t,x,y,z,vx,vy,vz,roll,pitch,yaw")?;
        let mut err: Option<std::io::Error> = None;
        let r = sim.run(
            &mut |s| {
                if let Err(e) = w.write_all(&state_rows(s)) {
                    err.get_or_insert(e);
                }
            },
            &mut |row| rows.push(*row),
        );
        report = Some(r);
        match err {
            Some(e) => Err(e),
            None => w.flush(),
        }
    })
    .map_err(|e| MissionError::write(&states, e))?;
    // `write_atomic` runs the closure (which sets the report) before it can succeed.
    let report =
        report.ok_or_else(|| MissionError::Invalid("the simulation did not run".into()))?;
    let metrics = folder.path("metrics.csv");
    write_atomic(&metrics, |w| {
        writeln!(w, "{}", aeroswarm_sim::metrics::COLUMNS.join(","))?;
        for r in &rows {
            writeln!(w, "{}", r.csv())?;
        }
        Ok(())
    })
    .map_err(|e| MissionError::write(&metrics, e))?;
    let rp = folder.path("report.json");
    write_atomic(&rp, |w| {
        serde_json::to_writer_pretty(&mut *w, &report)?;
        writeln!(w)
    })
    .map_err(|e| MissionError::write(&rp, e))?;
    Ok(report)
}

/// One snapshot's rows of `states.csv`.
fn state_rows(s: &aeroswarm_sim::Snapshot<'_>) -> Vec<u8> {
    use aeroswarm_types::fixed;
    let mut row: Vec<u8> = Vec::with_capacity(s.bodies.len() * 96);
    for (d, b) in s.bodies.iter().enumerate() {
        let (p, v, a) = (b.position, b.velocity, b.attitude);
        fixed::push_u64(&mut row, d as u64);
        row.push(b',');
        fixed::push(&mut row, s.t_s, 3);
        for x in [p.x, p.y, p.z, v.x, v.y, v.z] {
            row.push(b',');
            fixed::push(&mut row, x, 4);
        }
        for x in [a.x, a.y, a.z] {
            row.push(b',');
            fixed::push(&mut row, x, 5);
        }
        row.push(b'\n');
    }
    row
}

/// How the drones of a replan relate to those of the plan before it, for what goes with a
/// slot (its light track): drone `k` of the replan is drone `ids[k]` of the plan before, and
/// from `at_s` on flies the trajectories `follows` names
/// (`aeroswarm_plan::gapfill::Replanned::follows`), empty when the rest was planned again.
#[derive(Debug, Clone, PartialEq)]
pub struct Relabel {
    /// When the replan takes over (s).
    pub at_s: f64,
    /// Per drone of the replan, its index in the plan before.
    pub ids: Vec<usize>,
    /// Whose trajectory of the plan before each drone flies, from each time on.
    pub follows: Vec<(f64, Vec<usize>)>,
}

impl Relabel {
    /// The drones of the plan before, unchanged from `at_s` on (each flies its own).
    pub fn kept(at_s: f64, ids: Vec<usize>) -> Relabel {
        Relabel {
            at_s,
            follows: vec![(at_s, ids.clone())],
            ids,
        }
    }

    /// Which drone of the first plan each drone is after `steps`, the first over `n` drones.
    pub fn composed(steps: &[Relabel], n: usize) -> Vec<usize> {
        steps.iter().fold((0..n).collect(), |ids: Vec<usize>, r| {
            r.ids.iter().map(|&i| ids[i]).collect()
        })
    }
}

/// What the others do after a loss mid-flight ([`FlightPlanner::lost`]).
#[derive(Debug, Clone)]
pub enum Loss {
    /// A certified gap-fill, and how its drones relate to those of the plan being flown.
    GapFill(Plan, Relabel),
    /// The plan being flown, without the lost drone, certifies with it standing where it is.
    Continue,
    /// Neither certifies.
    Unsafe,
}

/// The planning a flight on real vehicles needs on the way, every plan certified before it is
/// handed out: a gap-fill after a loss, a plan without the vehicles excluded before takeoff
/// (who stay parked on their pads, and are certified against as parked for the rest of the
/// flight), and a return to the ground grid after an abort.
#[derive(Debug, Clone)]
pub struct FlightPlanner {
    envelope: aeroswarm_plan::Envelope,
    /// Where excluded drones stand, for the whole flight.
    parked: Vec<Vec3>,
    /// In a mixed fleet, the type of each parked point (its drone's).
    parked_types: Vec<u16>,
    /// In a mixed fleet, each drone of the plan being flown as a drone of the envelope's
    /// table (the plans handed out lose drones; the table keeps them all).
    ids: Vec<usize>,
}

impl FlightPlanner {
    /// Plans within `envelope` (the plan folder's).
    pub fn new(envelope: aeroswarm_plan::Envelope) -> FlightPlanner {
        let ids = envelope
            .vehicles
            .as_ref()
            .map_or_else(Vec::new, |v| (0..v.of_drone.len()).collect());
        FlightPlanner {
            envelope,
            parked: Vec::new(),
            parked_types: Vec::new(),
            ids,
        }
    }

    /// The envelope of a plan of the drones `ids` (of the envelope's table), without the
    /// parked points.
    fn table_envelope(&self, ids: &[usize]) -> aeroswarm_plan::Envelope {
        self.envelope.for_drones(ids)
    }

    /// The type of drone `d` of the plan being flown, in a mixed fleet.
    fn type_of(&self, d: usize) -> Option<u16> {
        let v = self.envelope.vehicles.as_ref()?;
        self.ids.get(d).map(|&i| v.of_drone[i])
    }

    /// `ids` (the plan being flown's) after the plan's drone `lost` is gone.
    fn ids_without(&self, lost: usize) -> Vec<usize> {
        let mut ids = self.ids.clone();
        if lost < ids.len() {
            ids.remove(lost);
        }
        ids
    }

    /// `ids` after a gap-fill whose drone `k` was drone `original_ids[k]` of the plan flown.
    fn ids_after(&self, original_ids: &[usize]) -> Vec<usize> {
        if self.ids.is_empty() {
            return Vec::new();
        }
        original_ids.iter().map(|&k| self.ids[k]).collect()
    }

    /// `plan` with the parked drones added as trajectories that stand still, certified. The
    /// pairwise proofs are left out: they speak of the plan's own drones only, so every pair
    /// with a parked drone is checked exactly.
    pub fn certified(&self, plan: &Plan) -> bool {
        self.certified_as(plan, &self.ids)
    }

    /// [`FlightPlanner::certified`] for a plan of the drones `ids` of a mixed fleet's table
    /// (the parked points keep their drones' types).
    fn certified_as(&self, plan: &Plan, ids: &[usize]) -> bool {
        let mut envelope = self.table_envelope(ids);
        if let Some(v) = envelope.vehicles.as_mut() {
            v.of_drone.extend(&self.parked_types);
        }
        if self.parked.is_empty() {
            return aeroswarm_plan::certify(plan, &envelope).certified;
        }
        let mut with = plan.clone();
        with.proofs.clear();
        let duration_s = plan.duration_s.max(1e-3);
        for &p in &self.parked {
            with.segments.push(vec![aeroswarm_plan::Quintic {
                t0: 0.0,
                duration_s,
                p0: p,
                p1: p,
                turn: None,
            }]);
        }
        aeroswarm_plan::certify(&with, &envelope).certified
    }

    /// What stands in the way once a drone is taken out at `at`: the point itself (it holds
    /// there) and, when it `descends` and the show has a ground, the column under it, sampled
    /// every tenth of the separation.
    fn standing(&self, at: Vec3, descends: bool) -> Vec<Vec3> {
        let mut points = vec![at];
        if let Some(g) = self.envelope.ground_z_m.filter(|_| descends) {
            let sep = self.envelope.separation;
            let step = sep.horizontal_m.min(sep.vertical_m) / 10.0;
            let mut z = at.z - step;
            while z > g {
                points.push(Vec3::new(at.x, at.y, z));
                z -= step;
            }
            points.push(Vec3::new(at.x, at.y, g));
        }
        points
    }

    /// What the others do after drone `lost` of `current` is taken out at `at_s` at `at`: a
    /// gap-fill certified with it standing there (and, when it `descends`, its column kept
    /// clear), else carrying on when `current` without it is certified so, else nothing safe.
    /// From then on it is certified against in every later plan.
    pub fn lost(
        &mut self,
        current: &Plan,
        lost: usize,
        at_s: f64,
        at: Vec3,
        descends: bool,
    ) -> Loss {
        if lost >= current.segments.len() {
            return Loss::Unsafe;
        }
        let before = self.parked.clone();
        let standing = self.standing(at, descends);
        if let Some(t) = self.type_of(lost) {
            self.parked_types
                .extend(std::iter::repeat_n(t, standing.len()));
        }
        self.parked.extend(standing);
        let input = aeroswarm_plan::gapfill::ReplanInput {
            parked: self.parked.clone(),
            ..aeroswarm_plan::gapfill::ReplanInput::new(lost, at_s, self.table_envelope(&self.ids))
        };
        if let Ok(r) = aeroswarm_plan::gapfill::replan(current, &input)
            && self.certified_as(&r.plan, &self.ids_after(&r.original_ids))
        {
            self.ids = self.ids_after(&r.original_ids);
            return Loss::GapFill(
                r.plan,
                Relabel {
                    at_s,
                    ids: r.original_ids,
                    follows: r.follows,
                },
            );
        }
        let mut rest = current.clone();
        rest.segments.remove(lost);
        rest.proofs.clear();
        let ids = self.ids_without(lost);
        let ok = self.certified_as(&rest, &ids);
        // Either way the drone is out of the plans from now on.
        self.ids = ids;
        if ok {
            return Loss::Continue;
        }
        // It still stands there: a return to the ground is certified against it too.
        let _ = before;
        Loss::Unsafe
    }

    /// `plan` without the `excluded` drones, who stay parked where it starts them, and which
    /// drone of `plan` each trajectory is: the others' gap-fill from the end of the takeoff
    /// (or the start when there is none) when it certifies with them parked, else the others'
    /// own trajectories when those do (a gap-fill may land a drone on a parked one's pad).
    /// `None` when neither certifies.
    pub fn excluded(&mut self, plan: &Plan, excluded: &[usize]) -> Option<(Plan, Vec<Relabel>)> {
        let n = plan.segments.len();
        if excluded.iter().any(|&d| d >= n) {
            return None;
        }
        // Before takeoff nothing else stands anywhere: the parked are exactly these (a second
        // call, with more excluded, replaces the first).
        let before = std::mem::take(&mut self.parked);
        let before_types = std::mem::take(&mut self.parked_types);
        let filled = self.gap_filled(plan, excluded);
        self.parked = excluded
            .iter()
            .map(|&d| plan.sample(d, 0.0).position)
            .collect();
        if let Some(v) = &self.envelope.vehicles {
            self.parked_types = excluded
                .iter()
                .map(|&d| v.of_drone.get(d).copied().unwrap_or(0))
                .collect();
        }
        let kept: Vec<usize> = (0..n).filter(|d| !excluded.contains(d)).collect();
        // `plan` is the whole fleet's: its drones are the table's.
        let typed = self.envelope.vehicles.is_some();
        let table = |ids: &[usize]| if typed { ids.to_vec() } else { Vec::new() };
        let subset = Plan {
            segments: kept.iter().map(|&d| plan.segments[d].clone()).collect(),
            phases: plan.phases.clone(),
            duration_s: plan.duration_s,
            proofs: Vec::new(),
            yaw: aeroswarm_plan::yaw::kept(&plan.yaw, &kept),
        };
        let found = filled
            .filter(|(p, steps)| self.certified_as(p, &table(&Relabel::composed(steps, n))))
            .or_else(|| {
                self.certified_as(&subset, &table(&kept))
                    .then(|| (subset, vec![Relabel::kept(0.0, kept)]))
            });
        match &found {
            Some((_, steps)) => self.ids = table(&Relabel::composed(steps, n)),
            None => {
                self.parked = before;
                self.parked_types = before_types;
            }
        }
        found
    }

    /// The others' gap-fill after the takeoff, one excluded drone at a time, each replan
    /// keeping clear of the drones parked so far.
    fn gap_filled(&self, plan: &Plan, excluded: &[usize]) -> Option<(Plan, Vec<Relabel>)> {
        let mut parked = Vec::new();
        let at = plan
            .phases
            .iter()
            .find(|p| p.name == "takeoff")
            .map_or(0.0, |p| p.start_s + p.transition_s);
        let mut current = plan.clone();
        let mut ids: Vec<usize> = (0..plan.segments.len()).collect();
        let mut steps = Vec::new();
        for &d in excluded {
            let k = ids.iter().position(|&i| i == d)?;
            parked.push(plan.sample(d, 0.0).position);
            let input = aeroswarm_plan::gapfill::ReplanInput {
                parked: parked.clone(),
                ..aeroswarm_plan::gapfill::ReplanInput::new(k, at, self.envelope.for_drones(&ids))
            };
            let r = aeroswarm_plan::gapfill::replan(&current, &input).ok()?;
            ids = r.original_ids.iter().map(|&i| ids[i]).collect();
            current = r.plan;
            steps.push(Relabel {
                at_s: at,
                ids: r.original_ids,
                follows: r.follows,
            });
        }
        Some((current, steps))
    }

    /// Whether a drone holding at `at` may land straight down with the others standing at
    /// `others`: no one within the separation of its column.
    pub fn landing_clear(&self, at: Vec3, others: &[Vec3]) -> bool {
        let column = self.standing(at, true);
        // In a mixed fleet, the widest separation any pair keeps (whoever stands there).
        let sep = self
            .envelope
            .vehicles
            .as_ref()
            .map_or(self.envelope.separation, |v| {
                v.types.iter().fold(self.envelope.separation, |s, t| {
                    aeroswarm_types::Separation {
                        horizontal_m: s.horizontal_m.max(t.separation.horizontal_m),
                        vertical_m: s.vertical_m.max(t.separation.vertical_m),
                    }
                })
            });
        others
            .iter()
            .all(|o| column.iter().all(|c| sep.kept(&(o - c))))
    }

    /// From `at_s` of `current` back to the ground grid and down; `None` unless it certifies.
    pub fn return_to_ground(&self, current: &Plan, at_s: f64) -> Option<Plan> {
        let r = aeroswarm_plan::gapfill::return_to_ground(
            current,
            at_s,
            &self.table_envelope(&self.ids),
            &self.parked,
        )
        .ok()?;
        self.certified(&r.plan).then_some(r.plan)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planning::plan_show;

    fn grid_show(n: usize) -> aeroswarm_show::Loaded {
        let text = format!(
            r#"version = 1
drones = {n}
[start]
kind = "grid"
spacing = 3.0
[limits]
min_separation = 2.0
max_speed_horizontal = 6.0
max_speed_vertical = 2.5
max_acceleration = 3.0
altitude_floor = 4.0
altitude_ceiling = 40.0
geofence = {{ min = [-60.0, -60.0, 0.0], max = [60.0, 60.0, 40.0] }}
[[formations]]
name = "ring"
pattern = {{ kind = "circle", radius = 10.0 }}
placement = {{ centre = [0.0, 0.0, 16.0], pitch_deg = 90.0 }}
transition = "auto"
hold = 2.0
[[formations]]
name = "line"
pattern = {{ kind = "line", length = 30.0 }}
placement = {{ centre = [0.0, 0.0, 10.0] }}
transition = "auto"
hold = 2.0
"#
        );
        let path = std::path::Path::new("t.toml");
        aeroswarm_show::load_str(&text, path, &aeroswarm_show::FileAssets::new("."))
            .expect("show loads")
    }

    #[test]
    fn excluded_drones_stay_parked_and_everything_after_is_certified_against_them() {
        let show = grid_show(12);
        let planned = plan_show(
            &show,
            std::path::Path::new("t.toml"),
            10.0,
            &mut |_, _, _| {},
        )
        .expect("plans");
        let plan = planned.plan;
        let mut fp = FlightPlanner::new(planned.envelope.clone());
        let (without, steps) = fp
            .excluded(&plan, &[3, 7])
            .expect("a certified plan without 3 and 7");
        let ids = Relabel::composed(&steps, plan.segments.len());
        assert_eq!(ids.len(), 10);
        assert!(!ids.contains(&3) && !ids.contains(&7));
        // Nobody flies through the parked drones' pads: certified with them standing there.
        assert!(fp.certified(&without));
        let pad3 = plan.sample(3, 0.0).position;
        for k in 0..without.segments.len() {
            for i in 0..=200 {
                let t = without.duration_s * i as f64 / 200.0;
                let p = without.sample(k, t).position;
                assert!(
                    planned.envelope.separation.clearance(&(p - pad3)) >= 1.0 - 1e-9,
                    "trajectory {k} at t = {t} comes near drone 3's pad"
                );
            }
        }
        // A later loss, in the last hold: whatever the others do is certified with the parked
        // drones still there and the lost one standing where it was taken out.
        let hold = without
            .phases
            .iter()
            .rev()
            .find(|p| p.hold_s > 0.0 && p.name != "landing")
            .unwrap();
        let at = hold.start_s + hold.transition_s + 0.1;
        let stood = without.sample(0, at).position;
        let near = |p: &Plan| {
            (0..p.segments.len()).all(|k| {
                (0..=400).all(|i| {
                    let t = at + (p.duration_s - at) * i as f64 / 400.0;
                    let q = p.sample(k, t).position;
                    planned.envelope.separation.clearance(&(q - stood)) >= 1.0 - 1e-9
                })
            })
        };
        let before_loss = fp.clone();
        let after = match fp.lost(&without, 0, at, stood, false) {
            Loss::GapFill(after, Relabel { ids: ids2, .. }) => {
                assert_eq!(ids2.len(), 9);
                assert!(near(&after), "the gap-fill comes near the lost drone");
                after
            }
            Loss::Continue => {
                let mut rest = without.clone();
                rest.segments.remove(0);
                assert!(near(&rest), "the plan flown on comes near the lost drone");
                rest
            }
            Loss::Unsafe => {
                // Flying on was certified before the loss: what fails is the drone standing
                // there. (It is certified against as standing there from t = 0, the others'
                // past included: pessimistic; no sample from the loss on comes near it.)
                let mut rest = without.clone();
                rest.segments.remove(0);
                assert!(
                    before_loss.certified(&rest),
                    "flying on was certified before"
                );
                rest
            }
        };
        let _ = after;
        // And the abort's way home (before that loss) ends on the ground, certified.
        let home = before_loss
            .return_to_ground(&without, at - 1.0)
            .expect("a certified return");
        for k in 0..home.segments.len() {
            let end = home.sample(k, home.duration_s).position;
            assert!(end.z.abs() < 1e-6, "trajectory {k} ends at {end:?}");
        }
    }
}
