//! Landing contact (docs/CONTACT.md): touch-down, slack rope, lift-off, collisions, load
//! changes. f64 unless said; the f32 path is the same code.

use model_core::{Inputs, Layout, LoadError, Mode, Model, Params, Real, State, Support};

const G: f64 = 9.81;
const H: f64 = 34.0;

fn quay<T: Real>() -> Support<T> {
    let f = T::from_f64;
    Support { x: [f(-20.0), f(80.0)], y: [f(-50.0), f(350.0)], top: f(0.0), container: false }
}

fn boxed<T: Real>(x: [f64; 2], y: [f64; 2], top: f64, container: bool) -> Support<T> {
    let f = T::from_f64;
    Support { x: [f(x[0]), f(x[1])], y: [f(y[0]), f(y[1])], top: f(top), container }
}

fn layout<T: Real>(boxes: &[Support<T>]) -> Layout<T> {
    let mut l = Layout::empty();
    for b in boxes {
        l.push(*b).unwrap();
    }
    l
}

/// Rope length that hangs the loaded payload's bottom `clear` above height `top`.
fn rope_for(p: &Params, top: f64, clear: f64, loaded: bool) -> f64 {
    let bottom = p.contact.spreader_height + if loaded { p.payload.height } else { 0.0 };
    H - (top + clear + bottom)
}

fn hoist_rpm(p: &Params, up_speed: f64) -> f64 {
    up_speed * p.hoist.kappa()
}

fn locked_but_hoist(hoist: Mode<f64>) -> Inputs<f64> {
    Inputs { hoist, ..Inputs::locked() }
}

/// Payload mechanical energy plus the elastic energies of the contact model [J].
fn energy(m: &Model<f64>, drum_mass: f64) -> f64 {
    let p = m.params();
    let c = m.coefficients();
    let mass = c.m;
    let pos = m.payload_position();
    let v = m.payload_velocity();
    let s = m.state();
    let mut e = 0.5 * mass * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) + mass * G * pos[2];
    e += 0.5 * drum_mass * s.ld() * s.ld();
    let contact = m.contact();
    if contact.elastic {
        let k = p.contact.rope_ea / s.l();
        let d = ((pos[0] - s.x()).powi(2) + (pos[1] - s.y()).powi(2) + (pos[2] - H).powi(2)).sqrt();
        let stretch = (d - (s.l() - mass * G / k)).max(0.0);
        e += 0.5 * k * stretch * stretch;
        if let Some(cl) = contact.clearance {
            let pen = (-cl).max(0.0);
            e += 0.5 * c.contact.k_support * pen * pen;
        }
    }
    e
}

#[test]
fn a_dropped_load_settles_without_penetration_or_energy_gain() {
    // Hoist brake failure: no motor torque (k = 0), lossless drive, no resistance, no wind;
    // the load falls 0.1 m onto the quay, the free drum keeps paying out rope.
    let mut p = Params::default_crane();
    p.hoist.k = 0.0;
    p.hoist.efficiency = 1.0;
    p.environment.wind_factor = 0.0;
    let l0 = rope_for(&p, 0.0, 0.1, true);
    let mut m = Model::<f64>::new(p, State::at_rest(0.0, 0.0, l0)).unwrap();
    m.set_layout(layout(&[quay()]));
    let drum = m.coefficients().rotor_mass[2];
    let input = locked_but_hoist(Mode::Motor { n0: 0.0 });
    let mut e_touch = None;
    let mut worst_gain: f64 = 0.0;
    let mut max_pen: f64 = 0.0;
    let mut speed_at_touch = 0.0;
    for _ in 0..4000 {
        m.step(&input).unwrap();
        let c = *m.contact();
        if c.elastic {
            let e = energy(&m, drum);
            match e_touch {
                None => {
                    e_touch = Some(e);
                    speed_at_touch = c.touchdown_speed;
                }
                Some(prev) => worst_gain = worst_gain.max(e - prev),
            }
            // Energy may only go down from here: track the running minimum.
            e_touch = Some(e_touch.unwrap().min(e));
            max_pen = max_pen.max(-c.clearance.unwrap());
        }
    }
    let c = *m.contact();
    let v = m.payload_velocity();
    println!(
        "touch-down {speed_at_touch:.3} m/s, max penetration {:.2} mm, worst energy gain {worst_gain:.3e} J",
        max_pen * 1e3
    );
    assert!(speed_at_touch > 0.5, "the load fell: {speed_at_touch}");
    assert!(c.landed && c.slack, "standing on the quay, rope slack: {c:?}");
    assert!(max_pen < 0.005, "penetration {max_pen} m");
    // Settled: static set of the support g/ω² = 0.44 mm, payload at rest.
    let set = G / (p.contact.support_frequency * p.contact.support_frequency);
    assert!((-c.clearance.unwrap() - set).abs() < 1e-4, "{:?}", c.clearance);
    assert!(v.iter().all(|v| v.abs() < 1e-4), "{v:?}");
    assert!((c.normal_force / (m.coefficients().m * G) - 1.0).abs() < 1e-3);
    // No energy gain: 1 J against the ~2.5e4 J the fall released (f64 rounding of ~1e6 J).
    assert!(worst_gain < 1.0, "energy rose by {worst_gain} J");
    assert_eq!(c.touchdowns, 1, "no bounce");
}

#[test]
fn lowering_onto_the_quay_slackens_the_rope_and_hoisting_lifts_off_physically() {
    let p = Params::default_crane();
    let l0 = rope_for(&p, 0.0, 0.5, true);
    let mut m = Model::<f64>::new(p, State::at_rest(10.0, 50.0, l0)).unwrap();
    m.set_layout(layout(&[quay()]));
    let mass = m.coefficients().m;
    // Lower at 0.3 m/s until 5 cm of slack rope are out (the mg/k stretch is ~3.8 cm).
    let lower = locked_but_hoist(Mode::Motor { n0: hoist_rpm(&p, -0.3) });
    let mut t = 0;
    let mut rope_speed = 0.0;
    while !m.contact().landed {
        rope_speed = m.state().ld();
        m.step(&lower).unwrap();
        t += 1;
        assert!(t < 10_000, "never landed: {:?}", m.contact());
    }
    // The payload hangs still on the rope: it touches down at the rope's speed.
    let c = *m.contact();
    assert!((c.touchdown_speed / rope_speed - 1.0).abs() < 0.02, "{} vs {rope_speed}", c.touchdown_speed);
    while m.state().l() < l0 + 0.5 + 0.088 {
        m.step(&lower).unwrap();
    }
    // Stop the drum; the rope stays slack and carries exactly nothing.
    let hold = locked_but_hoist(Mode::Braking);
    for _ in 0..2000 {
        let o = m.step(&hold).unwrap();
        assert_eq!(o.tension, 0.0);
    }
    assert!(m.contact().slack && m.contact().landed);
    assert!((m.contact().normal_force / (mass * G) - 1.0).abs() < 1e-3);

    // Hoist at 0.3 m/s: the rope takes up, the tension builds, the load lifts off.
    let up = 0.3;
    let hoist = locked_but_hoist(Mode::Motor { n0: hoist_rpm(&p, up) });
    let mut peak: f64 = 0.0;
    let mut lifted_at = None;
    for k in 0..20_000 {
        let o = m.step(&hoist).unwrap();
        peak = peak.max(o.tension);
        if lifted_at.is_none() && !m.contact().landed && m.contact().touchdowns == 1 && o.tension > 0.0 {
            lifted_at = Some(k);
        }
        if !m.contact().elastic {
            break;
        }
    }
    assert!(lifted_at.is_some(), "never lifted off");
    assert!(!m.contact().elastic, "back on the rigid rope above the release height");
    // Load factor: above 1 (the load starts from rest behind a moving rope end) and at most
    // the stiff-drive bound 1 + v ω / g, ω = √(k/m) of the rope (the motor's slope softens it).
    let l = m.state().l();
    let omega = (p.contact.rope_ea / l / mass).sqrt();
    let bound = 1.0 + up * omega / G;
    let factor = peak / (mass * G);
    println!("lift-off load factor {factor:.3} (stiff-drive bound {bound:.3})");
    assert!(factor > 1.05 && factor <= bound, "{factor} vs {bound}");
    // The rigid model continues where the elastic one left: position continuous.
    let pos = m.payload_position();
    assert!(pos[2] - p.contact.spreader_height - p.payload.height > p.contact.release_height);
}

#[test]
fn a_landed_box_does_not_slide_and_the_swing_stops() {
    // Land with the load swinging along X (φ0 = 0.05 rad): friction holds it where it landed.
    let p = Params::default_crane();
    let l0 = rope_for(&p, 0.0, 0.3, true);
    let mut s = State::at_rest(0.0, 0.0, l0);
    s.0[6] = 0.05;
    let mut m = Model::<f64>::new(p, s).unwrap();
    m.set_layout(layout(&[quay()]));
    let lower = locked_but_hoist(Mode::Motor { n0: hoist_rpm(&p, -0.4) });
    while !m.contact().landed {
        m.step(&lower).unwrap();
    }
    let at = m.payload_position();
    for _ in 0..200 {
        m.step(&lower).unwrap();
    }
    let hold = locked_but_hoist(Mode::Braking);
    for _ in 0..3000 {
        m.step(&hold).unwrap();
    }
    let end = m.payload_position();
    let slide = ((end[0] - at[0]).powi(2) + (end[1] - at[1]).powi(2)).sqrt();
    let v = m.payload_velocity();
    assert!(slide < 0.01, "slid {slide} m");
    assert!(v.iter().all(|v| v.abs() < 1e-3), "{v:?}");
    assert!(m.state().phid().abs() < 1e-6, "the rope angle stops changing: {}", m.state().phid());
}

#[test]
fn a_hard_landing_at_full_lowering_speed_stays_within_5_mm() {
    for speed in [0.5, 1.0] {
        let p = Params::default_crane();
        let l0 = rope_for(&p, 0.0, 0.5, true);
        let mut m = Model::<f32>::new(p, State::at_rest(0.0, 0.0, l0 as f32)).unwrap();
        m.set_layout(layout(&[quay()]));
        let lower = Inputs { hoist: Mode::Motor { n0: hoist_rpm(&p, -speed) as f32 }, ..Inputs::locked() };
        let mut max_pen: f32 = 0.0;
        for _ in 0..5000 {
            m.step(&lower).unwrap();
            if let Some(c) = m.contact().clearance {
                max_pen = max_pen.max(-c);
            }
        }
        let c = m.contact();
        println!("f32 landing at {:.2} m/s: max penetration {:.2} mm", c.touchdown_speed, max_pen * 1e3);
        assert!(c.touchdown_speed > 0.8 * speed as f32);
        assert!(max_pen < 0.005, "{max_pen}");
        assert!(c.landed && c.slack);
    }
}

#[test]
fn the_side_of_a_stack_is_a_collision_not_a_landing() {
    // A stack 2 containers high (top 5.2 m) beside the load, whose bottom hangs at 3 m.
    let p = Params::default_crane();
    let l0 = rope_for(&p, 0.0, 3.0, true);
    let mut m = Model::<f64>::new(p, State::at_rest(0.0, 0.0, l0)).unwrap();
    m.set_layout(layout(&[quay(), boxed([5.0, 7.5], [-6.1, 6.1], 5.2, true)]));
    let travel = Inputs { trolley: Mode::Motor { n0: 600.0 }, ..Inputs::locked() };
    let mut hit = None;
    for k in 0..20_000 {
        m.step(&travel).unwrap();
        if m.contact().collision {
            hit = Some(k);
            break;
        }
    }
    let pos = m.payload_position();
    assert!(hit.is_some(), "no collision reported");
    assert!(!m.contact().landed && !m.contact().elastic);
    // Reported when the footprint's edge (half width 1.219 m) reaches the stack at x = 5.
    assert!((pos[0] + p.payload.width / 2.0 - 5.0).abs() < 0.01, "at x = {}", pos[0]);
}

#[test]
fn the_spreader_locks_onto_a_landed_container_and_sets_it_down_elsewhere() {
    let p = Params::default_crane();
    // A container on the quay at x = 0; the empty spreader hangs 0.4 m above its top.
    let top = p.payload.height;
    let l0 = rope_for(&p, top, 0.4, false);
    let lay = layout(&[quay(), boxed([-1.219, 1.219], [-6.096, 6.096], top, true)]);
    let mut m = Model::<f64>::new(p, State::at_rest(0.0, 0.0, l0)).unwrap();
    m.set_layout(lay);
    assert_eq!(m.attach(), Err(LoadError::AlreadyLoaded), "the default payload is loaded");
    assert_eq!(m.detach(), Err(LoadError::NotLanded));
    m.set_load(false);
    m.set_state(State::at_rest(0.0, 0.0, l0));
    assert!(!m.loaded());
    assert_eq!(m.attach(), Err(LoadError::NotLanded), "hanging");
    let lower = locked_but_hoist(Mode::Motor { n0: hoist_rpm(&p, -0.3) });
    while !m.contact().landed {
        m.step(&lower).unwrap();
    }
    for _ in 0..300 {
        m.step(&locked_but_hoist(Mode::Braking)).unwrap();
    }
    let b = m.attach().unwrap();
    assert!(b.container && m.loaded());
    assert_eq!(m.layout().len(), 1, "the container left the layout");
    assert!((m.coefficients().m - p.payload.mass()).abs() < 1e-9);

    // Lift it: the rope now carries spreader and container.
    let up = locked_but_hoist(Mode::Motor { n0: hoist_rpm(&p, 0.3) });
    let mut k = 0;
    let mut o = m.step(&up).unwrap();
    while m.contact().elastic || k < 3000 {
        o = m.step(&up).unwrap();
        k += 1;
        assert!(k < 30_000);
    }
    assert!((o.tension / (p.payload.mass() * G) - 1.0).abs() < 0.1, "tension {}", o.tension);
    // Travel 10 m and set it down on the quay.
    let mut k = 0;
    while m.state().x() < 10.0 {
        m.step(&Inputs { trolley: Mode::Motor { n0: 300.0 }, hoist: Mode::Locked, ..Inputs::locked() })
            .unwrap();
        k += 1;
        assert!(k < 60_000);
    }
    let brake_all =
        Inputs { hoist: Mode::Motor { n0: hoist_rpm(&p, -0.3) }, trolley: Mode::Braking, ..Inputs::locked() };
    while !m.contact().landed {
        m.step(&brake_all).unwrap();
    }
    assert_eq!(m.contact().support, Some(0), "on the quay");
    assert_eq!(m.attach(), Err(LoadError::AlreadyLoaded));
    let placed = m.detach().unwrap();
    assert!(!m.loaded());
    assert_eq!(m.layout().len(), 2);
    let pos = m.payload_position();
    assert!((placed.centre()[0] - pos[0]).abs() < 1e-9);
    assert!((placed.top - (pos[2] - p.contact.spreader_height)).abs() < 1e-9);
    // The container's bottom stands on the quay within the support's set.
    assert!((placed.top - p.payload.height).abs() < 0.002, "top {}", placed.top);
    // Landed on a non-container, attach is refused after lifting off and landing again.
}

#[test]
fn layout_rejects_bad_boxes() {
    let mut l = Layout::<f32>::empty();
    assert!(l.push(boxed([1.0, 0.0], [0.0, 1.0], 0.0, false)).is_err());
    assert!(l.push(boxed([0.0, 1.0], [0.0, f64::NAN], 0.0, false)).is_err());
    for _ in 0..model_core::MAX_SUPPORTS {
        l.push(boxed([0.0, 1.0], [0.0, 1.0], 0.0, false)).unwrap();
    }
    assert_eq!(l.push(boxed([0.0, 1.0], [0.0, 1.0], 0.0, false)), Err(model_core::LayoutError::Full));
    assert!(l.remove(99).is_none());
}

#[test]
fn asking_for_the_payload_position_does_not_change_the_run() {
    // The kinematics' sin/cos are reused by the next step (host builds): a model asked for
    // the payload every tick must step exactly as one never asked, hanging, landed, through
    // lift-off, a load change and a new state.
    let p = Params::default_crane();
    let l0 = rope_for(&p, 0.0, 0.3, true) as f32;
    let start = State::at_rest(10.0f32, 50.0, l0);
    let mut asked = Model::<f32>::new(p, start).unwrap();
    let mut plain = Model::<f32>::new(p, start).unwrap();
    for m in [&mut asked, &mut plain] {
        m.set_layout(layout(&[quay()]));
    }
    let trolley_and_hoist = |hoist: f64| Inputs {
        hoist: Mode::Motor { n0: hoist_rpm(&p, hoist) as f32 },
        trolley: Mode::Motor { n0: 300.0 },
        gantry: Mode::Locked,
        wind: [3.0, -1.0],
    };
    let mut touched = false;
    for k in 0..12_000u32 {
        let input = trolley_and_hoist(if k < 4000 { -0.3 } else { 0.5 });
        if k == 9000 {
            let swinging = State::from_array([20.0, 0.5, 50.0, 0.0, 15.0, 0.0, 0.2, 0.1, -0.1, 0.05]);
            asked.set_state(swinging);
            plain.set_state(swinging);
        }
        if k == 10_000 {
            asked.set_load(false);
            plain.set_load(false);
        }
        let seen = asked.payload_position();
        let ra = asked.step(&input).map(|o| o.tension.to_bits());
        let rp = plain.step(&input).map(|o| o.tension.to_bits());
        assert_eq!(ra, rp, "step {k}");
        let bits = |m: &Model<f32>| m.state().to_array().map(f32::to_bits);
        assert_eq!(bits(&asked), bits(&plain), "state after step {k}");
        assert!(seen.iter().all(|v| v.is_finite()));
        touched |= asked.contact().landed;
    }
    assert!(touched, "the run never landed, so the elastic path went untested");
    assert_eq!(asked.payload_position().map(f32::to_bits), plain.payload_position().map(f32::to_bits));
}
