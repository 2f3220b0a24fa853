//! Scenario files (TOML): the trainee's targets or a lever time series, wind and gusts,
//! injected faults and when. Unknown keys are errors; every error names file:line:column.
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
//! Other events: `estop_open`, `reset`, `key`, `freeze` (bools); `estop_chatter = {
//! duration, open_ms, period_ms }`; `wiring = { axis, fault }`; `heartbeat`; `bus = {
//! loss_to_host, loss_to_cab, corrupt_to_host, corrupt_to_cab, delay_us, bus_off, tx_error
//! }`; `flood = { id, len, duration, period_us }`; `stall_us`; `tick_cost_us`; `servo = {
//! jam, feedback, feedback_offset, ready }`. Top level: `levers_csv = "run.csv"` (columns
//! t,hoist,trolley,gantry, relative to the scenario file), `levers_between = "hold"` or
//! `"interpolate"`, `[servo] position` (where the seat stands at power-up).

use super::cycle::{Action, Between, CycleSetup, Event, LeverSeries, ServoAction};
use super::operator::Target;
use crate::emu::adc::Wiring;
use crate::emu::bus::BusFaults;
use crate::emu::servo::FeedbackFault;
use model_core::State;
use serde::Deserialize;
use std::path::Path;
use toml::Spanned;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    seed: Option<u64>,
    max_time: Option<f64>,
    start: Option<Start>,
    #[serde(default)]
    target: Vec<TargetRow>,
    #[serde(default)]
    lever: Vec<LeverRow>,
    #[serde(default)]
    event: Vec<EventRow>,
    levers_csv: Option<Spanned<String>>,
    levers_between: Option<BetweenName>,
    servo: Option<Spanned<ServoStart>>,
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
    pub(crate) x: f32,
    pub(crate) y: f32,
    pub(crate) l: f32,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TargetRow {
    name: String,
    x: f32,
    l: f32,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LeverRow {
    t: f32,
    #[serde(default)]
    hoist: f32,
    #[serde(default)]
    trolley: f32,
    #[serde(default)]
    gantry: f32,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct WindRow {
    mean: f32,
    #[serde(default)]
    dir: f32,
    #[serde(default)]
    gust: f32,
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
    t: f64,
    wind: Option<WindRow>,
    inject: Option<Vec<String>>,
    estop_open: Option<bool>,
    reset: Option<bool>,
    wiring: Option<WiringRow>,
    heartbeat: Option<bool>,
    bus: Option<Spanned<BusRow>>,
    tick_cost_us: Option<u32>,
    key: Option<bool>,
    freeze: Option<bool>,
    estop_chatter: Option<Spanned<ChatterRow>>,
    stall_us: Option<u64>,
    flood: Option<Spanned<FloodRow>>,
    servo: Option<Spanned<ServoRow>>,
}

pub(crate) fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.rfind('\n').map_or(before.len(), |i| before.len() - i - 1) + 1;
    (line, col)
}

/// Parses scenario text (named `path` in errors).
pub fn parse(path: &Path, text: &str) -> Result<CycleSetup, String> {
    let f: File = toml::from_str(text).map_err(|e| {
        let (line, col) = e.span().map_or((1, 1), |s| line_col(text, s.start));
        format!("{}:{line}:{col}: {}", path.display(), e.message())
    })?;
    let at = |what: &str| format!("{}: {what}", path.display());
    let place = |span: std::ops::Range<usize>, what: &str| {
        let (line, col) = line_col(text, span.start);
        format!("{}:{line}:{col}: {what}", path.display())
    };
    let mut s = CycleSetup::trainee_cycle();
    if let Some(seed) = f.seed {
        s.seed = seed;
        s.cfg.wind_seed = seed;
    }
    if let Some(m) = f.max_time {
        if !(m > 0.0 && m.is_finite()) {
            return Err(at("max_time must be a positive number of seconds"));
        }
        s.max_time = m;
    }
    if let Some(st) = f.start {
        s.cfg.initial = State::at_rest(st.x, st.y, st.l);
    }
    if let Some(sv) = &f.servo {
        let p = sv.get_ref().position;
        let full = firmware::Limits::from_params(&s.cfg.params).cylinder.full_stroke;
        if !(p.is_finite() && p.abs() <= full) {
            return Err(place(sv.span(), &format!("[servo] position must be within ±{full} m (the stroke)")));
        }
        s.servo_start = p;
    }
    if f.levers_between.is_some() && f.lever.is_empty() && f.levers_csv.is_none() {
        return Err(at("levers_between needs [[lever]] rows or levers_csv"));
    }
    s.between = match f.levers_between {
        Some(BetweenName::Hold) => Between::Hold,
        _ => Between::Interpolate,
    };
    if let Some(csv) = &f.levers_csv {
        if !f.lever.is_empty() || !f.target.is_empty() {
            return Err(place(csv.span(), "levers_csv replaces [[lever]] and [[target]]: give one of them"));
        }
        let file = path.parent().unwrap_or(Path::new(".")).join(csv.get_ref());
        let series = lever_csv(&file)?;
        let last = series.last().map_or(0.0, |r| r[0]);
        s.levers = Some(series);
        s.targets.clear();
        s.max_time = f.max_time.unwrap_or(f64::from(last) + 5.0);
    }
    if !f.target.is_empty() && !f.lever.is_empty() {
        return Err(at("give either [[target]] (the trainee) or [[lever]] (a lever series), not both"));
    }
    if !f.target.is_empty() {
        s.targets = f.target.into_iter().map(|t| Target { name: t.name, x: t.x, l: t.l }).collect();
    }
    if !f.lever.is_empty() {
        let mut prev = f32::NEG_INFINITY;
        for (i, r) in f.lever.iter().enumerate() {
            if r.t <= prev {
                return Err(at(&format!("[[lever]] row {}: t must increase", i + 1)));
            }
            prev = r.t;
            if [r.hoist, r.trolley, r.gantry].iter().any(|v| !(-1.0..=1.0).contains(v)) {
                return Err(at(&format!("[[lever]] row {}: lever positions are in -1…1", i + 1)));
            }
        }
        s.levers = Some(f.lever.iter().map(|r| [r.t, r.hoist, r.trolley, r.gantry]).collect());
        s.targets.clear();
        s.max_time = f.max_time.unwrap_or(f64::from(prev) + 5.0);
    }
    for (i, e) in f.event.into_iter().enumerate() {
        let mut unjam = None;
        let mut push = |action| s.events.push(Event { t: e.t, action });
        if let Some(w) = e.wind {
            push(Action::Wind { mean: w.mean, dir: w.dir, gust: w.gust });
        }
        if let Some(names) = e.inject {
            let bits = host_bridge::instructor::parse_faults(&names)
                .map_err(|m| at(&format!("[[event]] {}: {m}", i + 1)))?;
            push(Action::Inject(bits));
        }
        if let Some(o) = e.estop_open {
            push(Action::EStop(o));
        }
        if e.reset == Some(true) {
            push(Action::Reset);
        }
        if let Some(w) = e.wiring {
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
            push(Action::Wiring(axis, fault));
        }
        if let Some(h) = e.heartbeat {
            push(Action::Heartbeat(h));
        }
        if let Some(b) = e.bus {
            let span = b.span();
            let b = b.into_inner();
            let probs = [b.loss_to_host, b.loss_to_cab, b.corrupt_to_host, b.corrupt_to_cab, b.tx_error];
            if probs.iter().any(|p| !(0.0..=1.0).contains(p)) {
                return Err(place(span, "bus: probabilities are in 0…1"));
            }
            push(Action::Bus(BusFaults {
                loss_to_host: b.loss_to_host,
                loss_to_cab: b.loss_to_cab,
                corrupt_to_host: b.corrupt_to_host,
                corrupt_to_cab: b.corrupt_to_cab,
                delay_us: b.delay_us,
                bus_off: b.bus_off,
                tx_error: b.tx_error,
            }));
        }
        if let Some(c) = e.tick_cost_us {
            push(Action::TickCost(c));
        }
        if let Some(k) = e.key {
            push(Action::Key(k));
        }
        if let Some(fr) = e.freeze {
            push(Action::Freeze(fr));
        }
        if let Some(c) = e.estop_chatter {
            let span = c.span();
            let c = c.into_inner();
            if !(c.duration > 0.0 && c.duration.is_finite()) {
                return Err(place(span, "estop_chatter: duration must be a positive number of seconds"));
            }
            if c.open_ms == 0 || c.open_ms >= c.period_ms {
                return Err(place(span, "estop_chatter: open_ms must be above 0 and below period_ms"));
            }
            push(Action::EStopChatter { duration: c.duration, open_ms: c.open_ms, period_ms: c.period_ms });
        }
        if let Some(us) = e.stall_us {
            push(Action::Stall(us));
        }
        if let Some(fl) = e.flood {
            let span = fl.span();
            let fl = fl.into_inner();
            if fl.id > 0x7FF || fl.len > 8 {
                return Err(place(span, "flood: id is an 11-bit identifier (0…0x7FF), len 0…8"));
            }
            if !(fl.duration > 0.0 && fl.duration.is_finite()) {
                return Err(place(span, "flood: duration must be a positive number of seconds"));
            }
            push(Action::Flood { id: fl.id, len: fl.len, duration: fl.duration, period_us: fl.period_us });
        }
        if let Some(sv) = e.servo {
            let span = sv.span();
            let sv = sv.into_inner();
            if sv.jam.is_none() && sv.feedback.is_none() && sv.feedback_offset.is_none() && sv.ready.is_none()
            {
                return Err(place(span, "servo: give jam, feedback, feedback_offset or ready"));
            }
            if sv.feedback.is_some() && sv.feedback_offset.is_some() {
                return Err(place(span, "servo: feedback and feedback_offset exclude each other"));
            }
            if let Some(d) = sv.jam {
                if !(d > 0.0 && d.is_finite()) {
                    return Err(place(
                        span,
                        "servo: jam is how long the cylinder stays jammed, in seconds > 0",
                    ));
                }
                push(Action::Servo(ServoAction::Jam(true)));
                unjam = Some(Event { t: e.t + d, action: Action::Servo(ServoAction::Jam(false)) });
            }
            let fb = match (sv.feedback, sv.feedback_offset) {
                (Some(FeedbackName::Ok), _) => Some(FeedbackFault::Ok),
                (Some(FeedbackName::Stuck), _) => Some(FeedbackFault::Stuck),
                (Some(FeedbackName::Rail), _) => Some(FeedbackFault::Rail),
                (None, Some(o)) if o.is_finite() => Some(FeedbackFault::Offset(o)),
                (None, Some(_)) => {
                    return Err(place(span, "servo: feedback_offset must be a finite number of metres"))
                }
                (None, None) => None,
            };
            if let Some(fb) = fb {
                push(Action::Servo(ServoAction::Feedback(fb)));
            }
            if let Some(r) = sv.ready {
                push(Action::Servo(ServoAction::Ready(r)));
            }
        }
        s.events.extend(unjam);
    }
    Ok(s)
}

/// Reads a recorded lever series: columns t,hoist,trolley,gantry (s, −1…1), rows at
/// least 1 ms apart; errors name file:line:column.
pub fn lever_csv(path: &Path) -> Result<LeverSeries, String> {
    const COLS: [&str; 4] = ["t", "hoist", "trolley", "gantry"];
    let text =
        std::fs::read_to_string(path).map_err(|e| format!("{}:1:1: cannot read: {e}", path.display()))?;
    let table = crate::csv::parse(path, &text, &COLS, &[]).map_err(|e| e.to_string())?;
    let idx: Vec<usize> = COLS.iter().filter_map(|c| table.column(c)).collect();
    // The data lines as the parser counts them, for the places of range errors.
    let lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#')).skip(1);
    let mut out: LeverSeries = Vec::with_capacity(table.rows.len());
    for (row, (n, line)) in table.rows.iter().zip(lines) {
        let cell_col = |k: usize| line.split(',').take(k).map(|c| c.len() + 1).sum::<usize>() + 1;
        let r = [row[idx[0]], row[idx[1]], row[idx[2]], row[idx[3]]];
        let err = |k: usize, what: &str| format!("{}:{}:{}: {what}", path.display(), n + 1, cell_col(k));
        if r[0] < 0.0 {
            return Err(err(idx[0], "`t` must not be negative"));
        }
        if let Some(p) = out.last() {
            if r[0] - f64::from(p[0]) < 1e-3 - 1e-9 {
                return Err(err(idx[0], "rows must be at least 1 ms apart (the Controller's tick)"));
            }
        }
        for (k, v) in [1, 2, 3].iter().map(|&k| (idx[k], r[k])) {
            if !(-1.0..=1.0).contains(&v) {
                return Err(err(
                    k,
                    &format!("`{}` is a lever position in -1…1, found {v}", table.columns[k]),
                ));
            }
        }
        out.push([r[0] as f32, r[1] as f32, r[2] as f32, r[3] as f32]);
    }
    Ok(out)
}

/// Loads a scenario file.
pub fn load(path: &Path) -> Result<CycleSetup, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    parse(path, &text)
}
