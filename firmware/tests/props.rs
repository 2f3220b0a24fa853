//! Bad input never panics and outputs stay inside their limits.

mod common;

use common::Rig;
use firmware::{Axes, Config, Limits, Mechanism, TICK_S};
use firmware::{Axis, AxisConfig};
use firmware::{CylInputs, Cylinder, Limiter};
use proptest::prelude::*;
use protocol::Frame;

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn lever_output_is_bounded_for_any_samples_and_calibration(
        raw in proptest::collection::vec(any::<u16>(), 1..400),
        min in any::<u16>(), zero in any::<u16>(), max in any::<u16>(),
        deadband in any::<f32>(), expo in any::<f32>(), notches in any::<u8>(), slew in any::<f32>(),
    ) {
        let cfg = AxisConfig {
            raw_min: min, raw_zero: zero, raw_max: max, deadband, expo, notches,
            slew_per_tick: slew, ..AxisConfig::default()
        };
        let mut a = Axis::new(cfg);
        let mut prev = 0.0f32;
        for r in raw {
            let v = a.update(r);
            prop_assert!(v.is_finite() && (-1.0..=1.0).contains(&v));
            if a.fault().is_none() && slew.is_finite() && slew > 0.0 {
                prop_assert!((v - prev).abs() <= slew.clamp(1e-4, 2.0) * 1.0001 + 1e-6);
            }
            prev = v;
        }
    }

    #[test]
    fn cylinder_command_respects_stroke_velocity_and_acceleration_for_any_cue(
        targets in proptest::collection::vec(prop_oneof![
            any::<f32>(),
            -0.2f32..0.2,
            Just(0.05f32), Just(-0.05f32), Just(f32::NAN), Just(f32::INFINITY),
        ], 1..600),
        hold in proptest::collection::vec(any::<bool>(), 600),
    ) {
        let l = Limits::default().cylinder;
        let mut c = Cylinder::new(l);
        let mut prev_v = 0.0f32;
        for (k, t) in targets.iter().enumerate() {
            let fb = c.cmd();
            let o = c.step(&CylInputs {
                target: *t, feedback: fb, ready: true, end_switch: false, estop_open: false,
                shutdown: false, hold_neutral: hold.get(k / 50).copied().unwrap_or(false), reset: false, key: true,
            });
            prop_assert!(o.cmd.abs() <= l.stroke);
            prop_assert!(c.vel().abs() <= l.v_max + 1e-6, "v {}", c.vel());
            prop_assert!((c.vel() - prev_v).abs() <= l.a_max * TICK_S * 1.001 + 1e-7);
            prev_v = c.vel();
        }
    }

    #[test]
    fn limiter_never_passes_a_target_inside_the_stroke(
        t1 in -0.05f32..0.05, t2 in -0.05f32..0.05, switch in 0usize..400,
    ) {
        let l = Limits::default().cylinder;
        let mut s = Limiter::default();
        for k in 0..1500 {
            let t = if k < switch { t1 } else { t2 };
            s.step(t, l.v_max, l.a_max);
            prop_assert!(s.pos.abs() <= 0.05 + 1e-6);
        }
        prop_assert!((s.pos - t2).abs() < 1e-4);
    }

    #[test]
    fn controller_survives_garbage_frames_and_inputs_and_stays_in_limits(
        frames in proptest::collection::vec((0u16..0x800, 0u8..=15, any::<[u8; 8]>()), 0..200),
        levers in proptest::collection::vec(any::<[u16; 3]>(), 1..40),
        pins in proptest::collection::vec(any::<u8>(), 1..40),
        feedback in proptest::collection::vec(any::<f32>(), 1..40),
    ) {
        let mut r = Rig::new(Config::default_crane());
        let lim = *r.c.limits();
        let mut fr = frames.into_iter();
        for k in 0..2000usize {
            if k % 10 == 0 {
                for (id, len, data) in fr.by_ref().take(3) {
                    // len up to 15: an out-of-range length must be harmless too.
                    r.send(Frame { id, len, data });
                }
                r.c.io_mut().adc.0 = Axes::from_array(levers[(k / 10) % levers.len()]);
                let p = pins[(k / 10) % pins.len()];
                let io = r.c.io_mut();
                io.estop.0.level = p & 1 != 0;
                io.reset.0.level = p & 2 != 0;
                io.key.0.level = p & 4 != 0;
                io.servo_ready.0.level = p & 8 != 0;
                io.end_switch.0.level = p & 16 != 0;
            }
            r.step();
            r.c.io_mut().feedback.0 = feedback[k % feedback.len()];
            let s = r.c.snapshot();
            prop_assert!(s.cylinder.cmd.abs() <= lim.cylinder.full_stroke);
            let caps = Axes::new(lim.hoist_v_empty, lim.trolley.v_max, lim.gantry.v_max);
            let n0 = Axes::new(lim.hoist.n0_max, lim.trolley.n0_max, lim.gantry.n0_max);
            for m in Mechanism::ALL {
                prop_assert!(s.v_ref[m].abs() <= caps[m] + 1e-6);
                prop_assert!(s.n0[m].abs() <= n0[m]);
                prop_assert!(s.levers[m].abs() <= 1.0);
            }
            prop_assert!(s.model.is_finite());
        }
    }
}
