//! Alignment drills (files in hil-tests/drills/): a bay of supports, the spreader's start,
//! wind, and targets to lock on or set down at. The scripted expert flies each drill through
//! the whole Controller; its move scores are the baseline a trainee is compared to. Values
//! are checked against the crane's reach, the lock/unlock sequence against `loaded`.
//!
//! `SITL_DEBUG=1` prints the expert's phase and the crane state every 2 simulated seconds.
//!
//! ```toml
//! name = "calm outreach"
//! start = { x = 40.0, y = 50.0, l = 16.0 }
//! loaded = false                                  # a container on the spreader at the start
//! wind = { mean = 15.0, dir_deg = 0.0, gust = 0.0 }  # optional; dir: towards, from +x
//! [[support]]                                     # x0..x1, y0..y1 [m], top [m]
//! x = [-20.0, 80.0]
//! y = [-50.0, 350.0]
//! top = 0.0
//! container = false                               # optional
//! [[target]]                                      # spreader centre, top of what it lands on
//! x = 45.0
//! y = 50.0
//! top = 2.591
//! action = "lock"                                 # or "unlock"
//! [assessment]                                    # optional; each bound optional
//! max_landing_mps = 0.3                           # every move's MoveScore, as the cab sent it
//! max_residual_rad = 0.02
//! max_attempts = 2
//! max_cycle_s = 120
//! max_align_mm = 30
//! ```

use super::cycle::{self, Action as CycleAction, CycleSetup, Event, ExpertPlan};
use super::expert::{Action, DrillTarget};
use super::rig::Rig;
use super::scenario::{placed, Start, TomlError};
use crate::envelope::{self, outside, Quantity};
use crate::envelope::{within, Outside};
use crate::files::{InputError, Location, Place};
use firmware::AssistSet;
use firmware::Bay;
use firmware::Config;
use firmware::MoveScore;
use host_bridge::records::{Criteria, Verdict};
use model_core::{State, Support};
use serde::Deserialize;
use std::fmt;
use std::path::Path;
use toml::Spanned;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    name: String,
    start: Spanned<Start>,
    loaded: bool,
    wind: Option<WindRow>,
    max_time: Option<Spanned<f64>>,
    seed: Option<u64>,
    #[serde(default)]
    support: Vec<Spanned<SupportRow>>,
    #[serde(default)]
    target: Vec<Spanned<TargetRow>>,
    assessment: Option<AssessmentRow>,
}

/// A number written as an integer or a float.
#[derive(Deserialize, Clone, Copy)]
#[serde(untagged)]
enum Number {
    Int(i64),
    Float(f64),
}

impl Number {
    fn get(self) -> f64 {
        match self {
            Number::Int(i) => i as f64,
            Number::Float(f) => f,
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AssessmentRow {
    max_landing_mps: Option<Spanned<Number>>,
    max_residual_rad: Option<Spanned<Number>>,
    max_attempts: Option<Spanned<Number>>,
    max_cycle_s: Option<Spanned<Number>>,
    max_align_mm: Option<Spanned<Number>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct WindRow {
    mean: Spanned<f32>,
    dir_deg: Spanned<f32>,
    gust: Spanned<f32>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SupportRow {
    x: Spanned<Vec<f32>>,
    y: Spanned<Vec<f32>>,
    top: Spanned<f32>,
    container: Option<bool>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TargetRow {
    x: Spanned<f32>,
    y: Spanned<f32>,
    top: Spanned<f32>,
    action: Spanned<String>,
}

/// A loaded drill.
#[derive(Clone, Debug)]
pub struct Drill {
    pub name: String,
    pub cfg: Config,
    pub targets: Vec<DrillTarget>,
    /// Instructor wind: mean [m/s], direction \[rad\], gust intensity.
    pub wind: Option<(f32, f32, f32)>,
    pub max_time: f64,
    pub seed: u64,
    /// The `[assessment]` criteria.
    pub criteria: Option<Criteria>,
}

/// Why a drill file is refused; shown `FILE:LINE:COLUMN: what`, the value's place.
#[derive(Debug)]
pub enum DrillError {
    /// The file cannot be read.
    Input(InputError),
    /// Not TOML, or a key or a type the format does not have.
    Toml(Box<TomlError>),
    /// A start or target outside the crane's envelope.
    Envelope(Outside),
    /// A value beyond its range: shown `KEY = VALUE: EXPECTED`.
    Bounds { at: Location, key: String, value: String, expected: String },
    /// A `[[support]]` row (`n` from 1) that is not a box the bay can hold.
    Support { at: Location, n: usize, message: String },
    /// A `[[target]]` row (`n` from 1) the box or the bay does not allow.
    Target { at: Location, n: usize, message: String },
    /// The spreader would start inside a support.
    StartInSupport { at: Location, l: f32, hanging: &'static str, bottom: f32, top: f32 },
    /// No `[[target]]` row.
    NoTarget { at: Location },
    /// `max_time` not a positive number of seconds.
    MaxTime { at: Location },
    /// No `max_time`, and the default is beyond `--max-sim-time`.
    DefaultMaxTime { at: Location, limit: f64 },
    /// An `[assessment]` bound that is missing or out of its range.
    Assessment { at: Location, message: String },
}

impl fmt::Display for DrillError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Input(e) => e.fmt(f),
            Self::Toml(e) => e.fmt(f),
            Self::Envelope(e) => e.fmt(f),
            Self::Bounds { at, key, value, expected } => placed(f, at, format_args!("{key} = {value}: {expected}")),
            Self::Support { at, n, message } => placed(f, at, format_args!("support {n}{message}")),
            Self::Target { at, n, message } => placed(f, at, format_args!("target {n}: {message}")),
            Self::StartInSupport { at, l, hanging, bottom, top } => placed(
                f,
                at,
                format_args!(
                    "start l = {l}: the {hanging} would hang at {bottom:.3} m, below the top of the support under it ({top} m)"
                ),
            ),
            Self::NoTarget { at } => write!(f, "{at}: a drill needs at least one [[target]]"),
            Self::MaxTime { at } => write!(f, "{at}: max_time must be a positive number of seconds"),
            Self::DefaultMaxTime { at, limit } => {
                write!(f, "{at}: the default max_time 600 s is beyond --max-sim-time {limit} s")
            }
            Self::Assessment { at, message } => placed(f, at, format_args!("[assessment] {message}")),
        }
    }
}

impl std::error::Error for DrillError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Input(e) => Some(e),
            Self::Toml(e) => Some(e.as_ref()),
            Self::Envelope(e) => Some(e),
            _ => None,
        }
    }
}

impl From<Outside> for DrillError {
    fn from(e: Outside) -> Self {
        Self::Envelope(e)
    }
}

fn bounds(
    at: Location,
    key: impl Into<String>,
    value: impl fmt::Display,
    expected: impl Into<String>,
) -> DrillError {
    DrillError::Bounds { at, key: key.into(), value: value.to_string(), expected: expected.into() }
}

/// Parses drill text (named `path` in errors), the run bounded by the default
/// [`crate::envelope::MAX_SIM_TIME`].
pub fn parse(path: &Path, text: &str) -> Result<Drill, DrillError> {
    parse_limited(path, text, crate::envelope::MAX_SIM_TIME)
}

/// Parses drill text; `max_time` must be within `limit` simulated seconds.
pub fn parse_limited(path: &Path, text: &str, limit: f64) -> Result<Drill, DrillError> {
    let f: File =
        toml::from_str(text).map_err(|e| DrillError::Toml(Box::new(TomlError::new(path, text, e))))?;
    let pl = Place { path, text };
    let p = Config::default_crane().params;
    let mut bay = supports(&pl, &p, &f.support)?;
    let (x, y, l) = start(&pl, &p, &f, &bay)?;
    let targets = targets(&pl, &p, &f, &mut bay)?;
    let wind = f.wind.as_ref().map(|w| wind(&pl, w)).transpose()?;
    let seed = f.seed.unwrap_or(1);
    let cfg = Config {
        initial: State::at_rest(x, y, l),
        bay,
        loaded: f.loaded,
        wind_seed: seed,
        ..Config::default_crane()
    };
    let max_time = max_time(&pl, f.max_time.as_ref(), limit)?;
    let criteria = f.assessment.as_ref().map(|a| assessment(a, &pl)).transpose()?;
    Ok(Drill { name: f.name, cfg, targets, wind, max_time, seed, criteria })
}

/// The spreader's and the box's height below the rope's end [m]: empty, loaded.
fn hanging(p: &model_core::Params) -> (f32, f32) {
    (p.contact.spreader_height as f32, (p.contact.spreader_height + p.payload.height) as f32)
}

/// The `[[support]]` rows into the bay.
fn supports(pl: &Place, p: &model_core::Params, rows: &[Spanned<SupportRow>]) -> Result<Bay, DrillError> {
    let mut bay = Bay::empty();
    for (i, s) in rows.iter().enumerate() {
        let r = s.get_ref();
        let pair = |v: &Spanned<Vec<f32>>, what: &str| match v.get_ref()[..] {
            [a, b] if a.is_finite() && b.is_finite() && a < b => Ok([a, b]),
            _ => Err(DrillError::Support {
                at: pl.loc(v.span()),
                n: i + 1,
                message: format!(
                    " {what} = {:?}: expected [{what}0, {what}1], finite, {what}0 < {what}1",
                    v.get_ref()
                ),
            }),
        };
        let top = *r.top.get_ref();
        if !(top.is_finite() && f64::from(top) <= p.structure.suspension_height) {
            return Err(DrillError::Support {
                at: pl.loc(r.top.span()),
                n: i + 1,
                message: format!(
                    " top = {top}: expected a height below the suspension point ({} m)",
                    p.structure.suspension_height
                ),
            });
        }
        let b = Support {
            x: pair(&r.x, "x")?,
            y: pair(&r.y, "y")?,
            top,
            container: r.container.unwrap_or(false),
        };
        bay.push_support(b).map_err(|e| DrillError::Support {
            at: pl.loc(s.span()),
            n: i + 1,
            message: format!(": {e:?} (finite, x0 < x1, y0 < y1, at most 24)"),
        })?;
    }
    Ok(bay)
}

/// The start `(x, y, l)`: within the envelope, the spreader (and box) above whatever stands
/// under it.
fn start(pl: &Place, p: &model_core::Params, f: &File, bay: &Bay) -> Result<(f32, f32, f32), DrillError> {
    let h = p.structure.suspension_height as f32;
    let (empty, loaded_h) = hanging(p);
    let st = f.start.get_ref();
    let (x, y, l) = (
        within(pl, p, &st.x, Quantity::X, "start x")?,
        within(pl, p, &st.y, Quantity::Y, "start y")?,
        within(pl, p, &st.l, Quantity::L, "start l")?,
    );
    let bottom = h - l - if f.loaded { loaded_h } else { empty };
    let under = bay.layout.supports().iter().filter(|s| {
        // The spreader's footprint overlapping the support's.
        let (hw, hl) = (p.payload.width as f32 / 2.0, p.payload.length as f32 / 2.0);
        x + hw > s.x[0] && x - hw < s.x[1] && y + hl > s.y[0] && y - hl < s.y[1]
    });
    if let Some(top) = under.map(|s| s.top).reduce(f32::max).filter(|&top| bottom < top) {
        return Err(DrillError::StartInSupport {
            at: pl.loc(st.l.span()),
            l,
            hanging: if f.loaded { "box" } else { "spreader" },
            bottom,
            top,
        });
    }
    Ok((x, y, l))
}

/// The `[[target]]` rows, in order: each a lock or an unlock the box allows at that point,
/// with a landing the hoist reaches; at least one.
fn targets(
    pl: &Place,
    p: &model_core::Params,
    f: &File,
    bay: &mut Bay,
) -> Result<Vec<DrillTarget>, DrillError> {
    let h = p.structure.suspension_height as f32;
    let (empty, loaded_h) = hanging(p);
    let mut targets = Vec::new();
    let mut carrying = f.loaded;
    for (i, t) in f.target.iter().enumerate() {
        let r = t.get_ref();
        let action =
            match r.action.get_ref().as_str() {
                "lock" if carrying => return Err(DrillError::Target {
                    at: pl.loc(r.action.span()),
                    n: i + 1,
                    message:
                        "action \"lock\" while the spreader already carries a box (loaded, or locked before)"
                            .into(),
                }),
                "unlock" if !carrying => {
                    return Err(DrillError::Target {
                        at: pl.loc(r.action.span()),
                        n: i + 1,
                        message: "action \"unlock\" with no box on the spreader".into(),
                    })
                }
                "lock" => Action::Lock,
                "unlock" => Action::Unlock,
                other => {
                    return Err(DrillError::Target {
                        at: pl.loc(r.action.span()),
                        n: i + 1,
                        message: format!("action `{other}`: expected \"lock\" or \"unlock\""),
                    })
                }
            };
        let (tx, ty) = (
            within(pl, p, &r.x, Quantity::X, &format!("target {} x", i + 1))?,
            within(pl, p, &r.y, Quantity::Y, &format!("target {} y", i + 1))?,
        );
        // The rope length at the landing must be within the hoist's range.
        let top = *r.top.get_ref();
        let at_landing = h - top - if carrying { loaded_h } else { empty };
        if !top.is_finite() || outside(p, Quantity::L, f64::from(at_landing)).is_some() {
            let (lo, hi) = (p.structure.l_min as f32, p.structure.l_max as f32);
            let bottom = if carrying { loaded_h } else { empty };
            return Err(bounds(
                pl.loc(r.top.span()),
                format!("target {} top", i + 1),
                top,
                format!("out of the hoist's reach; expected {}..={} m", h - hi - bottom, h - lo - bottom),
            ));
        }
        carrying = action == Action::Lock;
        bay.push_target([tx, ty]).map_err(|e| DrillError::Target {
            at: pl.loc(t.span()),
            n: i + 1,
            message: format!("{e:?}"),
        })?;
        targets.push(DrillTarget { x: tx, y: ty, top, action });
    }
    if targets.is_empty() {
        return Err(DrillError::NoTarget { at: Location::start(pl.path) });
    }
    Ok(targets)
}

/// The drill's wind: mean [m/s], direction [rad], gust intensity.
fn wind(pl: &Place, w: &WindRow) -> Result<(f32, f32, f32), DrillError> {
    let (m, d, g) = (*w.mean.get_ref(), *w.dir_deg.get_ref(), *w.gust.get_ref());
    let ((mlo, mhi), (glo, ghi)) = (envelope::wind_mean(), envelope::gust());
    if !(mlo..=mhi).contains(&f64::from(m)) {
        return Err(bounds(
            pl.loc(w.mean.span()),
            "wind mean",
            m,
            format!("expected {mlo}..={mhi} m/s (the DBC's InstructorWindMean)"),
        ));
    }
    if !(d.is_finite() && d.abs() <= 360.0) {
        return Err(bounds(pl.loc(w.dir_deg.span()), "wind dir_deg", d, "expected -360..=360"));
    }
    if !(glo..=ghi).contains(&f64::from(g)) {
        return Err(bounds(
            pl.loc(w.gust.span()),
            "wind gust",
            g,
            format!("expected {glo}..={ghi} (the DBC's InstructorGust)"),
        ));
    }
    Ok((m, d.to_radians(), g))
}

/// `max_time` (600 s when not given) within `limit`.
fn max_time(pl: &Place, m: Option<&Spanned<f64>>, limit: f64) -> Result<f64, DrillError> {
    let max_time = m.map_or(600.0, |m| *m.get_ref());
    if let Some(m) = m {
        if max_time.is_nan() || max_time <= 0.0 {
            return Err(DrillError::MaxTime { at: pl.loc(m.span()) });
        }
        if let Some(e) = envelope::outside_time(max_time, limit) {
            return Err(bounds(pl.loc(m.span()), "max_time", format!("{} s", envelope::num(max_time)), e));
        }
    } else if max_time > limit {
        return Err(DrillError::DefaultMaxTime { at: Location::start(pl.path), limit });
    }
    Ok(max_time)
}

/// The `[assessment]` table checked bound by bound, an error at its value.
fn assessment(a: &AssessmentRow, pl: &Place) -> Result<Criteria, DrillError> {
    let num = |v: &Option<Spanned<Number>>| v.as_ref().map(|v| v.get_ref().get());
    let mut c = Criteria {
        max_landing_mps: num(&a.max_landing_mps),
        max_residual_rad: num(&a.max_residual_rad),
        max_cycle_s: num(&a.max_cycle_s),
        max_align_mm: num(&a.max_align_mm),
        max_attempts: None,
    };
    if let Some(v) = &a.max_attempts {
        match *v.get_ref() {
            Number::Int(n) if (0..=i64::from(u32::MAX)).contains(&n) => c.max_attempts = Some(n as u32),
            _ => {
                return Err(DrillError::Assessment {
                    at: pl.loc(v.span()),
                    message: "max_attempts: expected a whole number of touchdowns".into(),
                })
            }
        }
    }
    if c.is_empty() {
        return Err(DrillError::Assessment {
            at: pl.loc(0..0),
            message: "gives no criterion; expected max_landing_mps, max_residual_rad, max_attempts, max_cycle_s or \
                      max_align_mm"
                .into(),
        });
    }
    c.check().map_err(|(name, why)| {
        let v = match name {
            "max_landing_mps" => &a.max_landing_mps,
            "max_residual_rad" => &a.max_residual_rad,
            "max_attempts" => &a.max_attempts,
            "max_cycle_s" => &a.max_cycle_s,
            _ => &a.max_align_mm,
        };
        DrillError::Assessment {
            at: pl.loc(v.as_ref().map_or(0..0, Spanned::span)),
            message: why.to_string(),
        }
    })?;
    Ok(c)
}

/// Reads and parses a drill file (the default `--max-sim-time`).
pub fn load(path: &Path) -> Result<Drill, DrillError> {
    load_limited(path, crate::envelope::MAX_SIM_TIME)
}

/// Reads and parses a drill file whose `max_time` is within `limit` seconds.
pub fn load_limited(path: &Path, limit: f64) -> Result<Drill, DrillError> {
    parse_limited(path, &crate::files::read_input(path).map_err(DrillError::Input)?, limit)
}

/// What the expert achieved.
#[derive(Clone, Debug)]
pub struct DrillResult {
    pub name: String,
    /// Every target done.
    pub finished: bool,
    /// The Controller's move scores, in order.
    pub scores: Vec<MoveScore>,
    /// Lock/unlock refusals the Controller counted.
    pub refused: u32,
    /// Largest penetration into a support seen \[m\].
    pub max_penetration: f32,
    /// Simulated time \[s\] and ticks.
    pub time: f64,
    /// Faults latched at the end.
    pub faults: u16,
    /// Flown with every assist on.
    pub assists: bool,
    /// The scores as the cab sent them (decoded by the host's mirror from the bus).
    pub sent: Vec<protocol::MoveScore>,
    /// Pass/fail against the drill's `[assessment]`.
    pub verdict: Option<Verdict>,
}

impl DrillResult {
    /// The score table.
    pub fn table(&self) -> String {
        let mut s = format!(
            "drill: {}{}  ({}, {:.1} s simulated, {} refusals, max penetration {:.2} mm, faults {})\n",
            self.name,
            if self.assists { ", with assists" } else { "" },
            if self.finished { "finished" } else { "NOT finished" },
            self.time,
            self.refused,
            self.max_penetration * 1e3,
            Rig::fault_names(self.faults)
        );
        for m in &self.scores {
            s.push_str(&format!("  {:<6} {}\n", cycle::move_kind(m), cycle::move_line(m)));
        }
        if let Some(v) = &self.verdict {
            s.push_str(&format!("  assessment {}\n", v.line()));
        }
        s
    }
}

impl Drill {
    /// The drill as a SITL run of the expert (wind from the first tick), with every assist
    /// on from the first tick or without any.
    pub fn setup(&self, assists: bool) -> CycleSetup {
        let mut s = CycleSetup::trainee_cycle();
        s.cfg = self.cfg;
        s.seed = self.seed;
        s.targets.clear();
        s.expert = Some(ExpertPlan { targets: self.targets.clone(), park: None, assists });
        s.events = self
            .wind
            .map(|(mean, dir, gust)| Event { t: 0.0, action: CycleAction::Wind { mean, dir, gust } })
            .into_iter()
            .collect();
        if assists {
            s.events.push(Event { t: 0.0, action: CycleAction::Assists(AssistSet::ALL) });
        }
        s.max_time = self.max_time;
        s
    }
}

/// Flies `drill` with the expert through the SITL runner, with every assist or none.
pub fn run(
    drill: &Drill,
    assists: bool,
    each_tick: impl FnMut(&Rig),
) -> Result<DrillResult, super::cycle::CraneRefused> {
    let (rig, sum) = cycle::run(&drill.setup(assists), each_tick)?;
    let sent: Vec<protocol::MoveScore> = rig.host.report.scores.iter().map(|s| s.1).collect();
    let verdict =
        drill.criteria.map(|c| Verdict::of(&c, &sent, Some(drill.targets.len()), Some(sum.completed)));
    Ok(DrillResult {
        name: drill.name.clone(),
        finished: sum.completed,
        scores: sum.moves,
        refused: sum.refused,
        max_penetration: sum.max_penetration,
        time: rig.time(),
        faults: sum.final_faults,
        assists,
        sent,
        verdict,
    })
}
