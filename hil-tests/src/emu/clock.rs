//! The µs clock: the harness sets the start of each tick; every reading inside a tick
//! advances it by the tick's emulated execution time.

use std::cell::Cell;
use std::rc::Rc;

/// What the harness controls of the clock.
#[derive(Debug, Default)]
struct Inner {
    now: Cell<u32>,
    per_read: Cell<u32>,
}

/// Shared handle.
#[derive(Clone, Debug, Default)]
pub struct ClockHandle(Rc<Inner>);

impl ClockHandle {
    /// Starts a tick at `us`.
    pub fn set(&self, us: u32) {
        self.0.now.set(us);
    }
    /// Current reading without advancing.
    pub fn now(&self) -> u32 {
        self.0.now.get()
    }
    /// Emulated execution time of one tick [µs]: the Controller reads the clock at the
    /// start and end of a tick, so each reading advances the clock by this much.
    pub fn set_tick_cost(&self, us: u32) {
        self.0.per_read.set(us);
    }
    /// The emulated tick execution time [µs].
    pub fn tick_cost(&self) -> u32 {
        self.0.per_read.get()
    }
}

/// The Controller's clock.
#[derive(Debug)]
pub struct Clock(pub ClockHandle);

impl firmware::io::Clock for Clock {
    fn now_us(&mut self) -> u32 {
        let t = self.0.now();
        self.0 .0.now.set(t.wrapping_add(self.0.tick_cost()));
        t
    }
}
