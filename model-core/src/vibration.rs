//! The cab's vertical acceleration: structural mode, rail irregularity and drive jolts.
//!
//! Two damped oscillators, each integrated exactly for an input held over the tick (ZOH):
//!
//! - **Structural mode** of the girder/boom at the trolley, frequency f(x) (see
//!   [`VibrationParams::frequency_at`]), forced by the rope tension over the modal mass and
//!   kicked by gantry-rail joints. Tension steps (lift-off, landing, hoist start/stop,
//!   snatch, e-stop) ring it; a steady tension is a static sag and gives no acceleration.
//! - **Cab mode**: the cab on its mounts over the trolley wheels, kicked by trolley-rail
//!   joints (velocity kick ∝ speed, one per axle per joint), forced by band-limited random
//!   roughness (∝ speed) and by the travel accelerations (pitch coupling: start/stop jolts;
//!   a sustained acceleration is a static offset, so only its changes are felt).
//!
//! The output is the sum of both modes' accelerations. Coefficients depend on x and are
//! recomputed every [`VibrationParams::update_every`] ticks (one exp and one sin/cos), so a
//! tick costs two 2×2 state updates, three joint checks and one PRNG draw. Deterministic: the only randomness is the seeded [`Rng`].

use crate::real::Real;
use crate::wind::Rng;
use crate::DT;

/// Vibration model constants. Every default is assumed (no measurements in the paper).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VibrationParams {
    /// Structural frequency with the trolley between the legs \[Hz\] (assumed 2.5).
    pub f_legs: f64,
    /// Structural frequency with the trolley at the outreach tip \[Hz\] (assumed 1.2).
    pub f_tip: f64,
    /// Structural damping ratio (assumed 0.02).
    pub zeta: f64,
    /// Legs: waterside and landside leg positions \[m\] (0 and the 26 m gauge).
    pub x_legs: [f64; 2],
    /// Outreach tip \[m\] (`structure.x_max`, 62 m); beyond the legs f falls linearly towards
    /// `f_tip` at this slope on both cantilevers (backreach −12 m: ≈ 2.07 Hz).
    pub x_tip: f64,
    /// Modal mass of the structural mode at the trolley \[kg\] (assumed 250 t: a 25 t step
    /// gives ≈ 1 m/s² peak).
    pub modal_mass: f64,
    /// Cab-on-mounts frequency \[Hz\] (assumed 6) and damping ratio (assumed 0.15).
    pub f_cab: f64,
    pub zeta_cab: f64,
    /// Trolley-rail joint spacing \[m\] (12) and the trolley wheelbase \[m\] (assumed 4).
    pub trolley_joint: f64,
    pub trolley_wheelbase: f64,
    /// Gantry-rail joint spacing \[m\] (18).
    pub gantry_joint: f64,
    /// Velocity kick per joint per m/s of travel speed [m/s per m/s] (assumed 0.02 trolley,
    /// 0.02 gantry into the structure).
    pub trolley_kick: f64,
    pub gantry_kick: f64,
    /// Roughness: rms forcing per m/s of travel speed [m/s² per m/s] (assumed 0.1: well-kept rails,
    /// the joints dominate) and the
    /// low-pass corner of its white noise \[Hz\] (assumed 15).
    pub roughness: f64,
    pub roughness_hz: f64,
    /// Travel acceleration to cab forcing (pitch coupling, assumed 0.3).
    pub jolt: f64,
    /// Ticks between coefficient updates (16: the trolley moves ≤ 22 mm in between).
    pub update_every: u32,
    /// Step (mod `update_every`, counted from the first step, which always updates) of the
    /// coefficient updates (0), so a scheduler can keep them off its busy ticks.
    pub update_phase: u32,
}

impl Default for VibrationParams {
    fn default() -> Self {
        VibrationParams {
            f_legs: 2.5,
            f_tip: 1.2,
            zeta: 0.02,
            x_legs: [0.0, 26.0],
            x_tip: 62.0,
            modal_mass: 250_000.0,
            f_cab: 6.0,
            zeta_cab: 0.15,
            trolley_joint: 12.0,
            trolley_wheelbase: 4.0,
            gantry_joint: 18.0,
            trolley_kick: 0.02,
            gantry_kick: 0.02,
            roughness: 0.1,
            roughness_hz: 15.0,
            jolt: 0.3,
            update_every: 16,
            update_phase: 0,
        }
    }
}

impl VibrationParams {
    /// Structural frequency with the trolley at x \[Hz\]: `f_legs` between the legs, falling
    /// linearly with the distance outside them, reaching `f_tip` at `x_tip`, never below it.
    pub fn frequency_at(&self, x: f64) -> f64 {
        let [a, b] = self.x_legs;
        let out = if x > b {
            x - b
        } else if x < a {
            a - x
        } else {
            0.0
        };
        let span = (self.x_tip - b).abs().max(1e-3);
        let f = self.f_legs - (self.f_legs - self.f_tip) * out / span;
        let lo = self.f_tip.min(self.f_legs);
        if f.is_finite() && f > lo {
            f
        } else {
            lo
        }
    }
}

/// What the model is driven by, each tick.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VibrationInput<T: Real> {
    /// Trolley position x \[m\], speed, acceleration.
    pub x: T,
    pub xd: T,
    pub xdd: T,
    /// Gantry position y \[m\], speed, acceleration.
    pub y: T,
    pub yd: T,
    pub ydd: T,
    /// Rope tension \[N\].
    pub tension: T,
}

/// Exact ZOH discretisation of q̈ + 2σq̇ + ω²q = u.
#[derive(Clone, Copy, Debug, Default)]
struct Osc<T: Real> {
    q: T,
    qd: T,
    p11: T,
    p12: T,
    p21: T,
    p22: T,
    g1: T,
    two_sigma: T,
    w2: T,
}

impl<T: Real> Osc<T> {
    fn set(&mut self, f_hz: T, zeta: T) {
        let w = T::from_f64(core::f64::consts::TAU) * f_hz;
        let sigma = zeta * w;
        let wd = w * (T::ONE - zeta * zeta).max(T::from_f64(1e-6)).sqrt();
        let dt = T::from_f64(DT);
        let e = (-sigma * dt).exp();
        let (s, c) = (wd * dt).sin_cos();
        let w2 = w * w;
        // Keep the elastic force ω²q continuous when ω changes with x (a static sag under a
        // moving trolley is not a vibration).
        if self.w2 > T::ZERO {
            self.q = self.q * self.w2 / w2;
        }
        self.p11 = e * (c + sigma / wd * s);
        self.p12 = e * s / wd;
        self.p21 = -w2 * e * s / wd;
        self.p22 = e * (c - sigma / wd * s);
        self.g1 = (T::ONE - self.p11) / w2;
        self.two_sigma = T::TWO * sigma;
        self.w2 = w2;
    }

    /// One tick with input u held; returns q̈ at the tick's end.
    #[inline]
    fn step(&mut self, u: T) -> T {
        let q = self.p11 * self.q + self.p12 * self.qd + self.g1 * u;
        let qd = self.p21 * self.q + self.p22 * self.qd + self.p12 * u;
        self.q = q;
        self.qd = qd;
        u - self.two_sigma * qd - self.w2 * q
    }

    /// Static equilibrium for input u.
    fn settle(&mut self, u: T) {
        self.q = u / self.w2;
        self.qd = T::ZERO;
    }
}

/// The parameters in the model's float type, so the tick does no f64 arithmetic.
#[derive(Clone, Copy, Debug, Default)]
struct Consts<T: Real> {
    x_legs: [T; 2],
    f_legs: T,
    f_tip: T,
    slope: T,
    zeta: T,
    wheelbase: T,
    spacing: [T; 3],
    kick: [T; 2],
    roughness: T,
    jolt: T,
    inv_mass: T,
    rough_a: T,
    rough_b: T,
}

/// A wheel's rail segment: index and bounds, so the tick compares instead of dividing.
#[derive(Clone, Copy, Debug, Default)]
struct Segment<T: Real> {
    lo: T,
    hi: T,
}

impl<T: Real> Segment<T> {
    /// Moves to the segment holding `pos`; true if it changed.
    #[inline]
    fn update(&mut self, pos: T, spacing: T) -> bool {
        if pos >= self.lo && pos < self.hi {
            return false;
        }
        // Rare (once per joint): the f64 floor is off the per-tick path.
        let s = (pos / spacing).to_f64();
        let n = if s.is_finite() { libm::floor(s.clamp(-1e9, 1e9)) } else { 0.0 };
        self.lo = T::from_f64(n) * spacing;
        self.hi = self.lo + spacing;
        true
    }
}

/// The cab vibration model (see the module docs).
#[derive(Clone, Copy, Debug)]
pub struct Vibration<T: Real> {
    p: VibrationParams,
    c: Consts<T>,
    rng: Rng,
    seed: u64,
    structure: Osc<T>,
    cab: Osc<T>,
    rough: T,
    segments: [Segment<T>; 3],
    ticks: u32,
    started: bool,
    acc: T,
}

impl<T: Real> Vibration<T> {
    /// A model at rest; the first step settles it at the static sag of the tension it sees.
    pub fn new(p: VibrationParams, seed: u64) -> Self {
        let a = libm::exp(-core::f64::consts::TAU * p.roughness_hz.max(0.0) * DT);
        let span = (p.x_tip - p.x_legs[1]).abs().max(1e-3);
        let c = Consts {
            x_legs: p.x_legs.map(T::from_f64),
            f_legs: T::from_f64(p.f_legs),
            f_tip: T::from_f64(p.f_tip.min(p.f_legs)),
            slope: T::from_f64((p.f_legs - p.f_tip) / span),
            zeta: T::from_f64(p.zeta),
            wheelbase: T::from_f64(p.trolley_wheelbase),
            spacing: [p.trolley_joint, p.trolley_joint, p.gantry_joint]
                .map(|s| T::from_f64(s.abs().max(0.1))),
            kick: [T::from_f64(p.trolley_kick), T::from_f64(p.gantry_kick)],
            roughness: T::from_f64(p.roughness),
            jolt: T::from_f64(p.jolt),
            inv_mass: T::from_f64(1.0 / p.modal_mass.max(1.0)),
            // First-order low-pass of unit-variance noise, scaled back to unit variance.
            rough_a: T::from_f64(a),
            rough_b: T::from_f64(libm::sqrt((1.0 - a * a).max(0.0))),
        };
        let mut v = Vibration {
            p,
            c,
            rng: Rng::new(seed),
            seed,
            structure: Osc::default(),
            cab: Osc::default(),
            rough: T::ZERO,
            segments: [Segment::default(); 3],
            // The step count offset by the phase: 0 at the steps ≡ `update_phase`.
            ticks: {
                let n = p.update_every.max(1);
                (n - p.update_phase % n) % n
            },
            started: false,
            acc: T::ZERO,
        };
        v.structure.set(v.frequency(T::ZERO), c.zeta);
        v.cab.set(T::from_f64(p.f_cab), T::from_f64(p.zeta_cab));
        v
    }

    /// Back to the state `new` gives (same seed, same stream).
    pub fn reset(&mut self) {
        *self = Self::new(self.p, self.seed);
    }

    /// The parameters.
    pub fn params(&self) -> &VibrationParams {
        &self.p
    }

    /// The last output [m/s²].
    pub fn acc(&self) -> T {
        self.acc
    }

    /// Structural frequency at x \[Hz\], as [`VibrationParams::frequency_at`].
    pub fn frequency(&self, x: T) -> T {
        let c = &self.c;
        let out = (x - c.x_legs[1]).max(c.x_legs[0] - x).max(T::ZERO);
        (c.f_legs - c.slope * out).max(c.f_tip)
    }

    /// One 1 ms tick; returns the cab's vertical acceleration [m/s², + up]. Non-finite
    /// inputs count as zero, so the output is always finite.
    pub fn step(&mut self, i: &VibrationInput<T>) -> T {
        let f = |v: T| if v.is_finite() { v } else { T::ZERO };
        let (x, xd, xdd, y, yd, ydd) = (f(i.x), f(i.xd), f(i.xdd), f(i.y), f(i.yd), f(i.ydd));
        let c = self.c;
        // Tension pulls the girder down.
        let u_s = -f(i.tension) * c.inv_mass;

        if self.ticks == 0 || !self.started {
            self.structure.set(self.frequency(x.clamp_to(T::from_i32(-1000), T::from_i32(1000))), c.zeta);
        }
        self.ticks = if self.ticks + 1 >= self.p.update_every.max(1) { 0 } else { self.ticks + 1 };

        // Front and rear trolley axles, one gantry wheel set.
        let pos = [x, x - c.wheelbase, y];
        let mut hit = [false; 3];
        for ((s, h), (p, sp)) in self.segments.iter_mut().zip(hit.iter_mut()).zip(pos.iter().zip(c.spacing)) {
            *h = s.update(*p, sp) && self.started;
        }
        let n_t = T::from_i32(i32::from(hit[0]) + i32::from(hit[1]));
        let n_g = T::from_i32(i32::from(hit[2]));

        // Uniform in [-√3, √3): unit variance from one draw.
        let r = T::from_i32((self.rng.next_u32() >> 8) as i32)
            * T::from_f64(2.0 * 1.732_050_8 / 16_777_216.0)
            - T::from_f64(1.732_050_8);
        self.rough = c.rough_a * self.rough + c.rough_b * r;
        let jolt = c.jolt * (xdd + ydd);
        let u_c = c.roughness * (xd.abs() + yd.abs()) * self.rough + jolt;

        if !self.started {
            self.structure.settle(u_s);
            self.cab.settle(jolt);
            self.started = true;
        }
        // Wheels rise over a joint: upward velocity kick ∝ speed.
        self.cab.qd += n_t * c.kick[0] * xd.abs();
        self.structure.qd += n_g * c.kick[1] * yd.abs();
        let a = self.structure.step(u_s) + self.cab.step(u_c);
        self.acc = if a.is_finite() {
            a
        } else {
            self.reset();
            T::ZERO
        };
        self.acc
    }
}
