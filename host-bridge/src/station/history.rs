//! The debrief's records, one per run: the scores, the plots' samples and the events in
//! time order (faults and alarms raised and cleared, mode changes, every instructor action
//! and what the scenario did). A restart starts a new record; the last few are kept. Every
//! list is bounded.

use super::msg::{mode_name, ScoreMsg, StateMsg, ALARM_BITS, FAULT_BITS};
use std::collections::VecDeque;

/// Samples kept for the plots: 10 Hz, the last hour.
pub const SAMPLES_MAX: usize = 36_000;
/// The cab's events (faults, alarms, modes) kept per run; later ones are counted.
pub const EVENTS_MAX: usize = 2_000;
/// Notes (instructor and scenario actions) kept per run, apart, so that a flood of commands
/// never pushes out what the cab did; later ones are counted.
pub const NOTES_MAX: usize = 2_000;
/// Scores kept per run; later ones are counted.
pub const SCORES_MAX: usize = 1_000;
/// Runs kept besides the current one.
pub const PAST_RUNS: usize = 8;
/// Start-up ends when the cab is first Ready or Running, or at this cab time [s]: what is
/// raised and cleared before (the host link not yet up at power-on) is not an event.
pub const STARTUP_S: f64 = 5.0;

/// One sample of the plots.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Sample {
    pub t: f64,
    pub phi: f32,
    pub theta: f32,
    pub tension: f32,
    pub cyl_pos: f32,
    pub cue_acc: f32,
}

/// One event of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// Cab time [s].
    pub t: f64,
    /// `fault`, `fault cleared`, `alarm`, `alarm cleared`, `mode`, `instructor`, `scenario`.
    pub kind: &'static str,
    /// What, by name.
    pub what: String,
}

/// The record of one run.
#[derive(Debug, Default)]
pub(crate) struct RunRecord {
    /// 1-based run number since the station started.
    pub n: u32,
    pub title: String,
    pub scores: Vec<ScoreMsg>,
    pub scores_dropped: u64,
    pub samples: VecDeque<Sample>,
    pub samples_dropped: u64,
    events: Vec<Event>,
    /// Of `events`, the notes.
    notes: usize,
    pub events_dropped: u64,
    pub states: u64,
    /// The latest state (its vibration exposure is the run's).
    pub last: Option<StateMsg>,
    /// The drill's criteria and its number of moves, for the debrief's assessment.
    pub criteria: Option<crate::records::Criteria>,
    pub expected_moves: Option<usize>,
    /// Raised during start-up and not cleared yet.
    startup: Option<Vec<Event>>,
}

impl RunRecord {
    pub fn new(n: u32, title: &str) -> RunRecord {
        RunRecord { n, title: title.into(), startup: Some(Vec::new()), ..Default::default() }
    }

    /// The cab time of the latest state (0 before the first).
    pub fn now(&self) -> f64 {
        self.last.as_ref().map_or(0.0, |s| s.t)
    }

    fn push(&mut self, e: Event) {
        let note = matches!(e.kind, "instructor" | "scenario");
        let room = if note { self.notes < NOTES_MAX } else { self.events.len() - self.notes < EVENTS_MAX };
        if room {
            self.notes += usize::from(note);
            self.events.push(e);
        } else {
            self.events_dropped += 1;
        }
    }

    /// Notes something at the latest state's time.
    pub fn note(&mut self, kind: &'static str, what: String) {
        let t = self.now();
        self.push(Event { t, kind, what });
    }

    pub fn score(&mut self, s: ScoreMsg) {
        if self.scores.len() < SCORES_MAX {
            self.scores.push(s);
        } else {
            self.scores_dropped += 1;
        }
    }

    /// Takes one state: edges of faults, alarms and mode become events, one sample in ten
    /// goes to the plots.
    pub fn on_state(&mut self, s: StateMsg) {
        let t = s.t;
        let (pf, pa, pm) = self
            .last
            .as_ref()
            .map_or((0, 0, None), |l| (l.visual.faults, l.visual.alarms, Some(l.visual.mode)));
        let (f, a, m) = (s.visual.faults, s.visual.alarms, s.visual.mode);
        let mut edges = Vec::new();
        for (bits, prev, table, kind, cleared) in [
            (f, pf, &FAULT_BITS[..], "fault", "fault cleared"),
            (a, pa, &ALARM_BITS[..], "alarm", "alarm cleared"),
        ] {
            for (b, n) in table {
                if bits & b != 0 && prev & b == 0 {
                    edges.push(Event { t, kind, what: (*n).into() });
                } else if bits & b == 0 && prev & b != 0 {
                    edges.push(Event { t, kind: cleared, what: (*n).into() });
                }
            }
        }
        match self.startup.as_mut() {
            Some(pending) => {
                for e in edges {
                    match e.kind {
                        "fault cleared" | "alarm cleared" => {
                            let raised = if e.kind == "fault cleared" { "fault" } else { "alarm" };
                            pending.retain(|p| !(p.kind == raised && p.what == e.what));
                        }
                        _ => pending.push(e),
                    }
                }
                let settled = matches!(mode_name(m), "Ready" | "Running") || t >= STARTUP_S;
                if settled {
                    let pending = self.startup.take().unwrap_or_default();
                    self.push(Event { t, kind: "mode", what: mode_name(m).into() });
                    for e in pending {
                        self.push(e);
                    }
                }
            }
            None => {
                if pm != Some(m) {
                    self.push(Event { t, kind: "mode", what: mode_name(m).into() });
                }
                for e in edges {
                    self.push(e);
                }
            }
        }
        if self.states.is_multiple_of(10) {
            if self.samples.len() >= SAMPLES_MAX {
                self.samples.pop_front();
                self.samples_dropped += 1;
            }
            let v = &s.visual;
            self.samples.push_back(Sample {
                t,
                phi: v.phi,
                theta: v.theta,
                tension: v.tension,
                cyl_pos: v.cyl_pos,
                cue_acc: v.cue_acc,
            });
        }
        self.states += 1;
        self.last = Some(s);
    }

    /// The events in time order (notes are made at the latest state's time, edges at their
    /// state's, so the order of arrival is kept among equal times), with what is raised now
    /// while the cab is still starting up.
    pub fn events(&self) -> Vec<Event> {
        let mut v = self.events.clone();
        v.extend(self.startup.iter().flatten().cloned());
        v.sort_by(|a, b| a.t.total_cmp(&b.t));
        v
    }
}

/// The current run's record and the last [`PAST_RUNS`] before it.
#[derive(Debug)]
pub(crate) struct History {
    pub current: RunRecord,
    pub past: VecDeque<RunRecord>,
}

impl History {
    pub fn new(title: &str) -> History {
        History { current: RunRecord::new(1, title), past: VecDeque::new() }
    }

    /// A new run: the current record joins the past ones.
    pub fn begin(&mut self, title: &str) {
        let next = RunRecord::new(self.current.n + 1, title);
        let old = std::mem::replace(&mut self.current, next);
        if self.past.len() >= PAST_RUNS {
            self.past.pop_front();
        }
        self.past.push_back(old);
    }

    /// Run `n`'s record, if still kept.
    pub fn get(&self, n: u32) -> Option<&RunRecord> {
        std::iter::once(&self.current).chain(self.past.iter()).find(|r| r.n == n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bridge::VisualState;
    use crate::station::msg::{CabEcho, CabExtras};
    use protocol::{alarm, fault};

    fn state(t: f64, mode: u8, faults: u16, alarms: u16) -> StateMsg {
        let v = VisualState { time: t, mode, faults, alarms, ..Default::default() };
        StateMsg::new("c", v, CabEcho::default(), CabExtras::default())
    }

    #[test]
    fn start_up_transients_are_not_events_and_the_rest_is_in_time_order_with_names() {
        let mut r = RunRecord::new(1, "run");
        r.on_state(state(0.0, 0, 0, alarm::HOST_LOST));
        r.on_state(state(0.1, 1, 0, alarm::HOST_LOST | alarm::ZERO_INTERLOCK));
        r.on_state(state(0.2, 1, 0, alarm::ZERO_INTERLOCK));
        r.on_state(state(0.3, 2, 0, alarm::ZERO_INTERLOCK));
        r.note("instructor", "injections: estop".into());
        r.on_state(state(1.0, 4, fault::ESTOP, alarm::ZERO_INTERLOCK));
        r.on_state(state(2.0, 1, 0, alarm::ZERO_INTERLOCK));
        let ev: Vec<_> = r.events().into_iter().map(|e| (e.t, e.kind, e.what)).collect();
        let want = [
            (0.1, "alarm", "zero_interlock"),
            (0.3, "mode", "Ready"),
            (0.3, "instructor", "injections: estop"),
            (1.0, "mode", "EStop"),
            (1.0, "fault", "estop"),
            (2.0, "mode", "WaitLeversZero"),
            (2.0, "fault cleared", "estop"),
        ];
        let want: Vec<_> = want.iter().map(|(t, k, w)| (*t, *k, w.to_string())).collect();
        assert_eq!(ev, want, "host_lost came and went during start-up");
    }

    #[test]
    fn a_fault_still_there_after_start_up_is_listed_and_everything_is_bounded() {
        let mut r = RunRecord::new(1, "run");
        r.on_state(state(0.0, 5, fault::LEVER_HOIST, 0));
        r.on_state(state(STARTUP_S, 5, fault::LEVER_HOIST, 0));
        let ev = r.events();
        assert_eq!(ev[0], Event { t: 0.0, kind: "fault", what: "lever_hoist".into() }, "{ev:?}");
        assert_eq!(ev[1], Event { t: STARTUP_S, kind: "mode", what: "Fault".into() }, "{ev:?}");
        for i in 0..NOTES_MAX + 10 {
            r.note("instructor", format!("{i}"));
        }
        assert_eq!(r.events().len(), NOTES_MAX + 2);
        assert_eq!(r.events_dropped, 10);
        // A flood of commands leaves room for what the cab does.
        r.on_state(state(STARTUP_S + 1.0, 4, fault::ESTOP, 0));
        assert!(r.events().iter().any(|e| e.kind == "fault" && e.what == "estop"), "the cab's fault is kept");
        for k in 0..(SAMPLES_MAX as u64 + 5) * 10 {
            r.on_state(state(10.0 + k as f64 * 0.01, 5, fault::LEVER_HOIST, 0));
        }
        assert_eq!(r.samples.len(), SAMPLES_MAX);
        // One state in ten was sampled.
        assert_eq!(r.samples_dropped, r.states.div_ceil(10) - SAMPLES_MAX as u64);
    }

    #[test]
    fn a_restart_keeps_the_old_run_and_the_last_few() {
        let mut h = History::new("first");
        h.current.note("instructor", "freeze on".into());
        for k in 0..PAST_RUNS + 2 {
            h.begin(&format!("run {}", k + 2));
        }
        assert_eq!(h.current.n, PAST_RUNS as u32 + 3);
        assert_eq!(h.past.len(), PAST_RUNS);
        assert!(h.get(1).is_none(), "the oldest went");
        assert_eq!(h.get(3).map(|r| r.title.as_str()), Some("run 3"));
        assert!(h.current.events().is_empty());
    }
}
