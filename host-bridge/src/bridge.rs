//! State mirror: decoded CAN frames in, one visual datagram per completed state cycle out.
//! I/O-free so `run`, `replay` and the tests share it.

use protocol::*;
use serde::Serialize;

use crate::range;

/// Magic of the visual datagram.
pub const MAGIC: [u8; 4] = *b"CRNS";
/// Layout version of the visual datagram; bump when a field moves or changes meaning (a
/// reserved field gaining a meaning keeps the version: readers ignore reserved bytes).
pub const VERSION: u16 = 1;
/// Size in bytes of a version-1 datagram.
pub const DATAGRAM_LEN: usize = 112;

/// Flag bits of [`VisualState::flags`].
pub mod flags {
    /// All 10 ms state frames of this cycle arrived.
    pub const COMPLETE: u8 = 1 << 0;
    /// Simulation frozen by the instructor.
    pub const FROZEN: u8 = 1 << 1;
    /// Cab sees the host heartbeat.
    pub const HOST_OK: u8 = 1 << 2;
    /// Emergency stop active.
    pub const ESTOP: u8 = 1 << 3;
    /// Spreader landed.
    pub const LANDED: u8 = 1 << 4;
    /// Spreader within alignment tolerance.
    pub const ALIGNED: u8 = 1 << 5;
    /// Twistlocks locked.
    pub const LOCKED: u8 = 1 << 6;
    /// Collision reported.
    pub const COLLISION: u8 = 1 << 7;
}

/// The frames behind [`VisualState::out_of_range`]: bit i is set while the values taken from
/// `RANGE_SOURCES[i]` were outside their DBC range (and were clamped to it).
pub const RANGE_SOURCES: [u16; CYCLE_FRAMES.len() + 1] = {
    // The state cycle's frames in identifier order, then `CtrlStatus`: the datagram's layout.
    let mut a = [CtrlStatus::ID; CYCLE_FRAMES.len() + 1];
    let mut i = 0;
    while i < CYCLE_FRAMES.len() {
        a[i] = CYCLE_FRAMES[i];
        i += 1;
    }
    a
};
const _: () = assert!(RANGE_SOURCES.len() <= 16, "out_of_range has a bit per source");

fn is_zero(v: &u16) -> bool {
    *v == 0
}

/// What the visual PC receives: one snapshot of the crane per state cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct VisualState {
    /// Datagram counter (wraps).
    pub seq: u32,
    /// `CtrlStatus.state_seq` of the last status frame.
    pub state_seq: u16,
    /// 4-bit cycle number shared by the state frames of this snapshot.
    pub cycle: u8,
    /// [`flags`] bits.
    pub flags: u8,
    /// Receive time in seconds (log timestamp on replay).
    pub time: f64,
    /// Trolley position \[m\] and speed [m/s].
    pub trolley_x: f32,
    #[allow(missing_docs)]
    pub trolley_xd: f32,
    /// Gantry position \[m\] and speed [m/s].
    pub gantry_y: f32,
    #[allow(missing_docs)]
    pub gantry_yd: f32,
    /// Rope length \[m\] and speed [m/s].
    pub hoist_l: f32,
    #[allow(missing_docs)]
    pub hoist_ld: f32,
    /// Rope tension \[N\].
    pub tension: f32,
    /// Swing angles \[rad\] and rates [rad/s].
    pub phi: f32,
    #[allow(missing_docs)]
    pub phid: f32,
    #[allow(missing_docs)]
    pub theta: f32,
    #[allow(missing_docs)]
    pub thetad: f32,
    /// Payload world position \[m\].
    pub payload_x: f32,
    #[allow(missing_docs)]
    pub payload_y: f32,
    #[allow(missing_docs)]
    pub payload_z: f32,
    /// Cylinder command and position \[m\], cue acceleration [m/s²].
    pub cyl_cmd: f32,
    #[allow(missing_docs)]
    pub cyl_pos: f32,
    #[allow(missing_docs)]
    pub cue_acc: f32,
    /// Lever positions, −1..1.
    pub lever_hoist: f32,
    #[allow(missing_docs)]
    pub lever_trolley: f32,
    #[allow(missing_docs)]
    pub lever_gantry: f32,
    /// `CtrlStatus` fault and alarm bits.
    pub faults: u16,
    #[allow(missing_docs)]
    pub alarms: u16,
    /// `CtrlMode` raw value.
    pub mode: u8,
    /// CPU load [%], rounded.
    pub cpu_load: u8,
    /// Bits per [`RANGE_SOURCES`]: that frame's values were outside their DBC range and are
    /// clamped to it here. Left out of the JSON object while zero.
    #[serde(skip_serializing_if = "is_zero")]
    pub out_of_range: u16,
}

/// Why a datagram is not a visual state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DatagramError {
    /// Shorter than [`DATAGRAM_LEN`] (this many bytes).
    Short(usize),
    /// Not the protocol's magic.
    Magic,
    /// Another major version.
    Version(u16),
}

impl std::fmt::Display for DatagramError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Short(n) => write!(f, "datagram of {n} bytes < {DATAGRAM_LEN}"),
            Self::Magic => f.write_str("bad magic"),
            Self::Version(v) => write!(f, "version {v}, expected {VERSION}"),
        }
    }
}

impl std::error::Error for DatagramError {}

impl VisualState {
    /// The documented little-endian layout (host-bridge/README.md).
    pub fn to_bytes(&self) -> [u8; DATAGRAM_LEN] {
        let mut b = [0u8; DATAGRAM_LEN];
        b[0..4].copy_from_slice(&MAGIC);
        b[4..6].copy_from_slice(&VERSION.to_le_bytes());
        b[6..8].copy_from_slice(&(DATAGRAM_LEN as u16).to_le_bytes());
        b[8..12].copy_from_slice(&self.seq.to_le_bytes());
        b[12..14].copy_from_slice(&self.state_seq.to_le_bytes());
        b[14] = self.cycle;
        b[15] = self.flags;
        b[16..24].copy_from_slice(&self.time.to_le_bytes());
        for (i, v) in self.floats().iter().enumerate() {
            b[24 + 4 * i..28 + 4 * i].copy_from_slice(&v.to_le_bytes());
        }
        b[104..106].copy_from_slice(&self.faults.to_le_bytes());
        b[106..108].copy_from_slice(&self.alarms.to_le_bytes());
        b[108] = self.mode;
        b[109] = self.cpu_load;
        b[110..112].copy_from_slice(&self.out_of_range.to_le_bytes());
        b
    }

    /// Parses a datagram; accepts longer datagrams of the same major version (appended fields).
    pub fn from_bytes(b: &[u8]) -> Result<Self, DatagramError> {
        if b.len() < DATAGRAM_LEN {
            return Err(DatagramError::Short(b.len()));
        }
        if b[0..4] != MAGIC {
            return Err(DatagramError::Magic);
        }
        let ver = u16::from_le_bytes([b[4], b[5]]);
        if ver != VERSION {
            return Err(DatagramError::Version(ver));
        }
        let f = |i: usize| {
            let o = 24 + 4 * i;
            f32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
        };
        let mut t = [0u8; 8];
        t.copy_from_slice(&b[16..24]);
        Ok(Self {
            seq: u32::from_le_bytes([b[8], b[9], b[10], b[11]]),
            state_seq: u16::from_le_bytes([b[12], b[13]]),
            cycle: b[14],
            flags: b[15],
            time: f64::from_le_bytes(t),
            trolley_x: f(0),
            trolley_xd: f(1),
            gantry_y: f(2),
            gantry_yd: f(3),
            hoist_l: f(4),
            hoist_ld: f(5),
            tension: f(6),
            phi: f(7),
            phid: f(8),
            theta: f(9),
            thetad: f(10),
            payload_x: f(11),
            payload_y: f(12),
            payload_z: f(13),
            cyl_cmd: f(14),
            cyl_pos: f(15),
            cue_acc: f(16),
            lever_hoist: f(17),
            lever_trolley: f(18),
            lever_gantry: f(19),
            faults: u16::from_le_bytes([b[104], b[105]]),
            alarms: u16::from_le_bytes([b[106], b[107]]),
            mode: b[108],
            cpu_load: b[109],
            out_of_range: u16::from_le_bytes([b[110], b[111]]),
        })
    }

    fn floats(&self) -> [f32; 20] {
        [
            self.trolley_x,
            self.trolley_xd,
            self.gantry_y,
            self.gantry_yd,
            self.hoist_l,
            self.hoist_ld,
            self.tension,
            self.phi,
            self.phid,
            self.theta,
            self.thetad,
            self.payload_x,
            self.payload_y,
            self.payload_z,
            self.cyl_cmd,
            self.cyl_pos,
            self.cue_acc,
            self.lever_hoist,
            self.lever_trolley,
            self.lever_gantry,
        ]
    }

    /// One JSON object (for `--json`).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }
}

/// Counters of everything the bridge saw; nothing is dropped silently.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Stats {
    /// Frames seen.
    pub frames: u64,
    /// Frames decoded and used.
    pub decoded: u64,
    /// IDs not in the DBC.
    pub unknown_id: u64,
    /// Known ID, wrong length (truncated or padded).
    pub wrong_length: u64,
    /// Values the DBC does not define.
    pub invalid_value: u64,
    /// Decoded values outside their DBC range (the frame is used, the value clamped).
    pub out_of_range: u64,
    /// Host → cab frames from another sender with a bad CRC.
    pub bad_crc: u64,
    /// Host → cab frames with repeated or skipped counters.
    pub bad_counter: u64,
    /// Snapshots sent with some state frames of their cycle missing.
    pub incomplete_cycles: u64,
    /// Datagrams produced.
    pub datagrams: u64,
}

/// Why a frame was not used (the caller reports it).
#[derive(Debug, Clone, PartialEq)]
pub enum FrameIssue {
    /// Decode failed.
    Decode(DecodeError),
    /// Host → cab frame failed its E2E check.
    E2e(u16, RxError),
}

impl std::fmt::Display for FrameIssue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Decode(e) => write!(f, "{e}"),
            Self::E2e(id, e) => write!(f, "ID 0x{id:03X}: rejected by E2E check: {e:?}"),
        }
    }
}

/// The mirror of the cab's state.
#[derive(Debug, Clone)]
pub struct Mirror {
    /// Current snapshot being filled.
    pub state: VisualState,
    /// Counters.
    pub stats: Stats,
    /// Latest spreader state and move score (not in the datagram's fixed part).
    pub spreader: Option<SpreaderState>,
    #[allow(missing_docs)]
    pub last_score: Option<MoveScore>,
    #[allow(missing_docs)]
    pub timing: Option<CtrlTiming>,
    /// Latest status (its `state_seq` is what the host's heartbeat echoes), lever echo and
    /// instructor command (the last one that passed its CRC and counter checks): what the
    /// station shows beyond the datagram.
    pub status: Option<CtrlStatus>,
    #[allow(missing_docs)]
    pub levers: Option<LeverEcho>,
    #[allow(missing_docs)]
    pub instructor: Option<InstructorCmd>,
    seen: u8,
    cycle: Option<u8>,
    hb_guard: RxGuard,
    cmd_guard: RxGuard,
}

impl Default for Mirror {
    fn default() -> Self {
        Self::new()
    }
}

impl Mirror {
    /// Empty mirror.
    pub fn new() -> Self {
        Self {
            state: VisualState::default(),
            stats: Stats::default(),
            spreader: None,
            last_score: None,
            timing: None,
            status: None,
            levers: None,
            instructor: None,
            seen: 0,
            cycle: None,
            hb_guard: RxGuard::for_msg::<HostHeartbeat>(),
            cmd_guard: RxGuard::for_msg::<InstructorCmd>(),
        }
    }

    /// The latest `CtrlStatus` received, if any.
    pub fn last_status(&self) -> Option<&CtrlStatus> {
        self.status.as_ref()
    }

    /// Feeds one frame received at `time`. Returns the decoded message (or why it was not
    /// used) and a snapshot when one is complete (or superseded by a newer cycle). The
    /// message is as decoded; its values outside their DBC range (see [`crate::range`]) are
    /// counted and go into the snapshot clamped, with the frame's [`RANGE_SOURCES`] bit set.
    pub fn on_frame(&mut self, time: f64, frame: &Frame) -> (Result<Msg, FrameIssue>, Option<VisualState>) {
        self.stats.frames += 1;
        // Protected host frames are checked before decoding: a corrupted payload may hold
        // any value, so the CRC verdict is the one to report.
        let guard = match frame.id {
            HostHeartbeat::ID => Some(&mut self.hb_guard),
            InstructorCmd::ID => Some(&mut self.cmd_guard),
            _ => None,
        };
        if let Some(g) = guard {
            if let Err(e) = g.check(frame) {
                match e {
                    RxError::BadCrc => self.stats.bad_crc += 1,
                    RxError::RepeatedCounter | RxError::SkippedCounter { .. } => self.stats.bad_counter += 1,
                    RxError::WrongLength | RxError::WrongId => self.stats.wrong_length += 1,
                }
                return (Err(FrameIssue::E2e(frame.id, e)), None);
            }
        }
        let msg = match decode_any(frame) {
            Ok(m) => m,
            Err(e) => {
                match e {
                    DecodeError::UnknownId(_) | DecodeError::WrongId { .. } => self.stats.unknown_id += 1,
                    DecodeError::WrongLength { .. } => self.stats.wrong_length += 1,
                    DecodeError::InvalidValue { .. } => self.stats.invalid_value += 1,
                }
                return (Err(FrameIssue::Decode(e)), None);
            }
        };
        self.stats.decoded += 1;
        let mut out = None;
        if let Some(c) = cycle_of(&msg) {
            if self.cycle.is_some_and(|cur| cur != c) && self.seen != 0 {
                self.stats.incomplete_cycles += 1;
                out = Some(self.emit(false));
            }
            self.cycle = Some(c);
            self.state.cycle = c;
            if let Some(i) = CYCLE_FRAMES.iter().position(|&id| id == frame.id) {
                self.seen |= 1 << i;
            }
        }
        self.state.time = time;
        let bad = range::violations(&msg).len();
        self.stats.out_of_range += bad as u64;
        if let Some(i) = RANGE_SOURCES.iter().position(|&id| id == frame.id) {
            if bad > 0 {
                self.state.out_of_range |= 1 << i;
            } else {
                self.state.out_of_range &= !(1 << i);
            }
        }
        self.apply(&if bad > 0 { range::clamp(&msg) } else { msg });
        if self.seen == (1 << CYCLE_FRAMES.len()) - 1 {
            out = Some(self.emit(true));
        }
        (Ok(msg), out)
    }

    fn emit(&mut self, complete: bool) -> VisualState {
        let mut s = self.state;
        if complete {
            s.flags |= flags::COMPLETE;
        } else {
            s.flags &= !flags::COMPLETE;
        }
        self.state.seq = self.state.seq.wrapping_add(1);
        self.seen = 0;
        self.stats.datagrams += 1;
        s
    }

    fn apply(&mut self, msg: &Msg) {
        let s = &mut self.state;
        let set = |flags: &mut u8, bit: u8, on: bool| {
            if on {
                *flags |= bit
            } else {
                *flags &= !bit
            }
        };
        match *msg {
            Msg::TrolleyState(m) => (s.trolley_x, s.trolley_xd) = (m.x, m.xd),
            Msg::GantryState(m) => (s.gantry_y, s.gantry_yd) = (m.y, m.yd),
            Msg::HoistState(m) => (s.hoist_l, s.hoist_ld, s.tension) = (m.l, m.ld, m.tension),
            Msg::SwingState(m) => (s.phi, s.phid, s.theta, s.thetad) = (m.phi, m.phid, m.theta, m.thetad),
            Msg::PayloadPos(m) => (s.payload_x, s.payload_y, s.payload_z) = (m.x, m.y, m.z),
            Msg::CylinderState(m) => (s.cyl_cmd, s.cyl_pos, s.cue_acc) = (m.cmd, m.pos, m.cue_acc),
            Msg::LeverEcho(m) => {
                (s.lever_hoist, s.lever_trolley, s.lever_gantry) = (m.hoist, m.trolley, m.gantry);
                set(&mut s.flags, flags::ESTOP, m.e_stop);
                self.levers = Some(m);
            }
            Msg::CtrlStatus(m) => {
                s.state_seq = m.state_seq;
                s.faults = m.faults;
                s.alarms = m.alarms;
                s.mode = m.mode as u8;
                s.cpu_load = (m.cpu_load + 0.5).clamp(0.0, 255.0) as u8;
                set(&mut s.flags, flags::FROZEN, m.frozen);
                set(&mut s.flags, flags::HOST_OK, m.host_ok);
                self.status = Some(m);
            }
            Msg::SpreaderState(m) => {
                set(&mut s.flags, flags::LANDED, m.landed);
                set(&mut s.flags, flags::ALIGNED, m.aligned);
                set(&mut s.flags, flags::LOCKED, m.locked);
                set(&mut s.flags, flags::COLLISION, m.collision);
                self.spreader = Some(m);
            }
            Msg::MoveScore(m) => self.last_score = Some(m),
            Msg::CtrlTiming(m) => self.timing = Some(m),
            Msg::InstructorCmd(m) => self.instructor = Some(m),
            Msg::HostHeartbeat(_) => {}
        }
    }
}

/// Frames of one complete state cycle, as the firmware would send them (used by tests and
/// by `host-bridge demo-log`).
pub fn cycle_frames(cycle: u8, t: f32) -> Vec<Frame> {
    let phi = 0.08 * (0.7 * t).sin();
    let theta = 0.03 * (0.7 * t).cos();
    let cyc = cycle & 0x0F;
    vec![
        CtrlStatus {
            mode: CtrlMode::Running,
            cpu_load: 37.5,
            host_ok: true,
            state_seq: u16::from(cycle),
            ..Default::default()
        }
        .encode(),
        TrolleyState { x: 20.0 + t, xd: 1.0, xd_ref: 1.0, brake_open: true, cycle: cyc }.encode(),
        GantryState { y: -3.25, cycle: cyc, ..Default::default() }.encode(),
        HoistState {
            l: 25.0,
            ld: -0.2,
            tension: 390_000.0 + 20_000.0 * phi,
            cycle: cyc,
            ..Default::default()
        }
        .encode(),
        SwingState {
            phi,
            phid: 0.056 * (0.7 * t).cos(),
            theta,
            thetad: -0.021 * (0.7 * t).sin(),
            cycle: cyc,
        }
        .encode(),
        PayloadPos { x: 22.0 + t, y: -3.25, z: 10.5, cycle: cyc }.encode(),
        CylinderState {
            cmd: 0.02 * (6.0 * t).sin(),
            pos: 0.019 * (6.0 * t - 0.3).sin(),
            cue_acc: 0.7 * (6.0 * t).sin(),
            servo_enable: true,
            servo_ready: true,
            homed: true,
            cycle: cyc,
            ..Default::default()
        }
        .encode(),
        LeverEcho { hoist: -0.2, trolley: 0.5, key: true, zero_ok: true, cycle: cyc, ..Default::default() }
            .encode(),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn datagram_layout_round_trips_and_is_little_endian() {
        let s = VisualState {
            seq: 0x0102_0304,
            state_seq: 0xBEEF,
            cycle: 3,
            flags: flags::COMPLETE | flags::LOCKED,
            time: 1.5,
            phi: 0.25,
            lever_gantry: -1.0,
            faults: 0x1234,
            mode: 3,
            cpu_load: 40,
            ..Default::default()
        };
        let b = s.to_bytes();
        assert_eq!(&b[0..8], b"CRNS\x01\x00\x70\x00");
        assert_eq!(&b[8..12], &[4, 3, 2, 1]);
        assert_eq!(&b[16..24], &1.5f64.to_le_bytes());
        assert_eq!(&b[52..56], &0.25f32.to_le_bytes()); // phi at offset 52
        assert_eq!(&b[100..104], &(-1.0f32).to_le_bytes()); // lever_gantry at 100
        assert_eq!(&b[104..106], &[0x34, 0x12]);
        assert_eq!(VisualState::from_bytes(&b), Ok(s));
        assert_eq!(VisualState::from_bytes(&b[..100]), Err(DatagramError::Short(100)));
        let mut bad = b;
        bad[4] = 2;
        assert_eq!(VisualState::from_bytes(&bad), Err(DatagramError::Version(2)));
        bad[0] = b'X';
        assert_eq!(VisualState::from_bytes(&bad), Err(DatagramError::Magic));
    }

    #[test]
    fn one_snapshot_per_complete_cycle_with_decoded_values() {
        let mut m = Mirror::new();
        let mut snaps = Vec::new();
        for c in 0..5u8 {
            for f in cycle_frames(c, f32::from(c) * 0.01) {
                let (r, s) = m.on_frame(f64::from(c) * 0.01, &f);
                assert!(r.is_ok());
                snaps.extend(s);
            }
        }
        assert_eq!(snaps.len(), 5);
        let last = snaps[4];
        assert_eq!((last.seq, last.cycle, last.state_seq), (4, 4, 4));
        assert!(last.flags & flags::COMPLETE != 0 && last.flags & flags::HOST_OK != 0);
        assert!((last.trolley_x - 20.04).abs() < 1e-3);
        assert!((last.tension - 390_000.0 - 20_000.0 * last.phi).abs() <= 100.0);
        assert_eq!(m.stats.incomplete_cycles, 0);
    }

    #[test]
    fn lost_frame_gives_incomplete_snapshot_and_bad_frames_are_counted() {
        let mut m = Mirror::new();
        let mut out = Vec::new();
        let mut c0 = cycle_frames(0, 0.0);
        c0.remove(4); // SwingState lost
        for f in c0.iter().chain(cycle_frames(1, 0.01).iter()) {
            out.extend(m.on_frame(0.0, f).1);
        }
        assert_eq!(out.len(), 2);
        assert_eq!(out[0].flags & flags::COMPLETE, 0);
        assert_eq!(out[1].flags & flags::COMPLETE, flags::COMPLETE);
        assert_eq!(m.stats.incomplete_cycles, 1);

        let unknown = Frame { id: 0x7FF, len: 8, data: [0; 8] };
        assert!(matches!(
            m.on_frame(0.0, &unknown).0,
            Err(FrameIssue::Decode(DecodeError::UnknownId(0x7FF)))
        ));
        let mut trunc = SwingState::default().encode();
        trunc.len = 5;
        assert!(m.on_frame(0.0, &trunc).0.is_err());
        let mut hb = TxCounter::new().encode(&HostHeartbeat::default());
        hb.data[0] ^= 0xFF;
        assert!(matches!(m.on_frame(0.0, &hb).0, Err(FrameIssue::E2e(0x010, RxError::BadCrc))));
        assert_eq!((m.stats.unknown_id, m.stats.wrong_length, m.stats.bad_crc), (1, 1, 1));
    }

    /// A cab frame with a spare bit of its assist set (a cab that knows an assist this host
    /// does not) is malformed: counted as an invalid value, and the host keeps what the last
    /// good frame said.
    #[test]
    fn a_spare_assist_bit_in_a_cab_frame_is_rejected_and_counted() {
        let mut m = Mirror::new();
        let sway = assist_bits([true, false, false]);
        let good = CtrlStatus { assists: sway, ..Default::default() }.encode();
        assert!(m.on_frame(0.0, &good).0.is_ok());
        let score = MoveScore { assists: sway, ..Default::default() };
        assert!(m.on_frame(0.0, &score.encode()).0.is_ok());
        for (f, info) in [(good, &CtrlStatus::SIGNALS), (score.encode(), &MoveScore::SIGNALS)] {
            let set = info.iter().find(|s| !s.bits.is_empty()).unwrap();
            let spare = usize::from(set.start) + set.bits.len();
            let mut bad = f;
            bad.data = (u64::from_le_bytes(f.data) | 1 << spare).to_le_bytes();
            assert!(matches!(
                m.on_frame(0.0, &bad).0,
                Err(FrameIssue::Decode(DecodeError::InvalidValue { .. }))
            ));
        }
        assert_eq!(m.stats.invalid_value, 2);
        assert_eq!(m.status.map(|s| s.assists), Some(sway), "the status of the last good frame");
        assert_eq!(m.last_score.map(|s| s.assists), Some(sway), "the score of the last good frame");
    }

    #[test]
    fn out_of_range_values_reach_the_visual_pc_clamped_and_flagged() {
        let mut m = Mirror::new();
        let mut frames = cycle_frames(0, 0.0);
        let lever = frames.len() - 1;
        frames[lever].data[0] = 0xF8; // LeverEcho.hoist raw 2040 = 2.04, DBC range -1..1
        frames[lever].data[1] = (frames[lever].data[1] & 0xF0) | 0x07;
        let mut snaps = Vec::new();
        for f in &frames {
            let (r, s) = m.on_frame(0.0, f);
            if f.id == LeverEcho::ID {
                let Ok(Msg::LeverEcho(wire)) = r else { panic!("{r:?}") };
                assert!((wire.hoist - 2.04).abs() < 1e-3, "the caller sees the value as decoded");
            }
            snaps.extend(s);
        }
        let s = snaps[0];
        assert_eq!(s.lever_hoist, 1.0, "clamped to the top of the DBC range");
        assert_eq!(s.out_of_range, 1 << 6, "LeverEcho is RANGE_SOURCES[6]");
        assert_eq!(RANGE_SOURCES[6], LeverEcho::ID);
        assert_eq!(m.stats.out_of_range, 1);
        assert_eq!(&s.to_bytes()[110..112], &[0x40, 0]);
        assert_eq!(VisualState::from_bytes(&s.to_bytes()).unwrap().out_of_range, 1 << 6);
        assert!(s.to_json().contains("\"out_of_range\":64"), "{}", s.to_json());

        // The next good LeverEcho clears the bit; a good snapshot's JSON has no such field.
        let mut snaps = Vec::new();
        for f in cycle_frames(1, 0.01) {
            snaps.extend(m.on_frame(0.01, &f).1);
        }
        assert_eq!(snaps[0].out_of_range, 0);
        assert!(!snaps[0].to_json().contains("out_of_range"));
        assert_eq!(&snaps[0].to_bytes()[110..112], &[0, 0]);
    }
}
