//! The `sitl` main job: setup from a scenario file (or the default cycle), recording to CSV
//! and candump, progress on stderr, the summary table.

use super::cycle::{self, CycleSetup, CycleSummary};
use super::rig::Rig;
use crate::csv::Writer;
use crate::files::{check_outputs, Output};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Extra CSV columns after the model's: processed levers, safety mode, the seat command
/// \[m\] with its velocity [m/s] and acceleration [m/s²] (differences of the 1 ms commands),
/// the cylinder's position \[m\] and acceleration (what the seat feels) and the cab's vertical
/// acceleration from the Controller's vibration model [m/s²].
pub const JOB_COLUMNS: [&str; 10] = [
    "lever_hoist",
    "lever_trolley",
    "lever_gantry",
    "mode",
    "cyl_cmd",
    "cyl_cmd_vel",
    "cyl_cmd_acc",
    "cyl_pos",
    "seat_acc",
    "cab_acc",
];
/// CAN interface name written to candump logs.
pub const IFACE: &str = "can0";

/// What the command line asked for.
#[derive(Clone, Debug, Default)]
pub struct JobOptions {
    /// Scenario file.
    pub scenario: Option<PathBuf>,
    /// CSV output.
    pub csv: Option<PathBuf>,
    /// candump output.
    pub candump: Option<PathBuf>,
    /// Pace at wall clock.
    pub realtime: bool,
    /// Seed override.
    pub seed: Option<u64>,
    /// Progress line on stderr.
    pub progress: bool,
    /// A CSV row every this many ticks (0 is taken as 1).
    pub every: u64,
    /// Bound of the simulated time \[s\] (default [`crate::envelope::MAX_SIM_TIME`]).
    pub max_sim_time: Option<f64>,
}

/// A job's failure: bad input (nothing was run or written) or a failing run.
#[derive(Clone, Debug, PartialEq)]
pub enum JobError {
    /// Bad input: a file, a value or an output path.
    Input(String),
    /// The run or its output failed.
    Run(String),
}

impl JobError {
    /// Bad input, for its message.
    pub fn input(e: impl std::fmt::Display) -> Self {
        Self::Input(e.to_string())
    }
}

/// An output's failure as its I/O error says it (the callers name the output).
pub fn io_cause(e: &crate::files::OutputError) -> String {
    std::error::Error::source(e).map_or_else(|| e.to_string(), ToString::to_string)
}

impl std::fmt::Display for JobError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            JobError::Input(m) | JobError::Run(m) => f.write_str(m),
        }
    }
}

impl JobOptions {
    /// Whether an output goes to standard output (then the summary goes to stderr).
    pub fn stdout_taken(&self) -> bool {
        [&self.csv, &self.candump].iter().any(|p| p.as_ref().is_some_and(|p| p.as_os_str() == "-"))
    }
}

/// The seat command's velocity and acceleration from its 1 ms samples.
#[derive(Clone, Copy, Debug, Default)]
pub struct CmdRates {
    prev: Option<(f32, f32)>,
    /// Velocity [m/s] and acceleration [m/s²] at the last sample.
    pub vel: f32,
    pub acc: f32,
}

impl CmdRates {
    /// Takes the command of the next tick.
    pub fn push(&mut self, cmd: f32) {
        let dt = firmware::TICK_S;
        let (vel, acc) = match self.prev {
            Some((c, v)) => {
                let vel = (cmd - c) / dt;
                (vel, (vel - v) / dt)
            }
            None => (0.0, 0.0),
        };
        self.prev = Some((cmd, vel));
        self.vel = vel;
        self.acc = acc;
    }
}

/// One CSV row of the rig's state (`rates` fed with every tick's command).
pub fn csv_row(rig: &Rig, rates: &CmdRates) -> [f64; 22] {
    let s = rig.snap();
    let m = s.model;
    let lev = s.levers;
    [
        s.tick as f64 * 1e-3,
        m.x() as f64,
        m.xd() as f64,
        m.y() as f64,
        m.yd() as f64,
        m.l() as f64,
        m.ld() as f64,
        m.phi() as f64,
        m.phid() as f64,
        m.theta() as f64,
        m.thetad() as f64,
        s.tension as f64,
        lev.hoist as f64,
        lev.trolley as f64,
        lev.gantry as f64,
        s.mode as u8 as f64,
        s.cylinder.cmd as f64,
        rates.vel as f64,
        rates.acc as f64,
        rig.hw.servo.position() as f64,
        rig.hw.servo.acceleration() as f64,
        rig.c.vibration().acc() as f64,
    ]
}

/// Runs the job: the scenario is loaded and checked and every output created (each a
/// temporary file, none onto an input or another output) before the run starts; the
/// outputs replace their targets only when the run is complete.
pub fn run_checked(o: &JobOptions) -> Result<String, JobError> {
    run_hooked(o, None).map(|(s, _)| s)
}

/// After each tick, the rig and the wire frames of that tick (`(µs, frame)`).
pub type TickHook<'a> = &'a mut dyn FnMut(&Rig, &[(u64, protocol::Frame)]);

/// As [`run_checked`], with `hook` called after every tick; also returns the run's summary.
pub fn run_hooked(o: &JobOptions, mut hook: Option<TickHook>) -> Result<(String, CycleSummary), JobError> {
    let setup = setup_of(o)?;
    check_files(o)?;
    let mut csv = match &o.csv {
        Some(p) => Some(
            Writer::new(Output::create("--csv", p, &[]).map_err(JobError::input)?, &JOB_COLUMNS)
                .map_err(|e| JobError::Run(format!("writing the CSV: {e}")))?,
        ),
        None => None,
    };
    let mut dump = match &o.candump {
        Some(p) => Some(Output::create("--candump", p, &[]).map_err(JobError::input)?),
        None => None,
    };
    let mut io_err: Option<String> = None;
    let start = Instant::now();
    let mut first = true;
    let mut rates = CmdRates::default();
    let every = o.every.max(1);
    let wants_frames = dump.is_some() || hook.is_some();
    let (rig, sum) = cycle::run(&setup, |rig| {
        if first && wants_frames {
            rig.hw.bus.enable_log();
            first = false;
        }
        let t = rig.c.ticks();
        rates.push(rig.snap().cylinder.cmd);
        if let Some(w) = csv.as_mut().filter(|_| (t - 1).is_multiple_of(every)) {
            if let Err(e) = w.row(&csv_row(rig, &rates)) {
                io_err.get_or_insert(format!("writing the CSV: {e}"));
            }
        }
        let frames = if wants_frames { rig.hw.bus.take_log() } else { Vec::new() };
        if let Some(d) = dump.as_mut() {
            for (us, f) in &frames {
                let line = host_bridge::candump::format_line(*us as f64 * 1e-6, IFACE, f);
                if let Err(e) = writeln!(d, "{line}") {
                    io_err.get_or_insert(format!("writing the candump log: {e}"));
                }
            }
        }
        if let Some(h) = hook.as_mut() {
            h(rig, &frames);
        }
        if o.progress && t.is_multiple_of(5000) {
            progress(t, rig.snap());
        }
        if o.realtime {
            let due = Duration::from_micros(t * 1000);
            if let Some(wait) = due.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
        }
    })
    .map_err(|e| JobError::Run(e.to_string()))?;
    if o.progress {
        eprintln!();
    }
    if let Some(e) = io_err {
        return Err(JobError::Run(e));
    }
    if let Some(w) = csv {
        let out = w.finish().map_err(|e| JobError::Run(format!("writing the CSV: {e}")))?;
        out.commit().map_err(|e| JobError::Run(format!("writing the CSV: {}", io_cause(&e))))?;
    }
    if let Some(d) = dump {
        d.commit().map_err(|e| JobError::Run(format!("writing the candump log: {}", io_cause(&e))))?;
    }
    let _ = rig;
    let text = format!(
        "SITL summary ({}):\n{}",
        o.scenario.as_ref().map_or("default ship-to-shore cycle".into(), |p| p.display().to_string()),
        sum.table()
    );
    Ok((text, sum))
}

/// The scenario's setup (or the default cycle's) within `--max-sim-time`, with `--seed`.
fn setup_of(o: &JobOptions) -> Result<CycleSetup, JobError> {
    let limit = o.max_sim_time.unwrap_or(crate::envelope::MAX_SIM_TIME);
    let mut setup = match &o.scenario {
        Some(p) => super::scenario::load_limited(p, limit).map_err(JobError::input)?,
        None => CycleSetup::default_cycle(),
    };
    if setup.max_time > limit {
        return Err(JobError::Input(format!(
            "the default cycle runs up to {} s, beyond --max-sim-time {limit} s",
            setup.max_time
        )));
    }
    if let Some(s) = o.seed {
        setup.seed = s;
        setup.cfg.wind_seed = s;
    }
    Ok(setup)
}

/// The outputs overwrite no input (the scenario, its lever CSV) and not each other.
fn check_files(o: &JobOptions) -> Result<(), JobError> {
    let inputs: Vec<(&str, PathBuf)> = match &o.scenario {
        Some(p) => std::iter::once(("scenario", p.clone()))
            .chain(super::scenario::input_files(p).into_iter().map(|f| ("levers_csv", f)))
            .collect(),
        None => Vec::new(),
    };
    let inputs: Vec<(&str, &Path)> = inputs.iter().map(|(w, p)| (*w, p.as_path())).collect();
    let outputs: Vec<(&str, &Path)> = [("--csv", &o.csv), ("--candump", &o.candump)]
        .into_iter()
        .filter_map(|(w, p)| Some((w, p.as_deref()?)))
        .collect();
    check_outputs(&inputs, &outputs).map_err(JobError::input)
}

/// The progress line at tick `t`, over the last one.
fn progress(t: u64, s: &firmware::Snapshot) {
    eprint!(
        "\rsitl: t {:6.1} s  x {:6.2} m  l {:5.2} m  swing {:+.3} rad  {:?}   ",
        t as f64 * 1e-3,
        s.model.x(),
        s.model.l(),
        s.model.phi(),
        s.mode
    );
}
