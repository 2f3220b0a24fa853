//! The one writer: a thread that owns the database's write connection, and the handles
//! the loops hand records to ([`Recorder`], [`Session`]).
//!
//! A loop never waits on the database: a record is queued on a channel whose length is
//! bounded by a counter, and one that finds [`Recorder::capacity`] records queued is dropped
//! and counted (per session in its row's `dropped`, and in [`WriterStats`]). A session's
//! start and end are never dropped (one of each per session, so they cannot flood the
//! queue). The thread writes what has queued up in one transaction, and at a session's end
//! syncs its bus log to disk before the row that says it is complete is committed.

use super::assess::{Criteria, Verdict};
use super::schema::{self, OpenError};
use super::text;
use crate::candump::push_line;
use crate::wbv::ExposureSummary;
use protocol::{Frame, MoveKind, MoveScore};
use rusqlite::{params, Connection};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{mpsc, Arc, Mutex};

/// Why a record is refused or not written.
#[derive(Debug, Clone)]
pub enum RecordsError {
    /// The trainee's name is not fit ([`text::trainee_name`]'s reason).
    Trainee(text::NameError),
    /// The session's criteria are out of range (the reason).
    Criteria(String),
    /// The writer's thread has stopped.
    Stopped,
    /// A record of a session this writer has not begun (what it was).
    NotBegun(&'static str),
    /// SQLite refused a statement or the commit.
    Sqlite(Arc<rusqlite::Error>),
    /// The session's bus log could not be written.
    BusLog(Arc<std::io::Error>),
}

impl std::fmt::Display for RecordsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Trainee(e) => e.fmt(f),
            Self::Criteria(m) => f.write_str(m),
            Self::Stopped => f.write_str("the records writer has stopped"),
            Self::NotBegun(what) => write!(f, "{what} of a session not begun"),
            Self::Sqlite(e) => e.fmt(f),
            Self::BusLog(e) => write!(f, "bus log: {e}"),
        }
    }
}

impl std::error::Error for RecordsError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Trainee(e) => Some(e),
            Self::Sqlite(e) => Some(e.as_ref()),
            Self::BusLog(e) => Some(e.as_ref()),
            _ => None,
        }
    }
}

impl From<rusqlite::Error> for RecordsError {
    fn from(e: rusqlite::Error) -> Self {
        Self::Sqlite(Arc::new(e))
    }
}

/// Entries queued before new ones are dropped (a batch of [`FRAME_BATCH`] frames is one:
/// about five minutes of a cab's bus).
pub const DEFAULT_CAPACITY: usize = 4096;
/// Frames sent to the writer together (about 80 ms of the cab's bus).
pub const FRAME_BATCH: usize = 64;
/// Interface name in the sessions' candump logs.
pub const LOG_IFACE: &str = "can0";
/// Places in the queue for sessions' starts and ends and requests, beyond the capacity.
pub const CONTROL_ROOM: usize = 64;
/// Emptied frame buffers kept for reuse.
const SPARE_BUFFERS: usize = 16;
/// Records the writer takes into one transaction at most.
pub const MAX_BATCH: usize = 1024;
/// How long the writer waits for another program's write lock before a batch fails.
pub const WRITE_LOCK_WAIT: std::time::Duration = std::time::Duration::from_secs(10);

/// What a session is a run of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SessionKind {
    /// The default bay, or the cab's own program on a real bus.
    Run,
    /// A drill file.
    Drill,
    /// A scenario file.
    Scenario,
}

impl SessionKind {
    /// The name in the `sessions.kind` column.
    pub fn as_str(self) -> &'static str {
        match self {
            SessionKind::Run => "run",
            SessionKind::Drill => "drill",
            SessionKind::Scenario => "scenario",
        }
    }
}

/// The instructor's wind at the session's start.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct WindSetting {
    /// Mean speed [m/s].
    pub mean: f32,
    /// Direction it blows towards \[deg\], counter-clockwise from +x.
    pub dir_deg: f32,
    /// Gust intensity σ/mean.
    pub gust: f32,
}

/// A session as it starts.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionInfo {
    /// The cab's name.
    pub cab: String,
    /// The trainee (checked by [`text::trainee_name`]).
    pub trainee: String,
    /// What is run.
    pub kind: SessionKind,
    /// The drill's or scenario's name, or the run's title.
    pub name: String,
    /// The crane assists on at the start, by name (`sway`, `positioning`, `soft-landing`).
    pub assists: Vec<String>,
    /// The wind at the start.
    pub wind: Option<WindSetting>,
    /// The run's seed, where there is one.
    pub seed: Option<u64>,
    /// The drill's criteria.
    pub criteria: Option<Criteria>,
    /// Moves the drill has (its targets).
    pub expected_moves: Option<usize>,
    /// What the station's scene draws of the run (its bay, JSON), for the replay.
    pub scene: Option<String>,
}

impl SessionInfo {
    /// The assists as stored: sorted, comma-separated (also the key of the norms).
    pub fn assists_key(names: &[String]) -> String {
        let mut v: Vec<&str> = names.iter().map(String::as_str).collect();
        v.sort_unstable();
        v.dedup();
        v.join(",")
    }
}

/// What an event is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EventKind {
    /// A fault latched (its rising edge).
    Fault,
    /// An alarm raised.
    Alarm,
    /// An instructor's action (wind, injection, freeze, assists, reset).
    Instructor,
    /// A remark.
    Note,
}

impl EventKind {
    /// The name in the `events.kind` column.
    pub fn as_str(self) -> &'static str {
        match self {
            EventKind::Fault => "fault",
            EventKind::Alarm => "alarm",
            EventKind::Instructor => "instructor",
            EventKind::Note => "note",
        }
    }
}

/// A session as it ends.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SessionEnd {
    /// The bus time of its last frame \[s\].
    pub sim_time: f64,
    /// Whether the drill's every target was done (where known).
    pub finished: Option<bool>,
    /// The seat's whole-body vibration over the session.
    pub exposure: Option<ExposureSummary>,
}

/// The writer's counters.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct WriterStats {
    /// Entries waiting for the writer now (a batch of frames is one).
    pub queued: usize,
    /// Records (a frame, a move or an event each) dropped because the queue was full (or
    /// the writer had stopped).
    pub dropped: u64,
    /// Records written (a session's start and end are one each).
    pub written: u64,
    /// Records the database or the file system refused.
    pub failed: u64,
    /// The last such refusal.
    pub last_error: Option<String>,
}

enum Op {
    Begin {
        key: u64,
        info: Box<SessionInfo>,
        started: f64,
    },
    Frames {
        key: u64,
        frames: Vec<(f64, Frame)>,
    },
    Move {
        key: u64,
        t: f64,
        frame: Frame,
        score: MoveScore,
    },
    Event {
        key: u64,
        t: f64,
        kind: EventKind,
        name: String,
        detail: String,
    },
    End {
        key: u64,
        end: SessionEnd,
        ended: f64,
        dropped: u64,
    },
    Norms {
        drill: String,
        assists: String,
        runs: Vec<(u64, Vec<MoveScore>)>,
        reply: mpsc::Sender<Result<i64, RecordsError>>,
    },
    Sync(mpsc::Sender<()>),
    /// The recorder is dropped and no session is open on this side: close the database.
    Stop,
}

impl Op {
    /// Counted against the capacity (and dropped when it is reached).
    fn bounded(&self) -> bool {
        matches!(self, Op::Frames { .. } | Op::Move { .. } | Op::Event { .. })
    }

    /// Records it holds: a frame, a move or an event is one each.
    fn records(&self) -> u64 {
        match self {
            Op::Frames { frames, .. } => frames.len() as u64,
            _ => 1,
        }
    }
}

#[derive(Default)]
struct Counters {
    queued: AtomicUsize,
    dropped: AtomicU64,
    written: AtomicU64,
    failed: AtomicU64,
    last_error: Mutex<Option<String>>,
}

struct Shared {
    /// Room for `capacity` bounded entries and [`CONTROL_ROOM`] more: a preallocated ring,
    /// so handing over allocates nothing the writer would free.
    tx: mpsc::SyncSender<Op>,
    capacity: usize,
    /// Frame buffers the writer has emptied, for the next batches (none allocated on the
    /// loop once the first few came back).
    spare: Mutex<mpsc::Receiver<Vec<(f64, Frame)>>>,
    /// Shared with the writer (which holds no sender: it ends when every sender is gone).
    n: Arc<Counters>,
    next_key: AtomicU64,
}

impl Shared {
    /// Queues a bounded record unless the queue is full; never waits.
    fn data(&self, op: Op) -> bool {
        let n = op.records();
        if self.n.queued.fetch_add(1, Ordering::AcqRel) >= self.capacity {
            self.n.queued.fetch_sub(1, Ordering::AcqRel);
            self.n.dropped.fetch_add(n, Ordering::Relaxed);
            return false;
        }
        if self.tx.try_send(op).is_err() {
            self.n.queued.fetch_sub(1, Ordering::AcqRel);
            self.n.dropped.fetch_add(n, Ordering::Relaxed);
            return false;
        }
        true
    }

    /// Queues a session's start or end, or a request: never dropped while the writer runs.
    /// It has [`CONTROL_ROOM`] places of its own; only with that many waiting (a writer
    /// stuck for as many sessions) would it wait for one.
    fn control(&self, op: Op) -> bool {
        match self.tx.try_send(op) {
            Ok(()) => true,
            Err(mpsc::TrySendError::Full(op)) => self.tx.send(op).is_ok(),
            Err(mpsc::TrySendError::Disconnected(_)) => false,
        }
    }

    /// An empty frame buffer: one the writer gave back, else a new one.
    fn buffer(&self) -> Vec<(f64, Frame)> {
        let back = self.spare.try_lock().ok().and_then(|r| r.try_recv().ok());
        back.unwrap_or_else(|| Vec::with_capacity(FRAME_BATCH))
    }
}

fn now() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64())
}

/// The records database and its writer thread.
pub struct Recorder {
    shared: Arc<Shared>,
    path: PathBuf,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Recorder {
    /// Opens (or creates) the database at `path` and starts its writer, with
    /// [`DEFAULT_CAPACITY`].
    pub fn open(path: &Path) -> Result<Recorder, OpenError> {
        Recorder::with_capacity(path, DEFAULT_CAPACITY)
    }

    /// As [`Recorder::open`], with `capacity` records queued at most.
    pub fn with_capacity(path: &Path, capacity: usize) -> Result<Recorder, OpenError> {
        let conn = schema::open(path)?;
        conn.busy_timeout(WRITE_LOCK_WAIT).map_err(|e| OpenError::from_sqlite(path, &e))?;
        let (tx, rx) = mpsc::sync_channel(capacity + CONTROL_ROOM);
        let (give_back, spare) = mpsc::sync_channel(SPARE_BUFFERS);
        let n = Arc::new(Counters::default());
        let shared = Arc::new(Shared {
            tx,
            capacity,
            spare: Mutex::new(spare),
            n: n.clone(),
            next_key: AtomicU64::new(1),
        });
        let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new(".")).to_path_buf();
        let stem = path.file_stem().map_or("records".into(), |s| s.to_string_lossy().into_owned());
        let w = Writer {
            conn,
            dir,
            logs: format!("{stem}-logs"),
            open: HashMap::new(),
            n,
            give_back,
            text: String::new(),
        };
        let thread = std::thread::Builder::new()
            .name("records-writer".into())
            .spawn(move || w.run(rx))
            .map_err(|e| OpenError {
                path: path.to_path_buf(),
                problem: schema::Problem::Unusable,
                detail: e.to_string(),
            })?;
        Ok(Recorder { shared, path: path.to_path_buf(), thread: Some(thread) })
    }

    /// The database file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Records queued at most.
    pub fn capacity(&self) -> usize {
        self.shared.capacity
    }

    /// The counters now.
    pub fn stats(&self) -> WriterStats {
        let n = &self.shared.n;
        WriterStats {
            queued: n.queued.load(Ordering::Acquire),
            dropped: n.dropped.load(Ordering::Relaxed),
            written: n.written.load(Ordering::Relaxed),
            failed: n.failed.load(Ordering::Relaxed),
            last_error: n.last_error.lock().unwrap_or_else(|e| e.into_inner()).clone(),
        }
    }

    /// Starts a session (its row is written by the writer; this does not wait). The
    /// trainee's name is checked here; the free texts are cut to their limits.
    pub fn begin(&self, mut info: SessionInfo) -> Result<Session, RecordsError> {
        info.trainee = text::trainee_name(&info.trainee).map_err(RecordsError::Trainee)?;
        info.cab = text::free_text(&info.cab);
        info.name = text::free_text(&info.name);
        if let Some(c) = &info.criteria {
            c.check().map_err(|(_, why)| RecordsError::Criteria(why.to_string()))?;
        }
        let key = self.shared.next_key.fetch_add(1, Ordering::Relaxed);
        if !self.shared.control(Op::Begin { key, info: Box::new(info), started: now() }) {
            return Err(RecordsError::Stopped);
        }
        Ok(Session {
            key,
            shared: self.shared.clone(),
            frames: Vec::with_capacity(FRAME_BATCH),
            dropped: 0,
            ended: false,
        })
    }

    /// Stores the expert's score distributions of `drill` flown with `assists` (sorted,
    /// comma-separated names), one entry per seed with its moves, replacing the earlier ones;
    /// waits for the writer and returns the set's id.
    pub fn store_norms(
        &self,
        drill: &str,
        assists: &str,
        runs: Vec<(u64, Vec<MoveScore>)>,
    ) -> Result<i64, RecordsError> {
        let (reply, rx) = mpsc::channel();
        let op = Op::Norms { drill: text::free_text(drill), assists: assists.into(), runs, reply };
        if !self.shared.control(op) {
            return Err(RecordsError::Stopped);
        }
        rx.recv().map_err(|_| RecordsError::Stopped)?
    }

    /// Waits until everything queued so far is written (not for a loop: it waits).
    pub fn flush(&self) {
        let (tx, rx) = mpsc::channel();
        if self.shared.control(Op::Sync(tx)) {
            let _ = rx.recv();
        }
    }
}

impl Drop for Recorder {
    /// Everything queued is written before the program goes on (and may exit); without a
    /// session still held, the database is closed too (its WAL checkpointed).
    fn drop(&mut self) {
        self.flush();
        if Arc::strong_count(&self.shared) == 1 && self.shared.control(Op::Stop) {
            if let Some(t) = self.thread.take() {
                let _ = t.join();
            }
        }
    }
}

/// One session being recorded, held by the loop that produces it. Every method returns at
/// once; a record that finds the queue full is dropped and counted.
pub struct Session {
    key: u64,
    shared: Arc<Shared>,
    frames: Vec<(f64, Frame)>,
    dropped: u64,
    ended: bool,
}

impl Session {
    /// One bus frame at bus time `t` \[s\], for the session's candump log (sent in batches of
    /// [`FRAME_BATCH`]).
    pub fn frame(&mut self, t: f64, f: &Frame) {
        self.frames.push((t, *f));
        if self.frames.len() >= FRAME_BATCH {
            self.send_frames();
        }
    }

    fn send_frames(&mut self) {
        if self.frames.is_empty() {
            return;
        }
        let n = self.frames.len() as u64;
        let frames = std::mem::replace(&mut self.frames, self.shared.buffer());
        if !self.shared.data(Op::Frames { key: self.key, frames }) {
            self.dropped += n;
        }
    }

    /// One `MoveScore` frame received at `t` and its decoded score (the mirror's).
    pub fn score(&mut self, t: f64, frame: &Frame, score: &MoveScore) -> bool {
        let ok = self.shared.data(Op::Move { key: self.key, t, frame: *frame, score: *score });
        self.dropped += u64::from(!ok);
        ok
    }

    /// One event at bus time `t`; `name` and `detail` are cut to the free-text limit.
    pub fn event(&mut self, t: f64, kind: EventKind, name: &str, detail: &str) -> bool {
        let op = Op::Event {
            key: self.key,
            t,
            kind,
            name: text::free_text(name),
            detail: text::free_text(detail),
        };
        let ok = self.shared.data(op);
        self.dropped += u64::from(!ok);
        ok
    }

    /// Records dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Ends the session: the frames still batched, then the end (never dropped); returns
    /// at once.
    pub fn end(mut self, end: SessionEnd) {
        self.finish(end);
    }

    fn finish(&mut self, end: SessionEnd) {
        if self.ended {
            return;
        }
        self.send_frames();
        self.ended = true;
        self.shared.control(Op::End { key: self.key, end, ended: now(), dropped: self.dropped });
    }
}

impl std::fmt::Debug for Session {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Session").field("key", &self.key).field("dropped", &self.dropped).finish()
    }
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder").field("path", &self.path).field("stats", &self.stats()).finish()
    }
}

impl Drop for Session {
    /// A session dropped without [`Session::end`] ends where it is, finished unknown.
    fn drop(&mut self) {
        let t = self.frames.last().map_or(f64::NAN, |f| f.0);
        self.finish(SessionEnd { sim_time: t, ..Default::default() });
    }
}

/// A session the writer has open.
struct Open {
    id: i64,
    criteria: Option<Criteria>,
    expected: Option<usize>,
    log: Option<BufWriter<File>>,
    moves: Vec<MoveScore>,
    last_t: f64,
}

struct Writer {
    conn: Connection,
    /// The database's directory (bus logs are named relative to it).
    dir: PathBuf,
    /// The bus logs' directory, relative to `dir`.
    logs: String,
    open: HashMap<u64, Open>,
    n: Arc<Counters>,
    /// Emptied frame buffers back to the loops (dropped here when they hold enough).
    give_back: mpsc::SyncSender<Vec<(f64, Frame)>>,
    /// The candump text of a batch.
    text: String,
}

impl Writer {
    fn run(mut self, rx: mpsc::Receiver<Op>) {
        while let Ok(first) = rx.recv() {
            let mut batch = vec![first];
            while batch.len() < MAX_BATCH {
                match rx.try_recv() {
                    Ok(op) => batch.push(op),
                    Err(_) => break,
                }
            }
            let bounded = batch.iter().filter(|o| o.bounded()).count();
            self.n.queued.fetch_sub(bounded, Ordering::AcqRel);
            let stop = batch.iter().any(|o| matches!(o, Op::Stop));
            self.batch(batch);
            if stop {
                break;
            }
        }
        // Every sender gone: what is still open stays open (ended unknown), as after a kill.
        for o in self.open.values_mut() {
            if let Some(l) = o.log.as_mut() {
                let _ = l.flush();
            }
        }
    }

    fn fail(&self, what: &str, e: impl std::fmt::Display) {
        self.n.failed.fetch_add(1, Ordering::Relaxed);
        let msg = format!("{what}: {e}");
        *self.n.last_error.lock().unwrap_or_else(|e| e.into_inner()) = Some(msg);
    }

    /// One transaction for the batch; the replies after its commit.
    fn batch(&mut self, batch: Vec<Op>) {
        let mut replies = Vec::new();
        let mut norms = Vec::new();
        if let Err(e) = self.conn.execute_batch("BEGIN") {
            self.fail("records: begin", e);
        }
        let mut done = 0u64;
        for op in batch {
            let n = op.records();
            match op {
                Op::Sync(r) => replies.push(r),
                Op::Stop => {}
                Op::Norms { drill, assists, runs, reply } => {
                    let r =
                        super::norms::store(&self.conn, &drill, &assists, &runs).map_err(RecordsError::from);
                    match &r {
                        Ok(_) => done += 1,
                        Err(e) => self.fail("records: norms", e),
                    }
                    norms.push((reply, r));
                }
                op => match self.apply(op) {
                    Ok(()) => done += n,
                    Err(e) => self.fail("records", e),
                },
            }
        }
        let committed = match self.conn.execute_batch("COMMIT") {
            Ok(()) => {
                self.n.written.fetch_add(done, Ordering::Relaxed);
                Ok(())
            }
            Err(e) => {
                let _ = self.conn.execute_batch("ROLLBACK");
                self.n.failed.fetch_add(done, Ordering::Relaxed);
                self.fail("records: commit", &e);
                Err(RecordsError::from(e))
            }
        };
        for (reply, r) in norms {
            let _ = reply.send(committed.clone().and(r));
        }
        for r in replies {
            let _ = r.send(());
        }
    }

    fn apply(&mut self, op: Op) -> Result<(), RecordsError> {
        match op {
            Op::Begin { key, info, started } => self.begin_session(key, *info, started),
            Op::Frames { key, frames } => self.log_frames(key, frames),
            Op::Move { key, t, frame, score } => self.store_move(key, t, &frame, score),
            Op::Event { key, t, kind, name, detail } => self.store_event(key, t, kind, &name, &detail),
            Op::End { key, end, ended, dropped } => self.end_session(key, end, ended, dropped),
            // Handled by `batch` (replies after the commit) and `run`.
            Op::Norms { .. } | Op::Sync(_) | Op::Stop => Ok(()),
        }
    }

    /// A session's row (and its trainee's, the first time), and its bus log file.
    fn begin_session(&mut self, key: u64, info: SessionInfo, started: f64) -> Result<(), RecordsError> {
        let e = RecordsError::from;
        let c = &self.conn;
        c.execute(
            "INSERT INTO trainees (name, created) VALUES (?1, ?2) ON CONFLICT(name) DO NOTHING",
            params![info.trainee, started],
        )
        .map_err(e)?;
        let trainee: i64 = c
            .query_row("SELECT id FROM trainees WHERE name = ?1", [&info.trainee], |r| r.get(0))
            .map_err(e)?;
        let criteria = info.criteria.as_ref().map(|c| serde_json::to_string(c).unwrap_or_default());
        let w = info.wind;
        c.execute(
            "INSERT INTO sessions (cab, trainee_id, kind, name, started, assists, wind_mean, wind_dir_deg,
             wind_gust, seed, criteria, expected_moves, scene)
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13)",
            params![
                info.cab,
                trainee,
                info.kind.as_str(),
                info.name,
                started,
                SessionInfo::assists_key(&info.assists),
                w.map(|w| w.mean),
                w.map(|w| w.dir_deg),
                w.map(|w| w.gust),
                info.seed.map(|s| s as i64),
                criteria,
                info.expected_moves.map(|n| n as i64),
                info.scene,
            ],
        )
        .map_err(e)?;
        let id = c.last_insert_rowid();
        let rel = format!("{}/session-{id}.log", self.logs);
        let log = std::fs::create_dir_all(self.dir.join(&self.logs))
            .and_then(|()| File::create(self.dir.join(&rel)))
            .map(BufWriter::new);
        let log = match log {
            Ok(l) => {
                c.execute("UPDATE sessions SET bus_log = ?1 WHERE id = ?2", params![rel, id]).map_err(e)?;
                Some(l)
            }
            Err(err) => {
                self.fail(&format!("records: bus log {rel}"), err);
                None
            }
        };
        let o = Open {
            id,
            criteria: info.criteria,
            expected: info.expected_moves,
            log,
            moves: Vec::new(),
            last_t: 0.0,
        };
        self.open.insert(key, o);
        Ok(())
    }

    /// Frames appended to the session's bus log; their buffer goes back to the loop.
    fn log_frames(&mut self, key: u64, mut frames: Vec<(f64, Frame)>) -> Result<(), RecordsError> {
        let r = match self.open.get_mut(&key) {
            None => Err(RecordsError::NotBegun("frames")),
            Some(o) => match (o.log.as_mut(), frames.last()) {
                (Some(l), Some(last)) => {
                    o.last_t = last.0;
                    self.text.clear();
                    for (t, f) in &frames {
                        push_line(&mut self.text, *t, LOG_IFACE, f);
                        self.text.push('\n');
                    }
                    l.write_all(self.text.as_bytes()).map_err(|err| RecordsError::BusLog(Arc::new(err)))
                }
                _ => Ok(()),
            },
        };
        frames.clear();
        // A loop that has enough spares lets this one go.
        let _ = self.give_back.try_send(frames);
        r
    }

    /// A move's row, judged against the session's criteria.
    fn store_move(&mut self, key: u64, t: f64, frame: &Frame, s: MoveScore) -> Result<(), RecordsError> {
        let e = RecordsError::from;
        let o = self.open.get_mut(&key).ok_or(RecordsError::NotBegun("a move"))?;
        o.moves.push(s);
        let n = o.moves.len() as i64;
        let (pass, failed) = match &o.criteria {
            Some(c) => {
                let f = c.judge(&s);
                let names: Vec<&str> = f.iter().map(|f| f.criterion).collect();
                (Some(f.is_empty()), Some(names.join(",")))
            }
            None => (None, None),
        };
        let [sway, positioning, soft_landing] = protocol::assist_flags(s.assists);
        self.conn
            .execute(
                "INSERT INTO moves (session_id, n, t, kind, cycle_time, max_swing, residual_swing,
                 landing_speed, align_error, attempts, collisions, hard_landing, sway, positioning,
                 soft_landing, frame, pass, failed)
                 VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, ?17, ?18)",
                params![
                    o.id,
                    n,
                    t,
                    if s.kind == MoveKind::Pick { "pick" } else { "place" },
                    f64::from(s.cycle_time),
                    f64::from(s.max_swing),
                    f64::from(s.residual_swing),
                    f64::from(s.landing_speed),
                    f64::from(s.align_error),
                    s.attempts,
                    s.collisions,
                    s.hard_landing,
                    sway,
                    positioning,
                    soft_landing,
                    frame.payload(),
                    pass,
                    failed,
                ],
            )
            .map_err(e)?;
        Ok(())
    }

    fn store_event(
        &mut self,
        key: u64,
        t: f64,
        kind: EventKind,
        name: &str,
        detail: &str,
    ) -> Result<(), RecordsError> {
        let e = RecordsError::from;
        let o = self.open.get(&key).ok_or(RecordsError::NotBegun("an event"))?;
        self.conn
            .execute(
                "INSERT INTO events (session_id, t, kind, name, detail) VALUES (?1, ?2, ?3, ?4, ?5)",
                params![o.id, t, kind.as_str(), name, detail],
            )
            .map_err(e)?;
        Ok(())
    }

    /// The session's end: its bus log synced before the row that says it is complete, the
    /// verdict, the exposure.
    fn end_session(
        &mut self,
        key: u64,
        end: SessionEnd,
        ended: f64,
        dropped: u64,
    ) -> Result<(), RecordsError> {
        let e = RecordsError::from;
        let mut o = self.open.remove(&key).ok_or(RecordsError::NotBegun("the end"))?;
        // The log on disk before the row that says the session is complete.
        if let Some(l) = o.log.take() {
            let synced = l.into_inner().map_err(|e| e.into_error()).and_then(|f| f.sync_all());
            if let Err(err) = synced {
                self.fail("records: bus log", err);
            }
        }
        let verdict = o.criteria.map(|c| Verdict::of(&c, &o.moves, o.expected, end.finished));
        let sim = if end.sim_time.is_finite() { end.sim_time } else { o.last_t };
        self.conn
            .execute(
                "UPDATE sessions SET ended = ?1, sim_time = ?2, finished = ?3, pass = ?4, failed = ?5,
                 dropped = ?6 WHERE id = ?7",
                params![
                    ended,
                    sim,
                    end.finished,
                    verdict.as_ref().map(|v| v.pass),
                    verdict.as_ref().map(|v| v.failed.join(",")),
                    dropped as i64,
                    o.id
                ],
            )
            .map_err(e)?;
        if let Some(x) = end.exposure {
            self.conn
                .execute(
                    "INSERT INTO exposure (session_id, t, rms, vdv, a8, crest) VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
                    params![o.id, x.t, x.rms, x.vdv, x.a8, x.crest],
                )
                .map_err(e)?;
        }
        Ok(())
    }
}
