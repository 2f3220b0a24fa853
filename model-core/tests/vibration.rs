//! The cab vibration model: rail-joint impacts at speed / spacing, the structural mode's
//! frequency and damping along the girder, tension excitation, jolts, determinism.

use model_core::{Vibration, VibrationInput, VibrationParams, DT};

const G: f32 = 9.81;

fn run(v: &mut Vibration<f32>, n: usize, mut input: impl FnMut(usize) -> VibrationInput<f32>) -> Vec<f64> {
    (0..n).map(|k| v.step(&input(k)) as f64).collect()
}

/// |DFT| of `sig` at f [Hz] (one bin, any f).
fn dft(sig: &[f64], f: f64) -> f64 {
    let w = std::f64::consts::TAU * f * DT;
    let (mut re, mut im) = (0.0, 0.0);
    for (k, s) in sig.iter().enumerate() {
        re += s * (w * k as f64).cos();
        im += s * (w * k as f64).sin();
    }
    2.0 * (re * re + im * im).sqrt() / sig.len() as f64
}

/// Spectrum of the impact energy acc² over 80 s at constant speed along one rail: bins of
/// 1/80 Hz from 1 to 64; returns (bin amplitudes, the expected joint frequency's bin step).
fn energy_spectrum(speed: f32, trolley: bool, p: VibrationParams) -> (Vec<f64>, usize) {
    let mut v = Vibration::<f32>::new(p, 7);
    let n = 80_000;
    let acc = run(&mut v, n, |k| {
        let s = speed * k as f32 * DT as f32;
        // Start 0.5 m past a joint so no impact falls on the window's edge.
        if trolley {
            VibrationInput { x: 0.5 + s, xd: speed, ..Default::default() }
        } else {
            VibrationInput { x: 13.0, y: 0.5 + s, yd: speed, ..Default::default() }
        }
    });
    let e: Vec<f64> = acc.iter().map(|a| a * a).collect();
    let mean = e.iter().sum::<f64>() / e.len() as f64;
    let e: Vec<f64> = e.iter().map(|x| x - mean).collect();
    let spacing = if trolley { p.trolley_joint } else { p.gantry_joint };
    let f_joint = speed as f64 / spacing;
    let step = (f_joint * 80.0).round() as usize;
    assert!((step as f64 - f_joint * 80.0).abs() < 1e-6, "whole joint periods in the window");
    ((1..=64).map(|b| dft(&e, b as f64 / 80.0)).collect(), step)
}

/// Returns (weakest of the first `k` joint harmonics / mean of the non-harmonic bins,
/// strongest bin's frequency).
fn harmonics_stand_out(spec: &[f64], step: usize, k: usize) -> (f64, f64) {
    let harm = |b: usize| b.is_multiple_of(step);
    let h_min = (1..=k).map(|n| spec[n * step - 1]).fold(f64::MAX, f64::min);
    let others: Vec<f64> = spec.iter().enumerate().filter(|(i, _)| !harm(i + 1)).map(|(_, a)| *a).collect();
    let o_mean = others.iter().sum::<f64>() / others.len() as f64;
    let peak = spec.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map(|(i, _)| (i + 1) as f64 / 80.0);
    (h_min / o_mean, peak.unwrap_or(0.0))
}

/// Random roughness fills the other bins with noise; each of the first joint harmonics must
/// stand 3× above their mean, and the strongest bin of all must be a joint harmonic. (With
/// two axles 4 m apart the pulse pairs make the 3rd harmonic, v/4 m, the strongest.)
#[test]
fn trolley_rail_joints_appear_at_speed_over_12_m_and_its_harmonics() {
    let p = VibrationParams::default();
    for speed in [1.2f32, 0.6] {
        let (spec, step) = energy_spectrum(speed, true, p);
        let k = 3;
        let (ratio, peak) = harmonics_stand_out(&spec, step, k);
        let f_j = speed as f64 / 12.0;
        println!(
            "trolley {speed} m/s: expected {f_j:.4} Hz and harmonics; strongest bin {peak:.4} Hz; first {k} harmonics ≥ {ratio:.1}× the other bins"
        );
        assert!(ratio > 3.0, "{speed} m/s: {ratio}");
        let n = peak / f_j;
        assert!((n - n.round()).abs() < 1e-3, "strongest bin {peak} Hz is a harmonic of {f_j}");
    }
    // One axle: short bursts every 10 s, a flat comb of lines at n · 0.1 Hz.
    let single = VibrationParams { trolley_wheelbase: 0.0, ..p };
    let (spec, step) = energy_spectrum(1.2, true, single);
    let (ratio, peak) = harmonics_stand_out(&spec, step, 3);
    println!("trolley 1.2 m/s, one axle: strongest bin {peak:.4} Hz (a multiple of 0.1000), harmonics ≥ {ratio:.1}×");
    let n = peak / 0.1;
    assert!((n - n.round()).abs() < 1e-3 && ratio > 3.0, "{peak} {ratio}");
}

#[test]
fn gantry_rail_joints_appear_at_speed_over_18_m() {
    // 0.9 m/s over 18 m: one joint every 20 s, whole periods in the 80 s window.
    let (spec, step) = energy_spectrum(0.9, false, VibrationParams::default());
    let (ratio, peak) = harmonics_stand_out(&spec, step, 2);
    println!(
        "gantry 0.9 m/s: expected 0.0500 Hz; strongest bin {peak:.4} Hz; first 2 harmonics ≥ {ratio:.1}×"
    );
    assert!(ratio > 3.0, "{ratio}");
    assert!((peak - 0.05).abs() < 1e-9, "{peak}");
}

#[test]
fn impacts_scale_with_speed() {
    let p = VibrationParams { roughness: 0.0, ..VibrationParams::default() };
    let peak = |speed: f32| {
        let mut v = Vibration::<f32>::new(p, 1);
        let acc = run(&mut v, 20_000, |k| VibrationInput {
            x: 0.5 + speed * k as f32 * 1e-3,
            xd: speed,
            ..Default::default()
        });
        acc.iter().fold(0.0f64, |m, a| m.max(a.abs()))
    };
    let (a1, a2) = (peak(0.6), peak(1.2));
    println!("peak impact acc: {a1:.3} m/s² at 0.6 m/s, {a2:.3} at 1.2 m/s");
    assert!(a1 > 0.05, "{a1}");
    // Velocity kicks ∝ speed into a linear mode: peak ∝ speed (f32 rounding only).
    assert!((a2 / a1 - 2.0).abs() < 0.01, "{}", a2 / a1);
}

/// Frequency and damping of the structural mode from a 25 t lift-off (tension step)
/// with the trolley parked: zero crossings give f, successive peaks the log decrement.
fn ring(x: f32) -> (f64, f64, f64) {
    let p = VibrationParams { roughness: 0.0, ..VibrationParams::default() };
    let mut v = Vibration::<f32>::new(p, 1);
    let t0 = 10.0 * G * 1000.0; // spreader hanging
    let dt = 25_000.0 * G;
    let acc = run(&mut v, 20_000, |k| VibrationInput {
        x,
        tension: if k < 1000 { t0 } else { t0 + dt },
        ..Default::default()
    });
    let a = &acc[1000..];
    let peak0 = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let ups: Vec<usize> = (1..a.len()).filter(|&k| a[k - 1] < 0.0 && a[k] >= 0.0).collect();
    let f = (ups.len() - 1) as f64 / ((ups[ups.len() - 1] - ups[0]) as f64 * DT);
    // Peaks one period apart, 10 periods in.
    let per = ((1.0 / f) / DT) as usize;
    let amp = |from: usize| a[from..from + per].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let n = 10;
    let zeta = (amp(per) / amp(per * (n + 1))).ln() / (std::f64::consts::TAU * n as f64);
    (f, zeta, peak0)
}

#[test]
fn structural_mode_frequency_follows_the_trolley_and_rings_with_2_percent_damping() {
    let p = VibrationParams::default();
    for (x, f_doc) in [(13.0f32, 2.5), (0.0, 2.5), (44.0, 1.85), (62.0, 1.2), (-12.0, 2.0667)] {
        assert!((p.frequency_at(x as f64) - f_doc).abs() < 1e-3, "{x}: {}", p.frequency_at(x as f64));
        let (f, zeta, peak) = ring(x);
        println!("x = {x:>5} m: mode {f:.3} Hz (documented {f_doc:.3}), ζ {zeta:.4}, 25 t lift-off peak {peak:.3} m/s²");
        // Zero crossings over ~20 s resolve f to ±1 crossing: < 0.5 %; the damped
        // frequency is below f by √(1−ζ²): 0.02 %.
        assert!((f - f_doc).abs() < 0.005 * f_doc, "{x}: {f}");
        assert!((zeta - 0.02).abs() < 0.002, "{x}: ζ {zeta}");
        // A step ΔT rings the mode at ΔT/m_modal = 0.981 m/s² (plus the cab mode's share).
        assert!((peak - 25_000.0 * 9.81 / p.modal_mass).abs() < 0.05, "{peak}");
    }
}

#[test]
fn steady_tension_and_steady_motion_make_no_vibration_but_jolts_do() {
    let p = VibrationParams { roughness: 0.0, ..VibrationParams::default() };
    let mut v = Vibration::<f32>::new(p, 1);
    // 55 t hanging, trolley creeping 0.1 m/s along the outreach: f changes, no joints
    // (x from 30 to 32 m), the static sag must not turn into vibration.
    let acc = run(&mut v, 20_000, |k| VibrationInput {
        x: 30.0 + 0.1 * k as f32 * 1e-3,
        xd: 0.1,
        tension: 55_000.0 * G,
        ..Default::default()
    });
    let m = acc.iter().fold(0.0f64, |m, a| m.max(a.abs()));
    assert!(m < 1e-3, "steady: {m}");
    // Trolley starts: 0.5 m/s² for 2 s, then coasts. The jolt is felt, then fades.
    let mut v = Vibration::<f32>::new(p, 1);
    let acc = run(&mut v, 6000, |k| VibrationInput {
        x: 13.0,
        xdd: if (1000..3000).contains(&k) { 0.5 } else { 0.0 },
        ..Default::default()
    });
    let peak = acc[1000..1500].iter().fold(0.0f64, |m, a| m.max(a.abs()));
    let tail = acc[2800..3000].iter().fold(0.0f64, |m, a| m.max(a.abs()));
    println!("start jolt peak {peak:.3} m/s², sustained 1.8 s later {tail:.5}");
    assert!(peak > 0.1, "{peak}");
    assert!(tail < 0.01 * peak, "a sustained acceleration is not felt: {tail}");
}

#[test]
fn deterministic_per_seed_and_finite_for_any_input() {
    let input = |k: usize| VibrationInput {
        x: 0.5 + 1.2 * k as f32 * 1e-3,
        xd: 1.2,
        tension: 3e5,
        ..Default::default()
    };
    let a = run(&mut Vibration::<f32>::new(VibrationParams::default(), 3), 5000, input);
    let b = run(&mut Vibration::<f32>::new(VibrationParams::default(), 3), 5000, input);
    let c = run(&mut Vibration::<f32>::new(VibrationParams::default(), 4), 5000, input);
    assert_eq!(a, b);
    assert_ne!(a, c);
    let mut v = Vibration::<f32>::new(VibrationParams::default(), 3);
    let bad = [f32::NAN, f32::INFINITY, -f32::INFINITY, f32::MAX, -f32::MAX, 1e30, 0.0];
    for (k, &x) in bad.iter().cycle().take(5000).enumerate() {
        let w = bad[(k * 3) % bad.len()];
        let o = v.step(&VibrationInput { x, xd: w, xdd: x, y: w, yd: x, ydd: w, tension: w });
        assert!(o.is_finite(), "{k}");
    }
    // The f64 reference build agrees with f32 on the same input (same structure).
    let mut r = Vibration::<f64>::new(VibrationParams { roughness: 0.0, ..VibrationParams::default() }, 3);
    let mut s = Vibration::<f32>::new(VibrationParams { roughness: 0.0, ..VibrationParams::default() }, 3);
    let mut worst = 0.0f64;
    for k in 0..5000 {
        let t = if k < 1000 { 1e5 } else { 3.5e5 };
        let a = r.step(&VibrationInput { x: 13.0, tension: t, ..Default::default() });
        let b = s.step(&VibrationInput { x: 13.0, tension: t as f32, ..Default::default() });
        worst = worst.max((a - b as f64).abs());
    }
    // f32 carries the 0.4 m static sag to 7 digits, the ringing is ~1 m/s²: 1e-3 is ample.
    assert!(worst < 1e-3, "{worst}");
}
