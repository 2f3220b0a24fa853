//! The listener: at most [`MAX_CONNECTIONS`] connections at a time (one more gets a 503 and
//! is closed), a request's head within [`HEADER_TIMEOUT`] of the connection's start or its
//! previous answer (silent, half-sent and idle connections are closed), small heads, no
//! Nagle delay, and the connection's addresses handed to each request ([`Conn`]).

use super::guard::Conn;
use axum::Router;
use hyper_util::rt::{TokioIo, TokioTimer};
use std::sync::Arc;
use std::time::Duration;
use tokio::io::AsyncWriteExt;
use tokio::net::TcpListener;
use tokio::sync::{OwnedSemaphorePermit, Semaphore};
use tower::ServiceExt;

/// Connections served at once (pages, their fetches, tools).
pub const MAX_CONNECTIONS: usize = 128;
/// A request's head must arrive within this, from the connection's start or the previous
/// answer (hyper's header read timeout, which runs while the connection waits for a head).
pub const HEADER_TIMEOUT: Duration = Duration::from_secs(5);
/// A request's body must arrive within this.
pub const BODY_TIMEOUT: Duration = Duration::from_secs(5);
/// Largest request head \[bytes\] (hyper's read buffer): room for the cookies other servers
/// on localhost set, which a browser sends to every port.
pub const MAX_HEAD_BYTES: usize = 64 * 1024;
/// Largest request body (a command is a few hundred bytes).
pub const MAX_BODY_BYTES: usize = 4096;

/// Holds one of the [`MAX_CONNECTIONS`]; an upgraded connection (a WebSocket) keeps it.
#[derive(Debug, Clone)]
pub struct Slot(#[allow(dead_code)] Arc<OwnedSemaphorePermit>);

/// Serves `app` on `listener` until the runtime stops.
pub async fn serve(listener: TcpListener, app: Router) {
    let slots = Arc::new(Semaphore::new(MAX_CONNECTIONS));
    loop {
        let (mut tcp, peer) = match listener.accept().await {
            Ok(c) => c,
            Err(e) => {
                // Out of descriptors, say: the others go on; try again shortly.
                eprintln!("station: accept: {e}");
                tokio::time::sleep(Duration::from_millis(50)).await;
                continue;
            }
        };
        let Ok(permit) = slots.clone().try_acquire_owned() else {
            tokio::spawn(async move {
                let busy =
                    "HTTP/1.1 503 Service Unavailable\r\nConnection: close\r\nContent-Type: text/plain\r\n\
                            Content-Length: 38\r\n\r\nstation busy: too many connections now\n";
                let _ = tokio::time::timeout(Duration::from_secs(1), tcp.write_all(busy.as_bytes())).await;
            });
            continue;
        };
        // Without it a state pushed while the page's ACK of the last one is delayed waits
        // for it (Nagle): 40 ms on Linux.
        let _ = tcp.set_nodelay(true);
        let Ok(local) = tcp.local_addr() else { continue };
        let conn = Conn { local, peer };
        let slot = Slot(Arc::new(permit));
        let app = app.clone();
        tokio::spawn(async move {
            let keep = slot.clone();
            let svc = hyper::service::service_fn(move |mut req: hyper::Request<hyper::body::Incoming>| {
                req.extensions_mut().insert(conn);
                req.extensions_mut().insert(slot.clone());
                app.clone().oneshot(req)
            });
            let mut http = hyper::server::conn::http1::Builder::new();
            http.timer(TokioTimer::new()).header_read_timeout(HEADER_TIMEOUT).max_buf_size(MAX_HEAD_BYTES);
            // An error here is the client's (a timeout, a bad head, a reset): hyper has
            // answered or closed; nothing to tell.
            let _ = http.serve_connection(TokioIo::new(tcp), svc).with_upgrades().await;
            drop(keep);
        });
    }
}
