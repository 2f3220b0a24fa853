//! Ten minutes of end-to-end trolley shuttling with the gantry travelling: f32 against f64.

use model_core::{Inputs, Mode, Model, Params, Real, State};

/// Open-loop drive schedule (same for both floats): trolley full speed, reversing every
/// 55 s (≈ 74 m, end to end); gantry full speed, reversing every 300 s (≈ 250 m).
fn inputs_at<T: Real>(tick: u64, n0_max: f64) -> Inputs<T> {
    let trolley = if (tick / 55_000).is_multiple_of(2) { n0_max } else { -n0_max };
    let gantry = if (tick / 300_000).is_multiple_of(2) { n0_max } else { -n0_max };
    Inputs {
        hoist: Mode::Locked,
        trolley: Mode::Motor { n0: T::from_f64(trolley) },
        gantry: Mode::Motor { n0: T::from_f64(gantry) },
        wind: [T::from_f64(8.0), T::from_f64(-5.0)],
    }
}

#[test]
fn ten_minutes_f32_tracks_f64() {
    let p = Params::default_crane();
    let start = |l: f64| State::at_rest(-11.0, 20.0, l);
    let mut m32: Model<f32> = Model::new(p, State(start(25.0).0.cast())).unwrap();
    let mut m64: Model<f64> = Model::new(p, start(25.0)).unwrap();
    let (mut dpos, mut dang) = (0.0f64, 0.0f64);
    let (mut xmin, mut xmax, mut ymax) = (f64::MAX, f64::MIN, f64::MIN);
    for k in 0..600_000u64 {
        m32.step(&inputs_at(k, p.trolley.n0_max)).unwrap();
        m64.step(&inputs_at(k, p.trolley.n0_max)).unwrap();
        if k % 100 == 99 {
            let a = m32.state().to_array().map(|v| v as f64);
            let b = m64.state().to_array();
            dpos = dpos.max((a[0] - b[0]).abs()).max((a[2] - b[2]).abs()).max((a[4] - b[4]).abs());
            dang = dang.max((a[6] - b[6]).abs()).max((a[8] - b[8]).abs());
            xmin = xmin.min(b[0]);
            xmax = xmax.max(b[0]);
            ymax = ymax.max(b[2]);
        }
    }
    println!("x in [{xmin:.2}, {xmax:.2}] m, y up to {ymax:.2} m");
    println!("f32 vs f64 over 600 s: max position diff {dpos:.3e} m, max angle diff {dang:.3e} rad");
    // The run really covers the ranges the bound is about.
    assert!(xmax - xmin > 70.0 && ymax > 250.0);
    assert!(dpos <= 1e-3, "position {dpos:e} m");
    assert!(dang <= 1e-4, "angle {dang:e} rad");
}
