//! The station's side of the records database: who is signed in at the cab (the cab's side
//! records the session: [`Station::take_session_change`]), whether records are kept and
//! why not, and the trainees' history read back: JSON, CSV, the progress page, and a stored
//! session's replay (`super::replay`). Reads open a read-only connection of their own on
//! a blocking thread; the one writer stays the cab's side's.

use super::guard::Conn;
use super::server::{admit, json, text, PAGE};
use super::{lock, Source, Station};
use crate::records::{progress, query, schema, text as names};
use axum::body::Body;
use axum::extract::ws::WebSocketUpgrade;
use axum::extract::{Path as UrlPath, Query, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::get;
use axum::{Extension, Router};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Arc;

/// Where the station's records are, or why there are none.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RecordsSetup {
    /// The database (the cab's side writes it).
    pub db: Option<PathBuf>,
    /// Why records are off (`--no-db`, or the database could not be opened: its error).
    pub off: Option<String>,
}

/// Why a sign-in or an end is refused.
#[derive(Debug, Clone, PartialEq)]
pub enum SessionError {
    /// No records are kept (why, when known).
    RecordsOff(Option<String>),
    /// The name is not fit for the records.
    Name(names::NameError),
    /// An end with nobody signed in.
    NoTrainee,
    /// Neither a trainee nor an end.
    Form,
}

impl std::fmt::Display for SessionError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::RecordsOff(Some(why)) => write!(f, "records are off: {why}"),
            Self::RecordsOff(None) => f.write_str("records are off here"),
            Self::Name(e) => e.fmt(f),
            Self::NoTrainee => f.write_str("no trainee is signed in"),
            Self::Form => f.write_str("expected {\"trainee\": NAME} or {\"end\": true}"),
        }
    }
}

impl std::error::Error for SessionError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Name(e) => Some(e),
            _ => None,
        }
    }
}

/// A sign-in or an end, for the cab's side to act on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SessionChange {
    /// This trainee's session starts (ending any other).
    SignIn(String),
    /// The session ends.
    End,
}

/// What the cab's side reports of the session it records.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Recording {
    /// The trainee recorded now.
    pub trainee: Option<String>,
    /// Records dropped so far (the writer's queue was full).
    pub dropped: u64,
    /// Records the database refused, and the last reason.
    pub failed: u64,
    #[allow(missing_docs)]
    pub last_error: Option<String>,
}

/// The desk: who is signed in, the change the cab's side has not taken yet.
#[derive(Debug, Default)]
pub(crate) struct Desk {
    setup: RecordsSetup,
    trainee: Option<String>,
    change: Option<SessionChange>,
    recording: Recording,
    /// Instructor and scenario notes while a trainee is signed in, for the session's events.
    notes: Vec<(&'static str, String)>,
    /// Session messages made so far: a page shows only the newest it has (a reply to its
    /// sign-in can arrive after the pushed message that the cab is recording).
    msgs: u64,
}

/// Notes kept for the cab's side between two takes; later ones are dropped.
const NOTES_MAX: usize = 256;

/// `POST /api/session`: `{"trainee": NAME}` or `{"end": true}`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SessionCmd {
    trainee: Option<String>,
    end: Option<bool>,
}

impl Station {
    /// Where the records are, or why there are none (the cab's side says so once the
    /// station serves, so nothing is created for a station that could not start).
    pub fn set_records(&self, setup: RecordsSetup) {
        lock(&self.desk).setup = setup;
        self.tell(self.session_msg());
    }

    /// Whether sessions are recorded here.
    pub fn records_on(&self) -> bool {
        lock(&self.desk).setup.db.is_some()
    }

    fn records_db(&self) -> Option<PathBuf> {
        lock(&self.desk).setup.db.clone()
    }

    /// The session message: who is signed in, whether records are kept.
    pub(crate) fn session_msg(&self) -> serde_json::Value {
        let mut d = lock(&self.desk);
        d.msgs += 1;
        let r = &d.setup;
        let db = r.db.as_ref().and_then(|p| p.file_name()).map(|n| n.to_string_lossy().into_owned());
        serde_json::json!({
            "type": "session",
            "trainee": d.trainee,
            "records": {"on": r.db.is_some(), "db": db, "off": r.off},
            "recording": d.recording,
            "seq": d.msgs,
        })
    }

    /// Signs `name` in at the cab: the cab's side starts a session of the current run.
    pub fn sign_in(&self, name: &str, src: Source) -> Result<String, SessionError> {
        if let Some(why) = self.records_off() {
            return Err(why);
        }
        let name = names::trainee_name(name).map_err(SessionError::Name)?;
        {
            let mut d = lock(&self.desk);
            d.trainee = Some(name.clone());
            d.change = Some(SessionChange::SignIn(name.clone()));
        }
        self.note("instructor", format!("trainee {name} signed in ({src})"));
        self.tell(self.session_msg());
        Ok(name)
    }

    /// Ends the session of the trainee signed in.
    pub fn end_session(&self, src: Source) -> Result<(), SessionError> {
        if let Some(why) = self.records_off() {
            return Err(why);
        }
        let who = {
            let mut d = lock(&self.desk);
            let who = d.trainee.take().ok_or(SessionError::NoTrainee)?;
            d.change = Some(SessionChange::End);
            who
        };
        self.note("instructor", format!("session of {who} ended ({src})"));
        self.tell(self.session_msg());
        Ok(())
    }

    fn records_off(&self) -> Option<SessionError> {
        let d = lock(&self.desk);
        match &d.setup.db {
            Some(_) => None,
            None => Some(SessionError::RecordsOff(d.setup.off.clone())),
        }
    }

    /// The sign-in or end not yet acted on (the cab's side, each tick or so).
    pub fn take_session_change(&self) -> Option<SessionChange> {
        lock(&self.desk).change.take()
    }

    pub(crate) fn desk_note(&self, kind: &'static str, what: &str) {
        let mut d = lock(&self.desk);
        if d.trainee.is_some() && d.notes.len() < NOTES_MAX {
            d.notes.push((kind, what.to_string()));
        }
    }

    /// The instructor's and the scenario's notes since the last take, while a trainee is
    /// signed in (`instructor` or `scenario`, what): the session's events.
    pub fn take_notes(&self) -> Vec<(&'static str, String)> {
        std::mem::take(&mut lock(&self.desk).notes)
    }

    /// The trainee signed in now.
    pub fn trainee(&self) -> Option<String> {
        lock(&self.desk).trainee.clone()
    }

    /// The cab's side says what it records (shown on the page).
    pub fn report_recording(&self, r: Recording) {
        let changed = {
            let mut d = lock(&self.desk);
            let changed = d.recording != r;
            d.recording = r;
            changed
        };
        if changed {
            self.tell(self.session_msg());
        }
    }
}

/// The records of a station: `db` (`--db`), else [`crate::records::DEFAULT_DB`] in the
/// working directory, or none with `no_db`; a database that cannot be used leaves the
/// station without records. Also the lines to print (what was chosen, or why records are
/// off). Opened once the station serves, then [`Station::set_records`].
pub fn open(
    db: Option<&std::path::Path>,
    no_db: bool,
) -> (Option<crate::records::Recorder>, RecordsSetup, Vec<String>) {
    if no_db {
        let off = "--no-db".to_string();
        return (None, RecordsSetup { db: None, off: Some(off) }, vec!["records: off (--no-db)".into()]);
    }
    let mut say = Vec::new();
    let path = match db {
        Some(p) => p.to_path_buf(),
        None => {
            say.push(format!(
                "records: no --db given: {} in the working directory (--no-db: none)",
                crate::records::DEFAULT_DB
            ));
            PathBuf::from(crate::records::DEFAULT_DB)
        }
    };
    match crate::records::Recorder::open(&path) {
        Ok(r) => {
            say.push(format!("records: {}", path.display()));
            (Some(r), RecordsSetup { db: Some(path), off: None }, say)
        }
        Err(e) => {
            say.push(format!("records off: {e}; the station runs without them"));
            (None, RecordsSetup { db: None, off: Some(e.to_string()) }, say)
        }
    }
}

/// The routes of the records.
pub(super) fn routes() -> Router<Arc<Station>> {
    Router::new()
        .route("/api/session", get(session).post(post_session))
        .route("/api/trainees", get(trainees))
        .route("/api/trainees/{name}/sessions", get(trainee_sessions))
        .route("/api/trainees/{name}/moves.csv", get(trainee_csv))
        .route("/api/sessions/{id}", get(one_session))
        .route("/trainees", get(trainee_index))
        .route("/trainees/{name}", get(trainee_page))
        .route(
            "/records.css",
            get(|| async { ([(header::CONTENT_TYPE, "text/css; charset=utf-8")], progress::STYLE) }),
        )
        .route("/replay", get(|| async { Html(PAGE) }))
        .route("/ws/replay", get(replay_ws))
}

async fn session(State(st): State<Arc<Station>>) -> Response {
    json(st.session_msg().to_string())
}

async fn post_session(
    State(st): State<Arc<Station>>,
    Extension(conn): Extension<Conn>,
    headers: HeaderMap,
    body: Body,
) -> Response {
    let body = match admit(&st, &conn, &headers, body).await {
        Ok(b) => b,
        Err(r) => return r,
    };
    let cmd: SessionCmd = match serde_json::from_slice(&body) {
        Ok(c) => c,
        Err(e) => return text(StatusCode::BAD_REQUEST, format!("not a session command: {e}")),
    };
    let r = match (cmd.trainee, cmd.end) {
        (Some(name), None) => st.sign_in(&name, Source::Http).map(|_| ()),
        (None, Some(true)) => st.end_session(Source::Http),
        _ => Err(SessionError::Form),
    };
    match r {
        Ok(()) => json(st.session_msg().to_string()),
        Err(e @ SessionError::RecordsOff(_)) => text(StatusCode::SERVICE_UNAVAILABLE, e),
        Err(e) => text(StatusCode::BAD_REQUEST, e),
    }
}

/// Runs `f` on a read-only connection of the database, on a blocking thread.
async fn read<T: Send + 'static, E: std::fmt::Display + Send + 'static>(
    st: &Station,
    f: impl FnOnce(&std::path::Path, &rusqlite::Connection) -> Result<T, E> + Send + 'static,
) -> Result<T, Response> {
    let Some(db) = st.records_db() else {
        let why = st.records_off().map(|e| e.to_string()).unwrap_or_default();
        return Err(text(StatusCode::SERVICE_UNAVAILABLE, why));
    };
    let r = tokio::task::spawn_blocking(move || schema::open_reader(&db).map(|c| f(&db, &c))).await;
    match r {
        Ok(Ok(Ok(v))) => Ok(v),
        Ok(Ok(Err(e))) => Err(text(StatusCode::INTERNAL_SERVER_ERROR, e)),
        Ok(Err(e)) => Err(text(StatusCode::INTERNAL_SERVER_ERROR, e)),
        Err(e) => Err(text(StatusCode::INTERNAL_SERVER_ERROR, e)),
    }
}

fn sql(e: rusqlite::Error) -> String {
    format!("records: {e}")
}

/// A trainee's name from the address, checked as a sign-in's is.
fn name_of(raw: &str) -> Result<String, Response> {
    names::trainee_name(raw).map_err(|e| text(StatusCode::BAD_REQUEST, e))
}

fn unknown(name: &str) -> Response {
    text(StatusCode::NOT_FOUND, format!("no trainee {name:?} in the records"))
}

async fn trainees(State(st): State<Arc<Station>>) -> Response {
    match read(&st, |_, c| query::trainees(c).map_err(sql)).await {
        Ok(t) => json(serde_json::to_string(&t).unwrap_or_default()),
        Err(r) => r,
    }
}

async fn trainee_sessions(State(st): State<Arc<Station>>, UrlPath(raw): UrlPath<String>) -> Response {
    let name = match name_of(&raw) {
        Ok(n) => n,
        Err(r) => return r,
    };
    let n = name.clone();
    match read(&st, move |_, c| query::sessions_of(c, &n).map_err(sql)).await {
        Ok(Some(s)) => json(serde_json::to_string(&s).unwrap_or_default()),
        Ok(None) => unknown(&name),
        Err(r) => r,
    }
}

async fn trainee_csv(State(st): State<Arc<Station>>, UrlPath(raw): UrlPath<String>) -> Response {
    let name = match name_of(&raw) {
        Ok(n) => n,
        Err(r) => return r,
    };
    let n = name.clone();
    match read(&st, move |_, c| query::moves_csv(c, &n).map_err(sql)).await {
        Ok(Some(csv)) => {
            // The file name from the trainee's name, letters and digits only.
            let file: String =
                name.chars().map(|c| if c.is_ascii_alphanumeric() { c } else { '_' }).collect();
            let disposition = format!("attachment; filename=\"moves-{file}.csv\"");
            let mut r = ([(header::CONTENT_TYPE, "text/csv; charset=utf-8")], csv).into_response();
            if let Ok(v) = disposition.parse() {
                r.headers_mut().insert(header::CONTENT_DISPOSITION, v);
            }
            r
        }
        Ok(None) => unknown(&name),
        Err(r) => r,
    }
}

async fn one_session(State(st): State<Arc<Station>>, UrlPath(id): UrlPath<String>) -> Response {
    let Ok(id) = id.parse::<i64>() else {
        return text(StatusCode::BAD_REQUEST, "session: expected a session number");
    };
    match read(&st, move |_, c| query::session(c, id).map_err(sql)).await {
        Ok(Some(s)) => json(serde_json::to_string(&s).unwrap_or_default()),
        Ok(None) => text(StatusCode::NOT_FOUND, format!("no session {id}")),
        Err(r) => r,
    }
}

async fn trainee_index(State(st): State<Arc<Station>>) -> Response {
    match read(&st, |_, c| query::trainees(c).map_err(sql)).await {
        Ok(t) => Html(progress::index(&t, "")).into_response(),
        Err(r) => r,
    }
}

async fn trainee_page(State(st): State<Arc<Station>>, UrlPath(raw): UrlPath<String>) -> Response {
    let name = match name_of(&raw) {
        Ok(n) => n,
        Err(r) => return r,
    };
    let n = name.clone();
    match read(&st, move |_, c| query::sessions_of(c, &n).map_err(sql)).await {
        Ok(Some(s)) => Html(progress::page(&name, &s, "../")).into_response(),
        Ok(None) => unknown(&name),
        Err(r) => r,
    }
}

async fn replay_ws(
    State(st): State<Arc<Station>>,
    Extension(slot): Extension<super::listen::Slot>,
    Query(q): Query<HashMap<String, String>>,
    up: WebSocketUpgrade,
) -> Response {
    let Some(Ok(id)) = q.get("session").map(|s| s.parse::<i64>()) else {
        return text(StatusCode::BAD_REQUEST, "replay: expected ?session=N");
    };
    let loaded = read(&st, move |db, c| query::replay(db, c, id)).await;
    let (row, play) = match loaded {
        Ok(x) => x,
        Err(r) => return r,
    };
    up.max_message_size(super::page::MAX_MESSAGE_BYTES)
        .max_frame_size(super::page::MAX_MESSAGE_BYTES)
        .on_upgrade(move |sock| super::replay::client(sock, row, play, slot))
}

#[cfg(test)]
mod tests {
    use super::super::{RunInfo, StationConfig};
    use super::*;
    use crate::records::text::NameError;
    use crate::records::Criteria;
    use protocol::MoveScore;

    fn station(criteria: Option<Criteria>) -> Arc<Station> {
        let run = RunInfo { title: "drill".into(), criteria, expected_moves: Some(2), ..Default::default() };
        Station::new(StationConfig { cab: "c".into(), run, ..Default::default() })
    }

    #[test]
    fn scores_are_graded_on_the_page_and_in_the_debrief_where_the_drill_has_criteria() {
        let st = station(Some(Criteria { max_landing_mps: Some(0.3), ..Default::default() }));
        st.publish_score(1.0, &MoveScore { landing_speed: 0.2, attempts: 1, ..Default::default() });
        st.publish_score(2.0, &MoveScore { landing_speed: 0.45, attempts: 1, ..Default::default() });
        let s: serde_json::Value = serde_json::from_str(&st.scores_json()).unwrap();
        assert_eq!((&s[0]["pass"], &s[1]["pass"]), (&serde_json::json!(true), &serde_json::json!(false)));
        assert_eq!(s[1]["failed"], serde_json::json!(["max_landing_mps"]));
        let r = st.report_html(None).unwrap();
        assert!(r.contains("Assessment: FAIL: max_landing_mps 0.45 &gt; 0.3 m/s (move 2)"), "{r}");
        assert!(r.contains("no: max_landing_mps"));
        // Without criteria nothing is graded.
        let st = station(None);
        st.publish_score(1.0, &MoveScore { landing_speed: 2.0, ..Default::default() });
        assert!(!st.scores_json().contains("pass") && !st.report_html(None).unwrap().contains("Assessment"));
    }

    #[test]
    fn sign_in_needs_records_and_a_good_name_and_the_cab_side_takes_each_change_once() {
        let st = station(None);
        assert_eq!(st.sign_in("Ana", Source::Http), Err(SessionError::RecordsOff(None)));
        st.set_records(RecordsSetup { db: Some("x.sqlite".into()), off: None });
        assert!(matches!(
            st.sign_in("a/b", Source::Http),
            Err(SessionError::Name(NameError::Char { c: '/', .. }))
        ));
        assert_eq!(st.take_session_change(), None, "a refused name changes nothing");
        assert_eq!(st.sign_in(" Ana ", Source::Http).unwrap(), "Ana");
        st.note("instructor", "wind 5 m/s");
        assert_eq!(st.take_session_change(), Some(SessionChange::SignIn("Ana".into())));
        assert_eq!(st.take_session_change(), None);
        assert!(st.take_notes().iter().any(|(_, w)| w == "wind 5 m/s"), "notes while signed in");
        st.end_session(Source::Http).unwrap();
        assert_eq!(st.take_session_change(), Some(SessionChange::End));
        assert_eq!(st.end_session(Source::Http), Err(SessionError::NoTrainee));
        st.take_notes();
        st.note("instructor", "freeze on");
        assert!(st.take_notes().is_empty(), "no notes kept with nobody signed in");
    }
}
