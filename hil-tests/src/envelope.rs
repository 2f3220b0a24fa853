//! The crane's envelope that input values are checked against: the travel and rope ranges
//! of `Params`, the DBC ranges of the instructor's wind, and the simulated-time bound.

use model_core::Params;

/// Default bound of a run's simulated time [s] (`--max-sim-time`): an hour.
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
    /// Trolley position x [m].
    X,
    /// Gantry position y [m].
    Y,
    /// Rope length l [m].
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

/// The default crane with a parameter file (TOML, tables as `model_core::Params`) applied
/// and validated; every error is one line `FILE:LINE:COLUMN: what`.
pub fn params_file(path: &std::path::Path) -> Result<Params, String> {
    let text = crate::files::read_input(path)?;
    params_text(path, &text)
}

/// [`params_file`] of `text` (named `path` in errors).
pub fn params_text(path: &std::path::Path, text: &str) -> Result<Params, String> {
    if let Err(e) = toml::from_str::<toml::Table>(text) {
        return Err(crate::sitl::scenario::toml_error(path, text, &e));
    }
    let p = Params::default_crane().with_overrides_toml(text).map_err(|m| one_line(path, &m))?;
    p.validate().map_err(|e| {
        let (line, col) = key_place(text, e.field);
        format!("{}:{line}:{col}: {e}", path.display())
    })?;
    Ok(p)
}

/// toml's "TOML parse error at line L, column C" block as `FILE:L:C: message`.
fn one_line(path: &std::path::Path, block: &str) -> String {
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
    format!("{}:{line}:{col}: {}", path.display(), msg.join("; "))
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
}
