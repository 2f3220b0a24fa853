//! `sitl serve`: the Controller against the emulated cab at 1 kHz real time, flown from the
//! browser through the instructor station (host-bridge's `station`).
//!
//! The trainee's levers come from the station's lever commands (the page that drives); a
//! scenario's lever series drives them instead while it lasts. Instructor commands are
//! taken from the station as sealed `InstructorCmd` frames each tick and go onto the
//! emulated bus from the host node, with the current settings re-sent every DBC period as
//! the host does. A scenario's events are replayed, every kind (`serve_events`). The
//! station's state comes from every bus frame through host-bridge's mirror, as on the
//! visual PC.
//!
//! The page may restart the run with a scenario or drill file of the library (`--library`):
//! the files are listed afresh on each request, a name is looked up there, relative and
//! inside it, and the file is checked whole before the running cab is replaced.

use super::cycle::{Action, CycleSetup, Event};
use super::job::JobError;
use super::operator::lever_for;
use super::record::Recording;
use super::rig::Rig;
use super::serve_events::{self, Step};
use host_bridge::bridge::Mirror;
use host_bridge::centre::session::{open, ZenohOptions, CAB_LISTEN};
use host_bridge::records::{Recorder, SessionInfo, SessionKind, WindSetting};
use host_bridge::station::{
    self, BayView, CabEcho, CabExtras, Geometry, Levers, RunChoice, RunInfo, RunList, Runs, Station,
    StationConfig, SupportView, LEVER_HOLD_S,
};
use host_bridge::wbv::Exposure;
use protocol::{CanMessage, InstructorCmd, Msg};
use std::net::SocketAddr;
use std::path::{Component, Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// What the command line asked for.
#[derive(Clone, Debug, clap::Args)]
pub struct ServeOptions {
    /// Address to serve the station on (a non-loopback address needs --token-file).
    #[arg(long, default_value = "127.0.0.1:8080", value_name = "ADDR")]
    pub http: SocketAddr,
    /// A scenario file: its crane, start, lever series and every event (instructor and cab).
    #[arg(long, value_name = "FILE.toml", conflicts_with = "drill")]
    pub scenario: Option<PathBuf>,
    /// A drill file: its bay, start and wind.
    #[arg(long, value_name = "FILE.toml")]
    pub drill: Option<PathBuf>,
    /// Where the page's choice of runs comes from: DIR/scenarios/**/*.toml and
    /// DIR/drills/*.toml, named relative to those two directories (default: the hil-tests
    /// directory of the source tree this binary was built from, when it is there). The
    /// --scenario or --drill file is offered too.
    #[arg(long, value_name = "DIR")]
    pub library: Option<PathBuf>,
    /// File holding the token every command needs (required off loopback): a regular file
    /// of mode 600 holding one token of at least 16 characters.
    #[arg(long, value_name = "FILE")]
    pub token_file: Option<PathBuf>,
    /// Stop after this many seconds of wall time, > 0 (default: run until killed).
    #[arg(long, value_name = "S", allow_negative_numbers = true, value_parser = seconds)]
    pub duration: Option<f64>,
    /// The trainee records database: each session of a trainee signed in at the station,
    /// with its moves and bus log (default: training.sqlite in the working directory). One
    /// that cannot be used leaves the station without records, saying why.
    #[arg(long, value_name = "FILE", conflicts_with = "no_db")]
    pub db: Option<PathBuf>,
    /// No records.
    #[arg(long)]
    pub no_db: bool,
    /// The cab's name on Zenoh (crane/NAME/…) and in the station: letters, digits, - and _.
    #[arg(long, value_name = "NAME", default_value = "sitl")]
    pub cab: String,
    /// Who is in the seat, as the centre's tile shows it (1 to 64 characters, no control
    /// characters, `/` or `\`; trimmed).
    #[arg(long, value_name = "NAME", value_parser = host_bridge::records::text::trainee_name)]
    pub trainee: Option<String>,
    #[command(flatten)]
    pub zenoh: ZenohOptions,
}

/// Why a `serve` or `fleet` option is refused.
#[derive(Debug)]
pub enum ServeOptionError {
    /// `--duration` not a number.
    NotANumber(std::num::ParseFloatError),
    /// `--duration` not finite and > 0.
    Seconds(f64),
    /// `--library` cannot be resolved (missing, no permission).
    Library { dir: PathBuf, source: std::io::Error },
    /// `--library` is not a directory.
    NotADirectory(PathBuf),
    /// `--library` has neither `scenarios/` nor `drills/`.
    Empty(PathBuf),
}

impl std::fmt::Display for ServeOptionError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NotANumber(e) => write!(f, "not a number of seconds: {e}"),
            Self::Seconds(v) => write!(f, "{v} s: expected a finite number of seconds > 0"),
            Self::Library { dir, source } => write!(f, "--library {}: {source}", dir.display()),
            Self::NotADirectory(d) => write!(f, "--library {}: not a directory", d.display()),
            Self::Empty(d) => {
                write!(f, "--library {}: has neither scenarios/ nor drills/ in it", d.display())
            }
        }
    }
}

impl std::error::Error for ServeOptionError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::NotANumber(e) => Some(e),
            Self::Library { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// Seconds > 0, finite.
pub fn seconds(s: &str) -> Result<f64, ServeOptionError> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        Ok(v) => Err(ServeOptionError::Seconds(v)),
        Err(e) => Err(ServeOptionError::NotANumber(e)),
    }
}

/// A run falling this far behind the wall clock skips ahead instead of racing to catch up.
const MAX_LAG: Duration = Duration::from_millis(200);

/// A run to start: its setup, how the station shows it and the events to replay.
struct Run {
    setup: CycleSetup,
    info: RunInfo,
    steps: Vec<Step>,
    /// What a trainee's session of it is stored as: kind and name.
    session: (SessionKind, String),
}

/// Which kind of file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Scenario,
    Drill,
}

impl Kind {
    fn word(self) -> &'static str {
        match self {
            Kind::Scenario => "scenario",
            Kind::Drill => "drill",
        }
    }
    fn dir(self) -> &'static str {
        match self {
            Kind::Scenario => "scenarios",
            Kind::Drill => "drills",
        }
    }
    fn choice(self, name: &str) -> RunChoice {
        match self {
            Kind::Scenario => RunChoice::Scenario(name.into()),
            Kind::Drill => RunChoice::Drill(name.into()),
        }
    }
}

/// The bay of `s` as the page draws it (and a stored session keeps for its replay).
pub(crate) fn bay_of(s: &CycleSetup) -> BayView {
    let p = &s.cfg.params;
    let f = |v: f64| v as f32;
    BayView {
        supports: (s.cfg.bay.layout.supports().iter())
            .map(|b| SupportView { x: b.x, y: b.y, top: b.top, container: b.container })
            .collect(),
        targets: s.cfg.bay.targets().to_vec(),
        geometry: Geometry {
            suspension_height: f(p.structure.suspension_height),
            spreader_height: f(p.contact.spreader_height),
            container: [f(p.payload.width), f(p.payload.length), f(p.payload.height)],
            trolley_x: [f(p.structure.x_min), f(p.structure.x_max)],
            gantry_y: [f(p.structure.y_min), f(p.structure.y_max)],
        },
        loaded: s.cfg.loaded,
    }
}

impl Run {
    fn new(setup: CycleSetup, title: String, choice: RunChoice, events: &[Event]) -> Run {
        let kind = match &choice {
            RunChoice::Default => SessionKind::Run,
            RunChoice::Scenario(_) => SessionKind::Scenario,
            RunChoice::Drill(_) => SessionKind::Drill,
        };
        let info = RunInfo {
            title: title.clone(),
            choice: Some(choice),
            bay: Some(bay_of(&setup)),
            // A lever series drives the levers to its last row.
            script_levers_until: setup.levers.as_ref().and_then(|l| l.last()).map(|r| f64::from(r[0])),
            criteria: None,
            expected_moves: None,
        };
        Run { steps: serve_events::steps(events), setup, info, session: (kind, title) }
    }
}

/// Why a run cannot be started: its name, its file or its crane.
#[derive(Debug)]
enum RunError {
    /// Not a plain name relative to the library's directory.
    Name(Kind, String),
    /// A drill in a subdirectory.
    DrillDeep(String),
    /// Not a `.toml` file.
    NotToml(Kind, String),
    /// No library to choose from.
    NoLibrary(Kind, String),
    /// No such file in the library.
    NoSuchFile(Kind, String),
    /// A link that leads out of the library, or not a file.
    Outside(Kind, String),
    /// The scenario file is refused.
    Scenario(super::scenario::ScenarioError),
    /// The drill file is refused.
    Drill(super::drill::DrillError),
    /// The file's crane parameters are refused.
    Crane(model_core::ParamError),
    /// The bus loop has gone.
    Stopped,
    /// A file's error told with its paths relative to the library `dir`.
    InLibrary {
        /// The library.
        dir: PathBuf,
        /// The error.
        source: Box<RunError>,
    },
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Name(k, name) => write!(
                f,
                "{} {name:?}: expected a name relative to the library's {}/ (no `..`, no absolute \
                 path); GET /api/runs lists them",
                k.word(),
                k.dir()
            ),
            Self::DrillDeep(name) => {
                write!(f, "drill {name:?}: drills are the files of the library's drills/ itself")
            }
            Self::NotToml(k, name) => write!(f, "{} {name:?}: expected a .toml file", k.word()),
            Self::NoLibrary(k, name) => {
                write!(f, "{} {name:?}: no library here (start sitl serve with --library DIR)", k.word())
            }
            Self::NoSuchFile(k, name) => write!(
                f,
                "{} {name:?}: no such file in the library's {}/; GET /api/runs lists them",
                k.word(),
                k.dir()
            ),
            Self::Outside(k, name) => {
                write!(f, "{} {name:?}: not a file inside the library's {}/", k.word(), k.dir())
            }
            Self::Scenario(e) => e.fmt(f),
            Self::Drill(e) => e.fmt(f),
            Self::Crane(e) => write!(f, "crane parameters: {e:?}"),
            Self::Stopped => f.write_str("the cab's side has stopped"),
            Self::InLibrary { dir, source } => {
                f.write_str(&source.to_string().replace(&format!("{}/", dir.display()), ""))
            }
        }
    }
}

impl std::error::Error for RunError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Scenario(e) => Some(e),
            Self::Drill(e) => Some(e),
            Self::InLibrary { source, .. } => Some(&**source),
            _ => None,
        }
    }
}

/// The run of a scenario or drill file (`name` titles it), the file checked whole.
fn load_run(kind: Kind, path: &Path, name: &str) -> Result<Run, RunError> {
    if kind == Kind::Drill {
        let d = super::drill::load(path).map_err(RunError::Drill)?;
        let mut s = CycleSetup::trainee_cycle();
        s.cfg = d.cfg;
        s.seed = d.seed;
        let events: Vec<Event> = d
            .wind
            .map(|(mean, dir, gust)| Event { t: 0.0, action: Action::Wind { mean, dir, gust } })
            .into_iter()
            .collect();
        let mut run = Run::new(s, format!("drill {} ({name})", d.name), kind.choice(name), &events);
        run.info.criteria = d.criteria;
        run.info.expected_moves = Some(d.targets.len());
        // Sessions of a drill go by its name (the norms' key).
        run.session.1 = d.name;
        return Ok(run);
    }
    let s = super::scenario::load(path).map_err(RunError::Scenario)?;
    let events = s.events.clone();
    Ok(Run::new(s, format!("scenario {name}"), kind.choice(name), &events))
}

fn default_run() -> Run {
    Run::new(CycleSetup::default_cycle(), "default ship-to-shore bay".into(), RunChoice::Default, &[])
}

/// The cab with `setup`, wired as `serve` needs it.
fn fresh_rig(setup: &CycleSetup) -> Result<Rig, RunError> {
    let mut rig = Rig::new(setup.cfg, setup.seed).map_err(RunError::Crane)?;
    rig.hw.servo.force_position(setup.servo_start);
    // The station is the instructor console: its frames replace the emulated host's own.
    rig.host.instructor = None;
    rig.hw.bus.enable_log();
    Ok(rig)
}

/// The files the page may choose from, and the way to the bus loop.
struct Library {
    /// The library directory, canonical.
    dir: Option<PathBuf>,
    /// The --scenario or --drill file, by its name.
    given: Option<(Kind, String, PathBuf)>,
    to_loop: std::sync::Mutex<mpsc::Sender<Run>>,
}

/// The default library: this source tree's hil-tests directory, when it is there.
fn default_library() -> Option<PathBuf> {
    let d = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    (d.join("scenarios").is_dir() || d.join("drills").is_dir()).then_some(d)
}

/// `--library DIR` checked: a directory with scenarios/ or drills/ in it.
fn library_dir(o: &ServeOptions) -> Result<Option<PathBuf>, ServeOptionError> {
    let Some(d) = o.library.clone().or_else(default_library) else { return Ok(None) };
    let c = d.canonicalize().map_err(|source| ServeOptionError::Library { dir: d.clone(), source })?;
    if !c.is_dir() {
        return Err(ServeOptionError::NotADirectory(d));
    }
    if !(c.join("scenarios").is_dir() || c.join("drills").is_dir()) {
        return Err(ServeOptionError::Empty(d));
    }
    Ok(Some(c))
}

/// `rel`'s parts joined with `/`.
fn slashed(rel: &Path) -> String {
    let parts: Vec<_> = rel.components().map(|c| c.as_os_str().to_string_lossy().into_owned()).collect();
    parts.join("/")
}

/// The `.toml` files in `dir` (and its subdirectories with `deep`), by their path relative
/// to `dir`, sorted: those [`Library::resolve`] accepts. Symbolic links to directories are
/// not followed, links to files only when the file is inside `dir`.
fn toml_files(dir: &Path, deep: bool) -> Vec<String> {
    fn walk(root: &Path, d: &Path, deep: bool, out: &mut Vec<String>) {
        let Ok(rd) = std::fs::read_dir(d) else { return };
        for e in rd.flatten() {
            let p = e.path();
            let Ok(t) = e.file_type() else { continue };
            if t.is_dir() {
                if deep {
                    walk(root, &p, deep, out);
                }
            } else if p.extension().is_some_and(|x| x == "toml")
                && p.is_file()
                && p.canonicalize().is_ok_and(|c| c.starts_with(root))
            {
                if let Ok(rel) = p.strip_prefix(root) {
                    out.push(slashed(rel));
                }
            }
        }
    }
    let mut out = Vec::new();
    if let Ok(root) = dir.canonicalize() {
        walk(&root, &root, deep, &mut out);
    }
    out.sort();
    out
}

impl Library {
    /// The file of `name`: the given file by its name, or a file inside the library.
    fn resolve(&self, kind: Kind, name: &str) -> Result<PathBuf, RunError> {
        if let Some((k, n, p)) = &self.given {
            if *k == kind && n == name {
                return Ok(p.clone());
            }
        }
        let sub = kind.dir();
        let rel = Path::new(name);
        if name.is_empty()
            || name.contains('\\')
            || !rel.components().all(|c| matches!(c, Component::Normal(_)))
        {
            return Err(RunError::Name(kind, name.into()));
        }
        if kind == Kind::Drill && rel.components().count() != 1 {
            return Err(RunError::DrillDeep(name.into()));
        }
        if rel.extension().is_none_or(|x| x != "toml") {
            return Err(RunError::NotToml(kind, name.into()));
        }
        let Some(dir) = &self.dir else {
            return Err(RunError::NoLibrary(kind, name.into()));
        };
        let base = dir.join(sub).canonicalize().unwrap_or_else(|_| dir.join(sub));
        // The library's place is not told (a page need not know the machine's paths).
        let p = base.join(rel).canonicalize().map_err(|_| RunError::NoSuchFile(kind, name.into()))?;
        // A symbolic link may point anywhere: the file itself must be inside.
        if !p.starts_with(&base) || !p.is_file() {
            return Err(RunError::Outside(kind, name.into()));
        }
        Ok(p)
    }
}

impl Runs for Library {
    fn list(&self) -> RunList {
        let mut l = RunList { choosable: true, ..Default::default() };
        match &self.dir {
            Some(d) => {
                // Its name, not its path.
                l.library =
                    d.file_name().map_or_else(|| "library".into(), |n| n.to_string_lossy().into_owned());
                l.scenarios = toml_files(&d.join("scenarios"), true);
                l.drills = toml_files(&d.join("drills"), false);
            }
            None => l.library = "none (sitl serve --library DIR)".into(),
        }
        if let Some((k, n, _)) = &self.given {
            let v = if *k == Kind::Scenario { &mut l.scenarios } else { &mut l.drills };
            if !v.contains(n) {
                v.insert(0, n.clone());
            }
        }
        l
    }

    fn start(&self, choice: &RunChoice) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        // A file's errors name it relative to the library, not by the machine's path.
        let relative = |e: RunError| match &self.dir {
            Some(d) => RunError::InLibrary { dir: d.clone(), source: Box::new(e) },
            None => e,
        };
        let run = match choice {
            RunChoice::Default => default_run(),
            RunChoice::Scenario(n) => {
                load_run(Kind::Scenario, &self.resolve(Kind::Scenario, n)?, n).map_err(relative)?
            }
            RunChoice::Drill(n) => {
                load_run(Kind::Drill, &self.resolve(Kind::Drill, n)?, n).map_err(relative)?
            }
        };
        // Its crane is checked here, so the bus loop's restart cannot fail.
        fresh_rig(&run.setup)?;
        let tx = self.to_loop.lock().unwrap_or_else(|e| e.into_inner());
        tx.send(run).map_err(|_| RunError::Stopped)?;
        Ok(())
    }
}

/// The library's name of `p` (relative to DIR/scenarios or DIR/drills) when it is in it.
fn name_of(dir: Option<&Path>, kind: Kind, p: &Path) -> Option<String> {
    let c = p.canonicalize().ok()?;
    let rel = c.strip_prefix(dir?.join(kind.dir())).ok()?;
    (kind == Kind::Scenario || rel.components().count() == 1).then(|| slashed(rel))
}

/// What one emulated cab runs on: its station and its loop's state.
pub struct Cab {
    /// The cab's station (its commands, states and scores).
    pub st: std::sync::Arc<Station>,
    setup: CycleSetup,
    steps: std::iter::Peekable<std::vec::IntoIter<Step>>,
    script_until: Option<f64>,
    run_rx: mpsc::Receiver<Run>,
    /// What a trainee's session of the current run is stored as, and the run.
    session: (SessionKind, String),
    info: RunInfo,
}

/// A cab named `cab` starting with `scenario` or `drill` (or the default bay), whose page
/// may choose runs from `library`; every file checked before anything runs.
pub fn cab(
    cab: &str,
    scenario: Option<&Path>,
    drill: Option<&Path>,
    library: Option<&Path>,
    token: Option<String>,
) -> Result<Cab, JobError> {
    host_bridge::centre::keys::check_cab(cab).map_err(JobError::input)?;
    let o = ServeOptions {
        http: SocketAddr::from(([127, 0, 0, 1], 0)),
        scenario: None,
        drill: None,
        library: library.map(Path::to_path_buf),
        token_file: None,
        duration: None,
        db: None,
        no_db: true,
        cab: cab.into(),
        trainee: None,
        zenoh: Default::default(),
    };
    let dir = library_dir(&o).map_err(JobError::input)?;
    let given = match (scenario, drill) {
        (Some(p), _) => Some((Kind::Scenario, p)),
        (None, Some(p)) => Some((Kind::Drill, p)),
        (None, None) => None,
    };
    // A file outside the library goes by its file name (the page sees no paths).
    let given = given.map(|(k, p)| {
        let file =
            || p.file_name().map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into_owned());
        (k, name_of(dir.as_deref(), k, p).unwrap_or_else(file), p.to_path_buf())
    });
    let run = match &given {
        Some((k, n, p)) => load_run(*k, p, n).map_err(JobError::input)?,
        None => default_run(),
    };
    // Checked here; built again on the cab's own thread (a rig is not Send).
    drop(fresh_rig(&run.setup).map_err(JobError::input)?);
    let (run_tx, run_rx) = mpsc::channel();
    let library = Library { dir, given, to_loop: std::sync::Mutex::new(run_tx) };
    let cfg = StationConfig { cab: cab.into(), levers: true, token, run: run.info.clone() };
    let st = Station::with_runs(cfg, Some(Box::new(library)));
    Ok(Cab {
        st,
        session: run.session.clone(),
        info: run.info.clone(),
        script_until: run.info.script_levers_until,
        steps: run.steps.into_iter().peekable(),
        setup: run.setup,
        run_rx,
    })
}

/// How a cab's run went against the wall clock.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Pace {
    /// Simulated time \[s\] (since the last run started).
    pub sim_s: f64,
    /// Wall time of the same span \[s\].
    pub wall_s: f64,
    /// Wall time skipped because the cab fell more than 200 ms behind \[s\].
    pub skipped_s: f64,
}

impl Cab {
    /// Runs the cab at 1 kHz real time, its trainees' sessions kept in `records` when given,
    /// until `stop` says so (checked every tick: `Some` ends the loop with that result); how
    /// it kept pace.
    pub fn run(
        mut self,
        records: Option<Recorder>,
        mut stop: impl FnMut() -> Option<Result<(), JobError>>,
    ) -> Result<Pace, JobError> {
        let st = self.st.clone();
        let mut live = Live::new(&self.setup)?;
        let mut desk = Desk {
            records,
            recording: None,
            session: self.session.clone(),
            info: self.info.clone(),
            seed: self.setup.seed,
        };
        let period_ms = u64::from(InstructorCmd::PERIOD_MS);
        let start = Instant::now();
        let mut sim_origin = Duration::ZERO;
        let mut skipped = Duration::ZERO;
        let pace = |rig: &Rig, origin: Duration, skipped: Duration| Pace {
            sim_s: rig.now_us() as f64 * 1e-6,
            wall_s: (start.elapsed() - origin + skipped).as_secs_f64(),
            skipped_s: skipped.as_secs_f64(),
        };
        loop {
            let t = live.rig.time();
            if let Some(r) = stop() {
                if r.is_ok() {
                    desk.end();
                }
                return r.map(|_| pace(&live.rig, sim_origin, skipped));
            }
            desk.sessions(&st, false);
            // A run chosen on the page: the newest replaces the cab, from power-on.
            if let Some(run) = self.run_rx.try_iter().last() {
                // The trainee's session of the old run ends; one of the new run starts.
                desk.end();
                (desk.session, desk.info, desk.seed) =
                    (run.session.clone(), run.info.clone(), run.setup.seed);
                live = Live::new(&run.setup)?;
                self.setup = run.setup;
                self.steps = run.steps.into_iter().peekable();
                self.script_until = run.info.script_levers_until;
                // What the old run's pages sent is dropped; the station starts the new run afresh.
                st.begin_run(run.info);
                let _ = (st.take_frames(), st.take_levers());
                desk.sessions(&st, true);
                sim_origin = start.elapsed();
                skipped = Duration::ZERO;
                continue;
            }
            while self.steps.peek().is_some_and(|e| e.t <= t) {
                if let Some(step) = self.steps.next() {
                    serve_events::play(&step, &mut live.rig, &st);
                }
            }
            live.rig.inject_frames.extend(st.take_frames());
            if let Some(l) = st.take_levers() {
                (live.levers, live.levers_at) = (l, t);
            }
            live.set_levers(&self.setup, self.script_until, t);
            let ms = live.rig.now_us() / 1000;
            if ms > 0 && ms.is_multiple_of(period_ms) && live.rig.inject_frames.is_empty() {
                live.rig.inject_frames.extend(st.periodic_frame());
            }
            live.rig.step();
            live.seat.push(f64::from(live.rig.hw.servo.acceleration()));
            let frames = live.rig.hw.bus.take_log();
            desk.tick(&st, &live.rig, &frames);
            live.publish(&st, &frames);
            // Paced at the wall clock: sleep while ahead, skip ahead when far behind.
            let due = sim_origin + Duration::from_micros(live.rig.now_us());
            let now = start.elapsed();
            if due > now {
                std::thread::sleep(due - now);
            } else if now - due > MAX_LAG {
                skipped += now - due;
                sim_origin += now - due;
            }
        }
    }
}

/// The running cab of one run: the rig, what the station's side has seen of its bus and
/// seat, and the page's levers. A new run replaces it whole.
struct Live {
    rig: Rig,
    /// The levers' calibration, for the page's demands.
    cal: [firmware::AxisConfig; 3],
    mirror: Mirror,
    seat: Exposure,
    levers: Levers,
    /// When the page last sent its levers [s of simulated time].
    levers_at: f64,
}

impl Live {
    fn new(setup: &CycleSetup) -> Result<Live, JobError> {
        Ok(Live {
            rig: fresh_rig(setup).map_err(|e| JobError::Run(e.to_string()))?,
            cal: setup.cfg.levers.into_array(),
            mirror: Mirror::new(),
            seat: Exposure::new(1000.0),
            levers: Levers::default(),
            levers_at: f64::NEG_INFINITY,
        })
    }

    /// The scenario's lever series while it lasts (as in the SITL's own runs), else the
    /// page's levers, released when the page has not sent them for [`LEVER_HOLD_S`].
    fn set_levers(&mut self, setup: &CycleSetup, script_until: Option<f64>, t: f64) {
        match (&setup.levers, script_until) {
            (Some(series), Some(until)) if t <= until => {
                for (i, p) in super::cycle::series_at(series, setup.between, t).iter().enumerate() {
                    self.rig.hw.levers.set_position(i, *p);
                }
            }
            _ => {
                if t - self.levers_at > LEVER_HOLD_S {
                    self.levers = Levers::default();
                }
                let l = self.levers;
                for (i, v) in [l.hoist, l.trolley, l.gantry].iter().enumerate() {
                    self.rig.hw.levers.set_demand(i, lever_for(&self.cal[i], *v));
                }
                self.rig.hw.inputs.lock.set(l.lock);
                self.rig.hw.inputs.unlock.set(l.unlock);
            }
        }
    }

    /// The tick's frames as the station shows them: move scores, and each state with the
    /// bus errors and the seat's exposure so far.
    fn publish(&mut self, st: &Station, frames: &[(u64, protocol::Frame)]) {
        for &(us, f) in frames {
            let (msg, snap) = self.mirror.on_frame(us as f64 * 1e-6, &f);
            if let Ok(Msg::MoveScore(s)) = msg {
                st.publish_score(us as f64 * 1e-6, &s);
            }
            if let Some(v) = snap {
                let extras = CabExtras {
                    bus_errors: station::bus_errors(&self.mirror.stats),
                    wbv: self.seat.summary(),
                };
                st.publish_state(v, CabEcho::of(&self.mirror), extras);
            }
        }
    }
}

/// Serves until killed (or `duration`). The first stderr line is `serving http://ADDR`,
/// the second `zenoh: crane/<cab>/… on ENDPOINTS`. Every input (files, token, the address,
/// the Zenoh options) is checked before anything is served: those errors are
/// [`JobError::Input`].
pub fn serve(o: &ServeOptions) -> Result<(), JobError> {
    let token =
        o.token_file.as_deref().map(station::token::read_token_file).transpose().map_err(JobError::input)?;
    station::check_bind(o.http, token.as_deref()).map_err(JobError::input)?;
    let cab = cab(&o.cab, o.scenario.as_deref(), o.drill.as_deref(), o.library.as_deref(), token)?;
    let zcfg = o.zenoh.config(&[CAB_LISTEN]).map_err(JobError::input)?;
    // The address's own errors are bad input; the rest (a runtime, a thread) the system's.
    let served = station::spawn(cab.st.clone(), o.http).map_err(|e| {
        if e.is_input() {
            JobError::input(e)
        } else {
            JobError::Run(e.to_string())
        }
    })?;
    let (records, records_setup, notes) = station::records::open(o.db.as_deref(), o.no_db);
    cab.st.set_records(records_setup);
    let session = open(zcfg, &o.zenoh).map_err(JobError::input)?;
    eprintln!("serving http://{}", served.addr);
    host_bridge::centre::publish::spawn(cab.st.clone(), session, o.trainee.clone())
        .map_err(|e| JobError::Run(e.to_string()))?;
    eprintln!("zenoh: crane/{}/… {}", o.cab, o.zenoh.describe(&[CAB_LISTEN]));
    for n in notes {
        eprintln!("sitl serve: {n}");
    }
    let start = Instant::now();
    cab.run(records, || {
        if o.duration.is_some_and(|d| start.elapsed().as_secs_f64() >= d) {
            return Some(Ok(()));
        }
        served.thread.is_finished().then(|| Err(JobError::Run("the station's server stopped".into())))
    })
    .map(|_| ())
}

/// The loop's side of the records: the writer, the session of the trainee signed in, and
/// what the current run's sessions are stored as.
struct Desk {
    records: Option<Recorder>,
    recording: Option<Recording>,
    session: (SessionKind, String),
    info: RunInfo,
    seed: u64,
}

impl Desk {
    /// Acts on a sign-in or an end at the station; `restarted`: the run was just replaced,
    /// so the trainee signed in starts a session of the new one.
    fn sessions(&mut self, st: &Station, restarted: bool) {
        let change = st.take_session_change();
        let trainee = match change {
            Some(station::SessionChange::SignIn(t)) => Some(t),
            Some(station::SessionChange::End) => {
                self.end();
                None
            }
            None if restarted => st.trainee(),
            None => None,
        };
        let Some(trainee) = trainee.filter(|_| self.records.is_some()) else { return };
        self.end();
        let Some(rec) = self.records.as_ref() else { return };
        let c = st.settings();
        let info = SessionInfo {
            cab: st.config().cab.clone(),
            trainee,
            kind: self.session.0,
            name: self.session.1.clone(),
            assists: station::assist_names(protocol::assist_bits([c.sway, c.positioning, c.soft_landing]))
                .iter()
                .map(|s| s.to_string())
                .collect(),
            wind: Some(WindSetting { mean: c.wind_mean, dir_deg: c.wind_dir.to_degrees(), gust: c.gust }),
            seed: Some(self.seed),
            criteria: self.info.criteria,
            expected_moves: self.info.expected_moves,
            scene: self.info.bay.as_ref().and_then(|b| serde_json::to_string(b).ok()),
        };
        match Recording::begin(rec, info, &[]) {
            Ok(r) => self.recording = Some(r),
            Err(e) => eprintln!("sitl serve: records: {e}"),
        }
    }

    /// After each tick: the frames, moves and events to the session; every 100 ms what the
    /// station shows of it.
    fn tick(&mut self, st: &Station, rig: &Rig, frames: &[(u64, protocol::Frame)]) {
        let Some(rec) = self.records.as_ref() else { return };
        if let Some(r) = self.recording.as_mut() {
            r.tick(rig, frames);
        }
        if rig.c.ticks().is_multiple_of(100) {
            if let Some(r) = self.recording.as_mut() {
                for (kind, what) in st.take_notes() {
                    r.note(kind, &what);
                }
            }
            let w = rec.stats();
            st.report_recording(station::Recording {
                trainee: st.trainee().filter(|_| self.recording.is_some()),
                dropped: w.dropped,
                failed: w.failed,
                last_error: w.last_error,
            });
        }
    }

    /// Ends the session being recorded, if any (a drill's is finished with a move per target).
    fn end(&mut self) {
        if let Some(r) = self.recording.take() {
            let finished = self.info.expected_moves.map(|n| r.moves() >= n);
            r.end(finished);
        }
    }
}
