//! The Controller wired to the emulated board and the host, stepped one 1 ms tick at a time.

use crate::emu::{self, Emu, Handles};
use firmware::{Config, Controller, Snapshot};
use model_core::ParamError;
use protocol::{CtrlMode, Frame};

/// The tick timer's period \[µs\].
pub const TICK_US: u64 = 1000;

/// The whole emulated cab.
pub struct Rig {
    /// The real Controller.
    pub c: Controller<Emu>,
    /// The harness's side of the hardware.
    pub hw: Handles,
    /// The host node on the bus.
    pub host: emu::host::Host,
    /// Extra host-side frames to send at the start of the next tick (garbage, bad CRCs).
    pub inject_frames: Vec<Frame>,
    /// Times the watchdog would have bitten.
    pub watchdog_bites: u64,
    tx: Vec<Frame>,
    rx: Vec<(u64, Frame)>,
    controller_cycles: Option<u64>,
    /// Real start of the next tick [µs].
    t_us: u64,
    /// The tick timer's deadline that tick serves [µs].
    deadline_us: u64,
    /// Next millisecond the host acts at.
    host_ms: u64,
    /// Timer deadlines that passed while a tick was still running (their ticks are lost).
    pub lost_ticks: u64,
}

impl Rig {
    /// A cab powered on with `cfg`; `seed` drives lever noise and bus fault draws.
    pub fn new(cfg: Config, seed: u64) -> Result<Rig, ParamError> {
        let (io, hw) = emu::board(&cfg, seed);
        let c = Controller::new(cfg, io)?;
        Ok(Rig {
            c,
            hw,
            host: emu::host::Host::default(),
            inject_frames: Vec::new(),
            watchdog_bites: 0,
            tx: Vec::new(),
            rx: Vec::new(),
            controller_cycles: None,
            t_us: 0,
            deadline_us: 0,
            host_ms: 0,
            lost_ticks: 0,
        })
    }

    /// Simulated time \[µs\] of the next tick's start (the tick count's time until a tick
    /// overran the timer).
    pub fn now_us(&self) -> u64 {
        self.t_us
    }
    /// Simulated time \[s\] of the next tick's start.
    pub fn time(&self) -> f64 {
        self.t_us as f64 * 1e-6
    }
    /// The Controller's state after the last tick.
    pub fn snap(&self) -> &Snapshot {
        self.c.snapshot()
    }

    /// One tick: host frames out, the Controller's tick (its cost from the clock model),
    /// then the wire, the servo and the watchdog up to the next tick's start. The 1 kHz
    /// timer pends one interrupt: a tick running past its deadline delays the next one to
    /// its end, and further deadlines passed meanwhile are lost.
    pub fn step(&mut self) {
        let start = self.t_us;
        self.tx.clear();
        self.tx.append(&mut self.inject_frames);
        for f in &self.tx {
            self.hw.bus.host_send(start, *f);
        }
        self.hw.clock.set(start);
        self.hw.bus.set_cab_time(start + self.hw.clock.base_us());
        match self.controller_cycles.as_mut() {
            Some(total) => {
                let t0 = crate::cpu::cycles();
                self.c.tick();
                *total += crate::cpu::cycles().wrapping_sub(t0);
            }
            None => self.c.tick(),
        }
        let end = start + self.hw.clock.tick_cost_us();
        let next_deadline = self.deadline_us + TICK_US;
        let next = if end <= next_deadline {
            self.deadline_us = next_deadline;
            next_deadline
        } else {
            let served = end / TICK_US * TICK_US;
            self.lost_ticks += (served - next_deadline) / TICK_US;
            self.deadline_us = served;
            end
        };
        while self.host_ms * TICK_US < next {
            self.tx.clear();
            self.host.due(self.host_ms, &mut self.tx);
            for f in &self.tx {
                self.hw.bus.host_send(self.host_ms * TICK_US, *f);
            }
            self.host_ms += 1;
        }
        self.rx.clear();
        self.hw.bus.advance(next, &mut self.rx);
        for (t, f) in &self.rx {
            self.host.receive(*t as f64 * 1e-6, f);
        }
        self.hw.servo.step((next - start) as f32 * 1e-6);
        for _ in start / TICK_US..next / TICK_US {
            if self.hw.watchdog.tick() {
                self.watchdog_bites += 1;
            }
        }
        self.t_us = next;
    }

    /// Counts [`crate::cpu::cycles`] spent in the Controller's tick from now on.
    pub fn time_controller(&mut self) {
        self.controller_cycles.get_or_insert(0);
    }
    /// Cycles spent in the Controller's tick since [`Rig::time_controller`].
    pub fn controller_cycles(&self) -> Option<u64> {
        self.controller_cycles
    }

    /// Runs `n` ticks.
    pub fn run(&mut self, n: u64) {
        for _ in 0..n {
            self.step();
        }
    }

    /// Runs until `f` holds (checked after each tick) or `max` ticks passed; the ticks taken.
    pub fn run_until(&mut self, max: u64, mut f: impl FnMut(&Rig) -> bool) -> Option<u64> {
        for k in 0..max {
            self.step();
            if f(self) {
                return Some(k + 1);
            }
        }
        None
    }

    /// Powers up to Ready (levers at zero, key on, heartbeat present); the ticks taken.
    pub fn power_up(&mut self) -> Option<u64> {
        self.run_until(5000, |r| r.snap().mode == CtrlMode::Ready)
    }

    /// Presses the cab's reset button for 100 ms and releases it; true if the latched
    /// faults cleared.
    pub fn press_reset(&mut self) -> bool {
        self.hw.inputs.reset.set(true);
        self.run(100);
        self.hw.inputs.reset.set(false);
        self.run(50);
        self.snap().faults == 0
    }

    /// Latched faults, by `protocol::fault` bit, as a short text.
    pub fn fault_names(bits: u16) -> String {
        let v = host_bridge::station::names(bits, &host_bridge::station::FAULT_BITS);
        if v.is_empty() {
            "none".into()
        } else {
            v.join(",")
        }
    }
}
