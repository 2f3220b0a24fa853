//! What every WebSocket page loop shares (the station's, a cab's page at the centre, the
//! replay and the centre's overview): the messages waiting for the page, sent in order
//! within [`SEND_TIMEOUT`] or the page is dropped; what the page sends, sorted; the replies;
//! and the feed of a cab's states and events.

use axum::extract::ws::{Message, WebSocket};
use serde_json::json;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::broadcast::error::RecvError;
use tokio::sync::{broadcast, watch};

/// A message to the page must be taken within this.
pub const SEND_TIMEOUT: Duration = Duration::from_secs(5);
/// Largest message a page may send [bytes] (a command is a few hundred); a longer one
/// closes the connection before it is read in full.
pub const MAX_MESSAGE_BYTES: usize = 4096;

/// Sends `out` in order, emptying it; false when the page did not take one in time (or is
/// gone): the loop then drops the page.
pub async fn send_all(sock: &mut WebSocket, out: &mut Vec<String>) -> bool {
    for m in out.drain(..) {
        match tokio::time::timeout(SEND_TIMEOUT, sock.send(Message::Text(m.into()))).await {
            Ok(Ok(())) => {}
            _ => return false,
        }
    }
    true
}

/// What a page sent.
pub enum Heard {
    /// A text message.
    Text(String),
    /// A binary message (no page loop takes those).
    Binary,
    /// Closed, failed or gone.
    Gone,
    /// A ping or pong (answered by axum).
    Nothing,
}

/// What `sock.recv()` gave, sorted.
pub fn received(m: Option<Result<Message, axum::Error>>) -> Heard {
    match m {
        Some(Ok(Message::Text(t))) => Heard::Text(t.as_str().to_owned()),
        Some(Ok(Message::Binary(_))) => Heard::Binary,
        Some(Ok(Message::Close(_))) | None | Some(Err(_)) => Heard::Gone,
        Some(Ok(_)) => Heard::Nothing,
    }
}

/// The refusal of a binary message.
pub const TEXT_ONLY: &str = "text messages only";

/// The reply to one message of a page (`id`, when the page gave one, is echoed).
pub fn reply<E: std::fmt::Display>(id: Option<u64>, r: Result<Option<String>, E>) -> String {
    let mut m = match r {
        Ok(None) => json!({"type": "reply", "ok": true}),
        Ok(Some(result)) => json!({"type": "reply", "ok": true, "result": result}),
        Err(e) => json!({"type": "reply", "ok": false, "error": e.to_string()}),
    };
    if let Some(id) = id {
        m["id"] = id.into();
    }
    m.to_string()
}

/// One item of a cab's feed.
pub enum Fed {
    /// A new state.
    State(Arc<str>),
    /// An event (score, run, bay, alarm…).
    Event(Arc<str>),
    /// Nothing to pass on (no state yet, or events missed by a slow reader).
    Nothing,
    /// The source has gone.
    Closed,
}

/// A cab's states (the newest only) and events, as a station or the centre's copy of a cab
/// publishes them.
pub struct Feed {
    states: watch::Receiver<Option<Arc<str>>>,
    events: broadcast::Receiver<Arc<str>>,
}

impl Feed {
    /// The feed of a `subscribe()`.
    pub fn new((states, events): (watch::Receiver<Option<Arc<str>>>, broadcast::Receiver<Arc<str>>)) -> Feed {
        Feed { states, events }
    }

    /// The next item (cancel-safe: a branch of `select!`).
    pub async fn next(&mut self) -> Fed {
        tokio::select! {
            r = self.states.changed() => match r {
                Err(_) => Fed::Closed,
                Ok(()) => self.states.borrow_and_update().clone().map_or(Fed::Nothing, Fed::State),
            },
            r = self.events.recv() => match r {
                Ok(e) => Fed::Event(e),
                Err(RecvError::Lagged(_)) => Fed::Nothing,
                Err(RecvError::Closed) => Fed::Closed,
            },
        }
    }
}
