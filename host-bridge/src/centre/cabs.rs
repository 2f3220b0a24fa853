//! What the centre hears: every cab on `crane/*/…`, by name, each with its latest state,
//! its scores and run, its state rate and when it was last heard (a cab silent for
//! [`LOST_AFTER`] is lost).
//!
//! Bounded as every input from a network: at most [`MAX_CABS`] cabs (further names are
//! counted, not kept), a sample at most [`MAX_SAMPLE_BYTES`], a cab name as
//! [`super::keys::check_cab`] allows, JSON only (anything else counted as bad), the last
//! [`MAX_SCORES`] scores per cab.

use super::keys;
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use std::collections::{BTreeMap, VecDeque};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::{broadcast, watch};

/// A cab not heard from for this long is shown as lost.
pub const LOST_AFTER: Duration = Duration::from_millis(500);
/// Cabs the centre keeps.
pub const MAX_CABS: usize = 64;
/// Largest sample taken \[bytes\] (a state is about 2 KiB).
pub const MAX_SAMPLE_BYTES: usize = 64 * 1024;
/// Scores kept per cab.
pub const MAX_SCORES: usize = 1000;
/// The window of the state rate.
const RATE_WINDOW: Duration = Duration::from_secs(1);

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// The part of a state a tile shows.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct Glance {
    /// Cab time \[s\].
    pub t: f64,
    /// Safety mode.
    pub mode_name: String,
    /// Latched faults.
    pub fault_names: Vec<String>,
    /// Alarms.
    pub alarm_names: Vec<String>,
    /// The cab hears its host.
    pub host_ok: bool,
    /// Frozen by the instructor.
    pub frozen: bool,
    #[allow(missing_docs)]
    pub trolley_x: f64,
    #[allow(missing_docs)]
    pub gantry_y: f64,
    #[allow(missing_docs)]
    pub hoist_l: f64,
    #[allow(missing_docs)]
    pub payload_x: f64,
    #[allow(missing_docs)]
    pub payload_z: f64,
    /// The spreader (landed, locked, collision), none before the first.
    pub spreader: Option<Value>,
}

#[derive(Default)]
struct Heard {
    last: Option<Instant>,
    arrivals: VecDeque<Instant>,
    glance: Option<Glance>,
    run: Option<Value>,
    scores: VecDeque<Arc<str>>,
    trainee: Option<String>,
    /// The runs the cab offers (its info), none before it answered.
    runs: Option<Value>,
    info_asked: bool,
}

/// One cab as the centre hears it.
pub struct Cab {
    /// Its name.
    pub name: String,
    state: watch::Sender<Option<Arc<str>>>,
    /// Scores, runs and bay changes, as the cab's station tells its pages.
    events: broadcast::Sender<Arc<str>>,
    heard: Mutex<Heard>,
}

impl Cab {
    fn new(name: &str) -> Cab {
        Cab {
            name: name.into(),
            state: watch::channel(None).0,
            events: broadcast::channel(64).0,
            heard: Mutex::new(Heard::default()),
        }
    }

    /// The latest state (the cab's `/api/state` JSON).
    pub fn state_json(&self) -> Option<Arc<str>> {
        self.state.borrow().clone()
    }

    /// Subscribes to states (the latest) and events.
    pub fn subscribe(&self) -> (watch::Receiver<Option<Arc<str>>>, broadcast::Receiver<Arc<str>>) {
        (self.state.subscribe(), self.events.subscribe())
    }

    /// The run as the cab last said (`/api/run`'s message), a placeholder before.
    pub fn run_json(&self) -> String {
        let h = lock(&self.heard);
        h.run
            .clone()
            .unwrap_or_else(
                || json!({"type": "run", "cab": self.name, "n": 0, "title": "", "choice": null, "bay": null}),
            )
            .to_string()
    }

    /// The scores heard as a JSON array.
    pub fn scores_json(&self) -> String {
        let h = lock(&self.heard);
        let mut s = String::from("[");
        for (i, x) in h.scores.iter().enumerate() {
            if i > 0 {
                s.push(',');
            }
            s.push_str(x);
        }
        s.push(']');
        s
    }

    /// Whether the cab's station should be asked for its run and scores (once).
    pub(crate) fn ask_info(&self) -> bool {
        !std::mem::replace(&mut lock(&self.heard).info_asked, true)
    }

    /// The cab's tile at `now`: name, mode, time, lost, rate, faults, alarms, host link,
    /// trainee, last score, and what the side view draws.
    pub fn tile(&self, now: Instant) -> Value {
        let mut h = lock(&self.heard);
        while h.arrivals.front().is_some_and(|t| now.saturating_duration_since(*t) > RATE_WINDOW) {
            h.arrivals.pop_front();
        }
        let age = h.last.map(|t| now.saturating_duration_since(t).as_secs_f64());
        let g = h.glance.clone().unwrap_or_default();
        let last_score: Value =
            h.scores.back().and_then(|s| serde_json::from_str(s).ok()).unwrap_or(Value::Null);
        let bay = h.run.as_ref().map_or(Value::Null, |r| r["bay"].clone());
        json!({
            "cab": self.name,
            "mode": if h.glance.is_some() { g.mode_name.as_str() } else { "unknown" },
            "t": g.t,
            "lost": age.is_none_or(|a| a > LOST_AFTER.as_secs_f64()),
            "age_s": age,
            "rate_hz": h.arrivals.len() as f64 / RATE_WINDOW.as_secs_f64(),
            "faults": g.fault_names,
            "alarms": g.alarm_names,
            "host_ok": g.host_ok,
            "frozen": g.frozen,
            "trainee": h.trainee,
            "title": h.run.as_ref().map_or(Value::Null, |r| r["title"].clone()),
            "score": last_score,
            "side": {"trolley_x": g.trolley_x, "gantry_y": g.gantry_y, "hoist_l": g.hoist_l,
                "payload_x": g.payload_x, "payload_z": g.payload_z, "spreader": g.spreader, "bay": bay},
        })
    }

    fn on_state(&self, json: Arc<str>, now: Instant) -> Result<(), serde_json::Error> {
        let g: Glance = serde_json::from_str(&json)?;
        {
            let mut h = lock(&self.heard);
            h.last = Some(now);
            h.arrivals.push_back(now);
            while h.arrivals.front().is_some_and(|t| now.saturating_duration_since(*t) > RATE_WINDOW) {
                h.arrivals.pop_front();
            }
            h.glance = Some(g);
        }
        self.state.send_replace(Some(json));
        Ok(())
    }

    fn on_score(&self, json: Arc<str>) {
        {
            let mut h = lock(&self.heard);
            h.scores.push_back(json.clone());
            while h.scores.len() > MAX_SCORES {
                h.scores.pop_front();
            }
        }
        let _ = self.events.send(json);
    }

    fn on_run(&self, v: Value, json: Arc<str>) {
        {
            let mut h = lock(&self.heard);
            match v["type"].as_str() {
                Some("run") => {
                    h.run = Some(v);
                    // A new run's scores start from none, as the cab's station's do.
                    h.scores.clear();
                }
                Some("bay") => {
                    if let Some(r) = h.run.as_mut() {
                        r["bay"] = v["bay"].clone();
                    }
                }
                _ => return,
            }
        }
        let _ = self.events.send(json);
    }

    fn on_alarms(&self, v: &Value) {
        if let Some(t) = v.get("trainee") {
            lock(&self.heard).trainee = t.as_str().map(String::from);
        }
    }

    /// Takes the cab's `info` reply (its run and scores so far).
    pub(crate) fn on_info(&self, v: &Value) {
        let mut h = lock(&self.heard);
        if h.run.is_none() && v["run"].is_object() {
            h.run = Some(v["run"].clone());
        }
        if h.scores.is_empty() {
            if let Some(a) = v["scores"].as_array() {
                for s in a.iter().rev().take(MAX_SCORES).rev() {
                    h.scores.push_back(s.to_string().into());
                }
            }
        }
        if let Some(t) = v.get("trainee").and_then(Value::as_str) {
            h.trainee = Some(t.into());
        }
        if v["runs"].is_object() {
            h.runs = Some(v["runs"].clone());
        }
    }

    /// Whether the cab offers runs to choose (as its info said).
    pub fn runs_choosable(&self) -> bool {
        lock(&self.heard).runs.as_ref().is_some_and(|r| r["choosable"] == true)
    }
}

/// Every cab heard, by name.
#[derive(Default)]
pub struct Cabs {
    cabs: Mutex<BTreeMap<String, Arc<Cab>>>,
    /// Samples refused: too large, not JSON, a bad name, beyond [`MAX_CABS`].
    pub refused: AtomicU64,
}

impl Cabs {
    /// The cab of this name, when heard.
    pub fn get(&self, name: &str) -> Option<Arc<Cab>> {
        lock(&self.cabs).get(name).cloned()
    }

    /// Every cab heard, by name.
    pub fn all(&self) -> Vec<Arc<Cab>> {
        lock(&self.cabs).values().cloned().collect()
    }

    /// Every cab's tile, by name.
    pub fn tiles(&self, now: Instant) -> Vec<Value> {
        self.all().iter().map(|c| c.tile(now)).collect()
    }

    fn cab(&self, name: &str) -> Option<Arc<Cab>> {
        let mut m = lock(&self.cabs);
        if let Some(c) = m.get(name) {
            return Some(c.clone());
        }
        if m.len() >= MAX_CABS {
            return None;
        }
        let c = Arc::new(Cab::new(name));
        m.insert(name.into(), c.clone());
        Some(c)
    }

    /// Takes one sample on `key` (`crane/<cab>/<what>`) that arrived at `now`; the cab it
    /// was for, or why it was refused.
    pub fn on_sample(&self, key: &str, payload: &[u8], now: Instant) -> Result<Arc<Cab>, SampleError> {
        let r = self.take(key, payload, now);
        if r.is_err() {
            self.refused.fetch_add(1, Ordering::Relaxed);
        }
        r
    }

    fn take(&self, key: &str, payload: &[u8], now: Instant) -> Result<Arc<Cab>, SampleError> {
        let (name, what) = keys::split(key).ok_or_else(|| SampleError::NotKey(key.into()))?;
        if payload.len() > MAX_SAMPLE_BYTES {
            return Err(SampleError::TooLong { key: key.into(), len: payload.len() });
        }
        let text = std::str::from_utf8(payload).map_err(|_| SampleError::NotUtf8(key.into()))?;
        let json: Arc<str> = text.into();
        let cab = self.cab(name).ok_or_else(|| SampleError::TooManyCabs(key.into()))?;
        let bad = |source| SampleError::Json { key: key.into(), source };
        match what {
            "state" => {
                cab.on_state(json, now).map_err(|source| SampleError::State { key: key.into(), source })?
            }
            "scores" => {
                serde_json::from_str::<Value>(&json).map_err(bad)?;
                cab.on_score(json);
            }
            "run" => {
                let v: Value = serde_json::from_str(&json).map_err(bad)?;
                cab.on_run(v, json);
            }
            "alarms" => {
                let v: Value = serde_json::from_str(&json).map_err(bad)?;
                cab.on_alarms(&v);
            }
            _ => return Err(SampleError::Unknown(key.into())),
        }
        Ok(cab)
    }
}

/// Why a sample the centre heard is refused.
#[derive(Debug)]
pub enum SampleError {
    /// The key is not `crane/<cab>/<what>` with a fit cab name.
    NotKey(String),
    /// More than [`MAX_SAMPLE_BYTES`].
    TooLong {
        /// The key.
        key: String,
        /// Its length \[bytes\].
        len: usize,
    },
    /// Not UTF-8.
    NotUtf8(String),
    /// A new cab beyond [`MAX_CABS`].
    TooManyCabs(String),
    /// A state that is not the station's state JSON.
    State {
        /// The key.
        key: String,
        /// serde's error.
        source: serde_json::Error,
    },
    /// Not JSON.
    Json {
        /// The key.
        key: String,
        /// serde's error.
        source: serde_json::Error,
    },
    /// A key the centre does not take.
    Unknown(String),
}

impl std::fmt::Display for SampleError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NotKey(key) => write!(f, "{key}: not crane/<cab>/<what>"),
            Self::TooLong { key, len } => write!(f, "{key}: {len} bytes, more than {MAX_SAMPLE_BYTES}"),
            Self::NotUtf8(key) => write!(f, "{key}: not UTF-8"),
            Self::TooManyCabs(key) => write!(f, "{key}: more than {MAX_CABS} cabs"),
            Self::State { key, source } => write!(f, "{key}: state: {source}"),
            Self::Json { key, source } => write!(f, "{key}: {source}"),
            Self::Unknown(key) => write!(f, "{key}: not a key the centre takes"),
        }
    }
}

impl std::error::Error for SampleError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Self::State { source, .. } | Self::Json { source, .. } => Some(source),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const STATE: &str = r#"{"type":"state","cab":"cab1","t":12.5,"mode_name":"Ready","fault_names":[],
        "alarm_names":["wind"],"host_ok":true,"frozen":false,"trolley_x":20.0,"hoist_l":15.0}"#;

    #[test]
    fn cabs_by_name_with_rate_and_loss() {
        let c = Cabs::default();
        let t0 = Instant::now();
        for k in 0..50 {
            c.on_sample("crane/cab1/state", STATE.as_bytes(), t0 + Duration::from_millis(20 * k)).unwrap();
        }
        let now = t0 + Duration::from_millis(1000);
        let tile = c.get("cab1").unwrap().tile(now);
        assert_eq!(
            (tile["mode"].as_str(), tile["t"].as_f64(), tile["lost"].as_bool()),
            (Some("Ready"), Some(12.5), Some(false))
        );
        assert_eq!(tile["alarms"], json!(["wind"]));
        assert!((tile["rate_hz"].as_f64().unwrap() - 50.0).abs() <= 1.0, "{tile}");
        let later = now + LOST_AFTER + Duration::from_millis(10);
        assert_eq!(c.get("cab1").unwrap().tile(later)["lost"], true, "silent past LOST_AFTER");
        assert_eq!(c.get("cab1").unwrap().tile(now + RATE_WINDOW)["rate_hz"], 0.0, "none in the last second");
    }

    #[test]
    fn bad_samples_are_refused_and_counted() {
        let c = Cabs::default();
        let now = Instant::now();
        assert!(matches!(c.on_sample("crane/cab1/state", b"not json", now), Err(SampleError::State { .. })));
        assert!(matches!(
            c.on_sample("crane/cab1/state", &vec![b' '; MAX_SAMPLE_BYTES + 1], now),
            Err(SampleError::TooLong { len, .. }) if len == MAX_SAMPLE_BYTES + 1
        ));
        assert!(matches!(c.on_sample("crane/c*b/state", STATE.as_bytes(), now), Err(SampleError::NotKey(_))));
        assert!(matches!(c.on_sample("crane/cab1/other", b"{}", now), Err(SampleError::Unknown(_))));
        assert!(matches!(c.on_sample("crane/cab1/state", b"\xff\xfe", now), Err(SampleError::NotUtf8(_))));
        assert_eq!(c.refused.load(Ordering::Relaxed), 5);
        for k in 0..MAX_CABS + 5 {
            let r = c.on_sample(&format!("crane/cab{k}/state"), STATE.as_bytes(), now);
            assert_eq!(k >= MAX_CABS, matches!(r, Err(SampleError::TooManyCabs(_))), "cab{k}");
        }
        assert_eq!(c.all().len(), MAX_CABS, "the table is bounded");
    }

    #[test]
    fn a_new_run_starts_the_scores_afresh() {
        let c = Cabs::default();
        let now = Instant::now();
        c.on_sample("crane/cab1/scores", br#"{"type":"score","n":1}"#, now).unwrap();
        let cab = c.get("cab1").unwrap();
        assert_eq!(cab.scores_json(), r#"[{"type":"score","n":1}]"#);
        c.on_sample("crane/cab1/run", br#"{"type":"run","n":2,"title":"drill","bay":null}"#, now).unwrap();
        assert_eq!(cab.scores_json(), "[]");
        assert!(cab.run_json().contains("drill"));
    }
}
