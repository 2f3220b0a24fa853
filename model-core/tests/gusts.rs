//! The Dryden gust model: deterministic per seed, the stated variance and time scale.

use model_core::{GustParams, Gusts, Rng, Wind};

#[test]
fn same_seed_same_gusts_other_seed_other_gusts() {
    let run = |seed| {
        let mut w = Wind::<f32>::new(seed);
        w.set(15.0, 0.5, 0.2, 0.01);
        (0..1000).map(|_| w.step()).collect::<Vec<_>>()
    };
    assert_eq!(run(7), run(7));
    assert_ne!(run(7), run(8));
}

#[test]
fn variance_and_correlation_time_match_dryden() {
    let (v, intensity, dt) = (20.0f64, 0.15f64, 0.01f64);
    let p = GustParams::default();
    let mut g = Gusts::<f64>::new(42, p);
    g.set(v, intensity, dt);
    let n = 2_000_000usize; // 20 000 s ≈ 2000 correlation times
    let lag = (p.length_u / v / dt).round() as usize; // L/V
    let mut us = Vec::with_capacity(n);
    let mut vs = Vec::with_capacity(n);
    for _ in 0..n {
        let (u, w) = g.step();
        us.push(u);
        vs.push(w);
    }
    let var = |x: &[f64]| x.iter().map(|a| a * a).sum::<f64>() / x.len() as f64;
    let sigma_u = intensity * v;
    let (vu, vv) = (var(&us), var(&vs));
    println!(
        "σu² {vu:.4} (want {:.4}), σv² {vv:.4} (want {:.4})",
        sigma_u * sigma_u,
        (0.8 * sigma_u).powi(2)
    );
    // ~2000 independent samples of the variance: its relative standard error is ~√(2/2000) ≈ 3 %.
    assert!((vu / (sigma_u * sigma_u) - 1.0).abs() < 0.1, "{vu}");
    assert!((vv / (0.8 * sigma_u).powi(2) - 1.0).abs() < 0.1, "{vv}");
    let r = us.iter().zip(&us[lag..]).map(|(a, b)| a * b).sum::<f64>() / (n - lag) as f64 / vu;
    println!("autocorrelation at L/V: {r:.3} (want e^-1 = 0.368)");
    assert!((r - (-1.0f64).exp()).abs() < 0.08, "{r}");
}

#[test]
fn no_intensity_no_gusts_and_direction_is_applied() {
    let mut w = Wind::<f64>::new(1);
    w.set(10.0, core::f64::consts::FRAC_PI_2, 0.0, 0.01);
    for _ in 0..100 {
        let v = w.step();
        assert!(v[0].abs() < 1e-12 && (v[1] - 10.0).abs() < 1e-12, "{v:?}");
    }
    // Bad inputs give calm air, not NaN.
    w.set(f64::NAN, 0.0, 0.2, 0.01);
    assert_eq!(w.step(), [0.0, 0.0]);
}

#[test]
fn normal_draws_have_unit_variance() {
    let mut r = Rng::new(3);
    let n = 200_000;
    let xs: Vec<f64> = (0..n).map(|_| r.normal::<f64>()).collect();
    let mean = xs.iter().sum::<f64>() / n as f64;
    let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n as f64;
    assert!(mean.abs() < 0.01 && (var - 1.0).abs() < 0.02, "{mean} {var}");
}
