//! Bad input to `sitl`, probe by probe: each exits with status 2 and one line naming the
//! place (FILE:LINE:COLUMN, or the option) promptly, writes nothing and leaves the inputs as
//! they were.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Exit code (None: killed at the time limit), stdout, stderr, wall time.
fn sitl(args: &[&str]) -> (Option<i32>, String, String, Duration) {
    let start = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_sitl"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (mut out, mut err) = (child.stdout.take().unwrap(), child.stderr.take().unwrap());
    let o = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = out.read_to_string(&mut s);
        s
    });
    let e = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = err.read_to_string(&mut s);
        s
    });
    let code = loop {
        if let Some(st) = child.try_wait().unwrap() {
            break st.code();
        }
        if start.elapsed() > Duration::from_secs(20) {
            child.kill().unwrap();
            child.wait().unwrap();
            break None;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    (code, o.join().unwrap(), e.join().unwrap(), start.elapsed())
}

/// A directory of its own (tests run in parallel).
fn dir() -> PathBuf {
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let d = std::env::temp_dir().join(format!("sitl-bad-{}-{n}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write(d: &Path, name: &str, text: &str) -> String {
    let p = d.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

/// Exit 2 within the time limit, one line of error containing each of `want`.
fn refused(args: &[&str], want: &[&str]) -> String {
    let (code, stdout, stderr, took) = sitl(args);
    assert_eq!(code, Some(2), "{args:?}: {stderr}");
    // A second is the rule; the test leaves room for a loaded machine.
    assert!(took < Duration::from_secs(5), "{args:?} took {took:?}");
    assert!(stdout.is_empty(), "{args:?}: nothing on stdout: {stdout}");
    for w in want {
        assert!(stderr.contains(w), "{args:?}: {w:?} not in {stderr}");
    }
    stderr
}

fn one_line(e: &str) {
    assert_eq!(e.trim_end().lines().count(), 1, "one line: {e}");
}

const SCEN_HEAD: &str = "max_time = 10.0\n";

/// A scenario with `body` after a short run's max_time.
fn scenario_probe(body: &str, want: &[&str]) {
    let d = dir();
    let s = write(&d, "s.toml", &format!("{SCEN_HEAD}{body}"));
    let e = refused(&["--scenario", &s], want);
    one_line(&e);
}

#[test]
fn scenario_values_outside_the_envelope_are_refused_at_their_place() {
    scenario_probe("[start]\nx = nan\ny = 50.0\nl = 20.0\n", &["s.toml:3:5:", "[start] x = NaN", "-12..=62"]);
    // The whole line, as a user sees it.
    let d = dir();
    let s = write(&d, "s.toml", &format!("{SCEN_HEAD}[start]\nx = nan\ny = 50.0\nl = 20.0\n"));
    let e = refused(&["--scenario", &s], &[]);
    assert_eq!(
        e,
        format!("sitl: error: {s}:3:5: [start] x = NaN: expected -12..=62 m (the trolley's travel)\n")
    );
    scenario_probe("[start]\nx = 40.0\ny = 50.0\nl = 0\n", &["s.toml:5:5:", "[start] l = 0", "rope range"]);
    scenario_probe("[start]\nx = 40.0\ny = 50.0\nl = -5\n", &["s.toml:5:5:", "l = -5"]);
    scenario_probe("[start]\nx = 40.0\ny = 50.0\nl = 60\n", &["s.toml:5:5:", "6..=46"]);
    scenario_probe("[[target]]\nname = \"far\"\nx = 500\nl = 20\n", &["s.toml:4:5:", "\"far\" x = 500"]);
    scenario_probe("[[target]]\nname = \"deep\"\nx = 20\nl = 500\n", &["s.toml:5:5:", "\"deep\" l = 500"]);
    scenario_probe("[[event]]\nt = nan\nkey = true\n", &["s.toml:3:5:", "t = NaN", "finite"]);
    scenario_probe("[[event]]\nt = -5\nkey = true\n", &["s.toml:3:5:", "t = -5", "not negative"]);
    scenario_probe("[[event]]\nt = 20\nkey = true\n", &["s.toml:3:5:", "after the run's end"]);
    for (v, col) in [("inf", 17), ("-30", 17), ("60", 17), ("nan", 17)] {
        let body = format!("[[event]]\nt = 1\nwind = {{ mean = {v}, dir = 0.0 }}\n");
        scenario_probe(&body, &[&format!("s.toml:4:{col}:"), "wind mean", "0..=50"]);
    }
    scenario_probe(
        "[[event]]\nt = 1\nwind = { mean = 5, gust = 2 }\n",
        &["s.toml:4:27:", "gust = 2", "0..=0.63"],
    );
    scenario_probe("[[event]]\nt = 1\nwind = { mean = 5, dir = inf }\n", &["s.toml:4:26:", "dir = inf"]);
    scenario_probe(
        "[[event]]\nt = 1\nbus = { loss_to_cab = 5.0 }\n",
        &["s.toml:4:7:", "loss_to_cab = 5", "0…1"],
    );
    scenario_probe(
        "[[event]]\nt = 1\nbus = { corrupt_to_host = -1 }\n",
        &["s.toml:4:7:", "corrupt_to_host = -1"],
    );
    scenario_probe("[[lever]]\nt = nan\n", &["s.toml:3:5:", "[[lever]] t = NaN"]);
    scenario_probe("[[lever]]\nt = 0\ntrolley = 1.5\n", &["s.toml:4:11:", "trolley = 1.5", "-1…1"]);
}

#[test]
fn runs_longer_than_the_bound_are_refused_before_they_start() {
    let d = dir();
    // A lever row at 1e9 s, no max_time: the run would last to 1e9 + 5 s.
    let s = write(&d, "lever.toml", "[[lever]]\nt = 0.0\n[[lever]]\nt = 1e9\n");
    refused(&["--scenario", &s], &["lever.toml:4:5:", "--max-sim-time 3600"]);
    let s = write(&d, "long.toml", "max_time = 1e300\n");
    refused(&["--scenario", &s], &["long.toml:1:12:", "max_time = 1e300", "--max-sim-time"]);
    // Within a raised bound it is accepted (and checked against that bound).
    let s = write(&d, "hour.toml", "max_time = 7200.0\n");
    refused(&["--scenario", &s, "--max-sim-time", "7000"], &["hour.toml:1:12:", "--max-sim-time 7000"]);
    let csv = write(&d, "run.csv", "t,hoist,trolley,gantry\n0,0,0,0\n1e9,0,0,0\n");
    let s = write(&d, "csv.toml", "levers_csv = \"run.csv\"\n");
    refused(&["--scenario", &s], &["run.csv:3:1:", "--max-sim-time"]);
    let _ = csv;
    let refs = write(&d, "refs.csv", "t,n0_hoist,n0_trolley,n0_gantry\n0,0,0,0\n1e9,0,100,0\n");
    let out = d.join("out.csv");
    refused(
        &["drive", "--refs", &refs, "--csv", out.to_str().unwrap()],
        &["refs.csv:3:1:", "--max-sim-time"],
    );
    assert!(!out.exists(), "nothing written");
    let kin = write(&d, "kin.csv", "t,x,y,l\n0,10,50,20\n1e12,10,50,20\n");
    refused(&["replay", "--kinematics", &kin, "--csv", "-"], &["kin.csv:3:1:", "lasts 1000000000000 s"]);
    let dr =
        write(&d, "long-drill.toml", &DRILL.replace("loaded = false", "loaded = false\nmax_time = 1e300"));
    refused(&["drill", &dr], &["long-drill.toml:4:12:", "--max-sim-time"]);
    refused(&["--max-sim-time", "inf"], &["--max-sim-time"]);
    refused(&["--max-sim-time", "-1"], &["--max-sim-time", "outside"]);
}

#[test]
fn outputs_never_overwrite_an_input_or_each_other() {
    let d = dir();
    let scen_text = format!("{SCEN_HEAD}[[lever]]\nt = 0.0\n");
    let s = write(&d, "s.toml", &scen_text);
    refused(&["--scenario", &s, "--csv", &s], &["--csv", "is also the scenario"]);
    // Another spelling of the same file.
    let other = format!("{}/./s.toml", d.display());
    refused(&["--scenario", &s, "--candump", &other], &["--candump", "is also the scenario"]);
    assert_eq!(std::fs::read_to_string(&s).unwrap(), scen_text, "the scenario is untouched");
    let refs_text = "t,n0_hoist,n0_trolley,n0_gantry\n0,0,0,0\n1,0,100,0\n";
    let refs = write(&d, "refs.csv", refs_text);
    refused(&["drive", "--refs", &refs, "--csv", &refs], &["is also the --refs file"]);
    assert_eq!(std::fs::read_to_string(&refs).unwrap(), refs_text);
    let f = d.join("f").to_str().unwrap().to_string();
    refused(&["--scenario", &s, "--csv", &f, "--candump", &f], &["--candump", "is also --csv"]);
    assert!(!Path::new(&f).exists());
    refused(&["--scenario", &s, "--csv", "-", "--candump", "-"], &["standard output"]);
    // A --candump that cannot be created leaves no CSV behind.
    let out = d.join("out.csv");
    let bad = d.join("no-such-dir").join("x.log");
    refused(
        &["--scenario", &s, "--csv", out.to_str().unwrap(), "--candump", bad.to_str().unwrap()],
        &["--candump", "cannot create"],
    );
    assert!(!out.exists(), "no header-only CSV");
    assert_eq!(std::fs::read_dir(&d).unwrap().count(), 2, "no temporary file left");
    refused(&["--scenario", &s, "--csv", d.to_str().unwrap()], &["is a directory"]);
}

#[test]
fn csv_to_stdout_is_pure_csv_and_outputs_appear_complete() {
    let d = dir();
    let s = write(&d, "s.toml", "max_time = 0.5\n[[lever]]\nt = 0.0\n");
    let (code, stdout, stderr, _) = sitl(&["--scenario", &s, "--csv", "-", "--every", "100"]);
    assert_eq!(code, Some(0), "{stderr}");
    let mut lines = stdout.lines();
    assert!(lines.next().unwrap().starts_with("t,x,xd,"));
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 5, "{stdout}");
    for r in rows {
        assert!(r.split(',').all(|v| v.parse::<f64>().is_ok()), "not a CSV row: {r}");
    }
    assert!(stderr.contains("SITL summary"), "the summary goes to stderr: {stderr}");
    let (log, csv) = (d.join("a.log"), d.join("a.csv"));
    let (code, stdout, _, _) =
        sitl(&["--scenario", &s, "--csv", csv.to_str().unwrap(), "--candump", log.to_str().unwrap()]);
    assert_eq!(code, Some(0));
    assert!(stdout.contains("SITL summary"));
    assert_eq!(std::fs::read_to_string(&csv).unwrap().lines().count(), 501);
    assert!(std::fs::read_to_string(&log).unwrap().lines().count() > 50);
    assert_eq!(std::fs::read_dir(&d).unwrap().count(), 3, "no temporary file left");
}

#[test]
fn options_a_subcommand_does_not_use_are_errors() {
    let d = dir();
    let log = d.join("x.log");
    let dr = write(&d, "d.toml", DRILL);
    refused(&["--candump", log.to_str().unwrap(), "drill", &dr], &["--candump", "drill"]);
    assert!(!log.exists());
    refused(&["--scenario", "missing.toml", "paper-case", "--csv", "-"], &["--scenario", "paper-case"]);
    refused(&["drill", &dr, "--csv", "x.csv"], &["--csv"]);
    refused(&["paper-case", "--csv", "-", "--max-sim-time", "10"], &["--max-sim-time"]);
    // Negative numbers are values, refused by range and named.
    let refs = write(&d, "refs.csv", "t,n0_hoist,n0_trolley,n0_gantry\n0,0,0,0\n1,0,100,0\n");
    refused(&["drive", "--refs", &refs, "--l0", "-5", "--csv", "-"], &["--l0 -5", "6..=46"]);
    refused(&["drive", "--refs", &refs, "--y0", "-5", "--csv", "-"], &["--y0 -5"]);
    refused(&["drive", "--refs", &refs, "--wind-x", "-80", "--csv", "-"], &["--wind-x -80", "-50..=50"]);
    refused(&["paper-case", "--every", "-5", "--csv", "-"], &["--every -5"]);
    refused(&["--every", "-5"], &["--every"]);
    refused(&["shift", "--minutes", "-5"], &["--minutes", "outside"]);
}

const DRILL: &str = "name = \"probe\"\nstart = { x = 40.0, y = 50.0, l = 16.0 }\nloaded = false\n\
[[support]]\nx = [-20.0, 80.0]\ny = [-50.0, 350.0]\ntop = 0.0\n\
[[support]]\nx = [43.7, 46.3]\ny = [44.0, 56.0]\ntop = 2.591\ncontainer = true\n\
[[target]]\nx = 45.0\ny = 50.0\ntop = 2.591\naction = \"lock\"\n";

fn drill_probe(text: &str, want: &[&str]) {
    let d = dir();
    let f = write(&d, "d.toml", text);
    let e = refused(&["drill", &f], want);
    one_line(&e);
}

#[test]
fn drill_values_are_checked_at_their_place() {
    drill_probe(
        &DRILL.replace("x = [43.7, 46.3]", "x = [30, 60, 70]"),
        &["d.toml:9:5:", "support 2 x", "[x0, x1]"],
    );
    drill_probe(&DRILL.replace("x = [43.7, 46.3]", "x = [30]"), &["d.toml:9:5:"]);
    drill_probe(&DRILL.replace("loaded = false", "loaded = true"), &["d.toml:17:10:", "\"lock\" while"]);
    drill_probe(
        &format!("{DRILL}[[target]]\nx = 45.0\ny = 50.0\ntop = 2.591\naction = \"lock\"\n"),
        &["d.toml:22:10:"],
    );
    drill_probe(&DRILL.replace("action = \"lock\"", "action = \"unlock\""), &["d.toml:17:10:", "no box"]);
    // Below the quay (top 0): the spreader would hang under it.
    drill_probe(&DRILL.replace("l = 16.0", "l = 34.0"), &["d.toml:2:35:", "below the top of the support"]);
    drill_probe(&DRILL.replace("l = 16.0", "l = nan"), &["d.toml:2:35:", "start l = NaN"]);
    drill_probe(&DRILL.replace("top = 2.591\naction", "top = -30\naction"), &["d.toml:16:7:", "reach"]);
    drill_probe(
        &DRILL.replace("x = 45.0\ny = 50.0", "x = 500\ny = 50.0"),
        &["d.toml:14:5:", "target 1 x = 500"],
    );
    let windy =
        DRILL.replace("loaded = false", "loaded = false\nwind = { mean = 60.0, dir_deg = 0.0, gust = 0.0 }");
    drill_probe(&windy, &["d.toml:4:17:", "wind mean = 60", "0..=50"]);
    let gusty =
        DRILL.replace("loaded = false", "loaded = false\nwind = { mean = 5.0, dir_deg = 0.0, gust = -1 }");
    drill_probe(&gusty, &["d.toml:4:44:", "gust = -1"]);
}

#[test]
fn files_that_are_not_text_files_are_refused() {
    let d = dir();
    refused(&["--scenario", d.to_str().unwrap()], &[":1:1:", "is a directory"]);
    refused(&["drill", d.to_str().unwrap()], &["is a directory"]);
    refused(&["drive", "--refs", d.to_str().unwrap(), "--csv", "-"], &["is a directory"]);
    refused(
        &["replay", "--kinematics", "/dev/zero", "--csv", "-"],
        &["/dev/zero:1:1:", "is a character device"],
    );
    let p = d.join("bin.toml");
    std::fs::write(&p, b"max_time = 1.0\n\xff\xfe\n").unwrap();
    refused(&["--scenario", p.to_str().unwrap()], &["bin.toml:2:1:", "not UTF-8"]);
    let params = write(&d, "p.toml", "[trolley\nk = 1\n");
    let e = refused(&["paper-case", "--params", &params, "--csv", "-"], &["p.toml:1:"]);
    one_line(&e);
    let params = write(&d, "p2.toml", "[structure]\nl_min = 50.0\n");
    let e = refused(&["paper-case", "--params", &params, "--csv", "-"], &["p2.toml:2:1:", "structure.l_min"]);
    one_line(&e);
}

/// `sitl serve`'s bad input: refused with 2 and one line before anything is served.
fn serve_refused(args: &[&str], want: &[&str], one: bool) {
    let mut all = vec!["serve", "--http", "127.0.0.1:0", "--duration", "30"];
    all.extend_from_slice(args);
    let e = refused(&all, want);
    assert!(!e.contains("serving http://"), "{args:?}: served anyway: {e}");
    if one {
        one_line(&e);
    }
}

#[test]
fn serve_refuses_bad_files_options_and_addresses_before_serving() {
    let d = dir();
    let missing = d.join("missing.toml");
    let missing = missing.to_str().unwrap();
    serve_refused(&["--scenario", missing], &["missing.toml:1:1:"], true);
    serve_refused(&["--drill", missing], &["missing.toml:1:1:"], true);
    let s = write(&d, "s.toml", "max_time = 10.0\nkk = 1\n");
    serve_refused(&["--scenario", &s], &["s.toml:2:1:", "unknown field"], true);
    let s = write(&d, "wind.toml", "max_time = 10.0\n[[event]]\nt = 1\nwind = { mean = 80 }\n");
    serve_refused(&["--scenario", &s], &["wind.toml:4:", "0..=50"], true);
    let dr = write(&d, "d.toml", &DRILL.replace("x = [43.7, 46.3]", "x = [30]"));
    serve_refused(&["--drill", &dr], &["d.toml:9:5:"], true);
    serve_refused(&["--drill", d.to_str().unwrap()], &["is a directory"], true);
    // A token file is private (mode 600): one of mode 644 is refused before its content.
    let private =
        |p: &str| std::fs::set_permissions(p, std::os::unix::fs::PermissionsExt::from_mode(0o600)).unwrap();
    let empty = write(&d, "token", "\n");
    serve_refused(&["--token-file", &empty], &["--token-file", "chmod 600"], true);
    private(&empty);
    serve_refused(&["--token-file", &empty], &["--token-file", "empty"], true);
    serve_refused(&["--token-file", missing], &["--token-file"], true);
    serve_refused(&["--library", missing], &["--library", "missing.toml"], true);
    serve_refused(
        &["--library", d.to_str().unwrap()],
        &["--library", "neither scenarios/ nor drills/"],
        true,
    );
    // Options: clap's own message, several lines.
    serve_refused(&["--scenario", &s, "--drill", &dr], &["--drill", "cannot be used with"], false);
    for bad in ["-1", "0", "nan"] {
        refused(&["serve", "--http", "127.0.0.1:0", "--duration", bad], &["--duration", "> 0"]);
    }
    serve_refused(&["--bogus"], &["--bogus"], false);
    for bad in ["not-an-address", "127.0.0.1:99999"] {
        let e = refused(&["serve", "--http", bad, "--duration", "30"], &["--http"]);
        assert!(!e.contains("serving http://"), "{e}");
    }
    // Addresses that cannot be served: off loopback without a token, one already taken.
    let e = refused(&["serve", "--http", "0.0.0.0:0", "--duration", "30"], &["--http", "--token-file"]);
    one_line(&e);
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let e = refused(&["serve", "--http", &addr, "--duration", "30"], &[&format!("--http {addr}"), "in use"]);
    one_line(&e);
    // An address of no interface here, with a token so the bind itself is tried.
    let tok = write(&d, "tok", "s3cret-token-of-the-station\n");
    private(&tok);
    let e = refused(
        &["serve", "--http", "192.0.2.1:8080", "--token-file", &tok, "--duration", "30"],
        &["--http 192.0.2.1:8080"],
    );
    one_line(&e);
}

#[test]
fn fleet_and_serve_refuse_bad_cabs_runs_and_zenoh_options_before_serving() {
    let d = dir();
    let fleet = |args: &[&str], want: &[&str]| {
        let mut all =
            vec!["fleet", "--http", "127.0.0.1:0", "--zenoh-listen", "tcp/127.0.0.1:0", "--duration", "30"];
        all.extend_from_slice(args);
        let e = refused(&all, want);
        assert!(!e.contains("serving http://"), "{args:?}: served anyway: {e}");
        e
    };
    for n in ["0", "65", "x"] {
        fleet(&["--cabs", n], &["--cabs"]);
    }
    one_line(&fleet(&["--cabs", "3", "--run", "cab4=drills/stack-top.toml"], &["--run", "cab1…cab3"]));
    one_line(&fleet(&["--cabs", "3", "--run", "cab1=stack-top.toml"], &["--run", "drill:FILE"]));
    let missing = d.join("drills").join("missing.toml");
    one_line(&fleet(
        &["--cabs", "2", "--run", &format!("cab2={}", missing.display())],
        &["missing.toml:1:1:"],
    ));
    one_line(&fleet(&["--cabs", "2", "--trainee", "cab2="], &["--trainee", "trainee name is empty"]));
    one_line(&fleet(&["--cabs", "2", "--trainee", "cab2=a/b"], &["--trainee", "character '/' not allowed"]));
    // A listener off loopback needs a configuration with the router's authentication.
    let e = refused(
        &[
            "fleet",
            "--cabs",
            "1",
            "--http",
            "127.0.0.1:0",
            "--zenoh-listen",
            "tcp/0.0.0.0:0",
            "--duration",
            "30",
        ],
        &["--zenoh-listen tcp/0.0.0.0", "--zenoh-config"],
    );
    one_line(&e);
    one_line(&fleet(&["--cabs", "1", "--zenoh-config", missing.to_str().unwrap()], &["--zenoh-config"]));
    // sitl serve: a cab name that could hide a key expression, a listener off loopback.
    serve_refused(&["--cab", "a/b"], &["cab name", "not allowed"], true);
    serve_refused(&["--cab", "*"], &["cab name"], true);
    serve_refused(&["--zenoh-listen", "tcp/10.0.0.2:7447"], &["--zenoh-listen", "--zenoh-config"], true);
    serve_refused(&["--zenoh-listen", "nonsense"], &["--zenoh-listen nonsense"], true);
}

#[test]
fn bus_and_servo_values_beyond_their_physical_range_are_refused() {
    // Added to a simulated microsecond clock these overflowed it.
    scenario_probe(
        "[[event]]\nt = 1\nbus = { delay_us = 9223372036854775807 }\n",
        &["s.toml:4:7:", "delay_us = 9223372036854775807", "at most 1000000"],
    );
    scenario_probe(
        "[[event]]\nt = 1\nflood = { id = 0x090, duration = 1.0, period_us = 9223372036854775807 }\n",
        &["s.toml:4:9:", "period_us = 9223372036854775807", "at most 1000000"],
    );
    scenario_probe(
        "[[event]]\nt = 1\nservo = { feedback_offset = 1e30 }\n",
        &["s.toml:4:9:", "feedback_offset = 1000000", "-0.1…0.1 m"],
    );
    // The largest values accepted still run.
    let d = dir();
    let ok = "max_time = 2.0\n[[event]]\nt = 1\nbus = { delay_us = 1000000 }\n[[event]]\nt = 1\n\
              flood = { id = 0x090, duration = 0.5, period_us = 1000000 }\n[[event]]\nt = 1\n\
              servo = { feedback_offset = -0.1 }\n";
    let s = write(&d, "ok.toml", ok);
    let (code, _, stderr, _) = sitl(&["--scenario", &s]);
    assert_eq!(code, Some(0), "{stderr}");
}

#[test]
fn e_stop_chatter_is_bounded_before_it_is_expanded() {
    // Eight hour-long events at 2 ms: 14.4 million periods, each two level changes in memory.
    let mut body = String::from("max_time = 3600.0\n");
    for _ in 0..8 {
        body.push_str(
            "[[event]]\nt = 0.5\nestop_chatter = { duration = 3599.0, open_ms = 1, period_ms = 2 }\n",
        );
    }
    let d = dir();
    let s = write(&d, "chatter.toml", &body);
    let e = refused(&["--scenario", &s], &["chatter.toml:4:17:", "estop_chatter", "at most 1000000"]);
    one_line(&e);
    // The first event alone is over the bound; half a second of it runs.
    let ok = "max_time = 1.0\n[[event]]\nt = 0.1\nestop_chatter = { duration = 0.5, open_ms = 1, period_ms = 2 }\n";
    let s = write(&d, "short.toml", ok);
    let (code, _, stderr, _) = sitl(&["--scenario", &s]);
    assert_eq!(code, Some(0), "{stderr}");
}

#[test]
fn a_lever_csv_recorded_at_1_khz_is_read_whole() {
    let d = dir();
    let mut csv = String::from("t,hoist,trolley,gantry\n");
    for k in 0..=2000 {
        csv.push_str(&format!("{},0,0.1,0\n", f64::from(k) * 1e-3));
    }
    write(&d, "run.csv", &csv);
    let s = write(&d, "csv.toml", "levers_csv = \"run.csv\"\n");
    let (code, _, stderr, _) = sitl(&["--scenario", &s]);
    assert_eq!(code, Some(0), "a 1 ms recording (0.032 then 0.033 s, ...) is 1 ms apart: {stderr}");
    // Closer than a tick is still refused, at its line.
    write(&d, "fast.csv", "t,hoist,trolley,gantry\n0,0,0,0\n0.001,0,0,0\n0.0015,0,0,0\n");
    let s = write(&d, "fast.toml", "levers_csv = \"fast.csv\"\n");
    refused(&["--scenario", &s], &["fast.csv:4:1:", "at least 1 ms apart"]);
}

#[test]
fn an_output_named_as_a_directory_is_refused_before_the_run() {
    let d = dir();
    let out = format!("{}/x.csv/", d.display());
    let e = refused(&["--csv", &out], &["--csv", "names a directory"]);
    one_line(&e);
    let out = format!("{}/..", d.display());
    refused(&["--candump", &out], &["--candump", "names a directory"]);
    assert_eq!(std::fs::read_dir(&d).unwrap().count(), 0, "nothing written");
}

#[test]
fn a_huge_unknown_key_gives_a_short_error_line() {
    let key = "k".repeat(5 << 20);
    let d = dir();
    let s = write(&d, "key.toml", &format!("{key} = 1\n"));
    let e = refused(&["--scenario", &s], &["key.toml:1:1:", "unknown field", "more characters not shown"]);
    one_line(&e);
    assert!(e.len() < 1000, "{} bytes", e.len());
    let dr =
        write(&d, "key-drill.toml", &DRILL.replace("loaded = false", &format!("loaded = false\n{key} = 1")));
    let e = refused(&["drill", &dr], &["key-drill.toml:", "more characters not shown"]);
    assert!(e.len() < 1000, "{} bytes", e.len());
}
