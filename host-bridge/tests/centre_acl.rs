//! The centre's router with its access control (`zenoh/router.json5`, user/password
//! authentication): `host-bridge router` routes, `host-bridge centre` (user `centre`) hears
//! a cab (user `cab`, a real station on its own session) and commands it; a peer without
//! credentials is refused at connection, and a viewer (or the cab's user) connected with its
//! credentials hears the states but its query on `crane/<cab>/cmd` is refused: the cab's
//! settings stay as they were. The same query as `centre` from Python goes through, so the
//! refusals are the access control's, not a broken path. The peers are Python eclipse-zenoh
//! scripts (`zenoh/crane_client.py`), as a user's would be.

use host_bridge::bridge::VisualState;
use host_bridge::centre::session::{self, ZenohOptions};
use host_bridge::station::{Station, StationConfig};
use serde_json::Value;
use std::io::{BufRead, BufReader, Read, Write};
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const ZENOH_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/zenoh");

struct Proc(Child);
impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// The documented file `name` with its placeholders for this test (the router's address,
/// the dictionary's path), written private into `dir`.
fn config(dir: &Path, name: &str, endpoint: &str) -> PathBuf {
    let text = std::fs::read_to_string(Path::new(ZENOH_DIR).join(name)).unwrap();
    let text = text
        .replace("tcp/10.0.0.2:7447", endpoint)
        .replace("tcp/0.0.0.0:7447", endpoint)
        .replace("\"credentials.txt\"", &format!("{:?}", dir.join("credentials.txt")));
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600)).unwrap();
    p
}

/// Starts `host-bridge ARGS`, waiting for a stderr line starting with `prefix`; the rest of it.
fn bridge(args: &[&str], prefix: &str) -> (Proc, String) {
    let mut child = Proc(
        Command::new(env!("CARGO_BIN_EXE_host-bridge"))
            .args(args)
            .stderr(Stdio::piped())
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let mut err = BufReader::new(child.0.stderr.take().unwrap());
    let mut seen = String::new();
    loop {
        let mut l = String::new();
        assert!(err.read_line(&mut l).unwrap() > 0, "host-bridge {args:?}: no {prefix:?} line: {seen}");
        if let Some(rest) = l.trim().strip_prefix(prefix) {
            std::thread::spawn(move || {
                let mut sink = String::new();
                let _ = err.read_to_string(&mut sink);
            });
            return (child, rest.to_string());
        }
        seen.push_str(&l);
    }
}

fn python(args: &[&str]) -> Value {
    let o = Command::new("python3")
        .arg(Path::new(ZENOH_DIR).join("crane_client.py"))
        .args(args)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "crane_client.py {args:?}: {out}{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("{e}: {out}"))
}

fn get(addr: &str, path: &str) -> (u16, String) {
    request(addr, "GET", path, "")
}

fn request(addr: &str, method: &str, path: &str, body: &str) -> (u16, String) {
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(15))).unwrap();
    let r = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    );
    s.write_all(r.as_bytes()).unwrap();
    let mut out = String::new();
    let _ = s.read_to_string(&mut out);
    let code = out.split(' ').nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    (code, out.split_once("\r\n\r\n").map_or(String::new(), |(_, b)| b.to_string()))
}

#[test]
fn only_the_centre_may_command_a_cab_through_the_router() {
    let ok = Command::new("python3").args(["-c", "import zenoh"]).status().is_ok_and(|s| s.success());
    if !ok {
        assert!(
            std::env::var("CI").is_err(),
            "CI: Python eclipse-zenoh missing (scripts/setup.sh installs it)"
        );
        eprintln!("SKIP: no Python eclipse-zenoh (pip install eclipse-zenoh)");
        return;
    }
    let dir = std::env::temp_dir().join(format!("hb-acl-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let creds = std::fs::read_to_string(Path::new(ZENOH_DIR).join("credentials.txt")).unwrap();
    std::fs::write(dir.join("credentials.txt"), creds).unwrap();
    std::fs::set_permissions(dir.join("credentials.txt"), std::fs::Permissions::from_mode(0o600)).unwrap();
    let [router, centre, cab, viewer] =
        ["router.json5", "centre.json5", "cab.json5", "viewer.json5"].map(|n| config(&dir, n, &endpoint));
    let (_router, _) = bridge(&["router", "--zenoh-config", router.to_str().unwrap()], "zenoh router:");

    // The cab: a station on a session of the user `cab`, its states at 100 Hz.
    let st = Station::new(StationConfig { cab: "acl1".into(), ..Default::default() });
    let z = ZenohOptions { zenoh_config: Some(cab.clone()), ..Default::default() };
    let cab_session = session::open(z.config(&[]).unwrap(), &z).unwrap();
    let _link = host_bridge::centre::publish::spawn(st.clone(), cab_session, Some("Ann".into())).unwrap();
    let feeder = {
        let st = st.clone();
        std::thread::spawn(move || {
            let t0 = Instant::now();
            while t0.elapsed() < Duration::from_secs(90) {
                let v = VisualState { time: t0.elapsed().as_secs_f64(), mode: 2, ..Default::default() };
                st.publish_state(v, Default::default(), Default::default());
                std::thread::sleep(Duration::from_millis(10));
            }
        })
    };
    let (_centre, addr) = bridge(
        &["centre", "--http", "127.0.0.1:0", "--zenoh-config", centre.to_str().unwrap()],
        "serving http://",
    );

    // The centre hears the cab through the router and commands it.
    let t0 = Instant::now();
    loop {
        let (code, body) = get(&addr, "/api/cabs");
        let v: Value = serde_json::from_str(&body).unwrap_or(Value::Null);
        if code == 200 && v[0]["cab"] == "acl1" && v[0]["lost"] == false {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(20), "the centre did not hear acl1: {code} {body}");
        std::thread::sleep(Duration::from_millis(100));
    }
    let (code, body) = request(&addr, "POST", "/cab/acl1/api/command", r#"{"freeze":true}"#);
    assert_eq!(code, 200, "{body}");
    assert!(st.settings().freeze, "the centre's command reached the cab's station");
    let (code, body) = request(&addr, "POST", "/cab/acl1/api/command", r#"{"freeze":false}"#);
    assert_eq!(code, 200, "{body}");
    assert!(!st.settings().freeze);
    // What the cab's side would have sent for those two; from here on nothing may come.
    assert!(!st.take_frames().is_empty());

    // No credentials: the router refuses the session.
    let r = python(&["cmd", &endpoint, "acl1", r#"{"freeze": true}"#]);
    assert_eq!(r["connected"], false, "a peer without credentials got in: {r}");
    // Wrong password: refused too.
    let wrong = dir.join("wrong.json5");
    let text = std::fs::read_to_string(&centre).unwrap().replace("CHANGE-ME-centre-password", "guessed");
    std::fs::write(&wrong, text).unwrap();
    std::fs::set_permissions(&wrong, std::fs::Permissions::from_mode(0o600)).unwrap();
    let r = python(&["cmd", &endpoint, "acl1", r#"{"freeze": true}"#, "--config", wrong.to_str().unwrap()]);
    assert_eq!(r["connected"], false, "a wrong password got in: {r}");
    // A viewer hears the states, and its command is refused: no reply, nothing changed.
    let w = python(&["watch", &endpoint, "1.0", "--config", viewer.to_str().unwrap()]);
    assert!(w["cabs"]["acl1"]["samples"].as_u64().unwrap_or(0) > 10, "the viewer hears states: {w}");
    for who in [&viewer, &cab] {
        let r = python(&["cmd", &endpoint, "acl1", r#"{"freeze": true}"#, "--config", who.to_str().unwrap()]);
        assert_eq!(
            (r["connected"].clone(), r["replies"].clone()),
            (Value::Bool(true), serde_json::json!([])),
            "{}: {r}",
            who.display()
        );
        assert!(!st.settings().freeze, "{} commanded the cab", who.display());
        assert!(st.take_frames().is_empty(), "{}: frames for the cab", who.display());
    }
    // The centre's credentials from the same script: the command goes through.
    let r = python(&["cmd", &endpoint, "acl1", r#"{"freeze": true}"#, "--config", centre.to_str().unwrap()]);
    assert_eq!(r["replies"], serde_json::json!([{"ok": true}]), "{r}");
    assert!(st.settings().freeze);
    drop(feeder);
    let _ = std::fs::remove_dir_all(&dir);
}
