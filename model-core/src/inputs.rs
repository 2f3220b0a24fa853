//! What drives the model each step: one mode per mechanism, and the wind.

use crate::axes::{Axes, Mechanism};
use crate::real::Real;

/// A prescribed trajectory over one step, in the mechanism's own coordinate
/// (x for the trolley, y for the gantry, rope length l for the hoist).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prescribed<T> {
    /// Acceleration at the start and at the end of the step (linear in between).
    pub acc_start: T,
    pub acc_end: T,
    /// Position and velocity at the end of the step: the state is set to them after the
    /// step, so a replayed log never drifts from the recording.
    pub pos_end: T,
    pub vel_end: T,
}

/// How a mechanism's row of the system is formed (MODEL.md §5).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Mode<T> {
    /// Motor torque from the characteristic T = k (n0 − n), clamped to ±T_max; `n0` in rpm,
    /// positive for hoisting up, trolley towards +X, gantry towards +Y.
    Motor { n0: T },
    /// Brake torque −T_brake·sg(v) until |v| < the lock speed, then locked.
    Braking,
    /// a = 0, velocity held at 0.
    Locked,
    /// a and the trajectory given.
    Prescribed(Prescribed<T>),
}

impl<T: Real> Mode<T> {
    pub(crate) fn is_finite(&self) -> bool {
        match self {
            Mode::Motor { n0 } => n0.is_finite(),
            Mode::Braking | Mode::Locked => true,
            Mode::Prescribed(p) => {
                p.acc_start.is_finite()
                    && p.acc_end.is_finite()
                    && p.pos_end.is_finite()
                    && p.vel_end.is_finite()
            }
        }
    }
}

/// Inputs held for one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inputs<T> {
    pub hoist: Mode<T>,
    pub trolley: Mode<T>,
    pub gantry: Mode<T>,
    /// Horizontal wind velocity (mean plus gust) along X and Y [m/s].
    pub wind: [T; 2],
}

impl<T: Real> Inputs<T> {
    /// Every mechanism locked, no wind.
    pub fn locked() -> Self {
        Inputs { hoist: Mode::Locked, trolley: Mode::Locked, gantry: Mode::Locked, wind: [T::ZERO; 2] }
    }
    /// One mode per mechanism, and the wind.
    pub fn new(modes: Axes<Mode<T>>, wind: [T; 2]) -> Self {
        Inputs { hoist: modes.hoist, trolley: modes.trolley, gantry: modes.gantry, wind }
    }
    /// The modes as [`Axes`].
    pub fn modes(&self) -> Axes<Mode<T>> {
        Axes { hoist: self.hoist, trolley: self.trolley, gantry: self.gantry }
    }
    pub fn mode(&self, m: Mechanism) -> &Mode<T> {
        match m {
            Mechanism::Hoist => &self.hoist,
            Mechanism::Trolley => &self.trolley,
            Mechanism::Gantry => &self.gantry,
        }
    }
    pub(crate) fn is_finite(&self) -> bool {
        self.hoist.is_finite()
            && self.trolley.is_finite()
            && self.gantry.is_finite()
            && self.wind[0].is_finite()
            && self.wind[1].is_finite()
    }
}
