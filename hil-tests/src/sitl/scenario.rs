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

use super::cycle::{Action, CycleSetup, Event};
use super::operator::Target;
use crate::emu::adc::Wiring;
use crate::emu::bus::BusFaults;
use model_core::State;
use serde::Deserialize;
use std::path::Path;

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
    bus: Option<BusRow>,
    tick_cost_us: Option<u32>,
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
            push(Action::Bus(BusFaults {
                loss_to_host: b.loss_to_host,
                loss_to_cab: b.loss_to_cab,
                corrupt_to_host: b.corrupt_to_host,
                corrupt_to_cab: b.corrupt_to_cab,
                delay_us: b.delay_us,
                bus_off: b.bus_off,
            }));
        }
        if let Some(c) = e.tick_cost_us {
            push(Action::TickCost(c));
        }
    }
    Ok(s)
}

/// Loads a scenario file.
pub fn load(path: &Path) -> Result<CycleSetup, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    parse(path, &text)
}
