//! CRC-8 SAE J1850 and the rolling counter of host -> cab frames.

use protocol::*;

#[test]
fn crc8_j1850_check_values() {
    assert_eq!(crc8_j1850(b"123456789"), 0x4B);
    // AUTOSAR SWS CRC Library, CRC8 (SAE J1850) test table.
    assert_eq!(crc8_j1850(&[0x00, 0x00, 0x00, 0x00]), 0x59);
    assert_eq!(crc8_j1850(&[0xF2, 0x01, 0x83]), 0x37);
    assert_eq!(crc8_j1850(&[0x0F, 0xAA, 0x00, 0x55]), 0x79);
    assert_eq!(crc8_j1850(&[0x00, 0xFF, 0x55, 0x11]), 0xB8);
    assert_eq!(crc8_j1850(&[0x33, 0x22, 0x55, 0xAA, 0xBB, 0xCC, 0xDD, 0xEE, 0xFF]), 0xCB);
    assert_eq!(crc8_j1850(&[0x92, 0x6B, 0x55]), 0x8C);
    assert_eq!(crc8_j1850(&[0xFF, 0xFF, 0xFF, 0xFF]), 0x74);
}

fn cmd(wind: f32) -> InstructorCmd {
    InstructorCmd { wind_mean: wind, wind_dir: 1.0, gust: 0.2, freeze: true, ..Default::default() }
}

#[test]
fn seal_fills_counter_and_crc_over_id_and_payload() {
    let mut f = cmd(12.5).encode();
    seal(&mut f, 0x1B); // only the low nibble is used
    assert_eq!(frame_counter(&f), 0xB);
    let mut expect = vec![0x20, 0x00];
    expect.extend_from_slice(&f.data[1..8]);
    assert_eq!(f.data[0], crc8_j1850(&expect));
    let d = InstructorCmd::decode(&f).unwrap();
    assert_eq!((d.counter, d.crc), (0xB, f.data[0]));
    assert!(d.freeze && (d.wind_mean - 12.5).abs() < 0.05);
    // Same payload under another ID gives another CRC (masquerade protection).
    let mut other = f;
    other.id = 0x021;
    assert_ne!(frame_crc(&other), f.data[0]);
}

#[test]
fn rx_guard_accepts_a_clean_sequence_across_wrap() {
    let mut tx = TxCounter::new();
    let mut rx = RxGuard::for_msg::<HostHeartbeat>();
    for _ in 0..40 {
        let f = tx.encode(&HostHeartbeat { state: HostState::Ok, ..Default::default() });
        assert_eq!(rx.check(&f), Ok(()));
    }
    assert_eq!(rx.stats.ok, 40);
    assert_eq!(rx.stats.rejected(), 0);
}

#[test]
fn rx_guard_rejects_and_counts_each_fault() {
    let mut tx = TxCounter::new();
    let mut rx = RxGuard::for_msg::<InstructorCmd>();
    let f0 = tx.encode(&cmd(1.0));
    assert_eq!(rx.check(&f0), Ok(()));
    // Repeated counter (e.g. a stuck sender re-sending the same frame).
    assert_eq!(rx.check(&f0), Err(RxError::RepeatedCounter));
    // Bad CRC: every single-bit flip in the payload is caught.
    let good = tx.encode(&cmd(2.0));
    for byte in 0..8 {
        for bit in 0..8 {
            let mut bad = good;
            bad.data[byte] ^= 1 << bit;
            assert_eq!(rx.check(&bad), Err(RxError::BadCrc), "byte {byte} bit {bit}");
        }
    }
    assert_eq!(rx.check(&good), Ok(()));
    // Truncated and wrong-ID frames.
    let mut short = tx.encode(&cmd(3.0));
    short.len = 7;
    assert_eq!(rx.check(&short), Err(RxError::WrongLength));
    let hb = TxCounter::new().encode(&HostHeartbeat::default());
    assert_eq!(rx.check(&hb), Err(RxError::WrongId));
    // Skipped counters: two frames lost (the truncated one never counted), then resync.
    let _lost = tx.encode(&cmd(4.0));
    let f = tx.encode(&cmd(5.0));
    assert_eq!(rx.check(&f), Err(RxError::SkippedCounter { missed: 2 }));
    assert_eq!(rx.check(&tx.encode(&cmd(6.0))), Ok(()));
    let s = rx.stats;
    assert_eq!((s.ok, s.repeated, s.bad_crc, s.wrong_length, s.wrong_id, s.skipped), (3, 1, 64, 1, 1, 1));
    // After resync any counter is accepted once.
    rx.resync();
    assert_eq!(rx.check(&f0), Ok(()));
}
