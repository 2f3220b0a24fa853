//! One drive per mechanism: the ramped speed reference, the motor's n0 from it (with the
//! hoist's load compensation), and the brake sequence.
//!
//! The drive reaches the model as model-core's [`Mode`]: a set brake is `Braking` (the model
//! locks it at standstill and decelerates it with the brake torque otherwise), an open brake
//! is `Motor { n0 }`. Speeds are in the motor's positive sense: hoisting up, +X, +Y.

use crate::limits::Axis;
use crate::Limit;
use crate::TICK_S;
use model_core::Mode;

/// Brake sequence of one mechanism.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Brake {
    /// Brake holding; the drive is off.
    #[default]
    Set,
    /// Demand seen: the drive builds holding torque, the brake lifts after a delay.
    Releasing,
    /// Brake open: the drive follows the ramped reference.
    Open,
}

/// What the drive is told this tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    /// Speed target after every limit [m/s] (0 = stop).
    pub target: f32,
    /// Measured mechanism speed [m/s], positive sense.
    pub speed: f32,
    /// n0 offset that makes the drive hold the present load at zero speed [rpm]
    /// (hoist: c_h·T/k; travel drives: 0).
    pub hold_rpm: f32,
    /// Drop the brake now, whatever the speed (e-stop, latched fault).
    pub emergency: bool,
}

/// A mechanism's drive.
#[derive(Clone, Copy, Debug)]
pub struct Drive {
    axis: Axis,
    release_ticks: u32,
    set_ticks: u32,
    standstill: f32,
    v_ref: f32,
    n0: f32,
    brake: Brake,
    timer: u32,
}

/// A target below this is no demand [m/s].
const NO_DEMAND: f32 = 1e-4;

impl Drive {
    /// A drive with its brake set.
    pub fn new(axis: Axis, release_ticks: u32, set_ticks: u32, standstill: f32) -> Self {
        Drive { axis, release_ticks, set_ticks, standstill, v_ref: 0.0, n0: 0.0, brake: Brake::Set, timer: 0 }
    }

    /// One tick: advances the brake sequence and the ramp; returns the model mode.
    pub fn update(&mut self, c: &Command) -> Mode<f32> {
        let target =
            if c.target.is_finite() { c.target.limit(-self.axis.v_max, self.axis.v_max) } else { 0.0 };
        let hold = if c.hold_rpm.is_finite() { c.hold_rpm } else { 0.0 };
        let speed = if c.speed.is_finite() { c.speed } else { 0.0 };
        let demand = target.abs() > NO_DEMAND;
        if c.emergency {
            self.brake_now();
            return Mode::Braking;
        }
        match self.brake {
            Brake::Set => {
                self.v_ref = 0.0;
                if demand {
                    self.brake = Brake::Releasing;
                    self.timer = 0;
                }
            }
            Brake::Releasing => {
                self.v_ref = 0.0;
                self.timer = self.timer.saturating_add(1);
                if !demand {
                    self.brake = Brake::Set;
                } else if self.timer >= self.release_ticks {
                    self.brake = Brake::Open;
                    self.timer = 0;
                }
            }
            Brake::Open => {
                let step = self.axis.ramp * TICK_S;
                self.v_ref += (target - self.v_ref).limit(-step, step);
                let still = self.v_ref == 0.0 && speed.abs() < self.standstill;
                if !demand && still {
                    self.timer = self.timer.saturating_add(1);
                    if self.timer >= self.set_ticks {
                        self.brake = Brake::Set;
                        self.timer = 0;
                    }
                } else {
                    self.timer = 0;
                }
            }
        }
        // The drive holds the load (its torque equals the load torque at zero speed) from the
        // moment it is energised, so opening the brake neither drops nor lifts the load.
        self.n0 = (self.axis.kappa * self.v_ref + hold).limit(-self.axis.n0_max, self.axis.n0_max);
        match self.brake {
            Brake::Open => Mode::Motor { n0: self.n0 },
            Brake::Set | Brake::Releasing => Mode::Braking,
        }
    }

    /// One tick with an assist's acceleration for the reference to follow [m/s²], within
    /// the ramp and ±v_max, instead of the ramp to `c.target`; it keeps the brake open. Only
    /// with the brake open and a finite acceleration: otherwise [`Drive::update`].
    pub fn update_with(&mut self, c: &Command, accel: f32) -> Mode<f32> {
        if c.emergency || self.brake != Brake::Open || !accel.is_finite() {
            return self.update(c);
        }
        let step = self.axis.ramp * TICK_S;
        let v = self.v_ref + (accel * TICK_S).limit(-step, step);
        self.v_ref = v.limit(-self.axis.v_max, self.axis.v_max);
        self.timer = 0;
        let hold = if c.hold_rpm.is_finite() { c.hold_rpm } else { 0.0 };
        self.n0 = (self.axis.kappa * self.v_ref + hold).limit(-self.axis.n0_max, self.axis.n0_max);
        Mode::Motor { n0: self.n0 }
    }

    /// Drops the brake now, whatever the speed, with the reference at zero.
    pub fn brake_now(&mut self) {
        self.brake = Brake::Set;
        self.v_ref = 0.0;
        self.n0 = 0.0;
        self.timer = 0;
    }

    /// The ramped speed reference [m/s].
    pub fn v_ref(&self) -> f32 {
        self.v_ref
    }
    /// The drive's last n0 [rpm].
    pub fn n0(&self) -> f32 {
        self.n0
    }
    /// The brake's state.
    pub fn brake(&self) -> Brake {
        self.brake
    }
    /// Brake set and reference at zero.
    pub fn is_stopped(&self) -> bool {
        self.brake == Brake::Set
    }
    /// The axis table in use.
    pub fn axis(&self) -> &Axis {
        &self.axis
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::limits::Limits;

    fn drive() -> (Drive, Limits) {
        let l = Limits::default();
        (Drive::new(l.trolley, l.brake_release_ticks, l.brake_set_ticks, l.standstill_speed), l)
    }

    fn cmd(target: f32) -> Command {
        Command { target, speed: 0.0, hold_rpm: 0.0, emergency: false }
    }

    #[test]
    fn brake_releases_on_demand_after_the_release_delay() {
        let (mut d, l) = drive();
        assert_eq!(d.update(&cmd(0.0)), Mode::Braking);
        assert_eq!(d.brake(), Brake::Set);
        d.update(&cmd(1.0));
        assert_eq!(d.brake(), Brake::Releasing);
        for _ in 1..l.brake_release_ticks {
            assert_eq!(d.update(&cmd(1.0)), Mode::Braking);
            assert_eq!(d.v_ref(), 0.0, "no reference before the brake is open");
        }
        let m = d.update(&cmd(1.0));
        assert_eq!(d.brake(), Brake::Open);
        assert!(matches!(m, Mode::Motor { .. }));
    }

    #[test]
    fn demand_withdrawn_while_releasing_sets_the_brake_again() {
        let (mut d, _) = drive();
        d.update(&cmd(1.0));
        d.update(&cmd(1.0));
        d.update(&cmd(0.0));
        assert_eq!(d.brake(), Brake::Set);
    }

    fn open(d: &mut Drive, l: &Limits) {
        for _ in 0..=l.brake_release_ticks {
            d.update(&cmd(0.5));
        }
        assert_eq!(d.brake(), Brake::Open);
    }

    #[test]
    fn ramp_rises_at_the_axis_rate_and_n0_follows_kappa() {
        let (mut d, l) = drive();
        open(&mut d, &l);
        let v0 = d.v_ref();
        for _ in 0..100 {
            d.update(&cmd(l.trolley.v_max));
        }
        // 100 ticks at 0.5 m/s² = 0.05 m/s (f32 sum of 1e-4 m/s steps: 1e-6 slack).
        assert!((d.v_ref() - v0 - 100.0 * l.trolley.ramp * TICK_S).abs() < 1e-5, "{}", d.v_ref());
        assert!((d.n0() - d.v_ref() * l.trolley.kappa).abs() < 1e-3);
        for _ in 0..5000 {
            d.update(&cmd(10.0));
        }
        assert_eq!(d.v_ref(), l.trolley.v_max, "target is clamped to v_max");
        assert!(d.n0() <= l.trolley.n0_max);
        // Ramp down takes v_max/ramp.
        let ticks = (l.trolley.v_max / (l.trolley.ramp * TICK_S)).ceil() as u32;
        for _ in 0..ticks - 5 {
            d.update(&cmd(0.0));
        }
        assert!(d.v_ref() > 0.0);
        for _ in 0..10 {
            d.update(&cmd(0.0));
        }
        assert_eq!(d.v_ref(), 0.0);
    }

    #[test]
    fn brake_sets_only_at_standstill_after_the_hold_time() {
        let (mut d, l) = drive();
        open(&mut d, &l);
        // Reference ramps to zero but the mechanism still rolls: brake stays open.
        for _ in 0..3000 {
            d.update(&Command { speed: 0.1, ..cmd(0.0) });
        }
        assert_eq!(d.brake(), Brake::Open);
        for _ in 0..l.brake_set_ticks - 1 {
            d.update(&cmd(0.0));
        }
        assert_eq!(d.brake(), Brake::Open);
        assert_eq!(d.update(&cmd(0.0)), Mode::Braking);
        assert_eq!(d.brake(), Brake::Set);
    }

    #[test]
    fn emergency_drops_the_brake_at_any_speed() {
        let (mut d, l) = drive();
        open(&mut d, &l);
        for _ in 0..1000 {
            d.update(&cmd(1.0));
        }
        let m = d.update(&Command { emergency: true, speed: 0.5, ..cmd(1.0) });
        assert_eq!(m, Mode::Braking);
        assert_eq!(d.brake(), Brake::Set);
        assert_eq!(d.v_ref(), 0.0);
    }

    #[test]
    fn an_assist_acceleration_is_followed_within_the_ramp_and_keeps_the_brake_open() {
        let (mut d, l) = drive();
        // Not while the brake is set: an assist never releases it.
        d.update_with(&cmd(0.0), 0.3);
        assert_eq!(d.brake(), Brake::Set);
        open(&mut d, &l);
        let v0 = d.v_ref();
        for _ in 0..100 {
            d.update_with(&cmd(0.0), 0.2);
        }
        assert!((d.v_ref() - v0 - 0.02).abs() < 1e-5, "{}", d.v_ref());
        // n0 follows the reference as in the ramp, with the hold offset, within ±n0_max.
        let m = d.update_with(&Command { hold_rpm: 10.0, ..cmd(0.0) }, 0.2);
        assert_eq!(m, Mode::Motor { n0: d.n0() });
        assert!((d.n0() - (l.trolley.kappa * d.v_ref() + 10.0)).abs() < 1e-3, "{}", d.n0());
        let m = d.update_with(&Command { hold_rpm: -1e9, ..cmd(0.0) }, 0.2);
        assert_eq!(m, Mode::Motor { n0: -l.trolley.n0_max });
        // A non-finite acceleration is no assist: the ramp towards the target.
        let v = d.v_ref();
        d.update_with(&cmd(0.0), f32::NAN);
        assert!((v - d.v_ref() - l.trolley.ramp * TICK_S).abs() < 1e-6, "ramped down");
        let v1 = d.v_ref();
        for _ in 0..100 {
            d.update_with(&cmd(0.0), -50.0);
        }
        assert!((v1 - d.v_ref() - 100.0 * l.trolley.ramp * TICK_S).abs() < 1e-5, "limited to the ramp");
        for _ in 0..l.brake_set_ticks + 10 {
            d.update_with(&cmd(0.0), 0.0);
        }
        assert_eq!(d.brake(), Brake::Open, "the assist's demand keeps the brake open");
        for _ in 0..20_000 {
            d.update_with(&cmd(0.0), 1.0);
        }
        assert_eq!(d.v_ref(), l.trolley.v_max, "clamped to v_max");
        let m = d.update_with(&Command { emergency: true, ..cmd(0.0) }, 1.0);
        assert_eq!(m, Mode::Braking, "the emergency overrides the assist");
        assert_eq!(d.v_ref(), 0.0);
    }

    #[test]
    fn hoist_hold_offset_is_in_n0_at_zero_reference() {
        let l = Limits::default();
        let mut d = Drive::new(l.hoist, l.brake_release_ticks, l.brake_set_ticks, l.standstill_speed);
        let hold = 74.5;
        for _ in 0..=l.brake_release_ticks {
            d.update(&Command { target: 0.5, speed: 0.0, hold_rpm: hold, emergency: false });
        }
        let m = d.update(&Command { target: 0.5, speed: 0.0, hold_rpm: hold, emergency: false });
        let Mode::Motor { n0 } = m else { unreachable!("brake open") };
        assert!((n0 - (hold + l.hoist.kappa * d.v_ref())).abs() < 1e-3);
    }
}
