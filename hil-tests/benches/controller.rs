//! Host-side speed of the whole emulated cab (Controller + board + bus + host decoding):
//! target ≥ 1 000× real time, i.e. a 10-minute shift in < 0.6 s of CPU.

use criterion::{criterion_group, criterion_main, Criterion};
use hil_tests::sitl::cycle::{self, CycleSetup};
use hil_tests::sitl::operator::lever_for;
use hil_tests::sitl::rig::Rig;
use std::hint::black_box;

fn tick(c: &mut Criterion) {
    // The hanging load (no bay): the rigid-rope tick.
    let setup = CycleSetup::trainee_cycle();
    let mut rig = Rig::new(setup.cfg, 1).unwrap();
    rig.power_up().unwrap();
    // Trolley and hoist moving: the full tick with both drives in motor mode.
    let cal = setup.cfg.levers;
    rig.hw.levers.set_demand(1, lever_for(&cal.trolley, -0.3));
    rig.hw.levers.set_demand(0, lever_for(&cal.hoist, -0.1));
    c.bench_function("whole cab tick (moving)", |b| b.iter(|| black_box(&mut rig).step()));
}

fn landed_tick(c: &mut Criterion) {
    // The spreader standing on the box (elastic rope, support contact).
    let setup = CycleSetup::default_cycle();
    let mut rig = Rig::new(setup.cfg, 1).unwrap();
    rig.power_up().unwrap();
    let cal = setup.cfg.levers;
    rig.hw.levers.set_demand(0, lever_for(&cal.hoist, -0.2));
    rig.run_until(60_000, |r| r.snap().landed && r.snap().slack).unwrap();
    rig.hw.levers.set_demand(0, 0.0);
    c.bench_function("whole cab tick (landed)", |b| b.iter(|| black_box(&mut rig).step()));
}

fn shift(_: &mut Criterion) {
    // The default cycle's bay, the box shuttled vessel → truck → vessel for 10 minutes.
    let setup = CycleSetup::shift(10.0);
    let timed = CycleSetup { time_controller: true, ..setup.clone() };
    // The machine's speed varies from run to run (shared host): five runs, all reported;
    // each also run with the Controller's ticks timed apart (their fences slow the loop a little).
    let mut cpu = Vec::new();
    let mut ctrl = Vec::new();
    let mut last = None;
    for _ in 0..5 {
        let (_, sum) = cycle::run(&setup, |_| {}).unwrap();
        let (_, t) = cycle::run(&timed, |_| {}).unwrap();
        cpu.push(sum.cpu_s());
        ctrl.push(t.controller_cpu_s().unwrap_or(f64::NAN));
        last = Some(sum);
    }
    let sum = last.unwrap();
    let sim = sum.ticks as f64 * 1e-3;
    let figures = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        let x = |c: f64| sim / c;
        format!(
            "{:.3} / {:.3} / {:.3} s = {:.0}× / {:.0}× / {:.0}× real time; median {:.2} µs per tick",
            v[0],
            v[2],
            v[4],
            x(v[0]),
            x(v[2]),
            x(v[4]),
            v[2] / sum.ticks as f64 * 1e6
        )
    };
    println!(
        "10-minute shift: {} ticks ({sim:.0} s simulated, {} moves); CPU over 5 runs min / median / max {} \
         (target ≥ 1000×, < 0.6 s); the Controller's ticks alone (timed apart) {}",
        sum.ticks,
        sum.moves.len(),
        figures(&mut cpu),
        figures(&mut ctrl)
    );
}

criterion_group!(benches, tick, landed_tick, shift);
criterion_main!(benches);
