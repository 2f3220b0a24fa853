//! Every automatic stop as a scenario file a user can run (`hil-tests/scenarios/stops/`),
//! the levers held through it: the stopped axes come to rest, stay at rest after the cause
//! has cleared, and move again only after their lever has been back at zero. Axes the cause
//! does not stop keep going. Each case runs twice: as the file is, and with every crane
//! assist switched on from the start (the interlocks override every assist).

use firmware::AssistSet;
use hil_tests::sitl::{cycle, scenario};
use protocol::CtrlMode;
use std::path::Path;

/// Axis order in a case: hoist, trolley, gantry.
const NAMES: [&str; 3] = ["hoist", "trolley", "gantry"];
/// At rest [m/s]: the brakes' standstill threshold.
const REST: f32 = 0.02;
/// Moving [m/s]: well above the swing's coupling into the drives at a held reference.
const MOVING: f32 = 0.2;

struct Case {
    file: &'static str,
    /// The cause appears [s].
    cause: f64,
    /// The cause has cleared (the instructor's unfreeze in the freeze case) [s].
    cleared: f64,
    /// The levers go to zero [s] (a reset follows where the stop latched).
    zero: f64,
    /// The levers are deflected again [s].
    resume: f64,
    /// Axes the cause stops.
    stops: [bool; 3],
    /// Stopped by the brake, not the ramp: at rest within this long of the cause [s].
    brake_within: Option<f64>,
    /// The safety state while the levers are held after the cause cleared.
    held_mode: CtrlMode,
    /// The seat's enable stays cut from the cause until the levers go to zero.
    seat_cut: bool,
}

struct Sample {
    t: f64,
    v: [f32; 3],
    mode: CtrlMode,
    seat_enabled: bool,
}

fn run(case: &Case, assists: bool) -> Vec<Sample> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/stops").join(case.file);
    let text = std::fs::read_to_string(&path).unwrap();
    let mut setup = scenario::parse(&path, &text).unwrap();
    if assists {
        setup.events.push(cycle::Event { t: 0.0, action: cycle::Action::Assists(AssistSet::ALL) });
    }
    let mut out = Vec::new();
    cycle::run(&setup, |r| {
        let s = r.snap();
        out.push(Sample {
            t: r.time(),
            v: [s.model.ld(), s.model.xd(), s.model.yd()],
            mode: s.mode,
            seat_enabled: s.cylinder.enable,
        });
    })
    .unwrap();
    out
}

fn check(case: &Case) {
    check_run(case, false);
    check_run(case, true);
}

fn check_run(case: &Case, assists: bool) {
    let trace = run(case, assists);
    let at =
        |t: f64| trace.iter().find(|s| s.t >= t).unwrap_or_else(|| panic!("{}: no sample at {t}", case.file));
    let span = |a: f64, b: f64| trace.iter().filter(move |s| s.t >= a && s.t < b);
    let f = &format!("{}{}", case.file, if assists { " (assists on)" } else { "" });
    for (i, name) in NAMES.iter().enumerate() {
        let before = at(case.cause - 0.05).v[i].abs();
        assert!(before > MOVING, "{f}: {name} not moving before the cause ({before} m/s)");
        if !case.stops[i] {
            let slowest = span(case.cause, case.zero).map(|s| s.v[i].abs()).fold(f32::MAX, f32::min);
            assert!(slowest > MOVING, "{f}: {name} is not stopped by this cause but fell to {slowest} m/s");
            continue;
        }
        if let Some(dt) = case.brake_within {
            let v = at(case.cause + dt).v[i].abs();
            assert!(v < REST, "{f}: {name} still at {v} m/s {dt} s after the cause (brake, not ramp)");
        }
        // From the cause's clearing on, levers still held: it never speeds up again …
        let v_cleared = at(case.cleared).v[i].abs();
        for s in span(case.cleared, case.zero) {
            assert!(
                s.v[i].abs() <= v_cleared + 0.005,
                "{f}: {name} re-accelerated to {} m/s at {:.3} s with the lever held",
                s.v[i],
                s.t
            );
        }
        // … and is at rest well before the lever returns to zero.
        let late = span(case.zero - 1.0, case.zero).map(|s| s.v[i].abs()).fold(0.0, f32::max);
        assert!(late < REST, "{f}: {name} at {late} m/s in the last second before its lever's zero");
        // Back from zero, it follows its lever again (sway control takes the load up to the
        // lever's speed without swing: slower at first).
        let end = trace.last().map_or(0.0, |s| s.t);
        let v = at((case.resume + if assists { 8.0 } else { 3.0 }).min(end)).v[i].abs();
        assert!(v > MOVING, "{f}: {name} does not follow its lever after zero ({v} m/s)");
    }
    for s in span(case.cleared + 0.5, case.zero) {
        assert_eq!(s.mode, case.held_mode, "{f}: mode at {:.3} s", s.t);
    }
    if case.seat_cut {
        assert!(
            span(case.cause + 0.01, case.zero).all(|s| !s.seat_enabled),
            "{f}: the seat was re-enabled before the reset"
        );
    }
}

const ALL: [bool; 3] = [true, true, true];
const RUN: CtrlMode = CtrlMode::Running;

#[test]
fn host_loss_for_4_s() {
    check(&Case {
        file: "host-loss.toml",
        cause: 8.0,
        cleared: 12.0,
        zero: 20.0,
        resume: 21.0,
        stops: ALL,
        brake_within: None,
        held_mode: CtrlMode::WaitLeversZero,
        seat_cut: false,
    });
}

#[test]
fn bus_off_for_2_s() {
    check(&Case {
        file: "bus-off.toml",
        cause: 8.0,
        cleared: 10.0,
        zero: 20.0,
        resume: 21.0,
        stops: ALL,
        brake_within: None,
        held_mode: CtrlMode::WaitLeversZero,
        seat_cut: false,
    });
}

#[test]
fn key_off_for_half_a_second() {
    check(&Case {
        file: "key-off.toml",
        cause: 8.0,
        cleared: 8.5,
        zero: 20.0,
        resume: 21.0,
        stops: ALL,
        brake_within: None,
        held_mode: CtrlMode::WaitLeversZero,
        seat_cut: false,
    });
}

#[test]
fn wind_stop_stops_the_gantry_only() {
    check(&Case {
        file: "wind-stop.toml",
        cause: 6.0,
        cleared: 14.0,
        zero: 30.0,
        resume: 31.0,
        stops: [false, false, true],
        brake_within: None,
        held_mode: RUN,
        seat_cut: false,
    });
}

#[test]
fn overload_brakes_hoisting_up_at_once() {
    // Detection 200 ms, then the brake; the 0.6 m/s² ramp would still be at 0.37 m/s.
    check(&Case {
        file: "overload.toml",
        cause: 6.0,
        cleared: 9.0,
        zero: 16.0,
        resume: 17.0,
        stops: [true, false, false],
        brake_within: Some(0.5),
        held_mode: RUN,
        seat_cut: false,
    });
}

#[test]
fn lever_wire_break_stops_its_axis_until_the_reset() {
    check(&Case {
        file: "lever-fault.toml",
        cause: 8.0,
        cleared: 10.0,
        zero: 20.0,
        resume: 21.0,
        stops: [false, true, false],
        brake_within: None,
        held_mode: RUN,
        seat_cut: false,
    });
}

#[test]
fn a_freeze_does_not_hide_a_host_loss() {
    // The model stands still while frozen; at the unfreeze the axes ramp down, not on.
    check(&Case {
        file: "freeze-host-loss.toml",
        cause: 8.0,
        cleared: 12.0,
        zero: 20.0,
        resume: 21.0,
        stops: ALL,
        brake_within: None,
        held_mode: CtrlMode::WaitLeversZero,
        seat_cut: false,
    });
}

#[test]
fn a_chattering_estop_loop_latches() {
    check(&Case {
        file: "estop-chatter.toml",
        cause: 8.0,
        cleared: 10.0,
        zero: 14.0,
        resume: 16.0,
        stops: ALL,
        brake_within: None,
        held_mode: CtrlMode::EStop,
        seat_cut: true,
    });
}

#[test]
fn alternating_tick_overruns_latch_the_timing_fault() {
    check(&Case {
        file: "timing-fault.toml",
        cause: 8.0,
        cleared: 8.01,
        zero: 14.0,
        resume: 16.0,
        stops: ALL,
        brake_within: None,
        held_mode: CtrlMode::Fault,
        seat_cut: false,
    });
}

#[test]
fn an_estop_loop_open_1_ms_in_50_latches_at_once() {
    check(&Case {
        file: "estop-short-open.toml",
        cause: 8.0,
        cleared: 10.0,
        zero: 14.0,
        resume: 16.0,
        stops: ALL,
        brake_within: None,
        held_mode: CtrlMode::EStop,
        seat_cut: true,
    });
}

#[test]
fn eleven_overruns_in_a_second_latch_the_timing_fault() {
    check(&Case {
        file: "periodic-overruns.toml",
        cause: 8.9,
        cleared: 8.91,
        zero: 14.0,
        resume: 16.0,
        stops: ALL,
        brake_within: None,
        held_mode: CtrlMode::Fault,
        seat_cut: false,
    });
}

/// Full lever into the seaside end with every assist on (`stops/end-stop.toml`), released and
/// pushed again: the trolley stops where the plain drive stops (its slowdown speed ramped down
/// past the stop point, by position: 0.0625 m) to within the speed its swinging load pulls it
/// ahead of its reference (7 mm here), and never latches the final limit (0.8 m beyond).
#[test]
fn the_assisted_trolley_stops_at_the_end_like_the_plain_one() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/stops/end-stop.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let lim = firmware::Limits::default().trolley;
    let run_out = lim.slowdown_speed * lim.slowdown_speed / (2.0 * lim.ramp);
    for assists in [false, true] {
        let mut setup = scenario::parse(&path, &text).unwrap();
        if !assists {
            setup.events.retain(|e| !matches!(e.action, cycle::Action::Assists(_)));
        }
        let (mut x_max, mut faults) = (f32::MIN, 0u16);
        cycle::run(&setup, |r| {
            x_max = x_max.max(r.snap().model.x());
            faults |= r.snap().faults;
        })
        .unwrap();
        let past = x_max - lim.stop_hi;
        println!("end stop, assists {assists}: {past:.4} m past the stop point");
        assert_eq!(faults & protocol::fault::FINAL_LIMIT, 0, "assists {assists}: into the final limit");
        let slip = if assists { 0.01 } else { 0.001 };
        assert!(past <= run_out + slip, "assists {assists}: {past} m past the stop point");
    }
}
