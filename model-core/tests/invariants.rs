//! MODEL.md §8 invariants, each in f64 and f32.

use model_core::{Inputs, Mode, Model, Params, Real, State};

const G: f64 = 9.81;

fn f<T: Real>(v: f64) -> T {
    T::from_f64(v)
}

/// Free, lossless crane: η = 1, no running resistance, no wind forces, k = 0.
fn lossless() -> Params {
    let mut p = Params::default_crane();
    for d in [&mut p.hoist, &mut p.trolley, &mut p.gantry] {
        d.efficiency = 1.0;
        d.k = 0.0;
    }
    for r in [&mut p.trolley_resistance, &mut p.gantry_resistance] {
        r.f = 0.0;
        r.mu = 0.0;
    }
    p.environment.wind_factor = 0.0;
    p
}

/// ½m|Ṗ|² + ½(m_t+m_eq2)ẋ² + ½(m_g+m_t+m_eq3)ẏ² + ½m_eq1 l̇² − m g l cosφ cosθ, in f64.
fn energy<T: Real>(m: &Model<T>, hoist_moves: bool) -> f64 {
    let p = m.params();
    let c = m.coefficients();
    let s = m.state();
    let pv = s.payload_velocity().map(|v| v.to_f64());
    let mass = p.payload.mass();
    let mt = p.structure.trolley_mass;
    let mgt = p.structure.gantry_mass + mt;
    let rm = c.rotor_mass.map(|v| v.to_f64());
    let (xd, yd, ld) = (s.xd().to_f64(), s.yd().to_f64(), s.ld().to_f64());
    let (phi, th, l) = (s.phi().to_f64(), s.theta().to_f64(), s.l().to_f64());
    let hoist_ke = if hoist_moves { 0.5 * rm[2] * ld * ld } else { 0.0 };
    0.5 * mass * (pv[0] * pv[0] + pv[1] * pv[1] + pv[2] * pv[2])
        + 0.5 * (mt + rm[0]) * xd * xd
        + 0.5 * (mgt + rm[1]) * yd * yd
        + hoist_ke
        - mass * G * l * phi.cos() * th.cos()
}

fn swinging_start<T: Real>(ld: f64) -> State<T> {
    State::from_array([0.0, 0.8, 10.0, -0.4, 20.0, ld, 0.15, -0.05, -0.1, 0.08].map(f::<T>))
}

/// Largest |E − E0| / |E0| over `seconds`.
fn energy_drift<T: Real>(hoist: Mode<T>, seconds: f64) -> f64 {
    let hoist_moves = matches!(hoist, Mode::Motor { .. });
    let s = swinging_start::<T>(if hoist_moves { -1.0 } else { 0.0 });
    let mut m = Model::new(lossless(), s).unwrap();
    let free = Mode::Motor { n0: T::ZERO };
    let inputs = Inputs { hoist, trolley: free, gantry: free, wind: [T::ZERO; 2] };
    let e0 = energy(&m, hoist_moves);
    let mut worst: f64 = 0.0;
    for k in 0..(seconds * 1000.0) as u64 {
        m.step(&inputs).unwrap();
        if k % 100 == 0 {
            worst = worst.max((energy(&m, hoist_moves) - e0).abs() / e0.abs());
        }
    }
    worst
}

#[test]
fn energy_conserved_f64_all_free() {
    let d = energy_drift::<f64>(Mode::Motor { n0: 0.0 }, 60.0);
    println!("f64 energy drift, all drives free, 60 s: {d:.2e}");
    assert!(d < 1e-6, "{d:e}");
}

#[test]
fn energy_conserved_f64_hoist_locked() {
    let d = energy_drift::<f64>(Mode::Locked, 60.0);
    println!("f64 energy drift, hoist locked, 60 s: {d:.2e}");
    assert!(d < 1e-6, "{d:e}");
}

#[test]
fn energy_conserved_f32_hoist_locked() {
    // f32 states carry ~6e-8 relative rounding; the energy sums terms of ~5e6 J, so a few
    // 1e-7 is the floor. 1e-5 leaves room and still catches any modelling error (the
    // lossy default crane loses > 1e-3 in this time).
    let d = energy_drift::<f32>(Mode::Locked, 60.0);
    println!("f32 energy drift, hoist locked, 60 s: {d:.2e}");
    assert!(d < 1e-5, "{d:e}");
}

#[test]
fn energy_conserved_f32_all_free() {
    // The payload falls freely for 60 s (l reaches ~9 km, |E| grows ~400x): f32's relative
    // precision on those terms sets the bound.
    let d = energy_drift::<f32>(Mode::Motor { n0: 0.0 }, 60.0);
    println!("f32 energy drift, all drives free, 60 s: {d:.2e}");
    assert!(d < 1e-4, "{d:e}");
}

#[test]
fn lossy_crane_does_lose_energy() {
    // Guards the energy tests against a model that conserves energy trivially.
    let s = swinging_start::<f64>(0.0);
    let mut p = Params::default_crane();
    p.environment.wind_factor = 0.0;
    let mut m = Model::new(p, s).unwrap();
    let free = Mode::Motor { n0: 0.0 };
    let free_k0 = Inputs { hoist: Mode::Locked, trolley: free, gantry: free, wind: [0.0; 2] };
    let e0 = energy(&m, false);
    for _ in 0..10_000 {
        m.step(&free_k0).unwrap();
    }
    assert!(energy(&m, false) < e0 - 1e-3 * e0.abs(), "friction and drives must dissipate");
}

/// Period from upward zero crossings of `sample` (linear interpolation), over `n` periods.
fn period<T: Real>(m: &mut Model<T>, inputs: &Inputs<T>, sample: fn(&State<T>) -> f64, n: usize) -> f64 {
    let mut crossings = Vec::new();
    let mut prev = sample(m.state());
    while crossings.len() <= n {
        m.step(inputs).unwrap();
        let now = sample(m.state());
        if prev < 0.0 && now >= 0.0 {
            crossings.push(m.time() - 1e-3 * now / (now - prev));
        }
        prev = now;
        assert!(m.time() < 1000.0);
    }
    (crossings[n] - crossings[0]) / n as f64
}

fn small_swing<T: Real>() {
    for l in [8.0, 20.0, 40.0] {
        let expected = 2.0 * core::f64::consts::PI * (l / G).sqrt();
        let mut s = State::at_rest(T::ZERO, T::ZERO, f(l));
        s.0[6] = f(0.01);
        s.0[8] = f(-0.01);
        let mut m = Model::new(Params::default_crane(), s).unwrap();
        let tp = period(&mut m, &Inputs::locked(), |s| s.phid().to_f64(), 5);
        let mut m = Model::new(Params::default_crane(), s).unwrap();
        let tt = period(&mut m, &Inputs::locked(), |s| s.thetad().to_f64(), 5);
        for t in [tp, tt] {
            let rel = (t - expected).abs() / expected;
            println!("l = {l} m: period {t:.5} s, 2π√(l/g) = {expected:.5} s, rel {rel:.1e}");
            assert!(rel < 1e-3, "l {l}: {t} vs {expected}");
        }
    }
}

#[test]
fn small_swing_period_f64() {
    small_swing::<f64>();
}

#[test]
fn small_swing_period_f32() {
    small_swing::<f32>();
}

fn wind_offset<T: Real>(tol: f64) {
    let p = Params::default_crane();
    let m_g = p.payload.mass() * G;
    let fx = p.environment.wind_factor * p.payload.length * p.payload.height * 15.0 * 15.0;
    let fy = p.environment.wind_factor * p.payload.width * p.payload.height * 12.0 * 12.0;
    for (wind, expect_phi, expect_theta) in
        [([15.0, 0.0], (fx / m_g).atan(), 0.0), ([0.0, 12.0], 0.0, (fy / m_g).atan())]
    {
        let mut s = State::at_rest(T::ZERO, T::ZERO, f(20.0));
        s.0[6] = f(expect_phi);
        s.0[8] = f(expect_theta);
        let inputs = Inputs { wind: wind.map(f::<T>), ..Inputs::locked() };
        let mut m = Model::new(p, s).unwrap();
        let acc = m.evaluate(&inputs).unwrap().acc;
        assert!(acc[3].to_f64().abs() < tol && acc[4].to_f64().abs() < tol, "{acc:?}");
        for _ in 0..10_000 {
            m.step(&inputs).unwrap();
        }
        let (phi, th) = (m.state().phi().to_f64(), m.state().theta().to_f64());
        println!("wind {wind:?}: phi {phi:.6} (eq {expect_phi:.6}), theta {th:.6} (eq {expect_theta:.6})");
        assert!((phi - expect_phi).abs() < tol && (th - expect_theta).abs() < tol);
        // And the equilibrium is not trivially zero.
        assert!(expect_phi.abs() + expect_theta.abs() > 2e-3);
    }
}

#[test]
fn static_wind_offset_f64() {
    wind_offset::<f64>(1e-9);
}

#[test]
fn static_wind_offset_f32() {
    // f32 rounding of the balance g·sinφ = F/m·cosφ: ~1e-7 rad.
    wind_offset::<f32>(2e-6);
}

fn inertial_lag<T: Real>() {
    let (p, s, i) = model_core::presets::paper_case::<T>();
    let mut m = Model::new(p, s).unwrap();
    let mut min_phi: f64 = 0.0;
    for k in 1..=2000 {
        m.step(&i).unwrap();
        let phi = m.state().phi().to_f64();
        if k <= 1000 {
            assert!(phi < 0.0, "φ must lag (negative) while the trolley accelerates: t {k} ms, φ {phi}");
        }
        min_phi = min_phi.min(phi);
    }
    // MODEL.md §7: φ ≈ −3.4° at 2 s.
    assert!((min_phi.to_degrees() + 3.44).abs() < 0.05, "{}", min_phi.to_degrees());
}

#[test]
fn inertial_lag_f64() {
    inertial_lag::<f64>();
}

#[test]
fn inertial_lag_f32() {
    inertial_lag::<f32>();
}

fn steady_hoist<T: Real>(tol_rpm: f64) {
    let p = Params::default_crane();
    let mut m = Model::new(p, State::at_rest(T::ZERO, T::ZERO, f(30.0))).unwrap();
    let n0 = 600.0;
    let inputs = Inputs { hoist: Mode::Motor { n0: f(n0) }, ..Inputs::locked() };
    for _ in 0..5000 {
        m.step(&inputs).unwrap();
    }
    let out = m.evaluate(&inputs).unwrap();
    let load = p.hoist.load_factor() * p.payload.mass() * G;
    let expected = n0 - load / p.hoist.k;
    let rpm = out.rpm.hoist.to_f64();
    println!("hoist steady {rpm:.4} rpm, n0 − load/k = {expected:.4} rpm");
    assert!((rpm - expected).abs() < tol_rpm, "{rpm} vs {expected}");
}

#[test]
fn steady_hoist_speed_f64() {
    steady_hoist::<f64>(1e-6);
}

#[test]
fn steady_hoist_speed_f32() {
    steady_hoist::<f32>(1e-3);
}

fn steady_gantry<T: Real>(tol_rpm: f64) {
    let mut p = Params::default_crane();
    p.environment.wind_factor = 0.0;
    let n0 = 1200.0;
    let kappa = p.gantry.kappa();
    let mut s = State::at_rest(T::ZERO, T::ZERO, f(20.0));
    s.0[3] = f(n0 / kappa);
    let mut m = Model::new(p, s).unwrap();
    let inputs = Inputs { gantry: Mode::Motor { n0: f(n0) }, ..Inputs::locked() };
    for _ in 0..40_000 {
        m.step(&inputs).unwrap();
    }
    let mut sum = 0.0;
    for _ in 0..20_000 {
        sum += m.step(&inputs).unwrap().rpm.gantry.to_f64();
    }
    let rpm = sum / 20_000.0;
    let c3 = p.gantry_resistance.coefficient();
    let mgt = p.structure.gantry_mass + p.structure.trolley_mass;
    let load = p.gantry.load_factor() * c3 * (mgt + p.payload.mass()) * G;
    let expected = n0 - load / p.gantry.k;
    println!("gantry steady {rpm:.4} rpm, n0 − load/k = {expected:.4} rpm");
    assert!((rpm - expected).abs() < tol_rpm, "{rpm} vs {expected}");
}

#[test]
fn steady_gantry_speed_f64() {
    steady_gantry::<f64>(0.01);
}

#[test]
fn steady_gantry_speed_f32() {
    steady_gantry::<f32>(0.01);
}

fn hoist_equilibrium<T: Real>(rel: f64) {
    let p = Params::default_crane();
    let mg = p.payload.mass() * G;
    let s = State::at_rest(T::ZERO, T::ZERO, f(25.0));
    // Locked at rest: T = m g.
    let m = Model::new(p, s).unwrap();
    let t = m.evaluate(&Inputs::locked()).unwrap().tension.to_f64();
    assert!((t - mg).abs() < rel * mg, "{t} vs {mg}");
    // Motor at the holding speed n0 = c_h m g / k: no creep.
    let hold = p.hoist.load_factor() * mg / p.hoist.k;
    let inputs = Inputs { hoist: Mode::Motor { n0: f(hold) }, ..Inputs::locked() };
    let mut m = Model::new(p, s).unwrap();
    for _ in 0..10_000 {
        m.step(&inputs).unwrap();
    }
    let ld = m.state().ld().to_f64();
    assert!(ld.abs() < 1e-5, "holding speed must not creep: l̇ = {ld}");
    // Hoisting from rest: the rope pulls more than m g while the load accelerates up.
    let up = Inputs { hoist: Mode::Motor { n0: f(1480.0) }, ..Inputs::locked() };
    let mut m = Model::new(p, s).unwrap();
    for _ in 0..200 {
        let o = m.step(&up).unwrap();
        if m.tick() > 1 {
            assert!(o.acc[2].to_f64() < 0.0 && o.tension.to_f64() > mg * 1.01, "{o:?}");
        }
    }
}

#[test]
fn hoist_equilibrium_f64() {
    hoist_equilibrium::<f64>(1e-12);
}

#[test]
fn hoist_equilibrium_f32() {
    hoist_equilibrium::<f32>(1e-6);
}
