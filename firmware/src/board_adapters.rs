//! The board's arithmetic without the chip: ADC scaling, CAN frame conversion, the cycle
//! counter clock, the received-frame queue and what is logged on change. `src/bin/board.rs` only moves values between
//! these functions and the registers, so everything here is host-tested.
//!
//! The PWM duty for a cylinder command is `crate::cylinder`'s `duty`, used by the
//! controller through embedded-hal's `SetDutyCycle`.

use crate::Snapshot;
use core::sync::atomic::{AtomicU32, Ordering};
use embedded_can::Id;
use model_core::Axes;
use protocol::CtrlMode;

/// Full scale of the 12-bit ADC.
pub const ADC_FULL_SCALE: u16 = 4095;
/// Cylinder feedback span: 0…3.3 V is −60…+60 mm \[m\].
pub const FEEDBACK_SPAN_M: f32 = 0.120;
/// Core clock \[Hz\].
pub const CORE_HZ: u32 = 168_000_000;

/// One ADC1 scan: ranks 1–3 are the levers, rank 4 the cylinder feedback.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct AdcScan(pub [u16; 4]);

impl AdcScan {
    /// Before the first conversion: every channel at mid-scale.
    pub const MID: AdcScan = AdcScan([2048; 4]);

    /// The three lever counts (hoist, trolley, gantry), as the ADC delivered them.
    pub fn levers(&self) -> Axes<u16> {
        let [h, t, g, _] = self.0;
        Axes::new(h, t, g)
    }

    /// The cylinder position from rank 4 \[m\], positive up.
    pub fn feedback_m(&self) -> f32 {
        feedback_m(self.0[3])
    }
}

/// Raw feedback count to position from neutral \[m\]: mid-scale is neutral.
pub fn feedback_m(raw: u16) -> f32 {
    (f32::from(raw) / f32::from(ADC_FULL_SCALE) - 0.5) * FEEDBACK_SPAN_M
}

/// Any embedded-can frame (the bxCAN driver's) as a [`WireFrame`], nothing dropped.
pub fn to_wire<F: embedded_can::Frame>(f: &F) -> WireFrame {
    let mut data = [0u8; 8];
    for (o, i) in data.iter_mut().zip(f.data()) {
        *o = *i;
    }
    let len = u8::try_from(f.dlc().min(8)).unwrap_or(8);
    WireFrame { id: f.id(), remote: f.is_remote_frame(), len, data }
}

/// A [`WireFrame`] as any embedded-can frame type (for the mailboxes).
pub fn from_wire<F: embedded_can::Frame>(w: &WireFrame) -> Option<F> {
    if w.remote {
        F::new_remote(w.id, usize::from(w.len))
    } else {
        F::new(w.id, embedded_can::Frame::data(w))
    }
}

/// Microseconds from a free-running cycle counter that wraps at `u32::MAX` cycles.
///
/// The counter wraps every 2³² / 168 MHz ≈ 25.6 s; dividing it directly would make the
/// microsecond clock wrap there too, and a tick spanning the wrap would look like a huge
/// overrun. Instead each reading adds the wrapping cycle difference, carrying the cycles
/// that do not make a whole microsecond, so `now_us` wraps at `u32::MAX` as
/// [`crate::io::Clock`] promises. It must be read at least once per counter wrap (each tick
/// reads it twice).
#[derive(Clone, Copy, Debug)]
pub struct CycleClock {
    cycles_per_us: u32,
    last: u32,
    rem: u32,
    us: u32,
}

impl CycleClock {
    /// A clock at `cycles_per_us` (at least 1) starting at 0 µs from counter value `start`.
    pub const fn new(cycles_per_us: u32, start: u32) -> CycleClock {
        let cycles_per_us = if cycles_per_us == 0 { 1 } else { cycles_per_us };
        CycleClock { cycles_per_us, last: start, rem: 0, us: 0 }
    }

    /// Takes a counter reading; returns microseconds since the start, wrapping at `u32::MAX`.
    pub fn advance(&mut self, cycles: u32) -> u32 {
        let d = cycles.wrapping_sub(self.last);
        self.last = cycles;
        // rem < cycles_per_us, so the sum only overflows for deltas near 2³²: split it.
        let whole = d / self.cycles_per_us;
        let rem = self.rem + d % self.cycles_per_us;
        self.rem = rem % self.cycles_per_us;
        self.us = self.us.wrapping_add(whole).wrapping_add(rem / self.cycles_per_us);
        self.us
    }
}

/// A CAN frame as the bus delivers it: any id, data or remote. The receive queue holds these
/// so the controller sees (and counts) frames the protocol cannot take.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WireFrame {
    /// Standard or extended id.
    pub id: Id,
    /// Remote frame (no data).
    pub remote: bool,
    /// Data length code, 0..=8.
    pub len: u8,
    /// Payload; bytes at and after `len` are zero.
    pub data: [u8; 8],
}

impl embedded_can::Frame for WireFrame {
    fn new(id: impl Into<Id>, data: &[u8]) -> Option<Self> {
        let len = u8::try_from(data.len()).ok().filter(|&n| n <= 8)?;
        let mut d = [0u8; 8];
        for (o, i) in d.iter_mut().zip(data) {
            *o = *i;
        }
        Some(WireFrame { id: id.into(), remote: false, len, data: d })
    }

    fn new_remote(id: impl Into<Id>, dlc: usize) -> Option<Self> {
        let len = u8::try_from(dlc).ok().filter(|&n| n <= 8)?;
        Some(WireFrame { id: id.into(), remote: true, len, data: [0; 8] })
    }

    fn is_extended(&self) -> bool {
        matches!(self.id, Id::Extended(_))
    }

    fn is_remote_frame(&self) -> bool {
        self.remote
    }

    fn id(&self) -> Id {
        self.id
    }

    fn dlc(&self) -> usize {
        usize::from(self.len)
    }

    fn data(&self) -> &[u8] {
        if self.remote {
            return &[];
        }
        self.data.get(..usize::from(self.len)).unwrap_or(&[])
    }
}

/// The transmit side of a CAN controller (the bxCAN mailboxes on the board).
pub trait Mailboxes {
    /// Queues a frame; may return a lower-priority frame it displaced, as
    /// `embedded_can::nb::Can::transmit` does.
    fn transmit(&mut self, f: &WireFrame) -> nb::Result<Option<WireFrame>, embedded_can::ErrorKind>;
    /// The controller is, or has been since the last call, bus-off.
    fn was_bus_off(&mut self) -> bool;
    /// Withdraws the waiting frames whose identifier `stale` accepts; returns how many.
    fn abort_waiting(&mut self, stale: fn(u16) -> bool) -> u32;
}

/// The interrupt's end of the receive queue: frames in, losses counted.
pub struct RxProducer<'a> {
    q: heapless::spsc::Producer<'a, WireFrame>,
    lost: &'a AtomicU32,
}

impl<'a> RxProducer<'a> {
    /// Wraps a queue producer and the loss counter shared with [`QueuedCan`].
    pub fn new(q: heapless::spsc::Producer<'a, WireFrame>, lost: &'a AtomicU32) -> Self {
        RxProducer { q, lost }
    }

    /// Queues a received frame; a full queue drops it and counts the loss.
    pub fn deliver(&mut self, f: WireFrame) {
        if self.q.enqueue(f).is_err() {
            self.lost();
        }
    }

    /// Counts a frame lost before it reached the queue (the hardware FIFO overran).
    pub fn lost(&mut self) {
        self.lost.fetch_add(1, Ordering::Relaxed);
    }
}

/// The controller's CAN bus on the board: receive pops the queue the interrupt fills, so no
/// frame is lost while the tick runs; transmit goes to the mailboxes. Lost frames are
/// reported once per loss as `Overrun` (the controller counts it as a receive error).
pub struct QueuedCan<'a, M> {
    rx: heapless::spsc::Consumer<'a, WireFrame>,
    lost: &'a AtomicU32,
    lost_seen: u32,
    tx: M,
}

impl<'a, M: Mailboxes> QueuedCan<'a, M> {
    /// Wraps the queue's consumer, the loss counter and the mailboxes.
    pub fn new(rx: heapless::spsc::Consumer<'a, WireFrame>, lost: &'a AtomicU32, tx: M) -> Self {
        QueuedCan { rx, lost, lost_seen: 0, tx }
    }

    /// Frames lost so far (queue full or hardware FIFO overrun).
    pub fn lost(&self) -> u32 {
        self.lost.load(Ordering::Relaxed)
    }
}

impl<M: Mailboxes> embedded_can::nb::Can for QueuedCan<'_, M> {
    type Frame = WireFrame;
    type Error = embedded_can::ErrorKind;

    fn transmit(&mut self, f: &WireFrame) -> nb::Result<Option<WireFrame>, Self::Error> {
        self.tx.transmit(f)
    }

    fn receive(&mut self) -> nb::Result<WireFrame, Self::Error> {
        let lost = self.lost.load(Ordering::Relaxed);
        if lost != self.lost_seen {
            self.lost_seen = self.lost_seen.wrapping_add(1);
            return Err(nb::Error::Other(embedded_can::ErrorKind::Overrun));
        }
        self.rx.dequeue().ok_or(nb::Error::WouldBlock)
    }
}

impl<M: Mailboxes> crate::io::TxAbort for QueuedCan<'_, M> {
    fn was_bus_off(&mut self) -> bool {
        self.tx.was_bus_off()
    }
    fn abort_waiting(&mut self, stale: fn(u16) -> bool) -> u32 {
        self.tx.abort_waiting(stale)
    }
}

/// What a person at the probe is told about: the part of a [`Snapshot`] whose changes are
/// logged. Compared tick by tick, so the 1 kHz path logs only on change.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Watch {
    /// Safety state.
    pub mode: CtrlMode,
    /// Latched faults (`protocol::fault` bits).
    pub faults: u16,
    /// Active alarms (`protocol::alarm` bits).
    pub alarms: u16,
    /// Overrunning ticks.
    pub overruns: u32,
    /// Lever axes out of service (hoist, trolley, gantry).
    pub lever_faults: [bool; 3],
    /// CAN receive errors (controller errors and lost frames).
    pub rx_errors: u32,
    /// CAN transmit errors.
    pub tx_errors: u32,
    /// Frames dropped from the full transmit queue.
    pub tx_dropped: u32,
}

impl Watch {
    /// The watched part of a snapshot.
    pub fn of(s: &Snapshot) -> Watch {
        let l = s.counters.link;
        Watch {
            mode: s.mode,
            faults: s.faults,
            alarms: s.alarms,
            overruns: s.counters.overruns,
            lever_faults: [s.lever_faults.hoist, s.lever_faults.trolley, s.lever_faults.gantry],
            rx_errors: l.rx_errors,
            tx_errors: l.tx_errors,
            tx_dropped: l.tx_dropped,
        }
    }

    /// Logs what changed from `self` to `now` (nothing when nothing did).
    #[cfg(feature = "defmt")]
    pub fn report(&self, now: &Watch) {
        if now.mode != self.mode {
            defmt::info!("safety: {} -> {}", self.mode, now.mode);
        }
        let raised = now.faults & !self.faults;
        if raised != 0 {
            defmt::error!("fault latched: {=u16:#06x} (all {=u16:#06x})", raised, now.faults);
        }
        if now.faults == 0 && self.faults != 0 {
            defmt::info!("faults cleared");
        }
        if now.alarms != self.alarms {
            defmt::warn!("alarms: {=u16:#06x} -> {=u16:#06x}", self.alarms, now.alarms);
        }
        if now.lever_faults != self.lever_faults {
            defmt::error!("lever faults (hoist, trolley, gantry): {}", now.lever_faults);
        }
        if now.overruns != self.overruns {
            defmt::warn!("tick overrun (total {=u32})", now.overruns);
        }
        if (now.rx_errors, now.tx_errors, now.tx_dropped) != (self.rx_errors, self.tx_errors, self.tx_dropped)
        {
            defmt::warn!(
                "CAN: rx errors {=u32}, tx errors {=u32}, tx dropped {=u32}",
                now.rx_errors,
                now.tx_errors,
                now.tx_dropped
            );
        }
    }
}

/// Logs each lever's calibration at power-on.
#[cfg(feature = "defmt")]
pub fn log_levers(cfg: &crate::Config) {
    let l = &cfg.levers;
    for (name, axis) in [("hoist", &l.hoist), ("trolley", &l.trolley), ("gantry", &l.gantry)] {
        defmt::info!("lever {=str}: {}", name, axis);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use embedded_can::{ExtendedId, StandardId};
    use protocol::Frame;

    #[test]
    fn levers_are_ranks_one_to_three_and_feedback_rank_four() {
        let s = AdcScan([10, 20, 30, 2048]);
        assert_eq!(s.levers(), Axes::new(10, 20, 30));
        assert!(s.feedback_m().abs() < 1e-4);
        assert!((feedback_m(0) + 0.060).abs() < 1e-6);
        assert!((feedback_m(4095) - 0.060).abs() < 1e-6);
        assert!(AdcScan::MID.feedback_m().abs() < 1e-4);
    }

    #[test]
    fn frames_convert_both_ways_without_loss() {
        let sid = Id::Standard(StandardId::new(0x123).unwrap());
        let p = Frame { id: 0x123, len: 3, data: [1, 2, 3, 0, 0, 0, 0, 0] };
        let w = to_wire(&p);
        assert_eq!((w.id, w.remote, w.len, w.data), (sid, false, 3, p.data));
        assert_eq!(from_wire::<Frame>(&w), Some(p));
        let ext = WireFrame { id: Id::Extended(ExtendedId::new(0x123).unwrap()), ..w };
        assert_eq!(to_wire(&ext), ext);
        assert!(from_wire::<Frame>(&ext).is_none(), "the protocol frame holds standard ids only");
        let rtr = WireFrame { remote: true, data: [0; 8], ..w };
        assert_eq!(from_wire::<WireFrame>(&rtr), Some(rtr));
    }

    #[test]
    fn the_clock_runs_through_the_cycle_counter_wrap() {
        let start = u32::MAX - 168 * 500 + 7;
        let mut c = CycleClock::new(168, start);
        let mut cyc = start;
        let mut prev = c.advance(cyc);
        assert_eq!(prev, 0);
        // 60 s of 1 ms ticks: two counter wraps, every step exactly 1000 µs.
        for _ in 0..60_000 {
            cyc = cyc.wrapping_add(168_000);
            let now = c.advance(cyc);
            assert_eq!(now.wrapping_sub(prev), 1000);
            prev = now;
        }
        assert_eq!(prev, 60_000_000);
    }

    #[test]
    fn the_clock_carries_fractions_and_wraps_at_u32_max() {
        let mut c = CycleClock::new(168, 0);
        // 167 cycles are no whole µs; the next one completes it.
        assert_eq!(c.advance(167), 0);
        assert_eq!(c.advance(168), 1);
        // Half a counter period at a time (below a wrap each), until the µs count wraps.
        let step = u32::MAX / 2;
        let mut cyc = 168u32;
        let mut total: u64 = 168;
        let mut prev = 1u32;
        let mut wrapped = false;
        for _ in 0..400 {
            cyc = cyc.wrapping_add(step);
            total += u64::from(step);
            let now = c.advance(cyc);
            assert_eq!(u64::from(now), (total / 168) % (1u64 << 32));
            wrapped |= now < prev;
            prev = now;
        }
        assert!(wrapped, "the microsecond count wrapped at u32::MAX");
    }

    struct Sent(heapless::Vec<WireFrame, 4>);
    impl Mailboxes for Sent {
        fn transmit(&mut self, f: &WireFrame) -> nb::Result<Option<WireFrame>, embedded_can::ErrorKind> {
            self.0.push(*f).map_err(|_| nb::Error::WouldBlock)?;
            Ok(None)
        }
        fn was_bus_off(&mut self) -> bool {
            false
        }
        fn abort_waiting(&mut self, stale: fn(u16) -> bool) -> u32 {
            let before = self.0.len();
            self.0.retain(|f| !matches!(f.id, Id::Standard(s) if stale(s.as_raw())));
            (before - self.0.len()) as u32
        }
    }

    #[test]
    fn the_queue_delivers_in_order_and_reports_each_loss_once() {
        use embedded_can::nb::Can;
        use embedded_can::Frame as _;
        let mut q = heapless::spsc::Queue::<WireFrame, 3>::new();
        let lost = AtomicU32::new(0);
        let (p, c) = q.split();
        let mut isr = RxProducer::new(p, &lost);
        let mut can = QueuedCan::new(c, &lost, Sent(heapless::Vec::new()));
        let sid = |n| Id::Standard(StandardId::new(n).unwrap());
        for n in 1..=3 {
            isr.deliver(WireFrame::new(sid(n), &[n as u8]).unwrap());
        }
        isr.lost();
        // Capacity 2: the third frame and the FIFO overrun are two losses, reported first.
        assert_eq!(can.lost(), 2);
        assert!(matches!(can.receive(), Err(nb::Error::Other(embedded_can::ErrorKind::Overrun))));
        assert!(matches!(can.receive(), Err(nb::Error::Other(embedded_can::ErrorKind::Overrun))));
        assert_eq!(can.receive().unwrap().id(), sid(1));
        assert_eq!(can.receive().unwrap().data(), &[2]);
        assert!(matches!(can.receive(), Err(nb::Error::WouldBlock)));
        let f = WireFrame::new(sid(7), &[1, 2]).unwrap();
        assert!(can.transmit(&f).unwrap().is_none());
        assert_eq!(can.tx.0.as_slice(), [f]);
    }

    #[test]
    fn wire_frames_carry_what_the_protocol_rejects() {
        use embedded_can::Frame as _;
        let ext = WireFrame::new(ExtendedId::new(0x1_0000).unwrap(), &[1]).unwrap();
        assert!(ext.is_extended() && Frame::from_can(&ext).is_none());
        let rtr = WireFrame::new_remote(StandardId::new(5).unwrap(), 2).unwrap();
        assert!(rtr.is_remote_frame() && rtr.data().is_empty() && Frame::from_can(&rtr).is_none());
        assert!(WireFrame::new(StandardId::new(5).unwrap(), &[0; 9]).is_none());
        let ok = WireFrame::new(StandardId::new(5).unwrap(), &[9, 8]).unwrap();
        assert_eq!(Frame::from_can(&ok).map(|f| (f.id, f.len)), Some((5, 2)));
    }

    #[test]
    fn the_watch_sees_mode_faults_and_counters() {
        let mut s = Snapshot::default();
        let a = Watch::of(&s);
        assert_eq!(a, Watch::of(&s), "no change, nothing to log");
        s.mode = CtrlMode::Fault;
        s.faults = protocol::fault::ESTOP;
        s.counters.overruns = 1;
        s.counters.link.rx_errors = 2;
        s.lever_faults.trolley = true;
        let b = Watch::of(&s);
        assert_eq!(
            (b.mode, b.faults, b.overruns, b.rx_errors),
            (CtrlMode::Fault, protocol::fault::ESTOP, 1, 2)
        );
        assert_eq!(b.lever_faults, [false, true, false]);
        // Anything else changing is not watched.
        s.tick = 99;
        assert_eq!(Watch::of(&s), b);
    }
}
