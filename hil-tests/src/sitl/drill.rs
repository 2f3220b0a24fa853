//! Alignment drills (files in hil-tests/drills/): a bay of supports, the spreader's start,
//! wind, and targets to lock on or set down at. The scripted expert flies each drill through
//! the whole Controller; its move scores are the baseline a trainee is compared to.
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
//! ```

use super::cycle::{self, Action as CycleAction, CycleSetup, Event, ExpertPlan};
use super::expert::{Action, DrillTarget};
use super::rig::Rig;
use super::scenario::{line_col, Start};
use firmware::scoring::MoveScore;
use firmware::spreader::Bay;
use firmware::Config;
use model_core::{State, Support};
use serde::Deserialize;
use std::path::Path;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    name: String,
    start: Start,
    loaded: bool,
    wind: Option<WindRow>,
    max_time: Option<f64>,
    seed: Option<u64>,
    #[serde(default)]
    support: Vec<SupportRow>,
    #[serde(default)]
    target: Vec<TargetRow>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct WindRow {
    mean: f32,
    dir_deg: f32,
    gust: f32,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SupportRow {
    x: [f32; 2],
    y: [f32; 2],
    top: f32,
    container: Option<bool>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TargetRow {
    x: f32,
    y: f32,
    top: f32,
    action: String,
}

/// A loaded drill.
#[derive(Clone, Debug)]
pub struct Drill {
    pub name: String,
    pub cfg: Config,
    pub targets: Vec<DrillTarget>,
    /// Instructor wind: mean [m/s], direction [rad], gust intensity.
    pub wind: Option<(f32, f32, f32)>,
    pub max_time: f64,
    pub seed: u64,
}

/// Parses drill text (named `path` in errors).
pub fn parse(path: &Path, text: &str) -> Result<Drill, String> {
    let f: File = toml::from_str(text).map_err(|e| {
        let (line, col) = e.span().map_or((1, 1), |s| line_col(text, s.start));
        format!("{}:{line}:{col}: {}", path.display(), e.message())
    })?;
    let at = |what: String| format!("{}: {what}", path.display());
    let mut bay = Bay::empty();
    for (i, s) in f.support.iter().enumerate() {
        let b = Support { x: s.x, y: s.y, top: s.top, container: s.container.unwrap_or(false) };
        bay.push_support(b)
            .map_err(|e| at(format!("support {}: {e:?} (finite, x0 < x1, y0 < y1, at most 24)", i + 1)))?;
    }
    let mut targets = Vec::new();
    for (i, t) in f.target.iter().enumerate() {
        let action = match t.action.as_str() {
            "lock" => Action::Lock,
            "unlock" => Action::Unlock,
            other => {
                return Err(at(format!(
                    "target {}: action `{other}`: expected \"lock\" or \"unlock\"",
                    i + 1
                )))
            }
        };
        bay.push_target([t.x, t.y]).map_err(|e| at(format!("target {}: {e:?}", i + 1)))?;
        targets.push(DrillTarget { x: t.x, y: t.y, top: t.top, action });
    }
    if targets.is_empty() {
        return Err(at("a drill needs at least one [[target]]".into()));
    }
    let st = &f.start;
    if !(st.x.is_finite() && st.y.is_finite() && st.l.is_finite()) {
        return Err(at("start: x, y, l must be finite".into()));
    }
    let wind = match f.wind {
        Some(w) if !(w.mean.is_finite() && w.mean >= 0.0 && w.dir_deg.is_finite() && w.gust.is_finite()) => {
            return Err(at("wind: mean >= 0, dir_deg and gust finite".into()))
        }
        Some(w) => Some((w.mean, w.dir_deg.to_radians(), w.gust)),
        None => None,
    };
    let seed = f.seed.unwrap_or(1);
    let cfg = Config {
        initial: State::at_rest(st.x, st.y, st.l),
        bay,
        loaded: f.loaded,
        wind_seed: seed,
        ..Config::default_crane()
    };
    let max_time = f.max_time.unwrap_or(600.0);
    if !(max_time > 0.0 && max_time.is_finite()) {
        return Err(at("max_time must be a positive number of seconds".into()));
    }
    Ok(Drill { name: f.name, cfg, targets, wind, max_time, seed })
}

/// Reads and parses a drill file.
pub fn load(path: &Path) -> Result<Drill, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    parse(path, &text)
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
    /// Largest penetration into a support seen [m].
    pub max_penetration: f32,
    /// Simulated time [s] and ticks.
    pub time: f64,
    /// Faults latched at the end.
    pub faults: u16,
}

impl DrillResult {
    /// The score table.
    pub fn table(&self) -> String {
        let mut s = format!(
            "drill: {}  ({}, {:.1} s simulated, {} refusals, max penetration {:.2} mm, faults {})\n",
            self.name,
            if self.finished { "finished" } else { "NOT finished" },
            self.time,
            self.refused,
            self.max_penetration * 1e3,
            Rig::fault_names(self.faults)
        );
        for m in &self.scores {
            s.push_str(&format!("  {:<6} {}\n", cycle::move_kind(m), cycle::move_line(m)));
        }
        s
    }
}

impl Drill {
    /// The drill as a SITL run of the expert (wind from the first tick).
    pub fn setup(&self) -> CycleSetup {
        let mut s = CycleSetup::trainee_cycle();
        s.cfg = self.cfg;
        s.seed = self.seed;
        s.targets.clear();
        s.expert = Some(ExpertPlan { targets: self.targets.clone(), park: None });
        s.events = self
            .wind
            .map(|(mean, dir, gust)| Event { t: 0.0, action: CycleAction::Wind { mean, dir, gust } })
            .into_iter()
            .collect();
        s.max_time = self.max_time;
        s
    }
}

/// Flies `drill` with the expert through the SITL runner.
pub fn run(drill: &Drill, each_tick: impl FnMut(&Rig)) -> Result<DrillResult, String> {
    let (rig, sum) = cycle::run(&drill.setup(), each_tick)?;
    Ok(DrillResult {
        name: drill.name.clone(),
        finished: sum.completed,
        scores: sum.moves,
        refused: sum.refused,
        max_penetration: sum.max_penetration,
        time: rig.time(),
        faults: sum.final_faults,
    })
}
