//! `sitl`: the whole cab controller (the main job, the drills) and the crane model alone,
//! run on the host.

use clap::{Args, Parser, Subcommand};
use hil_tests::csv::Writer;
use hil_tests::envelope::Quantity;
use hil_tests::files::{check_outputs, Output};
use hil_tests::runs::{self, DriveRefs, Kinematics, RunError, Summary};
use hil_tests::sitl::job::{self, JobError};
use host_bridge::records::Recorder;
use model_core::{Params, State};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "sitl",
    version,
    about = "Software-in-the-loop runs of the crane cab controller",
    long_about = "Software-in-the-loop runs of the crane cab controller.\n\
                  Without a subcommand: the main job. The firmware Controller runs against an emulated cab\n\
                  through the default ship-to-shore cycle (pick the box at the vessel, travel, set it down on\n\
                  the truck), faster than real time, with a progress line and a summary with the move scores.\n\
                  `drill` flies alignment drills; `shift` times a 10-minute shift; `paper-case`, `drive` and `replay` step the model alone\n\
                  (docs/MODEL.md) at the controller's fixed 1 ms and write a CSV with columns\n\
                  t,x,xd,y,yd,l,ld,phi,phid,theta,thetad,tension (SI units, radians, newtons).\n\
                  The main job's options (--scenario, --csv, --candump, ...) are errors with a subcommand;\n\
                  each subcommand has its own. Bad input exits with status 2 and one line FILE:LINE:COLUMN: what\n\
                  (or the option's name); a failed run exits with 1. Outputs replace their targets only when\n\
                  complete and never overwrite an input."
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    job: JobArgs,
}

/// The main job (no subcommand): the whole Controller on emulated hardware through a
/// ship-to-shore cycle.
#[derive(Args)]
struct JobArgs {
    /// Scenario TOML (targets or lever series, wind, faults); default: the built-in cycle.
    #[arg(long, value_name = "FILE.toml")]
    scenario: Option<PathBuf>,
    /// CSV with a row every tick (or every --every ticks), resets included: the model columns,
    /// then lever_hoist,lever_trolley,lever_gantry (processed, -1…1), mode, cyl_cmd (seat
    /// command, m), cyl_cmd_vel, cyl_cmd_acc (its rates from the 1 ms commands), cyl_pos (seat
    /// cylinder, m), seat_acc (the emulated seat's acceleration, m/s²), cab_acc (the cab's
    /// vertical acceleration from the Controller's vibration model, m/s²). "-" for standard
    /// output.
    #[arg(long = "csv", value_name = "OUT.csv")]
    csv_out: Option<PathBuf>,
    /// CSV row interval \[ticks\].
    #[arg(long = "every", value_name = "N", default_value_t = 1, allow_negative_numbers = true,
          value_parser = clap::value_parser!(u64).range(1..))]
    every: u64,
    /// Every CAN frame in candump -L format, simulated seconds from the start ("-" for
    /// standard output).
    #[arg(long, value_name = "OUT.log")]
    candump: Option<PathBuf>,
    /// Pace the run at 1 kHz wall clock.
    #[arg(long)]
    realtime: bool,
    /// Seed of lever noise, bus fault draws and gusts.
    #[arg(long, allow_negative_numbers = true)]
    seed: Option<u64>,
    #[command(flatten)]
    limit: Limit,
}

/// Keeping the run in the records database.
#[derive(Args)]
struct RecordArgs {
    /// Keep each run as a session in this SQLite database (created if missing), with its
    /// moves, events, the seat's exposure and the bus log (beside it, in NAME-logs/).
    #[arg(long, value_name = "FILE")]
    db: Option<PathBuf>,
    /// The trainee the sessions are stored for (with --db; default: expert for a drill,
    /// trainee for a scenario's scripted trainee). At most 64 characters.
    #[arg(long, value_name = "NAME", requires = "db")]
    trainee: Option<String>,
}

impl RecordArgs {
    /// The database opened (bad input if it cannot be) and the trainee's name checked.
    fn open(&self, default_trainee: &str) -> Result<Option<(Recorder, String)>, Failure> {
        let Some(db) = &self.db else { return Ok(None) };
        let t = self.trainee.as_deref().unwrap_or(default_trainee);
        let t = host_bridge::records::text::trainee_name(t)
            .map_err(|e| Failure::Input(format!("--trainee: {e}")))?;
        let rec = Recorder::open(db).map_err(|e| Failure::Input(format!("--db {e}")))?;
        Ok(Some((rec, t)))
    }
}

/// Says on stderr what the records writer could not keep; true if everything was kept.
fn records_kept(rec: &Recorder, what: &str) -> bool {
    rec.flush();
    let s = rec.stats();
    if s.dropped > 0 || s.failed > 0 {
        eprintln!(
            "sitl: error: {}: {} records dropped (queue full), {} refused{}",
            rec.path().display(),
            s.dropped,
            s.failed,
            s.last_error.map_or(String::new(), |e| format!(" (last: {e})"))
        );
        return false;
    }
    eprintln!("sitl: {what} stored in {}", rec.path().display());
    true
}

#[derive(Args)]
struct Limit {
    /// Longest simulated time a run may take \[s\]; inputs that would run longer (max_time, the
    /// last lever, reference or log row) are refused before the run.
    #[arg(long, value_name = "SECONDS", default_value_t = hil_tests::envelope::MAX_SIM_TIME,
          allow_negative_numbers = true, value_parser = sim_time)]
    max_sim_time: f64,
}

/// Why an option's value is refused (clap shows it after the option's name, or it is the
/// whole message).
#[derive(Debug)]
enum OptionError {
    /// Not a number; `unit` says what it counts.
    NotANumber { unit: &'static str, source: std::num::ParseFloatError },
    /// `--max-sim-time` outside (0, 10⁶] s.
    SimTime(f64),
    /// `shift --minutes` outside 0.01…60.
    Minutes(f64),
    /// `--every` not a whole number of ticks.
    Every(f64),
    /// A `--wind-x`/`--wind-y` beyond the DBC's range.
    Wind { opt: &'static str, value: f64, max: f64 },
    /// An initial position outside the crane's travel or rope range.
    Position { opt: &'static str, value: f64, expected: String },
}

impl std::fmt::Display for OptionError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NotANumber { unit, source } => write!(f, "not a number of {unit}: {source}"),
            Self::SimTime(v) => write!(f, "{v} s is outside (0, 1000000]"),
            Self::Minutes(m) => write!(f, "{m} min is outside 0.01…60"),
            Self::Every(v) => write!(f, "--every {v} s is not a positive whole number of 1 ms ticks"),
            Self::Wind { opt, value, max } => {
                write!(f, "{opt} {value}: expected -{max}..={max} m/s (the DBC's wind range)")
            }
            Self::Position { opt, value, expected } => write!(f, "{opt} {value}: {expected}"),
        }
    }
}

impl std::error::Error for OptionError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::NotANumber { source, .. } => Some(source),
            _ => None,
        }
    }
}

fn sim_time(s: &str) -> Result<f64, OptionError> {
    match s.parse::<f64>() {
        Ok(v) if (f64::MIN_POSITIVE..=1e6).contains(&v) => Ok(v),
        Ok(v) => Err(OptionError::SimTime(v)),
        Err(source) => Err(OptionError::NotANumber { unit: "seconds", source }),
    }
}

#[derive(Subcommand)]
enum Command {
    /// Alignment drills (hil-tests/drills/*.toml) flown by the scripted expert through the
    /// whole Controller; prints each drill's move scores (the baseline for a trainee).
    Drill {
        /// Drill files.
        #[arg(required = true, value_name = "DRILL.toml")]
        files: Vec<PathBuf>,
        /// Fly with every crane assist on (sway control, target positioning, soft landing),
        /// switched on by the instructor at the start; without it, none.
        #[arg(long)]
        assists: bool,
        #[command(flatten)]
        records: RecordArgs,
        #[command(flatten)]
        limit: Limit,
    },
    /// A scenario file (hil-tests/scenarios) run by the scripted trainee through the whole
    /// Controller, as `sitl --scenario FILE` does; prints the same summary. With --db the run
    /// is kept as one session.
    Scenario {
        /// Scenario file.
        #[arg(value_name = "FILE.toml")]
        file: PathBuf,
        /// Seed of lever noise, bus fault draws and gusts (default: the file's).
        #[arg(long, allow_negative_numbers = true)]
        seed: Option<u64>,
        #[command(flatten)]
        records: RecordArgs,
        #[command(flatten)]
        limit: Limit,
    },
    /// The expert's norms of drills: each drill flown over --runs seeds of gusts and lever
    /// noise; the distribution of every score of every move is stored in the records database
    /// (replacing the drill's earlier norms with the same assists), where the station shows a
    /// trainee's move as a percentile of it. Prints each move's minimum, median, 90th
    /// percentile and maximum.
    Norms {
        /// Drill files.
        #[arg(required = true, value_name = "DRILL.toml")]
        files: Vec<PathBuf>,
        /// Runs per drill, seeds --first-seed, --first-seed + 1, …
        #[arg(long, default_value_t = 20, allow_negative_numbers = true,
              value_parser = clap::value_parser!(u32).range(2..=1000))]
        runs: u32,
        /// The first seed.
        #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
        first_seed: u64,
        /// Fly with every crane assist on (the norm of assisted sessions).
        #[arg(long)]
        assists: bool,
        /// The records database (default: training.sqlite in the working directory).
        #[arg(long, value_name = "FILE")]
        db: Option<PathBuf>,
        #[command(flatten)]
        limit: Limit,
    },
    /// A shift for the host speed: the expert shuttles the default cycle's box between the
    /// vessel and the truck until the time is up or its 16 moves are done (about 17 minutes), `runs`
    /// times; prints the last run's summary and the CPU time of every run.
    Shift {
        /// Simulated length of the shift \[min\].
        #[arg(long, default_value_t = 10.0, allow_negative_numbers = true, value_parser = minutes)]
        minutes: f64,
        /// Runs (the same shift each time: the machine's speed varies between them). Each is run
        /// twice: as is for the loop's CPU time, and with the Controller's ticks timed apart.
        #[arg(long, default_value_t = 5, allow_negative_numbers = true,
              value_parser = clap::value_parser!(u32).range(1..=100))]
        runs: u32,
    },
    /// The crane flown from the browser: the Controller at 1 kHz real time with the
    /// instructor station on --http; first stderr line `serving http://ADDR`.
    Serve(hil_tests::sitl::serve::ServeOptions),
    /// A training centre on one machine: N emulated cabs cab1…cabN, each the Controller at
    /// 1 kHz real time, all on Zenoh (`crane/<cab>/…`), with the centre's station on --http;
    /// first stderr line `serving http://ADDR`.
    Fleet(hil_tests::sitl::fleet::FleetOptions),
    /// MODEL.md §7: trolley starts at full speed in 20 m/s wind, hoist and gantry locked, 30 s.
    PaperCase {
        #[command(flatten)]
        common: Common,
    },
    /// All three drives in motor mode following n0 references from a CSV.
    Drive {
        /// CSV with columns t,n0_hoist,n0_trolley,n0_gantry (s, rpm; linear between rows,
        /// positive = hoisting up / towards +X / towards +Y). The run lasts until the last row.
        #[arg(long, value_name = "FILE.csv")]
        refs: PathBuf,
        #[command(flatten)]
        wind: WindArgs,
        /// Initial rope length \[m\].
        #[arg(long, default_value_t = 20.0, allow_negative_numbers = true)]
        l0: f64,
        /// Initial trolley position \[m\].
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        x0: f64,
        /// Initial gantry position \[m\].
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        y0: f64,
        #[command(flatten)]
        common: Common,
        #[command(flatten)]
        limit: Limit,
    },
    /// Trolley, gantry and hoist prescribed from a recorded crane log; the swing evolves.
    Replay {
        /// CSV with columns t,x,y,l and optionally xd,xdd,yd,ydd,ld,ldd (s, m, m/s, m/s²).
        /// Missing rates come from a natural cubic spline through the positions (C²,
        /// through every sample). The payload starts at rest, hanging.
        #[arg(long, value_name = "FILE.csv")]
        kinematics: PathBuf,
        #[command(flatten)]
        wind: WindArgs,
        #[command(flatten)]
        common: Common,
        #[command(flatten)]
        limit: Limit,
    },
}

#[derive(Args)]
struct WindArgs {
    /// Steady wind velocity along X [m/s].
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    wind_x: f64,
    /// Steady wind velocity along Y [m/s].
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    wind_y: f64,
}

#[derive(Args)]
struct Common {
    /// Output CSV ("-" for standard output).
    #[arg(long, value_name = "OUT.csv")]
    csv: PathBuf,
    /// Run the model in f32, as the controller does (default).
    #[arg(long, conflicts_with = "f64")]
    f32: bool,
    /// Run the model in f64 (the reference).
    #[arg(long)]
    f64: bool,
    /// Row interval \[s\]; a whole number of 1 ms ticks.
    #[arg(long, default_value_t = 0.01, allow_negative_numbers = true)]
    every: f64,
    /// TOML file overriding parameters of the default crane (tables as model_core::Params).
    #[arg(long, value_name = "FILE.toml")]
    params: Option<PathBuf>,
}

impl Common {
    fn every_ticks(&self) -> Result<u64, OptionError> {
        let ticks = self.every / model_core::DT;
        if !(ticks >= 1.0 && (ticks - ticks.round()).abs() < 1e-6) {
            return Err(OptionError::Every(self.every));
        }
        Ok(ticks.round() as u64)
    }

    fn params(&self) -> Result<Params, hil_tests::envelope::ParamsError> {
        match &self.params {
            Some(p) => hil_tests::envelope::params_file(p),
            None => Ok(Params::default_crane()),
        }
    }
}

impl WindArgs {
    /// The wind, each component within the DBC's mean wind range.
    fn checked(&self) -> Result<[f64; 2], OptionError> {
        let (_, max) = hil_tests::envelope::wind_mean();
        for (opt, value) in [("--wind-x", self.wind_x), ("--wind-y", self.wind_y)] {
            if value.is_nan() || value.abs() > max {
                return Err(OptionError::Wind { opt, value, max });
            }
        }
        Ok([self.wind_x, self.wind_y])
    }
}

/// Bad input, for its message.
fn bad(e: impl std::fmt::Display) -> Failure {
    Failure::Input(e.to_string())
}

/// Bad input (exit 2) or a failed run (exit 1).
enum Failure {
    Input(String),
    Run(String),
}

impl Failure {
    fn exit(self) -> ExitCode {
        let (m, code) = match self {
            Failure::Input(m) => (m, 2),
            Failure::Run(m) => (m, 1),
        };
        eprintln!("sitl: error: {m}");
        ExitCode::from(code)
    }
}

/// The main job's options, refused with a subcommand (which would ignore them).
const JOB_OPTIONS: [(&str, &str); 7] = [
    ("scenario", "--scenario"),
    ("csv_out", "--csv"),
    ("every", "--every"),
    ("candump", "--candump"),
    ("realtime", "--realtime"),
    ("seed", "--seed"),
    ("max_sim_time", "--max-sim-time"),
];

fn main() -> ExitCode {
    use clap::parser::ValueSource;
    use clap::{CommandFactory, FromArgMatches};
    let m = Cli::command().get_matches();
    let cli = Cli::from_arg_matches(&m).unwrap_or_else(|e| e.exit());
    if let Some((sub, _)) = m.subcommand() {
        if let Some((_, opt)) =
            JOB_OPTIONS.iter().find(|(id, _)| m.value_source(id) == Some(ValueSource::CommandLine))
        {
            return Failure::Input(format!(
                "{opt} is an option of the main job (no subcommand); `{sub}` does not use it"
            ))
            .exit();
        }
    }
    let Some(command) = cli.command else {
        let o = job_options(&cli.job);
        return match hil_tests::sitl::job::run_checked(&o) {
            Ok(summary) if o.stdout_taken() => {
                eprintln!("{summary}");
                ExitCode::SUCCESS
            }
            Ok(summary) => {
                println!("{summary}");
                ExitCode::SUCCESS
            }
            Err(JobError::Input(e)) => Failure::Input(e).exit(),
            Err(JobError::Run(e)) => Failure::Run(e).exit(),
        };
    };
    match command {
        Command::Shift { minutes, runs } => match shift(minutes, runs) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => Failure::Run(e.to_string()).exit(),
        },
        Command::Drill { files, assists, records, limit } => {
            match drill_cmd(&files, assists, &records, &limit) {
                Ok(code) => code,
                Err(f) => f.exit(),
            }
        }
        Command::Scenario { file, seed, records, limit } => match scenario_cmd(&file, seed, &records, &limit)
        {
            Ok(code) => code,
            Err(f) => f.exit(),
        },
        Command::Norms { files, runs, first_seed, assists, db, limit } => {
            match norms_cmd(&files, runs, first_seed, assists, db, &limit) {
                Ok(code) => code,
                Err(f) => f.exit(),
            }
        }
        Command::Serve(o) => match hil_tests::sitl::serve::serve(&o) {
            Ok(()) => ExitCode::SUCCESS,
            Err(JobError::Input(e)) => Failure::Input(e).exit(),
            Err(JobError::Run(e)) => Failure::Run(e).exit(),
        },
        Command::Fleet(o) => match hil_tests::sitl::fleet::fleet(&o) {
            Ok(()) => ExitCode::SUCCESS,
            Err(JobError::Input(e)) => Failure::Input(e).exit(),
            Err(JobError::Run(e)) => Failure::Run(e).exit(),
        },
        other => match model_job(other) {
            Ok(summary) => {
                eprintln!("sitl: {summary}");
                ExitCode::SUCCESS
            }
            Err(f) => f.exit(),
        },
    }
}

/// `sitl drill`: every file checked before the first is flown; each kept as a session with
/// --db.
fn drill_cmd(
    files: &[PathBuf],
    assists: bool,
    records: &RecordArgs,
    limit: &Limit,
) -> Result<ExitCode, Failure> {
    use hil_tests::sitl::{drill, record};
    let mut drills = Vec::new();
    for f in files {
        drills.push(drill::load_limited(f, limit.max_sim_time).map_err(bad)?);
    }
    let rec = records.open("expert")?;
    let mut ok = true;
    for d in &drills {
        let r = match &rec {
            Some((rec, trainee)) => record::fly_drill(rec, d, assists, trainee, |_| {}),
            None => drill::run(d, assists, |_| {}).map_err(record::FlyError::Crane),
        }
        .map_err(|e| Failure::Run(e.to_string()))?;
        println!("{}", r.table());
        ok &= r.finished;
    }
    if let Some((rec, trainee)) = &rec {
        ok &= records_kept(rec, &format!("{} session(s) of {trainee:?}", drills.len()));
    }
    Ok(if ok { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}

/// `sitl scenario`: the main job with a scenario file, kept as a session with --db.
fn scenario_cmd(
    file: &Path,
    seed: Option<u64>,
    records: &RecordArgs,
    limit: &Limit,
) -> Result<ExitCode, Failure> {
    use hil_tests::sitl::record;
    let o = job::JobOptions {
        scenario: Some(file.to_path_buf()),
        seed,
        progress: true,
        every: 1,
        max_sim_time: Some(limit.max_sim_time),
        ..Default::default()
    };
    // The file is checked (and its setup read for the session's row) before anything runs.
    let setup = hil_tests::sitl::scenario::load_limited(file, limit.max_sim_time).map_err(bad)?;
    let rec = records.open("trainee")?;
    let run = |hook: Option<job::TickHook>| match job::run_hooked(&o, hook) {
        Ok(r) => Ok(r),
        Err(JobError::Input(e)) => Err(Failure::Input(e)),
        Err(JobError::Run(e)) => Err(Failure::Run(e)),
    };
    let Some((rec, trainee)) = rec else {
        println!("{}", run(None)?.0);
        return Ok(ExitCode::SUCCESS);
    };
    let (info, instructor) = record::scenario_session(file, &setup, seed, &trainee);
    let mut r = record::Recording::begin(&rec, info, &instructor).map_err(bad)?;
    let out = run(Some(&mut |rig, frames| r.tick(rig, frames)));
    match &out {
        Ok((_, sum)) => r.end(Some(sum.completed)),
        Err(_) => r.end(None),
    }
    println!("{}", out?.0);
    let kept = records_kept(&rec, &format!("the session of {trainee:?}"));
    Ok(if kept { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}

/// `sitl norms`: the expert over seeds, the distributions stored and summarised.
fn norms_cmd(
    files: &[PathBuf],
    runs: u32,
    first_seed: u64,
    assists: bool,
    db: Option<PathBuf>,
    limit: &Limit,
) -> Result<ExitCode, Failure> {
    use hil_tests::sitl::{drill, record};
    let mut drills = Vec::new();
    for f in files {
        drills.push(drill::load_limited(f, limit.max_sim_time).map_err(bad)?);
    }
    let db = db.unwrap_or_else(|| {
        eprintln!(
            "sitl norms: no --db given: using {} in the working directory",
            host_bridge::records::DEFAULT_DB
        );
        PathBuf::from(host_bridge::records::DEFAULT_DB)
    });
    let rec = Recorder::open(&db).map_err(|e| Failure::Input(format!("--db {e}")))?;
    let key = if assists { record::ASSISTS.map(String::from).to_vec() } else { Vec::new() };
    let key = host_bridge::records::SessionInfo::assists_key(&key);
    for d in &drills {
        let mut flown = Vec::new();
        let mut unfinished = 0;
        for k in 0..u64::from(runs) {
            let seed = first_seed.wrapping_add(k);
            let mut d = d.clone();
            d.seed = seed;
            d.cfg.wind_seed = seed;
            eprint!("\rsitl norms: {}: run {}/{runs} (seed {seed})   ", d.name, k + 1);
            let r = drill::run(&d, assists, |_| {}).map_err(|e| Failure::Run(e.to_string()))?;
            if r.finished && r.sent.len() == d.targets.len() {
                flown.push((seed, r.sent));
            } else {
                unfinished += 1;
            }
        }
        eprintln!();
        if flown.len() < 2 {
            return Err(Failure::Run(format!(
                "{}: {} of {runs} runs finished; no norm stored",
                d.name,
                flown.len()
            )));
        }
        println!("{}", record::norms_table(d, assists, &flown, unfinished));
        let id = rec.store_norms(&d.name, &key, flown).map_err(|e| Failure::Run(e.to_string()))?;
        eprintln!("sitl norms: {}: stored as norm set {id} in {}", d.name, db.display());
    }
    Ok(ExitCode::SUCCESS)
}

fn minutes(s: &str) -> Result<f64, OptionError> {
    match s.parse::<f64>() {
        Ok(m) if (0.01..=60.0).contains(&m) => Ok(m),
        Ok(m) => Err(OptionError::Minutes(m)),
        Err(source) => Err(OptionError::NotANumber { unit: "minutes", source }),
    }
}

/// Why the shift failed.
#[derive(Debug)]
enum ShiftError {
    Crane(hil_tests::sitl::cycle::CraneRefused),
    /// Run `k` (counting both runs of each round) differs from the first.
    NotDeterministic(u32),
    NoRun,
}

impl std::fmt::Display for ShiftError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Crane(e) => e.fmt(f),
            Self::NotDeterministic(k) => {
                write!(f, "run {k} differs from run 1: the SITL is not deterministic")
            }
            Self::NoRun => f.write_str("no run"),
        }
    }
}

impl From<hil_tests::sitl::cycle::CraneRefused> for ShiftError {
    fn from(e: hil_tests::sitl::cycle::CraneRefused) -> Self {
        Self::Crane(e)
    }
}

/// Runs the shift `runs` times; the runs must agree (the same seed), their CPU times differ.
fn shift(minutes: f64, runs: u32) -> Result<(), ShiftError> {
    use hil_tests::sitl::cycle::{self, CycleSetup};
    let setup = CycleSetup::shift(minutes);
    // Each run twice: as is (the loop's CPU), and with the Controller's ticks timed apart,
    // whose fences slow the loop a little.
    let timed = CycleSetup { time_controller: true, ..setup.clone() };
    let mut cpu = Vec::new();
    let mut ctrl = Vec::new();
    let mut first: Option<cycle::CycleSummary> = None;
    for i in 1..=runs {
        let (_, sum) = cycle::run(&setup, |_| {})?;
        let (_, t) = cycle::run(&timed, |_| {})?;
        let c = sum.cpu_s();
        let share = t.controller_share.unwrap_or(f64::NAN);
        let c_ctrl = t.controller_cpu_s().unwrap_or(f64::NAN);
        eprintln!(
            "sitl: shift run {i}/{runs}: {} ticks, {} moves, CPU {c:.3} s; timed apart, the Controller's ticks \
             {c_ctrl:.3} s ({:.1} % of that run)",
            sum.ticks,
            sum.moves.len(),
            share * 100.0
        );
        cpu.push(c);
        ctrl.push(c_ctrl);
        for (k, s) in [(2 * i - 1, &sum), (2 * i, &t)] {
            if let Some(f) = &first {
                if (f.ticks, f.moves.len(), f.max_swing.to_bits())
                    != (s.ticks, s.moves.len(), s.max_swing.to_bits())
                {
                    return Err(ShiftError::NotDeterministic(k));
                }
            } else {
                first = Some(s.clone());
            }
        }
    }
    let Some(sum) = first else { return Err(ShiftError::NoRun) };
    println!("SITL shift ({minutes} min, the expert shuttling the default cycle's box):");
    print!("{}", sum.table());
    let sim = sum.ticks as f64 * 1e-3;
    let line = |what: &str, v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        let med = v[v.len() / 2];
        let (lo, hi) = (v[0], v[v.len() - 1]);
        println!(
            "  {what:<28} min / median / max {lo:.3} / {med:.3} / {hi:.3} s = {:.0}× / {:.0}× / {:.0}× real time over \
             {runs} runs; median {:.2} µs per tick",
            sim / lo,
            sim / med,
            sim / hi,
            med / sum.ticks.max(1) as f64 * 1e6
        );
    };
    line("host CPU of the shift", &mut cpu);
    // The ticks' share of a timed run's cycles times that run's CPU.
    line("the Controller's ticks alone", &mut ctrl);
    Ok(())
}

fn job_options(a: &JobArgs) -> hil_tests::sitl::job::JobOptions {
    hil_tests::sitl::job::JobOptions {
        scenario: a.scenario.clone(),
        csv: a.csv_out.clone(),
        candump: a.candump.clone(),
        realtime: a.realtime,
        seed: a.seed,
        progress: true,
        every: a.every,
        max_sim_time: Some(a.limit.max_sim_time),
    }
}

/// An initial position option within the crane's range.
fn position(p: &Params, opt: &'static str, q: Quantity, value: f64) -> Result<f64, OptionError> {
    match hil_tests::envelope::outside(p, q, value) {
        Some(expected) => Err(OptionError::Position { opt, value, expected }),
        None => Ok(value),
    }
}

/// The model jobs: inputs read and checked, the output created, then the run.
fn model_job(command: Command) -> Result<Summary, Failure> {
    let input = Failure::Input;
    match command {
        Command::Drill { .. }
        | Command::Scenario { .. }
        | Command::Norms { .. }
        | Command::Shift { .. }
        | Command::Serve(_)
        | Command::Fleet(_) => Err(input("handled in main".into())),
        Command::PaperCase { common } => {
            let (p, every) = (common.params().map_err(bad)?, common.every_ticks().map_err(bad)?);
            let mut out = open(&common, &[])?;
            let r = if common.f64 {
                runs::run_paper_case::<f64, _>(p, every, &mut out)
            } else {
                runs::run_paper_case::<f32, _>(p, every, &mut out)
            };
            finish(out, r)
        }
        Command::Drive { refs, wind, l0, x0, y0, common, limit } => {
            let (p, every) = (common.params().map_err(bad)?, common.every_ticks().map_err(bad)?);
            let (l0, x0, y0) = (
                position(&p, "--l0", Quantity::L, l0).map_err(bad)?,
                position(&p, "--x0", Quantity::X, x0).map_err(bad)?,
                position(&p, "--y0", Quantity::Y, y0).map_err(bad)?,
            );
            let w = wind.checked().map_err(bad)?;
            let table =
                DriveRefs::read_checked(&refs, &p, limit.max_sim_time).map_err(|e| input(e.to_string()))?;
            let mut out = open(&common, &[("--refs file", refs.as_path())])?;
            let r = if common.f64 {
                runs::run_drive::<f64, _>(p, &table, State::at_rest(x0, y0, l0), w, every, &mut out)
            } else {
                let s = State::at_rest(x0 as f32, y0 as f32, l0 as f32);
                runs::run_drive::<f32, _>(p, &table, s, w, every, &mut out)
            };
            finish(out, r)
        }
        Command::Replay { kinematics, wind, common, limit } => {
            let (p, every) = (common.params().map_err(bad)?, common.every_ticks().map_err(bad)?);
            let w = wind.checked().map_err(bad)?;
            let kin = Kinematics::read_checked(&kinematics, &p, limit.max_sim_time)
                .map_err(|e| input(e.to_string()))?;
            let mut out = open(&common, &[("--kinematics file", kinematics.as_path())])?;
            let r = if common.f64 {
                runs::run_replay::<f64, _>(p, &kin, w, every, &mut out)
            } else {
                runs::run_replay::<f32, _>(p, &kin, w, every, &mut out)
            };
            finish(out, r)
        }
    }
}

/// The output CSV (a temporary file until [`finish`]), refused when it is an input.
fn open(common: &Common, inputs: &[(&str, &Path)]) -> Result<Writer<Output>, Failure> {
    let mut all = inputs.to_vec();
    if let Some(p) = &common.params {
        all.push(("--params file", p.as_path()));
    }
    check_outputs(&all, &[("--csv", common.csv.as_path())]).map_err(bad)?;
    let out = Output::create("--csv", &common.csv, &[]).map_err(bad)?;
    Writer::new(out, &[]).map_err(|e| Failure::Run(format!("{}: {e}", common.csv.display())))
}

/// Keeps what was written, also when the run stopped on a model fault (the rows up to it
/// are the result); a write error discards the output.
fn finish(out: Writer<Output>, r: Result<Summary, RunError>) -> Result<Summary, Failure> {
    let written = out.finish().map_err(|e| Failure::Run(format!("writing the CSV: {e}")))?;
    if let Err(e @ RunError::Io(_)) = &r {
        return Err(Failure::Run(e.to_string()));
    }
    written.commit().map_err(|e| Failure::Run(format!("writing the CSV: {}", job::io_cause(&e))))?;
    r.map_err(|e| Failure::Run(e.to_string()))
}
