//! Error bounds of the f32 transcendental kernels against libm's f64.

use model_core::real::kernels;

fn ulp_at_one() -> f64 {
    f32::EPSILON as f64
}

fn sweep(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f32> {
    (0..=n).map(move |i| (lo + (hi - lo) * i as f64 / n as f64) as f32)
}

#[test]
fn sin_cos_small_within_two_ulp_of_one() {
    // Swing angles stay inside the 1.2 rad guard; test to 1.6.
    let mut worst: f64 = 0.0;
    for x in sweep(-1.6, 1.6, 400_000) {
        let (s, c) = kernels::sin_cos_poly(x);
        let xf = x as f64;
        worst = worst.max((s as f64 - xf.sin()).abs()).max((c as f64 - xf.cos()).abs());
    }
    println!("sin/cos |x| <= 1.6: max abs error {worst:.2e} ({:.2} ulp of 1)", worst / ulp_at_one());
    assert!(worst <= 2.0 * ulp_at_one(), "{worst:e}");
}

#[test]
fn sin_small_relative_error_near_zero() {
    // Small swings: the error must shrink with the angle, not stay at ulp(1).
    for x in sweep(1e-6, 1e-2, 10_000) {
        let (s, _) = kernels::sin_cos_poly(x);
        let rel = (s as f64 - (x as f64).sin()).abs() / (x as f64).sin();
        assert!(rel < 2.0 * ulp_at_one(), "x {x}: rel {rel:e}");
    }
}

#[test]
fn sin_cos_any_angle() {
    let mut worst: f64 = 0.0;
    for x in sweep(-100.0, 100.0, 400_000) {
        let (s, c) = kernels::sin_cos(x);
        let xf = x as f64;
        worst = worst.max((s as f64 - xf.sin()).abs()).max((c as f64 - xf.cos()).abs());
    }
    println!("sin/cos |x| <= 100: max abs error {worst:.2e}");
    assert!(worst <= 4.0 * ulp_at_one(), "{worst:e}");
}

#[test]
fn tanh_error_bound() {
    let mut worst: f64 = 0.0;
    for x in sweep(-12.0, 12.0, 600_000) {
        let e = (kernels::tanh(x) as f64 - (x as f64).tanh()).abs();
        worst = worst.max(e);
    }
    println!("tanh: max abs error {worst:.2e}");
    assert!(worst <= 2.0 * ulp_at_one(), "{worst:e}");
    assert_eq!(kernels::tanh(50.0), 1.0);
    assert_eq!(kernels::tanh(-50.0), -1.0);
    assert!(kernels::tanh(f32::NAN).is_nan());
}

#[test]
fn exp_relative_error_bound() {
    let mut worst: f64 = 0.0;
    for x in sweep(-80.0, 80.0, 600_000) {
        let want = (x as f64).exp();
        worst = worst.max((kernels::exp(x) as f64 - want).abs() / want);
    }
    println!("exp: max rel error {worst:.2e}");
    assert!(worst <= 3.0 * ulp_at_one(), "{worst:e}");
    assert_eq!(kernels::exp(-200.0), 0.0);
    assert_eq!(kernels::exp(200.0), f32::INFINITY);
}

#[test]
fn sin_cos_guarded_within_bound_on_the_guard_range() {
    // cos = √(1 − sin²): near 1.2 rad, 1 − sin² = 0.13 loses ~2 sin·ε to cancellation.
    let mut worst: f64 = 0.0;
    for x in sweep(-1.2, 1.2, 400_000) {
        let (s, c) = kernels::sin_cos_guarded(x);
        let xf = x as f64;
        worst = worst.max((s as f64 - xf.sin()).abs()).max((c as f64 - xf.cos()).abs());
    }
    println!("guarded sin/cos |x| <= 1.2: max abs error {worst:.2e} ({:.2} ulp of 1)", worst / ulp_at_one());
    assert!(worst <= 3.0 * ulp_at_one(), "{worst:e}");
}

#[test]
fn atan2_within_three_ulp_of_pi_on_every_quadrant() {
    // The elastic rope's angles: atan2(e_x, cosφ) and atan2(e_y, −e_z) over the guard range,
    // and the kernel in general over the whole circle.
    let bound = 3.0 * (std::f64::consts::PI as f32).next_up().to_f64_diff();
    let mut worst: f64 = 0.0;
    for i in 0..=4000 {
        let a = -std::f64::consts::PI + i as f64 * (2.0 * std::f64::consts::PI / 4000.0);
        for r in [1e-3, 0.5, 1.0, 37.0] {
            let (y, x) = ((r * a.sin()) as f32, (r * a.cos()) as f32);
            let got = f64::from(model_core::real::kernels::atan2(y, x));
            let want = f64::from(y).atan2(f64::from(x));
            let mut e = (got - want).abs();
            if e > std::f64::consts::PI {
                e = (e - 2.0 * std::f64::consts::PI).abs(); // ±π are the same angle
            }
            worst = worst.max(e);
        }
    }
    println!("atan2 worst error {worst:.3e} rad (bound {bound:.3e})");
    assert!(worst <= bound, "{worst}");
    assert_eq!(model_core::real::kernels::atan2(0.0, 0.0), 0.0);
    assert!(model_core::real::kernels::atan2(f32::NAN, 1.0).is_nan());
    assert!(model_core::real::kernels::atan2(1.0, f32::NAN).is_nan());
}

trait UlpDiff {
    fn to_f64_diff(self) -> f64;
}
impl UlpDiff for f32 {
    /// The gap between this f32 and the one below it.
    fn to_f64_diff(self) -> f64 {
        f64::from(self) - f64::from(self.next_down())
    }
}
