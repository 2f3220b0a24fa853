//! A drill's assessment criteria (its `[assessment]` table) and the pass/fail of a move and
//! of a session against them.
//!
//! Each criterion is an upper bound on one of the cab's `MoveScore` values as sent: a value
//! passes when it is at most the bound, compared on the signal's DBC grid (within half a
//! resolution step), so `max_landing_mps = 0.3` passes a landing sent as 0.30 m/s whatever
//! the float rounding. A session passes when every move passes and the drill was finished
//! with a move per target.

use protocol::{CanMessage, MoveScore};
use serde::{Deserialize, Serialize};

/// The criteria; a missing one is not assessed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Criteria {
    /// Fastest touchdown [m/s].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_landing_mps: Option<f64>,
    /// Swing at the last touchdown \[rad\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_residual_rad: Option<f64>,
    /// Touchdowns.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_attempts: Option<u32>,
    /// Cycle time \[s\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_cycle_s: Option<f64>,
    /// Alignment error at lock/unlock \[mm\].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_align_mm: Option<f64>,
}

/// A session that did not finish its drill (or scored fewer moves than it has targets)
/// fails on this name.
pub const UNFINISHED: &str = "unfinished";

/// One criterion: its name, the `MoveScore` field, the factor from the criterion's unit to
/// the field's, and the unit.
struct Rule {
    name: &'static str,
    field: &'static str,
    to_field: f64,
    unit: &'static str,
}

const RULES: [Rule; 5] = [
    Rule { name: "max_landing_mps", field: "landing_speed", to_field: 1.0, unit: "m/s" },
    Rule { name: "max_residual_rad", field: "residual_swing", to_field: 1.0, unit: "rad" },
    Rule { name: "max_attempts", field: "attempts", to_field: 1.0, unit: "" },
    Rule { name: "max_cycle_s", field: "cycle_time", to_field: 1.0, unit: "s" },
    Rule { name: "max_align_mm", field: "align_error", to_field: 1e-3, unit: "mm" },
];

/// The value of a `MoveScore` field by name.
pub fn field(s: &MoveScore, name: &str) -> Option<f64> {
    Some(match name {
        "cycle_time" => f64::from(s.cycle_time),
        "max_swing" => f64::from(s.max_swing),
        "residual_swing" => f64::from(s.residual_swing),
        "landing_speed" => f64::from(s.landing_speed),
        "align_error" => f64::from(s.align_error),
        "attempts" => f64::from(s.attempts),
        "collisions" => f64::from(s.collisions),
        _ => return None,
    })
}

fn signal(field: &str) -> Option<&'static protocol::SignalInfo> {
    MoveScore::SIGNALS.iter().find(|s| s.field == field)
}

/// One criterion a move failed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Failure {
    /// The criterion's name (`max_landing_mps`, …).
    pub criterion: &'static str,
    /// The move's value, in the criterion's unit.
    pub value: f64,
    /// The bound.
    pub limit: f64,
    /// The unit.
    pub unit: &'static str,
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let u = if self.unit.is_empty() { String::new() } else { format!(" {}", self.unit) };
        write!(f, "{} {} > {}{u}", self.criterion, trim(self.value), trim(self.limit))
    }
}

/// A number without trailing zeros (at most 4 decimals).
fn trim(v: f64) -> String {
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

impl Criteria {
    fn bounds(&self) -> [Option<f64>; 5] {
        [
            self.max_landing_mps,
            self.max_residual_rad,
            self.max_attempts.map(f64::from),
            self.max_cycle_s,
            self.max_align_mm,
        ]
    }

    /// No criterion given.
    pub fn is_empty(&self) -> bool {
        self.bounds().iter().all(Option::is_none)
    }

    /// Each bound finite, above 0 and within what the cab can send (its DBC range); the
    /// criterion's name and why on refusal.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        for (r, b) in RULES.iter().zip(self.bounds()) {
            let Some(b) = b else { continue };
            let top = signal(r.field).map_or(f64::INFINITY, |s| s.max) / r.to_field;
            if !(b.is_finite() && b > 0.0 && b <= top) {
                let u = if r.unit.is_empty() { String::new() } else { format!(" {}", r.unit) };
                return Err((
                    r.name,
                    format!("{} = {b}: expected above 0 and at most {}{u}", r.name, trim(top)),
                ));
            }
        }
        Ok(())
    }

    /// The criteria `s` fails, in the order of the table.
    pub fn judge(&self, s: &MoveScore) -> Vec<Failure> {
        let mut out = Vec::new();
        for (r, b) in RULES.iter().zip(self.bounds()) {
            let (Some(limit), Some(v)) = (b, field(s, r.field)) else { continue };
            let half = signal(r.field).map_or(0.0, |s| s.factor / 2.0);
            if v > limit * r.to_field + half {
                out.push(Failure { criterion: r.name, value: v / r.to_field, limit, unit: r.unit });
            }
        }
        out
    }
}

/// A session's result: pass, or the criteria failed (each once, in the table's order, then
/// [`UNFINISHED`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    /// Every criterion met by every move, and the drill finished.
    pub pass: bool,
    /// The criteria failed.
    pub failed: Vec<String>,
    /// Each failure with its move (1-based), for the summary.
    #[serde(skip)]
    pub details: Vec<(usize, Failure)>,
}

impl Verdict {
    /// The verdict of `moves` against `c`; `expected` is the number of moves the drill has
    /// (its targets) and `finished` whether every target was done, where known.
    pub fn of(c: &Criteria, moves: &[MoveScore], expected: Option<usize>, finished: Option<bool>) -> Verdict {
        let mut details = Vec::new();
        for (i, m) in moves.iter().enumerate() {
            details.extend(c.judge(m).into_iter().map(|f| (i + 1, f)));
        }
        let mut failed: Vec<String> = Vec::new();
        for r in &RULES {
            if details.iter().any(|(_, f)| f.criterion == r.name) {
                failed.push(r.name.into());
            }
        }
        if finished == Some(false) || expected.is_some_and(|n| moves.len() < n) {
            failed.push(UNFINISHED.into());
        }
        Verdict { pass: failed.is_empty(), failed, details }
    }

    /// One line: `PASS`, or `FAIL: max_landing_mps 0.31 > 0.3 m/s (move 2); …`.
    pub fn line(&self) -> String {
        if self.pass {
            return "PASS".into();
        }
        let mut parts: Vec<String> = self.details.iter().map(|(n, f)| format!("{f} (move {n})")).collect();
        if self.failed.iter().any(|f| f == UNFINISHED) {
            parts.push("the drill was not finished".into());
        }
        format!("FAIL: {}", parts.join("; "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn score(landing: f32, align: f32, attempts: u8) -> MoveScore {
        // As the cab sends it: on the DBC grid.
        let s = MoveScore {
            landing_speed: landing,
            align_error: align,
            attempts,
            cycle_time: 60.0,
            ..Default::default()
        };
        MoveScore::decode(&s.encode()).unwrap()
    }

    #[test]
    fn a_value_at_the_bound_passes_and_one_step_above_fails() {
        let c = Criteria {
            max_landing_mps: Some(0.3),
            max_align_mm: Some(30.0),
            max_attempts: Some(2),
            ..Default::default()
        };
        assert!(c.judge(&score(0.30, 0.030, 2)).is_empty(), "at the bounds, on the DBC grid");
        let f = c.judge(&score(0.31, 0.031, 3));
        let names: Vec<_> = f.iter().map(|f| f.criterion).collect();
        assert_eq!(names, ["max_landing_mps", "max_attempts", "max_align_mm"]);
        assert_eq!(f[0].to_string(), "max_landing_mps 0.31 > 0.3 m/s");
        assert_eq!(f[2].to_string(), "max_align_mm 31 > 30 mm");
        assert!(Criteria::default().judge(&score(2.0, 0.2, 15)).is_empty(), "no criterion, nothing fails");
    }

    #[test]
    fn a_session_fails_on_each_criterion_once_and_on_an_unfinished_drill() {
        let c = Criteria { max_landing_mps: Some(0.3), ..Default::default() };
        let ok = score(0.2, 0.0, 1);
        let hard = score(0.5, 0.0, 1);
        let v = Verdict::of(&c, &[ok, ok], Some(2), Some(true));
        assert!(v.pass && v.failed.is_empty() && v.line() == "PASS");
        let v = Verdict::of(&c, &[hard, hard], Some(2), Some(true));
        assert_eq!(v.failed, ["max_landing_mps"]);
        assert!(v.line().contains("(move 1)") && v.line().contains("(move 2)"), "{}", v.line());
        let v = Verdict::of(&c, &[ok], Some(2), Some(true));
        assert_eq!(v.failed, [UNFINISHED], "fewer moves than targets");
        assert!(!Verdict::of(&c, &[ok, ok], Some(2), Some(false)).pass);
    }

    #[test]
    fn bounds_outside_what_the_cab_can_send_are_refused() {
        assert!(Criteria { max_landing_mps: Some(0.3), ..Default::default() }.check().is_ok());
        for (c, name) in [
            (Criteria { max_landing_mps: Some(-1.0), ..Default::default() }, "max_landing_mps"),
            (Criteria { max_attempts: Some(16), ..Default::default() }, "max_attempts"),
            (Criteria { max_align_mm: Some(300.0), ..Default::default() }, "max_align_mm"),
            (Criteria { max_cycle_s: Some(f64::NAN), ..Default::default() }, "max_cycle_s"),
        ] {
            let (n, why) = c.check().unwrap_err();
            assert_eq!(n, name, "{why}");
            assert!(why.contains("at most"), "{why}");
        }
    }
}
