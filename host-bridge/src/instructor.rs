//! Instructor settings. `InstructorCmd` carries every setting as a level, so each `send`
//! must transmit the complete set: the settings and the rolling counter persist in a small
//! JSON state file between invocations (otherwise `send freeze` would clear the wind, and
//! the cab would reject the restarted counter as skipped).

use protocol::{inject, CanMessage, Frame, InstructorCmd, TxCounter};
use serde::{Deserialize, Serialize};

/// Persistent instructor settings.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct Settings {
    /// Mean wind speed [m/s].
    pub wind_mean: f32,
    /// Wind direction [rad] (blowing towards, counter-clockwise from +x).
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
pub fn set_assists(s: &mut Settings, names: &[String]) -> Result<(), String> {
    let mut on = [false; ASSIST_NAMES.len()];
    for n in names.iter().filter(|n| *n != "none") {
        let i = protocol::assist_index(n)
            .ok_or_else(|| format!("unknown assist {n:?}; known: none, {}", ASSIST_NAMES.join(", ")))?;
        on[i] = true;
    }
    [s.sway, s.positioning, s.soft_landing] = on;
    Ok(())
}

/// Parses fault names (`none` clears) into bits.
pub fn parse_faults(names: &[String]) -> Result<u16, String> {
    let mut bits = 0;
    for n in names {
        if n == "none" {
            continue;
        }
        let (_, b) = FAULT_NAMES.iter().find(|(k, _)| k == n).ok_or_else(|| {
            let all: Vec<&str> = FAULT_NAMES.iter().map(|(k, _)| *k).collect();
            format!("unknown fault {n:?}; known: none, {}", all.join(", "))
        })?;
        bits |= b;
    }
    Ok(bits)
}

/// The largest scenario number `InstructorScenario` carries (its DBC maximum).
pub fn scenario_max() -> u8 {
    InstructorCmd::SIGNALS.iter().find(|s| s.field == "scenario").map_or(0, |s| s.max as u8)
}

/// A scenario number beyond [`scenario_max`], in words.
pub fn scenario_error(n: u32) -> String {
    format!("scenario {n} outside 0..={} (the DBC's InstructorScenario)", scenario_max())
}

impl Settings {
    /// Loads the state file; a missing file means defaults. Anything but a regular file
    /// of at most [`MAX_STATE_BYTES`] holding the settings as JSON is an error naming
    /// `file:line:column`.
    pub fn load(path: &std::path::Path) -> Result<Self, String> {
        let f = match crate::files::open_input(path, "a JSON state file") {
            Ok(f) => f,
            Err(_) if !path.exists() && path.symlink_metadata().is_err() => return Ok(Self::default()),
            Err(e) => return Err(e),
        };
        let mut text = String::new();
        std::io::Read::read_to_string(&mut std::io::Read::take(f, MAX_STATE_BYTES + 1), &mut text)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        if text.len() as u64 > MAX_STATE_BYTES {
            return Err(format!(
                "{}: longer than {MAX_STATE_BYTES} bytes; expected a JSON state file",
                path.display()
            ));
        }
        serde_json::from_str(&text).map_err(|e| {
            // The place goes in front, as for logs; serde's message ends with it.
            let m = e.to_string();
            let what = m.rsplit_once(" at line ").map_or(m.as_str(), |(w, _)| w);
            format!(
                "{}:{}:{}: {what}; expected the JSON written by 'send'",
                path.display(),
                e.line(),
                e.column()
            )
        })
    }

    /// Saves the state file (complete or not at all).
    pub fn save(&self, path: &std::path::Path) -> Result<(), String> {
        let s = serde_json::to_string_pretty(self).map_err(|e| e.to_string())?;
        crate::files::write_atomic(path, s.as_bytes())
    }

    /// Checks value ranges before they hit the bus (encode would saturate silently-ish).
    pub fn validate(&self) -> Result<(), String> {
        let range = |name: &str, v: f32, lo: f32, hi: f32| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(format!("{name} {v} outside {lo}..={hi}"))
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
            return Err(scenario_error(self.scenario.into()));
        }
        if !self.wind_dir.is_finite() {
            return Err(format!("wind direction {} is not finite", self.wind_dir));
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
        assert!(parse_faults(&["bogus".into()]).unwrap_err().contains("lever-hoist-break"));
        let s = Settings { wind_mean: 80.0, ..Default::default() };
        assert!(s.validate().is_err());
        let s = Settings { gust: f32::NAN, ..Default::default() };
        assert!(s.validate().is_err());
    }
}
