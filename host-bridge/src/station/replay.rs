//! A stored session played back on a WebSocket of its own: its bus log through the mirror
//! ([`crate::playback`]) at the pace of a timeline the page controls (play, pause, seek,
//! 1–8×), sent as the live stream is (`run`, `state`, `score`, `bay` messages, each state
//! marked `"replay"`), with `timeline` messages. It has no command path: what the page may
//! send is the timeline's controls, and nothing reaches a cab.

use super::listen::Slot;
use super::msg::{bus_errors, CabEcho, CabExtras, ScoreMsg, StateMsg};
use super::page::{received, reply, send_all, Heard};
use super::rate::Bucket;
use super::scene::BayView;
use crate::playback::{Playback, Played, Timeline, TimelineError};
use crate::records::query::SessionRow;
use axum::extract::ws::WebSocket;
use serde_json::{json, Value};
use std::time::Duration;
use tokio::time::Instant;

/// How often the replay sends the latest state.
const FRAME: Duration = Duration::from_millis(20);
/// How often it sends where the timeline is.
const TIMELINE_EVERY: u32 = 10;

/// What the page may send.
#[derive(Debug, PartialEq)]
enum Control {
    Play,
    Pause,
    Seek(f64),
    Speed(f64),
}

/// Why a replay control is refused.
#[derive(Debug)]
enum ControlError {
    /// Not JSON.
    NotJson(serde_json::Error),
    /// JSON, but not one of the timeline's controls.
    NotAControl,
    /// Over the page's rate.
    TooFast,
    /// A seek or speed the timeline refuses.
    Timeline(TimelineError),
}

impl std::fmt::Display for ControlError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NotJson(e) => write!(f, "not a replay control: {e}"),
            Self::NotAControl => f.write_str(
                "a replay takes {\"play\": true}, {\"pause\": true}, {\"seek\": SECONDS} or \
                 {\"speed\": 1..8}; no command reaches a cab from a replay",
            ),
            Self::TooFast => f.write_str("too many replay controls; slow down"),
            Self::Timeline(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for ControlError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::NotJson(e) => Some(e),
            Self::Timeline(e) => Some(e),
            Self::NotAControl | Self::TooFast => None,
        }
    }
}

fn parse(text: &str) -> Result<Control, ControlError> {
    let v: Value = serde_json::from_str(text).map_err(ControlError::NotJson)?;
    let o = v.as_object().filter(|o| o.len() == 1).ok_or(ControlError::NotAControl)?;
    let (k, v) = o.iter().next().ok_or(ControlError::NotAControl)?;
    match (k.as_str(), v) {
        ("play", Value::Bool(true)) => Ok(Control::Play),
        ("pause", Value::Bool(true)) => Ok(Control::Pause),
        ("seek", Value::Number(n)) => n.as_f64().map(Control::Seek).ok_or(ControlError::NotAControl),
        ("speed", Value::Number(n)) => n.as_f64().map(Control::Speed).ok_or(ControlError::NotAControl),
        _ => Err(ControlError::NotAControl),
    }
}

struct Replay {
    row: SessionRow,
    play: Playback,
    tl: Timeline,
    /// The run's bay as stored, and as the replay has it now.
    bay0: Option<BayView>,
    bay: Option<BayView>,
    epoch: Instant,
}

impl Replay {
    fn now(&self) -> f64 {
        self.epoch.elapsed().as_secs_f64()
    }

    fn score(&self, n: usize, t: f64, s: &protocol::MoveScore) -> String {
        let m = ScoreMsg::new(&self.row.cab, n, t, s).graded(self.row.criteria.as_ref(), s);
        serde_json::to_string(&m).unwrap_or_default()
    }

    fn state(&mut self, v: crate::bridge::VisualState, out: &mut Vec<String>) {
        let m = self.play.mirror();
        let extras = CabExtras { bus_errors: bus_errors(&m.stats), wbv: self.play.exposure() };
        let msg = StateMsg::new(&self.row.cab, v, CabEcho::of(m), extras);
        if let (Some(bay), Some(sp)) = (self.bay.as_mut(), msg.echo.spreader) {
            if bay.follow(sp.locked, [v.payload_x, v.payload_y, v.payload_z]) {
                out.push(json!({"type": "bay", "bay": bay}).to_string());
            }
        }
        let mut j = serde_json::to_value(&msg).unwrap_or_default();
        j["replay"] = self.row.id.into();
        out.push(j.to_string());
    }

    fn timeline(&self) -> String {
        let now = self.now();
        json!({"type": "timeline", "session": self.row.id, "position": self.tl.position(now),
            "start": self.tl.start, "end": self.tl.end, "speed": self.tl.speed, "playing": self.tl.playing(now)})
        .to_string()
    }

    /// Plays up to the timeline's position.
    fn step(&mut self, out: &mut Vec<String>) {
        let to = self.tl.position(self.now());
        let mut latest = None;
        let mut scores = Vec::new();
        self.play.advance(to, |p| match p {
            Played::State(v) => latest = Some(v),
            Played::Score(t, s, _) => scores.push((t, s)),
        });
        let n0 = self.play.scores().len() - scores.len();
        for (i, (t, s)) in scores.iter().enumerate() {
            out.push(self.score(n0 + i + 1, *t, s));
        }
        if let Some(v) = latest {
            self.state(v, out);
        }
    }

    /// After a seek: the scores up to there, the bay as it is there, the state there.
    fn sought(&mut self, out: &mut Vec<String>) {
        let scores: Vec<String> =
            self.play.scores().iter().enumerate().map(|(i, (t, s, _))| self.score(i + 1, *t, s)).collect();
        let list: Vec<Value> = scores.iter().filter_map(|s| serde_json::from_str(s).ok()).collect();
        out.push(json!({"type": "scores", "scores": list}).to_string());
        self.bay = self.bay0.clone();
        if let (Some(bay), Some(sp), Some(v)) =
            (self.bay.as_mut(), self.play.mirror().spreader, self.play.latest())
        {
            bay.follow(sp.locked, [v.payload_x, v.payload_y, v.payload_z]);
        }
        out.push(json!({"type": "bay", "bay": self.bay}).to_string());
        if let Some(v) = self.play.latest() {
            self.state(v, out);
        }
    }

    fn control(&mut self, c: Control, out: &mut Vec<String>) -> Result<(), ControlError> {
        let now = self.now();
        match c {
            Control::Play => self.tl.play(now),
            Control::Pause => {
                self.tl.pause(now);
                // The state where it stopped goes before the reply, so none follows "paused".
                self.step(out);
            }
            Control::Speed(s) => self.tl.set_speed(s, now).map_err(ControlError::Timeline)?,
            Control::Seek(t) => {
                self.tl.seek(t, now).map_err(ControlError::Timeline)?;
                self.play.seek(self.tl.position(now));
                self.sought(out);
            }
        }
        out.push(self.timeline());
        Ok(())
    }
}

/// Plays `row`'s log to one page until it goes.
pub(super) async fn client(mut sock: WebSocket, row: SessionRow, play: Playback, _slot: Slot) {
    let bay0: Option<BayView> = row.scene.as_deref().and_then(|s| serde_json::from_str(s).ok());
    let title = format!(
        "replay of session {}: {}, {} {}, {}",
        row.id, row.trainee, row.kind, row.name, row.started_utc
    );
    let verdict = json!({"pass": row.pass, "failed": row.failed});
    let mut r =
        Replay { tl: Timeline::new(play.span()), play, bay: bay0.clone(), bay0, row, epoch: Instant::now() };
    let mut out = vec![
        json!({"type": "hello", "client": 0, "replay": r.row.id, "token_needed": false, "authed": false})
            .to_string(),
        json!({"type": "run", "cab": r.row.cab, "n": 0, "title": title, "choice": null, "bay": r.bay,
            "replay": r.row.id, "verdict": verdict})
        .to_string(),
        json!({"type": "driver", "holder": "replay"}).to_string(),
        json!({"type": "scores", "scores": []}).to_string(),
    ];
    let now = r.now();
    r.tl.play(now);
    out.push(r.timeline());
    let mut bucket = Bucket::new(std::time::Instant::now());
    let mut tick = tokio::time::interval(FRAME);
    let mut frames = 0u32;
    while send_all(&mut sock, &mut out).await {
        tokio::select! {
            _ = tick.tick() => {
                r.step(&mut out);
                frames += 1;
                if frames.is_multiple_of(TIMELINE_EVERY) {
                    out.push(r.timeline());
                }
            }
            m = sock.recv() => match received(m) {
                Heard::Text(t) => {
                    // Controls pass a rate limit as commands do (a seek decodes up to 5 s of log).
                    let res = match bucket.take(std::time::Instant::now()) {
                        Err(_) => Err(ControlError::TooFast),
                        Ok(()) => parse(&t).and_then(|c| r.control(c, &mut out)),
                    };
                    if let Err(e) = res {
                        out.push(reply(None, Err(e)));
                    }
                }
                Heard::Gone => break,
                Heard::Binary | Heard::Nothing => {}
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_timeline_controls_are_taken() {
        assert!(matches!(parse(r#"{"play":true}"#), Ok(Control::Play)));
        assert!(matches!(parse(r#"{"seek":12.5}"#), Ok(Control::Seek(12.5))));
        assert!(matches!(parse(r#"{"speed":4}"#), Ok(Control::Speed(4.0))));
        for bad in [r#"{"freeze":true}"#, r#"{"levers":{"trolley":1}}"#, r#"{"play":true,"seek":1}"#, "[1]"] {
            assert!(matches!(parse(bad), Err(ControlError::NotAControl)), "{bad}");
        }
        assert!(matches!(parse("x"), Err(ControlError::NotJson(_))));
    }
}
