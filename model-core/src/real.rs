//! The float type the model is generic over, with platform-independent transcendentals.
//!
//! `f64` uses libm (the reference). `f32` uses the kernels below: plain IEEE multiply/add
//! only (no fused ops, no f64 intermediates), so a Cortex-M4F with its single-precision FPU
//! computes the same bits as x86_64, and no call falls into software double precision.
//! Error bounds are tested against libm's f64 results in `tests/kernels.rs`.

use core::fmt::Debug;
use core::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// A float the dynamics can be computed in.
pub trait Real:
    nalgebra::Scalar
    + Copy
    + Debug
    + Default
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
{
    const ZERO: Self;
    const ONE: Self;
    const TWO: Self;
    const HALF: Self;

    fn from_f64(v: f64) -> Self;
    fn from_i32(v: i32) -> Self;
    fn to_f64(self) -> f64;

    /// (sin, cos) for |x| ≤ 1.2 rad, the model's angle guard (cos ≥ 0 there).
    fn sin_cos_small(self) -> (Self, Self);
    /// (sin, cos) of any finite angle.
    fn sin_cos(self) -> (Self, Self);
    fn tanh(self) -> Self;
    fn exp(self) -> Self;
    fn sqrt(self) -> Self;
    fn atan2(self, x: Self) -> Self;

    fn abs(self) -> Self {
        if self < Self::ZERO {
            -self
        } else {
            self
        }
    }
    fn is_finite(self) -> bool;
    fn max(self, other: Self) -> Self {
        if other > self {
            other
        } else {
            self
        }
    }
    fn min(self, other: Self) -> Self {
        if other < self {
            other
        } else {
            self
        }
    }
    /// Clamp that maps NaN to `lo` (callers check finiteness where it matters).
    fn clamp_to(self, lo: Self, hi: Self) -> Self {
        if self > hi {
            hi
        } else if self >= lo {
            self
        } else {
            lo
        }
    }
}

impl Real for f64 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const TWO: Self = 2.0;
    const HALF: Self = 0.5;

    #[inline]
    fn from_f64(v: f64) -> Self {
        v
    }
    #[inline]
    fn from_i32(v: i32) -> Self {
        v as f64
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline]
    fn sin_cos_small(self) -> (Self, Self) {
        libm::sincos(self)
    }
    #[inline]
    fn sin_cos(self) -> (Self, Self) {
        libm::sincos(self)
    }
    #[inline]
    fn tanh(self) -> Self {
        libm::tanh(self)
    }
    #[inline]
    fn exp(self) -> Self {
        libm::exp(self)
    }
    #[inline]
    fn sqrt(self) -> Self {
        libm::sqrt(self)
    }
    #[inline]
    fn atan2(self, x: Self) -> Self {
        libm::atan2(self, x)
    }
    #[inline]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
}

impl Real for f32 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const TWO: Self = 2.0;
    const HALF: Self = 0.5;

    #[inline]
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    #[inline]
    fn from_i32(v: i32) -> Self {
        v as f32
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline]
    fn sin_cos_small(self) -> (Self, Self) {
        kernels::sin_cos_guarded(self)
    }
    #[inline]
    fn sin_cos(self) -> (Self, Self) {
        kernels::sin_cos(self)
    }
    #[inline]
    fn tanh(self) -> Self {
        kernels::tanh(self)
    }
    #[inline]
    fn exp(self) -> Self {
        kernels::exp(self)
    }
    #[inline]
    fn sqrt(self) -> Self {
        kernels::sqrt(self)
    }
    #[inline]
    fn atan2(self, x: Self) -> Self {
        kernels::atan2(self, x)
    }
    #[inline]
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
}

/// Single-precision kernels: multiply/add only, no f64.
pub mod kernels {
    /// atan2 with one division: reduced to atan(t), 0 ≤ t ≤ 1, by octant, then
    /// Abramowitz & Stegun 4.4.49 (|truncation| ≤ 2e-8 rad), then the octant undone. The
    /// elastic rope's angles take two per step (libm's atan2f costs several times as much on the M4F).
    /// atan2(±0, ±0) is 0 here; NaN in gives NaN out.
    #[inline]
    pub fn atan2(y: f32, x: f32) -> f32 {
        let (ax, ay) = (x.abs(), y.abs());
        let swap = ay > ax;
        let (num, den) = if swap { (ax, ay) } else { (ay, ax) };
        if den == 0.0 {
            return 0.0;
        }
        let t = num / den;
        let t2 = t * t;
        let p = t
            * (1.0
                + t2 * (-0.333_331_4
                    + t2 * (0.199_935_5
                        + t2 * (-0.142_089
                            + t2 * (0.106_562_6
                                + t2 * (-0.075_289_6
                                    + t2 * (0.042_909_6 + t2 * (-0.016_165_7 + t2 * 0.002_866_226))))))));
        let mut r = if swap { core::f32::consts::FRAC_PI_2 - p } else { p };
        if x < 0.0 {
            r = core::f32::consts::PI - r;
        }
        if y < 0.0 {
            -r
        } else {
            r
        }
    }

    /// Taylor series of sin to degree 11 on |x| ≤ 1.2 (truncation ≤ 1.2¹³/13! ≈ 2e-9, far
    /// below f32 rounding); cos = √(1 − sin²) by [`sqrt`]. Valid while cos ≥ 0; the
    /// model's angle guard is 1.2 rad.
    #[inline]
    pub fn sin_cos_guarded(x: f32) -> (f32, f32) {
        let x2 = x * x;
        let s = x
            * (1.0
                + x2 * (-1.0 / 6.0
                    + x2 * (1.0 / 120.0
                        + x2 * (-1.0 / 5040.0 + x2 * (1.0 / 362_880.0 + x2 * (-1.0 / 39_916_800.0))))));
        let c2 = 1.0 - s * s;
        (s, sqrt(if c2 > 0.0 { c2 } else { 0.0 }))
    }

    /// IEEE square root, correctly rounded, so every platform gives the same bits. On the
    /// Cortex-M4F it is the one VSQRT.F32 instruction: libm's `sqrtf` is a software
    /// routine on thumbv7em.
    #[inline(always)]
    pub fn sqrt(x: f32) -> f32 {
        #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
        {
            // SAFETY: a leaf function of one FPU instruction, hard-float ABI (s0 in, s0 out).
            unsafe { model_core_vsqrt(x) }
        }
        #[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
        {
            libm::sqrtf(x)
        }
    }

    // inline asm cannot name S registers on this target (the `sreg` class wants the vfp2
    // feature, which thumbv7em-none-eabihf does not report), so a three-instruction leaf.
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    core::arch::global_asm!(
        ".section .text.model_core_vsqrt,\"ax\",%progbits",
        ".fpu fpv4-sp-d16",
        ".global model_core_vsqrt",
        ".type model_core_vsqrt,%function",
        ".thumb_func",
        "model_core_vsqrt:",
        "vsqrt.f32 s0, s0",
        "bx lr",
        ".size model_core_vsqrt, .-model_core_vsqrt",
    );

    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    extern "C" {
        fn model_core_vsqrt(x: f32) -> f32;
    }

    /// Taylor series of sin and cos to degree 13/14 on |x| ≤ 1.6: the truncation error
    /// (≤ 1.6¹⁵/15! ≈ 9e-10) is far below f32 rounding, so the result is within a few ulp.
    #[inline]
    pub fn sin_cos_poly(x: f32) -> (f32, f32) {
        let x2 = x * x;
        let s = x
            * (1.0
                + x2 * (-1.0 / 6.0
                    + x2 * (1.0 / 120.0
                        + x2 * (-1.0 / 5040.0
                            + x2 * (1.0 / 362_880.0
                                + x2 * (-1.0 / 39_916_800.0 + x2 * (1.0 / 6_227_020_800.0)))))));
        let c = 1.0
            + x2 * (-0.5
                + x2 * (1.0 / 24.0
                    + x2 * (-1.0 / 720.0
                        + x2 * (1.0 / 40_320.0
                            + x2 * (-1.0 / 3_628_800.0
                                + x2 * (1.0 / 479_001_600.0 + x2 * (-1.0 / 87_178_291_200.0)))))));
        (s, c)
    }

    const FRAC_2_PI: f32 = core::f32::consts::FRAC_2_PI;
    // π/2 split so that k·PIO2_HI is exact for |k| < 2¹², and the remainder keeps f32 accuracy.
    const PIO2_HI: f32 = 1.570_312_5;
    const PIO2_LO: f32 = 4.838_268e-4;

    /// (sin, cos) of any finite angle: quadrant reduction, then the polynomial.
    /// Accurate to a few ulp for |x| < 6000 rad; beyond that (never in this model) libm's.
    pub fn sin_cos(x: f32) -> (f32, f32) {
        if !(x.abs() < 6000.0) {
            return (libm::sinf(x), libm::cosf(x));
        }
        let kf = x * FRAC_2_PI;
        let k = if kf >= 0.0 { (kf + 0.5) as i32 } else { (kf - 0.5) as i32 };
        let kr = k as f32;
        let r = (x - kr * PIO2_HI) - kr * PIO2_LO;
        let (s, c) = sin_cos_poly(r);
        match k & 3 {
            0 => (s, c),
            1 => (c, -s),
            2 => (-s, -c),
            _ => (-c, s),
        }
    }

    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;

    /// e^x: reduction by ln 2, degree-7 Taylor on |r| ≤ 0.35, exact scaling by 2^k.
    /// Saturates to 0 below −87 and to +inf above 88.7 (as IEEE exp).
    pub fn exp(x: f32) -> f32 {
        if x.is_nan() {
            return x;
        }
        if x > 88.7 {
            return f32::INFINITY;
        }
        if x < -87.0 {
            return 0.0;
        }
        let kf = x * core::f32::consts::LOG2_E;
        let k = if kf >= 0.0 { (kf + 0.5) as i32 } else { (kf - 0.5) as i32 };
        let kr = k as f32;
        let r = (x - kr * LN2_HI) - kr * LN2_LO;
        let p = 1.0
            + r * (1.0
                + r * (0.5
                    + r * (1.0 / 6.0
                        + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
        // k ∈ [-126, 128]: split the scale in two so 2^k never leaves the normal range.
        let k1 = k / 2;
        let k2 = k - k1;
        p * pow2(k1) * pow2(k2)
    }

    #[inline]
    fn pow2(k: i32) -> f32 {
        f32::from_bits(((k + 127) as u32) << 23)
    }

    /// tanh: odd Taylor series below 0.5 (no cancellation near 0), (1−e)/(1+e) with
    /// e = exp(−2|x|) above, exactly ±1 beyond 9.1 (where tanh rounds to 1 in f32).
    pub fn tanh(x: f32) -> f32 {
        let ax = x.abs();
        let t = if ax < 0.5 {
            let x2 = x * x;
            return x
                * (1.0
                    + x2 * (-1.0 / 3.0
                        + x2 * (2.0 / 15.0
                            + x2 * (-17.0 / 315.0
                                + x2 * (62.0 / 2835.0
                                    + x2 * (-1382.0 / 155_925.0
                                        + x2 * (21_844.0 / 6_081_075.0
                                            + x2 * (-929_569.0 / 638_512_875.0))))))));
        } else if ax > 9.1 {
            1.0
        } else if ax.is_nan() {
            return x;
        } else {
            let e = exp(-2.0 * ax);
            (1.0 - e) / (1.0 + e)
        };
        if x < 0.0 {
            -t
        } else {
            t
        }
    }
}
