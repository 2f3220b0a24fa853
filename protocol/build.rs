//! Generates the Rust message types from `crane.dbc` (the single source of truth).
//! The DBC is parsed with `can-dbc`; this file only maps signals to Rust code and
//! refuses layouts the generated code cannot represent exactly.
//!
//! Three stages: [`parse`] checks the DBC and turns it into a [`BusSpec`], [`emit`]
//! writes the code from that spec, and `main` fails the build with the message of
//! the first layout it refuses.

use std::fmt::{self, Write as _};
use std::path::PathBuf;

use can_dbc::{AttributeValue, ByteOrder, Dbc, Message, MessageId, NumericValue, Signal, ValueType};

/// Heads the generated file.
const HEADER: &str = "// Generated from protocol/crane.dbc by protocol/build.rs. Do not edit:\n\
                      // change the DBC or build.rs and rebuild.\n";

fn main() {
    let dir = std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR");
    let dbc_path = PathBuf::from(dir).join("crane.dbc");
    println!("cargo:rerun-if-changed={}", dbc_path.display());
    println!("cargo:rerun-if-changed=build.rs");
    let text = std::fs::read_to_string(&dbc_path).expect("read crane.dbc");
    let dbc = Dbc::try_from(text.as_str()).unwrap_or_else(|e| panic!("crane.dbc: {e:?}"));
    let spec = parse(&dbc).unwrap_or_else(|e| panic!("crane.dbc: {e}"));
    let mut code = String::from(HEADER);
    emit(&mut code, &spec).expect("formatting into a String cannot fail");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("crane_gen.rs");
    std::fs::write(out, code).expect("write generated code");
}

// ---------------------------------------------------------------------------
// Spec: what the emitter needs, checked.

/// The whole bus as the generated code sees it.
struct BusSpec {
    bitrate: i64,
    messages: Vec<MessageSpec>,
}

/// One message, its DBC attributes resolved.
struct MessageSpec {
    name: String,
    id: u16,
    len: u64,
    period_ms: i64,
    e2e: bool,
    from_host: bool,
    doc: String,
    signals: Vec<SignalSpec>,
}

/// One signal and the Rust type that carries it.
struct SignalSpec {
    dbc_name: String,
    field: String,
    doc: String,
    start: u64,
    size: u64,
    signed: bool,
    factor: f64,
    offset: f64,
    min: f64,
    max: f64,
    raw_min: i64,
    raw_max: i64,
    unit: String,
    kind: Kind,
    values: Vec<(i64, String)>,
    /// Bit names of a bit set (`BitNames` attribute), bit 0 first.
    bits: Vec<String>,
}

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Float,
    Bool,
    Uint(u32), // Rust width
    Enum,
    /// A set of named bits (`BitNames`); the bits above them are spare and must be zero.
    Bits(u32), // Rust width
}

impl SignalSpec {
    fn rust_type(&self) -> String {
        match self.kind {
            Kind::Float => "f32".into(),
            Kind::Bool => "bool".into(),
            Kind::Uint(w) | Kind::Bits(w) => format!("u{w}"),
            Kind::Enum => self.dbc_name.clone(),
        }
    }
}

// ---------------------------------------------------------------------------
// Parse: DBC → spec. Every error names the message or `message.signal`.

fn parse(dbc: &Dbc) -> Result<BusSpec, String> {
    let bitrate = dbc
        .attribute_values_database
        .iter()
        .find(|a| a.name == "Baudrate")
        .and_then(|a| attr_int(Some(&a.value)))
        .ok_or("database attribute Baudrate missing")?;
    let messages = dbc.messages.iter().map(|m| parse_message(dbc, m)).collect::<Result<_, _>>()?;
    Ok(BusSpec { bitrate, messages })
}

fn parse_message(dbc: &Dbc, m: &Message) -> Result<MessageSpec, String> {
    let MessageId::Standard(id) = m.id else {
        return Err(format!("{}: only 11-bit IDs are allowed", m.name));
    };
    if id > 0x7FF || m.size > 8 {
        return Err(format!("{}: id or DLC out of range for classic CAN", m.name));
    }
    let period_ms = attr_int(dbc.resolved_message_attribute(m.id, "GenMsgCycleTime")).unwrap_or(0);
    if period_ms <= 0 {
        return Err(format!("{}: GenMsgCycleTime must be > 0 (worst-case period)", m.name));
    }
    let e2e = attr_int(dbc.resolved_message_attribute(m.id, "E2EProtected")).unwrap_or(0) == 1;
    let prefix = first_word(&m.name);
    let mut signals = Vec::new();
    let mut used: u64 = 0;
    for s in &m.signals {
        signals.push(parse_signal(dbc, m, s, &prefix, &mut used)?);
    }
    if signals.len() > 32 {
        return Err(format!("{}: more than 32 signals", m.name));
    }
    if e2e {
        let ok_crc = signals.iter().any(|s| s.field == "crc" && s.start == 0 && s.size == 8);
        let ok_ctr = signals.iter().any(|s| s.field == "counter" && s.start == 8 && s.size == 4);
        if !(ok_crc && ok_ctr) {
            return Err(format!("{}: E2EProtected needs *Crc at 0|8 and *Counter at 8|4", m.name));
        }
    }
    Ok(MessageSpec {
        name: m.name.clone(),
        id,
        len: m.size,
        period_ms,
        e2e,
        from_host: m.transmitter.as_deref() == Some("HOST"),
        doc: dbc.message_comment(m.id).unwrap_or("").to_string(),
        signals,
    })
}

/// `used` holds the frame's bits taken by earlier signals.
fn parse_signal(
    dbc: &Dbc,
    m: &Message,
    s: &Signal,
    prefix: &str,
    used: &mut u64,
) -> Result<SignalSpec, String> {
    let err = |what: &str| format!("{}.{}: {what}", m.name, s.name);
    if s.byte_order != ByteOrder::LittleEndian {
        return Err(err("only little-endian signals"));
    }
    if s.size == 0 || s.start_bit + s.size > m.size * 8 || s.size > 32 {
        return Err(err("signal outside the frame or > 32 bit"));
    }
    let bits = ((1u128 << s.size) - 1) as u64;
    if *used & (bits << s.start_bit) != 0 {
        return Err(err("overlaps another signal"));
    }
    *used |= bits << s.start_bit;
    let sn = snake(&s.name);
    let field = sn.strip_prefix(&format!("{prefix}_")).unwrap_or(&sn).to_string();
    let signed = s.value_type == ValueType::Signed;
    let values: Vec<(i64, String)> = dbc
        .value_descriptions_for_signal(m.id, &s.name)
        .map(|v| v.iter().map(|d| (d.id, d.description.clone())).collect())
        .unwrap_or_default();
    let integer = s.factor == 1.0 && s.offset == 0.0 && !signed;
    let bits: Vec<String> = match dbc.resolved_signal_attribute(m.id, &s.name, "BitNames") {
        Some(AttributeValue::String(names)) if !names.is_empty() => {
            names.split(',').map(str::to_string).collect()
        }
        _ => Vec::new(),
    };
    let rust_width = |size: u64| {
        if size <= 8 {
            8
        } else if size <= 16 {
            16
        } else {
            32
        }
    };
    let kind = if !bits.is_empty() {
        // The DBC range must be exactly the named bits, so that tools reading it agree.
        let named = bits.len() as u64;
        if !integer
            || !values.is_empty()
            || named > s.size
            || num(&s.min) != 0.0
            || num(&s.max) != ((1u64 << named) - 1) as f64
        {
            return Err(err("a BitNames set must be raw unsigned, no value table, range [0|2^names - 1]"));
        }
        if bits.iter().any(|b| b.is_empty() || !b.chars().all(|c| c.is_ascii_alphanumeric())) {
            return Err(err("BitNames must be comma-separated identifiers"));
        }
        Kind::Bits(rust_width(s.size))
    } else if !values.is_empty() {
        if !integer || s.size > 8 {
            return Err(err("enums must be raw u8"));
        }
        Kind::Enum
    } else if integer && s.size == 1 {
        Kind::Bool
    } else if integer {
        Kind::Uint(rust_width(s.size))
    } else {
        // f32 carries 24 bits exactly; wider raw values would lose steps.
        if s.size > 24 {
            return Err(err("scaled signals must be <= 24 bit"));
        }
        Kind::Float
    };
    let (bit_lo, bit_hi) = if signed {
        (-(1i64 << (s.size - 1)), (1i64 << (s.size - 1)) - 1)
    } else {
        (0, ((1u64 << s.size) - 1) as i64)
    };
    let (min, max) = (num(&s.min), num(&s.max));
    let (raw_min, raw_max) = if min == 0.0 && max == 0.0 {
        (bit_lo, bit_hi)
    } else {
        // The DBC range is the contract; the tolerance absorbs decimal rounding.
        let lo = ((min - s.offset) / s.factor - 1e-6).ceil() as i64;
        let hi = ((max - s.offset) / s.factor + 1e-6).floor() as i64;
        (lo.max(bit_lo), hi.min(bit_hi))
    };
    Ok(SignalSpec {
        dbc_name: s.name.clone(),
        field,
        doc: dbc.signal_comment(m.id, &s.name).unwrap_or("").to_string(),
        start: s.start_bit,
        size: s.size,
        signed,
        factor: s.factor,
        offset: s.offset,
        min,
        max,
        raw_min,
        raw_max,
        unit: s.unit.clone(),
        kind,
        values,
        bits,
    })
}

fn num(v: &NumericValue) -> f64 {
    match *v {
        NumericValue::Uint(u) => u as f64,
        NumericValue::Int(i) => i as f64,
        NumericValue::Double(d) => d,
    }
}

fn attr_int(v: Option<&AttributeValue>) -> Option<i64> {
    match v? {
        AttributeValue::Uint(u) => Some(*u as i64),
        AttributeValue::Int(i) => Some(*i),
        AttributeValue::Double(d) => Some(*d as i64),
        AttributeValue::String(_) => None,
    }
}

fn snake(name: &str) -> String {
    let mut s = String::new();
    let chars: Vec<char> = name.chars().collect();
    for (i, &c) in chars.iter().enumerate() {
        if c.is_ascii_uppercase() {
            let prev_lower = i > 0 && !chars[i - 1].is_ascii_uppercase();
            let next_lower = chars.get(i + 1).is_some_and(|n| n.is_ascii_lowercase());
            let prev_upper = i > 0 && chars[i - 1].is_ascii_uppercase();
            if i > 0 && (prev_lower || (prev_upper && next_lower)) {
                s.push('_');
            }
            s.push(c.to_ascii_lowercase());
        } else {
            s.push(c);
        }
    }
    s
}

fn upper(name: &str) -> String {
    snake(name).to_ascii_uppercase()
}

/// First CamelCase word of a message name: the prefix its signals share.
fn first_word(name: &str) -> String {
    snake(name).split('_').next().unwrap_or("").to_string()
}

// ---------------------------------------------------------------------------
// Emit: spec → Rust. Writing into a String cannot fail; `fmt::Result` only lets `?` carry it.

fn emit(o: &mut String, bus: &BusSpec) -> fmt::Result {
    writeln!(o, "/// Bus bit rate from the DBC's `Baudrate` attribute.")?;
    writeln!(o, "pub const BITRATE: u32 = {};", bus.bitrate)?;
    for m in &bus.messages {
        for s in m.signals.iter().filter(|s| s.kind == Kind::Enum) {
            emit_enum(o, s)?;
        }
        emit_signal_table(o, m)?;
        emit_struct(o, m)?;
        emit_impl(o, m)?;
    }
    emit_msg_enum(o, &bus.messages)?;
    emit_message_table(o, &bus.messages)?;
    emit_state_cycle(o, bus)
}

/// The message that numbers the state cycles (its `*StateSeq` counts them).
const CYCLE_STATUS: &str = "CtrlStatus";

/// The state cycle, generated so that a frame added to the DBC is in every list: the status
/// message, then every cab message at its period with a 4-bit `*Cycle` signal, by identifier.
fn emit_state_cycle(o: &mut String, bus: &BusSpec) -> fmt::Result {
    let Some(status) = bus.messages.iter().find(|m| m.name == CYCLE_STATUS) else {
        panic!("crane.dbc: no {CYCLE_STATUS}, which numbers the state cycles");
    };
    let Some(seq) = status.signals.iter().find(|s| s.dbc_name.ends_with("StateSeq")) else {
        panic!("crane.dbc: {CYCLE_STATUS} has no *StateSeq signal");
    };
    let is_cycle = |s: &SignalSpec| s.dbc_name.ends_with("Cycle") && s.size == 4 && s.kind == Kind::Uint(8);
    let mut frames: Vec<&MessageSpec> = bus
        .messages
        .iter()
        .filter(|m| !m.from_host && m.period_ms == status.period_ms && m.signals.iter().any(is_cycle))
        .collect();
    frames.sort_by_key(|m| m.id);
    let all: Vec<&MessageSpec> = std::iter::once(status).chain(frames.iter().copied()).collect();
    let ids =
        |ms: &[&MessageSpec]| ms.iter().map(|m| format!("{}::ID", m.name)).collect::<Vec<_>>().join(", ");
    writeln!(
        o,
        "/// The state frames of a cycle besides `{CYCLE_STATUS}`: every cab message at its period with a"
    )?;
    writeln!(o, "/// 4-bit `*Cycle` signal (the low bits of `{}`), by identifier.", seq.dbc_name)?;
    writeln!(o, "pub const CYCLE_FRAMES: [u16; {}] = [{}];", frames.len(), ids(&frames))?;
    writeln!(
        o,
        "/// The frames of one state cycle in the order the cab encodes them: `{CYCLE_STATUS}`, then"
    )?;
    writeln!(o, "/// [`CYCLE_FRAMES`].")?;
    writeln!(o, "pub const STATE_CYCLE: [u16; {}] = [{}];", all.len(), ids(&all))?;
    writeln!(o, "/// `id` is one of a state cycle's frames ([`STATE_CYCLE`]).")?;
    let pats = all.iter().map(|m| format!("{}::ID", m.name)).collect::<Vec<_>>().join(" | ");
    writeln!(
        o,
        "pub const fn in_state_cycle(id: u16) -> bool {{
    matches!(id, {pats})
}}"
    )?;
    writeln!(o, "/// The values of one state cycle, one field per frame of [`STATE_CYCLE`].")?;
    writeln!(o, "#[derive(Debug, Clone, Copy, PartialEq, Default)]")?;
    writeln!(o, "#[cfg_attr(feature = \"defmt\", derive(defmt::Format))]\npub struct StateCycle {{")?;
    for m in &all {
        writeln!(o, "    #[allow(missing_docs)]\n    pub {}: {},", snake(&m.name), m.name)?;
    }
    writeln!(o, "}}\nimpl StateCycle {{")?;
    writeln!(o, "    /// Frames in a cycle.\n    pub const LEN: usize = {};", all.len())?;
    writeln!(o, "    /// Numbers the cycle `seq`: `{}` and every frame's 4-bit `*Cycle`.", seq.dbc_name)?;
    writeln!(o, "    pub fn numbered(mut self, seq: u16) -> Self {{")?;
    writeln!(o, "        self.{}.{} = seq;", snake(&status.name), seq.field)?;
    writeln!(o, "        let cycle = (seq & 0x0F) as u8;")?;
    for m in &frames {
        let Some(c) = m.signals.iter().find(|s| is_cycle(s)) else { continue };
        writeln!(o, "        self.{}.{} = cycle;", snake(&m.name), c.field)?;
    }
    writeln!(o, "        self\n    }}")?;
    writeln!(o, "    /// Frame `k` of the cycle, in [`STATE_CYCLE`] order (`None` past the last).")?;
    writeln!(o, "    pub fn encode(&self, k: usize) -> Option<Frame> {{\n        match k {{")?;
    for (k, m) in all.iter().enumerate() {
        writeln!(o, "            {k} => Some(self.{}.encode()),", snake(&m.name))?;
    }
    writeln!(o, "            _ => None,\n        }}\n    }}\n}}")?;
    writeln!(o, "/// The 4-bit `*Cycle` of a [`CYCLE_FRAMES`] message; `None` for any other message.")?;
    writeln!(o, "pub fn cycle_of(msg: &Msg) -> Option<u8> {{\n    match msg {{")?;
    for m in &frames {
        let Some(c) = m.signals.iter().find(|s| is_cycle(s)) else { continue };
        writeln!(o, "        Msg::{}(m) => Some(m.{}),", m.name, c.field)?;
    }
    writeln!(o, "        _ => None,\n    }}\n}}")
}

/// An enum from a signal's value table.
fn emit_enum(o: &mut String, s: &SignalSpec) -> fmt::Result {
    writeln!(o, "/// Values of signal `{}` (DBC value table).", s.dbc_name)?;
    writeln!(o, "#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]")?;
    writeln!(o, "#[cfg_attr(feature = \"defmt\", derive(defmt::Format))]")?;
    writeln!(o, "#[repr(u8)]\npub enum {} {{", s.dbc_name)?;
    for (i, (v, n)) in s.values.iter().enumerate() {
        if i == 0 {
            writeln!(o, "    #[default]")?;
        }
        writeln!(o, "    /// DBC value {v} `{n}`.\n    {n} = {v},")?;
    }
    writeln!(o, "}}\nimpl {} {{", s.dbc_name)?;
    writeln!(o, "    /// Maps a raw value; `None` for values the DBC does not define.")?;
    writeln!(o, "    pub const fn from_raw(raw: u8) -> Option<Self> {{\n        match raw {{")?;
    for (v, n) in &s.values {
        writeln!(o, "            {v} => Some(Self::{n}),")?;
    }
    writeln!(o, "            _ => None,\n        }}\n    }}")?;
    writeln!(o, "    /// The DBC's name of this value.")?;
    writeln!(o, "    pub const fn name(self) -> &'static str {{\n        match self {{")?;
    for (_, n) in &s.values {
        writeln!(o, "            Self::{n} => {n:?},")?;
    }
    writeln!(o, "        }}\n    }}\n}}")
}

fn emit_signal_table(o: &mut String, m: &MessageSpec) -> fmt::Result {
    let up = upper(&m.name);
    writeln!(o, "/// Signal layouts of `{}`, in DBC order.", m.name)?;
    writeln!(o, "pub static {up}_SIGNALS: [SignalInfo; {}] = [", m.signals.len())?;
    for s in &m.signals {
        writeln!(
            o,
            "    SignalInfo {{ name: {:?}, field: {:?}, start: {}, size: {}, signed: {}, factor: {}, offset: {}, min: {}, max: {}, unit: {:?}, bits: &{:?} }},",
            s.dbc_name, s.field, s.start, s.size, s.signed, lit(s.factor), lit(s.offset), lit(s.min), lit(s.max), s.unit, s.bits
        )?;
    }
    writeln!(o, "];")
}

fn emit_struct(o: &mut String, m: &MessageSpec) -> fmt::Result {
    let name = &m.name;
    writeln!(o, "/// `{name}` (ID 0x{:03X}, {} bytes, every {} ms).", m.id, m.len, m.period_ms)?;
    if !m.doc.is_empty() {
        writeln!(o, "///\n#[doc = {:?}]", m.doc)?;
    }
    writeln!(o, "#[derive(Debug, Clone, Copy, PartialEq, Default)]")?;
    writeln!(o, "#[cfg_attr(feature = \"defmt\", derive(defmt::Format))]\npub struct {name} {{")?;
    for s in &m.signals {
        let mut d = format!("`{}`", s.dbc_name);
        if !s.unit.is_empty() {
            write!(d, " \\[{}\\]", s.unit)?;
        }
        if s.kind == Kind::Float {
            write!(d, ", resolution {}, range {}..={}", s.factor, s.min, s.max)?;
        }
        if !s.bits.is_empty() {
            let named: Vec<String> = s.bits.iter().enumerate().map(|(i, b)| format!("bit {i} {b}")).collect();
            write!(d, ", bit set: {}; the other bits are spare, zero", named.join(", "))?;
        }
        if !s.doc.is_empty() {
            write!(d, ": {}", s.doc)?;
        }
        writeln!(o, "    #[doc = {d:?}]\n    pub {}: {},", s.field, s.rust_type())?;
    }
    writeln!(o, "}}")
}

/// `CanMessage`: the DBC constants, encode, decode and the signal visitor.
fn emit_impl(o: &mut String, m: &MessageSpec) -> fmt::Result {
    let name = &m.name;
    let up = upper(name);
    writeln!(o, "impl CanMessage for {name} {{")?;
    writeln!(o, "    const NAME: &'static str = {name:?};")?;
    writeln!(o, "    const ID: u16 = 0x{:03X};", m.id)?;
    writeln!(o, "    const LEN: u8 = {};", m.len)?;
    writeln!(o, "    const PERIOD_MS: u32 = {};", m.period_ms)?;
    writeln!(o, "    const E2E: bool = {};", m.e2e)?;
    writeln!(o, "    const FROM_HOST: bool = {};", m.from_host)?;
    writeln!(o, "    const SIGNALS: &'static [SignalInfo] = &{up}_SIGNALS;")?;

    writeln!(o, "    fn encode_checked(&self) -> (Frame, Clamped) {{")?;
    writeln!(o, "        let mut data = [0u8; 8];\n        let mut clamped = 0u32;")?;
    for (i, s) in m.signals.iter().enumerate() {
        let f = &s.field;
        let raw = match s.kind {
            Kind::Float => {
                let zero = ((-s.offset / s.factor).round() as i64).clamp(s.raw_min, s.raw_max);
                format!(
                    "let (r, c) = phys_to_raw(self.{f}, {}, {}, {}, {}, {zero});",
                    lit(s.factor),
                    lit(s.offset),
                    s.raw_min,
                    s.raw_max
                )
            }
            Kind::Bool => format!("let (r, c) = (u32::from(self.{f}), false);"),
            Kind::Uint(_) => format!("let (r, c) = int_to_raw(u32::from(self.{f}), {});", s.raw_max),
            Kind::Bits(_) => format!("let (r, c) = bits_to_raw(u32::from(self.{f}), {});", s.raw_max),
            Kind::Enum => format!("let (r, c) = int_to_raw(self.{f} as u32, {});", s.raw_max),
        };
        writeln!(o, "        {{\n            {raw}")?;
        writeln!(o, "            set_bits(&mut data, {}, {}, r);", s.start, s.size)?;
        writeln!(o, "            if c {{ clamped |= 1 << {i}; }}\n        }}")?;
    }
    writeln!(o, "        (Frame {{ id: Self::ID, len: Self::LEN, data }}, Clamped(clamped))\n    }}")?;

    writeln!(o, "    fn decode(frame: &Frame) -> Result<Self, DecodeError> {{")?;
    writeln!(o, "        let data = check_frame(frame, Self::ID, Self::LEN)?;")?;
    writeln!(o, "        Ok(Self {{")?;
    for s in &m.signals {
        let get = if s.signed {
            format!("get_signed(data, {}, {})", s.start, s.size)
        } else {
            format!("get_bits(data, {}, {})", s.start, s.size)
        };
        let expr = match s.kind {
            Kind::Float if s.signed => format!("raw_to_phys({get}, {}, {})", lit(s.factor), lit(s.offset)),
            Kind::Float => format!("raw_to_phys({get} as i32, {}, {})", lit(s.factor), lit(s.offset)),
            Kind::Bool => format!("{get} != 0"),
            Kind::Uint(w) => format!("{get} as u{w}"),
            Kind::Bits(w) => format!(
                "match {get} {{ r if r & !{} == 0 => r as u{w}, _ => return Err(DecodeError::InvalidValue {{ id: Self::ID, signal: {:?} }}) }}",
                s.raw_max, s.dbc_name
            ),
            Kind::Enum => format!(
                "match {}::from_raw({get} as u8) {{ Some(v) => v, None => return Err(DecodeError::InvalidValue {{ id: Self::ID, signal: {:?} }}) }}",
                s.dbc_name, s.dbc_name
            ),
        };
        writeln!(o, "            {}: {expr},", s.field)?;
    }
    writeln!(o, "        }})\n    }}")?;

    writeln!(o, "    fn for_each_signal(&self, mut f: impl FnMut(&'static SignalInfo, SignalValue)) {{")?;
    for (i, s) in m.signals.iter().enumerate() {
        let v = match s.kind {
            Kind::Float => format!("SignalValue::Float(self.{})", s.field),
            Kind::Bool => format!("SignalValue::Bool(self.{})", s.field),
            Kind::Uint(_) | Kind::Bits(_) => format!("SignalValue::Uint(u32::from(self.{}))", s.field),
            Kind::Enum => {
                format!("SignalValue::Enum {{ raw: self.{0} as u8, name: self.{0}.name() }}", s.field)
            }
        };
        writeln!(o, "        f(&{up}_SIGNALS[{i}], {v});")?;
    }
    writeln!(o, "    }}\n}}")
}

/// `Msg`, the enum over all messages, and `decode_any`.
fn emit_msg_enum(o: &mut String, msgs: &[MessageSpec]) -> fmt::Result {
    writeln!(o, "/// Any message of the DBC.")?;
    writeln!(o, "#[derive(Debug, Clone, Copy, PartialEq)]\npub enum Msg {{")?;
    for m in msgs {
        writeln!(o, "    #[allow(missing_docs)]\n    {0}({0}),", m.name)?;
    }
    writeln!(o, "}}\nimpl Msg {{")?;
    writeln!(o, "    /// Message name as in the DBC.\n    pub fn name(&self) -> &'static str {{\n        match self {{")?;
    for m in msgs {
        writeln!(o, "            Self::{0}(_) => {0}::NAME,", m.name)?;
    }
    writeln!(o, "        }}\n    }}")?;
    writeln!(o, "    /// Encodes the contained message (see [`CanMessage::encode_checked`]).\n    pub fn encode_checked(&self) -> (Frame, Clamped) {{\n        match self {{")?;
    for m in msgs {
        writeln!(o, "            Self::{}(m) => m.encode_checked(),", m.name)?;
    }
    writeln!(o, "        }}\n    }}")?;
    writeln!(o, "    /// Encodes the contained message.\n    pub fn encode(&self) -> Frame {{\n        self.encode_checked().0\n    }}")?;
    writeln!(o, "    /// Visits every signal with its DBC layout and value.\n    pub fn for_each_signal(&self, f: impl FnMut(&'static SignalInfo, SignalValue)) {{\n        match self {{")?;
    for m in msgs {
        writeln!(o, "            Self::{}(m) => m.for_each_signal(f),", m.name)?;
    }
    writeln!(o, "        }}\n    }}\n}}")?;
    writeln!(o, "/// Decodes any frame of the DBC by its ID.")?;
    writeln!(o, "pub fn decode_any(frame: &Frame) -> Result<Msg, DecodeError> {{\n    match frame.id {{")?;
    for m in msgs {
        writeln!(o, "        {0}::ID => {0}::decode(frame).map(Msg::{0}),", m.name)?;
    }
    writeln!(o, "        id => Err(DecodeError::UnknownId(id)),\n    }}\n}}")
}

fn emit_message_table(o: &mut String, msgs: &[MessageSpec]) -> fmt::Result {
    writeln!(o, "/// Every message of the DBC, in DBC order.")?;
    writeln!(o, "pub static MESSAGES: [MessageInfo; {}] = [", msgs.len())?;
    for m in msgs {
        writeln!(o, "    {}::INFO,", m.name)?;
    }
    writeln!(o, "];")
}

fn lit(x: f64) -> String {
    let s = format!("{x:?}");
    if s.contains('.') || s.contains('e') {
        s
    } else {
        format!("{s}.0")
    }
}
