//! The station's messages, one serialisable type each for a state, a score and a command,
//! each carrying the cab's id (a later transport can carry them for several cabs), and the
//! name tables they use.

use super::scene::BayView;
use crate::bridge::{flags, Mirror, VisualState};
use crate::instructor::{ASSIST_NAMES, FAULT_NAMES};
use crate::records::query::MoveFigures;
use crate::wbv::ExposureSummary;
use protocol::{alarm, fault, CtrlMode, InstructorCmd, MoveScore};
use serde::{Deserialize, Serialize};

/// Latched fault bits (`protocol::fault`) by name.
pub const FAULT_BITS: [(u16, &str); 10] = [
    (fault::ESTOP, "estop"),
    (fault::LEVER_HOIST, "lever_hoist"),
    (fault::LEVER_TROLLEY, "lever_trolley"),
    (fault::LEVER_GANTRY, "lever_gantry"),
    (fault::SERVO, "servo"),
    (fault::CYL_END_SWITCH, "cyl_end_switch"),
    (fault::CYL_FOLLOWING, "cyl_following"),
    (fault::TIMING, "timing"),
    (fault::FINAL_LIMIT, "final_limit"),
    (fault::MODEL, "model"),
];
/// Alarm bits (`protocol::alarm`) by name.
pub const ALARM_BITS: [(u16, &str); 9] = [
    (alarm::OVERLOAD, "overload"),
    (alarm::WIND, "wind"),
    (alarm::HOST_LOST, "host_lost"),
    (alarm::ZERO_INTERLOCK, "zero_interlock"),
    (alarm::SLOWDOWN, "slowdown"),
    (alarm::LEVER, "lever"),
    (alarm::LOCK_REFUSED, "lock_refused"),
    (alarm::CAN_TX_DROP, "can_tx_drop"),
    (alarm::CAN_RX_REJECT, "can_rx_reject"),
];

/// The names of the set bits.
pub fn names(bits: u16, table: &[(u16, &'static str)]) -> Vec<&'static str> {
    table.iter().filter(|(b, _)| bits & b != 0).map(|(_, n)| *n).collect()
}

/// The injection names (`instructor::FAULT_NAMES`) of `protocol::inject` bits.
pub fn inject_names(bits: u16) -> Vec<&'static str> {
    FAULT_NAMES.iter().filter(|(_, b)| bits & b != 0).map(|(n, _)| *n).collect()
}

/// The assist names ([`ASSIST_NAMES`]) of the bits on in a frame's assist-set field.
pub fn assist_names(bits: u8) -> Vec<&'static str> {
    let on = protocol::assist_flags(bits);
    ASSIST_NAMES.iter().zip(on).filter(|(_, on)| *on).map(|(n, _)| *n).collect()
}

/// Frames the mirror could not use or found wrong, and cycles cut short.
pub fn bus_errors(s: &crate::bridge::Stats) -> u64 {
    s.unknown_id + s.wrong_length + s.invalid_value + s.bad_crc + s.bad_counter + s.incomplete_cycles
}

/// What the source adds to the bus's state.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct CabExtras {
    /// Bus errors seen so far (frames that did not decode, rejected or lost frames).
    pub bus_errors: u64,
    /// The seat's whole-body vibration exposure so far.
    pub wbv: ExposureSummary,
}

/// The instructor settings as the cab receives them: the last `InstructorCmd` on the bus
/// that passed its CRC and counter checks.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Commanded {
    /// Mean wind [m/s].
    pub wind_mean: f32,
    /// Direction it blows towards \[deg\], 0…360, counter-clockwise from +x.
    pub wind_dir_deg: f32,
    /// Gust intensity σ/mean.
    pub gust: f32,
    /// Freeze requested.
    pub freeze: bool,
    /// Scenario number.
    pub scenario: u8,
    /// Injected faults by name.
    pub inject: Vec<&'static str>,
    /// Assists requested by name.
    pub assists: Vec<&'static str>,
}

impl From<&InstructorCmd> for Commanded {
    fn from(c: &InstructorCmd) -> Self {
        Commanded {
            wind_mean: c.wind_mean,
            wind_dir_deg: c.wind_dir.to_degrees(),
            gust: c.gust,
            freeze: c.freeze,
            scenario: c.scenario,
            inject: inject_names(c.fault_inject),
            assists: assist_names(c.assists),
        }
    }
}

/// The cab's inputs as its lever echo reports them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CabInputs {
    /// Key switch on.
    pub key: bool,
    /// The e-stop loop reads open (an injected e-stop included).
    pub estop_open: bool,
    /// Reset button pressed.
    pub reset: bool,
    /// Every healthy lever in neutral (the zero interlock is satisfied).
    pub zero_ok: bool,
    /// Lock and unlock buttons held.
    pub lock: bool,
    #[allow(missing_docs)]
    pub unlock: bool,
}

/// The spreader as the cab reports it (`SpreaderState`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SpreaderView {
    /// Standing on a support.
    pub landed: bool,
    /// Landed within the alignment tolerance of the active target.
    pub aligned: bool,
    /// Twistlocks locked (a container is carried).
    pub locked: bool,
    /// In the side of a support.
    pub collision: bool,
    /// Lock requests refused so far.
    pub lock_refused: u8,
    /// The active target's index, none when every target is done.
    pub target: Option<u8>,
    /// Payload position minus the active target's centre (x, y) \[m\].
    pub align_err: [f32; 2],
}

/// What the cab's frames say beyond the datagram's fields.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct CabEcho {
    /// Assists the cab has on (`CtrlStatus`).
    pub assists: Vec<&'static str>,
    /// Inputs (`LeverEcho`), none before the first.
    pub inputs: Option<CabInputs>,
    /// The spreader (`SpreaderState`), none before the first.
    pub spreader: Option<SpreaderView>,
    /// The instructor settings on the bus, none before the first `InstructorCmd`.
    pub instructor: Option<Commanded>,
}

impl CabEcho {
    /// What `m` has seen so far.
    pub fn of(m: &Mirror) -> CabEcho {
        CabEcho {
            assists: m.status.map_or_else(Vec::new, |s| assist_names(s.assists)),
            inputs: m.levers.map(|l| CabInputs {
                key: l.key,
                estop_open: l.e_stop,
                reset: l.reset,
                zero_ok: l.zero_ok,
                lock: l.lock,
                unlock: l.unlock,
            }),
            spreader: m.spreader.map(|s| SpreaderView {
                landed: s.landed,
                aligned: s.aligned,
                locked: s.locked,
                collision: s.collision,
                lock_refused: s.lock_refused,
                target: (s.target != u8::MAX).then_some(s.target),
                align_err: [s.align_err_x, s.align_err_y],
            }),
            instructor: m.instructor.as_ref().map(Commanded::from),
        }
    }
}

/// One state of one cab: the UDP datagram's fields (same names) and the rest by name.
#[derive(Debug, Clone, Serialize)]
pub struct StateMsg {
    /// Message kind, `"state"`.
    #[serde(rename = "type")]
    pub kind: &'static str,
    /// The cab's id.
    pub cab: String,
    /// Time \[s\] (the datagram's `time`).
    pub t: f64,
    /// The datagram's fields.
    #[serde(flatten)]
    pub visual: VisualState,
    /// Frozen by the instructor.
    pub frozen: bool,
    /// The cab sees the host heartbeat.
    pub host_ok: bool,
    /// `mode` by name.
    pub mode_name: &'static str,
    /// `faults` by name.
    pub fault_names: Vec<&'static str>,
    /// `alarms` by name.
    pub alarm_names: Vec<&'static str>,
    /// The cab's other frames.
    #[serde(flatten)]
    pub echo: CabEcho,
    /// Bus errors and vibration exposure.
    #[serde(flatten)]
    pub extras: CabExtras,
}

impl StateMsg {
    /// The state message of `v`.
    pub fn new(cab: &str, v: VisualState, echo: CabEcho, extras: CabExtras) -> StateMsg {
        StateMsg {
            kind: "state",
            cab: cab.into(),
            t: v.time,
            visual: v,
            frozen: v.flags & flags::FROZEN != 0,
            host_ok: v.flags & flags::HOST_OK != 0,
            mode_name: mode_name(v.mode),
            fault_names: names(v.faults, &FAULT_BITS),
            alarm_names: names(v.alarms, &ALARM_BITS),
            echo,
            extras,
        }
    }
}

/// `CtrlMode`'s raw value by the DBC's name; "unknown" for a value the DBC does not define.
pub fn mode_name(raw: u8) -> &'static str {
    CtrlMode::from_raw(raw).map_or("unknown", CtrlMode::name)
}

/// One scored move of one cab (the cab's `MoveScore` frame).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScoreMsg {
    /// Message kind, `"score"`.
    #[serde(rename = "type")]
    pub kind: &'static str,
    /// The cab's id.
    pub cab: String,
    /// 1-based move number.
    pub n: usize,
    /// Time the frame arrived \[s\].
    pub t: f64,
    /// What the cab measured.
    #[serde(flatten)]
    pub figures: MoveFigures,
    /// Met every criterion of the run's drill (none: the run has no criteria).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pass: Option<bool>,
    /// The criteria it failed.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub failed: Vec<String>,
}

impl ScoreMsg {
    /// The `MoveScore` it carries (the assists aside, which it does not).
    pub fn score(&self) -> MoveScore {
        self.figures.score()
    }

    /// The score graded against `criteria`.
    pub fn graded(mut self, criteria: Option<&crate::records::Criteria>, s: &MoveScore) -> ScoreMsg {
        if let Some(c) = criteria {
            let f = c.judge(s);
            self.pass = Some(f.is_empty());
            self.failed = f.iter().map(|f| f.criterion.to_string()).collect();
        }
        self
    }

    /// The `n`th score of `cab`, arrived at `t`.
    pub fn new(cab: &str, n: usize, t: f64, s: &MoveScore) -> ScoreMsg {
        ScoreMsg {
            kind: "score",
            cab: cab.into(),
            n,
            t,
            figures: MoveFigures::of(s),
            pass: None,
            failed: Vec::new(),
        }
    }
}

/// Wind as the instructor sets it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wind {
    /// Mean speed [m/s].
    pub mean: Option<f32>,
    /// Direction it blows towards \[deg\], counter-clockwise from +x.
    pub dir_deg: Option<f32>,
    /// Gust intensity σ/mean.
    pub gust: Option<f32>,
}

/// The trainee's levers (−1…1) and twistlock buttons, in `sitl serve` only.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Levers {
    /// Hoist, positive hoisting up.
    pub hoist: f32,
    /// Trolley, positive towards +x (seaside).
    pub trolley: f32,
    /// Gantry, positive towards +y.
    pub gantry: f32,
    /// Lock button held.
    pub lock: bool,
    /// Unlock button held.
    pub unlock: bool,
}

/// One instructor command for one cab; every key is optional, at least one is given.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommandMsg {
    /// The cab (default: the one served).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cab: Option<String>,
    /// Freeze on/off.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub freeze: Option<bool>,
    /// Reset (a rising edge of the reset bit).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reset: Option<bool>,
    /// Wind.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wind: Option<Wind>,
    /// Injected faults by name (`host_bridge::instructor::FAULT_NAMES`); `[]` clears.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inject: Option<Vec<String>>,
    /// Scenario number.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scenario: Option<u8>,
    /// Crane assists switched on by name (`sway`, `positioning`, `soft-landing`); `[]` switches
    /// every one off.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub assists: Option<Vec<String>>,
    /// Levers (emulated cab only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub levers: Option<Levers>,
    /// Restart the emulated cab with another run (`sitl serve` only; given alone).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run: Option<RunChoice>,
    /// Clear faults and reset: release every injection, wait for the cab to read its inputs
    /// healthy, reset, and answer with the mode reached or what blocks it (given alone).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clear: Option<bool>,
}

/// A run to restart an emulated cab with: `"default"`, `{"scenario": NAME}` or
/// `{"drill": NAME}`, NAME as [`RunList`] gives it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", deny_unknown_fields)]
pub enum RunChoice {
    /// The built-in run.
    Default,
    /// A scenario file.
    Scenario(String),
    /// A drill file.
    Drill(String),
}

/// The runs on offer (`GET /api/runs`).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RunList {
    /// Whether runs can be chosen here at all.
    pub choosable: bool,
    /// The library's name (not its path), or why nothing can be chosen.
    pub library: String,
    /// Scenario names.
    pub scenarios: Vec<String>,
    /// Drill names.
    pub drills: Vec<String>,
}

/// One run of the cab as the station shows it.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct RunInfo {
    /// Shown on the page and in the debrief.
    pub title: String,
    /// The choice it was started with (none: a real cab's own program).
    pub choice: Option<RunChoice>,
    /// Its bay, when known (an emulated cab's); none on a real bus.
    pub bay: Option<BayView>,
    /// A scripted lever series drives the levers until this cab time \[s\] (a scenario's
    /// `[[lever]]` rows); pages are view-only meanwhile.
    pub script_levers_until: Option<f64>,
    /// The drill's assessment criteria: each score is graded against them.
    pub criteria: Option<crate::records::Criteria>,
    /// Moves the drill has (its targets).
    pub expected_moves: Option<usize>,
}
