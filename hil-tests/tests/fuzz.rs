//! Property tests over arbitrary and mutated input for every file `sitl` reads: scenario,
//! drill and params TOML, the lever, reference and kinematics CSVs. None may panic; every
//! rejection is one line `FILE:LINE:COLUMN: what` at a place inside the input. About 5 000
//! cases in all, a few seconds in the optimised test profile.

use hil_tests::csv;
use hil_tests::envelope::{params_text, MAX_SIM_TIME};
use hil_tests::runs::{DriveRefs, Kinematics, KINEMATICS_OPTIONAL, KINEMATICS_REQUIRED};
use hil_tests::sitl::{drill, scenario};
use model_core::Params;
use proptest::prelude::*;
use std::path::{Path, PathBuf};

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig { cases, failure_persistence: None, ..ProptestConfig::default() }
}

/// `err` is one line `NAME:LINE:COLUMN: what` with LINE and COLUMN inside `text` (or the
/// place of another file named in it, such as a scenario's lever CSV).
fn assert_placed(name: &str, text: &str, err: &str) {
    assert!(!err.contains('\n'), "one line: {err:?}");
    let rest = err.strip_prefix(name).and_then(|r| r.strip_prefix(':'));
    let Some(rest) = rest else {
        // Another file: still FILE:LINE:COLUMN.
        let mut parts = err.splitn(4, ':');
        let (_, l, c) = (parts.next(), parts.next(), parts.next());
        assert!(
            l.is_some_and(|l| l.parse::<usize>().is_ok()) && c.is_some_and(|c| c.parse::<usize>().is_ok()),
            "{err:?}"
        );
        return;
    };
    let mut parts = rest.splitn(3, ':');
    let line: usize = parts.next().and_then(|l| l.parse().ok()).unwrap_or_else(|| panic!("no line: {err:?}"));
    let col: usize =
        parts.next().and_then(|c| c.parse().ok()).unwrap_or_else(|| panic!("no column: {err:?}"));
    assert!(parts.next().is_some_and(|m| m.len() > 2), "no message: {err:?}");
    let lines: Vec<&str> = text.split('\n').collect();
    assert!((1..=lines.len().max(1)).contains(&line), "line {line} of {}: {err:?}", lines.len());
    let width = lines.get(line - 1).map_or(0, |l| l.chars().count());
    assert!((1..=width + 1).contains(&col), "column {col} of {width}: {err:?}");
}

fn file(dir: &str, name: &str) -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir).join(name);
    std::fs::read_to_string(&p).unwrap()
}

fn seeds(dir: &str) -> Vec<String> {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
    let mut v: Vec<PathBuf> = std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().path()).collect();
    v.retain(|p| p.extension().is_some_and(|e| e == "toml"));
    v.sort();
    v.iter().map(|p| std::fs::read_to_string(p).unwrap()).collect()
}

/// Tokens that matter to TOML and to the value checks.
fn token() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => prop::sample::select(vec![
            "nan", "inf", "-inf", "-5", "0", "1e300", "-1e300", "500", "1e9", "0.5", "2.0", "[", "]", "{", "}",
            "=", "\"", ",", "\n", "#", "[[event]]", "[[target]]", "[[lever]]", "[start]", "t = ", "x = ",
            "l = ", "true", "\"lock\"", "\"unlock\"", "[30.0, 60.0, 70.0]", "mean = ", "ü", "\u{0}",
        ])
        .prop_map(String::from),
        1 => "\\PC{0,6}",
    ]
}

/// `base` with up to four spans replaced by tokens (positions as fractions of the length).
fn mutated(base: Vec<String>) -> impl Strategy<Value = String> {
    (prop::sample::select(base), prop::collection::vec((0.0f64..1.0, 0usize..8, token()), 1..5)).prop_map(
        |(text, edits)| {
            let mut t: Vec<char> = text.chars().collect();
            for (at, cut, tok) in edits {
                let i = ((t.len() as f64) * at) as usize;
                let j = (i + cut).min(t.len());
                t.splice(i..j, tok.chars());
            }
            t.into_iter().collect()
        },
    )
}

fn check_scenario(text: &str) {
    if let Err(e) = scenario::parse(Path::new("s.toml"), text) {
        assert_placed("s.toml", text, &e.to_string());
    }
}

fn check_drill(text: &str) {
    if let Err(e) = drill::parse(Path::new("d.toml"), text) {
        assert_placed("d.toml", text, &e.to_string());
    }
}

fn check_params(text: &str) {
    if let Err(e) = params_text(Path::new("p.toml"), text) {
        assert_placed("p.toml", text, &e.to_string());
    }
}

const REFS: &str = "t,n0_hoist,n0_trolley,n0_gantry\n0,0,0,0\n2,600,0,-1000\n# end\n4,0,100,0\n";
const KIN: &str = "t,x,y,l,xd\n0,10,50,20,0\n1,10.5,50,20,1\n2,11.5,50,19,1\n";
const LEVERS: &str = "t,hoist,trolley,gantry\n0,0,0,0\n1,0,0.5,0\n2,-0.2,1,0\n";
const PARAMS: &str =
    "[trolley]\nk = 28.5\n[structure]\nl_min = 5.0\nl_max = 40.0\n[payload]\ncontainer_mass = 30000.0\n";

fn check_csvs(text: &str) {
    let p = Params::default_crane();
    let name = Path::new("c.csv");
    if let Err(e) = csv::parse(name, text, &KINEMATICS_REQUIRED, &KINEMATICS_OPTIONAL) {
        assert_placed("c.csv", text, &e.to_string());
    }
    if let Err(e) = DriveRefs::parse_checked(name, text, &p, MAX_SIM_TIME) {
        assert_placed("c.csv", text, &e.to_string());
    }
    if let Err(e) = Kinematics::parse_checked(name, text, &p, MAX_SIM_TIME) {
        assert_placed("c.csv", text, &e.to_string());
    }
    if let Err(e) = scenario::lever_csv_text(name, text, MAX_SIM_TIME) {
        assert_placed("c.csv", text, &e.to_string());
    }
}

/// CSV text from cells that matter to the readers.
fn csv_text() -> impl Strategy<Value = String> {
    let cell = prop_oneof![
        4 => (-50.0f64..350.0).prop_map(|v| format!("{v:.2}")),
        1 => prop::sample::select(vec!["nan", "inf", "", " ", "1e12", "-1e300", "abc", "0x10", "t", "x", "1,2"])
            .prop_map(String::from),
    ];
    let header = prop::sample::select(vec![
        "t,x,y,l",
        "t,x,y,l,xd,xdd",
        "t,n0_hoist,n0_trolley,n0_gantry",
        "t,hoist,trolley,gantry",
        "t,x,x,l",
        "",
    ]);
    let row = prop::collection::vec(cell, 0..6).prop_map(|c| c.join(","));
    (header, prop::collection::vec(row, 0..12), any::<bool>())
        .prop_map(|(h, rows, crlf)| format!("{h}\n{}", rows.join(if crlf { "\r\n" } else { "\n" })))
}

proptest! {
    #![proptest_config(config(800))]

    #[test]
    fn scenario_text_never_panics_and_rejections_are_placed(text in "\\PC{0,200}") {
        check_scenario(&text);
    }

    #[test]
    fn mutated_scenarios_never_panic_and_rejections_are_placed(text in mutated(seeds("scenarios"))) {
        check_scenario(&text);
    }

    #[test]
    fn mutated_drills_never_panic_and_rejections_are_placed(text in mutated(seeds("drills"))) {
        check_drill(&text);
    }

    #[test]
    fn mutated_params_never_panic_and_rejections_are_placed(text in mutated(vec![PARAMS.to_string()])) {
        check_params(&text);
    }

    #[test]
    fn csv_readers_never_panic_and_rejections_are_placed(text in csv_text()) {
        check_csvs(&text);
    }

    #[test]
    fn mutated_csvs_never_panic_and_rejections_are_placed(
        text in mutated(vec![REFS.to_string(), KIN.to_string(), LEVERS.to_string()])
    ) {
        check_csvs(&text);
    }
}

proptest! {
    #![proptest_config(config(300))]

    #[test]
    fn drill_and_params_text_never_panic(text in "\\PC{0,200}") {
        check_drill(&text);
        check_params(&text);
        check_csvs(&text);
    }
}

#[test]
fn the_seeds_are_valid_input() {
    for t in seeds("scenarios") {
        scenario::parse(Path::new("s.toml"), &t).unwrap();
    }
    for t in seeds("drills") {
        drill::parse(Path::new("d.toml"), &t).unwrap();
    }
    params_text(Path::new("p.toml"), PARAMS).unwrap();
    let p = Params::default_crane();
    DriveRefs::parse_checked(Path::new("r.csv"), REFS, &p, MAX_SIM_TIME).unwrap();
    Kinematics::parse_checked(Path::new("k.csv"), KIN, &p, MAX_SIM_TIME).unwrap();
    scenario::lever_csv_text(Path::new("l.csv"), LEVERS, MAX_SIM_TIME).unwrap();
    let _ = file("scenarios", "windy-cycle.toml");
}
