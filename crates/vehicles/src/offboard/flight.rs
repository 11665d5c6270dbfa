//! The flight's stages: preflight (telemetry gathered, home and origin asked for, each vehicle
//! checked), arming by the firmware's sequence, the plan without any vehicle excluded, the
//! show, and the end (landing, or the abort policy), each vehicle's outcome recorded.

use std::sync::atomic::Ordering;
use std::time::Instant;

use aeroswarm_plan::Plan;
use aeroswarm_types::Vec3;

use super::link::Links;
use super::sequence::{self, Done};
use super::show::{self, setpoint};
use super::{
    ARDUPILOT_TAKEOFF_M, AbortPolicy, Autopilot, DroneReport, DroneState, Finish, Fleet, Flight,
    FlyConfig, OffboardError, Policy, Progress, Replanner, Timing, command, preflight,
};
use crate::telemetry::VehicleFrame;

/// Drone `d`'s report refreshed from its telemetry.
pub(crate) fn refresh(
    r: &mut DroneReport,
    tm: &crate::telemetry::Telemetry,
    _autopilot: Autopilot,
) {
    r.telemetry = tm.messages;
    r.local_positions = tm.local_positions;
    r.global_positions = tm.global_positions;
    r.heartbeats = tm.heartbeats;
    r.position_source = tm.source;
    r.telemetry_age_s = tm.last_seen.map(|s| s.elapsed().as_secs_f64());
    r.armed = tm.armed;
    r.mode = tm
        .custom_mode
        .map(|m| crate::telemetry::mode_name(tm.autopilot, m));
    r.last_text = tm.texts.last().map(|t| t.text.clone());
}

fn initial_reports(fleet: &Fleet) -> Vec<DroneReport> {
    fleet
        .vehicles
        .iter()
        .enumerate()
        .map(|(drone, v)| DroneReport {
            drone,
            link: v.link,
            system_id: v.system_id,
            setpoints: 0,
            telemetry: 0,
            local_positions: 0,
            global_positions: 0,
            heartbeats: 0,
            position_source: None,
            telemetry_age_s: None,
            armed: None,
            mode: None,
            deviation_m: None,
            max_deviation_m: 0.0,
            armed_after_s: None,
            state: DroneState::Flying,
            finish: None,
            last_text: None,
        })
        .collect()
}

/// Each vehicle's `LOCAL_NED` placed in the show: turned by the origin's heading, shifted by
/// the vehicle's own local origin.
fn vehicle_frames(fleet: &Fleet, cfg: &FlyConfig) -> Vec<VehicleFrame> {
    let heading = cfg.origin.map_or(0.0, |o| o.heading_deg);
    fleet
        .vehicles
        .iter()
        .map(|v| VehicleFrame {
            heading_deg: heading,
            local_origin: v.local_origin.map_or(Vec3::zeros(), Vec3::from),
        })
        .collect()
}

/// `HOME_POSITION` and `GPS_GLOBAL_ORIGIN` (MAVLink message ids), asked for with
/// `MAV_CMD_REQUEST_MESSAGE` when the show has a geographic origin to check them against.
const PLACE_MESSAGES: [u32; 2] = [242, 49];

/// Listens to every vehicle (heartbeats going out, home and origin asked for) until each has
/// said what preflight reads or `cfg.preflight_s` has passed, then checks them.
fn gather_preflight(
    links: &Links,
    plan: &Plan,
    fleet: &Fleet,
    cfg: &FlyConfig,
) -> Vec<preflight::Check> {
    let n = plan.segments.len();
    let period = std::time::Duration::from_secs_f64(1.0 / cfg.rate_hz);
    let started = Instant::now();
    let mut last_beat: Option<Instant> = None;
    // Per drone: the message requests not yet answered, one in flight at a time (the command
    // protocol matches an answer by command id, so two requests at once would be confused).
    let mut requests: Vec<Option<Vec<u32>>> = vec![None; n];
    let mut asking: Vec<Option<command::InFlight>> = vec![None; n];
    loop {
        let now = Instant::now();
        if last_beat.is_none_or(|b| now - b >= std::time::Duration::from_secs(1)) {
            links.heartbeat();
            last_beat = Some(now);
        }
        let tele = links.snapshot();
        let answered = asking.iter().all(Option::is_none)
            && requests
                .iter()
                .all(|r| r.as_ref().is_some_and(Vec::is_empty) || cfg.origin.is_none());
        let done = answered
            && tele
                .iter()
                .all(|tm| preflight::complete(tm, &cfg.preflight, cfg.origin.as_ref()));
        if done || started.elapsed().as_secs_f64() > cfg.preflight_s {
            return (0..n)
                .map(|d| {
                    preflight::evaluate(
                        d,
                        &tele[d],
                        plan.sample(d, 0.0).position,
                        fleet.vehicles[d]
                            .local_origin
                            .map_or(Vec3::zeros(), Vec3::from),
                        cfg.origin.as_ref(),
                        &cfg.preflight,
                    )
                })
                .collect();
        }
        for (d, tm) in tele.iter().enumerate() {
            if cfg.origin.is_none() || tm.heartbeats == 0 {
                continue;
            }
            let queue = requests[d].get_or_insert_with(|| PLACE_MESSAGES.to_vec());
            if let Some(f) = asking[d].as_mut() {
                let (answer, resend) = f.poll(tm, now, &cfg.commands);
                if resend {
                    links.send(d, &f.message(links.system(d)));
                }
                if answer != command::Answer::Waiting {
                    asking[d] = None;
                }
            }
            if asking[d].is_none() && !queue.is_empty() {
                let f = command::InFlight::start(
                    command::Command::request_message(queue.remove(0)),
                    now,
                );
                links.send(d, &f.message(links.system(d)));
                asking[d] = Some(f);
            }
        }
        std::thread::sleep(period);
    }
}

/// Every drone's `Finish` from a sequence's outcomes, `ok` naming the confirmed ending.
fn record(reports: &mut [DroneReport], outcomes: Vec<(usize, Done)>, ok: impl Fn(f64) -> Finish) {
    for (d, done) in outcomes {
        reports[d].finish = Some(match done {
            Done::Confirmed(t) => ok(t.as_secs_f64()),
            Done::Failed(step, reason) => Finish::Unconfirmed {
                step: step.into(),
                reason,
            },
        });
    }
}

/// What the stages before the show share: the links, the vehicles' frames and the record.
struct Start<'a> {
    plan: &'a Plan,
    fleet: &'a Fleet,
    cfg: &'a FlyConfig,
    frames: Vec<VehicleFrame>,
    links: Links,
    opened: Instant,
    flight: Flight,
}

impl<'a> Start<'a> {
    fn open(
        plan: &'a Plan,
        fleet: &'a Fleet,
        cfg: &'a FlyConfig,
    ) -> Result<Start<'a>, OffboardError> {
        let n = plan.segments.len();
        fleet.check(n)?;
        cfg.check()?;
        let frames = vehicle_frames(fleet, cfg);
        let links = Links::open(fleet, &frames, cfg.origin)?;
        Ok(Start {
            plan,
            fleet,
            cfg,
            frames,
            links,
            opened: Instant::now(),
            flight: Flight {
                reports: initial_reports(fleet),
                events: Vec::new(),
                preflight: Vec::new(),
                timing: Timing {
                    vehicles: n,
                    ..Timing::default()
                },
                replanned: None,
                refused: None,
            },
        })
    }

    /// Drone `d`'s set-point at the plan's start (the stream that precedes and keeps offboard).
    fn start_setpoint(&self, d: usize) -> mavlink::common::MavMessage {
        setpoint(
            self.plan,
            d,
            0.0,
            &self.frames[d],
            self.links.system(d),
            self.links.boot_ms(),
        )
    }

    /// Each drone's start in its vehicle's NED.
    fn starts_ned(&self) -> Vec<Vec3> {
        self.frames
            .iter()
            .enumerate()
            .map(|(d, f)| f.position_to_ned(self.plan.sample(d, 0.0).position))
            .collect()
    }

    /// Preflight: the drones that passed, or `None` when the flight is refused.
    fn preflight(&mut self, progress: &mut dyn FnMut(Progress<'_>)) -> Option<Vec<usize>> {
        let n = self.plan.segments.len();
        let checks = gather_preflight(&self.links, self.plan, self.fleet, self.cfg);
        self.flight.timing.preflight_s = self.opened.elapsed().as_secs_f64();
        progress(Progress::Preflight(&checks));
        for c in checks.iter().filter(|c| !c.passed()) {
            self.flight.reports[c.drone].state = DroneState::Excluded {
                reason: format!("preflight: {}", c.problems.join("; ")),
            };
        }
        let failed = checks.iter().filter(|c| !c.passed()).count();
        self.flight.preflight = checks;
        if failed == n || (self.cfg.require_all && failed > 0) {
            self.flight.refused = Some(format!(
                "{failed} of {n} vehicles failed preflight{}",
                require_all_note(self.cfg)
            ));
            return None;
        }
        Some(
            (0..n)
                .filter(|&d| self.flight.reports[d].state == DroneState::Flying)
                .collect(),
        )
    }

    /// The firmware's arming sequence for `ready`: the armed drones and the ones that failed
    /// (excluded, with the step and why).
    fn arm(&mut self, ready: &[usize]) -> (Vec<usize>, Vec<usize>) {
        let (cfg, plan) = (self.cfg, self.plan);
        let starts = self.starts_ned();
        let armed_at = Instant::now();
        let steps = |d: usize| {
            let up = show::takeoff_height(cfg.autopilot, starts[d]).unwrap_or(0.0);
            let mut top = plan.sample(d, 0.0).position;
            let above = self.frames[d].position_from_ned(Vec3::new(0.0, 0.0, -up));
            top.z = top.z.max(above.z);
            sequence::arm_steps(cfg, up, top)
        };
        let stream = |d: usize, _: &crate::telemetry::Telemetry| Some(self.start_setpoint(d));
        let outcomes = sequence::run(&self.links, cfg, ready, &steps, &stream, &[], &|| {
            cfg.aborted()
        });
        self.flight.timing.arming_s = armed_at.elapsed().as_secs_f64();
        let (mut armed, mut failed) = (Vec::new(), Vec::new());
        for (d, done) in outcomes {
            match done {
                Done::Confirmed(t) => {
                    let t = t.as_secs_f64();
                    self.flight.reports[d].armed_after_s = Some(t);
                    self.flight.timing.slowest_arming_s =
                        self.flight.timing.slowest_arming_s.max(t);
                    armed.push(d);
                }
                Done::Failed(step, why) => {
                    self.flight.events.push(format!("drone {d}: {step}: {why}"));
                    self.flight.reports[d].state = DroneState::Excluded {
                        reason: format!("{step}: {why}"),
                    };
                    failed.push(d);
                }
            }
        }
        (armed, failed)
    }

    /// Disarms the vehicles that failed a step after arming may have begun, while the armed
    /// ones keep their set-points.
    fn disarm_failed(&mut self, failed: &[usize], armed: &[usize]) {
        if failed.is_empty() {
            return;
        }
        let stream = |d: usize, _: &crate::telemetry::Telemetry| {
            armed.contains(&d).then(|| self.start_setpoint(d))
        };
        let outcomes = sequence::run(
            &self.links,
            self.cfg,
            failed,
            &|_| sequence::disarm_steps(self.cfg),
            &stream,
            armed,
            &|| false,
        );
        record(&mut self.flight.reports, outcomes, |_| Finish::Disarmed);
    }

    /// The plan the armed drones fly and each drone's trajectory in it: the plan itself, or,
    /// when some were excluded, a certified one without them (computed while the armed ones
    /// keep their set-points). `None` when the flight is refused.
    fn plan_for(
        &mut self,
        armed: &[usize],
        replanner: &mut dyn Replanner,
    ) -> Option<(Plan, Vec<Option<usize>>)> {
        let n = self.plan.segments.len();
        let excluded: Vec<usize> = (0..n)
            .filter(|&d| self.flight.reports[d].state != DroneState::Flying)
            .collect();
        if excluded.is_empty() {
            return Some((self.plan.clone(), (0..n).map(Some).collect()));
        }
        if armed.is_empty() || self.cfg.require_all {
            let why = format!(
                "{} of {n} vehicles were excluded before takeoff{}",
                excluded.len(),
                require_all_note(self.cfg)
            );
            self.refuse(armed, why);
            return None;
        }
        let period = std::time::Duration::from_secs_f64(1.0 / self.cfg.rate_hz);
        let plan = self.plan;
        let planned = {
            let this = &*self;
            show::meanwhile(
                || replanner.excluded(plan, &excluded),
                || {
                    for &d in armed {
                        this.links.send(d, &this.start_setpoint(d));
                    }
                    std::thread::sleep(period);
                },
            )
            .flatten()
        };
        let Some((p, ids)) = planned else {
            self.refuse(
                armed,
                format!("no certified plan without drones {excluded:?}"),
            );
            return None;
        };
        self.flight.events.push(format!(
            "excluded before takeoff: drones {excluded:?}; the other {} fly a certified plan without them",
            ids.len()
        ));
        Some((
            p,
            (0..n).map(|d| ids.iter().position(|&i| i == d)).collect(),
        ))
    }

    /// Disarms `who` on the ground and refuses the flight with `why`.
    fn refuse(&mut self, who: &[usize], why: String) {
        let outcomes = sequence::run(
            &self.links,
            self.cfg,
            who,
            &|_| sequence::disarm_steps(self.cfg),
            &|_, _| None,
            &[],
            &|| false,
        );
        record(&mut self.flight.reports, outcomes, |_| Finish::Disarmed);
        self.flight.events.push(format!("refused: {why}"));
        self.flight.refused = Some(why);
    }
}

fn require_all_note(cfg: &FlyConfig) -> &'static str {
    if cfg.require_all {
        " (--require-all)"
    } else {
        ""
    }
}

/// Flies `plan` over `fleet`: preflight, arming, the show, the landing or the abort policy
/// (see the module documentation). `replanner` plans and certifies what the flight needs on
/// the way; `progress` hears the preflight table and a status about once a second. Blocks for
/// the show's length over `speedup`.
pub fn fly(
    plan: &Plan,
    fleet: &Fleet,
    cfg: &FlyConfig,
    replanner: &mut dyn Replanner,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Result<Flight, OffboardError> {
    let mut start = Start::open(plan, fleet, cfg)?;
    let Some(ready) = start.preflight(progress) else {
        return Ok(start.flight);
    };
    let (armed, failed) = start.arm(&ready);
    if cfg.aborted() {
        start.refuse(&ready, "aborted by the operator before takeoff".into());
        return Ok(start.flight);
    }
    start.disarm_failed(&failed, &armed);
    let Some((current, slot)) = start.plan_for(&armed, replanner) else {
        return Ok(start.flight);
    };
    Ok(fly_show(start, current, slot, replanner, progress))
}

/// The show from the armed start to the end: flown, aborted or brought home, then finished
/// (landed, or the abort policy), with the plan flown recorded when it changed.
fn fly_show(
    start: Start<'_>,
    current: Plan,
    slot: Vec<Option<usize>>,
    replanner: &mut dyn Replanner,
    progress: &mut dyn FnMut(Progress<'_>),
) -> Flight {
    let Start {
        plan,
        cfg,
        frames,
        links,
        opened,
        mut flight,
        ..
    } = start;
    let starts: Vec<Vec3> = frames
        .iter()
        .enumerate()
        .map(|(d, f)| f.position_to_ned(plan.sample(d, 0.0).position))
        .collect();
    let reports = std::mem::take(&mut flight.reports);
    let mut show = show::Show::new(&links, cfg, &frames, current, slot, reports);
    show.takeoff_up = starts
        .iter()
        .map(|s| show::takeoff_height(cfg.autopilot, *s).filter(|_| -s.z < ARDUPILOT_TAKEOFF_M))
        .collect();
    flight.timing.show_start_s = opened.elapsed().as_secs_f64();
    let mut ended = show.run(replanner, progress);
    if let show::Ended::Aborted(t) = ended {
        abort(&mut show, t);
        if cfg.abort_policy == AbortPolicy::Return {
            ended = return_to_ground(&mut show, t, replanner, progress);
        }
    }
    flight.timing.show_end_s = opened.elapsed().as_secs_f64();
    flight.timing.takeoff_s = show.takeoff_s;
    let finished = Instant::now();
    finish(&mut show, ended);
    flight.timing.finish_s = finished.elapsed().as_secs_f64();
    let changed = show.slot.iter().enumerate().any(|(d, s)| *s != Some(d))
        || show.current.duration_s != plan.duration_s;
    if changed {
        let mut orig = vec![0; show.current.segments.len()];
        for (d, s) in show.slot.iter().enumerate() {
            if let Some(k) = s {
                orig[*k] = d;
            }
        }
        flight.replanned = Some((show.current.clone(), orig));
    }
    flight.events.append(&mut show.events);
    let ended_at = show.ended_at;
    flight.reports = show.reports;
    progress(Progress::Status(ended_at, &flight.reports));
    flight
}

/// Every drone still flying gets the abort policy at show time `t`.
fn abort(show: &mut show::Show<'_>, t: f64) {
    let policy = show.cfg.abort_policy;
    for r in show.reports.iter_mut() {
        if r.state == DroneState::Flying {
            r.state = DroneState::Aborted { at_s: t, policy };
        }
    }
    show.events.push(
        format!("t = {t:.1} s: aborted by the operator; every vehicle still flying: {policy:?}")
            .to_lowercase(),
    );
}

/// The abort policy `return`: a certified plan from where the fleet is to the ground grid,
/// flown to its end (a second abort lands in place); landing in place when none certifies.
fn return_to_ground(
    show: &mut show::Show<'_>,
    t: f64,
    replanner: &mut dyn Replanner,
    progress: &mut dyn FnMut(Progress<'_>),
) -> show::Ended {
    let period = std::time::Duration::from_secs_f64(1.0 / show.cfg.rate_hz);
    let current = show.current.clone();
    let asked = Instant::now();
    let speedup = show.cfg.speedup;
    let planned = {
        let s = &mut *show;
        show::meanwhile(
            || replanner.return_to_ground(&current, t),
            || {
                // The fleet flies on meanwhile (the return starts at the end of this leg).
                let now = t + asked.elapsed().as_secs_f64() * speedup;
                s.stream_at(now);
                std::thread::sleep(period);
            },
        )
    }
    .flatten();
    let Some(p) = planned else {
        show.events
            .push("no certified return to the ground grid: landing in place".into());
        return show::Ended::Aborted(t);
    };
    if let Some(a) = &show.cfg.abort {
        a.store(false, Ordering::Relaxed);
    }
    show.events.push(format!(
        "t = {t:.1} s: returning to the ground grid on a certified plan (ends at {:.1} s)",
        p.duration_s
    ));
    show.t0 = t + asked.elapsed().as_secs_f64() * speedup;
    show.current = p;
    show.run(replanner, progress)
}

/// The end: at the plan's end every vehicle lands (confirmed by disarming); after an abort the
/// abort policy applies to every vehicle still in the air, confirmed per vehicle.
fn finish(show: &mut show::Show<'_>, ended: show::Ended) {
    let cfg = show.cfg;
    let tele = show.links.snapshot();
    let policy = match ended {
        show::Ended::Completed => AbortPolicy::Land,
        // Return fell back to landing in place, or was aborted again.
        show::Ended::Aborted(_) if cfg.abort_policy == AbortPolicy::Return => AbortPolicy::Land,
        show::Ended::Aborted(_) => cfg.abort_policy,
    };
    let mut fly_out = Vec::new();
    let mut landing = Vec::new();
    for (d, r) in show.reports.iter_mut().enumerate() {
        let silent = tele[d]
            .last_seen
            .is_none_or(|s| s.elapsed().as_secs_f64() > cfg.silence_s);
        match &r.state {
            DroneState::Excluded { .. } => {}
            _ if silent => {
                r.finish = Some(Finish::Unconfirmed {
                    step: "link".into(),
                    reason: format!("silent for more than {:.1} s", cfg.silence_s),
                })
            }
            DroneState::Handled {
                policy: Policy::Land,
                ..
            } => landing.push(d),
            DroneState::Handled {
                policy: Policy::Rtl,
                ..
            } => {}
            _ => fly_out.push(d),
        }
    }
    let steps = |d: usize| -> Vec<sequence::Step> {
        if landing.contains(&d) {
            return sequence::land_steps(cfg).split_off(1);
        }
        match policy {
            AbortPolicy::Hold => sequence::hold_steps(cfg),
            AbortPolicy::Rtl => sequence::rtl_steps(cfg),
            _ => sequence::land_steps(cfg),
        }
    };
    let end = show.current.duration_s;
    let holds: Vec<Option<Vec3>> = (0..show.reports.len())
        .map(|d| {
            let p = match (ended, show.slot[d]) {
                (show::Ended::Completed, Some(k)) => Some(show.current.sample(k, end).position),
                _ => tele[d].position.map(|(p, _)| p),
            };
            p.map(|p| show.frames[d].position_to_ned(p))
        })
        .collect();
    let links = show.links;
    let stream = |d: usize, _: &crate::telemetry::Telemetry| {
        holds[d].map(|p| show::hold_at(p, links.system(d), links.boot_ms()))
    };
    let mut who = fly_out.clone();
    who.extend(&landing);
    let none = || false;
    let outcomes = sequence::run(links, cfg, &who, &steps, &stream, &[], &none);
    let ok: fn(f64) -> Finish = match policy {
        AbortPolicy::Hold => |_| Finish::Holding,
        AbortPolicy::Rtl => |_| Finish::Returning,
        _ => |t| Finish::Landed { after_s: t },
    };
    let (land_out, rest): (Vec<_>, Vec<_>) =
        outcomes.into_iter().partition(|(d, _)| landing.contains(d));
    record(&mut show.reports, rest, ok);
    record(&mut show.reports, land_out, |t| Finish::Landed {
        after_s: t,
    });
}
