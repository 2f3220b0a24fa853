//! A `sitl serve` child and a plain HTTP/1.1 client over a real socket, for the station's
//! tests (each test file uses some of it).
#![allow(dead_code)]

use serde_json::Value;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A `sitl serve` child, killed on drop.
pub struct Sitl {
    pub child: Child,
    pub addr: String,
}

impl Drop for Sitl {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts `sitl serve ARGS` (on Zenoh at a port of its own, not the default 7447 the
/// tests' other cabs would share; without records unless ARGS give `--db`); its address,
/// or its stderr when it refused to start.
pub fn serve(args: &[&str]) -> Result<Sitl, String> {
    let records: &[&str] =
        if args.iter().any(|a| *a == "--db" || *a == "--no-db") { &[] } else { &["--no-db"] };
    let mut child = Command::new(env!("CARGO_BIN_EXE_sitl"))
        .arg("serve")
        .args(["--zenoh-listen", "tcp/127.0.0.1:0"])
        .args(args)
        .args(records)
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .map_err(|e| e.to_string())?;
    let mut err = BufReader::new(child.stderr.take().ok_or("no stderr")?);
    let mut line = String::new();
    let _ = err.read_line(&mut line);
    let addr = match line.trim().strip_prefix("serving http://") {
        Some(a) => a.to_string(),
        None => {
            let mut rest = String::new();
            let _ = err.read_to_string(&mut rest);
            let _ = child.wait();
            return Err(format!("{line}{rest}"));
        }
    };
    // Keep draining stderr so the child never blocks on it.
    std::thread::spawn(move || {
        let mut sink = String::new();
        let _ = err.read_to_string(&mut sink);
    });
    Ok(Sitl { child, addr })
}

/// An answer: status, head (lower-case), body.
pub struct Answer {
    pub status: u16,
    pub head: String,
    pub body: String,
}

/// Sends `raw` (a whole request) and reads the answer to its end.
pub fn raw(addr: &str, raw: &[u8]) -> Answer {
    let mut s = TcpStream::connect(addr).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    s.write_all(raw).unwrap();
    let mut resp = Vec::new();
    let _ = s.read_to_end(&mut resp);
    let text = String::from_utf8_lossy(&resp).to_string();
    let status = text.split(' ').nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    let (head, body) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    let head = head.to_ascii_lowercase();
    // Chunked bodies: good enough for JSON and short text, strip the chunk-size lines.
    let body = if head.contains("transfer-encoding: chunked") {
        body.split("\r\n").enumerate().filter(|(i, _)| i % 2 == 1).map(|(_, p)| p).collect()
    } else {
        body.to_string()
    };
    Answer { status, head, body }
}

/// One request with the given extra header lines ("Name: value\r\n" each).
pub fn request(addr: &str, method: &str, path: &str, headers: &str, body: &str) -> Answer {
    let r = format!(
        "{method} {path} HTTP/1.1\r\nConnection: close\r\n{headers}Content-Length: {}\r\n\r\n{body}",
        body.len()
    );
    raw(addr, r.as_bytes())
}

/// One JSON request as the station's tools make it (its Host, no Origin); (status, body).
pub fn http(addr: &str, method: &str, path: &str, body: &str, token: Option<&str>) -> (u16, String) {
    let auth = token.map_or(String::new(), |t| format!("Authorization: Bearer {t}\r\n"));
    let a = request(
        addr,
        method,
        path,
        &format!("Host: {addr}\r\nContent-Type: application/json\r\n{auth}"),
        body,
    );
    (a.status, a.body)
}

pub fn state(addr: &str) -> Option<Value> {
    let (code, body) = http(addr, "GET", "/api/state", "", None);
    (code == 200).then(|| serde_json::from_str(&body).expect("state JSON"))
}

pub fn command(addr: &str, body: Value) -> String {
    let (code, text) = http(addr, "POST", "/api/command", &body.to_string(), None);
    assert_eq!(code, 200, "{body}: {text}");
    text
}

/// Waits up to `secs` for the state to satisfy `f`; the state that did.
pub fn wait_for(addr: &str, secs: f64, what: &str, f: impl Fn(&Value) -> bool) -> Value {
    let t0 = Instant::now();
    let mut last = None;
    while t0.elapsed().as_secs_f64() < secs {
        if let Some(s) = state(addr) {
            if f(&s) {
                return s;
            }
            last = Some(s);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    panic!("no state with {what} within {secs} s; last {last:?}");
}

pub fn ready(addr: &str) -> Value {
    wait_for(addr, 20.0, "mode Ready", |s| s["mode_name"] == "Ready")
}

/// A temporary directory of this test process, made afresh.
pub fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("station-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Writes a token file of mode 600.
pub fn token_file(dir: &std::path::Path, token: &str) -> std::path::PathBuf {
    let p = dir.join("token");
    std::fs::write(&p, format!("{token}\n")).unwrap();
    std::fs::set_permissions(&p, std::os::unix::fs::PermissionsExt::from_mode(0o600)).unwrap();
    p
}
