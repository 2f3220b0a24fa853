//! Replaying a crane log reproduces the swing: the paper case's trolley trajectory from the
//! independent f64 reference, prescribed, gives back the reference's φ and θ.

use hil_tests::csv::{self, Writer};
use hil_tests::kinematics::Spline;
use hil_tests::runs::{run_replay, Kinematics};
use model_core::Params;
use std::path::Path;

fn reference() -> csv::Table {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../model-core/tests/data/paper_case.csv");
    csv::read(&path, &csv::MODEL_COLUMNS, &[]).unwrap()
}

/// Builds a kinematics log from the reference's x, y, l columns (+ optional rates).
fn log_from_reference(cols: &[&str]) -> Kinematics {
    let r = reference();
    let tab = csv::Table {
        columns: cols.iter().map(|s| s.to_string()).collect(),
        rows: r.rows.iter().map(|row| cols.iter().map(|c| row[r.column(c).unwrap()]).collect()).collect(),
    };
    Kinematics::from_table(&tab)
}

fn replay_error(cols: &[&str]) -> (f64, f64) {
    let kin = log_from_reference(cols);
    let mut out = Writer::new(Vec::new(), &[]).unwrap();
    run_replay::<f64, _>(Params::default_crane(), &kin, [20.0, 20.0], 10, &mut out).unwrap();
    let text = String::from_utf8(out.finish().unwrap()).unwrap();
    let got = csv::parse(Path::new("replay"), &text, &csv::MODEL_COLUMNS, &[]).unwrap();
    let want = reference();
    assert_eq!(got.rows.len(), want.rows.len());
    let (mut dphi, mut dth) = (0.0f64, 0.0f64);
    for (g, w) in got.rows.iter().zip(&want.rows) {
        dphi = dphi.max((g[7] - w[7]).abs());
        dth = dth.max((g[9] - w[9]).abs());
    }
    (dphi, dth)
}

#[test]
fn replayed_positions_and_speeds_reproduce_the_swing() {
    // x and ẋ given every 10 ms; ẍ is the slope of ẋ, constant over each 10 ms interval,
    // while the real ẍ changes within it (torque limit, then the characteristic).
    let (dphi, dth) = replay_error(&["t", "x", "xd", "y", "l"]);
    println!("replay x,xd: max |dphi| {dphi:.2e} rad, |dtheta| {dth:.2e} rad");
    assert!(dphi < 2e-4 && dth < 2e-5, "{dphi:e} {dth:e}");
}

#[test]
fn replayed_positions_only_reproduce_the_swing() {
    // The natural spline starts with ẍ = 0, but the paper case's ẍ steps to 2.7 m/s² at
    // t = 0: ~0.013 m/s of speed is missed in the first interval, a swing of
    // Δv/(ω l) ≈ 1e-3 rad. A log that starts at rest has no such step.
    let (dphi, dth) = replay_error(&["t", "x", "y", "l"]);
    println!("replay x only: max |dphi| {dphi:.2e} rad, |dtheta| {dth:.2e} rad");
    assert!(dphi < 1e-3 && dth < 1e-5, "{dphi:e} {dth:e}");
}

#[test]
fn natural_spline_interpolates_and_is_exact_on_lines() {
    let t: Vec<f64> = (0..20).map(|i| i as f64 * 0.1 + (i % 3) as f64 * 0.01).collect();
    let y: Vec<f64> = t.iter().map(|t| 3.0 - 2.0 * t).collect();
    let s = Spline::natural(&t, &y);
    for x in [0.0, 0.05, 0.77, 1.5, t[19]] {
        let (v, d, a) = s.eval(x);
        assert!((v - (3.0 - 2.0 * x)).abs() < 1e-12 && (d + 2.0).abs() < 1e-12 && a.abs() < 1e-12);
    }
    // Smooth data: sin sampled at 10 Hz, interior derivative within 1e-3.
    let t: Vec<f64> = (0..=100).map(|i| i as f64 * 0.1).collect();
    let y: Vec<f64> = t.iter().map(|t| t.sin()).collect();
    let s = Spline::natural(&t, &y);
    for x in [2.0, 3.33, 5.0, 7.01] {
        let (v, d, a) = s.eval(x);
        assert!((v - x.sin()).abs() < 1e-5 && (d - x.cos()).abs() < 1e-3 && (a + x.sin()).abs() < 1e-2);
    }
}
