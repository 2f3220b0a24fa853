//! Emulated cab hardware implementing every [`firmware::io::Board`] type. Each piece keeps
//! its state behind a shared handle (`Rc`), so the harness can move levers, open the e-stop
//! or break the bus while the Controller owns the pin objects.

pub mod adc;
pub mod bus;
pub mod clock;
pub mod host;
pub mod pins;
pub mod servo;
pub mod watchdog;

use firmware::io::{Board, Io};
use firmware::Config;

/// The emulated board's types.
#[derive(Debug)]
pub struct Emu;

impl Board for Emu {
    type Adc = adc::Adc;
    type EStop = pins::Pin<pins::Line>;
    type Reset = pins::Pin<pins::Line>;
    type Key = pins::Pin<pins::Line>;
    type Lock = pins::Pin<pins::Line>;
    type Unlock = pins::Pin<pins::Line>;
    type ServoReady = servo::Ready;
    type EndSwitch = servo::EndSwitch;
    type ServoEnable = servo::Enable;
    type Lamp = pins::Pin<pins::Line>;
    type Pwm = servo::Pwm;
    type Feedback = servo::Feedback;
    type Can = bus::Can;
    type Watchdog = watchdog::Watchdog;
    type Clock = clock::Clock;
}

/// The harness's side of every emulated device.
#[derive(Clone, Debug)]
pub struct Handles {
    /// Lever pots.
    pub levers: adc::Levers,
    /// E-stop, reset, key.
    pub inputs: pins::CabInputs,
    /// Alarm lamp (a Controller output).
    pub lamp: pins::Line,
    /// Servo drive and cylinder.
    pub servo: servo::Servo,
    /// CAN bus.
    pub bus: bus::Bus,
    /// µs clock.
    pub clock: clock::ClockHandle,
    /// Watchdog.
    pub watchdog: watchdog::WatchdogHandle,
}

/// Lever ADC noise σ \[counts\]: a few LSB, well inside the 5 % deadband (~90 counts).
pub const LEVER_NOISE_COUNTS: f32 = 2.0;

/// Builds the board for `cfg` (lever calibration and cylinder limits come from it).
pub fn board(cfg: &Config, seed: u64) -> (Io<Emu>, Handles) {
    let lim = firmware::Limits::from_params(&cfg.params);
    let levers = adc::Levers::new(cfg.levers.into_array(), LEVER_NOISE_COUNTS, seed);
    let inputs = pins::CabInputs::default();
    let lamp = pins::Line::new(false);
    let servo = servo::Servo::new(servo::ServoParams::for_limits(&lim.cylinder));
    let bus = bus::Bus::new(seed);
    // The tick's cost comes from the clock's instruction model, its CAN work counted on the bus.
    let clock = clock::ClockHandle::new(seed);
    clock.attach_bus(bus.clone());
    let watchdog = watchdog::WatchdogHandle::default();
    let io = Io {
        adc: adc::Adc(levers.clone()),
        estop: pins::Pin(inputs.estop_closed.clone()),
        reset: pins::Pin(inputs.reset.clone()),
        key: pins::Pin(inputs.key.clone()),
        lock: pins::Pin(inputs.lock.clone()),
        unlock: pins::Pin(inputs.unlock.clone()),
        servo_ready: servo::Ready(servo.clone()),
        end_switch: servo::EndSwitch(servo.clone()),
        servo_enable: servo::Enable(servo.clone()),
        lamp: pins::Pin(lamp.clone()),
        pwm: servo::Pwm(servo.clone()),
        feedback: servo::Feedback(servo.clone()),
        can: bus::Can(bus.clone()),
        watchdog: watchdog::Watchdog(watchdog.clone()),
        clock: clock::Clock(clock.clone()),
    };
    (io, Handles { levers, inputs, lamp, servo, bus, clock, watchdog })
}
