//! The whole Controller on an emulated board: interlocks, drives, limits, safety, link.

mod common;

use common::{decode, Rig};
use firmware::Brake;
use firmware::Config;
use firmware::Zone;
use firmware::{Axes, Mechanism};
use model_core::{Effective, State};
use protocol::{alarm, fault, inject, CtrlMode, CtrlStatus, CtrlTiming, Frame, LeverEcho, TrolleyState};

const HOIST: Mechanism = Mechanism::Hoist;
const TROLLEY: Mechanism = Mechanism::Trolley;
const GANTRY: Mechanism = Mechanism::Gantry;

fn at(x: f32, y: f32, l: f32) -> Config {
    Config { initial: State::at_rest(x, y, l), ..Config::default_crane() }
}

#[test]
fn power_up_with_a_lever_off_zero_does_not_move_until_it_returns() {
    let mut r = Rig::default();
    r.lever(TROLLEY, 1.0);
    r.run(3000);
    let s = *r.c.snapshot();
    assert_eq!(s.mode, CtrlMode::WaitLeversZero);
    assert_ne!(s.alarms & alarm::ZERO_INTERLOCK, 0);
    assert_eq!(s.brakes[TROLLEY], Brake::Set);
    assert_eq!(s.model.xd(), 0.0, "trolley still");
    r.lever(TROLLEY, 0.0);
    assert!(r.run_until(200, |s| s.mode == CtrlMode::Ready).is_some());
    r.lever(TROLLEY, 1.0);
    r.run(2000);
    assert_eq!(r.c.snapshot().mode, CtrlMode::Running);
    assert!(r.c.snapshot().model.xd() > 0.5);
}

#[test]
fn no_motion_without_the_host_or_the_key() {
    let mut r = Rig::default();
    r.heartbeat = false;
    r.run(1000);
    assert_eq!(r.c.snapshot().mode, CtrlMode::WaitLeversZero);
    assert_ne!(r.c.snapshot().alarms & alarm::HOST_LOST, 0);
    let mut r = Rig::default();
    r.c.io_mut().key.0.level = false;
    r.lever(TROLLEY, 1.0);
    r.run(1000);
    assert_eq!(r.c.snapshot().model.xd(), 0.0);
}

#[test]
fn running_returns_to_ready_only_once_every_drive_has_stopped() {
    // Levers back at zero with the trolley still rolling: Running until its brake sets.
    let mut r = Rig::default().ready();
    r.lever(TROLLEY, 1.0);
    r.run_until(10_000, |s| s.mode == CtrlMode::Running).expect("runs");
    r.run(3000);
    r.lever(TROLLEY, 0.0);
    let mut ready_while_moving = false;
    let k = r
        .run_until(10_000, |s| {
            ready_while_moving |= s.mode == CtrlMode::Ready && s.brakes[TROLLEY] != Brake::Set;
            s.mode == CtrlMode::Ready
        })
        .expect("back to Ready");
    assert!(!ready_while_moving, "Ready with the trolley's brake still open");
    // The ramp down from full speed alone takes v_max / ramp (2.7 s).
    let lim = *r.c.limits();
    assert!(k as f32 > lim.trolley.v_max / lim.trolley.ramp * 1000.0, "Ready after {k} ticks");
    assert_eq!(r.c.snapshot().brakes[TROLLEY], Brake::Set);
}

#[test]
fn trolley_ramps_to_the_n0_limited_speed() {
    let mut r = Rig::default().ready();
    let lim = *r.c.limits();
    r.lever(TROLLEY, 1.0);
    // Lever slew (100 ms) + brake release (150 ms) + ramp v_max/a (2.7 s).
    let t_ramp = (lim.trolley.v_max / lim.trolley.ramp * 1000.0) as u64;
    let k = r.run_until(10_000, |s| s.v_ref[TROLLEY] >= lim.trolley.v_max).expect("ramp reaches v_max");
    let expect = t_ramp + u64::from(lim.brake_release_ticks);
    assert!(k.abs_diff(expect) < 120, "ramp took {k} ticks, expected ≈{expect}");
    r.run(10_000);
    let s = r.c.snapshot();
    assert!(s.n0[TROLLEY] <= lim.trolley.n0_max);
    // Steady speed = n0 minus the running-resistance slip (MODEL.md §8.5): within 2 %.
    let v = s.model.xd();
    assert!((v - lim.trolley.v_max).abs() < 0.02 * lim.trolley.v_max, "v = {v}");
}

#[test]
fn hoist_holds_the_load_when_the_brake_opens_and_does_not_creep_at_rest() {
    let mut r = Rig::default().ready();
    let l0 = r.c.snapshot().model.l();
    // A tap on the lever: brake releases, reference stays tiny, lever returns.
    r.lever(HOIST, 0.06);
    r.run_until(1000, |s| s.brakes[HOIST] == Brake::Open).expect("brake opens");
    r.lever(HOIST, 0.0);
    let mut max_creep: f32 = 0.0;
    let mut sag: f32 = 0.0;
    let mut open_ticks = 0;
    for _ in 0..2000 {
        r.step();
        let s = r.c.snapshot();
        if s.brakes[HOIST] == Brake::Open && s.v_ref[HOIST] == 0.0 {
            open_ticks += 1;
            max_creep = max_creep.max(s.model.ld().abs());
        }
        sag = sag.max(s.model.l() - l0);
    }
    assert!(open_ticks > 50, "the brake was open at zero reference for {open_ticks} ticks");
    // Without compensation the drive would give no torque at n0 = 0 and the 25.8 t load
    // would fall at ~g·m/(m + m_eq) ≈ 4 m/s² — 5 mm in the first 50 ms.
    assert!(max_creep < 1e-3, "creep {max_creep} m/s at zero reference");
    assert!(sag < 1e-3, "sag {sag} m");
    assert_eq!(r.c.snapshot().brakes[HOIST], Brake::Set);
}

#[test]
fn hoist_speed_follows_the_load() {
    for (container, expect) in [(0.0f64, 2.0f32), (22_000.0, 2.0 - 22.0 / 45.0), (45_000.0, 1.0)] {
        let mut cfg = at(0.0, 50.0, 44.0);
        cfg.params.payload.container_mass = container.max(1.0);
        let mut r = Rig::new(cfg).ready();
        r.lever(HOIST, 1.0);
        r.run(6000);
        let s = r.c.snapshot();
        assert!((s.hoist_speed_limit - expect).abs() < 0.01, "limit {} vs {expect}", s.hoist_speed_limit);
        let v = -s.model.ld();
        assert!((v - expect).abs() < 0.02 * expect, "container {container}: hoisting at {v}, limit {expect}");
    }
}

#[test]
fn estop_at_speed_brakes_every_drive_and_cuts_the_cylinder_enable_at_once() {
    let mut r = Rig::default().ready();
    r.lever(TROLLEY, 1.0);
    r.run(5000);
    assert!(r.c.snapshot().cylinder.enable);
    r.c.io_mut().estop.0.level = false;
    r.step();
    assert!(!r.c.io().servo_enable.0.level, "enable cut in the same tick");
    r.run(10);
    let s = *r.c.snapshot();
    assert_eq!(s.mode, CtrlMode::EStop);
    assert_ne!(s.faults & fault::ESTOP, 0);
    assert_eq!(s.brakes, Axes::splat(Brake::Set));
    assert!(s.modes.iter().all(|m| matches!(m, Effective::Braking | Effective::Locked)));
    // Brake torque 1.5 × rated decelerates ~80 t at ≈1.3 m/s²: stopped within 2 s.
    let k = r.run_until(3000, |s| s.modes[TROLLEY] == Effective::Locked).expect("trolley stops");
    assert!(k < 2000, "{k}");
    // Releasing the e-stop is not enough.
    r.c.io_mut().estop.0.level = true;
    r.run(500);
    assert_eq!(r.c.snapshot().mode, CtrlMode::EStop);
    // Reset with the lever still deflected is refused, with it at zero accepted.
    r.c.io_mut().reset.0.level = true;
    r.run(50);
    r.c.io_mut().reset.0.level = false;
    r.run(50);
    assert_eq!(r.c.snapshot().mode, CtrlMode::EStop);
    assert_eq!(r.c.snapshot().counters.resets_refused, 1);
    r.lever(TROLLEY, 0.0);
    r.run(200);
    r.c.io_mut().reset.0.level = true;
    r.run(50);
    r.c.io_mut().reset.0.level = false;
    assert!(r.run_until(100, |s| s.mode == CtrlMode::Ready).is_some());
    assert_eq!(r.c.snapshot().faults, 0);
}

/// Drives one mechanism towards an end from `cfg` and returns (max speed inside the slowdown
/// zone, final position, snapshot).
fn run_to_end(cfg: Config, axis: Mechanism, lever: f32) -> (f32, f32, firmware::Snapshot) {
    let mut r = Rig::new(cfg).ready();
    let lim = *r.c.limits();
    let a = Axes::new(lim.hoist, lim.trolley, lim.gantry)[axis];
    r.lever(axis, lever);
    let mut max_in_zone: f32 = 0.0;
    let mut entered = false;
    for _ in 0..120_000 {
        r.step();
        let s = r.c.snapshot();
        let (pos, v) = match axis {
            HOIST => (s.model.l(), -s.model.ld()),
            TROLLEY => (s.model.x(), s.model.xd()),
            _ => (s.model.y(), s.model.yd()),
        };
        let dist = if (v > 0.0) == (axis != HOIST) { a.stop_hi - pos } else { pos - a.stop_lo };
        // The reference drops to the slowdown speed at the zone's start and the ramp takes
        // (v² − v_s²)/2a to get there; measure from that point (+0.3 m of slip) on.
        let top = if axis == HOIST { lim.hoist_v_empty } else { a.v_max };
        let ramp_len = (top * top - a.slowdown_speed * a.slowdown_speed) / (2.0 * a.ramp) + 0.3;
        if dist < a.slowdown_len - ramp_len {
            entered = true;
            max_in_zone = max_in_zone.max(v.abs());
        }
        if entered && s.brakes[axis] == Brake::Set {
            break;
        }
    }
    let s = *r.c.snapshot();
    let pos = match axis {
        HOIST => s.model.l(),
        TROLLEY => s.model.x(),
        _ => s.model.y(),
    };
    assert!(entered, "axis {axis:?} never reached its slowdown zone");
    (max_in_zone, pos, s)
}

#[test]
fn slowdown_and_stop_at_every_end_without_final_limit() {
    let lim = firmware::Limits::default();
    let cases = [
        (TROLLEY, 1.0, at(lim.trolley.stop_hi - 12.0, 50.0, 20.0), lim.trolley, true),
        (TROLLEY, -1.0, at(lim.trolley.stop_lo + 12.0, 50.0, 20.0), lim.trolley, false),
        (GANTRY, 1.0, at(0.0, lim.gantry.stop_hi - 8.0, 20.0), lim.gantry, true),
        (GANTRY, -1.0, at(0.0, lim.gantry.stop_lo + 8.0, 20.0), lim.gantry, false),
        // Hoist up runs to the top (small l), lowering to the bottom.
        (HOIST, 1.0, at(0.0, 50.0, lim.hoist.stop_lo + 12.0), lim.hoist, false),
        (HOIST, -1.0, at(0.0, 50.0, lim.hoist.stop_hi - 12.0), lim.hoist, true),
    ];
    for (axis, lever, cfg, a, hi) in cases {
        let (vmax, pos, s) = run_to_end(cfg, axis, lever);
        // The drive's slip lets the speed differ from its reference by < 2 %.
        assert!(vmax <= a.slowdown_speed * 1.03, "axis {axis:?}: {vmax} m/s in the slowdown zone");
        let stop = if hi { a.stop_hi } else { a.stop_lo };
        // Stopping from the slowdown speed at the ramp rate: v²/2a = 5–8 cm past the stop point.
        let over = a.slowdown_speed * a.slowdown_speed / (2.0 * a.ramp) + 0.02;
        let past = if hi { pos - stop } else { stop - pos };
        assert!((-0.01..over).contains(&past), "axis {axis:?} stopped {past} m past its stop point");
        assert_eq!(s.faults & fault::FINAL_LIMIT, 0);
        assert_eq!(s.zones[axis], Zone::Stop);
        assert_eq!(s.targets[axis], 0.0, "lever still on, target zero at the stop");
    }
}

#[test]
fn overtravel_into_a_final_limit_latches_the_fault_and_only_allows_moving_out() {
    let lim = firmware::Limits::default();
    // Rolling at 1.3 m/s just past the stop point: the brakes cannot stop it before the final.
    let mut s0 = [0.0f32; 10];
    s0[0] = lim.trolley.stop_hi + 0.7;
    s0[1] = 1.3;
    s0[2] = 50.0;
    s0[4] = 20.0;
    let cfg = Config { initial: State::from_array(s0), ..Config::default_crane() };
    let mut r = Rig::new(cfg);
    r.run(3000);
    let s = *r.c.snapshot();
    assert!(s.model.x() > lim.trolley.final_hi);
    assert_ne!(s.faults & fault::FINAL_LIMIT, 0);
    assert_eq!(s.mode, CtrlMode::Fault);
    // Reset; then the lever towards the end is refused, away from it works.
    r.instructor().reset = true;
    r.run(200);
    r.instructor().reset = false;
    assert!(r.run_until(500, |s| s.mode == CtrlMode::Ready).is_some(), "{:?}", r.c.snapshot().mode);
    r.lever(TROLLEY, 1.0);
    r.run(1000);
    assert_eq!(r.c.snapshot().targets[TROLLEY], 0.0);
    assert_eq!(r.c.snapshot().brakes[TROLLEY], Brake::Set);
    r.lever(TROLLEY, -1.0);
    r.run(2000);
    assert!(r.c.snapshot().model.xd() < -0.1);
    assert_eq!(r.c.snapshot().faults & fault::FINAL_LIMIT, 0, "leaving the final zone is no new fault");
}

#[test]
fn overload_inhibits_hoisting_up_but_not_lowering() {
    let mut cfg = at(0.0, 50.0, 20.0);
    let lim = firmware::Limits::default();
    cfg.params.payload.container_mass = f64::from(lim.rated_load) * 1.15;
    let mut r = Rig::new(cfg).ready();
    r.run(500);
    let s = *r.c.snapshot();
    assert!(s.overload);
    assert_ne!(s.alarms & alarm::OVERLOAD, 0);
    r.lever(HOIST, 1.0);
    r.run(2000);
    assert_eq!(r.c.snapshot().targets[HOIST], 0.0);
    assert!(r.c.snapshot().model.ld().abs() < 1e-3, "no hoisting up");
    assert_ne!(r.c.snapshot().alarms & alarm::ZERO_INTERLOCK, 0, "hoist waits for its lever at zero");
    // Straight to lowering: the stopped hoist first needs its lever at zero.
    r.lever(HOIST, -1.0);
    r.run(1000);
    assert!(r.c.snapshot().model.ld().abs() < 1e-3, "no lowering before the lever was at zero");
    r.lever(HOIST, 0.0);
    r.run(100);
    r.lever(HOIST, -1.0);
    r.run(3000);
    assert!(r.c.snapshot().model.ld() > 0.5, "lowering allowed: l̇ = {}", r.c.snapshot().model.ld());
}

#[test]
fn injected_load_cell_fault_reads_as_overload() {
    let mut r = Rig::default().ready();
    r.instructor().fault_inject = inject::OVERLOAD_SENSOR;
    r.run(1000);
    assert!(r.c.snapshot().overload);
}

#[test]
fn wind_above_the_limit_stops_the_gantry_only() {
    let mut r = Rig::default().ready();
    r.lever(GANTRY, 1.0);
    r.lever(TROLLEY, 1.0);
    r.run(6000);
    assert!(r.c.snapshot().model.yd() > 0.7);
    r.instructor().wind_mean = 22.0;
    r.run(200);
    let s = *r.c.snapshot();
    assert!(s.wind_stop);
    assert_ne!(s.alarms & alarm::WIND, 0);
    assert_eq!(s.targets[GANTRY], 0.0);
    // A controlled stop on the ramp (0.75 m/s at 0.2 m/s² ≈ 3.75 s), then the brake sets.
    let k = r.run_until(8000, |s| s.brakes[GANTRY] == Brake::Set).expect("gantry stops");
    assert!(k > 3000, "ramped, not braked: {k}");
    assert!(r.c.snapshot().model.xd() > 1.0, "trolley keeps going");
    // Wind drops below the clear level, the lever still held: the gantry stays stopped.
    r.instructor().wind_mean = 15.0;
    r.run(3000);
    assert!(!r.c.snapshot().wind_stop);
    assert_eq!(r.c.snapshot().model.yd(), 0.0, "no restart by itself");
    assert_ne!(r.c.snapshot().alarms & alarm::ZERO_INTERLOCK, 0);
    // Lever back to zero, then forward: it runs again.
    r.lever(GANTRY, 0.0);
    r.run(100);
    r.lever(GANTRY, 1.0);
    r.run(3000);
    assert!(r.c.snapshot().model.yd() > 0.3);
}

#[test]
fn heartbeat_loss_ramps_to_stop_and_recovers_when_the_host_returns() {
    let mut r = Rig::default().ready();
    r.lever(TROLLEY, 1.0);
    r.run(5000);
    r.heartbeat = false;
    let k = r.run_until(1000, |s| s.alarms & alarm::HOST_LOST != 0).expect("host loss detected");
    // Last heartbeat ≤ 100 ms before the stop, timeout 300 ms.
    assert!((200..=420).contains(&k), "{k}");
    assert!(!r.c.snapshot().host_ok);
    // Ramp down at the trolley ramp, not the brake.
    let k = r.run_until(6000, |s| s.brakes[TROLLEY] == Brake::Set).expect("trolley stops");
    assert!(k > 2000, "ramp, not brake: {k}");
    r.run(2);
    assert_eq!(r.c.snapshot().faults, 0, "host loss is an alarm, not a latched fault");
    assert_eq!(r.c.snapshot().mode, CtrlMode::WaitLeversZero);
    // Host back: the lever held on still does not move the crane until it has been at zero.
    r.heartbeat = true;
    r.run(1000);
    assert!(r.c.snapshot().host_ok);
    assert_eq!(r.c.snapshot().alarms & alarm::HOST_LOST, 0);
    assert_eq!(r.c.snapshot().mode, CtrlMode::WaitLeversZero);
    r.lever(TROLLEY, 0.0);
    r.run(300);
    r.lever(TROLLEY, 1.0);
    r.run(3000);
    assert!(r.c.snapshot().model.xd() > 0.5);
    assert_eq!(r.c.snapshot().counters.link.host_losses, 1);
}

#[test]
fn lever_wire_break_mid_travel_stops_that_axis_only() {
    let mut r = Rig::default().ready();
    r.lever(TROLLEY, 1.0);
    r.lever(HOIST, 0.5);
    r.run(5000);
    r.raw(TROLLEY, 0);
    r.run(20);
    let s = *r.c.snapshot();
    assert!(s.lever_faults[TROLLEY]);
    assert_ne!(s.faults & fault::LEVER_TROLLEY, 0);
    assert_ne!(s.alarms & alarm::LEVER, 0);
    assert_eq!(s.mode, CtrlMode::Running);
    r.run(5000);
    let s = *r.c.snapshot();
    assert_eq!(s.brakes[TROLLEY], Brake::Set);
    assert!(-s.model.ld() > 0.5, "hoist still hoisting");
    // Wire repaired, lever at zero, reset: axis back.
    r.lever(HOIST, 0.0);
    r.lever(TROLLEY, 0.0);
    r.run(3000);
    r.instructor().reset = true;
    r.run(200);
    assert!(!r.c.snapshot().lever_faults[TROLLEY]);
    assert_eq!(r.c.snapshot().faults, 0);
}

#[test]
fn injected_faults_reach_the_status_frame() {
    for (bit, expect) in [
        (inject::LEVER_HOIST_BREAK, fault::LEVER_HOIST),
        (inject::LEVER_TROLLEY_BREAK, fault::LEVER_TROLLEY),
        (inject::LEVER_GANTRY_BREAK, fault::LEVER_GANTRY),
        (inject::LEVER_HOIST_SHORT, fault::LEVER_HOIST),
        (inject::ESTOP, fault::ESTOP),
        (inject::SERVO_NOT_READY, fault::SERVO),
        (inject::CYL_END_SWITCH, fault::CYL_END_SWITCH),
        (inject::CYL_FOLLOWING, fault::CYL_FOLLOWING),
        (inject::TICK_OVERRUN, fault::TIMING),
    ] {
        let mut r = Rig::default().ready();
        r.keep_tx = true;
        r.instructor().fault_inject = bit;
        r.run(300);
        let st: Vec<CtrlStatus> = decode(&r.c.io().can.tx);
        assert!(st.last().is_some_and(|s| s.faults & expect != 0), "inject {bit:#x}: {:?}", st.last());
    }
}

#[test]
fn tick_overruns_are_counted_latch_timing_and_starve_the_watchdog() {
    let mut r = Rig::default().ready();
    let fed = u64::from(r.c.io().watchdog.0);
    assert_eq!(fed, r.c.ticks(), "fed once per completed tick");
    // One slow tick: counted, no fault.
    r.c.io_mut().clock.step = 1200;
    r.step();
    r.c.io_mut().clock.step = 100;
    r.run(10);
    assert_eq!(r.c.snapshot().counters.overruns, 1);
    assert_eq!(r.c.snapshot().faults, 0);
    assert_eq!(u64::from(r.c.io().watchdog.0), fed + 10);
    // Three in a row: timing fault.
    r.c.io_mut().clock.step = 1200;
    r.run(3);
    let s = *r.c.snapshot();
    assert_eq!(s.counters.overruns, 4);
    assert_ne!(s.faults & fault::TIMING, 0);
    assert_eq!(u64::from(r.c.io().watchdog.0), fed + 10, "no feed from an overrunning tick");
}

#[test]
fn broadcast_runs_at_the_dbc_rates_with_consistent_cycle_counters() {
    let mut r = Rig::default();
    r.keep_tx = true;
    r.run(1000);
    let tx = r.c.io().can.tx.clone();
    let status: Vec<CtrlStatus> = decode(&tx);
    let timing: Vec<CtrlTiming> = decode(&tx);
    let trolley: Vec<TrolleyState> = decode(&tx);
    let echo: Vec<LeverEcho> = decode(&tx);
    assert_eq!(status.len(), 100);
    assert_eq!(trolley.len(), 100);
    assert_eq!(echo.len(), 100);
    assert_eq!(timing.len(), 10);
    for (k, (s, t)) in status.iter().zip(&trolley).enumerate() {
        assert_eq!(usize::from(s.state_seq), k);
        assert_eq!(t.cycle, (s.state_seq & 0xF) as u8);
    }
    assert_eq!(timing.last().map(|t| t.tick_counter), Some(900));
    // Every frame in the log decodes.
    assert!(tx.iter().all(|f| protocol::decode_any(f).is_ok()));
}

#[test]
fn full_tx_queue_drops_the_oldest_frames_counts_them_and_never_blocks() {
    let mut r = Rig::default();
    r.keep_tx = true;
    r.c.io_mut().can.busy = true;
    r.run(100);
    let s = *r.c.snapshot();
    // 10 cycles × 8 frames + 1 timing + 2 spreader frames = 83 queued into 24 places.
    let queued = s.counters.link.tx_queued;
    assert_eq!(queued, 83);
    assert_eq!(s.counters.link.tx_dropped, queued - firmware::TX_QUEUE as u32);
    assert_ne!(s.alarms & alarm::CAN_TX_DROP, 0);
    assert_eq!(r.c.ticks(), 100, "every tick completed");
    // Each new status replaced the one still waiting: no status older than a cycle is sent.
    assert_eq!(s.counters.link.tx_superseded, 9);
    // Bus free again: the newest frames come out, the status first, then the new cycle.
    r.c.io_mut().can.busy = false;
    r.step();
    assert_eq!(
        r.c.io().can.tx.first().map(|f| f.id),
        Some(<CtrlStatus as protocol::CanMessage>::ID),
        "the status goes first"
    );
    r.step();
    let st: Vec<CtrlStatus> = decode(&r.c.io().can.tx);
    let seqs: Vec<u16> = st.iter().map(|s| s.state_seq).collect();
    // Tick 100 sends cycle 9's status (the only one left), latches cycle 10; tick 101
    // encodes cycle 10's status.
    assert_eq!(seqs, [9, 10]);
}

#[test]
fn bad_host_frames_are_rejected_and_counted() {
    let mut r = Rig::default().ready();
    let mut f = r.hb_tx.encode(&protocol::HostHeartbeat::default());
    f.data[0] ^= 0xFF;
    r.send(f);
    r.send(Frame { id: 0x20, len: 3, data: [1, 2, 3, 0, 0, 0, 0, 0] });
    r.send(Frame { id: 0x7FF, len: 8, data: [0xFF; 8] });
    r.run(2);
    let c = r.c.snapshot().counters.link;
    assert_eq!(c.rx_rejected, 2);
    assert_eq!(c.rx_ignored, 1);
    assert_ne!(r.c.snapshot().alarms & alarm::CAN_RX_REJECT, 0);
    assert_eq!(r.c.snapshot().mode, CtrlMode::Ready);
}

#[test]
fn freeze_holds_the_model() {
    let mut r = Rig::default().ready();
    r.lever(TROLLEY, 1.0);
    r.run(3000);
    r.instructor().freeze = true;
    r.run(150);
    let a = r.c.snapshot().model;
    r.run(1000);
    assert!(r.c.snapshot().frozen);
    assert_eq!(r.c.snapshot().model, a);
    r.instructor().freeze = false;
    r.run(200);
    assert!(r.c.snapshot().model.x() > a.x());
}

#[test]
fn cylinder_homes_holds_neutral_and_shuts_down_on_a_fault() {
    let mut r = Rig::default();
    r.c.io_mut().feedback.0 = 0.02;
    r.run(3000);
    let s = r.c.snapshot().cylinder;
    assert!(s.enable && s.homed);
    assert!(s.cmd.abs() < 1e-3);
    r.instructor().fault_inject = inject::CYL_END_SWITCH;
    r.run(500);
    let s = *r.c.snapshot();
    assert_eq!(s.mode, CtrlMode::Fault);
    assert!(!s.cylinder.enable, "at neutral, then disabled");
    assert!(!r.c.io().servo_enable.0.level);
}

#[test]
fn frames_the_protocol_cannot_hold_are_counted_as_ignored() {
    use embedded_can::{ExtendedId, Frame as _, Id, StandardId};
    use firmware::testing::Wire;
    let mut r = Rig::default().ready();
    let before = r.c.snapshot().counters.link;
    let std_id = Id::Standard(StandardId::new(0x321).expect("11-bit"));
    let bus = &mut r.c.io_mut().can.rx_wire;
    bus.push_back(Wire::new(ExtendedId::new(0x1234_5678).expect("29-bit"), &[1, 2]).expect("frame"))
        .expect("room");
    bus.push_back(Wire { id: std_id, remote: false, len: 12, data: [0; 16] }).expect("room");
    bus.push_back(Wire::new_remote(std_id, 2).expect("remote")).expect("room");
    r.step();
    let after = r.c.snapshot().counters.link;
    assert_eq!(after.rx_ignored, before.rx_ignored + 3, "{after:?}");
    assert_eq!(after.rx_rejected, before.rx_rejected);
    assert_eq!(after.rx_errors, before.rx_errors);
}
