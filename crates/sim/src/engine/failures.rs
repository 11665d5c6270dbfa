//! Failures due at a step, and the planner's gap-fill: the rest of the show replanned within
//! the envelope and certified against it, its outcome typed.

use super::*;

impl Sim {
    pub(super) fn apply_failures(&mut self, t: f64) {
        let dt = self.cfg.dt_s;
        let due: Vec<_> = self
            .cfg
            .faults
            .failures
            .iter()
            .filter(|f| f.at_s >= t - 1e-9 && f.at_s < t + dt - 1e-9)
            .copied()
            .collect();
        for f in due {
            if self.status[f.drone] != Status::Flying {
                continue;
            }
            self.status[f.drone] = Status::Failed {
                mode: f.mode,
                at_s: t,
                from: self.bodies[f.drone].position,
            };
            self.airborne[f.drone] = false;
            let outcome = self.gap_fill(f.drone, t);
            self.failures.push(FailureEvent {
                drone: f.drone,
                at_s: t,
                mode: match f.mode {
                    FailureMode::Fall => "fall".into(),
                    FailureMode::Land => "land".into(),
                },
                gapfill: outcome,
            });
        }
    }

    /// Replans the rest of the show without `drone` within the envelope; returns what happened.
    pub(super) fn gap_fill(&mut self, drone: usize, t: f64) -> GapFillOutcome {
        let mut f = self
            .flight
            .write()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        if !self.cfg.gapfill {
            f.index[drone] = None;
            f.relayout();
            return GapFillOutcome::Off;
        }
        let Some(lost) = f.index[drone] else {
            return GapFillOutcome::NotInPlan;
        };
        // The envelope of the plan as it flies now: a mixed fleet's table follows the drones
        // still in it (plan index k is simulated drone ids[k]).
        let mut ids = vec![0; f.plan.segments.len()];
        for (d, i) in f.index.iter().enumerate() {
            if let Some(i) = *i {
                ids[i] = d;
            }
        }
        let envelope = self.cfg.envelope.for_drones(&ids);
        let input = ReplanInput::new(lost, t, envelope.clone());
        match replan(&f.plan, &input) {
            Ok(r) => {
                let cert = match &r.certificate {
                    Some(c) => c.clone(),
                    None => aeroswarm_plan::certify(&r.plan, &envelope.for_drones(&r.original_ids)),
                };
                // New plan index of each old plan drone.
                let mut new_of_old = vec![None; f.plan.segments.len()];
                for (new, &old) in r.original_ids.iter().enumerate() {
                    new_of_old[old] = Some(new);
                }
                f.index = f
                    .index
                    .iter()
                    .map(|i| i.and_then(|i| new_of_old[i]))
                    .collect();
                f.plan = Arc::new(r.plan);
                f.relayout();
                GapFillOutcome::Replanned {
                    from_s: r.from_s,
                    certified: cert.certified,
                    violations: cert.violation_count,
                }
            }
            Err(e) => {
                f.index[drone] = None;
                f.relayout();
                GapFillOutcome::Failed {
                    reason: e.to_string(),
                }
            }
        }
    }
}
