//! The µs clock. The harness starts each tick at its real start time; a reading after the
//! first one in a tick returns the start plus the tick's cost so far, from an instruction
//! model of the tick's work on the 168 MHz Cortex-M4F, plus seeded jitter and injected
//! stalls. Overruns and missed ticks then follow from the work.
//!
//! The model, calibrated against the QEMU counts of `qemu/expected/controller.txt` (a
//! scripted move with nothing received, 10 000 ticks):
//!
//! - `base`: every tick's fixed work, one model step included (`Rk4` alone is about 1 760
//!   of it, docs/PERFORMANCE.md), set so that the QEMU script's mean is reproduced:
//!   `mean − per_tx × QEMU_TX_PER_TICK`;
//! - `per_tx`: each transmit request (encode, counter and CRC seal, mailbox write), an
//!   estimate from its operations, not a measurement;
//! - `per_rx`: each frame received (E2E check, decode, supervision), also an estimate;
//!   `per_poll` each receive call;
//! - jitter: uniform over the QEMU spread around the mean (`min − mean … max − mean`),
//!   which comes from the model's and scoring's branches the emulation does not count;
//! - one cycle per instruction (a lower bound: VDIV and VSQRT take 14 cycles).

use crate::emu::bus::Bus;
use model_core::Rng;
use std::cell::{Cell, RefCell};
use std::rc::Rc;

/// Target clock \[Hz\].
pub const CPU_HZ: f64 = 168e6;
/// Frames the QEMU script hands to the CAN controller per tick on average: the DBC's
/// 10 ms status and 7 state frames, the 100 ms timing frame, the 50 ms spreader frame.
pub const QEMU_TX_PER_TICK: f64 = 8.0 / 10.0 + 1.0 / 100.0 + 1.0 / 50.0;

/// Instructions per unit of work.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CostModel {
    /// Fixed work per tick, the model step included.
    pub base: f64,
    /// Per transmit request.
    pub per_tx: f64,
    /// Per frame received.
    pub per_rx: f64,
    /// Per receive call.
    pub per_poll: f64,
    /// Jitter range (added, uniform).
    pub jitter: (f64, f64),
    /// Cycles per instruction.
    pub cpi: f64,
}

impl CostModel {
    /// Calibrated on the QEMU counts (see the module text).
    pub fn calibrated() -> Self {
        let (min, mean, max) = qemu_tick_counts().unwrap_or((4280.0, 4994.0, 5640.0));
        let per_tx = 120.0;
        CostModel {
            base: mean - per_tx * QEMU_TX_PER_TICK,
            per_tx,
            per_rx: 250.0,
            per_poll: 20.0,
            jitter: (min - mean, max - mean),
            cpi: 1.0,
        }
    }
    /// Instructions → µs.
    pub fn us(&self, insns: f64) -> f64 {
        insns * self.cpi / CPU_HZ * 1e6
    }
}

/// (min, mean, max) instructions of a full tick from the blessed QEMU output.
pub fn qemu_tick_counts() -> Option<(f64, f64, f64)> {
    let text = include_str!("../../qemu/expected/controller.txt");
    let line = text.lines().find(|l| l.starts_with("full-tick insns"))?;
    let field = |k: &str| line.split_whitespace().skip_while(|w| *w != k).nth(1)?.parse().ok();
    Some((field("min")?, field("mean")?, field("max")?))
}

#[derive(Debug)]
struct Inner {
    start: Cell<u64>,
    reads: Cell<u32>,
    work0: Cell<(u64, u64, u64)>,
    jitter_us: Cell<f64>,
    cost_us: Cell<u64>,
    model: Cell<CostModel>,
    fixed: Cell<Option<u32>>,
    stall: Cell<u64>,
    tick_stall: Cell<u64>,
    stalled: Cell<u64>,
    rng: RefCell<Rng>,
    bus: RefCell<Option<Bus>>,
}

/// Shared handle.
#[derive(Clone, Debug)]
pub struct ClockHandle(Rc<Inner>);

impl Default for ClockHandle {
    fn default() -> Self {
        Self::new(1)
    }
}

impl ClockHandle {
    /// The calibrated model; `seed` drives the jitter.
    pub fn new(seed: u64) -> Self {
        ClockHandle(Rc::new(Inner {
            start: Cell::new(0),
            reads: Cell::new(0),
            work0: Cell::new((0, 0, 0)),
            jitter_us: Cell::new(0.0),
            cost_us: Cell::new(0),
            model: Cell::new(CostModel::calibrated()),
            fixed: Cell::new(None),
            stall: Cell::new(0),
            tick_stall: Cell::new(0),
            stalled: Cell::new(0),
            rng: RefCell::new(Rng::new(seed ^ 0xC10C)),
            bus: RefCell::new(None),
        }))
    }
    /// Counts the cab's CAN work on `bus`.
    pub fn attach_bus(&self, bus: Bus) {
        *self.0.bus.borrow_mut() = Some(bus);
    }
    /// Starts a tick at `us`.
    pub fn set(&self, us: u64) {
        let i = &self.0;
        i.start.set(us);
        i.reads.set(0);
        i.cost_us.set(0);
        i.work0.set(self.work());
        let st = i.stall.replace(0);
        i.tick_stall.set(st);
        i.stalled.set(i.stalled.get() + st);
        let m = i.model.get();
        let u = f64::from(i.rng.borrow_mut().next_u32() >> 8) / f64::from(1u32 << 24);
        i.jitter_us.set(m.us(m.jitter.0 + u * (m.jitter.1 - m.jitter.0)));
    }
    /// Start of the current tick \[µs\].
    pub fn now(&self) -> u64 {
        self.0.start.get()
    }
    /// The cost model.
    pub fn set_model(&self, m: CostModel) {
        self.0.model.set(m);
    }
    /// The cost model.
    pub fn model(&self) -> CostModel {
        self.0.model.get()
    }
    /// A fixed tick cost \[µs\] instead of the model (`None`: the model).
    pub fn set_fixed_cost(&self, us: Option<u32>) {
        self.0.fixed.set(us);
    }
    /// Fixed tick cost \[µs\] (kept for the scenario knob `tick_cost_us`).
    pub fn set_tick_cost(&self, us: u32) {
        self.set_fixed_cost(Some(us));
    }
    /// The next tick is stalled by `us` (an interrupt storm, a flash erase, a debugger).
    pub fn stall(&self, us: u64) {
        self.0.stall.set(self.0.stall.get() + us);
    }
    /// Stall time charged so far \[µs\].
    pub fn stalled(&self) -> u64 {
        self.0.stalled.get()
    }
    /// The cost the last tick's last reading saw \[µs\].
    pub fn tick_cost_us(&self) -> u64 {
        self.0.cost_us.get()
    }
    /// A tick's fixed part \[µs\] (when its frames reach the mailboxes, roughly).
    pub fn base_us(&self) -> u64 {
        let m = self.model();
        self.0.fixed.get().map_or(m.us(m.base) as u64, u64::from)
    }
    fn work(&self) -> (u64, u64, u64) {
        self.0.bus.borrow().as_ref().map_or((0, 0, 0), |b| b.cab_work())
    }
    /// The tick's cost so far [µs].
    fn cost_so_far(&self) -> u64 {
        let i = &self.0;
        let stall = i.tick_stall.get();
        let work = match i.fixed.get() {
            Some(us) => u64::from(us),
            None => {
                let m = i.model.get();
                let (w0, w1) = (i.work0.get(), self.work());
                let insns = m.base
                    + m.per_tx * (w1.0 - w0.0) as f64
                    + m.per_poll * (w1.1 - w0.1) as f64
                    + m.per_rx * (w1.2 - w0.2) as f64;
                (m.us(insns) + i.jitter_us.get()).max(1.0) as u64
            }
        };
        work + stall
    }
}

/// The Controller's clock.
#[derive(Debug)]
pub struct Clock(pub ClockHandle);

impl firmware::io::Clock for Clock {
    fn now_us(&mut self) -> u32 {
        let h = &self.0;
        let i = &h.0;
        let n = i.reads.get();
        i.reads.set(n + 1);
        if n == 0 {
            return i.start.get() as u32;
        }
        let cost = h.cost_so_far();
        i.cost_us.set(cost);
        (i.start.get() + cost) as u32
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use embedded_can::nb::Can as _;
    use firmware::io::Clock as _;

    #[test]
    fn calibration_reproduces_the_qemu_mean_and_spread() {
        let m = CostModel::calibrated();
        let (min, mean, max) = qemu_tick_counts().unwrap();
        let script_mean = m.base + m.per_tx * QEMU_TX_PER_TICK;
        assert!((script_mean - mean).abs() < 1e-9);
        assert!((script_mean + m.jitter.0 - min).abs() < 1e-9);
        assert!((script_mean + m.jitter.1 - max).abs() < 1e-9);
        // Tens of µs at 168 MHz: an idle tick is far from the 1 ms budget.
        assert!(m.us(max) > 25.0 && m.us(max) < 60.0, "{}", m.us(max));
    }

    #[test]
    fn a_tick_costs_its_frames_and_the_second_reading_sees_it() {
        let bus = Bus::new(1);
        let h = ClockHandle::new(1);
        h.set_model(CostModel { jitter: (0.0, 0.0), ..CostModel::calibrated() });
        h.attach_bus(bus.clone());
        let mut c = Clock(h.clone());
        let mut can = crate::emu::bus::Can(bus.clone());
        h.set(5000);
        assert_eq!(c.now_us(), 5000);
        let idle = u64::from(c.now_us()) - 5000;
        h.set(6000);
        c.now_us();
        for id in 0..3 {
            let _ = can.transmit(&protocol::Frame { id: 0x100 + id, len: 8, data: [0; 8] });
        }
        let busy = u64::from(c.now_us()) - 6000;
        let m = h.model();
        assert_eq!(busy - idle, (m.us(m.base + 3.0 * m.per_tx) as u64) - m.us(m.base) as u64);
        assert!(busy > idle);
    }

    #[test]
    fn a_stall_lengthens_one_tick_only() {
        let h = ClockHandle::new(1);
        let mut c = Clock(h.clone());
        h.stall(2500);
        h.set(0);
        c.now_us();
        let stalled = c.now_us();
        assert!(stalled >= 2500, "{stalled}");
        h.set(3000);
        c.now_us();
        assert!(c.now_us() - 3000 < 100);
        assert_eq!(h.stalled(), 2500);
    }

    #[test]
    fn jitter_is_seeded_and_within_the_qemu_spread() {
        let costs = |seed| {
            let h = ClockHandle::new(seed);
            let mut c = Clock(h.clone());
            (0..200u64)
                .map(|k| {
                    h.set(k * 1000);
                    c.now_us();
                    u64::from(c.now_us()) - k * 1000
                })
                .collect::<Vec<_>>()
        };
        let (a, b) = (costs(1), costs(1));
        assert_eq!(a, b);
        assert_ne!(a, costs(2));
        let m = CostModel::calibrated();
        let lo = m.us(m.base + m.jitter.0) as u64 - 1;
        let hi = m.us(m.base + m.jitter.1) as u64 + 1;
        assert!(a.iter().all(|c| (lo..=hi).contains(c)), "{a:?}");
        assert!(a.iter().min() < a.iter().max());
    }
}
