//! The zero-position interlock per axis: after an automatic stop, an axis moves again only
//! once its own master switch has been seen at zero with the cause cleared.
//!
//! A cause stops an axis the moment it appears (not when the drive reaches standstill); the
//! axis then needs its lever at zero for [`Limits::rearm_zero_ticks`](crate::Limits) in a row,
//! and still at zero when the cause has cleared. Axes not stopped by a cause keep going.

use model_core::Axes;

/// Why each axis is stopped this tick (any true cause stops it).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Causes {
    /// Motion not permitted: key off, host lost, not Ready/Running (e-stop, faults, power-on).
    pub all: bool,
    /// Per axis: its lever faulted, the wind stop (gantry), hoisting up while overloaded.
    pub axis: Axes<bool>,
}

/// The interlock's state.
#[derive(Clone, Copy, Debug)]
pub struct ZeroInterlock {
    armed: Axes<bool>,
    zero_run: Axes<u32>,
    ticks: u32,
}

impl ZeroInterlock {
    /// Not armed: every axis first needs its lever at zero for `zero_ticks`.
    pub fn new(zero_ticks: u32) -> Self {
        ZeroInterlock { armed: Axes::splat(false), zero_run: Axes::splat(0), ticks: zero_ticks.max(1) }
    }

    /// First half of a tick: each lever's signal at zero (`at_zero`) or not. Returns the axes
    /// whose lever has read zero long enough (the debounced zero).
    pub fn observe(&mut self, at_zero: Axes<bool>) -> Axes<bool> {
        self.zero_run = self.zero_run.zip(at_zero).map(|(n, z)| if z { n.saturating_add(1) } else { 0 });
        self.settled()
    }

    /// Second half: the causes of this tick. Returns the axes that may follow their levers.
    pub fn arm(&mut self, causes: &Causes) -> Axes<bool> {
        let stopped = causes.axis.map(|a| a || causes.all);
        let settled = self.settled();
        self.armed = self.armed.zip(stopped).zip(settled).map(|((armed, stop), z)| !stop && (armed || z));
        self.armed
    }

    /// The axes whose lever has read zero for the debounce time.
    pub fn settled(&self) -> Axes<bool> {
        let ticks = self.ticks;
        self.zero_run.map(|n| n >= ticks)
    }

    /// Any axis waits for its lever at zero.
    pub fn waiting(&self) -> bool {
        self.armed.any(|a| !*a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(z: &mut ZeroInterlock, c: &Causes, at_zero: Axes<bool>, n: u32) -> Axes<bool> {
        let mut armed = Axes::splat(false);
        for _ in 0..n {
            z.observe(at_zero);
            armed = z.arm(c);
        }
        armed
    }

    const NONE: Causes = Causes { all: false, axis: Axes::new(false, false, false) };
    const ZERO: Axes<bool> = Axes::new(true, true, true);

    #[test]
    fn arms_after_the_lever_reads_zero_long_enough() {
        let mut z = ZeroInterlock::new(20);
        assert_eq!(run(&mut z, &NONE, ZERO, 19), Axes::splat(false));
        assert_eq!(run(&mut z, &NONE, ZERO, 1), Axes::splat(true));
        // Deflected after arming: still armed (the lever is followed).
        assert_eq!(run(&mut z, &NONE, Axes::splat(false), 100), Axes::splat(true));
    }

    #[test]
    fn a_cause_stops_only_its_axis_and_the_lever_held_keeps_it_stopped() {
        let mut z = ZeroInterlock::new(20);
        run(&mut z, &NONE, ZERO, 20);
        let held = Axes::new(true, false, false);
        let wind = Causes { all: false, axis: Axes::new(false, false, true) };
        assert_eq!(run(&mut z, &wind, held, 1), Axes::new(true, true, false), "the trolley keeps going");
        // The wind drops, the gantry lever is still held: stays stopped.
        assert_eq!(run(&mut z, &NONE, held, 1000), Axes::new(true, true, false));
        // Back to zero for 19 ticks is not enough, 20 is.
        assert!(!run(&mut z, &NONE, ZERO, 19).gantry);
        assert!(run(&mut z, &NONE, ZERO, 1).gantry);
    }

    #[test]
    fn a_lever_already_at_zero_re_arms_when_the_cause_clears() {
        let mut z = ZeroInterlock::new(20);
        let all = Causes { all: true, ..NONE };
        assert_eq!(run(&mut z, &all, ZERO, 100), Axes::splat(false), "never armed while the cause lasts");
        assert!(z.waiting());
        assert_eq!(run(&mut z, &NONE, ZERO, 1), Axes::splat(true));
        assert!(!z.waiting());
    }
}
