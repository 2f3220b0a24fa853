//! Plain fakes of the [`crate::io`] hardware for tests, after embedded-hal-mock: values a
//! test sets and reads through [`crate::Controller::io_mut`], no behaviour model. Behind the
//! `testing` feature, off by default, so none of it reaches the board image; `no_std` and
//! without allocation, so the QEMU harness can use it on the target too.
//!
//! Models with behaviour of their own (the SITL's bus arbitration, servo, clock cost) build on
//! these where they need a pin ([`Pin`] over their own [`Level`]) and stay in hil-tests.

use crate::io::{CylinderFeedback, LeverAdc, TxAbort};
use core::convert::Infallible;
use embedded_can::{ErrorKind, Id};
use model_core::Axes;
use protocol::Frame;

/// Longest frame a [`Wire`] holds \[bytes\]: more than CAN's 8, so a test can send what the
/// protocol's [`Frame`] must refuse.
pub const WIRE_MAX: usize = 16;

/// A frame as the bus carries it: any identifier, remote or data, up to [`WIRE_MAX`] bytes.
/// [`embedded_can::Frame::new`] builds only what CAN allows (≤ 8 bytes); set the fields to
/// build more.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Wire {
    /// Standard or extended identifier.
    pub id: Id,
    /// Remote frame.
    pub remote: bool,
    /// Length \[bytes\]; a remote frame's DLC.
    pub len: u8,
    /// Payload; bytes at and after `len` are unused.
    pub data: [u8; WIRE_MAX],
}

impl Wire {
    /// A data frame with the protocol frame's identifier and payload.
    pub fn of(f: &Frame) -> Wire {
        let mut data = [0; WIRE_MAX];
        for (o, i) in data.iter_mut().zip(f.payload()) {
            *o = *i;
        }
        Wire { id: embedded_can::Frame::id(f), remote: false, len: f.len.min(8), data }
    }
}

impl embedded_can::Frame for Wire {
    fn new(id: impl Into<Id>, data: &[u8]) -> Option<Self> {
        let len = u8::try_from(data.len()).ok().filter(|&n| n <= 8)?;
        let mut d = [0; WIRE_MAX];
        for (o, i) in d.iter_mut().zip(data) {
            *o = *i;
        }
        Some(Wire { id: id.into(), remote: false, len, data: d })
    }
    fn new_remote(id: impl Into<Id>, dlc: usize) -> Option<Self> {
        let len = u8::try_from(dlc).ok().filter(|&n| n <= 8)?;
        Some(Wire { id: id.into(), remote: true, len, data: [0; WIRE_MAX] })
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
        self.data.get(..usize::from(self.len)).unwrap_or(&self.data)
    }
}

/// Where a [`Pin`]'s level lives: a plain `bool`, a [`Fallible`] one, or a test's own shared
/// cell (the SITL's lines).
pub trait Level {
    /// What a read or write reports when it fails.
    type Error: embedded_hal::digital::Error;
    /// The level.
    fn get(&self) -> Result<bool, Self::Error>;
    /// Drives the level.
    fn set(&mut self, high: bool) -> Result<(), Self::Error>;
}

impl Level for bool {
    type Error = Infallible;
    fn get(&self) -> Result<bool, Infallible> {
        Ok(*self)
    }
    fn set(&mut self, high: bool) -> Result<(), Infallible> {
        *self = high;
        Ok(())
    }
}

/// A level that can stop answering: with `fails`, every read and write reports [`PinError`]
/// (a port expander that went silent, a driver fault); a failing write still sets the level.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Fallible {
    /// The level.
    pub level: bool,
    /// Reads and writes fail.
    pub fails: bool,
}

impl Fallible {
    /// A healthy level.
    pub fn at(level: bool) -> Fallible {
        Fallible { level, fails: false }
    }
}

/// The error of a [`Fallible`] level.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PinError;

impl embedded_hal::digital::Error for PinError {
    fn kind(&self) -> embedded_hal::digital::ErrorKind {
        embedded_hal::digital::ErrorKind::Other
    }
}

impl Level for Fallible {
    type Error = PinError;
    fn get(&self) -> Result<bool, PinError> {
        if self.fails {
            Err(PinError)
        } else {
            Ok(self.level)
        }
    }
    fn set(&mut self, high: bool) -> Result<(), PinError> {
        self.level = high;
        if self.fails {
            Err(PinError)
        } else {
            Ok(())
        }
    }
}

/// A GPIO pin on a [`Level`], usable as input or output.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Pin<L = bool>(pub L);

impl<L: Level> embedded_hal::digital::ErrorType for Pin<L> {
    type Error = L::Error;
}

impl<L: Level> embedded_hal::digital::InputPin for Pin<L> {
    fn is_high(&mut self) -> Result<bool, L::Error> {
        self.0.get()
    }
    fn is_low(&mut self) -> Result<bool, L::Error> {
        self.0.get().map(|h| !h)
    }
}

impl<L: Level> embedded_hal::digital::OutputPin for Pin<L> {
    fn set_low(&mut self) -> Result<(), L::Error> {
        self.0.set(false)
    }
    fn set_high(&mut self) -> Result<(), L::Error> {
        self.0.set(true)
    }
}

/// The lever ADC: returns the counts the test set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Adc(pub Axes<u16>);

impl LeverAdc for Adc {
    fn sample(&mut self) -> Axes<u16> {
        self.0
    }
}

/// The cylinder command PWM: keeps the duty, full scale 10 000.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Pwm(pub u16);

impl embedded_hal::pwm::ErrorType for Pwm {
    type Error = Infallible;
}

impl embedded_hal::pwm::SetDutyCycle for Pwm {
    fn max_duty_cycle(&self) -> u16 {
        10_000
    }
    fn set_duty_cycle(&mut self, duty: u16) -> Result<(), Infallible> {
        self.0 = duty;
        Ok(())
    }
}

/// Cylinder position feedback: the position the test set \[m\].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Feedback(pub f32);

impl CylinderFeedback for Feedback {
    fn position(&mut self) -> f32 {
        self.0
    }
}

/// The watchdog: counts its feeds (wrapping).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Watchdog(pub u32);

impl crate::io::Watchdog for Watchdog {
    fn feed(&mut self) {
        self.0 = self.0.wrapping_add(1);
    }
}

/// A settable µs clock that advances `step` µs per reading: a tick reads it at its start and
/// end, so with `now` set before each tick, the tick lasts `step` µs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Clock {
    /// The next reading \[µs\].
    pub now: u32,
    /// Advance per reading \[µs\].
    pub step: u32,
}

impl crate::io::Clock for Clock {
    fn now_us(&mut self) -> u32 {
        let t = self.now;
        self.now = self.now.wrapping_add(self.step);
        t
    }
}

/// bxCAN's transmit mailboxes.
pub const MAILBOXES: usize = 3;
/// Frames the receive queues hold.
pub const RX_QUEUE: usize = 64;

/// The CAN controller and its bus as a test drives them: receive queues the test fills, the
/// frames sent collected in `tx` (any [`Extend`] of frames: a `Vec` on the host), and
/// optionally bxCAN's three mailboxes, whose frames wait until [`Can::deliver`].
#[derive(Debug, Default)]
pub struct Can<T> {
    /// Frames the controller receives, in order.
    pub rx: heapless::Deque<Frame, RX_QUEUE>,
    /// Received before `rx`: frames the protocol's type cannot hold.
    pub rx_wire: heapless::Deque<Wire, RX_QUEUE>,
    /// Frames that went out on the bus.
    pub tx: T,
    /// Mailboxes full: transmit refuses.
    pub busy: bool,
    /// The next receive reports a FIFO overrun (then the frames follow).
    pub overrun: bool,
    /// `Some`: a frame waits in one of [`MAILBOXES`] until [`Can::deliver`]; with all full, a
    /// frame of higher priority than the lowest waiting one takes its place and that one is
    /// handed back. `None`: every frame goes out at once.
    pub mailboxes: Option<heapless::Vec<Frame, MAILBOXES>>,
    /// Frames withdrawn from the mailboxes.
    pub withdrawn: T,
}

impl<T: Extend<Frame>> Can<T> {
    /// The waiting frames win the bus, highest priority first (equal identifiers in the
    /// order they were queued).
    pub fn deliver(&mut self) {
        let Some(mb) = self.mailboxes.as_mut() else { return };
        while let Some(i) = lowest_id(mb) {
            let f = mb.remove(i);
            self.tx.extend(core::iter::once(f));
        }
    }
}

/// Index of the first waiting frame of the lowest identifier (the highest priority).
fn lowest_id(mb: &[Frame]) -> Option<usize> {
    mb.iter().enumerate().min_by_key(|(i, f)| (f.id, *i)).map(|(i, _)| i)
}

impl<T: Extend<Frame>> embedded_can::nb::Can for Can<T> {
    type Frame = Wire;
    type Error = ErrorKind;
    fn transmit(&mut self, f: &Wire) -> nb::Result<Option<Wire>, ErrorKind> {
        if self.busy {
            return Err(nb::Error::WouldBlock);
        }
        let f = Frame::from_can(f).ok_or(nb::Error::Other(ErrorKind::Other))?;
        let Some(mb) = self.mailboxes.as_mut() else {
            self.tx.extend(core::iter::once(f));
            return Ok(None);
        };
        let Err(f) = mb.push(f) else { return Ok(None) };
        // All full: the last frame of the lowest priority makes way for a higher one.
        let lowest = mb.iter().enumerate().max_by_key(|(_, w)| w.id).map(|(i, w)| (i, *w));
        let Some((i, low)) = lowest.filter(|(_, low)| f.id < low.id) else {
            return Err(nb::Error::WouldBlock);
        };
        if let Some(slot) = mb.get_mut(i) {
            *slot = f;
        }
        Ok(Some(Wire::of(&low)))
    }
    fn receive(&mut self) -> nb::Result<Wire, ErrorKind> {
        if core::mem::take(&mut self.overrun) {
            return Err(nb::Error::Other(ErrorKind::Overrun));
        }
        if let Some(w) = self.rx_wire.pop_front() {
            return Ok(w);
        }
        self.rx.pop_front().map(|f| Wire::of(&f)).ok_or(nb::Error::WouldBlock)
    }
}

impl<T: Extend<Frame>> TxAbort for Can<T> {
    fn was_bus_off(&mut self) -> bool {
        false
    }
    /// Without mailboxes frames go out at once: none waits.
    fn abort_waiting(&mut self, stale: fn(u16) -> bool) -> u32 {
        let Some(mb) = self.mailboxes.as_mut() else { return 0 };
        let mut n = 0;
        let withdrawn = &mut self.withdrawn;
        mb.retain(|f| {
            let gone = stale(f.id);
            if gone {
                n += 1;
                withdrawn.extend(core::iter::once(*f));
            }
            !gone
        });
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use embedded_can::nb::Can as _;
    use embedded_can::{Frame as _, StandardId};
    use embedded_hal::digital::{InputPin, OutputPin};

    /// The frames a test's bus collected.
    type Log = heapless::Vec<Frame, 8>;

    fn wire(id: u16) -> Wire {
        Wire::of(&Frame { id, len: 1, data: [id as u8, 0, 0, 0, 0, 0, 0, 0] })
    }

    #[test]
    fn full_mailboxes_take_only_a_higher_priority_frame_and_hand_back_the_lowest() {
        let mut can = Can::<Log> { mailboxes: Some(heapless::Vec::new()), ..Can::default() };
        let late = Wire { data: [9; WIRE_MAX], ..wire(0x300) };
        for f in [wire(0x300), wire(0x200), late] {
            assert_eq!(can.transmit(&f), Ok(None));
        }
        assert_eq!(can.transmit(&wire(0x300)), Err(nb::Error::WouldBlock), "not above the lowest");
        // The later of the two 0x300 frames makes way.
        assert_eq!(can.transmit(&wire(0x100)), Ok(Some(Wire::of(&Frame::from_can(&late).unwrap()))));
        assert_eq!(can.mailboxes.as_ref().map(|mb| mb[0].data[0]), Some(0x00));
        assert!(can.tx.is_empty(), "nothing leaves before deliver");
        can.deliver();
        let ids: heapless::Vec<u16, 8> = can.tx.iter().map(|f| f.id).collect();
        assert_eq!(ids, [0x100, 0x200, 0x300]);
    }

    #[test]
    fn equal_identifiers_leave_in_the_order_they_were_queued() {
        let mut can = Can::<Log> { mailboxes: Some(heapless::Vec::new()), ..Can::default() };
        for (id, b) in [(0x200, 1), (0x100, 2), (0x200, 3)] {
            let f = Wire::new(StandardId::new(id).unwrap(), &[b]).unwrap();
            can.transmit(&f).unwrap();
        }
        can.deliver();
        let order: heapless::Vec<(u16, u8), 8> = can.tx.iter().map(|f| (f.id, f.data[0])).collect();
        assert_eq!(order, [(0x100, 2), (0x200, 1), (0x200, 3)]);
    }

    #[test]
    fn withdrawn_frames_leave_the_mailboxes_for_the_withdrawn_log() {
        let mut can = Can::<Log> { mailboxes: Some(heapless::Vec::new()), ..Can::default() };
        for id in [0x100, 0x101, 0x200] {
            can.transmit(&wire(id)).unwrap();
        }
        assert_eq!(can.abort_waiting(|id| id < 0x200), 2);
        let gone: heapless::Vec<u16, 8> = can.withdrawn.iter().map(|f| f.id).collect();
        assert_eq!(gone, [0x100, 0x101]);
        can.deliver();
        assert_eq!(can.tx.len(), 1);
        // Without mailboxes nothing waits.
        let mut direct = Can::<Log>::default();
        direct.transmit(&wire(0x100)).unwrap();
        assert_eq!((direct.abort_waiting(|_| true), direct.tx.len()), (0, 1));
    }

    #[test]
    fn the_bus_refuses_what_the_protocol_cannot_carry_and_reports_its_switches() {
        let mut can = Can::<Log>::default();
        let long = Wire { len: 12, ..wire(0x100) };
        assert_eq!((long.dlc(), long.data().len()), (12, 12));
        assert_eq!(can.transmit(&long), Err(nb::Error::Other(ErrorKind::Other)));
        can.busy = true;
        assert_eq!(can.transmit(&wire(0x100)), Err(nb::Error::WouldBlock));
        can.rx.push_back(Frame { id: 0x10, len: 0, data: [0; 8] }).unwrap();
        can.rx_wire.push_back(Wire::new_remote(StandardId::new(5).unwrap(), 2).unwrap()).unwrap();
        can.overrun = true;
        assert_eq!(can.receive(), Err(nb::Error::Other(ErrorKind::Overrun)));
        assert!(can.receive().unwrap().is_remote_frame(), "the odd frames come first");
        assert_eq!(can.receive().map(|w| w.id), Ok(Id::Standard(StandardId::new(0x10).unwrap())));
        assert_eq!(can.receive(), Err(nb::Error::WouldBlock));
    }

    #[test]
    fn a_failing_pin_reports_errors_but_an_output_still_takes_the_level() {
        let mut p = Pin(Fallible::at(true));
        assert_eq!(p.is_high(), Ok(true));
        p.0.fails = true;
        assert_eq!(p.is_low(), Err(PinError));
        assert_eq!(p.set_low(), Err(PinError));
        assert!(!p.0.level);
        let mut plain = Pin(false);
        plain.set_high().unwrap();
        assert_eq!(plain.is_high(), Ok(true));
    }

    #[test]
    fn the_clock_advances_its_step_per_reading_and_wraps() {
        let mut c = Clock { now: u32::MAX - 50, step: 100 };
        assert_eq!(crate::io::Clock::now_us(&mut c), u32::MAX - 50);
        assert_eq!(crate::io::Clock::now_us(&mut c), 49);
    }
}
