//! Round trips, saturation, NaN, resolution and robustness of the generated frames.

use protocol::*;

/// Small deterministic PRNG so failures reproduce.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn range(&mut self, lo: i64, hi: i64) -> i64 {
        lo + (self.next() % ((hi - lo + 1) as u64)) as i64
    }
}

fn raw_range(s: &SignalInfo) -> (i64, i64) {
    let (blo, bhi) = if s.signed {
        (-(1i64 << (s.size - 1)), (1i64 << (s.size - 1)) - 1)
    } else {
        (0, (1i64 << s.size) - 1)
    };
    let lo = ((s.min - s.offset) / s.factor - 1e-6).ceil() as i64;
    let hi = ((s.max - s.offset) / s.factor + 1e-6).floor() as i64;
    (lo.max(blo), hi.min(bhi))
}

fn put(data: &mut [u8; 8], s: &SignalInfo, raw: i64) {
    let mask = (1u64 << s.size) - 1;
    let mut w = u64::from_le_bytes(*data);
    w |= ((raw as u64) & mask) << s.start;
    *data = w.to_le_bytes();
}

/// Random in-range raw values for every signal (layouts read from the DBC tables).
fn random_frame(m: &MessageInfo, rng: &mut Rng) -> Frame {
    let mut data = [0u8; 8];
    for s in m.signals {
        let (lo, mut hi) = raw_range(s);
        if s.name == "CtrlMode" {
            hi = 5; // value table
        } else if s.name == "HostState" {
            hi = 2;
        }
        put(&mut data, s, rng.range(lo, hi));
    }
    Frame { id: m.id, len: m.len, data }
}

#[test]
fn every_message_round_trips_bit_exact() {
    let mut rng = Rng(0x1234_5678_9abc_def1);
    for m in MESSAGES.iter() {
        for _ in 0..2000 {
            let f = random_frame(m, &mut rng);
            let msg = decode_any(&f).unwrap_or_else(|e| panic!("{}: {e}", m.name));
            assert_eq!(msg.name(), m.name);
            let (back, clamped) = msg.encode_checked();
            assert_eq!(back, f, "{}: raw -> physical -> raw must be exact", m.name);
            assert!(!clamped.any(), "{}: in-range values reported clamped", m.name);
        }
    }
}

#[test]
fn physical_values_survive_within_half_a_step() {
    let s = SwingState { phi: 0.12345, phid: -0.4321, theta: -1.5, thetad: 1.0, cycle: 7 };
    let d = SwingState::decode(&s.encode()).unwrap();
    // Half a resolution step (from the DBC) plus f32 rounding.
    let tol = |info: &SignalInfo| info.factor as f32 * 0.5 + 1e-6;
    let sig = &SwingState::SIGNALS;
    assert!((d.phi - s.phi).abs() <= tol(&sig[0]));
    assert!((d.phid - s.phid).abs() <= tol(&sig[1]));
    assert!((d.theta - s.theta).abs() <= tol(&sig[2]));
    assert!((d.thetad - s.thetad).abs() <= tol(&sig[3]));
    assert_eq!(d.cycle, 7);

    let h =
        HoistState { l: 23.4567, ld: -1.0005, tension: 412_345.0, brake_open: true, slack: false, cycle: 15 };
    let d = HoistState::decode(&h.encode()).unwrap();
    assert!((d.l - 23.4567).abs() <= 0.0005 + 1e-5);
    assert!((d.tension - 412_300.0).abs() < 1.0, "tension in 100 N steps: {}", d.tension);
    assert!(d.brake_open && !d.slack);
}

#[test]
fn known_bytes_match_the_dbc_layout() {
    // TrolleyX = 1.000 m -> raw 1000 = 0x3E8 at bit 0; TrolleyXd = -0.001 -> 0xFFFF at bit 20.
    let f = TrolleyState { x: 1.0, xd: -0.001, xd_ref: 0.0, brake_open: true, cycle: 0xA }.encode();
    assert_eq!(f.id, 0x100);
    assert_eq!(f.len, 8);
    assert_eq!(f.data, [0xE8, 0x03, 0xF0, 0xFF, 0x0F, 0x00, 0x10, 0xA0]);
}

#[test]
fn out_of_range_saturates_and_reports() {
    let (f, c) =
        TrolleyState { x: 1.0e6, xd: -1.0e6, xd_ref: f32::INFINITY, ..Default::default() }.encode_checked();
    assert_eq!(c.0, 0b111);
    let d = TrolleyState::decode(&f).unwrap();
    assert!((d.x - 524.287).abs() < 1e-3);
    assert!((d.xd + 32.767).abs() < 1e-3);
    assert!((d.xd_ref - 32.767).abs() < 1e-3);

    // The DBC range [-1|1] is tighter than the 12-bit field: it is the one that counts.
    let (f, c) = LeverEcho { hoist: 1.5, trolley: -7.0, gantry: 0.5, ..Default::default() }.encode_checked();
    assert_eq!(c.count(), 2);
    let d = LeverEcho::decode(&f).unwrap();
    assert_eq!((d.hoist, d.trolley), (1.0, -1.0));
    assert!((d.gantry - 0.5).abs() < 1e-6);

    // Integer fields saturate at the DBC max instead of wrapping into neighbours.
    let (f, c) = InstructorCmd { fault_inject: 0xFFFF, scenario: 3, ..Default::default() }.encode_checked();
    assert!(c.any());
    let d = InstructorCmd::decode(&f).unwrap();
    assert_eq!((d.fault_inject, d.scenario), (0x0FFF, 3));
    // Unsigned physical ranges: negative -> 0.
    let (f, c) = HoistState { l: -3.0, tension: -100.0, ..Default::default() }.encode_checked();
    assert_eq!(c.count(), 2);
    let d = HoistState::decode(&f).unwrap();
    assert_eq!((d.l, d.tension), (0.0, 0.0));
}

#[test]
fn nan_encodes_as_neutral_and_is_reported() {
    let (f, c) = SwingState { phi: f32::NAN, phid: 0.5, ..Default::default() }.encode_checked();
    assert_eq!(c.0, 0b1);
    let d = SwingState::decode(&f).unwrap();
    assert_eq!(d.phi, 0.0);
    assert!((d.phid - 0.5).abs() < 1e-4);
    let (f, c) = InstructorCmd { wind_mean: f32::NAN, ..Default::default() }.encode_checked();
    assert!(c.any());
    assert_eq!(InstructorCmd::decode(&f).unwrap().wind_mean, 0.0);
}

#[test]
fn resolutions_meet_the_requirements() {
    // positions 1 mm, angles 1e-4 rad, speeds 1 mm/s, tension 100 N.
    let motion = ["TrolleyState", "GantryState", "HoistState", "SwingState", "PayloadPos"];
    let mut checked = 0;
    for m in MESSAGES.iter().filter(|m| motion.contains(&m.name)) {
        for s in m.signals {
            let limit = match s.unit {
                "m" | "m/s" => 0.001,
                "rad" => 1e-4,
                "N" => 100.0,
                _ => continue,
            };
            assert!(s.factor <= limit * (1.0 + 1e-9), "{}: factor {} > {limit}", s.name, s.factor);
            checked += 1;
        }
    }
    assert!(checked >= 14, "only {checked} signals checked");
}

#[test]
fn decoders_never_panic_and_check_length_and_id() {
    let mut rng = Rng(99);
    for _ in 0..200_000 {
        let v = rng.next();
        let id = if v & 1 == 0 { MESSAGES[(v >> 8) as usize % MESSAGES.len()].id } else { (v >> 16) as u16 };
        let len = (rng.next() % 12) as u8; // also > 8: fields are public
        let f = Frame { id, len, data: rng.next().to_le_bytes() };
        match (decode_any(&f), message_info(id)) {
            (Err(DecodeError::UnknownId(x)), None) => assert_eq!(x, id),
            (Err(DecodeError::WrongLength { expected, got, .. }), Some(m)) => {
                assert_eq!((expected, got), (m.len, len));
            }
            (Ok(msg), Some(m)) => {
                assert_eq!(len, m.len);
                let _ = msg.encode();
            }
            (Err(DecodeError::InvalidValue { .. }), Some(m)) => assert_eq!(len, m.len),
            (r, m) => panic!("unexpected {r:?} for id {id:#x} ({:?})", m.map(|m| m.name)),
        }
        let _ = embedded_can::Frame::data(&f);
        let _ = embedded_can::Frame::id(&f);
    }
    // Typed decode of another message's frame.
    let f = HostHeartbeat::default().encode();
    assert_eq!(SwingState::decode(&f), Err(DecodeError::WrongId { expected: 0x103, got: 0x010 }));
    // Undefined enum value.
    let mut f = CtrlStatus::default().encode();
    f.data[0] = 0x0F;
    assert!(matches!(CtrlStatus::decode(&f), Err(DecodeError::InvalidValue { signal: "CtrlMode", .. })));
}

#[test]
fn embedded_can_frame_impl() {
    use embedded_can::{ExtendedId, Frame as _, Id, StandardId};
    let f = Frame::new(StandardId::new(0x123).unwrap(), &[1, 2, 3]).unwrap();
    assert_eq!((f.id, f.len, f.data), (0x123, 3, [1, 2, 3, 0, 0, 0, 0, 0]));
    assert_eq!(f.id(), Id::Standard(StandardId::new(0x123).unwrap()));
    assert_eq!(f.data(), &[1, 2, 3]);
    assert!(Frame::new(ExtendedId::new(0x123).unwrap(), &[]).is_none());
    assert!(Frame::new(StandardId::ZERO, &[0; 9]).is_none());
    assert!(Frame::new_remote(StandardId::ZERO, 1).is_none());
    assert_eq!(Frame::from_can(&f), Some(f));
}

#[test]
fn periods_and_ids_come_from_the_dbc() {
    assert_eq!(BITRATE, 500_000);
    assert_eq!(SwingState::PERIOD_MS, 10);
    assert_eq!(HostHeartbeat::PERIOD_MS, 100);
    const { assert!(HostHeartbeat::E2E && InstructorCmd::E2E && !SwingState::E2E) };
    let mut ids: Vec<u16> = MESSAGES.iter().map(|m| m.id).collect();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), MESSAGES.len(), "IDs unique");
    // Host -> cab frames outrank every cab frame on arbitration.
    let max_host = MESSAGES.iter().filter(|m| m.from_host).map(|m| m.id).max().unwrap();
    let min_cab = MESSAGES.iter().filter(|m| !m.from_host).map(|m| m.id).min().unwrap();
    assert!(max_host < min_cab);
    // Every host -> cab frame is protected.
    assert!(MESSAGES.iter().filter(|m| m.from_host).all(|m| m.e2e));
}

/// Every frame that carries the assists has one bit set of them, whose DBC bit names are
/// [`ASSIST_NAMES`] in their order (a name without its dash and capitals is the bit's name
/// in lower case), at the same width, and the set converts to and from those bits.
#[test]
fn assist_names_are_the_bits_of_the_assist_set_of_every_frame_that_carries_it() {
    let bare = |s: &str| s.replace('-', "").to_lowercase();
    let want: Vec<String> = ASSIST_NAMES.iter().map(|a| bare(a)).collect();
    let mut widths = Vec::new();
    for (signals, name) in [
        (InstructorCmd::SIGNALS, "InstructorAssists"),
        (CtrlStatus::SIGNALS, "CtrlAssists"),
        (MoveScore::SIGNALS, "MoveAssists"),
    ] {
        let sets: Vec<&SignalInfo> = signals.iter().filter(|s| !s.bits.is_empty()).collect();
        assert_eq!(sets.iter().map(|s| s.name).collect::<Vec<_>>(), [name], "one assist set");
        let found: Vec<String> = sets[0].bits.iter().map(|b| b.to_lowercase()).collect();
        assert_eq!(found, want, "{name}");
        assert!(usize::from(sets[0].size) > ASSIST_NAMES.len(), "{name} has spare bits");
        widths.push(sets[0].size);
    }
    assert!(widths.iter().all(|w| *w == widths[0]), "{widths:?}");
    for k in 0..ASSIST_NAMES.len() {
        let mut flags = [false; 3];
        flags[k] = true;
        assert_eq!(assist_bits(flags), 1 << k, "{}", ASSIST_NAMES[k]);
        assert_eq!(assist_flags(1 << k), flags);
    }
    assert_eq!(assist_flags(assist_bits([true, false, true])), [true, false, true]);
    assert_eq!(assist_index("soft-landing"), Some(2));
    assert_eq!(assist_index("softlanding"), None);
}

/// A spare bit of an assist set is a malformed frame: decode rejects it (so the cab counts the
/// command rejected and the host drops the frame), and encode never sends one.
#[test]
fn a_spare_assist_bit_is_rejected_on_decode_and_cleared_on_encode() {
    fn check<M: CanMessage + Copy>(msg: M, set: fn(&mut M, u8), get: fn(&M) -> u8) {
        let info = M::SIGNALS.iter().find(|s| !s.bits.is_empty()).unwrap();
        let named = (1u8 << info.bits.len()) - 1;
        let mut m = msg;
        set(&mut m, named);
        let (f, c) = m.encode_checked();
        assert!(!c.any(), "{}: the named bits are in range", M::NAME);
        assert_eq!(get(&M::decode(&f).unwrap()), named);
        for spare in info.bits.len()..usize::from(info.size) {
            // The frame with the spare bit set on the wire.
            let mut bad = f;
            bad.data = (u64::from_le_bytes(f.data) | 1 << (usize::from(info.start) + spare)).to_le_bytes();
            assert_eq!(
                M::decode(&bad).err(),
                Some(DecodeError::InvalidValue { id: M::ID, signal: info.name }),
                "{} spare bit {spare}",
                M::NAME
            );
            let mut m = msg;
            set(&mut m, named | 1 << spare);
            let (f, c) = m.encode_checked();
            assert!(c.any(), "{} spare bit {spare} reported", M::NAME);
            assert_eq!(get(&M::decode(&f).unwrap()), named, "{} spare bit {spare} cleared", M::NAME);
        }
    }
    check(
        InstructorCmd { wind_mean: 50.0, fault_inject: inject::ALL, ..Default::default() },
        |m, v| m.assists = v,
        |m| m.assists,
    );
    check(
        CtrlStatus { faults: 0x3FF, state_seq: 0xFFFF, ..Default::default() },
        |m, v| m.assists = v,
        |m| m.assists,
    );
    check(
        MoveScore { cycle_time: 655.35, hard_landing: true, ..Default::default() },
        |m, v| m.assists = v,
        |m| m.assists,
    );
}
