//! `host-bridge`: SocketCAN ↔ visual PC, recording, replay, instructor commands, plots.

use std::collections::HashSet;
use std::fs::File;
use std::io::{BufReader, BufWriter, Write};
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::{Parser, Subcommand};
use host_bridge::bridge::{cycle_frames, Mirror, VisualState};
use host_bridge::can::Can;
use host_bridge::candump::{format_line, read_log, LineError, LogEntry, LogReader};
use host_bridge::centre::session::{self, ZenohOptions, CAB_LISTEN};
use host_bridge::centre::{self, keys};
use host_bridge::files::{open_input, Output};
use host_bridge::instructor::{parse_faults, Settings};
use host_bridge::records::live::BusRecording;
use host_bridge::records::{EventKind, Recorder, SessionInfo, SessionKind, WindSetting};
use host_bridge::station::{self, CabEcho, CabExtras, RunInfo, SessionChange, Station, StationConfig};
use host_bridge::wbv::Exposure;
use host_bridge::{plot, range, scores, table};
use protocol::{CanMessage, HostHeartbeat, HostState, InstructorCmd, Msg, TxCounter};

#[derive(Parser)]
#[command(version, about = "Crane-cab CAN bus bridge to the visual PC")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Bridge a live bus: decode, mirror to the visual PC over UDP, send the host heartbeat.
    Run {
        /// CAN interface, e.g. can0 or vcan0.
        #[arg(long)]
        can: String,
        /// Visual PC address, e.g. 127.0.0.1:5005.
        #[arg(long)]
        visual: String,
        /// Record every frame (received and sent) in candump -L format.
        #[arg(long)]
        record: Option<PathBuf>,
        /// Send JSON lines instead of the binary datagram.
        #[arg(long)]
        json: bool,
        /// Stop after this many seconds, > 0 (default: run until killed).
        #[arg(long, allow_hyphen_values = true, value_parser = parse_duration)]
        duration: Option<f64>,
    },
    /// Play a recording to the visual PC with its original timing.
    ///
    /// A log with malformed lines or bad timestamps (decreasing, relative mixed with epoch)
    /// is refused before anything is sent. Frames that do not decode and values outside the
    /// DBC range are reported as FILE:LINE:COLUMN on stderr (exit status 2); out-of-range
    /// values reach the visual PC clamped, with their `out_of_range` bit set.
    Replay {
        /// candump -L log file.
        file: PathBuf,
        /// Visual PC address.
        #[arg(long)]
        visual: String,
        /// Time scale, 0.01 to 1000: 2 = twice as fast; 0 = as fast as possible.
        #[arg(long, default_value_t = 1.0, allow_hyphen_values = true, value_parser = parse_speed)]
        speed: f64,
        /// A pause between two frames longer than this (in log seconds, up to 86400) is
        /// reported and skipped, not waited for.
        #[arg(long, default_value_t = 10.0, allow_hyphen_values = true, value_parser = parse_max_gap)]
        max_gap: f64,
        /// Send JSON lines instead of the binary datagram.
        #[arg(long)]
        json: bool,
    },
    /// Bridge a live bus as `run` does and serve the instructor station on --http (the
    /// station is then the instructor console: do not `send` meanwhile).
    Serve {
        /// CAN interface, e.g. can0 or vcan0.
        #[arg(long)]
        can: String,
        /// Address of the station (a non-loopback address needs --token-file).
        #[arg(long, default_value = "127.0.0.1:8080", value_name = "ADDR")]
        http: SocketAddr,
        /// Visual PC address, e.g. 127.0.0.1:5005 (default: no UDP mirror).
        #[arg(long)]
        visual: Option<String>,
        /// Record every frame (received and sent) in candump -L format.
        #[arg(long)]
        record: Option<PathBuf>,
        /// Send JSON lines instead of the binary datagram.
        #[arg(long)]
        json: bool,
        /// File holding the token every command needs: a regular file of mode 600 holding one
        /// token of at least 16 characters.
        #[arg(long, value_name = "FILE")]
        token_file: Option<PathBuf>,
        /// Stop after this many seconds, > 0 (default: run until killed).
        #[arg(long, allow_hyphen_values = true, value_parser = parse_duration)]
        duration: Option<f64>,
        /// The trainee records database: each session of a trainee signed in at the station
        /// (default: training.sqlite in the working directory). One that cannot be used
        /// leaves the station without records, saying why.
        #[arg(long, value_name = "FILE", conflicts_with = "no_db")]
        db: Option<PathBuf>,
        /// No records.
        #[arg(long)]
        no_db: bool,
        /// The cab's name on Zenoh (crane/NAME/…) and in the station: letters, digits, - and
        /// _ (default: the interface's name).
        #[arg(long, value_name = "NAME")]
        cab: Option<String>,
        /// Who is in the seat, as the centre's tile shows it (1 to 64 characters, no control
        /// characters, `/` or `\`; trimmed).
        #[arg(long, value_name = "NAME")]
        trainee: Option<String>,
        #[command(flatten)]
        zenoh: ZenohOptions,
    },
    /// The training centre's station: every cab heard on Zenoh (crane/*/…) as a tile of
    /// the overview on --http, each cab's full station at /cab/<cab>/, its commands sent to
    /// that cab alone. Connects to tcp/127.0.0.1:7447 unless told otherwise.
    Centre {
        /// Address of the centre's pages (a non-loopback address needs --token-file).
        #[arg(long, default_value = "127.0.0.1:8090", value_name = "ADDR")]
        http: SocketAddr,
        /// File holding the token every command needs: a regular file of mode 600 holding one
        /// token of at least 16 characters.
        #[arg(long, value_name = "FILE")]
        token_file: Option<PathBuf>,
        #[command(flatten)]
        zenoh: ZenohOptions,
    },
    /// A Zenoh router for a centre's network (what zenohd does, in this binary): routes
    /// between the cabs and the centre, with the access control of its --zenoh-config.
    Router {
        #[command(flatten)]
        zenoh: ZenohOptions,
    },
    /// Send an instructor command (settings persist in --state between calls).
    Send {
        /// CAN interface.
        iface: String,
        #[command(subcommand)]
        what: SendCmd,
        /// Settings and counter state file.
        #[arg(long, default_value = "/tmp/host-bridge-instructor.json")]
        state: PathBuf,
        /// Frames to send (100 ms apart, 1 to 100), so one lost frame does not lose the command.
        #[arg(long, default_value_t = 3, value_parser = parse_repeat, allow_negative_numbers = true)]
        repeat: usize,
    },
    /// Print a readable table of a recording.
    ///
    /// Values outside their DBC range are marked "!range". Every problem (malformed line,
    /// bad timestamp, frame that does not decode, value out of range) is listed as
    /// FILE:LINE:COLUMN on stderr (exit status 2).
    Decode {
        /// candump -L log file.
        file: PathBuf,
    },
    /// Table of the move scores (MoveScore frames) in a recording: one row per pick or place,
    /// then a total and a mean row.
    ///
    /// Columns: kind, log time of the frame, cycle time, maximum swing while airborne,
    /// residual swing at the last touchdown, landing speed (fastest touchdown), HARD if a
    /// touchdown was above 0.5 m/s, alignment error at lock/unlock, attempts (touchdowns),
    /// collisions. ">=" marks a value the cab saturated at the top of its DBC range (the
    /// alignment error of a move without a target is sent that way). Malformed lines and
    /// MoveScore frames that do not decode are reported as FILE:LINE:COLUMN on stderr (exit status 2);
    /// other frames are skipped (`decode` checks them).
    Scores {
        /// candump -L log file.
        file: PathBuf,
    },
    /// Plot swing angles and rates, rope tension and cylinder stroke from a recording.
    ///
    /// A log with malformed lines or bad timestamps is refused (nothing written); frames that
    /// do not decode are reported as FILE:LINE:COLUMN on stderr (exit status 2).
    Plot {
        /// candump -L log file.
        file: PathBuf,
        /// Output PNG, named `*.png` (written complete or not at all; not the input).
        #[arg(long, default_value = "swing.png", value_parser = parse_png)]
        out: PathBuf,
    },
    /// Write a synthetic recording (for trying decode/plot/replay without a cab).
    DemoLog {
        /// Output candump -L log.
        out: PathBuf,
        /// Length in seconds, > 0 and at most 3600.
        #[arg(long, default_value_t = 20.0, allow_hyphen_values = true, value_parser = parse_seconds)]
        seconds: f64,
    },
}

#[derive(Subcommand)]
enum SendCmd {
    /// Mean wind speed and direction.
    #[command(allow_negative_numbers = true)]
    Wind {
        /// Mean wind speed [m/s].
        speed: f32,
        /// Direction the wind blows towards [deg], counter-clockwise from the trolley axis,
        /// -360 to 360.
        #[arg(default_value_t = 0.0, value_parser = parse_dir)]
        dir_deg: f32,
    },
    /// Gust intensity (sigma / mean, 0..1).
    #[command(allow_negative_numbers = true)]
    Gusts {
        /// Intensity.
        intensity: f32,
    },
    /// Fault reset (sends a rising edge).
    Reset,
    /// Freeze or unfreeze the simulation.
    Freeze {
        /// on or off.
        #[arg(value_parser = ["on", "off"])]
        state: String,
    },
    /// Set the injected faults (replaces the set; `none` clears).
    Fault {
        /// Fault names, see --help of `send` or the error listing them.
        #[arg(required = true)]
        names: Vec<String>,
    },
    /// Switch the crane assists (replaces the set; `none` switches every one off).
    Assists {
        /// sway, positioning, soft-landing, or none.
        #[arg(required = true)]
        names: Vec<String>,
    },
    /// Select a scenario.
    #[command(allow_negative_numbers = true)]
    Scenario {
        /// Scenario number.
        number: u8,
    },
    /// Re-send the current settings.
    Show,
}

/// Largest `--speed`.
const MAX_SPEED: f64 = 1000.0;
/// Smallest `--speed` other than 0.
const MIN_SPEED: f64 = 0.01;
/// Largest `--max-gap` [s] (a day).
const MAX_GAP: f64 = 86_400.0;
/// Largest `demo-log --seconds`.
const MAX_DEMO_SECONDS: f64 = 3600.0;
/// Problems printed by `replay` and `plot` before they only count (`decode` lists all).
const MAX_SHOWN: usize = 20;

/// Why an option's value is refused (clap shows it after the option's name).
#[derive(Debug)]
enum OptionError {
    NotANumber(String),
    NotFinite(String),
    Speed,
    /// Seconds > 0 and at most `max`.
    Seconds {
        max: f64,
    },
    Duration,
    Png,
    Repeat,
    Direction,
}

impl std::fmt::Display for OptionError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NotANumber(s) => write!(f, "{s:?} is not a number"),
            Self::NotFinite(s) => write!(f, "{s} is not finite"),
            Self::Speed => write!(f, "expected 0 (as fast as possible) or {MIN_SPEED} to {MAX_SPEED}"),
            Self::Seconds { max } => write!(f, "expected seconds > 0 and at most {max}"),
            Self::Duration => write!(f, "expected seconds > 0"),
            Self::Png => write!(f, "expected a file name ending in .png (the plot is a PNG image)"),
            Self::Repeat => write!(f, "expected a whole number from 1 to 100"),
            Self::Direction => write!(f, "expected degrees from -360 to 360"),
        }
    }
}

impl std::error::Error for OptionError {}

fn number(s: &str) -> Result<f64, OptionError> {
    let v: f64 = s.trim().parse().map_err(|_| OptionError::NotANumber(s.into()))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(OptionError::NotFinite(s.into()))
    }
}

fn parse_speed(s: &str) -> Result<f64, OptionError> {
    let v = number(s)?;
    if v == 0.0 || (MIN_SPEED..=MAX_SPEED).contains(&v) {
        Ok(v)
    } else {
        Err(OptionError::Speed)
    }
}

fn parse_max_gap(s: &str) -> Result<f64, OptionError> {
    let v = number(s)?;
    if v > 0.0 && v <= MAX_GAP {
        Ok(v)
    } else {
        Err(OptionError::Seconds { max: MAX_GAP })
    }
}

fn parse_seconds(s: &str) -> Result<f64, OptionError> {
    let v = number(s)?;
    if v > 0.0 && v <= MAX_DEMO_SECONDS {
        Ok(v)
    } else {
        Err(OptionError::Seconds { max: MAX_DEMO_SECONDS })
    }
}

fn parse_duration(s: &str) -> Result<f64, OptionError> {
    let v = number(s)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(OptionError::Duration)
    }
}

/// The plot's image format follows the name; only PNG is built in.
fn parse_png(s: &str) -> Result<PathBuf, OptionError> {
    let p = PathBuf::from(s);
    if p.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")) && !s.ends_with('/') {
        Ok(p)
    } else {
        Err(OptionError::Png)
    }
}

fn parse_repeat(s: &str) -> Result<usize, OptionError> {
    match s.trim().parse::<usize>() {
        Ok(n @ 1..=100) => Ok(n),
        _ => Err(OptionError::Repeat),
    }
}

fn parse_dir(s: &str) -> Result<f32, OptionError> {
    let v = number(s)?;
    if (-360.0..=360.0).contains(&v) {
        Ok(v as f32)
    } else {
        Err(OptionError::Direction)
    }
}

/// Why a command failed: bad input (exit status 2) or the system (exit status 1).
enum Fail {
    Input(String),
    System(String),
}

impl From<String> for Fail {
    fn from(s: String) -> Self {
        Self::System(s)
    }
}

impl From<host_bridge::files::OutputError> for Fail {
    fn from(e: host_bridge::files::OutputError) -> Self {
        Self::System(e.to_string())
    }
}

/// Marks an error as caused by the input.
trait Bad<T> {
    fn bad(self) -> Result<T, Fail>;
}

impl<T, E: std::fmt::Display> Bad<T> for Result<T, E> {
    fn bad(self) -> Result<T, Fail> {
        self.map_err(|e| Fail::Input(e.to_string()))
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.cmd {
        Cmd::Run { can, visual, record, json, duration } => {
            run(&can, Some(&visual), record.as_deref(), json, duration, None)
        }
        Cmd::Serve {
            can,
            http,
            visual,
            record,
            json,
            token_file,
            duration,
            db,
            no_db,
            cab,
            trainee,
            zenoh,
        } => {
            let o = ServeOpts { http, token_file, db, no_db, cab, trainee, zenoh };
            serve(&can, &o, visual.as_deref(), record.as_deref(), json, duration)
        }
        Cmd::Centre { http, token_file, zenoh } => centre(http, token_file.as_deref(), &zenoh),
        Cmd::Router { zenoh } => router(&zenoh),
        Cmd::Replay { file, visual, speed, max_gap, json } => replay(&file, &visual, speed, max_gap, json),
        Cmd::Send { iface, what, state, repeat } => send(&iface, what, &state, repeat),
        Cmd::Decode { file } => decode(&file),
        Cmd::Scores { file } => scores_cmd(&file),
        Cmd::Plot { file, out } => plot_cmd(&file, &out),
        Cmd::DemoLog { out, seconds } => demo_log(&out, seconds),
    };
    match r {
        Ok(code) => code,
        Err(Fail::Input(e)) => {
            eprintln!("host-bridge: {e}");
            ExitCode::from(2)
        }
        Err(Fail::System(e)) => {
            eprintln!("host-bridge: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Entries with line numbers, and the problems of the bad lines.
type Loaded = (Vec<(usize, LogEntry)>, Vec<LineError>);

fn load_log(file: &Path) -> Result<Loaded, Fail> {
    let f = open_input(file, "a candump -L log file").bad()?;
    Ok(read_log(BufReader::new(f)))
}

/// Prints problems as `FILE:LINE:COLUMN: what`, the first `limit` of them, then how many
/// more there were.
struct Report<'a> {
    file: &'a Path,
    limit: usize,
    total: usize,
}

impl<'a> Report<'a> {
    fn new(file: &'a Path, limit: usize) -> Self {
        Self { file, limit, total: 0 }
    }

    fn add(&mut self, e: &LineError) {
        if self.total < self.limit {
            eprintln!("{}:{}:{}: {}", self.file.display(), e.line, e.col, e.msg);
        }
        self.total += 1;
    }

    fn finish(&self) {
        if self.total > self.limit {
            eprintln!(
                "{}: {} more not shown (`host-bridge decode` lists all)",
                self.file.display(),
                count(self.total - self.limit, "problem")
            );
        }
    }
}

/// `1 problem`, `2 problems`.
fn count(n: usize, what: &str) -> String {
    format!("{n} {what}{}", if n == 1 { "" } else { "s" })
}

/// Refuses a log with malformed lines or bad timestamps: its timing cannot be trusted.
fn refuse_bad_lines(file: &Path, errs: &[LineError], what: &str) -> Result<(), Fail> {
    if errs.is_empty() {
        return Ok(());
    }
    let mut r = Report::new(file, MAX_SHOWN);
    errs.iter().for_each(|e| r.add(e));
    r.finish();
    Err(Fail::Input(format!("{}: {}; {what}", file.display(), count(errs.len(), "bad line"))))
}

fn udp(visual: &str) -> Result<UdpSocket, Fail> {
    let sock = UdpSocket::bind("0.0.0.0:0").map_err(|e| format!("UDP bind: {e}"))?;
    sock.connect(visual)
        .map_err(|e| format!("--visual {visual:?}: {e}; expected an address like 127.0.0.1:5005"))
        .bad()?;
    Ok(sock)
}

fn send_visual(sock: &UdpSocket, s: &VisualState, json: bool) {
    // The visual PC may not listen yet (ECONNREFUSED): that is not a bridge failure.
    let _ = if json { sock.send(format!("{}\n", s.to_json()).as_bytes()) } else { sock.send(&s.to_bytes()) };
}

/// The station's side of `serve`: commands to send, states and scores to publish.
struct Served {
    st: std::sync::Arc<Station>,
    /// The seat's exposure from the cue acceleration of each 10 ms state.
    seat: Exposure,
    /// A command was sent: from then on the settings are re-sent every DBC period.
    commanded: bool,
    next_cmd: Instant,
    /// The records' writer, and the session of the trainee signed in with its own exposure.
    records: Option<Recorder>,
    session: Option<(BusRecording, Exposure)>,
}

/// `serve`'s station options: its address, token and records, and its name on Zenoh.
struct ServeOpts {
    http: SocketAddr,
    token_file: Option<PathBuf>,
    db: Option<PathBuf>,
    no_db: bool,
    cab: Option<String>,
    trainee: Option<String>,
    zenoh: ZenohOptions,
}

fn serve(
    iface: &str,
    o: &ServeOpts,
    visual: Option<&str>,
    record: Option<&Path>,
    json: bool,
    duration: Option<f64>,
) -> Result<ExitCode, Fail> {
    let token = o.token_file.as_deref().map(station::token::read_token_file).transpose().bad()?;
    station::check_bind(o.http, token.as_deref()).bad()?;
    let cab = o.cab.clone().unwrap_or_else(|| iface.to_string());
    keys::check_cab(&cab).map_err(|e| format!("--cab: {e}")).bad()?;
    let trainee = o.trainee.as_deref().map(host_bridge::records::text::trainee_name).transpose();
    let trainee = trainee.map_err(|e| format!("--trainee: {e}")).bad()?;
    let zcfg = o.zenoh.config(&[CAB_LISTEN]).bad()?;
    host_bridge::can::check_iface(iface).bad()?;
    let first = RunInfo { title: format!("bus {iface}"), ..Default::default() };
    let st = Station::new(StationConfig { cab: cab.clone(), levers: false, token, run: first });
    let served = station::spawn(st.clone(), o.http).bad()?;
    let zsession = session::open(zcfg, &o.zenoh).bad()?;
    let (records, setup, notes) = station::records::open(o.db.as_deref(), o.no_db);
    st.set_records(setup);
    eprintln!("serving http://{}", served.addr);
    centre::publish::spawn(st.clone(), zsession, trainee).map_err(|e| Fail::System(e.to_string()))?;
    eprintln!("zenoh: crane/{cab}/… {}", o.zenoh.describe(&[CAB_LISTEN]));
    for n in notes {
        eprintln!("host-bridge: {n}");
    }
    let link = Served {
        st,
        seat: Exposure::new(100.0),
        commanded: false,
        next_cmd: Instant::now(),
        records,
        session: None,
    };
    run(iface, visual, record, json, duration, Some(link))
}

/// The centre connects to a cab's default listener when told nothing.
fn centre_options(z: &ZenohOptions) -> ZenohOptions {
    let mut z = z.clone();
    if z.zenoh_connect.is_empty() && z.zenoh_listen.is_empty() && z.zenoh_config.is_none() {
        z.zenoh_connect.push(CAB_LISTEN.into());
    }
    z
}

fn centre(http: SocketAddr, token_file: Option<&Path>, zenoh: &ZenohOptions) -> Result<ExitCode, Fail> {
    let token = token_file.map(station::token::read_token_file).transpose().bad()?;
    station::check_bind(http, token.as_deref()).bad()?;
    let z = centre_options(zenoh);
    let session = session::open(z.config(&[]).bad()?, &z).bad()?;
    let c = centre::Centre::new(session, token);
    let served = centre::server::spawn(c, http).bad()?;
    eprintln!("serving http://{}", served.addr);
    eprintln!("zenoh: crane/*/… {}", z.describe(&[]));
    served.thread.join().map_err(|_| Fail::System("the centre's server stopped".into()))?;
    Err(Fail::System("the centre's server stopped".into()))
}

fn router(zenoh: &ZenohOptions) -> Result<ExitCode, Fail> {
    let mut c = zenoh.config(&[]).bad()?;
    // A router by this command, whatever the file says.
    c.insert_json5("mode", "\"router\"").map_err(|e| Fail::Input(format!("mode: {e}")))?;
    let _session = session::open(c, zenoh).bad()?;
    eprintln!("zenoh router: {}", zenoh.describe(&[]));
    loop {
        std::thread::park();
    }
}

impl Served {
    /// Acts on a sign-in or end at the station: the session ends, a new one starts.
    fn sessions(&mut self) {
        let Some(change) = self.st.take_session_change() else { return };
        if let Some((s, seat)) = self.session.take() {
            s.end(None, Some(seat.summary()));
        }
        let (SessionChange::SignIn(trainee), Some(rec)) = (change, self.records.as_ref()) else { return };
        let c = self.st.settings();
        let info = SessionInfo {
            cab: self.st.config().cab.clone(),
            trainee,
            kind: SessionKind::Run,
            name: self.st.title(),
            assists: station::assist_names(protocol::assist_bits([c.sway, c.positioning, c.soft_landing]))
                .iter()
                .map(|s| s.to_string())
                .collect(),
            wind: Some(WindSetting { mean: c.wind_mean, dir_deg: c.wind_dir.to_degrees(), gust: c.gust }),
            seed: None,
            criteria: None,
            expected_moves: None,
            scene: None,
        };
        match rec.begin(info) {
            Ok(s) => self.session = Some((BusRecording::new(s), Exposure::new(100.0))),
            Err(e) => eprintln!("host-bridge: records: {e}"),
        }
    }

    /// What the station shows of the recording, and the notes as the session's events.
    fn report(&mut self) {
        let Some(rec) = self.records.as_ref() else { return };
        if let Some((s, _)) = self.session.as_mut() {
            for (kind, what) in self.st.take_notes() {
                let k = if kind == "scenario" { EventKind::Note } else { EventKind::Instructor };
                s.event(k, kind, &what);
            }
        }
        let w = rec.stats();
        self.st.report_recording(station::Recording {
            trainee: self.st.trainee().filter(|_| self.session.is_some()),
            dropped: w.dropped,
            failed: w.failed,
            last_error: w.last_error,
        });
    }
}

fn run(
    iface: &str,
    visual: Option<&str>,
    record: Option<&Path>,
    json: bool,
    duration: Option<f64>,
    station: Option<Served>,
) -> Result<ExitCode, Fail> {
    let can = Can::open(iface).bad()?;
    let out = visual.map(udp).transpose()?;
    // Written as it goes (flushed every heartbeat), so a killed bridge keeps its recording.
    let rec = match record {
        Some(p) => {
            if let Ok(m) = std::fs::metadata(p) {
                if !m.is_file() {
                    return Err(Fail::Input(format!("--record {}: not a regular file", p.display())));
                }
            }
            Some(BufWriter::new(File::create(p).map_err(|e| format!("--record {}: {e}", p.display())).bad()?))
        }
        None => None,
    };
    let epoch =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64());
    let mut b = Bridge {
        iface,
        can,
        out,
        json,
        rec,
        epoch,
        start: Instant::now(),
        mirror: Mirror::new(),
        tx: TxCounter::new(),
        other_bad: 0,
        moves: Vec::new(),
        range_named: HashSet::new(),
        station,
    };
    let hb_period = Duration::from_millis(u64::from(HostHeartbeat::PERIOD_MS));
    let mut next_hb = Instant::now();
    let mut next_report = Instant::now() + Duration::from_secs(5);
    eprintln!(
        "host-bridge: bridging {iface} -> {} ({})",
        visual.unwrap_or("no visual PC"),
        if json { "JSON" } else { "binary v1" }
    );
    loop {
        if duration.is_some_and(|d| b.start.elapsed().as_secs_f64() >= d) {
            break;
        }
        if Instant::now() >= next_hb {
            b.heartbeat()?;
            next_hb += hb_period;
        }
        b.commands()?;
        let mut wait = next_hb.saturating_duration_since(Instant::now()).max(Duration::from_millis(1));
        if b.station.is_some() {
            // Commands wait at most this long for the loop.
            wait = wait.min(Duration::from_millis(5));
        }
        match b.can.recv(wait).map_err(|e| format!("{iface}: receive: {e}"))? {
            None => {}
            Some(Err(what)) => {
                b.other_bad += 1;
                eprintln!("host-bridge: {iface}: {what}");
            }
            Some(Ok(f)) => b.receive(&f),
        }
        if Instant::now() >= next_report {
            eprintln!("host-bridge: stats {:?}, other bad frames {}", b.mirror.stats, b.other_bad);
            next_report += Duration::from_secs(5);
        }
    }
    b.finish()
}

/// `run`'s loop: the bus, where what it hears goes, and what it has seen.
struct Bridge<'a> {
    iface: &'a str,
    can: Can,
    /// The visual PC's socket.
    out: Option<UdpSocket>,
    json: bool,
    /// `--record`'s candump log.
    rec: Option<BufWriter<File>>,
    /// Wall-clock time at `start` [s since the Unix epoch].
    epoch: f64,
    start: Instant,
    mirror: Mirror,
    tx: TxCounter,
    /// Frames the socket could not deliver as CAN frames.
    other_bad: u64,
    moves: Vec<scores::MoveRow>,
    /// Each out-of-range signal is named once; the stats line counts them all.
    range_named: HashSet<(&'static str, &'static str)>,
    station: Option<Served>,
}

impl Bridge<'_> {
    fn now(&self) -> f64 {
        self.epoch + self.start.elapsed().as_secs_f64()
    }

    fn record(&mut self, t: f64, f: &protocol::Frame) {
        if let Some(w) = self.rec.as_mut() {
            let _ = writeln!(w, "{}", format_line(t, self.iface, f));
        }
    }

    /// The heartbeat echoes the cab's latest status: it says the host hears the cab, so
    /// there is none before the first status. The recording is flushed with it.
    fn heartbeat(&mut self) -> Result<(), Fail> {
        if let Some(status_echo) = self.mirror.last_status().map(|s| s.state_seq) {
            let state = if self.rec.is_some() { HostState::Recording } else { HostState::Ok };
            let f = self.tx.encode(&HostHeartbeat { state, status_echo, ..Default::default() });
            self.can.send(&f).map_err(|e| format!("{}: send heartbeat: {e}", self.iface))?;
            let t = self.now();
            self.record(t, &f);
            if let Some((s, _)) = self.station.as_mut().and_then(|sv| sv.session.as_mut()) {
                s.frame(t, &f);
            }
        }
        if let Some(w) = self.rec.as_mut() {
            // Flush every period: a killed bridge loses at most 100 ms of recording.
            w.flush().map_err(|e| format!("recording: {e}"))?;
        }
        Ok(())
    }

    /// The station's sessions and reports, and every command since the last look as one
    /// set of frames on the bus.
    fn commands(&mut self) -> Result<(), Fail> {
        let Some(sv) = self.station.as_mut() else { return Ok(()) };
        sv.sessions();
        sv.report();
        let mut frames = sv.st.take_frames();
        if !frames.is_empty() {
            sv.commanded = true;
            sv.next_cmd = Instant::now() + Duration::from_millis(u64::from(InstructorCmd::PERIOD_MS));
        }
        // The settings are levels: re-sent every period, as the DBC's cycle time says.
        if sv.commanded && frames.is_empty() && Instant::now() >= sv.next_cmd {
            frames = sv.st.periodic_frame();
            sv.next_cmd += Duration::from_millis(u64::from(InstructorCmd::PERIOD_MS));
        }
        for f in &frames {
            self.can.send(f).map_err(|e| format!("{}: send instructor command: {e}", self.iface))?;
            let t = self.now();
            self.record(t, f);
            // The socket does not hear its own frames: what is on the bus for the cab is
            // what the station shows as commanded.
            let t = self.now();
            let (d, _) = self.mirror.on_frame(t, f);
            if let Some((s, _)) = self.station.as_mut().and_then(|sv| sv.session.as_mut()) {
                s.on_frame(t, f, &d);
            }
        }
        Ok(())
    }

    /// A frame from the cab: recorded, mirrored, its problems named, a move's score
    /// printed, the state sent to the visual PC and the station.
    fn receive(&mut self, f: &protocol::Frame) {
        let t = self.now();
        self.record(t, f);
        let (r, snap) = self.mirror.on_frame(t, f);
        if let Some((s, seat)) = self.station.as_mut().and_then(|sv| sv.session.as_mut()) {
            s.on_frame(t, f, &r);
            if let Some(v) = &snap {
                seat.push(f64::from(v.cue_acc));
            }
        }
        match r {
            Err(issue) => eprintln!("host-bridge: {}: {issue}", self.iface),
            Ok(msg) => {
                for (info, v) in range::violations(&msg) {
                    if self.range_named.insert((msg.name(), info.field)) {
                        eprintln!(
                            "host-bridge: {}: {} (clamped for the visual PC; further ones counted in stats)",
                            self.iface,
                            range::describe(&msg, info, v)
                        );
                    }
                }
                if let Msg::MoveScore(score) = msg {
                    self.moves.push(scores::MoveRow { line: 0, time: t, score });
                    print_move(&self.moves);
                    if let Some(sv) = &self.station {
                        sv.st.publish_score(t, &score);
                    }
                }
            }
        }
        if let Some(s) = snap {
            if let Some(out) = &self.out {
                send_visual(out, &s, self.json);
            }
            if let Some(sv) = self.station.as_mut() {
                sv.seat.push(f64::from(s.cue_acc));
                let extras = CabExtras {
                    bus_errors: station::bus_errors(&self.mirror.stats) + self.other_bad,
                    wbv: sv.seat.summary(),
                };
                sv.st.publish_state(s, CabEcho::of(&self.mirror), extras);
            }
        }
    }

    /// The recording flushed, the trainee's session ended, the stats and the score totals.
    fn finish(mut self) -> Result<ExitCode, Fail> {
        if let Some(mut w) = self.rec.take() {
            w.flush().map_err(|e| e.to_string())?;
        }
        // The session of the trainee signed in ends with the bridge.
        if let Some((s, seat)) = self.station.as_mut().and_then(|sv| sv.session.take()) {
            s.end(None, Some(seat.summary()));
        }
        eprintln!("host-bridge: stats {:?}, other bad frames {}", self.mirror.stats, self.other_bad);
        if !self.moves.is_empty() {
            let rule = "-".repeat(scores::header().lines().next().map_or(0, str::len));
            let _ = writeln!(
                std::io::stdout(),
                "{rule}\n{}",
                scores::totals_rows(&scores::Totals::of(&self.moves))
            );
        }
        Ok(ExitCode::SUCCESS)
    }
}

/// Live `run`: the score table grows by one row per MoveScore frame on stdout (header first).
fn print_move(moves: &[scores::MoveRow]) {
    let mut out = std::io::stdout().lock();
    if moves.len() == 1 {
        let _ = writeln!(out, "{}", scores::header());
    }
    if let Some(r) = moves.last() {
        let _ = writeln!(out, "{}", scores::row(moves.len(), r));
    }
    let _ = out.flush();
}

fn replay(file: &Path, visual: &str, speed: f64, max_gap: f64, json: bool) -> Result<ExitCode, Fail> {
    let (entries, errs) = load_log(file)?;
    refuse_bad_lines(file, &errs, "nothing sent")?;
    let out = udp(visual)?;
    let mut mirror = Mirror::new();
    let mut problems = Report::new(file, MAX_SHOWN);
    let start = Instant::now();
    let t0 = entries.first().map_or(0.0, |e| e.1.time);
    // Log time left out of the schedule: the pauses longer than --max-gap.
    let mut skipped = 0.0;
    let mut prev: Option<(usize, f64)> = None;
    for (line, e) in &entries {
        if let Some((pl, pt)) = prev {
            let gap = e.time - pt;
            if gap > max_gap {
                eprintln!(
                    "{}:{line}:1: gap of {gap:.3} s after line {pl} is longer than --max-gap {max_gap} s; skipped",
                    file.display()
                );
                skipped += gap;
            }
        }
        prev = Some((*line, e.time));
        if speed > 0.0 {
            // The log was checked (finite, non-decreasing, below MAX_TIME) and speed is
            // bounded, so this is a finite number of seconds; a rounding error below zero is 0.
            let secs = ((e.time - t0 - skipped) / speed).max(0.0);
            let due = Duration::try_from_secs_f64(secs)
                .map_err(|err| format!("{}:{line}: schedule time {secs} s: {err}", file.display()))?;
            if let Some(w) = due.checked_sub(start.elapsed()) {
                std::thread::sleep(w);
            }
        }
        let (r, snap) = mirror.on_frame(e.time, &e.frame);
        table::frame_problems(*line, e, &r).iter().for_each(|p| problems.add(p));
        if let Some(s) = snap {
            send_visual(&out, &s, json);
        }
    }
    problems.finish();
    eprintln!(
        "replay: {} datagrams; stats {:?}; {}{}",
        mirror.stats.datagrams,
        mirror.stats,
        count(problems.total, "problem"),
        if skipped > 0.0 { format!("; {skipped:.3} s of gaps skipped") } else { String::new() }
    );
    Ok(if problems.total == 0 { ExitCode::SUCCESS } else { ExitCode::from(2) })
}

fn send(iface: &str, what: SendCmd, state: &Path, repeat: usize) -> Result<ExitCode, Fail> {
    let mut s = Settings::load(state).bad()?;
    let mut reset = false;
    match what {
        SendCmd::Wind { speed, dir_deg } => {
            s.wind_mean = speed;
            s.wind_dir = dir_deg.to_radians();
        }
        SendCmd::Gusts { intensity } => s.gust = intensity,
        SendCmd::Reset => reset = true,
        SendCmd::Freeze { state } => s.freeze = state == "on",
        SendCmd::Fault { names } => s.faults = parse_faults(&names).bad()?,
        SendCmd::Scenario { number } => s.scenario = number,
        SendCmd::Assists { names } => host_bridge::instructor::set_assists(&mut s, &names).bad()?,
        SendCmd::Show => {}
    }
    s.validate().bad()?;
    let can = Can::open(iface).bad()?;
    let frames = s.frames(reset, repeat);
    for (i, f) in frames.iter().enumerate() {
        if i > 0 {
            std::thread::sleep(Duration::from_millis(u64::from(protocol::InstructorCmd::PERIOD_MS)));
        }
        can.send(f).map_err(|e| format!("{iface}: send: {e}"))?;
        let _ = writeln!(std::io::stdout(), "{}", format_line(0.0, iface, f));
    }
    s.save(state).map_err(|e| Fail::System(e.to_string()))?;
    Ok(ExitCode::SUCCESS)
}

/// Streams the table: memory is one line's and the mirror's, whatever the log's length.
fn decode(file: &Path) -> Result<ExitCode, Fail> {
    let f = open_input(file, "a candump -L log file").bad()?;
    let mut out = BufWriter::new(std::io::stdout().lock());
    let mut r = Report::new(file, usize::MAX);
    let mut d = table::Decoder::new();
    let mut malformed = 0;
    // A closed pipe (e.g. `| head`) ends the output, not the checks.
    let mut open = out.write_all(table::Decoder::header().as_bytes()).is_ok();
    for item in LogReader::new(BufReader::new(f)) {
        match item {
            Ok((line, e)) => {
                let row = d.row(line, &e, &mut |p| r.add(&p));
                open = open && out.write_all(row.as_bytes()).is_ok();
            }
            Err(e) => {
                malformed += 1;
                r.add(&e);
            }
        }
    }
    if open {
        let _ = out.write_all(d.summary(malformed).as_bytes());
        let _ = out.flush();
    }
    Ok(if r.total == 0 { ExitCode::SUCCESS } else { ExitCode::from(2) })
}

/// Streams the log; only the `MoveScore` rows are kept.
fn scores_cmd(file: &Path) -> Result<ExitCode, Fail> {
    let f = open_input(file, "a candump -L log file").bad()?;
    let mut r = Report::new(file, usize::MAX);
    let mut rows = Vec::new();
    for item in LogReader::new(BufReader::new(f)) {
        match item {
            Ok((line, e)) => match scores::score_row(line, &e) {
                Some(Ok(row)) => rows.push(row),
                Some(Err(p)) => r.add(&p),
                None => {}
            },
            Err(e) => r.add(&e),
        }
    }
    let _ = std::io::stdout().lock().write_all(scores::table(&rows).as_bytes());
    if rows.is_empty() {
        eprintln!("{}: no MoveScore frames", file.display());
    }
    Ok(if r.total == 0 { ExitCode::SUCCESS } else { ExitCode::from(2) })
}

fn plot_cmd(file: &Path, out: &Path) -> Result<ExitCode, Fail> {
    let (entries, errs) = load_log(file)?;
    refuse_bad_lines(file, &errs, "nothing plotted")?;
    let target = Output::create("--out", out, &[("input", file)]).bad()?;
    let mut mirror = Mirror::new();
    let mut problems = Report::new(file, MAX_SHOWN);
    for (line, e) in &entries {
        let (r, _) = mirror.on_frame(e.time, &e.frame);
        table::frame_problems(*line, e, &r).iter().for_each(|p| problems.add(p));
    }
    problems.finish();
    let e: Vec<LogEntry> = entries.into_iter().map(|x| x.1).collect();
    let s = plot::series(&e);
    if s.phi.is_empty() && s.tension.is_empty() && s.cyl_cmd.is_empty() {
        return Err(Fail::Input(format!(
            "{}: no SwingState, HoistState or CylinderState frames to plot",
            file.display()
        )));
    }
    plot::plot(&s, target.path()).map_err(|e| Fail::System(e.to_string()))?;
    target.commit()?;
    eprintln!("plot: wrote {} ({} swing samples)", out.display(), s.phi.len());
    if problems.total > 0 {
        eprintln!(
            "plot: {} in {} (frames that do not decode are not plotted)",
            count(problems.total, "problem"),
            file.display()
        );
    }
    Ok(if problems.total == 0 { ExitCode::SUCCESS } else { ExitCode::from(2) })
}

fn demo_log(out: &Path, seconds: f64) -> Result<ExitCode, Fail> {
    let target = Output::create("", out, &[]).bad()?;
    let file =
        File::options().write(true).open(target.path()).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut w = BufWriter::new(file);
    let period = f64::from(protocol::SwingState::PERIOD_MS) / 1000.0;
    // seconds is at most MAX_DEMO_SECONDS: a bounded number of cycles.
    let n = (seconds / period) as u32;
    for k in 0..n {
        let t = f64::from(k) * period;
        for (i, f) in cycle_frames(k as u8, t as f32).iter().enumerate() {
            // Frames of one cycle 120 µs apart, as on a 500 kbit/s bus.
            writeln!(w, "{}", format_line(1000.0 + t + i as f64 * 0.00012, "can0", f))
                .map_err(|e| format!("{}: {e}", out.display()))?;
        }
    }
    w.flush().map_err(|e| format!("{}: {e}", out.display()))?;
    drop(w);
    target.commit()?;
    Ok(ExitCode::SUCCESS)
}
