//! The default crane's derived values (MODEL.md §6), validation and TOML overrides.

use model_core::params::Problem;
use model_core::{Coefficients, Params};

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs()
}

#[test]
fn derived_values_match_model_md() {
    let p = Params::default_crane();
    assert!(close(p.hoist.load_factor(), 0.0190476, 1e-5));
    assert!(close(p.trolley.load_factor(), 0.0116239, 1e-5));
    assert!(close(p.hoist.kappa(), 668.451, 1e-5));
    assert!(close(p.trolley.kappa(), 1095.36, 1e-5));
    assert!(close(p.gantry.kappa(), 1758.28, 1e-5));
    assert!(close(p.hoist.torque_limit(), 11_035.6, 1e-5));
    assert!(close(p.trolley.torque_limit(), 1637.1, 1e-4));
    assert!(close(p.gantry.torque_limit(), 1920.9, 1e-4));
    assert!(close(p.trolley_resistance.coefficient(), 0.035735, 1e-4));
    assert!(close(p.gantry_resistance.coefficient(), 0.0100, 1e-3));
    assert!(close(p.payload.mass(), 25_813.0, 1e-12));
    // Equivalent rotor masses I κ / (c η).
    let c = Coefficients::<f64>::new(&p);
    let eq = [
        c.rotor_mass[2] / p.hoist.efficiency,
        c.rotor_mass[0] / p.trolley.efficiency,
        c.rotor_mass[1] / p.gantry.efficiency,
    ];
    for (got, want) in eq.iter().zip([33_750.0, 24_927.0, 10_774.0]) {
        assert!(close(*got, want, 1e-3), "{got} vs {want}");
    }
    p.validate().unwrap();
}

#[test]
fn validation_names_the_field() {
    type Edit = Box<dyn Fn(&mut Params)>;
    let cases: Vec<(Edit, &str, Problem)> = vec![
        (Box::new(|p| p.payload.container_mass = -1.0), "payload.container_mass", Problem::NotPositive),
        (Box::new(|p| p.hoist.radius = 0.0), "hoist.radius", Problem::NotPositive),
        (Box::new(|p| p.gantry.radius = f64::NAN), "gantry.radius", Problem::NotPositive),
        (Box::new(|p| p.trolley.efficiency = 1.2), "trolley.efficiency", Problem::NotEfficiency),
        (Box::new(|p| p.hoist.efficiency = 0.0), "hoist.efficiency", Problem::NotEfficiency),
        (Box::new(|p| p.structure.x_max = -20.0), "structure.x_min..x_max", Problem::EmptyRange),
        (Box::new(|p| p.structure.l_max = 6.0), "structure.l_min..l_max", Problem::EmptyRange),
        (Box::new(|p| p.structure.trolley_mass = 0.0), "structure.trolley_mass", Problem::NotPositive),
        (Box::new(|p| p.trolley_resistance.mu = -0.1), "trolley_resistance.mu", Problem::Negative),
    ];
    for (edit, field, problem) in cases {
        let mut p = Params::default_crane();
        edit(&mut p);
        let e = p.validate().unwrap_err();
        assert_eq!((e.field, e.problem), (field, problem));
        assert!(e.to_string().contains(field));
        assert!(model_core::Model::<f32>::new(p, model_core::State::at_rest(0.0, 0.0, 20.0)).is_err());
    }
}

#[test]
fn toml_overrides_any_field() {
    let text = "rated_load = 40000\n[payload]\ncontainer_mass = 10000.0\n[gantry]\nk = 30\n";
    let p = Params::default_crane().with_overrides_toml(text).unwrap();
    assert_eq!(p.payload.container_mass, 10_000.0);
    assert_eq!(p.gantry.k, 30.0);
    assert_eq!(p.rated_load, 40_000.0);
    // Everything else untouched.
    assert_eq!(p.hoist, Params::default_crane().hoist);
}

#[test]
fn toml_unknown_keys_are_errors_with_position() {
    for (text, what) in [
        ("[payload]\ncontainer_mas = 1.0\n", "container_mas"),
        ("[hoisst]\nk = 1.0\n", "hoisst"),
        ("wind = 3\n", "wind"),
        ("[trolley]\nk = \"fast\"\n", "string"),
        ("[trolley\nk = 1\n", "line 1"),
    ] {
        let e = Params::default_crane().with_overrides_toml(text).unwrap_err();
        assert!(e.contains(what), "{text:?}: {e}");
        assert!(e.contains("line"), "no position in: {e}");
    }
}

#[test]
fn toml_file_errors_name_the_file_and_invalid_values() {
    let dir = std::env::temp_dir().join(format!("mc-params-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[hoist]\nefficiency = 1.5\n").unwrap();
    let e = Params::from_toml_file(&bad).unwrap_err().to_string();
    assert!(e.contains("bad.toml") && e.contains("hoist.efficiency"), "{e}");
    let missing = dir.join("missing.toml");
    assert!(Params::from_toml_file(&missing).unwrap_err().to_string().contains("missing.toml"));
    std::fs::remove_dir_all(&dir).unwrap();
}
