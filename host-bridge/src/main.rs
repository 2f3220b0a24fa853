//! `host-bridge`: SocketCAN ↔ visual PC, recording, replay, instructor commands, plots.

use std::fs::File;
use std::io::{BufReader, BufWriter, Write};
use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::{Parser, Subcommand};
use host_bridge::bridge::{cycle_frames, Mirror, VisualState};
use host_bridge::can::Can;
use host_bridge::candump::{format_line, read_log, LineError, LogEntry};
use host_bridge::instructor::{parse_faults, Settings};
use host_bridge::{plot, scores, table};
use protocol::{CanMessage, HostHeartbeat, HostState, Msg, TxCounter};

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
        /// Stop after this many seconds (default: run until killed).
        #[arg(long)]
        duration: Option<f64>,
    },
    /// Play a recording to the visual PC with its original timing.
    Replay {
        /// candump -L log file.
        file: PathBuf,
        /// Visual PC address.
        #[arg(long)]
        visual: String,
        /// Time scale: 2 = twice as fast; 0 = as fast as possible.
        #[arg(long, default_value_t = 1.0)]
        speed: f64,
        /// Send JSON lines instead of the binary datagram.
        #[arg(long)]
        json: bool,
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
        /// Frames to send (100 ms apart), so one lost frame does not lose the command.
        #[arg(long, default_value_t = 3)]
        repeat: usize,
    },
    /// Print a readable table of a recording.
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
    /// MoveScore frames that do not decode are reported as FILE:LINE on stderr (exit status 2);
    /// other frames are skipped (`decode` checks them).
    Scores {
        /// candump -L log file.
        file: PathBuf,
    },
    /// Plot swing angles and rates, rope tension and cylinder stroke from a recording.
    Plot {
        /// candump -L log file.
        file: PathBuf,
        /// Output PNG.
        #[arg(long, default_value = "swing.png")]
        out: PathBuf,
    },
    /// Write a synthetic recording (for trying decode/plot/replay without a cab).
    DemoLog {
        /// Output candump -L log.
        out: PathBuf,
        /// Length in seconds.
        #[arg(long, default_value_t = 20.0)]
        seconds: f64,
    },
}

#[derive(Subcommand)]
enum SendCmd {
    /// Mean wind speed and direction.
    Wind {
        /// Mean wind speed [m/s].
        speed: f32,
        /// Direction the wind blows towards [deg], counter-clockwise from the trolley axis.
        #[arg(default_value_t = 0.0)]
        dir_deg: f32,
    },
    /// Gust intensity (sigma / mean, 0..1).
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
    /// Select a scenario.
    Scenario {
        /// Scenario number.
        number: u8,
    },
    /// Re-send the current settings.
    Show,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.cmd {
        Cmd::Run { can, visual, record, json, duration } => {
            run(&can, &visual, record.as_deref(), json, duration)
        }
        Cmd::Replay { file, visual, speed, json } => replay(&file, &visual, speed, json),
        Cmd::Send { iface, what, state, repeat } => send(&iface, what, &state, repeat),
        Cmd::Decode { file } => decode(&file),
        Cmd::Scores { file } => scores_cmd(&file),
        Cmd::Plot { file, out } => plot_cmd(&file, &out),
        Cmd::DemoLog { out, seconds } => demo_log(&out, seconds),
    };
    match r {
        Ok(code) => code,
        Err(e) => {
            eprintln!("host-bridge: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Entries with line numbers, and the malformed lines.
type Loaded = (Vec<(usize, LogEntry)>, Vec<LineError>);

fn load_log(file: &Path) -> Result<Loaded, String> {
    let f = File::open(file).map_err(|e| format!("{}: {e}", file.display()))?;
    let (numbered, errors) = read_log(BufReader::new(f));
    Ok((numbered, errors))
}

fn udp(visual: &str) -> Result<UdpSocket, String> {
    let sock = UdpSocket::bind("0.0.0.0:0").map_err(|e| format!("UDP bind: {e}"))?;
    sock.connect(visual).map_err(|e| format!("visual address {visual:?}: {e}"))?;
    Ok(sock)
}

fn send_visual(sock: &UdpSocket, s: &VisualState, json: bool) {
    // The visual PC may not listen yet (ECONNREFUSED): that is not a bridge failure.
    let _ = if json { sock.send(format!("{}\n", s.to_json()).as_bytes()) } else { sock.send(&s.to_bytes()) };
}

fn run(
    iface: &str,
    visual: &str,
    record: Option<&Path>,
    json: bool,
    duration: Option<f64>,
) -> Result<ExitCode, String> {
    let can = Can::open(iface)?;
    let out = udp(visual)?;
    let mut rec = match record {
        Some(p) => Some(BufWriter::new(File::create(p).map_err(|e| format!("{}: {e}", p.display()))?)),
        None => None,
    };
    let epoch =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0.0, |d| d.as_secs_f64());
    let start = Instant::now();
    let now = || epoch + start.elapsed().as_secs_f64();
    let mut mirror = Mirror::new();
    let mut tx = TxCounter::new();
    let hb_period = Duration::from_millis(u64::from(HostHeartbeat::PERIOD_MS));
    let mut next_hb = Instant::now();
    let mut next_report = Instant::now() + Duration::from_secs(5);
    let mut other_bad = 0u64;
    let mut moves: Vec<scores::MoveRow> = Vec::new();
    eprintln!("host-bridge: bridging {iface} -> {visual} ({})", if json { "JSON" } else { "binary v1" });
    loop {
        if duration.is_some_and(|d| start.elapsed().as_secs_f64() >= d) {
            break;
        }
        if Instant::now() >= next_hb {
            let state = if rec.is_some() { HostState::Recording } else { HostState::Ok };
            let f = tx.encode(&HostHeartbeat { state, ..Default::default() });
            can.send(&f).map_err(|e| format!("{iface}: send heartbeat: {e}"))?;
            if let Some(w) = rec.as_mut() {
                let _ = writeln!(w, "{}", format_line(now(), iface, &f));
                // Flush every heartbeat: a killed bridge loses at most 100 ms of recording.
                w.flush().map_err(|e| format!("recording: {e}"))?;
            }
            next_hb += hb_period;
        }
        let wait = next_hb.saturating_duration_since(Instant::now()).max(Duration::from_millis(1));
        match can.recv(wait).map_err(|e| format!("{iface}: receive: {e}"))? {
            None => {}
            Some(Err(what)) => {
                other_bad += 1;
                eprintln!("host-bridge: {iface}: {what}");
            }
            Some(Ok(f)) => {
                let t = now();
                if let Some(w) = rec.as_mut() {
                    let _ = writeln!(w, "{}", format_line(t, iface, &f));
                }
                let (r, snap) = mirror.on_frame(t, &f);
                match r {
                    Err(issue) => eprintln!("host-bridge: {iface}: {issue}"),
                    Ok(Msg::MoveScore(score)) => {
                        moves.push(scores::MoveRow { line: 0, time: t, score });
                        print_move(&moves);
                    }
                    Ok(_) => {}
                }
                if let Some(s) = snap {
                    send_visual(&out, &s, json);
                }
            }
        }
        if Instant::now() >= next_report {
            eprintln!("host-bridge: stats {:?}, other bad frames {other_bad}", mirror.stats);
            next_report += Duration::from_secs(5);
        }
    }
    if let Some(mut w) = rec {
        w.flush().map_err(|e| e.to_string())?;
    }
    eprintln!("host-bridge: stats {:?}, other bad frames {other_bad}", mirror.stats);
    if !moves.is_empty() {
        let rule = "-".repeat(scores::header().lines().next().map_or(0, str::len));
        let _ = writeln!(std::io::stdout(), "{rule}\n{}", scores::totals_rows(&scores::Totals::of(&moves)));
    }
    Ok(ExitCode::SUCCESS)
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

fn replay(file: &Path, visual: &str, speed: f64, json: bool) -> Result<ExitCode, String> {
    if !(speed >= 0.0 && speed.is_finite()) {
        return Err(format!("--speed {speed} must be >= 0"));
    }
    let (entries, errs) = load_log(file)?;
    for e in &errs {
        eprintln!("{}:{}: {}", file.display(), e.line, e.msg);
    }
    let out = udp(visual)?;
    let mut mirror = Mirror::new();
    let start = Instant::now();
    let t0 = entries.first().map_or(0.0, |e| e.1.time);
    for (line, e) in &entries {
        if speed > 0.0 {
            let due = Duration::from_secs_f64(((e.time - t0) / speed).max(0.0));
            if let Some(w) = due.checked_sub(start.elapsed()) {
                std::thread::sleep(w);
            }
        }
        let (r, snap) = mirror.on_frame(e.time, &e.frame);
        if let Err(issue) = r {
            eprintln!("{}:{line}: {issue}", file.display());
        }
        if let Some(s) = snap {
            send_visual(&out, &s, json);
        }
    }
    eprintln!(
        "replay: {} datagrams; stats {:?}; {} malformed lines",
        mirror.stats.datagrams,
        mirror.stats,
        errs.len()
    );
    Ok(if errs.is_empty() { ExitCode::SUCCESS } else { ExitCode::from(2) })
}

fn send(iface: &str, what: SendCmd, state: &Path, repeat: usize) -> Result<ExitCode, String> {
    let mut s = Settings::load(state)?;
    let mut reset = false;
    match what {
        SendCmd::Wind { speed, dir_deg } => {
            s.wind_mean = speed;
            s.wind_dir = dir_deg.to_radians();
        }
        SendCmd::Gusts { intensity } => s.gust = intensity,
        SendCmd::Reset => reset = true,
        SendCmd::Freeze { state } => s.freeze = state == "on",
        SendCmd::Fault { names } => s.faults = parse_faults(&names)?,
        SendCmd::Scenario { number } => s.scenario = number,
        SendCmd::Show => {}
    }
    s.validate()?;
    let can = Can::open(iface)?;
    let frames = s.frames(reset, repeat);
    for (i, f) in frames.iter().enumerate() {
        if i > 0 {
            std::thread::sleep(Duration::from_millis(u64::from(protocol::InstructorCmd::PERIOD_MS)));
        }
        can.send(f).map_err(|e| format!("{iface}: send: {e}"))?;
        let _ = writeln!(std::io::stdout(), "{}", format_line(0.0, iface, f));
    }
    s.save(state)?;
    Ok(ExitCode::SUCCESS)
}

fn decode(file: &Path) -> Result<ExitCode, String> {
    let (entries, errs) = load_log(file)?;
    let d = table::decode_log(&entries, &errs);
    // A closed pipe (e.g. `| head`) ends the output; it is not an error worth a panic.
    let _ = std::io::stdout().lock().write_all(d.table.as_bytes());
    for p in &d.problems {
        eprintln!("{}:{}", file.display(), p.trim_start_matches("line "));
    }
    Ok(if d.problems.is_empty() { ExitCode::SUCCESS } else { ExitCode::from(2) })
}

fn scores_cmd(file: &Path) -> Result<ExitCode, String> {
    let (entries, errs) = load_log(file)?;
    let s = scores::collect(&entries, &errs);
    let _ = std::io::stdout().lock().write_all(scores::table(&s.rows).as_bytes());
    for (line, what) in &s.problems {
        eprintln!("{}:{line}: {what}", file.display());
    }
    if s.rows.is_empty() {
        eprintln!("{}: no MoveScore frames", file.display());
    }
    Ok(if s.problems.is_empty() { ExitCode::SUCCESS } else { ExitCode::from(2) })
}

fn plot_cmd(file: &Path, out: &Path) -> Result<ExitCode, String> {
    let (entries, errs) = load_log(file)?;
    for e in &errs {
        eprintln!("{}:{}: {}", file.display(), e.line, e.msg);
    }
    let e: Vec<LogEntry> = entries.into_iter().map(|x| x.1).collect();
    let s = plot::series(&e);
    if s.phi.is_empty() && s.tension.is_empty() && s.cyl_cmd.is_empty() {
        return Err(format!("{}: no SwingState, HoistState or CylinderState frames to plot", file.display()));
    }
    plot::plot(&s, out)?;
    eprintln!("plot: wrote {} ({} swing samples)", out.display(), s.phi.len());
    Ok(if errs.is_empty() { ExitCode::SUCCESS } else { ExitCode::from(2) })
}

fn demo_log(out: &Path, seconds: f64) -> Result<ExitCode, String> {
    let mut w = BufWriter::new(File::create(out).map_err(|e| format!("{}: {e}", out.display()))?);
    let period = f64::from(protocol::SwingState::PERIOD_MS) / 1000.0;
    let n = (seconds / period).max(0.0) as u32;
    for k in 0..n {
        let t = f64::from(k) * period;
        for (i, f) in cycle_frames(k as u8, t as f32).iter().enumerate() {
            // Frames of one cycle 120 µs apart, as on a 500 kbit/s bus.
            writeln!(w, "{}", format_line(1000.0 + t + i as f64 * 0.00012, "can0", f))
                .map_err(|e| e.to_string())?;
        }
    }
    w.flush().map_err(|e| e.to_string())?;
    Ok(ExitCode::SUCCESS)
}
