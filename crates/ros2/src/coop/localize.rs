//! `aeroswarm ros2 coop localize`: the distributed cooperative localization filter of
//! `aeroswarm-coop` ([`LocalFilter`]: an EKF for the robot's own odometry and fixes, covariance
//! intersection for relative measurements) on live topics, one filter per hosted robot.
//!
//! Robot `i`'s filter starts from `/robot_i/initialpose` and then takes its steps in stamp
//! order. A step is the odometry on `/robot_i/odom` (twist: forward speed and yaw rate over
//! the time since the last step), then the relative measurements with the same stamp on
//! `/robot_i/relative`, each fused with the target's latest `/robot_j/swarm_pose` stamped
//! before the step, then any fix on `/robot_i/fix` stamped up to the step. The estimate goes
//! out on `/robot_i/swarm_pose`. A step waits up to `wait_s` for its measurements and for the
//! neighbours' estimates of the step before (so robots run in lockstep when the network keeps
//! up, as the offline scenario does); a neighbour that has not answered by then is used as
//! last heard, or not at all.

use std::collections::{BTreeMap, VecDeque};
use std::time::Instant;

use aeroswarm_coop::localization::distributed::LocalFilter;
use aeroswarm_coop::localization::model::{Cov, Measurement, ProcessNoise, State, gate_2dof};
use nalgebra::Matrix2;

pub use super::estimate;
use super::{CoopConfig, Team, running, stamp_ns};
use crate::bus::{Bus, Pub, Ros2Error, Sub};
use crate::msgs::{Odometry, PoseWithCovarianceStamped, RelativeMeasurement, RelativeMeasurements};
use crate::qos;

/// Settings of the localization node.
#[derive(Debug, Clone)]
pub struct LocalizeConfig {
    /// Name, domain, stop, recording.
    pub coop: CoopConfig,
    /// The team, and which robots this node runs.
    pub team: Team,
    /// The odometry's noise (the filters' process noise).
    pub noise: ProcessNoise,
    /// Mahalanobis gate probability (2 degrees of freedom); `None` accepts everything.
    pub gate: Option<f64>,
    /// How long a step waits for its measurements and the neighbours' estimates (s).
    pub wait_s: f64,
}

/// What the node did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LocalizeReport {
    /// Steps taken, over all hosted robots.
    pub steps: u64,
    /// Relative measurements fused.
    pub fused: u64,
    /// Relative measurements without a neighbour estimate to fuse with.
    pub unmatched: u64,
    /// Measurements the gates rejected.
    pub rejected: u64,
    /// Steps that went ahead after waiting `wait_s`.
    pub timed_out: u64,
    /// Inputs dropped: not finite, too large, stamped at or before the step already taken, or
    /// more than [`MAX_STEP_S`] after it.
    pub dropped: u64,
}

/// Most measurements in one `RelativeMeasurements` (a larger message is dropped whole).
pub const MAX_MEASUREMENTS: usize = 256;
/// Most messages of one kind waiting for their step, per robot (the oldest go first).
pub const MAX_QUEUE: usize = 10_000;
/// Longest step (s): odometry stamped further after the last step is dropped, so that one
/// wrong stamp cannot jump a filter into the future.
pub const MAX_STEP_S: f64 = 60.0;
/// Estimates kept per robot for picking the one before a step.
const HISTORY: usize = 64;

/// Keys are stamps in nanoseconds.
type Queue<T> = BTreeMap<i64, T>;

/// Inserts, dropping the oldest beyond [`MAX_QUEUE`].
fn enqueue<T>(q: &mut Queue<T>, k: i64, v: T) {
    q.insert(k, v);
    while q.len() > MAX_QUEUE {
        q.pop_first();
    }
}

/// One hosted robot.
struct Robot {
    id: usize,
    filter: Option<LocalFilter>,
    last_ns: i64,
    /// Forward speed and yaw rate, and when they arrived (a step waits from then).
    odom: Queue<((f64, f64), Instant)>,
    relative: Queue<Vec<RelativeMeasurement>>,
    fixes: Queue<([f64; 2], Matrix2<f64>)>,
    initial: Sub<PoseWithCovarianceStamped>,
    odom_sub: Sub<Odometry>,
    relative_sub: Sub<RelativeMeasurements>,
    fix_sub: Sub<PoseWithCovarianceStamped>,
    out: Pub<PoseWithCovarianceStamped>,
}

/// Estimates heard of every robot: (stamp, state, covariance), oldest first.
type Heard = Vec<VecDeque<(i64, State, Cov)>>;

/// Runs the node until stopped.
pub fn run(cfg: &LocalizeConfig, log: &mut dyn FnMut(&str)) -> Result<LocalizeReport, Ros2Error> {
    let c = &cfg.coop;
    let mut bus = Bus::new(
        "coop_localize",
        &c.ros_args,
        c.domain_id,
        c.record.as_deref(),
    )?;
    let q = qos::reliable_keep_last(1000);
    let mut robots = Vec::new();
    for &i in &cfg.team.host {
        robots.push(Robot {
            id: i,
            filter: None,
            last_ns: 0,
            odom: Queue::new(),
            relative: Queue::new(),
            fixes: Queue::new(),
            // Volatile: matches RViz's and AMCL's /initialpose writers as well as latched ones.
            initial: bus.subscription(&format!("robot_{i}/initialpose"), qos::ros_default())?,
            odom_sub: bus.subscription(&format!("robot_{i}/odom"), q.clone())?,
            relative_sub: bus.subscription(&format!("robot_{i}/relative"), q.clone())?,
            fix_sub: bus.subscription(&format!("robot_{i}/fix"), q.clone())?,
            out: bus.publisher(&format!("robot_{i}/swarm_pose"), q.clone())?,
        });
    }
    let mut others: Vec<(usize, Sub<PoseWithCovarianceStamped>)> = Vec::new();
    for j in (0..cfg.team.robots).filter(|&j| !cfg.team.hosts(j)) {
        others.push((
            j,
            bus.subscription(&format!("robot_{j}/swarm_pose"), q.clone())?,
        ));
    }
    log(&format!(
        "coop localize: robots {:?} of {}, waiting for their initial poses",
        cfg.team.host, cfg.team.robots
    ));
    let gate = cfg.gate.map_or(f64::INFINITY, gate_2dof);
    let mut heard: Heard = vec![VecDeque::new(); cfg.team.robots];
    let mut report = LocalizeReport::default();
    let t0 = Instant::now();
    while running(c, t0) {
        let mut busy = false;
        for (j, sub) in &others {
            while let Some(m) = sub.take() {
                match estimate(&m.pose) {
                    Some((x, p)) => remember(&mut heard[*j], stamp_ns(&m.header.stamp), x, p),
                    None => report.dropped += 1,
                }
                busy = true;
            }
        }
        for r in &mut robots {
            busy |= r.drain(cfg, gate, &mut report, log);
            while r.try_step(cfg, &mut heard, &mut report) {
                busy = true;
            }
        }
        if !busy {
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }
    log(&format!(
        "coop localize: {} steps, {} relative measurements fused ({} without a neighbour \
         estimate), {} rejected by the gates, {} steps after waiting {} s, {} inputs dropped",
        report.steps,
        report.fused,
        report.unmatched,
        report.rejected,
        report.timed_out,
        cfg.wait_s,
        report.dropped
    ));
    bus.finish()?;
    Ok(report)
}

/// Keeps the last few estimates of a robot (enough to pick the one before a step).
fn remember(h: &mut VecDeque<(i64, State, Cov)>, ns: i64, x: State, p: Cov) {
    if h.back().is_some_and(|b| b.0 >= ns) {
        return;
    }
    h.push_back((ns, x, p));
    while h.len() > HISTORY {
        h.pop_front();
    }
}

/// A 2 × 2 covariance from four numbers, row-major.
fn matrix2(c: &[f64; 4]) -> Matrix2<f64> {
    Matrix2::new(c[0], c[1], c[2], c[3])
}

impl Robot {
    /// Takes what arrived (before the filter starts, only the initial pose); true if
    /// anything did.
    fn drain(
        &mut self,
        cfg: &LocalizeConfig,
        gate: f64,
        report: &mut LocalizeReport,
        log: &mut dyn FnMut(&str),
    ) -> bool {
        let mut got = false;
        while let Some(m) = self.initial.take() {
            got = true;
            if self.filter.is_some() {
                continue;
            }
            match estimate(&m.pose) {
                Some((x, p)) => {
                    self.filter = Some(LocalFilter::new(x, p, cfg.noise, gate));
                    self.last_ns = stamp_ns(&m.header.stamp);
                    log(&format!("coop localize: robot {} starts", self.id));
                }
                None => report.dropped += 1,
            }
        }
        let started = self.filter.is_some();
        let fresh = |k: i64, last: i64| started && k > last;
        while let Some(m) = self.odom_sub.take() {
            got = true;
            let (k, t) = (stamp_ns(&m.header.stamp), &m.twist.twist);
            let (v, w) = (t.linear.x, t.angular.z);
            if fresh(k, self.last_ns) && v.is_finite() && w.is_finite() {
                enqueue(&mut self.odom, k, ((v, w), Instant::now()));
            } else if started {
                report.dropped += 1;
            }
        }
        while let Some(m) = self.relative_sub.take() {
            got = true;
            let k = stamp_ns(&m.header.stamp);
            let finite =
                |r: &RelativeMeasurement| r.z.iter().chain(&r.covariance).all(|v| v.is_finite());
            let ok = m.measurements.len() <= MAX_MEASUREMENTS;
            if fresh(k, self.last_ns) && ok {
                let before = m.measurements.len();
                let kept: Vec<RelativeMeasurement> =
                    m.measurements.into_iter().filter(finite).collect();
                report.dropped += (before - kept.len()) as u64;
                enqueue(&mut self.relative, k, kept);
            } else if started {
                report.dropped += 1;
            }
        }
        while let Some(m) = self.fix_sub.take() {
            got = true;
            let (k, p) = (stamp_ns(&m.header.stamp), &m.pose);
            let c = &p.covariance.0;
            let z = [p.pose.position.x, p.pose.position.y];
            let r = Matrix2::new(c[0], c[1], c[6], c[7]);
            if fresh(k, self.last_ns) && z.iter().chain(r.iter()).all(|v| v.is_finite()) {
                enqueue(&mut self.fixes, k, (z, r));
            } else if started {
                report.dropped += 1;
            }
        }
        got
    }

    /// Takes the next step if it is ready (or its odometry has waited `wait_s`); true if
    /// it did, or dropped the step.
    fn try_step(
        &mut self,
        cfg: &LocalizeConfig,
        heard: &mut Heard,
        report: &mut LocalizeReport,
    ) -> bool {
        let Some(filter) = self.filter.as_mut() else {
            return false;
        };
        let Some((&ns, &((v, w), arrived))) = self.odom.first_key_value() else {
            return false;
        };
        let dt = (ns - self.last_ns) as f64 * 1e-9;
        if ns <= self.last_ns || dt > MAX_STEP_S {
            self.odom.remove(&ns);
            report.dropped += 1;
            return true;
        }
        let late = arrived.elapsed().as_secs_f64() >= cfg.wait_s;
        // The measurements of this step: stamped after the last step, up to this one. The
        // step is complete once a relative message at or after its stamp has come.
        let complete = self.relative.range(ns..).next().is_some();
        let measured: Vec<RelativeMeasurement> = self
            .relative
            .range(self.last_ns + 1..=ns)
            .flat_map(|(_, ms)| ms.iter().cloned())
            .filter(|m| usize::try_from(m.target).is_ok_and(|t| t != self.id && t < heard.len()))
            .collect();
        // Every target's estimate of the step before (stamped at or after the last step).
        let neighbours_in = measured.iter().all(|m| {
            heard[m.target as usize]
                .back()
                .is_some_and(|b| b.0 >= self.last_ns)
        });
        let ready = complete && neighbours_in;
        if !ready && !late {
            return false;
        }
        report.timed_out += u64::from(!ready);
        filter.predict(v, w, dt);
        for m in &measured {
            let Some(meas) = measurement(m) else { continue };
            let before = heard[m.target as usize].iter().rev().find(|e| e.0 < ns);
            match before {
                Some(&(_, x, p)) => {
                    let ok = filter.update(&meas, &matrix2(&m.covariance), Some(&(x, p)));
                    report.fused += u64::from(ok);
                    report.rejected += u64::from(!ok);
                }
                None => report.unmatched += 1,
            }
        }
        let due: Vec<i64> = self.fixes.range(..=ns).map(|(k, _)| *k).collect();
        for k in due {
            if let Some((z, r)) = self.fixes.remove(&k) {
                let ok = filter.update(&Measurement::Fix { z }, &r, None);
                report.rejected += u64::from(!ok);
            }
        }
        self.out.publish(PoseWithCovarianceStamped {
            header: crate::msgs::Header {
                stamp: super::time_of_ns(ns),
                frame_id: "map".into(),
            },
            pose: super::with_covariance(&filter.x, &filter.p),
        });
        remember(&mut heard[self.id], ns, filter.x, filter.p);
        self.odom.remove(&ns);
        self.relative.retain(|k, _| *k > ns);
        self.last_ns = ns;
        report.steps += 1;
        true
    }
}

/// A relative measurement as the filter takes it (`None` for an unknown kind).
fn measurement(m: &RelativeMeasurement) -> Option<Measurement> {
    let target = usize::try_from(m.target).ok()?;
    match m.kind {
        RelativeMeasurement::RANGE_BEARING => Some(Measurement::RangeBearing { target, z: m.z }),
        RelativeMeasurement::RELATIVE_POSITION => {
            Some(Measurement::RelativePosition { target, z: m.z })
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::PoseWithCovariance;

    #[test]
    fn an_estimate_with_a_number_that_is_not_finite_is_refused() {
        let mut p = PoseWithCovariance::default();
        p.pose.position.x = 2.0;
        p.covariance.0[0] = 0.25;
        let (x, c) = estimate(&p).unwrap();
        assert_eq!((x[0], c[(0, 0)], c[(3, 3)]), (2.0, 0.25, 0.01));
        p.covariance.0[7] = f64::NAN;
        assert!(estimate(&p).is_none());
        p.covariance.0[7] = 0.0;
        p.pose.position.y = f64::INFINITY;
        assert!(estimate(&p).is_none());
    }

    #[test]
    fn queues_keep_the_newest_up_to_their_limit() {
        let mut q: Queue<u8> = Queue::new();
        for k in 0..(MAX_QUEUE as i64 + 5) {
            enqueue(&mut q, k, 0);
        }
        assert_eq!(q.len(), MAX_QUEUE);
        assert_eq!(*q.first_key_value().unwrap().0, 5);
    }
}
