//! The crane's envelope that input values are checked against: the travel and rope ranges
//! of `Params`, the DBC ranges of the instructor's wind, and the simulated-time bound.

use crate::files::{Location, Place};
use model_core::Params;
use std::fmt;

/// Default bound of a run's simulated time \[s\] (`--max-sim-time`): an hour.
pub const MAX_SIM_TIME: f64 = 3600.0;

/// The DBC's physical range of `signal` in `message`.
pub fn dbc_range(message: &str, signal: &str) -> (f64, f64) {
    protocol::MESSAGES
        .iter()
        .filter(|m| m.name == message)
        .flat_map(|m| m.signals.iter())
        .find(|s| s.name == signal)
        .map_or((f64::NEG_INFINITY, f64::INFINITY), |s| (s.min, s.max))
}

/// The instructor's mean wind range [m/s] (DBC).
pub fn wind_mean() -> (f64, f64) {
    dbc_range("InstructorCmd", "InstructorWindMean")
}

/// The instructor's gust intensity range (DBC).
pub fn gust() -> (f64, f64) {
    dbc_range("InstructorCmd", "InstructorGust")
}

/// What a value is checked as.
#[derive(Clone, Copy)]
pub enum Quantity {
    /// Trolley position x \[m\].
    X,
    /// Gantry position y \[m\].
    Y,
    /// Rope length l \[m\].
    L,
}

/// `Some(message)` when `v` is outside the crane's range of `q`.
pub fn outside(p: &Params, q: Quantity, v: f64) -> Option<String> {
    let s = &p.structure;
    let (lo, hi, what) = match q {
        Quantity::X => (s.x_min, s.x_max, "the trolley's travel"),
        Quantity::Y => (s.y_min, s.y_max, "the gantry's travel"),
        Quantity::L => (s.l_min, s.l_max, "the hoist's rope range"),
    };
    (!(lo..=hi).contains(&v)).then(|| format!("expected {lo}..={hi} m ({what})"))
}

/// A value of an input file outside the crane's envelope, at its place.
#[derive(Debug, Clone, PartialEq)]
pub struct Outside {
    pub at: Location,
    /// The key, e.g. `[start] x`.
    pub what: String,
    pub value: f32,
    /// The range expected, from [`outside`].
    pub expected: String,
}

impl fmt::Display for Outside {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let what = format!("{} = {}: {}", self.what, self.value, self.expected);
        write!(f, "{}: {}", self.at, crate::files::cut_message(&what))
    }
}

impl std::error::Error for Outside {}

/// `v` (named `what`) if it is within the crane's envelope for `q`.
pub fn within(
    place: &Place,
    params: &Params,
    v: &toml::Spanned<f32>,
    q: Quantity,
    what: &str,
) -> Result<f32, Outside> {
    match outside(params, q, f64::from(*v.get_ref())) {
        Some(expected) => {
            Err(Outside { at: place.loc(v.span()), what: what.into(), value: *v.get_ref(), expected })
        }
        None => Ok(*v.get_ref()),
    }
}

/// A number for a message: plain, or with an exponent when very large or small.
pub fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-4..1e15).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// `Some(message)` when `v` is not a number of seconds in 0..=`limit`.
pub fn outside_time(v: f64, limit: f64) -> Option<String> {
    if !(v.is_finite() && v >= 0.0) {
        Some("expected a time in seconds, finite and not negative".into())
    } else if v > limit {
        Some(format!("beyond --max-sim-time {limit} s; raise it to run longer"))
    } else {
        None
    }
}

/// Why a parameter file (`--params`) is refused; shown `FILE:LINE:COLUMN: what`.
#[derive(Debug)]
pub enum ParamsError {
    /// The file cannot be read.
    Input(crate::files::InputError),
    /// Not TOML.
    Toml(Box<crate::sitl::scenario::TomlError>),
    /// A table, key or type the parameters do not have (toml's message).
    Override { at: Location, message: String },
    /// A parameter outside its range (the model's reason).
    Invalid { at: Location, message: String },
}

impl fmt::Display for ParamsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Input(e) => e.fmt(f),
            Self::Toml(e) => e.fmt(f),
            Self::Override { at, message } | Self::Invalid { at, message } => write!(f, "{at}: {message}"),
        }
    }
}

impl std::error::Error for ParamsError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Input(e) => Some(e),
            Self::Toml(e) => Some(e.as_ref()),
            _ => None,
        }
    }
}

/// The default crane with a parameter file (TOML, tables as `model_core::Params`) applied
/// and validated.
pub fn params_file(path: &std::path::Path) -> Result<Params, ParamsError> {
    let text = crate::files::read_input(path).map_err(ParamsError::Input)?;
    params_text(path, &text)
}

/// [`params_file`] of `text` (named `path` in errors).
pub fn params_text(path: &std::path::Path, text: &str) -> Result<Params, ParamsError> {
    if let Err(e) = toml::from_str::<toml::Table>(text) {
        return Err(ParamsError::Toml(Box::new(crate::sitl::scenario::TomlError::new(path, text, e))));
    }
    let p = Params::default_crane().with_overrides_toml(text).map_err(|m| {
        let (at, message) = one_line(path, &m);
        ParamsError::Override { at, message }
    })?;
    p.validate().map_err(|e| {
        let (line, col) = key_place(text, e.field);
        ParamsError::Invalid { at: Location { path: path.to_path_buf(), line, col }, message: e.to_string() }
    })?;
    Ok(p)
}

/// toml's "TOML parse error at line L, column C" block as its place and message.
fn one_line(path: &std::path::Path, block: &str) -> (Location, String) {
    let mut lines = block.lines();
    let head = lines.next().unwrap_or("");
    let num = |k: &str| -> Option<usize> {
        head.split(k).nth(1)?.split(|c: char| !c.is_ascii_digit()).next()?.parse().ok()
    };
    let (line, col) = (num("line ").unwrap_or(1), num("column ").unwrap_or(1));
    // The message follows the excerpt (lines starting with a gutter `|`).
    let msg: Vec<&str> = lines
        .filter(|l| {
            let t = l.trim_start();
            !(t.starts_with('|')
                || t.split_once('|').is_some_and(|(n, _)| n.trim().chars().all(|c| c.is_ascii_digit())))
        })
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    (Location { path: path.to_path_buf(), line, col }, msg.join("; "))
}

/// Line and column of the key behind a `Params` field name such as `structure.l_min` or
/// `structure.l_min..l_max` (1:1 when the file does not set it).
fn key_place(text: &str, field: &str) -> (usize, usize) {
    let (table, key) = match field.split_once('.') {
        Some((t, k)) => (t, k.split("..").next().unwrap_or(k)),
        None => ("", field),
    };
    let mut current = "";
    for (n, line) in text.lines().enumerate() {
        let t = line.trim();
        if let Some(h) = t.strip_prefix('[') {
            current = h.trim_end_matches(']').trim();
            continue;
        }
        if current == table && t.split('=').next().is_some_and(|k| k.trim() == key) {
            return (n + 1, line.len() - line.trim_start().len() + 1);
        }
    }
    (1, 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_dbc_ranges_are_found() {
        assert_eq!(wind_mean(), (0.0, 50.0));
        assert_eq!(gust(), (0.0, 0.63));
        let p = Params::default_crane();
        assert!(outside(&p, Quantity::X, 500.0).is_some());
        assert!(outside(&p, Quantity::L, f64::NAN).is_some());
        assert!(outside(&p, Quantity::L, 20.0).is_none());
        assert!(outside_time(-5.0, 10.0).is_some() && outside_time(11.0, 10.0).is_some());
    }

    #[test]
    fn parameter_files_are_refused_by_kind_at_their_place() {
        let p = std::path::Path::new("p.toml");
        assert!(matches!(params_text(p, "[structure\n"), Err(ParamsError::Toml(_))));
        let e = params_text(p, "\n[nosuch]\nx = 1.0\n").unwrap_err();
        assert!(matches!(&e, ParamsError::Override { at, .. } if at.path == p), "{e}");
        let e = params_text(p, "[structure]\nl_min = 50.0\n").unwrap_err();
        assert!(
            matches!(&e, ParamsError::Invalid { at, message } if at.line == 2 && message.contains("l_min")),
            "{e}"
        );
        assert!(params_text(p, "[structure]\nl_min = 5.0\n").is_ok());
    }
}
