//! Whole-cab scenarios: the real Controller on the emulated board, every frame over the
//! emulated bus to the host's decoder. Each asserts the safe outcome and that nothing was
//! lost: the host's state-frame counters are continuous (or every gap is accounted for),
//! and every injected fault shows up in the frames the host decoded.

use firmware::Brake;
use firmware::Config;
use hil_tests::emu::adc::Wiring;
use hil_tests::emu::bus::BusFaults;
use hil_tests::sitl::cycle::{self, CycleSetup};
use hil_tests::sitl::operator::lever_for;
use hil_tests::sitl::rig::Rig;
use model_core::{Mechanism, State};
use protocol::{alarm, fault, inject, CtrlMode, Frame, HostHeartbeat, TxCounter};

const HOIST: Mechanism = Mechanism::Hoist;
const TROLLEY: Mechanism = Mechanism::Trolley;
const GANTRY: Mechanism = Mechanism::Gantry;

fn cab(x: f32, y: f32, l: f32) -> Rig {
    let mut cfg = Config::default_crane();
    cfg.initial = State::at_rest(x, y, l);
    rig_with(cfg)
}

fn rig_with(cfg: Config) -> Rig {
    let mut r = Rig::new(cfg, 7).unwrap();
    assert!(r.power_up().is_some(), "not Ready: {:?}", r.snap().mode);
    r
}

/// Lever `axis` at demand `d` (through the lever's curve, as a hand would).
fn lever(r: &mut Rig, axis: Mechanism, d: f32) {
    let cal = r.c.config().levers[axis];
    r.hw.levers.set_demand(axis.index(), lever_for(&cal, d));
}

/// The host decoded every broadcast cycle and every state frame, in order.
fn assert_bus_continuous(r: &Rig) {
    let h = &r.host.report;
    assert!(h.status_frames > 0, "the host heard nothing");
    assert_eq!(h.seq_missing, 0, "broadcast cycles missing");
    assert_eq!(h.cycle_breaks, 0, "state frame cycle counters broken");
    assert_eq!(h.undecodable, 0, "frames the host could not decode");
    // Every frame the cab queued reached the host or is still on its way.
    assert_eq!(r.c.snapshot().counters.link.tx_dropped, 0);
}

/// Frames queued by the cab = delivered + dropped (counted) + still in the cab.
fn assert_accounted(r: &Rig) {
    let l = r.c.snapshot().counters.link;
    let b = r.hw.bus.stats();
    let in_cab = (r.c.link().queued() + r.hw.bus.cab_pending()) as u64;
    assert_eq!(u64::from(l.tx_queued), b.to_host + b.lost_to_host + u64::from(l.tx_dropped) + in_cab);
}

fn reported_fault(r: &Rig, bit: u16) -> bool {
    r.host.report.faults_seen & bit != 0
}
fn reported_alarm(r: &Rig, bit: u16) -> bool {
    r.host.report.alarms_seen & bit != 0
}

/// Zero levers, close the loop, press reset: back to Ready with no faults.
fn recover(r: &mut Rig) {
    for a in 0..3 {
        r.hw.levers.set_position(a, 0.0);
    }
    r.run(200);
    assert!(r.press_reset(), "faults after reset: {}", Rig::fault_names(r.snap().faults));
    assert!(r.run_until(2000, |r| r.snap().mode == CtrlMode::Ready).is_some(), "{:?}", r.snap().mode);
}

#[test]
fn estop_at_full_trolley_speed_with_a_swinging_load() {
    let mut r = cab(5.0, 50.0, 25.0);
    lever(&mut r, TROLLEY, 1.0);
    let v_max = r.c.limits().trolley.v_max;
    assert!(r.run_until(20_000, |r| r.snap().model.xd() > 0.98 * v_max).is_some());
    // The start left the load swinging.
    r.run(2000);
    let swing0 = r.snap().model.phi().abs().max(r.snap().model.phid().abs() / (9.81f32 / 25.0).sqrt());
    assert!(swing0 > 0.005, "no swing to speak of: {swing0}");
    let t_open = r.time();
    r.hw.inputs.estop_closed.set(false);
    // Debounced within 5 ticks; brakes set and the servo enable cut at once.
    assert!(r.run_until(10, |r| r.snap().mode == CtrlMode::EStop).is_some());
    assert!(r.snap().brakes.iter().all(|b| *b == Brake::Set));
    assert!(!r.hw.servo.enabled());
    let x_open = r.snap().model.x();
    let mut max_phi: f32 = 0.0;
    let stopped = r.run_until(20_000, |r| r.snap().model.xd().abs() < 1e-3);
    assert!(stopped.is_some(), "trolley still moving: {}", r.snap().model.xd());
    r.run(5000);
    for _ in 0..5000 {
        r.step();
        max_phi = max_phi.max(r.snap().model.phi().abs());
    }
    // Braked stop from 1.35 m/s: a few metres, well inside the 4 m slowdown + end margins.
    let dist = r.snap().model.x() - x_open;
    assert!(dist > 0.0 && dist < 6.0, "stopping distance {dist}");
    // The load swings after the hard stop but stays a pendulum (no runaway).
    assert!(max_phi < 0.3, "{max_phi}");
    assert!(reported_fault(&r, fault::ESTOP));
    let t_rep = r.host.report.first(|e| e.mode == CtrlMode::EStop).unwrap();
    assert!(t_rep - t_open < 0.02, "reported after {} s", t_rep - t_open);
    assert_bus_continuous(&r);
    // The loop stays open: reset refused.
    assert!(!r.press_reset());
    r.hw.inputs.estop_closed.set(true);
    recover(&mut r);
    assert_bus_continuous(&r);
}

#[test]
fn lever_wire_break_mid_travel_stops_and_is_reported() {
    let mut r = cab(5.0, 50.0, 20.0);
    lever(&mut r, TROLLEY, 0.8);
    r.run(8000);
    assert!(r.snap().model.xd() > 0.5);
    r.hw.levers.set_wiring(TROLLEY.index(), Wiring::Break);
    let n = r.run_until(20, |r| r.snap().faults & fault::LEVER_TROLLEY != 0);
    let n = n.expect("wire break not detected");
    // fault_samples = 5 consecutive out-of-band samples.
    assert!((5..=6).contains(&n), "{n}");
    // Per-axis fault: that lever goes neutral and its drive ramps to a stop; no e-stop.
    assert_eq!(r.snap().levers[TROLLEY], 0.0);
    let v0 = r.snap().model.xd();
    let ramp = r.c.limits().trolley.ramp;
    let n = r.run_until(20_000, |r| r.snap().model.xd().abs() < 0.02).unwrap();
    assert!((n as f32 * 1e-3 - v0 / ramp).abs() < 1.0, "{n} ticks from {v0} m/s");
    assert_ne!(r.snap().mode, CtrlMode::Fault);
    // The other axes stay in service.
    let l0 = r.snap().model.l();
    lever(&mut r, HOIST, 0.5);
    r.run(4000);
    assert!(r.snap().model.l() < l0 - 0.5, "hoist out of service");
    lever(&mut r, HOIST, 0.0);
    r.run(3000);
    assert!(reported_fault(&r, fault::LEVER_TROLLEY));
    assert!(reported_alarm(&r, alarm::LEVER));
    assert_bus_continuous(&r);
    // A broken wire cannot be reset away.
    r.hw.levers.set_position(TROLLEY.index(), 0.0);
    assert!(!r.press_reset());
    r.hw.levers.set_wiring(TROLLEY.index(), Wiring::Ok);
    recover(&mut r);
}

#[test]
fn host_heartbeat_lost_and_regained() {
    let mut r = cab(5.0, 50.0, 20.0);
    lever(&mut r, TROLLEY, 1.0);
    r.run(6000);
    let v0 = r.snap().model.xd();
    assert!(v0 > 1.0);
    r.host.heartbeat = false;
    let timeout = u64::from(r.c.limits().heartbeat_timeout_ticks);
    let n = r.run_until(2000, |r| !r.snap().host_ok).expect("host loss not detected");
    // Last heartbeat up to one period before: timeout − 100 ms … timeout + 2 ticks.
    assert!(n + 100 >= timeout && n <= timeout + 2, "{n}");
    // A controlled ramp to standstill, not an emergency stop.
    let ramp = r.c.limits().trolley.ramp;
    let stop_ticks = r.run_until(10_000, |r| r.snap().model.xd().abs() < 0.02).unwrap();
    let t_ramp = v0 / ramp;
    assert!((stop_ticks as f32 * 1e-3 - t_ramp).abs() < 1.0, "{stop_ticks} vs {t_ramp}");
    assert_eq!(r.snap().faults, 0);
    r.run(1000);
    assert_eq!(r.snap().mode, CtrlMode::WaitLeversZero);
    assert!(reported_alarm(&r, alarm::HOST_LOST));
    assert!(r.host.report.first(|e| !e.host_ok && e.t > 1.0).is_some());
    // Host back, lever still deflected: the zero interlock holds.
    r.host.heartbeat = true;
    r.run(500);
    assert!(r.snap().host_ok);
    assert_eq!(r.snap().mode, CtrlMode::WaitLeversZero);
    assert!(r.snap().model.xd().abs() < 0.02);
    lever(&mut r, TROLLEY, 0.0);
    assert!(r.run_until(1000, |r| r.snap().mode == CtrlMode::Ready).is_some());
    assert_bus_continuous(&r);
}

#[test]
fn wind_rising_above_the_limit_stops_the_gantry() {
    let mut r = cab(20.0, 50.0, 20.0);
    let limit = r.c.limits().wind_limit;
    let clear = r.c.limits().wind_clear;
    {
        let c = r.host.instructor();
        c.wind_mean = limit - 5.0;
        c.gust = 0.1;
    }
    lever(&mut r, GANTRY, 1.0);
    r.run(8000);
    let v_g = r.c.limits().gantry.v_max;
    assert!(r.snap().model.yd() > 0.9 * v_g, "gantry below the limit runs: {}", r.snap().model.yd());
    assert!(!r.snap().wind_stop);
    r.host.instructor().wind_mean = limit + 4.0;
    assert!(r.run_until(2000, |r| r.snap().wind_stop).is_some());
    assert!(r.run_until(10_000, |r| r.snap().model.yd().abs() < 0.02).is_some());
    r.run(2000);
    assert!(r.snap().model.yd().abs() < 0.02, "gantry moved in storm wind");
    assert!(reported_alarm(&r, alarm::WIND));
    // Trolley and hoist stay available (only gantry travel is stopped).
    lever(&mut r, GANTRY, 0.0);
    lever(&mut r, TROLLEY, 0.5);
    r.run(4000);
    assert!(r.snap().model.xd() > 0.2);
    lever(&mut r, TROLLEY, 0.0);
    r.host.instructor().wind_mean = clear - 2.0;
    assert!(r.run_until(20_000, |r| !r.snap().wind_stop).is_some());
    assert_eq!(r.snap().faults, 0);
    assert_bus_continuous(&r);
}

#[test]
fn overload_lift_is_refused_and_lowering_allowed() {
    let mut cfg = Config::default_crane();
    cfg.initial = State::at_rest(20.0, 50.0, 25.0);
    // 55 t box + spreader: above 110 % of the 45 t rated load.
    cfg.params.payload.container_mass = 55_000.0;
    let mut r = rig_with(cfg);
    lever(&mut r, HOIST, 1.0);
    let l0 = r.snap().model.l();
    r.run(5000);
    assert!(r.snap().overload);
    // Not lifted: the brake-release hold may creep by millimetres, never a lift.
    assert!(r.snap().model.l() > l0 - 0.01, "lifted {} m", l0 - r.snap().model.l());
    assert!(reported_alarm(&r, alarm::OVERLOAD));
    // Straight from hoisting to lowering: the stopped hoist waits for its lever at zero.
    lever(&mut r, HOIST, -0.5);
    r.run(1000);
    assert!(r.snap().model.l() < l0 + 0.01, "lowered without the lever at zero first");
    lever(&mut r, HOIST, 0.0);
    r.run(100);
    lever(&mut r, HOIST, -0.5);
    r.run(5000);
    assert!(r.snap().model.l() > l0 + 1.0, "lowering refused");
    assert_eq!(r.snap().faults, 0);
    assert_bus_continuous(&r);
}

/// Drives axis `axis` (demand sign `dir`) into its end; checks the slowdown and the stop.
fn end_run(x: f32, y: f32, l: f32, axis: Mechanism, dir: f32) {
    let mut r = cab(x, y, l);
    let lim = *r.c.limits();
    let (ax, sense) = match axis {
        HOIST => (lim.hoist, -1.0f32),
        TROLLEY => (lim.trolley, 1.0),
        _ => (lim.gantry, 1.0),
    };
    // The axis's coordinate and its rate.
    let coord = |s: &State<f32>| match axis {
        HOIST => (s.l(), s.ld()),
        TROLLEY => (s.x(), s.xd()),
        _ => (s.y(), s.yd()),
    };
    lever(&mut r, axis, dir);
    let mut max_speed_in_zone: f32 = 0.0;
    let mut beyond_stop: f32 = 0.0;
    for _ in 0..120_000 {
        r.step();
        let s = r.snap();
        let (p, rate) = coord(&s.model);
        let v = (rate * sense).abs();
        // Distance to the stop point in the direction of travel.
        let to_stop = if dir * sense > 0.0 { ax.stop_hi - p } else { p - ax.stop_lo };
        // After the ramp-down distance inside the zone, the slowdown speed holds.
        let v_top = if axis == HOIST { lim.hoist_v_empty } else { ax.v_max };
        let ramp_len = v_top * v_top / (2.0 * ax.ramp);
        if to_stop < ax.slowdown_len - ramp_len {
            max_speed_in_zone = max_speed_in_zone.max(v);
        }
        beyond_stop = beyond_stop.max(-to_stop);
    }
    let s = r.snap();
    assert!(coord(&s.model).1.abs() < 0.02, "axis {axis:?} still moving");
    // Slowdown speed (a little over for the drive's slip) and a stop within 10 cm of the point.
    assert!(max_speed_in_zone < ax.slowdown_speed * 1.15 + 0.02, "axis {axis:?}: {max_speed_in_zone}");
    assert!(beyond_stop < 0.10, "axis {axis:?} overran its stop point by {beyond_stop}");
    assert_eq!(s.faults & fault::FINAL_LIMIT, 0);
    assert!(reported_alarm(&r, alarm::SLOWDOWN));
    assert_bus_continuous(&r);
}

#[test]
fn end_limit_slowdowns_at_every_end() {
    let lim = firmware::Limits::default();
    // Start 12 m before each stop point (room to reach full speed first).
    end_run(lim.trolley.stop_hi - 12.0, 50.0, 20.0, TROLLEY, 1.0);
    end_run(lim.trolley.stop_lo + 12.0, 50.0, 20.0, TROLLEY, -1.0);
    end_run(20.0, lim.gantry.stop_hi - 8.0, 20.0, GANTRY, 1.0);
    end_run(20.0, lim.gantry.stop_lo + 8.0, 20.0, GANTRY, -1.0);
    // Hoist up (demand +) towards short ropes, down towards long ones.
    end_run(20.0, 50.0, lim.hoist.stop_lo + 12.0, HOIST, 1.0);
    end_run(20.0, 50.0, lim.hoist.stop_hi - 12.0, HOIST, -1.0);
}

#[test]
fn power_up_with_a_lever_off_zero_waits() {
    let mut cfg = Config::default_crane();
    cfg.initial = State::at_rest(20.0, 50.0, 20.0);
    let mut r = Rig::new(cfg, 3).unwrap();
    lever(&mut r, TROLLEY, 0.5);
    r.run(3000);
    assert_eq!(r.snap().mode, CtrlMode::WaitLeversZero);
    assert_eq!(r.snap().model.xd(), 0.0);
    assert_eq!(r.snap().brakes[TROLLEY], Brake::Set);
    assert!(reported_alarm(&r, alarm::ZERO_INTERLOCK));
    assert!(!r.host.report.events.iter().any(|e| e.mode == CtrlMode::Ready));
    lever(&mut r, TROLLEY, 0.0);
    assert!(r.run_until(1000, |r| r.snap().mode == CtrlMode::Ready).is_some());
    lever(&mut r, TROLLEY, 0.5);
    r.run(3000);
    assert!(r.snap().model.xd() > 0.3);
    assert_bus_continuous(&r);
}

#[test]
fn storm_of_garbage_and_bad_crc_frames_is_rejected_and_reported() {
    let mut r = cab(20.0, 50.0, 20.0);
    lever(&mut r, TROLLEY, 0.5);
    r.run(3000);
    let rejected0 = r.snap().counters.link.rx_rejected;
    let mut rng = model_core::Rng::new(99);
    let mut forged = TxCounter::new();
    let mut bad_crc = 0u32;
    for k in 0..5000u32 {
        // Two frames a tick: half the bus, the cab's 0.9 frames/ms still fit.
        let a = rng.next_u32();
        let id = 0x40 + (a % 0x7A0) as u16; // never a host ID (0x10, 0x20)
        let len = (a >> 12) as u8 % 9;
        let mut data = [0u8; 8];
        for (i, d) in data.iter_mut().enumerate().take(len as usize) {
            *d = (rng.next_u32() >> (i % 4)) as u8;
        }
        r.inject_frames.push(Frame { id, len, data });
        if k % 3 == 0 {
            let mut f = forged.encode(&HostHeartbeat::default());
            f.data[0] ^= 0x5A;
            r.inject_frames.push(f);
            bad_crc += 1;
        }
        r.step();
        assert!(r.snap().host_ok, "host lost in the storm at tick {k}");
    }
    let s = *r.snap();
    assert_eq!(s.faults, 0);
    assert_eq!(s.mode, CtrlMode::Running);
    assert!(s.model.xd() > 0.3, "motion continued");
    assert_eq!(s.counters.link.rx_rejected - rejected0, bad_crc, "every bad CRC rejected");
    assert!(s.counters.link.rx_ignored >= 4000);
    assert!(reported_alarm(&r, alarm::CAN_RX_REJECT));
    assert_eq!(r.hw.bus.stats().rx_overflow, 0);
    assert_bus_continuous(&r);
}

#[test]
fn bus_off_and_recovery() {
    let mut r = cab(20.0, 50.0, 20.0);
    r.run(1000);
    assert_bus_continuous(&r);
    r.hw.bus.set_faults(BusFaults { bus_off: true, ..BusFaults::default() });
    r.run(2000);
    // Cut off: no heartbeat reaches the cab, nothing reaches the host.
    assert!(!r.snap().host_ok);
    assert!(r.snap().counters.link.tx_dropped > 0);
    let seen = r.host.report.status_frames;
    r.hw.bus.set_faults(BusFaults::default());
    r.run(3000);
    assert!(r.host.report.status_frames > seen + 200, "broadcast did not resume");
    assert!(r.snap().host_ok, "heartbeat not regained");
    // The host saw the gap, and the cab reports why: frames dropped, host lost.
    assert!(
        r.host.report.seq_missing > 150 && r.host.report.seq_missing < 210,
        "{}",
        r.host.report.seq_missing
    );
    assert!(reported_alarm(&r, alarm::CAN_TX_DROP));
    assert!(reported_alarm(&r, alarm::HOST_LOST));
    assert_eq!(r.host.report.undecodable, 0);
    assert_accounted(&r);
    assert_eq!(r.snap().faults, 0);
    assert!(r.run_until(1000, |r| r.snap().mode == CtrlMode::Ready).is_some());
}

#[test]
fn tick_overrun_injection_takes_the_watchdog_path() {
    let mut r = cab(20.0, 50.0, 20.0);
    let feeds0 = r.hw.watchdog.feeds();
    // One late tick: counted, the watchdog not fed for it, no fault.
    r.hw.clock.set_tick_cost(1200);
    r.step();
    r.hw.clock.set_tick_cost(50);
    r.run(99);
    assert_eq!(r.snap().counters.overruns, 1);
    assert_eq!(r.hw.watchdog.feeds() - feeds0, 99);
    assert_eq!(r.snap().faults, 0);
    // A run of them: the timing fault latches; a stall past the IWDG period bites.
    r.hw.clock.set_tick_cost(1500);
    r.run(15);
    r.hw.clock.set_tick_cost(50);
    r.run(300);
    let s = *r.snap();
    assert_ne!(s.faults & fault::TIMING, 0);
    assert_eq!(s.mode, CtrlMode::Fault);
    assert_eq!(s.counters.overruns, 16);
    assert_eq!(r.watchdog_bites, 1);
    assert!(reported_fault(&r, fault::TIMING));
    assert!(r.host.report.timing.is_some_and(|t| t.overruns == 16));
    // The instructor's overrun injection takes the same path.
    recover(&mut r);
    r.host.instructor().fault_inject = inject::TICK_OVERRUN;
    r.run(200);
    r.host.instructor().fault_inject = 0;
    r.run(200);
    assert_eq!(r.snap().mode, CtrlMode::Fault);
    assert!(r.snap().counters.overruns > 16);
    assert_bus_continuous(&r);
}

#[test]
fn default_cycle_picks_and_places_aligned_and_soft() {
    let setup = CycleSetup::default_cycle();
    let (rig, sum) = cycle::run(&setup, |_| {}).unwrap();
    println!("{}", sum.table());
    assert!(sum.completed);
    assert_eq!(sum.moves.len(), 2, "a pick and a place");
    assert_eq!(sum.moves[0].kind, protocol::MoveKind::Pick);
    assert_eq!(sum.moves[1].kind, protocol::MoveKind::Place);
    let tol = setup.cfg.align_tolerance * 2f32.sqrt();
    for m in &sum.moves {
        assert!(m.align_error.is_some_and(|e| e <= tol), "{m:?}");
        assert!(!m.hard_landing && m.landing_speed > 0.0, "{m:?}");
        assert_eq!(m.collisions, 0);
    }
    // The box went from the hatch cover to the truck: it stands there in the layout.
    let placed = rig.c.model().layout().supports().last().copied().unwrap();
    assert!(placed.container && (placed.centre()[0] - cycle::TRUCK_X).abs() < 0.03, "{placed:?}");
    assert!((placed.top - (cycle::CHASSIS_TOP + 2.591)).abs() < 0.005, "{placed:?}");
    assert!(!rig.c.model().loaded());
    assert!(sum.max_penetration < 0.005);
    // A cycle of minutes, not hours; the swing never large.
    assert!(sum.cycle_time > 60.0 && sum.cycle_time < 400.0, "{}", sum.cycle_time);
    assert!(sum.max_swing < 0.1, "{}", sum.max_swing);
    assert_eq!(sum.final_faults, 0);
    assert_eq!(sum.overruns, 0);
    assert_eq!(sum.watchdog_bites, 0);
    assert_bus_continuous(&rig);
}

#[test]
fn trainee_cycle_completes_on_target_with_the_swing_damped() {
    let setup = CycleSetup::trainee_cycle();
    let (rig, sum) = cycle::run(&setup, |_| {}).unwrap();
    assert!(sum.completed);
    assert_eq!(sum.set_downs.len(), 3);
    for (d, t) in sum.set_downs.iter().zip(&setup.targets) {
        assert_eq!(d.name, t.name);
        assert!(!d.timed_out, "{}: settle timed out", d.name);
        assert!(d.pos_err.abs() < setup.gains.pos_tol, "{}: {}", d.name, d.pos_err);
        assert!(d.l_err.abs() < setup.gains.l_tol, "{}: {}", d.name, d.l_err);
        assert!(d.swing < setup.gains.swing_tol, "{}: {}", d.name, d.swing);
    }
    assert!(sum.cycle_time > 60.0 && sum.cycle_time < 300.0, "{}", sum.cycle_time);
    assert!(sum.max_swing < 0.1, "{}", sum.max_swing);
    assert_eq!(sum.final_faults, 0);
    assert_bus_continuous(&rig);
}

#[test]
fn trainee_leads_the_wind_deflection_in_the_windy_scenario() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/windy-cycle.toml");
    let setup = hil_tests::sitl::scenario::load(&path).unwrap();
    // The spreader's offset from the trolley, averaged over each second.
    let (mut acc, mut offsets) = (0.0f32, Vec::new());
    let (rig, sum) = cycle::run(&setup, |r| {
        let s = r.snap();
        acc += s.payload[0] - s.model.x();
        if s.tick % 1000 == 999 {
            offsets.push(acc / 1000.0);
            acc = 0.0;
        }
    })
    .unwrap();
    assert!(sum.completed);
    assert_eq!(sum.set_downs.len(), setup.targets.len());
    let mut widest = 0.0f32;
    for d in &sum.set_downs {
        assert!(!d.timed_out, "{}: settle timed out", d.name);
        assert!(d.pos_err.abs() < setup.gains.pos_tol, "{}: {}", d.name, d.pos_err);
        assert!(d.swing < setup.gains.swing_tol, "{}: {}", d.name, d.swing);
        let at = offsets[(d.t as usize).saturating_sub(1)];
        println!("{}: spreader error {:+.3} m, steady offset from the trolley {at:+.3} m", d.name, d.pos_err);
        widest = widest.max(at.abs());
    }
    // The wind held the spreader off the trolley by more than twice the tolerance: a trolley
    // aimed at the target would have missed it.
    assert!(widest > 2.0 * setup.gains.pos_tol, "widest offset at a set-down {widest} m");
    assert_bus_continuous(&rig);
}
