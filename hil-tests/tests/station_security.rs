//! The station as an attacker meets it, over real sockets against `sitl serve` on loopback:
//! a foreign page's POSTs (text/plain, form, multipart, no content type, a foreign or `null`
//! Origin), a foreign page's WebSocket, a rebound DNS name (foreign `Host`), script in a
//! drill's name, a command flood on one socket while another client commands, silent,
//! half-sent and idle connections and more of them than the station takes, and an
//! oversized WebSocket message. Each test asserts the attack had no effect on the cab, not
//! only the status code.

mod station_client;

use futures_util::{SinkExt, StreamExt};
use serde_json::{json, Value};
use station_client::*;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::Message;

/// The station's limits as its crate states them.
use host_bridge::station::listen::{BODY_TIMEOUT, HEADER_TIMEOUT, MAX_CONNECTIONS};
use host_bridge::station::rate::{COMMANDS_PER_S, COMMAND_BURST, QUEUE_MAX};

const ESTOP: &str = "{\"inject\":[\"estop\"]}";

/// No injection on the bus and the cab Ready: nothing the attack sent reached it.
fn untouched(a: &str) {
    std::thread::sleep(Duration::from_millis(300));
    let s = state(a).unwrap();
    let inject = s["instructor"]["inject"].as_array().cloned().unwrap_or_default();
    assert!(inject.is_empty() && s["mode_name"] == "Ready", "the attack reached the cab: {s}");
    let (_, report) = http(a, "GET", "/report", "", None);
    assert!(!report.contains("inject estop"), "the debrief shows an injection");
}

#[test]
fn cross_site_posts_cannot_command() {
    let sitl = serve(&["--http", "127.0.0.1:0"]).unwrap();
    let a = sitl.addr.as_str();
    ready(a);
    let host = format!("Host: {a}\r\n");
    for (headers, code) in [
        // What a foreign page's form or fetch can send without a preflight.
        ("Origin: http://attacker.example\r\nContent-Type: text/plain\r\n", 403),
        ("Content-Type: text/plain;charset=UTF-8\r\n", 415),
        ("Content-Type: application/x-www-form-urlencoded\r\n", 415),
        ("Content-Type: multipart/form-data; boundary=x\r\n", 415),
        ("", 415),
        // JSON, but from another origin (or a sandboxed frame's `null`).
        ("Origin: http://attacker.example\r\nContent-Type: application/json\r\n", 403),
        ("Origin: null\r\nContent-Type: application/json\r\n", 403),
        ("Origin: http://127.0.0.1:1\r\nContent-Type: application/json\r\n", 403),
    ] {
        let r = request(a, "POST", "/api/command", &format!("{host}{headers}"), ESTOP);
        assert_eq!(r.status, code, "{headers:?}: {}", r.body);
    }
    let r = request(a, "GET", "/api/command?inject=estop", &host, "");
    assert_eq!(r.status, 405, "no command by GET");
    untouched(a);
    // The station's own page (its origin, JSON) does command: the refusals above are not
    // a station that refuses everything.
    let own = format!("{host}Origin: http://{a}\r\nContent-Type: application/json\r\n");
    let r = request(a, "POST", "/api/command", &own, "{\"freeze\":true}");
    assert_eq!(r.status, 200, "{}", r.body);
    wait_for(a, 2.0, "frozen", |s| s["frozen"] == true);
    // Every answer carries the policy.
    assert!(r.head.contains("content-security-policy: default-src 'none'; script-src 'self'"), "{}", r.head);
    assert!(r.head.contains("x-frame-options: deny") && r.head.contains("x-content-type-options: nosniff"));
}

#[test]
fn foreign_origin_websockets_are_refused() {
    let sitl = serve(&["--http", "127.0.0.1:0"]).unwrap();
    let a = sitl.addr.clone();
    let x0 = ready(&a)["trolley_x"].as_f64().unwrap();
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let a2 = a.clone();
    rt.block_on(async move {
        let with_origin = |o: &str| {
            let mut req = format!("ws://{a2}/ws").into_client_request().unwrap();
            req.headers_mut().insert("Origin", o.parse().unwrap());
            req
        };
        for origin in ["http://attacker.example", "null"] {
            match tokio_tungstenite::connect_async(with_origin(origin)).await {
                Err(tokio_tungstenite::tungstenite::Error::Http(r)) => {
                    assert_eq!(r.status(), 403, "{origin}")
                }
                Err(e) => panic!("{origin}: {e}"),
                Ok((mut ws, _)) => {
                    // What the foreign page would do with it.
                    for _ in 0..20 {
                        let _ = ws.send(Message::Text("{\"levers\":{\"trolley\":1}}".into())).await;
                        tokio::time::sleep(Duration::from_millis(50)).await;
                    }
                }
            }
        }
        let (mut ws, _) = tokio_tungstenite::connect_async(with_origin(&format!("http://{a2}")))
            .await
            .expect("its own origin");
        let Some(Ok(Message::Text(m))) = ws.next().await else { panic!("no hello") };
        assert!(m.contains("\"hello\""), "{m}");
    });
    let s = state(&a).unwrap();
    assert!((s["trolley_x"].as_f64().unwrap() - x0).abs() < 0.01, "the trolley moved: {x0} -> {s}");
    assert_eq!(s["lever_trolley"], 0.0);
}

#[test]
fn foreign_host_names_get_nothing() {
    let sitl = serve(&["--http", "127.0.0.1:0"]).unwrap();
    let a = sitl.addr.as_str();
    ready(a);
    let port = a.rsplit(':').next().unwrap();
    let json_ct = "Content-Type: application/json\r\n";
    for host in
        [format!("attacker.example:{port}"), "attacker.example".into(), format!("127.0.0.1.nip.io:{port}")]
    {
        for (method, path, body) in
            [("GET", "/api/state", ""), ("GET", "/", ""), ("POST", "/api/command", ESTOP)]
        {
            let r = request(a, method, path, &format!("Host: {host}\r\n{json_ct}"), body);
            assert_eq!(r.status, 403, "{host} {method} {path}: {}", r.body);
            assert!(!r.body.contains("trolley_x") && !r.body.contains("<canvas"), "{}", r.body);
        }
    }
    let r = request(a, "GET", "/api/state", "", "");
    assert_eq!(r.status, 400, "no Host at all");
    untouched(a);
    for host in [format!("localhost:{port}"), a.to_string(), format!("[::1]:{port}")] {
        let r = request(a, "GET", "/api/state", &format!("Host: {host}\r\n"), "");
        assert_eq!(r.status, 200, "{host}: {}", r.body);
    }
}

#[test]
fn script_in_a_drill_name_stays_text() {
    let dir = temp_dir("pwn");
    let drill =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/drills/stack-top.toml")).unwrap();
    let name = "</script><script>window.PWNED=1</script>";
    let drill = drill
        .lines()
        .map(|l| if l.starts_with("name") { format!("name = {name:?}") } else { l.into() })
        .collect::<Vec<_>>()
        .join("\n");
    let f = dir.join("pwn.toml");
    std::fs::write(&f, drill).unwrap();
    let sitl = serve(&["--http", "127.0.0.1:0", "--drill", f.to_str().unwrap()]).unwrap();
    let a = sitl.addr.as_str();
    let page = request(a, "GET", "/", &format!("Host: {a}\r\n"), "");
    assert_eq!(page.status, 200);
    assert!(!page.body.contains("PWNED"), "the page holds no run data");
    // Every script is a file of the station's: none inline for a name to break out of.
    for tag in page.body.split("<script").skip(1) {
        let (open, rest) = tag.split_once('>').unwrap();
        assert!(
            open.contains("src=\"station.js\"") && rest.starts_with("</script>"),
            "inline script: <script{tag}"
        );
    }
    let csp = page.head.lines().find(|l| l.starts_with("content-security-policy:")).expect("a CSP");
    assert!(csp.contains("script-src 'self'") && !csp.contains("unsafe-inline"), "{csp}");
    // The name reaches the page as JSON data, and the debrief escapes it.
    let run = request(a, "GET", "/api/run", &format!("Host: {a}\r\n"), "");
    assert!(run.head.contains("content-type: application/json"), "{}", run.head);
    let v: Value = serde_json::from_str(&run.body).unwrap();
    assert!(v["title"].as_str().unwrap().contains(name), "{v}");
    let (_, report) = http(a, "GET", "/report", "", None);
    assert!(
        !report.contains("<script>window.PWNED")
            && report.contains("&lt;/script&gt;&lt;script&gt;window.PWNED"),
        "{report}"
    );
}

#[test]
fn a_command_flood_on_one_socket_does_not_delay_another_client() {
    let sitl = serve(&["--http", "127.0.0.1:0"]).unwrap();
    let a = sitl.addr.clone();
    ready(&a);
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
    rt.block_on(async move {
        let url = format!("ws://{a}/ws");
        // The viewer: every state's arrival, and when it first shows the freeze.
        let (viewer, _) = tokio_tungstenite::connect_async(&url).await.unwrap();
        let watch = tokio::spawn(async move {
            let (_, mut rx) = viewer.split();
            let (mut arrivals, mut frozen_at) = (Vec::new(), None);
            let t0 = Instant::now();
            while t0.elapsed() < Duration::from_secs(4) {
                let Ok(Some(Ok(Message::Text(m)))) = tokio::time::timeout(Duration::from_secs(1), rx.next()).await else { break };
                if m.contains("\"type\":\"state\"") {
                    arrivals.push(Instant::now());
                    if frozen_at.is_none() && m.contains("\"frozen\":true") {
                        frozen_at = Some(Instant::now());
                    }
                }
            }
            (arrivals, frozen_at)
        });
        // The flood: 20 000 commands as fast as one socket takes them; its replies counted.
        let (flood, _) = tokio_tungstenite::connect_async(&url).await.unwrap();
        let (mut tx, mut rx) = flood.split();
        let replies = tokio::spawn(async move {
            let (mut ok, mut refused) = (0u32, 0u32);
            let t0 = Instant::now();
            // States keep coming on this socket too: read its replies for a while.
            while t0.elapsed() < Duration::from_secs(5) {
                let Ok(Some(Ok(Message::Text(m)))) = tokio::time::timeout(Duration::from_secs(1), rx.next()).await else {
                    break;
                };
                if m.contains("\"type\":\"reply\"") {
                    if m.contains("\"ok\":true") {
                        ok += 1;
                    } else {
                        assert!(m.contains("too many commands"), "{m}");
                        refused += 1;
                    }
                }
            }
            (ok, refused)
        });
        let t_flood = Instant::now();
        let sender = tokio::spawn(async move {
            for k in 0..20_000u32 {
                let m = json!({"wind": {"mean": f64::from(k % 40)}}).to_string();
                if tx.send(Message::Text(m.into())).await.is_err() {
                    break;
                }
            }
            t_flood.elapsed()
        });
        tokio::time::sleep(Duration::from_millis(150)).await;
        // Another client's command in the middle of the flood.
        let a2 = a.clone();
        let t_cmd = Instant::now();
        let r = tokio::task::spawn_blocking(move || http(&a2, "POST", "/api/command", "{\"freeze\":true}", None)).await.unwrap();
        assert_eq!(r.0, 200, "{}", r.1);
        let flood_took = sender.await.unwrap();
        let (arrivals, frozen_at) = watch.await.unwrap();
        let (ok, refused) = replies.await.unwrap();
        let delay = frozen_at.expect("the freeze reached the cab").duration_since(t_cmd);
        eprintln!("flood: 20000 commands sent in {flood_took:?}, {ok} taken, {refused} refused; freeze after {delay:?}");
        assert!(delay < Duration::from_millis(500), "the other client's freeze took {delay:?}");
        let gap = arrivals.windows(2).map(|w| w[1] - w[0]).max().unwrap();
        assert!(gap < Duration::from_millis(300), "the states stopped for {gap:?} during the flood");
        // The flood was held to its rate: a burst, the queue and the rate, no more.
        let allowed = COMMAND_BURST + COMMANDS_PER_S * (flood_took.as_secs_f64() + 2.5) + QUEUE_MAX as f64;
        assert!(f64::from(ok) <= allowed, "{ok} commands taken, at most {allowed} allowed");
        assert!(refused > 10_000, "{refused} refused");
    });
}

/// Reads `s` until the server closes it (EOF or reset) or `limit` passes; when it closed.
fn closed_within(s: &mut TcpStream, limit: Duration) -> Option<Duration> {
    let t0 = Instant::now();
    let mut buf = [0u8; 65536];
    while t0.elapsed() < limit {
        s.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
        match s.read(&mut buf) {
            Ok(0) => return Some(t0.elapsed()),
            Ok(_) => {}
            Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
            Err(_) => return Some(t0.elapsed()),
        }
    }
    None
}

#[test]
fn silent_half_sent_and_idle_connections_are_closed_and_their_number_capped() {
    let sitl = serve(&["--http", "127.0.0.1:0"]).unwrap();
    let a = sitl.addr.as_str();
    ready(a);
    let limit = HEADER_TIMEOUT.max(BODY_TIMEOUT) + Duration::from_secs(3);
    // As many silent connections as the station takes: one more is told at once.
    let mut silent: Vec<TcpStream> = (0..MAX_CONNECTIONS).map(|_| TcpStream::connect(a).unwrap()).collect();
    std::thread::sleep(Duration::from_millis(300));
    let t0 = Instant::now();
    let r = request(a, "GET", "/api/state", &format!("Host: {a}\r\n"), "");
    assert_eq!(r.status, 503, "one more than the cap: {}", r.body);
    assert!(t0.elapsed() < Duration::from_secs(2), "told at once, not left waiting");
    // Silent ones are closed after the head timeout; then the station serves again.
    let t0 = Instant::now();
    for (k, s) in silent.iter_mut().enumerate() {
        let left = limit.saturating_sub(t0.elapsed());
        assert!(
            closed_within(s, left).is_some(),
            "silent connection {k} still open after {:?}",
            t0.elapsed()
        );
    }
    assert!(state(a).is_some(), "served again");

    // A head trickled a line a second (slowloris), a body that stops short, and a
    // keep-alive connection left idle after its answer.
    let mut slow = TcpStream::connect(a).unwrap();
    write!(slow, "GET /api/state HTTP/1.1\r\nHost: {a}\r\n").unwrap();
    let mut short = TcpStream::connect(a).unwrap();
    write!(short, "POST /api/command HTTP/1.1\r\nHost: {a}\r\nContent-Type: application/json\r\nContent-Length: 100\r\n\r\n{{\"freeze\"").unwrap();
    let mut idle = TcpStream::connect(a).unwrap();
    write!(idle, "GET /api/state HTTP/1.1\r\nHost: {a}\r\n\r\n").unwrap();
    let t0 = Instant::now();
    let (mut slow_closed, mut others) = (None, Vec::new());
    while t0.elapsed() < limit && slow_closed.is_none() {
        if slow.write_all(b"X-Slow: 1\r\n").is_err() {
            slow_closed = Some(t0.elapsed());
            break;
        }
        if let Some(d) = closed_within(&mut slow, Duration::from_secs(1)) {
            slow_closed = Some(d + t0.elapsed() - Duration::from_secs(1));
        }
    }
    assert!(slow_closed.is_some(), "a trickled head is still read after {:?}", t0.elapsed());
    for (what, s) in [("a body cut short", &mut short), ("an idle keep-alive connection", &mut idle)] {
        let left = limit.saturating_sub(t0.elapsed()) + Duration::from_secs(1);
        others.push((what, closed_within(s, left)));
    }
    for (what, d) in others {
        assert!(d.is_some(), "{what} still open after {:?}", t0.elapsed());
    }
    assert_eq!(state(a).unwrap()["frozen"], false, "the cut-short command did nothing");
}

/// Opens a WebSocket by hand (so its frames can be written as an attacker would).
fn ws_handshake(a: &str) -> TcpStream {
    let mut s = TcpStream::connect(a).unwrap();
    write!(
        s,
        "GET /ws HTTP/1.1\r\nHost: {a}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
         Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n"
    )
    .unwrap();
    let mut head = Vec::new();
    let mut b = [0u8; 1];
    while !head.ends_with(b"\r\n\r\n") {
        s.read_exact(&mut b).unwrap();
        head.push(b[0]);
    }
    assert!(head.starts_with(b"HTTP/1.1 101"), "{}", String::from_utf8_lossy(&head));
    s
}

/// A masked client frame's header: `fin`, `opcode`, payload length.
fn frame_head(fin: bool, opcode: u8, len: u64) -> Vec<u8> {
    let mut h = vec![if fin { 0x80 } else { 0 } | opcode];
    if len < 126 {
        h.push(0x80 | len as u8);
    } else if len <= 0xFFFF {
        h.push(0x80 | 126);
        h.extend((len as u16).to_be_bytes());
    } else {
        h.push(0x80 | 127);
        h.extend(len.to_be_bytes());
    }
    h.extend([1, 2, 3, 4]); // the mask
    h
}

#[test]
fn an_oversized_websocket_message_is_refused_before_it_is_read() {
    let sitl = serve(&["--http", "127.0.0.1:0"]).unwrap();
    let a = sitl.addr.as_str();
    ready(a);
    let rss = |pid: u32| {
        let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
        s.lines()
            .find_map(|l| l.strip_prefix("VmRSS:"))
            .and_then(|v| v.split_whitespace().next()?.parse::<u64>().ok())
    };
    let rss0 = rss(sitl.child.id());
    // An unfinished 45 MB message in frames of 15 MB (under the WebSocket library's own
    // frame limit): the connection is closed at the first frame's head, nothing buffered.
    let mut s = ws_handshake(a);
    let chunk = vec![b'x'; 65536];
    let (t0, mut sent) = (Instant::now(), 0usize);
    s.set_write_timeout(Some(Duration::from_millis(200))).unwrap();
    'frames: for op in [1u8, 0, 0] {
        if s.write_all(&frame_head(false, op, 15_000_000)).is_err() {
            break;
        }
        let mut left = 15_000_000usize;
        while left > 0 && t0.elapsed() < Duration::from_secs(3) {
            match s.write(&chunk[..left.min(chunk.len())]) {
                Ok(n) => {
                    sent += n;
                    left -= n;
                }
                Err(e)
                    if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
                Err(_) => break 'frames,
            }
        }
    }
    let closed = closed_within(&mut s, Duration::from_secs(2));
    let grew = rss(sitl.child.id()).zip(rss0).map(|(b, a)| b.saturating_sub(a));
    eprintln!("oversized: {sent} bytes sent before the close; the server grew by {grew:?} kB");
    assert!(closed.is_some() && sent < 8 << 20, "still open after {:?} and {sent} bytes", t0.elapsed());
    assert!(grew.is_none_or(|g| g < 10_000), "the server grew by {grew:?} kB");
    // A message in small frames, together over the limit: closed as well.
    let mut s = ws_handshake(a);
    let part = vec![b' '; 3000];
    for (fin, op) in [(false, 1), (false, 0), (false, 0)] {
        let mut f = frame_head(fin, op, part.len() as u64);
        f.extend(part.iter().enumerate().map(|(i, c)| c ^ [1, 2, 3, 4][i % 4]));
        if s.write_all(&f).is_err() {
            break;
        }
    }
    assert!(closed_within(&mut s, Duration::from_secs(3)).is_some(), "a fragmented 9 kB message was taken");
    assert!(state(a).is_some(), "the station goes on");
}

#[test]
fn a_steady_stream_of_commands_is_held_to_the_rate() {
    let sitl = serve(&["--http", "127.0.0.1:0"]).unwrap();
    let a = sitl.addr.clone();
    ready(&a);
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    rt.block_on(async move {
        let (ws, _) = tokio_tungstenite::connect_async(format!("ws://{a}/ws")).await.unwrap();
        let (mut tx, mut rx) = ws.split();
        // 100 commands a second for 2 s: slow enough that its queue never fills.
        let send = tokio::spawn(async move {
            for k in 0..200u32 {
                let m = json!({"id": k, "wind": {"mean": f64::from(k % 40)}}).to_string();
                tx.send(Message::Text(m.into())).await.unwrap();
                tokio::time::sleep(Duration::from_millis(10)).await;
            }
            tx
        });
        let (mut ok, mut refused, t0) = (0u32, 0u32, Instant::now());
        while ok + refused < 200 && t0.elapsed() < Duration::from_secs(15) {
            let Ok(Some(Ok(Message::Text(m)))) =
                tokio::time::timeout(Duration::from_secs(3), rx.next()).await
            else {
                break;
            };
            if m.contains("\"type\":\"reply\"") {
                if m.contains("\"ok\":true") {
                    ok += 1;
                } else {
                    refused += 1;
                }
            }
        }
        let _tx = send.await.unwrap();
        // The bucket starts full at the connection, a moment before t0: a few tokens of slack.
        let allowed = COMMAND_BURST + COMMANDS_PER_S * t0.elapsed().as_secs_f64() + 3.0;
        eprintln!("steady stream: 200 commands, {ok} taken, {refused} refused in {:?}", t0.elapsed());
        assert!(
            f64::from(ok) <= allowed,
            "{ok} taken in {:?}: more than the rate allows ({allowed})",
            t0.elapsed()
        );
        assert!(refused >= 200 - allowed as u32 - QUEUE_MAX as u32, "{refused} refused");
    });
}
