//! Scoring of the trainee's moves: one [`MoveScore`] per pick or place.
//!
//! The [`Controller`](crate::Controller) feeds a [`Scorer`] one [`ScoreSample`] every 10 ms;
//! [`Scorer::update`] returns the score of a move on the sample that completes it, and
//! [`MoveScore::to_msg`] / [`MoveScore::encode`] turn it into the DBC's `MoveScore` frame
//! (0x130).
//!
//! # Moves
//! A move ends on an edge of `locked`: rising = a **pick** (the empty spreader landed on a box
//! and locked it), falling = a **place** (the box was set down and unlocked). The next move
//! starts on that same tick. The first move starts at the first sample fed after
//! [`Scorer::new`] or [`Scorer::reset`]; that first sample only establishes the previous
//! `landed`/`locked`/`collision` levels, so it is never an edge itself (a spreader resting on
//! the ground at power-on is not a touchdown).
//!
//! # Metrics (per move, from its start sample exclusive to its end sample inclusive)
//! | metric | definition |
//! |---|---|
//! | cycle time | `t` at the end − `t` at the start, never negative |
//! | max swing | max of \|`swing`\| over the samples with `landed == false` |
//! | touchdown | a rising edge of `landed`; its speed is \|`payload_vz`\| of the last airborne (`landed == false`) sample before it |
//! | landing speed | the largest touchdown speed of the move (0 without a touchdown), so `hard_landing` ⇔ `landing_speed >` the threshold |
//! | hard landing | some touchdown of the move faster than [`ScoreParams::hard_landing_speed`] (strictly greater; default 0.5 m/s) |
//! | residual swing | \|`swing`\| on the sample of the move's last touchdown (0 without a touchdown) |
//! | alignment error | Euclidean norm of `align_err` on the end sample (the lock/unlock tick); `None` if there is no target then |
//! | attempts | touchdowns in the move (1 = a clean landing, 0 = none seen) |
//! | collisions | rising edges of `collision` in the move (the frame saturates at 7) |
//! | assists | each assist on at some sample of the move |
//!
//! Within one sample the order is: airborne metrics, touchdown, collision, end of move; so a
//! touchdown or a collision on the lock tick belongs to the move that ends there.
//!
//! # Non-finite inputs
//! A NaN or infinite `t`, `swing`, `payload_vz` or `align_err` component is ignored for that
//! sample (the booleans still count) and the sample is counted in
//! [`Scorer::nonfinite_samples`] (saturating). In detail: a non-finite `t` leaves the clock at the last
//! finite time; a non-finite `swing` does not enter the max swing, and a touchdown on such
//! a sample takes the last finite swing before it (0 if none yet); a non-finite `payload_vz`
//! does not replace the last airborne speed (a touchdown with no finite airborne speed since
//! the previous landing has speed 0 and cannot be hard); a non-finite `align_err` on the end
//! sample gives `align_error: None`. No metric can become NaN or infinite.
//! All counters saturate; nothing panics.

use crate::assists::AssistSet;
use crate::Limit;
use protocol::{CanMessage, Frame, MoveKind};

/// Default hard-landing threshold [m/s] (the DBC's comment on `MoveLandingSpeed`).
pub const HARD_LANDING_SPEED: f32 = 0.5;

/// One tick's inputs to the [`Scorer`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ScoreSample {
    /// Seconds since power-on.
    pub t: f32,
    /// Payload (spreader, with or without a box) resting on a support.
    pub landed: bool,
    /// Twistlocks locked: a container hangs on the spreader.
    pub locked: bool,
    /// Rope angle from vertical [rad].
    pub swing: f32,
    /// Payload vertical velocity [m/s], negative = down.
    pub payload_vz: f32,
    /// Spreader centre − active target centre (x, y) [m]; `None` if there is no target.
    pub align_err: Option<[f32; 2]>,
    /// Side collision with a stack or obstacle present this tick.
    pub collision: bool,
    /// The assists switched on.
    pub assists: AssistSet,
}

/// Scoring parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScoreParams {
    /// A touchdown strictly faster than this [m/s] is a hard landing.
    pub hard_landing_speed: f32,
}

impl Default for ScoreParams {
    fn default() -> Self {
        ScoreParams { hard_landing_speed: HARD_LANDING_SPEED }
    }
}

/// The score of one completed move (see the module table for each definition).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MoveScore {
    /// Pick (lock) or place (unlock).
    pub kind: MoveKind,
    /// Time the move started [s since power-on].
    pub t_start: f32,
    /// Time the move ended (the lock/unlock tick) [s since power-on].
    pub t_end: f32,
    /// `t_end − t_start` \[s\], ≥ 0.
    pub cycle_time: f32,
    /// Largest |swing| while airborne \[rad\].
    pub max_swing: f32,
    /// |swing| at the last touchdown \[rad\]; 0 without a touchdown.
    pub residual_swing: f32,
    /// Largest touchdown speed [m/s]; 0 without a touchdown.
    pub landing_speed: f32,
    /// Some touchdown was faster than the hard-landing threshold.
    pub hard_landing: bool,
    /// |spreader − target| at the end \[m\]; `None` if there was no target (or it was not finite).
    pub align_error: Option<f32>,
    /// Touchdowns in the move.
    pub attempts: u32,
    /// Collisions (rising edges) in the move.
    pub collisions: u32,
    /// The assists that were on at any sample of the move.
    pub assists: AssistSet,
}

impl MoveScore {
    /// The protocol message, every value saturated to its DBC range (never wrapped).
    /// `align_error: None` is sent as the range's maximum (0.255 m): "not aligned to a target"
    /// must not read as a perfect landing.
    pub fn to_msg(&self) -> protocol::MoveScore {
        let sat = |field: &str, v: f32| {
            let (lo, hi) = signal_range(field);
            // Our values are finite; a NaN here would still not leave the range.
            if v.is_nan() {
                lo
            } else {
                v.limit(lo, hi)
            }
        };
        let count = |field: &str, n: u32| {
            let (_, hi) = signal_range(field);
            // hi is a small integer from the DBC (15); the `as` conversion saturates.
            let hi = hi as u32;
            n.min(hi).min(u32::from(u8::MAX)) as u8
        };
        protocol::MoveScore {
            cycle_time: sat("cycle_time", self.cycle_time),
            max_swing: sat("max_swing", self.max_swing),
            residual_swing: sat("residual_swing", self.residual_swing),
            landing_speed: sat("landing_speed", self.landing_speed),
            align_error: sat("align_error", self.align_error.unwrap_or(f32::INFINITY)),
            attempts: count("attempts", self.attempts),
            collisions: count("collisions", self.collisions),
            kind: self.kind,
            hard_landing: self.hard_landing,
            assists: self.assists.bits(),
        }
    }

    /// The `MoveScore` CAN frame ([`to_msg`](Self::to_msg), encoded).
    pub fn encode(&self) -> Frame {
        self.to_msg().encode()
    }
}

/// Physical range of a `MoveScore` signal from the DBC tables (by Rust field name).
fn signal_range(field: &str) -> (f32, f32) {
    protocol::MoveScore::SIGNALS
        .iter()
        .find(|s| s.field == field)
        .map_or((0.0, f32::MAX), |s| (s.min as f32, s.max as f32))
}

/// Accumulators of the move in progress.
#[derive(Clone, Copy, Debug, Default)]
struct Acc {
    t_start: f32,
    max_swing: f32,
    residual_swing: f32,
    landing_speed: f32,
    hard_landing: bool,
    attempts: u32,
    collisions: u32,
    assists: AssistSet,
}

/// Levels of the previous sample and the values carried between samples.
#[derive(Clone, Copy, Debug)]
struct Prev {
    landed: bool,
    locked: bool,
    collision: bool,
    /// Last finite time.
    t: f32,
    /// Last finite |swing| (any sample).
    swing: f32,
    /// |payload_vz| of the last airborne sample with a finite value since the last landing.
    airborne_speed: Option<f32>,
}

/// Per-move scorer; feed it at a fixed rate with [`update`](Self::update).
#[derive(Clone, Copy, Debug)]
pub struct Scorer {
    params: ScoreParams,
    acc: Acc,
    prev: Option<Prev>,
    nonfinite: u32,
}

impl Default for Scorer {
    fn default() -> Self {
        Self::new(ScoreParams::default())
    }
}

impl Scorer {
    /// A scorer; a non-finite or negative threshold is replaced by [`HARD_LANDING_SPEED`].
    pub fn new(params: ScoreParams) -> Self {
        let h = params.hard_landing_speed;
        let params = ScoreParams {
            hard_landing_speed: if h.is_finite() && h >= 0.0 { h } else { HARD_LANDING_SPEED },
        };
        Scorer { params, acc: Acc::default(), prev: None, nonfinite: 0 }
    }

    /// The parameters in use.
    #[cfg(test)]
    pub fn params(&self) -> ScoreParams {
        self.params
    }

    /// Forgets the move in progress; the next sample starts a new move (and sets the levels).
    /// The non-finite sample count is kept.
    #[cfg(test)]
    pub fn reset(&mut self) {
        self.acc = Acc::default();
        self.prev = None;
    }

    /// Samples with at least one non-finite value since [`new`](Self::new) (saturating).
    #[cfg(test)]
    pub fn nonfinite_samples(&self) -> u32 {
        self.nonfinite
    }

    /// Start time of the move in progress; `None` before the first sample.
    #[cfg(test)]
    pub fn move_start(&self) -> Option<f32> {
        self.prev.map(|_| self.acc.t_start)
    }

    /// Touchdowns so far in the move in progress.
    #[cfg(test)]
    pub fn attempts_so_far(&self) -> u32 {
        self.acc.attempts
    }

    /// One tick. Returns the score of the move that ends on this sample, if one does.
    pub fn update(&mut self, s: &ScoreSample) -> Option<MoveScore> {
        let v = Valid::of(s);
        if !(v.t && v.swing && v.vz && v.align.is_some()) {
            self.nonfinite = self.nonfinite.saturating_add(1);
        }
        let swing = s.swing.abs();
        let Some(mut p) = self.prev else {
            self.start(s, &v, swing);
            return None;
        };
        if v.t {
            p.t = s.t;
        }
        if v.swing {
            p.swing = swing;
        }
        self.accumulate(&mut p, s, &v, swing);
        let out =
            if s.locked != p.locked { Some(self.finish(&p, s.locked, v.align.flatten())) } else { None };
        p.landed = s.landed;
        p.locked = s.locked;
        p.collision = s.collision;
        self.prev = Some(p);
        out
    }

    /// The first sample: levels only, the first move starts here.
    fn start(&mut self, s: &ScoreSample, v: &Valid, swing: f32) {
        let t = if v.t { s.t } else { 0.0 };
        self.acc = Acc { t_start: t, assists: s.assists, ..Acc::default() };
        if !s.landed && v.swing {
            self.acc.max_swing = swing;
        }
        self.prev = Some(Prev {
            landed: s.landed,
            locked: s.locked,
            collision: s.collision,
            t,
            swing: if v.swing { swing } else { 0.0 },
            airborne_speed: if !s.landed && v.vz { Some(s.payload_vz.abs()) } else { None },
        });
    }

    /// Airborne metrics, touchdowns and collisions of the move in progress.
    fn accumulate(&mut self, p: &mut Prev, s: &ScoreSample, v: &Valid, swing: f32) {
        let a = &mut self.acc;
        a.assists = a.assists.union(s.assists);
        if !s.landed {
            if v.swing && swing > a.max_swing {
                a.max_swing = swing;
            }
            if v.vz {
                p.airborne_speed = Some(s.payload_vz.abs());
            }
        }
        if s.landed && !p.landed {
            a.attempts = a.attempts.saturating_add(1);
            let speed = p.airborne_speed.unwrap_or(0.0);
            if speed > a.landing_speed {
                a.landing_speed = speed;
            }
            if speed > self.params.hard_landing_speed {
                a.hard_landing = true;
            }
            a.residual_swing = p.swing;
            p.airborne_speed = None;
        }
        if s.collision && !p.collision {
            a.collisions = a.collisions.saturating_add(1);
        }
    }

    /// The score of the move that ends now (a lock ends a pick, an unlock a place); the next
    /// move starts.
    fn finish(&mut self, p: &Prev, locked: bool, align_error: Option<f32>) -> MoveScore {
        let a = &mut self.acc;
        let cycle = p.t - a.t_start;
        let score = MoveScore {
            kind: if locked { MoveKind::Pick } else { MoveKind::Place },
            t_start: a.t_start,
            t_end: p.t,
            cycle_time: if cycle > 0.0 { cycle } else { 0.0 },
            max_swing: a.max_swing,
            residual_swing: a.residual_swing,
            landing_speed: a.landing_speed,
            hard_landing: a.hard_landing,
            align_error,
            attempts: a.attempts,
            collisions: a.collisions,
            assists: a.assists,
        };
        *a = Acc { t_start: p.t, ..Acc::default() };
        score
    }
}

/// Which of a sample's values are finite; `align` is `None` for a non-finite error and
/// `Some(None)` for no target.
struct Valid {
    t: bool,
    swing: bool,
    vz: bool,
    align: Option<Option<f32>>,
}

impl Valid {
    fn of(s: &ScoreSample) -> Self {
        let align = match s.align_err {
            Some([x, y]) if x.is_finite() && y.is_finite() => {
                Some(Some(model_core::Real::sqrt(x * x + y * y)))
            }
            Some(_) => None,
            None => Some(None),
        };
        Valid { t: s.t.is_finite(), swing: s.swing.is_finite(), vz: s.payload_vz.is_finite(), align }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    extern crate std;
    use std::vec::Vec;

    const DT: f32 = 0.001;

    /// Builds sample streams phase by phase at 1 ms.
    struct Stream {
        t: f32,
        k: u32,
        locked: bool,
        align: Option<[f32; 2]>,
        out: Vec<ScoreSample>,
    }

    impl Stream {
        fn new() -> Self {
            Stream { t: 0.0, k: 0, locked: false, align: Some([0.02, 0.0]), out: Vec::new() }
        }
        /// `n` samples with the given levels; swing and vz per sample index within the phase.
        fn phase(
            &mut self,
            n: u32,
            landed: bool,
            swing: impl Fn(u32) -> f32,
            vz: impl Fn(u32) -> f32,
        ) -> &mut Self {
            for i in 0..n {
                self.t = self.k as f32 * DT;
                self.out.push(ScoreSample {
                    t: self.t,
                    landed,
                    locked: self.locked,
                    swing: swing(i),
                    payload_vz: vz(i),
                    align_err: self.align,
                    collision: false,
                    assists: AssistSet::NONE,
                });
                self.k += 1;
            }
            self
        }
        fn air(&mut self, n: u32, swing: f32, vz: f32) -> &mut Self {
            self.phase(n, false, move |_| swing, move |_| vz)
        }
        fn ground(&mut self, n: u32, swing: f32) -> &mut Self {
            self.phase(n, true, move |_| swing, |_| 0.0)
        }
        fn lock(&mut self, on: bool) -> &mut Self {
            self.locked = on;
            self.ground(1, 0.0)
        }
        fn run(&self, sc: &mut Scorer) -> Vec<MoveScore> {
            self.out.iter().filter_map(|s| sc.update(s)).collect()
        }
    }

    fn close(a: f32, b: f32) -> bool {
        (a - b).abs() < 1e-4
    }

    /// Power-on hanging, swing up to 0.05 rad in travel, down at 0.3 m/s, touchdown with
    /// 0.01 rad, settle, lock after 3 s in total.
    fn clean_pick_stream() -> Stream {
        let mut s = Stream::new();
        s.phase(2000, false, |i| 0.05 * (i as f32 / 2000.0), |_| -0.1)
            .air(999, 0.01, -0.3)
            .ground(500, 0.004)
            .lock(true);
        s
    }

    #[test]
    fn clean_pick() {
        let mut sc = Scorer::default();
        let m = clean_pick_stream().run(&mut sc);
        assert_eq!(m.len(), 1);
        let m = m[0];
        assert_eq!(m.kind, MoveKind::Pick);
        assert!(close(m.t_start, 0.0) && close(m.t_end, 3.499), "{m:?}");
        assert!(close(m.cycle_time, 3.499), "{}", m.cycle_time);
        assert!(close(m.max_swing, 0.05 * 1999.0 / 2000.0), "{}", m.max_swing);
        assert!(close(m.landing_speed, 0.3), "{}", m.landing_speed);
        assert!(!m.hard_landing);
        // Swing on the touchdown sample (0.004), not the airborne one before it.
        assert!(close(m.residual_swing, 0.004), "{}", m.residual_swing);
        assert!(close(m.align_error.unwrap(), 0.02));
        assert_eq!((m.attempts, m.collisions), (1, 0));
        assert_eq!(sc.nonfinite_samples(), 0);
    }

    #[test]
    fn pick_then_place_the_next_move_starts_at_the_lock() {
        let mut s = clean_pick_stream();
        // Lift off (still locked), travel swinging 0.08, set down at 0.2 m/s, unlock.
        s.ground(100, 0.0).air(4000, 0.08, -0.2).ground(200, 0.02);
        s.align = Some([0.03, -0.04]);
        s.lock(false);
        let mut sc = Scorer::default();
        let m = s.run(&mut sc);
        assert_eq!(m.len(), 2);
        let (pick, place) = (m[0], m[1]);
        assert_eq!(place.kind, MoveKind::Place);
        assert_eq!(place.t_start, pick.t_end);
        assert!(close(place.cycle_time, 0.001 * (100.0 + 4000.0 + 200.0 + 1.0)), "{}", place.cycle_time);
        assert!(close(place.max_swing, 0.08));
        assert!(close(place.landing_speed, 0.2));
        assert!(close(place.residual_swing, 0.02));
        assert!(close(place.align_error.unwrap(), 0.05), "Euclidean of (0.03, -0.04)");
        assert_eq!(place.attempts, 1);
    }

    #[test]
    fn re_landing_counts_attempts_and_takes_the_last_touchdown() {
        let mut s = Stream::new();
        s.air(1000, 0.06, -0.4)
            .ground(50, 0.03) // first touchdown: misaligned, 0.4 m/s
            .air(300, 0.02, 0.1) // lifted off again
            .air(300, 0.015, -0.1)
            .ground(300, 0.005) // second touchdown, 0.1 m/s
            .lock(true);
        let m = s.run(&mut Scorer::default());
        assert_eq!(m.len(), 1);
        let m = m[0];
        assert_eq!(m.attempts, 2);
        assert!(close(m.residual_swing, 0.005), "last touchdown: {}", m.residual_swing);
        assert!(close(m.landing_speed, 0.4), "fastest touchdown: {}", m.landing_speed);
        assert!(!m.hard_landing);
        assert!(close(m.max_swing, 0.06));
    }

    #[test]
    fn hard_landing_on_any_touchdown_above_the_threshold() {
        let mut s = Stream::new();
        s.air(1000, 0.01, -0.8).ground(100, 0.0).air(200, 0.0, -0.1).ground(100, 0.0).lock(true);
        let m = s.run(&mut Scorer::default())[0];
        assert!(m.hard_landing);
        assert!(close(m.landing_speed, 0.8));
        assert_eq!(m.attempts, 2);

        // Exactly at the threshold is not hard; a lower threshold makes it hard.
        let mut s = Stream::new();
        s.air(100, 0.0, -0.5).ground(10, 0.0).lock(true);
        assert!(!s.run(&mut Scorer::default())[0].hard_landing);
        let mut sc = Scorer::new(ScoreParams { hard_landing_speed: 0.4 });
        assert!(s.run(&mut sc)[0].hard_landing);
        // A NaN threshold falls back to the default.
        assert_eq!(
            Scorer::new(ScoreParams { hard_landing_speed: f32::NAN }).params(),
            ScoreParams::default()
        );
    }

    #[test]
    fn landing_speed_is_the_last_airborne_sample() {
        // Decelerating descent: the touchdown speed is that of the last airborne sample.
        let mut s = Stream::new();
        s.phase(1000, false, |_| 0.0, |i| -1.0 + 0.0009 * i as f32).ground(10, 0.0).lock(true);
        let m = s.run(&mut Scorer::default())[0];
        assert!(close(m.landing_speed, 1.0 - 0.0009 * 999.0), "{}", m.landing_speed);
        // |vz|: an upward speed at touchdown counts the same.
        let mut s = Stream::new();
        s.air(10, 0.0, 0.7).ground(10, 0.0).lock(true);
        assert!(close(s.run(&mut Scorer::default())[0].landing_speed, 0.7));
    }

    #[test]
    fn collisions_are_rising_edges() {
        let mut s = Stream::new();
        s.air(1000, 0.02, -0.1);
        // Two contacts, the first lasting 50 ticks: 2 collisions, not 51.
        for (k, smp) in s.out.iter_mut().enumerate() {
            smp.collision = (100..150).contains(&k) || (700..701).contains(&k);
        }
        s.ground(10, 0.0).lock(true);
        let m = s.run(&mut Scorer::default())[0];
        assert_eq!(m.collisions, 2);
        assert_eq!(m.attempts, 1);
    }

    #[test]
    fn first_sample_sets_levels_only() {
        // Power-on landed, locked and in collision: no touchdown, no move end, no collision.
        let mut sc = Scorer::default();
        let s0 = ScoreSample { landed: true, locked: true, collision: true, ..Default::default() };
        assert_eq!(sc.update(&s0), None);
        assert_eq!(sc.move_start(), Some(0.0));
        let s1 = ScoreSample { t: 0.001, locked: false, landed: true, ..s0 };
        let m = sc.update(&s1).unwrap();
        assert_eq!(m.kind, MoveKind::Place);
        assert_eq!((m.attempts, m.collisions), (0, 0));
        assert_eq!((m.landing_speed, m.residual_swing, m.max_swing), (0.0, 0.0, 0.0));
        assert_eq!(m.align_error, None);
    }

    #[test]
    fn nan_and_inf_are_ignored_and_counted() {
        let mut s = clean_pick_stream();
        let n = s.out.len();
        // NaN swing mid-travel, inf swing on the touchdown sample, NaN vz on the last airborne
        // sample, NaN time somewhere, inf speed while airborne early on.
        s.out[500].swing = f32::NAN;
        s.out[600].payload_vz = f32::INFINITY;
        s.out[1500].t = f32::NAN;
        s.out[2998].payload_vz = f32::NAN;
        s.out[2999].swing = f32::INFINITY;
        let mut sc = Scorer::default();
        let m = s.run(&mut sc);
        assert_eq!(sc.nonfinite_samples(), 5);
        let m = m[0];
        assert!(close(m.cycle_time, 0.001 * (n as f32 - 1.0)));
        assert!(close(m.max_swing, 0.05 * 1999.0 / 2000.0));
        // vz of sample 2997 (the last finite airborne one).
        assert!(close(m.landing_speed, 0.3));
        // Touchdown swing not finite: the last finite swing (0.01).
        assert!(close(m.residual_swing, 0.01), "{}", m.residual_swing);
        assert_eq!(m.attempts, 1);
        for v in [m.cycle_time, m.max_swing, m.landing_speed, m.residual_swing] {
            assert!(v.is_finite());
        }

        // NaN alignment on the lock tick: no alignment error; NaN time on the lock tick:
        // the last finite time.
        let mut s = clean_pick_stream();
        let last = s.out.len() - 1;
        s.out[last].align_err = Some([f32::NAN, 0.0]);
        s.out[last].t = f32::NAN;
        let m = s.run(&mut Scorer::default())[0];
        assert_eq!(m.align_error, None);
        assert!(close(m.t_end, 3.498));

        // Only-NaN descent: the touchdown has speed 0 and is not hard.
        let mut s = Stream::new();
        s.air(100, f32::NAN, f32::NAN).ground(10, 0.0).lock(true);
        let m = s.run(&mut Scorer::default())[0];
        assert_eq!((m.landing_speed, m.hard_landing, m.attempts, m.max_swing), (0.0, false, 1, 0.0));
    }

    #[test]
    fn time_going_backwards_gives_zero_cycle_time() {
        let mut sc = Scorer::default();
        sc.update(&ScoreSample { t: 5.0, ..Default::default() });
        let m = sc.update(&ScoreSample { t: 4.0, locked: true, ..Default::default() }).unwrap();
        assert_eq!(m.cycle_time, 0.0);
    }

    #[test]
    fn a_move_reports_every_assist_that_was_on_during_it() {
        let mut sc = Scorer::default();
        let sway = AssistSet { sway: true, ..AssistSet::NONE };
        sc.update(&ScoreSample { t: 1.0, ..Default::default() });
        sc.update(&ScoreSample { t: 1.1, assists: sway, ..Default::default() });
        sc.update(&ScoreSample { t: 1.2, ..Default::default() });
        let m = sc.update(&ScoreSample { t: 1.3, locked: true, landed: true, ..Default::default() });
        assert_eq!(m.map(|m| m.assists), Some(sway), "on for one sample of the move");
        let m = sc.update(&ScoreSample { t: 1.4, locked: false, landed: true, ..Default::default() });
        assert_eq!(m.map(|m| m.assists), Some(AssistSet::NONE), "the next move starts without");
    }

    #[test]
    fn reset_starts_a_new_move() {
        let mut sc = Scorer::default();
        sc.update(&ScoreSample { t: 1.0, ..Default::default() });
        sc.update(&ScoreSample { t: 1.1, landed: true, ..Default::default() });
        assert_eq!(sc.attempts_so_far(), 1);
        sc.reset();
        assert_eq!(sc.move_start(), None);
        sc.update(&ScoreSample { t: 2.0, landed: true, ..Default::default() });
        assert_eq!((sc.attempts_so_far(), sc.move_start()), (0, Some(2.0)));
    }

    #[test]
    fn frame_saturates_to_the_dbc_ranges() {
        let m = MoveScore {
            kind: MoveKind::Place,
            t_start: 0.0,
            t_end: 1000.0,
            cycle_time: 1000.0,
            max_swing: 3.0,
            residual_swing: 0.5,
            landing_speed: 9.0,
            hard_landing: true,
            align_error: None,
            attempts: 20, // 20 = 0b10100: wrapping to 4 bits would give 4
            collisions: 300,
            assists: AssistSet { sway: true, positioning: false, soft_landing: true },
        };
        let msg = m.to_msg();
        assert!(!msg.encode_checked().1.any(), "to_msg already in range");
        let d = protocol::MoveScore::decode(&m.encode()).unwrap();
        assert!(close(d.cycle_time, 655.35), "{}", d.cycle_time);
        assert!(close(d.max_swing, 0.511));
        assert!(close(d.residual_swing, 0.1022));
        assert!(close(d.landing_speed, 2.55));
        assert!(close(d.align_error, 0.255), "None is sent as the maximum");
        assert_eq!((d.attempts, d.collisions), (15, 7));
        assert_eq!((d.kind, d.hard_landing), (MoveKind::Place, true));
        assert_eq!(
            AssistSet::from_bits(d.assists),
            AssistSet { sway: true, positioning: false, soft_landing: true }
        );

        // In range: round trip within half a resolution step.
        let m = MoveScore {
            kind: MoveKind::Pick,
            cycle_time: 42.37,
            max_swing: 0.051,
            residual_swing: 0.0124,
            landing_speed: 0.31,
            hard_landing: false,
            align_error: Some(0.012),
            attempts: 2,
            collisions: 1,
            ..m
        };
        let d = protocol::MoveScore::decode(&m.encode()).unwrap();
        assert!((d.cycle_time - 42.37).abs() <= 0.005 + 1e-4);
        assert!((d.max_swing - 0.051).abs() <= 0.0005 + 1e-6);
        assert!((d.residual_swing - 0.0124).abs() <= 0.0001 + 1e-6);
        assert!((d.landing_speed - 0.31).abs() <= 0.005 + 1e-6);
        assert!((d.align_error - 0.012).abs() <= 0.0005 + 1e-6);
        assert_eq!((d.attempts, d.collisions, d.kind, d.hard_landing), (2, 1, MoveKind::Pick, false));
        assert_eq!(m.encode().id, 0x130);
    }
}
