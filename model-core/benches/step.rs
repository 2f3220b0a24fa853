//! One RK4 step (f32, f64) and one derivative evaluation, on the paper case mid-run.
//! `cargo bench -p model-core --bench step`

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use model_core::dynamics::{derivative, Row};
use model_core::presets::paper_case;
use model_core::{Model, Real};

fn warmed<T: Real>() -> (Model<T>, model_core::Inputs<T>) {
    let (p, s, i) = paper_case::<T>();
    let mut m = Model::new(p, s).unwrap();
    for _ in 0..5000 {
        m.step(&i).unwrap();
    }
    (m, i)
}

fn bench(c: &mut Criterion) {
    let (m64, i64_) = warmed::<f64>();
    c.bench_function("rk4_step_f64", |b| {
        let mut m = m64.clone();
        b.iter(|| {
            // Restart before the run leaves the case's range, so every iteration is alike.
            if m.tick() > 20_000 {
                m = m64.clone();
            }
            black_box(m.step(black_box(&i64_)).unwrap())
        })
    });
    let (m32, i32_) = warmed::<f32>();
    c.bench_function("rk4_step_f32", |b| {
        let mut m = m32.clone();
        b.iter(|| {
            if m.tick() > 20_000 {
                m = m32.clone();
            }
            black_box(m.step(black_box(&i32_)).unwrap())
        })
    });
    let coeffs = *m64.coefficients();
    let s = m64.state().0;
    let rows = [Row::Motor { n0: 1480.0 }, Row::Fixed { acc: 0.0 }, Row::Fixed { acc: 0.0 }];
    c.bench_function("derivative_f64", |b| {
        b.iter(|| black_box(derivative(&coeffs, black_box(&s), &rows, [20.0, 20.0]).unwrap()))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
