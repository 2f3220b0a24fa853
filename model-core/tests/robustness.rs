//! Any input: inside the documented envelope the output is finite; outside it, a fault
//! flag. Never a panic, never a NaN in the state.

use model_core::{Faults, Inputs, Mode, Model, Params, Prescribed, State};
use proptest::prelude::*;

fn mode() -> impl Strategy<Value = Mode<f32>> {
    prop_oneof![
        (-2000.0f32..2000.0).prop_map(|n0| Mode::Motor { n0 }),
        Just(Mode::Braking),
        Just(Mode::Locked),
        (-2.0f32..2.0, -2.0f32..2.0, -1.0f32..1.0).prop_map(|(a0, a1, v)| Mode::Prescribed(Prescribed {
            acc_start: a0,
            acc_end: a1,
            pos_end: 10.0,
            vel_end: v
        })),
    ]
}

/// The envelope: rope 1.5–60 m, swing within ±1.0 rad, speeds a crane can reach.
fn envelope_state() -> impl Strategy<Value = State<f32>> {
    (
        (-12.0f32..62.0, -3.0f32..3.0, 0.0f32..300.0, -1.0f32..1.0),
        (1.5f32..60.0, -3.0f32..3.0, -1.0f32..1.0, -0.5f32..0.5, -1.0f32..1.0, -0.5f32..0.5),
    )
        .prop_map(|((x, xd, y, yd), (l, ld, p, pd, t, td))| {
            State::from_array([x, xd, y, yd, l, ld, p, pd, t, td])
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn inside_envelope_steps_are_finite_or_flagged(
        s in envelope_state(), h in mode(), t in mode(), g in mode(),
        wx in -40.0f32..40.0, wy in -40.0f32..40.0,
    ) {
        let mut m = Model::new(Params::default_crane(), s).unwrap();
        let inputs = Inputs { hoist: h, trolley: t, gantry: g, wind: [wx, wy] };
        for k in 0..50 {
            let r = m.step(&inputs);
            // Inside the envelope the first step is always taken: a model that rejects every
            // step must not pass.
            prop_assert!(k > 0 || r.is_ok(), "first step rejected: {:?}", r.err());
            match r {
                Ok(o) => {
                    prop_assert!(m.state().is_finite());
                    prop_assert!(o.tension.is_finite());
                }
                // Leaving the guard (e.g. a violent swing) is reported, the state kept.
                Err(f) => {
                    prop_assert!(!f.is_empty());
                    prop_assert!(m.state().is_finite());
                    prop_assert!(f.contains(Faults::ANGLE_OUT_OF_RANGE) || f.contains(Faults::ROPE_TOO_SHORT));
                }
            }
        }
    }

    #[test]
    fn any_bits_never_panic(raw in proptest::array::uniform10(any::<u32>()), n0 in any::<u32>(), w in any::<u32>()) {
        let s = State::from_array(raw.map(f32::from_bits));
        let mut m = Model::new(Params::default_crane(), s).unwrap();
        let inputs = Inputs {
            hoist: Mode::Motor { n0: f32::from_bits(n0) },
            trolley: Mode::Braking,
            gantry: Mode::Motor { n0: 100.0 },
            wind: [f32::from_bits(w), 0.0],
        };
        let before = *m.state();
        match m.step(&inputs) {
            Ok(_) => prop_assert!(m.state().is_finite()),
            Err(f) => {
                prop_assert!(!f.is_empty());
                prop_assert_eq!(m.faults(), f);
                // A rejected step leaves the state as it was (bit for bit, NaNs included).
                prop_assert_eq!(m.state().to_array().map(f32::to_bits), before.to_array().map(f32::to_bits));
            }
        }
    }
}

fn one(s: State<f64>, inputs: Inputs<f64>) -> Faults {
    let mut m = Model::new(Params::default_crane(), s).unwrap();
    m.step(&inputs).unwrap_err()
}

#[test]
fn each_guard_has_its_flag() {
    let rest = State::at_rest(0.0, 0.0, 20.0);
    assert_eq!(one(State::at_rest(0.0, 0.0, 0.5), Inputs::locked()), Faults::ROPE_TOO_SHORT);
    let mut s = rest;
    s.0[6] = 1.25;
    assert_eq!(one(s, Inputs::locked()), Faults::ANGLE_OUT_OF_RANGE);
    let mut s = rest;
    s.0[8] = -1.3;
    assert_eq!(one(s, Inputs::locked()), Faults::ANGLE_OUT_OF_RANGE);
    let nan_n0 = Inputs { trolley: Mode::Motor { n0: f64::NAN }, ..Inputs::locked() };
    assert_eq!(one(rest, nan_n0), Faults::NON_FINITE_INPUT);
    let inf_wind = Inputs { wind: [f64::INFINITY, 0.0], ..Inputs::locked() };
    assert_eq!(one(rest, inf_wind), Faults::NON_FINITE_INPUT);
    let mut s = rest;
    s.0[7] = f64::NAN;
    assert_eq!(one(s, Inputs::locked()), Faults::NON_FINITE_STATE);
    let mut s = rest;
    s.0[4] = f64::NAN;
    assert_eq!(one(s, Inputs::locked()), Faults::NON_FINITE_STATE);
}

#[test]
fn hoisting_into_the_guard_stops_with_a_fault() {
    let mut m = Model::new(Params::default_crane(), State::at_rest(0.0, 0.0, 3.0)).unwrap();
    let up = Inputs { hoist: Mode::Motor { n0: 1480.0 }, ..Inputs::locked() };
    let mut faulted = None;
    for k in 0..10_000 {
        if let Err(f) = m.step(&up) {
            faulted = Some((k, f));
            break;
        }
    }
    let (_, f) = faulted.expect("the 1 m guard must stop the hoist");
    assert_eq!(f, Faults::ROPE_TOO_SHORT);
    assert!(m.state().l() >= 1.0 && m.state().is_finite());
    assert_eq!(m.faults(), Faults::ROPE_TOO_SHORT);
    m.clear_faults();
    assert!(m.faults().is_empty());
}

#[test]
fn braking_locks_below_the_lock_speed() {
    let mut s = State::at_rest(0.0, 0.0, 20.0);
    s.0[1] = 1.3;
    let mut m = Model::new(Params::default_crane(), s).unwrap();
    let brake = Inputs { trolley: Mode::Braking, ..Inputs::locked() };
    let mut locked_at = None;
    for k in 0..20_000 {
        let o = m.step(&brake).unwrap();
        if o.modes.trolley == model_core::Effective::Locked {
            locked_at = Some(k);
            break;
        }
        assert!(m.state().xd() > -0.01, "a brake must not drive backwards");
    }
    let k = locked_at.expect("must lock");
    // 1.5x rated torque against ~55 t reflected: stops in about a second, not instantly.
    assert!(k > 200 && k < 5000, "locked after {k} ms");
    for _ in 0..1000 {
        m.step(&brake).unwrap();
        assert_eq!(m.state().xd(), 0.0);
    }
}

#[test]
fn prescribed_follows_the_given_trajectory() {
    let mut m = Model::new(Params::default_crane(), State::at_rest(0.0, 0.0, 20.0)).unwrap();
    let a = 0.4;
    for k in 0..2000u64 {
        let t1 = (k + 1) as f64 * 1e-3;
        let p = Prescribed { acc_start: a, acc_end: a, pos_end: 0.5 * a * t1 * t1, vel_end: a * t1 };
        m.step(&Inputs { trolley: Mode::Prescribed(p), ..Inputs::locked() }).unwrap();
    }
    assert!((m.state().x() - 0.8).abs() < 1e-12 && (m.state().xd() - 0.8).abs() < 1e-12);
    // The payload lags the prescribed acceleration: φ ≈ −atan(a/g) on average, negative.
    assert!(m.state().phi() < 0.0);
}
