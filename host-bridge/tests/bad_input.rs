//! Bad input on every surface, as a careless or hostile user gives it: each case is one
//! probe that once hung, panicked, filled the disk or passed silently. Each must now exit
//! with status 2 and one line naming the place (FILE:LINE:COLUMN or the option), in
//! bounded time: the binary runs under a time limit and is killed past it.

use std::ffi::OsStr;
use std::io::Read;
use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use host_bridge::bridge::{cycle_frames, VisualState, RANGE_SOURCES};
use host_bridge::candump::format_line;
use protocol::*;

const LIMIT: Duration = Duration::from_secs(5);

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hb-bad-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// Runs host-bridge, killing it (and failing) after `limit`.
fn run<S: AsRef<OsStr>>(args: &[S], limit: Duration) -> (Option<i32>, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_host-bridge"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Read both pipes on threads so a chatty child cannot block on a full pipe.
    let mut so = child.stdout.take().unwrap();
    let mut se = child.stderr.take().unwrap();
    let out = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = so.read_to_string(&mut s);
        s
    });
    let err = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = se.read_to_string(&mut s);
        s
    });
    let start = Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break st;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            let args: Vec<_> = args.iter().map(|a| a.as_ref().to_string_lossy().into_owned()).collect();
            panic!("host-bridge {args:?} still running after {limit:?}: killed");
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    (status.code(), out.join().unwrap(), err.join().unwrap())
}

fn args<'a>(v: &[&'a OsStr]) -> Vec<&'a OsStr> {
    v.to_vec()
}

fn os(s: &str) -> &OsStr {
    OsStr::new(s)
}

/// A UDP listener that must receive nothing.
fn silent_listener() -> (UdpSocket, String) {
    let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    rx.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
    let addr = rx.local_addr().unwrap().to_string();
    (rx, addr)
}

fn nothing_received(rx: &UdpSocket) -> bool {
    rx.recv(&mut [0u8; 256]).is_err()
}

fn write_log(name: &str, lines: &[String]) -> PathBuf {
    let p = tmp(name);
    std::fs::write(&p, lines.join("\n") + "\n").unwrap();
    p
}

/// `cycles` complete state cycles, 10 ms apart from `t0`.
fn cycles(t0: f64, cycles: u8) -> Vec<String> {
    let mut lines = Vec::new();
    for k in 0..cycles {
        let t = t0 + f64::from(k) * 0.01;
        for f in cycle_frames(k, t as f32) {
            lines.push(format_line(t, "can0", &f));
        }
    }
    lines
}

#[test]
fn log_readers_refuse_a_directory_at_once() {
    let dir = tmp("a-directory");
    std::fs::create_dir_all(&dir).unwrap();
    let d = dir.as_os_str();
    for a in [
        args(&[os("decode"), d]),
        args(&[os("scores"), d]),
        args(&[os("plot"), d, os("--out"), tmp("dir.png").as_os_str()]),
        args(&[os("replay"), d, os("--visual"), os("127.0.0.1:9")]),
    ] {
        let t = Instant::now();
        let (code, _, err) = run(&a, LIMIT);
        assert_eq!(code, Some(2), "{a:?}: {err}");
        assert!(t.elapsed() < Duration::from_secs(1), "{a:?} took {:?}", t.elapsed());
        assert_eq!(
            err.trim(),
            format!("host-bridge: {}: is a directory; expected a candump -L log file", dir.display())
        );
    }
}

#[test]
fn log_readers_refuse_fifos_and_devices_without_blocking() {
    let fifo = tmp("a-fifo");
    let _ = std::fs::remove_file(&fifo);
    let made = Command::new("mkfifo").arg(&fifo).status().is_ok_and(|s| s.success());
    let mut cases = vec![(PathBuf::from("/dev/zero"), "a character device")];
    if made {
        cases.push((fifo.clone(), "a FIFO"));
    } else {
        eprintln!("mkfifo not available: FIFO case skipped");
    }
    for (p, kind) in cases {
        let (code, _, err) = run(&[os("decode"), p.as_os_str()], LIMIT);
        assert_eq!(code, Some(2), "{err}");
        assert!(
            err.contains(&format!("{}: is {kind}; expected a candump -L log file", p.display())),
            "{err}"
        );
    }
}

#[test]
fn an_overlong_line_is_an_error_not_an_allocation() {
    let p = tmp("long-line.log");
    let mut text = cycles(1000.0, 1).join("\n");
    text.push('\n');
    text.push_str(&"0".repeat(20_000_000));
    std::fs::write(&p, text).unwrap();
    let (code, _, err) = run(&[os("decode"), p.as_os_str()], LIMIT);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains(&format!("{}:9:257: line longer than 256 bytes", p.display())), "{err}");
}

#[test]
fn replay_refuses_a_timestamp_1e20_s_after_the_first() {
    let mut lines = cycles(1000.0, 2);
    lines.push("(1e20) can0 100#00".into());
    let n = lines.len();
    let p = write_log("far-future.log", &lines);
    let (rx, addr) = silent_listener();
    let (code, _, err) = run(&[os("replay"), p.as_os_str(), os("--visual"), os(&addr)], LIMIT);
    assert_eq!(code, Some(2), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.contains(&format!("{}:{n}:2: timestamp \"1e20\" is beyond 1e10 s", p.display())), "{err}");
    assert!(err.contains("1 bad line; nothing sent"), "{err}");
    assert!(nothing_received(&rx), "a refused log sends nothing");
}

#[test]
fn replay_options_out_of_range_are_refused_by_name() {
    let p = write_log("good-for-options.log", &cycles(1000.0, 2));
    let (rx, addr) = silent_listener();
    for (opt, v) in [
        ("--speed", "1e-300"),
        ("--speed", "NaN"),
        ("--speed", "inf"),
        ("--speed", "-1"),
        ("--speed", "1001"),
        ("--max-gap", "0"),
        ("--max-gap", "-5"),
        ("--max-gap", "1e300"),
    ] {
        let (code, _, err) =
            run(&[os("replay"), p.as_os_str(), os("--visual"), os(&addr), os(opt), os(v)], LIMIT);
        assert_eq!(code, Some(2), "{opt} {v}: {err}");
        assert!(err.contains(&format!("invalid value '{v}' for '{opt} <")), "{opt} {v}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    assert!(nothing_received(&rx));
    let (code, _, err) = run(
        &[os("run"), os("--can"), os("x"), os("--visual"), os(&addr), os("--duration"), os("nan")],
        LIMIT,
    );
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("invalid value 'nan' for '--duration <"), "{err}");
}

#[test]
fn replay_refuses_relative_timestamps_mixed_with_epoch_ones_at_once() {
    let mut lines = cycles(0.5, 2);
    lines.extend(cycles(1_700_000_000.0, 1));
    let p = write_log("mixed.log", &lines);
    let (rx, addr) = silent_listener();
    let t = Instant::now();
    let (code, _, err) = run(&[os("replay"), p.as_os_str(), os("--visual"), os(&addr)], LIMIT);
    assert!(t.elapsed() < Duration::from_secs(1), "no sleeping: {:?}", t.elapsed());
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains(&format!(
            "{}:17:1: epoch timestamp 1700000000.000000 in a log that starts with relative time 0.500000 at line 1",
            p.display()
        )),
        "{err}"
    );
    assert!(nothing_received(&rx));
}

#[test]
fn timestamps_going_backwards_name_the_line() {
    let mut lines = cycles(1000.0, 2);
    lines.insert(3, format_line(999.0, "can0", &SwingState::default().encode()));
    let p = write_log("backwards.log", &lines);
    let want = format!("{}:4:1: timestamp 999.000000 is before 1000.000000 at line 3", p.display());
    let (code, _, err) = run(&[os("decode"), p.as_os_str()], LIMIT);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains(&want), "{err}");
    let (rx, addr) = silent_listener();
    let (code, _, err) = run(&[os("replay"), p.as_os_str(), os("--visual"), os(&addr)], LIMIT);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains(&want), "{err}");
    assert!(nothing_received(&rx));
}

#[test]
fn replay_reports_and_skips_a_gap_longer_than_max_gap() {
    let mut lines = cycles(1000.0, 3);
    let before = lines.len();
    lines.extend(cycles(2000.0, 3));
    let p = write_log("gap.log", &lines);
    let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    rx.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    let addr = rx.local_addr().unwrap().to_string();
    let t = Instant::now();
    let (code, _, err) = run(&[os("replay"), p.as_os_str(), os("--visual"), os(&addr)], LIMIT);
    assert!(t.elapsed() < Duration::from_secs(2), "the 1000 s pause is not waited for: {:?}", t.elapsed());
    assert_eq!(code, Some(0), "a gap is reported, not an error: {err}");
    assert!(
        err.contains(&format!(
            "{}:{}:1: gap of 999.980 s after line {before} is longer than --max-gap 10 s; skipped",
            p.display(),
            before + 1
        )),
        "{err}"
    );
    let mut got = 0;
    while rx.recv(&mut [0u8; 256]).is_ok() {
        got += 1;
        if got == 6 {
            break;
        }
    }
    assert_eq!(got, 6, "every cycle on both sides of the gap is sent");
}

#[test]
fn demo_log_seconds_is_bounded_and_nothing_is_written_over_it() {
    let out = tmp("demo-bounded.log");
    let _ = std::fs::remove_file(&out);
    for v in ["1e30", "3601", "0", "-1", "NaN"] {
        let (code, _, err) = run(&[os("demo-log"), out.as_os_str(), os("--seconds"), os(v)], LIMIT);
        assert_eq!(code, Some(2), "{v}: {err}");
        assert!(err.contains(&format!("invalid value '{v}' for '--seconds <SECONDS>'")), "{v}: {err}");
        assert!(err.contains("at most 3600") || err.contains("not finite"), "{v}: {err}");
        assert!(!out.exists(), "{v}: nothing written");
    }
    let (code, _, err) = run(&[os("demo-log"), std::env::temp_dir().as_os_str()], LIMIT);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("is a directory; expected a file to write"), "{err}");
}

/// A log of good cycles with a LeverEcho frame truncated to 5 bytes in the middle.
fn truncated_log(name: &str) -> (PathBuf, usize) {
    let mut lines = cycles(1000.0, 3);
    let mut short = LeverEcho::default().encode();
    short.len = 5;
    lines.insert(8, format_line(1000.005, "can0", &short));
    (write_log(name, &lines), 9)
}

#[test]
fn replay_reports_a_truncated_frame_with_its_place_and_exits_2() {
    let (p, line) = truncated_log("truncated.log");
    let (_rx, addr) = silent_listener();
    let (code, _, err) =
        run(&[os("replay"), p.as_os_str(), os("--visual"), os(&addr), os("--speed"), os("0")], LIMIT);
    assert_eq!(code, Some(2), "{err}");
    // "(1000.005000) can0 " is 19 characters: the data starts at column 24.
    assert!(err.contains(&format!("{}:{line}:24: ID 0x106: length 5, DBC says 8", p.display())), "{err}");
    assert!(err.contains("; 1 problem"), "{err}");
}

#[test]
fn plot_reports_short_frames_and_exits_2() {
    let (p, line) = truncated_log("truncated-plot.log");
    let png = tmp("truncated.png");
    let (code, _, err) = run(&[os("plot"), p.as_os_str(), os("--out"), png.as_os_str()], LIMIT);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains(&format!("{}:{line}:24: ID 0x106: length 5, DBC says 8", p.display())), "{err}");
    assert!(err.contains("plot: 1 problem in"), "{err}");
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn plot_never_writes_over_its_input_or_leaves_partial_output() {
    let dir = tmp("plot-out");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // Named as a PNG, so the name passes and the same-file guard is what refuses.
    let log = dir.join("in.png");
    std::fs::write(&log, cycles(1000.0, 5).join("\n") + "\n").unwrap();
    let before = std::fs::read(&log).unwrap();

    let (code, _, err) = run(&[os("plot"), log.as_os_str(), os("--out"), log.as_os_str()], LIMIT);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains(&format!("--out {}: is also the input; choose another output path", log.display())),
        "{err}"
    );
    assert_eq!(std::fs::read(&log).unwrap(), before, "the input is untouched");

    let (code, _, err) = run(&[os("plot"), log.as_os_str(), os("--out"), dir.as_os_str()], LIMIT);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--out") && err.contains("ending in .png"), "{err}");

    // A malformed line: refused before anything is written.
    let bad = dir.join("bad.log");
    std::fs::write(&bad, "not candump\n").unwrap();
    let png = dir.join("out.png");
    let (code, _, err) = run(&[os("plot"), bad.as_os_str(), os("--out"), png.as_os_str()], LIMIT);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains(&format!("{}:1:1: timestamp \"not\" is not \"(seconds)\"", bad.display())), "{err}");
    assert!(err.contains("1 bad line; nothing plotted"), "{err}");
    assert_eq!(files_in(&dir), ["bad.log", "in.png"], "no output, no temporary file");

    let (code, _, err) =
        run(&[os("plot"), log.as_os_str(), os("--out"), png.as_os_str()], Duration::from_secs(60));
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(files_in(&dir), ["bad.log", "in.png", "out.png"], "the finished PNG only");
}

#[test]
fn send_takes_negative_numbers_as_values_and_range_checks_them() {
    let state = tmp("send-state.json");
    let _ = std::fs::remove_file(&state);
    let base = [os("send"), os("--state"), state.as_os_str(), os("nosuchcan5")];
    let with = |rest: &[&str]| {
        let mut a = base.to_vec();
        a.extend(rest.iter().map(|s| os(s)));
        run(&a, LIMIT)
    };
    let (code, _, err) = with(&["wind", "5", "-90"]);
    assert!(!err.contains("unexpected argument"), "{err}");
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("CAN interface \"nosuchcan5\" does not exist"), "{err}");
    for (rest, want) in [
        (&["wind", "-5"][..], "wind speed [m/s] -5 outside 0..=50"),
        (&["gusts", "-0.2"][..], "gust intensity -0.2 outside 0..=0.63"),
        (&["scenario", "-1"][..], "invalid value '-1'"),
        (&["scenario", "64"][..], "scenario 64 outside 0..=63 (the DBC's InstructorScenario)"),
        (&["wind", "5", "-361"][..], "expected degrees from -360 to 360"),
    ] {
        let (code, _, err) = with(rest);
        assert_eq!(code, Some(2), "{rest:?}: {err}");
        assert!(err.contains(want), "{rest:?}: {err}");
    }
    assert!(!state.exists(), "nothing sent, nothing saved");

    std::fs::write(&state, "{\"wind_mean\": x").unwrap();
    let (code, _, err) = with(&["reset"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains(&format!(
            "{}:1:15: expected value; expected the JSON written by 'send'",
            state.display()
        )),
        "{err}"
    );
    let (code, _, err) =
        run(&[os("send"), os("--state"), std::env::temp_dir().as_os_str(), os("x"), os("reset")], LIMIT);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("is a directory; expected a JSON state file"), "{err}");
}

/// Two cycles; the second's LeverEcho has hoist = 2.04 (raw 2040; DBC range -1..1), then
/// an InstructorCmd with wind_mean = 51.1 m/s (raw 511; DBC range 0..50), sealed.
fn out_of_range_log() -> (PathBuf, usize, usize) {
    let mut lines = cycles(1000.0, 1);
    let mut second = cycle_frames(1, 0.01);
    let lever = second.len() - 1;
    second[lever].data[0] = 0xF8;
    second[lever].data[1] = (second[lever].data[1] & 0xF0) | 0x07;
    lines.extend(second.iter().map(|f| format_line(1000.01, "can0", f)));
    let lever_line = lines.len();
    let mut cmd = InstructorCmd { wind_mean: 50.0, ..Default::default() }.encode();
    let wind = InstructorCmd::SIGNALS.iter().find(|s| s.field == "wind_mean").unwrap();
    let all_ones = ((1u64 << wind.size) - 1) << wind.start;
    cmd.data = (u64::from_le_bytes(cmd.data) | all_ones).to_le_bytes();
    seal(&mut cmd, 0);
    lines.push(format_line(1000.02, "can0", &cmd));
    (write_log("out-of-range.log", &lines), lever_line, lines.len())
}

#[test]
fn out_of_range_values_are_marked_in_decode_and_clamped_and_flagged_on_replay() {
    let (p, lever_line, cmd_line) = out_of_range_log();
    let f = p.display();
    let (code, out, err) = run(&[os("decode"), p.as_os_str()], LIMIT);
    assert_eq!(code, Some(2), "{err}");
    assert!(out.contains("hoist=2.0400 !range"), "{out}");
    assert!(out.contains("wind_mean=51.1000 m/s !range"), "{out}");
    assert_eq!(out.matches("!range").count(), 3, "two values plus the summary: {out}");
    assert!(out.contains("0 malformed lines, 2 values out of DBC range (!range)"), "{out}");
    assert!(
        err.contains(&format!("{f}:{lever_line}:24: LeverEcho.hoist = 2.040 outside the DBC range -1..=1")),
        "{err}"
    );
    assert!(
        err.contains(&format!(
            "{f}:{cmd_line}:24: InstructorCmd.wind_mean = 51.1 outside the DBC range 0..=50"
        )),
        "{err}"
    );

    let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
    rx.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    let addr = rx.local_addr().unwrap().to_string();
    let (code, _, err) =
        run(&[os("replay"), p.as_os_str(), os("--visual"), os(&addr), os("--speed"), os("0")], LIMIT);
    assert_eq!(code, Some(2), "out-of-range values are bad input: {err}");
    assert!(err.contains(&format!("{f}:{lever_line}:24: LeverEcho.hoist = 2.040")), "{err}");
    let next = || {
        let mut buf = [0u8; 256];
        let n = rx.recv(&mut buf).unwrap();
        VisualState::from_bytes(&buf[..n]).unwrap()
    };
    let (first, second) = (next(), next());
    assert_eq!(first.out_of_range, 0);
    let lever_bit = RANGE_SOURCES.iter().position(|&id| id == LeverEcho::ID).unwrap();
    assert_eq!(second.out_of_range, 1 << lever_bit);
    assert_eq!(second.lever_hoist, 1.0, "clamped to the DBC maximum");
}

#[test]
fn good_logs_decode_without_marks_and_exit_0() {
    let p = write_log("good.log", &cycles(1000.0, 3));
    let (code, out, err) = run(&[os("decode"), p.as_os_str()], LIMIT);
    assert_eq!(code, Some(0), "{err}");
    assert!(err.is_empty(), "{err}");
    assert!(!out.contains("!range"));
    assert!(
        out.ends_with("-- 24 frames, 24 decoded, 0 unknown ID, 0 wrong length, 0 invalid value, 0 bad CRC, 0 bad counter, 0 malformed lines\n"),
        "{out}"
    );
}

#[test]
fn a_missing_file_is_bad_input() {
    let (code, _, err) = run(&[os("decode"), os("/nonexistent/x.log")], LIMIT);
    assert_eq!(code, Some(2), "{err}");
    assert_eq!(err, "host-bridge: /nonexistent/x.log: cannot read: No such file or directory (os error 2)\n");
}

#[test]
fn plot_refuses_an_image_name_it_cannot_write_before_reading_the_log() {
    let dir = tmp("plot-names");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("in.log");
    std::fs::write(&log, cycles(1000.0, 5).join("\n") + "\n").unwrap();
    for out in ["x.exe", "noext", "-", "x.png/"] {
        let target = if out == "-" { out.to_string() } else { dir.join(out).display().to_string() };
        let (code, _, err) = run(&[os("plot"), log.as_os_str(), os("--out"), os(&target)], LIMIT);
        assert_eq!(code, Some(2), "{out}: {err}");
        assert!(err.contains("--out") && err.contains("ending in .png"), "{out}: {err}");
        assert_eq!(
            err.lines().filter(|l| !l.is_empty()).count(),
            2,
            "clap's line and its --help hint: {err}"
        );
    }
    assert_eq!(files_in(&dir), ["in.log"], "nothing written");
    let (code, _, err) = run(
        &[os("plot"), log.as_os_str(), os("--out"), dir.join("Y.PNG").as_os_str()],
        Duration::from_secs(60),
    );
    assert_eq!(code, Some(0), "{err}");
}

#[test]
fn send_names_repeat_for_a_negative_count() {
    let state = tmp("repeat-state.json");
    for bad in ["-1", "0", "101", "x"] {
        let (code, _, err) = run(
            &[
                os("send"),
                os("vcan0"),
                os("--state"),
                state.as_os_str(),
                os("--repeat"),
                os(bad),
                os("reset"),
            ],
            LIMIT,
        );
        assert_eq!(code, Some(2), "{bad}: {err}");
        assert!(err.contains("--repeat") && err.contains("1 to 100"), "{bad}: {err}");
    }
}

/// Peak resident memory [kB] of `host-bridge args` (its output discarded), sampled from
/// /proc until it exits; and its exit code.
fn peak_kb(args: &[&OsStr]) -> (u64, Option<i32>) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_host-bridge"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let status = format!("/proc/{}/status", child.id());
    let mut peak = 0;
    let start = Instant::now();
    loop {
        // VmHWM is the high-water mark so far; a zombie has none.
        let hwm = std::fs::read_to_string(&status).ok().and_then(|s| {
            s.lines().find(|l| l.starts_with("VmHWM:"))?.split_whitespace().nth(1)?.parse::<u64>().ok()
        });
        if let Some(kb) = hwm {
            peak = peak.max(kb);
        }
        if let Some(st) = child.try_wait().unwrap() {
            return (peak, st.code());
        }
        assert!(start.elapsed() < Duration::from_secs(120), "still running");
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn decode_and_scores_memory_does_not_grow_with_the_log() {
    let short = tmp("mem-short.log");
    let long = tmp("mem-long.log");
    for (p, s) in [(&short, "30"), (&long, "600")] {
        let (code, _, err) =
            run(&[os("demo-log"), p.as_os_str(), os("--seconds"), os(s)], Duration::from_secs(60));
        assert_eq!(code, Some(0), "{err}");
    }
    let bytes = std::fs::metadata(&long).unwrap().len();
    assert!(bytes > 15 << 20, "{bytes} bytes: 20 times the short log");
    for cmd in ["decode", "scores"] {
        let (small, c1) = peak_kb(&[os(cmd), short.as_os_str()]);
        let (large, c2) = peak_kb(&[os(cmd), long.as_os_str()]);
        // The demo log has no MoveScore frames: `scores` exits 0 with a note; decode exits 0.
        assert_eq!((c1, c2), (Some(0), Some(0)), "{cmd}");
        // Holding the log (its entries, the table) grew by some 150 bytes a line: ~70 MB here.
        assert!(
            large < small + 8 * 1024,
            "{cmd}: peak {small} kB on 1 MB of log, {large} kB on {} MB",
            bytes >> 20
        );
    }
}
