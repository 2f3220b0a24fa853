//! The instructor station: a live view of one cab in the browser, its HTTP/WebSocket API
//! and the debrief report.
//!
//! The station is fed by a state source (whoever decodes the bus calls
//! [`Station::publish_state`] and [`Station::publish_score`]); what the page shows comes
//! from the cab's frames, the instructor settings included (the last `InstructorCmd` on the
//! bus). The cab's side takes what the instructor commands from it: the settings as bus
//! frames sealed by [`Settings::frames`] (CRC and counter, so the cab's checks apply
//! unchanged), sealed when taken, so any number of commands between two takes is one set
//! of frames ([`Station::take_frames`]), and, where the cab is emulated, the newest lever
//! sample ([`Station::take_levers`]). `host-bridge serve` and `sitl serve` share it.
//!
//! One concept per module:
//! - [`msg`]: the state, score and command messages and their name tables;
//! - [`guard`]: `Host`, `Origin` and content-type checks and the security headers;
//! - [`token`]: the token file and the `Authorization` header;
//! - [`listen`]: connection cap and timeouts;
//! - [`rate`]: per-client command rate limits;
//! - [`driver`]: who holds the levers;
//! - [`scene`]: the run's bay for the drawing;
//! - `history`, `report`: the debrief, one record per run;
//! - [`records`]: the trainee signed in and the records read back; `replay`: a stored
//!   session played back on a WebSocket of its own;
//! - `clear`: clear faults and reset, as a sequence;
//! - `server`, `ws`: the routes and the WebSocket client; `page`: what every WebSocket
//!   page loop shares.

mod clear;
pub mod driver;
pub mod error;
pub mod guard;
mod history;
pub mod listen;
pub mod msg;
pub(crate) mod page;
pub mod rate;
pub mod records;
mod replay;
mod report;
pub mod scene;
pub(crate) mod server;
pub mod token;
pub(crate) mod ws;

pub use clear::blockers;
pub use driver::{DriverError, Holder, Source};
pub use error::CommandError;
pub use msg::*;
pub use records::{Recording, RecordsSetup, SessionChange, SessionError};
pub use scene::{BayView, Geometry, SupportView};
pub use server::{check_bind, router, spawn, HttpError, Served};

use crate::bridge::VisualState;
use crate::instructor::{parse_faults, Settings, FAULT_NAMES};
use driver::Driver;
use history::History;
use protocol::{Frame, MoveScore};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use tokio::sync::{broadcast, watch};

/// A lever sample sent to the cab is held this long \[s\]; without a newer one the levers
/// return to zero (a closed tab must not leave the trolley running).
pub const LEVER_HOLD_S: f64 = 1.0;

/// The runs an emulated cab can be restarted with (`sitl serve`'s files).
pub trait Runs: Send + Sync {
    /// What can be chosen now.
    fn list(&self) -> RunList;
    /// Checks `choice` and hands the run to the cab's side, which restarts with it and
    /// calls [`Station::begin_run`]; the reason on refusal.
    fn start(&self, choice: &RunChoice) -> Result<(), Box<dyn std::error::Error + Send + Sync>>;
}

/// Why a file cannot be chosen where the cab is real.
pub const NO_RUN_FILES: &str =
    "a run file is chosen in sitl serve only; on a bus the cab runs its own program: \
                                set its scenario number instead ({\"scenario\": N}, InstructorCmd)";

/// How the station is set up.
#[derive(Debug, Clone, Default)]
pub struct StationConfig {
    /// The cab's id.
    pub cab: String,
    /// Lever commands accepted (an emulated cab).
    pub levers: bool,
    /// Token every command needs (required when not bound to loopback).
    pub token: Option<String>,
    /// The first run.
    pub run: RunInfo,
}

/// The instructor settings and what changed since the cab's side last took them.
#[derive(Debug, Default)]
struct Console {
    settings: Settings,
    changed: bool,
    reset: bool,
}

/// The station of one cab.
pub struct Station {
    cfg: StationConfig,
    runs: Option<Box<dyn Runs>>,
    run: Mutex<RunInfo>,
    console: Mutex<Console>,
    levers: Mutex<Option<Levers>>,
    driver: Mutex<Driver>,
    state: watch::Sender<Option<Arc<str>>>,
    /// Scores, run starts, bay and driver changes: every page hears each.
    events: broadcast::Sender<Arc<str>>,
    history: Mutex<History>,
    http_rate: rate::PerAddress,
    clients: AtomicU64,
    clearing: AtomicBool,
    desk: Mutex<records::Desk>,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    // A panicked holder cannot leave these half-updated in a way that matters.
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Station {
    /// A station whose cab runs its own program.
    pub fn new(cfg: StationConfig) -> Arc<Station> {
        Station::with_runs(cfg, None)
    }

    /// A station whose cab can be restarted with the runs of `runs`.
    pub fn with_runs(cfg: StationConfig, runs: Option<Box<dyn Runs>>) -> Arc<Station> {
        let mut driver = Driver::default();
        driver.script(cfg.run.script_levers_until);
        Arc::new(Station {
            run: Mutex::new(cfg.run.clone()),
            history: Mutex::new({
                let mut h = History::new(&cfg.run.title);
                (h.current.criteria, h.current.expected_moves) = (cfg.run.criteria, cfg.run.expected_moves);
                h
            }),
            runs,
            cfg,
            console: Mutex::new(Console::default()),
            levers: Mutex::new(None),
            driver: Mutex::new(driver),
            state: watch::channel(None).0,
            events: broadcast::channel(256).0,
            http_rate: rate::PerAddress::default(),
            clients: AtomicU64::new(0),
            clearing: AtomicBool::new(false),
            desk: Mutex::new(records::Desk::default()),
        })
    }

    /// The setup.
    pub fn config(&self) -> &StationConfig {
        &self.cfg
    }

    /// The run now.
    pub fn run_info(&self) -> RunInfo {
        lock(&self.run).clone()
    }

    /// The run's title now.
    pub fn title(&self) -> String {
        lock(&self.run).title.clone()
    }

    /// The runs on offer.
    pub fn runs(&self) -> RunList {
        match &self.runs {
            Some(r) => r.list(),
            None => RunList { library: NO_RUN_FILES.into(), ..Default::default() },
        }
    }

    fn tell(&self, msg: serde_json::Value) {
        // No page listening is not an error.
        let _ = self.events.send(msg.to_string().into());
    }

    pub(crate) fn run_msg(&self) -> serde_json::Value {
        let r = lock(&self.run);
        let n = lock(&self.history).current.n;
        serde_json::json!({"type": "run", "cab": self.cfg.cab, "n": n, "title": r.title,
            "choice": r.choice, "bay": r.bay})
    }

    fn driver_msg(&self) -> serde_json::Value {
        let h = lock(&self.driver).holder();
        let mut m = serde_json::to_value(h).unwrap_or_default();
        m["type"] = "driver".into();
        m
    }

    /// A new run starts (called by the cab's side between the old run's last state and
    /// the new one's first): the instructor settings start afresh, the debrief starts a new
    /// record (the old one stays listed), and every page is told.
    pub fn begin_run(&self, run: RunInfo) {
        {
            let mut h = lock(&self.history);
            h.begin(&run.title);
            (h.current.criteria, h.current.expected_moves) = (run.criteria, run.expected_moves);
        }
        {
            let mut c = lock(&self.console);
            // The counter goes on: the cab accepts any first counter, a page may still send.
            let counter = c.settings.counter;
            *c = Console { settings: Settings { counter, ..Settings::default() }, ..Console::default() };
        }
        *lock(&self.levers) = None;
        {
            // The old run's lever series ends with it; the new one's, if any, holds them.
            let mut d = lock(&self.driver);
            d.script(None);
            d.script(run.script_levers_until);
        }
        *lock(&self.run) = run;
        self.state.send_replace(None);
        self.tell(self.run_msg());
        self.tell(self.driver_msg());
    }

    /// Takes one state from the bus, with what else the cab's frames said (`echo`).
    pub fn publish_state(&self, v: VisualState, echo: CabEcho, extras: CabExtras) {
        let msg = StateMsg::new(&self.cfg.cab, v, echo, extras);
        let json: Arc<str> = serde_json::to_string(&msg).unwrap_or_default().into();
        if let Some(sp) = msg.echo.spreader {
            let mut run = lock(&self.run);
            let changed = run
                .bay
                .as_mut()
                .is_some_and(|b| b.follow(sp.locked, [v.payload_x, v.payload_y, v.payload_z]));
            if changed {
                let bay = run.bay.clone();
                drop(run);
                self.tell(serde_json::json!({"type": "bay", "bay": bay}));
            }
        }
        let ended = {
            let mut d = lock(&self.driver);
            match d.holder() {
                Holder::Scenario { until } if v.time >= until => {
                    d.script(None);
                    true
                }
                _ => false,
            }
        };
        if ended {
            *lock(&self.levers) = Some(Levers::default());
            self.tell(self.driver_msg());
        }
        lock(&self.history).current.on_state(msg);
        self.state.send_replace(Some(json));
    }

    /// Takes one `MoveScore` frame that arrived at `t`.
    pub fn publish_score(&self, t: f64, s: &MoveScore) {
        let mut h = lock(&self.history);
        let criteria = lock(&self.run).criteria;
        let msg = ScoreMsg::new(&self.cfg.cab, h.current.scores.len() + 1, t, s).graded(criteria.as_ref(), s);
        let json: Arc<str> = serde_json::to_string(&msg).unwrap_or_default().into();
        h.current.score(msg);
        drop(h);
        // No subscriber is not an error.
        let _ = self.events.send(json);
    }

    /// Notes what happened in the run at the latest state's time, for the debrief (the
    /// cab's side: a scenario's e-stop, a lost heartbeat, ...).
    pub fn note(&self, kind: &'static str, what: impl Into<String>) {
        let what = what.into();
        self.desk_note(kind, &what);
        lock(&self.history).current.note(kind, what);
    }

    /// The latest state as JSON.
    pub fn state_json(&self) -> Option<Arc<str>> {
        self.state.borrow().clone()
    }

    /// The latest state.
    pub fn last_state(&self) -> Option<StateMsg> {
        lock(&self.history).current.last.clone()
    }

    /// The scores of the run so far as a JSON array.
    pub fn scores_json(&self) -> String {
        serde_json::to_string(&lock(&self.history).current.scores).unwrap_or_else(|_| "[]".into())
    }

    /// Subscribes to states (the latest one) and events (each score, run, bay and driver
    /// change).
    pub fn subscribe(&self) -> (watch::Receiver<Option<Arc<str>>>, broadcast::Receiver<Arc<str>>) {
        (self.state.subscribe(), self.events.subscribe())
    }

    /// The instructor settings now (what the frames carry).
    pub fn settings(&self) -> Settings {
        lock(&self.console).settings
    }

    /// The frames of what was commanded since the last take, sealed now: none when nothing
    /// changed; a reset is a frame with the reset bit and one without (the cab's edge).
    pub fn take_frames(&self) -> Vec<Frame> {
        let mut c = lock(&self.console);
        if !c.changed {
            return Vec::new();
        }
        let reset = std::mem::take(&mut c.reset);
        c.changed = false;
        c.settings.frames(reset, 1)
    }

    /// The current settings sealed once more (the host sends them every DBC period, as
    /// levels).
    pub fn periodic_frame(&self) -> Vec<Frame> {
        lock(&self.console).settings.frames(false, 1)
    }

    /// The newest lever sample since the last take.
    pub fn take_levers(&self) -> Option<Levers> {
        lock(&self.levers).take()
    }

    /// Whether `given` is the station's token (always, when it has none).
    pub fn authorised(&self, given: Option<&str>) -> bool {
        match self.cfg.token.as_deref() {
            None => true,
            Some(t) => given.is_some_and(|g| token::matches(g, t)),
        }
    }

    /// A page connects: its client number (it drives if nobody does).
    pub fn client_connected(&self) -> u64 {
        let id = self.clients.fetch_add(1, Ordering::Relaxed) + 1;
        if self.cfg.levers && lock(&self.driver).connect(id) {
            self.note("instructor", format!("levers: page {id} drives"));
            self.tell(self.driver_msg());
        }
        id
    }

    /// A page takes the levers over (they go to zero first) or hands them back.
    pub fn drive(&self, client: u64, take: bool) -> Result<(), CommandError> {
        if !self.cfg.levers {
            return Err(CommandError::NoLevers);
        }
        let changed =
            if take { lock(&self.driver).take(client)? } else { lock(&self.driver).release(client) };
        if changed {
            *lock(&self.levers) = Some(Levers::default());
            let what = if take { "takes the levers" } else { "hands the levers back" };
            self.note("instructor", format!("levers: page {client} {what}"));
            self.tell(self.driver_msg());
        }
        Ok(())
    }

    /// A page went: the levers it held go to zero and are free.
    pub fn client_gone(&self, client: u64) {
        if lock(&self.driver).release(client) {
            *lock(&self.levers) = Some(Levers::default());
            self.note("instructor", format!("levers: page {client} closed, levers free"));
            self.tell(self.driver_msg());
        }
    }

    /// Parses and applies one command (JSON text) from `src`; the reason on refusal.
    pub fn command_json(&self, body: &[u8], src: Source) -> Result<(), CommandError> {
        let cmd: CommandMsg = serde_json::from_slice(body).map_err(CommandError::NotJson)?;
        self.command(&cmd, src)
    }

    /// Applies one command: validated as a whole first, so a refused command changes
    /// nothing. `clear` is a sequence: [`Station::clear_and_reset`].
    pub fn command(&self, cmd: &CommandMsg, src: Source) -> Result<(), CommandError> {
        if let Some(c) = &cmd.cab {
            if *c != self.cfg.cab {
                return Err(CommandError::OtherCab { asked: c.clone(), here: self.cfg.cab.clone() });
            }
        }
        if let Some(run) = &cmd.run {
            let alone = CommandMsg { cab: cmd.cab.clone(), run: Some(run.clone()), ..Default::default() };
            if *cmd != alone {
                return Err(CommandError::RunNotAlone);
            }
            return self.choose_run(run, src);
        }
        if cmd.clear.is_some() {
            return Err(CommandError::ClearIsSequence);
        }
        let instructor = cmd.freeze.is_some()
            || cmd.reset.is_some()
            || cmd.wind.is_some()
            || cmd.inject.is_some()
            || cmd.scenario.is_some()
            || cmd.assists.is_some();
        if !instructor && cmd.levers.is_none() {
            return Err(CommandError::Empty);
        }
        if let Some(l) = &cmd.levers {
            self.check_levers(l, src)?;
        }
        let mut console = lock(&self.console);
        let s = commanded(console.settings, cmd)?;
        if instructor {
            console.settings = s;
            console.changed = true;
            console.reset |= cmd.reset == Some(true);
            drop(console);
            self.note(kind_of(src), describe(cmd, &s, src));
        } else {
            drop(console);
        }
        if let Some(l) = cmd.levers {
            *lock(&self.levers) = Some(l);
        }
        Ok(())
    }

    fn choose_run(&self, run: &RunChoice, src: Source) -> Result<(), CommandError> {
        match &self.runs {
            Some(r) => r
                .start(run)
                .map(|_| self.note(kind_of(src), format!("run chosen ({src})")))
                .map_err(CommandError::Run),
            None => Err(CommandError::NoRunFiles),
        }
    }

    /// A lever sample is taken where the station has levers, each lever within -1..=1,
    /// from the page that holds them.
    fn check_levers(&self, l: &Levers, src: Source) -> Result<(), CommandError> {
        if !self.cfg.levers {
            return Err(CommandError::NoLevers);
        }
        for (name, value) in [("hoist", l.hoist), ("trolley", l.trolley), ("gantry", l.gantry)] {
            if !(value.is_finite() && (-1.0..=1.0).contains(&value)) {
                return Err(CommandError::Lever { name, value });
            }
        }
        lock(&self.driver).may_drive(src)?;
        Ok(())
    }

    /// Clear faults and reset: the injections released, then (once the cab reads its e-stop
    /// loop closed, as it must before it takes a reset) the reset; the mode reached, or what
    /// keeps the cab from Ready.
    pub async fn clear_and_reset(&self, src: Source) -> Result<String, CommandError> {
        if self.clearing.swap(true, Ordering::AcqRel) {
            return Err(CommandError::ClearUnderWay);
        }
        let r = clear::run(self, src).await;
        self.clearing.store(false, Ordering::Release);
        let what = match &r {
            Ok(m) => format!("clear faults + reset: {m} ({src})"),
            Err(e) => format!("clear faults + reset failed: {e} ({src})"),
        };
        self.note(kind_of(src), what);
        r
    }

    /// Takes one token of `ip`'s HTTP command rate; how long to wait if none.
    pub(crate) fn http_rate(&self, ip: std::net::IpAddr) -> Result<(), std::time::Duration> {
        self.http_rate.take(ip, std::time::Instant::now())
    }

    /// The printable debrief of run `n` (the current one by default); none when it is no
    /// longer kept.
    pub fn report_html(&self, n: Option<u32>) -> Option<String> {
        let h = lock(&self.history);
        let n = n.unwrap_or(h.current.n);
        let r = h.get(n)?;
        let runs: Vec<(u32, String)> =
            h.past.iter().chain(std::iter::once(&h.current)).map(|r| (r.n, r.title.clone())).collect();
        Some(report::html(&self.cfg.cab, r, &runs, h.current.n))
    }
}

fn kind_of(src: Source) -> &'static str {
    if src == Source::Scenario {
        "scenario"
    } else {
        "instructor"
    }
}

/// An applied instructor command in words (`s`: the settings after it).
fn describe(cmd: &CommandMsg, s: &Settings, src: Source) -> String {
    let mut parts = Vec::new();
    if let Some(f) = cmd.freeze {
        parts.push(if f { "freeze on".to_string() } else { "freeze off".into() });
    }
    if cmd.reset == Some(true) {
        parts.push("reset".into());
    }
    if cmd.wind.is_some() {
        parts.push(format!(
            "wind {:.1} m/s towards {:.0}°, gusts {:.2}",
            s.wind_mean,
            s.wind_dir.to_degrees(),
            s.gust
        ));
    }
    if cmd.inject.is_some() {
        let n = inject_names(s.faults);
        parts.push(if n.is_empty() {
            "injections cleared".into()
        } else {
            format!("inject {}", n.join(", "))
        });
    }
    if let Some(n) = cmd.scenario {
        parts.push(format!("scenario no. {n}"));
    }
    if cmd.assists.is_some() {
        let n = assist_names(protocol::assist_bits([s.sway, s.positioning, s.soft_landing]));
        parts.push(if n.is_empty() { "assists off".into() } else { format!("assists {}", n.join(", ")) });
    }
    format!("{} ({src})", parts.join("; "))
}

/// Every injectable fault name, for the page.
pub fn fault_names() -> Vec<&'static str> {
    FAULT_NAMES.iter().map(|(n, _)| *n).collect()
}

/// The settings `s` with the instructor's part of `cmd` applied and validated.
fn commanded(mut s: Settings, cmd: &CommandMsg) -> Result<Settings, CommandError> {
    if let Some(f) = cmd.freeze {
        s.freeze = f;
    }
    if let Some(w) = &cmd.wind {
        if let Some(m) = w.mean {
            s.wind_mean = m;
        }
        if let Some(g) = w.gust {
            s.gust = g;
        }
        if let Some(d) = w.dir_deg {
            if !(d.is_finite() && (-360.0..=360.0).contains(&d)) {
                return Err(CommandError::WindDirection(d));
            }
            s.wind_dir = d.to_radians();
        }
    }
    if let Some(names) = &cmd.inject {
        s.faults = parse_faults(names)?;
    }
    if let Some(n) = cmd.scenario {
        if n > crate::instructor::scenario_max() {
            return Err(CommandError::Setting(crate::instructor::SettingError::Scenario(n.into())));
        }
        s.scenario = n;
    }
    if let Some(names) = &cmd.assists {
        crate::instructor::set_assists(&mut s, names)?;
    }
    s.validate()?;
    Ok(s)
}

#[cfg(test)]
mod tests;
