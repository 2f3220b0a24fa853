//! The CSV files the SITL reads and writes. Errors name file, line and column.

use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The model CSV's columns (SI units, radians, newtons).
pub const MODEL_COLUMNS: [&str; 12] =
    ["t", "x", "xd", "y", "yd", "l", "ld", "phi", "phid", "theta", "thetad", "tension"];

/// A problem in an input file, at a 1-based line and column.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvError {
    pub file: PathBuf,
    pub line: usize,
    pub column: usize,
    pub message: String,
}

impl fmt::Display for CsvError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}: {}", self.file.display(), self.line, self.column, self.message)
    }
}

impl std::error::Error for CsvError {}

impl CsvError {
    /// An input that cannot be read, at its place (line 1, column 1 for the file itself).
    pub fn input(e: crate::files::InputError) -> Self {
        let (line, column) = e.place.unwrap_or((1, 1));
        Self { file: e.path, line, column, message: e.fault.to_string() }
    }
}

/// A numeric table: named columns, rows of finite numbers, strictly increasing `t`.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl Table {
    pub fn column(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }
    pub fn values(&self, col: usize) -> Vec<f64> {
        self.rows.iter().map(|r| r[col]).collect()
    }
}

/// Parses `text` (from `file`) with a header naming every `required` column and any of
/// `optional`; anything else is an error, as are missing cells, non-numbers, NaN/inf and a
/// `t` column that does not strictly increase.
pub fn parse(file: &Path, text: &str, required: &[&str], optional: &[&str]) -> Result<Table, CsvError> {
    let err = |line: usize, column: usize, message: String| CsvError {
        file: file.to_path_buf(),
        line,
        column,
        message,
    };
    let mut lines = data_lines(text);
    let (hline, header) = lines.next().ok_or_else(|| {
        err(1, 1, format!("empty file: expected a header with columns {}", required.join(",")))
    })?;
    let mut columns = Vec::new();
    for (name, col) in fields(header) {
        let name = name.trim();
        if !required.contains(&name) && !optional.contains(&name) {
            return Err(err(
                hline + 1,
                col,
                format!(
                    "unknown column `{name}`: expected {}{}",
                    required.join(","),
                    if optional.is_empty() {
                        String::new()
                    } else {
                        format!(" and optionally {}", optional.join(","))
                    }
                ),
            ));
        }
        if columns.iter().any(|c| c == name) {
            return Err(err(hline + 1, col, format!("column `{name}` appears twice")));
        }
        columns.push(name.to_string());
    }
    for r in required {
        if !columns.iter().any(|c| c == r) {
            return Err(err(hline + 1, 1, format!("missing column `{r}` in the header")));
        }
    }
    let t_col = columns.iter().position(|c| c == "t");
    let mut rows: Vec<Vec<f64>> = Vec::new();
    for (i, line) in lines {
        let mut row = Vec::with_capacity(columns.len());
        for (k, (cell, col)) in fields(line).enumerate() {
            if k >= columns.len() {
                return Err(err(
                    i + 1,
                    col,
                    format!("too many cells: the header has {} columns", columns.len()),
                ));
            }
            let v: f64 = cell.trim().parse().map_err(|_| {
                err(i + 1, col, format!("expected a number for `{}`, found `{}`", columns[k], cell.trim()))
            })?;
            if !v.is_finite() {
                return Err(err(
                    i + 1,
                    col,
                    format!("`{}` must be finite, found `{}`", columns[k], cell.trim()),
                ));
            }
            row.push(v);
        }
        if row.len() < columns.len() {
            return Err(err(
                i + 1,
                line.chars().count() + 1,
                format!("missing cell for `{}`: expected {} cells", columns[row.len()], columns.len()),
            ));
        }
        if let (Some(tc), Some(prev)) = (t_col, rows.last()) {
            if row[tc] <= prev[tc] {
                return Err(err(i + 1, 1, format!("`t` must increase: {} follows {}", row[tc], prev[tc])));
            }
        }
        rows.push(row);
    }
    if rows.is_empty() {
        return Err(err(hline + 1, 1, "no data rows after the header".into()));
    }
    Ok(Table { columns, rows })
}

/// Reads and parses a file; an unreadable file is an error at line 1, column 1.
pub fn read(file: &Path, required: &[&str], optional: &[&str]) -> Result<Table, CsvError> {
    let text = crate::files::read_input(file).map_err(CsvError::input)?;
    parse(file, &text, required, optional)
}

/// The header and data lines with their 0-based line numbers: blank lines and `#` comments
/// skipped.
pub fn data_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'))
}

/// Cells of a line with their 1-based starting columns (in characters).
fn fields(line: &str) -> impl Iterator<Item = (&str, usize)> {
    let mut start = 0;
    line.split(',').map(move |cell| {
        let col = start + 1;
        start += cell.chars().count() + 1;
        (cell, col)
    })
}

/// Writes rows of `MODEL_COLUMNS` (plus any `extra` columns), shortest round-trip floats.
pub struct Writer<W: Write> {
    out: W,
}

impl<W: Write> Writer<W> {
    pub fn new(mut out: W, extra: &[&str]) -> std::io::Result<Self> {
        let mut header = MODEL_COLUMNS.join(",");
        for e in extra {
            header.push(',');
            header.push_str(e);
        }
        writeln!(out, "{header}")?;
        Ok(Writer { out })
    }

    pub fn row(&mut self, values: &[f64]) -> std::io::Result<()> {
        let mut first = true;
        for v in values {
            if !first {
                self.out.write_all(b",")?;
            }
            write!(self.out, "{v}")?;
            first = false;
        }
        self.out.write_all(b"\n")
    }

    pub fn finish(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}
