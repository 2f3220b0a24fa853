//! Mean wind plus seeded, deterministic gusts.
//!
//! Gust spectrum: Dryden (MIL-F-8785C / MIL-HDBK-1797), one first-order shaping filter per
//! horizontal component. Its spectrum Φ(ω) = σ² (2L/πV) / (1 + (Lω/V)²) is rational, so the
//! gust is an Ornstein–Uhlenbeck process that we discretise exactly:
//! u ← a·u + σ√(1−a²)·n, a = exp(−V̄ Δt / L). That keeps the variance σ² at any step,
//! costs two multiply-adds per component, and needs no FFT or history buffer on the MCU.
//! The von Kármán or Kaimal spectra fit measured wind a little better above the spectral
//! peak, but they are irrational (need high-order filter fits) and the payload pendulum
//! (0.07–0.2 Hz) responds to the low-frequency part where all of them agree.
//!
//! Intensity is σ_u / V̄ (turbulence intensity; 0.1–0.2 over a quay). The lateral component
//! has σ_v = 0.8 σ_u (IEC 61400-1 ratio). Length scales default to L_u = 200 m, L_v = 100 m
//! (Dryden at ~35 m height over open terrain: L_u ≈ 5.7·z, L_v ≈ L_u/2).

use crate::real::Real;

/// Gust model constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GustParams {
    /// Longitudinal integral length scale L_u \[m\].
    pub length_u: f64,
    /// Lateral integral length scale L_v \[m\].
    pub length_v: f64,
    /// σ_v / σ_u.
    pub lateral_ratio: f64,
}

impl Default for GustParams {
    fn default() -> Self {
        GustParams { length_u: 200.0, length_v: 100.0, lateral_ratio: 0.8 }
    }
}

/// Small, fast, 32-bit-only PRNG (xoshiro128++), so the MCU and the host draw the same numbers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rng {
    s: [u32; 4],
}

impl Rng {
    /// Seeds through SplitMix64; any seed (0 too) gives a valid, distinct stream.
    pub fn new(seed: u64) -> Self {
        let mut z = seed;
        let mut next = || {
            z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut x = z;
            x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            x ^ (x >> 31)
        };
        let a = next();
        let b = next();
        Rng { s: [a as u32, (a >> 32) as u32, b as u32, (b >> 32) as u32] }
    }

    pub fn next_u32(&mut self) -> u32 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(7).wrapping_add(s[0]);
        let t = s[1] << 9;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(11);
        result
    }

    /// Approximately standard normal: Irwin–Hall sum of 12 uniforms minus 6 (exact mean 0,
    /// variance 1, tails cut at ±6σ). Integer sums, one conversion: no transcendentals.
    pub fn normal<T: Real>(&mut self) -> T {
        let mut sum: u32 = 0;
        for _ in 0..12 {
            sum += self.next_u32() >> 8;
        }
        let centred = sum as i32 - 6 * (1 << 24);
        T::from_i32(centred) * T::from_f64(1.0 / (1u32 << 24) as f64)
    }
}

/// Gust velocities along and across the mean wind.
#[derive(Clone, Copy, Debug)]
pub struct Gusts<T: Real> {
    rng: Rng,
    params: GustParams,
    u: T,
    v: T,
    a_u: T,
    a_v: T,
    b_u: T,
    b_v: T,
    /// The next step's two normal draws, drawn ahead (see [`Gusts::draw_ahead`]).
    ahead: Option<(T, T)>,
}

impl<T: Real> Gusts<T> {
    /// The first update's random numbers are drawn here (see [`Gusts::draw_ahead`]).
    pub fn new(seed: u64, params: GustParams) -> Self {
        let mut g = Gusts {
            rng: Rng::new(seed),
            params,
            u: T::ZERO,
            v: T::ZERO,
            a_u: T::ONE,
            a_v: T::ONE,
            b_u: T::ZERO,
            b_v: T::ZERO,
            ahead: None,
        };
        g.draw_ahead();
        g
    }

    /// Draws the next step's random numbers now, if not drawn yet: a caller with a time
    /// budget moves the draws (24 generator steps) off the tick that steps the filter. The
    /// sequence is the same whenever (and whether) it is called.
    pub fn draw_ahead(&mut self) {
        if self.ahead.is_none() {
            let nu: T = self.rng.normal();
            let nv: T = self.rng.normal();
            self.ahead = Some((nu, nv));
        }
    }

    /// Sets the conditions the filter works at: mean speed V̄ [m/s], intensity σ_u/V̄,
    /// update interval dt \[s\]. Non-finite or negative values give no gusts.
    pub fn set(&mut self, mean_speed: T, intensity: T, dt: T) {
        let ok = mean_speed.is_finite() && intensity.is_finite() && dt.is_finite();
        let v = if ok { mean_speed.abs() } else { T::ZERO };
        let i = if ok { intensity.max(T::ZERO) } else { T::ZERO };
        let sigma_u = i * v;
        let sigma_v = sigma_u * T::from_f64(self.params.lateral_ratio);
        let step = if ok { dt.abs() } else { T::ZERO };
        self.a_u = (-(v * step) / T::from_f64(self.params.length_u)).exp();
        self.a_v = (-(v * step) / T::from_f64(self.params.length_v)).exp();
        self.b_u = sigma_u * (T::ONE - self.a_u * self.a_u).max(T::ZERO).sqrt();
        self.b_v = sigma_v * (T::ONE - self.a_v * self.a_v).max(T::ZERO).sqrt();
        if sigma_u == T::ZERO {
            self.u = T::ZERO;
            self.v = T::ZERO;
        }
    }

    /// Advances one interval; returns (along, across) the mean wind [m/s].
    pub fn step(&mut self) -> (T, T) {
        let (nu, nv): (T, T) = match self.ahead.take() {
            Some(drawn) => drawn,
            None => (self.rng.normal(), self.rng.normal()),
        };
        self.u = self.a_u * self.u + self.b_u * nu;
        self.v = self.a_v * self.v + self.b_v * nv;
        (self.u, self.v)
    }

    pub fn current(&self) -> (T, T) {
        (self.u, self.v)
    }
}

/// Mean wind from a speed and the direction it blows towards, plus gusts.
#[derive(Clone, Copy, Debug)]
pub struct Wind<T: Real> {
    speed: T,
    dir: (T, T),
    pub gusts: Gusts<T>,
}

impl<T: Real> Wind<T> {
    pub fn new(seed: u64) -> Self {
        Wind { speed: T::ZERO, dir: (T::ZERO, T::ONE), gusts: Gusts::new(seed, GustParams::default()) }
    }

    /// Mean speed [m/s] and direction it blows towards, from +X towards +Y \[rad\];
    /// gust intensity σ_u/V̄; gust update interval \[s\].
    pub fn set(&mut self, speed: T, direction: T, intensity: T, dt: T) {
        let ok = speed.is_finite() && direction.is_finite();
        self.speed = if ok { speed.max(T::ZERO) } else { T::ZERO };
        let (s, c) = if ok { direction.sin_cos() } else { (T::ZERO, T::ONE) };
        self.dir = (s, c);
        self.gusts.set(self.speed, intensity, dt);
    }

    pub fn mean_speed(&self) -> T {
        self.speed
    }

    /// Draws the next interval's gust random numbers now ([`Gusts::draw_ahead`]).
    pub fn draw_ahead(&mut self) {
        self.gusts.draw_ahead();
    }

    /// Advances the gusts one interval and returns the wind velocity (X, Y) [m/s].
    pub fn step(&mut self) -> [T; 2] {
        self.gusts.step();
        self.velocity()
    }

    /// Current wind velocity (X, Y) [m/s] without advancing.
    pub fn velocity(&self) -> [T; 2] {
        let (u, v) = self.gusts.current();
        let along = self.speed + u;
        let (s, c) = self.dir;
        [along * c - v * s, along * s + v * c]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drawing_ahead_keeps_the_gust_sequence() {
        let mut plain = Wind::<f32>::new(7);
        let mut ahead = Wind::<f32>::new(7);
        plain.set(12.0, 0.5, 0.2, 0.01);
        ahead.set(12.0, 0.5, 0.2, 0.01);
        for k in 0..500 {
            if k % 3 != 0 {
                ahead.draw_ahead();
                ahead.draw_ahead();
            }
            assert_eq!(plain.step(), ahead.step(), "step {k}");
        }
    }
}
