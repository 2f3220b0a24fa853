//! Twistlock rules on the whole Controller: lock only landed and aligned, unlock only landed,
//! refusals counted and on the bus; a pick and a place produce move scores.

mod common;

use common::{decode, score, Rig};
use firmware::Config;
use firmware::Mechanism;
use firmware::{Bay, Event, Refusal};
use model_core::{Params, State, Support};
use protocol::{CanMessage, Frame, MoveScore, SpreaderState};

const HOIST: Mechanism = Mechanism::Hoist;
const TROLLEY: Mechanism = Mechanism::Trolley;

/// The quay, one 40 ft container on it centred at (20, 50), targets: that container, then a
/// slot on the quay at (30, 50). The empty spreader hangs `clear` above the container's top,
/// displaced `dx` from it.
fn bay_rig(dx: f32, clear: f32) -> Rig {
    let p = Params::default_crane();
    let (w, len, h) = (p.payload.width as f32, p.payload.length as f32, p.payload.height as f32);
    let mut bay = Bay::empty();
    bay.push_support(Support { x: [-20.0, 80.0], y: [-50.0, 350.0], top: 0.0, container: false }).unwrap();
    bay.push_support(Support {
        x: [20.0 - w / 2.0, 20.0 + w / 2.0],
        y: [50.0 - len / 2.0, 50.0 + len / 2.0],
        top: h,
        container: true,
    })
    .unwrap();
    bay.push_target([20.0, 50.0]).unwrap();
    bay.push_target([30.0, 50.0]).unwrap();
    let l = 34.0 - (h + clear + p.contact.spreader_height as f32);
    let cfg =
        Config { initial: State::at_rest(20.0 + dx, 50.0, l), bay, loaded: false, ..Config::default_crane() };
    let mut r = Rig::new(cfg);
    r.keep_tx = true;
    assert!(r.run_until(500, |s| s.mode == protocol::CtrlMode::Ready).is_some());
    r
}

fn press(r: &mut Rig, lock: bool) -> Option<Event> {
    press_counted(r, lock).0
}

/// A 30 ms press and release: the first event, and the ticks whose snapshot carried one.
fn press_counted(r: &mut Rig, lock: bool) -> (Option<Event>, u32) {
    let (mut ev, mut ticks) = (None, 0);
    for k in 0..60 {
        let down = k < 30;
        if lock {
            r.c.io_mut().lock.0.level = down;
        } else {
            r.c.io_mut().unlock.0.level = down;
        }
        r.step();
        let e = r.c.snapshot().spreader.event;
        ticks += u32::from(e.is_some());
        ev = ev.or(e);
    }
    (ev, ticks)
}

fn land(r: &mut Rig) {
    r.lever(HOIST, -0.3);
    assert!(r.run_until(60_000, |s| s.landed && s.slack).is_some(), "never landed");
    r.lever(HOIST, 0.0);
    r.run(500);
}

#[test]
fn lock_is_refused_while_hanging_and_counted() {
    let mut r = bay_rig(0.0, 0.5);
    assert_eq!(press(&mut r, true), Some(Event::LockRefused(Refusal::NotLanded)));
    assert_eq!(press(&mut r, false), Some(Event::UnlockRefused(Refusal::NotLocked)));
    let s = r.c.snapshot().spreader;
    assert_eq!((s.lock_refused, s.unlock_refused, s.locked), (1, 1, false));
    // The refusal count reaches the visual PC.
    r.run(100);
    let frames: Vec<Frame> = r.c.io().can.tx.iter().filter_map(Frame::from_can).collect();
    let st = *decode::<SpreaderState>(&frames).last().expect("SpreaderState on the bus");
    assert_eq!(st.lock_refused, 1);
    assert!(!st.landed && !st.locked);
    assert_eq!(st.target, 0);
}

#[test]
fn a_twistlock_event_stands_in_the_snapshot_for_its_own_tick_only() {
    // The twistlocks are sampled every 10 ms; the ticks between show no event.
    let mut r = bay_rig(0.0, 0.5);
    assert_eq!(press_counted(&mut r, true), (Some(Event::LockRefused(Refusal::NotLanded)), 1));
}

#[test]
fn lock_is_refused_when_landed_outside_the_tolerance_and_allowed_inside() {
    // 40 mm off in x: landed, not aligned.
    let mut r = bay_rig(0.04, 0.3);
    land(&mut r);
    let s = r.c.snapshot().spreader;
    assert!(s.landed && !s.aligned, "{s:?}");
    assert!((s.align_err.unwrap()[0] - 0.04).abs() < 0.005);
    assert_eq!(press(&mut r, true), Some(Event::LockRefused(Refusal::Misaligned)));
    assert!(!r.c.model().loaded());
    // 20 mm off: aligned, locks, the container becomes part of the payload.
    let mut r = bay_rig(0.02, 0.3);
    land(&mut r);
    assert!(r.c.snapshot().spreader.aligned);
    assert_eq!(press(&mut r, true), Some(Event::Locked));
    let s = r.c.snapshot();
    assert!(s.spreader.locked && r.c.model().loaded());
    assert_eq!(s.spreader.target, Some(1), "the place target is next");
    assert_eq!(s.moves, 1);
    let score = s.last_score.unwrap();
    assert_eq!(score.attempts, 1);
    assert!(score.landing_speed > 0.05 && score.landing_speed < 0.5, "{score:?}");
    assert!((score.align_error.unwrap() - 0.02).abs() < 0.005);
    // The score went out on the bus.
    let frames: Vec<Frame> = r.c.io().can.tx.iter().filter_map(Frame::from_can).collect();
    let m = decode::<MoveScore>(&frames)[0];
    assert!((m.align_error - 0.02).abs() < 0.002);
}

#[test]
fn unlock_only_landed_then_the_box_stays_where_it_was_set_down() {
    let mut r = bay_rig(0.0, 0.3);
    land(&mut r);
    assert_eq!(press(&mut r, true), Some(Event::Locked));
    // Hoist clear, travel to the slot, try to unlock in the air.
    r.lever(HOIST, 0.5);
    assert!(r.run_until(20_000, |s| s.payload[2] > 12.0).is_some());
    r.lever(HOIST, 0.0);
    assert_eq!(press(&mut r, false), Some(Event::UnlockRefused(Refusal::NotLanded)));
    r.lever(TROLLEY, 0.3);
    assert!(r.run_until(60_000, |s| s.model.x() > 29.0).is_some());
    r.lever(TROLLEY, 0.0);
    assert!(r.run_until(20_000, |s| s.model.xd().abs() < 0.01).is_some());
    land(&mut r);
    assert_eq!(press(&mut r, false), Some(Event::Unlocked));
    assert!(!r.c.model().loaded());
    let placed = r.c.model().layout().supports().last().copied().unwrap();
    assert!(placed.container);
    let c = placed.centre();
    let p = r.c.snapshot().payload;
    assert!((c[0] - p[0]).abs() < 1e-3 && (c[1] - p[1]).abs() < 1e-3);
    assert_eq!(r.c.snapshot().moves, 2);
    assert_eq!(r.c.snapshot().spreader.target, None, "both moves done");
}

#[test]
fn lowering_stops_on_a_slack_rope() {
    let mut r = bay_rig(0.0, 0.3);
    r.lever(HOIST, -0.3);
    assert!(r.run_until(30_000, |s| s.landed && s.slack).is_some());
    let s0 = *r.c.snapshot();
    r.run(3000);
    let s = r.c.snapshot();
    // The drive ramps down from the lowering speed: at most v²/(2a) more rope, then stops.
    let v = s0.v_ref[HOIST].abs();
    let ramp = r.c.limits().hoist.ramp;
    let bound = v * v / (2.0 * ramp) + 0.01;
    let paid = s.model.l() - s0.model.l();
    assert!(paid < bound, "rope kept paying out: {paid} m (bound {bound})");
    assert_eq!(s.model.ld(), 0.0, "hoist stopped");
    assert_eq!(s.targets[HOIST], 0.0, "no lowering demand passes");
}

#[test]
fn move_scores_respect_the_frames_minimum_interval_and_none_is_lost() {
    use firmware::Link;
    let mut link = Link::new(100, 0);
    let state = firmware::Snapshot::default();
    // Three moves 10 ms apart: the first goes at once, the others 1 s after each other.
    let mut sent = Vec::new();
    for now in 0..3000u64 {
        if now % 10 == 0 && now <= 20 {
            link.send_score(now, &score(1.0 + now as f32 / 10.0));
        }
        // The broadcast releases a waiting score when its interval has passed.
        link.broadcast(now, &state);
        let waiting = link.queued();
        let mut popped = 0;
        while let Some(f) = link.pop() {
            popped += 1;
            if f.id == <MoveScore as protocol::CanMessage>::ID {
                sent.push((now, MoveScore::decode(&f).unwrap().cycle_time));
            }
        }
        assert_eq!(popped, waiting, "tick {now}: frames queued");
    }
    // One state cycle latched per CtrlStatus period.
    assert_eq!(u64::from(link.seq()), 3000 / u64::from(protocol::CtrlStatus::PERIOD_MS));
    assert_eq!(sent.len(), 3, "{sent:?}");
    assert_eq!(sent[0].0, 0);
    assert_eq!(sent[1].0, 1000);
    assert_eq!(sent[2].0, 2000);
    assert!((sent[2].1 - 3.0).abs() < 0.01, "in order");
}

#[test]
fn a_target_needs_both_coordinates_finite() {
    use firmware::BayError;
    let mut bay = Bay::empty();
    assert_eq!(bay.push_target([f32::NAN, 1.0]), Err(BayError::Invalid));
    assert_eq!(bay.push_target([1.0, f32::INFINITY]), Err(BayError::Invalid));
    assert!(bay.targets().is_empty());
    assert_eq!(bay.push_target([1.0, 2.0]), Ok(()));
    assert_eq!(bay.targets(), &[[1.0, 2.0]]);
}

#[test]
fn the_first_target_is_active_from_the_start_and_an_empty_bay_has_none() {
    use firmware::Spreader;
    let empty = Spreader::new(&Bay::empty(), 0.03, 2, false);
    assert_eq!((empty.status().target, empty.active_target()), (None, None));
    let mut bay = Bay::empty();
    bay.push_target([45.0, 50.0]).unwrap();
    bay.push_target([5.0, 50.0]).unwrap();
    let s = Spreader::new(&bay, 0.03, 2, false);
    assert_eq!((s.status().target, s.active_target()), (Some(0), Some([45.0, 50.0])));
}
