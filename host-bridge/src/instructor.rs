//! Instructor settings. `InstructorCmd` carries every setting as a level, so each `send`
//! must transmit the complete set: the settings and the rolling counter persist in a small
//! JSON state file between invocations (otherwise `send freeze` would clear the wind, and
//! the cab would reject the restarted counter as skipped).

use crate::files::{InputError, Location, OutputError};
use protocol::{inject, CanMessage, Frame, InstructorCmd, TxCounter};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::PathBuf;

/// A setting that cannot be sent.
#[derive(Debug, Clone, PartialEq)]
pub enum SettingError {
    /// A fault name not in [`FAULT_NAMES`].
    UnknownFault(String),
    /// An assist name not in [`ASSIST_NAMES`].
    UnknownAssist(String),
    /// A value outside the DBC range `lo..=hi`.
    Range {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: f32,
        /// The range's low end.
        lo: f32,
        /// The range's high end.
        hi: f32,
    },
    /// A wind direction that is NaN or infinite.
    Direction(f32),
    /// A scenario number beyond [`scenario_max`].
    Scenario(u32),
}

impl fmt::Display for SettingError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::UnknownFault(n) => {
                let all: Vec<&str> = FAULT_NAMES.iter().map(|(k, _)| *k).collect();
                write!(f, "unknown fault {n:?}; known: none, {}", all.join(", "))
            }
            Self::UnknownAssist(n) => {
                write!(f, "unknown assist {n:?}; known: none, {}", ASSIST_NAMES.join(", "))
            }
            Self::Range { name, value, lo, hi } => write!(f, "{name} {value} outside {lo}..={hi}"),
            Self::Direction(v) => write!(f, "wind direction {v} is not finite"),
            Self::Scenario(n) => {
                write!(f, "scenario {n} outside 0..={} (the DBC's InstructorScenario)", scenario_max())
            }
        }
    }
}

impl std::error::Error for SettingError {}

/// Why the state file cannot be loaded or saved.
#[derive(Debug)]
pub enum StateFileError {
    /// Not a regular file, or not readable.
    Input(InputError),
    /// Reading it failed.
    Read {
        /// The state file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Longer than [`MAX_STATE_BYTES`].
    TooLong {
        /// The state file.
        path: PathBuf,
    },
    /// Not the settings' JSON.
    Json {
        /// Where.
        at: Location,
        /// serde's message, without its place.
        message: String,
        /// serde's error.
        source: serde_json::Error,
    },
    /// Encoding the settings failed.
    Encode(serde_json::Error),
    /// Writing it failed.
    Save(OutputError),
}

impl fmt::Display for StateFileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Input(e) => e.fmt(f),
            Self::Read { path, source } => write!(f, "{}: {source}", path.display()),
            Self::TooLong { path } => {
                write!(
                    f,
                    "{}: longer than {MAX_STATE_BYTES} bytes; expected a JSON state file",
                    path.display()
                )
            }
            Self::Json { at, message, .. } => {
                write!(f, "{at}: {message}; expected the JSON written by 'send'")
            }
            Self::Encode(e) => e.fmt(f),
            Self::Save(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for StateFileError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Input(e) => Some(e),
            Self::Read { source, .. } => Some(source),
            Self::Json { source, .. } | Self::Encode(source) => Some(source),
            Self::Save(e) => Some(e),
            Self::TooLong { .. } => None,
        }
    }
}

/// Persistent instructor settings.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct Settings {
    /// Mean wind speed [m/s].
    pub wind_mean: f32,
    /// Wind direction \[rad\] (blowing towards, counter-clockwise from +x).
    pub wind_dir: f32,
    /// Gust intensity (σ / mean), 0..1.
    pub gust: f32,
    /// Simulation frozen.
    pub freeze: bool,
    /// Fault injection bits (`protocol::inject`).
    pub faults: u16,
    /// Scenario number.
    pub scenario: u8,
    /// Sway control on.
    pub sway: bool,
    /// Target positioning on.
    pub positioning: bool,
    /// Soft landing on.
    pub soft_landing: bool,
    /// Next rolling counter value.
    pub counter: u8,
}

/// Largest accepted state file (a saved one is about 200 bytes).
pub const MAX_STATE_BYTES: u64 = 64 * 1024;

/// Names of the injectable faults, in bit order.
pub const FAULT_NAMES: [(&str, u16); 12] = [
    ("lever-hoist-break", inject::LEVER_HOIST_BREAK),
    ("lever-trolley-break", inject::LEVER_TROLLEY_BREAK),
    ("lever-gantry-break", inject::LEVER_GANTRY_BREAK),
    ("lever-hoist-short", inject::LEVER_HOIST_SHORT),
    ("estop", inject::ESTOP),
    ("servo-not-ready", inject::SERVO_NOT_READY),
    ("cyl-end-switch", inject::CYL_END_SWITCH),
    ("cyl-following", inject::CYL_FOLLOWING),
    ("host-loss", inject::HOST_LOSS),
    ("overload-sensor", inject::OVERLOAD_SENSOR),
    ("wind-sensor", inject::WIND_SENSOR),
    ("tick-overrun", inject::TICK_OVERRUN),
];

/// Names of the crane assists, as `send assists` and the station take them.
pub use protocol::ASSIST_NAMES;

/// Sets the assists from names (`none` switches every one off); an unknown name is an error.
pub fn set_assists(s: &mut Settings, names: &[String]) -> Result<(), SettingError> {
    let mut on = [false; ASSIST_NAMES.len()];
    for n in names.iter().filter(|n| *n != "none") {
        let i = protocol::assist_index(n).ok_or_else(|| SettingError::UnknownAssist(n.clone()))?;
        on[i] = true;
    }
    [s.sway, s.positioning, s.soft_landing] = on;
    Ok(())
}

/// Parses fault names (`none` clears) into bits.
pub fn parse_faults(names: &[String]) -> Result<u16, SettingError> {
    let mut bits = 0;
    for n in names {
        if n == "none" {
            continue;
        }
        let (_, b) =
            FAULT_NAMES.iter().find(|(k, _)| k == n).ok_or_else(|| SettingError::UnknownFault(n.clone()))?;
        bits |= b;
    }
    Ok(bits)
}

/// The largest scenario number `InstructorScenario` carries (its DBC maximum).
pub fn scenario_max() -> u8 {
    InstructorCmd::SIGNALS.iter().find(|s| s.field == "scenario").map_or(0, |s| s.max as u8)
}

impl Settings {
    /// Loads the state file; a missing file means defaults. Anything but a regular file
    /// of at most [`MAX_STATE_BYTES`] holding the settings as JSON is an error naming
    /// `file:line:column`.
    pub fn load(path: &std::path::Path) -> Result<Self, StateFileError> {
        let f = match crate::files::open_input(path, "a JSON state file") {
            Ok(f) => f,
            Err(e) if e.is_missing() => return Ok(Self::default()),
            Err(e) => return Err(StateFileError::Input(e)),
        };
        let mut text = String::new();
        std::io::Read::read_to_string(&mut std::io::Read::take(f, MAX_STATE_BYTES + 1), &mut text)
            .map_err(|source| StateFileError::Read { path: path.to_path_buf(), source })?;
        if text.len() as u64 > MAX_STATE_BYTES {
            return Err(StateFileError::TooLong { path: path.to_path_buf() });
        }
        serde_json::from_str(&text).map_err(|e| {
            // The place goes in front, as for logs; serde's message ends with it.
            let m = e.to_string();
            let message = m.rsplit_once(" at line ").map_or(m.as_str(), |(w, _)| w).to_string();
            let at = Location { path: path.to_path_buf(), line: e.line(), col: e.column() };
            StateFileError::Json { at, message, source: e }
        })
    }

    /// Saves the state file (complete or not at all).
    pub fn save(&self, path: &std::path::Path) -> Result<(), StateFileError> {
        let s = serde_json::to_string_pretty(self).map_err(StateFileError::Encode)?;
        crate::files::write_atomic(path, s.as_bytes()).map_err(StateFileError::Save)
    }

    /// Checks value ranges before they hit the bus (encode would saturate silently-ish).
    pub fn validate(&self) -> Result<(), SettingError> {
        let range = |name: &'static str, value: f32, lo: f32, hi: f32| {
            if value.is_finite() && (lo..=hi).contains(&value) {
                Ok(())
            } else {
                Err(SettingError::Range { name, value, lo, hi })
            }
        };
        let sig = |n: &str| {
            InstructorCmd::SIGNALS
                .iter()
                .find(|s| s.field == n)
                .map(|s| (s.min as f32, s.max as f32))
                .unwrap_or((0.0, 0.0))
        };
        let (lo, hi) = sig("wind_mean");
        range("wind speed [m/s]", self.wind_mean, lo, hi)?;
        let (lo, hi) = sig("gust");
        range("gust intensity", self.gust, lo, hi)?;
        if self.scenario > scenario_max() {
            return Err(SettingError::Scenario(self.scenario.into()));
        }
        if !self.wind_dir.is_finite() {
            return Err(SettingError::Direction(self.wind_dir));
        }
        Ok(())
    }

    /// Encodes and seals the frames of one `send`: `reset` sends one frame with the reset
    /// bit and then a normal one, so the cab sees a rising edge each time.
    pub fn frames(&mut self, reset: bool, repeat: usize) -> Vec<Frame> {
        let mut tx = TxCounter::new();
        // TxCounter starts at 0: advance it to the persisted counter.
        for _ in 0..self.counter {
            tx.seal(&mut Frame::default());
        }
        let mut out = Vec::new();
        let mut msg = InstructorCmd {
            wind_mean: self.wind_mean,
            wind_dir: self.wind_dir.rem_euclid(std::f32::consts::TAU),
            gust: self.gust,
            freeze: self.freeze,
            fault_inject: self.faults,
            scenario: self.scenario,
            assists: protocol::assist_bits([self.sway, self.positioning, self.soft_landing]),
            ..Default::default()
        };
        if reset {
            msg.reset = true;
            out.push(tx.encode(&msg));
            msg.reset = false;
        }
        for _ in 0..repeat.max(1) {
            out.push(tx.encode(&msg));
        }
        self.counter = ((usize::from(self.counter) + out.len()) & 0x0F) as u8;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::RxGuard;

    #[test]
    fn consecutive_sends_keep_settings_and_counter_sequence() {
        let dir = std::env::temp_dir().join(format!("hb-instr-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("state.json");
        let _ = std::fs::remove_file(&path);
        let mut rx = RxGuard::for_msg::<InstructorCmd>();

        let mut s = Settings::load(&path).unwrap();
        s.wind_mean = 15.0;
        s.wind_dir = -std::f32::consts::FRAC_PI_2; // normalised to 3π/2
        for f in s.frames(false, 2) {
            assert_eq!(rx.check(&f), Ok(()));
        }
        s.save(&path).unwrap();

        let mut s = Settings::load(&path).unwrap();
        s.freeze = true;
        let frames = s.frames(true, 1);
        assert_eq!(frames.len(), 2);
        for f in &frames {
            assert_eq!(rx.check(f), Ok(()), "counter continues across invocations");
        }
        let first = InstructorCmd::decode(&frames[0]).unwrap();
        let second = InstructorCmd::decode(&frames[1]).unwrap();
        assert!(first.reset && !second.reset);
        assert!(second.freeze && (second.wind_mean - 15.0).abs() < 0.05);
        assert!((second.wind_dir - 4.712).abs() < 0.002);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn fault_names_and_validation() {
        let bits = parse_faults(&["estop".into(), "host-loss".into()]).unwrap();
        assert_eq!(bits, inject::ESTOP | inject::HOST_LOSS);
        assert_eq!(parse_faults(&["none".into()]), Ok(0));
        let e = parse_faults(&["bogus".into()]).unwrap_err();
        assert_eq!(e, SettingError::UnknownFault("bogus".into()));
        assert!(e.to_string().contains("lever-hoist-break"), "{e}");
        let s = Settings { wind_mean: 80.0, ..Default::default() };
        assert!(matches!(s.validate(), Err(SettingError::Range { name: "wind speed [m/s]", .. })));
        let s = Settings { gust: f32::NAN, ..Default::default() };
        assert!(matches!(s.validate(), Err(SettingError::Range { name: "gust intensity", .. })));
        let s = Settings { wind_dir: f32::INFINITY, ..Default::default() };
        assert!(matches!(s.validate(), Err(SettingError::Direction(_))));
        let mut s = Settings::default();
        assert!(matches!(
            set_assists(&mut s, &["sway".into(), "x".into()]),
            Err(SettingError::UnknownAssist(_))
        ));
    }
}
