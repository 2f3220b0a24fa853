//! Steps the paper case N times in f32 or f64: a fixed workload for instruction counting
//! (`valgrind --tool=callgrind target/release/examples/steps f64 100000`).

use model_core::presets::paper_case;
use model_core::{Model, Real};

fn run<T: Real>(n: u64) -> f64 {
    let (p, s, i) = paper_case::<T>();
    let mut m = Model::new(p, s).unwrap();
    for _ in 0..n {
        m.step(&i).unwrap();
    }
    m.state().x().to_f64()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(30_000);
    let x = match args.get(1).map(String::as_str) {
        Some("f32") => run::<f32>(n),
        _ => run::<f64>(n),
    };
    println!("x after {n} steps: {x}");
}
