//! The assists through the whole Controller, switched on by the instructor's frame: each
//! against the same run without it, so a Controller that computes an assist and does not
//! use it (or uses the other axis's) fails here.

mod common;

use common::Rig;
use firmware::AssistSet;
use firmware::Bay;
use firmware::Config;
use firmware::Mechanism;
use model_core::{State, Support};

const HOIST: Mechanism = Mechanism::Hoist;
const TROLLEY: Mechanism = Mechanism::Trolley;
const GANTRY: Mechanism = Mechanism::Gantry;

const NONE: AssistSet = AssistSet::NONE;

/// The cab at rest at (x, y, l) over the quay, the given extra supports and targets, Ready,
/// with the instructor switching `set` on.
fn rig(start: [f32; 3], supports: &[Support<f32>], targets: &[[f32; 2]], set: AssistSet) -> Rig {
    let mut bay = Bay::empty();
    bay.push_support(Support { x: [-20.0, 80.0], y: [-50.0, 350.0], top: 0.0, container: false }).unwrap();
    for s in supports {
        bay.push_support(*s).unwrap();
    }
    for t in targets {
        bay.push_target(*t).unwrap();
    }
    let cfg = Config {
        initial: State::at_rest(start[0], start[1], start[2]),
        bay,
        loaded: false,
        ..Config::default_crane()
    };
    let mut r = Rig::new(cfg).ready();
    let cmd = r.instructor();
    cmd.assists = set.bits();
    r.run(200);
    r
}

/// Largest rope angle once the trolley has stopped, after a 12 s full-speed run on a 30 m
/// rope and 30 s with the lever at zero.
fn residual_swing(set: AssistSet) -> f32 {
    let mut r = rig([10.0, 50.0, 30.0], &[], &[], set);
    r.lever(TROLLEY, 1.0);
    r.run(12_000);
    assert!(r.c.snapshot().model.xd() > 1.3, "full speed");
    r.lever(TROLLEY, 0.0);
    r.run_until(30_000, |s| s.model.xd().abs() < 0.005).expect("the trolley stops");
    let mut worst = 0.0f32;
    for _ in 0..10_000 {
        r.step();
        let st = r.c.snapshot().model;
        assert!(st.xd().abs() < 0.005, "the trolley moves again: {} m/s", st.xd());
        worst = worst.max(st.phi().abs());
    }
    worst
}

#[test]
fn sway_control_leaves_no_residual_swing_after_a_full_speed_run() {
    let plain = residual_swing(NONE);
    let sway = residual_swing(AssistSet { sway: true, ..NONE });
    // The plain ramp's stop leaves a swing of a few hundredths of a radian.
    assert!(plain > 0.02, "without sway control {plain} rad");
    assert!(sway < 0.005, "with sway control {sway} rad");
}

#[test]
fn positioning_stops_the_load_over_the_target_on_both_axes_and_holds_it_there_landed() {
    let target = [45.0, 50.0];
    let set = AssistSet { sway: true, positioning: true, soft_landing: false };
    let mut r = rig([38.0, 47.0, 16.0], &[], &[target], set);
    r.lever(TROLLEY, 1.0);
    r.lever(GANTRY, 1.0);
    r.run(40_000);
    let s = *r.c.snapshot();
    for (k, m) in [TROLLEY, GANTRY].into_iter().enumerate() {
        let off = s.payload[k] - target[k];
        assert!(off.abs() < 0.03, "{m:?}: the load is {off} m off the target, levers held");
        let a = r.c.travel_assists()[k];
        assert!(a.engaged(), "{m:?}: positioning engaged");
        // What the target display shows is where the load hangs.
        assert!((a.error() - off).abs() < 0.005, "{m:?}: error {} m, the load {off} m off", a.error());
    }
    assert!(s.model.xd().abs() < 0.005 && s.model.yd().abs() < 0.005, "stopped: {:?}", s.model);
    // Lowered onto the quay with the travel levers still held: the axes hold still.
    r.lever(HOIST, -1.0);
    r.run_until(30_000, |s| s.landed && s.slack).expect("lands");
    let at = r.c.snapshot().model;
    for _ in 0..3000 {
        r.step();
        let st = r.c.snapshot().model;
        assert!(st.xd().abs() < 0.002 && st.yd().abs() < 0.002, "a landed, engaged axis moves: {st:?}");
    }
    let st = r.c.snapshot().model;
    assert!((st.x() - at.x()).abs() < 0.005 && (st.y() - at.y()).abs() < 0.005);
    // Without positioning the same levers carry the load past the target.
    let mut r = rig([38.0, 47.0, 16.0], &[], &[target], AssistSet { positioning: false, ..set });
    r.lever(TROLLEY, 1.0);
    r.lever(GANTRY, 1.0);
    r.run(15_000);
    let s = r.c.snapshot();
    assert!(s.payload[0] > target[0] + 5.0 && s.payload[1] > target[1] + 1.0, "{:?}", s.payload);
}

/// The first touch-down's speed, lowering at full lever from 10 m over a hatch cover.
fn touchdown(set: AssistSet) -> f32 {
    let hatch = Support { x: [30.0, 60.0], y: [20.0, 80.0], top: 10.0, container: false };
    let mut r = rig([38.0, 50.0, 10.0], &[hatch], &[], set);
    r.lever(HOIST, -1.0);
    for _ in 0..60_000 {
        r.step();
        let c = r.c.model().contact();
        if c.touchdowns > 0 {
            return c.touchdown_speed;
        }
    }
    panic!("the spreader never lands");
}

#[test]
fn soft_landing_touches_down_slowly_with_the_hoist_lever_at_full_down() {
    let plain = touchdown(NONE);
    let soft = touchdown(AssistSet { soft_landing: true, ..NONE });
    assert!(plain > 0.5, "without soft landing {plain} m/s");
    assert!(soft <= 0.15, "with soft landing {soft} m/s");
    // At the landing speed, not slower: the cap is the load's descent, counted once.
    assert!(soft >= 0.1, "with soft landing {soft} m/s");
}

/// Lowering at full lever, the carried box swinging 3 m either way of a point 3 m beside a
/// truck chassis as wide as the box (bed 1.5 m): the touch-down speed, and whether the box
/// struck a side on the way down.
fn onto_a_box_wide_chassis(set: AssistSet) -> (f32, bool) {
    let chassis = Support { x: [3.781, 6.219], y: [43.904, 56.096], top: 1.5, container: false };
    let mut bay = Bay::empty();
    bay.push_support(Support { x: [-20.0, 80.0], y: [-50.0, 350.0], top: 0.0, container: false }).unwrap();
    bay.push_support(chassis).unwrap();
    let phi = -(3.0f32 / 16.0).asin();
    let cfg = Config {
        initial: State::from_array([8.0, 0.0, 50.0, 0.0, 16.0, 0.0, phi, 0.0, 0.0, 0.0]),
        bay,
        loaded: true,
        ..Config::default_crane()
    };
    let mut r = Rig::new(cfg).ready();
    let cmd = r.instructor();
    cmd.assists = set.bits();
    r.run(200);
    r.lever(HOIST, -1.0);
    let mut struck = false;
    for _ in 0..120_000 {
        r.step();
        let c = r.c.model().contact();
        struck |= c.collision;
        if c.touchdowns > 0 {
            return (c.touchdown_speed, struck);
        }
    }
    panic!("never lands");
}

/// Soft landing capped the rope's speed, and the swing added its own descent to the load's
/// (0.199 m/s). It takes the swing's descent off the rope's now: 0.073 m/s (the box still
/// strikes the chassis's side while it swings, which no hoist speed avoids; plain 1.63 m/s).
#[test]
fn soft_landing_looks_where_the_swinging_box_can_be() {
    let (plain, plain_hit) = onto_a_box_wide_chassis(NONE);
    let (soft, soft_hit) = onto_a_box_wide_chassis(AssistSet { soft_landing: true, ..NONE });
    println!(
        "box-wide chassis: plain {plain:.3} m/s struck {plain_hit}, soft {soft:.3} m/s struck {soft_hit}"
    );
    assert!(soft <= 0.15, "soft landing touched down at {soft} m/s");
}

/// The box carried towards a box-wide chassis (bed 1.5 m) at full trolley lever, lowered at
/// full lever on the way, the trolley lever released over the chassis: the touch-down speed.
fn lowered_on_the_way_to_a_chassis(set: AssistSet) -> f32 {
    let chassis = Support { x: [3.781, 6.219], y: [43.904, 56.096], top: 1.5, container: false };
    let mut bay = Bay::empty();
    bay.push_support(Support { x: [-20.0, 80.0], y: [-50.0, 350.0], top: 0.0, container: false }).unwrap();
    bay.push_support(chassis).unwrap();
    let cfg =
        Config { initial: State::at_rest(12.0, 50.0, 24.0), bay, loaded: true, ..Config::default_crane() };
    let mut r = Rig::new(cfg).ready();
    r.instructor().assists = AssistSet { soft_landing: set.soft_landing, ..NONE }.bits();
    r.run(200);
    r.lever(TROLLEY, -1.0);
    r.lever(HOIST, -1.0);
    for _ in 0..60_000 {
        r.step();
        if r.c.snapshot().model.x() <= 5.0 {
            r.lever(TROLLEY, 0.0);
        }
        let c = r.c.model().contact();
        if c.touchdowns > 0 {
            return c.touchdown_speed;
        }
    }
    panic!("never lands");
}

/// Soft landing probed under the box's footprint only: the box, swinging ahead as the
/// trolley stopped, came over the chassis low and fast (0.49 m/s). With the footprint widened
/// by the swing amplitude: 0.118 m/s.
#[test]
fn soft_landing_sees_a_support_the_box_swings_over() {
    let plain = lowered_on_the_way_to_a_chassis(NONE);
    let soft = lowered_on_the_way_to_a_chassis(AssistSet { soft_landing: true, ..NONE });
    println!("lowered on the way to a chassis: plain {plain:.3} m/s, soft {soft:.3} m/s");
    assert!(plain > 0.5, "{plain}");
    assert!(soft <= 0.15, "soft landing touched down at {soft} m/s");
}
