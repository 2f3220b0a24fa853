//! The CAN bus between the cab and the host: three transmit mailboxes and a receive FIFO
//! on the cab's side, a 500 kbit/s wire with ID arbitration, and injected loss, corruption,
//! delay and bus-off.

use embedded_can::ErrorKind;
use model_core::Rng;
use protocol::Frame;
use std::cell::RefCell;
use std::collections::VecDeque;
use std::rc::Rc;

/// Wire time of one 8-byte standard frame at 500 kbit/s with stuffing (~125 bits) [µs].
pub const FRAME_US: u64 = 250;
/// Frames the wire carries per 1 ms tick.
pub const SLOTS_PER_TICK: usize = (1000 / FRAME_US) as usize;
/// bxcan: three transmit mailboxes.
pub const MAILBOXES: usize = 3;
/// bxcan: two receive FIFOs of three frames.
pub const RX_FIFO: usize = 6;

/// Injected bus faults (probabilities per frame).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BusFaults {
    /// Cab → host frames lost.
    pub loss_to_host: f32,
    /// Host → cab frames lost.
    pub loss_to_cab: f32,
    /// Cab → host frames with one bit flipped.
    pub corrupt_to_host: f32,
    /// Host → cab frames with one bit flipped.
    pub corrupt_to_cab: f32,
    /// Latency added to every frame before it reaches the wire [µs].
    pub delay_us: u64,
    /// The cab's controller is bus-off: it neither sends nor receives.
    pub bus_off: bool,
}

/// What the bus did (nothing disappears without a count).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BusStats {
    /// Frames the cab put in a mailbox.
    pub cab_tx: u64,
    /// Transmit attempts refused (mailboxes full).
    pub cab_tx_busy: u64,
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
    /// Host frames lost because the cab was bus-off.
    pub lost_bus_off: u64,
    /// Host frames lost to a full receive FIFO.
    pub rx_overflow: u64,
}

#[derive(Debug)]
struct Inner {
    mailboxes: Vec<Frame>,
    from_host: VecDeque<(u64, Frame)>,
    staged_cab: VecDeque<(u64, Frame)>,
    rx_fifo: VecDeque<Frame>,
    faults: BusFaults,
    stats: BusStats,
    rng: Rng,
    log: Option<Vec<(u64, Frame)>>,
}

/// Shared handle: the harness side of the bus.
#[derive(Clone, Debug)]
pub struct Bus(Rc<RefCell<Inner>>);

impl Bus {
    /// An idle, healthy bus; `seed` drives the fault draws.
    pub fn new(seed: u64) -> Bus {
        Bus(Rc::new(RefCell::new(Inner {
            mailboxes: Vec::with_capacity(MAILBOXES),
            from_host: VecDeque::new(),
            staged_cab: VecDeque::new(),
            rx_fifo: VecDeque::with_capacity(RX_FIFO),
            faults: BusFaults::default(),
            stats: BusStats::default(),
            rng: Rng::new(seed ^ 0xCA4B),
            log: None,
        })))
    }
    /// Keeps every frame on the wire with its time [µs] (for candump logs).
    pub fn enable_log(&self) {
        self.0.borrow_mut().log.get_or_insert_with(Vec::new);
    }
    /// Takes the wire log so far.
    pub fn take_log(&self) -> Vec<(u64, Frame)> {
        self.0.borrow_mut().log.as_mut().map(std::mem::take).unwrap_or_default()
    }
    /// Sets the injected faults.
    pub fn set_faults(&self, f: BusFaults) {
        self.0.borrow_mut().faults = f;
    }
    /// The injected faults.
    pub fn faults(&self) -> BusFaults {
        self.0.borrow().faults
    }
    /// Counters.
    pub fn stats(&self) -> BusStats {
        self.0.borrow().stats
    }
    /// Frames waiting in the cab's mailboxes or for their delay.
    pub fn cab_pending(&self) -> usize {
        let s = self.0.borrow();
        s.mailboxes.len() + s.staged_cab.len()
    }
    /// The host sends `f` at time `now` [µs].
    pub fn host_send(&self, now: u64, f: Frame) {
        let mut s = self.0.borrow_mut();
        s.stats.host_tx += 1;
        let d = s.faults.delay_us;
        s.from_host.push_back((now + d, f));
    }

    /// Runs the wire for the tick starting at `now` [µs]: host frames first (their IDs win
    /// arbitration), then the cab's mailboxes by ID; frames delivered to the host are
    /// appended to `to_host` with their wire time.
    pub fn advance(&self, now: u64, to_host: &mut Vec<(u64, Frame)>) {
        let mut guard = self.0.borrow_mut();
        let s = &mut *guard;
        let f = s.faults;
        // Mailboxes → delay stage (the cab's frames leave the mailboxes only when on the bus).
        let mut slots = SLOTS_PER_TICK;
        let mut slot_t = now;
        while slots > 0 {
            let host_due = s.from_host.front().is_some_and(|(t, _)| *t <= now);
            if host_due {
                let Some((_, mut fr)) = s.from_host.pop_front() else { break };
                slots -= 1;
                if s.rng.unit() < f.loss_to_cab {
                    s.stats.lost_to_cab += 1;
                    continue;
                }
                if s.rng.unit() < f.corrupt_to_cab {
                    flip_bit(&mut s.rng, &mut fr);
                    s.stats.corrupted_to_cab += 1;
                }
                if let Some(l) = s.log.as_mut() {
                    l.push((slot_t, fr));
                }
                slot_t += FRAME_US;
                if f.bus_off {
                    s.stats.lost_bus_off += 1;
                } else if s.rx_fifo.len() >= RX_FIFO {
                    s.stats.rx_overflow += 1;
                } else {
                    s.rx_fifo.push_back(fr);
                    s.stats.to_cab += 1;
                }
                continue;
            }
            if f.bus_off || s.mailboxes.is_empty() {
                break;
            }
            // Lowest ID wins arbitration among the mailboxes.
            let Some((i, _)) = s.mailboxes.iter().enumerate().min_by_key(|(_, m)| m.id) else { break };
            let fr = s.mailboxes.remove(i);
            slots -= 1;
            s.staged_cab.push_back((now + f.delay_us, fr));
        }
        while s.staged_cab.front().is_some_and(|(t, _)| *t <= now) {
            let Some((_, mut fr)) = s.staged_cab.pop_front() else { break };
            if s.rng.unit() < f.loss_to_host {
                s.stats.lost_to_host += 1;
                continue;
            }
            if s.rng.unit() < f.corrupt_to_host {
                flip_bit(&mut s.rng, &mut fr);
                s.stats.corrupted_to_host += 1;
            }
            if let Some(l) = s.log.as_mut() {
                l.push((slot_t, fr));
            }
            to_host.push((slot_t, fr));
            slot_t += FRAME_US;
            s.stats.to_host += 1;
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

/// The cab's CAN controller.
#[derive(Debug)]
pub struct Can(pub Bus);

impl embedded_can::nb::Can for Can {
    type Frame = Frame;
    type Error = ErrorKind;
    fn transmit(&mut self, f: &Frame) -> nb::Result<Option<Frame>, ErrorKind> {
        let mut s = self.0 .0.borrow_mut();
        if s.mailboxes.len() >= MAILBOXES {
            s.stats.cab_tx_busy += 1;
            return Err(nb::Error::WouldBlock);
        }
        s.mailboxes.push(*f);
        s.stats.cab_tx += 1;
        Ok(None)
    }
    fn receive(&mut self) -> nb::Result<Frame, ErrorKind> {
        self.0 .0.borrow_mut().rx_fifo.pop_front().ok_or(nb::Error::WouldBlock)
    }
}
