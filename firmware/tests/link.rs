//! The CAN link never goes deaf and never believes a replay.

mod common;

use common::Rig;
use protocol::{alarm, HostHeartbeat, InstructorCmd, TxCounter};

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
    let mut r = Rig::default().ready();
    r.heartbeat = false;
    let mut tx = TxCounter::new();
    let a = tx.encode(&HostHeartbeat::default());
    let b = tx.encode(&HostHeartbeat::default());
    for k in 0..10_000u64 {
        if k % 50 == 0 {
            r.send(if (k / 50) % 2 == 0 { a } else { b });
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
            let f = tx.encode(&HostHeartbeat::default());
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
