//! The formation strategies' references: leader–follower (with leader promotion over the
//! mesh), the virtual structure spinning about its centroid, behaviour-based weights.

use super::*;

/// Leader–follower bookkeeping.
pub(super) struct LeaderFollowing {
    pub(super) formation: LeaderFollower,
    /// The fleet drone whose planned trajectory is the route.
    pub(super) route: usize,
    /// The leader's state at the last comm steps (oldest first), for latency.
    pub(super) history: std::collections::VecDeque<(f64, LeaderState)>,
    /// What each follower last received: the leader's state and its time stamp.
    pub(super) received: Vec<Option<(f64, LeaderState)>>,
    /// The leader's heading (kept when it hovers) and turn rate.
    pub(super) yaw: f64,
    pub(super) yaw_rate: f64,
    /// Each follower's reference from the true leader state (for the formation error).
    pub(super) ideal: Vec<Option<Reference>>,
    /// Each follower's reference from what it received (what it flies).
    pub(super) flown: Vec<Option<Reference>>,
}

/// How fast the formation's heading may turn (rad/s): the leader yaws towards its direction
/// of travel at this rate, so a corner in its route swings the formation round smoothly
/// instead of teleporting every slot.
pub(super) const LEADER_YAW_RATE: f64 = 0.5;

impl LeaderFollowing {
    /// The leader's state with its heading advanced by `dt` towards its direction of travel.
    pub(super) fn leader_state(&self, b: &Body, yaw_prev: f64, dt: f64) -> LeaderState {
        let v = b.velocity;
        let speed = (v.x * v.x + v.y * v.y).sqrt();
        let want = if speed > 0.3 {
            v.y.atan2(v.x)
        } else {
            yaw_prev
        };
        let diff = (want - yaw_prev + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        let step = diff.clamp(-LEADER_YAW_RATE * dt, LEADER_YAW_RATE * dt);
        LeaderState {
            position: b.position,
            velocity: v,
            yaw: yaw_prev + step,
            yaw_rate: if dt > 0.0 { step / dt } else { 0.0 },
        }
    }
}

impl Sim {
    /// Leader–follower: the leader's route reference, and every follower's reference from the
    /// true leader state (for the error metric) and from what it received (what it flies).
    pub(super) fn update_leader_following(&mut self, t: f64) {
        let Some(lf) = self.lf.as_mut() else {
            return;
        };
        let leader = lf.formation.leader;
        if self.status[leader] != Status::Flying {
            // Promotion: the follower nearest the leader's slot takes over its route.
            let Some(new) = lf.formation.promote() else {
                return;
            };
            self.promotions.push((t, new));
            lf.received.iter_mut().for_each(|r| *r = None);
            lf.history.clear();
        }
        let leader = lf.formation.leader;
        let flight = self
            .flight
            .read()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let route = flight.index[lf.route]
            .map(|i| flight.plan.sample(i, t))
            .map(|s| Reference {
                position: s.position,
                velocity: s.velocity,
                acceleration: s.acceleration,
            });
        drop(flight);
        let truth = lf.leader_state(&self.bodies[leader], lf.yaw, self.cfg.dt_s);
        lf.yaw = truth.yaw;
        lf.yaw_rate = truth.yaw_rate;
        for d in 0..self.bodies.len() {
            lf.ideal[d] = None;
            lf.flown[d] = None;
        }
        lf.ideal[leader] = route;
        lf.flown[leader] = route;
        // Commands use what arrived; dead reckoning covers the time since it was sent.
        for (id, _) in lf.formation.followers.clone() {
            lf.ideal[id] = lf.formation.reference(id, &truth);
            lf.flown[id] = match lf.received[id] {
                Some((stamp, s)) => {
                    // Dead reckoning for at most 1 s; older news is held, not extrapolated.
                    let age = (t - stamp).clamp(0.0, 1.0);
                    let guess = LeaderState {
                        position: s.position + s.velocity * age,
                        yaw: s.yaw + s.yaw_rate * age,
                        ..s
                    };
                    lf.formation.reference(id, &guess)
                }
                // Nothing yet: hold position.
                None => Some(Reference {
                    position: self.bodies[id].position,
                    velocity: Vec3::zeros(),
                    acceleration: Vec3::zeros(),
                }),
            };
        }
    }

    /// Virtual structure: every flying drone's planned state, rotated about the fleet's
    /// planned centroid by `ω t`, with the velocity and acceleration of the rotating frame.
    pub(super) fn update_structure(&mut self, t: f64) {
        let Strategy::VirtualStructure { yaw_rate_rad_s: w } = self.cfg.strategy else {
            return;
        };
        let flight = self
            .flight
            .read()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let refs: Vec<Option<Reference>> = (0..self.bodies.len())
            .map(|d| {
                (self.status[d] == Status::Flying)
                    .then(|| reference(&flight, d, t))
                    .flatten()
            })
            .collect();
        drop(flight);
        let live: Vec<&Reference> = refs.iter().flatten().collect();
        if live.is_empty() {
            self.structure = refs;
            return;
        }
        let k = live.len() as f64;
        let sum =
            |f: &dyn Fn(&Reference) -> Vec3| live.iter().fold(Vec3::zeros(), |a, r| a + f(r)) / k;
        let (c, cv, ca) = (
            sum(&|r| r.position),
            sum(&|r| r.velocity),
            sum(&|r| r.acceleration),
        );
        let yaw = w * t;
        let rot = |v: Vec3| aeroswarm_control::formation::rotate_z(v, yaw);
        let om = Vec3::new(0.0, 0.0, w);
        self.structure = refs
            .into_iter()
            .map(|r| {
                r.map(|r| {
                    let rp = rot(r.position - c);
                    let rv = rot(r.velocity - cv);
                    Reference {
                        position: c + rp,
                        velocity: cv + rv + om.cross(&rp),
                        acceleration: ca
                            + rot(r.acceleration - ca)
                            + om.cross(&rv) * 2.0
                            + om.cross(&om.cross(&rp)),
                    }
                })
            })
            .collect();
    }

    /// At a comm step: the leader broadcasts; each follower in range receives the state sent
    /// `latency` ago unless the message is lost.
    pub(super) fn deliver_leader_state(&mut self, t: f64, up: &[bool]) {
        let Some(lf) = self.lf.as_mut() else {
            return;
        };
        let leader = lf.formation.leader;
        // The heading and turn rate broadcast are the ones the leader holds now.
        let state = LeaderState {
            yaw_rate: lf.yaw_rate,
            ..lf.leader_state(&self.bodies[leader], lf.yaw, 0.0)
        };
        lf.history.push_back((t, state));
        let latency = self.cfg.faults.comm.latency_s;
        while lf.history.len() > 1 && lf.history[1].0 <= t - latency + 1e-9 {
            lf.history.pop_front();
        }
        let Some(&(stamp, sent)) = lf.history.front() else {
            return;
        };
        if stamp > t - latency + 1e-9 || !up[leader] {
            return;
        }
        // Multi-hop: the leader's state floods the communication graph one hop per comm
        // step (a mesh relays it), every link subject to loss; each drone keeps the freshest.
        let mut next = lf.received.clone();
        next[leader] = Some((stamp, sent));
        for (id, nb) in self.comm.neighbours.iter().enumerate() {
            if !up[id] || id == leader {
                continue;
            }
            let mut r = noise::at(self.cfg.seed, noise::channel::LEADER + id as u64, self.k);
            for &j in nb {
                let heard = if j as usize == leader {
                    Some((stamp, sent))
                } else {
                    lf.received[j as usize]
                };
                let lost = noise::uniform(&mut r) < self.cfg.faults.comm.loss;
                if let Some(h) = heard
                    && !lost
                    && next[id].is_none_or(|mine| mine.0 < h.0)
                {
                    next[id] = Some(h);
                }
            }
        }
        lf.received = next;
    }
}
