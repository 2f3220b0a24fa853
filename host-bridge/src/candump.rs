//! candump `-L` log lines: `(1.234567) can0 1A0#0011223344556677`.
//!
//! IDs and data are written in upper-case hex (cantools' log reader only matches that).

use std::fmt;
use std::io::BufRead;

use protocol::Frame;

/// Longest accepted line in bytes, without the newline. A candump `-L` line is about
/// 45 bytes; anything much longer is not a log line, and is not buffered.
pub const MAX_LINE: usize = 256;

/// Bad lines after which [`read_log`] stops: the file is not a candump log.
pub const MAX_ERRORS: usize = 1000;

/// Timestamps at or above this (2001-09-09) are seconds since the epoch; below, seconds
/// since the start of the recording. One log holds one kind.
pub const EPOCH_MIN: f64 = 1e9;

/// Largest accepted timestamp \[s\] (the year 2286).
pub const MAX_TIME: f64 = 1e10;

/// One log line.
#[derive(Debug, Clone, PartialEq)]
pub struct LogEntry {
    /// Timestamp in seconds (as written by candump: since the epoch, or since start).
    pub time: f64,
    /// Interface name.
    pub iface: String,
    /// The frame.
    pub frame: Frame,
    /// 1-based column of the `ID#DATA` field, for messages about the frame.
    pub frame_col: usize,
}

impl LogEntry {
    /// 1-based column of the first data byte, for messages about the payload.
    pub fn data_col(&self) -> usize {
        self.frame_col + 4
    }
}

/// A problem at a place in a log: a malformed line, a bad timestamp, a frame that does not
/// decode or a value outside its DBC range.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LineError {
    /// 1-based line number.
    pub line: usize,
    /// 1-based column (in characters).
    pub col: usize,
    /// What is wrong.
    pub msg: String,
}

impl fmt::Display for LineError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "line {}:{}: {}", self.line, self.col, self.msg)
    }
}

/// Why [`parse_line`] rejected a line: a 1-based column and what was expected there.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParseError {
    /// 1-based column (in characters).
    pub col: usize,
    /// What is wrong.
    pub msg: String,
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "column {}: {}", self.col, self.msg)
    }
}

/// Formats one entry as a candump `-L` line (no newline).
pub fn format_line(time: f64, iface: &str, frame: &Frame) -> String {
    let mut s = String::with_capacity(48);
    push_line(&mut s, time, iface, frame);
    s
}

/// Appends one entry as a candump `-L` line (no newline) to `s`, as [`format_line`]
/// formats it, without a temporary string per byte.
pub fn push_line(s: &mut String, time: f64, iface: &str, frame: &Frame) {
    const HEX: &[u8; 16] = b"0123456789ABCDEF";
    use std::fmt::Write as _;
    let _ = write!(s, "({time:.6}) {iface} ");
    let id = frame.id & 0x7FF;
    for shift in [8, 4, 0] {
        s.push(char::from(HEX[usize::from((id >> shift) & 0xF)]));
    }
    s.push('#');
    for b in frame.payload() {
        s.push(char::from(HEX[usize::from(b >> 4)]));
        s.push(char::from(HEX[usize::from(b & 0xF)]));
    }
}

fn hex_nibble(c: u8) -> Option<u8> {
    (c as char).to_digit(16).map(|d| d as u8)
}

/// Whitespace-separated fields with their byte offsets; at most `max` of them.
fn fields(line: &str, max: usize) -> Vec<(usize, &str)> {
    let mut out = Vec::new();
    let mut start = None;
    for (i, c) in line.char_indices() {
        match (c.is_whitespace(), start) {
            (true, Some(s)) => {
                out.push((s, &line[s..i]));
                start = None;
                if out.len() == max {
                    return out;
                }
            }
            (false, None) => start = Some(i),
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push((s, &line[s..]));
    }
    out
}

/// Parses one candump `-L` line. Extended IDs, remote and CAN FD frames are errors:
/// this bus uses none of them, so seeing one means the log is not ours.
pub fn parse_line(line: &str) -> Result<LogEntry, ParseError> {
    let line = line.trim_end_matches(['\r', '\n']);
    // Column of a byte offset, counted in characters.
    let col = |byte: usize| line.get(..byte).map_or(byte, |s| s.chars().count()) + 1;
    let err = |byte: usize, msg: String| ParseError { col: col(byte), msg };
    let f = fields(line, 4);
    let end = line.len();
    let Some(&(ts_at, ts_field)) = f.first() else {
        return Err(err(0, "empty line; expected \"(seconds) interface ID#DATA\"".into()));
    };
    let ts = ts_field.strip_prefix('(').and_then(|t| t.strip_suffix(')')).ok_or_else(|| {
        err(ts_at, format!("timestamp {ts_field:?} is not \"(seconds)\"; expected e.g. \"(1.234567)\""))
    })?;
    let num_at = ts_at + 1;
    let time: f64 =
        ts.parse().map_err(|_| err(num_at, format!("timestamp {ts:?} is not a number; expected seconds")))?;
    if !time.is_finite() {
        return Err(err(num_at, format!("timestamp {ts:?} is not finite")));
    }
    if time < 0.0 {
        return Err(err(num_at, format!("timestamp {ts:?} is negative; expected seconds >= 0")));
    }
    if time > MAX_TIME {
        return Err(err(num_at, format!("timestamp {ts:?} is beyond {MAX_TIME:e} s (the year 2286)")));
    }
    let &(_, iface) = f
        .get(1)
        .ok_or_else(|| err(end, "missing interface name; expected \"(seconds) interface ID#DATA\"".into()))?;
    let &(body_at, body) =
        f.get(2).ok_or_else(|| err(end, "missing ID#DATA after the interface name".into()))?;
    if let Some(&(at, extra)) = f.get(3) {
        return Err(err(at, format!("unexpected trailing text {extra:?}; expected the end of the line")));
    }
    let (id_s, data_s) =
        body.split_once('#').ok_or_else(|| err(body_at, format!("{body:?} has no '#'; expected ID#DATA")))?;
    let data_at = body_at + id_s.len() + 1;
    if data_s.starts_with('#') {
        return Err(err(data_at, "CAN FD frames are not used on this bus".into()));
    }
    if data_s.starts_with('R') || data_s.starts_with('r') {
        return Err(err(data_at, "remote frames are not used on this bus".into()));
    }
    if let Some(i) = id_s.bytes().position(|c| !c.is_ascii_hexdigit()) {
        return Err(err(body_at + i, format!("ID {id_s:?} is not hex")));
    }
    if id_s.len() != 3 {
        return Err(err(
            body_at,
            format!("ID {id_s:?}: expected 3 hex digits (11-bit ID; extended IDs are not used on this bus)"),
        ));
    }
    let id = u16::from_str_radix(id_s, 16).map_err(|_| err(body_at, format!("ID {id_s:?} is not hex")))?;
    if id > 0x7FF {
        return Err(err(body_at, format!("ID {id_s:?} exceeds 11 bits")));
    }
    let bytes = data_s.as_bytes();
    if let Some(i) = bytes.iter().position(|c| !c.is_ascii_hexdigit()) {
        return Err(err(data_at + i, format!("data {data_s:?} is not hex")));
    }
    if bytes.len() % 2 != 0 {
        return Err(err(data_at, format!("data {data_s:?} has an odd number of hex digits")));
    }
    if bytes.len() > 16 {
        return Err(err(data_at + 16, format!("data {data_s:?} is longer than 8 bytes")));
    }
    let mut data = [0u8; 8];
    for (d, pair) in data.iter_mut().zip(bytes.chunks(2)) {
        if let [h, l] = *pair {
            *d = hex_nibble(h).unwrap_or(0) << 4 | hex_nibble(l).unwrap_or(0);
        }
    }
    Ok(LogEntry {
        time,
        iface: iface.to_string(),
        frame: Frame { id, len: (bytes.len() / 2) as u8, data },
        frame_col: col(body_at),
    })
}

enum Line {
    Eof,
    Complete,
    TooLong,
}

/// Reads one line into `buf` (without the newline), storing at most [`MAX_LINE`] bytes;
/// the rest of a longer line is consumed and dropped.
fn read_line_bounded(r: &mut impl BufRead, buf: &mut Vec<u8>) -> std::io::Result<Line> {
    let mut seen = 0usize;
    loop {
        let avail = match r.fill_buf() {
            Ok(a) => a,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if avail.is_empty() {
            return Ok(match seen {
                0 => Line::Eof,
                n if n > MAX_LINE => Line::TooLong,
                _ => Line::Complete,
            });
        }
        let (chunk, used, done) = match avail.iter().position(|&b| b == b'\n') {
            Some(i) => (&avail[..i], i + 1, true),
            None => (avail, avail.len(), false),
        };
        let room = (MAX_LINE + 1).saturating_sub(buf.len());
        buf.extend_from_slice(&chunk[..chunk.len().min(room)]);
        seen = seen.saturating_add(chunk.len());
        r.consume(used);
        if done {
            // A newline alone counts as a (blank) line.
            return Ok(if seen > MAX_LINE { Line::TooLong } else { Line::Complete });
        }
    }
}

/// Checks the order and kind of timestamps: never decreasing, all relative or all epoch.
#[derive(Default)]
struct TimeCheck {
    first: Option<(usize, f64)>,
    latest: Option<(usize, f64)>,
    mix_reported: bool,
}

impl TimeCheck {
    fn check(&mut self, line: usize, col: usize, t: f64) -> Option<LineError> {
        let err = |msg: String| Some(LineError { line, col, msg });
        let first = *self.first.get_or_insert((line, t));
        if let Some((pl, pt)) = self.latest {
            if t < pt {
                return err(format!(
                    "timestamp {t:.6} is before {pt:.6} at line {pl}; timestamps must not decrease"
                ));
            }
        }
        self.latest = Some((line, t));
        let epoch = |x: f64| x >= EPOCH_MIN;
        if epoch(t) != epoch(first.1) && !self.mix_reported {
            self.mix_reported = true;
            let kind = |x: f64| if epoch(x) { "epoch" } else { "relative" };
            return err(format!(
                "{} timestamp {t:.6} in a log that starts with {} time {:.6} at line {}; \
                 expected all relative (below {EPOCH_MIN:e} s) or all epoch",
                kind(t),
                kind(first.1),
                first.1,
                first.0
            ));
        }
        None
    }
}

/// Reads a whole log: good entries and the errors of bad lines ([`LogReader`] collected).
pub fn read_log(r: impl BufRead) -> (Vec<(usize, LogEntry)>, Vec<LineError>) {
    let mut entries = Vec::new();
    let mut errors = Vec::new();
    for item in LogReader::new(r) {
        match item {
            Ok(e) => entries.push(e),
            Err(e) => errors.push(e),
        }
    }
    (entries, errors)
}

/// A log read line by line, in line order: each good entry with its 1-based line number, or
/// the error of a bad line (blank lines are skipped, everything else that does not parse is
/// reported with its line and column). Timestamps must not decrease and must be all
/// relative or all epoch; an entry breaking that is reported, then returned. Reading stops
/// at the first read error (e.g. a directory) and after [`MAX_ERRORS`] bad lines. Memory
/// is one line's, whatever the log's length.
pub struct LogReader<R> {
    r: R,
    buf: Vec<u8>,
    line_no: usize,
    times: TimeCheck,
    errors: usize,
    /// An entry waiting behind its own timestamp error.
    held: Option<(usize, LogEntry)>,
    done: bool,
}

impl<R: BufRead> LogReader<R> {
    /// Reads from `r`.
    pub fn new(r: R) -> Self {
        Self {
            r,
            buf: Vec::with_capacity(MAX_LINE + 1),
            line_no: 0,
            times: TimeCheck::default(),
            errors: 0,
            held: None,
            done: false,
        }
    }

    fn error(&mut self, e: LineError) -> Option<Result<(usize, LogEntry), LineError>> {
        self.errors += 1;
        Some(Err(e))
    }
}

impl<R: BufRead> Iterator for LogReader<R> {
    type Item = Result<(usize, LogEntry), LineError>;

    fn next(&mut self) -> Option<Self::Item> {
        if let Some(e) = self.held.take() {
            return Some(Ok(e));
        }
        if self.done {
            return None;
        }
        if self.errors >= MAX_ERRORS {
            self.done = true;
            return Some(Err(LineError {
                line: self.line_no,
                col: 1,
                msg: format!("{MAX_ERRORS} bad lines: not a candump -L log; stopped reading"),
            }));
        }
        loop {
            self.line_no += 1;
            self.buf.clear();
            let line = self.line_no;
            let bad = |col: usize, msg: String| LineError { line, col, msg };
            match read_line_bounded(&mut self.r, &mut self.buf) {
                Err(e) => {
                    self.done = true;
                    return self.error(bad(1, format!("read error: {e}; stopped reading")));
                }
                Ok(Line::Eof) => {
                    self.done = true;
                    return None;
                }
                Ok(Line::TooLong) => {
                    return self.error(bad(
                        MAX_LINE + 1,
                        format!("line longer than {MAX_LINE} bytes; expected a candump -L line"),
                    ))
                }
                Ok(Line::Complete) => match std::str::from_utf8(&self.buf) {
                    Err(e) => {
                        let col = String::from_utf8_lossy(&self.buf[..e.valid_up_to()]).chars().count() + 1;
                        return self.error(bad(col, "not UTF-8 text; expected a candump -L line".into()));
                    }
                    Ok(l) if l.trim().is_empty() => {}
                    Ok(l) => match parse_line(l) {
                        Ok(e) => {
                            let ts_col = l.chars().take_while(|c| c.is_whitespace()).count() + 1;
                            return match self.times.check(line, ts_col, e.time) {
                                Some(err) => {
                                    self.held = Some((line, e));
                                    self.error(err)
                                }
                                None => Some(Ok((line, e))),
                            };
                        }
                        Err(p) => return self.error(bad(p.col, p.msg)),
                    },
                },
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn format_and_parse_round_trip() {
        let f = Frame { id: 0x1A0, len: 8, data: [0, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0xAB] };
        let l = format_line(1.234567, "can0", &f);
        assert_eq!(l, "(1.234567) can0 1A0#00112233445566AB");
        let short = Frame { id: 0x00F, len: 2, data: [0xC0, 0x0D, 0, 0, 0, 0, 0, 0] };
        assert_eq!(format_line(0.5, "vcan0", &short), "(0.500000) vcan0 00F#C00D");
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
        assert!(errs[0].to_string().starts_with("line 2:1: "));
    }

    fn err_at(line: &str) -> (usize, String) {
        let e = parse_line(line).unwrap_err();
        (e.col, e.msg)
    }

    #[test]
    fn errors_name_the_column_and_what_was_expected() {
        assert_eq!(err_at("garbage").0, 1);
        assert!(err_at("garbage").1.contains("expected"));
        assert_eq!(err_at("  (x) can0 100#00").0, 4);
        assert_eq!(err_at("(1.0) can0 1G0#00").0, 13);
        assert_eq!(err_at("(1.0) can0 +1F#00").0, 12, "a sign is not a hex digit");
        assert_eq!(err_at("(1.0) can0 100#0Z").0, 17);
        assert_eq!(err_at("(1.0) can0 100#00 extra").0, 19);
        assert_eq!(err_at("(1.0) can0").0, 11);
        assert_eq!(err_at("(1.0) ü 100#0X").0, 14, "columns count characters");
        for (ts, what) in
            [("(inf)", "not finite"), ("(NaN)", "not finite"), ("(-1.0)", "negative"), ("(1e20)", "beyond")]
        {
            let (col, msg) = err_at(&format!("{ts} can0 100#00"));
            assert_eq!(col, 2, "{msg}");
            assert!(msg.contains(what), "{ts}: {msg}");
        }
        let e = parse_line("(1.5) can0 010#00").unwrap();
        assert_eq!((e.frame_col, e.data_col()), (12, 16));
    }

    #[test]
    fn long_lines_are_rejected_without_buffering_them() {
        let mut log = format!("(1.0) can0 100#00\n{}\n(2.0) can0 100#00\n", "A".repeat(10_000_000));
        log.push_str(&"B".repeat(MAX_LINE + 1));
        let (ok, errs) = read_log(std::io::BufReader::with_capacity(64, log.as_bytes()));
        assert_eq!(ok.iter().map(|e| e.0).collect::<Vec<_>>(), [1, 3]);
        assert_eq!(errs.len(), 2, "{errs:?}");
        assert_eq!((errs[0].line, errs[0].col), (2, MAX_LINE + 1));
        assert!(errs[0].msg.contains("longer than 256 bytes"));
        assert_eq!(errs[1].line, 4);
        let exact = format!("(1.0) can0 100#00{}\n", " ".repeat(MAX_LINE - 17));
        assert!(read_log(exact.as_bytes()).1.is_empty(), "a line of exactly MAX_LINE bytes is read");
    }

    /// A reader that fails on every call, as reading a directory does.
    struct Failing(usize);
    impl std::io::Read for Failing {
        fn read(&mut self, _: &mut [u8]) -> std::io::Result<usize> {
            self.0 += 1;
            Err(std::io::Error::new(std::io::ErrorKind::IsADirectory, "Is a directory"))
        }
    }

    #[test]
    fn a_read_error_stops_reading() {
        let mut r = std::io::BufReader::new(Failing(0));
        let (ok, errs) = read_log(&mut r);
        assert!(ok.is_empty());
        assert_eq!(errs.len(), 1);
        assert!(errs[0].msg.contains("Is a directory") && errs[0].msg.contains("stopped"), "{errs:?}");
        assert_eq!(r.get_ref().0, 1, "no retry loop");
    }

    #[test]
    fn garbage_stops_after_max_errors_and_bad_utf8_is_named() {
        let junk = "junk\n".repeat(5 * MAX_ERRORS);
        let (_, errs) = read_log(junk.as_bytes());
        assert_eq!(errs.len(), MAX_ERRORS + 1);
        assert!(errs[MAX_ERRORS].msg.contains("stopped reading"));
        let (_, errs) = read_log(&b"(1.0) ca\xFFn0 100#00\n"[..]);
        assert_eq!((errs[0].line, errs[0].col), (1, 9));
        assert!(errs[0].msg.contains("UTF-8"));
    }

    #[test]
    fn timestamps_must_not_decrease_or_mix_relative_and_epoch() {
        let log = "(5.0) can0 100#00\n(5.0) can0 100#00\n (4.0) can0 100#00\n(6.0) can0 100#00\n\
                   (1700000000.0) can0 100#00\n(1700000001.0) can0 100#00\n";
        let (ok, errs) = read_log(log.as_bytes());
        assert_eq!(ok.len(), 6, "entries with timestamp problems are kept for display");
        assert_eq!(errs.len(), 2, "{errs:?}");
        assert_eq!((errs[0].line, errs[0].col), (3, 2));
        assert!(errs[0].msg.contains("4.000000 is before 5.000000 at line 2"), "{}", errs[0].msg);
        assert_eq!(errs[1].line, 5);
        assert!(errs[1].msg.contains("epoch timestamp 1700000000.000000"), "{}", errs[1].msg);
        assert!(errs[1].msg.contains("relative time 5.000000 at line 1"), "{}", errs[1].msg);
        let (_, errs) = read_log("(1700000000.0) can0 100#00\n(0.5) can0 100#00\n".as_bytes());
        assert!(errs[0].msg.contains("must not decrease"), "{errs:?}");
    }
}
