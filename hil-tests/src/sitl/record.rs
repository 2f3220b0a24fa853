//! A SITL run kept in the records database: its bus frames (the session's log), the moves
//! as the host's mirror decoded them, the faults and alarms the cab reported, and the seat's
//! whole-body vibration, each tick handed to the records writer without waiting.

use super::drill::{self, Drill, DrillResult};
use super::rig::Rig;
use host_bridge::records::live::rising;
use host_bridge::records::{
    EventKind, Recorder, RecordsError, Session, SessionEnd, SessionInfo, SessionKind, WindSetting,
};
use host_bridge::wbv::Exposure;
use protocol::Frame;

/// The per-tick side of a recorded run.
#[derive(Debug)]
pub struct Recording {
    session: Session,
    scores: usize,
    events: usize,
    faults: u16,
    alarms: u16,
    seat: Exposure,
    last_t: f64,
    moves: usize,
}

impl Recording {
    /// Starts the session; `instructor` are the instructor's actions at their times
    /// (name, detail), recorded as events.
    pub fn begin(
        rec: &Recorder,
        info: SessionInfo,
        instructor: &[(f64, String, String)],
    ) -> Result<Recording, RecordsError> {
        let mut session = rec.begin(info)?;
        for (t, name, detail) in instructor {
            session.event(*t, EventKind::Instructor, name, detail);
        }
        Ok(Recording {
            session,
            scores: 0,
            events: 0,
            faults: 0,
            alarms: 0,
            seat: Exposure::new(1000.0),
            last_t: 0.0,
            moves: 0,
        })
    }

    /// After each tick: `frames` are the wire log the tick produced (the rig's bus with
    /// its log enabled, `(µs, frame)`).
    pub fn tick(&mut self, rig: &Rig, frames: &[(u64, Frame)]) {
        for (us, f) in frames {
            self.last_t = *us as f64 * 1e-6;
            self.session.frame(self.last_t, f);
        }
        let report = &rig.host.report;
        for (t, s, f) in &report.scores[self.scores..] {
            self.session.score(*t, f, s);
            self.moves += 1;
        }
        self.scores = report.scores.len();
        for e in &report.events[self.events..] {
            for (kind, name) in rising((self.faults, self.alarms), (e.faults, e.alarms)) {
                self.session.event(e.t, kind, name, "");
            }
            (self.faults, self.alarms) = (e.faults, e.alarms);
        }
        self.events = report.events.len();
        self.seat.push(f64::from(rig.hw.servo.acceleration()));
    }

    /// An instructor's (or a scenario's) note at the latest frame's time.
    pub fn note(&mut self, kind: &str, what: &str) {
        let k = if kind == "instructor" { EventKind::Instructor } else { EventKind::Note };
        self.session.event(self.last_t, k, kind, what);
    }

    /// Moves recorded in the session.
    pub fn moves(&self) -> usize {
        self.moves
    }

    /// Records dropped so far (the writer's queue was full).
    pub fn dropped(&self) -> u64 {
        self.session.dropped()
    }

    /// Ends the session with its exposure.
    pub fn end(self, finished: Option<bool>) {
        let end = SessionEnd { sim_time: self.last_t, finished, exposure: Some(self.seat.summary()) };
        self.session.end(end);
    }
}

/// The drill's instructor actions at the start: its wind, the assists.
pub fn drill_instructor(d: &super::drill::Drill, assists: bool) -> Vec<(f64, String, String)> {
    let mut v = Vec::new();
    if let Some((mean, dir, gust)) = d.wind {
        v.push((
            0.0,
            "wind".into(),
            format!("mean {mean} m/s, towards {:.0}°, gusts {gust}", dir.to_degrees()),
        ));
    }
    if assists {
        v.push((0.0, "assists".into(), ASSISTS.join(",")));
    }
    v
}

/// The assists' names (as the station's command takes them).
pub use protocol::ASSIST_NAMES as ASSISTS;

/// The cab's name in the sessions the SITL records.
pub const CAB: &str = "sitl";

/// The session of `d` flown by `trainee`.
pub fn drill_session(d: &Drill, assists: bool, trainee: &str) -> SessionInfo {
    SessionInfo {
        cab: CAB.into(),
        trainee: trainee.into(),
        kind: SessionKind::Drill,
        name: d.name.clone(),
        assists: if assists { ASSISTS.iter().map(|a| a.to_string()).collect() } else { Vec::new() },
        wind: d.wind.map(|(mean, dir, gust)| WindSetting { mean, dir_deg: dir.to_degrees(), gust }),
        seed: Some(d.seed),
        criteria: d.criteria,
        expected_moves: Some(d.targets.len()),
        scene: serde_json::to_string(&super::serve::bay_of(&d.setup(assists))).ok(),
    }
}

/// Flies `d` as [`drill::run`] does and keeps it as one session of `trainee` (the
/// database's writer takes it; nothing here waits for it).
pub fn fly_drill(
    rec: &Recorder,
    d: &Drill,
    assists: bool,
    trainee: &str,
    mut each_tick: impl FnMut(&Rig),
) -> Result<DrillResult, FlyError> {
    let mut r = Recording::begin(rec, drill_session(d, assists, trainee), &drill_instructor(d, assists))
        .map_err(FlyError::Records)?;
    let mut first = true;
    let res = drill::run(d, assists, |rig| {
        if first {
            rig.hw.bus.enable_log();
            first = false;
        }
        r.tick(rig, &rig.hw.bus.take_log());
        each_tick(rig);
    });
    match &res {
        Ok(x) => r.end(Some(x.finished)),
        Err(_) => r.end(None),
    }
    res.map_err(FlyError::Crane)
}

/// Why a drill could not be flown and kept.
#[derive(Debug)]
pub enum FlyError {
    /// The session could not be begun in the database.
    Records(RecordsError),
    /// The drill's crane parameters are refused.
    Crane(super::cycle::CraneRefused),
}

impl std::fmt::Display for FlyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Records(e) => e.fmt(f),
            Self::Crane(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for FlyError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::Records(e) => Some(e),
            Self::Crane(e) => Some(e),
        }
    }
}

/// The session of a scenario file run by the scripted trainee, and the instructor's
/// actions it schedules (wind, injections, freeze, assists) at their times.
pub fn scenario_session(
    file: &std::path::Path,
    setup: &super::cycle::CycleSetup,
    seed: Option<u64>,
    trainee: &str,
) -> (SessionInfo, Vec<(f64, String, String)>) {
    use super::cycle::Action;
    let mut instructor = Vec::new();
    let mut wind = None;
    let mut assists = Vec::new();
    for e in super::cycle::expand(&setup.events) {
        let (name, detail) = match &e.action {
            Action::Wind { mean, dir, gust } => {
                if e.t == 0.0 {
                    wind = Some(WindSetting { mean: *mean, dir_deg: dir.to_degrees(), gust: *gust });
                }
                ("wind", format!("mean {mean} m/s, towards {:.0}°, gusts {gust}", dir.to_degrees()))
            }
            Action::Inject(bits) => {
                let names: Vec<&str> = host_bridge::instructor::FAULT_NAMES
                    .iter()
                    .filter(|(_, b)| bits & b != 0)
                    .map(|(n, _)| *n)
                    .collect();
                ("inject", names.join(","))
            }
            Action::Freeze(on) => ("freeze", if *on { "on" } else { "off" }.to_string()),
            Action::Assists(a) => {
                let on: Vec<&str> =
                    ASSISTS.into_iter().zip(a.flags()).filter_map(|(n, on)| on.then_some(n)).collect();
                if e.t == 0.0 {
                    assists = on.iter().map(|s| s.to_string()).collect();
                }
                ("assists", on.join(","))
            }
            // The cab's wiring, bus and buttons are not the instructor's.
            _ => continue,
        };
        instructor.push((e.t, name.to_string(), detail));
    }
    let info = SessionInfo {
        cab: CAB.into(),
        trainee: trainee.into(),
        kind: SessionKind::Scenario,
        name: file.display().to_string(),
        assists,
        wind,
        seed: Some(seed.unwrap_or(setup.seed)),
        criteria: None,
        expected_moves: None,
        scene: None,
    };
    (info, instructor)
}

/// `sitl norms`' table of a drill: per move and score, minimum, median, 90th percentile
/// and maximum over the finished runs.
pub fn norms_table(
    d: &Drill,
    assists: bool,
    runs: &[(u64, Vec<protocol::MoveScore>)],
    unfinished: usize,
) -> String {
    use host_bridge::records::{assess, norms};
    let mut s = format!(
        "norms: {}{} over {} runs (seeds {}..={}), {unfinished} not finished and left out\n",
        d.name,
        if assists { ", with assists" } else { "" },
        runs.len(),
        runs.first().map_or(0, |r| r.0),
        runs.last().map_or(0, |r| r.0),
    );
    s.push_str(&format!(
        "  {:<4} {:<5} {:<15} {:>10} {:>10} {:>10} {:>10}\n",
        "move", "kind", "score", "min", "median", "p90", "max"
    ));
    for (i, m) in runs[0].1.iter().enumerate() {
        let kind = if m.kind == protocol::MoveKind::Pick { "pick" } else { "place" };
        for f in norms::FIELDS {
            let mut v: Vec<f64> = runs.iter().filter_map(|r| assess::field(r.1.get(i)?, f)).collect();
            v.sort_by(f64::total_cmp);
            let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
            s.push_str(&format!(
                "  {:<4} {kind:<5} {f:<15} {:>10.4} {:>10.4} {:>10.4} {:>10.4}\n",
                i + 1,
                q(0.0),
                q(0.5),
                q(0.9),
                q(1.0)
            ));
        }
    }
    s
}
