//! The drive assists of a ship-to-shore crane, each switched on by the instructor: sway
//! control and target positioning on the travel drives, soft landing on the hoist.
//!
//! They only shape motion the operator asks for: each hands the envelope a
//! `envelope::Request` per axis ([`Assists::request`]). Sway control and
//! positioning propose an acceleration for a travel drive to follow instead of its fixed
//! ramp, positioning holds an axis still under a landed load, and soft landing caps the
//! lowering speed. The envelope (`envelope`) decides what of it a drive gets: end
//! zones, interlocks, e-stop, freeze, the permit of a lever used since the last stop, and
//! the stop window once the lever is released.
//!
//! **Sway control** is state feedback on the linearised pendulum `l ψ̈ + g ψ = −ẍ`, with the
//! rope length and angles the crane's sway sensor gives (here the model's): the speed loop
//! puts its closed-loop poles at `(s + p)(s² + 2ζω₀s + ω₀²)`, ω₀ = √(g/l), which gives
//! `ẍ = −p (v − v_lever) + 2ζω₀ l (p ψ + ψ̇)`. Full state feedback, not input shaping: a ZV
//! shaper needs the lever's history over half a period (5.5 s at a 30 m rope) and only
//! prevents swing, where the feedback also damps a swing that is already there (a gust, a
//! plain-lever start) and follows the rope length as it changes. The angle is taken from
//! the load's steady deflection ψ = φ − φ̄: φ̄ is the low-passed disturbance acceleration
//! `l φ̈ + 2 l̇ φ̇ + ẍ + g φ` over g (the wind on the load), so a steady wind does not read
//! as swing and the trolley does not creep.
//!
//! **Target positioning** closes a position loop on where the load hangs when still,
//! `x + l φ̄`, with all four poles at the pendulum's frequency ω₀ (ζ 1 and 0.7):
//! `ẍ = −(ω₀² e + 3.4 ω₀ v − 2.8 g ψ)`, the error clamped so that the cruise speed is the
//! lever's. It engages when the lever is pushed towards the active target and keeps the load
//! over it, gusts or not, for as long as the lever is held; the lever back at zero ends it.
//! While the spreader stands (landed or slack) an engaged axis holds still: a lever held for
//! positioning never becomes a plain speed demand under a landed load.
//!
//! **Soft landing** caps the lowering speed at `√(v_land² + 2 a (h − 1 m))` at a height h of
//! what hangs lowest (the spreader's underside, or the carried box's) over the highest support
//! it can swing over (its footprint widened by the swing amplitude), `v_land` in the last
//! metre, less what a swing adds to the load's descent.

use crate::envelope::Request;
use crate::Limit;
use model_core::coefficients::ContactCoefficients;
use model_core::{Axes, Layout, Mechanism, Real};

/// Which assists are switched on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AssistSet {
    /// Sway control on the travel drives.
    pub sway: bool,
    /// Target positioning on the travel drives.
    pub positioning: bool,
    /// Soft landing on the hoist.
    pub soft_landing: bool,
}

impl AssistSet {
    /// Every assist on.
    pub const ALL: AssistSet = AssistSet { sway: true, positioning: true, soft_landing: true };
    /// Every assist off.
    pub const NONE: AssistSet = AssistSet { sway: false, positioning: false, soft_landing: false };

    /// The set from its flags, in the order of `protocol::ASSIST_NAMES`.
    pub const fn from_flags([sway, positioning, soft_landing]: [bool; 3]) -> AssistSet {
        AssistSet { sway, positioning, soft_landing }
    }

    /// Its flags, in the order of `protocol::ASSIST_NAMES`.
    pub const fn flags(self) -> [bool; 3] {
        [self.sway, self.positioning, self.soft_landing]
    }

    /// The set from a frame's assist-set field (`InstructorAssists`); a decoded field has no
    /// spare bit set (decoding rejects the frame).
    pub const fn from_bits(bits: u8) -> AssistSet {
        AssistSet::from_flags(protocol::assist_flags(bits))
    }

    /// Its assist-set field (`CtrlAssists`, `MoveAssists`).
    pub const fn bits(self) -> u8 {
        protocol::assist_bits(self.flags())
    }

    /// The assists on in either set.
    pub fn union(self, o: AssistSet) -> AssistSet {
        AssistSet {
            sway: self.sway || o.sway,
            positioning: self.positioning || o.positioning,
            soft_landing: self.soft_landing || o.soft_landing,
        }
    }
}

/// Touchdown speed soft landing aims for [m/s] (0.15 is the goal; the drive lags its cap).
pub const LANDING_SPEED: f32 = 0.12;
/// Height over the support from which soft landing holds [`LANDING_SPEED`] [m].
pub const LANDING_HEIGHT: f32 = 1.0;
/// Deceleration soft landing plans with above that [m/s²]: half the hoist's ramp, so the
/// ramp follows the cap.
pub const LANDING_DECEL: f32 = 0.3;
/// Pole of the speed loop [1/s]: the load reaches the lever's speed in about 3/p.
pub const SWAY_POLE: f32 = 0.5;
/// Damping ratio sway control gives the pendulum.
pub const SWAY_DAMPING: f32 = 0.7;
/// Time constant of the low-pass that finds the load's steady deflection [s].
pub const DEFLECTION_TAU: f32 = 2.0;
/// The load is still: its swing about the steady deflection, at the load, is within this
/// [m], and its swing speed within this [m/s].
pub const STILL: f32 = 0.02;
/// Lever deflection that engages positioning (and below which it disengages).
pub const ENGAGE: f32 = 0.05;
/// Update period of the assists [s] (they run in one slot of each 10 ms period).
pub const PERIOD_S: f32 = 0.01;

/// One travel axis as the sway sensor and the drive see it, at an assist update.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TravelInputs {
    /// Rope length [m].
    pub l: f32,
    /// Rope length rate [m/s].
    pub ld: f32,
    /// Lever demand −1…1, 0 while the axis may not follow its lever.
    pub lever: f32,
    /// The axis's speed limit [m/s].
    pub v_lim: f32,
    /// Trolley (or gantry) position [m].
    pub pos: f32,
    /// Its speed [m/s].
    pub speed: f32,
    /// Rope angle in this axis's direction [rad].
    pub angle: f32,
    /// Its rate [rad/s].
    pub rate: f32,
    /// Its acceleration [rad/s²], the last model step's.
    pub angle_acc: f32,
    /// The drive's acceleration [m/s²], the last model step's.
    pub drive_acc: f32,
    /// The active target's centre on this axis [m].
    pub target: Option<f32>,
    /// The load hangs on the rope (not landed, not slack).
    pub hanging: bool,
}

/// The assists of one travel axis.
#[derive(Clone, Copy, Debug)]
pub struct Travel {
    /// The load's steady deflection [rad].
    deflection: f32,
    engaged: bool,
    /// Where the load hangs when still, minus the target [m] (NaN: no target).
    error: f32,
    /// The acceleration the drive follows until the next update [m/s²]; `None`: its ramp
    /// to the lever's speed.
    accel: Option<f32>,
    /// The load's swing about its steady deflection, as an amplitude at the load [m].
    swing: f32,
    /// The pendulum's period [s] (0 while the load does not hang).
    period: f32,
}

impl Default for Travel {
    fn default() -> Self {
        Travel { deflection: 0.0, engaged: false, error: f32::NAN, accel: None, swing: 0.0, period: 0.0 }
    }
}

impl Travel {
    /// One update: the deflection estimate always, and the drive's acceleration for `set`.
    pub fn update(&mut self, set: AssistSet, i: &TravelInputs, g: f32) -> Option<f32> {
        let finite = [i.l, i.ld, i.lever, i.pos, i.speed, i.angle, i.rate, i.angle_acc, i.drive_acc]
            .iter()
            .all(|v| v.is_finite());
        if !finite || i.l <= 0.0 || i.v_lim <= 0.0 {
            // A sensor that cannot be trusted: no assist, the plain drive.
            *self = Travel::default();
            return None;
        }
        let d = i.l * i.angle_acc + 2.0 * i.ld * i.rate + i.drive_acc + g * i.angle;
        self.deflection += (d / g - self.deflection) * (PERIOD_S / DEFLECTION_TAU);
        let lever_zero = i.lever.abs() < ENGAGE;
        self.error = i.target.map_or(f32::NAN, |t| i.pos + i.l * self.deflection - t);
        if lever_zero || !set.positioning || i.target.is_none() {
            self.engaged = false;
        }
        self.accel = None;
        (self.swing, self.period) = (0.0, 0.0);
        if !i.hanging {
            return None;
        }
        let w2 = g / i.l;
        let w0 = Real::sqrt(w2);
        let psi = i.angle - self.deflection;
        let rate = i.rate / w0;
        self.swing = i.l * Real::sqrt(psi * psi + rate * rate);
        self.period = core::f32::consts::TAU / w0;
        let still = (i.l * psi).abs() < STILL && (i.l * i.rate).abs() < STILL;
        if set.positioning && i.target.is_some() {
            let e = self.error;
            if !self.engaged && !lever_zero && i.lever * e <= 0.0 {
                self.engaged = true;
            }
            if self.engaged {
                let k1 = 3.4 * w0;
                let e_max = i.lever.abs() * i.v_lim * k1 / w2;
                let e = e.limit(-e_max, e_max);
                self.accel = Some(-(w2 * e + k1 * i.speed - 2.8 * g * psi));
                return self.accel;
            }
        }
        if set.sway {
            let v_t = i.lever * i.v_lim;
            if !(v_t == 0.0 && still && i.speed.abs() < STILL) {
                let c = 2.0 * SWAY_DAMPING * w0 * i.l;
                self.accel = Some(-SWAY_POLE * (i.speed - v_t) + c * (SWAY_POLE * psi + i.rate));
            }
        }
        self.accel
    }

    /// The acceleration of the last update.
    pub fn accel(&self) -> Option<f32> {
        self.accel
    }
    /// The load's steady deflection [rad].
    pub fn deflection(&self) -> f32 {
        self.deflection
    }
    /// Positioning is driving the axis to the target (or holding it while the load stands).
    pub fn engaged(&self) -> bool {
        self.engaged
    }
    /// Positioning holds the axis still: engaged under a standing load.
    pub fn holds(&self) -> bool {
        self.engaged && self.accel.is_none()
    }
    /// Where the load hangs when still, minus the active target [m]; NaN without one.
    pub fn error(&self) -> f32 {
        self.error
    }
    /// The load's swing amplitude about its steady deflection, at the load [m].
    pub fn swing(&self) -> f32 {
        self.swing
    }
    /// The pendulum's period at the last update [s] (0: the load does not hang).
    pub fn period(&self) -> f32 {
        self.period
    }
}

/// The crane's assists as the Controller runs them: sway control and positioning on each
/// travel axis, soft landing's cap on the hoist. Each update leaves its axis's
/// `Request` for the ticks until the next one.
#[derive(Clone, Copy, Debug)]
pub struct Assists {
    /// Trolley, gantry.
    travel: [Travel; 2],
    requests: Axes<Request>,
}

impl Default for Assists {
    fn default() -> Self {
        Assists { travel: [Travel::default(); 2], requests: Axes::splat(Request::NONE) }
    }
}

impl Assists {
    /// One update of a travel axis's assists (the hoist has none: ignored).
    pub fn update_travel(&mut self, m: Mechanism, set: AssistSet, i: &TravelInputs, g: f32) {
        if let Some(t) = travel_index(m).and_then(|k| self.travel.get_mut(k)) {
            t.update(set, i, g);
            self.requests[m] = if t.holds() {
                Request { lo: 0.0, hi: 0.0, ..Request::NONE }
            } else {
                Request { accel: t.accel(), swing: t.swing(), period: t.period(), ..Request::NONE }
            };
        }
    }

    /// One update of soft landing: the cap for the height `clearance` of what hangs lowest
    /// over what is under it ([`landing_cap`], [`landing_clearance`]), less `swing_down`, the
    /// speed a swing adds to the load's descent (the touch-down speed is the load's, not the
    /// rope's; the rope stops while the swing alone comes down faster).
    pub fn update_landing(&mut self, set: AssistSet, clearance: Option<f32>, swing_down: f32) {
        let cap = if set.soft_landing {
            let extra = if swing_down > 0.0 { swing_down } else { 0.0 };
            (landing_cap(clearance) - extra).max(0.0)
        } else {
            f32::INFINITY
        };
        self.requests.hoist = Request { lo: -cap, ..Request::NONE };
    }

    /// What the assists ask of axis `m` until their next update.
    pub fn request(&self, m: Mechanism) -> &Request {
        &self.requests[m]
    }

    /// Both travel axes (trolley, gantry).
    pub fn travel_axes(&self) -> &[Travel; 2] {
        &self.travel
    }
}

fn travel_index(m: Mechanism) -> Option<usize> {
    match m {
        Mechanism::Hoist => None,
        Mechanism::Trolley => Some(0),
        Mechanism::Gantry => Some(1),
    }
}

/// Height of what hangs lowest (the spreader's underside, or the carried box's: the
/// coefficients' `bottom`) over the highest support it can swing over [m]: the footprint of
/// half extents `half` widened by the swing amplitude `swing` on each axis, looked ahead by one
/// assist period at the lowering speed `ld`. `None`: nothing under it.
pub fn landing_clearance(
    layout: &Layout<f32>,
    payload: [f32; 3],
    cc: &ContactCoefficients<f32>,
    swing: [f32; 2],
    ld: f32,
) -> Option<f32> {
    let bottom = payload[2] - cc.bottom;
    let reach = |half: f32, swing: f32| half + if swing > 0.0 { swing } else { 0.0 };
    let [hx, hy] = cc.half;
    let half = [reach(hx, swing[0]), reach(hy, swing[1])];
    let probe = layout.probe(payload[0], payload[1], half, bottom, cc.collision_margin);
    let ahead = if ld > 0.0 { ld * PERIOD_S } else { 0.0 };
    probe.support.map(|(_, top)| bottom - top - ahead)
}

/// Soft landing's cap on the lowering speed [m/s] at a height `h` of the spreader's
/// underside over the support under it [m] (`None`: nothing under it).
pub fn landing_cap(h: Option<f32>) -> f32 {
    match h {
        Some(h) if h.is_finite() => {
            let above = (h - LANDING_HEIGHT).max(0.0);
            Real::sqrt(LANDING_SPEED * LANDING_SPEED + 2.0 * LANDING_DECEL * above)
        }
        // Nothing known under the spreader, or a height that cannot be trusted: land slowly.
        Some(_) => LANDING_SPEED,
        None => f32::INFINITY,
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::vec::Vec;

    const G: f32 = 9.81;

    /// The linearised pendulum under a drive that follows the assist's acceleration within
    /// `ramp` (or ramps at `ramp` to the lever's speed without it), at 1 kHz with the
    /// assists updated every 10 ms. Returns the time series (t, x, v, φ).
    fn fly(
        set: AssistSet,
        l: f32,
        lever: impl Fn(f32) -> f32,
        target: Option<f32>,
        t_end: f32,
    ) -> Vec<[f32; 4]> {
        let (ramp, v_lim) = (0.5, 1.35);
        let mut a = Travel::default();
        let (mut x, mut v, mut phi, mut om, mut acc, mut alpha) =
            (0.0f32, 0.0f32, 0.0f32, 0.0f32, 0.0f32, 0.0f32);
        let mut out = None;
        let mut hist = Vec::new();
        let dt = 0.001;
        for k in 0..(t_end / dt) as u32 {
            let t = k as f32 * dt;
            let lv = lever(t);
            if k % 10 == 0 {
                let i = TravelInputs {
                    l,
                    ld: 0.0,
                    lever: lv,
                    v_lim,
                    pos: x,
                    speed: v,
                    angle: phi,
                    rate: om,
                    angle_acc: alpha,
                    drive_acc: acc,
                    target,
                    hanging: true,
                };
                out = a.update(set, &i, G);
            }
            let step = ramp * dt;
            let dv = match out {
                Some(ac) => (ac * dt).limit(-step, step),
                None => (lv * v_lim - v).limit(-step, step),
            };
            let vn = (v + dv).limit(-v_lim, v_lim);
            acc = (vn - v) / dt;
            v = vn;
            alpha = -(G * phi.sin() + acc * phi.cos()) / l;
            om += alpha * dt;
            phi += om * dt;
            x += v * dt;
            hist.push([t, x, v, phi]);
        }
        hist
    }

    /// Largest |φ| once the trolley has stopped (|v| < 5 mm/s from then on) after `after`.
    fn residual(h: &[[f32; 4]], after: f32) -> f32 {
        let last_moving = h.iter().rposition(|s| s[2].abs() >= 0.005).unwrap_or(0);
        assert!(h[last_moving][0] > after, "the trolley moved after the lever came back");
        assert!(last_moving + 1 < h.len(), "the trolley never stopped");
        h[last_moving + 1..].iter().map(|s| s[3].abs()).fold(0.0, f32::max)
    }

    #[test]
    fn sway_control_stops_a_full_speed_run_without_residual_swing() {
        let lever = |t: f32| if t < 20.0 { 1.0 } else { 0.0 };
        let plain = residual(&fly(AssistSet::NONE, 30.0, lever, None, 80.0), 20.0);
        let sway = residual(&fly(AssistSet { sway: true, ..AssistSet::NONE }, 30.0, lever, None, 80.0), 20.0);
        // Without it a 0.5 m/s² ramp leaves several hundredths of a radian.
        assert!(plain > 0.03, "plain {plain}");
        assert!(sway < 0.002, "sway control {sway}");
    }

    #[test]
    fn sway_control_damps_a_swing_it_did_not_cause() {
        let mut a = Travel::default();
        let set = AssistSet { sway: true, ..AssistSet::NONE };
        let i = TravelInputs { l: 30.0, v_lim: 1.35, angle: 0.05, hanging: true, ..TravelInputs::default() };
        let acc = a.update(set, &i, G).expect("a swing at standstill engages the damping");
        // The trolley moves under the load: towards +x for a load out at +x.
        assert!(acc > 0.0, "{acc}");
        // Without the assist the drive keeps its ramp.
        let mut b = Travel::default();
        assert_eq!(b.update(AssistSet::NONE, &i, G), None);
    }

    #[test]
    fn a_settled_load_at_standstill_hands_the_drive_back_to_its_ramp() {
        let mut a = Travel::default();
        let set = AssistSet { sway: true, ..AssistSet::NONE };
        let i = TravelInputs { l: 30.0, v_lim: 1.35, hanging: true, ..TravelInputs::default() };
        assert_eq!(a.update(set, &i, G), None);
        // A landed load is not swung about.
        let swinging = TravelInputs { angle: 0.05, hanging: false, ..i };
        assert_eq!(a.update(set, &swinging, G), None);
    }

    #[test]
    fn a_steady_wind_does_not_read_as_swing() {
        // The load hangs 0.01 rad out in a steady wind: l φ̈ = 0, g φ = F/m.
        let mut a = Travel::default();
        let set = AssistSet { sway: true, ..AssistSet::NONE };
        let i = TravelInputs { l: 30.0, v_lim: 1.35, angle: 0.01, hanging: true, ..TravelInputs::default() };
        for _ in 0..3000 {
            a.update(set, &i, G);
        }
        assert!((a.deflection() - 0.01).abs() < 1e-4, "{}", a.deflection());
        assert_eq!(a.update(set, &i, G), None, "no creep in a steady wind");
    }

    #[test]
    fn positioning_puts_the_load_over_the_target_and_keeps_it_there_while_the_lever_is_held() {
        let set = AssistSet { positioning: true, sway: true, ..AssistSet::NONE };
        for (l, target) in [(30.0, 30.0), (16.0, 8.0), (40.0, -3.0)] {
            let sign = if target > 0.0 { 1.0 } else { -1.0 };
            let h = fly(set, l, |_| sign, Some(target), 90.0);
            let end = h.last().unwrap();
            let load = end[1] + l * end[3].sin();
            assert!((load - target).abs() < 0.015, "l {l}: load at {load}, target {target}");
            assert!(end[2].abs() < 1e-3, "l {l}: stopped with the lever held, v {}", end[2]);
            let over = h.iter().map(|s| (s[1] + l * s[3].sin() - target) * sign).fold(f32::MIN, f32::max);
            assert!(over < 0.05, "l {l}: overshoot {over}");
        }
    }

    #[test]
    fn positioning_engages_only_with_the_lever_towards_the_target() {
        let set = AssistSet { positioning: true, ..AssistSet::NONE };
        let mut a = Travel::default();
        let away = TravelInputs {
            l: 20.0,
            v_lim: 1.35,
            lever: -1.0,
            target: Some(10.0),
            hanging: true,
            ..TravelInputs::default()
        };
        assert_eq!(a.update(set, &away, G), None, "lever away from the target: plain drive");
        assert!(!a.engaged());
        let towards = TravelInputs { lever: 1.0, ..away };
        assert!(a.update(set, &towards, G).is_some_and(|acc| acc > 0.0));
        assert!(a.engaged());
        // A load already over the target is held there, whichever way the lever is pushed.
        for lever in [1.0, -1.0] {
            let mut a = Travel::default();
            a.update(set, &TravelInputs { lever, pos: 10.0, ..away }, G);
            assert!(a.engaged(), "lever {lever} over the target");
        }
    }

    #[test]
    fn the_deflection_estimate_takes_the_rope_speed_term_into_account() {
        // A load hanging 0.01 rad out in a steady wind while the rope pays out with the
        // angle changing: l φ̈ + 2 l̇ φ̇ + g φ = g · 0.01.
        let (l, ld, rate) = (20.0, 0.5, 0.02);
        let i = TravelInputs {
            l,
            ld,
            rate,
            angle: 0.01,
            angle_acc: -2.0 * ld * rate / l,
            v_lim: 1.35,
            hanging: true,
            ..TravelInputs::default()
        };
        let mut a = Travel::default();
        for _ in 0..3000 {
            a.update(AssistSet::NONE, &i, G);
        }
        assert!((a.deflection() - 0.01).abs() < 1e-4, "{}", a.deflection());
    }

    #[test]
    fn a_set_union_has_every_assist_of_either() {
        let one = |k: usize| AssistSet { sway: k == 0, positioning: k == 1, soft_landing: k == 2 };
        for k in 0..3 {
            assert_eq!(AssistSet::NONE.union(one(k)), one(k));
            assert_eq!(one(k).union(AssistSet::NONE), one(k));
        }
        assert_eq!(one(0).union(one(1)).union(one(2)), AssistSet::ALL);
    }

    #[test]
    fn the_landing_clearance_reaches_as_far_as_the_load_swings() {
        let mut layout = Layout::empty();
        let quay = model_core::Support { x: [-50.0, 50.0], y: [-50.0, 50.0], top: 0.0, container: false };
        layout.push(quay).unwrap();
        // Beds 1.5 and 2.5 m high, their near edges 2 m beside the footprint in x, 3 m in y.
        let bed_x = model_core::Support { x: [3.0, 6.0], y: [-20.0, 20.0], top: 1.5, container: false };
        let bed_y = model_core::Support { x: [-20.0, 20.0], y: [4.0, 9.0], top: 2.5, container: false };
        layout.push(bed_x).unwrap();
        layout.push(bed_y).unwrap();
        let mut cc = model_core::Coefficients::<f32>::new(&model_core::Params::default_crane()).contact;
        (cc.bottom, cc.half, cc.collision_margin) = (2.0, [1.0, 1.0], 0.05);
        // The bottom at 8 m: over the quay only, unless the swing reaches a bed.
        let p = [0.0, 0.0, 10.0];
        let h = |swing: [f32; 2], ld: f32| landing_clearance(&layout, p, &cc, swing, ld);
        assert_eq!(h([0.0, 0.0], 0.0), Some(8.0));
        assert_eq!(h([1.9, 0.0], 0.0), Some(8.0), "1.9 m of swing does not reach x = 3");
        assert_eq!(h([2.1, 0.0], 0.0), Some(6.5), "2.1 m does: the bed at 1.5 m");
        assert_eq!(h([0.0, 2.9], 0.0), Some(8.0));
        assert_eq!(h([0.0, 3.1], 0.0), Some(5.5), "in y: the bed at 2.5 m");
        assert_eq!(h([2.1, 3.1], 0.0), Some(5.5), "the highest in reach");
        assert_eq!(h([-5.0, -5.0], 0.0), Some(8.0), "no amplitude is no reach");
        // Looked ahead by one assist period at the lowering speed (not when hoisting).
        assert!((h([0.0, 0.0], 2.0).unwrap() - (8.0 - 2.0 * PERIOD_S)).abs() < 1e-6);
        assert_eq!(h([0.0, 0.0], -2.0), Some(8.0));
        assert_eq!(landing_clearance(&Layout::empty(), p, &cc, [0.0, 0.0], 0.0), None);
    }

    #[test]
    fn soft_landing_cap_is_the_landing_speed_in_the_last_metre() {
        assert_eq!(landing_cap(Some(0.5)), LANDING_SPEED);
        assert_eq!(landing_cap(Some(LANDING_HEIGHT)), LANDING_SPEED);
        let at_9 = landing_cap(Some(9.0));
        assert!((at_9 - (LANDING_SPEED * LANDING_SPEED + 2.0 * LANDING_DECEL * 8.0).sqrt()).abs() < 1e-6);
        assert_eq!(landing_cap(None), f32::INFINITY);
        assert_eq!(landing_cap(Some(f32::NAN)), LANDING_SPEED);
        assert_eq!(landing_cap(Some(f32::INFINITY)), LANDING_SPEED);
    }

    /// Rope lengths the pole tests check: a short, the paper's and a long rope.
    const ROPES: [f32; 3] = [12.0, 30.0, 45.0];

    /// A load at rest on the linearised pendulum with its angle displaced: the angular
    /// acceleration that goes with it, so the disturbance (and the deflection) stays 0.
    fn at(
        l: f32,
        lever: f32,
        pos: f32,
        speed: f32,
        angle: f32,
        rate: f32,
        target: Option<f32>,
    ) -> TravelInputs {
        TravelInputs {
            l,
            lever,
            v_lim: 1.35,
            pos,
            speed,
            angle,
            rate,
            angle_acc: -G * angle / l,
            target,
            hanging: true,
            ..TravelInputs::default()
        }
    }

    /// The gains of a law: its acceleration's change per unit of each state from `base`.
    fn gains(set: AssistSet, base: TravelInputs, perturb: [fn(&mut TravelInputs, f32); 4]) -> [f64; 4] {
        let a0 = Travel::default().update(set, &base, G).expect("the law acts at the base state");
        perturb.map(|f| {
            let mut i = base;
            let h = 1e-2;
            f(&mut i, h);
            i.angle_acc = -G * i.angle / i.l;
            let a = Travel::default().update(set, &i, G).expect("the law acts");
            f64::from(a - a0) / f64::from(h)
        })
    }

    /// Characteristic polynomial of `a` (Faddeev–LeVerrier), highest power first.
    fn char_poly<const N: usize>(a: [[f64; N]; N]) -> Vec<f64> {
        let mut c = std::vec![1.0];
        let mut m = [[0.0; N]; N];
        for k in 1..=N {
            // M_k = A M_{k-1} + c_{k-1} I
            let mut n = [[0.0; N]; N];
            for r in 0..N {
                for col in 0..N {
                    n[r][col] = (0..N).map(|j| a[r][j] * m[j][col]).sum::<f64>()
                        + if r == col { c[k - 1] } else { 0.0 };
                }
            }
            m = n;
            let am_trace: f64 = (0..N).map(|r| (0..N).map(|j| a[r][j] * m[j][r]).sum::<f64>()).sum();
            c.push(-am_trace / k as f64);
        }
        c
    }

    fn assert_poly(got: &[f64], want: &[f64], what: &str) {
        for (k, (g, w)) in got.iter().zip(want).enumerate() {
            assert!(
                (g - w).abs() <= 1e-3 * w.abs(),
                "{what}: s^{} coefficient {g}, design {w}",
                got.len() - 1 - k
            );
        }
    }

    const POS: fn(&mut TravelInputs, f32) = |i, h| i.pos += h;
    const SPEED: fn(&mut TravelInputs, f32) = |i, h| i.speed += h;
    const ANGLE: fn(&mut TravelInputs, f32) = |i, h| i.angle += h;
    const RATE: fn(&mut TravelInputs, f32) = |i, h| i.rate += h;

    #[test]
    fn sway_control_puts_the_poles_of_trolley_and_pendulum_where_the_design_says() {
        // ẋ = v, v̇ = a(v, ψ, ψ̇), l ψ̈ + g ψ = −a: poles (s + p)(s² + 2ζω₀s + ω₀²).
        let set = AssistSet { sway: true, ..AssistSet::NONE };
        for l in ROPES {
            let k = gains(set, at(l, 0.0, 0.0, 0.5, 0.0, 0.0, None), [SPEED, ANGLE, RATE, POS]);
            assert_eq!(k[3], 0.0, "l {l}: sway control does not look at the position");
            let (l, g) = (f64::from(l), f64::from(G));
            let a = [[k[0], k[1], k[2]], [0.0, 0.0, 1.0], [-k[0] / l, -(g + k[1]) / l, -k[2] / l]];
            let (w0, p, z) = ((g / l).sqrt(), f64::from(SWAY_POLE), f64::from(SWAY_DAMPING));
            let want = [1.0, p + 2.0 * z * w0, w0 * w0 + 2.0 * z * w0 * p, p * w0 * w0];
            assert_poly(&char_poly(a), &want, &std::format!("sway control, l {l}"));
        }
    }

    #[test]
    fn positioning_puts_all_four_poles_at_the_pendulum_frequency() {
        // (s² + 2ω₀s + ω₀²)(s² + 1.4ω₀s + ω₀²), on x, v, ψ, ψ̇ with the target at 0.
        let set = AssistSet { positioning: true, ..AssistSet::NONE };
        for l in ROPES {
            let base = at(l, 1.0, -1.0, 0.0, 0.0, 0.0, Some(0.0));
            let k = gains(set, base, [POS, SPEED, ANGLE, RATE]);
            let (l, g) = (f64::from(l), f64::from(G));
            let a = [
                [0.0, 1.0, 0.0, 0.0],
                [k[0], k[1], k[2], k[3]],
                [0.0, 0.0, 0.0, 1.0],
                [-k[0] / l, -k[1] / l, -(g + k[2]) / l, -k[3] / l],
            ];
            let w0 = (g / l).sqrt();
            let want = [1.0, 3.4 * w0, 4.8 * w0 * w0, 3.4 * w0.powi(3), w0.powi(4)];
            assert_poly(&char_poly(a), &want, &std::format!("positioning, l {l}"));
        }
    }

    #[test]
    fn the_travel_speed_the_assists_settle_on_is_the_levers() {
        let sway = AssistSet { sway: true, ..AssistSet::NONE };
        let positioning = AssistSet { positioning: true, ..AssistSet::NONE };
        for lever in [1.0, 0.4] {
            let v = lever * 1.35;
            // Sway control: no swing, at the lever's speed, nothing more to do.
            let a = Travel::default().update(sway, &at(30.0, lever, 0.0, v, 0.0, 0.0, None), G);
            assert!(a.is_some_and(|a| a.abs() < 1e-6), "sway control at lever {lever}: {a:?}");
            // Positioning far from the target cruises at the lever's speed: the error is clamped.
            for far in [-50.0, -500.0] {
                let i = at(30.0, lever, far, v, 0.0, 0.0, Some(0.0));
                let a = Travel::default().update(positioning, &i, G).expect("engaged");
                assert!(a.abs() < 1e-5, "positioning at lever {lever}, {far} m off: {a}");
                let slower = TravelInputs { speed: 0.9 * v, ..i };
                let a = Travel::default().update(positioning, &slower, G).expect("engaged");
                assert!(a > 0.01, "below the lever's speed positioning speeds up: {a}");
            }
        }
    }

    #[test]
    fn the_deflection_estimate_is_a_2_s_first_order_filter() {
        // A steady 0.01 rad deflection from rest: after one time constant of 100 Hz updates
        // the estimate has 1 − (1 − T/τ)^200 of it.
        let i = TravelInputs { l: 30.0, v_lim: 1.35, angle: 0.01, hanging: true, ..TravelInputs::default() };
        let mut a = Travel::default();
        let n = (DEFLECTION_TAU / PERIOD_S) as i32;
        for _ in 0..n {
            a.update(AssistSet::NONE, &i, G);
        }
        let want = 0.01 * (1.0 - (1.0 - PERIOD_S / DEFLECTION_TAU).powi(n));
        assert!((a.deflection() - want).abs() < 1e-6, "{} after τ, want {want}", a.deflection());
        // The error positioning closes its loop on is where the load hangs when still.
        let t = TravelInputs { pos: 5.0, target: Some(2.0), ..i };
        a.update(AssistSet::NONE, &t, G);
        let want = 5.0 + 30.0 * a.deflection() - 2.0;
        assert!((a.error() - want).abs() < 1e-5, "error {} want {want}", a.error());
    }

    #[test]
    fn positioning_disengages_with_the_lever_at_zero_the_assist_off_or_no_target() {
        let set = AssistSet { positioning: true, ..AssistSet::NONE };
        let engaged = || {
            let mut a = Travel::default();
            // Exactly the engaging deflection engages.
            a.update(set, &at(20.0, ENGAGE, -3.0, 0.0, 0.0, 0.0, Some(0.0)), G);
            assert!(a.engaged());
            a
        };
        let i = at(20.0, 1.0, -3.0, 0.0, 0.0, 0.0, Some(0.0));
        let mut a = engaged();
        a.update(set, &TravelInputs { lever: 0.0, ..i }, G);
        assert!(!a.engaged(), "lever at zero");
        let mut a = engaged();
        assert_eq!(a.update(AssistSet::NONE, &i, G), None);
        assert!(!a.engaged(), "positioning switched off");
        let mut a = engaged();
        a.update(set, &TravelInputs { target: None, ..i }, G);
        assert!(!a.engaged(), "no target");
        // Sway control alone never engages positioning, target or not.
        let sway = AssistSet { sway: true, ..AssistSet::NONE };
        let mut a = Travel::default();
        let acc = a.update(sway, &i, G);
        assert!(!a.engaged());
        assert_eq!(acc, Travel::default().update(sway, &TravelInputs { target: None, ..i }, G));
    }

    #[test]
    fn an_engaged_axis_under_a_standing_load_holds_still() {
        let set = AssistSet { positioning: true, ..AssistSet::NONE };
        let mut a = Travel::default();
        let i = at(20.0, 1.0, -3.0, 0.0, 0.0, 0.0, Some(0.0));
        let acc = a.update(set, &i, G);
        assert!(acc.is_some() && a.accel() == acc, "the last update's acceleration: {:?}", a.accel());
        assert!(!a.holds(), "a hanging load is flown to the target");
        assert_eq!(a.update(set, &TravelInputs { hanging: false, ..i }, G), None);
        assert!(a.engaged() && a.holds(), "landed: the axis holds");
        assert_eq!(a.accel(), None);
    }

    #[test]
    fn the_swing_amplitude_and_period_are_the_pendulums() {
        // ψ = A sin ωt: at the extreme ψ = A, ψ̇ = 0; through the middle ψ = 0, ψ̇ = Aω.
        let (l, amp) = (25.0f32, 0.04f32);
        let w0 = (G / l).sqrt();
        let set = AssistSet::NONE;
        for (angle, rate) in [(amp, 0.0), (0.0, amp * w0), (-amp * 0.6, amp * w0 * 0.8)] {
            let mut a = Travel::default();
            a.update(set, &at(l, 0.0, 0.0, 0.0, angle, rate, None), G);
            assert!((a.swing() - l * amp).abs() < 1e-4, "ψ {angle} ψ̇ {rate}: {}", a.swing());
            assert!((a.period() - core::f32::consts::TAU / w0).abs() < 1e-4, "{}", a.period());
        }
        let mut a = Travel::default();
        a.update(set, &TravelInputs { hanging: false, ..at(l, 0.0, 0.0, 0.0, amp, 0.0, None) }, G);
        assert_eq!((a.swing(), a.period()), (0.0, 0.0), "a standing load does not swing");
    }

    #[test]
    fn the_requests_are_what_each_update_left() {
        let mut a = Assists::default();
        for m in [Mechanism::Hoist, Mechanism::Trolley, Mechanism::Gantry] {
            assert_eq!(*a.request(m), Request::NONE, "nothing asked before the first update");
        }
        // A swinging load with sway control: the acceleration and the swing it sees.
        let sway = AssistSet { sway: true, ..AssistSet::NONE };
        let i = at(25.0, 0.0, 0.0, 0.0, 0.04, 0.0, None);
        a.update_travel(Mechanism::Gantry, sway, &i, G);
        let g = a.travel_axes()[1];
        let r = *a.request(Mechanism::Gantry);
        assert_eq!((r.accel, r.swing, r.period), (g.accel(), g.swing(), g.period()));
        assert!(r.accel.is_some() && r.swing > 0.9 && r.period > 9.0, "{r:?}");
        assert_eq!((r.lo, r.hi), (f32::NEG_INFINITY, f32::INFINITY));
        assert_eq!(*a.request(Mechanism::Trolley), Request::NONE, "the other axis untouched");
        // Positioning engaged under a standing load: the axis held at zero both ways.
        let pos = AssistSet { positioning: true, ..AssistSet::NONE };
        let i = at(20.0, -1.0, 3.0, 0.0, 0.0, 0.0, Some(0.0));
        a.update_travel(Mechanism::Trolley, pos, &i, G);
        a.update_travel(Mechanism::Trolley, pos, &TravelInputs { hanging: false, ..i }, G);
        let r = *a.request(Mechanism::Trolley);
        assert_eq!((r.lo, r.hi, r.accel), (0.0, 0.0, None), "held");
        // Soft landing caps lowering only while on and lowering.
        let soft = AssistSet { soft_landing: true, ..AssistSet::NONE };
        a.update_landing(soft, Some(0.5), 0.0);
        assert_eq!(a.request(Mechanism::Hoist).lo, -LANDING_SPEED);
        a.update_landing(soft, Some(0.5), -0.3);
        assert_eq!(a.request(Mechanism::Hoist).lo, -LANDING_SPEED, "a swing coming up adds nothing");
        a.update_landing(soft, Some(0.5), 0.05);
        assert!((a.request(Mechanism::Hoist).lo + (LANDING_SPEED - 0.05)).abs() < 1e-6, "less the swing");
        a.update_landing(soft, Some(0.5), 1.0);
        assert_eq!(a.request(Mechanism::Hoist).lo, 0.0, "the rope stops, never hoists");
        a.update_landing(soft, Some(0.5), f32::NAN);
        assert_eq!(a.request(Mechanism::Hoist).lo, -LANDING_SPEED, "no number adds nothing");
        a.update_landing(AssistSet::NONE, Some(0.5), 0.0);
        assert_eq!(a.request(Mechanism::Hoist).lo, f32::NEG_INFINITY, "off");
    }

    #[test]
    fn bad_sensor_values_give_the_plain_drive() {
        let mut a = Travel::default();
        let set = AssistSet::ALL;
        let i =
            TravelInputs { l: 30.0, v_lim: 1.35, angle: f32::NAN, hanging: true, ..TravelInputs::default() };
        assert_eq!(a.update(set, &i, G), None);
        let zero_rope = TravelInputs { l: 0.0, angle: 0.01, ..i };
        assert_eq!(a.update(set, &zero_rope, G), None);
        // A swing that would engage the damping, on an axis without a speed limit.
        let no_speed = TravelInputs { v_lim: 0.0, angle: 0.05, ..i };
        assert_eq!(a.update(set, &no_speed, G), None);
    }
}
