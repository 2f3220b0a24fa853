//! A no_std emulated [`Board`] for the Controller run on QEMU and on the host: a scripted
//! lever sequence, fixed healthy inputs, a silent CAN bus, a tick-driven clock. Everything is
//! a pure function of the tick count, so host and target see the same inputs.

use core::convert::Infallible;
use firmware::io::{Board, CylinderFeedback, Io, LeverAdc};
use firmware::testing::{Pin, Pwm, Watchdog};
use firmware::AxisConfig;
use firmware::{Axes, Config, Controller};

/// Ticks of the scripted Controller run (the first 10 s of a crane move).
pub const CONTROLLER_TICKS: u64 = 10_000;
/// Cortex-M4F instructions the worst full Controller tick may take (asserted). With
/// [`M4F_CYCLES_PER_INSTRUCTION`] it is [`tick_budget_share`] of the 1 ms period: what that
/// share leaves for interrupts and why that CPI, docs/PERFORMANCE.md.
pub const TICK_WORST_BUDGET: u32 = 8_000;
/// Cortex-M4F instructions the mean full Controller tick may take (asserted): the safety
/// envelope, the live-host link and the fail-safe input rules raised the mean by about 760
/// (docs/PERFORMANCE.md).
pub const TICK_MEAN_BUDGET: u32 = 6_600;
/// Cycles per instruction the budget assumes for the tick's code on the STM32F407 at
/// [`M4F_HZ`], run from flash through the ART accelerator: a planning figure from ST's and
/// Arm's documents, not a measurement (the reasoning: docs/PERFORMANCE.md).
pub const M4F_CYCLES_PER_INSTRUCTION: f64 = 2.0;
/// The board's core clock \[Hz\].
pub const M4F_HZ: f64 = 168e6;
/// The Controller's tick period \[s\].
pub const TICK_PERIOD_S: f64 = 1e-3;

/// The share of the tick period that `insns` instructions take at the budget's CPI.
pub fn tick_budget_share(insns: u32) -> f64 {
    f64::from(insns) * M4F_CYCLES_PER_INSTRUCTION / (M4F_HZ * TICK_PERIOD_S)
}
/// Stack bytes the Controller run may use (its high-water mark, the Controller itself on the
/// stack there; on the board it lives in a static).
pub const CONTROLLER_STACK_LIMIT: u64 = 24 * 1024;

/// Lever positions (−1…1: hoist, trolley, gantry) at `tick` of the script: reset pressed
/// 0.1–0.2 s; lowering at 40 % from 0.3 s to 2.3 s, which sets the box down on the stack
/// [`SCRIPT_STACK_TOP`] below it (landing, slack rope, slack-rope stop: the elastic model);
/// hoisting at 100 % from 2.5 s to 8 s (creep speed until the load hangs, lift-off, back to
/// the rigid rope); from 5 s the trolley lever goes to 80 % over 1 s and holds; from 8 s it
/// comes back to zero over 1 s.
pub fn script_levers(tick: u64) -> [f32; 3] {
    let t = tick as i64;
    let ramp = |from: i64, to: i64| -> f32 { ((t - from).clamp(0, to - from) as f32) / ((to - from) as f32) };
    let trolley = 0.8 * (ramp(5_000, 6_000) - ramp(8_000, 9_000));
    let hoist = if (300..2_300).contains(&t) {
        -0.4
    } else if (2_500..8_000).contains(&t) {
        1.0
    } else {
        0.0
    };
    [hoist, trolley, 0.0]
}

/// Top of the container stack under the scripted start \[m\]: the loaded spreader's bottom
/// hangs 0.5 m above it (rope 20 m, suspension 34 m, bottom 3.191 m below the rope end).
pub const SCRIPT_STACK_TOP: f32 = 10.309;

/// Reset button of the script.
pub fn script_reset(tick: u64) -> bool {
    (100..200).contains(&tick)
}

/// ADC counts for lever position `p` under calibration `c` (integer, deterministic).
pub fn lever_counts(c: &AxisConfig, p: f32) -> u16 {
    let p = p.clamp(-1.0, 1.0);
    let span = if p >= 0.0 { c.raw_max - c.raw_zero } else { c.raw_zero - c.raw_min } as f32;
    let v = c.raw_zero as f32 + p * span;
    (v + 0.5) as u16
}

/// The emulated hardware; `tick` is advanced by the runner before each Controller tick.
pub struct Emu;

/// Shared tick counter the pieces read (single-threaded use only).
static mut TICK: u64 = 0;

fn tick() -> u64 {
    // SAFETY: single-threaded runs; written only by `set_tick` between Controller ticks.
    unsafe { core::ptr::addr_of!(TICK).read() }
}

/// Sets the tick the emulated inputs show.
pub fn set_tick(t: u64) {
    // SAFETY: as in `tick`.
    unsafe { core::ptr::addr_of_mut!(TICK).write(t) }
}

/// Lever ADC following [`script_levers`].
pub struct Adc(pub Axes<AxisConfig>);
impl LeverAdc for Adc {
    fn sample(&mut self) -> Axes<u16> {
        let p = Axes::from_array(script_levers(tick()));
        self.0.zip(p).map(|(cal, p)| lever_counts(&cal, p))
    }
}

/// The reset button following [`script_reset`].
pub struct ResetButton;
impl embedded_hal::digital::ErrorType for ResetButton {
    type Error = Infallible;
}
impl embedded_hal::digital::InputPin for ResetButton {
    fn is_high(&mut self) -> Result<bool, Infallible> {
        Ok(script_reset(tick()))
    }
    fn is_low(&mut self) -> Result<bool, Infallible> {
        Ok(!script_reset(tick()))
    }
}

/// Cylinder feedback at neutral.
/// An ideal servo: the cylinder is where it was last commanded.
pub struct Feedback;
impl CylinderFeedback for Feedback {
    fn position(&mut self) -> f32 {
        // SAFETY: as in `tick`; written only by `scripted_tick` between Controller ticks.
        f32::from_bits(unsafe { core::ptr::addr_of!(CYL_CMD).read() })
    }
}

/// The last cylinder command, as bits (single-threaded use only).
static mut CYL_CMD: u32 = 0;

/// A bus with nobody else on it but, at most, one host heartbeat and one instructor command:
/// every frame sent.
#[derive(Default)]
pub struct Bus {
    pub sent: u32,
    /// Frames the cab receives, in order, at its first reads from tick [`INSTRUCTOR_TICK`] on.
    pub rx: [Option<protocol::Frame>; 2],
}
/// The bus never fails.
#[derive(Debug)]
pub struct BusError;
impl embedded_can::Error for BusError {
    fn kind(&self) -> embedded_can::ErrorKind {
        embedded_can::ErrorKind::Other
    }
}
impl embedded_can::nb::Can for Bus {
    type Frame = protocol::Frame;
    type Error = BusError;
    fn transmit(&mut self, _frame: &Self::Frame) -> nb::Result<Option<Self::Frame>, BusError> {
        self.sent = self.sent.wrapping_add(1);
        Ok(None)
    }
    fn receive(&mut self) -> nb::Result<Self::Frame, BusError> {
        if tick() < INSTRUCTOR_TICK {
            return Err(nb::Error::WouldBlock);
        }
        self.rx.iter_mut().find_map(Option::take).ok_or(nb::Error::WouldBlock)
    }
}

impl firmware::io::TxAbort for Bus {
    fn was_bus_off(&mut self) -> bool {
        false
    }
    /// Frames go out at once: none waits in a mailbox.
    fn abort_waiting(&mut self, _stale: fn(u16) -> bool) -> u32 {
        0
    }
}

/// Clock at 1000 µs per tick (the tick's start), so timing is the same on host and target.
pub struct TickClock;
impl firmware::io::Clock for TickClock {
    fn now_us(&mut self) -> u32 {
        (tick() as u32).wrapping_mul(1000)
    }
}

impl Board for Emu {
    type Adc = Adc;
    type EStop = Pin;
    type Reset = ResetButton;
    type Key = Pin;
    type Lock = Pin;
    type Unlock = Pin;
    type ServoReady = Pin;
    type EndSwitch = Pin;
    type ServoEnable = Pin;
    type Lamp = Pin;
    type Pwm = Pwm;
    type Feedback = Feedback;
    type Can = Bus;
    type Watchdog = Watchdog;
    type Clock = TickClock;
}

/// The scripted controller: the default crane, no host needed.
pub fn scripted_controller() -> Controller<Emu> {
    scripted_controller_with(false)
}

/// The tick the instructor's command switching the assists on arrives: while the cab powers
/// up (the reset is at 100), as an instructor sets up the exercise.
pub const INSTRUCTOR_TICK: u64 = 57;

/// Target of the run with the assists \[m\]: ahead of the trolley's travel, so positioning
/// stops it there.
pub const SCRIPT_TARGET: [f32; 2] = [3.0, 50.0];

/// The scripted controller; with `assists`, an instructor command switches every assist on at
/// the first tick and the bay has a target ([`SCRIPT_TARGET`]).
pub fn scripted_controller_with(assists: bool) -> Controller<Emu> {
    let mut cfg = Config { require_host: false, ..Config::default_crane() };
    let stack =
        model_core::Support { x: [-1.3, 1.3], y: [43.0, 57.0], top: SCRIPT_STACK_TOP, container: false };
    if cfg.bay.push_support(stack).is_err() {
        panic!("stack support rejected");
    }
    let mut can = Bus::default();
    if assists {
        if cfg.bay.push_target(SCRIPT_TARGET).is_err() {
            panic!("target rejected");
        }
        let cmd = protocol::InstructorCmd { assists: protocol::assist_bits([true; 3]), ..Default::default() };
        // The cab takes commands only from a live host: a heartbeat echoing the status of the
        // latest cycle (one every 10 ticks from tick 0, the first numbered 0) goes first.
        let hb = protocol::HostHeartbeat {
            status_echo: (INSTRUCTOR_TICK / u64::from(firmware::PERIOD)) as u16,
            ..Default::default()
        };
        can.rx =
            [Some(protocol::TxCounter::new().encode(&hb)), Some(protocol::TxCounter::new().encode(&cmd))];
    }
    let io = Io::<Emu> {
        adc: Adc(cfg.levers),
        estop: Pin(true),
        reset: ResetButton,
        key: Pin(true),
        lock: Pin(false),
        unlock: Pin(false),
        servo_ready: Pin(true),
        end_switch: Pin(false),
        servo_enable: Pin(false),
        lamp: Pin(false),
        pwm: Pwm::default(),
        feedback: Feedback,
        can,
        watchdog: Watchdog::default(),
        clock: TickClock,
    };
    match Controller::new(cfg, io) {
        Ok(c) => c,
        Err(e) => panic!("default crane rejected: {e:?}"),
    }
}

/// One scripted tick: inputs of tick `t`, then the Controller's tick.
#[inline(never)]
pub fn scripted_tick(c: &mut Controller<Emu>) {
    set_tick(c.ticks());
    c.tick();
    let cmd = c.snapshot().cylinder.cmd.to_bits();
    // SAFETY: as in `set_tick`.
    unsafe { core::ptr::addr_of_mut!(CYL_CMD).write(cmd) };
}

/// The values compared host vs target: model state, cylinder command and cue acceleration.
pub fn controller_values(c: &Controller<Emu>) -> [f32; 12] {
    let s = c.model().state().to_array();
    let snap = c.snapshot();
    [s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9], snap.cylinder.cmd, snap.cylinder.cue_acc]
}

/// The printed line of the Controller run at a tick (shared by target and host).
pub struct ControllerLine {
    pub tick: u64,
    pub mode: protocol::CtrlMode,
    pub bits: [u32; 12],
}

impl ControllerLine {
    pub fn of(c: &Controller<Emu>) -> Self {
        ControllerLine {
            tick: c.ticks(),
            mode: c.snapshot().mode,
            bits: controller_values(c).map(f32::to_bits),
        }
    }
}

impl core::fmt::Display for ControllerLine {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "tick {} {:?}", self.tick, self.mode)?;
        for b in self.bits {
            write!(f, " {b:08x}")?;
        }
        Ok(())
    }
}
