//! The cue's worst case through the whole Controller with the default washout: a 25 t
//! container hoisted off (model-core has no ground contact, so the lift-off is the hoist
//! start with the load hanging: the tension transient that rings the girder), trolley at
//! full speed, 20 m/s wind, then an emergency stop.

mod common;

use common::Rig;
use firmware::CylMode;
use firmware::Mechanism;
use firmware::{Config, Limits};
use protocol::{fault, inject, CtrlMode};

const HOIST: Mechanism = Mechanism::Hoist;
const TROLLEY: Mechanism = Mechanism::Trolley;

struct Watch {
    max_stroke: f32,
    max_vel: f32,
    max_cue: f32,
    max_cmd_acc: f32,
    v_prev: f32,
}

impl Watch {
    fn new() -> Watch {
        Watch { max_stroke: 0.0, max_vel: 0.0, max_cue: 0.0, max_cmd_acc: 0.0, v_prev: 0.0 }
    }
    fn step(&mut self, r: &mut Rig) {
        r.step();
        let c = r.c.snapshot().cylinder;
        let l = Limits::default().cylinder;
        assert!(c.cmd.abs() <= l.stroke, "stroke {}", c.cmd);
        assert!(c.vel.abs() <= l.v_max * (1.0 + 1e-4), "velocity {}", c.vel);
        // Only while enabled: a disabled command follows the feedback, not a profile.
        if c.enable {
            let a = (c.vel - self.v_prev) / firmware::TICK_S;
            assert!(a.abs() <= l.a_max * (1.0 + 1e-3), "acceleration {a}");
            self.max_cmd_acc = self.max_cmd_acc.max(a.abs());
        }
        self.v_prev = c.vel;
        self.max_stroke = self.max_stroke.max(c.cmd.abs());
        self.max_vel = self.max_vel.max(c.vel.abs());
        self.max_cue = self.max_cue.max(c.cue_acc.abs());
    }
    fn run(&mut self, r: &mut Rig, n: usize) {
        for _ in 0..n {
            self.step(r);
        }
    }
}

/// Up to full trolley speed with a 25 t box just lifted, wind 20 m/s.
fn at_full_speed() -> (Rig, Watch) {
    let mut cfg = Config::default_crane();
    cfg.params.payload.container_mass = 25_000.0;
    let mut r = Rig::new(cfg).ready();
    r.instructor().wind_mean = 20.0;
    r.instructor().gust = 0.15;
    let mut w = Watch::new();
    w.run(&mut r, 200);
    // Lift-off: hoist up full, then the trolley out at full speed.
    r.lever(HOIST, 1.0);
    w.run(&mut r, 1500);
    r.lever(TROLLEY, 1.0);
    w.run(&mut r, 3500);
    r.lever(HOIST, 0.0);
    w.run(&mut r, 500);
    let s = *r.c.snapshot();
    let v_max = r.c.limits().trolley.v_max;
    assert!((s.model.xd() - v_max).abs() < 0.02, "full trolley speed: {}", s.model.xd());
    assert!(s.cylinder.enable && s.cylinder.mode == CylMode::Active, "the seat is cueing");
    assert!(w.max_cue > 0.1, "the lift-off and the rail joints were felt: {}", w.max_cue);
    (r, w)
}

#[test]
fn estop_at_full_speed_with_wind_and_lift_off_keeps_the_stroke_and_cuts_the_enable() {
    let l = Limits::default().cylinder;
    let (mut r, mut w) = at_full_speed();
    let cmd_before = r.c.snapshot().cylinder.cmd;
    r.c.io_mut().estop.0.level = false;
    w.step(&mut r);
    assert!(!r.c.io().servo_enable.0.level, "enable cut in the same tick");
    // The braking jolt and the swinging box keep the vibration model busy for 10 s.
    w.run(&mut r, 10_000);
    let s = *r.c.snapshot();
    assert_eq!(s.mode, CtrlMode::EStop);
    assert_ne!(s.faults & fault::ESTOP, 0, "latched");
    assert_eq!(s.cylinder.mode, CylMode::Disabled);
    assert!(!s.cylinder.enable);
    // Disabled, the seat stays where the cut left it (ideal servo): no motion after e-stop.
    assert!((s.cylinder.cmd - cmd_before).abs() <= l.v_max * firmware::TICK_S + 1e-6);
    println!(
        "e-stop: stroke max {:.2} mm, velocity max {:.3} m/s, cmd acc max {:.2} m/s², cue acc max {:.2} m/s², seat at {:.2} mm when cut",
        w.max_stroke * 1e3,
        w.max_vel,
        w.max_cmd_acc,
        w.max_cue,
        cmd_before * 1e3
    );
    // Loop closed and reset: the seat homes to neutral at ≤ 20 mm/s.
    r.lever(TROLLEY, 0.0);
    r.c.io_mut().estop.0.level = true;
    w.run(&mut r, 100);
    r.c.io_mut().reset.0.level = true;
    w.run(&mut r, 50);
    r.c.io_mut().reset.0.level = false;
    for _ in 0..4000 {
        w.step(&mut r);
        let c = r.c.snapshot().cylinder;
        if c.mode == CylMode::Homing {
            assert!(c.vel.abs() <= l.v_neutral + 1e-6);
        }
    }
    let s = r.c.snapshot();
    assert_eq!(s.faults & fault::ESTOP, 0);
    assert!(s.cylinder.homed && s.cylinder.enable);
}

#[test]
fn latched_fault_at_full_speed_with_wind_and_lift_off_ends_at_neutral_disabled() {
    let l = Limits::default().cylinder;
    let (mut r, mut w) = at_full_speed();
    // A fault rather than the e-stop loop: the seat returns to neutral at ≤ 20 mm/s, then
    // disables, while the crane brakes with the box swinging.
    r.instructor().fault_inject = inject::CYL_END_SWITCH;
    let mut was_enabled = true;
    let mut decel_ticks = 0u32;
    for _ in 0..8000 {
        w.step(&mut r);
        let c = r.c.snapshot().cylinder;
        if r.c.snapshot().faults != 0 && c.enable && c.mode == CylMode::ToNeutral {
            // After the deceleration from cue speed (at most v_max / a_max), the neutral speed.
            if c.vel.abs() > l.v_neutral + 1e-6 {
                decel_ticks += 1;
            }
        }
        if was_enabled && !c.enable {
            assert!(c.cmd.abs() <= l.neutral_band, "disabled at neutral only: {}", c.cmd);
        }
        was_enabled = c.enable;
    }
    let decel_max = ((l.v_max - l.v_neutral) / (l.a_max * firmware::TICK_S)).ceil() as u32 + 1;
    assert!(
        decel_ticks <= decel_max,
        "above 20 mm/s for {decel_ticks} ticks of the return (deceleration: {decel_max})"
    );
    let s = *r.c.snapshot();
    assert_eq!(s.mode, CtrlMode::Fault);
    assert_ne!(s.faults & fault::CYL_END_SWITCH, 0, "latched");
    assert!(!s.cylinder.enable && s.cylinder.mode == CylMode::Disabled);
    assert!(s.cylinder.cmd.abs() <= l.neutral_band, "at neutral: {}", s.cylinder.cmd);
    println!(
        "fault: stroke max {:.2} mm, seat ends at {:.3} mm, disabled",
        w.max_stroke * 1e3,
        s.cylinder.cmd * 1e3
    );
}
