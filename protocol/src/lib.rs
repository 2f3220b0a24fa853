//! CAN frames of the crane-cab controller.
//!
//! `crane.dbc` (next to this crate's `Cargo.toml`) is the single source of truth: `build.rs`
//! parses it and generates one struct per message, with physical-unit fields (`f32` for scaled
//! signals, `bool`/`u8`/`u16`/`u32` for raw ones, an enum for value tables). No bit layout is
//! written by hand anywhere else.
//!
//! `no_std`, no alloc, and no panics on any input.
//!
//! # API
//! - [`Frame`]: a classic CAN data frame `{ id, len, data }`, implementing [`embedded_can::Frame`].
//! - [`CanMessage`]: implemented by every generated message; `encode()`, `encode_checked()`
//!   (reports which signals were clamped), `decode(&Frame)`, and the DBC facts as constants
//!   (`ID`, `LEN`, `PERIOD_MS` from `GenMsgCycleTime`, `E2E`, `SIGNALS`).
//! - [`Msg`] and [`decode_any`]: the enum over all messages.
//! - [`seal`], [`TxCounter`], [`RxGuard`]: rolling counter and CRC-8 of host → cab frames.
//! - [`MESSAGES`], [`BITRATE`]: the DBC's message table (used e.g. by the bus-load test).
//! - [`ASSIST_NAMES`], [`assist_index`], [`assist_bits`], [`assist_flags`]: the assists' names
//!   in the order of their bits in the `*Assists` fields, and the fields to and from flags.
//!
//! # Encoding rules
//! - Out-of-range physical values saturate to the DBC's `[min|max]` range, never wrap; the
//!   signal's bit is set in the returned [`Clamped`] mask.
//! - NaN encodes as the raw value nearest to physical 0 (the "neutral" value: no motion,
//!   centred lever, neutral cylinder) and is reported as clamped.
//! - Decoding checks ID and exact length. Raw values outside the DBC range are passed through
//!   (receivers decide); a raw enum value the DBC does not define is [`DecodeError::InvalidValue`].
//! - A bit set (a raw signal with the DBC attribute `BitNames`, e.g. the `*Assists` fields) has
//!   its named bits low and spare bits above them, which must be zero: encode clears a spare
//!   bit and reports it clamped; decode rejects a frame with one set as
//!   [`DecodeError::InvalidValue`], a malformed frame, so every receiver drops it.
//!
//! # Host → cab protection (`E2EProtected` frames)
//! Byte 0 is a CRC-8 SAE J1850 (poly 0x1D, init 0xFF, final XOR 0xFF) over the frame ID as
//! two little-endian bytes followed by data bytes `1..len` (the ID makes a frame that lands on
//! the wrong ID fail the check). The low nibble of byte 1 is a 4-bit counter that increments
//! by one per transmission. [`RxGuard`] rejects and counts wrong IDs, wrong lengths, bad CRCs,
//! repeated and skipped counters.
#![no_std]
#![deny(missing_docs)]
#![deny(clippy::indexing_slicing, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use embedded_can::{Id, StandardId};

/// Generated from `crane.dbc` by `build.rs`.
#[allow(
    clippy::unreadable_literal,
    clippy::excessive_precision,
    clippy::cast_lossless,
    clippy::too_many_lines,
    clippy::useless_conversion,
    clippy::unnecessary_cast
)]
mod generated {
    use super::*;
    include!(concat!(env!("OUT_DIR"), "/crane_gen.rs"));
}
pub use generated::*;

/// The assists by name: `ASSIST_NAMES[i]` is bit `i` of the assist set every frame that
/// carries one has (`InstructorAssists`, `CtrlAssists`, `MoveAssists`, whose `BitNames` are
/// these names in CamelCase); the one list the station, `send`, the scenarios and the records
/// name them by.
pub const ASSIST_NAMES: [&str; 3] = ["sway", "positioning", "soft-landing"];

/// Where `name` is in [`ASSIST_NAMES`]; `None` for a name that is not an assist's.
pub fn assist_index(name: &str) -> Option<usize> {
    ASSIST_NAMES.iter().position(|n| *n == name)
}

/// The assist-set field of the flags in [`ASSIST_NAMES`] order (spare bits zero).
pub const fn assist_bits(flags: [bool; 3]) -> u8 {
    let [a, b, c] = flags;
    (a as u8) | (b as u8) << 1 | (c as u8) << 2
}

/// The flags of an assist-set field in [`ASSIST_NAMES`] order (a decoded field has no spare
/// bit set: decoding rejects those).
pub const fn assist_flags(bits: u8) -> [bool; 3] {
    [bits & 1 != 0, bits & 2 != 0, bits & 4 != 0]
}

/// A classic CAN data frame with an 11-bit identifier.
///
/// Fields are public for cheap construction; [`embedded_can::Frame`] accessors clamp
/// `len` to 8 and mask the ID, so an out-of-range value can never cause a panic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Frame {
    /// 11-bit standard identifier.
    pub id: u16,
    /// Data length code, 0..=8.
    pub len: u8,
    /// Payload; bytes at and after `len` are zero in frames made by this crate.
    pub data: [u8; 8],
}

impl Frame {
    /// The payload as a slice of `len` bytes (at most 8).
    pub fn payload(&self) -> &[u8] {
        let n = usize::from(self.len.min(8));
        self.data.get(..n).unwrap_or(&[])
    }

    /// Converts any `embedded_can` frame; `None` for extended-ID or remote frames.
    pub fn from_can<F: embedded_can::Frame>(f: &F) -> Option<Self> {
        if f.is_remote_frame() {
            return None;
        }
        <Self as embedded_can::Frame>::new(f.id(), f.data())
    }
}

impl embedded_can::Frame for Frame {
    fn new(id: impl Into<Id>, data: &[u8]) -> Option<Self> {
        let Id::Standard(sid) = id.into() else {
            return None;
        };
        if data.len() > 8 {
            return None;
        }
        let mut d = [0u8; 8];
        for (dst, src) in d.iter_mut().zip(data) {
            *dst = *src;
        }
        Some(Self { id: sid.as_raw(), len: data.len() as u8, data: d })
    }

    /// Remote frames are not used on this bus.
    fn new_remote(_id: impl Into<Id>, _dlc: usize) -> Option<Self> {
        None
    }

    fn is_extended(&self) -> bool {
        false
    }

    fn is_remote_frame(&self) -> bool {
        false
    }

    fn id(&self) -> Id {
        Id::Standard(StandardId::new(self.id & 0x7FF).unwrap_or(StandardId::ZERO))
    }

    fn dlc(&self) -> usize {
        usize::from(self.len.min(8))
    }

    fn data(&self) -> &[u8] {
        self.payload()
    }
}

/// Why a frame could not be decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DecodeError {
    /// No message with this ID in the DBC.
    UnknownId(u16),
    /// The frame's ID is not the one of the message type asked for.
    WrongId {
        /// ID of the message type.
        expected: u16,
        /// ID of the frame.
        got: u16,
    },
    /// The frame's length differs from the DBC's DLC (truncated or padded frame).
    WrongLength {
        /// Frame ID.
        id: u16,
        /// DLC from the DBC.
        expected: u8,
        /// Length of the frame.
        got: u8,
    },
    /// A raw value the DBC's value table does not define.
    InvalidValue {
        /// Frame ID.
        id: u16,
        /// DBC signal name.
        signal: &'static str,
    },
}

impl core::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::UnknownId(id) => write!(f, "unknown CAN ID 0x{id:03X}"),
            Self::WrongId { expected, got } => {
                write!(f, "frame ID 0x{got:03X} is not 0x{expected:03X}")
            }
            Self::WrongLength { id, expected, got } => {
                write!(f, "ID 0x{id:03X}: length {got}, DBC says {expected}")
            }
            Self::InvalidValue { id, signal } => {
                write!(f, "ID 0x{id:03X}: {signal} has a value the DBC does not define")
            }
        }
    }
}

/// Layout of one signal, straight from the DBC.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignalInfo {
    /// DBC signal name.
    pub name: &'static str,
    /// Rust field name in the generated struct.
    pub field: &'static str,
    /// Start bit (little-endian numbering).
    pub start: u8,
    /// Size in bits.
    pub size: u8,
    /// Two's-complement raw value.
    pub signed: bool,
    /// Physical = raw * factor + offset.
    pub factor: f64,
    /// Physical = raw * factor + offset.
    pub offset: f64,
    /// Physical minimum (encode saturates here).
    pub min: f64,
    /// Physical maximum (encode saturates here).
    pub max: f64,
    /// Unit string.
    pub unit: &'static str,
    /// A bit set's bit names, bit 0 first (DBC attribute `BitNames`); empty for other
    /// signals. The bits above them are spare: encode clears them, decode rejects them.
    pub bits: &'static [&'static str],
}

/// Facts about one message, straight from the DBC.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MessageInfo {
    /// DBC message name.
    pub name: &'static str,
    /// 11-bit ID.
    pub id: u16,
    /// DLC.
    pub len: u8,
    /// Send period (`GenMsgCycleTime`; for event frames their minimum interval).
    pub period_ms: u32,
    /// Carries counter and CRC.
    pub e2e: bool,
    /// Sent by the host (else by the cab).
    pub from_host: bool,
    /// Signal layouts.
    pub signals: &'static [SignalInfo],
}

/// A decoded signal value for generic display.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SignalValue {
    /// Scaled physical value.
    Float(f32),
    /// Raw unsigned integer.
    Uint(u32),
    /// One-bit flag.
    Bool(bool),
    /// Value-table entry.
    Enum {
        /// Raw value.
        raw: u8,
        /// DBC name of the value.
        name: &'static str,
    },
}

impl SignalValue {
    /// Numeric value (enum: raw value, bool: 0/1).
    pub fn as_f64(self) -> f64 {
        match self {
            Self::Float(v) => f64::from(v),
            Self::Uint(v) => f64::from(v),
            Self::Bool(b) => f64::from(u8::from(b)),
            Self::Enum { raw, .. } => f64::from(raw),
        }
    }
}

/// Bit mask of the signals (bit i = i-th signal in DBC order) that were clamped on encode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Clamped(pub u32);

impl Clamped {
    /// At least one signal was out of range or NaN.
    pub fn any(self) -> bool {
        self.0 != 0
    }
    /// Number of clamped signals.
    pub fn count(self) -> u32 {
        self.0.count_ones()
    }
}

/// Implemented by every generated message.
pub trait CanMessage: Sized {
    /// DBC message name.
    const NAME: &'static str;
    /// 11-bit ID.
    const ID: u16;
    /// DLC.
    const LEN: u8;
    /// Send period in ms (`GenMsgCycleTime`).
    const PERIOD_MS: u32;
    /// Carries rolling counter and CRC-8 (see [`seal`], [`RxGuard`]).
    const E2E: bool;
    /// Sent by the host.
    const FROM_HOST: bool;
    /// Signal layouts.
    const SIGNALS: &'static [SignalInfo];
    /// All of the above in one value.
    const INFO: MessageInfo = MessageInfo {
        name: Self::NAME,
        id: Self::ID,
        len: Self::LEN,
        period_ms: Self::PERIOD_MS,
        e2e: Self::E2E,
        from_host: Self::FROM_HOST,
        signals: Self::SIGNALS,
    };

    /// Encodes, saturating out-of-range values; the mask says which signals were clamped.
    fn encode_checked(&self) -> (Frame, Clamped);

    /// Encodes, saturating out-of-range values (use `encode_checked` to learn about it).
    fn encode(&self) -> Frame {
        self.encode_checked().0
    }

    /// Decodes a frame of this message's ID and exact DLC.
    fn decode(frame: &Frame) -> Result<Self, DecodeError>;

    /// Visits every signal with its DBC layout and value, in DBC order.
    fn for_each_signal(&self, f: impl FnMut(&'static SignalInfo, SignalValue));
}

// ---- bit helpers used by the generated code ----
//
// Signals are at most 32 bits wide and scaled ones at most 24 (build.rs refuses wider), so
// raw values are `u32`/`i32` and a scaled raw value converts to and from `f32` exactly: no
// 64-bit integer arithmetic, which is software on the Cortex-M4F (`__aeabi_f2lz`, `__aeabi_l2f`).

const fn mask(size: u32) -> u32 {
    if size >= 32 {
        u32::MAX
    } else {
        (1u32 << size) - 1
    }
}

#[inline]
fn get_bits(data: &[u8; 8], start: u32, size: u32) -> u32 {
    ((u64::from_le_bytes(*data) >> (start & 63)) as u32) & mask(size)
}

#[inline]
fn get_signed(data: &[u8; 8], start: u32, size: u32) -> i32 {
    let shift = 32u32.saturating_sub(size) & 31;
    ((get_bits(data, start, size) << shift) as i32) >> shift
}

#[inline]
fn set_bits(data: &mut [u8; 8], start: u32, size: u32, raw: u32) {
    let m = u64::from(mask(size)) << (start & 63);
    let w = (u64::from_le_bytes(*data) & !m) | ((u64::from(raw) << (start & 63)) & m);
    *data = w.to_le_bytes();
}

/// Rounds half away from zero (core has no `f32::round`); `x` is within the signal's raw
/// range ± 0.5, so it fits `i32`.
#[inline]
fn round_to_i32(x: f32) -> i32 {
    if x >= 0.0 {
        (x + 0.5) as i32
    } else {
        (x - 0.5) as i32
    }
}

/// Physical value to raw, clamped to `lo..=hi` (|lo|, |hi| < 2^24, so `as f32` is exact).
#[inline]
fn phys_to_raw(v: f32, factor: f32, offset: f32, lo: i32, hi: i32, zero: i32) -> (u32, bool) {
    if v.is_nan() {
        return (zero as u32, true);
    }
    let x = (v - offset) / factor;
    // Half a step of tolerance: values that round into range are not "clamped".
    if x < lo as f32 - 0.5 {
        return (lo as u32, true);
    }
    if x > hi as f32 + 0.5 {
        return (hi as u32, true);
    }
    (round_to_i32(x).clamp(lo, hi) as u32, false)
}

#[inline]
fn int_to_raw(v: u32, hi: u32) -> (u32, bool) {
    if v > hi {
        (hi, true)
    } else {
        (v, false)
    }
}

/// A bit set: the bits within `mask` (its named bits); a spare bit set is dropped and reported.
#[inline]
fn bits_to_raw(v: u32, mask: u32) -> (u32, bool) {
    (v & mask, v & !mask != 0)
}

#[inline]
fn raw_to_phys(raw: i32, factor: f32, offset: f32) -> f32 {
    raw as f32 * factor + offset
}

#[inline]
fn check_frame(frame: &Frame, id: u16, len: u8) -> Result<&[u8; 8], DecodeError> {
    if frame.id != id {
        return Err(DecodeError::WrongId { expected: id, got: frame.id });
    }
    if frame.len != len {
        return Err(DecodeError::WrongLength { id, expected: len, got: frame.len });
    }
    Ok(&frame.data)
}

/// On-wire bits of a classic standard-ID data frame: SOF..CRC with bit stuffing, then CRC
/// delimiter, ACK, EOF and the interframe space. A byte at a time: the CRC-15 from a table,
/// the stuff bits from a table of (run so far, byte); `tests/bus_load.rs` checks it against
/// the bit-by-bit definition.
pub fn frame_bits(f: &Frame) -> u32 {
    let dlc = u32::from(f.len & 0x0F);
    let payload = f.payload();
    // CRC over SOF..data: 5 zero bits in front (with init 0 they leave the CRC unchanged)
    // make it whole bytes, the first three SOF, ID, RTR/IDE/r0 and DLC.
    let head = (u32::from(f.id & 0x7FF) << 7) | dlc;
    let crc = payload
        .iter()
        .fold(crc15(crc15(crc15(0, (head >> 16) as u8), (head >> 8) as u8), head as u8), |c, b| crc15(c, *b));
    // Stuffing: from the state after SOF, the ID's first bit by hand; the 32 + 8 × n bits
    // after it (the rest of the ID, RTR/IDE/r0, DLC, data, CRC) are whole bytes, each data
    // byte one bit later than in the frame (the DLC's last bit carried in front).
    let (mut state, _) = stuff_step(STUFF_START, f.id >> 10 & 1 == 1);
    let mut stuff = 0u32;
    let mut feed = |byte: u32| {
        let e = STUFF_TABLE.get((usize::from(state) << 8) | (byte & 0xFF) as usize).copied().unwrap_or(0);
        state = e & 0x07;
        stuff += u32::from(e >> 3);
    };
    let head17 = head & 0x1FFFF;
    feed(head17 >> 9);
    feed(head17 >> 1);
    let mut carry = head17 & 1;
    for b in payload {
        feed(carry << 7 | u32::from(*b) >> 1);
        carry = u32::from(*b) & 1;
    }
    let tail = carry << 15 | u32::from(crc);
    feed(tail >> 8);
    feed(tail);
    34 + 8 * payload.len() as u32 + stuff + 1 + 2 + 7 + 3
}

/// CRC-15/CAN (poly 0x4599, MSB first) advanced by one byte.
#[inline]
fn crc15(crc: u16, byte: u8) -> u16 {
    let i = usize::from((crc >> 7) as u8 ^ byte);
    (crc << 8 & 0x7FFF) ^ CRC15_TABLE.get(i).copied().unwrap_or(0)
}

// Built at compile time: an index out of range would fail the build, not panic.
#[allow(clippy::indexing_slicing)]
const CRC15_TABLE: [u16; 256] = {
    let mut t = [0u16; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = (i as u16) << 7;
        let mut k = 0;
        while k < 8 {
            c = if c & 0x4000 != 0 { (c << 1 ^ 0x4599) & 0x7FFF } else { c << 1 & 0x7FFF };
            k += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
};

/// Stuffing state: the last bit sent (stuff bits included) in bit 2, its run length − 1
/// (0…3) in bits 0–1. After SOF: a run of one 0.
const STUFF_START: u8 = 0;

/// One bit through the stuffing rule (after five equal bits a complement is inserted,
/// and starts the next run): the new state, and whether a stuff bit was inserted.
const fn stuff_step(state: u8, bit: bool) -> (u8, bool) {
    let last = state & 0x04 != 0;
    let run = if bit == last { (state & 0x03) + 2 } else { 1 };
    if run == 5 {
        (if bit { 0 } else { 0x04 }, true)
    } else {
        ((if bit { 0x04 } else { 0 }) | (run - 1), false)
    }
}

/// For each state and byte (MSB first): the state after it in bits 0–2, the stuff bits it
/// needs in bits 3–4 (built at compile time, as the CRC table).
#[allow(clippy::indexing_slicing)]
const STUFF_TABLE: [u8; 8 * 256] = {
    let mut t = [0u8; 8 * 256];
    let mut i = 0;
    while i < 8 * 256 {
        let mut state = (i >> 8) as u8;
        let mut stuff = 0u8;
        let mut k = 8;
        while k > 0 {
            k -= 1;
            let (s, stuffed) = stuff_step(state, (i >> k) & 1 == 1);
            state = s;
            stuff += stuffed as u8;
        }
        t[i] = state | stuff << 3;
        i += 1;
    }
    t
};

/// Looks up a message's DBC facts by ID.
pub fn message_info(id: u16) -> Option<&'static MessageInfo> {
    MESSAGES.iter().find(|m| m.id == id)
}

// ---- CRC-8 and rolling counter of host → cab frames ----

/// CRC-8 SAE J1850, AUTOSAR profile (poly 0x1D, init 0xFF, final XOR 0xFF);
/// `crc8_j1850(b"123456789") == 0x4B`.
pub fn crc8_j1850(bytes: &[u8]) -> u8 {
    crc8_update(0xFF, bytes) ^ 0xFF
}

fn crc8_update(mut crc: u8, bytes: &[u8]) -> u8 {
    for &b in bytes {
        crc ^= b;
        for _ in 0..8 {
            crc = if crc & 0x80 != 0 { (crc << 1) ^ 0x1D } else { crc << 1 };
        }
    }
    crc
}

/// CRC of a protected frame: over the ID (2 bytes LE) then data bytes `1..len`.
pub fn frame_crc(frame: &Frame) -> u8 {
    let id = frame.id.to_le_bytes();
    let body = frame.payload().get(1..).unwrap_or(&[]);
    crc8_update(crc8_update(0xFF, &id), body) ^ 0xFF
}

/// The 4-bit rolling counter of a protected frame.
pub fn frame_counter(frame: &Frame) -> u8 {
    frame.data[1] & 0x0F
}

/// Fills the counter (low 4 bits of `counter` are used) and then the CRC of a protected frame.
/// Frames shorter than 2 bytes cannot be protected and are left unchanged.
pub fn seal(frame: &mut Frame, counter: u8) {
    if frame.len < 2 {
        return;
    }
    frame.data[1] = (frame.data[1] & 0xF0) | (counter & 0x0F);
    frame.data[0] = frame_crc(frame);
}

/// Transmit side: one per protected message, hands out 0, 1, …, 15, 0, …
#[derive(Debug, Clone, Copy, Default)]
pub struct TxCounter(u8);

impl TxCounter {
    /// Starts at counter 0.
    pub const fn new() -> Self {
        Self(0)
    }
    /// Seals `frame` with the next counter value.
    pub fn seal(&mut self, frame: &mut Frame) {
        seal(frame, self.0);
        self.0 = (self.0 + 1) & 0x0F;
    }
    /// Encodes and seals a message in one step.
    pub fn encode<M: CanMessage>(&mut self, msg: &M) -> Frame {
        let mut f = msg.encode();
        self.seal(&mut f);
        f
    }
}

/// Why [`RxGuard::check`] rejected a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RxError {
    /// Not the guarded message's ID.
    WrongId,
    /// Length differs from the DBC's DLC.
    WrongLength,
    /// CRC mismatch.
    BadCrc,
    /// Same counter as the last accepted frame.
    RepeatedCounter,
    /// Counter jumped; `missed` frames were lost. The guard resynchronises on this frame,
    /// so the next in-sequence frame is accepted.
    SkippedCounter {
        /// Frames missing between the last accepted one and this one.
        missed: u8,
    },
}

/// Counts of [`RxGuard`] outcomes (saturating).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RxStats {
    /// Accepted frames.
    pub ok: u32,
    /// Wrong ID.
    pub wrong_id: u32,
    /// Wrong length.
    pub wrong_length: u32,
    /// Bad CRC.
    pub bad_crc: u32,
    /// Repeated counter.
    pub repeated: u32,
    /// Skipped counter (events, not frames lost).
    pub skipped: u32,
}

impl RxStats {
    /// All rejections.
    pub fn rejected(&self) -> u32 {
        self.wrong_id
            .saturating_add(self.wrong_length)
            .saturating_add(self.bad_crc)
            .saturating_add(self.repeated)
            .saturating_add(self.skipped)
    }
}

/// Receive side of one protected message: checks ID, length, CRC and counter sequence.
#[derive(Debug, Clone, Copy)]
pub struct RxGuard {
    id: u16,
    len: u8,
    last: Option<u8>,
    /// Outcome counters.
    pub stats: RxStats,
}

impl RxGuard {
    /// Guard for a message ID and DLC. The first frame (and the first after
    /// [`resync`](Self::resync)) is accepted with any counter.
    pub const fn new(id: u16, len: u8) -> Self {
        Self {
            id,
            len,
            last: None,
            stats: RxStats { ok: 0, wrong_id: 0, wrong_length: 0, bad_crc: 0, repeated: 0, skipped: 0 },
        }
    }

    /// Guard for a generated message type.
    pub const fn for_msg<M: CanMessage>() -> Self {
        Self::new(M::ID, M::LEN)
    }

    /// Forget the counter history, e.g. after a heartbeat timeout.
    pub fn resync(&mut self) {
        self.last = None;
    }

    /// Checks one received frame; `Ok` means decode and use it.
    pub fn check(&mut self, frame: &Frame) -> Result<(), RxError> {
        let r = self.check_inner(frame);
        let s = &mut self.stats;
        let c = match r {
            Ok(()) => &mut s.ok,
            Err(RxError::WrongId) => &mut s.wrong_id,
            Err(RxError::WrongLength) => &mut s.wrong_length,
            Err(RxError::BadCrc) => &mut s.bad_crc,
            Err(RxError::RepeatedCounter) => &mut s.repeated,
            Err(RxError::SkippedCounter { .. }) => &mut s.skipped,
        };
        *c = c.saturating_add(1);
        r
    }

    fn check_inner(&mut self, frame: &Frame) -> Result<(), RxError> {
        if frame.id != self.id {
            return Err(RxError::WrongId);
        }
        if frame.len != self.len || frame.len < 2 {
            return Err(RxError::WrongLength);
        }
        if frame.data[0] != frame_crc(frame) {
            return Err(RxError::BadCrc);
        }
        let ctr = frame_counter(frame);
        let Some(last) = self.last else {
            self.last = Some(ctr);
            return Ok(());
        };
        match ctr.wrapping_sub(last) & 0x0F {
            0 => Err(RxError::RepeatedCounter),
            1 => {
                self.last = Some(ctr);
                Ok(())
            }
            d => {
                self.last = Some(ctr);
                Err(RxError::SkippedCounter { missed: d - 1 })
            }
        }
    }
}

/// Bits of `CtrlStatus.faults` (latched faults). Append only; never renumber.
pub mod fault {
    /// Emergency stop circuit opened.
    pub const ESTOP: u16 = 1 << 0;
    /// Hoist lever wire break or short.
    pub const LEVER_HOIST: u16 = 1 << 1;
    /// Trolley lever wire break or short.
    pub const LEVER_TROLLEY: u16 = 1 << 2;
    /// Gantry lever wire break or short.
    pub const LEVER_GANTRY: u16 = 1 << 3;
    /// Servo drive not ready / enable handshake failed.
    pub const SERVO: u16 = 1 << 4;
    /// Cylinder end switch hit.
    pub const CYL_END_SWITCH: u16 = 1 << 5;
    /// Cylinder following error beyond its threshold.
    pub const CYL_FOLLOWING: u16 = 1 << 6;
    /// Tick overrun / watchdog.
    pub const TIMING: u16 = 1 << 7;
    /// Final limit switch passed.
    pub const FINAL_LIMIT: u16 = 1 << 8;
    /// Model state became non-finite.
    pub const MODEL: u16 = 1 << 9;
}

/// Bits of `CtrlStatus.alarms` (non-latched warnings). Append only; never renumber.
pub mod alarm {
    /// Rope tension above 110 % of rated load: hoisting up inhibited.
    pub const OVERLOAD: u16 = 1 << 0;
    /// Mean wind above the operating limit: gantry stopped.
    pub const WIND: u16 = 1 << 1;
    /// Host heartbeat lost: motion ramped to stop.
    pub const HOST_LOST: u16 = 1 << 2;
    /// Waiting for all levers at zero.
    pub const ZERO_INTERLOCK: u16 = 1 << 3;
    /// In a slowdown zone.
    pub const SLOWDOWN: u16 = 1 << 4;
    /// A lever axis faulted to neutral.
    pub const LEVER: u16 = 1 << 5;
    /// Twistlock request refused.
    pub const LOCK_REFUSED: u16 = 1 << 6;
    /// A CAN frame was dropped from a full transmit queue.
    pub const CAN_TX_DROP: u16 = 1 << 7;
    /// Rejected host frames (CRC/counter/length).
    pub const CAN_RX_REJECT: u16 = 1 << 8;
}

/// Bits of `InstructorCmd.fault_inject` (12 bits). Append only; never renumber.
pub mod inject {
    /// Hoist lever wire break.
    pub const LEVER_HOIST_BREAK: u16 = 1 << 0;
    /// Trolley lever wire break.
    pub const LEVER_TROLLEY_BREAK: u16 = 1 << 1;
    /// Gantry lever wire break.
    pub const LEVER_GANTRY_BREAK: u16 = 1 << 2;
    /// Hoist lever short to supply.
    pub const LEVER_HOIST_SHORT: u16 = 1 << 3;
    /// Emergency stop.
    pub const ESTOP: u16 = 1 << 4;
    /// Servo drive drops its ready signal.
    pub const SERVO_NOT_READY: u16 = 1 << 5;
    /// Cylinder end switch.
    pub const CYL_END_SWITCH: u16 = 1 << 6;
    /// Cylinder following error.
    pub const CYL_FOLLOWING: u16 = 1 << 7;
    /// Cab ignores the host heartbeat.
    pub const HOST_LOSS: u16 = 1 << 8;
    /// Load cell reads high (overload).
    pub const OVERLOAD_SENSOR: u16 = 1 << 9;
    /// Anemometer reads high.
    pub const WIND_SENSOR: u16 = 1 << 10;
    /// Tick overrun.
    pub const TICK_OVERRUN: u16 = 1 << 11;
    /// All defined bits.
    pub const ALL: u16 = (1 << 12) - 1;
}
