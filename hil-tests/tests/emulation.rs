//! The emulated bus, clock and servo through whole scenario files: arbitration by
//! identifier, overruns from the clock model, servo faults and the scenario events that
//! drive the cab's inputs, and the CSV's rows.

use hil_tests::files::InputFault;
use hil_tests::sitl::cycle::{self, CycleSetup};
use hil_tests::sitl::job::{run_checked, JobOptions, JOB_COLUMNS};
use hil_tests::sitl::rig::Rig;
use hil_tests::sitl::scenario::{self, LeverCsvError, ScenarioError};
use protocol::{alarm, fault, CanMessage, CtrlMode};
use std::path::{Path, PathBuf};

fn file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios").join(name)
}

fn run(setup: &CycleSetup) -> (Rig, cycle::CycleSummary) {
    cycle::run(setup, |_| {}).unwrap()
}

/// The largest gap between two wire times [s].
fn largest_gap(times: &[f64]) -> f64 {
    times.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max)
}

#[test]
fn garbage_at_a_high_id_cannot_block_ctrl_status() {
    let setup = scenario::load(&file("flood-high-id.toml")).unwrap();
    let mut status = Vec::new();
    let (rig, sum) = cycle::run(&setup, |r| {
        r.hw.bus.enable_log();
        for (t, f) in r.hw.bus.take_log() {
            if f.id == 0x080 {
                status.push(t as f64 * 1e-6);
            }
        }
    })
    .unwrap();
    let bus = rig.hw.bus.stats();
    // The flood filled the wire for 5 s ...
    assert!(bus.flood_tx > 15_000, "{bus:?}");
    // ... and the cab's frames still went out on time, none lost or dropped.
    let link = rig.snap().counters.link;
    assert_eq!(link.tx_dropped, 0);
    assert_eq!(rig.host.report.seq_missing, 0);
    assert_eq!(rig.host.report.cycle_breaks, 0);
    assert_eq!(sum.status_frames, 1200);
    // At most one garbage frame ahead of each: 10 ms apart within a frame's time.
    assert!(status.len() > 1000 && largest_gap(&status) < 0.0104, "{}", largest_gap(&status));
    // The garbage also reached the cab's receive FIFO, read once a tick: overruns, each
    // reported by the CAN controller and counted by the Controller.
    assert!(bus.rx_overflow > 0);
    assert!(link.rx_errors > 0);
    // Heartbeats overwritten there too: the accept-all filter lets the flood starve them.
    assert!(rig.host.report.alarms_seen & alarm::HOST_LOST != 0);
}

#[test]
fn garbage_at_a_lower_id_than_the_cab_starves_it_as_on_a_real_bus() {
    let setup = scenario::load(&file("flood-low-id.toml")).unwrap();
    let (rig, sum) = run(&setup);
    let h = &rig.host.report;
    // Two seconds without a cab frame on the wire: about 200 broadcast cycles.
    assert!(h.seq_missing > 180 && h.seq_missing < 220, "{}", h.seq_missing);
    assert!(rig.snap().counters.link.tx_dropped > 1000);
    assert!(h.alarms_seen & alarm::CAN_TX_DROP != 0);
    // The heartbeat (0x010) lost too: the cab declared the host lost and stopped.
    assert!(h.alarms_seen & alarm::HOST_LOST != 0);
    assert!(h.first(|e| !e.host_ok && e.t > 4.0).is_some());
    // Afterwards the broadcast resumed and the host is back.
    assert!(rig.snap().host_ok);
    assert!(sum.status_frames > 900);
    assert_eq!(rig.snap().faults, 0);
}

#[test]
fn the_clock_model_overruns_a_stalled_tick_and_counts_the_missed_one() {
    let setup = scenario::load(&file("stall.toml")).unwrap();
    let mut before = None;
    let (rig, sum) = cycle::run(&setup, |r| {
        if r.time() > 5.0 && before.is_none() {
            before = Some((r.snap().counters.overruns, r.lost_ticks, r.snap().faults));
        }
    })
    .unwrap();
    // One 2.5 ms stall: its own tick over 1000 µs and the next one started more than
    // 1.5 ms after it; one timer deadline lost between them; a tick longer than two periods
    // latches the timing fault at once.
    assert_eq!(before, Some((2, 1, fault::TIMING)));
    // Three 1.2 ms stalls in a row: three more overruns (they alone would latch it too).
    assert_eq!(sum.overruns, 5);
    assert_ne!(rig.snap().faults & fault::TIMING, 0);
    assert_eq!(rig.hw.clock.stalled(), 2500 + 3 * 1200);
    // The simulated time ran on while the tick count fell behind by the lost deadlines.
    assert!(rig.now_us() >= rig.c.ticks() * 1000);
}

/// A node flooding at 0x090 (CtrlStatus 0x080 wins every arbitration against it): 160 of 200
/// status frames arrived in the 2 s flood, gaps up to 33 ms, up to 3 cycles old, because the
/// cab's queue was first-in first-out. Sent by priority, every status of the flood arrives
/// within a frame's time of its 10 ms slot, each the current cycle's.
#[test]
fn a_flood_above_the_status_delays_only_the_frames_below_it() {
    let setup = scenario::load(&file("flood-between.toml")).unwrap();
    let mut status = Vec::new();
    let (rig, _) = cycle::run(&setup, |r| {
        r.hw.bus.enable_log();
        let cab_seq = r.c.link().seq();
        for (t, f) in r.hw.bus.take_log() {
            if f.id == 0x080 {
                let seq = protocol::CtrlStatus::decode(&f).map(|s| s.state_seq).unwrap_or(0);
                status.push((t as f64 * 1e-6, cab_seq.wrapping_sub(1).wrapping_sub(seq)));
            }
        }
    })
    .unwrap();
    let during: Vec<(f64, u16)> = status.iter().copied().filter(|(t, _)| (3.0..5.0).contains(t)).collect();
    let times: Vec<f64> = during.iter().map(|(t, _)| *t).collect();
    let oldest = during.iter().map(|(_, age)| *age).max().unwrap_or(u16::MAX);
    println!(
        "flood: {} status frames in 2 s, largest gap {:.4} s, oldest {oldest} cycles",
        during.len(),
        largest_gap(&times)
    );
    assert!(rig.hw.bus.stats().flood_tx > 5_000, "{:?}", rig.hw.bus.stats());
    assert!(during.len() >= 199, "{} status frames in the 2 s flood", during.len());
    assert!(largest_gap(&times) < 0.0104, "{}", largest_gap(&times));
    assert_eq!(oldest, 0, "a status older than its cycle was sent");
    assert_eq!(rig.host.report.seq_missing, 0);
    // The state frames below the flood waited and were superseded.
    assert!(rig.snap().counters.link.tx_dropped > 0);
}

#[test]
fn without_stalls_the_clock_model_never_overruns_and_reports_its_load() {
    let mut setup = CycleSetup::trainee_cycle();
    setup.max_time = 5.0;
    let (rig, sum) = run(&setup);
    assert_eq!(sum.overruns, 0);
    // The tick time the Controller measures is the model's: tens of µs, varying.
    let t = rig.host.report.timing.expect("timing frames");
    assert!(t.tick_time_max > 20 && t.tick_time_max < 60, "{t:?}");
}

#[test]
fn key_freeze_chatter_and_servo_faults_reach_the_controller() {
    let text = r#"
        max_time = 12.0
        [start]
        x = 20.0
        y = 50.0
        l = 20.0
        [[lever]]
        t = 0.0
        [[lever]]
        t = 12.0
        [[event]]
        t = 2.0
        key = false
        [[event]]
        t = 3.0
        key = true
        [[event]]
        t = 4.0
        freeze = true
        [[event]]
        t = 5.0
        freeze = false
        [[event]]
        t = 6.0
        estop_chatter = { duration = 0.5, open_ms = 2, period_ms = 50 }
        [[event]]
        t = 6.6
        estop_chatter = { duration = 0.2, open_ms = 8, period_ms = 50 }
        [[event]]
        t = 8.0
        reset = true
        [[event]]
        t = 9.0
        servo = { ready = false }
    "#;
    let setup = scenario::parse(Path::new("inline.toml"), text).unwrap();
    let mut seen = (false, false, false, false);
    let mut first_open_tripped = false;
    let (rig, _) = cycle::run(&setup, |r| {
        let s = r.snap();
        let t = r.time();
        if (2.1..2.9).contains(&t) {
            seen.0 |= !s.inputs.key && s.mode == CtrlMode::WaitLeversZero;
        }
        if (4.1..4.9).contains(&t) {
            seen.1 |= s.frozen;
        }
        // The first 2 ms open of the loop latches the e-stop (opening is the safe direction).
        if (6.0..6.01).contains(&t) {
            first_open_tripped |= s.mode == CtrlMode::EStop;
        }
        if (6.6..6.9).contains(&t) {
            seen.2 |= s.mode == CtrlMode::EStop;
        }
        if (8.3..8.9).contains(&t) {
            seen.3 |= s.mode == CtrlMode::Ready;
        }
    })
    .unwrap();
    assert_eq!(seen, (true, true, true, true), "key off, frozen, chatter e-stop, reset");
    assert!(first_open_tripped);
    // The drive's ready dropped: the servo fault latches.
    assert_ne!(rig.snap().faults & fault::SERVO, 0);
}

#[test]
fn a_jammed_cylinder_is_a_following_error_and_a_feedback_rail_a_fault() {
    // Homing from 30 mm off neutral: the jam stops the cylinder while it is commanded.
    let cases = [
        ("{ jam = 3.0 }", fault::CYL_FOLLOWING),
        ("{ feedback = \"rail\" }", fault::CYL_FOLLOWING | fault::SERVO | fault::CYL_END_SWITCH),
    ];
    for (servo, bits) in cases {
        let text = format!(
            "max_time = 5.0\n[servo]\nposition = 0.03\n[[lever]]\nt = 0.0\n[[lever]]\nt = 5.0\n[[event]]\nt = 0.0\nservo = {servo}\n"
        );
        let setup = scenario::parse(Path::new("inline.toml"), &text).unwrap();
        let (rig, _) = run(&setup);
        let f = rig.host.report.faults_seen;
        assert_ne!(f & bits, 0, "{servo}: faults {}", Rig::fault_names(f));
    }
}

#[test]
fn the_seat_can_power_up_off_neutral_and_is_homed() {
    let text = "max_time = 6.0\n[servo]\nposition = 0.03\n[[lever]]\nt = 0.0\n[[lever]]\nt = 6.0\n";
    let setup = scenario::parse(Path::new("inline.toml"), text).unwrap();
    let (rig, _) = run(&setup);
    assert!(rig.hw.servo.position().abs() < 0.002, "{}", rig.hw.servo.position());
    assert!(rig.snap().cylinder.homed);
}

#[test]
fn a_recorded_lever_run_replays_held_or_interpolated() {
    let dir = std::env::temp_dir().join(format!("emu-levers-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("run.csv"), "t,hoist,trolley,gantry\n0,0,0,0\n2,0,0,0\n3,0,0.6,0\n6,0,0.6,0\n")
        .unwrap();
    let mut xd = Vec::new();
    for between in ["hold", "interpolate"] {
        let toml = format!("levers_csv = \"run.csv\"\nlevers_between = \"{between}\"\n");
        std::fs::write(dir.join("s.toml"), toml).unwrap();
        let setup = scenario::load(&dir.join("s.toml")).unwrap();
        assert_eq!(setup.max_time, 11.0);
        let mut at = 0.0;
        let (_, _) = cycle::run(&setup, |r| {
            if (r.time() - 2.5).abs() < 5e-4 {
                at = r.snap().levers.trolley;
            }
        })
        .unwrap();
        xd.push(at);
    }
    // Held, 2.5 s still reads the 2 s row; interpolated, half way to 0.6.
    assert_eq!(xd[0], 0.0);
    assert!(xd[1] > 0.05, "{xd:?}");
}

#[test]
fn bad_scenario_values_are_errors_with_their_place() {
    let dir = std::env::temp_dir().join(format!("emu-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("bad.csv"), "t,hoist,trolley,gantry\n0,0,0,0\n1,0,1.5,0\n").unwrap();
    std::fs::write(dir.join("fast.csv"), "t,hoist,trolley,gantry\n0,0,0,0\n0.0005,0,0,0\n").unwrap();
    type Kind = fn(&ScenarioError) -> bool;
    let cases: [(&str, &str, &str, Kind); 10] = [
        (
            "[[event]]\nt = 1.0\nestop_chatter = { duration = 1.0, open_ms = 60, period_ms = 50 }\n",
            "s.toml:3:17",
            "open_ms",
            |e| matches!(e, ScenarioError::Rule { .. }),
        ),
        ("[[event]]\nt = 1.0\nflood = { id = 0x900, duration = 1.0 }\n", "s.toml:3:9", "11-bit", |e| {
            matches!(e, ScenarioError::Rule { .. })
        }),
        ("[[event]]\nt = 1.0\nservo = {}\n", "s.toml:3:9", "give jam", |e| {
            matches!(e, ScenarioError::Conflict { .. })
        }),
        ("[[event]]\nt = 1.0\nservo = { jam = -1.0 }\n", "s.toml:3:9", "jam", |e| {
            matches!(e, ScenarioError::Rule { .. })
        }),
        ("[[event]]\nt = 1.0\nkey = \"off\"\n", "s.toml:3:7", "bool", |e| {
            matches!(e, ScenarioError::Toml(_))
        }),
        (
            "[[event]]\nt = 1.0\nbus = { tx_error = 2.0 }\n",
            "s.toml:3:7",
            "0…1",
            |e| matches!(e, ScenarioError::Bounds { key, value, .. } if key == "bus: tx_error" && value == "2"),
        ),
        ("[servo]\nposition = 0.5\n", "s.toml:", "stroke", |e| matches!(e, ScenarioError::Rule { .. })),
        ("levers_csv = \"bad.csv\"\n", "bad.csv:3:5", "-1…1", |e| {
            matches!(e, ScenarioError::LeverCsv(LeverCsvError::Lever { column, value, .. })
                if column == "trolley" && *value == 1.5)
        }),
        ("levers_csv = \"fast.csv\"\n", "fast.csv:3:1", "1 ms", |e| {
            matches!(e, ScenarioError::LeverCsv(LeverCsvError::TooClose { .. }))
        }),
        (
            "levers_csv = \"missing.csv\"\n",
            "missing.csv:1:1",
            "cannot read",
            |e| matches!(e, ScenarioError::LeverCsv(LeverCsvError::Input(i)) if matches!(i.fault, InputFault::Read(_))),
        ),
    ];
    for (text, place, what, kind) in cases {
        std::fs::write(dir.join("s.toml"), text).unwrap();
        let e = scenario::load(&dir.join("s.toml")).err().unwrap_or_else(|| panic!("accepted: {text}"));
        assert!(kind(&e), "{text}: {e:?}");
        let m = e.to_string();
        assert!(m.contains(place) && m.contains(what), "{text}: {m}");
    }
}

#[test]
fn the_csv_has_every_tick_resets_included_and_the_named_columns() {
    let dir = std::env::temp_dir().join(format!("emu-csv-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scen = file("estop-and-faults.toml");
    for every in [1u64, 10] {
        let out = dir.join(format!("out-{every}.csv"));
        let o = JobOptions {
            scenario: Some(scen.clone()),
            csv: Some(out.clone()),
            every,
            ..JobOptions::default()
        };
        run_checked(&o).unwrap();
        let text = std::fs::read_to_string(&out).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(&header[header.len() - JOB_COLUMNS.len()..], &JOB_COLUMNS);
        let t: Vec<f64> = lines.map(|l| l.split(',').next().unwrap().parse().unwrap()).collect();
        // No gap anywhere, the reset at 20 s included.
        let step = every as f64 * 1e-3;
        assert!(t.windows(2).all(|w| (w[1] - w[0] - step).abs() < 1e-6), "a gap in the rows");
        assert_eq!(t.len() as u64, 60_000 / every);
    }
}

#[test]
fn the_csv_cab_acc_is_the_vibration_model_and_seat_acc_the_servo() {
    let mut setup = CycleSetup::trainee_cycle();
    setup.max_time = 20.0;
    let mut rates = hil_tests::sitl::job::CmdRates::default();
    let mut max_diff = 0.0f64;
    let mut moved = false;
    cycle::run(&setup, |r| {
        rates.push(r.snap().cylinder.cmd);
        let row = hil_tests::sitl::job::csv_row(r, &rates);
        let n = row.len();
        assert_eq!(row[n - 1], f64::from(r.c.vibration().acc()));
        assert_eq!(row[n - 2], f64::from(r.hw.servo.acceleration()));
        moved |= row[n - 1] != 0.0;
        max_diff = max_diff.max((row[n - 1] - row[n - 2]).abs());
    })
    .unwrap();
    // The cab vibrates while the trolley moves; the seat renders it washed out, not equal.
    assert!(moved && max_diff > 0.0);
}

#[test]
fn a_bus_delay_backs_up_the_cab_queue_until_it_drops() {
    let text = "max_time = 5.0\n[[lever]]\nt = 0.0\n[[lever]]\nt = 5.0\n[[event]]\nt = 2.0\nbus = { delay_us = 200000 }\n";
    let setup = scenario::parse(Path::new("inline.toml"), text).unwrap();
    let (rig, _) = run(&setup);
    // Three mailboxes held 200 ms each cannot carry 80 frames a second.
    let link = rig.snap().counters.link;
    assert!(link.tx_dropped > 100, "{link:?}");
    // Every status waits longer than its cycle: each is replaced by the next (none older
    // than a cycle is sent), so the host hears no status and its heartbeat's echo goes
    // stale: the cab counts the host lost and stops.
    assert!(link.tx_superseded > 250, "{link:?}");
    assert!(rig.hw.bus.stats().cab_tx_withdrawn > 250);
    let last = rig.host.report.status.expect("statuses before the delay").state_seq;
    assert!(last < 200 + 2, "a status of cycle {last} arrived, older than its cycle");
    assert!(!rig.snap().host_ok && rig.snap().counters.link.rx_stale_echo > 0);
}

#[test]
fn after_a_bus_off_the_first_status_the_host_gets_is_the_current_one() {
    // 200 ms off the bus: the mailboxes and the queue hold frames of cycles long gone.
    let text = "max_time = 2.0\n[[lever]]\nt = 0.0\n[[lever]]\nt = 2.0\n\
                [[event]]\nt = 1.0\nbus = { bus_off = true }\n[[event]]\nt = 1.2\nbus = {}\n";
    let setup = scenario::parse(Path::new("inline.toml"), text).unwrap();
    let mut before = None;
    let mut first = None;
    let (rig, _) = cycle::run(&setup, |r| {
        let h = &r.host.report;
        if r.time() < 1.2 {
            before = Some(h.status_frames);
        } else if first.is_none() && Some(h.status_frames) > before {
            let got = h.status.map(|s| s.state_seq);
            first = Some((r.time(), got, r.c.link().seq()));
        }
    })
    .unwrap();
    let (t, got, next) = first.expect("the broadcast resumed");
    let got = got.unwrap();
    // The latest latched cycle is `next - 1`; one more may be on its way.
    let behind = next.wrapping_sub(1).wrapping_sub(got);
    assert!(behind <= 1, "first status after the bus-off at {t:.3} s is {behind} cycles old");
    let link = rig.snap().counters.link;
    assert!(link.tx_superseded > 0, "{link:?}");
    assert!(rig.hw.bus.stats().cab_tx_withdrawn > 0, "the stale mailbox frames were withdrawn");
    // Every frame is accounted for: delivered, dropped (superseded included) or still waiting.
    let b = rig.hw.bus.stats();
    let in_cab = (rig.c.link().queued() + rig.hw.bus.cab_pending()) as u64;
    assert_eq!(u64::from(link.tx_queued), b.to_host + b.lost_to_host + u64::from(link.tx_dropped) + in_cab);
}
