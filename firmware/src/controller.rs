//! The [`Controller`]: one [`Controller::tick`] per 1 ms, and the [`Snapshot`] of its state.
//!
//! Tick order: CAN in → inputs → levers → interlocks and safety → drive references and
//! brakes → one model-core f32 RK4 step → cue and cylinder command → outputs → CAN out →
//! timing and watchdog. The cue step runs the cab vibration model, then the cue (by default
//! the [`Washout`]). The model's tension and positions are the crane logic's sensors.

use crate::cueing::{Washout, WashoutParams};
use crate::cylinder::{Cue, CueInput, CylInputs, CylMode, Cylinder};
use crate::drives::{Brake, Command, Drive};
use crate::interlocks::{Overload, WindGuard};
use crate::io::{read_pin, write_pin, Board, Clock, CylinderFeedback, Io, LeverAdc, Watchdog};
use crate::levers::{AxisConfig, Levers};
use crate::limits::{Axis, Limits};
use crate::link::{Link, LinkCounters, RX_PER_TICK};
use crate::safety::{self, Safety, State as Mode};
use crate::scoring::{MoveScore, ScoreSample, Scorer};
use crate::spreader::{Bay, Spreader, Status as SpreaderStatus, DEFAULT_TOLERANCE};
use crate::zones::{self, Zone};
use embedded_can::nb::Can;
use embedded_hal::pwm::SetDutyCycle;
use model_core::{
    Effective, Inputs, Model, ParamError, Params, State, Vibration, VibrationInput, VibrationParams, Wind,
};
use protocol::{alarm, fault, inject, Frame};

/// Model steps between gust updates (the gust filter runs at 100 Hz).
pub const WIND_DIVIDER: u64 = 10;
/// Ticks between move-score samples (100 Hz) and the tick of each period they take: one
/// after the broadcast's quiet tick, which encodes no frame either.
pub const SCORE_DIVIDER: u32 = 10;
/// See [`SCORE_DIVIDER`].
pub const SCORE_PHASE: u32 = crate::link::QUIET_PHASE + 1;
const _: () = assert!(
    SCORE_PHASE < SCORE_DIVIDER && SCORE_DIVIDER == <protocol::CtrlStatus as protocol::CanMessage>::PERIOD_MS
);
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

/// What the controller is built from.
#[derive(Clone, Copy, Debug)]
pub struct Config {
    /// The crane (model-core parameter set); [`Limits`] are derived from it.
    pub params: Params,
    /// Lever calibrations: hoist, trolley, gantry.
    pub levers: [AxisConfig; 3],
    /// Model state at power-on.
    pub initial: State<f32>,
    /// Seed of the gust generator.
    pub wind_seed: u64,
    /// Motion needs the host heartbeat (false for a cab without a host).
    pub require_host: bool,
    /// Supports the payload can land on and the targets of the moves.
    pub bay: Bay,
    /// A container is on the spreader at power-on.
    pub loaded: bool,
    /// Twistlocks lock only within this distance of the target in x and in y [m].
    pub align_tolerance: f32,
}

impl Config {
    /// The default crane, trolley at x = 0, gantry at y = 50 m, rope 20 m, default levers.
    pub fn default_crane() -> Self {
        Config {
            params: Params::default_crane(),
            levers: [AxisConfig::default(); 3],
            initial: State::at_rest(0.0, 50.0, 20.0),
            wind_seed: 1,
            require_host: true,
            bay: Bay::empty(),
            loaded: true,
            align_tolerance: DEFAULT_TOLERANCE,
        }
    }
}

/// Raw inputs as read this tick (after fault injection).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct InputSnapshot {
    /// Lever ADC counts: hoist, trolley, gantry.
    pub raw: [u16; 3],
    /// E-stop loop closed (raw).
    pub estop_closed: bool,
    /// Reset button (raw).
    pub reset: bool,
    /// Key switch (raw).
    pub key: bool,
    /// Servo ready.
    pub servo_ready: bool,
    /// Cylinder end switch.
    pub end_switch: bool,
    /// Twistlock lock button.
    pub lock: bool,
    /// Twistlock unlock button.
    pub unlock: bool,
}

/// The cylinder's part of the snapshot.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CylinderSnapshot {
    /// Position command [m from neutral].
    pub cmd: f32,
    /// Command velocity [m/s].
    pub vel: f32,
    /// Measured position [m].
    pub feedback: f32,
    /// Cue acceleration [m/s²].
    pub cue_acc: f32,
    /// Enable output.
    pub enable: bool,
    /// Servo ready input.
    pub ready: bool,
    /// Homed since last enable.
    pub homed: bool,
    /// End switch input.
    pub end_switch: bool,
    /// Service state.
    pub mode: CylMode,
}

/// Controller counters (saturating).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Ticks that overran their period or followed a missed one.
    pub overruns: u32,
    /// Ticks the watchdog was not fed.
    pub watchdog_skipped: u32,
    /// Model steps rejected with a fault.
    pub model_faults: u32,
    /// Pin or PWM driver errors.
    pub io_errors: u32,
    /// Resets refused (e-stop open or a lever off zero).
    pub resets_refused: u32,
    /// CAN link counters.
    pub link: LinkCounters,
}

/// Everything a test or the SITL CSV wants to see, by value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Snapshot {
    /// Ticks completed since power-on (the time base: t = tick · 1 ms).
    pub tick: u64,
    /// Safety state.
    pub mode: Mode,
    /// Latched faults (`protocol::fault` bits).
    pub faults: u16,
    /// Active alarms (`protocol::alarm` bits).
    pub alarms: u16,
    /// Inputs as read.
    pub inputs: InputSnapshot,
    /// Processed lever demands in −1…1: hoist (+ = up), trolley, gantry.
    pub levers: [f32; 3],
    /// Lever axis faults latched.
    pub lever_faults: [bool; 3],
    /// Zero interlock satisfied (every healthy lever in neutral).
    pub levers_zero: bool,
    /// Speed targets after every limit [m/s]: hoist (+ = up), trolley, gantry.
    pub targets: [f32; 3],
    /// Ramped speed references [m/s].
    pub v_ref: [f32; 3],
    /// Drive n0 [rpm].
    pub n0: [f32; 3],
    /// Brake states.
    pub brakes: [Brake; 3],
    /// Brake open.
    pub brake_open: [bool; 3],
    /// Mode each mechanism had in the last model step.
    pub modes: [Effective; 3],
    /// Zone each mechanism is in.
    pub zones: [Zone; 3],
    /// Model state (x, ẋ, y, ẏ, l, l̇, φ, φ̇, θ, θ̇).
    pub model: [f32; 10],
    /// Payload position (X, Y, Z) [m].
    pub payload: [f32; 3],
    /// Rope tension [N] (at the last step's start).
    pub tension: f32,
    /// Rope slack (tension below a tenth of the spreader's weight).
    pub slack: bool,
    /// Payload standing on a support (model contact, without micro-bounces).
    pub landed: bool,
    /// Twistlocks, target and alignment.
    pub spreader: SpreaderStatus,
    /// Moves completed (picks and places scored).
    pub moves: u32,
    /// The score of the last completed move.
    pub last_score: Option<MoveScore>,
    /// Load under the spreader, filtered [kg].
    pub load_estimate: f32,
    /// Hoist speed limit for that load [m/s].
    pub hoist_speed_limit: f32,
    /// Wind velocity given to the model (X, Y) [m/s].
    pub wind: [f32; 2],
    /// Mean wind as measured [m/s].
    pub wind_mean: f32,
    /// Overload active.
    pub overload: bool,
    /// Wind stop active.
    pub wind_stop: bool,
    /// Host heartbeat present.
    pub host_ok: bool,
    /// Simulation frozen by the instructor.
    pub frozen: bool,
    /// Fault-injection bits in force.
    pub inject: u16,
    /// Cylinder.
    pub cylinder: CylinderSnapshot,
    /// Counters.
    pub counters: Counters,
    /// Last tick's execution time [µs].
    pub tick_time_us: u32,
    /// Longest tick in the current 100 ms window [µs].
    pub tick_time_max_us: u32,
    /// Last tick's time over the period [%].
    pub cpu_load_percent: f32,
}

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
    drives: [Drive; 3],
    safety: Safety,
    overload: Overload,
    wind_guard: WindGuard,
    cylinder: Cylinder,
    vibration: Vibration<f32>,
    cue: C,
    link: Link,
    spreader: Spreader,
    scorer: Scorer,
    /// Lock state at the last score sample.
    sampled_locked: bool,
    tick: u64,
    snap: Snapshot,
    beyond_final: [bool; 3],
    last_start_us: Option<u32>,
    consecutive_overruns: u32,
    window_max_us: u32,
    counters: Counters,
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
            drives: [
                drive(Axis { v_max: lim.hoist_v_empty, ..lim.hoist }),
                drive(lim.trolley),
                drive(lim.gantry),
            ],
            safety: Safety::new(lim.estop_debounce_ticks, lim.input_debounce_ticks),
            overload: Overload::new(tension / lim.g - lim.spreader_mass),
            wind_guard: WindGuard::default(),
            cylinder: Cylinder::new(lim.cylinder),
            vibration: Vibration::new(vibration_params(&cfg.params), cfg.wind_seed ^ VIBRATION_SEED),
            cue,
            link: Link::new(lim.heartbeat_timeout_ticks),
            spreader: Spreader::new(
                &cfg.bay,
                cfg.align_tolerance,
                lim.input_debounce_ticks.div_ceil(SCORE_DIVIDER),
                cfg.loaded,
            ),
            scorer: Scorer::default(),
            sampled_locked: cfg.loaded,
            tick: 0,
            snap: empty_snapshot(),
            beyond_final: [false; 3],
            last_start_us: None,
            consecutive_overruns: 0,
            window_max_us: 0,
            counters: Counters::default(),
        };
        c.snap.tension = tension;
        c.snap.model = cfg.initial.to_array();
        c.beyond_final = c.beyond_final_now();
        c.snap.mode = c.safety.state();
        Ok(c)
    }

    /// One 1 ms tick. Never blocks, never panics.
    pub fn tick(&mut self) {
        let t0 = self.io.clock.now_us();
        let missed = self.last_start_us.is_some_and(|p| t0.wrapping_sub(p) > MISSED_TICK_US);
        self.last_start_us = Some(t0);
        let now = self.tick;

        // CAN in.
        let inj_prev = self.snap.inject;
        for _ in 0..RX_PER_TICK {
            match self.io.can.receive() {
                Ok(f) => match Frame::from_can(&f) {
                    Some(pf) => self.link.receive(&pf, now, inj_prev & inject::HOST_LOSS != 0),
                    None => self.counters.link.rx_ignored = self.counters.link.rx_ignored.saturating_add(1),
                },
                Err(nb::Error::WouldBlock) => break,
                Err(nb::Error::Other(_)) => {
                    self.link.counters.rx_errors = self.link.counters.rx_errors.saturating_add(1);
                    break;
                }
            }
        }
        let host_ok = self.link.supervise(now);
        let host_permit = host_ok || !self.cfg.require_host;
        let (frozen, inj) = self.apply_instructor();

        // Inputs, with injected faults.
        let mut raw = self.io.adc.sample();
        if inj & inject::LEVER_HOIST_BREAK != 0 {
            raw[0] = 0;
        }
        if inj & inject::LEVER_TROLLEY_BREAK != 0 {
            raw[1] = 0;
        }
        if inj & inject::LEVER_GANTRY_BREAK != 0 {
            raw[2] = 0;
        }
        if inj & inject::LEVER_HOIST_SHORT != 0 {
            raw[0] = 4095;
        }
        // A pin that cannot be read reads as its unsafe-to-ignore level.
        let estop_closed = read_pin(&mut self.io.estop, false) && inj & inject::ESTOP == 0;
        let reset = read_pin(&mut self.io.reset, false);
        let key = read_pin(&mut self.io.key, false);
        let lock = read_pin(&mut self.io.lock, false);
        let unlock = read_pin(&mut self.io.unlock, false);
        let ready = read_pin(&mut self.io.servo_ready, false) && inj & inject::SERVO_NOT_READY == 0;
        let end_switch = read_pin(&mut self.io.end_switch, true) || inj & inject::CYL_END_SWITCH != 0;
        let mut feedback = self.io.feedback.position();
        if inj & inject::CYL_FOLLOWING != 0 {
            feedback += INJECT_FOLLOWING;
        }

        // Levers.
        let lever = self.levers.update(raw);
        let lf = self.levers.faults();
        let lever_bits = [fault::LEVER_HOIST, fault::LEVER_TROLLEY, fault::LEVER_GANTRY];
        for (f, b) in lf.iter().zip(lever_bits) {
            if *f {
                self.safety.latch(b);
            }
        }

        // Sensors: the model is the crane.
        let st = *self.model.state();
        let tension = self.snap.tension;
        let load_gain = if inj & inject::OVERLOAD_SENSOR != 0 { INJECT_LOAD_GAIN } else { 1.0 };
        let overload = self.overload.update(tension * load_gain, &self.lim);
        let wind_mean = if inj & inject::WIND_SENSOR != 0 { INJECT_WIND } else { self.wind.mean_speed() };
        let wind_stop = self.wind_guard.update(wind_mean, &self.lim);

        // Safety.
        let levers_zero = self.levers.all_at_zero();
        let state = self.safety.update(&safety::Inputs {
            estop_closed,
            reset_button: reset,
            reset_remote: self.link.take_reset(),
            key,
            levers_zero,
            host_ok: host_permit,
            all_stopped: self.drives.iter().all(Drive::is_stopped),
        });
        if self.safety.reset_accepted() {
            self.levers.reset();
            self.model.clear_faults();
        }
        let emergency = self.safety.emergency();
        let permitted = self.safety.motion_permitted(self.safety.key() && host_permit);

        // Targets and drives.
        let contact = *self.model.contact();
        let mut hoist_limit = self.lim.hoist_speed_for_load(self.overload.estimate());
        // Slack rope or standing on a support: the load cell does not see the load yet.
        if contact.landed || contact.slack {
            hoist_limit = hoist_limit.min(self.lim.hoist_creep);
        }
        let v_lim = [hoist_limit, self.lim.trolley.v_max, self.lim.gantry.v_max];
        let pos = [st.l(), st.x(), st.y()];
        let sense = [-1.0, 1.0, 1.0];
        let speed = [-st.ld(), st.xd(), st.yd()];
        let hold = [self.lim.hoist_load_factor * tension / self.lim.hoist.k.max(1e-3), 0.0, 0.0];
        let mut targets = [0.0f32; 3];
        let mut zone = [Zone::Free; 3];
        let mut modes = [model_core::Mode::Braking; 3];
        let mut slowdown = false;
        for i in 0..3 {
            let (Some(d), Some(t), Some(z), Some(m)) =
                (self.drives.get_mut(i), targets.get_mut(i), zone.get_mut(i), modes.get_mut(i))
            else {
                continue;
            };
            let l = lever.get(i).copied().unwrap_or(0.0);
            let mut v = if permitted { l * v_lim.get(i).copied().unwrap_or(0.0) } else { 0.0 };
            if i == 0 && overload {
                v = v.min(0.0);
            }
            // Slack-rope stop: no lowering once the rope lies slack on a landed spreader.
            if i == 0 && contact.landed && contact.slack {
                v = v.max(0.0);
            }
            if i == 2 && wind_stop {
                v = 0.0;
            }
            let p = pos.get(i).copied().unwrap_or(f32::NAN);
            let s = sense.get(i).copied().unwrap_or(1.0);
            let r = zones::limit(d.axis(), p, v, s);
            let was = self.beyond_final.get(i).copied().unwrap_or(false);
            if r.beyond_final && !was {
                self.safety.latch(fault::FINAL_LIMIT);
            }
            if let Some(b) = self.beyond_final.get_mut(i) {
                *b = r.beyond_final;
            }
            slowdown |= r.zone == Zone::Slowdown;
            *t = r.target;
            *z = r.zone;
            if !frozen || emergency {
                *m = d.update(&Command {
                    target: r.target,
                    speed: speed.get(i).copied().unwrap_or(0.0),
                    hold_rpm: hold.get(i).copied().unwrap_or(0.0),
                    emergency,
                });
            } else {
                *m = match d.brake() {
                    Brake::Open => model_core::Mode::Motor { n0: d.n0() },
                    _ => model_core::Mode::Braking,
                };
            }
        }

        // One model step.
        let mut out = None;
        if !frozen {
            if now.is_multiple_of(WIND_DIVIDER) {
                self.wind_vel = self.wind.step();
            }
            let inputs = Inputs { hoist: modes[0], trolley: modes[1], gantry: modes[2], wind: self.wind_vel };
            match self.model.step(&inputs) {
                Ok(o) => out = Some(o),
                Err(_) => {
                    self.counters.model_faults = self.counters.model_faults.saturating_add(1);
                    self.safety.latch(fault::MODEL);
                }
            }
        }
        let tension_now = out.map_or(self.snap.tension, |o| o.tension);

        // Twistlocks and the move score at 100 Hz, on a tick that encodes no frame: a button
        // acts within 10 ms after its 20 ms debounce; landings are judged from `down`, which
        // has no micro-bounces. Between samples the status stands (its event is cleared).
        let contact = *self.model.contact();
        let mut score = None;
        let sample_tick = now % u64::from(SCORE_DIVIDER) == u64::from(SCORE_PHASE);
        let spreader = if sample_tick {
            self.spreader.update(&mut self.model, lock, unlock)
        } else {
            SpreaderStatus { event: None, ..*self.spreader.status() }
        };
        if sample_tick {
            let st_now = self.model.state();
            let (phi, theta) = (st_now.phi(), st_now.theta());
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
            };
            self.sampled_locked = spreader.locked;
            score = self.scorer.update(&sample);
            if let Some(s) = score {
                self.link.send_score(now, &s);
            }
        }

        // Cue and cylinder.
        let st = *self.model.state();
        let acc = out.map_or([0.0; 5], |o| o.acc);
        let cab_acc = self.vibration.step(&VibrationInput {
            x: st.x(),
            xd: st.xd(),
            xdd: acc[0],
            y: st.y(),
            yd: st.yd(),
            ydd: acc[1],
            tension: tension_now,
        });
        let cue_in =
            CueInput { tension: tension_now, acc, speed: [st.xd(), st.yd()], pos: [st.x(), st.y()], cab_acc };
        let cue_target = self.cue.target(&cue_in);
        let running = matches!(state, Mode::Ready | Mode::Running);
        let cyl = self.cylinder.step(&CylInputs {
            target: cue_target,
            feedback,
            ready,
            end_switch,
            estop_open: !estop_closed,
            shutdown: emergency,
            hold_neutral: !running || !host_permit || frozen,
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

        // Alarms and the lamp.
        let mut alarms = 0u16;
        let flag = |a: &mut u16, on: bool, bit: u16| {
            if on {
                *a |= bit;
            }
        };
        flag(&mut alarms, overload, alarm::OVERLOAD);
        flag(&mut alarms, wind_stop, alarm::WIND);
        flag(&mut alarms, self.cfg.require_host && !host_ok, alarm::HOST_LOST);
        flag(&mut alarms, state == Mode::WaitLeversZero, alarm::ZERO_INTERLOCK);
        flag(&mut alarms, slowdown, alarm::SLOWDOWN);
        flag(&mut alarms, lf.iter().any(|f| *f), alarm::LEVER);
        flag(&mut alarms, self.link.recent_drop(now), alarm::CAN_TX_DROP);
        flag(&mut alarms, self.link.recent_reject(now), alarm::CAN_RX_REJECT);
        let faults = self.safety.faults();
        io_ok &= write_pin(&mut self.io.lamp, faults != 0 || alarms & !alarm::ZERO_INTERLOCK != 0);
        if !io_ok {
            self.counters.io_errors = self.counters.io_errors.saturating_add(1);
        }

        // Snapshot, then the broadcast from it.
        let payload = self.model.payload_position();
        self.counters.resets_refused = self.safety.resets_refused();
        self.counters.link = self.link.counters;
        self.snap = Snapshot {
            tick: now,
            mode: state,
            faults,
            alarms,
            inputs: InputSnapshot {
                raw,
                estop_closed,
                reset,
                key,
                servo_ready: ready,
                end_switch,
                lock,
                unlock,
            },
            levers: lever,
            lever_faults: lf,
            levers_zero,
            targets,
            v_ref: self.drives.each_ref().map(Drive::v_ref),
            n0: self.drives.each_ref().map(Drive::n0),
            brakes: self.drives.each_ref().map(Drive::brake),
            brake_open: self.drives.each_ref().map(|d| d.brake() == Brake::Open),
            modes: out.map_or(self.snap.modes, |o| o.modes),
            zones: zone,
            model: st.to_array(),
            payload,
            tension: tension_now,
            slack: tension_now < 0.1 * self.lim.spreader_mass * self.lim.g,
            landed: contact.down,
            spreader,
            moves: self.snap.moves + u32::from(score.is_some()),
            last_score: score.or(self.snap.last_score),
            load_estimate: self.overload.estimate(),
            hoist_speed_limit: hoist_limit,
            wind: self.wind_vel,
            wind_mean,
            overload,
            wind_stop,
            host_ok,
            frozen,
            inject: inj,
            cylinder: CylinderSnapshot {
                cmd: self.cylinder.cmd(),
                vel: self.cylinder.vel(),
                feedback,
                cue_acc: self.cue.cue_acc(),
                enable: cyl.enable,
                ready,
                homed: self.cylinder.homed(),
                end_switch,
                mode: self.cylinder.mode(),
            },
            counters: self.counters,
            tick_time_us: self.snap.tick_time_us,
            tick_time_max_us: self.snap.tick_time_max_us,
            cpu_load_percent: self.snap.cpu_load_percent,
        };
        self.link.broadcast(now, &self.snap);
        self.flush_tx();

        // Timing: an overrunning tick does not feed the watchdog.
        let dur = self.io.clock.now_us().wrapping_sub(t0);
        let overrun = dur > TICK_US || missed || inj & inject::TICK_OVERRUN != 0;
        if now.is_multiple_of(100) {
            self.window_max_us = 0;
        }
        self.window_max_us = self.window_max_us.max(dur);
        self.snap.tick_time_us = dur;
        self.snap.tick_time_max_us = self.window_max_us;
        self.snap.cpu_load_percent = dur as f32 * (100.0 / TICK_US as f32);
        if overrun {
            self.counters.overruns = self.counters.overruns.saturating_add(1);
            self.counters.watchdog_skipped = self.counters.watchdog_skipped.saturating_add(1);
            self.consecutive_overruns = self.consecutive_overruns.saturating_add(1);
            if self.consecutive_overruns >= self.lim.overrun_fault_count {
                self.safety.latch(fault::TIMING);
            }
        } else {
            self.consecutive_overruns = 0;
            self.io.watchdog.feed();
        }
        self.snap.faults = self.safety.faults();
        self.snap.counters = self.counters;
        self.snap.counters.link = self.link.counters;
        self.tick = now.wrapping_add(1);
    }

    /// Applies the latest instructor command; returns (frozen, injection bits).
    fn apply_instructor(&mut self) -> (bool, u16) {
        let Some(cmd) = self.link.instructor().copied() else {
            return (false, 0);
        };
        let setting = (cmd.wind_mean, cmd.wind_dir, cmd.gust);
        if setting != self.wind_setting {
            // exp/sin/cos here run only when the instructor changes the wind.
            self.wind.set(cmd.wind_mean, cmd.wind_dir, cmd.gust, WIND_DIVIDER as f32 * crate::TICK_S);
            self.wind_setting = setting;
        }
        (cmd.freeze, cmd.fault_inject & inject::ALL)
    }

    /// Hands queued frames to the CAN controller until it is busy.
    fn flush_tx(&mut self) {
        while let Some(f) = self.link.pop() {
            let Some(sid) = embedded_can::StandardId::new(f.id) else {
                continue;
            };
            let Some(hw) = <<B::Can as Can>::Frame as embedded_can::Frame>::new(sid, f.payload()) else {
                continue;
            };
            match self.io.can.transmit(&hw) {
                Ok(None) => {}
                // A lower-priority frame was pushed out of its mailbox: send it later.
                Ok(Some(back)) => {
                    if let Some(b) = Frame::from_can(&back) {
                        self.link.unpop(b);
                    }
                    break;
                }
                Err(nb::Error::WouldBlock) => {
                    self.link.unpop(f);
                    break;
                }
                Err(nb::Error::Other(_)) => {
                    self.link.counters.tx_errors = self.link.counters.tx_errors.saturating_add(1);
                    break;
                }
            }
        }
    }

    fn beyond_final_now(&self) -> [bool; 3] {
        let s = self.model.state();
        [
            zones::limit(&self.lim.hoist, s.l(), 0.0, -1.0).beyond_final,
            zones::limit(&self.lim.trolley, s.x(), 0.0, 1.0).beyond_final,
            zones::limit(&self.lim.gantry, s.y(), 0.0, 1.0).beyond_final,
        ]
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
    /// The CAN link (queues and counters).
    pub fn link(&self) -> &Link {
        &self.link
    }
    /// Takes the hardware back.
    pub fn into_io(self) -> Io<B> {
        self.io
    }
}

/// The vibration model's defaults with the legs and the outreach tip of this crane. Its
/// coefficient update (an exp and a sin/cos) runs every 20 ticks (the trolley moves ≤ 28 mm in
/// between) at the broadcast's [`crate::link::QUIET_PHASE`], never on a tick that latches or encodes
/// CAN frames, which keeps the worst tick down.
pub fn vibration_params(p: &Params) -> VibrationParams {
    VibrationParams {
        x_tip: p.structure.x_max,
        update_every: 2 * <protocol::CtrlStatus as protocol::CanMessage>::PERIOD_MS,
        update_phase: crate::link::QUIET_PHASE,
        ..VibrationParams::default()
    }
}

fn empty_snapshot() -> Snapshot {
    Snapshot {
        tick: 0,
        mode: Mode::PowerOn,
        faults: 0,
        alarms: 0,
        inputs: InputSnapshot::default(),
        levers: [0.0; 3],
        lever_faults: [false; 3],
        levers_zero: false,
        targets: [0.0; 3],
        v_ref: [0.0; 3],
        n0: [0.0; 3],
        brakes: [Brake::Set; 3],
        brake_open: [false; 3],
        modes: [Effective::Locked; 3],
        zones: [Zone::Free; 3],
        model: [0.0; 10],
        payload: [0.0; 3],
        tension: 0.0,
        slack: false,
        landed: false,
        spreader: SpreaderStatus::default(),
        moves: 0,
        last_score: None,
        load_estimate: 0.0,
        hoist_speed_limit: 0.0,
        wind: [0.0; 2],
        wind_mean: 0.0,
        overload: false,
        wind_stop: false,
        host_ok: false,
        frozen: false,
        inject: 0,
        cylinder: CylinderSnapshot::default(),
        counters: Counters::default(),
        tick_time_us: 0,
        tick_time_max_us: 0,
        cpu_load_percent: 0.0,
    }
}
