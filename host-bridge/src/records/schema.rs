//! The tables, their versions and migrations, and opening a database: a clear error for one
//! that is locked, read-only, damaged, another program's or from a newer schema.
//!
//! The schema's version is SQLite's `user_version`; `MIGRATIONS[i]` takes version `i` to
//! `i + 1`, all pending ones in one transaction. `application_id` marks the file as ours.
//! WAL journal, `synchronous = NORMAL`: a killed process loses at most the transaction it
//! was writing, never an earlier one.

use rusqlite::{Connection, ErrorCode, OpenFlags, MAIN_DB};
use std::fmt;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// `PRAGMA application_id` of a records database ("CRTR").
pub const APPLICATION_ID: i32 = 0x4352_5452;

/// The schema version this program writes; a database with a higher one is refused.
pub const SCHEMA_VERSION: i32 = 1;

/// How long opening waits for another program's write lock.
pub const LOCK_WAIT: Duration = Duration::from_millis(1500);

/// `MIGRATIONS[i]` takes the schema from version `i` to `i + 1`.
const MIGRATIONS: [&str; SCHEMA_VERSION as usize] = [V1];

/// Version 1. Times: `started`/`ended`/`created` are wall-clock seconds since the epoch
/// (UTC); `t` and `sim_time` are the bus's seconds since the session's first frame.
const V1: &str = "
CREATE TABLE trainees (
    id INTEGER PRIMARY KEY,
    name TEXT NOT NULL UNIQUE,
    created REAL NOT NULL
);
CREATE TABLE sessions (
    id INTEGER PRIMARY KEY,
    cab TEXT NOT NULL,
    trainee_id INTEGER NOT NULL REFERENCES trainees(id),
    kind TEXT NOT NULL CHECK (kind IN ('run', 'drill', 'scenario')),
    name TEXT NOT NULL,
    started REAL NOT NULL,
    ended REAL,
    sim_time REAL,
    assists TEXT NOT NULL,
    wind_mean REAL,
    wind_dir_deg REAL,
    wind_gust REAL,
    seed INTEGER,
    criteria TEXT,
    expected_moves INTEGER,
    finished INTEGER,
    pass INTEGER,
    failed TEXT,
    dropped INTEGER NOT NULL DEFAULT 0,
    bus_log TEXT,
    scene TEXT
);
CREATE INDEX sessions_by_trainee ON sessions(trainee_id, started);
CREATE TABLE moves (
    session_id INTEGER NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
    n INTEGER NOT NULL,
    t REAL NOT NULL,
    kind TEXT NOT NULL CHECK (kind IN ('pick', 'place')),
    cycle_time REAL NOT NULL,
    max_swing REAL NOT NULL,
    residual_swing REAL NOT NULL,
    landing_speed REAL NOT NULL,
    align_error REAL NOT NULL,
    attempts INTEGER NOT NULL,
    collisions INTEGER NOT NULL,
    hard_landing INTEGER NOT NULL,
    sway INTEGER NOT NULL,
    positioning INTEGER NOT NULL,
    soft_landing INTEGER NOT NULL,
    frame BLOB NOT NULL,
    pass INTEGER,
    failed TEXT,
    PRIMARY KEY (session_id, n)
);
CREATE TABLE events (
    session_id INTEGER NOT NULL REFERENCES sessions(id) ON DELETE CASCADE,
    t REAL NOT NULL,
    kind TEXT NOT NULL CHECK (kind IN ('fault', 'alarm', 'instructor', 'note')),
    name TEXT NOT NULL,
    detail TEXT NOT NULL DEFAULT ''
);
CREATE INDEX events_by_session ON events(session_id, t);
CREATE TABLE exposure (
    session_id INTEGER PRIMARY KEY REFERENCES sessions(id) ON DELETE CASCADE,
    t REAL NOT NULL,
    rms REAL NOT NULL,
    vdv REAL NOT NULL,
    a8 REAL NOT NULL,
    crest REAL NOT NULL
);
CREATE TABLE norms (
    id INTEGER PRIMARY KEY,
    drill TEXT NOT NULL,
    assists TEXT NOT NULL,
    runs INTEGER NOT NULL,
    created REAL NOT NULL
);
CREATE TABLE norm_values (
    norm_id INTEGER NOT NULL REFERENCES norms(id) ON DELETE CASCADE,
    seed INTEGER NOT NULL,
    n INTEGER NOT NULL,
    field TEXT NOT NULL,
    value REAL NOT NULL
);
CREATE INDEX norm_values_by_key ON norm_values(norm_id, n, field, value);
";

/// Why a database cannot be used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Problem {
    /// Another program holds its write lock.
    Locked,
    /// No write permission (file, directory or file system).
    ReadOnly,
    /// Not an SQLite file, or damaged.
    Corrupt,
    /// An SQLite database of another program.
    NotOurs,
    /// Written by a newer version of this program.
    Newer,
    /// Cannot be opened or created (no such directory, not a regular file, I/O).
    Unusable,
}

/// A database that cannot be used, with what to do about it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OpenError {
    /// The file.
    pub path: PathBuf,
    /// What kind of problem.
    pub problem: Problem,
    /// The details (SQLite's message, the versions).
    pub detail: String,
}

impl fmt::Display for OpenError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = self.path.display();
        let d = &self.detail;
        match self.problem {
            Problem::Locked => write!(
                f,
                "{p}: the database is locked by another program ({d}); close that program or give another --db"
            ),
            Problem::ReadOnly => {
                write!(f, "{p}: the database cannot be written here ({d}); give a writable --db")
            }
            Problem::Corrupt => write!(
                f,
                "{p}: not a records database or damaged ({d}); keep it for inspection and give another --db"
            ),
            Problem::NotOurs => {
                write!(f, "{p}: the SQLite database of another program ({d}); give another --db")
            }
            Problem::Newer => write!(
                f,
                "{p}: written by a newer version of this program ({d}); use that version or give another --db"
            ),
            Problem::Unusable => write!(f, "{p}: cannot open the database ({d})"),
        }
    }
}

impl std::error::Error for OpenError {}

impl OpenError {
    fn new(path: &Path, problem: Problem, detail: impl Into<String>) -> OpenError {
        OpenError { path: path.to_path_buf(), problem, detail: detail.into() }
    }

    /// Classifies an SQLite error met while opening or migrating `path`.
    pub fn from_sqlite(path: &Path, e: &rusqlite::Error) -> OpenError {
        let problem = match e.sqlite_error_code() {
            Some(ErrorCode::DatabaseBusy | ErrorCode::DatabaseLocked) => Problem::Locked,
            Some(ErrorCode::ReadOnly | ErrorCode::PermissionDenied) => Problem::ReadOnly,
            Some(ErrorCode::NotADatabase | ErrorCode::DatabaseCorrupt) => Problem::Corrupt,
            // Opening a file that exists but cannot be opened for writing (its directory
            // read-only for the WAL's files) is a permission problem.
            Some(ErrorCode::CannotOpen) if path.is_file() => Problem::ReadOnly,
            _ => Problem::Unusable,
        };
        OpenError::new(path, problem, e.to_string())
    }
}

/// Opens (creating it if missing) the records database at `path` for writing, checks it is
/// ours, whole and not newer, and migrates it to [`SCHEMA_VERSION`].
pub fn open(path: &Path) -> Result<Connection, OpenError> {
    if let Ok(m) = std::fs::metadata(path) {
        if !m.is_file() {
            return Err(OpenError::new(path, Problem::Unusable, "not a regular file"));
        }
    }
    let sql = |e: rusqlite::Error| OpenError::from_sqlite(path, &e);
    let flags =
        OpenFlags::SQLITE_OPEN_READ_WRITE | OpenFlags::SQLITE_OPEN_CREATE | OpenFlags::SQLITE_OPEN_NO_MUTEX;
    let c = Connection::open_with_flags(path, flags).map_err(sql)?;
    c.busy_timeout(LOCK_WAIT).map_err(sql)?;
    // SQLite opens a file it may not write read-only without saying so.
    if c.is_readonly(MAIN_DB).map_err(sql)? {
        return Err(OpenError::new(path, Problem::ReadOnly, "no write permission on the file"));
    }
    check(path, &c)?;
    let mode: String = c.pragma_update_and_check(None, "journal_mode", "wal", |r| r.get(0)).map_err(sql)?;
    if !mode.eq_ignore_ascii_case("wal") {
        return Err(OpenError::new(path, Problem::Unusable, format!("journal mode {mode}, not WAL")));
    }
    c.pragma_update(None, "synchronous", "NORMAL").map_err(sql)?;
    c.pragma_update(None, "foreign_keys", true).map_err(sql)?;
    migrate(path, &c)?;
    Ok(c)
}

/// Opens an existing records database for reading (the station's queries), with the same
/// checks as [`open`] but no migration: a database of an older schema is refused too.
pub fn open_reader(path: &Path) -> Result<Connection, OpenError> {
    let sql = |e: rusqlite::Error| OpenError::from_sqlite(path, &e);
    let flags = OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX;
    let c = Connection::open_with_flags(path, flags).map_err(sql)?;
    c.busy_timeout(LOCK_WAIT).map_err(sql)?;
    let v = version(&c).map_err(sql)?;
    if v != SCHEMA_VERSION {
        return Err(OpenError::new(
            path,
            Problem::Newer,
            format!("schema version {v}, expected {SCHEMA_VERSION}"),
        ));
    }
    Ok(c)
}

fn version(c: &Connection) -> rusqlite::Result<i32> {
    c.pragma_query_value(None, "user_version", |r| r.get(0))
}

/// Ours (or empty), not newer, and whole.
fn check(path: &Path, c: &Connection) -> Result<(), OpenError> {
    let sql = |e: rusqlite::Error| OpenError::from_sqlite(path, &e);
    // The first read of the file: garbage fails here as "file is not a database".
    let app: i32 = c.pragma_query_value(None, "application_id", |r| r.get(0)).map_err(sql)?;
    let tables: i64 = c.query_row("SELECT count(*) FROM sqlite_master", [], |r| r.get(0)).map_err(sql)?;
    if app != APPLICATION_ID && !(app == 0 && tables == 0) {
        return Err(OpenError::new(
            path,
            Problem::NotOurs,
            format!("application_id {app:#x}, {tables} schema entries; a records database has {APPLICATION_ID:#x}"),
        ));
    }
    let v = version(c).map_err(sql)?;
    if v > SCHEMA_VERSION {
        return Err(OpenError::new(
            path,
            Problem::Newer,
            format!("schema version {v}; this program knows versions up to {SCHEMA_VERSION}"),
        ));
    }
    let verdict: String = c.query_row("PRAGMA quick_check", [], |r| r.get(0)).map_err(sql)?;
    if verdict != "ok" {
        return Err(OpenError::new(path, Problem::Corrupt, format!("quick_check: {verdict}")));
    }
    Ok(())
}

/// Applies the pending migrations in one transaction (under the write lock, so two
/// programs opening a new file do not both migrate it).
fn migrate(path: &Path, c: &Connection) -> Result<(), OpenError> {
    let sql = |e: rusqlite::Error| OpenError::from_sqlite(path, &e);
    c.execute_batch("BEGIN IMMEDIATE").map_err(sql)?;
    let r = (|| {
        let from = version(c)?;
        for (i, m) in MIGRATIONS.iter().enumerate().skip(from.max(0) as usize) {
            c.execute_batch(m)?;
            c.pragma_update(None, "user_version", i as i32 + 1)?;
        }
        c.pragma_update(None, "application_id", APPLICATION_ID)?;
        Ok(())
    })();
    match r {
        Ok(()) => c.execute_batch("COMMIT").map_err(sql),
        Err(e) => {
            let _ = c.execute_batch("ROLLBACK");
            Err(sql(e))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("records-schema-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d.join("t.sqlite")
    }

    #[test]
    fn a_new_file_gets_the_schema_in_wal_mode_and_reopens() {
        let p = tmp("new");
        let c = open(&p).unwrap();
        assert_eq!(version(&c).unwrap(), SCHEMA_VERSION);
        let mode: String = c.pragma_query_value(None, "journal_mode", |r| r.get(0)).unwrap();
        assert_eq!(mode, "wal");
        c.execute("INSERT INTO trainees (name, created) VALUES ('a', 0)", []).unwrap();
        drop(c);
        let c = open(&p).unwrap();
        let n: i64 = c.query_row("SELECT count(*) FROM trainees", [], |r| r.get(0)).unwrap();
        assert_eq!(n, 1, "reopening keeps the rows and migrates nothing");
        assert!(open_reader(&p).is_ok());
    }

    #[test]
    fn newer_foreign_and_garbage_files_are_refused_with_the_reason() {
        let p = tmp("newer");
        open(&p).unwrap().pragma_update(None, "user_version", SCHEMA_VERSION + 1).unwrap();
        let e = open(&p).unwrap_err();
        assert_eq!(e.problem, Problem::Newer);
        assert!(e.to_string().contains("newer version") && e.to_string().contains("schema version 2"), "{e}");

        let p = tmp("foreign");
        Connection::open(&p).unwrap().execute_batch("CREATE TABLE x (y)").unwrap();
        let e = open(&p).unwrap_err();
        assert_eq!(e.problem, Problem::NotOurs, "{e}");

        let p = tmp("garbage");
        std::fs::write(&p, vec![0x5Au8; 8192]).unwrap();
        let e = open(&p).unwrap_err();
        assert_eq!(e.problem, Problem::Corrupt, "{e}");
        assert_eq!(std::fs::read(&p).unwrap(), vec![0x5Au8; 8192], "the file is left as it was");

        let d = tmp("dir");
        let e = open(d.parent().unwrap()).unwrap_err();
        assert_eq!(e.problem, Problem::Unusable, "{e}");
    }
}
