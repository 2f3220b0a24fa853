//! The records read back: trainees, their sessions with moves, events and exposure, a
//! move's percentile among the norms, and the CSV export of a trainee's moves.
//!
//! Every value of a move is the `MoveScore` value the cab sent (stored as the f32 the frame
//! decoded to, read back to the same f32), with the frame's bytes beside it.

use super::assess::Criteria;
use super::norms::{self, Norm};
use super::text::csv_cell;
use super::writer::WindSetting;
use protocol::{CanMessage, Frame, MoveKind, MoveScore};
use rusqlite::{params, Connection, OptionalExtension, Row};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Component, Path, PathBuf};

/// A trainee and how many sessions they have.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trainee {
    /// The name.
    pub name: String,
    /// Sessions stored.
    pub sessions: i64,
    /// Start of the latest session [s since the epoch].
    pub last: Option<f64>,
}

/// A move's figures as the cab's `MoveScore` frame gives them, the assists aside (a stored
/// move and a station's score message both carry them, flattened).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MoveFigures {
    /// `"pick"` or `"place"`.
    pub mv: &'static str,
    /// Cycle time \[s\].
    pub cycle_time: f32,
    /// Largest swing while airborne \[rad\].
    pub max_swing: f32,
    /// Swing at the last touchdown \[rad\].
    pub residual_swing: f32,
    /// Fastest touchdown [m/s].
    pub landing_speed: f32,
    /// Above 0.5 m/s.
    pub hard_landing: bool,
    /// Alignment error at lock/unlock \[m\].
    pub align_error: f32,
    /// Touchdowns.
    pub attempts: u8,
    /// Collisions.
    pub collisions: u8,
}

impl MoveFigures {
    /// The figures of `s`.
    pub fn of(s: &MoveScore) -> MoveFigures {
        MoveFigures {
            mv: match s.kind {
                MoveKind::Pick => "pick",
                MoveKind::Place => "place",
            },
            cycle_time: s.cycle_time,
            max_swing: s.max_swing,
            residual_swing: s.residual_swing,
            landing_speed: s.landing_speed,
            hard_landing: s.hard_landing,
            align_error: s.align_error,
            attempts: s.attempts,
            collisions: s.collisions,
        }
    }

    /// The figures as a `MoveScore`, with no assist on.
    pub fn score(&self) -> MoveScore {
        MoveScore {
            cycle_time: self.cycle_time,
            max_swing: self.max_swing,
            residual_swing: self.residual_swing,
            landing_speed: self.landing_speed,
            align_error: self.align_error,
            attempts: self.attempts,
            collisions: self.collisions,
            kind: if self.mv == "pick" { MoveKind::Pick } else { MoveKind::Place },
            hard_landing: self.hard_landing,
            ..MoveScore::default()
        }
    }
}

/// One move as stored.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MoveRow {
    /// 1-based number in the session.
    pub n: i64,
    /// Bus time the frame arrived \[s\].
    pub t: f64,
    /// What the cab measured.
    #[serde(flatten)]
    pub figures: MoveFigures,
    /// Sway control on during the move.
    pub sway: bool,
    /// Target positioning on.
    pub positioning: bool,
    /// Soft landing on.
    pub soft_landing: bool,
    /// The frame's data bytes, hex.
    pub frame: String,
    /// Met every criterion (none: the session has no criteria).
    pub pass: Option<bool>,
    /// The criteria failed.
    pub failed: Vec<String>,
    /// Each score's percentile among the expert's runs of the drill (with the same
    /// assists), where a norm is stored.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub percentile: Option<BTreeMap<&'static str, f64>>,
}

impl MoveRow {
    /// The score as a `MoveScore`.
    pub fn score(&self) -> MoveScore {
        MoveScore {
            assists: protocol::assist_bits([self.sway, self.positioning, self.soft_landing]),
            ..self.figures.score()
        }
    }

    /// The stored frame bytes as the `MoveScore` frame.
    pub fn frame(&self) -> Option<Frame> {
        let bytes: Vec<u8> = (0..self.frame.len() / 2)
            .map(|i| u8::from_str_radix(self.frame.get(2 * i..2 * i + 2)?, 16).ok())
            .collect::<Option<_>>()?;
        let mut f = Frame { id: MoveScore::ID, len: bytes.len().min(8) as u8, data: [0; 8] };
        f.data[..f.len as usize].copy_from_slice(&bytes[..f.len as usize]);
        Some(f)
    }
}

/// One event.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EventRow {
    /// Bus time \[s\].
    pub t: f64,
    /// `fault`, `alarm`, `instructor` or `note`.
    pub kind: String,
    /// What.
    pub name: String,
    /// More.
    pub detail: String,
}

/// The seat's whole-body vibration over a session.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ExposureRow {
    /// Exposure time \[s\].
    pub t: f64,
    /// Wk-weighted r.m.s. [m/s²].
    pub rms: f64,
    /// VDV [m/s^1.75].
    pub vdv: f64,
    /// A(8) [m/s²].
    pub a8: f64,
    /// Crest factor.
    pub crest: f64,
}

/// One session with its moves, events and exposure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SessionRow {
    /// The session's id.
    pub id: i64,
    /// The cab.
    pub cab: String,
    /// The trainee.
    pub trainee: String,
    /// `run`, `drill` or `scenario`.
    pub kind: String,
    /// The drill's or scenario's name, or the run's title.
    pub name: String,
    /// Start [s since the epoch] and as UTC text.
    pub started: f64,
    #[allow(missing_docs)]
    pub started_utc: String,
    /// End [s since the epoch]; none while open (or when its program was killed).
    pub ended: Option<f64>,
    /// Bus time of the last frame \[s\].
    pub sim_time: Option<f64>,
    /// Assists on at the start.
    pub assists: Vec<String>,
    /// Wind at the start.
    pub wind: Option<WindSetting>,
    /// The run's seed.
    pub seed: Option<i64>,
    /// The drill's criteria.
    pub criteria: Option<Criteria>,
    /// Moves the drill has.
    pub expected_moves: Option<i64>,
    /// The drill's every target done.
    pub finished: Option<bool>,
    /// Pass/fail (none without criteria or while open).
    pub pass: Option<bool>,
    /// The criteria failed.
    pub failed: Vec<String>,
    /// Records dropped because the writer's queue was full.
    pub dropped: i64,
    /// The bus log, relative to the database's directory.
    pub bus_log: Option<String>,
    /// What the station's scene drew of the run (JSON), for the replay.
    #[serde(skip)]
    pub scene: Option<String>,
    /// The seat's exposure.
    pub exposure: Option<ExposureRow>,
    /// Faults, alarms and instructor actions.
    pub events: Vec<EventRow>,
    /// The moves.
    pub moves: Vec<MoveRow>,
}

fn list(s: Option<String>) -> Vec<String> {
    s.unwrap_or_default().split(',').filter(|x| !x.is_empty()).map(str::to_string).collect()
}

/// Every trainee, by name.
pub fn trainees(c: &Connection) -> rusqlite::Result<Vec<Trainee>> {
    let mut q = c.prepare_cached(
        "SELECT t.name, count(s.id), max(s.started) FROM trainees t LEFT JOIN sessions s ON s.trainee_id = t.id
         GROUP BY t.id ORDER BY t.name",
    )?;
    let rows = q.query_map([], |r| Ok(Trainee { name: r.get(0)?, sessions: r.get(1)?, last: r.get(2)? }))?;
    rows.collect()
}

const SESSION_COLUMNS: &str = "s.id, s.cab, t.name, s.kind, s.name, s.started,
    strftime('%Y-%m-%dT%H:%M:%SZ', s.started, 'unixepoch'), s.ended, s.sim_time, s.assists, s.wind_mean,
    s.wind_dir_deg, s.wind_gust, s.seed, s.criteria, s.expected_moves, s.finished, s.pass, s.failed,
    s.dropped, s.bus_log, s.scene";

fn session_row(r: &Row) -> rusqlite::Result<SessionRow> {
    let wind =
        match (r.get::<_, Option<f32>>(10)?, r.get::<_, Option<f32>>(11)?, r.get::<_, Option<f32>>(12)?) {
            (Some(mean), Some(dir_deg), Some(gust)) => Some(WindSetting { mean, dir_deg, gust }),
            _ => None,
        };
    let criteria: Option<String> = r.get(14)?;
    Ok(SessionRow {
        id: r.get(0)?,
        cab: r.get(1)?,
        trainee: r.get(2)?,
        kind: r.get(3)?,
        name: r.get(4)?,
        started: r.get(5)?,
        started_utc: r.get::<_, Option<String>>(6)?.unwrap_or_default(),
        ended: r.get(7)?,
        sim_time: r.get(8)?,
        assists: list(r.get(9)?),
        wind,
        seed: r.get(13)?,
        criteria: criteria.and_then(|c| serde_json::from_str(&c).ok()),
        expected_moves: r.get(15)?,
        finished: r.get(16)?,
        pass: r.get(17)?,
        failed: list(r.get(18)?),
        dropped: r.get(19)?,
        bus_log: r.get(20)?,
        scene: r.get(21)?,
        exposure: None,
        events: Vec::new(),
        moves: Vec::new(),
    })
}

fn hex(b: &[u8]) -> String {
    b.iter().fold(String::new(), |mut s, x| {
        let _ = write!(s, "{x:02X}");
        s
    })
}

/// The session's moves, events, exposure and percentiles filled in.
fn fill(c: &Connection, s: &mut SessionRow) -> rusqlite::Result<()> {
    let norm: Option<Norm> =
        if s.kind == "drill" { norms::load(c, &s.name, &s.assists.join(","))? } else { None };
    let mut q = c.prepare_cached(
        "SELECT n, t, kind, cycle_time, max_swing, residual_swing, landing_speed, hard_landing, align_error,
         attempts, collisions, sway, positioning, soft_landing, frame, pass, failed
         FROM moves WHERE session_id = ?1 ORDER BY n",
    )?;
    let rows = q.query_map([s.id], |r| {
        let f32_of = |i| r.get::<_, f64>(i).map(|v| v as f32);
        Ok(MoveRow {
            n: r.get(0)?,
            t: r.get(1)?,
            figures: MoveFigures {
                mv: if r.get::<_, String>(2)? == "pick" { "pick" } else { "place" },
                cycle_time: f32_of(3)?,
                max_swing: f32_of(4)?,
                residual_swing: f32_of(5)?,
                landing_speed: f32_of(6)?,
                hard_landing: r.get(7)?,
                align_error: f32_of(8)?,
                attempts: r.get(9)?,
                collisions: r.get(10)?,
            },
            sway: r.get(11)?,
            positioning: r.get(12)?,
            soft_landing: r.get(13)?,
            frame: hex(&r.get::<_, Vec<u8>>(14)?),
            pass: r.get(15)?,
            failed: list(r.get(16)?),
            percentile: None,
        })
    })?;
    s.moves = rows.collect::<rusqlite::Result<_>>()?;
    if let Some(norm) = &norm {
        for m in &mut s.moves {
            let score = m.score();
            let p: BTreeMap<&'static str, f64> = norms::FIELDS
                .iter()
                .filter_map(|f| Some((*f, norm.percentile(m.n, f, super::assess::field(&score, f)?)?)))
                .collect();
            m.percentile = (!p.is_empty()).then_some(p);
        }
    }
    let mut q =
        c.prepare_cached("SELECT t, kind, name, detail FROM events WHERE session_id = ?1 ORDER BY t, rowid")?;
    let rows = q.query_map([s.id], |r| {
        Ok(EventRow { t: r.get(0)?, kind: r.get(1)?, name: r.get(2)?, detail: r.get(3)? })
    })?;
    s.events = rows.collect::<rusqlite::Result<_>>()?;
    s.exposure = c
        .query_row("SELECT t, rms, vdv, a8, crest FROM exposure WHERE session_id = ?1", [s.id], |r| {
            Ok(ExposureRow { t: r.get(0)?, rms: r.get(1)?, vdv: r.get(2)?, a8: r.get(3)?, crest: r.get(4)? })
        })
        .optional()?;
    Ok(())
}

/// A trainee's sessions, oldest first, each with its moves; none for an unknown trainee.
pub fn sessions_of(c: &Connection, trainee: &str) -> rusqlite::Result<Option<Vec<SessionRow>>> {
    let known: Option<i64> =
        c.query_row("SELECT id FROM trainees WHERE name = ?1", [trainee], |r| r.get(0)).optional()?;
    let Some(tid) = known else { return Ok(None) };
    let sql = format!(
        "SELECT {SESSION_COLUMNS} FROM sessions s JOIN trainees t ON t.id = s.trainee_id
         WHERE s.trainee_id = ?1 ORDER BY s.started, s.id"
    );
    let mut q = c.prepare(&sql)?;
    let mut out: Vec<SessionRow> = q.query_map([tid], session_row)?.collect::<rusqlite::Result<_>>()?;
    for s in &mut out {
        fill(c, s)?;
    }
    Ok(Some(out))
}

/// One session by id.
pub fn session(c: &Connection, id: i64) -> rusqlite::Result<Option<SessionRow>> {
    let sql = format!(
        "SELECT {SESSION_COLUMNS} FROM sessions s JOIN trainees t ON t.id = s.trainee_id WHERE s.id = ?1"
    );
    let mut s = c.query_row(&sql, params![id], session_row).optional()?;
    if let Some(s) = s.as_mut() {
        fill(c, s)?;
    }
    Ok(s)
}

/// The bus log `rel` of a session of the database at `db`: relative to its directory and
/// inside it (a row naming an absolute path or `..` is refused: the file is not trusted).
pub fn bus_log_path(db: &Path, rel: &str) -> Result<PathBuf, ReplayError> {
    let p = Path::new(rel);
    if rel.is_empty() || !p.components().all(|c| matches!(c, Component::Normal(_))) {
        return Err(ReplayError::LogPath(rel.into()));
    }
    let dir = db.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    Ok(dir.join(p))
}

/// The CSV columns of [`moves_csv`].
pub const CSV_COLUMNS: [&str; 23] = [
    "trainee",
    "session",
    "started_utc",
    "kind",
    "name",
    "assists",
    "move",
    "t",
    "mv",
    "cycle_time",
    "max_swing",
    "residual_swing",
    "landing_speed",
    "hard_landing",
    "align_error",
    "attempts",
    "collisions",
    "sway",
    "positioning",
    "soft_landing",
    "pass",
    "failed",
    "session_pass",
];

/// Every move of a trainee, one CSV row each (header [`CSV_COLUMNS`]); none for an unknown
/// trainee. Values as the cab sent them; text cells quoted and guarded against formulas.
pub fn moves_csv(c: &Connection, trainee: &str) -> rusqlite::Result<Option<String>> {
    let Some(sessions) = sessions_of(c, trainee)? else { return Ok(None) };
    let mut out = CSV_COLUMNS.join(",");
    out.push('\n');
    let b = |v: Option<bool>| v.map_or("", |p| if p { "1" } else { "0" });
    for s in &sessions {
        for m in &s.moves {
            let _ = writeln!(
                out,
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                csv_cell(&s.trainee),
                s.id,
                s.started_utc,
                s.kind,
                csv_cell(&s.name),
                csv_cell(&s.assists.join(" ")),
                m.n,
                m.t,
                m.figures.mv,
                m.figures.cycle_time,
                m.figures.max_swing,
                m.figures.residual_swing,
                m.figures.landing_speed,
                u8::from(m.figures.hard_landing),
                m.figures.align_error,
                m.figures.attempts,
                m.figures.collisions,
                u8::from(m.sway),
                u8::from(m.positioning),
                u8::from(m.soft_landing),
                b(m.pass),
                csv_cell(&m.failed.join(" ")),
                b(s.pass),
            );
        }
    }
    Ok(Some(out))
}

/// Why a stored session cannot be replayed.
#[derive(Debug)]
pub enum ReplayError {
    /// Reading the session failed.
    Sqlite {
        /// The session.
        id: i64,
        /// SQLite's error.
        source: rusqlite::Error,
    },
    /// No such session.
    NoSession(i64),
    /// The session kept no bus log.
    NoLog(i64),
    /// The row's bus log is not a path inside the database's directory.
    LogPath(String),
    /// The bus log is missing or malformed.
    Log {
        /// The session.
        id: i64,
        /// Why.
        source: crate::playback::PlaybackError,
    },
}

impl std::fmt::Display for ReplayError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Sqlite { id, source } => write!(f, "session {id}: {source}"),
            Self::NoSession(id) => write!(f, "no session {id}"),
            Self::NoLog(id) => write!(f, "session {id} kept no bus log"),
            Self::LogPath(rel) => {
                write!(f, "bus log {rel:?}: expected a path relative to the database's directory")
            }
            Self::Log { id, source } => write!(f, "session {id}: {source}"),
        }
    }
}

impl std::error::Error for ReplayError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Sqlite { source, .. } => Some(source),
            Self::Log { source, .. } => Some(source),
            Self::NoSession(_) | Self::NoLog(_) | Self::LogPath(_) => None,
        }
    }
}

/// A stored session ready to replay: its row and its bus log loaded; a clear reason when it
/// cannot be (no such session, no log kept, the log missing or malformed).
pub fn replay(
    db: &Path,
    c: &Connection,
    id: i64,
) -> Result<(SessionRow, crate::playback::Playback), ReplayError> {
    let s = session(c, id)
        .map_err(|source| ReplayError::Sqlite { id, source })?
        .ok_or(ReplayError::NoSession(id))?;
    let rel = s.bus_log.as_deref().ok_or(ReplayError::NoLog(id))?;
    let p = bus_log_path(db, rel)?;
    let play = crate::playback::Playback::open(&p).map_err(|source| ReplayError::Log { id, source })?;
    Ok((s, play))
}
