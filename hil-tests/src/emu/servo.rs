//! The seat's servo drive and electric cylinder: PWM duty → position command, a position
//! loop with a bandwidth, a velocity limit, end switches, a ready signal and feedback.

use std::cell::RefCell;
use std::rc::Rc;

/// Emulated drive and cylinder.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ServoParams {
    /// Half-stroke at PWM full scale [m] (the Controller's `full_stroke`).
    pub full_stroke: f32,
    /// Position-loop bandwidth [Hz] (first-order: v = 2π·f·(cmd − pos)).
    pub bandwidth_hz: f32,
    /// Drive velocity limit [m/s].
    pub v_max: f32,
    /// End switches close at this distance from neutral [m].
    pub end_switch_at: f32,
}

impl ServoParams {
    /// A drive a bit faster than the Controller's command limits, switches 5 mm beyond the
    /// usable stroke.
    pub fn for_limits(l: &firmware::limits::CylinderLimits) -> Self {
        ServoParams {
            full_stroke: l.full_stroke,
            bandwidth_hz: 15.0,
            v_max: 0.5,
            end_switch_at: l.stroke + 0.005,
        }
    }
}

#[derive(Debug)]
struct Inner {
    p: ServoParams,
    duty: u16,
    max_duty: u16,
    enable: bool,
    pos: f32,
    vel: f32,
    acc: f32,
    drive_fault: bool,
    jammed: bool,
    min_pos: f32,
    max_pos: f32,
}

/// Shared handle to the servo.
#[derive(Clone, Debug)]
pub struct Servo(Rc<RefCell<Inner>>);

impl Servo {
    /// A servo at neutral, disabled, ready.
    pub fn new(p: ServoParams) -> Servo {
        Servo(Rc::new(RefCell::new(Inner {
            p,
            duty: 5000,
            max_duty: 10_000,
            enable: false,
            pos: 0.0,
            vel: 0.0,
            acc: 0.0,
            drive_fault: false,
            jammed: false,
            min_pos: 0.0,
            max_pos: 0.0,
        })))
    }
    /// The position the PWM duty commands [m from neutral].
    pub fn command(&self) -> f32 {
        let s = self.0.borrow();
        (f32::from(s.duty) / f32::from(s.max_duty.max(1)) - 0.5) * 2.0 * s.p.full_stroke
    }
    /// Advances the drive by `dt` [s]: enabled, the loop follows the command; disabled (or
    /// jammed), the cylinder's brake holds it.
    pub fn step(&self, dt: f32) {
        let cmd = self.command();
        let mut s = self.0.borrow_mut();
        let v = if s.enable && !s.drive_fault && !s.jammed {
            let w = 2.0 * core::f32::consts::PI * s.p.bandwidth_hz;
            (w * (cmd - s.pos)).clamp(-s.p.v_max, s.p.v_max)
        } else {
            0.0
        };
        s.acc = (v - s.vel) / dt;
        s.vel = v;
        s.pos += v * dt;
        s.min_pos = s.min_pos.min(s.pos);
        s.max_pos = s.max_pos.max(s.pos);
    }
    /// Measured position [m].
    pub fn position(&self) -> f32 {
        self.0.borrow().pos
    }
    /// Cylinder acceleration in the last step [m/s²] (what the seat feels vertically).
    pub fn acceleration(&self) -> f32 {
        self.0.borrow().acc
    }
    /// Lowest and highest position reached [m].
    pub fn travel(&self) -> (f32, f32) {
        let s = self.0.borrow();
        (s.min_pos, s.max_pos)
    }
    /// Enable output as driven by the Controller.
    pub fn enabled(&self) -> bool {
        self.0.borrow().enable
    }
    /// Injects a drive fault (ready drops, the drive stops).
    pub fn set_drive_fault(&self, on: bool) {
        self.0.borrow_mut().drive_fault = on;
    }
    /// Injects a mechanical jam (the cylinder stops following: a following error).
    pub fn set_jammed(&self, on: bool) {
        self.0.borrow_mut().jammed = on;
    }
    /// Moves the cylinder by hand (e.g. onto an end switch).
    pub fn force_position(&self, pos: f32) {
        self.0.borrow_mut().pos = pos;
    }
    fn end_switch(&self) -> bool {
        let s = self.0.borrow();
        s.pos.abs() >= s.p.end_switch_at
    }
}

/// PWM channel into the drive's position-command input.
#[derive(Debug)]
pub struct Pwm(pub Servo);
impl embedded_hal::pwm::ErrorType for Pwm {
    type Error = core::convert::Infallible;
}
impl embedded_hal::pwm::SetDutyCycle for Pwm {
    fn max_duty_cycle(&self) -> u16 {
        self.0 .0.borrow().max_duty
    }
    fn set_duty_cycle(&mut self, duty: u16) -> Result<(), Self::Error> {
        let mut s = self.0 .0.borrow_mut();
        s.duty = duty.min(s.max_duty);
        Ok(())
    }
}

/// Drive enable input (a Controller output).
#[derive(Debug)]
pub struct Enable(pub Servo);
impl embedded_hal::digital::ErrorType for Enable {
    type Error = core::convert::Infallible;
}
impl embedded_hal::digital::OutputPin for Enable {
    fn set_low(&mut self) -> Result<(), Self::Error> {
        self.0 .0.borrow_mut().enable = false;
        Ok(())
    }
    fn set_high(&mut self) -> Result<(), Self::Error> {
        self.0 .0.borrow_mut().enable = true;
        Ok(())
    }
}

/// Drive ready output (a Controller input).
#[derive(Debug)]
pub struct Ready(pub Servo);
impl embedded_hal::digital::ErrorType for Ready {
    type Error = core::convert::Infallible;
}
impl embedded_hal::digital::InputPin for Ready {
    fn is_high(&mut self) -> Result<bool, Self::Error> {
        Ok(!self.0 .0.borrow().drive_fault)
    }
    fn is_low(&mut self) -> Result<bool, Self::Error> {
        self.is_high().map(|h| !h)
    }
}

/// Both end switches in series on one input.
#[derive(Debug)]
pub struct EndSwitch(pub Servo);
impl embedded_hal::digital::ErrorType for EndSwitch {
    type Error = core::convert::Infallible;
}
impl embedded_hal::digital::InputPin for EndSwitch {
    fn is_high(&mut self) -> Result<bool, Self::Error> {
        Ok(self.0.end_switch())
    }
    fn is_low(&mut self) -> Result<bool, Self::Error> {
        self.is_high().map(|h| !h)
    }
}

/// Position feedback (the drive's encoder).
#[derive(Debug)]
pub struct Feedback(pub Servo);
impl firmware::io::CylinderFeedback for Feedback {
    fn position(&mut self) -> f32 {
        self.0.position()
    }
}
