//! A cab on Zenoh: its station's states, scores, alarms and runs put under `crane/<cab>/…`,
//! and its commands taken from queries on `crane/<cab>/cmd` (keys: [`super::keys`]).
//!
//! A command over Zenoh is the station's own: the same JSON, validation and sealed
//! `InstructorCmd` frames as `POST /api/command` ([`Station::command`]), from
//! [`Source::Remote`]. Only a query on the cab's exact key commands it (a query on
//! `crane/*/cmd` would reach every cab: it is refused, so a command always names its
//! cab). Queries wait in a ring of [`QUEUE_MAX`] (the oldest is dropped, unanswered, beyond),
//! a payload is at most [`MAX_BODY_BYTES`], and commands over Zenoh share one rate limit
//! per cab ([`Bucket`]).

use super::keys::{self, key, CabNameError};
use crate::records::text::{trainee_name, NameError};
use crate::station::listen::MAX_BODY_BYTES;
use crate::station::page::{Fed, Feed};
use crate::station::rate::{Bucket, COMMANDS_PER_S, QUEUE_MAX};
use crate::station::{CommandError, CommandMsg, Source, Station};
use serde_json::{json, Value};
use std::sync::Arc;
use std::time::Duration;
use zenoh::bytes::Encoding;
use zenoh::handlers::{RingChannel, RingChannelHandler};
use zenoh::pubsub::Publisher;
use zenoh::query::{Query, Queryable};

/// Alarms are put again this often when nothing changed (a centre that starts late, a lost
/// sample).
pub const ALARMS_EVERY: Duration = Duration::from_secs(1);

/// The reply to a command: `{"ok":true}` (with `result`) or `{"ok":false,"error"}`.
pub fn reply_json<E: std::fmt::Display>(r: &Result<Option<String>, E>) -> String {
    match r {
        Ok(None) => json!({"ok": true}).to_string(),
        Ok(Some(m)) => json!({"ok": true, "result": m}).to_string(),
        Err(e) => json!({"ok": false, "error": e.to_string()}).to_string(),
    }
}

/// Carries out one command of a query's payload, as the station's HTTP route does.
pub async fn execute(st: &Station, payload: &[u8]) -> Result<Option<String>, CommandError> {
    if payload.len() > MAX_BODY_BYTES {
        return Err(CommandError::TooLong);
    }
    let cmd: CommandMsg = serde_json::from_slice(payload).map_err(CommandError::NotJson)?;
    if cmd.clear == Some(true) {
        if cmd != (CommandMsg { cab: cmd.cab.clone(), clear: cmd.clear, ..Default::default() }) {
            return Err(CommandError::ClearNotAlone);
        }
        return st.clear_and_reset(Source::Remote).await.map(Some);
    }
    st.command(&cmd, Source::Remote).map(|_| None)
}

/// The payload asks for clear faults + reset (which waits on the cab).
fn is_clear(payload: &[u8]) -> bool {
    serde_json::from_slice::<CommandMsg>(payload).is_ok_and(|c| c.clear == Some(true))
}

fn payload(q: &Query) -> Vec<u8> {
    q.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default()
}

async fn answer(q: &Query, body: String, encoding: Encoding) {
    // A querier that has gone is not the cab's failure.
    let _ = q.reply(q.key_expr().clone(), body).encoding(encoding).await;
}

/// Why a cab cannot be put on Zenoh.
#[derive(Debug)]
pub enum PublishError {
    /// Its name cannot be a key's.
    Cab(CabNameError),
    /// The trainee's name is not one the records take.
    Trainee(NameError),
    /// A publisher or queryable could not be declared.
    Declare {
        /// The cab.
        cab: String,
        /// Zenoh's error.
        source: zenoh::Error,
    },
    /// The thread's runtime could not be built.
    Runtime(std::io::Error),
    /// The thread could not be started.
    Thread(std::io::Error),
}

impl std::fmt::Display for PublishError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Cab(e) => e.fmt(f),
            Self::Trainee(e) => e.fmt(f),
            Self::Declare { cab, source } => write!(f, "Zenoh, cab {cab}: {source}"),
            Self::Runtime(e) => write!(f, "runtime: {e}"),
            Self::Thread(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for PublishError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Cab(e) => Some(e),
            Self::Trainee(e) => Some(e),
            Self::Declare { source, .. } => Some(&**source),
            Self::Runtime(e) | Self::Thread(e) => Some(e),
        }
    }
}

/// Who is in the seat: the trainee signed in at the station, else the one the command line
/// named.
fn seated(st: &Station, given: Option<&str>) -> Option<String> {
    st.trainee().or_else(|| given.map(String::from))
}

/// What a centre that starts after the cab needs: the run, the runs on offer, the scores
/// and the trainee.
fn info(st: &Station, trainee: Option<&str>) -> String {
    let trainee = seated(st, trainee);
    let scores: Value = serde_json::from_str(&st.scores_json()).unwrap_or_default();
    json!({"type": "info", "cab": st.config().cab, "run": st.run_msg(), "runs": st.runs(),
        "scores": scores, "levers": st.config().levers, "trainee": trainee})
    .to_string()
}

/// The alarms message of the latest state, and what it is compared by.
fn alarms(st: &Station, trainee: Option<&str>) -> Option<(String, String)> {
    let s = st.last_state()?;
    let trainee = seated(st, trainee);
    let what = format!(
        "{}|{:?}|{:?}|{}|{}|{:?}",
        s.mode_name, s.fault_names, s.alarm_names, s.host_ok, s.frozen, trainee
    );
    let m = json!({"type": "alarms", "cab": s.cab, "t": s.t, "mode_name": s.mode_name,
        "fault_names": s.fault_names, "alarm_names": s.alarm_names, "host_ok": s.host_ok, "frozen": s.frozen,
        "trainee": trainee});
    Some((what, m.to_string()))
}

/// What a cab declares on its session: a publisher per stream, a queryable per question.
struct Declared {
    state: Publisher<'static>,
    scores: Publisher<'static>,
    alarms: Publisher<'static>,
    run: Publisher<'static>,
    cmd: Queryable<RingChannelHandler<Query>>,
    info: Queryable<RingChannelHandler<Query>>,
    report: Queryable<RingChannelHandler<Query>>,
}

impl Declared {
    async fn on(session: &zenoh::Session, cab: &str) -> Result<Declared, PublishError> {
        let z = |source: zenoh::Error| PublishError::Declare { cab: cab.into(), source };
        let publisher = |what: &'static str| {
            session.declare_publisher(key(cab, what)).encoding(Encoding::APPLICATION_JSON)
        };
        let queryable =
            |what: &'static str| session.declare_queryable(key(cab, what)).with(RingChannel::new(QUEUE_MAX));
        Ok(Declared {
            state: publisher("state").await.map_err(z)?,
            scores: publisher("scores").await.map_err(z)?,
            alarms: publisher("alarms").await.map_err(z)?,
            run: publisher("run").await.map_err(z)?,
            cmd: queryable("cmd").await.map_err(z)?,
            info: queryable("info").await.map_err(z)?,
            report: queryable("report").await.map_err(z)?,
        })
    }
}

/// One cab on Zenoh: its station, who sits in it, its command rate and the alarms last put.
struct OnZenoh<'a> {
    st: Arc<Station>,
    trainee: Option<&'a str>,
    own_cmd: String,
    bucket: Bucket,
    last_alarms: String,
    z: Declared,
}

impl OnZenoh<'_> {
    async fn state(&mut self, s: Arc<str>) {
        // A full queue drops the state (congestion control Drop): the next is newer.
        let _ = self.z.state.put(s.as_bytes().to_vec()).await;
        if let Some((what, m)) = alarms(&self.st, self.trainee) {
            if what != self.last_alarms {
                self.last_alarms = what;
                let _ = self.z.alarms.put(m).await;
            }
        }
    }

    async fn alarms_again(&mut self) {
        if let Some((what, m)) = alarms(&self.st, self.trainee) {
            self.last_alarms = what;
            let _ = self.z.alarms.put(m).await;
        }
    }

    async fn event(&self, e: Arc<str>) {
        let kind = serde_json::from_str::<Value>(&e).ok().and_then(|v| v["type"].as_str().map(String::from));
        let _ = match kind.as_deref() {
            Some("score") => self.z.scores.put(e.as_bytes().to_vec()).await,
            Some("run") | Some("bay") => self.z.run.put(e.as_bytes().to_vec()).await,
            _ => Ok(()),
        };
    }

    async fn command(&mut self, q: Query) {
        if q.key_expr().as_str() != self.own_cmd {
            let e = format!("a command names its cab: query {}, not {}", self.own_cmd, q.key_expr());
            return answer(&q, reply_json::<String>(&Err(e)), Encoding::APPLICATION_JSON).await;
        }
        // A refused command costs a token too: a flood is refused at once.
        if self.bucket.take(std::time::Instant::now()).is_err() {
            let e = format!("too many commands over Zenoh: at most {COMMANDS_PER_S} a second");
            return answer(&q, reply_json::<String>(&Err(e)), Encoding::APPLICATION_JSON).await;
        }
        let body = payload(&q);
        if is_clear(&body) {
            // A clear faults + reset takes seconds: the other commands do not wait for it.
            let st = self.st.clone();
            tokio::spawn(async move {
                let r = execute(&st, &body).await;
                answer(&q, reply_json(&r), Encoding::APPLICATION_JSON).await;
            });
        } else {
            // In the order they came.
            let r = execute(&self.st, &body).await;
            answer(&q, reply_json(&r), Encoding::APPLICATION_JSON).await;
        }
    }

    async fn report(&self, q: Query) {
        let n = q.parameters().get("run").map(|r| r.parse::<u32>());
        let body = match n {
            Some(Err(_)) => None,
            Some(Ok(n)) => self.st.report_html(Some(n)),
            None => self.st.report_html(None),
        };
        let body = body.unwrap_or_else(|| "no such run kept (the debrief keeps the last few)".into());
        answer(&q, body, Encoding::TEXT_HTML).await;
    }
}

/// Publishes `st` on `session` (with `trainee` in the cab's seat, when told) and answers
/// its queries until the session closes (or fails to declare what it needs).
pub async fn serve(
    st: Arc<Station>,
    session: zenoh::Session,
    trainee: Option<String>,
) -> Result<(), PublishError> {
    let cab = st.config().cab.clone();
    keys::check_cab(&cab).map_err(PublishError::Cab)?;
    // The records' own rule: a cab never shows a name its records would refuse.
    let trainee = trainee.as_deref().map(trainee_name).transpose().map_err(PublishError::Trainee)?;
    let z = Declared::on(&session, &cab).await?;
    let mut feed = Feed::new(st.subscribe());
    let mut c = OnZenoh {
        st,
        trainee: trainee.as_deref(),
        own_cmd: key(&cab, "cmd"),
        bucket: Bucket::new(std::time::Instant::now()),
        last_alarms: String::new(),
        z,
    };
    let mut every = tokio::time::interval(ALARMS_EVERY);
    loop {
        tokio::select! {
            f = feed.next() => match f {
                Fed::State(s) => c.state(s).await,
                Fed::Event(e) => c.event(e).await,
                Fed::Nothing => {}
                Fed::Closed => return Ok(()),
            },
            _ = every.tick() => c.alarms_again().await,
            q = c.z.cmd.recv_async() => match q {
                Ok(q) => c.command(q).await,
                Err(_) => return Ok(()),
            },
            q = c.z.info.recv_async() => match q {
                Ok(q) => answer(&q, info(&c.st, c.trainee), Encoding::APPLICATION_JSON).await,
                Err(_) => return Ok(()),
            },
            q = c.z.report.recv_async() => match q {
                Ok(q) => c.report(q).await,
                Err(_) => return Ok(()),
            },
        }
    }
}

/// Runs [`serve`] on a thread of its own (a small runtime), for a binary's synchronous bus
/// loop; the failure is told on stderr.
pub fn spawn(
    st: Arc<Station>,
    session: zenoh::Session,
    trainee: Option<String>,
) -> Result<std::thread::JoinHandle<()>, PublishError> {
    let rt =
        tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(PublishError::Runtime)?;
    std::thread::Builder::new()
        .name("cab-zenoh".into())
        .spawn(move || {
            if let Err(e) = rt.block_on(serve(st, session, trainee)) {
                eprintln!("{e}");
            }
        })
        .map_err(PublishError::Thread)
}
