//! Why the station refuses a command, or a clear faults + reset fails: its text is the
//! reply the client gets (the JSON `error`, the HTTP body).

use super::driver::DriverError;
use super::listen::MAX_BODY_BYTES;
use super::rate::{COMMANDS_PER_S, QUEUE_MAX};
use crate::instructor::SettingError;
use std::fmt;

/// A command refused (nothing changed), or a clear faults + reset that did not end Ready.
#[derive(Debug)]
pub enum CommandError {
    /// Not JSON, or not a command's keys and values.
    NotJson(serde_json::Error),
    /// JSON, but not an object.
    NotObject,
    /// `{"auth": …}` without a string.
    AuthNotText,
    /// `{"drive": …}` neither `take` nor `release`.
    DriveWord,
    /// Longer than [`MAX_BODY_BYTES`].
    TooLong,
    /// A page that has not sent the token.
    NeedToken,
    /// A page's token is not the station's.
    WrongToken,
    /// Over the client's rate.
    TooFast,
    /// The page's queue is full.
    QueueFull,
    /// A command for another cab.
    OtherCab {
        /// The cab named.
        asked: String,
        /// This station's cab.
        here: String,
    },
    /// A run given with other keys.
    RunNotAlone,
    /// The cab's side refused the run.
    Run(Box<dyn std::error::Error + Send + Sync>),
    /// A run where the cab is real.
    NoRunFiles,
    /// A clear given with other keys.
    ClearNotAlone,
    /// A clear given to [`super::Station::command`], which does not run sequences.
    ClearIsSequence,
    /// No key that does anything.
    Empty,
    /// Levers where the cab has its own master controllers.
    NoLevers,
    /// A lever outside -1..=1.
    Lever {
        /// Which.
        name: &'static str,
        /// Its value.
        value: f32,
    },
    /// This client may not move the levers now.
    Driver(DriverError),
    /// A wind direction outside -360..=360 °.
    WindDirection(f32),
    /// A setting the instructor frame cannot carry.
    Setting(SettingError),
    /// A clear faults + reset while one runs.
    ClearUnderWay,
    /// A clear faults + reset before the cab's first state.
    NoState,
    /// The injections' release was not echoed in time.
    ReleaseLate,
    /// The cab did not reach Ready.
    Still {
        /// The mode it stays in.
        mode: &'static str,
        /// What keeps it there ([`super::blockers`]; empty when nothing shows).
        blockers: Vec<String>,
    },
}

impl fmt::Display for CommandError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotJson(e) => write!(f, "not a station command: {e}"),
            Self::NotObject => f.write_str("not a station command: expected an object"),
            Self::AuthNotText => f.write_str("auth: expected the token as a string"),
            Self::DriveWord => f.write_str("drive: expected \"take\" or \"release\""),
            Self::TooLong => write!(f, "a command is at most {MAX_BODY_BYTES} bytes"),
            Self::NeedToken => f.write_str("commands need the station's token: send {\"auth\": TOKEN} first"),
            Self::WrongToken => f.write_str("wrong token"),
            Self::TooFast => write!(f, "too many commands: at most {COMMANDS_PER_S} a second"),
            Self::QueueFull => {
                write!(f, "too many commands: {QUEUE_MAX} waiting; at most {COMMANDS_PER_S} a second")
            }
            Self::OtherCab { asked, here } => write!(f, "cab {asked:?} is not served here (this is {here:?})"),
            Self::RunNotAlone => f.write_str("a run restarts the cab: give it alone, not with other keys"),
            Self::Run(why) => why.fmt(f),
            Self::NoRunFiles => f.write_str(super::NO_RUN_FILES),
            Self::ClearNotAlone => f.write_str("clear is a sequence: give it alone"),
            Self::ClearIsSequence => {
                f.write_str("clear is a sequence: give it alone (POST /api/command or the WebSocket)")
            }
            Self::Empty => f.write_str(
                "empty command; give one of freeze, reset, wind, inject, scenario, assists, levers, run, clear",
            ),
            Self::NoLevers => {
                f.write_str("levers come from the cab's own master controllers here (sitl serve only)")
            }
            Self::Lever { name, value } => write!(f, "levers.{name} {value} outside -1..=1"),
            Self::Driver(e) => e.fmt(f),
            Self::WindDirection(d) => write!(f, "wind.dir_deg {d} outside -360..=360"),
            Self::Setting(e) => e.fmt(f),
            Self::ClearUnderWay => f.write_str("a clear faults + reset is already under way"),
            Self::NoState => f.write_str("no state from the cab yet"),
            Self::ReleaseLate => f.write_str("the release of the injections did not reach the bus within 2 s"),
            Self::Still { mode, blockers } if blockers.is_empty() => {
                write!(f, "still {mode}: the cab refused the reset")
            }
            Self::Still { mode, blockers } => write!(f, "still {mode}: {}", blockers.join("; ")),
        }
    }
}

impl std::error::Error for CommandError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::NotJson(e) => Some(e),
            Self::Driver(e) => Some(e),
            Self::Setting(e) => Some(e),
            Self::Run(e) => Some(&**e),
            _ => None,
        }
    }
}

impl From<DriverError> for CommandError {
    fn from(e: DriverError) -> Self {
        Self::Driver(e)
    }
}

impl From<SettingError> for CommandError {
    fn from(e: SettingError) -> Self {
        Self::Setting(e)
    }
}
