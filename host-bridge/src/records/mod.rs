//! Trainee records: every session kept in an SQLite database, graded and replayable.
//!
//! One thread writes ([`writer`]), so the 1 kHz loops never wait on the database; the
//! station and the tools read through their own connections ([`query`]). A session is its
//! rows (trainee, cab, run, moves as the cab sent them, events, the seat's exposure) and its
//! bus log, a candump file beside the database that replays through the same mirror as a
//! live bus. Tables and columns: host-bridge/README.md (Records).

pub mod assess;
pub mod live;
pub mod norms;
pub mod progress;
pub mod query;
pub mod schema;
pub mod text;
pub mod writer;

pub use assess::{Criteria, Verdict};
pub use schema::{OpenError, Problem};
pub use writer::{
    EventKind, Recorder, RecordsError, Session, SessionEnd, SessionInfo, SessionKind, WindSetting,
    WriterStats,
};

/// The database the station uses when none is given: in the working directory.
pub const DEFAULT_DB: &str = "training.sqlite";
