//! The controller's view of the hardware: embedded-hal 1.0 pins and PWM, an embedded-can
//! bus, and small traits of our own where embedded-hal has none.
//!
//! A [`Board`] names the concrete types once; [`Io`] holds one of each. The board binary
//! implements it with the chip HAL, hil-tests with emulated hardware.

use embedded_hal::digital::{InputPin, OutputPin};
use embedded_hal::pwm::SetDutyCycle;
use model_core::Axes;

/// Latest raw samples of the three lever potentiometers (12-bit ADC counts).
pub trait LeverAdc {
    /// One count per lever, each 0..=4095 on a healthy ADC (larger values are treated as
    /// out of band, not trusted).
    fn sample(&mut self) -> Axes<u16>;
}

/// Measured seat-cylinder position.
pub trait CylinderFeedback {
    /// Position from neutral \[m\], positive up. Non-finite means the sensor failed.
    fn position(&mut self) -> f32;
}

/// The independent watchdog: fed once per completed tick, never elsewhere.
pub trait Watchdog {
    /// Reloads the watchdog counter.
    fn feed(&mut self);
}

/// A free-running microsecond clock for tick timing (wraps at `u32::MAX`).
pub trait Clock {
    /// Microseconds since an arbitrary origin.
    fn now_us(&mut self) -> u32;
}

/// The CAN controller's transmit mailboxes, beyond `embedded_can`: a frame still waiting in
/// a mailbox (it has not won arbitration yet) can be withdrawn. bxCAN keeps its mailboxes
/// through a bus-off and sends them after the recovery, stale by then.
pub trait TxAbort {
    /// The controller is, or has been since the last call, bus-off.
    fn was_bus_off(&mut self) -> bool;
    /// Withdraws the waiting frames whose standard identifier `stale` accepts; returns how
    /// many.
    fn abort_waiting(&mut self, stale: fn(u16) -> bool) -> u32;
}

/// The concrete hardware types of one board.
pub trait Board {
    /// Lever potentiometers.
    type Adc: LeverAdc;
    /// Emergency-stop loop, normally closed: high = closed = healthy.
    type EStop: InputPin;
    /// Fault-reset push button, high = pressed.
    type Reset: InputPin;
    /// Control-on key switch, high = on.
    type Key: InputPin;
    /// Twistlock "lock" button on the lever handle, high = pressed.
    type Lock: InputPin;
    /// Twistlock "unlock" button on the lever handle, high = pressed.
    type Unlock: InputPin;
    /// Servo drive ready, high = ready.
    type ServoReady: InputPin;
    /// Cylinder end switches (both ends wired in series to one input), high = hit.
    type EndSwitch: InputPin;
    /// Servo drive enable, high = enabled.
    type ServoEnable: OutputPin;
    /// Alarm lamp in the cab, high = lit.
    type Lamp: OutputPin;
    /// Cylinder position command (50 % duty = neutral).
    type Pwm: SetDutyCycle;
    /// Cylinder position feedback.
    type Feedback: CylinderFeedback;
    /// The CAN controller.
    type Can: embedded_can::nb::Can + TxAbort;
    /// Independent watchdog.
    type Watchdog: Watchdog;
    /// Microsecond clock.
    type Clock: Clock;
}

/// One of each piece of hardware of a [`Board`].
pub struct Io<B: Board> {
    /// Lever ADC.
    pub adc: B::Adc,
    /// E-stop input.
    pub estop: B::EStop,
    /// Reset input.
    pub reset: B::Reset,
    /// Key input.
    pub key: B::Key,
    /// Twistlock lock button.
    pub lock: B::Lock,
    /// Twistlock unlock button.
    pub unlock: B::Unlock,
    /// Servo ready input.
    pub servo_ready: B::ServoReady,
    /// Cylinder end-switch input.
    pub end_switch: B::EndSwitch,
    /// Servo enable output.
    pub servo_enable: B::ServoEnable,
    /// Alarm lamp output.
    pub lamp: B::Lamp,
    /// Cylinder command PWM.
    pub pwm: B::Pwm,
    /// Cylinder feedback.
    pub feedback: B::Feedback,
    /// CAN bus.
    pub can: B::Can,
    /// Watchdog.
    pub watchdog: B::Watchdog,
    /// Clock.
    pub clock: B::Clock,
}

/// Reads a pin; a read error is reported as `fallback` (callers pass the safe value).
pub(crate) fn read_pin<P: InputPin>(pin: &mut P, fallback: bool) -> bool {
    pin.is_high().unwrap_or(fallback)
}

/// Drives a pin; returns false if the driver reported an error.
pub(crate) fn write_pin<P: OutputPin>(pin: &mut P, high: bool) -> bool {
    if high {
        pin.set_high().is_ok()
    } else {
        pin.set_low().is_ok()
    }
}
