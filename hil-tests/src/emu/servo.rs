//! The seat's servo drive and electric cylinder: PWM duty → position command, a position
//! loop with a bandwidth, velocity and acceleration limits, a mechanical stroke, end
//! switches, a ready signal and feedback, with injectable jams and feedback faults.

use std::cell::RefCell;
use std::rc::Rc;

/// Emulated drive and cylinder.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ServoParams {
    /// Half-stroke at PWM full scale \[m\] (the Controller's `full_stroke`).
    pub full_stroke: f32,
    /// Position-loop bandwidth \[Hz\] (first-order: v = 2π·f·(cmd − pos)).
    pub bandwidth_hz: f32,
    /// Drive velocity limit [m/s].
    pub v_max: f32,
    /// Drive acceleration limit [m/s²].
    pub a_max: f32,
    /// Mechanical stroke: hard stops at this distance from neutral \[m\].
    pub stroke: f32,
    /// End switches close at this distance from neutral \[m\].
    pub end_switch_at: f32,
    /// Feedback span: 0 … 3.3 V reads −this … +this \[m\].
    pub feedback_span: f32,
}

/// What the position feedback reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FeedbackFault {
    /// The position.
    Ok,
    /// Frozen at the value it had when it stuck.
    Stuck,
    /// The position plus an offset \[m\].
    Offset(f32),
    /// The input at 0 V (a broken wire): the bottom of the span.
    Rail,
}

impl ServoParams {
    /// A drive a bit faster than the Controller's command limits, switches 5 mm beyond the
    /// usable stroke.
    pub fn for_limits(l: &firmware::CylinderLimits) -> Self {
        ServoParams {
            full_stroke: l.full_stroke,
            bandwidth_hz: 15.0,
            v_max: 0.5,
            a_max: 10.0,
            stroke: l.full_stroke,
            end_switch_at: l.stroke + 0.005,
            feedback_span: l.full_stroke,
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
    feedback: FeedbackFault,
    stuck_at: f32,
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
            feedback: FeedbackFault::Ok,
            stuck_at: 0.0,
            min_pos: 0.0,
            max_pos: 0.0,
        })))
    }
    /// The position the PWM duty commands [m from neutral].
    pub fn command(&self) -> f32 {
        let s = self.0.borrow();
        (f32::from(s.duty) / f32::from(s.max_duty.max(1)) - 0.5) * 2.0 * s.p.full_stroke
    }
    /// Advances the drive by `dt` \[s\]: enabled, the loop follows the command within the
    /// drive's velocity and acceleration limits; disabled, the cylinder's brake holds it; a
    /// jam or the hard stops stop it at once.
    pub fn step(&self, dt: f32) {
        let cmd = self.command();
        let mut s = self.0.borrow_mut();
        let mut v = if s.enable && !s.drive_fault && !s.jammed {
            let w = 2.0 * core::f32::consts::PI * s.p.bandwidth_hz;
            let dv = s.p.a_max * dt;
            (w * (cmd - s.pos)).clamp(-s.p.v_max, s.p.v_max).clamp(s.vel - dv, s.vel + dv)
        } else {
            0.0
        };
        let stroke = s.p.stroke;
        let to = (s.pos + v * dt).clamp(-stroke, stroke);
        v = (to - s.pos) / dt;
        s.acc = (v - s.vel) / dt;
        s.vel = v;
        s.pos = to;
        s.min_pos = s.min_pos.min(s.pos);
        s.max_pos = s.max_pos.max(s.pos);
    }
    /// The cylinder's position \[m\].
    pub fn position(&self) -> f32 {
        self.0.borrow().pos
    }
    /// What the feedback input reports \[m\].
    pub fn feedback(&self) -> f32 {
        let s = self.0.borrow();
        match s.feedback {
            FeedbackFault::Ok => s.pos,
            FeedbackFault::Stuck => s.stuck_at,
            FeedbackFault::Offset(o) => s.pos + o,
            FeedbackFault::Rail => -s.p.feedback_span,
        }
    }
    /// Injects a feedback fault (`Stuck` freezes the present reading).
    pub fn set_feedback(&self, f: FeedbackFault) {
        let held = self.feedback();
        let mut s = self.0.borrow_mut();
        if f == FeedbackFault::Stuck && s.feedback != FeedbackFault::Stuck {
            s.stuck_at = held;
        }
        s.feedback = f;
    }
    /// Cylinder velocity in the last step [m/s].
    pub fn velocity(&self) -> f32 {
        self.0.borrow().vel
    }
    /// Cylinder acceleration in the last step [m/s²] (what the seat feels vertically).
    pub fn acceleration(&self) -> f32 {
        self.0.borrow().acc
    }
    /// Lowest and highest position reached \[m\].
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
    /// Moves the cylinder by hand (e.g. onto an end switch, or where it stood at power-up).
    pub fn force_position(&self, pos: f32) {
        let mut s = self.0.borrow_mut();
        s.pos = pos.clamp(-s.p.stroke, s.p.stroke);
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
        self.0.feedback()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use embedded_hal::digital::InputPin;
    use embedded_hal::pwm::SetDutyCycle;

    fn servo() -> (Servo, Pwm) {
        let lim = firmware::Limits::default().cylinder;
        let s = Servo::new(ServoParams::for_limits(&lim));
        s.0.borrow_mut().enable = true;
        (s.clone(), Pwm(s))
    }

    #[test]
    fn a_full_step_is_limited_in_acceleration_velocity_and_stroke() {
        let (s, mut pwm) = servo();
        let p = s.0.borrow().p;
        // 30 mm up: the drive's limits, no overshoot into the stops.
        pwm.set_duty_cycle(7500).unwrap();
        let (mut vmax, mut amax) = (0.0f32, 0.0f32);
        for _ in 0..2000 {
            s.step(1e-3);
            vmax = vmax.max(s.velocity().abs());
            amax = amax.max(s.acceleration().abs());
        }
        assert!(vmax <= p.v_max + 1e-6 && vmax > 0.99 * p.v_max, "{vmax}");
        assert!(amax <= p.a_max + 1e-3, "{amax}");
        assert!((s.position() - 0.03).abs() < 1e-4, "{}", s.position());
        // Full scale: the cylinder ends on its hard stop, never past it.
        pwm.set_duty_cycle(10_000).unwrap();
        for _ in 0..2000 {
            s.step(1e-3);
            assert!(s.position() <= p.stroke);
        }
        assert!(s.position() > 0.99 * p.stroke);
    }

    #[test]
    fn a_jam_stops_it_and_feedback_faults_report_what_the_wire_would() {
        let (s, mut pwm) = servo();
        pwm.set_duty_cycle(6000).unwrap();
        s.set_jammed(true);
        for _ in 0..100 {
            s.step(1e-3);
        }
        assert_eq!(s.position(), 0.0);
        s.set_jammed(false);
        for _ in 0..500 {
            s.step(1e-3);
        }
        let pos = s.position();
        assert!(pos > 0.005);
        s.set_feedback(FeedbackFault::Stuck);
        pwm.set_duty_cycle(4000).unwrap();
        for _ in 0..500 {
            s.step(1e-3);
        }
        assert_eq!(s.feedback(), pos);
        assert!(s.position() < 0.0);
        s.set_feedback(FeedbackFault::Offset(0.01));
        assert_eq!(s.feedback(), s.position() + 0.01);
        s.set_feedback(FeedbackFault::Rail);
        assert_eq!(s.feedback(), -s.0.borrow().p.feedback_span);
        s.set_drive_fault(true);
        assert!(!Ready(s.clone()).is_high().unwrap());
    }
}
