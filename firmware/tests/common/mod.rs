//! The controller on `firmware::testing`'s plain board, with a scripted host.
#![allow(dead_code)]

use firmware::io::{Board, Io};
use firmware::testing::{self, Adc, Fallible, Feedback, Pwm, Watchdog};
use firmware::{Axes, Config, Controller, Mechanism};
use protocol::{CanMessage, CtrlStatus, Frame, HostHeartbeat, InstructorCmd, TxCounter};

/// Every pin can be made to fail.
pub type Pin = testing::Pin<Fallible>;
/// The bus keeps every frame sent.
pub type Bus = testing::Can<Vec<Frame>>;

fn pin(level: bool) -> Pin {
    testing::Pin(Fallible::at(level))
}

/// A pin at high whose every read and write fails.
pub fn failing_pin() -> Pin {
    testing::Pin(Fallible { level: true, fails: true })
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
    type Watchdog = Watchdog;
    type Clock = testing::Clock;
}

pub fn io(zero: u16) -> Io<Emu> {
    Io {
        adc: Adc(Axes::splat(zero)),
        estop: pin(true),
        reset: pin(false),
        key: pin(true),
        lock: pin(false),
        unlock: pin(false),
        servo_ready: pin(true),
        end_switch: pin(false),
        servo_enable: pin(false),
        lamp: pin(false),
        pwm: Pwm(0),
        feedback: Feedback(0.0),
        can: Bus::default(),
        watchdog: Watchdog::default(),
        clock: testing::Clock { now: 0, step: 100 },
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
                self.push(f);
            }
            if let Some(cmd) = self.instructor {
                let f = self.cmd_tx.encode(&cmd);
                self.push(f);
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
        self.push(f);
    }
    fn push(&mut self, f: Frame) {
        self.c.io_mut().can.rx.push_back(f).expect("receive queue full");
    }
}

pub fn decode<M: CanMessage>(frames: &[Frame]) -> Vec<M> {
    frames.iter().filter(|f| f.id == M::ID).filter_map(|f| M::decode(f).ok()).collect()
}

/// The score of a calm pick that ended at `t` [s], for tests of how scores are sent.
pub fn score(t: f32) -> firmware::MoveScore {
    firmware::MoveScore {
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
        assists: firmware::AssistSet::NONE,
    }
}
