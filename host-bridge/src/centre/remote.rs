//! One cab's full station at the centre, `/cab/<cab>/`: the station's own page, fed from
//! what the centre hears of that cab on Zenoh, its commands sent to that cab alone as
//! queries on `crane/<cab>/cmd` (the cab validates and seals them as its own station
//! does). The routes are the station's (`api/config`, `api/run`, `api/state`,
//! `api/scores`, `api/runs`, `api/command`, `ws`, `report`), behind the same guard, token,
//! size and rate limits. The levers are the cab's own here: the centre sends instructor
//! commands.

use super::cabs::Cab;
use super::hub::{Centre, RemoteError};
use crate::station::guard::Conn;
use crate::station::listen::{Slot, BODY_TIMEOUT, MAX_BODY_BYTES};
use crate::station::page::{received, reply, send_all, Fed, Feed, Heard, MAX_MESSAGE_BYTES, TEXT_ONLY};
use crate::station::rate::{Bucket, COMMANDS_PER_S, QUEUE_MAX};
use crate::station::{fault_names, token};
use axum::body::Body;
use axum::extract::ws::{WebSocket, WebSocketUpgrade};
use axum::extract::{Path, Query, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{Html, IntoResponse, Redirect, Response};
use axum::routing::{get, post};
use axum::{Extension, Router};
use serde_json::{json, Value};
use std::collections::HashMap;
use std::sync::Arc;
use tokio::sync::mpsc;

/// The routes of every cab's station, under `/cab/{cab}/`.
pub fn routes() -> Router<Arc<Centre>> {
    use crate::station::server::{PAGE, REPORT_STYLE, SCRIPT, STYLE};
    Router::new()
        .route(
            "/cab/{cab}",
            get(|Path(cab): Path<String>| async move { Redirect::permanent(&format!("/cab/{cab}/")) }),
        )
        .route("/cab/{cab}/", get(|| async { Html(PAGE) }))
        .route("/cab/{cab}/station.js", get(|| async { asset("text/javascript; charset=utf-8", SCRIPT) }))
        .route("/cab/{cab}/station.css", get(|| async { asset("text/css; charset=utf-8", STYLE) }))
        .route("/cab/{cab}/report.css", get(|| async { asset("text/css; charset=utf-8", REPORT_STYLE) }))
        .route("/cab/{cab}/api/config", get(config))
        .route("/cab/{cab}/api/run", get(run))
        .route("/cab/{cab}/api/state", get(state))
        .route("/cab/{cab}/api/scores", get(scores))
        .route("/cab/{cab}/api/runs", get(runs))
        .route("/cab/{cab}/api/command", post(command))
        .route("/cab/{cab}/ws", get(ws))
        .route("/cab/{cab}/report", get(report))
}

pub(super) fn asset(kind: &'static str, body: &'static str) -> Response {
    ([(header::CONTENT_TYPE, kind)], body).into_response()
}

pub(super) fn json_answer(body: impl Into<String>) -> Response {
    ([(header::CONTENT_TYPE, "application/json")], body.into()).into_response()
}

pub(super) fn text(code: StatusCode, msg: impl std::fmt::Display) -> Response {
    (code, format!("{msg}\n")).into_response()
}

/// The cab of the path, when heard; 404 otherwise.
fn heard(c: &Centre, cab: &str) -> Result<Arc<Cab>, Response> {
    c.cabs.get(cab).ok_or_else(|| text(StatusCode::NOT_FOUND, format!("no cab {cab:?} heard on Zenoh")))
}

async fn config(State(c): State<Arc<Centre>>, Path(cab): Path<String>) -> Response {
    let cab = match heard(&c, &cab) {
        Ok(x) => x,
        Err(r) => return r,
    };
    let v = json!({
        "cab": cab.name,
        "levers": false,
        "token_needed": c.token.is_some(),
        "runs": cab.runs_choosable(),
        "faults": fault_names(),
        "assists": crate::instructor::ASSIST_NAMES,
    });
    json_answer(v.to_string())
}

async fn run(State(c): State<Arc<Centre>>, Path(cab): Path<String>) -> Response {
    match heard(&c, &cab) {
        Ok(cab) => json_answer(cab.run_json()),
        Err(r) => r,
    }
}

async fn state(State(c): State<Arc<Centre>>, Path(cab): Path<String>) -> Response {
    match heard(&c, &cab).map(|cab| cab.state_json()) {
        Ok(Some(s)) => json_answer(s.to_string()),
        Ok(None) => text(StatusCode::SERVICE_UNAVAILABLE, "no state from the cab yet"),
        Err(r) => r,
    }
}

async fn scores(State(c): State<Arc<Centre>>, Path(cab): Path<String>) -> Response {
    match heard(&c, &cab) {
        Ok(cab) => json_answer(cab.scores_json()),
        Err(r) => r,
    }
}

async fn runs(State(c): State<Arc<Centre>>, Path(cab): Path<String>) -> Response {
    if let Err(r) = heard(&c, &cab) {
        return r;
    }
    // Listed afresh, as the cab's own station lists them.
    match c.info(&cab).await {
        Ok(v) => json_answer(v["runs"].to_string()),
        Err(e) => text(StatusCode::BAD_GATEWAY, e),
    }
}

async fn report(
    State(c): State<Arc<Centre>>,
    Path(cab): Path<String>,
    Query(q): Query<HashMap<String, String>>,
) -> Response {
    if let Err(r) = heard(&c, &cab) {
        return r;
    }
    let n = match q.get("run").map(|r| r.parse::<u32>()) {
        None => None,
        Some(Ok(n)) => Some(n),
        Some(Err(_)) => return text(StatusCode::BAD_REQUEST, "run: expected a run number"),
    };
    match c.report(&cab, n).await {
        Ok(h) => Html(h).into_response(),
        Err(e) => text(StatusCode::BAD_GATEWAY, e),
    }
}

const NEED_TOKEN: &str = "commands need the centre's token (Authorization: Bearer TOKEN)";

fn authorised(c: &Centre, headers: &HeaderMap) -> bool {
    let given = headers.get(header::AUTHORIZATION).and_then(|v| v.to_str().ok()).and_then(token::bearer);
    c.authorised(given)
}

/// The status of a refusal: no answer in time (504), else the cab's own or the centre's (400).
fn refusal(e: RemoteError) -> Response {
    let code = if matches!(e, RemoteError::NoAnswer { .. }) {
        StatusCode::GATEWAY_TIMEOUT
    } else {
        StatusCode::BAD_REQUEST
    };
    text(code, e)
}

async fn command(
    State(c): State<Arc<Centre>>,
    Path(cab): Path<String>,
    Extension(conn): Extension<Conn>,
    headers: HeaderMap,
    body: Body,
) -> Response {
    // The rate first: a wrong token costs a command, so guessing is as slow as commanding.
    if let Err(wait) = c.http_rate.take(conn.peer.ip(), std::time::Instant::now()) {
        let mut r = text(StatusCode::TOO_MANY_REQUESTS, "too many commands from this address; slow down");
        if let Ok(v) = wait.as_secs_f64().ceil().max(1.0).to_string().parse() {
            r.headers_mut().insert(header::RETRY_AFTER, v);
        }
        return r;
    }
    if !authorised(&c, &headers) {
        return text(StatusCode::UNAUTHORIZED, NEED_TOKEN);
    }
    if let Err(r) = heard(&c, &cab) {
        return r;
    }
    let body = match tokio::time::timeout(BODY_TIMEOUT, axum::body::to_bytes(body, MAX_BODY_BYTES)).await {
        Err(_) => return text(StatusCode::REQUEST_TIMEOUT, "the body did not arrive in time"),
        Ok(Err(_)) => {
            return text(
                StatusCode::PAYLOAD_TOO_LARGE,
                format!("a command is at most {MAX_BODY_BYTES} bytes"),
            )
        }
        Ok(Ok(b)) => b,
    };
    match c.command(&cab, &body).await {
        Ok(None) => json_answer("{\"ok\":true}"),
        Ok(Some(m)) => json_answer(json!({"ok": true, "result": m}).to_string()),
        Err(e) => refusal(e),
    }
}

async fn ws(
    State(c): State<Arc<Centre>>,
    Path(cab): Path<String>,
    Extension(slot): Extension<Slot>,
    headers: HeaderMap,
    up: WebSocketUpgrade,
) -> Response {
    let cab = match heard(&c, &cab) {
        Ok(x) => x,
        Err(r) => return r,
    };
    let authed = authorised(&c, &headers);
    up.max_message_size(MAX_MESSAGE_BYTES)
        .max_frame_size(MAX_MESSAGE_BYTES)
        .on_upgrade(move |sock| client(sock, c, cab, authed, slot))
}

/// A command for the cab: the page's id for it and the JSON.
type ToCab = (Option<u64>, Vec<u8>);

/// One page of one cab: its sign-in and its commands, rate-limited and queued for the task
/// that sends them to the cab.
struct Client {
    c: Arc<Centre>,
    authed: bool,
    bucket: Bucket,
    to_cab: mpsc::Sender<ToCab>,
}

impl Client {
    /// Takes one text message of the page; its immediate reply (a refusal, the sign-in's
    /// answer) goes to `out`, a command's comes from the cab later.
    fn take(&mut self, text: &str, out: &mut Vec<String>) {
        let mut v: Value = match serde_json::from_str(text) {
            Ok(v @ Value::Object(_)) => v,
            _ => return out.push(reply(None, Err("not a station command: expected a JSON object"))),
        };
        let mid = v.as_object_mut().and_then(|o| o.remove("id")).and_then(|i| i.as_u64());
        let r = if let Some(tok) = v.get("auth").filter(|_| v.as_object().is_some_and(|o| o.len() == 1)) {
            // An attempt costs a command token: guessing is as slow as commanding.
            self.authed =
                self.bucket.take(std::time::Instant::now()).is_ok() && self.c.authorised(tok.as_str());
            if self.authed {
                Ok(None)
            } else {
                Err("wrong token".into())
            }
        } else if !self.authed {
            Err("commands need the centre's token: send {\"auth\": TOKEN} first".into())
        } else if v.get("drive").is_some() {
            Err("the levers are the cab's own here; the centre sends instructor commands".into())
        } else if self.bucket.take(std::time::Instant::now()).is_err() {
            Err(format!("too many commands: at most {COMMANDS_PER_S} a second"))
        } else if self.to_cab.try_send((mid, v.to_string().into_bytes())).is_err() {
            Err(format!("too many commands: {QUEUE_MAX} waiting for the cab"))
        } else {
            return;
        };
        out.push(reply(mid, r));
    }
}

/// Sends a page's queued commands to the cab one after the other, their replies in order.
fn commander(c: Arc<Centre>, cab: String) -> (mpsc::Sender<ToCab>, mpsc::Receiver<String>) {
    let (to_cab, mut queue) = mpsc::channel::<ToCab>(QUEUE_MAX);
    let (done_tx, done) = mpsc::channel::<String>(QUEUE_MAX);
    tokio::spawn(async move {
        while let Some((mid, body)) = queue.recv().await {
            let r = c.command(&cab, &body).await;
            if done_tx.send(reply(mid, r)).await.is_err() {
                break;
            }
        }
    });
    (to_cab, done)
}

/// One page of one cab: states and events as the cab's station sends them; its commands
/// (rate-limited, at most [`QUEUE_MAX`] waiting) sent to the cab one after the other by a
/// task of the page's own, their replies in order.
async fn client(mut sock: WebSocket, c: Arc<Centre>, cab: Arc<Cab>, authed: bool, _slot: Slot) {
    let id = c.clients.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
    let mut feed = Feed::new(cab.subscribe());
    let (to_cab, mut done) = commander(c.clone(), cab.name.clone());
    let hello = json!({"type": "hello", "client": id, "token_needed": c.token.is_some(), "authed": authed});
    let mut out = vec![
        hello.to_string(),
        cab.run_json(),
        json!({"type": "driver", "holder": "free"}).to_string(),
        format!("{{\"type\":\"scores\",\"scores\":{}}}", cab.scores_json()),
    ];
    let mut page = Client { c, authed, bucket: Bucket::new(std::time::Instant::now()), to_cab };
    while send_all(&mut sock, &mut out).await {
        tokio::select! {
            f = feed.next() => match f {
                Fed::State(s) | Fed::Event(s) => out.push(s.to_string()),
                Fed::Nothing => {}
                Fed::Closed => break,
            },
            Some(r) = done.recv() => out.push(r),
            m = sock.recv() => match received(m) {
                Heard::Text(t) => page.take(&t, &mut out),
                Heard::Binary => out.push(reply(None, Err(TEXT_ONLY))),
                Heard::Gone => break,
                Heard::Nothing => {}
            },
        }
    }
}
