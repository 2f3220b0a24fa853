//! `sitl serve` over a real socket on 127.0.0.1: the state API and its fields (the
//! instructor settings read back from the bus, the cab's assists and inputs), the WebSocket
//! rate, each instructor command reaching the cab, clear faults + reset ending in Ready,
//! 400 on bad commands, the token off loopback, the runs on offer and a run chosen
//! restarting the cab with it (names kept inside the library), a scenario's events of every
//! kind replayed, one page driving while another views, and the debrief. The attacks on the
//! station are `station_security.rs`.

mod station_client;

use futures_util::{SinkExt, StreamExt};
use serde_json::{json, Value};
use station_client::*;
use std::time::{Duration, Instant};
use tokio_tungstenite::tungstenite::Message;

fn names(s: &Value, key: &str) -> Vec<String> {
    s[key]
        .as_array()
        .map_or_else(Vec::new, |a| a.iter().filter_map(|v| v.as_str().map(String::from)).collect())
}

#[test]
fn state_api_commands_and_errors_over_a_real_socket() {
    let sitl = serve(&["--http", "127.0.0.1:0"]).unwrap();
    let a = sitl.addr.as_str();
    assert!(a.starts_with("127.0.0.1:"), "{a}");
    let s = ready(a);
    for k in [
        "t",
        "time",
        "trolley_x",
        "gantry_y",
        "hoist_l",
        "phi",
        "theta",
        "tension",
        "cyl_pos",
        "cue_acc",
        "mode",
        "faults",
        "alarms",
        "cpu_load",
        "lever_trolley",
    ] {
        assert!(s[k].is_number(), "{k} in {s}");
    }
    assert_eq!(s["cab"], "sitl");
    assert_eq!(s["frozen"], false);
    assert_eq!(s["host_ok"], true);
    assert!(s["fault_names"].as_array().unwrap().is_empty(), "{s}");
    assert!(s["wbv"]["rms"].is_number(), "{s}");
    assert_eq!(s["inputs"]["key"], true, "the lever echo's inputs: {s}");
    assert_eq!(s["spreader"]["landed"], false, "{s}");
    // Real time: the cab's clock follows the wall clock.
    let (t0, w0) = (s["t"].as_f64().unwrap(), Instant::now());
    std::thread::sleep(Duration::from_millis(1000));
    let dt = state(a).unwrap()["t"].as_f64().unwrap() - t0;
    let wall = w0.elapsed().as_secs_f64();
    assert!((dt - wall).abs() < 0.25, "sim {dt:.3} s in {wall:.3} s of wall time");

    // The trainee's trolley lever, held by repeating it as the page does.
    let x0 = s["trolley_x"].as_f64().unwrap();
    let t0 = Instant::now();
    let moved = loop {
        command(a, json!({"levers": {"trolley": 0.5}}));
        let x = state(a).unwrap()["trolley_x"].as_f64().unwrap();
        if x > x0 + 0.2 || t0.elapsed() > Duration::from_secs(8) {
            break x;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(moved > x0 + 0.2, "trolley {x0} -> {moved}");
    command(a, json!({"levers": {"trolley": 0.0}}));

    // Freeze: the cab reports frozen and its model stops.
    command(a, json!({"freeze": true}));
    let f = wait_for(a, 2.0, "frozen", |s| s["frozen"] == true);
    assert_eq!(f["instructor"]["freeze"], true, "read back from the bus");
    std::thread::sleep(Duration::from_millis(500));
    let g = state(a).unwrap();
    assert_eq!(g["frozen"], true);
    for k in ["trolley_x", "hoist_l", "phi"] {
        assert_eq!(f[k], g[k], "{k} moved while frozen");
    }
    command(a, json!({"freeze": false}));
    wait_for(a, 2.0, "not frozen", |s| s["frozen"] == false);

    // Wind above the operating limit raises the wind alarm; the wind is read back from the bus.
    command(a, json!({"wind": {"mean": 30, "dir_deg": 90, "gust": 0.1}}));
    let w = wait_for(a, 3.0, "the wind alarm", |s| names(s, "alarm_names").contains(&"wind".into()));
    let c = &w["instructor"];
    assert!(
        (c["wind_mean"].as_f64().unwrap() - 30.0).abs() < 0.05
            && (c["wind_dir_deg"].as_f64().unwrap() - 90.0).abs() < 0.2,
        "{c}"
    );
    command(a, json!({"wind": {"mean": 0, "gust": 0}}));
    // The assists as the cab reports them, the scenario number as the bus carries it.
    command(a, json!({"assists": ["sway", "soft-landing"], "scenario": 7}));
    let s = wait_for(a, 2.0, "the assists on", |s| names(s, "assists") == ["sway", "soft-landing"]);
    assert_eq!(s["instructor"]["scenario"], 7);
    command(a, json!({"assists": []}));
    wait_for(a, 2.0, "the assists off", |s| names(s, "assists").is_empty());

    // An injected e-stop latches its fault. A reset in the very frame that releases it is
    // refused (the cab waits for the loop to read closed); clear faults + reset is the
    // sequence that works, and says where it ended.
    command(a, json!({"inject": ["estop"]}));
    let e = wait_for(a, 2.0, "the estop fault", |s| names(s, "fault_names").contains(&"estop".into()));
    assert_eq!(e["mode_name"], "EStop");
    assert_eq!(names(&e["instructor"], "inject"), ["estop"], "the injection read back from the bus");
    command(a, json!({"inject": [], "reset": true}));
    std::thread::sleep(Duration::from_millis(600));
    let s = state(a).unwrap();
    assert_eq!(s["mode_name"], "EStop", "the reset rode in the release's frame: {s}");
    let (code, text) = http(a, "POST", "/api/command", "{\"clear\":true}", None);
    assert_eq!(code, 200, "{text}");
    let r: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(r["result"], "Ready", "{r}");
    let s = state(a).unwrap();
    assert!(s["mode_name"] == "Ready" && names(&s, "fault_names").is_empty(), "{s}");
    // A tick-overrun's timing fault clears the same way.
    command(a, json!({"inject": ["tick-overrun"]}));
    wait_for(a, 2.0, "the timing fault", |s| names(s, "fault_names").contains(&"timing".into()));
    let (code, text) = http(a, "POST", "/api/command", "{\"clear\":true}", None);
    assert_eq!(code, 200, "{text}");
    assert!(state(a).unwrap()["fault_names"].as_array().unwrap().is_empty());
    // With a lever held off zero the cab refuses the reset, and the answer says why.
    command(a, json!({"inject": ["estop"]}));
    wait_for(a, 2.0, "the estop fault", |s| s["mode_name"] == "EStop");
    let holding = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(true));
    let (h, a2) = (holding.clone(), a.to_string());
    let lever = std::thread::spawn(move || {
        while h.load(std::sync::atomic::Ordering::Relaxed) {
            command(&a2, json!({"levers": {"trolley": 0.5}}));
            std::thread::sleep(Duration::from_millis(100));
        }
    });
    wait_for(a, 2.0, "the lever held", |s| s["lever_trolley"].as_f64().unwrap() > 0.3);
    let (code, text) = http(a, "POST", "/api/command", "{\"clear\":true}", None);
    holding.store(false, std::sync::atomic::Ordering::Relaxed);
    lever.join().unwrap();
    assert_eq!(code, 409, "{text}");
    assert!(text.contains("still EStop") && text.contains("levers not at zero: trolley +0.50"), "{text}");
    wait_for(a, 3.0, "the lever back at zero", |s| s["lever_trolley"].as_f64().unwrap().abs() < 0.01);
    let (code, text) = http(a, "POST", "/api/command", "{\"clear\":true}", None);
    assert!(code == 200 && text.contains("Ready"), "{text}");

    // Every frame the station sent passed the cab's and the mirror's CRC and counter checks.
    let s = state(a).unwrap();
    assert_eq!(s["bus_errors"], 0, "{s}");
    assert!(!names(&s, "alarm_names").contains(&"can_rx_reject".into()), "{s}");

    // Bad commands: 400 with the reason; nothing changes.
    for (body, why) in [
        ("{\"freez\":true}", "unknown field"),
        ("{\"wind\":{\"mean\":80}}", "outside 0"),
        ("{\"inject\":[\"bogus\"]}", "unknown fault"),
        ("{\"levers\":{\"hoist\":3}}", "outside -1..=1"),
        ("[1,2", "not a station command"),
        ("{}", "empty command"),
        ("{\"clear\":true,\"freeze\":true}", "alone"),
    ] {
        let (code, text) = http(a, "POST", "/api/command", body, None);
        assert_eq!(code, 400, "{body}: {text}");
        assert!(text.contains(why), "{body}: {text}");
    }
    let (code, scores) = http(a, "GET", "/api/scores", "", None);
    assert_eq!((code, scores.trim()), (200, "[]"));
    let (code, cfg) = http(a, "GET", "/api/config", "", None);
    let cfg: Value = serde_json::from_str(&cfg).unwrap();
    assert_eq!((code, &cfg["levers"], &cfg["token_needed"]), (200, &json!(true), &json!(false)), "{cfg}");
    let (code, page) = http(a, "GET", "/", "", None);
    assert!(code == 200 && page.contains("<canvas"), "{page}");

    // The debrief: events in time order, by name, each instructor action with who did it.
    let (code, report) = http(a, "GET", "/report", "", None);
    assert!(code == 200 && report.contains("<svg") && report.contains("action value"), "{report}");
    let at = |s: &str| report.find(s).unwrap_or_else(|| panic!("{s:?} not in the debrief"));
    assert!(at("freeze on (HTTP client)") < at("wind 30.0 m/s towards 90°, gusts 0.10 (HTTP client)"));
    assert!(at("inject estop (HTTP client)") < at(">fault</td><td>estop"));
    assert!(at(">fault</td><td>estop") < at("clear faults + reset: Ready (HTTP client)"));
    assert!(at("reset; injections cleared (HTTP client)") < at("clear faults + reset: Ready"));
    assert!(
        report.contains("clear faults + reset failed: still EStop: levers not at zero"),
        "the refusal too"
    );
    assert!(report.contains("fault cleared</td><td>estop"), "the clear's time");
    assert!(!report.contains("host_lost"), "the host link coming up at power-on is not an event");
}

#[test]
fn websocket_streams_at_50_hz_or_more_and_takes_commands() {
    let sitl = serve(&["--http", "127.0.0.1:0"]).unwrap();
    let a = sitl.addr.clone();
    ready(&a);
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    rt.block_on(async move {
        let (mut ws, _) = tokio_tungstenite::connect_async(format!("ws://{a}/ws")).await.unwrap();
        let (mut n, mut first, mut last) = (0u32, None, 0.0);
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(2) {
            let Some(Ok(Message::Text(m))) = ws.next().await else { panic!("stream ended") };
            let v: Value = serde_json::from_str(&m).unwrap();
            if v["type"] == "state" {
                n += 1;
                let t = v["t"].as_f64().unwrap();
                first.get_or_insert(t);
                last = t;
            }
        }
        let rate = f64::from(n) / t0.elapsed().as_secs_f64();
        assert!(rate >= 50.0, "{rate:.1} states/s");
        assert!(last - first.unwrap() > 1.5, "the states advance");
        ws.send(Message::Text("{\"freeze\":true,\"id\":1}".into())).await.unwrap();
        ws.send(Message::Text("{\"freeze\":1,\"id\":2}".into())).await.unwrap();
        let mut replies = Vec::new();
        let mut frozen = false;
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(3) && !(replies.len() == 2 && frozen) {
            let Some(Ok(Message::Text(m))) = ws.next().await else { panic!("stream ended") };
            let v: Value = serde_json::from_str(&m).unwrap();
            if v["type"] == "reply" {
                replies.push(v);
            } else if v["type"] == "state" && v["frozen"] == true {
                frozen = true;
            }
        }
        assert!(frozen, "freeze over the WebSocket reached the cab");
        assert_eq!((&replies[0]["ok"], &replies[0]["id"]), (&json!(true), &json!(1)), "{replies:?}");
        assert_eq!((&replies[1]["ok"], &replies[1]["id"]), (&json!(false), &json!(2)), "{replies:?}");
        assert!(replies[1]["error"].as_str().unwrap().contains("invalid type"), "{replies:?}");
    });
}

#[test]
fn a_second_page_views_and_never_moves_a_held_lever() {
    let sitl = serve(&["--http", "127.0.0.1:0"]).unwrap();
    let a = sitl.addr.clone();
    ready(&a);
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    rt.block_on(async move {
        let url = format!("ws://{a}/ws");
        let (mut p1, _) = tokio_tungstenite::connect_async(&url).await.unwrap();
        let (mut p2, _) = tokio_tungstenite::connect_async(&url).await.unwrap();
        // Each page's messages until `f` accepts one; that one.
        async fn until(ws: &mut station_client_ws::Ws, f: impl Fn(&Value) -> bool) -> Value {
            let t0 = Instant::now();
            loop {
                assert!(t0.elapsed() < Duration::from_secs(20), "no such message in 20 s (a loaded machine)");
                let Some(Ok(Message::Text(m))) = ws.next().await else { panic!("stream ended") };
                let v: Value = serde_json::from_str(&m).unwrap();
                if f(&v) {
                    return v;
                }
            }
        }
        let h1 = until(&mut p1, |v| v["type"] == "hello").await;
        let h2 = until(&mut p2, |v| v["type"] == "hello").await;
        let (c1, c2) = (h1["client"].clone(), h2["client"].clone());
        let d = until(&mut p2, |v| v["type"] == "driver").await;
        assert_eq!((&d["holder"], &d["client"]), (&json!("page"), &c1), "the first page drives: {d}");
        let lever = |t: f64| Message::Text(json!({"levers": {"trolley": t}}).to_string().into());
        p1.send(lever(0.5)).await.unwrap();
        until(&mut p1, |v| v["type"] == "state" && v["lever_trolley"].as_f64().unwrap() > 0.3).await;
        // The second page's zero is refused and never reaches the cab.
        for _ in 0..5 {
            p2.send(lever(0.0)).await.unwrap();
            let r = until(&mut p2, |v| v["type"] == "reply").await;
            assert!(r["error"].as_str().unwrap().contains("view only"), "{r}");
            p1.send(lever(0.5)).await.unwrap();
        }
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_millis(500) {
            let s = until(&mut p2, |v| v["type"] == "state").await;
            assert!(s["lever_trolley"].as_f64().unwrap() > 0.3, "the held lever moved: {s}");
        }
        // Handed over: zero first, then the second page drives.
        p2.send(Message::Text("{\"drive\":\"take\",\"id\":9}".into())).await.unwrap();
        let r = until(&mut p2, |v| v["type"] == "reply" && v["id"] == 9).await;
        assert_eq!(r["ok"], true, "{r}");
        let d = until(&mut p1, |v| v["type"] == "driver").await;
        assert_eq!(d["client"], c2, "{d}");
        until(&mut p2, |v| v["type"] == "state" && v["lever_trolley"].as_f64().unwrap().abs() < 0.01).await;
        p1.send(lever(0.5)).await.unwrap();
        let r = until(&mut p1, |v| v["type"] == "reply").await;
        assert!(r["error"].as_str().unwrap().contains("view only"), "{r}");
    });
}

mod station_client_ws {
    pub type Ws =
        tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;
}

#[test]
fn off_loopback_commands_need_the_token_and_state_stays_readable() {
    let e = serve(&["--http", "0.0.0.0:0"]).err().expect("refused without a token");
    assert!(e.contains("--token-file"), "{e}");

    let dir = temp_dir("token");
    let token = "s3cret-token-of-the-station";
    let tf = token_file(&dir, token);
    let sitl = serve(&["--http", "0.0.0.0:0", "--token-file", tf.to_str().unwrap()]).unwrap();
    let port = sitl.addr.rsplit(':').next().unwrap().to_string();
    let a = format!("127.0.0.1:{port}");
    ready(&a);
    let body = "{\"freeze\":true}";
    let (code, text) = http(&a, "POST", "/api/command", body, None);
    assert_eq!(code, 401, "{text}");
    assert!(text.contains("token"), "{text}");
    let (code, _) = http(&a, "POST", "/api/command", body, Some("wrong-token-of-the-station"));
    assert_eq!(code, 401);
    assert_eq!(state(&a).unwrap()["frozen"], false, "nothing reached the cab");
    let (code, cfg) = http(&a, "GET", "/api/config", "", None);
    assert!(code == 200 && cfg.contains("\"token_needed\":true"), "the page asks for it: {cfg}");
    // The scheme in any case (RFC 7235).
    let r = request(
        &a,
        "POST",
        "/api/command",
        &format!("Host: {a}\r\nContent-Type: application/json\r\nAuthorization: bearer {token}\r\n"),
        body,
    );
    assert_eq!(r.status, 200, "{}", r.body);
    wait_for(&a, 2.0, "frozen", |s| s["frozen"] == true);

    // The WebSocket: states for anyone, commands after the token (the page's first message).
    let a2 = a.clone();
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    rt.block_on(async move {
        let (mut ws, _) = tokio_tungstenite::connect_async(format!("ws://{a2}/ws")).await.unwrap();
        let mut replies = Vec::new();
        for m in ["{\"freeze\":false,\"id\":1}", "{\"auth\":\"wrong\",\"id\":2}"] {
            ws.send(Message::Text(m.into())).await.unwrap();
        }
        ws.send(Message::Text(json!({"auth": token, "id": 3}).to_string().into())).await.unwrap();
        ws.send(Message::Text("{\"freeze\":false,\"id\":4}".into())).await.unwrap();
        let t0 = Instant::now();
        while replies.len() < 4 && t0.elapsed() < Duration::from_secs(20) {
            let Some(Ok(Message::Text(m))) = ws.next().await else { panic!("stream ended") };
            let v: Value = serde_json::from_str(&m).unwrap();
            if v["type"] == "reply" {
                replies.push(v);
            }
        }
        let ok: Vec<_> = replies.iter().map(|r| r["ok"].as_bool().unwrap()).collect();
        assert_eq!(ok, [false, false, true, true], "{replies:?}");
        assert!(replies[0]["error"].as_str().unwrap().contains("token"), "{replies:?}");
    });
    wait_for(&a, 2.0, "unfrozen", |s| s["frozen"] == false);
}

/// `sitl serve ARGS` must refuse to start within 10 s; its message.
fn refused(args: &[&str]) -> String {
    let t0 = Instant::now();
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_sitl"))
        .arg("serve")
        .args(args)
        .stderr(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    loop {
        if let Some(st) = child.try_wait().unwrap() {
            let mut err = String::new();
            std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
            assert_eq!(st.code(), Some(2), "{err}");
            return err;
        }
        if t0.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            panic!("sitl serve {args:?} still running after 10 s");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn token_files_are_checked_like_any_input() {
    let dir = temp_dir("token-files");
    let fifo = dir.join("fifo");
    assert!(std::process::Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let open = dir.join("open");
    std::fs::write(&open, "s3cret-token-of-the-station\n").unwrap();
    std::fs::set_permissions(&open, std::os::unix::fs::PermissionsExt::from_mode(0o644)).unwrap();
    let short = token_file(&dir, "s3cret");
    for (file, why) in [
        (fifo.to_str().unwrap(), "is a FIFO"),
        ("/dev/zero", "is a character device"),
        (open.to_str().unwrap(), "chmod 600"),
        (short.to_str().unwrap(), "fewer than 16"),
    ] {
        let e = refused(&["--http", "0.0.0.0:0", "--token-file", file]);
        assert!(e.contains("--token-file") && e.contains(why), "{file}: {e}");
    }
}

#[test]
fn runs_are_listed_and_a_choice_restarts_the_cab_with_it() {
    // A library of its own: names, a bad file, a link and a file outside it.
    let dir = temp_dir("lib");
    let lib = dir.join("lib");
    for d in ["scenarios/sub", "drills"] {
        std::fs::create_dir_all(lib.join(d)).unwrap();
    }
    let start = |x: f64| format!("max_time = 60.0\n[start]\nx = {x}\ny = 50.0\nl = 20.0\n");
    std::fs::write(lib.join("scenarios/a.toml"), start(12.0)).unwrap();
    std::fs::write(lib.join("scenarios/sub/b.toml"), start(30.0)).unwrap();
    std::fs::write(lib.join("scenarios/bad.toml"), "max_time = 60.0\nkk = 1\n").unwrap();
    std::fs::write(dir.join("outside.toml"), start(20.0)).unwrap();
    std::os::unix::fs::symlink(dir.join("outside.toml"), lib.join("scenarios/link.toml")).unwrap();
    let drill =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/drills/stack-top.toml")).unwrap();
    std::fs::write(lib.join("drills/stack.toml"), drill).unwrap();

    let sitl = serve(&["--http", "127.0.0.1:0", "--library", lib.to_str().unwrap()]).unwrap();
    let a = sitl.addr.as_str();
    ready(a);
    let (code, body) = http(a, "GET", "/api/runs", "", None);
    assert_eq!(code, 200, "{body}");
    let runs: Value = serde_json::from_str(&body).unwrap();
    assert_eq!(runs["choosable"], true);
    assert_eq!(runs["library"], "lib", "the library's name, not where it is: {runs}");
    assert!(!body.contains(dir.to_str().unwrap()), "no path of this machine: {body}");
    assert_eq!(runs["scenarios"], json!(["a.toml", "bad.toml", "sub/b.toml"]), "the link out is not offered");
    assert_eq!(runs["drills"], json!(["stack.toml"]));
    let (_, cfg) = http(a, "GET", "/api/config", "", None);
    assert!(cfg.contains("\"runs\":true"), "the page offers the runs: {cfg}");
    let (_, r) = http(a, "GET", "/api/run", "", None);
    let r: Value = serde_json::from_str(&r).unwrap();
    assert_eq!((&r["choice"], &r["title"]), (&json!("default"), &json!("default ship-to-shore bay")), "{r}");
    assert!(
        r["bay"]["supports"].as_array().unwrap().iter().any(|s| s["container"] == true),
        "the bay's box: {r}"
    );

    // Refused with the reason, the run going on.
    let t_before = state(a).unwrap()["t"].as_f64().unwrap();
    for (body, why) in [
        (json!({"run": {"scenario": "../outside.toml"}}), "no `..`"),
        (json!({"run": {"scenario": dir.join("outside.toml")}}), "no absolute path"),
        (json!({"run": {"scenario": "link.toml"}}), "not a file inside the library's scenarios/"),
        (json!({"run": {"scenario": "missing.toml"}}), "no such file in the library's scenarios/"),
        (json!({"run": {"scenario": "bad.toml"}}), "scenarios/bad.toml:2:1: unknown field"),
        (json!({"run": {"drill": "../scenarios/a.toml"}}), "no `..`"),
        (json!({"run": {"drill": "a.toml"}}), "no such file"),
        (json!({"run": {"movie": "a.toml"}}), "unknown variant"),
        (json!({"run": "default", "freeze": true}), "alone"),
    ] {
        let (code, text) = http(a, "POST", "/api/command", &body.to_string(), None);
        assert_eq!(code, 400, "{body}: {text}");
        assert!(text.contains(why), "{body}: {text}");
        assert!(!text.contains(lib.to_str().unwrap()), "no path of this machine: {text}");
    }
    std::thread::sleep(Duration::from_millis(200));
    let s = state(a).unwrap();
    assert!(s["t"].as_f64().unwrap() > t_before + 0.1, "the run went on from {t_before}: {s}");

    // Frozen, then a scenario: the new cab starts from its own start, unfrozen (the
    // station's settings start afresh too), its clock from zero.
    command(a, json!({"freeze": true}));
    wait_for(a, 2.0, "frozen", |s| s["frozen"] == true);
    // Only the new run stands at x = 30 (the default bay's trolley stands at 45, no lever moves).
    command(a, json!({"run": {"scenario": "sub/b.toml"}}));
    let s = wait_for(a, 10.0, "the new run at x = 30", |s| {
        (s["trolley_x"].as_f64().unwrap() - 30.0).abs() < 0.01
    });
    assert!(s["t"].as_f64().unwrap() < 2.0, "{s}");
    std::thread::sleep(Duration::from_millis(400));
    let s = state(a).unwrap();
    assert_eq!(s["frozen"], false, "the old run's freeze is not re-sent: {s}");
    assert_eq!(s["bus_errors"], 0, "{s}");
    let (_, r) = http(a, "GET", "/api/run", "", None);
    assert!(
        r.contains("scenario sub/b.toml") && r.contains("{\"scenario\":\"sub/b.toml\"}"),
        "the run and its choice: {r}"
    );
    let (code, scores) = http(a, "GET", "/api/scores", "", None);
    assert_eq!((code, scores.trim()), (200, "[]"));
    // The debrief starts afresh; the first run's is kept and listed.
    let (_, report) = http(a, "GET", "/report", "", None);
    assert!(report.contains("run 2") && !report.contains("freeze on"), "{report}");
    assert!(report.contains("href=\"report?run=1\""), "{report}");
    let (_, old) = http(a, "GET", "/report?run=1", "", None);
    assert!(old.contains("default ship-to-shore bay") && old.contains("freeze on (HTTP client)"), "{old}");

    // A drill over the WebSocket: every page hears of the new run, then its states follow.
    let a2 = a.to_string();
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    rt.block_on(async move {
        let (mut ws, _) = tokio_tungstenite::connect_async(format!("ws://{a2}/ws")).await.unwrap();
        // The first run message is the current run's; the next one the drill's.
        let mut runs_heard = 0;
        ws.send(Message::Text(json!({"run": {"drill": "stack.toml"}}).to_string().into())).await.unwrap();
        let (mut told, mut x) = (None, None);
        let t0 = Instant::now();
        while x.is_none() && t0.elapsed() < Duration::from_secs(10) {
            let Some(Ok(Message::Text(m))) = ws.next().await else { panic!("stream ended") };
            let v: Value = serde_json::from_str(&m).unwrap();
            if v["type"] == "run" {
                runs_heard += 1;
                if runs_heard == 2 {
                    told = Some(v.clone());
                }
            } else if v["type"] == "state" && told.is_some() {
                x = v["trolley_x"].as_f64();
            } else if v["type"] == "reply" {
                assert_eq!(v["ok"], true, "{v}");
            }
        }
        let told = told.expect("the run message");
        let title = told["title"].as_str().unwrap();
        assert!(title.contains("stack top") && title.contains("stack.toml"), "{told}");
        assert_eq!(told["choice"], json!({"drill": "stack.toml"}));
        assert!(told["bay"]["supports"].as_array().unwrap().len() > 2, "the drill's stacks: {told}");
        assert!((x.unwrap() - 34.0).abs() < 0.01, "the drill's start x = 34: {x:?}");
    });
    // And back to the built-in bay.
    command(a, json!({"run": "default"}));
    wait_for(a, 10.0, "the default bay's start at x = 45", |s| {
        (s["trolley_x"].as_f64().unwrap() - 45.0).abs() < 0.01
    });
    let (_, r) = http(a, "GET", "/api/run", "", None);
    assert!(r.contains("default ship-to-shore bay"), "title back: {r}");
}

/// A scenario holding events of many kinds (instructor and cab) and a lever series.
const EVENTS: &str = r#"
max_time = 60.0
levers_between = "hold"
[start]
x = 20.0
y = 50.0
l = 20.0
[[lever]]
t = 0.0
[[lever]]
t = 0.5
trolley = 0.5
[[lever]]
t = 2.4
[[event]]
t = 1.0
inject = ["wind-sensor"]
wind = { mean = 12.0, dir = 1.5708, gust = 0.1 }
assists = ["sway"]
[[event]]
t = 1.5
estop_open = true
[[event]]
t = 2.0
estop_open = false
[[event]]
t = 2.2
inject = []
[[event]]
t = 2.8
reset = true
[[event]]
t = 3.6
heartbeat = false
[[event]]
t = 4.6
heartbeat = true
[[event]]
t = 5.2
key = false
[[event]]
t = 5.6
key = true
[[event]]
t = 6.0
wiring = { axis = "hoist", fault = "break" }
freeze = true
"#;

#[test]
fn a_scenarios_events_of_every_kind_are_replayed() {
    let dir = temp_dir("events");
    let f = dir.join("events.toml");
    std::fs::write(&f, EVENTS).unwrap();
    let sitl = serve(&["--http", "127.0.0.1:0", "--scenario", f.to_str().unwrap()]).unwrap();
    let a = sitl.addr.as_str();
    let (_, r) = http(a, "GET", "/api/run", "", None);
    assert!(r.contains("\"scenario\":\"events.toml\""), "named by its file, not its path: {r}");
    // The lever series drives: the trolley runs, a tool's lever is refused meanwhile.
    let s = wait_for(a, 3.0, "the series' trolley", |s| s["lever_trolley"].as_f64().unwrap() > 0.2);
    assert!(s["t"].as_f64().unwrap() < 1.5, "{s}");
    let (code, text) = http(a, "POST", "/api/command", "{\"levers\":{\"trolley\":0}}", None);
    assert!(code == 400 && text.contains("lever series"), "{code} {text}");
    // Instructor events go on the bus: read back, and the cab's assist echo.
    let s = wait_for(a, 2.0, "the scenario's injection", |s| {
        names(&s["instructor"], "inject") == ["wind-sensor"]
    });
    assert!((s["instructor"]["wind_mean"].as_f64().unwrap() - 12.0).abs() < 0.05, "{s}");
    wait_for(a, 1.0, "sway on", |s| names(s, "assists") == ["sway"]);
    // The cab's own: its e-stop loop, then its reset button.
    let s = wait_for(a, 2.0, "the scenario's e-stop", |s| s["mode_name"] == "EStop");
    assert_eq!(s["inputs"]["estop_open"], true, "{s}");
    wait_for(a, 2.0, "the injection cleared", |s| names(&s["instructor"], "inject").is_empty());
    let s = wait_for(a, 2.0, "Ready after the reset button", |s| s["mode_name"] == "Ready");
    assert!(s["t"].as_f64().unwrap() >= 2.8, "{s}");
    // The heartbeat stops and comes back; the key goes off and on; a wire breaks.
    wait_for(a, 2.0, "the host lost", |s| s["host_ok"] == false);
    wait_for(a, 2.0, "the host back", |s| s["host_ok"] == true);
    wait_for(a, 2.0, "the key off", |s| s["inputs"]["key"] == false);
    wait_for(a, 2.0, "the key on", |s| s["inputs"]["key"] == true);
    let s = wait_for(a, 2.0, "the hoist lever fault", |s| {
        names(s, "fault_names").contains(&"lever_hoist".into())
    });
    wait_for(a, 1.0, "frozen", |s| s["frozen"] == true);
    assert!(s["t"].as_f64().unwrap() >= 6.0, "{s}");
    // Everything in the debrief, in time order.
    let (_, report) = http(a, "GET", "/report", "", None);
    let at = |s: &str| report.find(s).unwrap_or_else(|| panic!("{s:?} not in the debrief:\n{report}"));
    let order = [
        "inject wind-sensor (scenario)",
        "e-stop loop opened",
        "e-stop loop closed",
        "injections cleared (scenario)",
        "reset button pressed",
        "host heartbeat stopped",
        "host heartbeat back",
        "key switch off",
        "key switch on",
        "hoist lever wiring broken",
    ];
    for w in order.windows(2) {
        assert!(at(w[0]) < at(w[1]), "{} before {}", w[0], w[1]);
    }
}
