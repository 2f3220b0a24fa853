//! The records in `sitl serve --db` over a real socket: the trainees and their sessions with
//! every move as the cab sent it (graded where the drill has criteria), the CSV and the
//! progress page, a trainee signed in and out at the cab becoming a session, a stored
//! session replayed on its own WebSocket to the same scores (and refusing every command),
//! and a database that cannot be used leaving the station running without records.

mod station_client;

use futures_util::{SinkExt, StreamExt};
use host_bridge::playback;
use host_bridge::records::{query, schema};
use serde_json::{json, Value};
use station_client::*;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};
use tokio_tungstenite::tungstenite::Message;

/// `sitl drill stack-top.toml --db DB --trainee NAME`, as the command line stores it.
fn drill_into(db: &Path, trainee: &str) {
    let f = Path::new(env!("CARGO_MANIFEST_DIR")).join("drills/stack-top.toml");
    let out = Command::new(env!("CARGO_BIN_EXE_sitl"))
        .args(["drill", f.to_str().unwrap(), "--db", db.to_str().unwrap(), "--trainee", trainee])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

fn get(a: &str, path: &str) -> (u16, String) {
    http(a, "GET", path, "", None)
}

fn get_json(a: &str, path: &str) -> Value {
    let (code, body) = get(a, path);
    assert_eq!(code, 200, "{path}: {body}");
    serde_json::from_str(&body).unwrap_or_else(|e| panic!("{path}: {e}: {body}"))
}

type Ws = tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

async fn until(ws: &mut Ws, what: &str, f: impl Fn(&Value) -> bool) -> Value {
    let t0 = Instant::now();
    loop {
        assert!(t0.elapsed() < Duration::from_secs(20), "no {what} in 20 s");
        let Some(Ok(Message::Text(m))) = ws.next().await else { panic!("stream ended before {what}") };
        let v: Value = serde_json::from_str(&m).unwrap();
        if f(&v) {
            return v;
        }
    }
}

#[test]
fn stored_sessions_are_served_with_their_moves_and_replay_to_the_same_scores() {
    let d = temp_dir("records-api");
    let db = d.join("t.sqlite");
    drill_into(&db, "Ana");
    let sitl = serve(&["--http", "127.0.0.1:0", "--db", db.to_str().unwrap()]).unwrap();
    let a = sitl.addr.clone();

    let t = get_json(&a, "/api/trainees");
    assert_eq!(t.as_array().unwrap().len(), 1);
    assert_eq!((&t[0]["name"], &t[0]["sessions"]), (&json!("Ana"), &json!(1)), "{t}");
    let s = get_json(&a, "/api/trainees/Ana/sessions");
    let s = &s[0];
    assert_eq!(
        (&s["kind"], &s["name"], &s["pass"]),
        (&json!("drill"), &json!("stack top"), &json!(true)),
        "{s}"
    );
    // Every move as the cab sent it: the MoveScore frames of the session's bus log.
    let log = query::bus_log_path(&db, s["bus_log"].as_str().unwrap()).unwrap();
    let sent = playback::scores_of(&log).unwrap();
    let moves = s["moves"].as_array().unwrap();
    assert_eq!(moves.len(), sent.len());
    for (m, (_, x, _)) in moves.iter().zip(&sent) {
        for (k, v) in [
            ("landing_speed", x.landing_speed),
            ("max_swing", x.max_swing),
            ("residual_swing", x.residual_swing),
            ("align_error", x.align_error),
            ("cycle_time", x.cycle_time),
        ] {
            assert_eq!(m[k].as_f64().unwrap() as f32, v, "{k}: {m}");
        }
        assert_eq!(
            (m["attempts"].as_u64(), m["collisions"].as_u64()),
            (Some(x.attempts.into()), Some(x.collisions.into()))
        );
        assert_eq!(m["pass"], true, "the library's stack-top criteria: {m}");
    }
    let (code, csv) = get(&a, "/api/trainees/Ana/moves.csv");
    assert_eq!(code, 200);
    assert_eq!(csv.lines().count(), 1 + moves.len(), "{csv}");
    let (code, page) = get(&a, "/trainees/Ana");
    assert!(code == 200 && page.contains("Progress: Ana") && page.contains("replay?session=1"), "{page}");
    assert_eq!(get(&a, "/api/trainees/nobody/sessions").0, 404);
    assert_eq!(get(&a, "/api/trainees/a%2Fb/sessions").0, 400, "a name with / is no trainee's");

    // The replay: the same scores, states marked, no command taken.
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let stored: Vec<Value> = moves.to_vec();
    rt.block_on(async move {
        let (mut ws, _) =
            tokio_tungstenite::connect_async(format!("ws://{a}/ws/replay?session=1")).await.unwrap();
        let run = until(&mut ws, "run", |v| v["type"] == "run").await;
        assert!(run["title"].as_str().unwrap().contains("replay of session 1"), "{run}");
        assert!(run["bay"]["supports"].as_array().is_some_and(|s| s.len() == 4), "the drill's bay: {run}");
        let s = until(&mut ws, "state", |v| v["type"] == "state").await;
        assert_eq!(s["replay"], 1, "{s}");
        ws.send(Message::Text(json!({"freeze": true}).to_string().into())).await.unwrap();
        let r = until(&mut ws, "refusal", |v| v["type"] == "reply").await;
        assert!(r["error"].as_str().unwrap().contains("no command reaches a cab"), "{r}");
        ws.send(Message::Text(json!({"speed": 8}).to_string().into())).await.unwrap();
        ws.send(Message::Text(json!({"seek": 1e9}).to_string().into())).await.unwrap();
        let list = until(&mut ws, "scores after the seek", |v| {
            v["type"] == "scores" && !v["scores"].as_array().unwrap().is_empty()
        })
        .await;
        let replayed = list["scores"].as_array().unwrap();
        assert_eq!(replayed.len(), stored.len());
        for (r, m) in replayed.iter().zip(&stored) {
            for k in [
                "landing_speed",
                "max_swing",
                "residual_swing",
                "align_error",
                "cycle_time",
                "attempts",
                "collisions",
                "pass",
            ] {
                assert_eq!(r[k], m[k], "{k}: replayed {r} stored {m}");
            }
        }
        let tl = until(&mut ws, "timeline", |v| v["type"] == "timeline").await;
        assert_eq!((tl["position"].as_f64(), tl["speed"].as_f64()), (tl["end"].as_f64(), Some(8.0)), "{tl}");
    });
}

#[test]
fn a_trainee_signed_in_at_the_cab_becomes_a_session_and_bad_names_are_refused() {
    let d = temp_dir("records-signin");
    let db = d.join("t.sqlite");
    let sitl = serve(&["--http", "127.0.0.1:0", "--db", db.to_str().unwrap()]).unwrap();
    let a = sitl.addr.clone();
    ready(&a);
    for (body, why) in [
        (json!({"trainee": "a/b"}), "not allowed"),
        (json!({"trainee": "x".repeat(65)}), "at most 64"),
        (json!({"trainee": "Ana", "end": true}), "expected"),
        (json!({"name": "Ana"}), "unknown field"),
    ] {
        let (code, text) = http(&a, "POST", "/api/session", &body.to_string(), None);
        assert!(code == 400 && text.contains(why), "{body}: {code} {text}");
    }
    let (code, text) = http(&a, "POST", "/api/session", &json!({"trainee": "  Ben <b> "}).to_string(), None);
    assert_eq!(code, 200, "{text}");
    let m: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(m["trainee"], "Ben <b>", "trimmed");
    command(&a, json!({"wind": {"mean": 6.0}}));
    // The session records while the cab runs; the page hears who is recorded.
    let t0 = Instant::now();
    while get_json(&a, "/api/session")["recording"]["trainee"] != "Ben <b>" {
        assert!(t0.elapsed() < Duration::from_secs(10), "the session did not start");
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_millis(700));
    let (code, text) = http(&a, "POST", "/api/session", &json!({"end": true}).to_string(), None);
    assert_eq!(code, 200, "{text}");
    let t0 = Instant::now();
    let s = loop {
        let c = schema::open_reader(&db).unwrap();
        if let Some(s) = query::sessions_of(&c, "Ben <b>").unwrap().and_then(|v| v.into_iter().next()) {
            if s.ended.is_some() {
                break s;
            }
        }
        assert!(t0.elapsed() < Duration::from_secs(10), "the session did not end");
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!((s.cab.as_str(), s.kind.as_str()), ("sitl", "run"));
    assert!(
        s.events.iter().any(|e| e.kind == "instructor" && e.detail.contains("wind 6.0")),
        "{:?}",
        s.events
    );
    let log = query::bus_log_path(&db, s.bus_log.as_deref().unwrap()).unwrap();
    let mut p = playback::Playback::open(&log).unwrap();
    p.advance(f64::INFINITY, |_| {});
    let (t0, t1) = p.span();
    assert!(t1 - t0 > 0.5 && p.latest().is_some(), "the bus log of the session: {t0}..{t1}");
    let page = get(&a, "/trainees/Ben%20%3Cb%3E").1;
    assert!(page.contains("Progress: Ben &lt;b&gt;") && !page.contains("<b>"), "escaped where shown");
    let (code, text) = http(&a, "POST", "/api/session", &json!({"end": true}).to_string(), None);
    assert!(code == 400 && text.contains("no trainee"), "{text}");
}

#[test]
fn a_database_that_cannot_be_used_leaves_the_station_without_records_saying_so() {
    let d = temp_dir("records-off");
    let junk = d.join("junk.sqlite");
    std::fs::write(&junk, "not a database ".repeat(400)).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_sitl"))
        .args([
            "serve",
            "--http",
            "127.0.0.1:0",
            "--zenoh-listen",
            "tcp/127.0.0.1:0",
            "--db",
            junk.to_str().unwrap(),
        ])
        .stderr(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut err = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    let mut lines = Vec::new();
    // `serving http://…`, `zenoh: …`, then what the records are.
    for _ in 0..3 {
        line.clear();
        std::io::BufRead::read_line(&mut err, &mut line).unwrap();
        lines.push(line.trim().to_string());
    }
    let _kill = Kill(child);
    let a = lines[0].strip_prefix("serving http://").unwrap().to_string();
    assert!(
        lines[2].contains("records off") && lines[2].contains("not a records database or damaged"),
        "{lines:?}"
    );
    ready(&a);
    let s = get_json(&a, "/api/session");
    assert_eq!(s["records"]["on"], false);
    assert!(s["records"]["off"].as_str().unwrap().contains("junk.sqlite"), "{s}");
    let (code, text) = http(&a, "POST", "/api/session", &json!({"trainee": "Ana"}).to_string(), None);
    assert!(code == 503 && text.contains("records are off"), "{code} {text}");
    assert_eq!(get(&a, "/api/trainees").0, 503);
    assert_eq!(std::fs::read(&junk).unwrap(), "not a database ".repeat(400).into_bytes(), "left as it was");
}

#[test]
fn without_db_the_station_keeps_training_sqlite_in_the_working_directory_and_says_so() {
    let d = temp_dir("records-default");
    let mut child = Command::new(env!("CARGO_BIN_EXE_sitl"))
        .args(["serve", "--http", "127.0.0.1:0", "--zenoh-listen", "tcp/127.0.0.1:0"])
        .current_dir(&d)
        .stderr(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut err = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut lines = Vec::new();
    for _ in 0..3 {
        let mut line = String::new();
        std::io::BufRead::read_line(&mut err, &mut line).unwrap();
        lines.push(line);
    }
    let _kill = Kill(child);
    assert!(lines[2].contains("no --db given: training.sqlite in the working directory"), "{lines:?}");
    assert!(d.join("training.sqlite").is_file());
}

struct Kill(std::process::Child);
impl Drop for Kill {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}
