//! The `sitl` binary as a user meets it: outputs, and clear errors for bad files.

use std::path::PathBuf;
use std::process::Command;

fn sitl(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_sitl")).args(args).output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

/// A file in a directory of its own (tests run in parallel and reuse names).
fn tmp(name: &str, text: &str) -> PathBuf {
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("sitl-cli-{}-{n}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn paper_case_writes_the_model_columns_every_10_ms() {
    let (ok, stdout, stderr) = sitl(&["paper-case", "--csv", "-"]);
    assert!(ok, "{stderr}");
    let mut lines = stdout.lines();
    assert_eq!(lines.next().unwrap(), "t,x,xd,y,yd,l,ld,phi,phid,theta,thetad,tension");
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 3001);
    assert!((rows[1][0] - 0.01).abs() < 1e-12);
    // MODEL.md §7: x(30 s) ≈ 40.1 m.
    assert!((rows[3000][1] - 40.1).abs() < 0.05, "{}", rows[3000][1]);
    assert!(stderr.contains("30000 ticks"));
}

#[test]
fn drive_follows_references_and_every_sets_the_interval() {
    let refs = tmp("refs.csv", "t,n0_hoist,n0_trolley,n0_gantry\n0,0,0,0\n2,600,0,-1000\n");
    let (ok, stdout, stderr) = sitl(&[
        "drive",
        "--refs",
        refs.to_str().unwrap(),
        "--l0",
        "30",
        "--y0",
        "100",
        "--every",
        "0.5",
        "--f64",
        "--csv",
        "-",
    ]);
    assert!(ok, "{stderr}");
    let rows: Vec<Vec<f64>> =
        stdout.lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 5);
    let last = rows.last().unwrap();
    assert!(last[5] < 30.0, "hoisting shortens the rope: {}", last[5]);
    assert!(last[3] < 100.0 && last[4] < 0.0, "gantry moves towards −Y");
}

#[test]
fn bad_files_give_file_line_column() {
    let cases = [
        ("t,n0_hoist,n0_trolley,n0_gantry\n0,0,0,0\n1,0,abc,0\n", "refs.csv:3:5", "expected a number"),
        ("t,n0_hoist,n0_trolley\n0,0,0\n", "refs.csv:1:1", "missing column `n0_gantry`"),
        ("t,n0_hoist,n0_trolley,n0_gantry,speed\n", "refs.csv:1:33", "unknown column `speed`"),
        ("t,n0_hoist,n0_trolley,n0_gantry\n0,0,0,0\n0,1,1,1\n", "refs.csv:3:1", "must increase"),
        ("t,n0_hoist,n0_trolley,n0_gantry\n0,0,0\n", "refs.csv:2:6", "missing cell"),
        ("t,n0_hoist,n0_trolley,n0_gantry\n0,NaN,0,0\n", "refs.csv:2:3", "must be finite"),
        ("", "refs.csv:1:1", "empty file"),
    ];
    for (text, at, what) in cases {
        let refs = tmp("refs.csv", text);
        let (ok, _, stderr) = sitl(&["drive", "--refs", refs.to_str().unwrap(), "--csv", "-"]);
        assert!(!ok, "{text:?} must fail");
        assert!(stderr.contains(at) && stderr.contains(what), "{text:?}: {stderr}");
    }
    let params = tmp("p.toml", "[trolley]\nk = 28.5\nkk = 1\n");
    let (ok, _, stderr) = sitl(&["paper-case", "--params", params.to_str().unwrap(), "--csv", "-"]);
    assert!(!ok && stderr.contains("p.toml:3:1: unknown field `kk`"), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "one line: {stderr}");
    let (ok, _, stderr) = sitl(&["paper-case", "--every", "0.0005", "--csv", "-"]);
    assert!(!ok && stderr.contains("--every"), "{stderr}");
}

#[test]
fn a_model_fault_stops_the_run_with_the_rows_kept() {
    let refs = tmp("up.csv", "t,n0_hoist,n0_trolley,n0_gantry\n0,1480,0,0\n60,1480,0,0\n");
    let out = refs.with_file_name("up-out.csv");
    let (ok, _, stderr) =
        sitl(&["drive", "--refs", refs.to_str().unwrap(), "--l0", "8", "--csv", out.to_str().unwrap()]);
    assert!(!ok && stderr.contains("rope too short"), "{stderr}");
    let text = std::fs::read_to_string(&out).unwrap();
    let last: Vec<f64> = text.lines().last().unwrap().split(',').map(|v| v.parse().unwrap()).collect();
    assert!(text.lines().count() > 100 && last[5] < 1.1, "rows up to the fault are kept");
}

#[test]
fn every_subcommand_has_help() {
    for sub in ["paper-case", "drive", "replay"] {
        let (ok, stdout, _) = sitl(&[sub, "--help"]);
        assert!(ok && stdout.contains("--csv") && stdout.contains("--params"), "{sub}: {stdout}");
    }
}

#[test]
fn the_default_job_s_candump_log_gives_host_bridge_its_move_scores() {
    // The main job writes every frame; host-bridge's score table reads the moves back.
    let dir = std::env::temp_dir().join(format!("sitl-scores-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("cycle.log");
    let (ok, stdout, stderr) = sitl(&["--candump", log.to_str().unwrap()]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("2 moves scored"), "{stdout}");
    let (entries, errors) =
        host_bridge::candump::read_log(std::io::BufReader::new(std::fs::File::open(&log).unwrap()));
    assert!(errors.is_empty(), "{:?}", errors.first().map(|e| &e.msg));
    let scores = host_bridge::scores::collect(&entries, &errors);
    assert!(scores.problems.is_empty(), "{:?}", scores.problems);
    let kinds: Vec<_> = scores.rows.iter().map(|r| r.score.kind).collect();
    assert_eq!(kinds, [protocol::MoveKind::Pick, protocol::MoveKind::Place]);
    for r in &scores.rows {
        assert!(r.score.align_error <= 0.043 && !r.score.hard_landing, "{:?}", r.score);
    }
    // Sent at the end of each move: the place's frame is over 60 s after the pick's.
    assert!(scores.rows[1].time - scores.rows[0].time > 60.0);
    println!("{}", host_bridge::scores::table(&scores.rows));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn shift_repeats_the_same_run_and_reports_each_cpu_time() {
    // 40 s: the first pick (at 14 s) is scored.
    let (ok, stdout, stderr) = sitl(&["shift", "--minutes", "0.667", "--runs", "2"]);
    assert!(ok, "{stderr}");
    assert_eq!(stderr.matches("sitl: shift run ").count(), 2, "{stderr}");
    assert!(stderr.contains("run 2/2: 40020 ticks, 1 moves"), "{stderr}");
    assert!(stdout.contains("ticks                        40020 (40.0 s simulated)"), "{stdout}");
    assert!(stdout.contains("over 2 runs"), "{stdout}");
    // The Controller's own time, from the runs timed apart.
    let line = stdout.lines().find(|l| l.contains("the Controller's ticks alone")).expect("Controller line");
    // "min / median / max A / B / C s": three figures, ordered, the smallest above zero.
    let figures: Vec<f64> = line
        .split("min / median / max ")
        .nth(1)
        .and_then(|r| r.split(" s").next())
        .map(|r| r.split(" / ").filter_map(|v| v.trim().parse().ok()).collect())
        .unwrap_or_default();
    assert_eq!(figures.len(), 3, "{line}");
    assert!(figures[0] > 0.0 && figures[0] <= figures[1] && figures[1] <= figures[2], "{line}");
    let (ok, _, stderr) = sitl(&["shift", "--minutes", "0"]);
    assert!(!ok && stderr.contains("0 min is outside"), "{stderr}");
}
