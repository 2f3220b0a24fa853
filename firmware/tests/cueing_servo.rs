//! The servo cylinder through the whole Controller: enable handshake, homing at low speed,
//! neutral return then disable on a latched fault (following error, end switch).

mod common;

use common::Rig;
use firmware::CylMode;
use firmware::Limits;
use protocol::{fault, inject, CtrlMode};

fn lim() -> firmware::CylinderLimits {
    Limits::default().cylinder
}

#[test]
fn enable_waits_for_servo_ready_then_homes_at_low_speed() {
    let l = lim();
    let mut r = Rig::default();
    r.c.io_mut().servo_ready.0.level = false;
    r.c.io_mut().feedback.0 = -0.04;
    // The Rig's ideal servo would follow the command; a servo that is not ready does not
    // move, so hold the feedback by hand.
    for _ in 0..2000 {
        r.step();
        r.c.io_mut().feedback.0 = -0.04;
        assert!(!r.c.io().servo_enable.0.level, "no enable without ready");
    }
    assert_eq!(r.c.snapshot().cylinder.mode, CylMode::Disabled);
    r.c.io_mut().servo_ready.0.level = true;
    r.step();
    assert!(r.c.io().servo_enable.0.level, "enable on the first tick with ready");
    assert_eq!(r.c.snapshot().cylinder.mode, CylMode::Homing);
    let mut ticks = 1;
    while r.c.snapshot().cylinder.mode == CylMode::Homing && ticks < 5000 {
        r.step();
        assert!(r.c.snapshot().cylinder.vel.abs() <= l.v_neutral + 1e-6, "homing speed");
        ticks += 1;
    }
    // 40 mm at 20 mm/s: 2 s.
    assert!((1990..2100).contains(&ticks), "{ticks}");
    let s = r.c.snapshot().cylinder;
    assert!(s.homed && s.enable && s.cmd.abs() <= l.neutral_band);
}

/// The neutral-return speed from off neutral is in `cylinder`'s unit tests; here the idle
/// seat is at neutral, so it disables at once, and the fault stays latched.
#[test]
fn following_error_latches_then_disables_at_neutral() {
    let l = lim();
    let mut r = Rig::default().ready();
    r.run(200);
    assert_eq!(r.c.snapshot().cylinder.mode, CylMode::Active);
    // The instructor's fault injection offsets the feedback by 30 mm (> the 10 mm
    // threshold) on the input path.
    r.instructor().fault_inject = inject::CYL_FOLLOWING;
    let mut prev = r.c.snapshot().cylinder.cmd;
    let mut latched_at = None;
    let mut disabled_at = None;
    for t in 0..3000u32 {
        r.step();
        let s = *r.c.snapshot();
        if s.faults & fault::CYL_FOLLOWING != 0 && latched_at.is_none() {
            latched_at = Some(t);
        }
        if !s.cylinder.enable && disabled_at.is_none() {
            disabled_at = Some(t);
            // The last enabled command; once disabled it follows the (offset) feedback.
            assert!(prev.abs() <= l.neutral_band, "disabled at neutral only: {prev}");
        }
        prev = s.cylinder.cmd;
    }
    let (k, d) = (latched_at.expect("latched"), disabled_at.expect("disabled"));
    // Persistence 50 ticks, plus the ≤ 100 ms until the next instructor frame arrives.
    assert!(k + 1 >= l.following_ticks && k <= 160, "{k}");
    assert!(d >= k, "disabled after the fault, not before");
    assert_eq!(r.c.snapshot().mode, CtrlMode::Fault);
    // The fault stays latched when the cause is gone.
    r.instructor().fault_inject = 0;
    r.run(500);
    let s = *r.c.snapshot();
    assert_ne!(s.faults & fault::CYL_FOLLOWING, 0);
    assert!(!s.cylinder.enable && s.cylinder.mode == CylMode::Disabled);
}

#[test]
fn end_switch_fault_stays_latched_until_reset_then_the_seat_rehomes() {
    let mut r = Rig::default().ready();
    r.run(200);
    r.c.io_mut().end_switch.0.level = true;
    r.run(50);
    r.c.io_mut().end_switch.0.level = false;
    r.run(3000);
    let s = *r.c.snapshot();
    assert_eq!(s.mode, CtrlMode::Fault);
    assert_ne!(s.faults & fault::CYL_END_SWITCH, 0);
    assert!(!s.cylinder.enable);
    // Reset (button, debounced) clears it; the seat homes and goes back into service.
    r.c.io_mut().reset.0.level = true;
    r.run(50);
    r.c.io_mut().reset.0.level = false;
    r.run(3000);
    let s = *r.c.snapshot();
    assert_eq!(s.faults & fault::CYL_END_SWITCH, 0, "{:?}", s.mode);
    assert!(s.cylinder.enable && s.cylinder.homed);
}
