//! A scenario's events as `sitl serve` replays them, every kind a scenario file can hold:
//! the instructor's (wind, injections, freeze, assists) become station commands, so they go
//! on the bus as the page's do and the page shows them from the bus; the cab's own (e-stop
//! loop, reset button, key, wiring, heartbeat, bus, flood, stalls, tick cost, servo) act on
//! the emulated cab as in the SITL's own runs. Each is noted in the debrief once (an e-stop
//! chatter once, not every contact bounce).

use super::cycle::{self, Action, Event, ServoAction};
use super::rig::Rig;
use crate::emu::adc::Wiring;
use crate::emu::bus::BusFaults;
use crate::emu::servo::FeedbackFault;
use host_bridge::station::{self, CommandMsg, Source, Station};

/// One replayed step: the action at its time, and its note (none for the steps of an
/// expanded event after its first).
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    /// Cab time \[s\].
    pub t: f64,
    /// What.
    pub action: Action,
    /// The debrief's words, on the event's first step.
    pub note: Option<String>,
}

/// The steps of `events` in time order: presses and chatter expanded into their levels.
pub fn steps(events: &[Event]) -> Vec<Step> {
    let mut out = Vec::new();
    for e in events {
        let note = describe(&e.action);
        for (k, x) in cycle::expand(std::slice::from_ref(e)).into_iter().enumerate() {
            out.push(Step { t: x.t, action: x.action, note: (k == 0).then(|| note.clone()).flatten() });
        }
    }
    out.sort_by(|a, b| a.t.total_cmp(&b.t));
    out
}

/// The station command of an instructor action, none for the cab's own.
pub fn command(a: &Action) -> Option<CommandMsg> {
    let c = match *a {
        Action::Wind { mean, dir, gust } => CommandMsg {
            wind: Some(station::Wind {
                mean: Some(mean),
                dir_deg: Some(dir.to_degrees().clamp(-360.0, 360.0)),
                gust: Some(gust),
            }),
            ..Default::default()
        },
        Action::Inject(bits) => CommandMsg {
            inject: Some(station::inject_names(bits).into_iter().map(String::from).collect()),
            ..Default::default()
        },
        Action::Freeze(on) => CommandMsg { freeze: Some(on), ..Default::default() },
        Action::Assists(s) => CommandMsg {
            assists: Some(station::assist_names(s.bits()).into_iter().map(String::from).collect()),
            ..Default::default()
        },
        _ => return None,
    };
    Some(c)
}

/// A cab-side action in the debrief's words; none for instructor actions (the station
/// notes those itself) and the release of a press.
fn describe(a: &Action) -> Option<String> {
    let axis = |i: usize| ["hoist", "trolley", "gantry"].get(i).copied().unwrap_or("?");
    Some(match *a {
        Action::Wind { .. } | Action::Inject(_) | Action::Freeze(_) | Action::Assists(_) => return None,
        Action::EStop(true) => "e-stop loop opened".into(),
        Action::EStop(false) => "e-stop loop closed".into(),
        Action::Reset | Action::ResetButton(true) => "reset button pressed".into(),
        Action::ResetButton(false) => return None,
        Action::Key(on) => format!("key switch {}", if on { "on" } else { "off" }),
        Action::EStopChatter { duration, open_ms, period_ms } => {
            format!("e-stop loop chattering for {duration} s (open {open_ms} ms every {period_ms} ms)")
        }
        Action::Stall(us) => format!("tick stalled {us} µs"),
        Action::Flood { id, len, duration, period_us } => {
            format!("bus flooded at 0x{id:03X} ({len} bytes every {period_us} µs) for {duration} s")
        }
        Action::Servo(ServoAction::Jam(on)) => {
            format!("seat cylinder {}", if on { "jammed" } else { "free again" })
        }
        Action::Servo(ServoAction::Feedback(f)) => match f {
            FeedbackFault::Ok => "seat feedback healthy".into(),
            FeedbackFault::Stuck => "seat feedback stuck".into(),
            FeedbackFault::Rail => "seat feedback at 0 V".into(),
            FeedbackFault::Offset(o) => format!("seat feedback offset {:+.1} mm", o * 1e3),
        },
        Action::Servo(ServoAction::Ready(r)) => {
            format!("servo drive {}", if r { "ready" } else { "not ready" })
        }
        Action::Wiring(i, w) => format!(
            "{} lever wiring {}",
            axis(i),
            match w {
                Wiring::Ok => "healthy",
                Wiring::Break => "broken",
                Wiring::Short => "shorted",
            }
        ),
        Action::Heartbeat(on) => format!("host heartbeat {}", if on { "back" } else { "stopped" }),
        Action::Bus(b) if b == BusFaults::default() => "bus healthy again".into(),
        Action::Bus(b) => format!(
            "bus faults: loss to host {} %, to cab {} %, corruption to host {} %, to cab {} %, delay {} µs, \
             bus-off {}, transmit errors {} %",
            b.loss_to_host * 100.0,
            b.loss_to_cab * 100.0,
            b.corrupt_to_host * 100.0,
            b.corrupt_to_cab * 100.0,
            b.delay_us,
            b.bus_off,
            b.tx_error * 100.0
        ),
        Action::TickCost(us) => format!("tick cost {us} µs"),
    })
}

/// Plays one step: an instructor action through the station, a cab-side one on the rig.
pub fn play(step: &Step, rig: &mut Rig, st: &Station) {
    match command(&step.action) {
        Some(cmd) => {
            if let Err(e) = st.command(&cmd, Source::Scenario) {
                eprintln!("sitl serve: scenario event at {:.1} s: {e}", step.t);
            }
        }
        None => {
            cycle::apply(rig, &step.action);
            if let Some(n) = &step.note {
                st.note("scenario", n.clone());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_event_kind_is_replayed_and_a_chatter_is_noted_once() {
        let ev = |t, action| Event { t, action };
        let events = vec![
            ev(1.0, Action::EStopChatter { duration: 0.1, open_ms: 5, period_ms: 20 }),
            ev(0.5, Action::Reset),
            ev(0.2, Action::Inject(protocol::inject::ESTOP)),
        ];
        let s = steps(&events);
        assert_eq!(s[0].t, 0.2);
        assert_eq!(command(&s[0].action).unwrap().inject, Some(vec!["estop".to_string()]));
        assert_eq!((s[1].note.as_deref(), s[2].note.as_deref()), (Some("reset button pressed"), None));
        let chatter: Vec<_> = s.iter().filter(|x| matches!(x.action, Action::EStop(_))).collect();
        assert_eq!(chatter.len(), 10, "five openings and closings");
        assert_eq!(chatter.iter().filter(|x| x.note.is_some()).count(), 1);
        assert!(chatter[0].note.as_deref().unwrap().contains("chattering"));
    }
}
