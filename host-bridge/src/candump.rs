//! candump `-L` log lines: `(1.234567) can0 1A0#0011223344556677`.
//!
//! IDs and data are written in upper-case hex (cantools' log reader only matches that).

use std::fmt;
use std::io::BufRead;

use protocol::Frame;

/// One log line.
#[derive(Debug, Clone, PartialEq)]
pub struct LogEntry {
    /// Timestamp in seconds (as written by candump: since the epoch, or since start).
    pub time: f64,
    /// Interface name.
    pub iface: String,
    /// The frame.
    pub frame: Frame,
}

/// A malformed line, with its 1-based line number.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LineError {
    /// 1-based line number.
    pub line: usize,
    /// What is wrong.
    pub msg: String,
}

impl fmt::Display for LineError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "line {}: {}", self.line, self.msg)
    }
}

/// Formats one entry as a candump `-L` line (no newline).
pub fn format_line(time: f64, iface: &str, frame: &Frame) -> String {
    let mut s = format!("({time:.6}) {iface} {:03X}#", frame.id & 0x7FF);
    for b in frame.payload() {
        s.push_str(&format!("{b:02X}"));
    }
    s
}

fn hex_nibble(c: u8) -> Option<u8> {
    (c as char).to_digit(16).map(|d| d as u8)
}

/// Parses one candump `-L` line. Extended IDs, remote and CAN FD frames are errors:
/// this bus uses none of them, so seeing one means the log is not ours.
pub fn parse_line(line: &str) -> Result<LogEntry, String> {
    let line = line.trim_end_matches(['\r', '\n']);
    let mut parts = line.split_whitespace();
    let ts = parts.next().ok_or("empty line")?;
    let ts = ts
        .strip_prefix('(')
        .and_then(|t| t.strip_suffix(')'))
        .ok_or_else(|| format!("timestamp {ts:?} is not \"(seconds)\""))?;
    let time: f64 = ts.parse().map_err(|_| format!("timestamp {ts:?} is not a number"))?;
    if !time.is_finite() {
        return Err(format!("timestamp {ts:?} is not finite"));
    }
    let iface = parts.next().ok_or("missing interface name")?.to_string();
    let body = parts.next().ok_or("missing ID#DATA")?;
    if let Some(extra) = parts.next() {
        return Err(format!("unexpected trailing text {extra:?}"));
    }
    let (id_s, data_s) = body.split_once('#').ok_or_else(|| format!("{body:?} has no '#'"))?;
    if data_s.starts_with('#') {
        return Err("CAN FD frames are not used on this bus".into());
    }
    if data_s.starts_with('R') || data_s.starts_with('r') {
        return Err("remote frames are not used on this bus".into());
    }
    if id_s.len() != 3 {
        return Err(format!(
            "ID {id_s:?}: expected 3 hex digits (11-bit ID; extended IDs are not used on this bus)"
        ));
    }
    let id = u16::from_str_radix(id_s, 16).map_err(|_| format!("ID {id_s:?} is not hex"))?;
    if id > 0x7FF {
        return Err(format!("ID {id_s:?} exceeds 11 bits"));
    }
    let bytes = data_s.as_bytes();
    if bytes.len() % 2 != 0 {
        return Err(format!("data {data_s:?} has an odd number of hex digits"));
    }
    if bytes.len() > 16 {
        return Err(format!("data {data_s:?} is longer than 8 bytes"));
    }
    let mut data = [0u8; 8];
    for (i, pair) in bytes.chunks(2).enumerate() {
        let (Some(h), Some(l)) = (hex_nibble(pair[0]), hex_nibble(pair[1])) else {
            return Err(format!("data {data_s:?} is not hex"));
        };
        data[i] = h << 4 | l;
    }
    Ok(LogEntry { time, iface, frame: Frame { id, len: (bytes.len() / 2) as u8, data } })
}

/// Reads a whole log: good entries and the errors of bad lines (blank lines are skipped,
/// everything else that does not parse is reported with its line number).
/// Entries come with their 1-based line numbers.
pub fn read_log(r: impl BufRead) -> (Vec<(usize, LogEntry)>, Vec<LineError>) {
    let mut entries = Vec::new();
    let mut errors = Vec::new();
    for (i, line) in r.lines().enumerate() {
        let line_no = i + 1;
        match line {
            Err(e) => errors.push(LineError { line: line_no, msg: format!("unreadable: {e}") }),
            Ok(l) if l.trim().is_empty() => {}
            Ok(l) => match parse_line(&l) {
                Ok(e) => entries.push((line_no, e)),
                Err(msg) => errors.push(LineError { line: line_no, msg }),
            },
        }
    }
    (entries, errors)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn format_and_parse_round_trip() {
        let f = Frame { id: 0x1A0, len: 8, data: [0, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0xAB] };
        let l = format_line(1.234567, "can0", &f);
        assert_eq!(l, "(1.234567) can0 1A0#00112233445566AB");
        let e = parse_line(&l).unwrap();
        assert_eq!((e.time, e.iface.as_str(), e.frame), (1.234567, "can0", f));
        let empty = parse_line("(0.5) vcan0 010#").unwrap();
        assert_eq!(empty.frame.len, 0);
        // candump writes lower case too; accept it.
        assert_eq!(parse_line("(2.0) x 1a0#ab").unwrap().frame.data[0], 0xAB);
    }

    #[test]
    fn malformed_lines_are_errors_with_line_numbers() {
        let log = "(1.0) can0 100#00\n\
                   garbage\n\
                   \n\
                   (x) can0 100#00\n\
                   (1.0) can0 100#0\n\
                   (1.0) can0 12345678#00\n\
                   (1.0) can0 100#R\n\
                   (1.0) can0 100##100\n\
                   (1.0) can0 100#001122334455667788\n\
                   (1.0) can0 800#00\n\
                   (1.0) can0 10G#00\n\
                   (1.0) can0 100#ZZ\n\
                   (1.0) can0\n\
                   (1.0) can0 100#00 extra\n\
                   (2.0) can0 101#FF\n";
        let (ok, errs) = read_log(log.as_bytes());
        assert_eq!(ok.len(), 2);
        let lines: Vec<usize> = errs.iter().map(|e| e.line).collect();
        assert_eq!(lines, vec![2, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14]);
        assert!(errs[0].to_string().starts_with("line 2:"));
    }
}
