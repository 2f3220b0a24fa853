//! Property tests over arbitrary and mutated input: the candump line parser, the log reader,
//! frame decode through the mirror (with its E2E guards) and the decode table. None may
//! panic; every rejected line or frame is reported at a place that exists in the input.
//! About 4 000 cases in all, well under a second in the optimised test profile.

use host_bridge::bridge::{Mirror, VisualState, RANGE_SOURCES};
use host_bridge::candump::{format_line, parse_line, read_log, LogEntry, MAX_LINE};
use host_bridge::table::{decode_log, frame_problems};
use proptest::prelude::*;
use protocol::*;

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig { cases, failure_persistence: None, ..ProptestConfig::default() }
}

/// Characters that matter to the parser, and any others.
fn interesting_char() -> impl Strategy<Value = char> {
    prop_oneof![
        3 => prop::sample::select(vec![
            '(', ')', '#', ' ', '\t', '.', 'e', 'E', '-', '+', 'R', 'r', '0', '7', 'F', 'f', 'G', 'x', '\r', 'ü',
            '\u{0}', '\u{a0}',
        ]),
        1 => any::<char>(),
    ]
    .prop_map(|c| if c == '\n' { ' ' } else { c })
}

fn known_or_any_id() -> impl Strategy<Value = u16> {
    let ids: Vec<u16> = MESSAGES.iter().map(|m| m.id).collect();
    prop_oneof![3 => prop::sample::select(ids), 1 => 0u16..=0x7FF]
}

/// A frame that is often right for its ID (so decode gets past the length check).
fn frame() -> impl Strategy<Value = Frame> {
    (known_or_any_id(), any::<bool>(), 0u8..=12, any::<[u8; 8]>()).prop_map(|(id, exact, len, data)| {
        let len = if exact { message_info(id).map_or(len, |m| m.len) } else { len };
        Frame { id, len, data }
    })
}

fn valid_line() -> impl Strategy<Value = String> {
    (0u64..2_000_000_000_000_000, "[a-z][a-z0-9]{0,14}", 0u16..=0x7FF, 0u8..=8, any::<[u8; 8]>()).prop_map(
        |(us, iface, id, len, mut data)| {
            data[usize::from(len)..].fill(0);
            format_line(us as f64 * 1e-6, &iface, &Frame { id, len, data })
        },
    )
}

/// Delete, insert, replace, truncate or duplicate, at positions taken modulo the length.
fn mutate(line: &str, ops: &[(u8, usize, char)]) -> String {
    let mut c: Vec<char> = line.chars().collect();
    for &(op, pos, ch) in ops {
        let i = pos % (c.len() + 1);
        match op % 5 {
            0 if i < c.len() => {
                c.remove(i);
            }
            1 => c.insert(i, ch),
            2 if i < c.len() => c[i] = ch,
            3 => c.truncate(i),
            4 => {
                let end = (i + 1 + pos % 7).min(c.len());
                let seg: Vec<char> = c[i..end].to_vec();
                c.splice(end..end, seg);
            }
            _ => {}
        }
    }
    c.into_iter().collect()
}

fn mutated_line() -> impl Strategy<Value = String> {
    (valid_line(), prop::collection::vec((any::<u8>(), any::<usize>(), interesting_char()), 1..4))
        .prop_map(|(l, ops)| mutate(&l, &ops))
}

fn check_parse(line: &str) -> Result<(), TestCaseError> {
    let chars = line.trim_end_matches(['\r', '\n']).chars().count();
    match parse_line(line) {
        Ok(e) => {
            // What parses formats back to a line that parses to the same entry.
            let again = parse_line(&format_line(e.time, &e.iface, &e.frame))
                .map_err(|p| TestCaseError::fail(format!("re-formatted {line:?} does not parse: {p}")))?;
            prop_assert_eq!(again.frame, e.frame);
            prop_assert!(e.frame.len <= 8 && e.frame.id <= 0x7FF);
            prop_assert!((1..=chars).contains(&e.frame_col));
        }
        Err(p) => {
            prop_assert!(p.col >= 1 && p.col <= chars + 1, "column {} of {chars} in {line:?}", p.col);
            prop_assert!(!p.msg.is_empty());
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(config(1000))]

    #[test]
    fn parse_line_never_panics_and_names_a_column_in_the_line(line in ".{0,80}") {
        check_parse(&line)?;
    }

    #[test]
    fn mutated_valid_lines_parse_or_are_rejected_at_a_column_in_the_line(line in mutated_line()) {
        check_parse(&line)?;
    }
}

proptest! {
    #![proptest_config(config(500))]

    #[test]
    fn valid_lines_round_trip(line in valid_line()) {
        let e = parse_line(&line).map_err(|p| TestCaseError::fail(format!("{line:?}: {p}")))?;
        prop_assert_eq!(format_line(e.time, &e.iface, &e.frame), line);
    }

    #[test]
    fn sealed_host_frames_with_one_bit_flipped_are_rejected(
        wind in 0.0f32..50.0, counter in 0u8..16, byte in 0usize..8, bit in 0u8..8, heartbeat in any::<bool>()
    ) {
        let mut tx = TxCounter::new();
        for _ in 0..counter {
            tx.seal(&mut Frame::default());
        }
        let good = if heartbeat {
            tx.encode(&HostHeartbeat::default())
        } else {
            tx.encode(&InstructorCmd { wind_mean: wind, ..Default::default() })
        };
        let mut m = Mirror::new();
        let mut bad = good;
        let byte = byte % usize::from(good.len);
        bad.data[byte] ^= 1 << bit;
        let (r, _) = m.on_frame(0.0, &bad);
        prop_assert!(
            matches!(r, Err(host_bridge::bridge::FrameIssue::E2e(_, RxError::BadCrc))),
            "bit {bit} of byte {byte}: {r:?}"
        );
        prop_assert!(m.on_frame(0.0, &good).0.is_ok(), "the intact frame is accepted");
        prop_assert_eq!(m.stats.bad_crc, 1);
    }
}

proptest! {
    #![proptest_config(config(300))]

    /// The mirror's E2E guard: in-sequence frames pass, a gap of k lost frames is reported as
    /// k missed, a repeat as repeated, and the sequence resumes after either.
    #[test]
    fn host_frame_counter_gaps_and_repeats_are_reported_exactly(steps in prop::collection::vec(0u8..16, 1..30)) {
        let mut tx = TxCounter::new();
        let mut m = Mirror::new();
        prop_assert!(m.on_frame(0.0, &tx.encode(&HostHeartbeat::default())).0.is_ok());
        let mut last = tx.encode(&HostHeartbeat::default());
        prop_assert!(m.on_frame(0.0, &last).0.is_ok());
        for &lost in &steps {
            let r = if lost == 15 {
                m.on_frame(0.0, &last).0 // the same frame again
            } else {
                for _ in 0..lost {
                    tx.encode(&HostHeartbeat::default());
                }
                last = tx.encode(&HostHeartbeat::default());
                m.on_frame(0.0, &last).0
            };
            let want = match lost {
                0 => None,
                15 => Some(RxError::RepeatedCounter),
                k => Some(RxError::SkippedCounter { missed: k }),
            };
            match (r, want) {
                (Ok(_), None) => {}
                (Err(host_bridge::bridge::FrameIssue::E2e(_, e)), Some(w)) => prop_assert_eq!(e, w),
                (r, w) => prop_assert!(false, "lost {lost}: got {r:?}, want {w:?}"),
            }
        }
        let bad = steps.iter().filter(|&&k| k != 0).count() as u64;
        prop_assert_eq!(m.stats.bad_counter, bad);
    }
}

/// The DBC range of `M`'s signal `field`, with half a resolution step of tolerance.
fn within<M: CanMessage>(field: &str, v: f32) -> bool {
    M::SIGNALS.iter().find(|s| s.field == field).is_some_and(|s| {
        let tol = s.factor / 2.0;
        (s.min - tol..=s.max + tol).contains(&f64::from(v))
    })
}

fn in_dbc_range(s: &VisualState) -> bool {
    within::<LeverEcho>("hoist", s.lever_hoist)
        && within::<LeverEcho>("trolley", s.lever_trolley)
        && within::<LeverEcho>("gantry", s.lever_gantry)
        && within::<SwingState>("phi", s.phi)
        && within::<SwingState>("phid", s.phid)
        && within::<SwingState>("theta", s.theta)
        && within::<SwingState>("thetad", s.thetad)
        && within::<HoistState>("l", s.hoist_l)
        && within::<TrolleyState>("x", s.trolley_x)
        && within::<CylinderState>("cmd", s.cyl_cmd)
        && within::<CylinderState>("pos", s.cyl_pos)
        && within::<CylinderState>("cue_acc", s.cue_acc)
}

proptest! {
    #![proptest_config(config(300))]

    #[test]
    fn mirror_counts_every_frame_and_sends_only_in_range_values(frames in prop::collection::vec(frame(), 0..60)) {
        let mut m = Mirror::new();
        for (i, f) in frames.iter().enumerate() {
            let (r, snap) = m.on_frame(i as f64 * 0.001, f);
            let entry = LogEntry { time: 0.0, iface: "can0".into(), frame: *f, frame_col: 12 };
            for p in frame_problems(i + 1, &entry, &r) {
                prop_assert!(p.line == i + 1 && (p.col == 12 || p.col == 16) && !p.msg.is_empty());
            }
            if let Some(s) = snap {
                prop_assert!(in_dbc_range(&s), "out-of-range value sent on: {s:?}");
                prop_assert_eq!(s.out_of_range >> RANGE_SOURCES.len(), 0);
                prop_assert_eq!(VisualState::from_bytes(&s.to_bytes()), Ok(s));
            }
        }
        let s = m.stats;
        prop_assert_eq!(s.frames, frames.len() as u64);
        prop_assert_eq!(
            s.frames,
            s.decoded + s.unknown_id + s.wrong_length + s.invalid_value + s.bad_crc + s.bad_counter
        );
    }

    #[test]
    fn read_log_never_panics_on_arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..2000)) {
        let lines = bytes.split(|&b| b == b'\n').count();
        let (entries, errors) = read_log(&bytes[..]);
        for e in &errors {
            prop_assert!(e.line >= 1 && e.line <= lines && e.col >= 1 && e.col <= MAX_LINE + 1, "{e:?}");
        }
        prop_assert!(entries.windows(2).all(|w| w[0].0 < w[1].0));
        prop_assert!(entries.len() + errors.len() <= lines + 1);
    }
}

proptest! {
    #![proptest_config(config(200))]

    /// Every non-blank line ends up decoded or as a problem at that line: nothing is dropped.
    #[test]
    fn every_line_is_decoded_or_reported_at_its_place(
        lines in prop::collection::vec(prop_oneof![valid_line(), mutated_line()], 1..40)
    ) {
        let text = lines.join("\n");
        let (entries, errors) = read_log(text.as_bytes());
        let d = decode_log(&entries, &errors);
        let mut m = Mirror::new();
        let decoded: Vec<usize> =
            entries.iter().filter(|(_, e)| m.on_frame(e.time, &e.frame).0.is_ok()).map(|(l, _)| *l).collect();
        for (i, l) in lines.iter().enumerate() {
            let n = i + 1;
            if l.trim().is_empty() {
                continue;
            }
            let reported = d.problems.iter().any(|p| p.line == n);
            prop_assert!(decoded.contains(&n) || reported, "line {n} {l:?} neither decoded nor reported");
        }
        for p in &d.problems {
            let len = lines.get(p.line - 1).map_or(0, |l| l.trim_end_matches('\r').chars().count());
            prop_assert!(p.col >= 1 && p.col <= len + 1, "{p:?} in {:?}", lines.get(p.line - 1));
        }
    }
}
