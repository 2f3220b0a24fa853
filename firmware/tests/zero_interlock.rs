//! Every automatic stop with the levers held throughout: the axes stop, stay stopped after the
//! cause clears, and move again only after their lever has been back at zero.

mod common;

use common::Rig;
use firmware::Bay;
use firmware::Brake;
use firmware::{Config, Mechanism};
use model_core::{Params, State, Support};
use protocol::{alarm, fault, inject, CtrlMode, Frame, TxCounter};

const HOIST: Mechanism = Mechanism::Hoist;
const TROLLEY: Mechanism = Mechanism::Trolley;
const GANTRY: Mechanism = Mechanism::Gantry;

/// Trolley and gantry at full lever, at full speed.
fn travelling() -> Rig {
    let mut r = Rig::default().ready();
    r.lever(TROLLEY, 1.0);
    r.lever(GANTRY, 1.0);
    r.run(8000);
    let s = r.c.snapshot();
    assert!(s.model.xd() > 1.0 && s.model.yd() > 0.7, "at speed: {} {}", s.model.xd(), s.model.yd());
    r
}

/// Neither travel axis moves and their brakes are set.
fn at_rest(r: &Rig) -> bool {
    let s = r.c.snapshot();
    s.model.xd() == 0.0
        && s.model.yd() == 0.0
        && s.brakes[TROLLEY] == Brake::Set
        && s.brakes[GANTRY] == Brake::Set
}

/// Runs `n` ticks and asserts the travel axes stay at rest throughout.
fn stays_at_rest(r: &mut Rig, n: u64, why: &str) {
    for k in 0..n {
        r.step();
        assert!(
            at_rest(r),
            "{why}: moved again {k} ticks on (xd {}, yd {})",
            r.c.snapshot().model.xd(),
            r.c.snapshot().model.yd()
        );
    }
}

/// Levers to zero for a while, then back to full: the travel axes run again.
fn rearm_and_go(r: &mut Rig) {
    r.lever(TROLLEY, 0.0);
    r.lever(GANTRY, 0.0);
    r.run(200);
    r.lever(TROLLEY, 1.0);
    r.lever(GANTRY, 1.0);
    r.run(4000);
    let s = r.c.snapshot();
    assert!(
        s.model.xd() > 0.5 && s.model.yd() > 0.3,
        "runs again from zero: {} {}",
        s.model.xd(),
        s.model.yd()
    );
}

#[test]
fn host_lost_for_4_s_at_full_speed_does_not_restart_with_the_levers_held() {
    let mut r = travelling();
    r.heartbeat = false;
    r.run(4000);
    // The gantry (0.2 m/s² from 0.74 m/s) is still running down when the host returns.
    assert!(r.c.snapshot().model.yd() > 0.0, "gantry still moving at the host's return");
    assert_eq!(r.c.snapshot().mode, CtrlMode::WaitLeversZero, "re-armed the moment the host was lost");
    r.heartbeat = true;
    r.run_until(10_000, |s| s.model.xd() == 0.0 && s.model.yd() == 0.0).expect("comes to rest");
    r.run(200);
    assert_ne!(r.c.snapshot().alarms & alarm::ZERO_INTERLOCK, 0);
    stays_at_rest(&mut r, 5000, "host back, levers held");
    rearm_and_go(&mut r);
}

#[test]
fn key_off_for_half_a_second_does_not_restart_with_the_levers_held() {
    let mut r = travelling();
    r.c.io_mut().key.0.level = false;
    r.run(500);
    r.c.io_mut().key.0.level = true;
    r.run_until(10_000, |s| s.model.xd() == 0.0 && s.model.yd() == 0.0).expect("comes to rest");
    r.run(200);
    stays_at_rest(&mut r, 5000, "key back on, levers held");
    rearm_and_go(&mut r);
}

#[test]
fn a_freeze_does_not_hide_a_host_loss() {
    let mut r = travelling();
    r.instructor().freeze = true;
    r.run(200);
    r.heartbeat = false;
    r.run(1300);
    r.heartbeat = true;
    r.run(500);
    assert!(r.c.snapshot().host_ok);
    r.instructor().freeze = false;
    r.run_until(10_000, |s| s.model.xd() == 0.0 && s.model.yd() == 0.0).expect("stops after the unfreeze");
    r.run(200);
    stays_at_rest(&mut r, 3000, "host lost during the freeze, levers held");
    rearm_and_go(&mut r);
}

#[test]
fn a_stuck_host_repeating_one_heartbeat_counts_as_lost() {
    let mut r = Rig::default().ready();
    r.heartbeat = false;
    for _ in 0..1000 {
        if r.c.ticks().is_multiple_of(50) {
            // One counter value over and over, each echoing the latest status.
            let stuck = r.live_hb(&mut TxCounter::new());
            r.send(stuck);
        }
        r.step();
    }
    let s = r.c.snapshot();
    assert!(!s.host_ok, "a repeated counter is not a live host");
    assert_ne!(s.alarms & alarm::HOST_LOST, 0);
    assert!(s.counters.link.rx_rejected > 0);
}

#[test]
fn overload_brakes_hoisting_up_at_once_and_needs_the_lever_at_zero() {
    let mut r = Rig::default().ready();
    r.lever(HOIST, 1.0);
    r.run(4000);
    assert!(-r.c.snapshot().model.ld() > 0.5, "hoisting");
    let l0 = r.c.snapshot().model.l();
    r.instructor().fault_inject = inject::OVERLOAD_SENSOR;
    r.run_until(2000, |s| s.overload).expect("overload");
    let l_over = r.c.snapshot().model.l();
    r.run_until(3000, |s| s.model.ld() == 0.0).expect("hoist stops");
    let lifted = l_over - r.c.snapshot().model.l();
    // The brake, not the 0.6 m/s² ramp (which lifts 0.8 m or more from hoisting speed).
    assert!(lifted < 0.4, "lifted {lifted} m while overloaded");
    assert!(l0 > r.c.snapshot().model.l());
    r.instructor().fault_inject = 0;
    r.run_until(3000, |s| !s.overload).expect("overload clears");
    for k in 0..3000 {
        r.step();
        assert!(
            r.c.snapshot().model.ld().abs() < 1e-3,
            "hoist restarted by itself {k} ticks after the overload cleared"
        );
    }
    r.lever(HOIST, 0.0);
    r.run(200);
    r.lever(HOIST, 1.0);
    r.run(3000);
    assert!(-r.c.snapshot().model.ld() > 0.5, "hoists again from zero");
}

#[test]
fn a_chattering_estop_loop_latches_and_the_seat_stays_off_until_reset() {
    let mut r = travelling();
    r.run_until(5000, |s| s.cylinder.enable).expect("seat enabled");
    // Open 4 ms of every 5 ms for 2 s.
    let mut enables = 0;
    let mut was = true;
    for k in 0..2000 {
        r.c.io_mut().estop.0.level = k % 5 == 4;
        r.step();
        let en = r.c.snapshot().cylinder.enable;
        enables += u32::from(en && !was);
        was = en;
    }
    r.c.io_mut().estop.0.level = true;
    r.run(1000);
    let s = *r.c.snapshot();
    assert_eq!(s.mode, CtrlMode::EStop);
    assert_ne!(s.faults & fault::ESTOP, 0);
    assert_eq!(enables, 0, "the seat's enable came back by itself");
    assert!(!s.cylinder.enable);
    assert!(at_rest(&r));
    // Reset with the levers held: refused. Levers at zero: accepted, the seat comes back.
    r.instructor().reset = true;
    r.run(200);
    assert_eq!(r.c.snapshot().mode, CtrlMode::EStop);
    r.instructor().reset = false;
    r.lever(TROLLEY, 0.0);
    r.lever(GANTRY, 0.0);
    r.run(200);
    r.instructor().reset = true;
    r.run_until(1000, |s| s.mode == CtrlMode::Ready).expect("reset accepted");
    r.run_until(1000, |s| s.cylinder.enable).expect("the seat re-enables after the reset");
}

#[test]
fn a_1_ms_estop_bounce_is_an_estop_and_the_seat_stays_off_until_a_reset() {
    let mut r = Rig::default().ready();
    r.run_until(5000, |s| s.cylinder.enable).expect("seat enabled");
    r.c.io_mut().estop.0.level = false;
    r.step();
    assert!(!r.c.snapshot().cylinder.enable, "the enable is cut in the same tick");
    r.c.io_mut().estop.0.level = true;
    r.run(2000);
    let s = *r.c.snapshot();
    assert_eq!(s.faults, fault::ESTOP, "one open sample is an e-stop, and the cab says so");
    assert_eq!(s.mode, CtrlMode::EStop);
    assert!(!s.cylinder.enable);
    r.instructor().reset = true;
    r.run_until(1000, |s| s.cylinder.enable).expect("re-enabled by the reset");
    assert_eq!(r.c.snapshot().faults, 0);
}

#[test]
fn reset_is_refused_with_a_faulted_lever_held_off_zero() {
    let mut r = Rig::default().ready();
    // A wire break latches the trolley lever fault; the wire is fixed with the lever held.
    r.raw(TROLLEY, 0);
    r.run(100);
    assert_ne!(r.c.snapshot().faults & fault::LEVER_TROLLEY, 0);
    r.lever(TROLLEY, 0.8);
    r.run(100);
    r.instructor().reset = true;
    r.run(100);
    let s = *r.c.snapshot();
    assert_ne!(s.faults & fault::LEVER_TROLLEY, 0, "reset accepted with the lever off zero");
    assert!(s.counters.resets_refused > 0);
    assert_eq!(s.model.xd(), 0.0);
    r.instructor().reset = false;
    r.lever(TROLLEY, 0.0);
    r.run(100);
    r.instructor().reset = true;
    r.run(100);
    assert_eq!(r.c.snapshot().faults & fault::LEVER_TROLLEY, 0);
}

#[test]
fn overruns_alternating_with_good_ticks_latch_the_timing_fault() {
    let mut r = Rig::default().ready();
    for k in 0..10 {
        r.c.io_mut().clock.step = if k % 2 == 0 { 1200 } else { 100 };
        r.step();
    }
    let s = *r.c.snapshot();
    assert!(s.counters.overruns >= 3);
    assert_ne!(s.faults & fault::TIMING, 0, "3 of 10 overrunning ticks are a timing fault");
    assert_eq!(s.mode, CtrlMode::Fault);
}

#[test]
fn a_missed_tick_is_an_overrun() {
    let mut r = Rig::default().ready();
    let before = r.c.snapshot().counters.overruns;
    let t = r.c.ticks() as u32;
    // The next tick starts 2 ms after the last one: a tick was missed.
    r.c.io_mut().clock.now = t.wrapping_mul(1000).wrapping_add(1000);
    r.c.tick();
    assert_eq!(r.c.snapshot().counters.overruns, before + 1);
    assert_eq!(r.c.snapshot().counters.watchdog_skipped, before + 1);
}

#[test]
fn the_seat_goes_to_neutral_on_host_loss_and_on_freeze() {
    for cause in ["host", "freeze"] {
        let mut r = Rig::default().ready();
        r.lever(TROLLEY, 1.0);
        r.run_until(10_000, |s| s.cylinder.cmd.abs() > 1e-3).expect("cueing");
        match cause {
            "host" => r.heartbeat = false,
            _ => r.instructor().freeze = true,
        }
        r.run(3000);
        let s = r.c.snapshot();
        assert!(s.cylinder.enable, "{cause}: held at neutral, enabled");
        assert!(s.cylinder.cmd.abs() < 1e-4, "{cause}: seat at {} m, not neutral", s.cylinder.cmd);
    }
}

#[test]
fn hoisting_is_held_to_creep_while_landed() {
    // The spreader standing on a support: hoisting at full lever only creeps until the rope
    // takes the load.
    let p = Params::default_crane();
    let mut bay = Bay::empty();
    bay.push_support(Support { x: [-20.0, 80.0], y: [-50.0, 350.0], top: 0.0, container: false }).unwrap();
    // The box hangs 2 m above the quay.
    let l = 34.0 - (p.payload.height as f32 + 2.0 + p.contact.spreader_height as f32);
    let cfg = Config { initial: State::at_rest(20.0, 50.0, l), bay, ..Config::default_crane() };
    let lim = firmware::Limits::from_params(&cfg.params);
    let mut r = Rig::new(cfg).ready();
    r.lever(HOIST, -1.0);
    r.run_until(60_000, |s| s.landed).expect("lands");
    r.lever(HOIST, 0.0);
    r.run(500);
    r.lever(HOIST, 1.0);
    let mut top: f32 = 0.0;
    for _ in 0..500 {
        r.step();
        let s = r.c.snapshot();
        if s.landed || s.slack {
            top = top.max(s.targets[HOIST]);
        }
    }
    assert!(top > 0.0, "hoisting demanded while landed");
    assert!(top <= lim.hoist_creep + 1e-6, "target {top} above the creep speed {}", lim.hoist_creep);
}

#[test]
fn the_receive_loop_takes_at_most_16_frames_per_tick() {
    let mut r = Rig::default().ready();
    for _ in 0..40 {
        r.send(Frame { id: 0x7F0, len: 8, data: [0; 8] });
    }
    r.step();
    assert_eq!(r.c.io().can.rx.len(), 40 - firmware::RX_PER_TICK);
}
