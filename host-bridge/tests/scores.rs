//! `host-bridge scores` on a candump log of MoveScore frames encoded with the protocol crate.

use std::path::PathBuf;
use std::process::Command;

use host_bridge::bridge::cycle_frames;
use host_bridge::candump::{format_line, read_log};
use host_bridge::scores::{collect, table, Totals};
use protocol::*;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hb-scores-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn moves() -> [MoveScore; 3] {
    [
        MoveScore {
            cycle_time: 16.8,
            max_swing: 0.012,
            residual_swing: 0.0040,
            landing_speed: 0.21,
            align_error: 0.015,
            attempts: 1,
            collisions: 0,
            kind: MoveKind::Pick,
            hard_landing: false,
            ..MoveScore::default()
        },
        MoveScore {
            cycle_time: 78.2,
            max_swing: 0.050,
            residual_swing: 0.0310,
            landing_speed: 0.62,
            align_error: 0.042,
            attempts: 3,
            collisions: 1,
            kind: MoveKind::Place,
            hard_landing: true,
            ..MoveScore::default()
        },
        // Out of range on purpose: the encoder saturates (alignment 0.255 = "no target").
        MoveScore {
            cycle_time: 68.0,
            max_swing: 0.040,
            residual_swing: 0.5,
            landing_speed: 0.30,
            align_error: 1.0,
            attempts: 1,
            collisions: 0,
            kind: MoveKind::Pick,
            hard_landing: false,
            ..MoveScore::default()
        },
    ]
}

/// State frames with the three scores in between; optionally bad lines.
fn log_text(bad: bool) -> String {
    let mut lines = Vec::new();
    let m = moves();
    for k in 0..30u32 {
        let t = 1000.0 + f64::from(k) * 0.01;
        for f in cycle_frames(k as u8, t as f32) {
            lines.push(format_line(t, "can0", &f));
        }
        match k {
            5 => lines.push(format_line(t, "can0", &m[0].encode())),
            15 => lines.push(format_line(t, "can0", &m[1].encode())),
            25 => lines.push(format_line(t, "can0", &m[2].encode())),
            _ => {}
        }
        if bad && k == 10 {
            lines.push("not a candump line".into());
            let mut short = m[0].encode();
            short.len = 5;
            lines.push(format_line(t, "can0", &short));
        }
    }
    lines.join("\n") + "\n"
}

#[test]
fn table_numbers_from_encoded_frames() {
    let (entries, errs) = read_log(log_text(false).as_bytes());
    assert!(errs.is_empty());
    let s = collect(&entries, &errs);
    assert!(s.problems.is_empty());
    assert_eq!(s.rows.len(), 3);
    let m = moves();
    // Decoded within half a resolution step of what was encoded.
    for (r, want) in s.rows.iter().zip(&m).take(2) {
        assert!((r.score.cycle_time - want.cycle_time).abs() <= 0.005 + 1e-4);
        assert!((r.score.landing_speed - want.landing_speed).abs() <= 0.005 + 1e-6);
        assert_eq!((r.score.attempts, r.score.kind), (want.attempts, want.kind));
    }
    let top = MoveScore::SIGNALS.iter().find(|s| s.field == "residual_swing").unwrap().max as f32;
    assert!((s.rows[2].score.residual_swing - top).abs() < 1e-5, "saturated, not wrapped");
    assert!((s.rows[2].score.align_error - 0.255).abs() < 1e-5);

    let t = Totals::of(&s.rows);
    assert_eq!((t.moves, t.picks, t.places, t.hard_landings, t.attempts, t.collisions), (3, 2, 1, 1, 5, 1));
    assert!((t.cycle_time - 163.0).abs() < 0.02, "{}", t.cycle_time);
    assert!((t.mean_landing_speed.value - (0.21 + 0.62 + 0.30) / 3.0).abs() < 1e-3);
    assert!(!t.mean_landing_speed.at_least && t.mean_align_error.at_least);

    let text = table(&s.rows);
    let lines: Vec<&str> = text.lines().collect();
    // header (2 lines), 3 rows, rule, total, mean
    assert_eq!(lines.len(), 8, "{text}");
    let cols = |l: &str| l.split_whitespace().map(str::to_string).collect::<Vec<_>>();
    assert_eq!(
        cols(lines[2]),
        ["1", "pick", "1000.050", "16.80", "0.012", "0.0040", "0.21", "-", "0.015", "1", "0"]
    );
    assert_eq!(
        cols(lines[3]),
        ["2", "place", "1000.150", "78.20", "0.050", "0.0310", "0.62", "HARD", "0.042", "3", "1"]
    );
    assert_eq!(
        cols(lines[4]),
        ["3", "pick", "1000.250", "68.00", "0.040", ">=0.1022", "0.30", "-", ">=0.255", "1", "0"]
    );
    assert_eq!(cols(lines[6]), ["3", "total", "2", "pk,", "1", "pl", "163.00", "1", "5", "1"]);
    assert_eq!(cols(lines[7]), ["mean", "54.33", "0.034", ">=0.0457", "0.38", ">=0.104", "1.67", "0.33"]);
}

#[test]
fn cli_prints_the_table_and_reports_bad_lines() {
    let good = tmp("good.log");
    std::fs::write(&good, log_text(false)).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_host-bridge")).arg("scores").arg(&good).output().unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{out}");
    assert!(out.contains("HARD") && out.contains("total") && out.contains("mean"), "{out}");

    let bad = tmp("bad.log");
    let text = log_text(true);
    std::fs::write(&bad, &text).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_host-bridge")).arg("scores").arg(&bad).output().unwrap();
    let (out, err) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert_eq!(o.status.code(), Some(2), "{err}");
    let line_of = |needle: &str| text.lines().position(|l| l.contains(needle)).unwrap() + 1;
    let f = bad.display();
    let garbage = line_of("not a candump");
    assert!(err.contains(&format!("{f}:{garbage}:1: timestamp")), "{err}");
    // Column 24: the data of "(1000.100000) can0 130#…".
    assert!(
        err.contains(&format!("{f}:{}:24: MoveScore: ID 0x130: length 5, DBC says 8", garbage + 1)),
        "{err}"
    );
    // The good moves are still in the table.
    assert_eq!(out.lines().filter(|l| l.contains("pick") || l.contains("place")).count(), 3, "{out}");

    let empty = tmp("empty.log");
    std::fs::write(&empty, "").unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_host-bridge")).arg("scores").arg(&empty).output().unwrap();
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no MoveScore frames"));
}
