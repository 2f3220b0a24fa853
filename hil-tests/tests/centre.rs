//! The training centre over real Zenoh sessions on loopback: `sitl fleet` (N cabs, the
//! centre's station) seen at `/api/cabs` with their state rates, each cab's full station
//! under `/cab/<cab>/` behind the station's guard, a command reaching the one cab it names
//! (from the centre's page API and from a Python eclipse-zenoh script, as a user's would),
//! and a cab that stops publishing shown as lost while the others stay live.
//! The router's access control is host-bridge's `tests/centre_acl.rs`.

mod station_client;

use serde_json::{json, Value};
use station_client::*;
use std::io::{BufRead, BufReader, Read};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A free TCP port on loopback.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// A child killed on drop.
struct Proc(Child);
impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts `sitl ARGS`; the address of its first `serving http://` line.
fn sitl(args: &[&str]) -> (Proc, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_sitl"))
        .args(args)
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    let _ = err.read_line(&mut line);
    let Some(addr) = line.trim().strip_prefix("serving http://").map(String::from) else {
        let mut rest = String::new();
        let _ = err.read_to_string(&mut rest);
        panic!("sitl {args:?}: {line}{rest}");
    };
    std::thread::spawn(move || {
        let mut sink = String::new();
        let _ = err.read_to_string(&mut sink);
    });
    (Proc(child), addr)
}

fn get_json(addr: &str, path: &str) -> (u16, Value) {
    let (code, body) = http(addr, "GET", path, "", None);
    (code, serde_json::from_str(&body).unwrap_or(Value::Null))
}

fn tiles(addr: &str) -> Vec<Value> {
    let (code, v) = get_json(addr, "/api/cabs");
    assert_eq!(code, 200, "{v}");
    v.as_array().cloned().unwrap_or_default()
}

/// Waits up to `secs` for the tiles to satisfy `f`.
fn wait_tiles(addr: &str, secs: f64, what: &str, f: impl Fn(&[Value]) -> bool) -> Vec<Value> {
    let t0 = Instant::now();
    let mut last = Vec::new();
    while t0.elapsed().as_secs_f64() < secs {
        last = tiles(addr);
        if f(&last) {
            return last;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    panic!("no {what} within {secs} s; tiles {last:?}");
}

fn tile<'a>(t: &'a [Value], cab: &str) -> &'a Value {
    t.iter().find(|x| x["cab"] == cab).unwrap_or_else(|| panic!("no tile {cab} in {t:?}"))
}

fn python(args: &[&str]) -> Value {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../host-bridge/zenoh/crane_client.py");
    let o = Command::new("python3").arg(script).args(args).output().expect("python3");
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "crane_client.py {args:?}: {}{}", out, String::from_utf8_lossy(&o.stderr));
    serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("{e}: {out}"))
}

fn python_zenoh() -> bool {
    let ok = Command::new("python3").args(["-c", "import zenoh"]).status().is_ok_and(|s| s.success());
    if !ok {
        assert!(
            std::env::var("CI").is_err(),
            "CI: Python eclipse-zenoh missing (scripts/setup.sh installs it: pip install eclipse-zenoh)"
        );
        eprintln!("SKIP: no Python eclipse-zenoh (pip install eclipse-zenoh)");
    }
    ok
}

#[test]
fn a_fleet_on_zenoh_its_centre_and_commands_to_one_cab() {
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let (_fleet, a) = sitl(&[
        "fleet",
        "--cabs",
        "3",
        "--http",
        "127.0.0.1:0",
        "--zenoh-listen",
        &endpoint,
        "--duration",
        "120",
        "--run",
        "cab2=drills/stack-top.toml",
        "--library",
        env!("CARGO_MANIFEST_DIR"),
    ]);
    // Every cab listed, live, with its name, mode and time; cab2 flies its own drill.
    let t = wait_tiles(&a, 30.0, "three cabs Ready", |t| {
        t.len() == 3 && t.iter().all(|c| c["mode"] == "Ready" && c["lost"] == false)
    });
    let names: Vec<_> = t.iter().map(|c| c["cab"].as_str().unwrap().to_string()).collect();
    assert_eq!(names, ["cab1", "cab2", "cab3"]);
    for c in &t {
        assert!(c["t"].as_f64().unwrap() > 0.0, "{c}");
    }
    let t = wait_tiles(&a, 5.0, "cab2's drill title", |t| {
        tile(t, "cab2")["title"].as_str().is_some_and(|s| s.contains("stack-top"))
    });
    assert!(tile(&t, "cab1")["title"].as_str().unwrap().contains("default"), "{t:?}");
    // The state rate each cab achieves at the centre (the cab sends one per 10 ms cycle):
    // the goal is >= 50 Hz; asserted with margin below the 100 Hz sent.
    std::thread::sleep(Duration::from_millis(1200));
    let t = tiles(&a);
    let rates: Vec<f64> = t.iter().map(|c| c["rate_hz"].as_f64().unwrap()).collect();
    eprintln!(
        "centre: state rates at the centre {rates:?} Hz, load {}",
        std::fs::read_to_string("/proc/loadavg").unwrap_or_default().trim()
    );
    assert!(rates.iter().all(|r| *r >= 50.0), "rates {rates:?}");

    // Each cab's station under /cab/<cab>/, from what the centre hears.
    let (code, s) = get_json(&a, "/cab/cab2/api/state");
    assert_eq!((code, s["cab"].as_str()), (200, Some("cab2")), "{s}");
    assert!(s["trolley_x"].is_number() && s["instructor"].is_null() || s["instructor"].is_object(), "{s}");
    let (code, c) = get_json(&a, "/cab/cab2/api/config");
    assert_eq!((code, c["cab"].as_str(), c["levers"].as_bool()), (200, Some("cab2"), Some(false)), "{c}");
    let (code, r) = get_json(&a, "/cab/cab2/api/run");
    assert_eq!(code, 200);
    assert!(r["title"].as_str().unwrap().contains("stack-top"), "{r}");
    assert_eq!(r["bay"]["supports"].as_array().map(|s| s.len()), Some(4), "the drill's quay and stacks: {r}");
    let page = request(&a, "GET", "/cab/cab2/", &format!("Host: {a}\r\n"), "");
    assert!(page.status == 200 && page.body.contains("station.js"), "{}", page.status);
    let (code, _) = http(&a, "GET", "/cab/nosuch/api/state", "", None);
    assert_eq!(code, 404);
    let report = request(&a, "GET", "/cab/cab2/report", &format!("Host: {a}\r\n"), "");
    assert!(
        report.status == 200 && report.body.contains("stack-top"),
        "the cab's debrief: {}",
        report.status
    );

    // A command reaches the cab it names, and no other.
    let (code, body) = http(&a, "POST", "/cab/cab2/api/command", r#"{"freeze":true}"#, None);
    assert_eq!(code, 200, "{body}");
    let t0 = Instant::now();
    loop {
        let (_, s) = get_json(&a, "/cab/cab2/api/state");
        if s["frozen"] == true {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(5), "cab2 not frozen: {s}");
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(300));
    for other in ["cab1", "cab3"] {
        let (_, s) = get_json(&a, &format!("/cab/{other}/api/state"));
        assert_eq!(s["frozen"], false, "{other} frozen by cab2's command: {s}");
        assert!(s["instructor"].is_null() || s["instructor"]["freeze"] == false, "{other}: {s}");
    }
    assert_eq!(tile(&tiles(&a), "cab2")["frozen"], true);
    // A command naming another cab is refused at the station it was sent to.
    let (code, body) = http(&a, "POST", "/cab/cab2/api/command", r#"{"cab":"cab1","freeze":true}"#, None);
    assert_eq!(code, 400, "{body}");
    // The cab's own validation, through the centre.
    let (code, body) = http(&a, "POST", "/cab/cab1/api/command", r#"{"wind":{"mean":99}}"#, None);
    assert_eq!(code, 400, "{body}");
    assert!(body.contains("wind"), "{body}");
    // The station's rules at the centre: its own Host, its own origin, JSON only.
    let cmd = r#"{"freeze":false}"#;
    let foreign = request(
        &a,
        "POST",
        "/cab/cab2/api/command",
        "Host: attacker.example\r\nContent-Type: application/json\r\n",
        cmd,
    );
    assert_eq!(foreign.status, 403);
    let csrf = request(
        &a,
        "POST",
        "/cab/cab2/api/command",
        &format!("Host: {a}\r\nOrigin: http://attacker.example\r\nContent-Type: application/json\r\n"),
        cmd,
    );
    assert_eq!(csrf.status, 403);
    let form = request(
        &a,
        "POST",
        "/cab/cab2/api/command",
        &format!("Host: {a}\r\nContent-Type: text/plain\r\n"),
        cmd,
    );
    assert_eq!(form.status, 415);
    let overview = request(&a, "GET", "/", &format!("Host: {a}\r\n"), "");
    assert!(overview.head.contains("content-security-policy: default-src 'none'"), "{}", overview.head);
    let (code, body) = http(&a, "POST", "/cab/cab2/api/command", cmd, None);
    assert_eq!(code, 200, "{body}");

    // A user's script (Python eclipse-zenoh) on the fleet's endpoint: every cab's states,
    // and a query that freezes one cab only.
    if !python_zenoh() {
        return;
    }
    let w = python(&["watch", &endpoint, "2.0"]);
    for cab in ["cab1", "cab2", "cab3"] {
        let c = &w["cabs"][cab];
        assert!(c["samples"].as_u64().unwrap() > 50, "{cab}: {w}");
        assert_eq!(c["key"], format!("crane/{cab}/state"));
        assert!(c["last_t"].as_f64() > c["first_t"].as_f64(), "{cab}: {w}");
    }
    eprintln!(
        "centre: state rates at a Python subscriber {:?}",
        ["cab1", "cab2", "cab3"].map(|c| w["cabs"][c]["rate_hz"].as_f64().unwrap_or(0.0).round())
    );
    let r = python(&["cmd", &endpoint, "cab3", r#"{"freeze": true}"#]);
    assert_eq!(r["replies"], json!([{"ok": true}]), "{r}");
    let w = python(&["watch", &endpoint, "0.5"]);
    assert_eq!(w["cabs"]["cab3"]["frozen"], true, "{w}");
    assert_eq!(
        (w["cabs"]["cab1"]["frozen"].clone(), w["cabs"]["cab2"]["frozen"].clone()),
        (json!(false), json!(false)),
        "{w}"
    );
    // A wildcard query names no cab: every cab refuses it.
    let r = python(&["cmd", &endpoint, "*", r#"{"freeze": true}"#]);
    let replies = r["replies"].as_array().unwrap();
    assert!(
        !replies.is_empty()
            && replies
                .iter()
                .all(|x| x["ok"] == false && x["error"].as_str().unwrap().contains("names its cab")),
        "{r}"
    );
    let r = python(&["cmd", &endpoint, "cab3", r#"{"inject": ["no-such-fault"]}"#]);
    assert_eq!(r["replies"][0]["ok"], false, "{r}");
}

#[test]
fn a_cab_that_stops_publishing_is_shown_lost() {
    // The centre listens; two cabs (each a `sitl serve`) connect to it, as on a centre's network.
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let z = host_bridge::centre::session::ZenohOptions {
        zenoh_listen: vec![endpoint.clone()],
        ..Default::default()
    };
    let session = host_bridge::centre::session::open(z.config(&[]).unwrap(), &z).unwrap();
    let c = host_bridge::centre::Centre::new(session, None);
    let served = host_bridge::centre::server::spawn(c, "127.0.0.1:0".parse().unwrap()).unwrap();
    let a = served.addr.to_string();
    let cab = |name: &str| {
        sitl(&[
            "serve",
            "--cab",
            name,
            "--http",
            "127.0.0.1:0",
            "--zenoh-listen",
            "tcp/127.0.0.1:0",
            "--zenoh-connect",
            &endpoint,
            "--duration",
            "120",
            "--no-db",
        ])
    };
    let (mut east, _) = cab("east");
    let (_west, west_addr) = cab("west");
    wait_tiles(&a, 30.0, "east and west live", |t| {
        t.len() == 2 && t.iter().all(|c| c["lost"] == false && c["mode"] == "Ready")
    });
    // A command from the centre reaches west alone.
    let (code, body) = http(&a, "POST", "/cab/west/api/command", r#"{"freeze":true}"#, None);
    assert_eq!(code, 200, "{body}");
    wait_for(&west_addr, 5.0, "west frozen", |s| s["frozen"] == true);
    assert_eq!(get_json(&a, "/cab/east/api/state").1["frozen"], false);

    let _ = east.0.kill();
    let killed = Instant::now();
    let t = wait_tiles(&a, 5.0, "east lost", |t| tile(t, "east")["lost"] == true);
    let took = killed.elapsed();
    eprintln!("centre: east shown lost {:.0} ms after it was killed", took.as_secs_f64() * 1e3);
    assert!(took < Duration::from_secs(1), "lost after {took:?}");
    assert_eq!(tile(&t, "west")["lost"], false, "{t:?}");
    let _ = east.0.wait();
}
