//! The [`Snapshot`]: everything a test, the SITL CSV or the broadcast wants to see of one
//! tick, by value; and the broadcast's frames made from it.

use crate::assists::AssistSet;
use crate::cylinder::CylMode;
use crate::drives::Brake;
use crate::link::{Broadcast, LinkCounters, StateCycle, NO_TARGET};
use crate::scoring::MoveScore;
use crate::spreader::Status as SpreaderStatus;
use crate::zones::Zone;
use model_core::{Axes, Effective, State};
use protocol::{
    CtrlMode, CtrlStatus, CtrlTiming, CylinderState, GantryState, HoistState, LeverEcho, PayloadPos,
    SpreaderState, SwingState, TrolleyState,
};

/// Raw inputs as read this tick (after fault injection).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct InputSnapshot {
    /// Lever ADC counts.
    pub raw: Axes<u16>,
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
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Snapshot {
    /// Ticks completed since power-on (the time base: t = tick · 1 ms).
    pub tick: u64,
    /// Safety state.
    pub mode: CtrlMode,
    /// Latched faults (`protocol::fault` bits).
    pub faults: u16,
    /// Active alarms (`protocol::alarm` bits).
    pub alarms: u16,
    /// Inputs as read.
    pub inputs: InputSnapshot,
    /// Processed lever demands in −1…1 (hoist + = up).
    pub levers: Axes<f32>,
    /// Lever axis faults latched.
    pub lever_faults: Axes<bool>,
    /// Zero interlock satisfied (every healthy lever in neutral).
    pub levers_zero: bool,
    /// Speed targets after every limit [m/s] (hoist + = up).
    pub targets: Axes<f32>,
    /// Ramped speed references [m/s].
    pub v_ref: Axes<f32>,
    /// Drive n0 \[rpm\].
    pub n0: Axes<f32>,
    /// Brake states.
    pub brakes: Axes<Brake>,
    /// Brake open.
    pub brake_open: Axes<bool>,
    /// Mode each mechanism had in the last model step.
    pub modes: Axes<Effective>,
    /// Zone each mechanism is in.
    pub zones: Axes<Zone>,
    /// Model state after the tick's step.
    pub model: State<f32>,
    /// Payload position (X, Y, Z) \[m\].
    pub payload: [f32; 3],
    /// Rope tension \[N\] (at the last step's start).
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
    /// Load under the spreader, filtered \[kg\].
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
    /// The assists the instructor has switched on.
    pub assists: AssistSet,
    /// Cylinder.
    pub cylinder: CylinderSnapshot,
    /// Counters.
    pub counters: Counters,
    /// Last tick's execution time \[µs\].
    pub tick_time_us: u32,
    /// Longest tick in the current 100 ms window \[µs\].
    pub tick_time_max_us: u32,
    /// Last tick's time over the period [%].
    pub cpu_load_percent: f32,
}

impl Broadcast for Snapshot {
    fn state_cycle(&self, seq: u16) -> StateCycle {
        let s = self;
        let st = &s.model;
        StateCycle {
            ctrl_status: CtrlStatus {
                mode: s.mode,
                faults: s.faults,
                alarms: s.alarms,
                cpu_load: s.cpu_load_percent,
                frozen: s.frozen,
                host_ok: s.host_ok,
                state_seq: 0,
                assists: s.assists.bits(),
            },
            trolley_state: TrolleyState {
                x: st.x(),
                xd: st.xd(),
                xd_ref: s.v_ref.trolley,
                brake_open: s.brake_open.trolley,
                cycle: 0,
            },
            gantry_state: GantryState {
                y: st.y(),
                yd: st.yd(),
                yd_ref: s.v_ref.gantry,
                brake_open: s.brake_open.gantry,
                cycle: 0,
            },
            hoist_state: HoistState {
                l: st.l(),
                ld: st.ld(),
                tension: s.tension.max(0.0),
                brake_open: s.brake_open.hoist,
                slack: s.slack,
                cycle: 0,
            },
            swing_state: SwingState {
                phi: st.phi(),
                phid: st.phid(),
                theta: st.theta(),
                thetad: st.thetad(),
                cycle: 0,
            },
            payload_pos: PayloadPos { x: s.payload[0], y: s.payload[1], z: s.payload[2], cycle: 0 },
            cylinder_state: CylinderState {
                cmd: s.cylinder.cmd,
                pos: s.cylinder.feedback,
                vel: s.cylinder.vel,
                cue_acc: s.cylinder.cue_acc,
                servo_enable: s.cylinder.enable,
                servo_ready: s.cylinder.ready,
                homed: s.cylinder.homed,
                end_switch: s.cylinder.end_switch,
                cycle: 0,
            },
            lever_echo: LeverEcho {
                hoist: s.levers.hoist,
                trolley: s.levers.trolley,
                gantry: s.levers.gantry,
                e_stop: !s.inputs.estop_closed,
                key: s.inputs.key,
                reset: s.inputs.reset,
                lock: s.inputs.lock,
                unlock: s.inputs.unlock,
                fault_hoist: s.lever_faults.hoist,
                fault_trolley: s.lever_faults.trolley,
                fault_gantry: s.lever_faults.gantry,
                zero_ok: s.levers_zero,
                cycle: 0,
            },
        }
        .numbered(seq)
    }

    fn spreader_state(&self) -> SpreaderState {
        let sp = &self.spreader;
        let err = sp.align_err.unwrap_or([0.0; 2]);
        SpreaderState {
            landed: self.landed,
            aligned: sp.aligned,
            locked: sp.locked,
            collision: sp.collision,
            lock_refused: sp.lock_refused,
            align_err_x: err[0],
            align_err_y: err[1],
            target: sp.target.unwrap_or(NO_TARGET),
        }
    }

    fn timing(&self, now: u64) -> CtrlTiming {
        CtrlTiming {
            tick_counter: now as u32,
            overruns: self.counters.overruns.min(u32::from(u16::MAX)) as u16,
            tick_time_max: self.tick_time_max_us.min(u32::from(u16::MAX)) as u16,
        }
    }
}
