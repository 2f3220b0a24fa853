//! The washout in front of the cylinder command stage: limits for any cue, frequency
//! response, washout of sustained offsets.

use firmware::TICK_S;
use firmware::{Cue, CueInput, CylInputs, CylMode, Cylinder};
use firmware::{CylinderLimits, Limits};
use firmware::{Washout, WashoutParams};
use proptest::prelude::*;

fn lim() -> CylinderLimits {
    Limits::default().cylinder
}

/// Washout and command stage, ideal servo, already homed and active.
struct Seat {
    cue: Washout,
    cyl: Cylinder,
}

impl Seat {
    fn new() -> Seat {
        let mut s =
            Seat { cue: Washout::new(WashoutParams::for_cylinder(&lim())), cyl: Cylinder::new(lim()) };
        for _ in 0..10 {
            s.tick(0.0);
        }
        assert_eq!(s.cyl.mode(), CylMode::Active);
        s.cue.reset();
        s
    }
    /// One tick with cab acceleration `a`; returns (command, command velocity).
    fn tick(&mut self, a: f32) -> (f32, f32) {
        let target = self.cue.target(&CueInput { cab_acc: a, ..CueInput::default() });
        let fb = self.cyl.cmd();
        let o = self.cyl.step(&CylInputs {
            target,
            feedback: fb,
            ready: true,
            end_switch: false,
            estop_open: false,
            shutdown: false,
            hold_neutral: false,
            reset: false,
            key: true,
        });
        (o.cmd, self.cyl.vel())
    }
}

/// Worst-case cue stream segments.
#[derive(Clone, Debug)]
enum Seg {
    Step(f32, u16),
    Impulse(f32),
    Noise(f32, u64, u16),
    Sine(f32, f32, u16),
    Garbage(u8),
}

fn seg() -> impl Strategy<Value = Seg> {
    let amp = prop_oneof![-50.0f32..50.0, -1e6f32..1e6, Just(9.81), Just(-9.81)];
    prop_oneof![
        (amp.clone(), 1u16..4000).prop_map(|(a, n)| Seg::Step(a, n)),
        (-1e4f32..1e4).prop_map(Seg::Impulse),
        (0.0f32..100.0, any::<u64>(), 1u16..3000).prop_map(|(a, s, n)| Seg::Noise(a, s, n)),
        (amp, 0.05f32..200.0, 1u16..3000).prop_map(|(a, f, n)| Seg::Sine(a, f, n)),
        (0u8..4).prop_map(Seg::Garbage),
    ]
}

fn expand(segs: &[Seg]) -> Vec<f32> {
    let mut out = Vec::new();
    for s in segs {
        match *s {
            Seg::Step(a, n) => out.extend(std::iter::repeat_n(a, n as usize)),
            Seg::Impulse(a) => out.push(a),
            Seg::Noise(a, seed, n) => {
                let mut r = model_core::Rng::new(seed);
                out.extend((0..n).map(|_| a * (r.next_u32() as f32 / u32::MAX as f32 * 2.0 - 1.0)));
            }
            Seg::Sine(a, f, n) => {
                out.extend((0..n).map(|k| a * (std::f32::consts::TAU * f * k as f32 * TICK_S).sin()));
            }
            Seg::Garbage(k) => out.push([f32::NAN, f32::INFINITY, f32::NEG_INFINITY, f32::MAX][k as usize]),
        }
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    /// The command never leaves the stroke, the velocity limit or the acceleration limit
    /// (Δv per tick ≤ a·dt; 1e-4 relative slack is f32 rounding of v ± a·dt).
    #[test]
    fn command_stays_within_stroke_velocity_and_acceleration_for_any_cue(
        segs in proptest::collection::vec(seg(), 1..12)
    ) {
        let l = lim();
        let mut s = Seat::new();
        let mut v_prev = 0.0f32;
        for a in expand(&segs) {
            let (x, v) = s.tick(a);
            prop_assert!(x.abs() <= l.stroke, "stroke {x}");
            prop_assert!(v.abs() <= l.v_max * (1.0 + 1e-4), "velocity {v}");
            prop_assert!((v - v_prev).abs() <= l.a_max * TICK_S * (1.0 + 1e-4), "acceleration {}", (v - v_prev) / TICK_S);
            v_prev = v;
        }
    }

    /// Whatever the stream was, a quiet cue afterwards brings the seat back to neutral
    /// within 3 s (see `constant_cue_returns_the_seat_to_neutral_within_3_s`).
    #[test]
    fn any_stream_then_quiet_ends_at_neutral(segs in proptest::collection::vec(seg(), 1..6)) {
        let mut s = Seat::new();
        for a in expand(&segs) {
            s.tick(a);
        }
        let mut x = 0.0;
        for _ in 0..6000 {
            x = s.tick(0.0).0;
        }
        prop_assert!(x.abs() <= lim().neutral_band, "{x}");
    }
}

/// Amplitude of `sig` at frequency f by a single-bin DFT over whole periods.
fn dft(sig: &[f64], f: f64) -> f64 {
    let w = std::f64::consts::TAU * f * TICK_S as f64;
    let (mut re, mut im) = (0.0, 0.0);
    for (k, v) in sig.iter().enumerate() {
        re += v * (w * k as f64).cos();
        im += v * (w * k as f64).sin();
    }
    2.0 * (re * re + im * im).sqrt() / sig.len() as f64
}

/// Rendered acceleration gain of washout + command stage on a sinusoid of amplitude `a`.
fn measured_gain(f: f64, a: f64) -> f64 {
    let mut s = Seat::new();
    let w = std::f64::consts::TAU * f;
    // Settle 8 s (the slowest washout pole decays as e^(−ω_hp t / 2): e^(−17)), then
    // measure over 2 s = whole periods of every test frequency.
    let settle = 8000;
    let n = 2000;
    let mut x = Vec::with_capacity(n);
    for k in 0..settle + n {
        let t = k as f64 * TICK_S as f64;
        let (p, _) = s.tick((a * (w * t).sin()) as f32);
        if k >= settle {
            x.push(p as f64);
        }
    }
    dft(&x, f) * w * w / a
}

/// 0.5 m/s² keeps every test frequency inside the linear range: at 1 Hz the 12.7 mm
/// excursion is below the 30 mm position knee, the 80 mm/s peak velocity far below 0.3 m/s.
/// Tolerance 1 %: the semi-implicit integration changes the gain by (ωdt)²/12 ≤ 0.13 %
/// at 20 Hz; the discrete limiter's tracking adds the rest (measured ≤ 0.6 % at 20 Hz).
#[test]
fn vibration_from_1_to_20_hz_passes_with_the_documented_gain() {
    let p = WashoutParams::for_cylinder(&lim());
    for f in [1.0, 2.0, 5.0, 10.0, 20.0] {
        let g = measured_gain(f, 0.5);
        let expect = p.gain_at(f as f32) as f64;
        println!("gain at {f:>4} Hz: measured {g:.4}, analytic {expect:.4}");
        assert!((g - expect).abs() < 0.01 * expect, "{f} Hz: {g} vs {expect}");
        assert!(g > 0.94, "documented ≥ 0.94 from 1 Hz: {g}");
    }
    // Below the corner it is washed out (third order: −60 dB/decade).
    let g = measured_gain(0.1, 0.5);
    println!("gain at  0.1 Hz: measured {g:.5}");
    assert!(g < 0.01, "{g}");
}

/// Constant cues of any size, the gravity-sized ones included, are washed out: the command
/// is and stays within the neutral band (0.5 mm) from 3 s on.
#[test]
fn constant_cue_returns_the_seat_to_neutral_within_3_s() {
    let band = lim().neutral_band;
    let mut worst = 0;
    for c in [0.05f32, 0.5, 2.0, 5.0, 9.81, 100.0, -0.5, -9.81, -1e6] {
        let mut s = Seat::new();
        let mut last_out = 0;
        for k in 0..15_000 {
            let (x, _) = s.tick(c);
            if x.abs() > band {
                last_out = k + 1;
            }
        }
        println!("constant cue {c}: at neutral after {:.3} s", last_out as f32 * TICK_S);
        assert!(last_out <= 3000, "cue {c}: left the neutral band at tick {last_out}");
        worst = worst.max(last_out);
    }
    println!("worst time to neutral: {:.3} s", worst as f32 * TICK_S);
}

/// The cue acceleration reported on the bus is the washout's input (the DBC's definition).
#[test]
fn cue_acc_is_the_washout_input() {
    let mut w = Washout::default();
    w.target(&CueInput { cab_acc: 1.25, ..CueInput::default() });
    assert_eq!(w.cue_acc(), 1.25);
    w.target(&CueInput { cab_acc: f32::NAN, ..CueInput::default() });
    assert_eq!(w.cue_acc(), 0.0);
}
