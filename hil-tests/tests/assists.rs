//! The crane assists through the whole Controller and the emulated cab, each against the same
//! run without it: sway control on a full-speed trolley run, target positioning in calm air
//! and a 15 m/s wind, soft landing with the hoist lever held at full down, and the travel
//! limits overriding positioning.

use firmware::AssistSet;
use firmware::Bay;
use hil_tests::sitl::cycle::{self, Action, Between, CycleSetup, Event};
use model_core::{State, Support};

/// One sample of a run.
#[derive(Clone, Copy, Debug)]
struct Sample {
    t: f64,
    x: f32,
    xd: f32,
    yd: f32,
    phi: f32,
    payload: [f32; 3],
    touchdowns: u32,
    touchdown_speed: f32,
    ld: f32,
}

fn ground() -> Support<f32> {
    Support { x: [-20.0, 80.0], y: [-50.0, 350.0], top: 0.0, container: false }
}

/// A run from rest at (x, y, l) with the lever rows held (t, hoist, trolley, gantry).
fn setup(start: [f32; 3], levers: &[[f32; 4]], bay: Bay, set: AssistSet, max_time: f64) -> CycleSetup {
    let mut s = CycleSetup::trainee_cycle();
    s.cfg.initial = State::at_rest(start[0], start[1], start[2]);
    s.cfg.bay = bay;
    s.cfg.loaded = false;
    s.levers = Some(levers.to_vec());
    s.between = Between::Hold;
    s.max_time = max_time;
    s.events = vec![Event { t: 0.0, action: Action::Assists(set) }];
    s
}

fn wind(s: &mut CycleSetup, mean: f32, dir_deg: f32) {
    s.events.push(Event { t: 0.0, action: Action::Wind { mean, dir: dir_deg.to_radians(), gust: 0.0 } });
}

fn fly(s: &CycleSetup) -> Vec<Sample> {
    let mut out = Vec::new();
    cycle::run(s, |r| {
        let st = &r.snap().model;
        let c = r.c.model().contact();
        out.push(Sample {
            t: r.time(),
            x: st.x(),
            xd: st.xd(),
            yd: st.yd(),
            phi: st.phi(),
            payload: r.snap().payload,
            touchdowns: c.touchdowns,
            touchdown_speed: c.touchdown_speed,
            ld: st.ld(),
        });
    })
    .unwrap();
    out
}

const SWAY: AssistSet = AssistSet { sway: true, positioning: false, soft_landing: false };
const POSITIONING: AssistSet = AssistSet { sway: true, positioning: true, soft_landing: false };
const SOFT: AssistSet = AssistSet { sway: false, positioning: false, soft_landing: true };

/// Largest rope angle once the trolley has stopped for good (|ẋ| < 5 mm/s to the end).
fn residual_swing(h: &[Sample]) -> (f64, f32) {
    let last = h.iter().rposition(|s| s.xd.abs() >= 0.005).expect("the trolley moved");
    assert!(last + 1000 < h.len(), "the trolley stopped less than a second before the end");
    let rest = &h[last + 1..];
    (rest[0].t, rest.iter().map(|s| s.phi.abs()).fold(0.0, f32::max))
}

#[test]
fn sway_control_stops_a_full_speed_run_on_a_30_m_rope_without_residual_swing() {
    let levers = [[0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 1.0, 0.0], [21.0, 0.0, 0.0, 0.0]];
    let mut bay = Bay::empty();
    bay.push_support(ground()).unwrap();
    let run = |set| fly(&setup([0.0, 50.0, 30.0], &levers, bay, set, 90.0));
    let (plain, sway) = (run(AssistSet::NONE), run(SWAY));
    let (t_plain, r_plain) = residual_swing(&plain);
    let (t_sway, r_sway) = residual_swing(&sway);
    let top = |h: &[Sample]| h.iter().map(|s| s.xd).fold(0.0, f32::max);
    println!(
        "30 m rope, full-speed run: residual swing {r_plain:.4} rad without sway control (stopped at {t_plain:.1} s), \
         {r_sway:.4} rad with it (stopped at {t_sway:.1} s); top speed {:.3} / {:.3} m/s",
        top(&plain),
        top(&sway)
    );
    assert!(r_sway <= 0.01, "residual swing with sway control {r_sway} rad");
    // The comparison means something only if the plain run does swing.
    assert!(r_plain > 0.02, "residual swing without sway control {r_plain} rad");
    // The lever's speed is still the speed: the run reaches full trolley speed.
    assert!(top(&sway) > 1.3, "top speed with sway control {}", top(&sway));
}

/// Positioning towards a target at (45, 50) from (38, 47), both travel levers held at full
/// towards it; the spreader error when the trolley and gantry stop, and the largest error
/// from then on with the levers still held.
fn position(set: AssistSet, wind_mps: f32, dir_deg: f32) -> (f64, [f32; 2]) {
    let levers = [[0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 1.0, 1.0]];
    let mut bay = Bay::empty();
    bay.push_support(ground()).unwrap();
    bay.push_target([45.0, 50.0]).unwrap();
    let mut s = setup([38.0, 47.0, 16.0], &levers, bay, set, 120.0);
    wind(&mut s, wind_mps, dir_deg);
    let h = fly(&s);
    // Stopped: both below 1 cm/s for 2 s on end (a reversal's zero crossing is not a stop).
    let still = |s: &Sample| s.xd.abs() < 0.01 && s.yd.abs() < 0.01;
    let stopped = (0..h.len().saturating_sub(2000))
        .find(|&i| h[i].t > 5.0 && h[i..i + 2000].iter().all(still))
        .unwrap_or_else(|| {
            panic!("{set:?}, {wind_mps} m/s at {dir_deg}°: never stopped with the levers held")
        });
    let mut worst = [0.0f32; 2];
    for s in &h[stopped..] {
        worst[0] = worst[0].max((s.payload[0] - 45.0).abs());
        worst[1] = worst[1].max((s.payload[1] - 50.0).abs());
    }
    (h[stopped].t, worst)
}

#[test]
fn positioning_stops_the_load_over_the_target_in_calm_air_and_a_15_m_s_wind() {
    for (mean, dir) in [(0.0, 0.0), (15.0, 0.0), (15.0, 90.0)] {
        let (t, e) = position(POSITIONING, mean, dir);
        println!(
            "positioning, {mean} m/s wind towards {dir}°: stopped at {t:.1} s, then within {:.1} mm in x, {:.1} mm in y",
            e[0] * 1e3,
            e[1] * 1e3
        );
        assert!(e[0] <= 0.03 && e[1] <= 0.03, "{mean} m/s at {dir}°: {e:?} m off the target");
    }
}

#[test]
fn without_positioning_held_levers_run_past_the_target() {
    // The same held levers without the assist: the plain drive does not stop at the target.
    let levers = [[0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 1.0, 0.0]];
    let mut bay = Bay::empty();
    bay.push_support(ground()).unwrap();
    bay.push_target([45.0, 50.0]).unwrap();
    let h = fly(&setup([38.0, 50.0, 16.0], &levers, bay, SWAY, 20.0));
    let x = h.last().unwrap().x;
    assert!(x > 50.0, "trolley at {x} m after 19 s at full lever");
}

#[test]
fn travel_limits_override_positioning() {
    // A target beyond the trolley's stop limit: the slowdown zone and the stop limit act as
    // without any assist.
    let levers = [[0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 1.0, 0.0]];
    let mut bay = Bay::empty();
    bay.push_support(ground()).unwrap();
    bay.push_target([75.0, 50.0]).unwrap();
    let lim = firmware::Limits::default();
    let far = |set| {
        let h = fly(&setup([40.0, 50.0, 16.0], &levers, bay, set, 60.0));
        // The zone's last metre: full speed has ramped down to the slowdown speed there.
        let in_zone = h.iter().filter(|s| s.x > lim.trolley.stop_hi - 1.0);
        let fastest = in_zone.map(|s| s.xd.abs()).fold(0.0, f32::max);
        (h.iter().map(|s| s.x).fold(f32::MIN, f32::max), fastest)
    };
    let ((plain, v_plain), (assisted, v_assisted)) = (far(AssistSet::NONE), far(AssistSet::ALL));
    println!(
        "towards a target beyond the stop limit {}: furthest {plain:.3} m plain, {assisted:.3} m assisted;          fastest in the slowdown zone {v_plain:.3} / {v_assisted:.3} m/s",
        lim.trolley.stop_hi
    );
    assert!(assisted <= plain + 0.002, "assisted run stopped at {assisted} m, the plain one at {plain} m");
    assert!(v_assisted <= v_plain + 0.01, "{v_assisted} m/s in the slowdown zone, {v_plain} m/s plain");
}

/// Lowering at full lever from 10 m over a hatch cover; the first touch-down's speed and
/// the lowering speed passing 5 m of clearance.
fn land(set: AssistSet) -> (f32, f32) {
    let levers = [[0.0, 0.0, 0.0, 0.0], [1.0, -1.0, 0.0, 0.0]];
    let mut bay = Bay::empty();
    bay.push_support(ground()).unwrap();
    bay.push_support(Support { x: [30.0, 60.0], y: [20.0, 80.0], top: 10.0, container: false }).unwrap();
    let s = setup([38.0, 50.0, 10.0], &levers, bay, set, 60.0);
    let bottom = s.cfg.params.contact.spreader_height as f32;
    let h = fly(&s);
    let first = h.iter().find(|s| s.touchdowns > 0).expect("the spreader lands");
    let at_5m = h.iter().find(|s| s.payload[2] - bottom - 10.0 < 5.0).map_or(0.0, |s| s.ld);
    (first.touchdown_speed, at_5m)
}

#[test]
fn soft_landing_touches_down_slowly_with_the_lever_at_full_down() {
    let (plain, v_plain) = land(AssistSet::NONE);
    let (soft, v_soft) = land(SOFT);
    println!(
        "full-down landing: touch-down {plain:.3} m/s without soft landing, {soft:.3} m/s with it \
         (lowering {v_plain:.2} / {v_soft:.2} m/s near 5 m above the support)"
    );
    assert!(soft <= 0.15, "touch-down with soft landing {soft} m/s");
    assert!(plain > 0.5, "touch-down without soft landing {plain} m/s (the case is not a hard landing)");
    // It slows near the support only: well above the last metre it still lowers fast.
    assert!(v_soft > 1.0, "lowering at {v_soft} m/s near 5 m above the support");
}
