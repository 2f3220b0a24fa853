//! `sitl fleet`: N emulated cabs `cab1`…`cabN` on one machine, each the real Controller
//! against its own emulated cab at 1 kHz real time on a thread of its own (as `sitl serve`
//! runs one), each with its own scenario or drill if given, all on Zenoh, with the centre's
//! station (host-bridge's `centre`) on --http.
//!
//! The cabs share one Zenoh session (listening where `--zenoh-listen` says, or connected to
//! a router); the centre has a session of its own connected to theirs, so what it shows has
//! crossed Zenoh as a centre on another machine would hear it.

use super::job::JobError;
use super::serve::{self, Pace};
use host_bridge::centre::session::{self, ZenohOptions, CAB_LISTEN};
use host_bridge::centre::{self, Centre};
use host_bridge::station;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Most cabs one fleet runs.
pub const MAX_CABS: u32 = 64;

/// What the command line asked for.
#[derive(Clone, Debug, clap::Args)]
pub struct FleetOptions {
    /// How many cabs (named cab1, cab2, …), 1 to 64.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=MAX_CABS as i64))]
    pub cabs: u32,
    /// Address of the centre's station (a non-loopback address needs --token-file).
    #[arg(long, default_value = "127.0.0.1:8090", value_name = "ADDR")]
    pub http: SocketAddr,
    /// A cab's own run: CAB=FILE, a scenario or a drill (told by a scenarios/ or drills/
    /// directory in its path, or a scenario: or drill: prefix), relative to the working
    /// directory or the library (repeatable; the others fly the default bay).
    #[arg(long = "run", value_name = "CAB=FILE")]
    pub runs: Vec<String>,
    /// Who is in a cab's seat: CAB=NAME, as its tile shows it (repeatable).
    #[arg(long = "trainee", value_name = "CAB=NAME")]
    pub trainees: Vec<String>,
    /// The library each cab's page may choose runs from (as sitl serve's --library).
    #[arg(long, value_name = "DIR")]
    pub library: Option<PathBuf>,
    /// File holding the token every command at the centre needs (required off loopback).
    #[arg(long, value_name = "FILE")]
    pub token_file: Option<PathBuf>,
    /// Stop after this many seconds of wall time, > 0 (default: run until killed); then
    /// each cab's pace is printed.
    #[arg(long, value_name = "S", allow_negative_numbers = true, value_parser = serve::seconds)]
    pub duration: Option<f64>,
    #[command(flatten)]
    pub zenoh: ZenohOptions,
}

/// Scenario or drill.
#[derive(Debug, Clone, PartialEq)]
enum File {
    Scenario(PathBuf),
    Drill(PathBuf),
}

/// Why a `--run` or `--trainee` value, or a `--zenoh-listen` endpoint, is refused.
#[derive(Debug, Clone, PartialEq)]
enum FleetOptionError {
    /// Not `CAB=…` (`example` shows the form).
    Form { opt: &'static str, value: String, example: &'static str },
    /// A cab that is not one of `cab1`…`cabN`.
    Cab { opt: &'static str, value: String, cab: String, n: u32 },
    /// A trainee's name that is not fit (the centre's reason).
    Trainee { value: String, why: host_bridge::records::text::NameError },
    /// A `--run` file that says neither scenario nor drill.
    Kind { value: String },
    /// A `--zenoh-listen` port 0 that no free port could replace.
    Listen { endpoint: String, why: String },
}

impl std::fmt::Display for FleetOptionError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Form { opt, value, example } => write!(f, "{opt} {value}: expected {example}"),
            Self::Cab { opt, value, cab, n } => {
                write!(f, "{opt} {value}: {cab:?} is not one of the fleet's cabs cab1…cab{n}")
            }
            Self::Trainee { value, why } => write!(f, "--trainee {value}: {why}"),
            Self::Kind { value } => {
                write!(f, "--run {value}: is it a scenario or a drill? say scenario:FILE or drill:FILE")
            }
            Self::Listen { endpoint, why } => write!(f, "--zenoh-listen {endpoint}: {why}"),
        }
    }
}

impl std::error::Error for FleetOptionError {}

/// The number of `cab`, one of the fleet's `cab1`…`cabN`; `opt` and `value` name the option.
fn cab_number(opt: &'static str, value: &str, cab: &str, n: u32) -> Result<u32, FleetOptionError> {
    cab.strip_prefix("cab")
        .and_then(|k| k.parse::<u32>().ok())
        .filter(|k| (1..=n).contains(k) && cab == format!("cab{k}"))
        .ok_or_else(|| FleetOptionError::Cab { opt, value: value.into(), cab: cab.into(), n })
}

/// `--trainee CAB=NAME` checked.
fn parse_trainee(s: &str, n: u32) -> Result<(u32, String), FleetOptionError> {
    let form =
        || FleetOptionError::Form { opt: "--trainee", value: s.into(), example: "CAB=NAME, e.g. cab2=Ann" };
    let (cab, name) = s.split_once('=').ok_or_else(form)?;
    let k = cab_number("--trainee", s, cab, n)?;
    let name = host_bridge::records::text::trainee_name(name)
        .map_err(|why| FleetOptionError::Trainee { value: s.into(), why })?;
    Ok((k, name))
}

/// `--run CAB=FILE` checked against the fleet's names; the file found.
fn parse_run(s: &str, n: u32, library: Option<&Path>) -> Result<(u32, File), FleetOptionError> {
    let form = || FleetOptionError::Form {
        opt: "--run",
        value: s.into(),
        example: "CAB=FILE, e.g. cab2=drills/stack-top.toml",
    };
    let (cab, file) = s.split_once('=').ok_or_else(form)?;
    let k = cab_number("--run", s, cab, n)?;
    let (kind, file) = match file.split_once(':') {
        Some(("drill", f)) => (Some(true), f),
        Some(("scenario", f)) => (Some(false), f),
        _ => (None, file),
    };
    let p = Path::new(file);
    let found =
        if p.exists() { p.to_path_buf() } else { library.map_or_else(|| p.to_path_buf(), |l| l.join(p)) };
    let in_dir = |d: &str| found.components().any(|c| c.as_os_str() == d);
    let drill = match kind {
        Some(k) => k,
        None if in_dir("drills") => true,
        None if in_dir("scenarios") => false,
        None => return Err(FleetOptionError::Kind { value: s.into() }),
    };
    Ok((k, if drill { File::Drill(found) } else { File::Scenario(found) }))
}

/// A free port on loopback (bound, then let go) for a listener given as port 0: the centre
/// must know where to connect.
fn concrete(endpoint: &str) -> Result<String, FleetOptionError> {
    let refused =
        |e: std::io::Error| FleetOptionError::Listen { endpoint: endpoint.into(), why: e.to_string() };
    match endpoint.strip_suffix(":0").and_then(|e| e.strip_prefix("tcp/")) {
        Some(host) => {
            let l = std::net::TcpListener::bind(format!("{host}:0")).map_err(refused)?;
            let port = l.local_addr().map_err(refused)?.port();
            Ok(format!("tcp/{host}:{port}"))
        }
        None => Ok(endpoint.to_string()),
    }
}

/// Runs the fleet until killed (or `duration`). The first stderr line is `serving
/// http://ADDR` (the centre), then where the cabs are on Zenoh; at the end, each cab's pace.
pub fn fleet(o: &FleetOptions) -> Result<(), JobError> {
    let token =
        o.token_file.as_deref().map(station::token::read_token_file).transpose().map_err(JobError::input)?;
    station::check_bind(o.http, token.as_deref()).map_err(JobError::input)?;
    let (cabs, trainees) = cabs_of(o)?;
    let (cab_session, centre_session, zc) = sessions(o)?;
    let c = Centre::new(centre_session, token);
    let served = centre::server::spawn(c, o.http).map_err(|e| {
        if e.is_input() {
            JobError::input(e)
        } else {
            JobError::Run(e.to_string())
        }
    })?;
    eprintln!("serving http://{}", served.addr);
    eprintln!("zenoh: crane/cab1…cab{}/… {}", o.cabs, zc.describe(&[]));

    // Every cab's station on the cabs' session, on one small runtime.
    let stations: Vec<_> = cabs.iter().map(|c| c.st.clone()).collect();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .map_err(|e| JobError::Run(format!("runtime: {e}")))?;
    std::thread::Builder::new()
        .name("fleet-zenoh".into())
        .spawn(move || {
            rt.block_on(async move {
                let links: Vec<_> = stations
                    .into_iter()
                    .zip(trainees)
                    .map(|(st, t)| tokio::spawn(centre::publish::serve(st, cab_session.clone(), t)))
                    .collect();
                for l in links {
                    if let Ok(Err(e)) = l.await {
                        eprintln!("{e}");
                    }
                }
            })
        })
        .map_err(|e| JobError::Run(e.to_string()))?;

    let stop = Arc::new(AtomicBool::new(false));
    let start = Instant::now();
    let threads: Vec<_> = cabs
        .into_iter()
        .enumerate()
        .map(|(i, cab)| {
            let stop = stop.clone();
            std::thread::Builder::new().name(format!("cab{}", i + 1)).spawn(move || {
                let cpu0 = crate::cpu::thread_time();
                let r = cab.run(None, || stop.load(Ordering::Relaxed).then_some(Ok(())));
                (r, crate::cpu::thread_time().saturating_sub(cpu0))
            })
        })
        .collect::<Result<_, _>>()
        .map_err(|e| JobError::Run(e.to_string()))?;
    while !o.duration.is_some_and(|d| start.elapsed().as_secs_f64() >= d) {
        if served.thread.is_finished() {
            stop.store(true, Ordering::Relaxed);
            return Err(JobError::Run("the centre's server stopped".into()));
        }
        if threads.iter().any(|t| t.is_finished()) {
            stop.store(true, Ordering::Relaxed);
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    stop.store(true, Ordering::Relaxed);
    let mut failed = None;
    for (i, t) in threads.into_iter().enumerate() {
        match t.join() {
            Ok((Ok(p), cpu)) => eprintln!("{}", pace_line(i + 1, &p, cpu)),
            Ok((Err(e), _)) => failed = Some(e),
            Err(_) => failed = Some(JobError::Run(format!("cab{} panicked", i + 1))),
        }
    }
    failed.map_or(Ok(()), Err)
}

/// The cabs `cab1`…`cabN`, each with its `--run` file, and their `--trainee`s.
fn cabs_of(o: &FleetOptions) -> Result<(Vec<serve::Cab>, Vec<Option<String>>), JobError> {
    let mut files = vec![None; o.cabs as usize];
    for r in &o.runs {
        let (k, f) = parse_run(r, o.cabs, o.library.as_deref()).map_err(JobError::input)?;
        files[k as usize - 1] = Some(f);
    }
    let mut trainees = vec![None; o.cabs as usize];
    for t in &o.trainees {
        let (k, name) = parse_trainee(t, o.cabs).map_err(JobError::input)?;
        trainees[k as usize - 1] = Some(name);
    }
    let mut cabs = Vec::new();
    for (i, f) in files.iter().enumerate() {
        let name = format!("cab{}", i + 1);
        let (sc, dr) = match f {
            Some(File::Scenario(p)) => (Some(p.as_path()), None),
            Some(File::Drill(p)) => (None, Some(p.as_path())),
            None => (None, None),
        };
        cabs.push(serve::cab(&name, sc, dr, o.library.as_deref(), None)?);
    }
    Ok((cabs, trainees))
}

/// The cabs' Zenoh session, and the centre's, connected to where the cabs' listens (so what
/// the centre shows has crossed Zenoh over TCP); the cabs' options with the ports chosen.
fn sessions(o: &FleetOptions) -> Result<(session::Session, session::Session, ZenohOptions), JobError> {
    let input = JobError::Input;
    let mut zc = o.zenoh.clone();
    if zc.zenoh_listen.is_empty() && zc.zenoh_config.is_none() && zc.zenoh_connect.is_empty() {
        zc.zenoh_listen.push(CAB_LISTEN.into());
    }
    zc.zenoh_listen =
        zc.zenoh_listen.iter().map(|e| concrete(e)).collect::<Result<_, _>>().map_err(JobError::input)?;
    let cab_cfg = zc.config(&[]).map_err(JobError::input)?;
    let mut centre_opts = zc.clone();
    centre_opts.zenoh_connect.extend(zc.zenoh_listen.iter().cloned());
    centre_opts.zenoh_listen.clear();
    let mut centre_cfg = centre_opts.config(&[]).map_err(JobError::input)?;
    centre_cfg.insert_json5("listen/endpoints", "[]").map_err(|e| input(format!("Zenoh: {e}")))?;
    let cab_session = session::open(cab_cfg, &zc).map_err(JobError::input)?;
    let centre_session = session::open(centre_cfg, &centre_opts).map_err(JobError::input)?;
    Ok((cab_session, centre_session, zc))
}

/// `fleet: cab3 sim 29.998 s in 30.001 s wall (99.99 %), 0.000 s skipped, CPU 1.234 s (4.1 %)`.
fn pace_line(k: usize, p: &Pace, cpu: Duration) -> String {
    let cpu = cpu.as_secs_f64();
    format!(
        "fleet: cab{k} sim {:.3} s in {:.3} s wall ({:.2} %), {:.3} s skipped, CPU {cpu:.3} s ({:.1} % of a core)",
        p.sim_s,
        p.wall_s,
        100.0 * p.sim_s / p.wall_s.max(1e-9),
        p.skipped_s,
        100.0 * cpu / p.wall_s.max(1e-9)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_name_a_cab_of_the_fleet_and_a_kind_of_file() {
        let (k, f) = parse_run("cab2=drills/stack-top.toml", 3, None).unwrap();
        assert_eq!((k, f), (2, File::Drill("drills/stack-top.toml".into())));
        let (_, f) = parse_run("cab1=scenario:x.toml", 3, None).unwrap();
        assert_eq!(f, File::Scenario("x.toml".into()));
        let (_, f) = parse_run("cab3=stops/host-loss.toml", 3, Some(Path::new("/lib/scenarios"))).unwrap();
        assert_eq!(f, File::Scenario("/lib/scenarios/stops/host-loss.toml".into()));
        for bad in ["cab4=drills/a.toml", "cab0=drills/a.toml", "cab01=drills/a.toml", "bay1=drills/a.toml"] {
            let e = parse_run(bad, 3, None).unwrap_err();
            assert!(matches!(&e, FleetOptionError::Cab { opt: "--run", n: 3, .. }), "{bad}: {e}");
        }
        let e = parse_run("cab4=drills/a.toml", 3, None).unwrap_err();
        assert_eq!(
            e.to_string(),
            "--run cab4=drills/a.toml: \"cab4\" is not one of the fleet's cabs cab1…cab3"
        );
        let e = parse_run("drills/a.toml", 3, None).unwrap_err();
        assert!(matches!(e, FleetOptionError::Form { opt: "--run", .. }), "{e}");
        let e = parse_run("cab1=a.toml", 3, None).unwrap_err();
        assert!(matches!(e, FleetOptionError::Kind { .. }), "{e}");
        assert_eq!(parse_trainee("cab3=Ann Smith", 3), Ok((3, "Ann Smith".into())));
        let e = parse_trainee("cab3=", 3).unwrap_err();
        assert!(
            matches!(&e, FleetOptionError::Trainee { why: host_bridge::records::text::NameError::Empty, .. }),
            "{e}"
        );
        // The records' own rule: trimmed, and no `/` (a name is part of the station's URLs).
        assert_eq!(parse_trainee("cab1= Ann ", 3), Ok((1, "Ann".into())));
        let e = parse_trainee("cab1=a/b", 3).unwrap_err();
        assert!(
            matches!(
                &e,
                FleetOptionError::Trainee {
                    why: host_bridge::records::text::NameError::Char { c: '/', .. },
                    ..
                }
            ),
            "{e}"
        );
        let e = parse_trainee("cab9=Ann", 3).unwrap_err();
        assert!(matches!(e, FleetOptionError::Cab { opt: "--trainee", n: 3, .. }), "{e}");
    }
}
