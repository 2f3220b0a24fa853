//! The binary as a user runs it: help, bad input, replay to a UDP listener, plot.

use std::net::UdpSocket;
use std::path::PathBuf;
use std::process::{Command, Output};
use std::time::Duration;

use host_bridge::bridge::{flags, VisualState, DATAGRAM_LEN};
use host_bridge::candump::format_line;
use protocol::*;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_host-bridge"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hb-cli-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn text(o: &Output) -> (String, String) {
    (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

#[test]
fn every_subcommand_has_help() {
    for sub in [
        vec!["run"],
        vec!["replay"],
        vec!["send"],
        vec!["decode"],
        vec!["plot"],
        vec!["scores"],
        vec!["demo-log"],
        vec!["send", "x", "wind"],
        vec!["send", "x", "fault"],
    ] {
        let o = bin().args(&sub).arg("--help").output().unwrap();
        let (out, _) = text(&o);
        assert!(o.status.success(), "{sub:?} --help failed");
        assert!(out.contains("Usage:"), "{sub:?}: {out}");
    }
}

/// A log with one of each kind of bad input between good frames.
fn bad_log() -> PathBuf {
    let mut lines = Vec::new();
    let good = SwingState { phi: 0.1, ..Default::default() }.encode();
    lines.push(format_line(1.0, "can0", &good)); // 1
    lines.push("this is not candump".to_string()); // 2: malformed
    lines.push(format_line(1.01, "can0", &Frame { id: 0x555, len: 2, data: [1, 2, 0, 0, 0, 0, 0, 0] })); // 3: unknown ID
    let mut trunc = good;
    trunc.len = 3;
    lines.push(format_line(1.02, "can0", &trunc)); // 4: truncated
    let mut hb = TxCounter::new().encode(&HostHeartbeat::default());
    hb.data[1] ^= 0x40; // 5: bad CRC (payload changed after sealing)
    lines.push(format_line(1.03, "can0", &hb));
    lines.push("(1.04) can0 103#00112233445566".to_string() + "7"); // 6: odd hex digits
    lines.push(format_line(1.05, "can0", &good)); // 7
    let p = tmp("bad.log");
    std::fs::write(&p, lines.join("\n") + "\n").unwrap();
    p
}

#[test]
fn decode_reports_every_bad_line_with_file_and_line_number() {
    let p = bad_log();
    let o = bin().arg("decode").arg(&p).output().unwrap();
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(2), "bad input must give a non-zero exit\n{out}\n{err}");
    let f = p.display().to_string();
    // FILE:LINE:COLUMN, the column at the field in question (ID for ID problems, else data).
    for (line, col, what) in [
        (2, 1, "is not \"(seconds)\""),
        (3, 17, "unknown CAN ID 0x555"),
        (4, 21, "length 3, DBC says 8"),
        (5, 21, "BadCrc"),
        (6, 17, "odd number"),
    ] {
        let needle = format!("{f}:{line}:{col}: ");
        let hit = err.lines().find(|l| l.starts_with(&needle));
        assert!(hit.is_some_and(|l| l.contains(what)), "missing {needle}…{what} in:\n{err}");
    }
    // The good frames are still decoded and the summary counts each kind.
    assert_eq!(out.matches("SwingState").count(), 2, "{out}");
    assert!(out.contains("phi=0.1000 rad"));
    assert!(out.contains("1 unknown ID, 1 wrong length"), "{out}");
    assert!(out.contains("1 bad CRC"));
    assert!(out.contains("2 malformed lines"));
}

#[test]
fn missing_files_and_interfaces_are_clear_errors() {
    let o = bin().args(["decode", "/nonexistent/x.log"]).output().unwrap();
    let (_, err) = text(&o);
    assert!(!o.status.success() && err.contains("/nonexistent/x.log"), "{err}");

    let o = bin().args(["run", "--can", "nosuchcan3", "--visual", "127.0.0.1:9"]).output().unwrap();
    let (_, err) = text(&o);
    assert!(!o.status.success());
    assert!(err.contains("\"nosuchcan3\""), "{err}");
    assert!(err.contains("ip link add dev vcan0 type vcan && sudo ip link set up vcan0"), "{err}");

    let o = bin().args(["send", "nosuchcan3", "reset"]).output().unwrap();
    assert!(!o.status.success() && text(&o).1.contains("nosuchcan3"));
    let o = bin().args(["send", "nosuchcan3", "fault", "bogus"]).output().unwrap();
    assert!(text(&o).1.contains("unknown fault \"bogus\""));
    let o = bin().args(["send", "nosuchcan3", "wind", "99"]).output().unwrap();
    assert!(text(&o).1.contains("outside"));
}

#[test]
fn replay_sends_decoded_snapshots_to_the_visual_pc() {
    let log = tmp("demo.log");
    let o = bin().args(["demo-log"]).arg(&log).args(["--seconds", "0.5"]).output().unwrap();
    assert!(o.status.success());
    let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    rx.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let addr = rx.local_addr().unwrap().to_string();
    let t0 = std::time::Instant::now();
    let o = bin().arg("replay").arg(&log).args(["--visual", &addr, "--speed", "2"]).output().unwrap();
    let elapsed = t0.elapsed().as_secs_f64();
    assert!(o.status.success(), "{:?}", text(&o));
    // 0.5 s of log at speed 2 takes about 0.25 s: original timing, scaled.
    assert!((0.2..2.0).contains(&elapsed), "replay took {elapsed} s");
    let mut buf = [0u8; 256];
    let mut got = Vec::new();
    while let Ok(n) = rx.recv(&mut buf) {
        assert_eq!(n, DATAGRAM_LEN);
        got.push(VisualState::from_bytes(&buf[..n]).unwrap());
        if got.len() == 50 {
            break;
        }
    }
    assert_eq!(got.len(), 50, "one datagram per 10 ms cycle");
    let last = got[49];
    assert_eq!(last.seq, 49);
    assert!(last.flags & flags::COMPLETE != 0);
    // demo-log: trolley x = 20 + t at t = 0.49 s.
    assert!((last.trolley_x - 20.49).abs() < 1e-3, "{}", last.trolley_x);
    assert!((last.hoist_l - 25.0).abs() < 1e-3);
}

#[test]
fn json_replay_and_plot() {
    let log = tmp("demo2.log");
    assert!(bin().arg("demo-log").arg(&log).args(["--seconds", "2"]).status().unwrap().success());
    let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    rx.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let addr = rx.local_addr().unwrap().to_string();
    assert!(bin()
        .arg("replay")
        .arg(&log)
        .args(["--visual", &addr, "--speed", "0", "--json"])
        .status()
        .unwrap()
        .success());
    let mut buf = [0u8; 2048];
    let n = rx.recv(&mut buf).unwrap();
    let v: serde_json::Value = serde_json::from_slice(&buf[..n]).unwrap();
    assert_eq!(v["seq"], 0);
    assert!((v["hoist_l"].as_f64().unwrap() - 25.0).abs() < 1e-3);

    let png = tmp("swing.png");
    let o = bin().arg("plot").arg(&log).arg("--out").arg(&png).output().unwrap();
    assert!(o.status.success(), "{:?}", text(&o));
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    assert!(bytes.len() > 20_000, "a plot with curves and text, not an empty image");
}
