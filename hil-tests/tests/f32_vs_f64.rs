//! The firmware's f32 trajectory against an f64 model run on the same drive references, over
//! the whole default ship-to-shore cycle.

use hil_tests::sitl::compare::Shadow;
use hil_tests::sitl::cycle::{self, CycleSetup};
use std::cell::RefCell;

#[test]
fn f32_controller_tracks_the_f64_model_over_the_default_cycle() {
    let setup = CycleSetup::default_cycle();
    let shadow = RefCell::new(Shadow::for_config(&setup.cfg).unwrap());
    let (_, sum) = cycle::run(&setup, |rig| shadow.borrow_mut().follow(rig.snap())).unwrap();
    assert!(sum.completed);
    let sh = shadow.into_inner();
    let d = sh.div;
    eprintln!(
        "f32 vs f64 over {} steps: positions {:.2e} m (tick {}), angles {:.2e} rad (tick {})",
        d.steps, d.pos, d.pos_tick, d.angle, d.angle_tick
    );
    assert_eq!(d.steps, sum.ticks, "every tick compared");
    assert_eq!(sh.faults, 0);
    assert!(d.pos < 1e-3, "positions differ by {} m at tick {}", d.pos, d.pos_tick);
    assert!(d.angle < 1e-4, "angles differ by {} rad at tick {}", d.angle, d.angle_tick);
}
