//! `host-bridge decode`: a readable table of a recording.

use std::fmt::Write as _;

use protocol::{DecodeError, Msg, SignalValue};

use crate::bridge::{FrameIssue, Mirror};
use crate::candump::{LineError, LogEntry};
use crate::range;

/// Marks a value outside its DBC range in the table.
pub const RANGE_MARK: &str = "!range";

/// The problems of one frame as the mirror saw it: why it was not used, or each value
/// outside its DBC range. The column is the frame's ID for ID problems, else its data.
pub fn frame_problems(line: usize, e: &LogEntry, r: &Result<Msg, FrameIssue>) -> Vec<LineError> {
    let at = |col: usize, msg: String| LineError { line, col, msg };
    match r {
        Ok(msg) => range::violations(msg)
            .into_iter()
            .map(|(i, v)| at(e.data_col(), range::describe(msg, i, v)))
            .collect(),
        Err(issue @ FrameIssue::Decode(DecodeError::UnknownId(_) | DecodeError::WrongId { .. })) => {
            vec![at(e.frame_col, issue.to_string())]
        }
        Err(issue) => vec![at(e.data_col(), issue.to_string())],
    }
}

/// Formats one signal value with its unit.
pub fn fmt_value(v: SignalValue, unit: &str) -> String {
    let s = match v {
        SignalValue::Float(x) => format!("{x:.4}"),
        SignalValue::Uint(x) => format!("{x}"),
        SignalValue::Bool(b) => format!("{}", u8::from(b)),
        SignalValue::Enum { name, .. } => name.to_string(),
    };
    if unit.is_empty() {
        s
    } else {
        format!("{s} {unit}")
    }
}

/// Result of decoding a log: the table text and the problems (each with its line number).
pub struct Decoded {
    /// Table, one row per frame.
    pub table: String,
    /// Problems, by line: malformed lines, bad timestamps, frames that did not decode and
    /// values outside their DBC range.
    pub problems: Vec<LineError>,
    /// Counters of the mirror that saw every frame.
    pub mirror: Mirror,
}

/// Decodes parsed entries (with their line numbers) plus the parse errors of the bad lines.
pub fn decode_log(entries: &[(usize, LogEntry)], parse_errors: &[LineError]) -> Decoded {
    let mut table = String::new();
    let mut problems = parse_errors.to_vec();
    let mut d = Decoder::new();
    table.push_str(&Decoder::header());
    for (line, e) in entries {
        table.push_str(&d.row(*line, e, &mut |p| problems.push(p)));
    }
    problems.sort_by_key(|p| p.line);
    table.push_str(&d.summary(parse_errors.len()));
    Decoded { table, problems, mirror: d.mirror }
}

/// The table made a row at a time, so a log of any length is decoded in constant memory.
pub struct Decoder {
    /// The mirror that saw every frame so far.
    pub mirror: Mirror,
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Decoder {
    /// Before the first frame.
    pub fn new() -> Self {
        Self { mirror: Mirror::new() }
    }

    /// The table's header line.
    pub fn header() -> String {
        format!("{:>12}  {:>5}  {:<14} signals\n", "time [s]", "ID", "message")
    }

    /// The row of entry `e` (at `line`); its problems go to `problem`.
    pub fn row(&mut self, line: usize, e: &LogEntry, problem: &mut impl FnMut(LineError)) -> String {
        let (r, _) = self.mirror.on_frame(e.time, &e.frame);
        frame_problems(line, e, &r).into_iter().for_each(&mut *problem);
        match r {
            Ok(msg) => {
                let mut sigs = Vec::new();
                msg.for_each_signal(|info, v| {
                    let mark = if range::outside(info, v) { format!(" {RANGE_MARK}") } else { String::new() };
                    sigs.push(format!("{}={}{mark}", info.field, fmt_value(v, info.unit)))
                });
                format!("{:>12.6}  0x{:03X}  {:<14} {}\n", e.time, e.frame.id, msg.name(), sigs.join("  "))
            }
            Err(issue) => format!("{:>12.6}  0x{:03X}  {:<14} {issue}\n", e.time, e.frame.id, "ERROR"),
        }
    }

    /// The closing lines: the mirror's counts, with `malformed` bad lines, and the last score.
    pub fn summary(&self, malformed: usize) -> String {
        let mut table = String::new();
        let s = self.mirror.stats;
        let _ = write!(
            table,
            "-- {} frames, {} decoded, {} unknown ID, {} wrong length, {} invalid value, {} bad CRC, {} bad counter, {} malformed lines",
            s.frames, s.decoded, s.unknown_id, s.wrong_length, s.invalid_value, s.bad_crc, s.bad_counter, malformed
        );
        // Only when there are some: a good log's summary stays as it was.
        if s.out_of_range > 0 {
            let _ = write!(table, ", {} values out of DBC range ({RANGE_MARK})", s.out_of_range);
        }
        table.push('\n');
        if let Some(score) = self.mirror.last_score {
            let _ = writeln!(
                table,
                "-- last move score: cycle {:.2} s, max swing {:.3} rad, residual {:.4} rad, landing {:.2} m/s, align {:.3} m, attempts {}, collisions {}",
                score.cycle_time, score.max_swing, score.residual_swing, score.landing_speed, score.align_error, score.attempts, score.collisions
            );
        }
        table
    }
}
