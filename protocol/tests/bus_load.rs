//! Worst-case bus load from the DBC's DLCs and GenMsgCycleTime, with bit stuffing.

use protocol::{Frame, BITRATE, MESSAGES};

/// Worst-case length of a classic standard-ID data frame with `n` data bytes, including
/// stuff bits and the 3-bit interframe space (Davis, Burns, Bril, Lukkien 2007):
/// 34 stuffable header/CRC bits + 8n data bits can need one stuff bit per 4 after the first.
fn worst_case_bits(n: u32) -> u32 {
    let g = 34;
    g + 8 * n + 13 + (g + 8 * n - 1) / 4
}

/// Exact on-wire bits of one frame: SOF..CRC is stuffed, then fixed-form fields and IFS.
fn exact_bits(f: &Frame) -> u32 {
    let mut bits = vec![false]; // SOF
    bits.extend((0..11).rev().map(|i| f.id >> i & 1 == 1));
    bits.extend([false, false, false]); // RTR, IDE, r0
    bits.extend((0..4).rev().map(|i| f.len >> i & 1 == 1));
    for b in f.payload() {
        bits.extend((0..8).rev().map(|i| b >> i & 1 == 1));
    }
    let mut crc: u16 = 0;
    for &b in &bits {
        let fb = (crc >> 14 & 1 == 1) ^ b;
        crc = (crc << 1) & 0x7FFF;
        if fb {
            crc ^= 0x4599;
        }
    }
    bits.extend((0..15).rev().map(|i| crc >> i & 1 == 1));
    let (mut stuff, mut run, mut last) = (0, 0, None);
    for b in bits.iter().copied() {
        if Some(b) == last {
            run += 1;
        } else {
            run = 1;
            last = Some(b);
        }
        if run == 5 {
            stuff += 1;
            last = Some(!b); // the stuff bit starts a new run
            run = 1;
        }
    }
    bits.len() as u32 + stuff + 1 + 2 + 7 + 3 // CRC delim, ACK, EOF, IFS
}

#[test]
fn exact_frames_never_exceed_the_worst_case_bound() {
    assert_eq!(worst_case_bits(8), 135);
    assert_eq!(worst_case_bits(0), 55);
    let mut x: u64 = 7;
    let mut worst_seen = [0u32; 9];
    for i in 0..50_000u32 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let len = (i % 9) as u8;
        // Mix random payloads with stuffing-heavy ones (long runs, alternating 0x0F patterns).
        let data = match i % 4 {
            0 => x.to_le_bytes(),
            1 => [0; 8],
            2 => [0x0F, 0x83, 0xE0, 0xF8, 0x3E, 0x0F, 0x83, 0xE0],
            _ => [0xFF; 8],
        };
        let f = Frame { id: (x >> 40) as u16 & 0x7FF, len, data };
        let e = exact_bits(&f);
        // The library's count (the emulated bus's frame time) agrees with this reference.
        assert_eq!(protocol::frame_bits(&f), e, "{f:?}");
        assert!(e <= worst_case_bits(len as u32), "{f:?}: {e} bits");
        worst_seen[len as usize] = worst_seen[len as usize].max(e);
    }
    // The bound is not vacuous: stuffing-heavy frames get within a few bits of it.
    assert!(worst_seen[8] >= 125, "worst 8-byte frame seen {}", worst_seen[8]);
}

#[test]
fn the_frame_length_agrees_with_the_bit_by_bit_count_for_every_id_and_length() {
    // The library counts a byte at a time; every ID bit, DLC and the all-0/all-1 runs that
    // stuff most, against the reference above.
    for id in 0..=0x7FF_u16 {
        for len in 0..=8u8 {
            for data in [[0; 8], [0xFF; 8], [0x0F, 0x83, 0xE0, 0xF8, 0x3E, 0x0F, 0x83, 0xE0], [0xA5; 8]] {
                let f = Frame { id, len, data };
                assert_eq!(protocol::frame_bits(&f), exact_bits(&f), "{f:?}");
            }
        }
    }
}

#[test]
fn worst_case_bus_load_at_most_30_percent() {
    let mut bits_per_s = 0.0;
    for m in MESSAGES.iter() {
        let rate = 1000.0 / m.period_ms as f64;
        bits_per_s += worst_case_bits(m.len as u32) as f64 * rate;
    }
    let load = bits_per_s / BITRATE as f64;
    println!(
        "worst-case bus load: {:.2} % of {} kbit/s ({:.0} bit/s, {} messages)",
        load * 100.0,
        BITRATE / 1000,
        bits_per_s,
        MESSAGES.len()
    );
    assert!(load > 0.05, "implausibly low: periods not read?");
    assert!(load <= 0.30, "bus load {:.1} % > 30 %", load * 100.0);
}
