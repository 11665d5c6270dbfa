//! Reading a plan or simulation folder (through `aeroswarm-mission`'s types): the polynomial
//! plan (`trajectories.json`), the formations and their colours (`plan.json`), the
//! certificate's closest approach (`certificate.json`) and, when the folder holds a flight,
//! where `states.csv` and `metrics.csv` are. Pictures show a folder as it is, so nothing here
//! is certified again; what flies or exports goes through `PlanFolder::verify`.

use std::path::{Path, PathBuf};

use aeroswarm_mission::PlanFolder;
use aeroswarm_plan::{Envelope, Plan};
use aeroswarm_types::Vec3;

use crate::VizError;

/// One formation of the show, as `plan.json` lists it.
#[derive(Debug, Clone, PartialEq)]
pub struct PhaseInfo {
    /// Display name.
    pub name: String,
    /// Transition start (s).
    pub start_s: f64,
    /// Transition duration (s).
    pub transition_s: f64,
    /// Hold after arriving (s).
    pub hold_s: f64,
    /// Each drone's colour in this formation; `None` when the show gives none.
    pub colors: Option<Vec<[u8; 3]>>,
}

/// The closest approach the certificate found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Closest {
    /// Centre distance (m) of the pair with the smallest clearance.
    pub distance_m: f64,
    /// Its clearance (≥ 1 keeps the separation).
    pub clearance: f64,
    /// When (s).
    pub time_s: f64,
    /// Which drones.
    pub pair: (usize, usize),
}

/// A plan or simulation output folder, read.
#[derive(Debug, Clone)]
pub struct ShowFolder {
    /// The folder.
    pub dir: PathBuf,
    /// The show's name.
    pub name: String,
    /// The plan, evaluable at any time.
    pub plan: Plan,
    /// The limits it was certified against.
    pub limits: Envelope,
    /// Formations in order.
    pub phases: Vec<PhaseInfo>,
    /// The certificate's closest approach, when the folder has a certificate.
    pub closest: Option<Closest>,
    /// `states.csv`, when the folder holds a flight.
    pub states: Option<PathBuf>,
    /// `metrics.csv`, when the folder holds a flight.
    pub metrics: Option<PathBuf>,
    /// How long the flight lasted (`report.json`), when the folder holds one.
    pub flight_s: Option<f64>,
    /// Every drone's light track (`lights.json`), when the folder has one.
    pub lights: Option<aeroswarm_mission::lights::Lights>,
}

pub use aeroswarm_mission::folder::parse_hex;

impl ShowFolder {
    /// Reads `dir`. It needs `trajectories.json` and `plan.json`; `certificate.json`,
    /// `states.csv` and `metrics.csv` are used when present.
    pub fn open(dir: &Path) -> Result<ShowFolder, VizError> {
        if !dir.is_dir() {
            return Err(VizError::NotAFolder(dir.to_path_buf()));
        }
        let folder = PlanFolder::new(dir);
        for (file, hint) in [
            (
                "trajectories.json",
                "write one with `aeroswarm plan SHOW --out DIR` or `aeroswarm sim`",
            ),
            ("plan.json", "the formations and colours come from it"),
        ] {
            if !folder.path(file).is_file() {
                return Err(VizError::Missing {
                    dir: dir.to_path_buf(),
                    file,
                    hint,
                });
            }
        }
        let (plan, limits) = folder.read_trajectories().map_err(VizError::from)?;
        let summary = folder.read_summary().map_err(VizError::from)?;
        let plan_path = folder.path("plan.json");
        let drones = plan.segments.len();
        let mut phases = Vec::with_capacity(summary.phases.len());
        for (k, p) in summary.phases.into_iter().enumerate() {
            let list = p.details.and_then(|d| d.colors);
            let colors = match list {
                None => None,
                Some(list) => {
                    if list.len() != drones {
                        return Err(VizError::Invalid {
                            path: plan_path.clone(),
                            message: format!(
                                "phases[{k}].colors has {} colours for {drones} drones",
                                list.len()
                            ),
                        });
                    }
                    let mut out = Vec::with_capacity(drones);
                    for (j, c) in list.iter().enumerate() {
                        out.push(parse_hex(c).ok_or_else(|| VizError::Invalid {
                            path: plan_path.clone(),
                            message: format!("phases[{k}].colors[{j}]: `{c}` is not #rrggbb"),
                        })?);
                    }
                    Some(out)
                }
            };
            phases.push(PhaseInfo {
                name: p.name,
                start_s: p.start_s,
                transition_s: p.transition_s,
                hold_s: p.hold_s,
                colors,
            });
        }
        let closest = folder
            .read_certificate()
            .map_err(VizError::from)?
            .map(|c| Closest {
                distance_m: c.certificate.min_separation_m,
                clearance: c.certificate.min_clearance,
                time_s: c.certificate.closest_time_s,
                pair: (c.certificate.closest_pair[0], c.certificate.closest_pair[1]),
            })
            .filter(|c| c.distance_m.is_finite());
        if let Some(c) = &closest
            && (c.pair.0 >= drones || c.pair.1 >= drones || !c.time_s.is_finite())
        {
            return Err(VizError::Invalid {
                path: folder.path("certificate.json"),
                message: format!(
                    "`closest_pair` {:?} at t = {} s is not a pair of this {drones}-drone plan",
                    c.pair, c.time_s
                ),
            });
        }
        let flight_s = folder
            .read_report()
            .map_err(VizError::from)?
            .map(|r| r.duration_s);
        let existing = |f: &str| Some(dir.join(f)).filter(|p| p.is_file());
        let lights = folder.read_lights(drones).map_err(VizError::from)?;
        Ok(ShowFolder {
            lights,
            dir: dir.to_path_buf(),
            name: summary.show,
            plan,
            limits,
            phases,
            closest,
            states: existing("states.csv"),
            metrics: existing("metrics.csv"),
            flight_s,
        })
    }

    /// Number of drones.
    pub fn drones(&self) -> usize {
        self.plan.segments.len()
    }

    /// The end of what `source` shows (s): the flight may run past the plan's end.
    pub fn end_s(&self, source: crate::Source) -> f64 {
        match (source, self.flight_s) {
            (crate::Source::Flown, Some(f)) => f.max(self.plan.duration_s),
            _ => self.plan.duration_s,
        }
    }

    /// Index of the formation being flown to or held at time `t` (the last one started).
    pub fn phase_at(&self, t: f64) -> Option<usize> {
        let k = self.phases.partition_point(|p| p.start_s <= t + 1e-9);
        k.checked_sub(1)
    }

    /// The planned position of every drone at `t`.
    pub fn planned(&self, t: f64) -> Vec<Vec3> {
        (0..self.drones())
            .map(|d| self.plan.sample(d, t).position)
            .collect()
    }

    /// Where every drone is headed at `t`: its plan at the end of the transition under way.
    pub fn targets(&self, t: f64) -> Vec<Vec3> {
        let end = match self.phase_at(t) {
            Some(k) => self.phases[k].start_s + self.phases[k].transition_s,
            None => 0.0,
        };
        self.planned(end.max(t))
    }

    /// A box holding the whole plan, padded by 1 m: the box of every segment's ends, since a
    /// rest-to-rest blend stays on the line between them (a turning segment's own bounds).
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let mut lo = Vec3::repeat(f64::INFINITY);
        let mut hi = Vec3::repeat(f64::NEG_INFINITY);
        for segs in &self.plan.segments {
            for q in segs {
                let ends = if q.turn.is_some() {
                    let b = q.bounds();
                    [b.min, b.max]
                } else {
                    [q.p0, q.p1]
                };
                for p in ends {
                    lo = lo.inf(&p);
                    hi = hi.sup(&p);
                }
            }
        }
        if !lo.x.is_finite() {
            return (Vec3::zeros(), Vec3::repeat(1.0));
        }
        let pad = Vec3::repeat(1.0);
        (lo - pad, hi + pad)
    }
}
