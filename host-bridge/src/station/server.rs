//! The station's HTTP and WebSocket routes (axum), and a server thread for the binaries'
//! synchronous bus loops. Every route is relative to where the router is mounted (the page
//! uses relative addresses), so a prefix such as `/cab/<cab>/` can be put in front.

use super::guard::{self, Conn};
use super::listen::{self, Slot, BODY_TIMEOUT, MAX_BODY_BYTES};
use super::page::MAX_MESSAGE_BYTES;
use super::ws;
use super::{token, Source, Station};
use axum::body::Body;
use axum::extract::ws::WebSocketUpgrade;
use axum::extract::{Query, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Extension, Router};
use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::Arc;

pub(crate) const PAGE: &str = include_str!("page.html");
pub(crate) const SCRIPT: &str = include_str!("page.js");
pub(crate) const STYLE: &str = include_str!("page.css");
pub(crate) const REPORT_STYLE: &str = include_str!("report.css");

/// Why a station's or the centre's HTTP server does not start.
#[derive(Debug)]
pub enum HttpError {
    /// An address other than loopback without a token.
    NoToken(SocketAddr),
    /// The address cannot be bound.
    Bind {
        /// The address.
        addr: SocketAddr,
        /// Why.
        source: std::io::Error,
    },
    /// The bound listener cannot be set up.
    Listener(std::io::Error),
    /// The server's runtime cannot be built.
    Runtime(std::io::Error),
    /// The server's thread cannot be started.
    Thread(std::io::Error),
}

impl HttpError {
    /// The `--http` address given is at fault (not the system).
    pub fn is_input(&self) -> bool {
        matches!(self, Self::NoToken(_) | Self::Bind { .. })
    }
}

impl std::fmt::Display for HttpError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NoToken(addr) => write!(
                f,
                "--http {addr} is not a loopback address: commands need a token, give --token-file FILE"
            ),
            Self::Bind { addr, source } => write!(f, "--http {addr}: {source}"),
            Self::Listener(e) | Self::Thread(e) => e.fmt(f),
            Self::Runtime(e) => write!(f, "runtime: {e}"),
        }
    }
}

impl std::error::Error for HttpError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::NoToken(_) => None,
            Self::Bind { source: e, .. } | Self::Listener(e) | Self::Runtime(e) | Self::Thread(e) => Some(e),
        }
    }
}

/// Refuses an address other than loopback without a token (a command can put a fault into
/// a cab with a person in the seat).
pub fn check_bind(addr: SocketAddr, token: Option<&str>) -> Result<(), HttpError> {
    if !addr.ip().is_loopback() && token.is_none_or(str::is_empty) {
        return Err(HttpError::NoToken(addr));
    }
    Ok(())
}

/// The station's routes, behind [`guard::guard`].
pub fn router(st: Arc<Station>) -> Router {
    Router::new()
        .route("/", get(page))
        .route("/station.js", get(|| async { asset("text/javascript; charset=utf-8", SCRIPT) }))
        .route("/station.css", get(|| async { asset("text/css; charset=utf-8", STYLE) }))
        .route("/report.css", get(|| async { asset("text/css; charset=utf-8", REPORT_STYLE) }))
        .route("/api/config", get(config))
        .route("/api/run", get(run))
        .route("/api/state", get(state))
        .route("/api/scores", get(scores))
        .route("/api/runs", get(runs))
        .route("/api/command", post(command))
        .route("/ws", get(ws))
        .route("/report", get(report))
        .merge(super::records::routes())
        .with_state(st)
        .layer(axum::middleware::from_fn(guard::guard))
}

async fn page() -> Html<&'static str> {
    Html(PAGE)
}

fn asset(kind: &'static str, body: &'static str) -> Response {
    ([(header::CONTENT_TYPE, kind)], body).into_response()
}

pub(super) fn json(body: impl Into<String>) -> Response {
    ([(header::CONTENT_TYPE, "application/json")], body.into()).into_response()
}

pub(super) fn text(code: StatusCode, msg: impl std::fmt::Display) -> Response {
    (code, format!("{msg}\n")).into_response()
}

/// What the page needs to know about the station, served as data (never put into the page).
async fn config(State(st): State<Arc<Station>>) -> Response {
    let c = st.config();
    let v = serde_json::json!({
        "cab": c.cab,
        "levers": c.levers,
        "token_needed": c.token.is_some(),
        "runs": st.runs().choosable,
        "faults": super::fault_names(),
        "assists": crate::instructor::ASSIST_NAMES,
    });
    json(v.to_string())
}

async fn run(State(st): State<Arc<Station>>) -> Response {
    json(st.run_msg().to_string())
}

async fn state(State(st): State<Arc<Station>>) -> Response {
    match st.state_json() {
        Some(s) => json(s.to_string()),
        None => text(StatusCode::SERVICE_UNAVAILABLE, "no state from the cab yet"),
    }
}

async fn scores(State(st): State<Arc<Station>>) -> Response {
    json(st.scores_json())
}

async fn runs(State(st): State<Arc<Station>>) -> Response {
    json(serde_json::to_string(&st.runs()).unwrap_or_default())
}

async fn report(State(st): State<Arc<Station>>, Query(q): Query<HashMap<String, String>>) -> Response {
    let n = match q.get("run").map(|r| r.parse::<u32>()) {
        None => None,
        Some(Ok(n)) => Some(n),
        Some(Err(_)) => return text(StatusCode::BAD_REQUEST, "run: expected a run number"),
    };
    match st.report_html(n) {
        Some(h) => Html(h).into_response(),
        None => text(StatusCode::NOT_FOUND, "no such run kept (the debrief keeps the last few)"),
    }
}

pub(super) fn authorised(st: &Station, headers: &HeaderMap) -> bool {
    let given = headers.get(header::AUTHORIZATION).and_then(|v| v.to_str().ok()).and_then(token::bearer);
    st.authorised(given)
}

pub(super) const NEED_TOKEN: &str = "commands need the station's token (Authorization: Bearer TOKEN)";

async fn command(
    State(st): State<Arc<Station>>,
    Extension(conn): Extension<Conn>,
    headers: HeaderMap,
    body: Body,
) -> Response {
    let body = match admit(&st, &conn, &headers, body).await {
        Ok(b) => b,
        Err(r) => return r,
    };
    let cmd: super::CommandMsg = match serde_json::from_slice(&body) {
        Ok(c) => c,
        Err(e) => return text(StatusCode::BAD_REQUEST, format!("not a station command: {e}")),
    };
    if cmd.clear == Some(true) {
        if cmd != (super::CommandMsg { cab: cmd.cab.clone(), clear: cmd.clear, ..Default::default() }) {
            return text(StatusCode::BAD_REQUEST, "clear is a sequence: give it alone");
        }
        return match st.clear_and_reset(Source::Http).await {
            Ok(m) => json(serde_json::json!({"ok": true, "result": m}).to_string()),
            Err(e) => text(StatusCode::CONFLICT, e.to_string()),
        };
    }
    match st.command(&cmd, Source::Http) {
        Ok(()) => json("{\"ok\":true}"),
        Err(e) => text(StatusCode::BAD_REQUEST, e.to_string()),
    }
}

/// What every command's request passes: its address's rate (a wrong token costs a command,
/// so guessing is as slow as commanding), the token, a bounded body arriving in time.
pub(super) async fn admit(
    st: &Station,
    conn: &Conn,
    headers: &HeaderMap,
    body: Body,
) -> Result<axum::body::Bytes, Response> {
    if let Err(wait) = st.http_rate(conn.peer.ip()) {
        let secs = wait.as_secs_f64().ceil().max(1.0).to_string();
        let mut r = text(StatusCode::TOO_MANY_REQUESTS, "too many commands from this address; slow down");
        if let Ok(v) = secs.parse() {
            r.headers_mut().insert(header::RETRY_AFTER, v);
        }
        return Err(r);
    }
    if !authorised(st, headers) {
        return Err(text(StatusCode::UNAUTHORIZED, NEED_TOKEN));
    }
    match tokio::time::timeout(BODY_TIMEOUT, axum::body::to_bytes(body, MAX_BODY_BYTES)).await {
        Err(_) => Err(text(StatusCode::REQUEST_TIMEOUT, "the body did not arrive in time")),
        Ok(Err(_)) => {
            Err(text(StatusCode::PAYLOAD_TOO_LARGE, format!("a command is at most {MAX_BODY_BYTES} bytes")))
        }
        Ok(Ok(b)) => Ok(b),
    }
}

async fn ws(
    State(st): State<Arc<Station>>,
    Extension(slot): Extension<Slot>,
    headers: HeaderMap,
    up: WebSocketUpgrade,
) -> Response {
    // Without the header a page authenticates with its first message (browsers cannot set it).
    let authed = authorised(&st, &headers);
    up.max_message_size(MAX_MESSAGE_BYTES)
        .max_frame_size(MAX_MESSAGE_BYTES)
        .on_upgrade(move |sock| ws::client(sock, st, authed, slot))
}

/// A station served on its own thread.
pub struct Served {
    /// The bound address.
    pub addr: SocketAddr,
    /// The server thread (runs until the process ends).
    pub thread: std::thread::JoinHandle<()>,
}

/// Binds `addr` (refusing a non-loopback address without a token) and serves `st` on a
/// thread of its own with a small runtime; the bus loop stays synchronous.
pub fn spawn(st: Arc<Station>, addr: SocketAddr) -> Result<Served, HttpError> {
    let token = st.config().token.clone();
    let (addr, thread) =
        spawn_http(
            "station",
            addr,
            token.as_deref(),
            move |l| async move { listen::serve(l, router(st)).await },
        )?;
    Ok(Served { addr, thread })
}

/// Binds `addr` (refusing a non-loopback address without `token`), then runs `serve` on
/// the listener in a runtime of two workers on a thread of its own, `NAME-http`; the bound
/// address (a port 0 replaced) and the thread.
pub fn spawn_http<F>(
    name: &str,
    addr: SocketAddr,
    token: Option<&str>,
    serve: impl FnOnce(tokio::net::TcpListener) -> F + Send + 'static,
) -> Result<(SocketAddr, std::thread::JoinHandle<()>), HttpError>
where
    F: std::future::Future<Output = ()>,
{
    check_bind(addr, token)?;
    let l = std::net::TcpListener::bind(addr).map_err(|source| HttpError::Bind { addr, source })?;
    l.set_nonblocking(true).map_err(HttpError::Listener)?;
    let addr = l.local_addr().map_err(HttpError::Listener)?;
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(HttpError::Runtime)?;
    let label = name.to_string();
    let thread = std::thread::Builder::new()
        .name(format!("{name}-http"))
        .spawn(move || {
            rt.block_on(async move {
                match tokio::net::TcpListener::from_std(l) {
                    Ok(l) => serve(l).await,
                    Err(e) => eprintln!("{label}: {e}"),
                }
            })
        })
        .map_err(HttpError::Thread)?;
    Ok((addr, thread))
}
