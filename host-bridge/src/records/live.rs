//! A live bus kept as a session: each frame as the bridge's mirror decoded it goes to the
//! session's log, each `MoveScore` becomes a move, each fault latched and alarm raised (the
//! rising edges of `CtrlStatus`) an event. What a serve loop calls per frame; nothing here
//! waits.

use super::writer::{EventKind, Session, SessionEnd};
use crate::bridge::FrameIssue;
use crate::station::{ALARM_BITS, FAULT_BITS};
use crate::wbv::ExposureSummary;
use protocol::{CtrlStatus, Frame, Msg};

/// The faults and alarms that rose from `was` (faults, alarms) to `now`, as events named
/// as the station names them.
pub fn rising(was: (u16, u16), now: (u16, u16)) -> impl Iterator<Item = (EventKind, &'static str)> {
    let f = FAULT_BITS
        .iter()
        .filter(move |(b, _)| now.0 & b != 0 && was.0 & b == 0)
        .map(|(_, n)| (EventKind::Fault, *n));
    let a = ALARM_BITS
        .iter()
        .filter(move |(b, _)| now.1 & b != 0 && was.1 & b == 0)
        .map(|(_, n)| (EventKind::Alarm, *n));
    f.chain(a)
}

/// A session fed from a bus as the mirror decodes it.
#[derive(Debug)]
pub struct BusRecording {
    session: Session,
    status: (u16, u16),
    last_t: f64,
}

impl BusRecording {
    /// Records into `session`.
    pub fn new(session: Session) -> BusRecording {
        BusRecording { session, status: (0, 0), last_t: 0.0 }
    }

    /// One frame at bus time `t` and what the mirror made of it.
    pub fn on_frame(&mut self, t: f64, f: &Frame, decoded: &Result<Msg, FrameIssue>) {
        self.last_t = t;
        self.session.frame(t, f);
        match decoded {
            Ok(Msg::MoveScore(s)) => {
                self.session.score(t, f, s);
            }
            Ok(Msg::CtrlStatus(CtrlStatus { faults, alarms, .. })) => {
                let now = (*faults, *alarms);
                for (kind, name) in rising(self.status, now) {
                    self.session.event(t, kind, name, "");
                }
                self.status = now;
            }
            _ => {}
        }
    }

    /// A frame for the log only (one the bridge sent and did not decode).
    pub fn frame(&mut self, t: f64, f: &Frame) {
        self.last_t = t;
        self.session.frame(t, f);
    }

    /// An instructor's action (or a remark) at the latest frame's time.
    pub fn event(&mut self, kind: EventKind, name: &str, detail: &str) {
        self.session.event(self.last_t, kind, name, detail);
    }

    /// Records dropped so far.
    pub fn dropped(&self) -> u64 {
        self.session.dropped()
    }

    /// Ends the session.
    pub fn end(self, finished: Option<bool>, exposure: Option<ExposureSummary>) {
        self.session.end(SessionEnd { sim_time: self.last_t, finished, exposure });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::{alarm, fault};

    #[test]
    fn only_rising_edges_are_events() {
        let v: Vec<_> = rising((0, alarm::WIND), (fault::ESTOP, alarm::WIND | alarm::OVERLOAD)).collect();
        assert_eq!(v, [(EventKind::Fault, "estop"), (EventKind::Alarm, "overload")]);
        assert_eq!(rising((fault::ESTOP, 0), (fault::ESTOP, 0)).count(), 0);
    }
}
