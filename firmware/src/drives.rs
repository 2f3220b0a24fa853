//! One drive per mechanism: the ramped speed reference, the motor's n0 from it (with the
//! hoist's load compensation), and the brake sequence.
//!
//! The drive reaches the model as model-core's [`Mode`]: a set brake is `Braking` (the model
//! locks it at standstill and decelerates it with the brake torque otherwise), an open brake
//! is `Motor { n0 }`. Speeds are in the motor's positive sense: hoisting up, +X, +Y.

use crate::envelope::Bounded;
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

    /// One tick: advances the brake sequence and the reference; returns the model mode.
    ///
    /// With the brake open the reference ramps to the target, or follows the assist's
    /// acceleration within the ramp; either way it stays in the envelope's band (re-entering
    /// it at the ramp if the band moved past it) and within ±v_max. An assist never releases
    /// a set brake, and keeps it open while it acts (the envelope bounds for how long).
    pub fn update(&mut self, c: &Bounded) -> Mode<f32> {
        let target =
            if c.target().is_finite() { c.target().limit(-self.axis.v_max, self.axis.v_max) } else { 0.0 };
        let hold = if c.hold_rpm().is_finite() { c.hold_rpm() } else { 0.0 };
        let speed = if c.speed().is_finite() { c.speed() } else { 0.0 };
        let demand = target.abs() > NO_DEMAND;
        if c.emergency() {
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
                let accel = c.accel().filter(|a| a.is_finite());
                let v = match accel {
                    Some(a) => self.v_ref + (a * TICK_S).limit(-step, step),
                    None => self.v_ref + (target - self.v_ref).limit(-step, step),
                };
                // Outside the band (it moved past the reference): back into it at the ramp.
                let (lo, hi) = c.band();
                let v = if v > hi {
                    hi.max(self.v_ref - step)
                } else if v < lo {
                    lo.min(self.v_ref + step)
                } else {
                    v
                };
                self.v_ref = v.limit(-self.axis.v_max, self.axis.v_max);
                let still = self.v_ref == 0.0 && speed.abs() < self.standstill;
                if accel.is_none() && !demand && still {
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

    fn cmd(target: f32) -> Bounded {
        Bounded::lever(target, 0.0, 0.0, false)
    }

    /// The assist's acceleration with an open band.
    fn assisted(c: Bounded, accel: f32) -> Bounded {
        c.with_accel(accel, f32::NEG_INFINITY, f32::INFINITY)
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
            d.update(&Bounded::lever(0.0, 0.1, 0.0, false));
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
        let m = d.update(&Bounded::lever(1.0, 0.5, 0.0, true));
        assert_eq!(m, Mode::Braking);
        assert_eq!(d.brake(), Brake::Set);
        assert_eq!(d.v_ref(), 0.0);
    }

    #[test]
    fn an_assist_acceleration_is_followed_within_the_ramp_and_keeps_the_brake_open() {
        let (mut d, l) = drive();
        // Not while the brake is set: an assist never releases it.
        d.update(&assisted(cmd(0.0), 0.3));
        assert_eq!(d.brake(), Brake::Set);
        open(&mut d, &l);
        let v0 = d.v_ref();
        for _ in 0..100 {
            d.update(&assisted(cmd(0.0), 0.2));
        }
        assert!((d.v_ref() - v0 - 0.02).abs() < 1e-5, "{}", d.v_ref());
        // n0 follows the reference as in the ramp, with the hold offset, within ±n0_max.
        let m = d.update(&assisted(Bounded::lever(0.0, 0.0, 10.0, false), 0.2));
        assert_eq!(m, Mode::Motor { n0: d.n0() });
        assert!((d.n0() - (l.trolley.kappa * d.v_ref() + 10.0)).abs() < 1e-3, "{}", d.n0());
        let m = d.update(&assisted(Bounded::lever(0.0, 0.0, -1e9, false), 0.2));
        assert_eq!(m, Mode::Motor { n0: -l.trolley.n0_max });
        // A non-finite acceleration is no assist: the ramp towards the target.
        let v = d.v_ref();
        d.update(&assisted(cmd(0.0), f32::NAN));
        assert!((v - d.v_ref() - l.trolley.ramp * TICK_S).abs() < 1e-6, "ramped down");
        let v1 = d.v_ref();
        for _ in 0..100 {
            d.update(&assisted(cmd(0.0), -50.0));
        }
        assert!((v1 - d.v_ref() - 100.0 * l.trolley.ramp * TICK_S).abs() < 1e-5, "limited to the ramp");
        for _ in 0..l.brake_set_ticks + 10 {
            d.update(&assisted(cmd(0.0), 0.0));
        }
        assert_eq!(d.brake(), Brake::Open, "the assist's demand keeps the brake open");
        for _ in 0..20_000 {
            d.update(&assisted(cmd(0.0), 1.0));
        }
        assert_eq!(d.v_ref(), l.trolley.v_max, "clamped to v_max");
        let m = d.update(&assisted(Bounded::lever(0.0, 0.0, 0.0, true), 1.0));
        assert_eq!(m, Mode::Braking, "the emergency overrides the assist");
        assert_eq!(d.v_ref(), 0.0);
    }

    #[test]
    fn an_assisted_reference_stays_in_the_band_and_reenters_it_at_the_ramp() {
        let (mut d, l) = drive();
        open(&mut d, &l);
        let step = l.trolley.ramp * TICK_S;
        for _ in 0..2000 {
            d.update(&cmd(1.0));
        }
        let v0 = d.v_ref();
        assert!(v0 > 0.9, "{v0}");
        // The band drops below the reference: back into it at the ramp, not in one step,
        // whatever the assist asks.
        let band = |acc| cmd(0.0).with_accel(acc, -0.25, 0.25);
        d.update(&band(1.0));
        assert!((v0 - d.v_ref() - step).abs() < 1e-6, "{} after {v0}", d.v_ref());
        for _ in 0..5000 {
            let prev = d.v_ref();
            d.update(&band(1.0));
            assert!(prev - d.v_ref() <= step + 1e-7, "{prev} -> {}", d.v_ref());
            assert!(d.v_ref() >= 0.25, "never below the band's edge: {}", d.v_ref());
        }
        assert_eq!(d.v_ref(), 0.25, "held at the band's edge while the assist pushes on");
        // Inside the band the assist's acceleration is followed.
        for _ in 0..100 {
            d.update(&band(-0.5));
        }
        assert!((d.v_ref() - (0.25 - 100.0 * 0.5 * TICK_S)).abs() < 1e-5, "{}", d.v_ref());
        // Reversed, the lower edge is entered the same way: at the ramp, never in one step.
        for _ in 0..6000 {
            d.update(&cmd(-1.0));
        }
        let v1 = d.v_ref();
        assert!(v1 < -0.9, "{v1}");
        let up = |acc| cmd(0.0).with_accel(acc, -0.25, 0.25);
        d.update(&up(-1.0));
        assert!((d.v_ref() - v1 - step).abs() < 1e-6, "{} after {v1}", d.v_ref());
        for _ in 0..5000 {
            d.update(&up(-1.0));
        }
        assert_eq!(d.v_ref(), -0.25, "held at the lower edge");
        // A zero band stops it at the ramp (one step more for the f32 sum of the steps).
        let stop = cmd(0.0).with_accel(0.3, 0.0, 0.0);
        let ticks = (d.v_ref().abs() / step).ceil() as u32;
        for k in 0..=ticks {
            let prev = d.v_ref();
            d.update(&stop);
            assert!((d.v_ref() - prev).abs() <= step + 1e-7, "tick {k}: {prev} -> {}", d.v_ref());
        }
        assert_eq!(d.v_ref(), 0.0);
    }

    #[test]
    fn hoist_hold_offset_is_in_n0_at_zero_reference() {
        let l = Limits::default();
        let mut d = Drive::new(l.hoist, l.brake_release_ticks, l.brake_set_ticks, l.standstill_speed);
        let hold = 74.5;
        for _ in 0..=l.brake_release_ticks {
            d.update(&Bounded::lever(0.5, 0.0, hold, false));
        }
        let m = d.update(&Bounded::lever(0.5, 0.0, hold, false));
        let Mode::Motor { n0 } = m else { unreachable!("brake open") };
        assert!((n0 - (hold + l.hoist.kappa * d.v_ref())).abs() < 1e-3);
    }
}
