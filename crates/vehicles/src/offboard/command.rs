//! The MAVLink command protocol (mavlink.io/en/services/command.html) for one command to one
//! vehicle: a `COMMAND_LONG` is answered by a `COMMAND_ACK` naming the command; with no answer
//! within the timeout it is sent again with `confirmation` one higher, up to a number of
//! tries; `IN_PROGRESS` means wait without resending, `TEMPORARILY_REJECTED` may be tried
//! again, and `DENIED`, `FAILED`, `UNSUPPORTED` and the rest are final. The reason for a
//! refusal is what the vehicle said in `STATUSTEXT` since the command was first sent (PX4 and
//! ArduPilot explain a denied arming that way: "Arming denied: ...", "PreArm: ...").

use std::time::{Duration, Instant};

use mavlink::common::{self, MavCmd, MavMessage, MavResult};

use crate::telemetry::Telemetry;

/// Timeout and tries of the command protocol.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Protocol {
    /// Wait for a `COMMAND_ACK` before sending again.
    pub timeout: Duration,
    /// Sends in all (the first and the retries).
    pub tries: u8,
}

impl Default for Protocol {
    /// MAVSDK's defaults (0.5 s, 3 retries) with one more retry for busy shared links.
    fn default() -> Self {
        Protocol {
            timeout: Duration::from_millis(500),
            tries: 5,
        }
    }
}

/// A command and its seven parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Which.
    pub id: MavCmd,
    /// `param1` … `param7`.
    pub params: [f32; 7],
}

impl Command {
    /// A command with the given parameters.
    pub fn new(id: MavCmd, params: [f32; 7]) -> Command {
        Command { id, params }
    }

    /// `MAV_CMD_COMPONENT_ARM_DISARM`.
    pub fn arm(arm: bool) -> Command {
        Command::new(
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            [f32::from(u8::from(arm)), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
    }

    /// `MAV_CMD_NAV_LAND` where the vehicle is.
    pub fn land() -> Command {
        Command::new(
            MavCmd::MAV_CMD_NAV_LAND,
            [0.0, 0.0, 0.0, f32::NAN, f32::NAN, f32::NAN, f32::NAN],
        )
    }

    /// `MAV_CMD_NAV_RETURN_TO_LAUNCH`.
    pub fn return_to_launch() -> Command {
        Command::new(MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH, [0.0; 7])
    }

    /// `MAV_CMD_REQUEST_MESSAGE` for message `id`.
    pub fn request_message(id: u32) -> Command {
        Command::new(
            MavCmd::MAV_CMD_REQUEST_MESSAGE,
            [id as f32, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
    }

    /// The `COMMAND_LONG` to `system`, the `confirmation`-th resend.
    pub fn message(&self, system: u8, confirmation: u8) -> MavMessage {
        let p = self.params;
        MavMessage::COMMAND_LONG(common::COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            param5: p[4],
            param6: p[5],
            param7: p[6],
            command: self.id,
            target_system: system,
            target_component: 1,
            confirmation,
        })
    }

    /// The command's name without the `MAV_CMD_` prefix.
    pub fn name(&self) -> String {
        let s = format!("{:?}", self.id);
        s.trim_start_matches("MAV_CMD_").to_string()
    }
}

/// Where a command stands.
#[derive(Debug, Clone, PartialEq)]
pub enum Answer {
    /// No final answer yet.
    Waiting,
    /// `MAV_RESULT_ACCEPTED`.
    Accepted,
    /// A final refusal, with what the vehicle said about it.
    Refused {
        /// The result.
        result: MavResult,
        /// The vehicle's `STATUSTEXT` since the command was sent, if any.
        reason: Option<String>,
    },
    /// No `COMMAND_ACK` after every try.
    Unanswered {
        /// Sends made.
        tries: u8,
    },
}

impl Answer {
    /// What went wrong, for a report ("ARM_DISARM denied: Arming denied: no GPS fix").
    pub fn describe(&self, command: &Command) -> String {
        match self {
            Answer::Waiting => format!("{} not answered yet", command.name()),
            Answer::Accepted => format!("{} accepted", command.name()),
            Answer::Refused { result, reason } => {
                let r = format!("{result:?}");
                let r = r.trim_start_matches("MAV_RESULT_").to_lowercase();
                match reason {
                    Some(why) => format!("{} {r}: {why}", command.name()),
                    None => format!("{} {r}", command.name()),
                }
            }
            Answer::Unanswered { tries } => {
                format!("no COMMAND_ACK to {} after {tries} tries", command.name())
            }
        }
    }
}

/// One command in flight to one vehicle.
#[derive(Debug, Clone)]
pub struct InFlight {
    /// The command.
    pub command: Command,
    first: Instant,
    last: Instant,
    tries: u8,
}

impl InFlight {
    /// The command, about to be sent for the first time at `now`.
    pub fn start(command: Command, now: Instant) -> InFlight {
        InFlight {
            command,
            first: now,
            last: now,
            tries: 1,
        }
    }

    /// The message for the latest try.
    pub fn message(&self, system: u8) -> MavMessage {
        self.command.message(system, self.tries - 1)
    }

    /// Sends made so far.
    pub fn tries(&self) -> u8 {
        self.tries
    }

    /// Reads the vehicle's acknowledgements: the answer, and whether to send again now (the
    /// try count and time are then advanced, and [`InFlight::message`] is the resend).
    pub fn poll(&mut self, tm: &Telemetry, now: Instant, proto: &Protocol) -> (Answer, bool) {
        let id = self.command.id;
        let mine = |since: Instant| {
            tm.acks
                .iter()
                .filter(move |a| a.command == id && a.at >= since)
        };
        // A late answer to an earlier try counts: the vehicle executes a command once.
        if let Some(a) = mine(self.first).rev().find(|a| {
            !matches!(
                a.result,
                MavResult::MAV_RESULT_IN_PROGRESS | MavResult::MAV_RESULT_TEMPORARILY_REJECTED
            )
        }) {
            if a.result == MavResult::MAV_RESULT_ACCEPTED {
                return (Answer::Accepted, false);
            }
            let reason = tm
                .texts
                .iter()
                .rev()
                .find(|t| t.at >= self.first)
                .map(|t| t.text.clone());
            return (
                Answer::Refused {
                    result: a.result,
                    reason,
                },
                false,
            );
        }
        if mine(self.first).any(|a| a.result == MavResult::MAV_RESULT_IN_PROGRESS) {
            return (Answer::Waiting, false);
        }
        if now.duration_since(self.last) < proto.timeout {
            return (Answer::Waiting, false);
        }
        if self.tries >= proto.tries {
            let temporarily = mine(self.first).next_back().map(|a| a.result);
            return match temporarily {
                Some(result) => (
                    Answer::Refused {
                        result,
                        reason: None,
                    },
                    false,
                ),
                None => (Answer::Unanswered { tries: self.tries }, false),
            };
        }
        self.tries += 1;
        self.last = now;
        (Answer::Waiting, true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::telemetry::{Ack, StatusText};

    fn ack(tm: &mut Telemetry, command: MavCmd, result: MavResult, at: Instant) {
        tm.acks.push(Ack {
            command,
            result,
            at,
        });
    }

    #[test]
    fn a_command_is_retried_with_a_higher_confirmation_then_given_up() {
        let proto = Protocol {
            timeout: Duration::from_millis(100),
            tries: 3,
        };
        let t0 = Instant::now();
        let mut c = InFlight::start(Command::arm(true), t0);
        let tm = Telemetry::default();
        assert_eq!(c.poll(&tm, t0, &proto), (Answer::Waiting, false));
        let at = |ms| t0 + Duration::from_millis(ms);
        assert_eq!(c.poll(&tm, at(100), &proto), (Answer::Waiting, true));
        let MavMessage::COMMAND_LONG(m) = c.message(7) else {
            panic!()
        };
        assert_eq!((m.confirmation, m.target_system), (1, 7));
        assert_eq!(c.poll(&tm, at(150), &proto), (Answer::Waiting, false));
        assert_eq!(c.poll(&tm, at(200), &proto), (Answer::Waiting, true));
        assert_eq!(c.tries(), 3);
        assert_eq!(
            c.poll(&tm, at(300), &proto),
            (Answer::Unanswered { tries: 3 }, false)
        );
    }

    #[test]
    fn answers_are_matched_by_command_and_time_and_refusals_carry_the_status_text() {
        let proto = Protocol::default();
        let t0 = Instant::now();
        let mut tm = Telemetry::default();
        // An old answer, and one to another command, do not count.
        ack(
            &mut tm,
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            MavResult::MAV_RESULT_ACCEPTED,
            t0,
        );
        let t1 = t0 + Duration::from_millis(10);
        let mut c = InFlight::start(Command::arm(true), t1);
        ack(
            &mut tm,
            MavCmd::MAV_CMD_NAV_LAND,
            MavResult::MAV_RESULT_ACCEPTED,
            t1,
        );
        assert_eq!(c.poll(&tm, t1, &proto).0, Answer::Waiting);
        // In progress: wait, no resend even after the timeout.
        ack(
            &mut tm,
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            MavResult::MAV_RESULT_IN_PROGRESS,
            t1,
        );
        assert_eq!(
            c.poll(&tm, t1 + Duration::from_secs(2), &proto),
            (Answer::Waiting, false)
        );
        tm.texts.push(StatusText {
            severity: common::MavSeverity::MAV_SEVERITY_CRITICAL,
            text: "Arming denied: no GPS fix".into(),
            at: t1,
        });
        ack(
            &mut tm,
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            MavResult::MAV_RESULT_DENIED,
            t1,
        );
        let (a, resend) = c.poll(&tm, t1, &proto);
        assert!(!resend);
        assert_eq!(
            a.describe(&c.command),
            "COMPONENT_ARM_DISARM denied: Arming denied: no GPS fix"
        );
    }

    #[test]
    fn temporarily_rejected_is_tried_again_and_accepted_wins() {
        let proto = Protocol {
            timeout: Duration::from_millis(100),
            tries: 2,
        };
        let t0 = Instant::now();
        let mut tm = Telemetry::default();
        let mut c = InFlight::start(Command::land(), t0);
        ack(
            &mut tm,
            MavCmd::MAV_CMD_NAV_LAND,
            MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
            t0,
        );
        let later = t0 + Duration::from_millis(100);
        assert_eq!(c.poll(&tm, later, &proto), (Answer::Waiting, true));
        ack(
            &mut tm,
            MavCmd::MAV_CMD_NAV_LAND,
            MavResult::MAV_RESULT_ACCEPTED,
            later,
        );
        assert_eq!(c.poll(&tm, later, &proto).0, Answer::Accepted);
        // Rejected on every try: refused with the last result.
        let mut tm = Telemetry::default();
        let mut c = InFlight::start(Command::land(), t0);
        ack(
            &mut tm,
            MavCmd::MAV_CMD_NAV_LAND,
            MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
            t0,
        );
        assert!(c.poll(&tm, later, &proto).1);
        let end = later + Duration::from_millis(100);
        assert!(matches!(
            c.poll(&tm, end, &proto).0,
            Answer::Refused {
                result: MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
                ..
            }
        ));
    }
}
