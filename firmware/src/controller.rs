//! The [`Controller`]: one [`Controller::tick`] per 1 ms, in named stages.
//!
//! The stages, in order, each a method below with its result as a small struct:
//! [`begin`](Controller::begin) (timing) → [`receive`](Controller::receive) (CAN in, host
//! heartbeat, instructor) → [`read_inputs`](Controller::read_inputs) (ADC and pins, injected
//! faults) → [`read_levers`](Controller::read_levers) → [`sense`](Controller::sense)
//! (load and wind from the model) → [`supervise`](Controller::supervise) (safety state) →
//! [`demands`](Controller::demands) (limits, zones, drives and brakes; every target through
//! the `Envelope` last) → [`step_model`](Controller::step_model) (one model-core f32 RK4
//! step) → [`assist`](Controller::assist) (the assists' requests for the next ticks, in their
//! slots) →
//! [`train`](Controller::train) (twistlocks and the move score) →
//! [`drive_cylinder`](Controller::drive_cylinder) (cab vibration, cue, seat command) →
//! [`annunciate`](Controller::annunciate) (alarms, lamp) → [`publish`](Controller::publish)
//! (snapshot, CAN out) → [`end`](Controller::end) (overruns, watchdog). The model's tension
//! and positions are the crane logic's sensors; the periodic slots are in [`crate::schedule`].

use crate::assists::{self, AssistSet, Assists, Travel, TravelInputs};
use crate::config::Config;
use crate::cueing::{Washout, WashoutParams};
use crate::cylinder::{Cue, CueInput, CylInputs, CylMode, Cylinder};
use crate::drives::{Brake, Drive};
use crate::envelope::{Envelope, Motion};
use crate::interlocks::{Overload, WindGuard};
use crate::io::{read_pin, write_pin, Board, Clock, CylinderFeedback, Io, LeverAdc, TxAbort, Watchdog};
use crate::levers::Levers;
use crate::limits::{Axis, Limits};
use crate::link::{self, Link, RX_PER_TICK};
use crate::safety::{self, Rate, Safety, Window};
use crate::schedule::{
    self, ASSIST_PHASE, GANTRY_ASSIST_PHASE, GUST_DRAW_PHASE, QUIET_PHASE, SCORE_DIVIDER, SCORE_PHASE,
    TICK_TIME_WINDOW, VIBRATION_EVERY, WIND_DIVIDER,
};
use crate::scoring::{MoveScore, ScoreSample, Scorer};
use crate::snapshot::{CylinderSnapshot, InputSnapshot, Snapshot};
use crate::spreader::Spreader;
use crate::zero_interlock::{Causes, ZeroInterlock};
use crate::zones::{self, Zone, SENSE};
use embedded_can::nb::Can;
use embedded_hal::pwm::SetDutyCycle;
use model_core::{
    Axes, Contact, Inputs, Mechanism, Mode, Model, Outputs, ParamError, Params, State, Vibration,
    VibrationInput, VibrationParams, Wind,
};
use protocol::{alarm, fault, inject, CtrlMode, Frame};

/// A gap between tick starts longer than this means a tick was missed [µs].
pub const MISSED_TICK_US: u32 = 1500;
/// Tick period [µs].
pub const TICK_US: u32 = 1000;
/// XOR'ed into `Config::wind_seed` for the vibration model's roughness stream.
pub const VIBRATION_SEED: u64 = 0x5EA7_C0DE;
/// Mean wind the anemometer reports while `inject::WIND_SENSOR` is set [m/s].
pub const INJECT_WIND: f32 = 30.0;
/// Load-cell gain while `inject::OVERLOAD_SENSOR` is set.
pub const INJECT_LOAD_GAIN: f32 = 3.0;
/// Feedback offset while `inject::CYL_FOLLOWING` is set [m].
pub const INJECT_FOLLOWING: f32 = 0.03;
/// Overruns within `Limits::overrun_rate_window_ticks` that latch the timing fault.
const OVERRUN_RATE_EVENTS: usize = crate::limits::OVERRUN_RATE_MAX + 1;

/// The cab controller over the hardware of board `B`, with motion cue `C`.
pub struct Controller<B: Board, C: Cue = Washout> {
    io: Io<B>,
    cfg: Config,
    lim: Limits,
    model: Model<f32>,
    wind: Wind<f32>,
    wind_vel: [f32; 2],
    wind_setting: (f32, f32, f32),
    levers: Levers,
    drives: Axes<Drive>,
    safety: Safety,
    zero: ZeroInterlock,
    overload: Overload,
    wind_guard: WindGuard,
    cylinder: Cylinder,
    vibration: Vibration<f32>,
    cue: C,
    link: Link,
    spreader: Spreader,
    scorer: Scorer,
    assists: Assists,
    envelope: Envelope,
    /// Lock state at the last score sample.
    sampled_locked: bool,
    tick: u64,
    snap: Snapshot,
    beyond_final: Axes<bool>,
    last_start_us: Option<u32>,
    overruns_recent: Window,
    overrun_rate: Rate<OVERRUN_RATE_EVENTS>,
    window_max_us: u32,
}

/// [`Controller::begin`]: when this tick started.
struct TickStart {
    now: u64,
    t0_us: u32,
    /// The gap since the last start lost a tick.
    missed: bool,
    /// The gap was longer than two periods.
    stalled: bool,
}

/// [`Controller::receive`]: the host and the instructor.
#[derive(Clone, Copy)]
struct Host {
    /// Heartbeat present.
    ok: bool,
    /// Motion may go on as far as the host is concerned (present, or not required).
    permit: bool,
    /// Instructor freeze.
    frozen: bool,
    /// Fault-injection bits in force.
    inject: u16,
    /// The assists switched on.
    assists: AssistSet,
}

/// [`Controller::read_inputs`]: the pins and ADC after fault injection, and the feedback.
#[derive(Clone, Copy)]
struct Sensed {
    pins: InputSnapshot,
    feedback: f32,
}

/// [`Controller::read_levers`].
#[derive(Clone, Copy)]
struct LeverState {
    demand: Axes<f32>,
    faults: Axes<bool>,
}

/// [`Controller::sense`]: the crane's sensors (the model is the crane).
#[derive(Clone, Copy)]
struct Sensors {
    /// Model state at the tick's start.
    state: State<f32>,
    /// Rope tension at the last step's start [N].
    tension: f32,
    overload: bool,
    wind_mean: f32,
    wind_stop: bool,
}

/// [`Controller::supervise`]: the safety state and what it allows.
#[derive(Clone, Copy)]
struct Supervision {
    state: CtrlMode,
    levers_zero: bool,
    emergency: bool,
    permitted: bool,
    /// The axes the zero interlock lets follow their levers.
    armed: Axes<bool>,
    /// A reset was accepted this tick.
    reset: bool,
}

/// [`Controller::demands`]: per-axis targets and the drives' model modes.
#[derive(Clone, Copy)]
struct Demands {
    targets: Axes<f32>,
    zones: Axes<Zone>,
    modes: Axes<Mode<f32>>,
    slowdown: bool,
    hoist_limit: f32,
}

/// [`Controller::step_model`].
#[derive(Clone, Copy)]
struct Step {
    out: Option<Outputs<f32>>,
    /// Tension after the step (the last one when it was rejected or frozen) [N].
    tension: f32,
}

/// [`Controller::train`]: twistlocks and the move score.
#[derive(Clone, Copy)]
struct Training {
    contact: Contact<f32>,
    /// The twistlocks were sampled this tick: their status's event is this tick's.
    sampled: bool,
    score: Option<MoveScore>,
}

/// [`Controller::drive_cylinder`].
#[derive(Clone, Copy)]
struct CylinderOut {
    enable: bool,
    io_ok: bool,
}

impl<B: Board> Controller<B, Washout> {
    /// A controller with the default washout cue. Fails only on an invalid parameter set.
    pub fn new(cfg: Config, io: Io<B>) -> Result<Self, ParamError> {
        let lim = Limits::from_params(&cfg.params);
        Self::with_cue(cfg, io, Washout::new(WashoutParams::for_cylinder(&lim.cylinder)))
    }
}

impl<B: Board, C: Cue> Controller<B, C> {
    /// A controller with motion cue `cue`.
    pub fn with_cue(cfg: Config, io: Io<B>, cue: C) -> Result<Self, ParamError> {
        let lim = Limits::from_params(&cfg.params);
        let mut model = Model::new(cfg.params, cfg.initial)?;
        model.set_layout(cfg.bay.layout);
        model.set_load(cfg.loaded);
        let tension = model.evaluate(&Inputs::locked()).map(|o| o.tension).unwrap_or(0.0);
        let drive = |a| Drive::new(a, lim.brake_release_ticks, lim.brake_set_ticks, lim.standstill_speed);
        let mut c = Controller {
            io,
            cfg,
            lim,
            model,
            wind: Wind::new(cfg.wind_seed),
            wind_vel: [0.0; 2],
            wind_setting: (0.0, 0.0, 0.0),
            levers: Levers::new(cfg.levers),
            // The hoist drive's cap is the empty-spreader speed; the load-dependent limit
            // comes in through its target.
            drives: Axes::new(Axis { v_max: lim.hoist_v_empty, ..lim.hoist }, lim.trolley, lim.gantry)
                .map(drive),
            safety: Safety::new(lim.estop_reclose_ticks, lim.input_debounce_ticks),
            zero: ZeroInterlock::new(lim.rearm_zero_ticks),
            overload: Overload::new(tension / lim.g - lim.spreader_mass),
            wind_guard: WindGuard::default(),
            cylinder: Cylinder::new(lim.cylinder),
            vibration: Vibration::new(vibration_params(&cfg.params), cfg.wind_seed ^ VIBRATION_SEED),
            cue,
            link: Link::new(lim.heartbeat_timeout_ticks, cfg.link_nonce),
            spreader: Spreader::new(
                &cfg.bay,
                cfg.align_tolerance,
                lim.input_debounce_ticks.div_ceil(SCORE_DIVIDER),
                cfg.loaded,
            ),
            scorer: Scorer::default(),
            assists: Assists::default(),
            envelope: Envelope::new(),
            sampled_locked: cfg.loaded,
            tick: 0,
            snap: Snapshot::default(),
            beyond_final: Axes::splat(false),
            last_start_us: None,
            overruns_recent: Window::new(lim.overrun_window_ticks),
            overrun_rate: Rate::new(u64::from(lim.overrun_rate_window_ticks)),
            window_max_us: 0,
        };
        c.snap.tension = tension;
        c.snap.model = cfg.initial;
        c.beyond_final = c.beyond_final_now();
        c.snap.mode = c.safety.state();
        Ok(c)
    }

    /// One 1 ms tick. Never blocks, never panics.
    pub fn tick(&mut self) {
        let start = self.begin();
        let now = start.now;
        let host = self.receive(now);
        let sensed = self.read_inputs(host.inject);
        let lever = self.read_levers(sensed.pins.raw);
        let sensors = self.sense(host.inject);
        let sup = self.supervise(&sensed.pins, host.permit, &lever, &sensors);
        let demands = self.demands(&sensors, &lever, &sup, &host);
        let step = self.step_model(now, host.frozen, demands.modes);
        self.assist(now, &step, &lever, &sup, host.assists);
        let training = self.train(now, &sensed.pins);
        let cyl = self.drive_cylinder(&step, &sensed, &sup, &host);
        let (alarms, io_ok) = self.annunciate(now, &sensors, &sup, &demands, &lever, &host);
        if !(cyl.io_ok && io_ok) {
            self.snap.counters.io_errors = self.snap.counters.io_errors.saturating_add(1);
        }
        self.publish(
            now, alarms, &host, &sensed, &lever, &sensors, &sup, &demands, &step, &training, cyl.enable,
        );
        self.end(&start, host.inject);
    }

    /// Timing: the tick's start, and whether the gap since the last start lost a tick.
    fn begin(&mut self) -> TickStart {
        let t0_us = self.io.clock.now_us();
        let gap = self.last_start_us.map_or(0, |p| t0_us.wrapping_sub(p));
        self.last_start_us = Some(t0_us);
        TickStart {
            now: self.tick,
            t0_us,
            missed: gap > MISSED_TICK_US,
            stalled: gap > self.lim.long_tick_us,
        }
    }

    /// CAN in (at most [`RX_PER_TICK`] frames), host supervision, the instructor's command.
    fn receive(&mut self, now: u64) -> Host {
        let inj_prev = self.snap.inject;
        for _ in 0..RX_PER_TICK {
            match self.io.can.receive() {
                Ok(f) => match Frame::from_can(&f) {
                    Some(pf) => self.link.receive(&pf, now, inj_prev & inject::HOST_LOSS != 0),
                    None => self.link.ignored(),
                },
                Err(nb::Error::WouldBlock) => break,
                // An overrun lost frames, not the bus: count it and read on.
                Err(nb::Error::Other(_)) => {
                    self.link.counters.rx_errors = self.link.counters.rx_errors.saturating_add(1);
                }
            }
        }
        let ok = self.link.supervise(now);
        let permit = ok || !self.cfg.require_host;
        let (frozen, inject, assists) = self.apply_instructor();
        Host { ok, permit, frozen, inject, assists }
    }

    /// The ADC and the pins, with injected faults. A pin that cannot be read reads as its
    /// unsafe-to-ignore level.
    fn read_inputs(&mut self, inj: u16) -> Sensed {
        let mut raw = self.io.adc.sample();
        if inj & inject::LEVER_HOIST_BREAK != 0 {
            raw.hoist = 0;
        }
        if inj & inject::LEVER_TROLLEY_BREAK != 0 {
            raw.trolley = 0;
        }
        if inj & inject::LEVER_GANTRY_BREAK != 0 {
            raw.gantry = 0;
        }
        if inj & inject::LEVER_HOIST_SHORT != 0 {
            raw.hoist = 4095;
        }
        let estop_closed = read_pin(&mut self.io.estop, false) && inj & inject::ESTOP == 0;
        let reset = read_pin(&mut self.io.reset, false);
        let key = read_pin(&mut self.io.key, false);
        let lock = read_pin(&mut self.io.lock, false);
        let unlock = read_pin(&mut self.io.unlock, false);
        let servo_ready = read_pin(&mut self.io.servo_ready, false) && inj & inject::SERVO_NOT_READY == 0;
        let end_switch = read_pin(&mut self.io.end_switch, true) || inj & inject::CYL_END_SWITCH != 0;
        let mut feedback = self.io.feedback.position();
        if inj & inject::CYL_FOLLOWING != 0 {
            feedback += INJECT_FOLLOWING;
        }
        let pins = InputSnapshot { raw, estop_closed, reset, key, servo_ready, end_switch, lock, unlock };
        Sensed { pins, feedback }
    }

    /// Lever demands; a lever fault latches its axis's fault bit.
    fn read_levers(&mut self, raw: Axes<u16>) -> LeverState {
        let demand = self.levers.update(raw);
        let faults = self.levers.faults();
        let bits = Axes::new(fault::LEVER_HOIST, fault::LEVER_TROLLEY, fault::LEVER_GANTRY);
        for (f, b) in faults.zip(bits).into_array() {
            if f {
                self.safety.latch(b);
            }
        }
        LeverState { demand, faults }
    }

    /// Load and wind supervision from the model (the crane's load cell and anemometer).
    fn sense(&mut self, inj: u16) -> Sensors {
        let state = *self.model.state();
        let tension = self.snap.tension;
        let load_gain = if inj & inject::OVERLOAD_SENSOR != 0 { INJECT_LOAD_GAIN } else { 1.0 };
        let overload = self.overload.update(tension * load_gain, &self.lim);
        let wind_mean = if inj & inject::WIND_SENSOR != 0 { INJECT_WIND } else { self.wind.mean_speed() };
        let wind_stop = self.wind_guard.update(wind_mean, &self.lim);
        Sensors { state, tension, overload, wind_mean, wind_stop }
    }

    /// The safety state machine; an accepted reset clears the lever and model faults. Then the
    /// zero interlock: every automatic stop of an axis holds it until its lever is back at zero.
    fn supervise(
        &mut self,
        pins: &InputSnapshot,
        host_permit: bool,
        lever: &LeverState,
        s: &Sensors,
    ) -> Supervision {
        let neutral = self.levers.neutral();
        // Every healthy lever at zero for the debounce time.
        let settled = self.zero.observe(neutral);
        let levers_zero = settled.zip(lever.faults).all(|(z, f)| *z || *f);
        let state = self.safety.update(&safety::Inputs {
            estop_closed: pins.estop_closed,
            reset_button: pins.reset,
            reset_remote: self.link.take_reset(),
            key: pins.key,
            levers_zero,
            levers_neutral: neutral.all(|n| *n),
            host_ok: host_permit,
            all_stopped: self.drives.iter().all(|d| d.is_stopped()),
        });
        let reset = self.safety.reset_accepted();
        if reset {
            self.levers.reset();
            self.model.clear_faults();
        }
        let emergency = self.safety.emergency();
        let permitted = self.safety.motion_permitted(self.safety.key() && host_permit);
        let causes = Causes {
            all: !permitted,
            axis: Axes {
                hoist: lever.faults.hoist || (s.overload && lever.demand.hoist > 0.0),
                trolley: lever.faults.trolley,
                gantry: lever.faults.gantry || s.wind_stop,
            },
        };
        let armed = self.zero.arm(&causes);
        Supervision { state, levers_zero, emergency, permitted, armed, reset }
    }

    /// Speed targets after every limit, and each drive's model mode. While frozen the drives
    /// hold their state (an emergency still drops the brakes).
    fn demands(&mut self, s: &Sensors, lever: &LeverState, sup: &Supervision, host: &Host) -> Demands {
        let frozen = host.frozen;
        let contact = *self.model.contact();
        let st = &s.state;
        let mut hoist_limit = self.lim.hoist_speed_for_load(self.overload.estimate());
        // Slack rope or standing on a support: the load cell does not see the load yet.
        if contact.landed || contact.slack {
            hoist_limit = hoist_limit.min(self.lim.hoist_creep);
        }
        let v_lim = Axes::new(hoist_limit, self.lim.trolley.v_max, self.lim.gantry.v_max);
        let pos = Axes::new(st.l(), st.x(), st.y());
        let speed = Axes::new(-st.ld(), st.xd(), st.yd());
        let hold = Axes::new(self.lim.hoist_load_factor * s.tension / self.lim.hoist.k.max(1e-3), 0.0, 0.0);
        let follow = sup.armed.map(|a| a && sup.permitted);
        let mut v = lever.demand.zip(v_lim).zip(follow).map(|((l, lim), f)| if f { l * lim } else { 0.0 });
        if s.overload {
            v.hoist = v.hoist.min(0.0);
        }
        // Slack-rope stop: no lowering once the rope lies slack on a landed spreader.
        if contact.landed && contact.slack {
            v.hoist = v.hoist.max(0.0);
        }
        if s.wind_stop {
            v.gantry = 0.0;
        }
        let mut d = Demands {
            targets: Axes::splat(0.0),
            zones: Axes::splat(Zone::Free),
            modes: Axes::splat(Mode::Braking),
            slowdown: false,
            hoist_limit,
        };
        // Overload brakes hoisting up at once, not by the ramp.
        if s.overload && self.drives.hoist.v_ref() > 0.0 && !frozen {
            self.drives.hoist.brake_now();
        }
        let emergency = sup.emergency;
        for m in Mechanism::ALL {
            let drive = &mut self.drives[m];
            // The assists' requests pass the envelope with the lever's target, last.
            let motion = Motion {
                pos: pos[m],
                sense: SENSE[m],
                speed: speed[m],
                v_ref: drive.v_ref(),
                lever: lever.demand[m],
                target: v[m],
                follow: follow[m],
                frozen,
                emergency,
                hold_rpm: hold[m],
            };
            let r = self.envelope.bound(m, drive.axis(), &motion, self.assists.request(m));
            if r.beyond_final && !self.beyond_final[m] {
                self.safety.latch(fault::FINAL_LIMIT);
            }
            self.beyond_final[m] = r.beyond_final;
            d.slowdown |= r.zone == Zone::Slowdown;
            d.targets[m] = r.cmd.target();
            d.zones[m] = r.zone;
            d.modes[m] = if !frozen || emergency {
                drive.update(&r.cmd)
            } else {
                match drive.brake() {
                    Brake::Open => Mode::Motor { n0: drive.n0() },
                    _ => Mode::Braking,
                }
            };
        }
        d
    }

    /// One model step (none while frozen); a rejected step latches the model fault.
    fn step_model(&mut self, now: u64, frozen: bool, modes: Axes<Mode<f32>>) -> Step {
        let mut out = None;
        if !frozen {
            if now.is_multiple_of(WIND_DIVIDER) {
                self.wind_vel = self.wind.step();
            } else if schedule::at(now, SCORE_DIVIDER, GUST_DRAW_PHASE) {
                self.wind.draw_ahead();
            }
            match self.model.step(&Inputs::new(modes, self.wind_vel)) {
                Ok(o) => out = Some(o),
                Err(_) => {
                    self.snap.counters.model_faults = self.snap.counters.model_faults.saturating_add(1);
                    self.safety.latch(fault::MODEL);
                }
            }
        }
        Step { out, tension: out.map_or(self.snap.tension, |o| o.tension) }
    }

    /// The assists at 100 Hz, from the state after this tick's step: the trolley's
    /// acceleration and soft landing's cap in one slot, the gantry's in another. Switched off, they keep
    /// only the steady-deflection estimate (no probe, no cap).
    fn assist(&mut self, now: u64, step: &Step, lever: &LeverState, sup: &Supervision, set: AssistSet) {
        // The gantry's in a slot of its own: both in one tick would make it the worst tick.
        let gantry = schedule::at(now, SCORE_DIVIDER, GANTRY_ASSIST_PHASE);
        if !(gantry || schedule::at(now, SCORE_DIVIDER, ASSIST_PHASE)) {
            return;
        }
        let st = *self.model.state();
        let contact = *self.model.contact();
        let acc = step.out.map_or([0.0; 5], |o| o.acc);
        let target = self.spreader.active_target();
        let (m, k) = if gantry { (Mechanism::Gantry, 1) } else { (Mechanism::Trolley, 0) };
        let follow = sup.armed[m] && sup.permitted;
        let i = TravelInputs {
            l: st.l(),
            ld: st.ld(),
            lever: if follow { lever.demand[m] } else { 0.0 },
            v_lim: if gantry { self.lim.gantry.v_max } else { self.lim.trolley.v_max },
            pos: if gantry { st.y() } else { st.x() },
            speed: if gantry { st.yd() } else { st.xd() },
            angle: if gantry { st.theta() } else { st.phi() },
            rate: if gantry { st.thetad() } else { st.phid() },
            angle_acc: if gantry { acc[4] } else { acc[3] },
            drive_acc: if gantry { acc[1] } else { acc[0] },
            target: target.and_then(|t| t.get(k).copied()),
            hanging: !(contact.landed || contact.slack),
        };
        self.assists.update_travel(m, set, &i, self.lim.g);
        if !gantry && set.soft_landing {
            let [trolley, gantry] = self.assists.travel_axes();
            let cc = self.model.coefficients().contact;
            let clearance = assists::landing_clearance(
                self.model.layout(),
                self.model.payload_position(),
                &cc,
                [trolley.swing(), gantry.swing()],
                st.ld(),
            );
            // How much faster than the rope the swing carries the load down now.
            let swing_down = -self.model.payload_velocity()[2] - st.ld();
            self.assists.update_landing(set, clearance, swing_down);
        } else if !gantry {
            self.assists.update_landing(set, None, 0.0);
        }
    }

    /// Twistlocks and the move score at 100 Hz, on a tick that encodes no frame: a button
    /// acts within 10 ms after its 20 ms debounce; landings are judged from `down`, which
    /// has no micro-bounces. Between samples the status stands (its event is cleared).
    fn train(&mut self, now: u64, pins: &InputSnapshot) -> Training {
        let contact = *self.model.contact();
        if !schedule::at(now, SCORE_DIVIDER, SCORE_PHASE) {
            return Training { contact, sampled: false, score: None };
        }
        let spreader = self.spreader.update(&mut self.model, pins.lock, pins.unlock);
        let st = self.model.state();
        let (phi, theta) = (st.phi(), st.theta());
        let sample = ScoreSample {
            t: now as f32 * crate::TICK_S,
            landed: contact.down,
            locked: spreader.locked,
            swing: model_core::Real::sqrt(phi * phi + theta * theta),
            payload_vz: self.model.payload_velocity()[2],
            // A lock or unlock since the last sample moved the target on: its move is
            // judged against the target it completed.
            align_err: if spreader.locked != self.sampled_locked {
                spreader.done_align_err
            } else {
                spreader.align_err
            },
            collision: contact.collision,
            assists: self.snap.assists,
        };
        self.sampled_locked = spreader.locked;
        let score = self.scorer.update(&sample);
        if let Some(s) = score {
            self.link.send_score(now, &s);
        }
        Training { contact, sampled: true, score }
    }

    /// The cab vibration model, the cue, and the seat cylinder's command and outputs.
    fn drive_cylinder(
        &mut self,
        step: &Step,
        sensed: &Sensed,
        sup: &Supervision,
        host: &Host,
    ) -> CylinderOut {
        let st = *self.model.state();
        let acc = step.out.map_or([0.0; 5], |o| o.acc);
        let cab_acc = self.vibration.step(&VibrationInput {
            x: st.x(),
            xd: st.xd(),
            xdd: acc[0],
            y: st.y(),
            yd: st.yd(),
            ydd: acc[1],
            tension: step.tension,
        });
        let cue_in = CueInput {
            tension: step.tension,
            acc,
            speed: [st.xd(), st.yd()],
            pos: [st.x(), st.y()],
            cab_acc,
        };
        let cue_target = self.cue.target(&cue_in);
        let running = matches!(sup.state, CtrlMode::Ready | CtrlMode::Running);
        let cyl = self.cylinder.step(&CylInputs {
            target: cue_target,
            feedback: sensed.feedback,
            ready: sensed.pins.servo_ready,
            end_switch: sensed.pins.end_switch,
            estop_open: !sensed.pins.estop_closed,
            shutdown: sup.emergency,
            hold_neutral: !running || !host.permit || host.frozen,
            reset: sup.reset,
            key: self.safety.key(),
        });
        if cyl.faults != 0 {
            self.safety.latch(cyl.faults);
        }
        if self.cylinder.mode() != CylMode::Active {
            self.cue.reset();
        }
        let mut io_ok = write_pin(&mut self.io.servo_enable, cyl.enable);
        let max = self.io.pwm.max_duty_cycle();
        io_ok &= self.io.pwm.set_duty_cycle(self.cylinder.duty(max)).is_ok();
        CylinderOut { enable: cyl.enable, io_ok }
    }

    /// Active alarms, and the lamp (any fault, or any alarm but the zero interlock's).
    /// Returns the alarms and whether the lamp was written.
    fn annunciate(
        &mut self,
        now: u64,
        s: &Sensors,
        sup: &Supervision,
        d: &Demands,
        lever: &LeverState,
        host: &Host,
    ) -> (u16, bool) {
        let mut alarms = 0u16;
        let flag = |a: &mut u16, on: bool, bit: u16| {
            if on {
                *a |= bit;
            }
        };
        flag(&mut alarms, s.overload, alarm::OVERLOAD);
        flag(&mut alarms, s.wind_stop, alarm::WIND);
        flag(&mut alarms, self.cfg.require_host && !host.ok, alarm::HOST_LOST);
        let running = matches!(sup.state, CtrlMode::Ready | CtrlMode::Running);
        flag(
            &mut alarms,
            sup.state == CtrlMode::WaitLeversZero || (running && self.zero.waiting()),
            alarm::ZERO_INTERLOCK,
        );
        flag(&mut alarms, d.slowdown, alarm::SLOWDOWN);
        flag(&mut alarms, lever.faults.any(|f| *f), alarm::LEVER);
        flag(&mut alarms, self.link.recent_drop(now), alarm::CAN_TX_DROP);
        flag(&mut alarms, self.link.recent_reject(now), alarm::CAN_RX_REJECT);
        let faults = self.safety.faults();
        let lamp = write_pin(&mut self.io.lamp, faults != 0 || alarms & !alarm::ZERO_INTERLOCK != 0);
        (alarms, lamp)
    }

    /// The snapshot of this tick, then the broadcast from it and CAN out.
    #[allow(clippy::too_many_arguments)]
    fn publish(
        &mut self,
        now: u64,
        alarms: u16,
        host: &Host,
        sensed: &Sensed,
        lever: &LeverState,
        s: &Sensors,
        sup: &Supervision,
        d: &Demands,
        step: &Step,
        t: &Training,
        enable: bool,
    ) {
        let drives = self.drives.each_ref();
        let v_ref = drives.map(|d| d.v_ref());
        let n0 = drives.map(|d| d.n0());
        let brakes = drives.map(|d| d.brake());
        let payload = self.model.payload_position();
        let cylinder = CylinderSnapshot {
            cmd: self.cylinder.cmd(),
            vel: self.cylinder.vel(),
            feedback: sensed.feedback,
            cue_acc: self.cue.cue_acc(),
            enable,
            ready: sensed.pins.servo_ready,
            homed: self.cylinder.homed(),
            end_switch: sensed.pins.end_switch,
            mode: self.cylinder.mode(),
        };
        // Field by field into the snapshot in place: a new `Snapshot` built and moved in
        // would cost every tick its size in loads and stores. The timing fields are `end`'s.
        let snap = &mut self.snap;
        snap.tick = now;
        snap.mode = sup.state;
        snap.faults = self.safety.faults();
        snap.alarms = alarms;
        snap.inputs = sensed.pins;
        snap.levers = lever.demand;
        snap.lever_faults = lever.faults;
        snap.levers_zero = sup.levers_zero;
        snap.targets = d.targets;
        snap.v_ref = v_ref;
        snap.n0 = n0;
        snap.brakes = brakes;
        snap.brake_open = brakes.map(|b| b == Brake::Open);
        if let Some(o) = step.out {
            snap.modes = o.modes;
        }
        snap.zones = d.zones;
        snap.model = *self.model.state();
        snap.payload = payload;
        snap.tension = step.tension;
        snap.slack = step.tension < 0.1 * self.lim.spreader_mass * self.lim.g;
        snap.landed = t.contact.down;
        snap.spreader = *self.spreader.status();
        if !t.sampled {
            snap.spreader.event = None;
        }
        snap.moves += u32::from(t.score.is_some());
        if t.score.is_some() {
            snap.last_score = t.score;
        }
        snap.load_estimate = self.overload.estimate();
        snap.hoist_speed_limit = d.hoist_limit;
        snap.wind = self.wind_vel;
        snap.wind_mean = s.wind_mean;
        snap.overload = s.overload;
        snap.wind_stop = s.wind_stop;
        snap.host_ok = host.ok;
        snap.frozen = host.frozen;
        snap.inject = host.inject;
        snap.assists = host.assists;
        snap.cylinder = cylinder;
        // The counters are kept in the snapshot; `end` completes them (the broadcast reads
        // only the overruns, which only `end` counts).
        self.link.broadcast(now, &self.snap);
        self.flush_tx();
    }

    /// Timing: an overrunning tick does not feed the watchdog; a tick (or gap) longer than two
    /// periods, overruns bunched in a short window (alternating with good ticks too) or above
    /// 1 % of a second's ticks latch the timing fault.
    fn end(&mut self, start: &TickStart, inj: u16) {
        let now = start.now;
        let dur = self.io.clock.now_us().wrapping_sub(start.t0_us);
        let overrun = dur > TICK_US || start.missed || inj & inject::TICK_OVERRUN != 0;
        if now.is_multiple_of(TICK_TIME_WINDOW) {
            self.window_max_us = 0;
        }
        self.window_max_us = self.window_max_us.max(dur);
        self.snap.tick_time_us = dur;
        self.snap.tick_time_max_us = self.window_max_us;
        self.snap.cpu_load_percent = dur as f32 * (100.0 / TICK_US as f32);
        if overrun {
            self.snap.counters.overruns = self.snap.counters.overruns.saturating_add(1);
            self.snap.counters.watchdog_skipped = self.snap.counters.watchdog_skipped.saturating_add(1);
        } else {
            self.io.watchdog.feed();
        }
        let bunched = self.overruns_recent.push(overrun) >= self.lim.overrun_fault_count;
        // Judged on an overrun only: a reset is not refused for a second of past overruns.
        let frequent = overrun && self.overrun_rate.event(now);
        if bunched || frequent || start.stalled || dur > self.lim.long_tick_us {
            self.safety.latch(fault::TIMING);
        }
        self.snap.faults = self.safety.faults();
        self.snap.counters.resets_refused = self.safety.resets_refused();
        self.snap.counters.link = self.link.counters;
        self.tick = now.wrapping_add(1);
    }

    /// Applies the latest instructor command; returns (frozen, injection bits, assists).
    fn apply_instructor(&mut self) -> (bool, u16, AssistSet) {
        let Some(cmd) = self.link.instructor().copied() else {
            return (false, 0, AssistSet::NONE);
        };
        let setting = (cmd.wind_mean, cmd.wind_dir, cmd.gust);
        if setting != self.wind_setting {
            // exp/sin/cos here run only when the instructor changes the wind.
            self.wind.set(cmd.wind_mean, cmd.wind_dir, cmd.gust, WIND_DIVIDER as f32 * crate::TICK_S);
            self.wind_setting = setting;
        }
        let assists = AssistSet::from_bits(cmd.assists);
        (cmd.freeze, cmd.fault_inject & inject::ALL, assists)
    }

    /// Hands queued frames to the CAN controller until it is busy.
    fn flush_tx(&mut self) {
        // Only after a bus-off: on a merely slow bus a waiting frame is the newest there is.
        if self.link.take_backlog() && self.io.can.was_bus_off() {
            self.link.supersede(self.tick);
            let n = self.io.can.abort_waiting(link::in_state_cycle);
            self.link.count_superseded(n, self.tick);
        }
        // A status still waiting for the bus is older than the one just queued.
        if self.link.take_status_renewed() {
            let n = self.io.can.abort_waiting(link::is_status);
            self.link.count_superseded(n, self.tick);
        }
        while let Some((place, f)) = self.link.next_tx() {
            let hw = embedded_can::StandardId::new(f.id)
                .and_then(|sid| <<B::Can as Can>::Frame as embedded_can::Frame>::new(sid, f.payload()));
            let Some(hw) = hw else {
                self.link.take(place);
                continue;
            };
            match self.io.can.transmit(&hw) {
                Ok(None) => self.link.take(place),
                // A lower-priority frame was pushed out of its mailbox: send it later.
                Ok(Some(back)) => {
                    self.link.take(place);
                    if let Some(b) = Frame::from_can(&back) {
                        self.link.unpop(b);
                    }
                    break;
                }
                // Busy: the frame keeps its place.
                Err(nb::Error::WouldBlock) => break,
                Err(nb::Error::Other(_)) => {
                    self.link.take(place);
                    self.link.counters.tx_errors = self.link.counters.tx_errors.saturating_add(1);
                    break;
                }
            }
        }
    }

    fn beyond_final_now(&self) -> Axes<bool> {
        let s = self.model.state();
        let pos = Axes::new(s.l(), s.x(), s.y());
        let axes = Axes::new(&self.lim.hoist, &self.lim.trolley, &self.lim.gantry);
        axes.zip(pos).zip(SENSE).map(|((a, p), sense)| zones::limit(a, p, 0.0, sense).beyond_final)
    }

    /// The state after the last tick.
    pub fn snapshot(&self) -> &Snapshot {
        &self.snap
    }
    /// Ticks completed.
    pub fn ticks(&self) -> u64 {
        self.tick
    }
    /// The limits table in use.
    pub fn limits(&self) -> &Limits {
        &self.lim
    }
    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.cfg
    }
    /// The crane model (read-only: the controller owns its stepping).
    pub fn model(&self) -> &Model<f32> {
        &self.model
    }
    /// The hardware, e.g. for emulated inputs in tests.
    pub fn io(&self) -> &Io<B> {
        &self.io
    }
    /// The hardware, mutable.
    pub fn io_mut(&mut self) -> &mut Io<B> {
        &mut self.io
    }
    /// The cab vibration model.
    pub fn vibration(&self) -> &Vibration<f32> {
        &self.vibration
    }
    /// The motion cue.
    pub fn cue(&self) -> &C {
        &self.cue
    }
    /// The travel assists (trolley, gantry): positioning engaged, its error (what the cab's
    /// target display shows), the steady deflection.
    pub fn travel_assists(&self) -> &[Travel; 2] {
        self.assists.travel_axes()
    }
    /// The safety envelope (assist permits and stop windows per axis).
    pub fn envelope(&self) -> &Envelope {
        &self.envelope
    }
    /// The CAN link (queues and counters).
    pub fn link(&self) -> &Link {
        &self.link
    }
    /// Takes the hardware back.
    pub fn into_io(self) -> Io<B> {
        self.io
    }
}

/// The vibration model's defaults with the legs and the outreach tip of this crane; its
/// coefficient update runs in the schedule's quiet slot.
pub fn vibration_params(p: &Params) -> VibrationParams {
    VibrationParams {
        x_tip: p.structure.x_max,
        update_every: VIBRATION_EVERY,
        update_phase: QUIET_PHASE,
        ..VibrationParams::default()
    }
}
