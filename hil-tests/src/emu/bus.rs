//! The CAN bus between the cab and the host, as the cab's bxCAN sees it: three transmit
//! mailboxes sent by identifier, two 3-deep receive FIFOs with overrun, a 500 kbit/s wire
//! where every frame takes its stuffed bit length and the lowest pending identifier wins
//! arbitration whichever node sends it, error frames with the transmit error counter and
//! bus-off, and injected loss, corruption, delay, bus-off and a flooding node.

use embedded_can::ErrorKind;
use model_core::Rng;
use protocol::{Frame, BITRATE};
use std::cell::RefCell;
use std::collections::VecDeque;
use std::rc::Rc;

/// Bit time \[µs\].
pub const BIT_US: u64 = 1_000_000 / BITRATE as u64;
/// bxCAN: three transmit mailboxes.
pub const MAILBOXES: usize = 3;
/// bxCAN: two receive FIFOs ...
pub const RX_FIFOS: usize = 2;
/// ... of three frames each.
pub const FIFO_DEPTH: usize = 3;
/// Transmit error counter step per error and its bus-off threshold (ISO 11898-1).
pub const TEC_ERROR: u32 = 8;
/// Above this the node goes bus-off.
pub const TEC_BUS_OFF: u32 = 255;
/// Bus-off recovery: this many sequences of 11 recessive bits.
pub const RECOVERY_SEQUENCES: u32 = 128;
/// Error flag (6) + error delimiter (8) + intermission (3) \[bits\].
pub const ERROR_FRAME_BITS: u64 = 17;

pub use protocol::frame_bits;

/// Wire time of `f` \[µs\].
pub fn frame_us(f: &Frame) -> u64 {
    u64::from(frame_bits(f)) * BIT_US
}

/// Injected bus faults (probabilities per frame).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BusFaults {
    /// Cab → host frames lost (at the host's receiver).
    pub loss_to_host: f32,
    /// Host → cab frames lost (at the cab's receiver).
    pub loss_to_cab: f32,
    /// Cab → host frames with one bit flipped that the CAN CRC missed.
    pub corrupt_to_host: f32,
    /// Host → cab frames with one bit flipped that the CAN CRC missed.
    pub corrupt_to_cab: f32,
    /// Time a frame waits in its node before it may arbitrate \[µs\]: the mailboxes stay
    /// taken meanwhile, so a long delay backs up the cab's transmit queue.
    pub delay_us: u64,
    /// The cab's transceiver is held off the bus: bus-off while set, then the standard
    /// recovery.
    pub bus_off: bool,
    /// Probability that a cab transmission ends in an error frame (TEC += 8, retransmitted).
    pub tx_error: f32,
}

/// A node that sends garbage at one identifier.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Flood {
    /// Identifier.
    pub id: u16,
    /// Data length 0…8.
    pub len: u8,
    /// Active from … until \[µs\].
    pub from_us: u64,
    pub until_us: u64,
    /// Least time between its frames' starts \[µs\]; 0: back to back.
    pub period_us: u64,
}

/// What the bus did (nothing disappears without a count).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BusStats {
    /// Frames the cab put in a mailbox.
    pub cab_tx: u64,
    /// Transmit attempts refused (mailboxes full of frames of higher priority).
    pub cab_tx_busy: u64,
    /// Waiting frames the cab withdrew from its mailboxes (superseded after a bus-off).
    pub cab_tx_withdrawn: u64,
    /// Pending frames taken back out of a mailbox for a higher-priority one.
    pub cab_tx_aborted: u64,
    /// Cab frames that reached the host.
    pub to_host: u64,
    /// Cab frames lost by injection.
    pub lost_to_host: u64,
    /// Cab frames corrupted by injection.
    pub corrupted_to_host: u64,
    /// Frames the host sent.
    pub host_tx: u64,
    /// Host frames that reached the cab's FIFO.
    pub to_cab: u64,
    /// Host frames lost by injection.
    pub lost_to_cab: u64,
    /// Host frames corrupted by injection.
    pub corrupted_to_cab: u64,
    /// Host and flood frames the cab missed while bus-off.
    pub lost_bus_off: u64,
    /// Frames lost to a full receive FIFO.
    pub rx_overflow: u64,
    /// Frames the flooding node put on the wire.
    pub flood_tx: u64,
    /// Error frames after a cab transmission.
    pub error_frames: u64,
    /// Times the cab went bus-off.
    pub bus_off_events: u64,
    /// Highest transmit error counter reached.
    pub tec_max: u32,
    /// Wire time carrying frames or error frames \[µs\].
    pub busy_us: u64,
}

#[derive(Debug, Clone, Copy)]
struct Pending {
    ready: u64,
    frame: Frame,
}

#[derive(Debug, Default)]
struct Fifo {
    frames: VecDeque<Frame>,
    overrun: bool,
}

#[derive(Debug)]
struct Inner {
    /// The wire is idle from here on [µs].
    wire: u64,
    /// Time the cab's tick hands frames to its mailboxes [µs].
    cab_now: u64,
    mailboxes: Vec<Pending>,
    host_q: VecDeque<Pending>,
    flood: Option<Flood>,
    flood_next: u64,
    fifo: [Fifo; RX_FIFOS],
    /// RFLM: a full FIFO keeps its frames and drops the new one; clear (the reset value,
    /// and what the board leaves), the new frame overwrites the last one stored.
    fifo_lock: bool,
    /// The cab's receive calls, and those that returned a frame (the clock charges them).
    cab_polls: u64,
    cab_reads: u64,
    tec: u32,
    bus_off: bool,
    /// Went bus-off since the cab's CAN driver last asked.
    bus_off_since_asked: bool,
    recessive_bits: u64,
    faults: BusFaults,
    stats: BusStats,
    rng: Rng,
    log: Option<Vec<(u64, Frame)>>,
}

/// Shared handle: the harness side of the bus.
#[derive(Clone, Debug)]
pub struct Bus(Rc<RefCell<Inner>>);

#[derive(Clone, Copy)]
enum Sender {
    Cab(usize),
    Host,
    Flood,
}

impl Bus {
    /// An idle, healthy bus; `seed` drives the fault draws.
    pub fn new(seed: u64) -> Bus {
        Bus(Rc::new(RefCell::new(Inner {
            wire: 0,
            cab_now: 0,
            mailboxes: Vec::with_capacity(MAILBOXES),
            host_q: VecDeque::new(),
            flood: None,
            flood_next: 0,
            fifo: Default::default(),
            fifo_lock: false,
            cab_polls: 0,
            cab_reads: 0,
            tec: 0,
            bus_off: false,
            bus_off_since_asked: false,
            recessive_bits: 0,
            faults: BusFaults::default(),
            stats: BusStats::default(),
            rng: Rng::new(seed ^ 0xCA4B),
            log: None,
        })))
    }
    /// Keeps every frame on the wire with its start time \[µs\] (for candump logs).
    pub fn enable_log(&self) {
        self.0.borrow_mut().log.get_or_insert_with(Vec::new);
    }
    /// Takes the wire log so far.
    pub fn take_log(&self) -> Vec<(u64, Frame)> {
        self.0.borrow_mut().log.as_mut().map(std::mem::take).unwrap_or_default()
    }
    /// Sets the injected faults.
    pub fn set_faults(&self, f: BusFaults) {
        let mut s = self.0.borrow_mut();
        s.faults = f;
        if f.bus_off && !s.bus_off {
            s.go_bus_off();
        }
    }
    /// The injected faults.
    pub fn faults(&self) -> BusFaults {
        self.0.borrow().faults
    }
    /// Starts a flooding node (replaces any other).
    pub fn set_flood(&self, f: Option<Flood>) {
        let mut s = self.0.borrow_mut();
        s.flood_next = f.map_or(0, |f| f.from_us);
        s.flood = f;
    }
    /// RFLM (see the field): true keeps the stored frames on overrun.
    pub fn set_fifo_lock(&self, on: bool) {
        self.0.borrow_mut().fifo_lock = on;
    }
    /// Counters.
    pub fn stats(&self) -> BusStats {
        self.0.borrow().stats
    }
    /// The cab's transmit error counter.
    pub fn tec(&self) -> u32 {
        self.0.borrow().tec
    }
    /// The cab's controller is bus-off.
    pub fn is_bus_off(&self) -> bool {
        self.0.borrow().bus_off
    }
    /// Frames waiting in the cab's mailboxes.
    pub fn cab_pending(&self) -> usize {
        self.0.borrow().mailboxes.len()
    }
    /// The cab's (transmit requests, receive calls, frames received) so far.
    pub fn cab_work(&self) -> (u64, u64, u64) {
        let s = self.0.borrow();
        (s.stats.cab_tx + s.stats.cab_tx_busy, s.cab_polls, s.cab_reads)
    }
    /// The time the cab's next transmit requests are made \[µs\].
    pub fn set_cab_time(&self, us: u64) {
        self.0.borrow_mut().cab_now = us;
    }
    /// The host sends `f` at time `now` \[µs\] (its queue is sent in order).
    pub fn host_send(&self, now: u64, f: Frame) {
        let mut s = self.0.borrow_mut();
        s.stats.host_tx += 1;
        let ready = now + s.faults.delay_us;
        s.host_q.push_back(Pending { ready, frame: f });
    }

    /// Runs the wire up to `until` \[µs\]: whenever it is idle, the lowest identifier among
    /// the frames pending then (the cab's mailboxes, the host's next frame, the flooding
    /// node's) wins and takes its stuffed bit time. Cab frames received by the host are
    /// appended to `to_host` with the time their last bit was on the wire.
    pub fn advance(&self, until: u64, to_host: &mut Vec<(u64, Frame)>) {
        let mut guard = self.0.borrow_mut();
        let s = &mut *guard;
        while s.wire < until {
            let t = s.wire;
            let Some((sender, frame)) = s.arbitrate(t) else {
                let next = s.next_ready(t).unwrap_or(until).min(until).max(t + BIT_US);
                if s.bus_off {
                    s.count_recessive((next - t) / BIT_US);
                }
                s.wire = next;
                continue;
            };
            let bits = u64::from(frame_bits(&frame));
            if let Sender::Cab(i) = sender {
                if s.rng.unit() < s.faults.tx_error {
                    // An error somewhere in the frame, then the error frame; retransmitted.
                    let at = 1 + u64::from(s.rng.next_u32()) % bits;
                    s.wire = t + (at + ERROR_FRAME_BITS) * BIT_US;
                    s.stats.busy_us += (at + ERROR_FRAME_BITS) * BIT_US;
                    s.stats.error_frames += 1;
                    s.tec += TEC_ERROR;
                    s.stats.tec_max = s.stats.tec_max.max(s.tec);
                    if s.tec > TEC_BUS_OFF {
                        s.go_bus_off();
                    }
                    continue;
                }
                s.mailboxes.remove(i);
                s.tec = s.tec.saturating_sub(1);
            }
            let end = t + bits * BIT_US;
            s.wire = end;
            s.stats.busy_us += bits * BIT_US;
            match sender {
                Sender::Cab(_) => s.deliver_to_host(t, end, frame, to_host),
                Sender::Host => {
                    s.host_q.pop_front();
                    s.log_frame(t, frame);
                    s.deliver_to_cab(frame, true);
                }
                Sender::Flood => {
                    s.stats.flood_tx += 1;
                    s.log_frame(t, frame);
                    s.deliver_to_cab(frame, false);
                }
            }
        }
    }
}

impl Inner {
    fn arbitrate(&mut self, t: u64) -> Option<(Sender, Frame)> {
        let mut best: Option<(Sender, Frame)> = None;
        let consider = |who: Sender, f: Frame, best: &mut Option<(Sender, Frame)>| {
            if best.as_ref().is_none_or(|(_, b)| f.id < b.id) {
                *best = Some((who, f));
            }
        };
        if !self.bus_off {
            for (i, m) in self.mailboxes.iter().enumerate() {
                if m.ready <= t {
                    consider(Sender::Cab(i), m.frame, &mut best);
                }
            }
        }
        if let Some(h) = self.host_q.front() {
            if h.ready <= t {
                consider(Sender::Host, h.frame, &mut best);
            }
        }
        if let Some(fl) = self.flood {
            if t >= fl.from_us && t < fl.until_us && self.flood_next <= t {
                let mut data = [0u8; 8];
                for d in data.iter_mut().take(usize::from(fl.len)) {
                    *d = self.rng.next_u32() as u8;
                }
                let f = Frame { id: fl.id, len: fl.len.min(8), data };
                if best.as_ref().is_none_or(|(_, b)| f.id < b.id) {
                    self.flood_next = t + fl.period_us;
                    best = Some((Sender::Flood, f));
                }
            }
        }
        best
    }

    fn next_ready(&self, t: u64) -> Option<u64> {
        let cab = self.mailboxes.iter().map(|m| m.ready).filter(|_| !self.bus_off);
        let host = self.host_q.front().map(|h| h.ready);
        let flood = self
            .flood
            .filter(|f| self.flood_next.max(f.from_us) < f.until_us)
            .map(|f| self.flood_next.max(f.from_us));
        cab.chain(host).chain(flood).filter(|r| *r > t).min()
    }

    fn go_bus_off(&mut self) {
        self.bus_off = true;
        self.bus_off_since_asked = true;
        self.recessive_bits = 0;
        self.stats.bus_off_events += 1;
    }

    /// Bus-off recovery counts recessive bits in sequences of 11 (every frame ends with one).
    fn count_recessive(&mut self, bits: u64) {
        if self.faults.bus_off {
            return;
        }
        self.recessive_bits += bits;
        if self.recessive_bits >= u64::from(RECOVERY_SEQUENCES) * 11 {
            self.bus_off = false;
            self.tec = 0;
        }
    }

    fn log_frame(&mut self, t: u64, f: Frame) {
        if let Some(l) = self.log.as_mut() {
            l.push((t, f));
        }
    }

    fn deliver_to_host(&mut self, start: u64, end: u64, mut f: Frame, to_host: &mut Vec<(u64, Frame)>) {
        let fl = self.faults;
        if self.rng.unit() < fl.loss_to_host {
            self.stats.lost_to_host += 1;
            return;
        }
        if self.rng.unit() < fl.corrupt_to_host {
            flip_bit(&mut self.rng, &mut f);
            self.stats.corrupted_to_host += 1;
        }
        self.log_frame(start, f);
        to_host.push((end, f));
        self.stats.to_host += 1;
    }

    fn deliver_to_cab(&mut self, mut f: Frame, from_host: bool) {
        if self.bus_off {
            self.stats.lost_bus_off += 1;
            self.count_recessive(11);
            return;
        }
        if from_host {
            if self.rng.unit() < self.faults.loss_to_cab {
                self.stats.lost_to_cab += 1;
                return;
            }
            if self.rng.unit() < self.faults.corrupt_to_cab {
                flip_bit(&mut self.rng, &mut f);
                self.stats.corrupted_to_cab += 1;
            }
        }
        // The board's only filter bank sends every frame to FIFO 0.
        let fifo = &mut self.fifo[0];
        if fifo.frames.len() >= FIFO_DEPTH {
            fifo.overrun = true;
            self.stats.rx_overflow += 1;
            if !self.fifo_lock {
                fifo.frames.pop_back();
                fifo.frames.push_back(f);
            }
            return;
        }
        fifo.frames.push_back(f);
        if from_host {
            self.stats.to_cab += 1;
        }
    }
}

fn flip_bit(rng: &mut Rng, f: &mut Frame) {
    let bits = u32::from(f.len.clamp(1, 8)) * 8;
    let b = (rng.next_u32() % bits) as usize;
    if let Some(byte) = f.data.get_mut(b / 8) {
        *byte ^= 1 << (b % 8);
    }
}

trait Unit {
    fn unit(&mut self) -> f32;
}
impl Unit for Rng {
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 / (1u32 << 24) as f32
    }
}

impl firmware::io::TxAbort for Can {
    fn was_bus_off(&mut self) -> bool {
        let mut s = self.0 .0.borrow_mut();
        let was = s.bus_off || s.bus_off_since_asked;
        s.bus_off_since_asked = false;
        was
    }
    /// As bxCAN's abort request: the waiting frames leave their mailboxes unsent.
    fn abort_waiting(&mut self, stale: fn(u16) -> bool) -> u32 {
        let mut s = self.0 .0.borrow_mut();
        let before = s.mailboxes.len();
        s.mailboxes.retain(|m| !stale(m.frame.id));
        let n = (before - s.mailboxes.len()) as u32;
        s.stats.cab_tx_withdrawn += u64::from(n);
        n
    }
}

/// The cab's CAN controller (bxCAN as the `bxcan` crate drives it).
#[derive(Debug)]
pub struct Can(pub Bus);

impl embedded_can::nb::Can for Can {
    type Frame = Frame;
    type Error = ErrorKind;
    /// As the `bxcan` crate does: with frames pending, a frame is taken only if its
    /// priority is above every pending one (the hardware sends equal identifiers in mailbox
    /// order, not in the order queued), into a free mailbox, or else in place of the lowest
    /// priority pending frame, which is handed back.
    fn transmit(&mut self, f: &Frame) -> nb::Result<Option<Frame>, ErrorKind> {
        let mut s = self.0 .0.borrow_mut();
        let ready = s.cab_now + s.faults.delay_us;
        let new = Pending { ready, frame: *f };
        if s.mailboxes.iter().any(|m| m.frame.id <= f.id) {
            s.stats.cab_tx_busy += 1;
            return Err(nb::Error::WouldBlock);
        }
        s.stats.cab_tx += 1;
        if s.mailboxes.len() < MAILBOXES {
            s.mailboxes.push(new);
            return Ok(None);
        }
        let lowest = s.mailboxes.iter().enumerate().max_by_key(|(_, m)| m.frame.id).map(|(i, _)| i);
        let Some(i) = lowest else { return Err(nb::Error::WouldBlock) };
        let old = std::mem::replace(&mut s.mailboxes[i], new);
        s.stats.cab_tx_aborted += 1;
        Ok(Some(old.frame))
    }
    /// FIFO 0 then FIFO 1; an overrun is reported once, then the frames kept are read.
    fn receive(&mut self) -> nb::Result<Frame, ErrorKind> {
        let mut guard = self.0 .0.borrow_mut();
        let s = &mut *guard;
        s.cab_polls += 1;
        for fifo in s.fifo.iter_mut() {
            if fifo.overrun {
                fifo.overrun = false;
                return Err(nb::Error::Other(ErrorKind::Overrun));
            }
            if let Some(f) = fifo.frames.pop_front() {
                s.cab_reads += 1;
                return Ok(f);
            }
        }
        Err(nb::Error::WouldBlock)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use embedded_can::nb::Can as _;

    fn frame(id: u16, len: u8) -> Frame {
        Frame { id, len, data: [0x55; 8] }
    }

    #[test]
    fn frame_bits_match_the_bounds_of_a_classic_frame() {
        // 0 data bytes: 44 fixed bits + 3 IFS, plus stuffing; 8 bytes at most 135.
        let empty = frame_bits(&Frame { id: 0x7FF, len: 0, data: [0; 8] });
        assert!((47..=57).contains(&empty), "{empty}");
        let full = frame_bits(&Frame { id: 0, len: 8, data: [0; 8] });
        assert!(full > 111 && full <= 135, "{full}");
        assert_eq!(frame_us(&frame(0x80, 8)), u64::from(frame_bits(&frame(0x80, 8))) * 2);
    }

    #[test]
    fn lowest_id_wins_whichever_node_sends_it() {
        let bus = Bus::new(1);
        let mut can = Can(bus.clone());
        for id in [0x300, 0x200, 0x080] {
            can.transmit(&frame(id, 8)).unwrap();
        }
        bus.host_send(0, frame(0x100, 8));
        bus.host_send(0, frame(0x010, 2));
        let mut got = Vec::new();
        bus.advance(10_000, &mut got);
        // The cab's 0x080 beats the host's 0x100; the host's queue is sent in order, so its
        // 0x010 waits behind its 0x100, then beats the cab's 0x200.
        let cab: Vec<u16> = got.iter().map(|(_, f)| f.id).collect();
        assert_eq!(cab, [0x080, 0x200, 0x300]);
        let mut rx = Vec::new();
        while let Ok(f) = can.receive() {
            rx.push(f.id);
        }
        assert_eq!(rx, [0x100, 0x010]);
        // Back to back: each frame starts when the previous one's bits are done.
        let between = frame_us(&frame(0x100, 8)) + frame_us(&frame(0x010, 2)) + frame_us(&got[1].1);
        assert_eq!(got[1].0 - got[0].0, between);
    }

    #[test]
    fn only_frames_pending_when_the_bus_goes_idle_arbitrate() {
        let bus = Bus::new(1);
        let mut can = Can(bus.clone());
        can.transmit(&frame(0x300, 8)).unwrap();
        let mut got = Vec::new();
        bus.advance(1, &mut got);
        // 0x080 arrives while 0x300 is on the wire: it waits for the next arbitration.
        bus.set_cab_time(10);
        can.transmit(&frame(0x080, 8)).unwrap();
        bus.advance(10_000, &mut got);
        let ids: Vec<u16> = got.iter().map(|(_, f)| f.id).collect();
        assert_eq!(ids, [0x300, 0x080]);
    }

    #[test]
    fn a_high_id_flood_waits_a_low_id_flood_starves_the_cab() {
        for (id, cab_gets_through) in [(0x7F0, true), (0x008, false)] {
            let bus = Bus::new(1);
            let mut can = Can(bus.clone());
            bus.set_flood(Some(Flood { id, len: 8, from_us: 0, until_us: 1_000_000, period_us: 0 }));
            can.transmit(&frame(0x080, 8)).unwrap();
            let mut got = Vec::new();
            bus.advance(100_000, &mut got);
            assert_eq!(!got.is_empty(), cab_gets_through, "flood at {id:#x}");
            assert!(bus.stats().flood_tx > 300, "the flood fills the wire");
        }
    }

    #[test]
    fn mailboxes_take_only_higher_priority_and_hand_back_the_lowest_when_full() {
        let bus = Bus::new(1);
        let mut can = Can(bus.clone());
        for id in [0x300, 0x200, 0x100] {
            assert_eq!(can.transmit(&frame(id, 8)), Ok(None));
        }
        // Not above every pending frame (an equal ID could overtake): refused.
        assert_eq!(can.transmit(&frame(0x100, 8)), Err(nb::Error::WouldBlock));
        assert_eq!(can.transmit(&frame(0x400, 8)), Err(nb::Error::WouldBlock));
        assert_eq!(can.transmit(&frame(0x080, 8)), Ok(Some(frame(0x300, 8))));
        assert_eq!(bus.cab_pending(), MAILBOXES);
        let mut got = Vec::new();
        bus.advance(10_000, &mut got);
        let ids: Vec<u16> = got.iter().map(|(_, f)| f.id).collect();
        assert_eq!(ids, [0x080, 0x100, 0x200]);
    }

    #[test]
    fn fifo_overrun_reports_once_then_the_frames_with_the_newest_kept_last() {
        let bus = Bus::new(1);
        let mut can = Can(bus.clone());
        for id in 1..=4 {
            bus.host_send(0, frame(id, 0));
        }
        bus.advance(10_000, &mut Vec::new());
        assert_eq!(can.receive(), Err(nb::Error::Other(ErrorKind::Overrun)));
        let ids: Vec<u16> = std::iter::from_fn(|| can.receive().ok()).map(|f| f.id).collect();
        // RFLM clear: the 4th frame overwrote the 3rd.
        assert_eq!(ids, [1, 2, 4]);
        assert_eq!(can.receive(), Err(nb::Error::WouldBlock));
        assert_eq!(bus.stats().rx_overflow, 1);
        // RFLM set: the 4th frame is lost.
        bus.set_fifo_lock(true);
        for id in 1..=4 {
            bus.host_send(10_000, frame(id, 0));
        }
        bus.advance(20_000, &mut Vec::new());
        assert_eq!(can.receive(), Err(nb::Error::Other(ErrorKind::Overrun)));
        let ids: Vec<u16> = std::iter::from_fn(|| can.receive().ok()).map(|f| f.id).collect();
        assert_eq!(ids, [1, 2, 3]);
    }

    #[test]
    fn error_counter_climbs_by_8_falls_by_1_and_bus_off_past_255_then_recovers() {
        let bus = Bus::new(3);
        let mut can = Can(bus.clone());
        bus.set_faults(BusFaults { tx_error: 1.0, ..BusFaults::default() });
        can.transmit(&frame(0x080, 8)).unwrap();
        let mut got = Vec::new();
        // Each attempt: the error frame after some bits, then a retransmission.
        let mut t = 0;
        while !bus.is_bus_off() {
            t += 10;
            bus.advance(t, &mut got);
        }
        assert!(got.is_empty());
        assert_eq!(bus.stats().error_frames, 32, "TEC 8 × 32 = 256 > 255");
        assert_eq!(bus.stats().bus_off_events, 1);
        // The frame stays in its mailbox; after 128 × 11 recessive bits the cab is back.
        bus.set_faults(BusFaults::default());
        let off_at = t;
        while bus.is_bus_off() {
            t += 10;
            bus.advance(t, &mut got);
        }
        assert!(t + 10 - off_at >= 128 * 11 * BIT_US, "recovered after {} µs", t - off_at);
        assert_eq!(bus.tec(), 0);
        bus.advance(t + 1000, &mut got);
        assert_eq!(got.len(), 1);
        // A success takes one off the counter.
        bus.set_faults(BusFaults { tx_error: 1.0, ..BusFaults::default() });
        can.transmit(&frame(0x081, 8)).unwrap();
        bus.advance(t + 1000 + 10, &mut got);
        assert_eq!(bus.tec(), 8);
        bus.set_faults(BusFaults::default());
        bus.advance(t + 3000, &mut got);
        assert_eq!(bus.tec(), 7);
    }

    #[test]
    fn a_delay_keeps_the_mailboxes_taken() {
        let bus = Bus::new(1);
        let mut can = Can(bus.clone());
        bus.set_faults(BusFaults { delay_us: 200_000, ..BusFaults::default() });
        for id in [0x102, 0x101, 0x100] {
            can.transmit(&frame(id, 8)).unwrap();
        }
        bus.advance(100_000, &mut Vec::new());
        bus.set_cab_time(100_000);
        assert_eq!(can.transmit(&frame(0x0FF, 8)), Ok(Some(frame(0x102, 8))));
        let mut got = Vec::new();
        bus.advance(201_000, &mut got);
        assert_eq!(got.len(), 2, "the replacement waits its own delay");
        assert!(got[0].0 >= 200_000);
    }
}
