//! Every alignment drill in hil-tests/drills, flown by the scripted expert through the whole
//! Controller: it must finish aligned (within the ±30 mm lock tolerance), soft-landed (no hard
//! landing), without a collision or a fault, and with the 1 ms seat command within ±50 mm,
//! 0.3 m/s and 5 m/s². With every assist on it must also need at most 3 touch-downs per
//! move. The score tables, both ways, are printed (the baseline).

use hil_tests::seat::Envelope;
use hil_tests::sitl::drill::{self, DrillError};
use std::path::{Path, PathBuf};

fn drills() -> Vec<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("drills");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

fn fly(path: &Path, assists: bool) -> drill::DrillResult {
    let d = drill::load(path).unwrap();
    let mut seat = Envelope::default();
    let mut lim = None;
    let r = drill::run(&d, assists, |rig| {
        seat.push(rig.snap());
        lim.get_or_insert(rig.c.limits().cylinder);
    })
    .unwrap();
    println!("{}", r.table());
    println!("  seat command: {}", seat.line());
    seat.check(&lim.unwrap()).unwrap_or_else(|e| panic!("{}: {e}", d.name));
    let tol = d.cfg.align_tolerance;
    assert!(r.finished, "{}: not finished in {} s", d.name, d.max_time);
    assert_eq!(r.scores.len(), d.targets.len(), "{}: one score per target", d.name);
    for m in &r.scores {
        let e = m.align_error.expect("every target has a position");
        assert!(e <= tol * 2f32.sqrt(), "{}: alignment {e} m", d.name);
        assert!(!m.hard_landing && m.landing_speed < 0.5, "{}: landing {} m/s", d.name, m.landing_speed);
        assert!(m.landing_speed > 0.0, "{}: a touch-down was measured", d.name);
        assert_eq!(m.collisions, 0, "{}", d.name);
        assert!(m.attempts >= 1);
        let all = m.assists.sway && m.assists.positioning && m.assists.soft_landing;
        let none = !(m.assists.sway || m.assists.positioning || m.assists.soft_landing);
        assert!(if assists { all } else { none }, "{}: the score's assists {:?}", d.name, m.assists);
        if assists {
            assert!(m.attempts <= 3, "{}: {} touch-downs with the assists", d.name, m.attempts);
            assert!(e <= tol, "{}: alignment {e} m with the assists", d.name);
        }
    }
    assert!(r.max_penetration < 0.005, "{}: penetration {}", d.name, r.max_penetration);
    assert_eq!(r.faults, 0, "{}", d.name);
    r
}

#[test]
fn the_expert_flies_every_drill_aligned_and_soft() {
    let files = drills();
    assert!(files.len() >= 5, "{files:?}");
    for f in &files {
        fly(f, false);
    }
}

#[test]
fn with_the_assists_every_drill_takes_at_most_three_landings_per_move() {
    for f in &drills() {
        fly(f, true);
    }
}

#[test]
fn malformed_drills_name_file_line_and_column() {
    let p = PathBuf::from("bad.toml");
    let e = drill::parse(&p, "name = \"x\"\nstart = { x = 1.0, y = 2.0 }\nloaded = false\n").unwrap_err();
    assert!(matches!(&e, DrillError::Toml(t) if t.at.line == 2), "{e}");
    assert!(e.to_string().starts_with("bad.toml:2:"), "{e}");
    let e = drill::parse(&p, "name = \"x\"\nstart = { x = 1.0, y = 2.0, l = 20.0 }\nloaded = false\n")
        .unwrap_err();
    assert!(matches!(&e, DrillError::NoTarget { at } if (at.line, at.col) == (1, 1)), "{e}");
    assert_eq!(e.to_string(), "bad.toml:1:1: a drill needs at least one [[target]]");
    let text = "name = \"x\"\nstart = { x = 1.0, y = 2.0, l = 20.0 }\nloaded = false\n[[target]]\nx = 1.0\ny = 2.0\ntop = 0.0\naction = \"grab\"\n";
    let e = drill::parse(&p, text).unwrap_err();
    assert!(matches!(&e, DrillError::Target { n: 1, message, .. } if message.contains("`grab`")), "{e}");
    let text = "name = \"x\"\nstart = { x = 1.0, y = 2.0, l = 20.0 }\nloaded = false\n[[support]]\nx = [2.0, 1.0]\ny = [0.0, 1.0]\ntop = 0.0\n";
    let e = drill::parse(&p, text).unwrap_err();
    assert!(matches!(e, DrillError::Support { n: 1, .. }), "{e}");
}
