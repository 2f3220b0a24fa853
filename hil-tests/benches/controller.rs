//! Host-side speed of the whole emulated cab (Controller + board + bus + host decoding):
//! target ≥ 1 000× real time, i.e. a 10-minute shift in < 0.6 s.

use criterion::{criterion_group, criterion_main, Criterion};
use hil_tests::sitl::cycle::{self, CycleSetup};
use hil_tests::sitl::operator::lever_for;
use hil_tests::sitl::rig::Rig;
use std::hint::black_box;
use std::time::Instant;

fn tick(c: &mut Criterion) {
    let setup = CycleSetup::default_cycle();
    let mut rig = Rig::new(setup.cfg, 1).unwrap();
    rig.power_up().unwrap();
    // Trolley and hoist moving: the full tick with both drives in motor mode.
    let cal = setup.cfg.levers;
    rig.hw.levers.set_demand(1, lever_for(&cal[1], -0.3));
    rig.hw.levers.set_demand(0, lever_for(&cal[0], -0.1));
    c.bench_function("whole cab tick (moving)", |b| b.iter(|| black_box(&mut rig).step()));
}

fn shift(_: &mut Criterion) {
    // Four default cycles back to back, cut at 10 minutes.
    let mut setup = CycleSetup::default_cycle();
    let one = setup.targets.clone();
    for _ in 0..3 {
        setup.targets.extend(one.iter().cloned());
    }
    setup.max_time = 600.0;
    let t = Instant::now();
    let (_, sum) = cycle::run(&setup, |_| {}).unwrap();
    let wall = t.elapsed().as_secs_f64();
    let sim = sum.ticks as f64 * 1e-3;
    println!(
        "10-minute shift: {} ticks ({sim:.0} s simulated) in {wall:.3} s wall = {:.0}× real time \
         ({:.2} µs per tick; target ≥ 1000×, < 0.6 s)",
        sum.ticks,
        sim / wall,
        wall / sum.ticks as f64 * 1e6
    );
}

criterion_group!(benches, tick, shift);
criterion_main!(benches);
