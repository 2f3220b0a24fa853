//! The records database through its public API: a session stored and read back field for
//! field, the loop never waiting on a stalled writer, a killed writer leaving every finished
//! session intact, and the clear refusal of a locked, read-only, damaged or newer database.

use host_bridge::bridge::cycle_frames;
use host_bridge::playback;
use host_bridge::records::text::NameError;
use host_bridge::records::{
    query, schema, Criteria, EventKind, Problem, Recorder, RecordsError, SessionEnd, SessionInfo,
    SessionKind, WindSetting,
};
use host_bridge::wbv::ExposureSummary;
use protocol::{CanMessage, Frame, MoveKind, MoveScore};
use rusqlite::Connection;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("records-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn info(trainee: &str, seed: u64) -> SessionInfo {
    SessionInfo {
        cab: "cab 1".into(),
        trainee: trainee.into(),
        kind: SessionKind::Drill,
        name: "stack top".into(),
        assists: vec!["sway".into()],
        wind: Some(WindSetting { mean: 10.0, dir_deg: 90.0, gust: 0.15 }),
        seed: Some(seed),
        criteria: Some(Criteria { max_landing_mps: Some(0.3), max_attempts: Some(2), ..Default::default() }),
        expected_moves: Some(MOVES),
        scene: None,
    }
}

const MOVES: usize = 6;

/// Move `i` of session `seed`, as the cab sends it (on the DBC grid): the odd moves land
/// too hard.
fn score(seed: u64, i: usize) -> (Frame, MoveScore) {
    let s = MoveScore {
        kind: if i.is_multiple_of(2) { MoveKind::Pick } else { MoveKind::Place },
        cycle_time: 30.0 + seed as f32 + i as f32 * 0.37,
        max_swing: 0.05 + 0.001 * i as f32,
        residual_swing: 0.0042,
        landing_speed: if i % 2 == 1 { 0.41 } else { 0.12 },
        align_error: 0.0123,
        attempts: 1 + (i % 2) as u8,
        collisions: 0,
        assists: protocol::assist_bits([true, false, false]),
        ..Default::default()
    };
    let f = s.encode();
    (f, MoveScore::decode(&f).unwrap())
}

/// One session: frames of 10 ms cycles with a move every 20 cycles, an alarm, the end.
fn record(rec: &Recorder, trainee: &str, seed: u64) {
    let mut s = rec.begin(info(trainee, seed)).unwrap();
    s.event(0.0, EventKind::Instructor, "wind", "mean 10 m/s, dir 90°, gust 0.15");
    let mut n = 0;
    for c in 0..MOVES as u32 * 20 {
        let t = f64::from(c) * 0.01;
        for f in cycle_frames((c % 16) as u8, t as f32) {
            s.frame(t, &f);
        }
        if c % 20 == 19 {
            let (f, m) = score(seed, n);
            s.frame(t, &f);
            s.score(t, &f, &m);
            n += 1;
        }
    }
    s.event(0.5, EventKind::Alarm, "wind", "");
    let exposure =
        ExposureSummary { rms: 0.1, vdv: 0.2, a8: 0.01, t: 1.2, crest: 3.0, of_action_value: 0.02 };
    s.end(SessionEnd { sim_time: 1.19, finished: Some(true), exposure: Some(exposure) });
}

#[test]
fn a_session_is_read_back_field_for_field_with_its_verdict_log_and_csv() {
    let d = dir("roundtrip");
    let db = d.join("t.sqlite");
    let rec = Recorder::open(&db).unwrap();
    record(&rec, "Ana", 7);
    record(&rec, "Ana", 8);
    record(&rec, "Ben <b>", 9);
    rec.flush();
    assert_eq!(rec.stats().dropped, 0);
    assert_eq!(rec.stats().failed, 0, "{:?}", rec.stats().last_error);

    let c = schema::open_reader(&db).unwrap();
    let t = query::trainees(&c).unwrap();
    let names: Vec<(&str, i64)> = t.iter().map(|t| (t.name.as_str(), t.sessions)).collect();
    assert_eq!(names, [("Ana", 2), ("Ben <b>", 1)]);
    let sessions = query::sessions_of(&c, "Ana").unwrap().unwrap();
    assert_eq!(sessions.len(), 2);
    let s = &sessions[0];
    assert_eq!(
        (s.cab.as_str(), s.kind.as_str(), s.name.as_str(), s.seed),
        ("cab 1", "drill", "stack top", Some(7))
    );
    assert_eq!(s.assists, ["sway"]);
    assert_eq!(s.wind, Some(WindSetting { mean: 10.0, dir_deg: 90.0, gust: 0.15 }));
    assert!(s.ended.is_some() && s.ended.unwrap() >= s.started);
    assert_eq!((s.sim_time, s.finished, s.dropped), (Some(1.19), Some(true), 0));
    assert_eq!(s.moves.len(), MOVES);
    for (i, m) in s.moves.iter().enumerate() {
        let (f, want) = score(7, i);
        let got = m.score();
        // Bit for bit: the f32 the frame decoded to is what is stored and read back.
        for (a, b) in [
            (got.cycle_time, want.cycle_time),
            (got.max_swing, want.max_swing),
            (got.residual_swing, want.residual_swing),
            (got.landing_speed, want.landing_speed),
            (got.align_error, want.align_error),
        ] {
            assert_eq!(a.to_bits(), b.to_bits(), "move {i}: {a} vs {b}");
        }
        assert_eq!(got, want);
        assert_eq!(m.frame(), Some(f), "the frame's bytes as received");
        assert_eq!(m.n, i as i64 + 1);
        let hard = i % 2 == 1;
        assert_eq!(m.pass, Some(!hard));
        let failed: &[&str] = if hard { &["max_landing_mps"] } else { &[] };
        assert_eq!(m.failed, failed);
    }
    assert_eq!(s.pass, Some(false));
    assert_eq!(s.failed, ["max_landing_mps"], "attempts of 2 pass max_attempts = 2");
    let kinds: Vec<(&str, &str)> = s.events.iter().map(|e| (e.kind.as_str(), e.name.as_str())).collect();
    assert_eq!(kinds, [("instructor", "wind"), ("alarm", "wind")]);
    assert_eq!(s.exposure.map(|x| (x.rms, x.vdv, x.a8, x.t)), Some((0.1, 0.2, 0.01, 1.2)));

    let (row, play) = query::replay(&db, &c, s.id).unwrap();
    assert_eq!((row.id, play.span().0), (s.id, 0.0));
    assert!(matches!(query::replay(&db, &c, 999), Err(query::ReplayError::NoSession(999))));
    // The bus log beside the database plays back to the same scores.
    let log = query::bus_log_path(&db, s.bus_log.as_deref().unwrap()).unwrap();
    assert!(log.starts_with(&d), "{}", log.display());
    let played = playback::scores_of(&log).unwrap();
    let from_log: Vec<MoveScore> = played.iter().map(|p| p.1).collect();
    let stored: Vec<MoveScore> = s.moves.iter().map(|m| m.score()).collect();
    assert_eq!(from_log, stored);

    // The progress page: a plot per score with the criterion, the name escaped.
    let ben = query::sessions_of(&c, "Ben <b>").unwrap().unwrap();
    let page = host_bridge::records::progress::page("Ben <b>", &ben, "../");
    assert!(page.contains("Progress: Ben &lt;b&gt;") && !page.contains("<b>"), "escaped");
    assert_eq!(page.matches("<svg").count(), 6);
    assert!(page.contains("criterion 0.3") && page.contains("criterion 2"), "the bounds drawn");
    assert_eq!(page.matches("fill=\"#c33\"").count(), 6 * MOVES / 2, "the failed moves in red, in each plot");
    assert!(page.contains("href=\"../replay?session=3\"") && page.contains("fail: max_landing_mps"));
    assert!(
        !page.contains("<style") && !page.contains("<script") && !page.contains(" style="),
        "CSP: no inline style"
    );

    let csv = query::moves_csv(&c, "Ben <b>").unwrap().unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 1 + MOVES);
    assert_eq!(lines[0], query::CSV_COLUMNS.join(","));
    assert!(
        lines[2].starts_with("Ben <b>,3,") && lines[2].contains(",place,") && lines[2].contains(",0.41,")
    );
    assert!(query::moves_csv(&c, "nobody").unwrap().is_none());
    for bad in ["../etc/passwd", "/etc/passwd"] {
        assert!(
            matches!(query::bus_log_path(&db, bad), Err(query::ReplayError::LogPath(p)) if p == bad),
            "{bad}"
        );
    }
    // Dropped with no session open, the recorder closes the database: the WAL folded in.
    drop(c);
    drop(rec);
    assert!(!d.join("t.sqlite-wal").exists(), "the writer closed its connection");
}

#[test]
fn bad_names_and_criteria_are_refused_before_anything_is_written() {
    let rec = Recorder::open(&dir("names").join("t.sqlite")).unwrap();
    assert!(matches!(rec.begin(info("", 1)), Err(RecordsError::Trainee(NameError::Empty))));
    assert!(matches!(
        rec.begin(info(&"x".repeat(65), 1)),
        Err(RecordsError::Trainee(NameError::TooLong(65)))
    ));
    let mut bad = info("Ana", 1);
    bad.criteria = Some(Criteria { max_attempts: Some(99), ..Default::default() });
    assert!(matches!(rec.begin(bad), Err(RecordsError::Criteria(m)) if m.contains("max_attempts")));
    rec.flush();
    let c = schema::open_reader(rec.path()).unwrap();
    assert!(query::trainees(&c).unwrap().is_empty());
}

#[test]
fn a_stalled_writer_never_makes_the_loop_wait_and_a_full_queue_is_counted() {
    let db = dir("stall").join("t.sqlite");
    let rec = Recorder::with_capacity(&db, 256).unwrap();
    let (f, m) = score(1, 0);
    let mut s = rec.begin(info("Ana", 1)).unwrap();
    rec.flush();
    // Another program holds the write lock: the writer waits for it, the loop must not.
    let other = Connection::open(&db).unwrap();
    other.execute_batch("BEGIN EXCLUSIVE").unwrap();
    const SENT: u64 = 20_000;
    let (done_tx, done) = std::sync::mpsc::channel();
    let loop_thread = std::thread::spawn(move || {
        let mut accepted = 0u64;
        for i in 0..SENT {
            accepted += u64::from(s.score(i as f64 * 1e-3, &f, &m));
        }
        let _ = done_tx.send(accepted);
        s
    });
    // A send that waited would wait for the lock released below, so never return.
    let accepted = done.recv_timeout(Duration::from_secs(30)).expect("the loop waited on the database");
    let stats = rec.stats();
    assert!(accepted < SENT, "the queue filled while the writer was stalled");
    assert_eq!(stats.dropped, SENT - accepted, "every refused record is counted");
    assert!(accepted <= 256 + host_bridge::records::writer::MAX_BATCH as u64, "{accepted}");
    other.execute_batch("COMMIT").unwrap();
    let s = loop_thread.join().unwrap();
    assert_eq!(s.dropped(), SENT - accepted, "the session counts its own");
    s.end(SessionEnd::default());
    rec.flush();
    let c = schema::open_reader(&db).unwrap();
    let rows = query::sessions_of(&c, "Ana").unwrap().unwrap();
    assert_eq!(rows[0].moves.len() as u64, accepted, "every accepted record was written after the lock");
    assert_eq!(rows[0].dropped as u64, SENT - accepted, "the session's row says how many were lost");
}

/// Set in the child of the kill test: the database it writes to.
const KILL_CHILD: &str = "RECORDS_KILL_CHILD";

/// The child of the kill test (does nothing in a normal run): sessions back to back, a line
/// on stdout after each has been written.
#[test]
fn kill_child() {
    let Some(db) = std::env::var_os(KILL_CHILD) else { return };
    let rec = Recorder::open(Path::new(&db)).unwrap();
    let first: u64 = std::env::var("RECORDS_KILL_SEED").unwrap().parse().unwrap();
    for seed in first.. {
        record(&rec, "Ana", seed);
        rec.flush();
        println!("finished {seed}");
    }
}

#[test]
fn a_kill_during_writes_leaves_the_database_whole_and_every_finished_session_intact() {
    let d = dir("kill");
    let db = d.join("t.sqlite");
    let exe = std::env::current_exe().unwrap();
    let mut finished = 0u64;
    let mut open_before = 0;
    for round in 0..3u64 {
        let mut child = Command::new(&exe)
            .args(["--exact", "kill_child", "--nocapture", "--test-threads", "1"])
            .env(KILL_CHILD, &db)
            .env("RECORDS_KILL_SEED", (round * 1000).to_string())
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
        let mut seen = 0;
        while seen < 3 {
            let l = lines.next().expect("the child stopped").unwrap();
            seen += u32::from(l.starts_with("finished"));
        }
        // Killed in the middle of the next session's writes, at a different point each round.
        std::thread::sleep(Duration::from_millis(3 + 7 * round));
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();

        let c = Connection::open(&db).unwrap();
        let check: String = c.query_row("PRAGMA integrity_check", [], |r| r.get(0)).unwrap();
        assert_eq!(check, "ok", "round {round}");
        drop(c);
        let c = schema::open_reader(&db).unwrap();
        let sessions = query::sessions_of(&c, "Ana").unwrap().unwrap();
        let done: Vec<_> = sessions.iter().filter(|s| s.ended.is_some()).collect();
        assert!(done.len() as u64 >= finished + 3, "round {round}: earlier sessions kept");
        // Each kill leaves at most the session it interrupted open (named unfinished).
        let open = sessions.len() - done.len();
        assert!(open <= open_before + 1, "round {round}: {open} open, {open_before} before");
        open_before = open;
        eprintln!("round {round}: {} finished, {} open", done.len(), sessions.len() - done.len());
        for s in &done {
            let seed = s.seed.unwrap() as u64;
            assert_eq!(s.moves.len(), MOVES, "session {seed}");
            for (i, m) in s.moves.iter().enumerate() {
                assert_eq!(m.score(), score(seed, i).1, "session {seed} move {i}");
            }
            assert_eq!(s.events.len(), 2);
            assert!(s.exposure.is_some() && s.pass == Some(false));
            let log = query::bus_log_path(&db, s.bus_log.as_deref().unwrap()).unwrap();
            let played: Vec<MoveScore> = playback::scores_of(&log).unwrap().iter().map(|p| p.1).collect();
            assert_eq!(played.len(), MOVES, "session {seed}: the whole bus log");
        }
        finished = done.len() as u64;
        // It opens for writing again (the WAL recovered) and takes more sessions.
        drop(Recorder::open(&db).unwrap());
    }
}

#[test]
fn a_locked_damaged_or_newer_database_gets_a_clear_error() {
    let d = dir("bad");
    // Locked: another program is writing it.
    let db = d.join("locked.sqlite");
    drop(Recorder::open(&db).unwrap());
    let other = Connection::open(&db).unwrap();
    other.execute_batch("BEGIN EXCLUSIVE; INSERT INTO trainees (name, created) VALUES ('x', 0)").unwrap();
    let e = Recorder::open(&db).err().unwrap();
    assert_eq!(e.problem, Problem::Locked, "{e}");
    assert!(e.to_string().contains("locked by another program"), "{e}");
    other.execute_batch("ROLLBACK").unwrap();

    // Damaged: a records database with a page overwritten.
    let db = d.join("damaged.sqlite");
    let rec = Recorder::open(&db).unwrap();
    for k in 0..20 {
        record(&rec, "Ana", k);
    }
    drop(rec);
    let c = Connection::open(&db).unwrap();
    c.execute_batch("PRAGMA wal_checkpoint(TRUNCATE)").unwrap();
    drop(c);
    let mut bytes = std::fs::read(&db).unwrap();
    let page = 4096;
    assert!(bytes.len() > 4 * page);
    for b in &mut bytes[2 * page..3 * page] {
        *b = 0xA5;
    }
    std::fs::write(&db, &bytes).unwrap();
    let e = Recorder::open(&db).err().unwrap();
    assert_eq!(e.problem, Problem::Corrupt, "{e}");
    assert!(e.to_string().contains("damaged"), "{e}");

    // Newer: a later schema version.
    let db = d.join("newer.sqlite");
    drop(Recorder::open(&db).unwrap());
    Connection::open(&db).unwrap().pragma_update(None, "user_version", 9).unwrap();
    let e = Recorder::open(&db).err().unwrap();
    assert_eq!(e.problem, Problem::Newer);
    assert!(e.to_string().contains("schema version 9"), "{e}");
}

/// Set in the child of the read-only test: the database to open.
const RO_CHILD: &str = "RECORDS_READ_ONLY_CHILD";

/// The child of the read-only test (does nothing in a normal run).
#[test]
fn read_only_child() {
    let Some(db) = std::env::var_os(RO_CHILD) else { return };
    let e = Recorder::open(Path::new(&db)).expect_err("a read-only database opened for writing");
    assert_eq!(e.problem, Problem::ReadOnly, "{e}");
    assert!(e.to_string().contains("cannot be written"), "{e}");
    println!("refused: {e}");
}

#[test]
fn a_read_only_database_gets_a_clear_error() {
    use std::os::unix::fs::PermissionsExt;
    let d = dir("ro");
    let db = d.join("ro.sqlite");
    let rec = Recorder::open(&db).unwrap();
    record(&rec, "Ana", 1);
    drop(rec);
    std::fs::set_permissions(&db, std::fs::Permissions::from_mode(0o444)).unwrap();
    // Root writes any file: the child then runs as nobody.
    let root = unsafe { libc_geteuid() } == 0;
    let exe = std::env::current_exe().unwrap();
    let mut cmd = if root {
        std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o755)).unwrap();
        let mut c = Command::new("setpriv");
        c.args(["--reuid=65534", "--regid=65534", "--clear-groups"]).arg(&exe);
        c
    } else {
        Command::new(&exe)
    };
    let out = cmd.args(["--exact", "read_only_child", "--nocapture"]).env(RO_CHILD, &db).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && stdout.contains("refused:"),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

extern "C" {
    #[link_name = "geteuid"]
    fn libc_geteuid() -> u32;
}
