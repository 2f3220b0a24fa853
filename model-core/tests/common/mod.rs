//! Helpers shared by the model-core integration tests.
#![allow(dead_code)]

use model_core::{Inputs, Model, Real};

/// One CSV row: t,x,xd,y,yd,l,ld,phi,phid,theta,thetad,tension.
pub type Row = [f64; 12];

pub fn reference() -> Vec<Row> {
    let text = include_str!("../data/paper_case.csv");
    text.lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            v.try_into().unwrap()
        })
        .collect()
}

/// Runs `model` for `seconds` under fixed `inputs`, one row every `every` ticks
/// (the row at t holds the state at t and the tension evaluated there).
pub fn run<T: Real>(model: &mut Model<T>, inputs: &Inputs<T>, seconds: f64, every: u64) -> Vec<Row> {
    let steps = (seconds / model_core::DT).round() as u64;
    let mut rows = Vec::new();
    for k in 0..=steps {
        if k % every == 0 {
            rows.push(row(model, inputs));
        }
        if k < steps {
            model.step(inputs).expect("step");
        }
    }
    rows
}

pub fn row<T: Real>(model: &Model<T>, inputs: &Inputs<T>) -> Row {
    let s = model.state().to_array().map(|v| v.to_f64());
    let t = model.evaluate(inputs).expect("evaluate").tension.to_f64();
    [model.time(), s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9], t]
}

/// Largest |a − b| per column over matching rows.
pub fn max_diff(a: &[Row], b: &[Row]) -> Row {
    assert_eq!(a.len(), b.len());
    let mut m = [0.0; 12];
    for (ra, rb) in a.iter().zip(b) {
        assert!((ra[0] - rb[0]).abs() < 1e-9, "time mismatch {} {}", ra[0], rb[0]);
        for j in 0..12 {
            m[j] = f64::max(m[j], (ra[j] - rb[j]).abs());
        }
    }
    m
}
