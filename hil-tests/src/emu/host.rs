//! The host bridge's end of the bus: heartbeat every N ms (echoing the latest `CtrlStatus`
//! it heard) and instructor commands, both sealed with the protocol's counter and CRC and
//! sent from the cab's first status on, and every cab frame decoded through host-bridge's
//! state mirror, with the checks that nothing was lost.

use host_bridge::bridge::Mirror;
use protocol::{
    CanMessage, CtrlMode, CtrlStatus, CtrlTiming, Frame, HostHeartbeat, InstructorCmd, MoveScore, Msg,
    TxCounter,
};

/// One change of the cab's reported status.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StatusEvent {
    /// Wire time \[s\].
    pub t: f64,
    /// Safety state.
    pub mode: CtrlMode,
    /// Latched faults.
    pub faults: u16,
    /// Alarms.
    pub alarms: u16,
    /// Host heartbeat seen by the cab.
    pub host_ok: bool,
}

/// What the host learnt from the bus.
#[derive(Clone, Debug, Default)]
pub struct HostReport {
    /// Frames received from the cab.
    pub frames: u64,
    /// Frames that did not decode (the mirror says why in its stats).
    pub undecodable: u64,
    /// CtrlStatus frames.
    pub status_frames: u64,
    /// Broadcast cycles missing by `CtrlStateSeq` (0 = continuous).
    pub seq_missing: u64,
    /// Breaks in the 4-bit cycle counter of the 10 ms state frames, summed over messages.
    pub cycle_breaks: u64,
    /// Latest status.
    pub status: Option<CtrlStatus>,
    /// Latest timing frame.
    pub timing: Option<CtrlTiming>,
    /// Union of all faults reported.
    pub faults_seen: u16,
    /// Union of all alarms reported.
    pub alarms_seen: u16,
    /// Every change of mode / faults / alarms / host_ok.
    pub events: Vec<StatusEvent>,
    /// Every `MoveScore` as the mirror decoded it, with its wire time \[s\] and frame.
    pub scores: Vec<(f64, MoveScore, Frame)>,
}

impl HostReport {
    /// First wire time \[s\] at which `pred` held for a reported status.
    pub fn first(&self, pred: impl Fn(&StatusEvent) -> bool) -> Option<f64> {
        self.events.iter().find(|e| pred(e)).map(|e| e.t)
    }
}

/// Heartbeat period \[ms\] (the DBC's cycle time).
pub const HEARTBEAT_MS: u64 = HostHeartbeat::PERIOD_MS as u64;
/// Instructor command period \[ms\] (the DBC's cycle time; sent as levels).
pub const INSTRUCTOR_MS: u64 = InstructorCmd::PERIOD_MS as u64;

/// The host node.
#[derive(Debug)]
pub struct Host {
    /// Send the heartbeat.
    pub heartbeat: bool,
    /// Heartbeat period \[ms\].
    pub heartbeat_ms: u64,
    /// Instructor settings sent every [`INSTRUCTOR_MS`] (none: the console is not running).
    pub instructor: Option<InstructorCmd>,
    hb_tx: TxCounter,
    cmd_tx: TxCounter,
    /// host-bridge's state mirror, fed every cab frame.
    pub mirror: Mirror,
    /// Findings.
    pub report: HostReport,
    last_seq: Option<u16>,
    last_cycle: [Option<u8>; protocol::CYCLE_FRAMES.len()],
    /// A heartbeat or command period began before the cab's first status: sent with it.
    hb_due: bool,
    cmd_due: bool,
}

impl Default for Host {
    fn default() -> Self {
        Host {
            heartbeat: true,
            heartbeat_ms: HEARTBEAT_MS,
            instructor: None,
            hb_tx: TxCounter::new(),
            cmd_tx: TxCounter::new(),
            mirror: Mirror::new(),
            report: HostReport::default(),
            last_seq: None,
            last_cycle: [None; protocol::CYCLE_FRAMES.len()],
            hb_due: false,
            cmd_due: false,
        }
    }
}

impl Host {
    /// The frames the host sends at millisecond `ms`: nothing before it has heard the cab.
    pub fn due(&mut self, ms: u64, out: &mut Vec<Frame>) {
        self.hb_due |= self.heartbeat_ms > 0 && ms.is_multiple_of(self.heartbeat_ms);
        self.cmd_due |= ms.is_multiple_of(INSTRUCTOR_MS);
        let Some(echo) = self.last_seq else { return };
        if std::mem::take(&mut self.hb_due) && self.heartbeat {
            out.push(self.hb_tx.encode(&HostHeartbeat { status_echo: echo, ..HostHeartbeat::default() }));
        }
        if let (true, Some(cmd)) = (std::mem::take(&mut self.cmd_due), self.instructor) {
            out.push(self.cmd_tx.encode(&cmd));
        }
    }

    /// `CtrlStateSeq` of the latest status heard (what a heartbeat echoes).
    pub fn status_seq(&self) -> Option<u16> {
        self.last_seq
    }

    /// The instructor console's settings (created at their defaults on first use).
    pub fn instructor(&mut self) -> &mut InstructorCmd {
        self.instructor.get_or_insert_with(InstructorCmd::default)
    }

    /// Takes one frame from the cab, seen on the wire at `t` \[s\].
    pub fn receive(&mut self, t: f64, f: &Frame) {
        let r = &mut self.report;
        r.frames += 1;
        let (msg, _) = self.mirror.on_frame(t, f);
        let Ok(msg) = msg else {
            r.undecodable += 1;
            return;
        };
        match msg {
            Msg::CtrlStatus(s) => {
                r.status_frames += 1;
                if let Some(p) = self.last_seq {
                    r.seq_missing += u64::from(s.state_seq.wrapping_sub(p).wrapping_sub(1));
                }
                self.last_seq = Some(s.state_seq);
                r.faults_seen |= s.faults;
                r.alarms_seen |= s.alarms;
                let changed = r.status.is_none_or(|p| {
                    (p.mode, p.faults, p.alarms, p.host_ok) != (s.mode, s.faults, s.alarms, s.host_ok)
                });
                if changed {
                    r.events.push(StatusEvent {
                        t,
                        mode: s.mode,
                        faults: s.faults,
                        alarms: s.alarms,
                        host_ok: s.host_ok,
                    });
                }
                r.status = Some(s);
            }
            Msg::CtrlTiming(tm) => r.timing = Some(tm),
            Msg::MoveScore(m) => r.scores.push((t, m, *f)),
            _ => {}
        }
        let frame = protocol::CYCLE_FRAMES.iter().position(|&id| id == f.id);
        if let (Some(i), Some(c)) = (frame, protocol::cycle_of(&msg)) {
            if let Some(slot) = self.last_cycle.get_mut(i) {
                if slot.is_some_and(|p| c.wrapping_sub(p) & 0x0F != 1) {
                    r.cycle_breaks += 1;
                }
                *slot = Some(c);
            }
        }
    }
}
