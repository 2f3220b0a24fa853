//! The centre itself: what it hears from the cabs ([`Cabs`]) over its Zenoh session, and
//! what it asks them: a command as a query to the one cab it names, that cab's run and
//! scores when it is first heard, its debrief.

use super::cabs::Cabs;
use super::keys::{self, key, CabNameError};
use crate::station::rate::PerAddress;
use serde_json::Value;
use std::fmt;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Why a command or a question to a cab has no answer from it, or the cab refused it.
#[derive(Debug)]
pub enum RemoteError {
    /// Not a cab's name.
    Cab(CabNameError),
    /// Not a station command.
    NotJson(serde_json::Error),
    /// The command names another cab.
    OtherCab {
        /// The cab named.
        asked: String,
        /// The cab of the path.
        here: String,
    },
    /// The query could not be sent.
    Query {
        /// Its selector.
        selector: String,
        /// Zenoh's error.
        source: zenoh::Error,
    },
    /// The answer is not UTF-8 text.
    NotText {
        /// The query's selector.
        selector: String,
        /// Why.
        source: std::str::Utf8Error,
    },
    /// The cab answered with a Zenoh error reply.
    ErrorReply {
        /// The query's selector.
        selector: String,
        /// Its text.
        text: String,
    },
    /// Nothing answered in time: the cab is lost or unheard.
    NoAnswer {
        /// The query's selector.
        selector: String,
        /// How long it waited.
        limit: Duration,
    },
    /// The cab's reply to a command is not JSON.
    BadReply {
        /// The cab.
        cab: String,
        /// serde's error.
        source: serde_json::Error,
    },
    /// The cab refused the command: its reason, if it gave one.
    Refused(Option<String>),
    /// The cab's info is not JSON.
    BadInfo {
        /// The cab.
        cab: String,
        /// serde's error.
        source: serde_json::Error,
    },
    /// The centre's subscriber could not be declared.
    Subscribe(zenoh::Error),
}

impl fmt::Display for RemoteError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Cab(e) => e.fmt(f),
            Self::NotJson(e) => write!(f, "not a station command: {e}"),
            Self::OtherCab { asked, here } => write!(f, "cab {asked:?} is not this station's (this is {here:?})"),
            Self::Query { selector, source } => write!(f, "{selector}: {source}"),
            Self::NotText { selector, source } => write!(f, "{selector}: {source}"),
            Self::ErrorReply { selector, text } => write!(f, "{selector}: {text}"),
            Self::NoAnswer { selector, limit } => write!(
                f,
                "{selector}: no answer within {:.0} s (the cab is lost, or the network's access control refused the query)",
                limit.as_secs_f64()
            ),
            Self::BadReply { cab, source } => write!(f, "cab {cab}'s reply: {source}"),
            Self::Refused(why) => f.write_str(why.as_deref().unwrap_or("refused, no reason given")),
            Self::BadInfo { cab, source } => write!(f, "cab {cab}'s info: {source}"),
            Self::Subscribe(e) => write!(f, "Zenoh subscriber: {e}"),
        }
    }
}

impl std::error::Error for RemoteError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Cab(e) => Some(e),
            Self::NotJson(e) | Self::BadReply { source: e, .. } | Self::BadInfo { source: e, .. } => Some(e),
            Self::Query { source, .. } | Self::Subscribe(source) => Some(&**source),
            Self::NotText { source, .. } => Some(source),
            Self::OtherCab { .. } | Self::ErrorReply { .. } | Self::NoAnswer { .. } | Self::Refused(_) => {
                None
            }
        }
    }
}

/// A command's answer must come within this (a clear faults + reset's within [`CLEAR_TIMEOUT`]).
pub const COMMAND_TIMEOUT: Duration = Duration::from_secs(3);
/// The cab's clear faults + reset waits up to about 6.5 s for the cab.
pub const CLEAR_TIMEOUT: Duration = Duration::from_secs(10);
/// A cab's info or debrief must come within this.
pub const ASK_TIMEOUT: Duration = Duration::from_secs(2);

/// The centre: its cabs, its session and its own limits.
pub struct Centre {
    /// Every cab heard.
    pub cabs: Cabs,
    session: zenoh::Session,
    /// Token every command needs (required off loopback).
    pub token: Option<String>,
    pub(crate) http_rate: PerAddress,
    pub(crate) clients: std::sync::atomic::AtomicU64,
}

/// What a cab answered to a query, as text; why not.
async fn ask(
    session: &zenoh::Session,
    selector: &str,
    payload: Option<&[u8]>,
    limit: Duration,
) -> Result<String, RemoteError> {
    let mut g = session.get(selector).timeout(limit);
    if let Some(p) = payload {
        g = g.payload(p.to_vec());
    }
    let replies = g.await.map_err(|source| RemoteError::Query { selector: selector.into(), source })?;
    match replies.recv_async().await {
        Ok(r) => match r.result() {
            Ok(s) => Ok(s
                .payload()
                .try_to_string()
                .map_err(|source| RemoteError::NotText { selector: selector.into(), source })?
                .into_owned()),
            Err(e) => Err(RemoteError::ErrorReply {
                selector: selector.into(),
                text: e.payload().try_to_string().unwrap_or_default().into_owned(),
            }),
        },
        Err(_) => Err(RemoteError::NoAnswer { selector: selector.into(), limit }),
    }
}

impl Centre {
    /// A centre on `session` (subscribe it with [`Centre::hear`]).
    pub fn new(session: zenoh::Session, token: Option<String>) -> Arc<Centre> {
        Arc::new(Centre {
            cabs: Cabs::default(),
            session,
            token,
            http_rate: PerAddress::default(),
            clients: Default::default(),
        })
    }

    /// Whether `given` is the centre's token (always, when it has none).
    pub fn authorised(&self, given: Option<&str>) -> bool {
        match self.token.as_deref() {
            None => true,
            Some(t) => given.is_some_and(|g| crate::station::token::matches(g, t)),
        }
    }

    /// Sends one command (the `/api/command` JSON) to `cab` alone; its reply: a result
    /// (`clear`'s), or the cab's refusal.
    pub async fn command(&self, cab: &str, body: &[u8]) -> Result<Option<String>, RemoteError> {
        keys::check_cab(cab).map_err(RemoteError::Cab)?;
        let cmd: crate::station::CommandMsg = serde_json::from_slice(body).map_err(RemoteError::NotJson)?;
        if let Some(c) = &cmd.cab {
            if c != cab {
                return Err(RemoteError::OtherCab { asked: c.clone(), here: cab.into() });
            }
        }
        let limit = if cmd.clear == Some(true) { CLEAR_TIMEOUT } else { COMMAND_TIMEOUT };
        let text = ask(&self.session, &key(cab, "cmd"), Some(body), limit).await?;
        let v: Value = serde_json::from_str(&text)
            .map_err(|source| RemoteError::BadReply { cab: cab.into(), source })?;
        if v["ok"] == true {
            Ok(v["result"].as_str().map(String::from))
        } else {
            Err(RemoteError::Refused(v["error"].as_str().map(String::from)))
        }
    }

    /// `cab`'s info (run, runs on offer, scores), as it answers now.
    pub async fn info(&self, cab: &str) -> Result<Value, RemoteError> {
        let text = ask(&self.session, &key(cab, "info"), None, ASK_TIMEOUT).await?;
        serde_json::from_str(&text).map_err(|source| RemoteError::BadInfo { cab: cab.into(), source })
    }

    /// `cab`'s debrief of run `n` (the current one by default).
    pub async fn report(&self, cab: &str, n: Option<u32>) -> Result<String, RemoteError> {
        let sel = match n {
            Some(n) => format!("{}?run={n}", key(cab, "report")),
            None => key(cab, "report"),
        };
        ask(&self.session, &sel, None, ASK_TIMEOUT).await
    }

    /// Subscribes to every cab's keys and takes what arrives until the session closes; a
    /// cab heard for the first time is asked for its run and scores.
    pub async fn hear(self: Arc<Self>) -> Result<(), RemoteError> {
        use zenoh::handlers::RingChannel;
        let sub = self
            .session
            .declare_subscriber(format!("{}/*/*", keys::ROOT))
            // The newest matter: beyond this many waiting, the oldest are dropped.
            .with(RingChannel::new(4096))
            .await
            .map_err(RemoteError::Subscribe)?;
        let mut complained = 0u32;
        while let Ok(s) = sub.recv_async().await {
            let bytes = s.payload().to_bytes();
            match self.cabs.on_sample(s.key_expr().as_str(), &bytes, Instant::now()) {
                Ok(cab) => {
                    if cab.ask_info() {
                        let me = self.clone();
                        tokio::spawn(async move {
                            match me.info(&cab.name).await {
                                Ok(v) => cab.on_info(&v),
                                Err(e) => eprintln!("centre: {e}"),
                            }
                        });
                    }
                }
                Err(e) => {
                    // Named a few times, then only counted (`refused`).
                    if complained < 20 {
                        complained += 1;
                        eprintln!("centre: refused a sample: {e}");
                    }
                }
            }
        }
        Ok(())
    }
}
