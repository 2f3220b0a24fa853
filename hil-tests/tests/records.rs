//! A drill flown by the expert through the whole Controller and kept in the records
//! database: read back field for field as the cab sent it, graded against its
//! `[assessment]`, and its stored bus log played back to the same scores; `sitl drill
//! --db` and `sitl norms` as a user meets them.

use hil_tests::sitl::drill::DrillError;
use hil_tests::sitl::{drill, record};
use host_bridge::playback::Playback;
use host_bridge::records::{query, schema, Recorder};
use host_bridge::wbv::Exposure;
use protocol::{CanMessage, MoveScore};
use std::path::{Path, PathBuf};
use std::process::Command;

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hil-records-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn drills() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("drills")
}

/// The stack-top drill's text without its own `[assessment]` table.
fn stack_top() -> String {
    let text = std::fs::read_to_string(drills().join("stack-top.toml")).unwrap();
    let end = text.find("\n[assessment]").map_or(text.len(), |i| i + 1);
    text[..end].to_string()
}

/// The stack-top drill with criteria its expert run meets (attempts, alignment) and one it
/// does not (a landing of 0.12 m/s against 0.10).
fn graded_drill(d: &Path) -> PathBuf {
    let text = stack_top();
    let p = d.join("graded.toml");
    std::fs::write(
        &p,
        format!("{text}\n[assessment]\nmax_landing_mps = 0.1\nmax_attempts = 2\nmax_align_mm = 30\n"),
    )
    .unwrap();
    p
}

/// The firmware's score as the frame carries it.
fn as_sent(m: &firmware::MoveScore) -> MoveScore {
    MoveScore::decode(&m.to_msg().encode()).unwrap()
}

#[test]
fn a_drill_is_stored_read_back_field_for_field_and_replays_to_the_same_scores() {
    let d = dir("drill");
    let db = d.join("t.sqlite");
    let drill = drill::load(&graded_drill(&d)).unwrap();
    let rec = Recorder::open(&db).unwrap();
    let mut seat = Exposure::new(1000.0);
    let mut live_state = None;
    let r = record::fly_drill(&rec, &drill, false, "Ana", |rig| {
        seat.push(f64::from(rig.hw.servo.acceleration()));
        live_state = Some(rig.host.mirror.state);
    })
    .unwrap();
    drop(rec);
    assert!(r.finished && r.scores.len() == 1);
    let live: Vec<MoveScore> = r.scores.iter().map(as_sent).collect();
    assert_eq!(r.sent, live, "the host's mirror decoded what the Controller scored");

    let c = schema::open_reader(&db).unwrap();
    let sessions = query::sessions_of(&c, "Ana").unwrap().unwrap();
    assert_eq!(sessions.len(), 1);
    let s = &sessions[0];
    assert_eq!((s.cab.as_str(), s.kind.as_str(), s.name.as_str()), ("sitl", "drill", "stack top"));
    assert_eq!((s.seed, s.expected_moves, s.finished, s.dropped), (Some(1), Some(1), Some(true), 0));
    assert!(s.assists.is_empty() && s.wind.is_none());
    assert!(s.ended.is_some());
    assert_eq!(s.moves.len(), 1);
    for (m, want) in s.moves.iter().zip(&live) {
        let got = m.score();
        for (name, a, b) in [
            ("cycle_time", got.cycle_time, want.cycle_time),
            ("max_swing", got.max_swing, want.max_swing),
            ("residual_swing", got.residual_swing, want.residual_swing),
            ("landing_speed", got.landing_speed, want.landing_speed),
            ("align_error", got.align_error, want.align_error),
        ] {
            assert_eq!(a.to_bits(), b.to_bits(), "{name}: {a} stored, {b} sent");
        }
        assert_eq!(got, *want, "every field, flags and counts included");
        assert_eq!(m.frame(), Some(want.encode()), "the frame's bytes");
    }
    // The criteria: the landing of 0.12 m/s fails 0.10, the rest passes.
    assert_eq!(s.criteria, drill.criteria);
    assert_eq!((s.pass, s.failed.clone()), (Some(false), vec!["max_landing_mps".to_string()]));
    assert_eq!(s.moves[0].failed, ["max_landing_mps"]);
    let v = r.verdict.as_ref().unwrap();
    assert_eq!((v.pass, &v.failed), (false, &s.failed), "the summary says what the row says");
    assert!(r.table().contains("assessment FAIL: max_landing_mps 0.12 > 0.1 m/s (move 1)"), "{}", r.table());
    // The seat's exposure as computed alongside; the cab's alarms as events.
    let x = s.exposure.unwrap();
    let w = seat.summary();
    assert_eq!((x.rms, x.vdv, x.a8, x.t), (w.rms, w.vdv, w.a8, w.t));
    assert!(s.events.iter().any(|e| e.kind == "alarm" && e.name == "host_lost"), "{:?}", s.events);

    // The replay of the stored bus log: the same scores, the same state.
    let log = query::bus_log_path(&db, s.bus_log.as_deref().unwrap()).unwrap();
    let mut p = Playback::open(&log).unwrap();
    p.advance(f64::INFINITY, |_| {});
    let replayed: Vec<MoveScore> = p.scores().iter().map(|x| x.1).collect();
    let stored: Vec<MoveScore> = s.moves.iter().map(|m| m.score()).collect();
    assert_eq!(replayed, stored);
    for (x, m) in p.scores().iter().zip(&s.moves) {
        // The log stamps a frame's start on the wire, the host its end: one 8-byte frame
        // (at most 135 bits, 0.27 ms at 500 kbit/s) apart.
        assert!((0.0..=0.27e-3).contains(&(m.t - x.0)), "move at {} live, {} in the log", m.t, x.0);
    }
    let (a, b) = (p.latest().unwrap(), live_state.unwrap());
    assert_eq!(
        (a.trolley_x, a.hoist_l, a.phi, a.theta, a.tension, a.mode, a.faults),
        (b.trolley_x, b.hoist_l, b.phi, b.theta, b.tension, b.mode, b.faults),
        "the last state as the live mirror had it"
    );
    assert!(s.sim_time.unwrap() >= p.position() - 1e-9 && p.at_end());
}

fn sitl(args: &[&str], cwd: &Path) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_sitl")).args(args).current_dir(cwd).output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

#[test]
fn sitl_drill_with_db_prints_the_same_summary_and_stores_one_session() {
    let d = dir("cli");
    let f = drills().join("stack-top.toml");
    let f = f.to_str().unwrap();
    let (code, plain, _) = sitl(&["drill", f], &d);
    assert_eq!(code, 0);
    let (code, stored, err) = sitl(&["drill", f, "--db", "t.sqlite", "--trainee", "Ana"], &d);
    assert_eq!(code, 0, "{err}");
    assert_eq!(stored, plain, "the same summary");
    assert!(err.contains("stored in t.sqlite"), "{err}");
    let c = schema::open_reader(&d.join("t.sqlite")).unwrap();
    let t = query::trainees(&c).unwrap();
    assert_eq!((t.len(), t[0].name.as_str(), t[0].sessions), (1, "Ana", 1));

    // Bad input: nothing is flown, exit 2, one clear line.
    std::fs::write(d.join("junk.sqlite"), b"not a database at all, just text ... ".repeat(200)).unwrap();
    let (code, out, err) = sitl(&["drill", f, "--db", "junk.sqlite"], &d);
    assert_eq!(code, 2, "{err}");
    assert!(out.is_empty() && err.contains("--db junk.sqlite: not a records database or damaged"), "{err}");
    let (code, _, err) = sitl(&["drill", f, "--db", "t.sqlite", "--trainee", "a/b"], &d);
    assert_eq!(code, 2);
    assert!(err.contains("--trainee") && err.contains("not allowed"), "{err}");
    let (code, _, err) = sitl(&["drill", f, "--trainee", "Ana"], &d);
    assert_eq!(code, 2);
    assert!(err.contains("--db"), "{err}");
}

#[test]
fn sitl_norms_stores_the_distributions_and_a_move_gets_its_percentile() {
    let d = dir("norms");
    let f = drills().join("stack-top.toml");
    let f = f.to_str().unwrap();
    let (code, out, err) = sitl(&["norms", f, "--runs", "3", "--db", "t.sqlite"], &d);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("norms: stack top over 3 runs (seeds 1..=3)") && out.contains("landing_speed"),
        "{out}"
    );
    let (code, _, err) = sitl(&["drill", f, "--db", "t.sqlite", "--trainee", "Ana"], &d);
    assert_eq!(code, 0, "{err}");
    let c = schema::open_reader(&d.join("t.sqlite")).unwrap();
    let s = &query::sessions_of(&c, "Ana").unwrap().unwrap()[0];
    let p = s.moves[0].percentile.as_ref().expect("a percentile where a norm is stored");
    // Seed 1 is among the norm's runs: its every score is within the distribution.
    for f in host_bridge::records::norms::FIELDS {
        assert!((0.0..=100.0).contains(&p[f]) && p[f] > 0.0, "{f}: {}", p[f]);
    }
    let page = host_bridge::records::progress::page("Ana", std::slice::from_ref(s), "../");
    assert!(
        page.contains(&format!("{:.2} ({:.0})", s.moves[0].figures.landing_speed, p["landing_speed"])),
        "the percentile shown"
    );
    let norm = host_bridge::records::norms::load(&c, "stack top", "").unwrap().unwrap();
    assert_eq!(norm.runs, 3);
    assert_eq!(norm.values(1, "landing_speed").unwrap().len(), 3);
}

#[test]
fn sitl_scenario_with_db_keeps_the_instructor_actions_and_the_alarms_they_caused() {
    let d = dir("scenario");
    let f = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/stops/wind-stop.toml");
    let f = f.to_str().unwrap();
    let (code, out, err) = sitl(&["scenario", f, "--db", "t.sqlite"], &d);
    assert_eq!(code, 0, "{err}");
    assert!(out.starts_with(&format!("SITL summary ({f}):")), "{out}");
    let c = schema::open_reader(&d.join("t.sqlite")).unwrap();
    let s = &query::sessions_of(&c, "trainee").unwrap().unwrap()[0];
    assert_eq!((s.kind.as_str(), s.seed), ("scenario", Some(16)));
    let at = |kind: &str, name: &str| s.events.iter().find(|e| e.kind == kind && e.name == name).map(|e| e.t);
    assert_eq!(at("instructor", "wind"), Some(6.0), "{:?}", s.events);
    let alarm = at("alarm", "wind").expect("the wind alarm the storm raised");
    assert!(alarm > 6.0 && alarm < 14.0, "{alarm}");
}

#[test]
fn bad_assessment_tables_name_the_place_and_integers_are_numbers() {
    let base = stack_top();
    let p = Path::new("d.toml");
    // The base ends with a newline; then an empty line, the table header, the value.
    let line = base.lines().count() + 3;
    let ok =
        drill::parse(p, &format!("{base}\n[assessment]\nmax_cycle_s = 120\nmax_attempts = 2\n")).unwrap();
    let c = ok.criteria.unwrap();
    assert_eq!((c.max_cycle_s, c.max_attempts, c.max_landing_mps), (Some(120.0), Some(2), None));
    for (table, col, what) in [
        ("max_landing_mps = -0.3", 19, "expected above 0"),
        ("max_attempts = 2.5", 16, "whole number"),
        ("max_align_mm = 300", 16, "at most 255 mm"),
    ] {
        let e = drill::parse(p, &format!("{base}\n[assessment]\n{table}\n")).unwrap_err();
        let ok = matches!(&e, DrillError::Assessment { at, message }
            if (at.line, at.col) == (line, col) && message.contains(what));
        assert!(ok, "{table}: {e}");
    }
    let e = drill::parse(p, &format!("{base}\n[assessment]\nmax_swing = 1\n")).unwrap_err();
    assert!(
        matches!(&e, DrillError::Toml(t) if t.at.line == line && t.message.contains("unknown field")),
        "{e}"
    );
    let e = drill::parse(p, &format!("{base}\n[assessment]\n")).unwrap_err();
    assert!(
        matches!(&e, DrillError::Assessment { message, .. } if message.contains("gives no criterion")),
        "{e}"
    );
}
