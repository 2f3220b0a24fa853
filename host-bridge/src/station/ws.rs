//! One page on the WebSocket: it is sent `hello` (its client number), the run, the driver
//! and the scores, then every state and event; what it sends is answered in order. Its
//! commands pass its own rate limit ([`super::rate`]) and wait in a short queue of its own
//! (a full queue refuses at once); its lever samples replace each other. Nothing it does
//! delays another page. A page that does not take what is sent within [`SEND_TIMEOUT`](super::page::SEND_TIMEOUT) is
//! dropped.

use super::listen::Slot;
use super::page::{received, reply, send_all, Fed, Feed, Heard, TEXT_ONLY};
use super::rate::{Bucket, LEVER_MIN_INTERVAL, QUEUE_MAX};
use super::{CommandError, CommandMsg, Source, Station};
use axum::extract::ws::WebSocket;
use serde_json::{json, Value};
use std::collections::VecDeque;
use std::sync::Arc;
use tokio::sync::mpsc;
use tokio::time::Instant;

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

fn parse(text: &str) -> (Option<u64>, Result<Incoming, CommandError>) {
    let mut v: Value = match serde_json::from_str(text) {
        Ok(v) => v,
        Err(e) => return (None, Err(CommandError::NotJson(e))),
    };
    let Some(o) = v.as_object_mut() else {
        return (None, Err(CommandError::NotObject));
    };
    let id = o.remove("id").and_then(|i| i.as_u64());
    let only = |o: &serde_json::Map<String, Value>, k: &str| o.len() == 1 && o.contains_key(k);
    let r = if only(o, "auth") {
        o["auth"].as_str().map(|t| Incoming::Auth(t.into())).ok_or(CommandError::AuthNotText)
    } else if only(o, "drive") {
        match o["drive"].as_str() {
            Some("take") => Ok(Incoming::Drive(true)),
            Some("release") => Ok(Incoming::Drive(false)),
            _ => Err(CommandError::DriveWord),
        }
    } else {
        serde_json::from_value(v).map(Incoming::Command).map_err(CommandError::NotJson)
    };
    (id, r)
}

/// A lever sample alone (with at most the cab's id): those replace each other.
fn lever_sample(c: &CommandMsg) -> bool {
    c.levers.is_some() && *c == CommandMsg { cab: c.cab.clone(), levers: c.levers, ..Default::default() }
}

/// One page's commands: its rate limit, its queue, its newest lever sample.
struct Client {
    st: Arc<Station>,
    id: u64,
    authed: bool,
    bucket: Bucket,
    queue: VecDeque<(Option<u64>, CommandMsg)>,
    retry: Option<Instant>,
    levers: Option<(Option<u64>, CommandMsg)>,
    levers_at: Option<Instant>,
    /// Replies of commands that finish later (clear faults + reset).
    done: mpsc::Sender<String>,
}

/// When the lever sample and the queue are next due (`None`: nothing waits).
struct Due {
    levers: Option<Instant>,
    queue: Option<Instant>,
}

impl Due {
    fn wake(&self) -> Option<Instant> {
        match (self.levers, self.queue) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }
}

impl Client {
    fn due(&self, now: Instant) -> Due {
        Due {
            levers: self.levers.as_ref().map(|_| self.levers_at.map_or(now, |t| t + LEVER_MIN_INTERVAL)),
            queue: (!self.queue.is_empty()).then(|| self.retry.unwrap_or(now)),
        }
    }

    /// Takes one text message of the page; its immediate reply goes to `out`.
    fn take(&mut self, text: &str, out: &mut Vec<String>) {
        let (mid, r) = parse(text);
        match r {
            Err(e) => out.push(reply(mid, Err(e))),
            Ok(Incoming::Auth(tok)) => {
                // An attempt costs a command token: guessing is as slow as commanding.
                self.authed =
                    self.bucket.take(std::time::Instant::now()).is_ok() && self.st.authorised(Some(&tok));
                out.push(reply(mid, if self.authed { Ok(None) } else { Err(CommandError::WrongToken) }));
            }
            Ok(_) if !self.authed => out.push(reply(mid, Err(CommandError::NeedToken))),
            Ok(Incoming::Drive(take)) => {
                // Counted as a command: every change is told to every page.
                let r = match self.bucket.take(std::time::Instant::now()) {
                    Ok(()) => self.st.drive(self.id, take).map(|_| None),
                    Err(_) => Err(CommandError::TooFast),
                };
                out.push(reply(mid, r));
            }
            Ok(Incoming::Command(c)) if lever_sample(&c) => self.levers = Some((mid, c)),
            Ok(Incoming::Command(c)) => {
                if self.queue.len() >= QUEUE_MAX {
                    out.push(reply(mid, Err(CommandError::QueueFull)));
                } else {
                    self.queue.push_back((mid, c));
                }
            }
        }
    }

    /// Sends the lever sample if it is due, then the queued commands the rate allows.
    fn run_due(&mut self, due: &Due, out: &mut Vec<String>) {
        let now = Instant::now();
        if due.levers.is_some_and(|d| d <= now) {
            if let Some((mid, c)) = self.levers.take() {
                self.levers_at = Some(now);
                if let Err(e) = self.st.command(&c, Source::Page(self.id)) {
                    out.push(reply(mid, Err(e)));
                }
            }
        }
        while let Some((mid, c)) = self.queue.pop_front() {
            if let Err(wait) = self.bucket.take(now.into_std()) {
                self.queue.push_front((mid, c));
                self.retry = Some(now + wait);
                break;
            }
            self.retry = None;
            self.command(mid, c, out);
        }
    }

    fn command(&self, mid: Option<u64>, c: CommandMsg, out: &mut Vec<String>) {
        if c.clear != Some(true) {
            out.push(reply(mid, self.st.command(&c, Source::Page(self.id)).map(|_| None)));
        } else if c != (CommandMsg { cab: c.cab.clone(), clear: c.clear, ..Default::default() }) {
            out.push(reply(mid, Err(CommandError::ClearNotAlone)));
        } else {
            let (st, tx, id) = (self.st.clone(), self.done.clone(), self.id);
            tokio::spawn(async move {
                let r = st.clear_and_reset(Source::Page(id)).await;
                let _ = tx.send(reply(mid, r.map(Some))).await;
            });
        }
    }
}

/// Serves one page until it goes (`_slot` holds its connection's place meanwhile).
pub(super) async fn client(mut sock: WebSocket, st: Arc<Station>, authed: bool, _slot: Slot) {
    let id = st.client_connected();
    let mut feed = Feed::new(st.subscribe());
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
    let mut c = Client {
        st: st.clone(),
        id,
        authed,
        bucket: Bucket::new(std::time::Instant::now()),
        queue: VecDeque::new(),
        retry: None,
        levers: None,
        levers_at: None,
        done: done_tx,
    };
    while send_all(&mut sock, &mut out).await {
        let now = Instant::now();
        let due = c.due(now);
        let wake = due.wake();
        tokio::select! {
            f = feed.next() => match f {
                Fed::State(s) | Fed::Event(s) => out.push(s.to_string()),
                Fed::Nothing => {}
                Fed::Closed => break,
            },
            Some(r) = done.recv() => out.push(r),
            m = sock.recv() => match received(m) {
                Heard::Text(t) => c.take(&t, &mut out),
                Heard::Binary => out.push(reply(None, Err(TEXT_ONLY))),
                Heard::Gone => break,
                Heard::Nothing => {}
            },
            _ = tokio::time::sleep_until(wake.unwrap_or(now)), if wake.is_some() => c.run_due(&due, &mut out),
        }
    }
    st.client_gone(id);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn page_messages_parse_with_their_ids() {
        assert!(matches!(parse(r#"{"auth":"x","id":3}"#), (Some(3), Ok(Incoming::Auth(t))) if t == "x"));
        assert!(matches!(parse(r#"{"drive":"take"}"#), (None, Ok(Incoming::Drive(true)))));
        assert!(matches!(parse(r#"{"drive":"steal"}"#).1, Err(CommandError::DriveWord)));
        let freeze = CommandMsg { freeze: Some(true), ..Default::default() };
        assert!(
            matches!(parse(r#"{"id":7,"freeze":true}"#), (Some(7), Ok(Incoming::Command(c))) if c == freeze)
        );
        let e = parse(r#"{"auth":"x","freeze":true}"#).1;
        assert!(
            matches!(&e, Err(CommandError::NotJson(j)) if j.to_string().contains("unknown field")),
            "{e:?}"
        );
        assert!(matches!(parse("[1]").1, Err(CommandError::NotObject)));
        let l = |s: &str| match parse(s).1 {
            Ok(Incoming::Command(c)) => lever_sample(&c),
            _ => false,
        };
        assert!(l(r#"{"levers":{"trolley":0.5}}"#));
        assert!(!l(r#"{"levers":{"trolley":0.5},"freeze":true}"#), "a lever sample with a command is queued");
    }
}
