//! What a run measures: the metrics row every 0.1 s (formation error, the pair with the
//! smallest clearance, speed, energy, the mesh), and the report at the end.

use super::*;

impl Sim {
    /// The flying pair with the smallest clearance in the envelope's separation: its centre
    /// distance and drones, and the clearance. For a sphere that is the closest pair (read off
    /// the filter's lists when they hold it); for a downwash ellipsoid it is the closest pair
    /// with heights scaled by `horizontal / vertical`, where the ellipsoid is a sphere.
    pub(super) fn closest_by_clearance(
        &self,
        positions: &[Vec3],
        flying: &[bool],
        ids: &[usize],
        written: Option<Written>,
    ) -> (Option<(f64, usize, usize)>, f64) {
        let sep = self.cfg.envelope.separation;
        // A mixed fleet: each pair in its own separation.
        if let Some(v) = self.vehicles() {
            let pts: Vec<Vec3> = ids.iter().map(|&d| positions[d]).collect();
            return match v.closest_pair(&pts, Some(ids), &sep) {
                Some(c) => (Some((c.distance_m, ids[c.a], ids[c.b])), c.clearance),
                None => (None, f64::INFINITY),
            };
        }
        if sep.is_sphere() {
            let closest = self.closest_flying(positions, flying, written).or_else(|| {
                let pts: Vec<Vec3> = ids.iter().map(|&d| positions[d]).collect();
                aeroswarm_types::spatial::closest_pair(&pts)
                    .map(|c| (c.distance_m, ids[c.a], ids[c.b]))
            });
            let clearance = closest.map_or(f64::INFINITY, |c| c.0 / sep.horizontal_m);
            return (closest, clearance);
        }
        let pts: Vec<Vec3> = ids.iter().map(|&d| positions[d]).collect();
        match sep.closest_pair(&pts) {
            Some(c) => (Some((c.distance_m, ids[c.a], ids[c.b])), c.clearance),
            None => (None, f64::INFINITY),
        }
    }

    /// The closest pair of flying drones read off the safety filter's neighbour lists, when
    /// they hold it: the lists must still be valid at the current positions (no drone has
    /// moved more than half the skin since they were built, so they contain every pair
    /// within their radius) and the closest listed pair must be within that radius. `None`
    /// otherwise (no filter, stale lists, a sparse fleet): the caller searches the grid.
    /// `written` is the last filtered pass's record, when it wrote `positions`.
    pub(super) fn closest_flying(
        &self,
        positions: &[Vec3],
        flying: &[bool],
        written: Option<Written>,
    ) -> Option<(f64, usize, usize)> {
        let v = self.verlet.as_ref()?;
        if !v.holds(positions, self.failures.len(), moved_since(written, v)) {
            return None;
        }
        // The least (squared distance, i, j): the same pair whatever the thread count (a
        // chunk keeps its first least pair, in the order of `i` and of the lists).
        let best = positions
            .par_chunks(PAR_MIN)
            .enumerate()
            .filter_map(|(c, chunk)| {
                let mut best: Option<(f64, usize, usize)> = None;
                for (o, p) in chunk.iter().enumerate() {
                    let i = c * PAR_MIN + o;
                    if !flying[i] {
                        continue;
                    }
                    for &j in v.lists.neighbours(i) {
                        let j = j as usize;
                        if j > i && flying[j] {
                            let d2 = (positions[j] - p).norm_squared();
                            if best.is_none_or(|b| d2.total_cmp(&b.0).is_lt()) {
                                best = Some((d2, i, j));
                            }
                        }
                    }
                }
                best
            })
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)))?;
        (best.0 <= v.radius * v.radius).then(|| (best.0.sqrt(), best.1, best.2))
    }

    pub(super) fn metrics(&mut self) -> MetricRow {
        let t = self.t();
        let flying = self.flying();
        let flight = self
            .flight
            .read()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let ideal = match self.cfg.strategy {
            Strategy::VirtualStructure { .. } if !self.structure.is_empty() => {
                Some(self.structure.as_slice())
            }
            _ => self.lf.as_ref().map(|l| l.ideal.as_slice()),
        };
        let errors: Vec<f64> = (0..self.bodies.len())
            .into_par_iter()
            .map(|d| {
                if !flying[d] {
                    return f64::NAN;
                }
                ideal
                    .and_then(|v| v[d])
                    .or_else(|| reference(&flight, d, t))
                    .map_or(f64::NAN, |r| (r.position - self.bodies[d].position).norm())
            })
            .collect();
        drop(flight);
        let live: Vec<f64> = errors.iter().copied().filter(|e| e.is_finite()).collect();
        let ids: Vec<usize> = (0..self.bodies.len()).filter(|&d| flying[d]).collect();
        // The filtered pass left the positions (and how far they are from the neighbour
        // lists' build positions) when it wrote these states.
        let written = self.written.filter(|w| w.k == self.k);
        let positions: Vec<Vec3> = if written.is_some() {
            std::mem::take(&mut self.positions)
        } else {
            self.bodies.par_iter().map(|b| b.position).collect()
        };
        let (closest, clearance) = self.closest_by_clearance(&positions, &flying, &ids, written);
        let min_d = closest.map_or(f64::INFINITY, |c| c.0);
        if let Some((distance_m, a, b)) = closest
            && clearance < self.closest.clearance
        {
            self.closest = Closest {
                distance_m,
                clearance,
                t_s: t,
                drones: [a, b],
            };
        }
        self.type_metrics(&positions, &ids, &errors, t);
        // Communication: every flying drone broadcasts its state to those in range.
        let up: Vec<bool> = (0..positions.len())
            .map(|d| flying[d] && !self.cfg.faults.link_down(d, t))
            .collect();
        let range = self.cfg.faults.comm.range_m;
        // The neighbour lists only for the strategies that act on what the mesh delivers;
        // the others need only the counts.
        let stats = if self.lf.is_some() || matches!(self.cfg.strategy, Strategy::Behaviour(_)) {
            self.comm = CommGraph::build(&positions, &up, range);
            self.comm.stats(&up)
        } else {
            self.counter.stats(&positions, &up, range)
        };
        self.deliver_leader_state(t, &up);
        if matches!(self.cfg.strategy, Strategy::Behaviour(_)) {
            self.seen = self
                .bodies
                .iter()
                .map(|b| (b.position, b.velocity))
                .collect();
        }
        // Every link carries one state message per comm step; each is lost with probability
        // `loss`, so a sender's losses are binomial in its links.
        let loss = self.cfg.faults.comm.loss;
        let (seed, k) = (self.cfg.seed, self.k);
        let (delivered, lost): (u64, u64) = stats
            .degree
            .par_iter()
            .enumerate()
            .map(|(i, &deg)| {
                let deg = deg as u64;
                if loss <= 0.0 || deg == 0 {
                    return (deg, 0);
                }
                let mut r = noise::at(seed, noise::channel::LINKS + i as u64, k);
                let lost = rand_distr::Binomial::new(deg, loss.min(1.0))
                    .map_or(0, |b| rand_distr::Distribution::sample(&b, &mut r));
                (deg - lost, lost)
            })
            .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
        self.delivered += delivered;
        self.lost += lost;
        // Drones that fly with their link down are islands of their own.
        let islands = (0..positions.len())
            .filter(|&d| flying[d] && !up[d])
            .count();
        self.positions = positions;
        let speeds: f64 = ids.iter().map(|&d| self.bodies[d].velocity.norm()).sum();
        let obstacle_clearance_m = ids
            .iter()
            .flat_map(|&d| {
                let p = self.bodies[d].position;
                self.cfg
                    .faults
                    .obstacles
                    .iter()
                    .map(move |o| o.nearest(p).1)
            })
            .fold(f64::INFINITY, f64::min);
        MetricRow {
            t_s: t,
            formation_error_mean_m: if live.is_empty() {
                0.0
            } else {
                live.iter().sum::<f64>() / live.len() as f64
            },
            formation_error_max_m: live.iter().copied().fold(0.0, f64::max),
            min_distance_m: min_d,
            mean_speed_mps: if ids.is_empty() {
                0.0
            } else {
                speeds / ids.len() as f64
            },
            energy_j: self.energy.iter().sum(),
            comm_links: stats.links,
            comm_delivered: delivered,
            comm_lost: lost,
            comm_bytes: delivered * crate::metrics::STATE_MESSAGE_BYTES,
            comm_components: stats.components + islands,
            safety_active: self.safety_active,
            compute_ms: self.compute_s * 1e3,
            flying: ids.len(),
            obstacle_clearance_m,
        }
    }

    /// A mixed fleet's table, one type per simulated drone (the config's envelope is the
    /// fleet's as it started, which the simulated drones stay: the lost ones remain bodies).
    fn vehicles(&self) -> Option<&aeroswarm_plan::fleet::Vehicles> {
        self.cfg
            .envelope
            .vehicles
            .as_ref()
            .filter(|v| v.of_drone.len() == self.bodies.len())
    }

    /// A mixed fleet's per-type row: each type's closest pair (in its pairs' own separations,
    /// below a clearance of 2) and formation errors.
    fn type_metrics(&mut self, positions: &[Vec3], ids: &[usize], errors: &[f64], t: f64) {
        let Some(v) = self.vehicles() else {
            return;
        };
        let pts: Vec<Vec3> = ids.iter().map(|&d| positions[d]).collect();
        let closest = v.closest_per_type(&pts, ids, 2.0);
        let mut worst = vec![0.0f64; v.types.len()];
        for &d in ids {
            if errors[d].is_finite() {
                let w = &mut worst[usize::from(v.of_drone[d])];
                *w = w.max(errors[d]);
            }
        }
        for (k, m) in self.by_type.iter_mut().enumerate() {
            if let Some(c) = closest[k]
                && c.clearance < m.closest.clearance
            {
                m.closest = Closest {
                    distance_m: c.distance_m,
                    clearance: c.clearance,
                    t_s: t,
                    drones: [ids[c.a], ids[c.b]],
                };
            }
            m.error_max_m = m.error_max_m.max(worst[k]);
            m.final_error_max_m = worst[k];
        }
    }

    pub(super) fn report(&self, wall_s: f64) -> Report {
        let n = self.bodies.len();
        let last = self.rows.last().copied().unwrap_or_default();
        Report {
            drones: n,
            steps: self.k,
            dt_s: self.cfg.dt_s,
            duration_s: self.t(),
            wall_s,
            drone_steps_per_s: (n as f64 * self.k as f64) / wall_s.max(1e-9),
            setup: serde_json::json!({
                "dynamics": self.cfg.dynamics,
                "controller": self.cfg.controller,
                "safety_filter": self.cfg.safety,
                "faults": self.cfg.faults,
                "seed": self.cfg.seed,
                "gapfill": self.cfg.gapfill,
                "strategy": self.cfg.strategy,
                "frame": "ENU (x east, y north, z up), metres, seconds, radians",
            }),
            separation: self.cfg.envelope.separation,
            closest: self.closest,
            separation_kept: self.closest.clearance >= 1.0,
            metrics: column_stats(&self.rows),
            final_error_max_m: last.formation_error_max_m,
            failures: self.failures.clone(),
            promotions: self.promotions.clone(),
            types: self.by_type.clone(),
        }
    }
}
