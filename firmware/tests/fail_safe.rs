//! Inputs fail towards safe, through the whole Controller: an e-stop loop that opens once has
//! opened, a clock that stalls or keeps overrunning is a timing fault, a lever wire that
//! breaks now and then is a lever fault, a pin that cannot be read reads as its unsafe level,
//! and what the cab shows (the lamp) follows what it knows. The figures in the doc comments
//! were measured before each rule, on the same cases.

mod common;

use common::Rig;
use firmware::{Config, Mechanism};
use protocol::{alarm, fault, CtrlMode};

const HOIST: Mechanism = Mechanism::Hoist;
const TROLLEY: Mechanism = Mechanism::Trolley;

/// The trolley at full speed.
fn trolley_at_speed() -> Rig {
    let mut r = Rig::default().ready();
    r.lever(TROLLEY, 1.0);
    r.run(6000);
    assert!(r.c.snapshot().model.xd() > 1.3);
    r
}

/// The loop open `open_ms` of every `period_ms` for 2 s; the tick the e-stop latched.
fn chatter(r: &mut Rig, open_ms: u64, period_ms: u64) -> Option<u64> {
    let mut latched = None;
    for k in 0..2000 {
        r.c.io_mut().estop.0.level = k % period_ms >= open_ms;
        r.step();
        if latched.is_none() && r.c.snapshot().faults & fault::ESTOP != 0 {
            latched = Some(k);
        }
    }
    r.c.io_mut().estop.0.level = true;
    latched
}

/// Open 4 ms of every 10 ms (40 % open), or 1–4 ms of every 50 ms: no fault, no alarm, the
/// trolley still at 1.35 m/s, the seat's enable cut with nothing to say why; only 5 open
/// samples in 10 latched. Now the first open sample latches the e-stop and every drive brakes.
#[test]
fn a_short_open_estop_loop_latches_at_its_first_open_sample() {
    for (open, period) in [(4, 10), (1, 50), (2, 50), (4, 50)] {
        let mut r = trolley_at_speed();
        let at = chatter(&mut r, open, period);
        assert_eq!(at, Some(0), "{open} ms of every {period}: latched at {at:?}");
        r.run(5000);
        let s = r.c.snapshot();
        assert_eq!(s.mode, CtrlMode::EStop);
        assert_eq!(s.faults, fault::ESTOP, "the cab says why");
        assert_eq!(s.model.xd(), 0.0, "{open}/{period}: the trolley still moves");
        assert!(!s.cylinder.enable);
    }
}

/// A 1.2 ms tick every 5th, 6th or 10th tick: 1 000 overruns in 5 s, the watchdog still fed
/// 4 000 times, no fault. Now more than 10 overruns in any 1 000 ticks latch the timing fault
/// (within the first 110 ticks at every 10th).
#[test]
fn periodic_overruns_latch_the_timing_fault() {
    for every in [5u64, 6, 10] {
        let mut r = trolley_at_speed();
        let mut latched = None;
        for k in 0..5000 {
            r.c.io_mut().clock.step = if k % every == 0 { 1200 } else { 100 };
            r.step();
            if latched.is_none() && r.c.snapshot().faults & fault::TIMING != 0 {
                latched = Some(k);
            }
        }
        let at = latched.unwrap_or_else(|| panic!("every {every}th tick overran and nothing latched"));
        assert!(at <= 10 * every, "every {every}th: latched at tick {at}");
        assert_eq!(r.c.snapshot().mode, CtrlMode::Fault);
    }
    // Ten in a second are not more than 1 %.
    let mut r = Rig::default().ready();
    for k in 0..3000u64 {
        r.c.io_mut().clock.step = if k % 101 == 0 { 1200 } else { 100 };
        r.step();
    }
    assert_eq!(r.c.snapshot().faults, 0, "one overrun in 101 ticks latched");
    assert!(r.c.snapshot().counters.overruns >= 29);
}

/// One 25 ms hang counted as two overruns and no fault. Now a tick longer than two periods,
/// or a start more than two periods after the last, latches the timing fault at once.
#[test]
fn a_tick_or_a_gap_longer_than_two_periods_latches_at_once() {
    let mut r = Rig::default().ready();
    r.c.io_mut().clock.step = 2001;
    r.step();
    assert_ne!(r.c.snapshot().faults & fault::TIMING, 0, "a 2.001 ms tick");
    let mut r = Rig::default().ready();
    r.c.io_mut().clock.step = 2000;
    r.step();
    r.c.io_mut().clock.step = 100;
    r.run(5);
    assert_eq!(r.c.snapshot().faults, 0, "a 2 ms tick is an overrun, not yet a stall");
    // The next tick starts 25 ms after the last one (a hang between ticks).
    let t = r.c.ticks() as u32;
    r.c.io_mut().clock.now = t.wrapping_mul(1000).wrapping_add(24_000);
    r.c.tick();
    assert_ne!(r.c.snapshot().faults & fault::TIMING, 0, "a 25 ms gap");
}

/// The gap between tick starts: up to 1.5 ms is on time, more is a missed tick (an
/// overrun); up to two periods is no more than that, more latches the timing fault.
#[test]
fn the_gap_between_ticks_has_exact_bounds() {
    for (gap, overrun, fault) in
        [(1500u32, false, false), (1501, true, false), (2000, true, false), (2001, true, true)]
    {
        let mut r = Rig::default().ready();
        let before = r.c.snapshot().counters.overruns;
        let t = r.c.ticks() as u32;
        r.c.io_mut().clock.now = t.wrapping_mul(1000).wrapping_add(gap - 1000);
        r.c.tick();
        let s = r.c.snapshot();
        assert_eq!(s.counters.overruns > before, overrun, "gap {gap} µs");
        assert_eq!(s.faults & fault::TIMING != 0, fault, "gap {gap} µs");
    }
}

/// A lever wire that breaks every other sample, or 4 of 5, never made a run of 5 and was
/// never a fault (the last good value held). Now out-of-band samples weigh 4 against each
/// good one: more than one in five, however spread, faults the axis; one in ten does not.
#[test]
fn an_intermittent_lever_wire_is_a_lever_fault() {
    for (bad, of) in [(1u64, 2u64), (4, 5), (2, 5), (1, 4)] {
        let mut r = Rig::default().ready();
        r.lever(TROLLEY, 0.6);
        r.run(2000);
        let good = r.c.io().adc.0[TROLLEY];
        let mut faulted = None;
        for k in 0..2000u64 {
            let raw = if k % of < bad { 0 } else { good };
            r.raw(TROLLEY, raw);
            r.step();
            if faulted.is_none() && r.c.snapshot().lever_faults.trolley {
                faulted = Some(k);
            }
        }
        let at = faulted.unwrap_or_else(|| panic!("{bad} of {of} samples broken: no fault"));
        assert!(at < 200, "{bad} of {of}: faulted after {at} samples");
        assert_ne!(r.c.snapshot().faults & fault::LEVER_TROLLEY, 0);
    }
    // A spike every tenth sample is noise.
    let mut r = Rig::default().ready();
    r.lever(TROLLEY, 0.6);
    r.run(100);
    let good = r.c.io().adc.0[TROLLEY];
    for k in 0..5000u64 {
        r.raw(TROLLEY, if k % 10 == 0 { 0 } else { good });
        r.step();
    }
    assert!(!r.c.snapshot().lever_faults.trolley);
}

/// Lit on any fault and any alarm but the zero interlock's; off again once they clear.
#[test]
fn the_alarm_lamp_follows_faults_and_alarms() {
    let mut r = Rig::default();
    r.step();
    assert!(r.c.io().lamp.0.level, "no host yet at power-up: HOST_LOST lights it");
    let mut r = r.ready();
    r.run(100);
    assert!(!r.c.io().lamp.0.level, "healthy and Ready: off");
    r.c.io_mut().estop.0.level = false;
    r.step();
    assert!(r.c.io().lamp.0.level, "e-stop");
    r.c.io_mut().estop.0.level = true;
    r.run(50);
    r.instructor().reset = true;
    r.run_until(500, |s| s.mode == CtrlMode::WaitLeversZero || s.mode == CtrlMode::Ready).expect("reset");
    assert!(!r.c.io().lamp.0.level, "only the zero interlock waits: off");
    r.instructor().wind_mean = 25.0;
    r.run_until(3000, |s| s.alarms & alarm::WIND != 0).expect("wind alarm");
    assert!(r.c.io().lamp.0.level, "an alarm lights it");
    r.instructor().wind_mean = 0.0;
    r.run_until(20_000, |s| s.alarms & alarm::WIND == 0).expect("the wind drops");
    r.run(2);
    assert!(!r.c.io().lamp.0.level, "cleared: off");
}

/// The key gates the seat too: with the key off at power-up the seat is never enabled or
/// homed (an equivalence claimed for `Safety::key` → true: with it, the seat enabled at
/// tick 0).
#[test]
fn with_the_key_off_the_seat_is_never_enabled() {
    let mut r = Rig::default();
    r.c.io_mut().key.0.level = false;
    for _ in 0..3000 {
        r.step();
        assert!(!r.c.snapshot().cylinder.enable, "enabled with the key off at tick {}", r.c.ticks());
    }
    r.c.io_mut().key.0.level = true;
    r.run_until(2000, |s| s.cylinder.enable).expect("enabled once the key is on");
}

/// The wind limit is a mean above 20 m/s: exactly 20.0 (which the DBC's 0.1 m/s steps carry
/// exactly) keeps the gantry going.
#[test]
fn a_wind_of_exactly_the_limit_is_not_a_wind_stop() {
    let mut r = Rig::default().ready();
    let limit = r.c.limits().wind_limit;
    r.instructor().wind_mean = limit;
    r.run(5000);
    let s = r.c.snapshot();
    assert_eq!(s.wind_mean, limit, "decoded exactly");
    assert!(!s.wind_stop && s.alarms & alarm::WIND == 0);
    r.instructor().wind_mean = limit + 0.1;
    r.run(5000);
    assert!(r.c.snapshot().wind_stop);
}

/// A pin that cannot be read is its unsafe-to-ignore level: the e-stop open, the key off,
/// the servo not ready, the end switch hit, no reset, no twistlock button.
#[test]
fn a_pin_that_cannot_be_read_reads_as_its_safe_level() {
    let mut r = Rig::default().ready();
    r.c.io_mut().estop.0.fails = true;
    r.step();
    assert_eq!(r.c.snapshot().mode, CtrlMode::EStop, "e-stop pin error");
    let mut r = Rig::default().ready();
    r.c.io_mut().key.0.fails = true;
    r.run(100);
    assert_eq!(r.c.snapshot().mode, CtrlMode::WaitLeversZero, "key pin error");
    assert!(!r.c.snapshot().inputs.key);
    let mut r = Rig::default().ready();
    r.run_until(3000, |s| s.cylinder.enable).expect("seat enabled");
    r.c.io_mut().servo_ready.0.fails = true;
    r.step();
    assert!(!r.c.snapshot().cylinder.enable, "servo ready pin error");
    assert_ne!(r.c.snapshot().faults & fault::SERVO, 0);
    let mut r = Rig::default().ready();
    r.c.io_mut().end_switch.0.fails = true;
    r.step();
    assert_ne!(r.c.snapshot().faults & fault::CYL_END_SWITCH, 0, "end switch pin error");
    // The reset, lock and unlock buttons read as released.
    let mut r = Rig::default().ready();
    r.c.io_mut().estop.0.level = false;
    r.step();
    r.c.io_mut().estop.0.level = true;
    r.run(50);
    let io = r.c.io_mut();
    (io.reset, io.lock, io.unlock) = (common::failing_pin(), common::failing_pin(), common::failing_pin());
    r.run(500);
    let s = r.c.snapshot();
    assert_eq!(s.mode, CtrlMode::EStop, "a reset from a pin that cannot be read");
    assert!(!s.inputs.reset && !s.inputs.lock && !s.inputs.unlock);
}

/// An output that cannot be written is counted as an I/O error.
#[test]
fn an_output_that_cannot_be_written_is_counted() {
    let mut r = Rig::default().ready();
    let before = r.c.snapshot().counters.io_errors;
    r.c.io_mut().lamp.0.fails = true;
    r.run(10);
    assert_eq!(r.c.snapshot().counters.io_errors, before + 10);
    r.c.io_mut().lamp.0.fails = false;
    r.c.io_mut().servo_enable.0.fails = true;
    r.run(10);
    assert_eq!(r.c.snapshot().counters.io_errors, before + 20);
}

/// A hoist whose load needs more than the drive's n0 at full speed: the command saturates at
/// `n0_max`, never beyond.
#[test]
fn the_hoist_drive_never_gets_more_than_its_n0_max() {
    let mut cfg = Config::default_crane();
    // Rated faster than n0_max allows, loaded or not: the speed is clamped there, so the
    // reference alone reaches n0_max, and holding the load adds c_h·T/k on top.
    (cfg.params.hoist.rated_speed, cfg.params.hoist_speed_empty) = (3.0, 3.0);
    let mut r = Rig::new(cfg).ready();
    let n0_max = r.c.limits().hoist.n0_max;
    r.lever(HOIST, 1.0);
    let mut top = 0.0f32;
    for _ in 0..8000 {
        r.step();
        let n0 = r.c.snapshot().n0.hoist;
        assert!(n0 <= n0_max, "n0 {n0} over {n0_max}");
        top = top.max(n0);
    }
    assert_eq!(top, n0_max, "the command saturated (the clamp acts)");
}

/// Travelling in a slowdown zone lights the slowdown alarm; back in free travel it goes out.
#[test]
fn the_slowdown_alarm_shows_the_zone() {
    let mut r =
        Rig::new(Config { initial: model_core::State::at_rest(55.0, 50.0, 20.0), ..Config::default_crane() })
            .ready();
    r.lever(TROLLEY, 1.0);
    r.run_until(20_000, |s| s.alarms & alarm::SLOWDOWN != 0).expect("the slowdown alarm");
    assert_eq!(r.c.snapshot().zones.trolley, firmware::Zone::Slowdown);
    // Standing in the zone with the lever at zero is no slowdown.
    r.lever(TROLLEY, 0.0);
    r.run(3000);
    assert_eq!(r.c.snapshot().alarms & alarm::SLOWDOWN, 0);
    assert_eq!(r.c.snapshot().zones.trolley, firmware::Zone::Free);
    r.lever(TROLLEY, -1.0);
    r.run_until(20_000, |s| s.alarms & alarm::SLOWDOWN == 0).expect("out of the zone");
}

/// A step the model rejects (here a rope shorter than its guard) is counted, latches the
/// model fault and leaves the state as it was.
#[test]
fn a_rejected_model_step_is_counted_and_latches_the_model_fault() {
    let short = 0.5 * model_core::dynamics::ROPE_GUARD as f32;
    let mut r = Rig::new(Config {
        initial: model_core::State::at_rest(20.0, 50.0, short),
        ..Config::default_crane()
    });
    let before = *r.c.model().state();
    r.run(10);
    let s = r.c.snapshot();
    assert_eq!(s.counters.model_faults, 10);
    assert_ne!(s.faults & fault::MODEL, 0, "faults {:#x}", s.faults);
    assert_eq!(*r.c.model().state(), before);
}
