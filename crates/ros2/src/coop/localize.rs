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

use super::{CoopConfig, Team, running, stamp_ns, yaw};
use crate::bus::{Bus, Pub, Ros2Error, Sub};
use crate::msgs::{
    Odometry, PoseWithCovariance, PoseWithCovarianceStamped, RelativeMeasurement,
    RelativeMeasurements,
};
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
}

/// Keys are stamps in nanoseconds.
type Queue<T> = BTreeMap<i64, T>;

/// One hosted robot.
struct Robot {
    id: usize,
    filter: Option<LocalFilter>,
    last_ns: i64,
    odom: Queue<(f64, f64)>,
    relative: Queue<Vec<RelativeMeasurement>>,
    fixes: Queue<([f64; 2], Matrix2<f64>)>,
    waiting: Option<Instant>,
    initial: Sub<PoseWithCovarianceStamped>,
    odom_sub: Sub<Odometry>,
    relative_sub: Sub<RelativeMeasurements>,
    fix_sub: Sub<PoseWithCovarianceStamped>,
    out: Pub<PoseWithCovarianceStamped>,
}

/// Estimates heard of every robot: (stamp, state, covariance), oldest first.
type Heard = Vec<VecDeque<(i64, State, Cov)>>;

/// A 6-state estimate from a ROS pose with covariance (x, y, yaw; the velocity states get a
/// loose prior: the odometry sets them at the first step).
pub fn estimate(p: &PoseWithCovariance) -> (State, Cov) {
    let x = State::from([
        p.pose.position.x,
        p.pose.position.y,
        yaw(&p.pose),
        0.0,
        0.0,
        0.0,
    ]);
    let mut c = Cov::zeros();
    let ros = [0usize, 1, 5];
    for (a, &ra) in ros.iter().enumerate() {
        for (b, &rb) in ros.iter().enumerate() {
            c[(a, b)] = p.covariance.0[ra * 6 + rb];
        }
    }
    for k in 3..6 {
        c[(k, k)] = 0.01;
    }
    (x, c)
}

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
            waiting: None,
            initial: bus.subscription(&format!("robot_{i}/initialpose"), qos::map())?,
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
                let (x, p) = estimate(&m.pose);
                remember(&mut heard[*j], stamp_ns(&m.header.stamp), x, p);
                busy = true;
            }
        }
        for r in &mut robots {
            busy |= r.drain(cfg, gate, log);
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
         estimate), {} rejected by the gates, {} steps after waiting {} s",
        report.steps, report.fused, report.unmatched, report.rejected, report.timed_out, cfg.wait_s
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
    while h.len() > 8 {
        h.pop_front();
    }
}

/// A 2 × 2 covariance from four numbers, row-major.
fn matrix2(c: &[f64; 4]) -> Matrix2<f64> {
    Matrix2::new(c[0], c[1], c[2], c[3])
}

impl Robot {
    /// Takes what arrived; true if anything did.
    fn drain(&mut self, cfg: &LocalizeConfig, gate: f64, log: &mut dyn FnMut(&str)) -> bool {
        let mut got = false;
        while let Some(m) = self.initial.take() {
            if self.filter.is_none() {
                let (x, p) = estimate(&m.pose);
                self.filter = Some(LocalFilter::new(x, p, cfg.noise, gate));
                self.last_ns = stamp_ns(&m.header.stamp);
                log(&format!("coop localize: robot {} starts", self.id));
            }
            got = true;
        }
        while let Some(m) = self.odom_sub.take() {
            let t = &m.twist.twist;
            self.odom
                .insert(stamp_ns(&m.header.stamp), (t.linear.x, t.angular.z));
            got = true;
        }
        while let Some(m) = self.relative_sub.take() {
            self.relative
                .insert(stamp_ns(&m.header.stamp), m.measurements);
            got = true;
        }
        while let Some(m) = self.fix_sub.take() {
            let p = &m.pose;
            let c = &p.covariance.0;
            self.fixes.insert(
                stamp_ns(&m.header.stamp),
                (
                    [p.pose.position.x, p.pose.position.y],
                    Matrix2::new(c[0], c[1], c[6], c[7]),
                ),
            );
            got = true;
        }
        got
    }

    /// Takes the next step if it is ready (or has waited long enough); true if it did.
    fn try_step(
        &mut self,
        cfg: &LocalizeConfig,
        heard: &mut Heard,
        report: &mut LocalizeReport,
    ) -> bool {
        let Some(filter) = self.filter.as_mut() else {
            return false;
        };
        let Some((&ns, &(v, w))) = self.odom.first_key_value() else {
            return false;
        };
        if ns <= self.last_ns {
            self.odom.remove(&ns);
            return true;
        }
        let since = *self.waiting.get_or_insert_with(Instant::now);
        let late = since.elapsed().as_secs_f64() >= cfg.wait_s;
        let measured = self.relative.get(&ns).cloned();
        let ready = match &measured {
            None => false,
            // Every target's estimate of the step before (stamped at or after the last step).
            Some(ms) => ms.iter().all(|m| {
                heard
                    .get(m.target as usize)
                    .and_then(|h| h.back())
                    .is_some_and(|b| b.0 >= self.last_ns)
            }),
        };
        if !ready && !late {
            return false;
        }
        report.timed_out += u64::from(!ready);
        let dt = (ns - self.last_ns) as f64 * 1e-9;
        filter.predict(v, w, dt);
        for m in measured.unwrap_or_default() {
            let Some(meas) = measurement(&m) else {
                continue;
            };
            let before = heard
                .get(m.target as usize)
                .and_then(|h| h.iter().rev().find(|e| e.0 < ns));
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
            pose: super::play::with_covariance(&filter.x, &filter.p),
        });
        remember(&mut heard[self.id], ns, filter.x, filter.p);
        self.odom.remove(&ns);
        self.relative.remove(&ns);
        self.relative.retain(|k, _| *k > ns);
        self.last_ns = ns;
        self.waiting = None;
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
