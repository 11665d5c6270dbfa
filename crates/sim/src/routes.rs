//! The plan laid out for the step loop: every fleet drone's segments back to back in one
//! array, and a per-drone cursor into them.
//!
//! [`aeroswarm_plan::Plan`] keeps one `Vec` of segments per drone and finds the segment for a
//! time by binary search. At 100 Hz the simulator asks every drone for its reference at every
//! step, and time only moves forward, so here the segments sit in one allocation in fleet
//! order (a pass over the fleet reads them in memory order) and each drone remembers which
//! segment it was on: a lookup is one comparison and one evaluation. The result is exactly
//! [`aeroswarm_plan::Plan::sample`]'s (a test checks it on random times).

use aeroswarm_control::Reference;
use aeroswarm_plan::quintic::eval_lanes;
use aeroswarm_plan::{Plan, Quintic};

/// Every fleet drone's planned segments, flattened.
#[derive(Debug, Clone, Default)]
pub struct Routes {
    /// Fleet drone `d`'s segments are `segs[starts[d] .. starts[d + 1]]` (none when it is not
    /// in the plan).
    starts: Vec<u32>,
    segs: Vec<Quintic>,
}

impl Routes {
    /// The routes of a fleet whose drone `d` flies plan drone `index[d]`.
    pub fn new(plan: &Plan, index: &[Option<usize>]) -> Self {
        let mut starts = Vec::with_capacity(index.len() + 1);
        let total: usize = index
            .iter()
            .flatten()
            .map(|&i| plan.segments.get(i).map_or(0, Vec::len))
            .sum();
        let mut segs = Vec::with_capacity(total);
        starts.push(0);
        for i in index {
            if let Some(s) = i.and_then(|i| plan.segments.get(i)) {
                segs.extend_from_slice(s);
            }
            starts.push(segs.len() as u32);
        }
        Routes { starts, segs }
    }

    fn of(&self, d: usize) -> &[Quintic] {
        match (self.starts.get(d), self.starts.get(d + 1)) {
            (Some(&a), Some(&b)) => &self.segs[a as usize..b as usize],
            _ => &[],
        }
    }

    /// Drone `d`'s reference at `t` (`None` when it has no route).
    pub fn sample(&self, d: usize, t: f64) -> Option<Reference> {
        let segs = self.of(d);
        let i = segs
            .partition_point(|q| q.t1() < t)
            .min(segs.len().checked_sub(1)?);
        Some(eval(&segs[i], t))
    }

    /// [`Routes::sample`] from the segment `cursor` points at, moving it forward; times that
    /// go back (or a cursor from another layout) fall back to the binary search.
    #[inline(always)]
    pub fn sample_from(&self, d: usize, t: f64, cursor: &mut u32) -> Option<Reference> {
        self.segment_from(d, t, cursor).map(|(q, _)| eval(q, t))
    }

    /// The segment [`Routes::sample_from`] evaluates at `t`, moving `cursor` to it, and
    /// the last time it stays the one (`t1`, or infinity for the drone's last segment).
    #[inline(always)]
    pub fn segment_from(&self, d: usize, t: f64, cursor: &mut u32) -> Option<(&Quintic, f64)> {
        let segs = self.of(d);
        let last = segs.len().checked_sub(1)?;
        let mut i = (*cursor as usize).min(last);
        if i > 0 && segs[i - 1].t1() >= t {
            i = segs.partition_point(|q| q.t1() < t).min(last);
        }
        while i < last && segs[i].t1() < t {
            i += 1;
        }
        *cursor = i as u32;
        let until = if i < last {
            segs[i].t1()
        } else {
            f64::INFINITY
        };
        Some((&segs[i], until))
    }

    /// Whether drone `d` has a route.
    pub fn has(&self, d: usize) -> bool {
        !self.of(d).is_empty()
    }
}

/// Segment `q`'s reference at `t`.
#[inline(always)]
fn eval(q: &Quintic, t: f64) -> Reference {
    let (position, velocity, acceleration) = if q.turn.is_none() {
        eval_lanes(q.t0, q.duration_s, q.p0, q.p1, t)
    } else {
        q.eval(t)
    };
    Reference {
        position,
        velocity,
        acceleration,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use aeroswarm_types::Vec3;
    use proptest::prelude::*;

    fn plan(n: usize, segments: usize) -> Plan {
        let segs = (0..n)
            .map(|d| {
                (0..segments)
                    .map(|s| Quintic {
                        t0: s as f64 * 2.0,
                        duration_s: 2.0,
                        p0: Vec3::new(d as f64, s as f64, 0.0),
                        p1: Vec3::new(d as f64, s as f64 + 1.0, 1.0),
                        turn: None,
                    })
                    .collect()
            })
            .collect();
        Plan {
            segments: segs,
            phases: Vec::new(),
            duration_s: segments as f64 * 2.0,
            proofs: Vec::new(),
            yaw: Vec::new(),
        }
    }

    proptest! {
        /// Cursor and binary search give Plan::sample's values at any sequence of times,
        /// forward or not, for drones in and out of the plan.
        #[test]
        fn agrees_with_the_plan(
            times in proptest::collection::vec(-1.0f64..12.0, 1..60),
            sorted in proptest::bool::ANY,
            segments in 1usize..6,
        ) {
            let p = plan(3, segments);
            let index = [Some(2), None, Some(0)];
            let r = Routes::new(&p, &index);
            let mut times = times;
            if sorted {
                times.sort_by(f64::total_cmp);
            }
            let mut cursors = [0u32; 3];
            for &t in &times {
                for (d, i) in index.iter().enumerate() {
                    let want = i.map(|i| p.sample(i, t));
                    let a = r.sample(d, t);
                    let b = r.sample_from(d, t, &mut cursors[d]);
                    prop_assert_eq!(a, b);
                    prop_assert_eq!(want.map(|s| s.position), a.map(|s| s.position));
                    prop_assert_eq!(want.map(|s| s.velocity), a.map(|s| s.velocity));
                    prop_assert_eq!(want.map(|s| s.acceleration), a.map(|s| s.acceleration));
                }
            }
        }
    }
}
