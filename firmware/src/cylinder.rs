//! The seat cylinder: a cue stage (the seam for the washout) and the command stage
//! that owns the safety limits: stroke, velocity and acceleration limiting, homing and the
//! return to neutral at low speed, enable handshake, and the e-stop enable cut.

use crate::limits::CylinderLimits;
use crate::Limit;
use crate::TICK_S;
use model_core::Real;
use protocol::fault;

/// What a cue sees of the crane each tick.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct CueInput {
    /// Rope tension \[N\].
    pub tension: f32,
    /// Accelerations (ẍ, ÿ, l̈, φ̈, θ̈) from the model.
    pub acc: [f32; 5],
    /// Trolley and gantry speeds [m/s].
    pub speed: [f32; 2],
    /// Trolley x and gantry y \[m\].
    pub pos: [f32; 2],
    /// Cab vertical acceleration from model-core's vibration model [m/s², + up].
    pub cab_acc: f32,
}

/// A motion cue: turns the crane's motion into a cylinder position target [m from neutral].
/// The command stage limits whatever it returns.
pub trait Cue {
    /// One tick.
    fn target(&mut self, input: &CueInput) -> f32;
    /// The cue acceleration it is rendering [m/s²] (for the bus).
    fn cue_acc(&self) -> f32 {
        0.0
    }
    /// Forget any state (called when the cylinder leaves active service).
    fn reset(&mut self) {}
}

/// A position command limited in speed and acceleration that never overshoots its target.
///
/// Each tick it picks the fastest speed from which it can still stop exactly at the target
/// with decrements of `a·dt` per tick, the last step a fraction of one: from speed
/// (n + f)·a·dt (n whole, 0 ≤ f < 1) the steps n + f, n − 1 + f, …, f cover
/// a·dt²·((n + 1)f + n(n + 1)/2), so the next tick's choice is one decrement less and the last
/// step lands on the target. A target within the stroke is therefore never passed, and the
/// command stays within the stroke without clipping (to rounding).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Limiter {
    /// Position \[m\].
    pub pos: f32,
    /// Velocity [m/s].
    pub vel: f32,
}

impl Limiter {
    /// One tick towards `target` with speed limit `v_max` and acceleration limit `a_max`.
    pub fn step(&mut self, target: f32, v_max: f32, a_max: f32) -> f32 {
        let dt = TICK_S;
        let dv = a_max * dt;
        let e = target - self.pos;
        let steps = e.abs() / (dv * dt);
        // n: the most whole decrements with n(n + 1)/2 ≤ steps; f the fraction left over.
        let n = ((Real::sqrt(1.0 + 8.0 * steps) - 1.0) * 0.5) as u32 as f32;
        let f = ((steps - 0.5 * n * (n + 1.0)) / (n + 1.0)).limit(0.0, 1.0);
        let v_stop = dv * (n + f);
        let v_des = v_stop.min(v_max).copysign(e);
        self.vel += (v_des - self.vel).limit(-dv, dv);
        self.pos += self.vel * dt;
        self.pos
    }
}

/// Service state of the cylinder.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum CylMode {
    /// Enable off; the command follows the measured position (bumpless re-enable).
    #[default]
    Disabled,
    /// Enabled, moving to neutral at the neutral speed before the cue takes over.
    Homing,
    /// Rendering the cue.
    Active,
    /// Returning to neutral at the neutral speed (then disabled if shutting down).
    ToNeutral,
}

/// Inputs of one tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CylInputs {
    /// Cue target \[m\].
    pub target: f32,
    /// Measured position \[m\].
    pub feedback: f32,
    /// Servo drive ready.
    pub ready: bool,
    /// End switch hit.
    pub end_switch: bool,
    /// E-stop loop open (raw, undebounced: the enable cut does not wait).
    pub estop_open: bool,
    /// Go to neutral and disable (latched fault, safe state).
    pub shutdown: bool,
    /// Go to neutral and hold there enabled (host lost, frozen, not running).
    pub hold_neutral: bool,
    /// A reset was accepted: an enable cut by the e-stop may come back.
    pub reset: bool,
    /// The operator's control-on key (debounced): the seat is not enabled and homed before it.
    pub key: bool,
}

/// Outputs of one tick.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct CylOutputs {
    /// Position command [m].
    pub cmd: f32,
    /// Enable output.
    pub enable: bool,
    /// Faults detected this tick (`protocol::fault` bits).
    pub faults: u16,
}

/// The command stage.
#[derive(Clone, Copy, Debug)]
pub struct Cylinder {
    lim: CylinderLimits,
    cmd: Limiter,
    mode: CylMode,
    homed: bool,
    follow_run: u32,
    /// The e-stop loop opened since the last reset: the enable stays cut.
    estop_cut: bool,
    /// Servo ready was seen (its loss is then a fault).
    was_ready: bool,
}

/// Feedback within this of the full stroke reads as a rail, not a position [m].
pub const RAIL_MARGIN: f32 = 0.001;

impl Cylinder {
    /// Disabled, not homed.
    pub fn new(lim: CylinderLimits) -> Self {
        Cylinder {
            lim,
            cmd: Limiter::default(),
            mode: CylMode::Disabled,
            homed: false,
            follow_run: 0,
            estop_cut: false,
            was_ready: false,
        }
    }

    /// The faults of this tick: end switch, servo ready, feedback lost or implausible,
    /// following error.
    fn check(&mut self, i: &CylInputs, fb_ok: bool, fb: f32) -> u16 {
        let l = self.lim;
        let mut faults = 0;
        if i.end_switch {
            faults |= fault::CYL_END_SWITCH;
        }
        let enabled = self.mode != CylMode::Disabled;
        if enabled && !fb_ok {
            faults |= fault::CYL_FOLLOWING;
        }
        if enabled && fb_ok && (self.cmd.pos - fb).abs() > l.following_error {
            self.follow_run = self.follow_run.saturating_add(1);
            if self.follow_run >= l.following_ticks {
                faults |= fault::CYL_FOLLOWING;
            }
        } else {
            self.follow_run = 0;
        }

        // Ready lost after it was seen is a servo fault, enabled or not (an enabled
        // cylinder has seen it: it is enabled only on a ready drive).
        if self.was_ready && !i.ready {
            faults |= fault::SERVO;
        }
        self.was_ready = i.ready;
        // A feedback at a rail (a broken wire reads 0 V) or beyond the stroke is not a
        // position: the seat is not enabled on it.
        let plausible = fb_ok && i.feedback.abs() < l.full_stroke - RAIL_MARGIN;
        if !enabled && i.ready && !plausible {
            faults |= fault::SERVO;
        }
        faults
    }

    /// One tick.
    pub fn step(&mut self, i: &CylInputs) -> CylOutputs {
        let l = self.lim;
        let fb_ok = i.feedback.is_finite();
        let fb = if fb_ok { i.feedback.limit(-l.full_stroke, l.full_stroke) } else { self.cmd.pos };
        let faults = self.check(i, fb_ok, fb);
        let enabled = self.mode != CylMode::Disabled;
        if i.reset {
            self.estop_cut = false;
        }
        self.estop_cut |= i.estop_open;
        // A following error (a jam) disables at once with the command on the feedback, so
        // nothing jumps when the jam releases.
        let following = faults & fault::CYL_FOLLOWING != 0;
        if self.estop_cut || following || (enabled && (!i.ready || !fb_ok)) {
            // Enable cut at once; the command follows the cylinder as it settles.
            self.disable(fb);
            return CylOutputs { cmd: self.cmd.pos, enable: false, faults };
        }
        let shutdown = i.shutdown || faults != 0;
        let target = if i.target.is_finite() { i.target.limit(-l.stroke, l.stroke) } else { 0.0 };
        self.mode = match self.mode {
            CylMode::Disabled if i.ready && !shutdown && i.key => {
                self.cmd = Limiter { pos: fb, vel: 0.0 };
                CylMode::Homing
            }
            CylMode::Disabled => {
                self.disable(fb);
                CylMode::Disabled
            }
            CylMode::Homing if shutdown => {
                // The return starts this tick: a stalled command would be a velocity step.
                self.neutral_step();
                CylMode::ToNeutral
            }
            CylMode::Homing => {
                if self.neutral_step() {
                    self.homed = true;
                    CylMode::Active
                } else {
                    CylMode::Homing
                }
            }
            CylMode::Active if shutdown || i.hold_neutral => {
                // The return starts this tick: a stalled command would be a velocity step.
                self.neutral_step();
                CylMode::ToNeutral
            }
            CylMode::Active => {
                self.cmd.step(target, l.v_max, l.a_max);
                CylMode::Active
            }
            CylMode::ToNeutral => {
                let there = self.neutral_step();
                if there && shutdown {
                    self.disable(fb);
                    CylMode::Disabled
                } else if there && !i.hold_neutral && self.homed {
                    CylMode::Active
                } else {
                    CylMode::ToNeutral
                }
            }
        };
        // Homing and the return start from wherever the seat is (up to the full stroke) and
        // only move towards neutral; the cue's stroke bounds active service.
        if self.mode == CylMode::Active {
            self.cmd.pos = self.cmd.pos.limit(-l.stroke, l.stroke);
        }
        CylOutputs { cmd: self.cmd.pos, enable: self.mode != CylMode::Disabled, faults }
    }

    /// Moves towards neutral at the neutral speed; true once there and still.
    fn neutral_step(&mut self) -> bool {
        let l = self.lim;
        // Snap to neutral only where the snap is itself within the limits: a residue of at
        // most half an acceleration step (a·dt²/2) at under half a velocity step (a·dt/2).
        let half_dv = 0.5 * l.a_max * TICK_S;
        let at_neutral = self.cmd.pos.abs() <= l.neutral_band.min(half_dv * TICK_S);
        if at_neutral && self.cmd.vel.abs() <= half_dv {
            self.cmd = Limiter::default();
            return true;
        }
        // The acceleration limit still applies while slowing down from cue speed.
        self.cmd.step(0.0, l.v_neutral, l.a_max);
        false
    }

    fn disable(&mut self, fb: f32) {
        self.mode = CylMode::Disabled;
        self.homed = false;
        self.follow_run = 0;
        self.cmd = Limiter { pos: fb, vel: 0.0 };
    }

    /// Service state.
    pub fn mode(&self) -> CylMode {
        self.mode
    }
    /// Position command \[m\].
    pub fn cmd(&self) -> f32 {
        self.cmd.pos
    }
    /// Command velocity [m/s].
    pub fn vel(&self) -> f32 {
        self.cmd.vel
    }
    /// Homed since the last enable.
    pub fn homed(&self) -> bool {
        self.homed
    }
    /// PWM duty for a command: 50 % is neutral, 0 and 100 % the mechanical ends.
    pub fn duty(&self, max_duty: u16) -> u16 {
        let f = (0.5 + 0.5 * self.cmd.pos / self.lim.full_stroke).limit(0.0, 1.0);
        (f * f32::from(max_duty) + 0.5) as u16
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::limits::Limits;

    fn lim() -> CylinderLimits {
        Limits::default().cylinder
    }

    fn inputs(target: f32, feedback: f32) -> CylInputs {
        CylInputs {
            target,
            feedback,
            ready: true,
            end_switch: false,
            estop_open: false,
            shutdown: false,
            hold_neutral: false,
            reset: false,
            key: true,
        }
    }

    /// Steps with an ideal servo (feedback = command); returns the command trace.
    fn run(c: &mut Cylinder, i: CylInputs, n: usize, trace: &mut [f32]) {
        for k in 0..n {
            let fb = c.cmd();
            let o = c.step(&CylInputs { feedback: if i.feedback.is_nan() { fb } else { i.feedback }, ..i });
            if let Some(t) = trace.get_mut(k) {
                *t = o.cmd;
            }
        }
    }

    fn active(c: &mut Cylinder) {
        run(c, inputs(0.0, f32::NAN), 10, &mut []);
        assert_eq!(c.mode(), CylMode::Active);
    }

    /// Steps `i` for `n` ticks with the feedback given by `fb(k, cmd)`; asserts the command
    /// stays within its limits every tick (stroke, velocity, acceleration of the 1 ms command).
    fn run_checked(
        c: &mut Cylinder,
        i: CylInputs,
        n: usize,
        mut fb: impl FnMut(usize, f32) -> f32,
    ) -> (f32, f32) {
        let l = lim();
        let (mut p0, mut v0) = (c.cmd(), c.vel());
        let mut was_enabled = c.mode() != CylMode::Disabled;
        let (mut vmax, mut amax) = (0.0f32, 0.0f32);
        for k in 0..n {
            let o = c.step(&CylInputs { feedback: fb(k, c.cmd()), ..i });
            assert!(o.cmd.abs() <= l.full_stroke, "stroke {}", o.cmd);
            // Rates of the command while the servo follows it (from the tick after enable).
            if o.enable && was_enabled {
                let v = (o.cmd - p0) / TICK_S;
                vmax = vmax.max(v.abs());
                amax = amax.max(((v - v0) / TICK_S).abs());
                v0 = v;
            } else {
                v0 = 0.0;
            }
            was_enabled = o.enable;
            p0 = o.cmd;
        }
        (vmax, amax)
    }

    #[test]
    fn a_jam_disables_at_once_and_the_release_does_not_jump() {
        let l = lim();
        let mut c = Cylinder::new(l);
        active(&mut c);
        run(&mut c, inputs(0.04, f32::NAN), 300, &mut []);
        // Jammed at 10 mm while the cue asks for 40 mm.
        let mut disabled_at = None;
        for k in 0..200 {
            let o = c.step(&inputs(0.04, 0.010));
            if o.faults & fault::CYL_FOLLOWING != 0 {
                assert!(!o.enable, "disabled in the tick the following error trips");
                disabled_at = Some(k);
                break;
            }
        }
        let k = disabled_at.expect("following error");
        assert!(k <= l.following_ticks as usize, "{k}");
        assert_eq!(c.cmd(), 0.010, "the command follows the jammed seat");
        // Jam released (shutdown latched by the safety state until a reset): nothing moves.
        let o = c.step(&CylInputs { shutdown: true, ..inputs(0.04, 0.010) });
        assert!(!o.enable && o.cmd == 0.010);
    }

    #[test]
    fn homing_from_beyond_the_stroke_starts_where_the_seat_is_and_never_steps() {
        let l = lim();
        let mut c = Cylinder::new(l);
        // Powered up at 55 mm, beyond the 50 mm cue stroke.
        let (vmax, amax) = run_checked(&mut c, inputs(0.0, f32::NAN), 1, |_, _| 0.055);
        assert!(c.mode() == CylMode::Homing && c.cmd() == 0.055, "{:?} {}", c.mode(), c.cmd());
        let (v2, a2) = run_checked(&mut c, inputs(0.0, f32::NAN), 5000, |_, cmd| cmd);
        assert_eq!(c.mode(), CylMode::Active);
        let (vmax, amax) = (vmax.max(v2), amax.max(a2));
        assert!(vmax <= l.v_neutral * 1.001, "homing at {vmax} m/s");
        assert!(amax <= l.a_max * 1.001, "homing at {amax} m/s²");
    }

    #[test]
    fn the_snap_to_neutral_is_within_the_velocity_and_acceleration_limits() {
        // Powered up at rest inside the neutral band (and just outside it): homing moves the
        // last fraction of a millimetre at the limits too, it does not jump to neutral.
        let l = lim();
        for start in [0.6 * l.neutral_band, 1.2 * l.neutral_band, -0.3 * l.neutral_band] {
            let mut c = Cylinder::new(l);
            let (v1, a1) = run_checked(&mut c, inputs(0.0, f32::NAN), 1, |_, _| start);
            let (v2, a2) = run_checked(&mut c, inputs(0.0, f32::NAN), 5000, |_, cmd| cmd);
            assert_eq!(c.mode(), CylMode::Active, "homed from {start}");
            let (vmax, amax) = (v1.max(v2), a1.max(a2));
            assert!(vmax <= l.v_neutral * 1.001, "from {start} m: {vmax} m/s");
            assert!(amax <= l.a_max * 1.001, "from {start} m: {amax} m/s²");
        }
    }

    /// The 1 ms command's rates while it renders `cue(t)` from neutral for 20 s, computed in
    /// f64 from the f32 commands the servo gets: (largest |velocity|, largest |acceleration|,
    /// largest |position|).
    fn command_rates(cue: impl Fn(f32) -> f32) -> (f64, f64, f32) {
        let mut c = Cylinder::new(lim());
        active(&mut c);
        let (mut p0, mut v0) = (f64::from(c.cmd()), 0.0f64);
        let (mut vmax, mut amax, mut pmax) = (0.0f64, 0.0f64, 0.0f32);
        for k in 0..20_000 {
            let fb = c.cmd();
            let o = c.step(&inputs(cue(k as f32 * TICK_S), fb));
            let v = (f64::from(o.cmd) - p0) / f64::from(TICK_S);
            if k > 0 {
                amax = amax.max(((v - v0) / f64::from(TICK_S)).abs());
            }
            (vmax, pmax) = (vmax.max(v.abs()), pmax.max(o.cmd.abs()));
            (p0, v0) = (f64::from(o.cmd), v);
        }
        (vmax, amax, pmax)
    }

    #[test]
    fn the_1_ms_command_keeps_its_limits_at_the_stroke_end() {
        // Cues that ride into the stroke end (sinusoids to 1.2 and 20 times the stroke) and
        // steps onto it. The command is f32: its position resolution near the stroke end,
        // 2^-28 m = 3.7 nm, makes the acceleration of three successive commands uncertain by
        // a few of those per ms², 8 of them allowed (0.03 m/s²). Overshooting the end and
        // clipping back was 0.6 µm: 0.6 m/s² over the limit.
        let l = lim();
        let ulp = 2f64.powi(-28);
        let a_tol = 8.0 * ulp / f64::from(TICK_S * TICK_S);
        type Cue = fn(f32) -> f32;
        let cues: [(&str, Cue); 5] = [
            ("1 Hz, 60 mm", |t| 0.06 * (core::f32::consts::TAU * t).sin()),
            ("2 Hz, 55 mm", |t| 0.055 * (2.0 * core::f32::consts::TAU * t).sin()),
            ("0.3 Hz, 1 m", |t| (0.3 * core::f32::consts::TAU * t).sin()),
            ("step to +50 mm", |_| 0.05),
            ("steps between the ends", |t| if ((t * 0.5) as u32).is_multiple_of(2) { 0.05 } else { -0.05 }),
        ];
        for (what, cue) in cues {
            let (v, a, p) = command_rates(cue);
            assert!(p <= l.stroke, "{what}: {p} m");
            assert!(v <= f64::from(l.v_max) * (1.0 + 1e-6) + ulp / 1e-3, "{what}: {v} m/s");
            assert!(a <= f64::from(l.a_max) + a_tol, "{what}: {a} m/s²");
        }
    }

    #[test]
    fn a_fault_while_homing_returns_without_a_stalled_tick() {
        // Homing from 40 mm at its speed, then the end switch trips: the next command still
        // moves on at the same speed (a stall would be a 20 m/s² step of the 1 ms command).
        let l = lim();
        let mut c = Cylinder::new(l);
        run_checked(&mut c, inputs(0.0, f32::NAN), 1, |_, _| 0.04);
        run_checked(&mut c, inputs(0.0, f32::NAN), 200, |_, cmd| cmd);
        assert_eq!(c.mode(), CylMode::Homing);
        let i = CylInputs { end_switch: true, ..inputs(0.0, f32::NAN) };
        let (vmax, amax) = run_checked(&mut c, i, 3000, |_, cmd| cmd);
        assert!(amax <= l.a_max * 1.001, "{amax} m/s² when the fault came");
        assert!(vmax <= l.v_neutral * 1.001, "{vmax} m/s");
        assert_eq!(c.mode(), CylMode::Disabled, "back at neutral, then off");
    }

    #[test]
    fn a_feedback_at_a_rail_is_not_enabled_on() {
        let l = lim();
        for rail in [-l.full_stroke, l.full_stroke] {
            let mut c = Cylinder::new(l);
            let o = c.step(&inputs(0.0, rail));
            assert!(!o.enable, "enabled on a rail reading");
            assert_ne!(o.faults & fault::SERVO, 0);
        }
    }

    #[test]
    fn servo_ready_lost_while_off_is_a_fault() {
        let l = lim();
        let mut c = Cylinder::new(l);
        // Ready, then held off by a shutdown (a latched fault elsewhere).
        c.step(&CylInputs { shutdown: true, ..inputs(0.0, 0.0) });
        let o = c.step(&CylInputs { shutdown: true, ready: false, ..inputs(0.0, 0.0) });
        assert_ne!(o.faults & fault::SERVO, 0, "ready lost while disabled");
        // Not ready at power-up is no fault: the drive is still booting.
        let mut c = Cylinder::new(l);
        let o = c.step(&CylInputs { ready: false, ..inputs(0.0, 0.0) });
        assert_eq!(o.faults, 0);
    }

    #[test]
    fn freeze_while_cueing_returns_within_the_acceleration_limit() {
        let l = lim();
        let mut c = Cylinder::new(l);
        active(&mut c);
        // Cue at full speed through the middle of the stroke, then hold neutral.
        let mut k = 0;
        while c.vel() < l.v_max * 0.99 && k < 1000 {
            c.step(&inputs(0.05, c.cmd()));
            k += 1;
        }
        let (_, a1) = run_checked(&mut c, inputs(0.05, f32::NAN), 1, |_, cmd| cmd);
        let (_, a2) = run_checked(
            &mut c,
            CylInputs { hold_neutral: true, ..inputs(0.05, f32::NAN) },
            2000,
            |_, cmd| cmd,
        );
        assert!(a1.max(a2) <= l.a_max * 1.01, "{} m/s² at the change to neutral", a1.max(a2));
        assert!(c.cmd().abs() <= l.neutral_band);
    }

    #[test]
    fn limiter_respects_velocity_and_acceleration_and_never_overshoots() {
        let l = lim();
        let mut s = Limiter::default();
        let mut prev = Limiter::default();
        let mut max_v: f32 = 0.0;
        for _ in 0..2000 {
            s.step(0.05, l.v_max, l.a_max);
            assert!(s.vel.abs() <= l.v_max + 1e-6);
            assert!((s.vel - prev.vel).abs() <= l.a_max * TICK_S * 1.0001);
            assert!(s.pos <= 0.05 + 1e-6, "overshoot {}", s.pos);
            max_v = max_v.max(s.vel);
            prev = s;
        }
        assert!((s.pos - 0.05).abs() < 1e-5);
        // 50 mm with a = 5 m/s² peaks at √(a·d) ≈ 0.5 m/s, so the 0.3 m/s limit is reached.
        assert!((max_v - l.v_max).abs() < 1e-4, "{max_v}");
    }

    #[test]
    fn stroke_is_clamped_for_targets_beyond_it() {
        let l = lim();
        let mut c = Cylinder::new(l);
        active(&mut c);
        let mut trace = [0.0f32; 3000];
        run(&mut c, inputs(1.0, f32::NAN), 3000, &mut trace);
        assert!(trace.iter().all(|p| p.abs() <= l.stroke));
        assert!((c.cmd() - l.stroke).abs() < 1e-5);
    }

    #[test]
    fn no_enable_and_no_homing_before_the_key() {
        let mut c = Cylinder::new(lim());
        for _ in 0..100 {
            let o = c.step(&CylInputs { key: false, ..inputs(0.0, 0.03) });
            assert!(!o.enable && c.mode() == CylMode::Disabled);
            assert_eq!(o.cmd, 0.03, "the command follows the seat while off");
        }
        let o = c.step(&inputs(0.0, 0.03));
        assert!(o.enable && c.mode() == CylMode::Homing);
    }

    #[test]
    fn homing_then_active_and_shutdown_returns_at_low_speed_then_disables() {
        let l = lim();
        let mut c = Cylinder::new(l);
        // Starts off neutral: the first tick enables and homes at ≤ 20 mm/s.
        let o = c.step(&inputs(0.0, 0.03));
        assert!(o.enable && c.mode() == CylMode::Homing);
        let mut n = 0;
        while c.mode() == CylMode::Homing && n < 5000 {
            let fb = c.cmd();
            c.step(&inputs(0.0, fb));
            assert!(c.vel().abs() <= l.v_neutral + 1e-6);
            n += 1;
        }
        assert_eq!(c.mode(), CylMode::Active);
        // 30 mm at 20 mm/s is 1.5 s.
        assert!((1490..1600).contains(&n), "{n}");
        assert!(c.homed());
        // Out to the stroke at full speed, then a fault.
        run(&mut c, inputs(0.05, f32::NAN), 1000, &mut []);
        let mut speeds = [0.0f32; 4000];
        let mut disabled_at = None;
        for (k, v) in speeds.iter_mut().enumerate() {
            let fb = c.cmd();
            let o = c.step(&CylInputs { shutdown: true, ..inputs(0.05, fb) });
            *v = c.vel();
            if !o.enable && disabled_at.is_none() {
                disabled_at = Some(k);
                assert!(fb.abs() <= l.neutral_band + 1e-6, "disabled only at neutral: {fb}");
            }
        }
        assert!(speeds.iter().all(|v| v.abs() <= l.v_neutral + 1e-6));
        let k = disabled_at.unwrap_or(usize::MAX);
        assert!((2400..2600).contains(&k), "50 mm at 20 mm/s ≈ 2.5 s, got {k}");
        assert_eq!(c.mode(), CylMode::Disabled);
    }

    #[test]
    fn neutral_return_from_full_speed_decelerates_within_the_acceleration_limit() {
        let l = lim();
        let mut c = Cylinder::new(l);
        active(&mut c);
        // Mid-stroke at full speed.
        run(&mut c, inputs(0.05, f32::NAN), 120, &mut []);
        assert!(c.vel() > 0.25);
        let mut v_prev = c.vel();
        for _ in 0..200 {
            let fb = c.cmd();
            c.step(&CylInputs { hold_neutral: true, ..inputs(0.05, fb) });
            assert!((c.vel() - v_prev).abs() <= l.a_max * TICK_S * 1.0001);
            assert!(c.cmd().abs() <= l.stroke);
            v_prev = c.vel();
        }
        assert!(c.vel().abs() <= l.v_neutral + 1e-6);
        assert!(c.mode() == CylMode::ToNeutral);
    }

    #[test]
    fn estop_cuts_enable_at_once_and_command_follows_feedback() {
        let l = lim();
        let mut c = Cylinder::new(l);
        active(&mut c);
        run(&mut c, inputs(0.04, f32::NAN), 500, &mut []);
        let o = c.step(&CylInputs { estop_open: true, ..inputs(0.04, 0.037) });
        assert!(!o.enable);
        assert_eq!(o.cmd, 0.037);
        assert_eq!(c.mode(), CylMode::Disabled);
        // Stays disabled while the loop is open, command keeps following.
        let o = c.step(&CylInputs { estop_open: true, ..inputs(0.04, 0.02) });
        assert!(!o.enable && o.cmd == 0.02);
        // Loop closed again: the enable stays cut until a reset, whatever the bounce.
        for _ in 0..100 {
            let o = c.step(&inputs(0.0, 0.02));
            assert!(!o.enable && c.mode() == CylMode::Disabled);
        }
        // Reset: re-homes from where it is.
        let o = c.step(&CylInputs { reset: true, ..inputs(0.0, 0.02) });
        assert!(o.enable && c.mode() == CylMode::Homing && !c.homed());
        // A reset while the loop is open does not bring the enable back.
        let o = c.step(&CylInputs { estop_open: true, reset: true, ..inputs(0.0, 0.02) });
        assert!(!o.enable);
        let o = c.step(&inputs(0.0, 0.02));
        assert!(!o.enable);
    }

    #[test]
    fn servo_not_ready_end_switch_and_following_error_are_faults() {
        let l = lim();
        let mut c = Cylinder::new(l);
        active(&mut c);
        let o = c.step(&CylInputs { ready: false, ..inputs(0.0, 0.0) });
        assert!(!o.enable && o.faults & fault::SERVO != 0);

        let mut c = Cylinder::new(l);
        active(&mut c);
        let o = c.step(&CylInputs { end_switch: true, ..inputs(0.0, 0.0) });
        assert!(o.faults & fault::CYL_END_SWITCH != 0);
        assert_eq!(c.mode(), CylMode::ToNeutral);

        let mut c = Cylinder::new(l);
        active(&mut c);
        let mut seen = 0;
        for k in 0..l.following_ticks {
            let o = c.step(&inputs(0.0, 0.02));
            if o.faults & fault::CYL_FOLLOWING != 0 {
                seen = k + 1;
                break;
            }
        }
        assert_eq!(seen, l.following_ticks, "following error after its persistence time");
    }

    #[test]
    fn pwm_duty_maps_neutral_to_half_and_the_full_stroke_to_the_ends() {
        let l = lim();
        let mut c = Cylinder::new(l);
        assert_eq!(c.duty(1000), 500);
        // Off, the command follows the seat: park it where the duty is to be read.
        let mut at = |x: f32| {
            c.step(&CylInputs { key: false, ..inputs(0.0, x) });
            c.duty(1000)
        };
        assert_eq!(at(l.full_stroke), 1000);
        assert_eq!(at(-l.full_stroke), 0);
        assert_eq!(at(0.5 * l.full_stroke), 750);
        assert_eq!(at(-0.25 * l.full_stroke), 375);
    }

    #[test]
    fn a_lost_feedback_while_enabled_is_a_following_fault() {
        let mut c = Cylinder::new(lim());
        active(&mut c);
        let o = c.step(&inputs(0.0, f32::NAN));
        assert!(!o.enable);
        assert_ne!(o.faults & fault::CYL_FOLLOWING, 0);
    }

    #[test]
    fn a_shutdown_while_homing_returns_and_disables_without_cueing() {
        let mut c = Cylinder::new(lim());
        c.step(&inputs(0.0, 0.02));
        assert_eq!(c.mode(), CylMode::Homing);
        for _ in 0..3000 {
            let fb = c.cmd();
            c.step(&CylInputs { shutdown: true, ..inputs(0.01, fb) });
            assert_ne!(c.mode(), CylMode::Active, "cueing during a shutdown");
        }
        assert_eq!(c.mode(), CylMode::Disabled);
    }

    #[test]
    fn the_cue_resumes_only_at_neutral_and_only_once_the_hold_is_released() {
        let mut c = Cylinder::new(lim());
        active(&mut c);
        run(&mut c, inputs(0.03, f32::NAN), 400, &mut []);
        assert!(c.cmd() > 0.02);
        // Held: back towards neutral, and it stays there while the hold lasts.
        run(&mut c, CylInputs { hold_neutral: true, ..inputs(0.03, f32::NAN) }, 100, &mut []);
        assert_eq!(c.mode(), CylMode::ToNeutral);
        assert!(c.cmd() > 0.005, "still on its way: {}", c.cmd());
        // Released before neutral: it keeps returning, the cue waits.
        run(&mut c, inputs(0.03, f32::NAN), 1, &mut []);
        assert_eq!(c.mode(), CylMode::ToNeutral, "cue resumed before neutral");
        run(&mut c, CylInputs { hold_neutral: true, ..inputs(0.03, f32::NAN) }, 3000, &mut []);
        assert_eq!((c.mode(), c.cmd()), (CylMode::ToNeutral, 0.0), "held at neutral");
        run(&mut c, inputs(0.03, f32::NAN), 1, &mut []);
        assert_eq!(c.mode(), CylMode::Active);
    }
}
