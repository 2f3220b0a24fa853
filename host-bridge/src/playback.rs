//! Playback of a recorded bus log through the state mirror, as if the bus were live: the
//! states and scores a station shows, from any point of the log (seek back and forth), for a
//! debrief's replay. Nothing is sent anywhere: a playback has no bus.
//!
//! Seeking back restarts from the latest checkpoint (the mirror and the scores, kept every
//! [`CHECKPOINT_S`] of log time as they are passed), so a seek costs at most that much
//! decoding.

use crate::bridge::{Mirror, VisualState};
use crate::candump::read_log;
use crate::files::{open_input, InputError, Location};
use crate::wbv::{Exposure, ExposureSummary};
use protocol::{CtrlStatus, Frame, Msg};
use std::fmt;
use std::io::BufReader;
use std::path::{Path, PathBuf};

/// Why a log cannot be played.
#[derive(Debug)]
pub enum PlaybackError {
    /// Not a regular file, or not readable.
    Input(InputError),
    /// Malformed lines or bad timestamps: the first one's place and problem, and how many.
    BadLines {
        /// The first bad line's place.
        at: Location,
        /// Its problem.
        message: String,
        /// Bad lines in all.
        count: usize,
    },
    /// More than [`MAX_FRAMES`] frames.
    TooLong {
        /// The log.
        path: PathBuf,
        /// Its frames.
        frames: usize,
    },
}

impl fmt::Display for PlaybackError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Input(e) => e.fmt(f),
            Self::BadLines { at, message, count } => {
                write!(f, "{at}: {message} ({count} bad lines; nothing played)")
            }
            Self::TooLong { path, frames } => {
                write!(f, "{}: {frames} frames; at most {MAX_FRAMES} are played", path.display())
            }
        }
    }
}

impl std::error::Error for PlaybackError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Input(e) => Some(e),
            _ => None,
        }
    }
}

/// A seek or speed a playback cannot take.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TimelineError {
    /// A seek to NaN or an infinite time.
    Seek(f64),
    /// A speed outside [`SPEEDS`].
    Speed(f64),
}

impl fmt::Display for TimelineError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Seek(t) => write!(f, "seek to {t}: expected a log time in seconds"),
            Self::Speed(s) => write!(f, "speed {s}: expected {} to {}", SPEEDS.start(), SPEEDS.end()),
        }
    }
}

impl std::error::Error for TimelineError {}

/// Log time between checkpoints \[s\].
pub const CHECKPOINT_S: f64 = 5.0;
/// Frames a playback holds at most (about two and a half hours of a cab's bus).
pub const MAX_FRAMES: usize = 8_000_000;

/// What a playback step produced, in log order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Played {
    /// A state snapshot, as the mirror emits it live.
    State(VisualState),
    /// A `MoveScore` frame at its log time, with the frame.
    Score(f64, protocol::MoveScore, Frame),
}

#[derive(Clone)]
struct Checkpoint {
    pos: usize,
    mirror: Mirror,
    scores: usize,
    seat: Exposure,
    latest: Option<VisualState>,
}

/// A bus log being played.
pub struct Playback {
    frames: Vec<(f64, Frame)>,
    pos: usize,
    mirror: Mirror,
    scores: Vec<(f64, protocol::MoveScore, Frame)>,
    /// The seat's exposure estimated from the states' cue acceleration (100 Hz), as
    /// `host-bridge serve` does live.
    seat: Exposure,
    latest: Option<VisualState>,
    checkpoints: Vec<Checkpoint>,
}

impl std::fmt::Debug for Playback {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Playback").field("frames", &self.frames.len()).field("pos", &self.pos).finish()
    }
}

impl Playback {
    /// Reads a candump `-L` log; a log with malformed lines or bad timestamps is refused
    /// (its timing cannot be trusted), with the first problem's place.
    pub fn open(path: &Path) -> Result<Playback, PlaybackError> {
        let f = open_input(path, "a candump -L log file").map_err(PlaybackError::Input)?;
        let (entries, errors) = read_log(BufReader::new(f));
        if let Some(e) = errors.first() {
            return Err(PlaybackError::BadLines {
                at: Location { path: path.to_path_buf(), line: e.line, col: e.col },
                message: e.msg.clone(),
                count: errors.len(),
            });
        }
        if entries.len() > MAX_FRAMES {
            return Err(PlaybackError::TooLong { path: path.to_path_buf(), frames: entries.len() });
        }
        Ok(Playback::new(entries.into_iter().map(|(_, e)| (e.time, e.frame)).collect()))
    }

    /// Frames at their times (non-decreasing).
    pub fn new(frames: Vec<(f64, Frame)>) -> Playback {
        let mut p = Playback {
            frames,
            pos: 0,
            mirror: Mirror::new(),
            scores: Vec::new(),
            seat: Exposure::new(100.0),
            latest: None,
            checkpoints: Vec::new(),
        };
        p.checkpoints.push(p.checkpoint());
        p
    }

    fn checkpoint(&self) -> Checkpoint {
        Checkpoint {
            pos: self.pos,
            mirror: self.mirror.clone(),
            scores: self.scores.len(),
            seat: self.seat.clone(),
            latest: self.latest,
        }
    }

    /// Log time of the first and the last frame \[s\] (0, 0 for an empty log).
    pub fn span(&self) -> (f64, f64) {
        (self.frames.first().map_or(0.0, |f| f.0), self.frames.last().map_or(0.0, |f| f.0))
    }

    /// Log time played up to \[s\]: that of the last frame fed.
    pub fn position(&self) -> f64 {
        self.time_at(self.pos)
    }

    /// Log time of the last frame before `pos` (the first frame's for 0).
    fn time_at(&self, pos: usize) -> f64 {
        match pos {
            0 => self.span().0,
            p => self.frames[p - 1].0,
        }
    }

    /// Every frame played.
    pub fn at_end(&self) -> bool {
        self.pos >= self.frames.len()
    }

    /// Feeds the frames up to log time `to` through the mirror, handing each state and
    /// score to `out` in order.
    pub fn advance(&mut self, to: f64, mut out: impl FnMut(Played)) {
        while let Some(&(t, f)) = self.frames.get(self.pos) {
            if t > to {
                break;
            }
            self.pos += 1;
            let (msg, snap) = self.mirror.on_frame(t, &f);
            if let Ok(Msg::MoveScore(s)) = msg {
                self.scores.push((t, s, f));
                out(Played::Score(t, s, f));
            }
            if let Some(v) = snap {
                self.seat.push(f64::from(v.cue_acc));
                self.latest = Some(v);
                out(Played::State(v));
            }
            let last = self.checkpoints.last().map_or(0, |c| c.pos);
            if t - self.time_at(last) >= CHECKPOINT_S {
                let c = self.checkpoint();
                self.checkpoints.push(c);
            }
        }
    }

    /// Goes to log time `to` without handing anything out: back from the latest checkpoint
    /// before it, forward by playing; [`Playback::latest`] and [`Playback::scores`] are then
    /// what a live station would show at `to`.
    pub fn seek(&mut self, to: f64) {
        if to < self.position() {
            let i =
                self.checkpoints.iter().rposition(|c| c.pos == 0 || self.time_at(c.pos) <= to).unwrap_or(0);
            let c = self.checkpoints[i].clone();
            self.checkpoints.truncate(i + 1);
            self.pos = c.pos;
            self.mirror = c.mirror;
            self.scores.truncate(c.scores);
            self.seat = c.seat;
            self.latest = c.latest;
        }
        self.advance(to, |_| {});
    }

    /// The latest state snapshot played.
    pub fn latest(&self) -> Option<VisualState> {
        self.latest
    }

    /// The latest `CtrlStatus` played.
    pub fn status(&self) -> Option<&CtrlStatus> {
        self.mirror.last_status()
    }

    /// The scores played so far, with their times and frames.
    pub fn scores(&self) -> &[(f64, protocol::MoveScore, Frame)] {
        &self.scores
    }

    /// The mirror (its counters: bus errors of the log).
    pub fn mirror(&self) -> &Mirror {
        &self.mirror
    }

    /// The seat's exposure so far, estimated from the cue acceleration.
    pub fn exposure(&self) -> ExposureSummary {
        self.seat.summary()
    }
}

/// Every `MoveScore` of a log, played through the mirror.
pub fn scores_of(path: &Path) -> Result<Vec<(f64, protocol::MoveScore, Frame)>, PlaybackError> {
    let mut p = Playback::open(path)?;
    p.advance(f64::INFINITY, |_| {});
    Ok(p.scores)
}

/// Slowest and fastest replay speeds.
pub const SPEEDS: std::ops::RangeInclusive<f64> = 1.0..=8.0;

/// A replay's timeline: the log time reached at a wall-clock time (seconds of any
/// monotonic clock), playing at a speed or paused, sought anywhere within the log's span.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Timeline {
    /// The log's first and last frame \[s\].
    pub start: f64,
    #[allow(missing_docs)]
    pub end: f64,
    /// Log time at `since` [s].
    at: f64,
    /// Wall time the play started from; none while paused.
    #[serde(skip)]
    since: Option<f64>,
    /// Log seconds per wall second.
    pub speed: f64,
}

impl Timeline {
    /// Paused at the start of `span` (from [`Playback::span`]), at 1×.
    pub fn new(span: (f64, f64)) -> Timeline {
        Timeline { start: span.0, end: span.1.max(span.0), at: span.0, since: None, speed: 1.0 }
    }

    /// The log time at wall time `now`, within the span.
    pub fn position(&self, now: f64) -> f64 {
        let t = match self.since {
            Some(s) => self.at + (now - s).max(0.0) * self.speed,
            None => self.at,
        };
        t.clamp(self.start, self.end)
    }

    /// Playing (and not yet at the end) at `now`.
    pub fn playing(&self, now: f64) -> bool {
        self.since.is_some() && self.position(now) < self.end
    }

    /// Plays from where it is (from the start again once at the end).
    pub fn play(&mut self, now: f64) {
        let p = self.position(now);
        self.at = if p >= self.end { self.start } else { p };
        self.since = Some(now);
    }

    /// Pauses where it is.
    pub fn pause(&mut self, now: f64) {
        self.at = self.position(now);
        self.since = None;
    }

    /// Goes to log time `t` (clamped to the span), playing on if it was.
    pub fn seek(&mut self, t: f64, now: f64) -> Result<(), TimelineError> {
        if !t.is_finite() {
            return Err(TimelineError::Seek(t));
        }
        self.at = t.clamp(self.start, self.end);
        if self.since.is_some() {
            self.since = Some(now);
        }
        Ok(())
    }

    /// Sets the speed (1 to 8), from where it is.
    pub fn set_speed(&mut self, speed: f64, now: f64) -> Result<(), TimelineError> {
        if !SPEEDS.contains(&speed) {
            return Err(TimelineError::Speed(speed));
        }
        self.at = self.position(now);
        if self.since.is_some() {
            self.since = Some(now);
        }
        self.speed = speed;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bridge::cycle_frames;
    use protocol::{CanMessage, MoveKind, MoveScore};

    fn log(seconds: u32) -> Vec<(f64, Frame)> {
        let mut v = Vec::new();
        for c in 0..seconds * 100 {
            let t = f64::from(c) * 0.01;
            for f in cycle_frames((c % 16) as u8, t as f32) {
                v.push((t, f));
            }
            if c % 500 == 250 {
                let s = MoveScore {
                    kind: MoveKind::Place,
                    cycle_time: t as f32,
                    attempts: 1,
                    ..Default::default()
                };
                v.push((t, s.encode()));
            }
        }
        v
    }

    #[test]
    fn playing_to_a_time_gives_the_states_and_scores_up_to_it() {
        let mut p = Playback::new(log(20));
        let (mut states, mut scores) = (0, 0);
        p.advance(10.0, |x| match x {
            Played::State(_) => states += 1,
            Played::Score(..) => scores += 1,
        });
        assert_eq!(states, 1001, "a state every 10 ms from 0 to 10 s inclusive");
        assert_eq!(scores, 2, "the scores at 2.5 and 7.5 s");
        assert_eq!(p.position(), 10.0);
        assert!((p.latest().unwrap().trolley_x - 30.0).abs() < 1e-3);
    }

    #[test]
    fn the_timeline_plays_pauses_seeks_and_changes_speed_within_the_span() {
        let mut t = Timeline::new((10.0, 70.0));
        assert_eq!((t.position(5.0), t.playing(5.0)), (10.0, false), "paused at the start");
        t.play(100.0);
        assert_eq!(t.position(102.0), 12.0);
        t.set_speed(4.0, 102.0).unwrap();
        assert_eq!(t.position(103.0), 16.0);
        t.pause(103.0);
        assert_eq!(t.position(200.0), 16.0);
        t.seek(60.0, 200.0).unwrap();
        t.play(200.0);
        assert_eq!((t.position(202.0), t.playing(202.0)), (68.0, true));
        assert_eq!((t.position(300.0), t.playing(300.0)), (70.0, false), "stops at the end");
        t.play(300.0);
        assert_eq!(t.position(300.0), 10.0, "play at the end starts again");
        assert_eq!(t.set_speed(9.0, 0.0), Err(TimelineError::Speed(9.0)));
        assert_eq!(t.set_speed(0.5, 0.0), Err(TimelineError::Speed(0.5)));
        assert!(matches!(t.seek(f64::NAN, 0.0), Err(TimelineError::Seek(v)) if v.is_nan()));
        t.seek(-5.0, 301.0).unwrap();
        assert_eq!(t.position(301.0), 10.0);
    }

    #[test]
    fn a_seek_back_or_forward_ends_where_playing_there_would() {
        let mut straight = Playback::new(log(30));
        straight.advance(12.34, |_| {});
        let mut p = Playback::new(log(30));
        p.advance(25.0, |_| {});
        p.seek(12.34);
        assert_eq!(p.latest(), straight.latest());
        assert_eq!(p.scores(), straight.scores());
        assert_eq!(p.exposure(), straight.exposure());
        assert_eq!(p.mirror().stats, straight.mirror().stats);
        p.seek(0.0);
        assert_eq!(p.scores().len(), 0);
        p.seek(29.0);
        straight.advance(29.0, |_| {});
        assert_eq!((p.latest(), p.scores().len()), (straight.latest(), straight.scores().len()));
        assert_eq!(p.scores().len(), 6);
    }
}
