//! The one safety envelope every motion demand passes, applied last in the tick.
//!
//! Whatever asks for motion — the operator's lever after the interlocks, sway control,
//! positioning, soft landing, a future assist — reaches a drive only as a [`Bounded`]
//! command, and only [`Envelope::bound`] makes one. An assist hands in a [`Request`]: it may
//! narrow the speed band and propose an acceleration for the reference to follow; it can
//! never widen what the envelope allows. The envelope, per axis and every tick:
//!
//! - **end zones by position**, in both directions and whatever the demand: the band of
//!   speeds allowed is the slowdown speed in a slowdown zone and zero at or past a stop point
//!   ([`crate::zones`]), so an assist (which the drive follows only inside the band, ramping
//!   back into it at the axis's ramp) stops where the plain drive stops and never reaches a
//!   final limit;
//! - **who may move**: an axis the interlocks hold (zero interlock, permission, faults),
//!   an emergency or a freeze gets no assist, and after any of them no assist acts on the
//!   axis until its lever has been used again ([`Request`] acceleration only with the
//!   *permit*, set by the lever out of zero);
//! - **with the lever at zero** an assist may only finish the stop: from the moment the
//!   lever is released it acts within a [`StopWindow`] — never faster than the axis was
//!   going; ahead no further than a robust swing-free stop runs (the plain stopping point
//!   plus v·T/2, the run of a ZVD-shaped stop, T the swing period) plus half the load's swing
//!   amplitude, behind no further than half that amplitude; and for at most the plain
//!   stopping time plus one period T (a ZVD stop's duration). Then, or as soon as no assist
//!   acts with the lever at zero, the permit ends and the drive ramps down and sets its brake
//!   on the plain schedule;
//! - the brake sequence, the ramp and ±v_max stay the drive's ([`crate::drives`]).

use crate::limits::Axis;
use crate::zones::{self, Zone};
use crate::{Limit, TICKS_PER_S};
use model_core::{Axes, Mechanism, Real};

/// Lever deflection that counts as the operator using the lever (an assist's permit).
pub const LEVER_USED: f32 = crate::assists::ENGAGE;

/// What an assist asks of one axis for a tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Request {
    /// An acceleration for the speed reference to follow [m/s²], instead of the ramp to the
    /// lever's target.
    pub accel: Option<f32>,
    /// The narrowest speed the assist allows [m/s], ≤ 0 (soft landing's lowering cap).
    pub lo: f32,
    /// The highest speed the assist allows [m/s], ≥ 0 (positioning holds with 0 and 0).
    pub hi: f32,
    /// The load's swing about its steady deflection, as an amplitude at the load [m].
    pub swing: f32,
    /// The pendulum's period [s].
    pub period: f32,
}

impl Request {
    /// No assist.
    pub const NONE: Request =
        Request { accel: None, lo: f32::NEG_INFINITY, hi: f32::INFINITY, swing: 0.0, period: 0.0 };
}

/// One axis as the envelope sees it this tick (speeds in the drive's positive sense).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    /// Coordinate [m] (the hoist's is the rope length).
    pub pos: f32,
    /// `+1` where a positive speed increases the coordinate, `-1` for the hoist.
    pub sense: f32,
    /// Measured mechanism speed [m/s].
    pub speed: f32,
    /// The drive's ramped reference [m/s].
    pub v_ref: f32,
    /// The operator's lever, −1…1.
    pub lever: f32,
    /// The lever's speed target after the interlocks [m/s] (0 where the axis may not follow).
    pub target: f32,
    /// The axis follows its lever (armed by the zero interlock, motion permitted).
    pub follow: bool,
    /// The drives hold their state (instructor freeze).
    pub frozen: bool,
    /// Drop the brake now (e-stop, latched fault).
    pub emergency: bool,
    /// n0 offset that holds the present load at zero speed [rpm].
    pub hold_rpm: f32,
}

/// A drive's command for one tick, after the envelope. Only [`Envelope::bound`] makes one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounded {
    target: f32,
    lo: f32,
    hi: f32,
    accel: Option<f32>,
    speed: f32,
    hold_rpm: f32,
    emergency: bool,
}

impl Bounded {
    /// The lever's speed target within the band [m/s].
    pub fn target(&self) -> f32 {
        self.target
    }
    /// The band of reference speeds allowed (lo ≤ 0 ≤ hi) [m/s].
    pub fn band(&self) -> (f32, f32) {
        (self.lo, self.hi)
    }
    /// The acceleration the reference follows instead of its ramp to the target [m/s²].
    pub fn accel(&self) -> Option<f32> {
        self.accel
    }
    /// Measured speed [m/s].
    pub fn speed(&self) -> f32 {
        self.speed
    }
    /// The load-holding n0 offset [rpm].
    pub fn hold_rpm(&self) -> f32 {
        self.hold_rpm
    }
    /// Drop the brake now.
    pub fn emergency(&self) -> bool {
        self.emergency
    }

    /// A lever-only command with an open band, for the drive's own unit tests.
    #[cfg(test)]
    pub(crate) fn lever(target: f32, speed: f32, hold_rpm: f32, emergency: bool) -> Bounded {
        let (lo, hi) = (f32::NEG_INFINITY, f32::INFINITY);
        Bounded { target, lo, hi, accel: None, speed, hold_rpm, emergency }
    }
    /// The same with an assist's acceleration, for the drive's own unit tests.
    #[cfg(test)]
    pub(crate) fn with_accel(self, accel: f32, lo: f32, hi: f32) -> Bounded {
        Bounded { accel: Some(accel), lo, hi, ..self }
    }
}

/// The result for one axis: its command and the zone of the lever's direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limited {
    /// The drive's command.
    pub cmd: Bounded,
    /// The zone the lever's demand is in (for the alarms and the bus).
    pub zone: Zone,
    /// The position is beyond a final limit.
    pub beyond_final: bool,
}

/// Where an assist may still take an axis after the lever was released, in the drive's
/// positive sense of the coordinate (`pos · sense`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StopWindow {
    /// Lowest coordinate [m].
    pub lo: f32,
    /// Highest coordinate [m].
    pub hi: f32,
    /// Largest speed [m/s]: the speed at the release.
    pub v_cap: f32,
    /// Ticks the assist may still act.
    pub ticks_left: u32,
}

impl StopWindow {
    /// The window from the state at the release: reference `v` at coordinate `q` (both in
    /// the positive sense), the axis's ramp, the swing the assist sees.
    pub fn at_release(q: f32, v: f32, ramp: f32, r: &Request) -> StopWindow {
        let ramp = ramp.max(1e-3);
        let period = if r.period.is_finite() { r.period.limit(0.0, 60.0) } else { 0.0 };
        let half = if r.swing.is_finite() { 0.5 * r.swing.limit(0.0, 10.0) } else { 0.0 };
        let plain = q + v * v.abs() / (2.0 * ramp);
        let ahead = v.abs() * period * 0.5 + half;
        let (lo, hi) = if v > 0.0 {
            (q - half, plain + ahead)
        } else if v < 0.0 {
            (plain - ahead, q + half)
        } else {
            (q - half, q + half)
        };
        let secs = v.abs() / ramp + period;
        StopWindow { lo, hi, v_cap: v.abs(), ticks_left: (secs * TICKS_PER_S as f32) as u32 }
    }

    /// The speed band inside the window at coordinate `q`: at most the release speed, and
    /// no faster towards an edge than the ramp can stop from before it.
    fn band(&self, q: f32, ramp: f32) -> (f32, f32) {
        let room_hi = (self.hi - q).max(0.0);
        let room_lo = (q - self.lo).max(0.0);
        let hi = Real::sqrt(2.0 * ramp * room_hi).min(self.v_cap);
        let lo = -Real::sqrt(2.0 * ramp * room_lo).min(self.v_cap);
        (lo, hi)
    }
}

/// One axis's state in the envelope.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct AxisState {
    /// The lever has been used since the last stop, reset or freeze: an assist may act.
    permit: bool,
    /// The lever is at zero and an assist finishes the stop in this window.
    window: Option<StopWindow>,
}

/// The envelope's per-axis state.
#[derive(Clone, Copy, Debug, Default)]
pub struct Envelope {
    axes: Axes<AxisState>,
}

impl Envelope {
    /// No permits: every assist waits for its lever.
    pub fn new() -> Self {
        Envelope::default()
    }

    /// The command of axis `m` (limits `a`) this tick.
    pub fn bound(&mut self, m: Mechanism, a: &Axis, x: &Motion, r: &Request) -> Limited {
        // The ends by position, both ways: a zero demand is limited by the distance left too.
        let ends = zones::band(a, x.pos, x.sense);
        let demand = ends.limit(x.target);
        let (mut lo, mut hi) = (ends.lo, ends.hi);
        // Compares, not min/max (the M4F has no float min): a request only narrows, and
        // one that is no number narrows to a stop.
        if r.hi < hi || r.hi.is_nan() {
            hi = r.hi.max(0.0);
        }
        if r.lo > lo || r.lo.is_nan() {
            lo = r.lo.min(0.0);
        }
        let s = &mut self.axes[m];
        let stopped = !x.follow || x.frozen || x.emergency;
        let used = !stopped && (x.lever >= LEVER_USED || x.lever <= -LEVER_USED);
        let acc = r.accel.filter(|v| v.is_finite());
        let mut accel = None;
        if stopped {
            *s = AxisState::default();
        } else if used {
            (s.permit, s.window) = (true, None);
            accel = acc;
        } else if let (true, Some(acc)) = (s.permit, acc) {
            let q = x.pos * x.sense;
            let w = s.window.get_or_insert_with(|| StopWindow::at_release(q, x.v_ref, a.ramp, r));
            if w.ticks_left == 0 {
                *s = AxisState::default();
            } else {
                w.ticks_left -= 1;
                let (wlo, whi) = w.band(q, a.ramp);
                (lo, hi) = (lo.max(wlo), hi.min(whi));
                accel = Some(acc);
            }
        } else {
            // No assist acting with the lever at zero: the stop is the plain drive's.
            *s = AxisState::default();
        }
        let target = if demand.target > hi {
            hi
        } else if demand.target < lo {
            lo
        } else {
            demand.target
        };
        let cmd =
            Bounded { target, lo, hi, accel, speed: x.speed, hold_rpm: x.hold_rpm, emergency: x.emergency };
        Limited { cmd, zone: demand.zone, beyond_final: demand.beyond_final }
    }

    /// An assist may act on axis `m` (its lever was used since the last stop).
    pub fn permit(&self, m: Mechanism) -> bool {
        self.axes[m].permit
    }
    /// The stop window of axis `m`, while an assist finishes a stop with the lever at zero.
    pub fn window(&self, m: Mechanism) -> Option<StopWindow> {
        self.axes[m].window
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::limits::Limits;

    fn swing(swing: f32, period: f32) -> Request {
        Request { swing, period, ..Request::NONE }
    }

    #[test]
    fn the_stop_window_is_the_zvd_run_plus_half_the_swing() {
        // 1 m/s at 10 m, ramp 0.5 m/s²: plain stop at 11 m in 2 s; T = 8 s, swing 2 m.
        let w = StopWindow::at_release(10.0, 1.0, 0.5, &swing(2.0, 8.0));
        assert_eq!(w, StopWindow { lo: 9.0, hi: 16.0, v_cap: 1.0, ticks_left: 10_000 });
        let w = StopWindow::at_release(10.0, -1.0, 0.5, &swing(2.0, 8.0));
        assert_eq!(w, StopWindow { lo: 4.0, hi: 11.0, v_cap: 1.0, ticks_left: 10_000 });
        let w = StopWindow::at_release(10.0, 0.0, 0.5, &swing(2.0, 8.0));
        assert_eq!(w, StopWindow { lo: 9.0, hi: 11.0, v_cap: 0.0, ticks_left: 8_000 });
        // Half the ramp: the plain stop at 12 m in 4 s (v²/2a, not v²·2a, which 0.5 hides).
        let w = StopWindow::at_release(10.0, 1.0, 0.25, &swing(2.0, 8.0));
        assert_eq!(w, StopWindow { lo: 9.0, hi: 17.0, v_cap: 1.0, ticks_left: 12_000 });
        // What the assist reports is bounded: no number, a negative or a huge swing or period.
        let w = StopWindow::at_release(10.0, 1.0, 0.5, &swing(f32::NAN, f32::INFINITY));
        assert_eq!(w, StopWindow { lo: 10.0, hi: 11.0, v_cap: 1.0, ticks_left: 2_000 });
        let w = StopWindow::at_release(10.0, 1.0, 0.5, &swing(-3.0, -4.0));
        assert_eq!((w.lo, w.hi, w.ticks_left), (10.0, 11.0, 2_000));
        let w = StopWindow::at_release(0.0, 0.0, 0.5, &swing(100.0, 1000.0));
        assert_eq!((w.lo, w.hi, w.ticks_left), (-5.0, 5.0, 60_000));
        // A ramp of zero would be an infinite stop: a tiny one is used instead.
        let w = StopWindow::at_release(0.0, 0.01, 0.0, &Request::NONE);
        assert!(w.hi.is_finite() && (9_999..=10_000).contains(&w.ticks_left), "{w:?}");
    }

    #[test]
    fn inside_the_window_the_speed_is_what_the_ramp_can_stop_from() {
        let w = StopWindow { lo: 4.0, hi: 16.0, v_cap: 1.0, ticks_left: 1 };
        // 0.25 m before the upper edge at 0.5 m/s²: √(2·0.5·0.25) = 0.5; the lower edge far.
        assert_eq!(w.band(15.75, 0.5), (-1.0, 0.5));
        assert!((w.band(4.16, 0.5).0 + 0.4).abs() < 1e-5);
        assert_eq!(w.band(10.0, 0.5), (-1.0, 1.0), "the release speed caps it");
        assert_eq!(w.band(17.0, 0.5), (-1.0, 0.0), "past the edge: only back");
        assert_eq!(w.band(3.0, 0.5), (0.0, 1.0));
    }

    fn motion(lever: f32, follow: bool) -> Motion {
        Motion {
            pos: 20.0,
            sense: 1.0,
            speed: 0.5,
            v_ref: 0.5,
            lever,
            target: lever * 1.35,
            follow,
            frozen: false,
            emergency: false,
            hold_rpm: 0.0,
        }
    }

    const T: Mechanism = Mechanism::Trolley;

    #[test]
    fn a_request_only_narrows_the_band() {
        let a = Limits::default().trolley;
        let mut e = Envelope::new();
        let x = motion(1.0, true);
        let b = e.bound(T, &a, &x, &Request { hi: 0.3, lo: -0.2, ..Request::NONE }).cmd;
        assert_eq!((b.band(), b.target()), ((-0.2, 0.3), 0.3));
        // The lever the other way: its target is held to the band's other edge.
        let back = e.bound(T, &a, &motion(-1.0, true), &Request { hi: 0.3, lo: -0.2, ..Request::NONE }).cmd;
        assert_eq!((back.band(), back.target()), ((-0.2, 0.3), -0.2));
        let b = e.bound(T, &a, &x, &Request::NONE).cmd;
        assert_eq!(b.band(), (f32::NEG_INFINITY, f32::INFINITY), "free travel: the drive's own v_max");
        let b = e.bound(T, &a, &x, &Request { hi: 5.0, lo: -5.0, ..Request::NONE }).cmd;
        assert_eq!(b.band(), (-5.0, 5.0));
        let b = e.bound(T, &a, &x, &Request { hi: -1.0, lo: 1.0, ..Request::NONE }).cmd;
        assert_eq!(b.band(), (0.0, 0.0), "a band past zero is a stop, not a push");
        let b = e.bound(T, &a, &x, &Request { hi: f32::NAN, lo: f32::NAN, ..Request::NONE }).cmd;
        assert_eq!((b.band(), b.target()), ((0.0, 0.0), 0.0), "no number narrows to a stop");
        // In the slowdown zone both bounds apply.
        let near = Motion { pos: a.stop_hi - 1.0, ..x };
        let b = e.bound(T, &a, &near, &Request { hi: 0.1, ..Request::NONE }).cmd;
        assert_eq!(b.band().1, 0.1);
        let b = e.bound(T, &a, &near, &Request::NONE);
        assert_eq!(
            (b.cmd.band().1, b.cmd.target(), b.zone),
            (a.slowdown_speed, a.slowdown_speed, Zone::Slowdown)
        );
        let beyond = e.bound(T, &a, &Motion { pos: a.final_hi + 0.1, ..x }, &Request::NONE);
        assert!(beyond.beyond_final && beyond.cmd.target() == 0.0 && beyond.zone == Zone::Final);
    }

    #[test]
    fn the_permit_takes_the_lever_at_its_threshold_and_ends_with_any_stop() {
        let a = Limits::default().trolley;
        let acc = Request { accel: Some(0.2), ..Request::NONE };
        for lever in [LEVER_USED, -LEVER_USED] {
            let mut e = Envelope::new();
            assert_eq!(e.bound(T, &a, &motion(lever, true), &acc).cmd.accel(), Some(0.2), "lever {lever}");
            assert!(e.permit(T));
        }
        let mut e = Envelope::new();
        let below = LEVER_USED * 0.99;
        assert_eq!(e.bound(T, &a, &motion(below, true), &acc).cmd.accel(), None);
        assert!(!e.permit(T), "below the threshold the lever was not used");
        // Each stop on its own ends the permit.
        let stops: [fn(Motion) -> Motion; 3] = [
            |m| Motion { follow: false, ..m },
            |m| Motion { frozen: true, ..m },
            |m| Motion { emergency: true, ..m },
        ];
        for stop in stops {
            let mut e = Envelope::new();
            e.bound(T, &a, &motion(1.0, true), &acc);
            let stopped = stop(motion(1.0, true));
            assert_eq!(e.bound(T, &a, &stopped, &acc).cmd.accel(), None);
            assert!(!e.permit(T) && e.window(T).is_none());
            assert_eq!(
                e.bound(T, &a, &motion(0.0, true), &acc).cmd.accel(),
                None,
                "not with the lever at zero"
            );
        }
        // A non-finite acceleration is no assist.
        let mut e = Envelope::new();
        let nan = Request { accel: Some(f32::NAN), ..Request::NONE };
        assert_eq!(e.bound(T, &a, &motion(1.0, true), &nan).cmd.accel(), None);
    }

    #[test]
    fn released_the_assist_acts_inside_its_window_for_its_time_then_never_again() {
        let a = Limits::default().trolley;
        let acc = Request { accel: Some(0.1), swing: 0.4, period: 0.5, ..Request::NONE };
        let mut e = Envelope::new();
        e.bound(T, &a, &motion(1.0, true), &acc);
        // The release at 20 m and 0.5 m/s: plain stop 0.25 m on, + 0.5·0.5/2 + 0.2 ahead.
        let r = e.bound(T, &a, &motion(0.0, true), &acc);
        let w = e.window(T).expect("a window");
        let near = |x: f32, want: f32| (x - want).abs() < 1e-5;
        assert!(near(w.lo, 19.8) && near(w.hi, 20.575) && w.v_cap == 0.5, "{w:?}");
        let ticks = w.ticks_left;
        assert_eq!(ticks, 1_500 - 1, "1 s of ramp and half a second of period, this tick used");
        assert_eq!(r.cmd.accel(), Some(0.1));
        // Towards the lower edge 0.2 m away at 0.5 m/s²: √0.2; towards the upper: the cap.
        let (lo, hi) = r.cmd.band();
        assert!(near(lo, -Real::sqrt(2.0 * a.ramp * 0.2)) && hi == 0.5, "{lo} {hi}");
        for _ in 0..ticks {
            assert_eq!(e.bound(T, &a, &motion(0.0, true), &acc).cmd.accel(), Some(0.1));
        }
        assert_eq!(e.bound(T, &a, &motion(0.0, true), &acc).cmd.accel(), None, "its time is up");
        assert!(!e.permit(T));
        assert_eq!(e.bound(T, &a, &motion(0.0, true), &acc).cmd.accel(), None, "and stays up");
        // The assist letting go ends it too.
        let mut e = Envelope::new();
        e.bound(T, &a, &motion(1.0, true), &acc);
        e.bound(T, &a, &motion(0.0, true), &acc);
        e.bound(T, &a, &motion(0.0, true), &Request::NONE);
        assert_eq!(e.bound(T, &a, &motion(0.0, true), &acc).cmd.accel(), None, "let go: over");
    }
}
