//! One cab's full station at the centre, `/cab/<cab>/`: the station's own page, fed from
//! what the centre hears of that cab on Zenoh, its commands sent to that cab alone as
//! queries on `crane/<cab>/cmd` (the cab validates and seals them as its own station
//! does). The routes are the station's (`api/config`, `api/run`, `api/state`,
//! `api/scores`, `api/runs`, `api/command`, `ws`, `report`), behind the same guard, token,
//! size and rate limits. The levers are the cab's own here: the centre sends instructor
//! commands.

use super::cabs::Cab;
use super::hub::Centre;
use crate::station::guard::Conn;
use crate::station::listen::{Slot, BODY_TIMEOUT, MAX_BODY_BYTES};
use crate::station::rate::{Bucket, COMMANDS_PER_S, QUEUE_MAX};
use crate::station::ws::{MAX_MESSAGE_BYTES, SEND_TIMEOUT};
use crate::station::{fault_names, token};
use axum::body::Body;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Path, Query, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{Html, IntoResponse, Redirect, Response};
use axum::routing::{get, post};
use axum::{Extension, Router};
use serde_json::{json, Value};
use std::collections::HashMap;
use std::sync::Arc;
use tokio::sync::broadcast::error::RecvError;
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

/// The status of a refusal: the cab's own (400), or the way to it (502).
fn refusal(e: String) -> Response {
    let code =
        if e.contains("no answer within") { StatusCode::GATEWAY_TIMEOUT } else { StatusCode::BAD_REQUEST };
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

fn reply(id: Option<u64>, r: Result<Option<String>, String>) -> String {
    let mut m = match r {
        Ok(None) => json!({"type": "reply", "ok": true}),
        Ok(Some(result)) => json!({"type": "reply", "ok": true, "result": result}),
        Err(e) => json!({"type": "reply", "ok": false, "error": e}),
    };
    if let Some(id) = id {
        m["id"] = id.into();
    }
    m.to_string()
}

/// One page of one cab: states and events as the cab's station sends them; its commands
/// (rate-limited, at most [`QUEUE_MAX`] waiting) sent to the cab one after the other by a
/// task of the page's own, their replies in order.
async fn client(mut sock: WebSocket, c: Arc<Centre>, cab: Arc<Cab>, mut authed: bool, _slot: Slot) {
    let id = c.clients.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
    let (mut states, mut events) = cab.subscribe();
    let (to_cab, mut queue) = mpsc::channel::<(Option<u64>, Vec<u8>)>(QUEUE_MAX);
    let (done_tx, mut done) = mpsc::channel::<String>(QUEUE_MAX);
    {
        let (c, name) = (c.clone(), cab.name.clone());
        tokio::spawn(async move {
            while let Some((mid, body)) = queue.recv().await {
                let r = c.command(&name, &body).await;
                if done_tx.send(reply(mid, r)).await.is_err() {
                    break;
                }
            }
        });
    }
    let hello = json!({"type": "hello", "client": id, "token_needed": c.token.is_some(), "authed": authed});
    let mut out = vec![
        hello.to_string(),
        cab.run_json(),
        json!({"type": "driver", "holder": "free"}).to_string(),
        format!("{{\"type\":\"scores\",\"scores\":{}}}", cab.scores_json()),
    ];
    let mut bucket = Bucket::new(std::time::Instant::now());
    'page: loop {
        for m in out.drain(..) {
            match tokio::time::timeout(SEND_TIMEOUT, sock.send(Message::Text(m.into()))).await {
                Ok(Ok(())) => {}
                _ => break 'page,
            }
        }
        tokio::select! {
            r = states.changed() => {
                if r.is_err() {
                    break;
                }
                if let Some(s) = states.borrow_and_update().clone() {
                    out.push(s.to_string());
                }
            }
            r = events.recv() => match r {
                Ok(s) => out.push(s.to_string()),
                Err(RecvError::Lagged(_)) => {}
                Err(RecvError::Closed) => break,
            },
            Some(r) = done.recv() => out.push(r),
            m = sock.recv() => match m {
                Some(Ok(Message::Text(t))) => {
                    let mut v: Value = match serde_json::from_str(t.as_str()) {
                        Ok(v @ Value::Object(_)) => v,
                        _ => {
                            out.push(reply(None, Err("not a station command: expected a JSON object".into())));
                            continue;
                        }
                    };
                    let mid = v.as_object_mut().and_then(|o| o.remove("id")).and_then(|i| i.as_u64());
                    if let Some(tok) = v.get("auth").filter(|_| v.as_object().is_some_and(|o| o.len() == 1)) {
                        // An attempt costs a command token: guessing is as slow as commanding.
                        authed = bucket.take(std::time::Instant::now()).is_ok() && c.authorised(tok.as_str());
                        out.push(reply(mid, if authed { Ok(None) } else { Err("wrong token".into()) }));
                    } else if !authed {
                        out.push(reply(mid, Err("commands need the centre's token: send {\"auth\": TOKEN} first".into())));
                    } else if v.get("drive").is_some() {
                        out.push(reply(mid, Err("the levers are the cab's own here; the centre sends instructor commands".into())));
                    } else if bucket.take(std::time::Instant::now()).is_err() {
                        out.push(reply(mid, Err(format!("too many commands: at most {COMMANDS_PER_S} a second"))));
                    } else if to_cab.try_send((mid, v.to_string().into_bytes())).is_err() {
                        out.push(reply(mid, Err(format!("too many commands: {QUEUE_MAX} waiting for the cab"))));
                    }
                }
                Some(Ok(Message::Binary(_))) => out.push(reply(None, Err("text messages only".into()))),
                Some(Ok(Message::Close(_))) | None | Some(Err(_)) => break,
                Some(Ok(_)) => {}
            },
        }
    }
}
