//! MODEL.md §7 against the independent f64 solution (tests/data/paper_case.csv, a copy of the project's reference solution).

mod common;
use common::*;
use model_core::presets::{paper_case, PAPER_CASE_SECONDS};
use model_core::{Model, Real};

fn simulate<T: Real>() -> Vec<Row> {
    let (p, s, i) = paper_case::<T>();
    let mut m = Model::new(p, s).unwrap();
    run(&mut m, &i, PAPER_CASE_SECONDS, 10)
}

#[test]
fn f64_matches_reference() {
    let d = max_diff(&simulate::<f64>(), &reference());
    println!(
        "f64 max diff: x {:.3e} m, phi {:.3e} rad, theta {:.3e} rad, T {:.3e} N",
        d[1], d[7], d[9], d[11]
    );
    assert!(d[7] <= 1e-6 && d[9] <= 1e-6, "angles {:e} {:e}", d[7], d[9]);
    assert!(d[1] <= 1e-4, "x {:e}", d[1]);
}

#[test]
fn f32_matches_reference() {
    let d = max_diff(&simulate::<f32>(), &reference());
    println!(
        "f32 max diff: x {:.3e} m, phi {:.3e} rad, theta {:.3e} rad, T {:.3e} N",
        d[1], d[7], d[9], d[11]
    );
    // 1e-6 rad: plain f32 summation of the states (no Kahan compensation) drifts 1.8e-5 rad
    // over the case, so this bound fails if the compensation goes.
    assert!(d[7] <= 1e-6 && d[9] <= 1e-6, "angles {:e} {:e}", d[7], d[9]);
    assert!(d[1] <= 1e-3, "x {:e}", d[1]);
}
