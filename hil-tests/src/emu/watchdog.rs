//! The independent watchdog: counts feeds and flags starvation.

use std::cell::Cell;
use std::rc::Rc;

/// Reload period of the emulated IWDG \[ms\]; a real one would reset the MCU after this
/// long without a feed, which the emulation records instead.
pub const TIMEOUT_TICKS: u64 = 10;

#[derive(Debug, Default)]
struct Inner {
    feeds: Cell<u64>,
    last_feed_tick: Cell<u64>,
    ticks: Cell<u64>,
    longest_gap: Cell<u64>,
    starvations: Cell<u64>,
    starved: Cell<bool>,
}

/// Shared handle.
#[derive(Clone, Debug, Default)]
pub struct WatchdogHandle(Rc<Inner>);

impl WatchdogHandle {
    /// Feeds so far.
    pub fn feeds(&self) -> u64 {
        self.0.feeds.get()
    }
    /// Advances one millisecond of real time (the harness calls it for every millisecond
    /// boundary a tick's interval crosses); true when the watchdog would have bitten.
    pub fn tick(&self) -> bool {
        let t = self.0.ticks.get() + 1;
        self.0.ticks.set(t);
        let gap = t - self.0.last_feed_tick.get();
        self.0.longest_gap.set(self.0.longest_gap.get().max(gap));
        let bite = gap > TIMEOUT_TICKS && !self.0.starved.get();
        if bite {
            self.0.starved.set(true);
            self.0.starvations.set(self.0.starvations.get() + 1);
        }
        bite
    }
    /// Times the watchdog would have bitten.
    pub fn starvations(&self) -> u64 {
        self.0.starvations.get()
    }
    /// Longest run of ticks without a feed.
    pub fn longest_gap(&self) -> u64 {
        self.0.longest_gap.get()
    }
}

/// The Controller's watchdog.
#[derive(Debug)]
pub struct Watchdog(pub WatchdogHandle);

impl firmware::io::Watchdog for Watchdog {
    fn feed(&mut self) {
        let i = &self.0 .0;
        i.feeds.set(i.feeds.get() + 1);
        // The feed belongs to the tick being run (counted by `tick` after it).
        i.last_feed_tick.set(i.ticks.get() + 1);
        i.starved.set(false);
    }
}
