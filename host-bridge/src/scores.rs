//! `host-bridge scores`: one table row per move from the cab's `MoveScore` frames (0x130),
//! and a total and a mean row.
//!
//! The frame is the firmware's score of one pick or place (`firmware::scoring`): cycle time,
//! maximum swing while airborne, residual swing at the last touchdown, the fastest touchdown
//! speed (hard landing above 0.5 m/s), alignment error at lock/unlock, touchdowns
//! (attempts) and collisions. A value at the top of its DBC range was saturated by the
//! sender (the true value is at least that; the cab sends "no target" as the top of the
//! alignment range), so it is printed with a leading `>=`, and so is a mean that includes one.

use std::fmt::Write as _;

use protocol::{CanMessage, DecodeError, MoveKind, MoveScore};

use crate::candump::{LineError, LogEntry};

/// One move: the frame's log line and time, and its decoded score.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MoveRow {
    /// 1-based line in the log (0 for frames not read from a file).
    pub line: usize,
    /// Time stamp of the frame \[s\].
    pub time: f64,
    /// The decoded frame.
    pub score: MoveScore,
}

/// A mean with whether one of its inputs was saturated (so the mean is a lower bound).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Mean {
    /// The mean (0 without moves).
    pub value: f64,
    /// Some input was at the top of its range.
    pub at_least: bool,
}

/// Totals and means over the moves.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Totals {
    /// Moves.
    pub moves: usize,
    /// Picks.
    pub picks: usize,
    /// Places.
    pub places: usize,
    /// Sum of cycle times \[s\].
    pub cycle_time: f64,
    /// Mean cycle time \[s\].
    pub mean_cycle_time: Mean,
    /// Mean of the maximum swings \[rad\].
    pub mean_max_swing: Mean,
    /// Mean residual swing \[rad\].
    pub mean_residual_swing: Mean,
    /// Mean landing speed [m/s].
    pub mean_landing_speed: Mean,
    /// Moves with a hard landing.
    pub hard_landings: usize,
    /// Mean alignment error \[m\].
    pub mean_align_error: Mean,
    /// Sum of attempts (touchdowns).
    pub attempts: u32,
    /// Sum of collisions.
    pub collisions: u32,
}

/// Top of a `MoveScore` signal's range (from the DBC).
fn range_max(field: &str) -> f64 {
    MoveScore::SIGNALS.iter().find(|s| s.field == field).map_or(f64::INFINITY, |s| s.max)
}

/// The value was saturated by the sender (within half a resolution step of the maximum).
fn saturated(field: &str, v: f32) -> bool {
    let s = MoveScore::SIGNALS.iter().find(|s| s.field == field);
    s.is_some_and(|s| f64::from(v) >= s.max - s.factor / 2.0)
}

fn mean(rows: &[MoveRow], field: &str, get: impl Fn(&MoveScore) -> f32) -> Mean {
    if rows.is_empty() {
        return Mean::default();
    }
    let sum: f64 = rows.iter().map(|r| f64::from(get(&r.score))).sum();
    Mean { value: sum / rows.len() as f64, at_least: rows.iter().any(|r| saturated(field, get(&r.score))) }
}

impl Totals {
    /// Totals of `rows`.
    pub fn of(rows: &[MoveRow]) -> Self {
        let picks = rows.iter().filter(|r| r.score.kind == MoveKind::Pick).count();
        Totals {
            moves: rows.len(),
            picks,
            places: rows.len() - picks,
            cycle_time: rows.iter().map(|r| f64::from(r.score.cycle_time)).sum(),
            mean_cycle_time: mean(rows, "cycle_time", |s| s.cycle_time),
            mean_max_swing: mean(rows, "max_swing", |s| s.max_swing),
            mean_residual_swing: mean(rows, "residual_swing", |s| s.residual_swing),
            mean_landing_speed: mean(rows, "landing_speed", |s| s.landing_speed),
            hard_landings: rows.iter().filter(|r| r.score.hard_landing).count(),
            mean_align_error: mean(rows, "align_error", |s| s.align_error),
            attempts: rows.iter().map(|r| u32::from(r.score.attempts)).sum(),
            collisions: rows.iter().map(|r| u32::from(r.score.collisions)).sum(),
        }
    }
}

/// Formats `v` with `prec` decimals, `>=` in front when `at_least`, right-aligned in `w`.
fn num(v: f64, prec: usize, at_least: bool, w: usize) -> String {
    let s = if at_least { format!(">={v:.prec$}") } else { format!("{v:.prec$}") };
    format!("{s:>w$}")
}

fn val(field: &str, v: f32, prec: usize, w: usize) -> String {
    num(f64::from(v), prec, saturated(field, v), w)
}

/// The table header (two lines, with a rule).
pub fn header() -> String {
    let h = format!(
        "{:>3}  {:<5}  {:>12}  {:>9}  {:>9}  {:>9}  {:>9}  {:>4}  {:>9}  {:>8}  {:>10}",
        "#",
        "kind",
        "time [s]",
        "cycle [s]",
        "max swing",
        "residual",
        "landing",
        "hard",
        "align",
        "attempts",
        "collisions"
    );
    let units = format!(
        "{:>3}  {:<5}  {:>12}  {:>9}  {:>9}  {:>9}  {:>9}  {:>4}  {:>9}  {:>8}  {:>10}",
        "", "", "", "", "[rad]", "[rad]", "[m/s]", "", "[m]", "", ""
    );
    format!("{h}\n{}", units.trim_end())
}

/// One row for move number `n` (1-based).
pub fn row(n: usize, r: &MoveRow) -> String {
    let s = &r.score;
    let kind = match s.kind {
        MoveKind::Pick => "pick",
        MoveKind::Place => "place",
    };
    format!(
        "{n:>3}  {kind:<5}  {:>12.3}  {}  {}  {}  {}  {:>4}  {}  {:>8}  {:>10}",
        r.time,
        val("cycle_time", s.cycle_time, 2, 9),
        val("max_swing", s.max_swing, 3, 9),
        val("residual_swing", s.residual_swing, 4, 9),
        val("landing_speed", s.landing_speed, 2, 9),
        if s.hard_landing { "HARD" } else { "-" },
        val("align_error", s.align_error, 3, 9),
        with_max("attempts", s.attempts),
        with_max("collisions", s.collisions),
    )
}

fn with_max(field: &str, n: u8) -> String {
    if f64::from(n) >= range_max(field) {
        format!(">={n}")
    } else {
        n.to_string()
    }
}

/// The total and mean rows.
pub fn totals_rows(t: &Totals) -> String {
    let total = format!(
        "{:>3}  {:<5}  {:>12}  {:>9.2}  {:>9}  {:>9}  {:>9}  {:>4}  {:>9}  {:>8}  {:>10}",
        t.moves,
        "total",
        format!("{} pk, {} pl", t.picks, t.places),
        t.cycle_time,
        "",
        "",
        "",
        t.hard_landings,
        "",
        t.attempts,
        t.collisions
    );
    let m = |x: Mean, p: usize| num(x.value, p, x.at_least, 9);
    let per = |n: u32| if t.moves == 0 { 0.0 } else { f64::from(n) / t.moves as f64 };
    let mean = format!(
        "{:>3}  {:<5}  {:>12}  {}  {}  {}  {}  {:>4}  {}  {:>8.2}  {:>10.2}",
        "",
        "mean",
        "",
        m(t.mean_cycle_time, 2),
        m(t.mean_max_swing, 3),
        m(t.mean_residual_swing, 4),
        m(t.mean_landing_speed, 2),
        "",
        m(t.mean_align_error, 3),
        per(t.attempts),
        per(t.collisions)
    );
    format!("{total}\n{mean}")
}

/// The whole table: header, one row per move, total and mean rows.
pub fn table(rows: &[MoveRow]) -> String {
    let mut out = header();
    out.push('\n');
    for (i, r) in rows.iter().enumerate() {
        let _ = writeln!(out, "{}", row(i + 1, r));
    }
    let width = header().lines().next().map_or(0, str::len);
    let _ = writeln!(out, "{}", "-".repeat(width));
    let _ = writeln!(out, "{}", totals_rows(&Totals::of(rows)));
    out
}

/// The moves of a log and its problems.
pub struct Scores {
    /// Decoded `MoveScore` frames in log order.
    pub rows: Vec<MoveRow>,
    /// Malformed lines, bad timestamps and `MoveScore` frames that did not decode, by line.
    pub problems: Vec<LineError>,
}

/// Collects the `MoveScore` frames of a parsed log. Other frames are skipped (`decode`
/// checks those); malformed lines and undecodable `MoveScore` frames are problems.
pub fn collect(entries: &[(usize, LogEntry)], parse_errors: &[LineError]) -> Scores {
    let mut problems = parse_errors.to_vec();
    let mut rows = Vec::new();
    for (line, e) in entries {
        match score_row(*line, e) {
            Some(Ok(r)) => rows.push(r),
            Some(Err(p)) => problems.push(p),
            None => {}
        }
    }
    problems.sort_by_key(|p| p.line);
    Scores { rows, problems }
}

/// The score row of entry `e` (at `line`): `None` for any frame but a `MoveScore`, the
/// problem of one that does not decode.
pub fn score_row(line: usize, e: &LogEntry) -> Option<Result<MoveRow, LineError>> {
    if e.frame.id != MoveScore::ID {
        return None;
    }
    Some(match MoveScore::decode(&e.frame) {
        Ok(score) => Ok(MoveRow { line, time: e.time, score }),
        Err(err) => {
            let col = if matches!(err, DecodeError::WrongLength { .. }) { e.data_col() } else { e.frame_col };
            Err(LineError { line, col, msg: format!("MoveScore: {err}") })
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sc(kind: MoveKind, cycle: f32, attempts: u8) -> MoveScore {
        MoveScore {
            cycle_time: cycle,
            max_swing: 0.05,
            residual_swing: 0.01,
            landing_speed: 0.3,
            align_error: 0.02,
            attempts,
            collisions: 0,
            kind,
            hard_landing: false,
            ..MoveScore::default()
        }
    }

    #[test]
    fn totals_and_saturation_marks() {
        let mut rows: Vec<MoveRow> = [sc(MoveKind::Pick, 10.0, 1), sc(MoveKind::Place, 30.0, 3)]
            .iter()
            .enumerate()
            .map(|(i, s)| MoveRow { line: i + 1, time: i as f64, score: *s })
            .collect();
        rows[1].score.align_error = 0.255; // "no target" / saturated
        rows[1].score.hard_landing = true;
        let t = Totals::of(&rows);
        assert_eq!((t.moves, t.picks, t.places, t.hard_landings, t.attempts), (2, 1, 1, 1, 4));
        assert!((t.cycle_time - 40.0).abs() < 1e-4);
        assert!((t.mean_cycle_time.value - 20.0).abs() < 1e-4 && !t.mean_cycle_time.at_least);
        assert!(t.mean_align_error.at_least);
        assert!(row(2, &rows[1]).contains(">=0.255"));
        assert!(row(2, &rows[1]).contains("HARD"));
        assert!(totals_rows(&t).contains(">=0.13"), "{}", totals_rows(&t));
        assert_eq!(Totals::of(&[]).mean_cycle_time.value, 0.0);
    }
}
