//! The seat never moves faster than its limits, for any cause: the seat-fault scenarios in
//! `hil-tests/scenarios/seat/` (jam, feedback rail, power-up off neutral, freeze and key-off
//! while cueing, servo ready lost while off, key late), and the 1 ms seat command of every
//! scenario file and the default cycle against ±50 mm, 0.3 m/s, 5 m/s² (the drills are
//! checked in `drills.rs`).

use hil_tests::seat::Envelope;
use hil_tests::sitl::cycle::{self, CycleSetup};
use hil_tests::sitl::scenario;
use protocol::{fault, CtrlMode};
use std::path::{Path, PathBuf};

const TICK: f64 = 1e-3;

struct Sample {
    t: f64,
    cmd: f32,
    enable: bool,
    /// The emulated seat's position [m].
    pos: f32,
    mode: CtrlMode,
    faults: u16,
    homed: bool,
}

struct Run {
    trace: Vec<Sample>,
    env: Envelope,
    /// Largest speed of the emulated seat itself [m/s].
    seat_speed: f32,
}

impl Run {
    fn at(&self, t: f64) -> &Sample {
        self.trace.iter().find(|s| s.t >= t).expect("sample")
    }
    fn span(&self, a: f64, b: f64) -> impl Iterator<Item = &Sample> {
        self.trace.iter().filter(move |s| s.t >= a && s.t < b)
    }
}

fn dir(sub: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios").join(sub)
}

fn files(sub: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir(sub))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

fn setup(path: &Path) -> CycleSetup {
    scenario::parse(path, &std::fs::read_to_string(path).unwrap()).unwrap()
}

fn run(setup: &CycleSetup, name: &str) -> Run {
    let mut trace = Vec::new();
    let mut env = Envelope::default();
    let mut prev_pos: Option<f32> = None;
    let mut seat_speed = 0.0f32;
    let (rig, _) = cycle::run(setup, |r| {
        let s = r.snap();
        env.push(s);
        let pos = r.hw.servo.position();
        if let Some(p) = prev_pos {
            seat_speed = seat_speed.max(((pos - p) / TICK as f32).abs());
        }
        prev_pos = Some(pos);
        trace.push(Sample {
            t: r.time(),
            cmd: s.cylinder.cmd,
            enable: s.cylinder.enable,
            pos,
            mode: s.mode,
            faults: s.faults,
            homed: s.cylinder.homed,
        });
    })
    .unwrap();
    let lim = rig.c.limits().cylinder;
    env.check(&lim).unwrap_or_else(|e| panic!("{name}: {e}"));
    println!("{name:<34} {}  seat {:.4} m/s", env.line(), seat_speed);
    Run { trace, env, seat_speed }
}

fn seat(name: &str) -> Run {
    let p = dir("seat").join(name);
    run(&setup(&p), name)
}

#[test]
fn a_jam_disables_the_seat_at_once_and_nothing_jumps_when_it_releases() {
    let r = seat("jam.toml");
    // Homing moves the command away from the jammed seat: 10 mm of following error held for
    // 50 ms (`CylinderLimits::following_error`, `following_ticks`) disables it.
    let over = r.trace.iter().find(|s| s.enable && (s.cmd - s.pos).abs() > 0.010).expect("a following error");
    let tripped = r.span(over.t, 2.5).find(|s| !s.enable).expect("the jam disables the seat");
    assert!(tripped.t - over.t <= 0.052, "disabled {:.3} s after the error passed 10 mm", tripped.t - over.t);
    assert_ne!(tripped.faults & fault::CYL_FOLLOWING, 0);
    // Off from the trip to the reset; the command follows the seat meanwhile.
    for s in r.span(tripped.t, 12.0) {
        assert!(!s.enable, "re-enabled at {:.3} s before the reset", s.t);
        assert!((s.cmd - s.pos).abs() < 1e-3, "command {} vs seat {} at {:.3} s", s.cmd, s.pos, s.t);
    }
    // The jam released at 2.5 s: the seat never moved faster than the cylinder's limit.
    assert!(r.seat_speed <= 0.3, "seat at {} m/s", r.seat_speed);
    // After the reset it homes and cues again.
    assert!(r.at(15.0).enable && r.at(15.0).homed);
}

#[test]
fn a_feedback_rail_at_power_up_never_enables_the_seat() {
    let r = seat("feedback-rail.toml");
    assert!(r.trace.iter().all(|s| !s.enable), "enabled on a rail feedback");
    assert_eq!(r.env.enabled_ticks, 0);
    let last = r.trace.last().unwrap();
    assert_ne!(last.faults & fault::SERVO, 0);
    assert_eq!(last.mode, CtrlMode::Fault);
}

#[test]
fn power_up_beyond_the_stroke_homes_from_where_the_seat_is() {
    let r = seat("power-up-off-neutral.toml");
    let first = r.trace.iter().find(|s| s.enable).expect("enabled");
    assert!((first.cmd - 0.052).abs() < 1e-3, "first command {} m, seat at 0.052", first.cmd);
    assert!(r.env.vel <= 0.020 * 1.001, "homing at {} m/s", r.env.vel);
    let end = r.trace.last().unwrap();
    assert!(end.homed && end.pos.abs() < 0.002, "{}", end.pos);
}

#[test]
fn freeze_and_key_off_while_cueing_turn_the_seat_to_neutral_within_its_limits() {
    // Both ramp the command down from cueing within the limits (checked in `run`); the
    // command was moving when the stop came.
    for name in ["freeze-while-cueing.toml", "key-off-while-cueing.toml"] {
        let r = seat(name);
        let moving = r.span(4.0, 4.1).map(|s| s.cmd.abs()).fold(0.0, f32::max);
        assert!(moving > 1e-3, "{name}: the seat was cueing ({moving} m)");
        let held = r.span(6.0, 6.9).all(|s| s.enable && s.cmd.abs() < 1e-4);
        assert!(held, "{name}: held at neutral, enabled");
    }
}

#[test]
fn servo_ready_lost_while_off_keeps_the_seat_off_until_the_reset() {
    let r = seat("ready-lost-while-off.toml");
    for s in r.span(0.0, 5.0) {
        assert!(!s.enable, "enabled at {:.3} s before the reset", s.t);
    }
    assert_ne!(r.at(2.5).faults & fault::SERVO, 0);
    let on = r.span(5.0, 8.0).find(|s| s.enable).expect("enabled after the reset");
    assert!(on.t < 5.5, "{}", on.t);
    assert!(r.trace.last().unwrap().homed);
}

#[test]
fn the_seat_is_not_homed_before_the_key() {
    let r = seat("key-late.toml");
    for s in r.span(0.0, 3.0) {
        assert!(!s.enable && (s.pos - 0.02).abs() < 1e-4, "seat moved before the key at {:.3} s", s.t);
    }
    let on = r.span(3.0, 6.0).find(|s| s.enable).expect("enabled with the key");
    assert!(on.t < 3.1, "{}", on.t);
    assert!(r.trace.last().unwrap().homed);
}

#[test]
fn every_scenario_and_the_default_cycle_keep_the_seat_command_within_its_limits() {
    let mut all = vec![("default cycle".to_string(), CycleSetup::default_cycle())];
    for sub in ["", "stops", "seat"] {
        for p in files(sub) {
            let name = p.strip_prefix(dir("")).unwrap().display().to_string();
            all.push((name, setup(&p)));
        }
    }
    assert!(all.len() >= 20, "{}", all.len());
    let mut worst = Envelope::default();
    for (name, s) in &all {
        let r = run(s, name);
        worst.cmd = worst.cmd.max(r.env.cmd);
        worst.vel = worst.vel.max(r.env.vel);
        worst.acc = worst.acc.max(r.env.acc);
    }
    println!("{:<34} {}", "largest", worst.line());
}
