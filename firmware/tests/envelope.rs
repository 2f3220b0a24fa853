//! The safety envelope through the whole Controller: an assist (here sway control, the one
//! that acts with the lever at zero) stays inside the end zones, the stop window after the
//! lever's release and the permit of a lever used since the last stop. Each case is run
//! plain and assisted from the same state; the figures in the doc comments are this file's
//! own measurements (`cargo test -p firmware --test envelope -- --nocapture`).

mod common;

use common::Rig;
use firmware::AssistSet;
use firmware::Bay;
use firmware::{Config, Mechanism};
use model_core::{State, Support};
use protocol::{fault, CtrlMode};

const TROLLEY: Mechanism = Mechanism::Trolley;
const NONE: AssistSet = AssistSet::NONE;
const SWAY: AssistSet = AssistSet { sway: true, positioning: false, soft_landing: false };

/// The cab at rest at (x, 50 m, l) over the quay, Ready, the instructor switching `set` on.
fn rig(x: f32, l: f32, set: AssistSet) -> Rig {
    let mut bay = Bay::empty();
    bay.push_support(Support { x: [-20.0, 80.0], y: [-50.0, 350.0], top: 0.0, container: false }).unwrap();
    let cfg = Config { initial: State::at_rest(x, 50.0, l), bay, loaded: false, ..Config::default_crane() };
    let mut r = Rig::new(cfg).ready();
    let cmd = r.instructor();
    cmd.assists = set.bits();
    r.run(200);
    r
}

/// Full trolley speed towards the seaside end, the lever released `before` m before the stop
/// point (never, for a negative `before`); the largest x reached and whether the final
/// limit latched.
fn into_the_end(set: AssistSet, before: f32) -> (f32, bool) {
    let mut r = rig(30.0, 30.0, set);
    let stop = r.c.limits().trolley.stop_hi;
    r.lever(TROLLEY, 1.0);
    if before >= 0.0 {
        r.run_until(60_000, |s| s.model.x() >= stop - before).expect("reaches the release point");
        r.lever(TROLLEY, 0.0);
    }
    let mut x_max = f32::MIN;
    let mut final_limit = false;
    for _ in 0..40_000 {
        r.step();
        let s = r.c.snapshot();
        x_max = x_max.max(s.model.x());
        final_limit |= s.faults & fault::FINAL_LIMIT != 0;
    }
    (x_max, final_limit)
}

/// Sway control drove the trolley 0.84–0.91 m past the seaside stop point (61.0 m) into the
/// final limit (61.8 m) from these releases; plain, 0.065 m at most. Now the assisted trolley
/// stops no later than the plain drive running into the end does (0.065 m past: the slowdown
/// speed ramped down), at most 0.066 m past, and never reaches the final limit.
#[test]
fn sway_control_stops_at_the_end_where_the_plain_drive_stops() {
    let a = rig(30.0, 30.0, NONE).c.limits().trolley;
    // The plain drive with the lever held into the end: the slowdown speed's ramp-down,
    // v²/2a = 0.0625 m, plus what the trolley's speed lags its reference.
    let (plain_worst, _) = into_the_end(NONE, -1.0);
    println!("plain, lever held into the end: past the stop point {:.4} m", plain_worst - a.stop_hi);
    assert!((plain_worst - a.stop_hi - a.slowdown_speed.powi(2) / (2.0 * a.ramp)).abs() < 0.005);
    for before in [4.5, 3.0, 0.3, 0.0] {
        let (plain, plain_final) = into_the_end(NONE, before);
        let (sway, sway_final) = into_the_end(SWAY, before);
        println!(
            "released {before} m before the stop point: past it plain {:.3} m, sway control {:.3} m",
            plain - a.stop_hi,
            sway - a.stop_hi
        );
        assert!(!plain_final && !sway_final, "final limit latched, released {before} m before");
        // The references are held to the same band; the trolley's speed lags its reference by
        // the slip under the load's pull, which differs with the swing (0.7 mm here).
        assert!(sway <= plain_worst + 0.002, "released {before} m before: {sway} m");
        assert!(sway < a.final_hi);
    }
}

/// Released at full speed in free travel: how far the trolley runs on, and when the brake
/// sets. Sway control ran on 4.66 / 5.47 / 6.09 m for 10–11.6 s at 10 / 20 / 30 m rope with
/// nothing bounding it (plain 1.84 m, 2.8 s). Now it stays inside the stop window fixed at
/// the release: the plain stopping distance v²/2a plus a ZVD-shaped stop's v·T/2 plus half
/// the swing found, in the plain stopping time plus one period T; then the brake sets on its
/// schedule.
#[test]
fn with_the_lever_released_sway_control_stops_within_its_window_then_the_brake_sets() {
    for l in [10.0f32, 20.0, 30.0] {
        for set in [NONE, SWAY] {
            let mut r = rig(5.0, l, set);
            let lim = *r.c.limits();
            r.lever(TROLLEY, 1.0);
            r.run(12_000);
            r.lever(TROLLEY, 0.0);
            // The window is fixed once the lever's slew has taken it below the use threshold.
            let mut window = None;
            let x0 = r.c.snapshot().model.x();
            let (mut x_max, mut brake_at) = (f32::MIN, None);
            for k in 0..40_000u32 {
                r.step();
                let s = *r.c.snapshot();
                window = window.or(r.c.envelope().window(TROLLEY));
                x_max = x_max.max(s.model.x());
                if brake_at.is_none() && !s.brake_open.trolley {
                    brake_at = Some(k);
                }
            }
            let brake_at = brake_at.expect("the brake sets") as f32 * 1e-3;
            let period = core::f32::consts::TAU * (l / lim.g).sqrt();
            println!(
                "rope {l} m, sway {}: runs on {:.2} m, brake set after {brake_at:.2} s",
                set.sway,
                x_max - x0
            );
            if set.sway {
                let w = window.expect("sway control finished the stop in a window");
                assert!(x_max <= w.hi + 0.005, "rope {l}: {x_max} beyond the window's {}", w.hi);
                let v = lim.trolley.v_max;
                let bound = v * v / (2.0 * lim.trolley.ramp) + v * period / 2.0 + 0.1;
                assert!(x_max - x0 <= bound, "rope {l}: ran on {} m, bound {bound}", x_max - x0);
                let t = v / lim.trolley.ramp + period + lim.brake_set_ticks as f32 * 1e-3 + 0.5;
                assert!(brake_at <= t, "rope {l}: brake after {brake_at} s, bound {t}");
            } else {
                assert!(x_max - x0 < 1.9 && brake_at < 3.0, "plain: {} m, {brake_at} s", x_max - x0);
            }
        }
    }
}

/// A swinging load (an e-stop at full speed on a 20 m rope), reset with the levers at zero:
/// sway control does not move the trolley until its lever is used. Then a 0.3 s tap at 20 %:
/// the trolley went on 4.94 m at up to 0.91 m/s with the lever at zero (plain 0.007 m). Now
/// it damps the swing it finds at no more than the tap's speed (0.074 m/s, plain 0.066) and
/// within its window (0.27 m), then the brake sets.
#[test]
fn after_an_estop_sway_control_waits_for_the_lever_and_a_tap_is_no_licence_to_travel() {
    let mut plain = None;
    for set in [NONE, SWAY] {
        let mut r = rig(10.0, 20.0, set);
        r.lever(TROLLEY, 1.0);
        r.run(10_000);
        r.c.io_mut().estop.0.level = false;
        r.run(50);
        r.c.io_mut().estop.0.level = true;
        r.lever(TROLLEY, 0.0);
        let mut swing = 0.0f32;
        for _ in 0..3000 {
            r.step();
            swing = swing.max(r.c.snapshot().model.phi().abs());
        }
        assert_eq!(r.c.snapshot().mode, CtrlMode::EStop);
        assert!(swing > 0.02, "a swinging load: {swing} rad");
        r.instructor().reset = true;
        r.run_until(2000, |s| s.mode == CtrlMode::Ready).expect("reset");
        r.instructor().reset = false;
        let x0 = r.c.snapshot().model.x();
        r.run(10_000);
        let still = (r.c.snapshot().model.x() - x0).abs();
        assert!(still < 1e-4, "sway {}: moved {still} m with the lever never used", set.sway);
        // The tap, and 30 s with the lever at zero.
        r.lever(TROLLEY, 0.2);
        r.run(300);
        r.lever(TROLLEY, 0.0);
        let x1 = r.c.snapshot().model.x();
        let (mut v_max, mut x_far) = (0.0f32, 0.0f32);
        for _ in 0..30_000 {
            r.step();
            let s = r.c.snapshot();
            v_max = v_max.max(s.model.xd().abs());
            x_far = x_far.max((s.model.x() - x1).abs());
        }
        println!(
            "sway {}: after the tap up to {v_max:.3} m/s and {x_far:.3} m with the lever at zero",
            set.sway
        );
        assert!(
            r.c.snapshot().model.xd().abs() < 1e-3 && !r.c.snapshot().brake_open.trolley,
            "stopped, braked"
        );
        match plain {
            None => plain = Some(v_max),
            Some(v_plain) => {
                // No faster than the plain drive's own run-out from the tap (the reference is
                // capped at its value at the release; the trolley's speed exceeds it by the
                // load's pull), and within the window: half the swing and the tap's run.
                assert!(v_max <= v_plain + 0.01, "{v_max} m/s, plain {v_plain}");
                assert!(x_far < 0.5, "travelled {x_far} m after the tap");
            }
        }
    }
}
