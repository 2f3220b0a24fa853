//! The CAN link never goes deaf and never believes a replay.

mod common;

use common::{score, Rig};
use protocol::{alarm, CanMessage, CtrlStatus, HostHeartbeat, InstructorCmd, TxCounter};

#[test]
fn a_receive_overrun_every_tick_does_not_make_the_cab_deaf() {
    let mut r = Rig::default().ready();
    for _ in 0..3000 {
        r.c.io_mut().can.overrun = true;
        r.step();
    }
    let s = r.c.snapshot();
    assert!(s.host_ok, "heartbeats behind an overrun are still read");
    assert_eq!(s.alarms & alarm::HOST_LOST, 0);
    assert!(s.counters.link.rx_errors >= 3000, "every overrun counted: {}", s.counters.link.rx_errors);
}

#[test]
fn two_replayed_heartbeats_with_alternating_counters_are_host_loss() {
    // Counters 0 and 1 alternating, each frame echoing the cab's latest status (so only the
    // counter can tell): the host is lost.
    let mut r = Rig::default().ready();
    r.heartbeat = false;
    for k in 0..10_000u64 {
        if k % 50 == 0 {
            let mut f = r.live_hb(&mut TxCounter::new());
            protocol::seal(&mut f, ((k / 50) % 2) as u8);
            r.send(f);
        }
        r.step();
    }
    let s = r.c.snapshot();
    assert!(!s.host_ok, "a replay of two frames kept the host alive");
    assert_ne!(s.alarms & alarm::HOST_LOST, 0);
    assert!(s.counters.link.rx_rejected > 100);
}

#[test]
fn a_host_that_loses_a_few_frames_stays_alive() {
    // Every third heartbeat lost on the bus: the counter skips one, the host is alive.
    let mut r = Rig::default().ready();
    r.heartbeat = false;
    let mut tx = TxCounter::new();
    for k in 0..5000u64 {
        if k % 50 == 0 {
            let f = r.live_hb(&mut tx);
            if (k / 50) % 3 != 2 {
                r.send(f);
            }
        }
        r.step();
    }
    assert!(r.c.snapshot().host_ok);
}

#[test]
fn a_repeated_or_replayed_instructor_command_is_refused() {
    // The instructor freezes, then unfreezes; a repeat of the unfreeze and a replay of the
    // freeze that follow are refused: the command stays the last fresh one.
    let mut r = Rig::default().ready();
    let mut tx = TxCounter::new();
    let freeze = tx.encode(&InstructorCmd { freeze: true, ..InstructorCmd::default() });
    let unfreeze = tx.encode(&InstructorCmd::default());
    let frozen = |r: &Rig| r.c.link().instructor().map(|c| c.freeze);
    r.send(freeze);
    r.run(10);
    assert_eq!(frozen(&r), Some(true));
    r.send(unfreeze);
    r.run(10);
    assert_eq!(frozen(&r), Some(false));
    let rejected = r.c.snapshot().counters.link.rx_rejected;
    r.send(unfreeze);
    r.run(10);
    r.send(freeze);
    r.run(10);
    assert_eq!(frozen(&r), Some(false), "a replayed freeze was taken");
    assert_eq!(r.c.snapshot().counters.link.rx_rejected, rejected + 2);
    // The next fresh command is taken.
    r.send(tx.encode(&InstructorCmd { freeze: true, ..InstructorCmd::default() }));
    r.run(10);
    assert_eq!(frozen(&r), Some(true));
}

/// A command with a spare bit of its assist set is malformed (a sender that knows an assist
/// this cab does not): it is rejected and counted like a bad CRC, sealed correctly or not, and
/// the cab keeps the last good command's assists. The next good command is taken.
#[test]
fn an_instructor_command_with_a_spare_assist_bit_is_rejected() {
    use firmware::AssistSet;
    let mut r = Rig::default().ready();
    let mut tx = TxCounter::new();
    let sway = AssistSet { sway: true, ..AssistSet::NONE };
    r.send(tx.encode(&InstructorCmd { assists: sway.bits(), ..InstructorCmd::default() }));
    r.run(20);
    assert_eq!(r.c.snapshot().assists, sway);
    let rejected = r.c.snapshot().counters.link.rx_rejected;
    let info = InstructorCmd::SIGNALS.iter().find(|s| s.name == "InstructorAssists").unwrap();
    let spares = info.bits.len()..usize::from(info.size);
    for spare in spares.clone() {
        // Every assist on, and the spare bit: resealed, so only the spare bit is wrong.
        let mut f = InstructorCmd { assists: AssistSet::ALL.bits(), ..InstructorCmd::default() }.encode();
        f.data = (u64::from_le_bytes(f.data) | 1 << (usize::from(info.start) + spare)).to_le_bytes();
        tx.seal(&mut f);
        r.send(f);
        r.run(20);
        assert_eq!(r.c.snapshot().assists, sway, "spare bit {spare} taken");
    }
    assert_eq!(r.c.snapshot().counters.link.rx_rejected, rejected + spares.len() as u32);
    r.send(tx.encode(&InstructorCmd { assists: AssistSet::ALL.bits(), ..InstructorCmd::default() }));
    r.run(20);
    assert_eq!(r.c.snapshot().assists, AssistSet::ALL);
}

/// The status frame's assist set is the cab's: each assist commanded alone, then all of them,
/// is reported in `CtrlAssists` bit for bit.
#[test]
fn the_status_frame_reports_each_assist_on() {
    use firmware::AssistSet;
    let mut r = Rig::default().ready();
    r.keep_tx = true;
    let mut tx = TxCounter::new();
    let alone = |i: usize| {
        let mut on = [false; protocol::ASSIST_NAMES.len()];
        on[i] = true;
        AssistSet::from_flags(on)
    };
    let sets: Vec<AssistSet> =
        (0..protocol::ASSIST_NAMES.len()).map(alone).chain([AssistSet::ALL, AssistSet::NONE]).collect();
    for set in sets {
        r.send(tx.encode(&InstructorCmd { assists: set.bits(), ..InstructorCmd::default() }));
        r.run(30);
        let st: Vec<CtrlStatus> = common::decode(&r.c.io().can.tx);
        let last = st.last().expect("status frames sent");
        assert_eq!(AssistSet::from_bits(last.assists), set, "{:05b}", last.assists);
    }
}

#[test]
fn a_drop_and_a_reject_show_for_exactly_the_event_alarm_time() {
    use firmware::{Link, EVENT_ALARM_TICKS, SCORE_QUEUE};
    let mut link = Link::new(100, 0);
    assert!(!link.recent_drop(0) && !link.recent_reject(0), "nothing happened yet");
    // A garbage instructor frame at tick 10 (its CRC does not match).
    let mut bad = TxCounter::new().encode(&InstructorCmd::default());
    bad.data[0] ^= 0x5a;
    link.receive(&bad, 10, false);
    assert!(link.recent_reject(10) && link.recent_reject(10 + EVENT_ALARM_TICKS - 1));
    assert!(!link.recent_reject(10 + EVENT_ALARM_TICKS), "still shown after its time");
    // More waiting move scores than fit at tick 20: the oldest is dropped.
    let pick = score(1.0);
    for _ in 0..=SCORE_QUEUE + 1 {
        link.send_score(20, &pick);
    }
    assert!(link.recent_drop(20) && link.recent_drop(20 + EVENT_ALARM_TICKS - 1));
    assert!(!link.recent_drop(20 + EVENT_ALARM_TICKS), "still shown after its time");
    assert!(!link.recent_reject(30 + EVENT_ALARM_TICKS), "the drop is not a reject");
}

/// The ids a link sends at `now` (after its broadcast), all of them taken off the queue.
fn drain(link: &mut firmware::Link) -> Vec<u16> {
    core::iter::from_fn(|| link.pop()).map(|f| f.id).collect()
}

#[test]
fn a_state_cycle_is_encoded_two_frames_a_tick_after_its_latch() {
    use firmware::Link;
    use firmware::{CYCLE_SPREAD_TICKS, FRAMES_PER_TICK, STATE_FRAMES};
    let mut link = Link::new(100, 0);
    let state = firmware::Snapshot::default();
    // The cycle of tick 0 also carries the timing and spreader frames.
    let total = u32::from(STATE_FRAMES) + 2;
    let mut sent = Vec::new();
    for now in 0..20u64 {
        link.broadcast(now, &state);
        assert!(!link.take_backlog(), "tick {now}: a drained queue is no backlog");
        let ids = drain(&mut link);
        let k = (now % 10) as u32;
        let want = if k == 0 || k > CYCLE_SPREAD_TICKS {
            0
        } else {
            (total - (k - 1) * u32::from(FRAMES_PER_TICK)).min(u32::from(FRAMES_PER_TICK))
        };
        // The second cycle has no timing or spreader frame: one tick less.
        let want = if now >= 10 && k == CYCLE_SPREAD_TICKS { 0 } else { want };
        assert_eq!(ids.len() as u32, want, "tick {now}: {ids:?}");
        sent.extend(ids);
    }
    assert_eq!(sent[0], CtrlStatus::ID, "a cycle starts with its status");
    assert_eq!(sent.len() as u32, total + u32::from(STATE_FRAMES));
}

#[test]
fn frames_still_queued_at_a_latch_are_a_backlog_that_a_bus_off_supersedes() {
    use firmware::STATE_FRAMES;
    use firmware::{in_state_cycle, Link};
    let mut link = Link::new(100, 0);
    let state = firmware::Snapshot::default();
    // Nothing taken off the queue for a whole cycle (the bus is off).
    for now in 0..=10u64 {
        link.broadcast(now, &state);
    }
    assert!(link.take_backlog(), "the cycle of tick 0 was still queued at the latch of tick 10");
    assert!(!link.take_backlog(), "reported once");
    let before = link.counters;
    link.supersede(10);
    let c = link.counters;
    assert_eq!(c.tx_superseded - before.tx_superseded, u32::from(STATE_FRAMES));
    assert_eq!(c.tx_dropped - before.tx_dropped, u32::from(STATE_FRAMES));
    assert!(link.recent_drop(10));
    // The timing and spreader frames stay; the new cycle's status goes before them.
    link.broadcast(11, &state);
    let ids = drain(&mut link);
    assert_eq!(ids[0], CtrlStatus::ID, "{ids:?}");
    assert_eq!(ids.iter().filter(|&&id| !in_state_cycle(id)).count(), 2, "{ids:?}");
    // Nothing superseded: nothing counted, no drop alarm.
    let mut quiet = Link::new(100, 0);
    quiet.count_superseded(0, 5);
    assert!(!quiet.recent_drop(5));
    assert_eq!(quiet.counters.tx_dropped, 0);
    quiet.count_superseded(3, 5);
    assert!(quiet.recent_drop(5));
    assert_eq!((quiet.counters.tx_dropped, quiet.counters.tx_superseded), (3, 3));
}

/// Heartbeats from `tx` every 50 ms for `n` ticks.
fn beat(r: &mut Rig, tx: &mut TxCounter, n: u64) {
    for _ in 0..n {
        if r.c.ticks().is_multiple_of(50) {
            let f = r.live_hb(tx);
            r.send(f);
        }
        r.step();
    }
}

#[test]
fn a_host_counter_may_skip_up_to_its_limit_and_no_more() {
    use firmware::{Link, MAX_COUNTER_SKIP};
    let mut tx = TxCounter::new();
    let mut link = Link::new(100, 0);
    // One cycle latched: its sequence number 0 is what the host echoes.
    link.broadcast(0, &firmware::Snapshot::default());
    link.receive(&tx.encode(&HostHeartbeat::default()), 0, false);
    // Lost on the bus: the most frames a counter may skip, then one more than that.
    for (skip, taken) in [(MAX_COUNTER_SKIP, true), (MAX_COUNTER_SKIP + 1, false)] {
        for _ in 0..skip {
            tx.encode(&HostHeartbeat::default());
        }
        let ok = link.counters.rx_ok;
        link.receive(&tx.encode(&HostHeartbeat::default()), 1, false);
        assert_eq!(link.counters.rx_ok == ok + 1, taken, "{skip} frames skipped");
    }
}

#[test]
fn a_host_that_comes_back_with_another_counter_is_taken_after_a_loss() {
    // The host PC restarted: its counter does not continue where it stopped.
    let mut r = Rig::default().ready();
    r.heartbeat = false;
    let mut tx = TxCounter::new();
    beat(&mut r, &mut tx, 500);
    assert!(r.c.snapshot().host_ok);
    r.run(1000);
    assert!(!r.c.snapshot().host_ok, "lost");
    for _ in 0..8 {
        r.live_hb(&mut tx);
    }
    // The first heartbeat re-syncs the counter, the second brings the host back.
    beat(&mut r, &mut tx, 120);
    assert!(r.c.snapshot().host_ok, "a host back with a new counter is not taken at its second heartbeat");
}

/// The cab in EStop with the loop closed again, its host gone for 1 s: `r.instructor` and the
/// heartbeat stopped.
fn estop_and_host_gone(r: &mut Rig) {
    r.c.io_mut().estop.0.level = false;
    r.run(20);
    r.c.io_mut().estop.0.level = true;
    r.run(100);
    (r.heartbeat, r.instructor) = (false, None);
    r.run(1000);
    let s = r.c.snapshot();
    assert!(!s.host_ok && s.mode == protocol::CtrlMode::EStop && s.faults == protocol::fault::ESTOP);
}

/// Replayed once after a host loss, a captured `InstructorCmd` with reset set was accepted at
/// once (faults 0x1 → 0, mode WaitLeversZero) with no heartbeat at all. Now a command counts
/// only from a live host: refused, the e-stop stays latched.
#[test]
fn a_recorded_instructor_reset_replayed_without_a_host_is_refused() {
    let mut r = Rig::default().ready();
    let captured = r.cmd_tx.encode(&InstructorCmd { reset: true, ..InstructorCmd::default() });
    estop_and_host_gone(&mut r);
    let before = r.c.snapshot().counters.link;
    r.send(captured);
    r.run(100);
    let s = r.c.snapshot();
    assert_eq!(s.faults, protocol::fault::ESTOP, "the replayed reset cleared the e-stop");
    assert_eq!(s.mode, protocol::CtrlMode::EStop);
    assert_eq!(s.counters.link.rx_without_host, before.rx_without_host + 1);
}

/// A host back after a loss with the instructor's reset still set: the level it held, and a
/// frame replayed from before the loss, are no reset edge; the instructor's next press is.
#[test]
fn after_a_host_loss_only_a_fresh_reset_edge_resets() {
    let mut r = Rig::default().ready();
    estop_and_host_gone(&mut r);
    r.heartbeat = true;
    r.instructor().reset = true;
    r.run(1000);
    assert!(r.c.snapshot().host_ok, "the host is back");
    assert_eq!(r.c.snapshot().mode, protocol::CtrlMode::EStop, "a held reset is no edge");
    r.instructor().reset = false;
    r.run(300);
    r.instructor().reset = true;
    r.run_until(500, |s| s.mode == protocol::CtrlMode::Ready).expect("a fresh press resets");
}

/// The next `n` heartbeats the host sends, captured off the bus.
fn captured_heartbeats(r: &mut Rig, n: usize) -> Vec<protocol::Frame> {
    let mut got = Vec::new();
    while got.len() < n {
        r.step();
        got.extend(r.last_heartbeat());
    }
    got
}

/// Four captured heartbeats looped (counters 4 apart, each advancing within the skip the
/// counter allows) kept the host present 9 000 of 9 000 ms and the cab Ready, as did any
/// recorded loop of 16. The echo of a cycle long past is no proof of life: the host is lost
/// within 0.4 s of the last live heartbeat and stays lost.
#[test]
fn a_recorded_heartbeat_loop_is_a_lost_host() {
    for (n, step) in [(4usize, 4u8), (16, 1)] {
        let mut r = Rig::default().ready();
        let mut frames = captured_heartbeats(&mut r, 16);
        if step == 4 {
            frames = frames.into_iter().step_by(4).take(n).collect();
        }
        let counters: Vec<u8> = frames.iter().map(protocol::frame_counter).collect();
        r.heartbeat = false;
        let mut present = 0;
        let mut lost_at = None;
        for k in 0..9000u64 {
            if k % 100 == 0 {
                r.send(frames[(k / 100) as usize % frames.len()]);
            }
            r.step();
            if r.c.snapshot().host_ok {
                present += 1;
            } else {
                lost_at.get_or_insert(k);
            }
        }
        println!("loop of {n} (counters {counters:?}): host present {present} of 9000 ms");
        let lost_at = lost_at.expect("the host is lost");
        assert!(lost_at <= 400, "loop of {n}: lost only after {lost_at} ms");
        assert_eq!(present as u64, lost_at, "loop of {n}: present again after the loss");
        assert_ne!(r.c.snapshot().mode, protocol::CtrlMode::Ready);
        assert!(r.c.snapshot().counters.link.rx_stale_echo > 50);
    }
}

/// The cab's state sequence starts at a per-boot nonce: a recording of a whole session from
/// power-up, replayed in step with a cab that has just powered up again, matches it only if
/// the two nonces are equal (a board without its random number generator).
#[test]
fn a_recording_from_an_earlier_power_up_is_no_host() {
    use firmware::Config;
    // Every heartbeat of the first 3 s and the tick it went before.
    let record = |nonce: u16| {
        let mut r = Rig::new(Config { link_nonce: nonce, ..Config::default_crane() });
        let mut frames = Vec::new();
        for t in 0..3000u64 {
            r.step();
            frames.extend(r.last_heartbeat().map(|f| (t, f)));
        }
        frames
    };
    let recording = record(0x1234);
    for (nonce, live) in [(0x9e37u16, false), (0x1234, true)] {
        let mut r = Rig::new(Config { link_nonce: nonce, ..Config::default_crane() });
        r.heartbeat = false;
        let mut present = 0;
        for t in 0..3000u64 {
            for (_, f) in recording.iter().filter(|(at, _)| *at == t) {
                r.send(*f);
            }
            r.step();
            present += u32::from(r.c.snapshot().host_ok);
        }
        assert_eq!(present > 2000, live, "nonce {nonce:#x}: host present {present} of 3000 ms");
        if !live {
            assert_eq!(present, 0, "a recording from another power-up counted");
        }
    }
}

/// No heartbeat yet (or any more): the instructor's commands are refused and counted.
#[test]
fn instructor_commands_are_taken_only_from_a_live_host() {
    let mut r = Rig::default();
    r.heartbeat = false;
    r.instructor().freeze = true;
    r.run(1000);
    let s = r.c.snapshot();
    assert!(!s.frozen, "a command without a host was taken");
    assert!(s.counters.link.rx_without_host >= 9, "{:?}", s.counters.link);
    r.heartbeat = true;
    r.run(300);
    assert!(r.c.snapshot().frozen, "taken once the host is live");
}

/// An injected host loss: the heartbeats are ignored for the host's presence (lost after the
/// timeout, motion stops), yet they still prove the host live, so the instructor can end the
/// injection; the host is present again at its second heartbeat after it.
#[test]
fn an_injected_host_loss_ignores_heartbeats_and_the_instructor_can_end_it() {
    use protocol::inject;
    let mut r = Rig::default().ready();
    r.instructor().fault_inject = inject::HOST_LOSS;
    r.run(1000);
    let s = *r.c.snapshot();
    assert!(!s.host_ok, "heartbeats counted while the loss was injected");
    assert_ne!(s.alarms & alarm::HOST_LOST, 0);
    assert!(s.counters.link.rx_injected_loss >= 9);
    r.instructor().fault_inject = 0;
    let back = r.run_until(1000, |s| s.host_ok).expect("the host comes back");
    assert!(back <= 300, "back after {back} ms");
}

/// The host back after a loss, its console not yet: a command captured before the loss with
/// reset set, replayed as the first command after it (the counter is re-synchronised, any
/// value goes), is no reset edge: the edge needs the reset seen released first.
#[test]
fn a_replayed_reset_as_the_first_command_after_a_loss_is_no_edge() {
    let mut r = Rig::default().ready();
    let captured = r.cmd_tx.encode(&InstructorCmd { reset: true, ..InstructorCmd::default() });
    estop_and_host_gone(&mut r);
    r.heartbeat = true;
    r.run(500);
    assert!(r.c.snapshot().host_ok, "the host is back");
    r.send(captured);
    r.run(100);
    assert_eq!(r.c.link().instructor().map(|c| c.reset), Some(true), "the frame was taken");
    assert_eq!(r.c.snapshot().mode, protocol::CtrlMode::EStop, "and it reset the cab");
}

/// While a host loss is injected the host is live (its commands count) but not present, so
/// not re-synchronised: a reset edge is refused until the injection ends and it is back.
#[test]
fn no_reset_from_a_host_whose_loss_is_injected() {
    use protocol::inject;
    let mut r = Rig::default().ready();
    r.instructor().fault_inject = inject::HOST_LOSS;
    r.run(1000);
    r.c.io_mut().estop.0.level = false;
    r.run(20);
    r.c.io_mut().estop.0.level = true;
    r.run(100);
    r.instructor().reset = true;
    r.run(500);
    assert_eq!(r.c.snapshot().mode, protocol::CtrlMode::EStop, "reset taken from a host not present");
    r.instructor().reset = false;
    r.instructor().fault_inject = 0;
    r.run_until(1000, |s| s.host_ok).expect("the host comes back");
    r.run(200);
    r.instructor().reset = true;
    r.run_until(500, |s| s.mode == protocol::CtrlMode::Ready).expect("reset once back");
}

/// With the bus slower than the cab (three mailboxes, delivered every 10 ticks here), a frame
/// a higher-priority one pushes out of its mailbox is queued again and sent later: every
/// cycle's eight frames reach the bus, none lost, and the oldest of equal identifiers first.
#[test]
fn a_frame_pushed_out_of_its_mailbox_is_sent_later() {
    use firmware::in_state_cycle;
    let mut r = Rig::default();
    r.keep_tx = true;
    r.c.io_mut().can.mailboxes = Some(heapless::Vec::new());
    for t in 0..400u64 {
        r.step();
        if t % 3 == 2 {
            r.c.io_mut().can.deliver();
        }
    }
    let tx = &r.c.io().can.tx;
    let s = r.c.snapshot().counters.link;
    assert_eq!(s.tx_dropped, 0, "{s:?}");
    for id in [0x100u16, 0x101, 0x102, 0x103, 0x104, 0x105, 0x106] {
        let n = tx.iter().filter(|f| f.id == id).count();
        assert!(n >= 38, "{n} frames of {id:#x} in 40 cycles");
        assert!(in_state_cycle(id));
    }
    // State frames of one identifier go out in the order of their cycles.
    let cycles: Vec<u8> = tx.iter().filter(|f| f.id == 0x100).map(|f| f.data[7] >> 4).collect();
    assert!(cycles.windows(2).all(|w| w[1] == (w[0] + 1) & 0x0F), "{cycles:?}");
}

/// A status still waiting in a mailbox when the next one is queued is withdrawn: the bus
/// never carries a status older than its cycle.
#[test]
fn a_status_waiting_in_a_mailbox_is_withdrawn_for_the_next() {
    let mut r = Rig::default();
    r.keep_tx = true;
    r.c.io_mut().can.mailboxes = Some(heapless::Vec::new());
    // Nothing wins the bus for 25 ticks: the statuses of cycles 0, 1 and 2 are queued.
    r.run(25);
    let bus = &r.c.io().can;
    let withdrawn: Vec<CtrlStatus> = common::decode(&bus.withdrawn);
    let waiting: Vec<CtrlStatus> = common::decode(bus.mailboxes.as_ref().unwrap());
    assert_eq!(withdrawn.iter().map(|s| s.state_seq).collect::<Vec<_>>(), [0, 1]);
    assert_eq!(waiting.iter().map(|s| s.state_seq).collect::<Vec<_>>(), [2], "only the current status waits");
    assert_eq!(r.c.snapshot().counters.link.tx_superseded, 2);
    r.c.io_mut().can.deliver();
    let sent: Vec<CtrlStatus> = common::decode(&r.c.io().can.tx);
    assert_eq!(sent.iter().map(|s| s.state_seq).collect::<Vec<_>>(), [2]);
}

/// The queue sends the lowest identifier first and, of equal identifiers, the oldest.
#[test]
fn the_transmit_queue_sends_by_priority_then_age() {
    use firmware::Link;
    use protocol::Frame;
    let mut link = Link::new(100, 0);
    let f = |id: u16, tag: u8| Frame { id, len: 1, data: [tag, 0, 0, 0, 0, 0, 0, 0] };
    for (id, tag) in [(0x100, 1), (0x120, 2), (0x100, 3), (0x080, 4), (0x081, 5)] {
        link.enqueue(f(id, tag), 0);
    }
    let order: Vec<u8> = core::iter::from_fn(|| link.pop()).map(|f| f.data[0]).collect();
    assert_eq!(order, [4, 5, 1, 3, 2]);
    // A frame handed back counts as the oldest of its identifier.
    link.enqueue(f(0x100, 6), 0);
    link.unpop(f(0x100, 7));
    assert_eq!(link.pop().map(|f| f.data[0]), Some(7));
}

/// `take` is public: a place past the queue (a sent frame already gone) takes nothing, and
/// never panics.
#[test]
fn taking_a_place_past_the_queue_takes_nothing() {
    use firmware::Link;
    let mut link = Link::new(100, 0);
    link.enqueue(protocol::Frame { id: 0x300, len: 1, data: [7, 0, 0, 0, 0, 0, 0, 0] }, 0);
    link.take(1);
    link.take(usize::MAX);
    assert_eq!(link.queued(), 1);
    link.take(0);
    assert_eq!(link.queued(), 0);
}
