//! `sitl serve`: the Controller against the emulated cab at 1 kHz real time, flown from the
//! browser through the instructor station (host-bridge's `station`).
//!
//! The trainee's levers come from the station's lever commands; instructor commands arrive
//! as the sealed `InstructorCmd` frames the station made and go onto the emulated bus from
//! the host node, with the current settings re-sent every DBC period as the host does. The
//! station's state comes from every bus frame through host-bridge's mirror, as on the
//! visual PC.

use super::cycle::CycleSetup;
use super::job::JobError;
use super::operator::lever_for;
use super::rig::Rig;
use host_bridge::bridge::Mirror;
use host_bridge::station::{self, CabExtras, Levers, Station, StationConfig, ToCab, LEVER_HOLD_S};
use host_bridge::wbv::Exposure;
use protocol::{CanMessage, InstructorCmd, Msg};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// What the command line asked for.
#[derive(Clone, Debug, clap::Args)]
pub struct ServeOptions {
    /// Address to serve the station on (a non-loopback address needs --token-file).
    #[arg(long, default_value = "127.0.0.1:8080", value_name = "ADDR")]
    pub http: SocketAddr,
    /// A scenario file: its crane, start and instructor events (wind, faults, freeze).
    #[arg(long, value_name = "FILE.toml", conflicts_with = "drill")]
    pub scenario: Option<PathBuf>,
    /// A drill file: its bay, start and wind.
    #[arg(long, value_name = "FILE.toml")]
    pub drill: Option<PathBuf>,
    /// File holding the token every command needs (required off loopback).
    #[arg(long, value_name = "FILE")]
    pub token_file: Option<PathBuf>,
    /// Stop after this many seconds of wall time, > 0 (default: run until killed).
    #[arg(long, value_name = "S", allow_negative_numbers = true, value_parser = seconds)]
    pub duration: Option<f64>,
}

fn seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        Ok(v) => Err(format!("{v} s: expected a finite number of seconds > 0")),
        Err(e) => Err(format!("not a number of seconds: {e}")),
    }
}

/// A run falling this far behind the wall clock skips ahead instead of racing to catch up.
const MAX_LAG: Duration = Duration::from_millis(200);

fn read_token(p: &PathBuf) -> Result<String, String> {
    let t = std::fs::read_to_string(p).map_err(|e| format!("--token-file {}: {e}", p.display()))?;
    let t = t.trim().to_string();
    if t.is_empty() {
        return Err(format!("--token-file {}: empty", p.display()));
    }
    Ok(t)
}

/// Instructor commands at their times [s].
type Events = Vec<(f64, station::CommandMsg)>;

/// The setup, its title and the instructor events to apply.
fn setup(o: &ServeOptions) -> Result<(CycleSetup, String, Events), String> {
    let mut events = Vec::new();
    if let Some(p) = &o.drill {
        let d = super::drill::load(p)?;
        let mut s = CycleSetup::trainee_cycle();
        s.cfg = d.cfg;
        s.seed = d.seed;
        if let Some((mean, dir, gust)) = d.wind {
            let wind = station::Wind { mean: Some(mean), dir_deg: Some(dir.to_degrees()), gust: Some(gust) };
            events.push((0.0, station::CommandMsg { wind: Some(wind), ..Default::default() }));
        }
        return Ok((s, format!("drill {}", d.name), events));
    }
    if let Some(p) = &o.scenario {
        let s = super::scenario::load(p)?;
        for e in super::cycle::expand(&s.events) {
            use super::cycle::Action;
            let cmd = match e.action {
                Action::Wind { mean, dir, gust } => station::CommandMsg {
                    wind: Some(station::Wind {
                        mean: Some(mean),
                        dir_deg: Some(dir.to_degrees().clamp(-360.0, 360.0)),
                        gust: Some(gust),
                    }),
                    ..Default::default()
                },
                Action::Inject(bits) => {
                    let names = host_bridge::instructor::FAULT_NAMES
                        .iter()
                        .filter(|(_, b)| bits & b != 0)
                        .map(|(n, _)| n.to_string())
                        .collect();
                    station::CommandMsg { inject: Some(names), ..Default::default() }
                }
                Action::Freeze(on) => station::CommandMsg { freeze: Some(on), ..Default::default() },
                // The rest is the cab's wiring and bus, not the instructor's: not replayed here.
                _ => continue,
            };
            events.push((e.t, cmd));
        }
        return Ok((s, format!("scenario {}", p.display()), events));
    }
    Ok((CycleSetup::default_cycle(), "default ship-to-shore bay".into(), events))
}

/// Serves until killed (or `duration`). The first stderr line is `serving http://ADDR`.
/// Every input (files, token, the address) is checked before anything is served: those
/// errors are [`JobError::Input`].
pub fn serve(o: &ServeOptions) -> Result<(), JobError> {
    let (setup, title, mut events) = setup(o).map_err(JobError::Input)?;
    events.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut events = events.into_iter().peekable();
    let token = o.token_file.as_ref().map(read_token).transpose().map_err(JobError::Input)?;
    let mut rig =
        Rig::new(setup.cfg, setup.seed).map_err(|e| JobError::Input(format!("crane parameters: {e:?}")))?;
    let (tx, rx) = mpsc::channel();
    let st = Station::new(StationConfig { cab: "sitl".into(), levers: true, token, title }, tx);
    // The address's own errors are bad input; the rest (a runtime, a thread) the system's.
    let served = station::spawn(st.clone(), o.http).map_err(|e| {
        if e.starts_with("--http") {
            JobError::Input(e)
        } else {
            JobError::Run(e)
        }
    })?;
    eprintln!("serving http://{}", served.addr);

    rig.hw.servo.force_position(setup.servo_start);
    // The station is the instructor console: its frames replace the emulated host's own.
    rig.host.instructor = None;
    rig.hw.bus.enable_log();
    let cal = setup.cfg.levers.into_array();
    let mut mirror = Mirror::new();
    let mut seat = Exposure::new(1000.0);
    let mut levers = Levers::default();
    let mut levers_at = f64::NEG_INFINITY;
    let period_ms = u64::from(InstructorCmd::PERIOD_MS);
    let start = Instant::now();
    let mut sim_origin = Duration::ZERO;
    loop {
        let t = rig.time();
        if o.duration.is_some_and(|d| start.elapsed().as_secs_f64() >= d) {
            return Ok(());
        }
        if served.thread.is_finished() {
            return Err(JobError::Run("the station's server stopped".into()));
        }
        while events.peek().is_some_and(|e| e.0 <= t) {
            if let Some((_, cmd)) = events.next() {
                if let Err(e) = st.command(&cmd) {
                    eprintln!("sitl serve: event at {t:.1} s: {e}");
                }
            }
        }
        for m in rx.try_iter() {
            match m {
                ToCab::Frames(f) => rig.inject_frames.extend(f),
                ToCab::Levers(l) => {
                    levers = l;
                    levers_at = t;
                }
            }
        }
        if t - levers_at > LEVER_HOLD_S {
            levers = Levers::default();
        }
        for (i, v) in [levers.hoist, levers.trolley, levers.gantry].iter().enumerate() {
            rig.hw.levers.set_demand(i, lever_for(&cal[i], *v));
        }
        rig.hw.inputs.lock.set(levers.lock);
        rig.hw.inputs.unlock.set(levers.unlock);
        let ms = rig.now_us() / 1000;
        if ms > 0 && ms.is_multiple_of(period_ms) && rig.inject_frames.is_empty() {
            rig.inject_frames.extend(st.periodic_frame());
        }
        rig.step();
        seat.push(f64::from(rig.hw.servo.acceleration()));
        for (us, f) in rig.hw.bus.take_log() {
            let (msg, snap) = mirror.on_frame(us as f64 * 1e-6, &f);
            if let Ok(Msg::MoveScore(s)) = msg {
                st.publish_score(us as f64 * 1e-6, &s);
            }
            if let Some(v) = snap {
                let extras =
                    CabExtras { bus_errors: station::bus_errors(&mirror.stats), wbv: seat.summary() };
                st.publish_state(v, extras);
            }
        }
        // Paced at the wall clock: sleep while ahead, skip ahead when far behind.
        let due = sim_origin + Duration::from_micros(rig.now_us());
        let now = start.elapsed();
        if due > now {
            std::thread::sleep(due - now);
        } else if now - due > MAX_LAG {
            sim_origin += now - due;
        }
    }
}
