//! A minimal emulated board for the controller tests (hil-tests has the full one).
#![allow(dead_code)]

use core::convert::Infallible;
use embedded_can::{ErrorKind, Id};
use firmware::io::{Board, Clock, CylinderFeedback, Io, LeverAdc, Watchdog};
use firmware::{Axes, Config, Controller, Mechanism};
use protocol::{CanMessage, CtrlStatus, Frame, HostHeartbeat, InstructorCmd, TxCounter};
use std::collections::VecDeque;

pub struct Adc(pub Axes<u16>);
impl LeverAdc for Adc {
    fn sample(&mut self) -> Axes<u16> {
        self.0
    }
}

/// A pin at a level; `fails` makes every read or write report an error (a port expander
/// that stopped answering, a driver fault).
#[derive(Default)]
pub struct Pin(pub bool, pub bool);
impl Pin {
    pub fn at(level: bool) -> Pin {
        Pin(level, false)
    }
}
#[derive(Debug)]
pub struct PinError;
impl embedded_hal::digital::Error for PinError {
    fn kind(&self) -> embedded_hal::digital::ErrorKind {
        embedded_hal::digital::ErrorKind::Other
    }
}
impl embedded_hal::digital::ErrorType for Pin {
    type Error = PinError;
}
impl embedded_hal::digital::InputPin for Pin {
    fn is_high(&mut self) -> Result<bool, PinError> {
        if self.1 {
            Err(PinError)
        } else {
            Ok(self.0)
        }
    }
    fn is_low(&mut self) -> Result<bool, PinError> {
        self.is_high().map(|h| !h)
    }
}
impl embedded_hal::digital::OutputPin for Pin {
    fn set_low(&mut self) -> Result<(), PinError> {
        self.0 = false;
        if self.1 {
            Err(PinError)
        } else {
            Ok(())
        }
    }
    fn set_high(&mut self) -> Result<(), PinError> {
        self.0 = true;
        if self.1 {
            Err(PinError)
        } else {
            Ok(())
        }
    }
}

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

/// Position feedback; the rig sets it to the command each tick (an ideal servo).
pub struct Feedback(pub f32);
impl CylinderFeedback for Feedback {
    fn position(&mut self) -> f32 {
        self.0
    }
}

/// A frame as the bus carries it: any id, remote or data, up to 16 bytes (so the tests can
/// send what the protocol's frame rejects).
#[derive(Clone, Debug)]
pub struct Wire {
    pub id: Id,
    pub remote: bool,
    pub data: Vec<u8>,
}
impl embedded_can::Frame for Wire {
    fn new(id: impl Into<Id>, data: &[u8]) -> Option<Self> {
        (data.len() <= 8).then(|| Wire { id: id.into(), remote: false, data: data.to_vec() })
    }
    fn new_remote(id: impl Into<Id>, dlc: usize) -> Option<Self> {
        (dlc <= 8).then(|| Wire { id: id.into(), remote: true, data: vec![0; dlc] })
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
        self.data.len()
    }
    fn data(&self) -> &[u8] {
        &self.data
    }
}

#[derive(Default)]
pub struct Bus {
    pub rx: VecDeque<Frame>,
    /// Received before `rx`: frames the protocol's type cannot hold.
    pub rx_wire: VecDeque<Wire>,
    pub tx: Vec<Frame>,
    /// Mailboxes full: transmit refuses.
    pub busy: bool,
    /// The next receive reports a FIFO overrun (then the frames follow).
    pub overrun: bool,
    /// Three transmit mailboxes, as bxCAN has: a frame waits in one until [`Bus::deliver`];
    /// with all three full, a frame of higher priority than the lowest waiting one takes
    /// its place and that one is handed back. `None`: every frame goes out at once.
    pub mailboxes: Option<Vec<Frame>>,
    /// Frames withdrawn from the mailboxes.
    pub withdrawn: Vec<Frame>,
}

impl Bus {
    /// The waiting frames win the bus, highest priority first.
    pub fn deliver(&mut self) {
        if let Some(mb) = self.mailboxes.as_mut() {
            mb.sort_by_key(|f| f.id);
            self.tx.append(mb);
        }
    }
}
impl embedded_can::nb::Can for Bus {
    type Frame = Wire;
    type Error = ErrorKind;
    fn transmit(&mut self, f: &Wire) -> nb::Result<Option<Wire>, ErrorKind> {
        if self.busy {
            return Err(nb::Error::WouldBlock);
        }
        let f = Frame::from_can(f).ok_or(nb::Error::Other(ErrorKind::Other))?;
        let wire =
            |f: Frame| Wire { id: embedded_can::Frame::id(&f), remote: false, data: f.payload().to_vec() };
        match self.mailboxes.as_mut() {
            None => self.tx.push(f),
            Some(mb) if mb.len() < 3 => mb.push(f),
            Some(mb) => {
                let (i, lowest) =
                    mb.iter().enumerate().max_by_key(|(_, w)| w.id).map(|(i, w)| (i, *w)).unwrap();
                if f.id >= lowest.id {
                    return Err(nb::Error::WouldBlock);
                }
                mb[i] = f;
                return Ok(Some(wire(lowest)));
            }
        }
        Ok(None)
    }
    fn receive(&mut self) -> nb::Result<Wire, ErrorKind> {
        if std::mem::take(&mut self.overrun) {
            return Err(nb::Error::Other(ErrorKind::Overrun));
        }
        if let Some(w) = self.rx_wire.pop_front() {
            return Ok(w);
        }
        let f = self.rx.pop_front().ok_or(nb::Error::WouldBlock)?;
        Ok(Wire { id: embedded_can::Frame::id(&f), remote: false, data: f.payload().to_vec() })
    }
}

impl firmware::io::TxAbort for Bus {
    fn was_bus_off(&mut self) -> bool {
        false
    }
    /// Without mailboxes frames go out at once: none waits.
    fn abort_waiting(&mut self, stale: fn(u16) -> bool) -> u32 {
        let Some(mb) = self.mailboxes.as_mut() else { return 0 };
        let (gone, kept): (Vec<Frame>, Vec<Frame>) = mb.drain(..).partition(|f| stale(f.id));
        *mb = kept;
        let n = gone.len() as u32;
        self.withdrawn.extend(gone);
        n
    }
}

#[derive(Default)]
pub struct Wd(pub u64);
impl Watchdog for Wd {
    fn feed(&mut self) {
        self.0 += 1;
    }
}

/// Advances `step` µs per reading: a tick reads at its start and end, so it lasts `step` µs.
pub struct Clk {
    pub now: u32,
    pub step: u32,
}
impl Clock for Clk {
    fn now_us(&mut self) -> u32 {
        let t = self.now;
        self.now = self.now.wrapping_add(self.step);
        t
    }
}

pub struct Emu;
impl Board for Emu {
    type Adc = Adc;
    type EStop = Pin;
    type Reset = Pin;
    type Key = Pin;
    type Lock = Pin;
    type Unlock = Pin;
    type ServoReady = Pin;
    type EndSwitch = Pin;
    type ServoEnable = Pin;
    type Lamp = Pin;
    type Pwm = Pwm;
    type Feedback = Feedback;
    type Can = Bus;
    type Watchdog = Wd;
    type Clock = Clk;
}

pub fn io(zero: u16) -> Io<Emu> {
    Io {
        adc: Adc(Axes::splat(zero)),
        estop: Pin::at(true),
        reset: Pin::at(false),
        key: Pin::at(true),
        lock: Pin::at(false),
        unlock: Pin::at(false),
        servo_ready: Pin::at(true),
        end_switch: Pin::at(false),
        servo_enable: Pin::at(false),
        lamp: Pin::at(false),
        pwm: Pwm(0),
        feedback: Feedback(0.0),
        can: Bus::default(),
        watchdog: Wd::default(),
        clock: Clk { now: 0, step: 100 },
    }
}

/// The controller on the emulated board with a host sending heartbeats (each echoing the
/// latest `CtrlStatus` it heard) and the instructor's command every 100 ms, from the first
/// status on.
pub struct Rig {
    pub c: Controller<Emu>,
    pub heartbeat: bool,
    pub hb_tx: TxCounter,
    pub cmd_tx: TxCounter,
    pub instructor: Option<InstructorCmd>,
    /// Keep every transmitted frame (else the bus log is cleared each tick).
    pub keep_tx: bool,
    /// `CtrlStateSeq` of the latest status the host heard.
    pub status_seq: Option<u16>,
    /// The host's 100 ms frames are due (they wait for the first status).
    due: bool,
    /// Frames of `can.tx` the host has read.
    tx_seen: usize,
    /// The heartbeat sent in the last step, if one was.
    last_hb: Option<Frame>,
}

impl Rig {
    pub fn new(cfg: Config) -> Rig {
        let zero = cfg.levers.hoist.raw_zero;
        let c = Controller::new(cfg, io(zero)).expect("valid params");
        Rig {
            c,
            heartbeat: true,
            hb_tx: TxCounter::new(),
            cmd_tx: TxCounter::new(),
            instructor: None,
            keep_tx: false,
            status_seq: None,
            due: false,
            tx_seen: 0,
            last_hb: None,
        }
    }
    pub fn default() -> Rig {
        Rig::new(Config::default_crane())
    }
    /// Lever `axis` at deflection `f` in −1…1.
    pub fn lever(&mut self, axis: Mechanism, f: f32) {
        let cal = self.c.config().levers[axis];
        let raw = if f >= 0.0 {
            f32::from(cal.raw_zero) + f * f32::from(cal.raw_max - cal.raw_zero)
        } else {
            f32::from(cal.raw_zero) + f * f32::from(cal.raw_zero - cal.raw_min)
        };
        self.c.io_mut().adc.0[axis] = raw.round() as u16;
    }
    pub fn raw(&mut self, axis: Mechanism, raw: u16) {
        self.c.io_mut().adc.0[axis] = raw;
    }
    /// A heartbeat from `tx` echoing the latest status the host heard.
    pub fn live_hb(&self, tx: &mut TxCounter) -> Frame {
        tx.encode(&HostHeartbeat { status_echo: self.status_seq.unwrap_or(0), ..HostHeartbeat::default() })
    }
    /// The heartbeat the host sent before the last tick, if it sent one.
    pub fn last_heartbeat(&self) -> Option<Frame> {
        self.last_hb
    }
    pub fn step(&mut self) {
        let t = self.c.ticks();
        self.last_hb = None;
        self.due |= t.is_multiple_of(100);
        if self.due && self.status_seq.is_some() {
            self.due = false;
            if self.heartbeat {
                let mut tx = self.hb_tx;
                let f = self.live_hb(&mut tx);
                self.hb_tx = tx;
                self.last_hb = Some(f);
                self.c.io_mut().can.rx.push_back(f);
            }
            if let Some(cmd) = self.instructor {
                let f = self.cmd_tx.encode(&cmd);
                self.c.io_mut().can.rx.push_back(f);
            }
        }
        if !self.keep_tx {
            self.c.io_mut().can.tx.clear();
            self.tx_seen = 0;
        }
        // Ticks start every 1000 µs; the tick itself lasts `clock.step` µs.
        self.c.io_mut().clock.now = (t as u32).wrapping_mul(1000);
        self.c.tick();
        let tx = &self.c.io().can.tx;
        for f in tx.get(self.tx_seen..).unwrap_or(&[]) {
            if let Some(st) = (f.id == CtrlStatus::ID).then(|| CtrlStatus::decode(f).ok()).flatten() {
                self.status_seq = Some(st.state_seq);
            }
        }
        self.tx_seen = tx.len();
        // Ideal servo: the cylinder is where it was commanded.
        let cmd = self.c.snapshot().cylinder.cmd;
        self.c.io_mut().feedback.0 = cmd;
    }
    pub fn run(&mut self, n: u64) {
        for _ in 0..n {
            self.step();
        }
    }
    /// Runs until `f` holds or `max` ticks passed; returns the ticks taken.
    pub fn run_until(&mut self, max: u64, mut f: impl FnMut(&firmware::Snapshot) -> bool) -> Option<u64> {
        for k in 0..max {
            self.step();
            if f(self.c.snapshot()) {
                return Some(k + 1);
            }
        }
        None
    }
    /// Powers up to Ready (levers at zero, heartbeat present).
    pub fn ready(mut self) -> Rig {
        let r = self.run_until(1000, |s| s.mode == protocol::CtrlMode::Ready);
        assert!(r.is_some(), "not Ready: {:?}", self.c.snapshot().mode);
        self
    }
    pub fn instructor(&mut self) -> &mut InstructorCmd {
        self.instructor.get_or_insert_with(InstructorCmd::default)
    }
    pub fn send(&mut self, f: Frame) {
        self.c.io_mut().can.rx.push_back(f);
    }
}

pub fn decode<M: CanMessage>(frames: &[Frame]) -> Vec<M> {
    frames.iter().filter(|f| f.id == M::ID).filter_map(|f| M::decode(f).ok()).collect()
}

/// The score of a calm pick that ended at `t` [s], for tests of how scores are sent.
pub fn score(t: f32) -> firmware::scoring::MoveScore {
    firmware::scoring::MoveScore {
        kind: protocol::MoveKind::Pick,
        t_start: 0.0,
        t_end: t,
        cycle_time: t,
        max_swing: 0.01,
        residual_swing: 0.0,
        landing_speed: 0.1,
        hard_landing: false,
        align_error: Some(0.01),
        attempts: 1,
        collisions: 0,
        assists: firmware::assists::AssistSet::NONE,
    }
}
