//! One page on the WebSocket: it is sent `hello` (its client number), the run, the driver
//! and the scores, then every state and event; what it sends is answered in order. Its
//! commands pass its own rate limit ([`super::rate`]) and wait in a short queue of its own
//! (a full queue refuses at once); its lever samples replace each other. Nothing it does
//! delays another page. A page that does not take what is sent within [`SEND_TIMEOUT`] is
//! dropped.

use super::listen::Slot;
use super::rate::{Bucket, LEVER_MIN_INTERVAL, QUEUE_MAX};
use super::{CommandMsg, Source, Station};
use axum::extract::ws::{Message, WebSocket};
use serde_json::{json, Value};
use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::broadcast::error::RecvError;
use tokio::sync::mpsc;
use tokio::time::Instant;

/// A message to the page must be taken within this.
pub const SEND_TIMEOUT: Duration = Duration::from_secs(5);
/// Largest message a page may send [bytes] (a command is a few hundred); a longer one
/// closes the connection before it is read in full.
pub const MAX_MESSAGE_BYTES: usize = 4096;

/// What a page sends.
#[derive(Debug, PartialEq)]
enum Incoming {
    /// `{"auth": TOKEN}`.
    Auth(String),
    /// `{"drive": "take"}` or `{"drive": "release"}`.
    Drive(bool),
    /// A station command (`id`, if given, is echoed in its reply).
    Command(CommandMsg),
}

fn parse(text: &str) -> (Option<u64>, Result<Incoming, String>) {
    let mut v: Value = match serde_json::from_str(text) {
        Ok(v) => v,
        Err(e) => return (None, Err(format!("not a station command: {e}"))),
    };
    let Some(o) = v.as_object_mut() else {
        return (None, Err("not a station command: expected an object".into()));
    };
    let id = o.remove("id").and_then(|i| i.as_u64());
    let only = |o: &serde_json::Map<String, Value>, k: &str| o.len() == 1 && o.contains_key(k);
    let r = if only(o, "auth") {
        o["auth"]
            .as_str()
            .map(|t| Incoming::Auth(t.into()))
            .ok_or_else(|| "auth: expected the token as a string".into())
    } else if only(o, "drive") {
        match o["drive"].as_str() {
            Some("take") => Ok(Incoming::Drive(true)),
            Some("release") => Ok(Incoming::Drive(false)),
            _ => Err("drive: expected \"take\" or \"release\"".into()),
        }
    } else {
        serde_json::from_value(v).map(Incoming::Command).map_err(|e| format!("not a station command: {e}"))
    };
    (id, r)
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

const NEED_TOKEN: &str = "commands need the station's token: send {\"auth\": TOKEN} first";

/// A lever sample alone (with at most the cab's id): those replace each other.
fn lever_sample(c: &CommandMsg) -> bool {
    c.levers.is_some() && *c == CommandMsg { cab: c.cab.clone(), levers: c.levers, ..Default::default() }
}

/// Serves one page until it goes (`_slot` holds its connection's place meanwhile).
pub(super) async fn client(mut sock: WebSocket, st: Arc<Station>, mut authed: bool, _slot: Slot) {
    let id = st.client_connected();
    let (mut states, mut events) = st.subscribe();
    let (done_tx, mut done) = mpsc::channel::<String>(4);
    let hello =
        json!({"type": "hello", "client": id, "token_needed": st.cfg.token.is_some(), "authed": authed});
    let mut out = vec![
        hello.to_string(),
        st.run_msg().to_string(),
        st.driver_msg().to_string(),
        format!("{{\"type\":\"scores\",\"scores\":{}}}", st.scores_json()),
        st.session_msg().to_string(),
    ];
    let mut bucket = Bucket::new(std::time::Instant::now());
    let mut queue: VecDeque<(Option<u64>, CommandMsg)> = VecDeque::new();
    let mut retry: Option<Instant> = None;
    let mut levers: Option<(Option<u64>, CommandMsg)> = None;
    let mut levers_at: Option<Instant> = None;
    'page: loop {
        for m in out.drain(..) {
            match tokio::time::timeout(SEND_TIMEOUT, sock.send(Message::Text(m.into()))).await {
                Ok(Ok(())) => {}
                _ => break 'page,
            }
        }
        let now = Instant::now();
        let lever_due = levers.as_ref().map(|_| levers_at.map_or(now, |t| t + LEVER_MIN_INTERVAL));
        let queue_due = (!queue.is_empty()).then(|| retry.unwrap_or(now));
        let wake = match (lever_due, queue_due) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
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
                    let (mid, r) = parse(t.as_str());
                    match r {
                        Err(e) => out.push(reply(mid, Err(e))),
                        Ok(Incoming::Auth(tok)) => {
                            // An attempt costs a command token: guessing is as slow as commanding.
                            authed = bucket.take(std::time::Instant::now()).is_ok() && st.authorised(Some(&tok));
                            out.push(reply(mid, if authed { Ok(None) } else { Err("wrong token".into()) }));
                        }
                        Ok(_) if !authed => out.push(reply(mid, Err(NEED_TOKEN.into()))),
                        Ok(Incoming::Drive(take)) => {
                            // Counted as a command: every change is told to every page.
                            let r = match bucket.take(std::time::Instant::now()) {
                                Ok(()) => st.drive(id, take).map(|_| None),
                                Err(_) => Err(format!("too many commands: at most {} a second", super::rate::COMMANDS_PER_S)),
                            };
                            out.push(reply(mid, r));
                        }
                        Ok(Incoming::Command(c)) if lever_sample(&c) => levers = Some((mid, c)),
                        Ok(Incoming::Command(c)) => {
                            if queue.len() >= QUEUE_MAX {
                                out.push(reply(mid, Err(format!(
                                    "too many commands: {QUEUE_MAX} waiting; at most {} a second",
                                    super::rate::COMMANDS_PER_S
                                ))));
                            } else {
                                queue.push_back((mid, c));
                            }
                        }
                    }
                }
                Some(Ok(Message::Binary(_))) => out.push(reply(None, Err("text messages only".into()))),
                Some(Ok(Message::Close(_))) | None | Some(Err(_)) => break,
                Some(Ok(_)) => {}
            },
            _ = tokio::time::sleep_until(wake.unwrap_or(now)), if wake.is_some() => {
                let now = Instant::now();
                if lever_due.is_some_and(|d| d <= now) {
                    if let Some((mid, c)) = levers.take() {
                        levers_at = Some(now);
                        if let Err(e) = st.command(&c, Source::Page(id)) {
                            out.push(reply(mid, Err(e)));
                        }
                    }
                }
                while let Some((mid, c)) = queue.pop_front() {
                    if let Err(wait) = bucket.take(now.into_std()) {
                        queue.push_front((mid, c));
                        retry = Some(now + wait);
                        break;
                    }
                    retry = None;
                    if c.clear == Some(true) {
                        if c != (CommandMsg { cab: c.cab.clone(), clear: c.clear, ..Default::default() }) {
                            out.push(reply(mid, Err("clear is a sequence: give it alone".into())));
                            continue;
                        }
                        let (st, tx) = (st.clone(), done_tx.clone());
                        tokio::spawn(async move {
                            let r = st.clear_and_reset(Source::Page(id)).await;
                            let _ = tx.send(reply(mid, r.map(Some))).await;
                        });
                    } else {
                        out.push(reply(mid, st.command(&c, Source::Page(id)).map(|_| None)));
                    }
                }
            }
        }
    }
    st.client_gone(id);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn page_messages_parse_with_their_ids() {
        assert_eq!(parse(r#"{"auth":"x","id":3}"#), (Some(3), Ok(Incoming::Auth("x".into()))));
        assert_eq!(parse(r#"{"drive":"take"}"#), (None, Ok(Incoming::Drive(true))));
        assert!(parse(r#"{"drive":"steal"}"#).1.is_err());
        let (id, c) = parse(r#"{"id":7,"freeze":true}"#);
        assert_eq!(
            (id, c),
            (Some(7), Ok(Incoming::Command(CommandMsg { freeze: Some(true), ..Default::default() })))
        );
        assert!(parse(r#"{"auth":"x","freeze":true}"#).1.unwrap_err().contains("unknown field"));
        assert!(parse("[1]").1.unwrap_err().contains("object"));
        let l = |s: &str| match parse(s).1 {
            Ok(Incoming::Command(c)) => lever_sample(&c),
            _ => false,
        };
        assert!(l(r#"{"levers":{"trolley":0.5}}"#));
        assert!(!l(r#"{"levers":{"trolley":0.5},"freeze":true}"#), "a lever sample with a command is queued");
    }
}
