//! Real SocketCAN: needs a `vcan0` (or `$HB_CAN_IFACE`). Skips with a message where there is
//! none; `host-bridge/vm/run-vm-test.sh` runs it inside a VM whose kernel has vcan.
//!
//! Env: `HOST_BRIDGE_BIN` overrides the bridge binary (the VM has no cargo tree);
//! `CANDUMP_LOG` names a file a background `candump -L` writes, to be checked too.
//!
//! Two tests, run one after the other in the VM: `bridge_on_real_socketcan` (`run`, `send`)
//! and `station_on_real_socketcan` (`serve`: its HTTP API over a real socket, its commands
//! as sealed `InstructorCmd` frames on the bus, seen by candump when it is there).

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpStream, UdpSocket};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use host_bridge::bridge::{cycle_frames, flags, VisualState};
use host_bridge::can::Can;
use host_bridge::candump::{format_line, read_log};
use protocol::*;

fn iface() -> Option<String> {
    let name = std::env::var("HB_CAN_IFACE").unwrap_or_else(|_| "vcan0".into());
    if std::path::Path::new("/sys/class/net").join(&name).exists() {
        Some(name)
    } else {
        println!(
            "SKIP: no CAN interface {name:?} on this host ({}); the VM test runs this for real",
            host_bridge::can::VCAN_HINT
        );
        None
    }
}

fn bridge_bin() -> PathBuf {
    std::env::var_os("HOST_BRIDGE_BIN")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_BIN_EXE_host-bridge")))
}

fn have_cansend() -> bool {
    Command::new("cansend").stdout(Stdio::null()).stderr(Stdio::null()).status().is_ok()
}

/// Sends with can-utils' cansend when present (proves its frames reach us), else via Rust.
fn send(can: &Can, f: &Frame, use_cansend: bool) {
    if use_cansend {
        let arg = format_line(0.0, &can.iface, f);
        let arg = arg.rsplit(' ').next().unwrap().to_string();
        let st = Command::new("cansend").arg(&can.iface).arg(&arg).status().unwrap();
        assert!(st.success(), "cansend {arg} failed");
    } else {
        can.send(f).unwrap();
    }
}

/// Kills the bridge if the test fails before stopping it.
struct Bridge(Option<std::process::Child>);
impl Drop for Bridge {
    fn drop(&mut self) {
        if let Some(c) = self.0.as_mut() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

#[test]
fn bridge_on_real_socketcan() {
    let Some(iface) = iface() else { return };
    let use_cansend = have_cansend();
    println!("socketcan test on {iface}, frames via {}", if use_cansend { "cansend" } else { "Rust socket" });
    let can = Can::open(&iface).expect("open CAN");
    let udp = UdpSocket::bind("127.0.0.1:0").unwrap();
    udp.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
    let visual = udp.local_addr().unwrap().to_string();
    let dir = std::env::temp_dir().join(format!("hb-socketcan-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let record = dir.join("record.log");

    // Generous duration: under TCG on a busy host each cansend takes a while. The test
    // stops the bridge itself once done; --duration only bounds a test that died.
    let mut bridge = Bridge(Some(
        Command::new(bridge_bin())
            .args(["run", "--can", &iface, "--visual", &visual, "--duration", "120", "--record"])
            .arg(&record)
            .stderr(Stdio::piped())
            .spawn()
            .expect("start host-bridge"),
    ));

    // 1. No heartbeat before the bridge has heard the cab; then one every 100 ms, sealed,
    //    in sequence, echoing the status it heard.
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(500) {
        if let Some(Ok(f)) = can.recv(Duration::from_millis(50)).unwrap() {
            assert_ne!(f.id, HostHeartbeat::ID, "a heartbeat before any status");
        }
    }
    let status = CtrlStatus { mode: CtrlMode::Ready, state_seq: 0x1234, ..CtrlStatus::default() };
    send(&can, &status.encode(), use_cansend);
    let mut rx = RxGuard::for_msg::<HostHeartbeat>();
    let t0 = Instant::now();
    while rx.stats.ok < 3 && t0.elapsed() < Duration::from_secs(10) {
        if let Some(Ok(f)) = can.recv(Duration::from_millis(100)).unwrap() {
            if f.id == HostHeartbeat::ID {
                rx.check(&f).expect("heartbeat passes CRC and counter checks");
                let hb = HostHeartbeat::decode(&f).unwrap();
                assert_eq!(hb.state, HostState::Recording);
                assert_eq!(hb.status_echo, 0x1234, "the echo of the status heard");
            }
        }
    }
    assert!(rx.stats.ok >= 3, "no heartbeat from the bridge: {:?}", rx.stats);

    // 2. State frames in, decoded snapshot out over UDP.
    while udp.recv(&mut [0u8; 256]).is_ok() {} // nothing stale
    for c in 0..3u8 {
        for f in cycle_frames(c, f32::from(c) * 0.01) {
            send(&can, &f, use_cansend);
        }
    }
    // Bad input on the live bus: reported and counted by the bridge, not fatal.
    send(&can, &Frame { id: 0x555, len: 1, data: [0; 8] }, use_cansend);
    let mut bad = TxCounter::new().encode(&InstructorCmd::default());
    bad.data[3] ^= 1;
    send(&can, &bad, use_cansend);

    let mut snaps = Vec::new();
    let t0 = Instant::now();
    let mut buf = [0u8; 256];
    while snaps.len() < 3 && t0.elapsed() < Duration::from_secs(10) {
        if let Ok(n) = udp.recv(&mut buf) {
            snaps.push(VisualState::from_bytes(&buf[..n]).expect("valid datagram"));
        }
    }
    assert_eq!(snaps.len(), 3, "one datagram per complete cycle");
    for (c, s) in snaps.iter().enumerate() {
        let t = c as f32 * 0.01;
        assert_eq!(s.cycle, c as u8);
        assert!(s.flags & flags::COMPLETE != 0);
        // Tolerances: half a DBC resolution step (1 mm, 1e-4 rad, 100 N) plus f32 rounding.
        assert!((s.trolley_x - (20.0 + t)).abs() <= 0.0005 + 1e-5, "x {}", s.trolley_x);
        assert!((s.phi - 0.08 * (0.7 * t).sin()).abs() <= 0.5e-4 + 1e-6, "phi {}", s.phi);
        assert!((s.theta - 0.03 * (0.7 * t).cos()).abs() <= 0.5e-4 + 1e-6);
        assert!((s.tension - (390_000.0 + 20_000.0 * s.phi)).abs() <= 100.0);
        assert!((s.hoist_l - 25.0).abs() <= 0.0005);
        assert_eq!(s.mode, CtrlMode::Running as u8);
    }

    // 3. `send` puts a sealed instructor command on the bus. Drop what is queued first:
    //    the deliberately corrupted InstructorCmd above is on our socket too (cansend).
    while let Ok(Some(_)) = can.recv(Duration::from_millis(1)) {}
    let state = dir.join("instructor.json");
    let st = Command::new(bridge_bin())
        .args(["send", &iface, "--repeat", "2", "--state"])
        .arg(&state)
        .args(["wind", "12.5", "90"])
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(st.success());
    let mut cmd_rx = RxGuard::for_msg::<InstructorCmd>();
    let mut cmds = Vec::new();
    let t0 = Instant::now();
    while cmds.len() < 2 && t0.elapsed() < Duration::from_secs(10) {
        if let Some(Ok(f)) = can.recv(Duration::from_millis(100)).unwrap() {
            if f.id == InstructorCmd::ID {
                cmd_rx.check(&f).expect("sealed instructor command");
                cmds.push(InstructorCmd::decode(&f).unwrap());
            }
        }
    }
    assert_eq!(cmds.len(), 2);
    assert!((cmds[1].wind_mean - 12.5).abs() < 0.05);
    assert!((cmds[1].wind_dir - std::f32::consts::FRAC_PI_2).abs() < 0.002);

    // 4. Stop the bridge (recording is flushed every 100 ms): it reported the bad frames
    //    and recorded everything.
    std::thread::sleep(Duration::from_millis(300));
    let mut child = bridge.0.take().unwrap();
    child.kill().unwrap();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "bridge crashed: {err}");
    assert!(err.contains("unknown CAN ID 0x555"), "{err}");
    assert!(err.contains("BadCrc"), "{err}");
    let (rec, rec_err) = read_log(std::fs::File::open(&record).map(std::io::BufReader::new).unwrap());
    assert!(rec_err.is_empty(), "{rec_err:?}");
    assert!(rec.iter().filter(|e| e.1.frame.id == SwingState::ID).count() >= 3);
    assert!(rec.iter().filter(|e| e.1.frame.id == HostHeartbeat::ID).count() >= 3);
    println!("bridge stderr:\n{err}");

    // 5. candump saw the heartbeat (VM run: candump -L writes CANDUMP_LOG in the background).
    if let Some(p) = std::env::var_os("CANDUMP_LOG") {
        let (entries, errs) = read_log(std::io::BufReader::new(std::fs::File::open(p).unwrap()));
        assert!(errs.is_empty(), "candump log unreadable: {errs:?}");
        let mut g = RxGuard::for_msg::<HostHeartbeat>();
        let hbs: Vec<_> = entries.iter().filter(|e| e.1.frame.id == HostHeartbeat::ID).collect();
        assert!(hbs.len() >= 3, "candump saw {} heartbeats", hbs.len());
        for e in hbs.iter().take(3) {
            g.check(&e.1.frame).expect("heartbeat as candump saw it");
        }
        println!("candump saw {} heartbeats", hbs.len());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// One HTTP/1.1 request to the station; (status, body).
fn http(addr: &str, method: &str, path: &str, body: &str) -> (u16, String) {
    let mut s = TcpStream::connect(addr).expect("connect to the station");
    s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    write!(
        s,
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nContent-Type: application/json\r\n\
         Content-Length: {}\r\n\r\n{body}",
        body.len()
    )
    .unwrap();
    let mut resp = Vec::new();
    let _ = s.read_to_end(&mut resp);
    let text = String::from_utf8_lossy(&resp).to_string();
    let status = text.split(' ').nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    let body = text.split_once("\r\n\r\n").map_or("", |(_, b)| b).to_string();
    (status, body)
}

/// The value of `"key":` in a JSON object's text (numbers, `true`/`false`).
fn field<'a>(json: &'a str, key: &str) -> Option<&'a str> {
    let rest = &json[json.find(&format!("\"{key}\":"))? + key.len() + 3..];
    Some(rest.split([',', '}']).next()?.trim())
}

#[test]
fn station_on_real_socketcan() {
    let Some(iface) = iface() else { return };
    let use_cansend = have_cansend();
    let can = Can::open(&iface).expect("open CAN");
    let mut child = Command::new(bridge_bin())
        .args(["serve", "--can", &iface, "--http", "127.0.0.1:0", "--duration", "120"])
        .stderr(Stdio::piped())
        .spawn()
        .expect("start host-bridge serve");
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let _bridge = Bridge(Some(child));
    let mut line = String::new();
    err.read_line(&mut line).unwrap();
    let addr = line.trim().strip_prefix("serving http://").unwrap_or_else(|| panic!("{line}")).to_string();
    std::thread::spawn(move || {
        let mut rest = String::new();
        let _ = err.read_to_string(&mut rest);
        print!("serve stderr:\n{rest}");
    });

    // 1. State frames in (cansend, as the cab would), the state out of /api/state.
    let (code, _) = http(&addr, "GET", "/api/state", "");
    assert_eq!(code, 503, "no state before the cab sent one");
    for c in 0..3u8 {
        for f in cycle_frames(c, f32::from(c) * 0.01) {
            send(&can, &f, use_cansend);
        }
    }
    let t0 = Instant::now();
    let state = loop {
        let (code, body) = http(&addr, "GET", "/api/state", "");
        if code == 200 && field(&body, "cycle") == Some("2") {
            break body;
        }
        assert!(t0.elapsed() < Duration::from_secs(20), "no state of cycle 2: {code} {body}");
        std::thread::sleep(Duration::from_millis(100));
    };
    let x: f64 = field(&state, "trolley_x").unwrap().parse().unwrap();
    assert!((x - 20.02).abs() < 0.001, "trolley_x {x} in {state}");
    assert_eq!(field(&state, "cab"), Some(format!("\"{iface}\"").as_str()), "{state}");
    assert_eq!(field(&state, "bus_errors"), Some("0"), "{state}");
    let (code, runs) = http(&addr, "GET", "/api/runs", "");
    assert_eq!((code, field(&runs, "choosable")), (200, Some("false")), "{runs}");

    // 2. Refused commands: 400 with the reason, nothing on the bus.
    while let Ok(Some(_)) = can.recv(Duration::from_millis(1)) {}
    for (body, why) in [
        (r#"{"run":{"scenario":"stops/host-loss.toml"}}"#, "scenario number"),
        (r#"{"levers":{"trolley":0.5}}"#, "sitl serve only"),
        (r#"{"wind":{"mean":80}}"#, "outside"),
    ] {
        let (code, text) = http(&addr, "POST", "/api/command", body);
        assert_eq!(code, 400, "{body}: {text}");
        assert!(text.contains(why), "{body}: {text}");
    }
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(300) {
        if let Some(Ok(f)) = can.recv(Duration::from_millis(50)).unwrap() {
            assert_ne!(f.id, InstructorCmd::ID, "a refused command reached the bus: {f:?}");
        }
    }

    // 3. A command becomes sealed InstructorCmd frames on the bus: the command, then the
    //    settings every 100 ms, the counter advancing; candump sees the same frames.
    let dump = Command::new("candump")
        .args(["-L", "-n", "3", &format!("{iface},{:03X}:7FF", InstructorCmd::ID)])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .ok();
    std::thread::sleep(Duration::from_millis(300)); // candump's socket is open
    let (code, text) = http(&addr, "POST", "/api/command", r#"{"freeze":true,"wind":{"mean":12.5}}"#);
    assert_eq!(code, 200, "{text}");
    let mut guard = RxGuard::for_msg::<InstructorCmd>();
    let mut cmds = Vec::new();
    let t0 = Instant::now();
    while cmds.len() < 3 && t0.elapsed() < Duration::from_secs(10) {
        if let Some(Ok(f)) = can.recv(Duration::from_millis(100)).unwrap() {
            if f.id == InstructorCmd::ID {
                guard.check(&f).expect("the station's InstructorCmd passes CRC and counter checks");
                cmds.push(InstructorCmd::decode(&f).unwrap());
            }
        }
    }
    assert_eq!(cmds.len(), 3, "the command and two periodic repeats");
    for c in &cmds {
        assert!(c.freeze && (c.wind_mean - 12.5).abs() < 0.05, "{c:?}");
    }
    if let Some(mut d) = dump {
        let t0 = Instant::now();
        while d.try_wait().unwrap().is_none() && t0.elapsed() < Duration::from_secs(10) {
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = d.kill();
        let out = d.wait_with_output().unwrap();
        let (entries, errs) = read_log(&out.stdout[..]);
        assert!(errs.is_empty(), "candump output unreadable: {errs:?}");
        assert_eq!(entries.len(), 3, "candump saw {} InstructorCmd frames", entries.len());
        let mut g = RxGuard::for_msg::<InstructorCmd>();
        for e in &entries {
            g.check(&e.1.frame).expect("InstructorCmd as candump saw it");
            let c = InstructorCmd::decode(&e.1.frame).unwrap();
            assert!(c.freeze, "{c:?}");
        }
        println!("candump saw the station's InstructorCmd: {} sealed frames, freeze set", entries.len());
    } else {
        println!("no candump here: the frames were checked on the test's own socket only");
    }
    println!("station on {iface}: PASS");
}
