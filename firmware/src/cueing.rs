//! Classical washout for the seat's single vertical axis.
//!
//! cab acceleration a → scale → soft limit → 3rd-order Butterworth high-pass → double
//! integration → soft position limit → target for the cylinder command stage (which still
//! enforces stroke, velocity and acceleration on whatever comes out of here).
//!
//! High-pass and double integration are one filter, x/a = s / (s³ + 2ωs² + 2ω²s + ω³):
//! its rendered acceleration ẍ/a is the high-pass s³/(…), and a constant a gives
//! x(∞) = 0 (third order: a 2nd-order high-pass would leave a position offset a/ω²). State
//! (w = ∫x, x, ẋ), integrated semi-implicitly at the 1 ms tick: ω·dt ≤ 0.005, so the
//! discretisation changes the gain by < 0.2 % up to 20 Hz.

use crate::cylinder::{Cue, CueInput};
use crate::limits::CylinderLimits;
use crate::TICK_S;

/// Washout parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WashoutParams {
    /// Gain from cab to seat acceleration (1: the seat renders the cab's vibration 1:1).
    pub scale: f32,
    /// High-pass corner \[Hz\]. 0.7 Hz: gain ≥ 0.94 from 1 Hz up, a sustained offset gone
    /// within 3 s.
    pub f_hp: f32,
    /// Acceleration soft limit: linear up to this knee [m/s²] …
    pub acc_knee: f32,
    /// … asymptotic to this limit [m/s²].
    pub acc_limit: f32,
    /// Position soft limit: linear up to this knee \[m\] …
    pub pos_knee: f32,
    /// … asymptotic to this limit \[m\].
    pub pos_limit: f32,
}

impl WashoutParams {
    /// Defaults for a cylinder: the position limit is the usable stroke (never reached, so
    /// the command stage's clamp never bites), the knee at 60 % of it; the acceleration
    /// knee at 60 % of the cylinder's acceleration limit, asymptote at it.
    pub fn for_cylinder(l: &CylinderLimits) -> Self {
        WashoutParams {
            scale: 1.0,
            f_hp: 0.7,
            acc_knee: 0.6 * l.a_max,
            acc_limit: l.a_max,
            pos_knee: 0.6 * l.stroke,
            pos_limit: l.stroke,
        }
    }

    /// Gain of the high-pass at f \[Hz\] (analytic: what the sinusoid tests measure).
    pub fn gain_at(&self, f: f32) -> f32 {
        let r = f / self.f_hp;
        let r3 = r * r * r;
        self.scale * r3 / model_core::Real::sqrt(1.0 + r3 * r3)
    }
}

impl Default for WashoutParams {
    fn default() -> Self {
        Self::for_cylinder(&crate::Limits::default().cylinder)
    }
}

/// Linear below `knee`, then k + r·e/(r + e) (slope 1 at the knee, asymptote `limit`).
#[inline]
fn soft(u: f32, knee: f32, limit: f32) -> f32 {
    let m = u.abs();
    if m <= knee {
        return u;
    }
    let r = (limit - knee).max(0.0);
    let e = m - knee;
    let y = knee + if r > 0.0 { r * (e / (r + e)) } else { 0.0 };
    y.copysign(u)
}

/// The washout cue (see the module docs).
#[derive(Clone, Copy, Debug)]
pub struct Washout {
    p: WashoutParams,
    a2: f32,
    a1: f32,
    a0: f32,
    w: f32,
    x: f32,
    v: f32,
    input: f32,
    acc: f32,
}

impl Washout {
    /// A washout at rest.
    pub fn new(p: WashoutParams) -> Self {
        let w = core::f32::consts::TAU * if p.f_hp.is_finite() { p.f_hp.max(0.01) } else { 0.7 };
        Washout {
            p,
            a2: 2.0 * w,
            a1: 2.0 * w * w,
            a0: w * w * w,
            w: 0.0,
            x: 0.0,
            v: 0.0,
            input: 0.0,
            acc: 0.0,
        }
    }

    /// The parameters.
    pub fn params(&self) -> &WashoutParams {
        &self.p
    }

    /// The acceleration the washout itself commands (before the command stage) [m/s²].
    pub fn washout_acc(&self) -> f32 {
        self.acc
    }

    /// One tick from a cab acceleration [m/s²]; returns the position target \[m\].
    pub fn step(&mut self, a: f32) -> f32 {
        let p = self.p;
        self.input = if a.is_finite() { a } else { 0.0 };
        let s = p.scale * self.input;
        let a_l = soft(if s.is_finite() { s } else { 0.0 }, p.acc_knee, p.acc_limit);
        let acc = a_l - self.a2 * self.v - self.a1 * self.x - self.a0 * self.w;
        self.v += acc * TICK_S;
        self.x += self.v * TICK_S;
        self.w += self.x * TICK_S;
        if !(self.w.is_finite() && self.x.is_finite() && self.v.is_finite()) {
            self.reset();
        }
        self.acc = acc;
        soft(self.x, p.pos_knee, p.pos_limit)
    }
}

impl Default for Washout {
    fn default() -> Self {
        Washout::new(WashoutParams::default())
    }
}

impl Cue for Washout {
    fn target(&mut self, input: &CueInput) -> f32 {
        self.step(input.cab_acc)
    }
    /// The cab acceleration being rendered (the washout's input, as the DBC defines it).
    fn cue_acc(&self) -> f32 {
        self.input
    }
    fn reset(&mut self) {
        self.w = 0.0;
        self.x = 0.0;
        self.v = 0.0;
        self.acc = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn soft_limit_is_linear_below_the_knee_monotone_and_bounded() {
        assert_eq!(soft(0.02, 0.03, 0.05), 0.02);
        assert_eq!(soft(-0.03, 0.03, 0.05), -0.03);
        let mut prev = 0.0;
        for k in 0..1000 {
            let u = k as f32 * 1e-3;
            let y = soft(u, 0.03, 0.05);
            assert!(y >= prev && y < 0.05);
            prev = y;
        }
        assert!(soft(f32::MAX, 0.03, 0.05) <= 0.05);
    }

    #[test]
    fn garbage_input_gives_a_finite_target_within_the_stroke() {
        let mut w = Washout::default();
        for a in [f32::NAN, f32::INFINITY, f32::MAX, -f32::MAX, 1e30, -3.0] {
            let t = w.step(a);
            assert!(t.is_finite() && t.abs() < 0.05);
        }
    }
}
