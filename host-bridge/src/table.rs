//! `host-bridge decode`: a readable table of a recording.

use std::fmt::Write as _;

use protocol::SignalValue;

use crate::bridge::Mirror;
use crate::candump::{LineError, LogEntry};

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
    /// Problems: malformed lines and frames that did not decode, as `line N: …`.
    pub problems: Vec<String>,
    /// Counters of the mirror that saw every frame.
    pub mirror: Mirror,
}

/// Decodes parsed entries (with their line numbers) plus the parse errors of the bad lines.
pub fn decode_log(entries: &[(usize, LogEntry)], parse_errors: &[LineError]) -> Decoded {
    let mut table = String::new();
    let mut problems: Vec<(usize, String)> = parse_errors.iter().map(|e| (e.line, e.msg.clone())).collect();
    let mut mirror = Mirror::new();
    let _ = writeln!(table, "{:>12}  {:>5}  {:<14} signals", "time [s]", "ID", "message");
    for (line, e) in entries {
        let (r, _) = mirror.on_frame(e.time, &e.frame);
        match r {
            Ok(msg) => {
                let mut sigs = Vec::new();
                msg.for_each_signal(|info, v| {
                    sigs.push(format!("{}={}", info.field, fmt_value(v, info.unit)))
                });
                let _ = writeln!(
                    table,
                    "{:>12.6}  0x{:03X}  {:<14} {}",
                    e.time,
                    e.frame.id,
                    msg.name(),
                    sigs.join("  ")
                );
            }
            Err(issue) => {
                let _ = writeln!(table, "{:>12.6}  0x{:03X}  {:<14} {issue}", e.time, e.frame.id, "ERROR");
                problems.push((*line, issue.to_string()));
            }
        }
    }
    problems.sort_by_key(|p| p.0);
    let s = mirror.stats;
    let _ = writeln!(
        table,
        "-- {} frames, {} decoded, {} unknown ID, {} wrong length, {} invalid value, {} bad CRC, {} bad counter, {} malformed lines",
        s.frames, s.decoded, s.unknown_id, s.wrong_length, s.invalid_value, s.bad_crc, s.bad_counter, parse_errors.len()
    );
    if let Some(score) = mirror.last_score {
        let _ = writeln!(
            table,
            "-- last move score: cycle {:.2} s, max swing {:.3} rad, residual {:.4} rad, landing {:.2} m/s, align {:.3} m, attempts {}, collisions {}",
            score.cycle_time, score.max_swing, score.residual_swing, score.landing_speed, score.align_error, score.attempts, score.collisions
        );
    }
    Decoded { table, problems: problems.into_iter().map(|(l, m)| format!("line {l}: {m}")).collect(), mirror }
}
