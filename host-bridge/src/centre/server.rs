//! The centre's pages: the overview (`/`, one tile per cab, pushed over `/ws` every
//! [`TILE_PERIOD`]), `GET /api/cabs` (the tiles as JSON) and every cab's full station under
//! `/cab/<cab>/` ([`super::remote`]), all behind the station's guard (`Host`, `Origin`,
//! content type, security headers) and served by its listener (connection cap, timeouts).

use super::hub::Centre;
use super::remote::{self, asset, json_answer};
use crate::station::guard;
use crate::station::listen::{self, Slot};
use crate::station::page::{received, send_all, Heard, MAX_MESSAGE_BYTES};
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::State;
use axum::http::HeaderMap;
use axum::response::{Html, Response};
use axum::routing::get;
use axum::{Extension, Router};
use serde_json::json;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::{Duration, Instant};

const PAGE: &str = include_str!("centre.html");
const SCRIPT: &str = include_str!("centre.js");
const STYLE: &str = include_str!("centre.css");

/// The overview's tiles are sent this often (20 Hz).
pub const TILE_PERIOD: Duration = Duration::from_millis(50);

/// The centre's routes, behind [`guard::guard`].
pub fn router(c: Arc<Centre>) -> Router {
    Router::new()
        .route("/", get(|| async { Html(PAGE) }))
        .route("/centre.js", get(|| async { asset("text/javascript; charset=utf-8", SCRIPT) }))
        .route("/centre.css", get(|| async { asset("text/css; charset=utf-8", STYLE) }))
        .route("/api/cabs", get(cabs))
        .route("/ws", get(ws))
        .merge(remote::routes())
        .with_state(c)
        .layer(axum::middleware::from_fn(guard::guard))
}

fn tiles_json(c: &Centre) -> String {
    serde_json::to_string(&c.cabs.tiles(Instant::now())).unwrap_or_else(|_| "[]".into())
}

async fn cabs(State(c): State<Arc<Centre>>) -> Response {
    json_answer(tiles_json(&c))
}

async fn ws(
    State(c): State<Arc<Centre>>,
    Extension(slot): Extension<Slot>,
    _h: HeaderMap,
    up: WebSocketUpgrade,
) -> Response {
    up.max_message_size(MAX_MESSAGE_BYTES)
        .max_frame_size(MAX_MESSAGE_BYTES)
        .on_upgrade(move |s| overview(s, c, slot))
}

/// The overview page: its tiles every [`TILE_PERIOD`]; it sends nothing but its close.
async fn overview(mut sock: WebSocket, c: Arc<Centre>, _slot: Slot) {
    let hello =
        json!({"type": "hello", "token_needed": c.token.is_some(), "period_s": TILE_PERIOD.as_secs_f64()});
    if sock.send(Message::Text(hello.to_string().into())).await.is_err() {
        return;
    }
    let mut tick = tokio::time::interval(TILE_PERIOD);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    loop {
        tokio::select! {
            _ = tick.tick() => {
                let mut out = vec![format!("{{\"type\":\"cabs\",\"cabs\":{}}}", tiles_json(&c))];
                if !send_all(&mut sock, &mut out).await {
                    return;
                }
            }
            m = sock.recv() => if let Heard::Gone = received(m) {
                return;
            },
        }
    }
}

/// A centre served on its own thread.
pub struct Served {
    /// The bound address.
    pub addr: SocketAddr,
    /// The thread (runs until the process ends, or the session closes).
    pub thread: std::thread::JoinHandle<()>,
}

/// Binds `addr` (refusing a non-loopback address without a token), then hears the cabs on
/// the centre's session and serves its pages on a thread of its own.
pub fn spawn(c: Arc<Centre>, addr: SocketAddr) -> Result<Served, crate::station::HttpError> {
    let token = c.token.clone();
    let (addr, thread) =
        crate::station::server::spawn_http("centre", addr, token.as_deref(), move |l| async move {
            let hear = tokio::spawn(c.clone().hear());
            listen::serve(l, router(c)).await;
            hear.abort();
        })?;
    Ok(Served { addr, thread })
}
