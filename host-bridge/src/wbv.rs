//! Whole-body vibration of the seated trainee (ISO 2631-1): the Wk frequency weighting
//! (vertical), frequency-weighted r.m.s., the vibration dose value (VDV) and the daily
//! exposure A(8), compared with the EU action value (Directive 2002/44/EC).
//!
//! The weighting is the standard's analytic filter (Annex A): band limiting (2nd-order
//! Butterworth high-pass at f1 and low-pass at f2), the acceleration–velocity transition
//! (f3, f4, Q4) and the upward step (f5, Q5, f6, Q6). Each section is discretised by the
//! bilinear transform with every corner frequency pre-warped, so the corners land where the
//! standard puts them; the tests bound the remaining error at the one-third-octave centres.

/// EU daily exposure action value, A(8) [m/s²].
pub const ACTION_VALUE: f64 = 0.5;
/// EU daily exposure limit value, A(8) [m/s²].
pub const LIMIT_VALUE: f64 = 1.15;
/// The reference day of A(8) \[s\].
pub const EIGHT_HOURS_S: f64 = 8.0 * 3600.0;

/// Wk's parameters (ISO 2631-1 Table A.2): frequencies \[Hz\] and quality factors.
pub mod wk {
    /// High-pass corner (band limit).
    pub const F1: f64 = 0.4;
    /// Low-pass corner (band limit).
    pub const F2: f64 = 100.0;
    /// Acceleration–velocity transition, numerator.
    pub const F3: f64 = 12.5;
    /// Acceleration–velocity transition, denominator.
    pub const F4: f64 = 12.5;
    #[allow(missing_docs)]
    pub const Q4: f64 = 0.63;
    /// Upward step, numerator.
    pub const F5: f64 = 2.37;
    #[allow(missing_docs)]
    pub const Q5: f64 = 0.91;
    /// Upward step, denominator.
    pub const F6: f64 = 3.35;
    #[allow(missing_docs)]
    pub const Q6: f64 = 0.91;
    /// Band-limiting quality factor (Butterworth).
    pub const Q1: f64 = std::f64::consts::FRAC_1_SQRT_2;
}

use std::f64::consts::PI;

fn c_mul(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0)
}
fn c_div(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    let d = b.0 * b.0 + b.1 * b.1;
    ((a.0 * b.0 + a.1 * b.1) / d, (a.1 * b.0 - a.0 * b.1) / d)
}
fn c_abs(a: (f64, f64)) -> f64 {
    a.0.hypot(a.1)
}

/// A rational section in s, b(s)/a(s), coefficients of s⁰, s¹, s² (angular frequency).
#[derive(Clone, Copy, Debug)]
struct SSection {
    b: [f64; 3],
    a: [f64; 3],
}

impl SSection {
    fn eval(&self, s: (f64, f64)) -> (f64, f64) {
        let poly = |c: &[f64; 3]| {
            let s2 = c_mul(s, s);
            (c[0] + c[1] * s.0 + c[2] * s2.0, c[1] * s.1 + c[2] * s2.1)
        };
        c_div(poly(&self.b), poly(&self.a))
    }
}

/// Wk's sections with the corner angular frequencies `w` = [ω1, ω2, ω3, ω4, ω5, ω6].
fn sections(w: [f64; 6]) -> [SSection; 4] {
    use wk::*;
    let [w1, w2, w3, w4, w5, w6] = w;
    let k = (w5 / w6) * (w5 / w6);
    [
        // High-pass s² / (s² + ω1 s / Q1 + ω1²).
        SSection { b: [0.0, 0.0, 1.0], a: [w1 * w1, w1 / Q1, 1.0] },
        // Low-pass ω2² / (s² + ω2 s / Q1 + ω2²).
        SSection { b: [w2 * w2, 0.0, 0.0], a: [w2 * w2, w2 / Q1, 1.0] },
        // Transition (1 + s/ω3) / (1 + s/(Q4 ω4) + s²/ω4²).
        SSection { b: [1.0, 1.0 / w3, 0.0], a: [1.0, 1.0 / (Q4 * w4), 1.0 / (w4 * w4)] },
        // Upward step (s² + ω5 s/Q5 + ω5²) / (s² + ω6 s/Q6 + ω6²): unity at high frequency,
        // (ω5/ω6)² at low.
        SSection { b: [k, k / (Q5 * w5), k / (w5 * w5)], a: [1.0, 1.0 / (Q6 * w6), 1.0 / (w6 * w6)] },
    ]
}

fn corners() -> [f64; 6] {
    use wk::*;
    [F1, F2, F3, F4, F5, F6].map(|f| 2.0 * PI * f)
}

/// |Wk(j2πf)| of the analytic filter.
pub fn analytic_gain(f: f64) -> f64 {
    let s = (0.0, 2.0 * PI * f);
    let h = sections(corners()).iter().fold((1.0, 0.0), |h, sec| c_mul(h, sec.eval(s)));
    c_abs(h)
}

/// One digital biquad, direct form II transposed.
#[derive(Clone, Copy, Debug, Default)]
struct Biquad {
    b: [f64; 3],
    a: [f64; 2],
    z: [f64; 2],
}

impl Biquad {
    /// Bilinear transform s = k (1 − z⁻¹)/(1 + z⁻¹) of an s-section.
    fn bilinear(sec: &SSection, k: f64) -> Biquad {
        let (b, a) = (sec.b, sec.a);
        let k2 = k * k;
        let nb = [b[0] + b[1] * k + b[2] * k2, 2.0 * (b[0] - b[2] * k2), b[0] - b[1] * k + b[2] * k2];
        let na = [a[0] + a[1] * k + a[2] * k2, 2.0 * (a[0] - a[2] * k2), a[0] - a[1] * k + a[2] * k2];
        Biquad { b: nb.map(|v| v / na[0]), a: [na[1] / na[0], na[2] / na[0]], z: [0.0; 2] }
    }

    fn step(&mut self, x: f64) -> f64 {
        let y = self.b[0] * x + self.z[0];
        self.z[0] = self.b[1] * x - self.a[0] * y + self.z[1];
        self.z[1] = self.b[2] * x - self.a[1] * y;
        y
    }

    fn response(&self, wt: f64) -> (f64, f64) {
        // z⁻¹ = e^(−jωT)
        let z1 = (wt.cos(), -wt.sin());
        let z2 = c_mul(z1, z1);
        let num = (self.b[0] + self.b[1] * z1.0 + self.b[2] * z2.0, self.b[1] * z1.1 + self.b[2] * z2.1);
        let den = (1.0 + self.a[0] * z1.0 + self.a[1] * z2.0, self.a[0] * z1.1 + self.a[1] * z2.1);
        c_div(num, den)
    }
}

/// The Wk weighting as a streaming digital filter.
#[derive(Clone, Debug)]
pub struct WkFilter {
    fs: f64,
    stages: [Biquad; 4],
}

impl WkFilter {
    /// The filter at sample rate `fs` \[Hz\]. Below 250 Hz the band limit f2 = 100 Hz would
    /// sit near or beyond Nyquist, so it is moved to 0.4 fs (the signal has nothing above
    /// Nyquist anyway).
    pub fn new(fs: f64) -> WkFilter {
        let fs = if fs.is_finite() && fs > 1.0 { fs } else { 1000.0 };
        let mut w = corners();
        w[1] = w[1].min(2.0 * PI * 0.4 * fs);
        // Pre-warp each corner so the digital corner is where the analytic one is.
        let k = 2.0 * fs;
        let warped = w.map(|wc| k * (wc / k).tan());
        let st = sections(warped).map(|s| Biquad::bilinear(&s, k));
        WkFilter { fs, stages: st }
    }

    /// Sample rate \[Hz\].
    pub fn fs(&self) -> f64 {
        self.fs
    }

    /// Filters one sample.
    pub fn step(&mut self, x: f64) -> f64 {
        self.stages.iter_mut().fold(x, |v, s| s.step(v))
    }

    /// |H(e^(j2πf/fs))| of the digital filter.
    pub fn gain(&self, f: f64) -> f64 {
        let wt = 2.0 * PI * f / self.fs;
        c_abs(self.stages.iter().fold((1.0, 0.0), |h, s| c_mul(h, s.response(wt))))
    }
}

/// Running r.m.s. and VDV of an (already weighted) acceleration.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Dose {
    /// Σ a² dt [m²/s³].
    pub sum2: f64,
    /// Σ a⁴ dt [m⁴/s⁷].
    pub sum4: f64,
    /// Duration \[s\].
    pub t: f64,
    /// Largest |a| [m/s²].
    pub peak: f64,
}

impl Dose {
    /// Adds a sample `a` [m/s²] held for `dt` \[s\].
    pub fn push(&mut self, a: f64, dt: f64) {
        if !a.is_finite() || !dt.is_finite() || dt <= 0.0 {
            return;
        }
        let a2 = a * a;
        self.sum2 += a2 * dt;
        self.sum4 += a2 * a2 * dt;
        self.t += dt;
        self.peak = self.peak.max(a.abs());
    }
    /// r.m.s. [m/s²] (0 before any sample).
    pub fn rms(&self) -> f64 {
        if self.t > 0.0 {
            (self.sum2 / self.t).sqrt()
        } else {
            0.0
        }
    }
    /// Vibration dose value (∫a⁴ dt)^¼ [m/s^1.75].
    pub fn vdv(&self) -> f64 {
        self.sum4.sqrt().sqrt()
    }
    /// Daily exposure A(8) = a_rms √(T / 8 h) [m/s²], taking this run as the day's exposure.
    pub fn a8(&self) -> f64 {
        self.rms() * (self.t / EIGHT_HOURS_S).sqrt()
    }
    /// Crest factor peak / r.m.s. (ISO 2631-1 asks for VDV above 9).
    pub fn crest(&self) -> f64 {
        let r = self.rms();
        if r > 0.0 {
            self.peak / r
        } else {
            0.0
        }
    }
}

/// The seat's exposure: Wk-weighted samples into a [`Dose`].
#[derive(Clone, Debug)]
pub struct Exposure {
    filter: WkFilter,
    /// The weighted dose so far.
    pub dose: Dose,
}

/// One exposure summary, serialisable for the API and the report.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct ExposureSummary {
    /// Wk-weighted r.m.s. [m/s²].
    pub rms: f64,
    /// VDV [m/s^1.75].
    pub vdv: f64,
    /// A(8) [m/s²].
    pub a8: f64,
    /// Exposure time \[s\].
    pub t: f64,
    /// Crest factor.
    pub crest: f64,
    /// A(8) / the EU action value.
    pub of_action_value: f64,
}

impl Exposure {
    /// Samples at `fs` \[Hz\].
    pub fn new(fs: f64) -> Exposure {
        Exposure { filter: WkFilter::new(fs), dose: Dose::default() }
    }
    /// Takes one unweighted vertical seat acceleration [m/s²].
    pub fn push(&mut self, a: f64) {
        if !a.is_finite() {
            return;
        }
        let w = self.filter.step(a);
        self.dose.push(w, 1.0 / self.filter.fs());
    }
    /// The figures so far.
    pub fn summary(&self) -> ExposureSummary {
        let d = &self.dose;
        ExposureSummary {
            rms: d.rms(),
            vdv: d.vdv(),
            a8: d.a8(),
            t: d.t,
            crest: d.crest(),
            of_action_value: d.a8() / ACTION_VALUE,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One-third-octave centres 0.5 … 80 Hz (ISO 2631-1 Table 3, nominal).
    const CENTRES: [f64; 23] = [
        0.5, 0.63, 0.8, 1.0, 1.25, 1.6, 2.0, 2.5, 3.15, 4.0, 5.0, 6.3, 8.0, 10.0, 12.5, 16.0, 20.0, 25.0,
        31.5, 40.0, 50.0, 63.0, 80.0,
    ];

    #[test]
    fn analytic_gain_matches_the_standards_values() {
        for (f, g) in [(0.5, 0.418), (1.0, 0.482), (2.0, 0.531), (5.0, 1.039), (16.0, 0.769), (63.0, 0.186)] {
            let a = analytic_gain(f);
            assert!((a - g).abs() < 0.0005, "{f} Hz: {a:.4} vs {g}");
        }
    }

    /// The bilinear map compresses frequency away from the pre-warped corners: near f the
    /// digital filter behaves as the analytic one at (fs/π) tan(πf/fs), 0.5 % high at
    /// 12.5 Hz, 2.1 % at 80 Hz (1 kHz). Up to 20 Hz, where Wk is flat or the corners are
    /// close, the gain error is at most 0.07 %; above, where Wk falls at up to 12 dB per
    /// octave, it grows to 1.4 % at 80 Hz. Bounds: 0.1 % and 2 %.
    #[test]
    fn discrete_gain_follows_the_analytic_at_the_third_octave_centres() {
        let wk = WkFilter::new(1000.0);
        let mut worst_low: f64 = 0.0;
        let mut worst_high: f64 = 0.0;
        for f in CENTRES {
            let (d, a) = (wk.gain(f), analytic_gain(f));
            let rel = (d / a - 1.0).abs();
            if f <= 20.0 {
                worst_low = worst_low.max(rel);
                assert!(rel < 0.001, "{f} Hz: digital {d:.5} analytic {a:.5}");
            } else {
                worst_high = worst_high.max(rel);
                assert!(rel < 0.02, "{f} Hz: digital {d:.5} analytic {a:.5}");
            }
        }
        // The bounds are not vacuous: some error exists and it grows with frequency.
        assert!(worst_high > worst_low, "{worst_low} {worst_high}");
    }

    #[test]
    fn filtering_a_sine_scales_its_rms_by_the_gain() {
        for f in [1.0, 5.0, 16.0] {
            let mut wk = WkFilter::new(1000.0);
            let mut d = Dose::default();
            let n_settle = 20_000;
            let n = (1000.0 / f) as usize * (20.0 * f) as usize;
            for k in 0..n_settle + n {
                let y = wk.step((2.0 * PI * f * k as f64 / 1000.0).sin());
                if k >= n_settle {
                    d.push(y, 1e-3);
                }
            }
            let g = d.rms() * 2f64.sqrt();
            assert!((g / analytic_gain(f) - 1.0).abs() < 0.005, "{f} Hz: {g}");
        }
    }

    #[test]
    fn rms_vdv_and_a8_of_known_signals() {
        // A sine of amplitude 2 over 10 whole periods of 1 s: rms A/√2, VDV (3T/8)^¼ A.
        let (amp, fs, t) = (2.0, 1000.0, 10.0);
        let mut d = Dose::default();
        for k in 0..(fs * t) as usize {
            d.push(amp * (2.0 * PI * k as f64 / fs).sin(), 1.0 / fs);
        }
        assert!((d.rms() - amp / 2f64.sqrt()).abs() < 1e-9);
        assert!((d.vdv() - (3.0 * t / 8.0).powf(0.25) * amp).abs() < 1e-9);
        assert!((d.crest() - 2f64.sqrt()).abs() < 1e-6);
        // A constant 0.5 m/s² for 2 h: rms 0.5, VDV 0.5·7200^¼, A(8) = 0.5·√(2/8) = 0.25.
        let mut c = Dose::default();
        for _ in 0..7200 {
            c.push(0.5, 1.0);
        }
        assert!((c.rms() - 0.5).abs() < 1e-12);
        assert!((c.vdv() - 0.5 * 7200f64.powf(0.25)).abs() < 1e-9);
        assert!((c.a8() - 0.25).abs() < 1e-12);
        // Nothing measured yet, and bad samples are not counted.
        let mut z = Dose::default();
        z.push(f64::NAN, 1e-3);
        assert_eq!((z.rms(), z.vdv(), z.a8(), z.t), (0.0, 0.0, 0.0, 0.0));
    }

    #[test]
    fn exposure_weights_before_accumulating() {
        // 5 Hz passes Wk at about 1.04, 0.1 Hz (a slow sway) hardly at all.
        let run = |f: f64| {
            let mut e = Exposure::new(1000.0);
            for k in 0..60_000 {
                e.push((2.0 * PI * f * k as f64 / 1000.0).sin());
            }
            e.summary()
        };
        let (fast, slow) = (run(5.0), run(0.1));
        assert!((fast.rms - 1.039 / 2f64.sqrt()).abs() < 0.01, "{fast:?}");
        assert!(slow.rms < 0.1 * fast.rms, "{slow:?}");
        assert!((fast.a8 - fast.rms * (60.0 / EIGHT_HOURS_S).sqrt()).abs() < 1e-12);
        assert!((fast.of_action_value - fast.a8 / 0.5).abs() < 1e-12);
    }
}
