//! Scenario files (TOML): the trainee's targets or a lever time series, wind and gusts,
//! injected faults and when. Unknown keys are errors, values are checked against the
//! crane's envelope (`crate::envelope`); every error names file:line:column.
//!
//! ```toml
//! seed = 3
//! max_time = 400.0          # s
//! [start]                   # initial trolley x, gantry y, rope l [m]
//! x = 45.0
//! y = 50.0
//! l = 20.0
//! [[target]]                # or [[lever]] rows: t, hoist, trolley, gantry in −1…1
//! name = "pick"
//! x = 45.0
//! l = 30.0
//! [[event]]
//! t = 10.0
//! wind = { mean = 12.0, dir = 1.57, gust = 0.15 }
//! [[event]]
//! t = 60.0
//! inject = ["estop"]        # host-bridge's fault names; [] clears
//! ```
//!
//! Other events: `estop_open`, `reset`, `key`, `freeze` (bools); `assists = ["sway",
//! "positioning", "soft-landing"]` (the instructor's assists; `[]` switches them off); `estop_chatter = {
//! duration, open_ms, period_ms }`; `wiring = { axis, fault }`; `heartbeat`; `bus = {
//! loss_to_host, loss_to_cab, corrupt_to_host, corrupt_to_cab, delay_us, bus_off, tx_error
//! }`; `flood = { id, len, duration, period_us }`; `stall_us`; `tick_cost_us`; `servo = {
//! jam, feedback, feedback_offset, ready }`. Top level: `levers_csv = "run.csv"` (columns
//! t,hoist,trolley,gantry, relative to the scenario file), `levers_between = "hold"` or
//! `"interpolate"`, `[servo] position` (where the seat stands at power-up).

use super::cycle::{Action, Between, CycleSetup, Event, LeverSeries, ServoAction};
use super::operator::Target;
use crate::csv::CsvError;
use crate::emu::adc::Wiring;
use crate::emu::bus::BusFaults;
use crate::emu::servo::FeedbackFault;
use crate::envelope::{self, outside_time, within, Outside, Quantity};
use crate::files::{cut_message, InputError, Location, Place};
use model_core::State;
use serde::Deserialize;
use std::fmt;
use std::path::Path;
use toml::Spanned;

type Sp<T> = Spanned<T>;

/// Why a scenario file is refused; shown `FILE:LINE:COLUMN: what`, the value's place.
#[derive(Debug)]
pub enum ScenarioError {
    /// The file (or its `levers_csv`) cannot be read.
    Input(InputError),
    /// Not TOML, or a key or a type the format does not have.
    Toml(Box<TomlError>),
    /// A start or target outside the crane's envelope.
    Envelope(Outside),
    /// A value beyond its range: shown `KEY = VALUE: EXPECTED`.
    Bounds { at: Location, key: String, value: String, expected: String },
    /// A `[[lever]]` time not after the one before it.
    Order { at: Location, t: f32, after: f32 },
    /// Keys that exclude or need each other.
    Conflict { at: Location, message: &'static str },
    /// A value that breaks a rule of its table (`max_time`, `[servo]`, chatter, flood, jam).
    Rule { at: Location, message: String },
    /// A fault or assist name that does not exist; `key` is the list's key.
    UnknownName { at: Location, key: String, message: String },
    /// The `levers_csv` file.
    LeverCsv(LeverCsvError),
}

/// `AT: WHAT`, `what` cut to [`crate::files::MAX_MESSAGE_CHARS`].
pub(crate) fn placed(f: &mut fmt::Formatter<'_>, at: &Location, what: fmt::Arguments) -> fmt::Result {
    write!(f, "{at}: {}", cut_message(&what.to_string()))
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Input(e) => e.fmt(f),
            Self::Toml(e) => e.fmt(f),
            Self::Envelope(e) => e.fmt(f),
            Self::Bounds { at, key, value, expected } => {
                placed(f, at, format_args!("{key} = {value}: {expected}"))
            }
            Self::Order { at, t, after } => {
                placed(f, at, format_args!("[[lever]] t = {t}: t must increase (after {after})"))
            }
            Self::Conflict { at, message } => placed(f, at, format_args!("{message}")),
            Self::Rule { at, message } => placed(f, at, format_args!("{message}")),
            Self::UnknownName { at, key, message } => placed(f, at, format_args!("{key}: {message}")),
            Self::LeverCsv(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for ScenarioError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Input(e) => Some(e),
            Self::Toml(e) => Some(e.as_ref()),
            Self::LeverCsv(e) => Some(e),
            Self::Envelope(e) => Some(e),
            _ => None,
        }
    }
}

impl From<InputError> for ScenarioError {
    fn from(e: InputError) -> Self {
        Self::Input(e)
    }
}

impl From<Outside> for ScenarioError {
    fn from(e: Outside) -> Self {
        Self::Envelope(e)
    }
}

impl From<LeverCsvError> for ScenarioError {
    fn from(e: LeverCsvError) -> Self {
        Self::LeverCsv(e)
    }
}

/// A TOML syntax or type error (scenario, drill and parameter files), at its place.
#[derive(Debug)]
pub struct TomlError {
    pub at: Location,
    /// toml's message on one line.
    pub message: String,
    pub source: toml::de::Error,
}

impl TomlError {
    pub fn new(path: &Path, text: &str, e: toml::de::Error) -> Self {
        let (line, col) = e.span().map_or((1, 1), |s| line_col(text, s.start));
        let msg = e.message().trim().replace('\n', "; ");
        let message = if msg.is_empty() {
            "not valid TOML here (a syntax error or a control character)".into()
        } else {
            msg
        };
        Self { at: Location { path: path.to_path_buf(), line, col }, message, source: e }
    }
}

impl fmt::Display for TomlError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        placed(f, &self.at, format_args!("{}", self.message))
    }
}

impl std::error::Error for TomlError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.source)
    }
}

/// Why a lever CSV (`levers_csv`, `sitl drive`'s series) is refused, at its place.
#[derive(Debug)]
pub enum LeverCsvError {
    Input(InputError),
    /// Header, cells or `t` order (the CSV reader's checks).
    Csv(CsvError),
    /// A negative `t`.
    Negative {
        at: Location,
    },
    /// A `t` that would take the run beyond `--max-sim-time`.
    TooLate {
        at: Location,
        t: f64,
    },
    /// Rows less than a tick apart.
    TooClose {
        at: Location,
    },
    /// A lever position outside −1…1.
    Lever {
        at: Location,
        column: String,
        value: f64,
    },
}

impl fmt::Display for LeverCsvError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Input(e) => e.fmt(f),
            Self::Csv(e) => e.fmt(f),
            Self::Negative { at } => write!(f, "{at}: `t` must not be negative"),
            Self::TooLate { at, t } => {
                write!(f, "{at}: `t` = {t}: the run would end beyond --max-sim-time (5 s after the last row)")
            }
            Self::TooClose { at } => {
                write!(f, "{at}: rows must be at least 1 ms apart (the Controller's tick)")
            }
            Self::Lever { at, column, value } => {
                write!(f, "{at}: `{column}` is a lever position in -1…1, found {value}")
            }
        }
    }
}

impl std::error::Error for LeverCsvError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Input(e) => Some(e),
            Self::Csv(e) => Some(e),
            _ => None,
        }
    }
}

/// An assist name that [`protocol::ASSIST_NAMES`] does not hold.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownAssist(pub String);

impl fmt::Display for UnknownAssist {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "unknown assist {:?}; known: {}", self.0, protocol::ASSIST_NAMES.join(", "))
    }
}

impl std::error::Error for UnknownAssist {}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    seed: Option<u64>,
    max_time: Option<Sp<f64>>,
    start: Option<Start>,
    #[serde(default)]
    target: Vec<Sp<TargetRow>>,
    #[serde(default)]
    lever: Vec<Sp<LeverRow>>,
    #[serde(default)]
    event: Vec<EventRow>,
    levers_csv: Option<Sp<String>>,
    levers_between: Option<Sp<BetweenName>>,
    servo: Option<Sp<ServoStart>>,
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
enum BetweenName {
    Interpolate,
    Hold,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ServoStart {
    position: f32,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ChatterRow {
    duration: f64,
    open_ms: u32,
    period_ms: u32,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FloodRow {
    id: u16,
    #[serde(default = "eight")]
    len: u8,
    duration: f64,
    #[serde(default)]
    period_us: u64,
}

fn eight() -> u8 {
    8
}

#[derive(Deserialize, Clone, Copy, PartialEq)]
#[serde(rename_all = "lowercase")]
enum FeedbackName {
    Ok,
    Stuck,
    Rail,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ServoRow {
    /// Jammed for this long [s].
    jam: Option<f64>,
    feedback: Option<FeedbackName>,
    feedback_offset: Option<f32>,
    ready: Option<bool>,
}

/// A start position table `{ x, y, l }` (also used by drill files).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Start {
    pub(crate) x: Sp<f32>,
    pub(crate) y: Sp<f32>,
    pub(crate) l: Sp<f32>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TargetRow {
    name: String,
    x: Sp<f32>,
    l: Sp<f32>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LeverRow {
    t: Sp<f32>,
    hoist: Option<Sp<f32>>,
    trolley: Option<Sp<f32>>,
    gantry: Option<Sp<f32>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct WindRow {
    mean: Sp<f32>,
    dir: Option<Sp<f32>>,
    gust: Option<Sp<f32>>,
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
enum AxisName {
    Hoist,
    Trolley,
    Gantry,
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
enum WiringName {
    Ok,
    Break,
    Short,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct WiringRow {
    axis: AxisName,
    fault: WiringName,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct BusRow {
    #[serde(default)]
    loss_to_host: f32,
    #[serde(default)]
    loss_to_cab: f32,
    #[serde(default)]
    corrupt_to_host: f32,
    #[serde(default)]
    corrupt_to_cab: f32,
    #[serde(default)]
    delay_us: u64,
    #[serde(default)]
    bus_off: bool,
    #[serde(default)]
    tx_error: f32,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct EventRow {
    t: Sp<f64>,
    wind: Option<WindRow>,
    inject: Option<Sp<Vec<String>>>,
    estop_open: Option<bool>,
    reset: Option<bool>,
    wiring: Option<WiringRow>,
    heartbeat: Option<bool>,
    bus: Option<Sp<BusRow>>,
    tick_cost_us: Option<Sp<u32>>,
    key: Option<bool>,
    freeze: Option<bool>,
    estop_chatter: Option<Sp<ChatterRow>>,
    stall_us: Option<Sp<u64>>,
    flood: Option<Sp<FloodRow>>,
    servo: Option<Sp<ServoRow>>,
    assists: Option<Sp<Vec<String>>>,
}

/// Assist names ([`protocol::ASSIST_NAMES`]) into the set.
pub fn parse_assists(names: &[String]) -> Result<firmware::AssistSet, UnknownAssist> {
    let mut on = [false; protocol::ASSIST_NAMES.len()];
    for n in names {
        let i = protocol::assist_index(n).ok_or_else(|| UnknownAssist(n.clone()))?;
        on[i] = true;
    }
    Ok(firmware::AssistSet::from_flags(on))
}

pub(crate) use crate::files::line_col;

/// Longest tick cost and stall accepted [µs] (a tick of 100 ms, a stall of a minute).
const MAX_TICK_COST_US: u32 = 100_000;
const MAX_STALL_US: u64 = 60_000_000;
/// Longest bus delay and flood period accepted [µs]: a second, past every link timeout.
const MAX_BUS_DELAY_US: u64 = 1_000_000;
const MAX_FLOOD_PERIOD_US: u64 = 1_000_000;
/// Largest seat feedback offset [m]: twice the ±50 mm stroke (beyond it reads as a rail).
const MAX_FEEDBACK_OFFSET_M: f32 = 0.1;
/// E-stop chatter periods a scenario may hold in all (each one two level changes in memory):
/// about 28 minutes at the shortest period of 2 ms.
const MAX_CHATTER_PERIODS: u64 = 1_000_000;

/// Parses scenario text (named `path` in errors), runs bounded by the default
/// [`crate::envelope::MAX_SIM_TIME`].
pub fn parse(path: &Path, text: &str) -> Result<CycleSetup, ScenarioError> {
    parse_limited(path, text, crate::envelope::MAX_SIM_TIME)
}

/// Parses scenario text; the run (`max_time`, the last lever row, every event) must end
/// within `limit` simulated seconds.
pub fn parse_limited(path: &Path, text: &str, limit: f64) -> Result<CycleSetup, ScenarioError> {
    let f: File =
        toml::from_str(text).map_err(|e| ScenarioError::Toml(Box::new(TomlError::new(path, text, e))))?;
    let p = Place { path, text };
    let mut s = CycleSetup::trainee_cycle();
    if let Some(seed) = f.seed {
        s.seed = seed;
        s.cfg.wind_seed = seed;
    }
    if let Some(m) = &f.max_time {
        s.max_time = max_time(&p, m, limit)?;
    }
    if let Some(st) = &f.start {
        let params = s.cfg.params;
        let (x, y, l) = (
            within(&p, &params, &st.x, Quantity::X, "[start] x")?,
            within(&p, &params, &st.y, Quantity::Y, "[start] y")?,
            within(&p, &params, &st.l, Quantity::L, "[start] l")?,
        );
        s.cfg.initial = State::at_rest(x, y, l);
    }
    if let Some(sv) = &f.servo {
        s.servo_start = servo_start(&p, &s.cfg.params, sv)?;
    }
    levers(&p, &f, limit, &mut s)?;
    let mut chatter_periods = 0u64;
    for (i, e) in f.event.into_iter().enumerate() {
        let end = s.max_time;
        event(&p, i + 1, e, (limit, end), &mut chatter_periods, &mut s.events)?;
    }
    Ok(s)
}

fn max_time(p: &Place, m: &Sp<f64>, limit: f64) -> Result<f64, ScenarioError> {
    let v = *m.get_ref();
    if v.is_nan() || v <= 0.0 {
        return Err(rule(p.loc(m.span()), "max_time must be a positive number of seconds"));
    }
    if let Some(e) = outside_time(v, limit) {
        return Err(bounds(p.loc(m.span()), "max_time", format!("{} s", envelope::num(v)), e));
    }
    Ok(v)
}

fn servo_start(p: &Place, params: &model_core::Params, sv: &Sp<ServoStart>) -> Result<f32, ScenarioError> {
    let pos = sv.get_ref().position;
    let full = firmware::Limits::from_params(params).cylinder.full_stroke;
    if !(pos.is_finite() && pos.abs() <= full) {
        return Err(rule(
            p.loc(sv.span()),
            format!("[servo] position must be within ±{full} m (the stroke)"),
        ));
    }
    Ok(pos)
}

/// What the trainee does: `[[target]]` rows, `[[lever]]` rows or a `levers_csv`, one of them.
fn levers(p: &Place, f: &File, limit: f64, s: &mut CycleSetup) -> Result<(), ScenarioError> {
    if let Some(b) = &f.levers_between {
        if f.lever.is_empty() && f.levers_csv.is_none() {
            return Err(conflict(p.loc(b.span()), "levers_between needs [[lever]] rows or levers_csv"));
        }
    }
    s.between = match f.levers_between.as_ref().map(|b| *b.get_ref()) {
        Some(BetweenName::Hold) => Between::Hold,
        _ => Between::Interpolate,
    };
    if let Some(csv) = &f.levers_csv {
        if !f.lever.is_empty() || !f.target.is_empty() {
            return Err(conflict(
                p.loc(csv.span()),
                "levers_csv replaces [[lever]] and [[target]]: give one of them",
            ));
        }
        let file = p.path.parent().unwrap_or(Path::new(".")).join(csv.get_ref());
        let series =
            lever_csv_limited(&file, if f.max_time.is_some() { f64::INFINITY } else { limit - 5.0 })?;
        let last = series.last().map_or(0.0, |r| r[0]);
        s.levers = Some(series);
        s.targets.clear();
        s.max_time = f.max_time.as_ref().map_or(f64::from(last) + 5.0, |m| *m.get_ref());
    }
    if let (Some(t), false) = (f.target.first(), f.lever.is_empty()) {
        return Err(conflict(
            p.loc(t.span()),
            "give either [[target]] (the trainee) or [[lever]] (a lever series), not both",
        ));
    }
    if !f.target.is_empty() {
        let mut targets = Vec::new();
        for t in &f.target {
            let r = t.get_ref();
            let x = within(p, &s.cfg.params, &r.x, Quantity::X, &format!("[[target]] \"{}\" x", r.name))?;
            let l = within(p, &s.cfg.params, &r.l, Quantity::L, &format!("[[target]] \"{}\" l", r.name))?;
            targets.push(Target { name: r.name.clone(), x, l });
        }
        s.targets = targets;
    }
    if let Some(last) = f.lever.last() {
        let (rows, end) = lever_rows(p, &f.lever, limit)?;
        if f.max_time.is_none() && f64::from(end) + 5.0 > limit {
            return Err(bounds(
                p.loc(last.get_ref().t.span()),
                "[[lever]] t",
                end,
                format!("the run (to 5 s after it) would end beyond --max-sim-time {limit} s"),
            ));
        }
        s.levers = Some(rows);
        s.targets.clear();
        s.max_time = f.max_time.as_ref().map_or(f64::from(end) + 5.0, |m| *m.get_ref());
    }
    Ok(())
}

/// `[[lever]]` rows as `[t, hoist, trolley, gantry]`, and the last row's time.
fn lever_rows(p: &Place, rows: &[Sp<LeverRow>], limit: f64) -> Result<(LeverSeries, f32), ScenarioError> {
    let mut prev = f32::NEG_INFINITY;
    let mut out = Vec::with_capacity(rows.len());
    for r in rows {
        let row = r.get_ref();
        let t = *row.t.get_ref();
        if let Some(e) = outside_time(f64::from(t), limit) {
            return Err(bounds(p.loc(row.t.span()), "[[lever]] t", envelope::num(t.into()), e));
        }
        if t <= prev {
            return Err(ScenarioError::Order { at: p.loc(row.t.span()), t, after: prev });
        }
        prev = t;
        let mut v = [t, 0.0, 0.0, 0.0];
        for (k, (name, lever)) in [("hoist", &row.hoist), ("trolley", &row.trolley), ("gantry", &row.gantry)]
            .into_iter()
            .enumerate()
        {
            if let Some(lever) = lever {
                if !(-1.0..=1.0).contains(lever.get_ref()) {
                    return Err(bounds(
                        p.loc(lever.span()),
                        format!("[[lever]] {name}"),
                        lever.get_ref(),
                        "lever positions are in -1…1",
                    ));
                }
                v[k + 1] = *lever.get_ref();
            }
        }
        out.push(v);
    }
    Ok((out, prev))
}

/// Event `n` (from 1) at its time, each of its actions checked by its own validator, in the
/// file format's order; `(limit, end)`: the bound on the run and the run's end [s].
fn event(
    p: &Place,
    n: usize,
    e: EventRow,
    (limit, end): (f64, f64),
    chatter_periods: &mut u64,
    events: &mut Vec<Event>,
) -> Result<(), ScenarioError> {
    let t = event_time(p, n, &e.t, (limit, end))?;
    let mut push = |action| events.push(Event { t, action });
    if let Some(w) = e.wind {
        push(wind(p, w)?);
    }
    if let Some(names) = e.inject {
        push(inject(p, n, &names)?);
    }
    if let Some(o) = e.estop_open {
        push(Action::EStop(o));
    }
    if e.reset == Some(true) {
        push(Action::Reset);
    }
    if let Some(w) = e.wiring {
        push(wiring(&w));
    }
    if let Some(h) = e.heartbeat {
        push(Action::Heartbeat(h));
    }
    if let Some(b) = e.bus {
        push(bus(p, b)?);
    }
    if let Some(c) = e.tick_cost_us {
        push(Action::TickCost(at_most(p, "tick_cost_us", &c, MAX_TICK_COST_US)?));
    }
    if let Some(k) = e.key {
        push(Action::Key(k));
    }
    if let Some(fr) = e.freeze {
        push(Action::Freeze(fr));
    }
    if let Some(a) = &e.assists {
        push(assists(p, a)?);
    }
    if let Some(c) = e.estop_chatter {
        push(chatter(p, c, (t, limit), chatter_periods)?);
    }
    if let Some(us) = e.stall_us {
        push(Action::Stall(at_most(p, "stall_us", &us, MAX_STALL_US)?));
    }
    if let Some(fl) = e.flood {
        push(flood(p, fl, (t, limit))?);
    }
    let mut unjam = None;
    if let Some(sv) = e.servo {
        let (actions, jam) = servo(p, sv, (t, limit))?;
        actions.into_iter().for_each(&mut push);
        unjam = jam.map(|d| Event { t: t + d, action: Action::Servo(ServoAction::Jam(false)) });
    }
    events.extend(unjam);
    Ok(())
}

/// An event's time: within the run's limit and not after its end.
fn event_time(p: &Place, n: usize, at: &Sp<f64>, (limit, end): (f64, f64)) -> Result<f64, ScenarioError> {
    let t = *at.get_ref();
    if let Some(m) = outside_time(t, limit) {
        return Err(bounds(p.loc(at.span()), format!("[[event]] {n} t"), envelope::num(t), m));
    }
    if t > end {
        return Err(bounds(
            p.loc(at.span()),
            format!("[[event]] {n} t"),
            t,
            format!("after the run's end (max_time {end} s); it would never happen"),
        ));
    }
    Ok(t)
}

/// Faults injected by name.
fn inject(p: &Place, n: usize, names: &Sp<Vec<String>>) -> Result<Action, ScenarioError> {
    let bits =
        host_bridge::instructor::parse_faults(names.get_ref()).map_err(|m| ScenarioError::UnknownName {
            at: p.loc(names.span()),
            key: format!("[[event]] {n} inject"),
            message: m.to_string(),
        })?;
    Ok(Action::Inject(bits))
}

/// The assists switched on, by name.
fn assists(p: &Place, a: &Sp<Vec<String>>) -> Result<Action, ScenarioError> {
    let set = parse_assists(a.get_ref()).map_err(|m| ScenarioError::UnknownName {
        at: p.loc(a.span()),
        key: "assists".into(),
        message: m.to_string(),
    })?;
    Ok(Action::Assists(set))
}

/// A duration [µs] of at most `max`.
fn at_most<T: Copy + PartialOrd + fmt::Display>(
    p: &Place,
    key: &'static str,
    v: &Sp<T>,
    max: T,
) -> Result<T, ScenarioError> {
    if *v.get_ref() > max {
        return Err(bounds(p.loc(v.span()), key, v.get_ref(), format!("expected at most {max} µs")));
    }
    Ok(*v.get_ref())
}

fn bounds(
    at: Location,
    key: impl Into<String>,
    value: impl fmt::Display,
    expected: impl Into<String>,
) -> ScenarioError {
    ScenarioError::Bounds { at, key: key.into(), value: value.to_string(), expected: expected.into() }
}

fn rule(at: Location, message: impl Into<String>) -> ScenarioError {
    ScenarioError::Rule { at, message: message.into() }
}

fn conflict(at: Location, message: &'static str) -> ScenarioError {
    ScenarioError::Conflict { at, message }
}

fn wind(p: &Place, w: WindRow) -> Result<Action, ScenarioError> {
    let (mean_lo, mean_hi) = envelope::wind_mean();
    let (gust_lo, gust_hi) = envelope::gust();
    let tau = std::f32::consts::TAU;
    let mean = *w.mean.get_ref();
    if !(mean_lo..=mean_hi).contains(&f64::from(mean)) {
        return Err(bounds(
            p.loc(w.mean.span()),
            "wind mean",
            mean,
            format!("expected {mean_lo}..={mean_hi} m/s (the DBC's InstructorWindMean)"),
        ));
    }
    let dir = w.dir.as_ref().map_or(0.0, |d| *d.get_ref());
    if let Some(d) = w.dir.as_ref().filter(|_| !(dir.is_finite() && dir.abs() <= tau)) {
        return Err(bounds(p.loc(d.span()), "wind dir", dir, format!("expected -{tau}..={tau} rad")));
    }
    let gust = w.gust.as_ref().map_or(0.0, |g| *g.get_ref());
    if let Some(g) = w.gust.as_ref().filter(|_| !(gust_lo..=gust_hi).contains(&f64::from(gust))) {
        return Err(bounds(
            p.loc(g.span()),
            "wind gust",
            gust,
            format!("expected {gust_lo}..={gust_hi} (the DBC's InstructorGust)"),
        ));
    }
    Ok(Action::Wind { mean, dir, gust })
}

fn wiring(w: &WiringRow) -> Action {
    let axis = match w.axis {
        AxisName::Hoist => 0,
        AxisName::Trolley => 1,
        AxisName::Gantry => 2,
    };
    let fault = match w.fault {
        WiringName::Ok => Wiring::Ok,
        WiringName::Break => Wiring::Break,
        WiringName::Short => Wiring::Short,
    };
    Action::Wiring(axis, fault)
}

fn bus(p: &Place, b: Sp<BusRow>) -> Result<Action, ScenarioError> {
    let span = b.span();
    let b = b.into_inner();
    let probs = [
        ("loss_to_host", b.loss_to_host),
        ("loss_to_cab", b.loss_to_cab),
        ("corrupt_to_host", b.corrupt_to_host),
        ("corrupt_to_cab", b.corrupt_to_cab),
        ("tx_error", b.tx_error),
    ];
    if let Some((name, pr)) = probs.iter().find(|(_, pr)| !(0.0..=1.0).contains(pr)) {
        return Err(bounds(p.loc(span), format!("bus: {name}"), pr, "probabilities are in 0…1"));
    }
    if b.delay_us > MAX_BUS_DELAY_US {
        return Err(bounds(
            p.loc(span),
            "bus: delay_us",
            b.delay_us,
            format!("expected at most {MAX_BUS_DELAY_US} µs"),
        ));
    }
    Ok(Action::Bus(BusFaults {
        loss_to_host: b.loss_to_host,
        loss_to_cab: b.loss_to_cab,
        corrupt_to_host: b.corrupt_to_host,
        corrupt_to_cab: b.corrupt_to_cab,
        delay_us: b.delay_us,
        bus_off: b.bus_off,
        tx_error: b.tx_error,
    }))
}

/// A duration `d` from `t` that ends within `limit`.
fn lasts(d: f64, (t, limit): (f64, f64)) -> bool {
    d > 0.0 && d.is_finite() && t + d <= limit
}

fn chatter(p: &Place, c: Sp<ChatterRow>, at: (f64, f64), periods: &mut u64) -> Result<Action, ScenarioError> {
    let span = c.span();
    let c = c.into_inner();
    if !lasts(c.duration, at) {
        return Err(rule(
            p.loc(span),
            format!(
                "estop_chatter: duration must be a positive number of seconds, ending within --max-sim-time {} s",
                at.1
            ),
        ));
    }
    if c.open_ms == 0 || c.open_ms >= c.period_ms {
        return Err(rule(p.loc(span), "estop_chatter: open_ms must be above 0 and below period_ms"));
    }
    *periods += (c.duration / (f64::from(c.period_ms) * 1e-3)).ceil() as u64;
    if *periods > MAX_CHATTER_PERIODS {
        return Err(rule(
            p.loc(span),
            format!(
                "estop_chatter: {periods} open/close periods in this scenario so far; at most {MAX_CHATTER_PERIODS} (shorten duration or lengthen period_ms)"
            ),
        ));
    }
    Ok(Action::EStopChatter { duration: c.duration, open_ms: c.open_ms, period_ms: c.period_ms })
}

fn flood(p: &Place, fl: Sp<FloodRow>, at: (f64, f64)) -> Result<Action, ScenarioError> {
    let span = fl.span();
    let fl = fl.into_inner();
    if fl.id > 0x7FF || fl.len > 8 {
        return Err(rule(p.loc(span), "flood: id is an 11-bit identifier (0…0x7FF), len 0…8"));
    }
    if !lasts(fl.duration, at) {
        return Err(rule(
            p.loc(span),
            format!(
                "flood: duration must be a positive number of seconds, ending within --max-sim-time {} s",
                at.1
            ),
        ));
    }
    if fl.period_us > MAX_FLOOD_PERIOD_US {
        return Err(bounds(
            p.loc(span),
            "flood: period_us",
            fl.period_us,
            format!("expected at most {MAX_FLOOD_PERIOD_US} µs"),
        ));
    }
    Ok(Action::Flood { id: fl.id, len: fl.len, duration: fl.duration, period_us: fl.period_us })
}

/// The seat's faults, in order, and how long a jam lasts [s].
fn servo(p: &Place, sv: Sp<ServoRow>, at: (f64, f64)) -> Result<(Vec<Action>, Option<f64>), ScenarioError> {
    let span = sv.span();
    let sv = sv.into_inner();
    if sv.jam.is_none() && sv.feedback.is_none() && sv.feedback_offset.is_none() && sv.ready.is_none() {
        return Err(conflict(p.loc(span), "servo: give jam, feedback, feedback_offset or ready"));
    }
    if sv.feedback.is_some() && sv.feedback_offset.is_some() {
        return Err(conflict(p.loc(span), "servo: feedback and feedback_offset exclude each other"));
    }
    let mut actions = Vec::new();
    if let Some(d) = sv.jam {
        if !lasts(d, at) {
            return Err(rule(
                p.loc(span),
                "servo: jam is how long the cylinder stays jammed, in seconds > 0 (within --max-sim-time)",
            ));
        }
        actions.push(Action::Servo(ServoAction::Jam(true)));
    }
    let fb = match (sv.feedback, sv.feedback_offset) {
        (Some(FeedbackName::Ok), _) => Some(FeedbackFault::Ok),
        (Some(FeedbackName::Stuck), _) => Some(FeedbackFault::Stuck),
        (Some(FeedbackName::Rail), _) => Some(FeedbackFault::Rail),
        (None, Some(o)) if o.abs() <= MAX_FEEDBACK_OFFSET_M => Some(FeedbackFault::Offset(o)),
        (None, Some(o)) => {
            return Err(bounds(
                p.loc(span),
                "servo: feedback_offset",
                o,
                format!("expected -{MAX_FEEDBACK_OFFSET_M}…{MAX_FEEDBACK_OFFSET_M} m"),
            ))
        }
        (None, None) => None,
    };
    if let Some(fb) = fb {
        actions.push(Action::Servo(ServoAction::Feedback(fb)));
    }
    if let Some(r) = sv.ready {
        actions.push(Action::Servo(ServoAction::Ready(r)));
    }
    Ok((actions, sv.jam))
}

/// Reads a recorded lever series: columns t,hoist,trolley,gantry (s, −1…1), rows at
/// least 1 ms apart; errors name file:line:column.
pub fn lever_csv(path: &Path) -> Result<LeverSeries, LeverCsvError> {
    lever_csv_limited(path, f64::INFINITY)
}

/// [`lever_csv`] with the last row at most `limit` seconds.
pub fn lever_csv_limited(path: &Path, limit: f64) -> Result<LeverSeries, LeverCsvError> {
    let text = crate::files::read_input(path).map_err(LeverCsvError::Input)?;
    lever_csv_text(path, &text, limit)
}

/// [`lever_csv_limited`] of `text` (named `path` in errors).
pub fn lever_csv_text(path: &Path, text: &str, limit: f64) -> Result<LeverSeries, LeverCsvError> {
    const COLS: [&str; 4] = ["t", "hoist", "trolley", "gantry"];
    let table = crate::csv::parse(path, text, &COLS, &[]).map_err(LeverCsvError::Csv)?;
    let idx: Vec<usize> = COLS.iter().filter_map(|c| table.column(c)).collect();
    // The data lines as the parser counts them, for the places of range errors.
    let lines = crate::csv::data_lines(text).skip(1);
    let mut out: LeverSeries = Vec::with_capacity(table.rows.len());
    let mut prev_t: Option<f64> = None;
    for (row, (n, line)) in table.rows.iter().zip(lines) {
        let cell_col = |k: usize| line.split(',').take(k).map(|c| c.chars().count() + 1).sum::<usize>() + 1;
        let r = [row[idx[0]], row[idx[1]], row[idx[2]], row[idx[3]]];
        let at = |k: usize| Location { path: path.to_path_buf(), line: n + 1, col: cell_col(k) };
        if r[0] < 0.0 {
            return Err(LeverCsvError::Negative { at: at(idx[0]) });
        }
        if r[0] > limit {
            return Err(LeverCsvError::TooLate { at: at(idx[0]), t: r[0] });
        }
        // Against the previous row as written, not its f32: 0.032 then 0.033 is 1 ms.
        if let Some(p) = prev_t {
            if r[0] - p < 1e-3 - 1e-9 {
                return Err(LeverCsvError::TooClose { at: at(idx[0]) });
            }
        }
        prev_t = Some(r[0]);
        for (k, v) in [1, 2, 3].iter().map(|&k| (idx[k], r[k])) {
            if !(-1.0..=1.0).contains(&v) {
                return Err(LeverCsvError::Lever { at: at(k), column: table.columns[k].clone(), value: v });
            }
        }
        out.push([r[0] as f32, r[1] as f32, r[2] as f32, r[3] as f32]);
    }
    Ok(out)
}

/// The files a scenario file reads besides itself (its `levers_csv`).
pub fn input_files(path: &Path) -> Vec<std::path::PathBuf> {
    let Ok(text) = crate::files::read_input(path) else { return Vec::new() };
    let Ok(t) = toml::from_str::<toml::Table>(&text) else { return Vec::new() };
    t.get("levers_csv")
        .and_then(|v| v.as_str())
        .map(|f| path.parent().unwrap_or(Path::new(".")).join(f))
        .into_iter()
        .collect()
}

/// Loads a scenario file (runs bounded by the default `--max-sim-time`).
pub fn load(path: &Path) -> Result<CycleSetup, ScenarioError> {
    load_limited(path, crate::envelope::MAX_SIM_TIME)
}

/// Loads a scenario file whose run must end within `limit` simulated seconds.
pub fn load_limited(path: &Path, limit: f64) -> Result<CycleSetup, ScenarioError> {
    parse_limited(path, &crate::files::read_input(path)?, limit)
}
