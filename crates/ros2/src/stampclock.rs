//! When a pose was measured, on the receiver's clock, from the stamp the sender put on it.
//!
//! A controller that compares a pose with the plan at the time it *arrived* (or worse, at its
//! own next tick) pushes every moving drone ahead of its trajectory by speed × the pose's age:
//! the age of a pose is the sender's publishing phase, the network and the receiver's tick, tens
//! of milliseconds that vary from drone to drone. The fix is to compare the pose with the plan at
//! the time it was measured. Senders stamp their poses on their own clock (an agent's simulated
//! clock started when its process did, a flight computer's clock), so the receiver learns each
//! sender's offset the way one-way clock synchronisation does: the smallest `received − stamp`
//! seen is the offset plus the shortest delivery, and the shortest delivery on one machine or a
//! LAN is a millisecond or so. `received` must be when the pose arrived (DDS's reception time),
//! not when the receiver took it: a tick's phase against the sender's would stay in the
//! estimate. The estimate may rise slowly (clocks drift), and starts again when the stamps stop
//! increasing (a restarted sender, or a sender that does not stamp at all, whose poses then
//! count as measured when they arrived) or when it would make a pose implausibly old (a sender
//! whose clock runs slow, or restarted with stamps past its old ones). On `/clock` (sim time)
//! stamps and the receiver share one clock and need no offset: see [`on_shared_clock`].

/// How far a sender's clock offset may drift per second of its stamps (s/s): far beyond any
/// crystal's drift, small against the delivery jitter it must not follow.
const DRIFT_PER_S: f64 = 1e-3;
/// A pose estimated older than this when it arrived is taken as measured on arrival: a wrong
/// offset must not make the controller steer on a plan time far in the past. Several pose
/// periods and deliveries at the rates of a swarm (10–50 Hz), well below a plan's timescale.
const MAX_AGE_S: f64 = 0.25;
/// This many such poses in a row restart the estimate: one late delivery says nothing of the
/// offset, a run of them says the offset is wrong.
const RESTART_AFTER: u32 = 10;

/// One sender's clock offset, learned from its stamps.
#[derive(Clone, Copy, Debug, Default)]
pub struct StampClock {
    /// Receiver time minus stamp, at its smallest so far (s), and the stamp it was last moved at.
    offset: Option<(f64, f64)>,
    /// Poses in a row the estimate placed more than `MAX_AGE_S` before their arrival.
    implausible: u32,
}

impl StampClock {
    /// Notes a pose stamped `stamp_s` (sender clock) that arrived at `received_s` (receiver
    /// clock); returns when it was measured, on the receiver's clock (never after its arrival).
    pub fn measured(&mut self, stamp_s: f64, received_s: f64) -> f64 {
        if !stamp_s.is_finite() || !received_s.is_finite() {
            self.offset = None;
            return received_s;
        }
        let seen = received_s - stamp_s;
        let offset = match self.offset {
            Some((o, last)) if stamp_s > last => o + DRIFT_PER_S * (stamp_s - last),
            // Not after the last stamp: the sender restarted, or does not stamp.
            Some(_) => {
                self.offset = None;
                return received_s;
            }
            None => seen,
        }
        .min(seen);
        if seen - offset > MAX_AGE_S {
            self.implausible += 1;
            // A run of implausibly old poses: the estimate is what is wrong.
            let restart = self.implausible >= RESTART_AFTER;
            self.offset = Some((if restart { seen } else { offset }, stamp_s));
            if restart {
                self.implausible = 0;
            }
            return received_s;
        }
        self.implausible = 0;
        self.offset = Some((offset, stamp_s));
        (stamp_s + offset).min(received_s)
    }
}

/// When a pose stamped on the receiver's own clock (`/clock`, sim time) was measured: its stamp,
/// never after it was taken (`now_s`); a pose without a stamp, when it was taken.
pub fn on_shared_clock(stamp_s: f64, now_s: f64) -> f64 {
    if stamp_s > 0.0 && stamp_s.is_finite() {
        stamp_s.min(now_s)
    } else {
        now_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// A sender whose clock runs `offset` behind, publishing at 50 Hz, its poses delayed
        /// by a shortest delivery of 1 ms plus up to `jitter` (within `MAX_AGE_S`; later ones
        /// count as measured on arrival): once one pose has come through fastest, every later
        /// one is placed within a millisecond of when it was measured, however late it arrived.
        #[test]
        fn the_measurement_time_is_recovered_from_jittered_arrivals(
            offset in -1e6f64..1e6,
            jitter in prop::collection::vec(0.0f64..0.24, 20..200),
        ) {
            let mut c = StampClock::default();
            let mut fastest_seen = false;
            for (k, j) in jitter.iter().enumerate() {
                let stamp = 0.02 * k as f64;
                // Every fifth pose comes through at the shortest delivery.
                let delay = if k % 5 == 0 { 0.001 } else { 0.001 + j };
                let measured = c.measured(stamp, stamp + offset + delay);
                fastest_seen |= k % 5 == 0;
                prop_assert!(measured <= stamp + offset + delay);
                if fastest_seen {
                    let err = measured - (stamp + offset);
                    prop_assert!(err.abs() < 1.2e-3 + 1e-9 * offset.abs(), "k {k}: {err}");
                }
            }
        }
    }

    #[test]
    fn unstamped_or_restarted_senders_count_as_measured_on_arrival() {
        let mut c = StampClock::default();
        // Zero stamps (a sender that does not stamp).
        for k in 0..10 {
            let at = 5.0 + 0.1 * k as f64;
            let m = c.measured(0.0, at);
            assert!(k == 0 || m == at, "{k}: {m}");
        }
        // A sender restarts: its stamps go back to zero; the old offset is dropped and a new
        // one learned (a later pose that came slower is placed before its arrival).
        let mut c = StampClock::default();
        assert_eq!(c.measured(100.0, 100.5), 100.5);
        assert!((c.measured(100.1, 100.61) - 100.6).abs() < 1e-3);
        assert_eq!(c.measured(0.0, 101.0), 101.0);
        assert_eq!(c.measured(0.1, 101.1), 101.1);
        let m = c.measured(0.2, 101.25);
        assert!((m - 101.2).abs() < 1e-3, "{m}");
        // A sender restarted with stamps past its old ones (its old offset far too small): the
        // estimate restarts instead of ageing every pose by the difference.
        let mut c = StampClock::default();
        c.measured(10.0, 10.0);
        for k in 0..RESTART_AFTER {
            let t = 20.0 + 0.1 * k as f64;
            assert_eq!(c.measured(t, t + 5.0), t + 5.0);
        }
        let m = c.measured(21.0, 26.05);
        assert!((m - 26.0).abs() < 1e-3, "{m}");
        // One late delivery (0.5 s) keeps a good offset.
        let mut c = StampClock::default();
        c.measured(1.0, 1.001);
        assert_eq!(c.measured(1.1, 1.6), 1.6);
        let m = c.measured(1.2, 1.25);
        assert!((m - 1.201).abs() < 1e-3, "{m}");
        // A sender's clock that runs 1 % slow: poses never age past MAX_AGE_S.
        let mut c = StampClock::default();
        for k in 0..3000 {
            let t = 0.02 * k as f64;
            let m = c.measured(0.99 * t, t + 0.001);
            assert!(t + 0.001 - m <= MAX_AGE_S + 1e-9, "{k}: {m}");
        }
        // Non-finite input never poisons the estimate: it is dropped and learned again.
        let mut c = StampClock::default();
        c.measured(10.0, 10.5);
        assert_eq!(c.measured(f64::NAN, 15.0), 15.0);
        assert_eq!(c.measured(30.0, 30.5), 30.5);
        let m = c.measured(30.1, 30.7);
        assert!((m - 30.6).abs() < 1e-3, "{m}");
    }

    #[test]
    fn on_the_shared_clock_a_pose_is_measured_at_its_stamp() {
        assert_eq!(on_shared_clock(12.34, 12.5), 12.34);
        assert_eq!(on_shared_clock(12.6, 12.5), 12.5);
        assert_eq!(on_shared_clock(0.0, 12.5), 12.5);
    }
}
