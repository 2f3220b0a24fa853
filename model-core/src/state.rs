//! The ten first-order states and the payload's world position.

use crate::real::Real;
use nalgebra::SVector;

/// Indices into the state vector, in the order of the CSV columns.
pub mod idx {
    pub const X: usize = 0;
    pub const XD: usize = 1;
    pub const Y: usize = 2;
    pub const YD: usize = 3;
    pub const L: usize = 4;
    pub const LD: usize = 5;
    pub const PHI: usize = 6;
    pub const PHID: usize = 7;
    pub const THETA: usize = 8;
    pub const THETAD: usize = 9;
}

/// `(x, ẋ, y, ẏ, l, l̇, φ, φ̇, θ, θ̇)` in m, m/s, rad, rad/s (MODEL.md §1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State<T: Real>(pub SVector<T, 10>);

impl<T: Real> Default for State<T> {
    /// Every state zero.
    fn default() -> Self {
        State(SVector::<T, 10>::from_element(T::ZERO))
    }
}

impl<T: Real> State<T> {
    /// Everything still: trolley at `x`, gantry at `y`, rope length `l`, payload hanging.
    pub fn at_rest(x: T, y: T, l: T) -> Self {
        let mut v = SVector::<T, 10>::from_element(T::ZERO);
        v[idx::X] = x;
        v[idx::Y] = y;
        v[idx::L] = l;
        State(v)
    }
    pub fn from_array(a: [T; 10]) -> Self {
        State(SVector::from(a))
    }
    pub fn to_array(&self) -> [T; 10] {
        self.0.into()
    }
    pub fn x(&self) -> T {
        self.0[idx::X]
    }
    pub fn xd(&self) -> T {
        self.0[idx::XD]
    }
    pub fn y(&self) -> T {
        self.0[idx::Y]
    }
    pub fn yd(&self) -> T {
        self.0[idx::YD]
    }
    pub fn l(&self) -> T {
        self.0[idx::L]
    }
    pub fn ld(&self) -> T {
        self.0[idx::LD]
    }
    pub fn phi(&self) -> T {
        self.0[idx::PHI]
    }
    pub fn phid(&self) -> T {
        self.0[idx::PHID]
    }
    pub fn theta(&self) -> T {
        self.0[idx::THETA]
    }
    pub fn thetad(&self) -> T {
        self.0[idx::THETAD]
    }
    pub fn is_finite(&self) -> bool {
        self.0.iter().all(|v| v.is_finite())
    }

    /// (sinφ, cosφ, sinθ, cosθ), for angles within the model's guard.
    pub fn trig(&self) -> [T; 4] {
        trig_of(self.phi(), self.theta())
    }

    /// Payload centre in the ground frame, suspension point at height `h`:
    /// P = (x + l sinφ, y + l cosφ sinθ, H − l cosφ cosθ).
    pub fn payload_position(&self, h: T) -> [T; 3] {
        self.payload_kinematics(h, self.trig()).0
    }

    /// Payload velocity Ṗ in the ground frame.
    pub fn payload_velocity(&self) -> [T; 3] {
        self.payload_kinematics(T::ZERO, self.trig()).1
    }

    /// Payload position and velocity together, `trig` = [`State::trig`] (one sin/cos pair
    /// for both, and the model reuses it).
    pub fn payload_kinematics(&self, h: T, trig: [T; 4]) -> ([T; 3], [T; 3]) {
        let [sp, cp, st, ct] = trig;
        let (l, ld, pd, td) = (self.l(), self.ld(), self.phid(), self.thetad());
        let pos = [self.x() + l * sp, self.y() + l * cp * st, h - l * cp * ct];
        let vel = [
            self.xd() + ld * sp + l * cp * pd,
            self.yd() + ld * cp * st - l * sp * st * pd + l * cp * ct * td,
            -(ld * cp * ct) + l * sp * ct * pd + l * cp * st * td,
        ];
        (pos, vel)
    }
}

/// (sinφ, cosφ, sinθ, cosθ) for angles within the guard.
#[inline(always)]
pub(crate) fn trig_of<T: Real>(phi: T, theta: T) -> [T; 4] {
    let (sp, cp) = phi.sin_cos_small();
    let (st, ct) = theta.sin_cos_small();
    [sp, cp, st, ct]
}
