//! Generates the Rust message types from `crane.dbc` (the single source of truth).
//! The DBC is parsed with `can-dbc`; this file only maps signals to Rust code and
//! refuses layouts the generated code cannot represent exactly.

use std::fmt::Write as _;
use std::path::PathBuf;

use can_dbc::{AttributeValue, ByteOrder, Dbc, MessageId, NumericValue, ValueType};

fn main() {
    let dbc_path = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap()).join("crane.dbc");
    println!("cargo:rerun-if-changed={}", dbc_path.display());
    println!("cargo:rerun-if-changed=build.rs");
    let text = std::fs::read_to_string(&dbc_path).expect("read crane.dbc");
    let dbc = Dbc::try_from(text.as_str()).unwrap_or_else(|e| panic!("crane.dbc: {e:?}"));
    let code = generate(&dbc).unwrap_or_else(|e| panic!("crane.dbc: {e}"));
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("crane_gen.rs");
    std::fs::write(out, code).expect("write generated code");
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

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Float,
    Bool,
    Uint(u32), // Rust width
    Enum,
}

struct Sig {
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
}

impl Sig {
    fn rust_type(&self) -> String {
        match self.kind {
            Kind::Float => "f32".into(),
            Kind::Bool => "bool".into(),
            Kind::Uint(w) => format!("u{w}"),
            Kind::Enum => self.dbc_name.clone(),
        }
    }
}

fn lit(x: f64) -> String {
    let s = format!("{x:?}");
    if s.contains('.') || s.contains('e') {
        s
    } else {
        format!("{s}.0")
    }
}

fn generate(dbc: &Dbc) -> Result<String, String> {
    let mut o = String::new();
    let bitrate = dbc
        .attribute_values_database
        .iter()
        .find(|a| a.name == "Baudrate")
        .and_then(|a| attr_int(Some(&a.value)))
        .ok_or("database attribute Baudrate missing")?;
    writeln!(o, "/// Bus bit rate from the DBC's `Baudrate` attribute.").unwrap();
    writeln!(o, "pub const BITRATE: u32 = {bitrate};").unwrap();

    let mut msgs = Vec::new();
    for m in &dbc.messages {
        let MessageId::Standard(id) = m.id else {
            return Err(format!("{}: only 11-bit IDs are allowed", m.name));
        };
        if id > 0x7FF || m.size > 8 {
            return Err(format!("{}: id or DLC out of range for classic CAN", m.name));
        }
        let cycle = attr_int(dbc.resolved_message_attribute(m.id, "GenMsgCycleTime")).unwrap_or(0);
        if cycle <= 0 {
            return Err(format!("{}: GenMsgCycleTime must be > 0 (worst-case period)", m.name));
        }
        let e2e = attr_int(dbc.resolved_message_attribute(m.id, "E2EProtected")).unwrap_or(0) == 1;
        let prefix = first_word(&m.name);
        let mut sigs = Vec::new();
        let mut used: u64 = 0;
        for s in &m.signals {
            if s.byte_order != ByteOrder::LittleEndian {
                return Err(format!("{}.{}: only little-endian signals", m.name, s.name));
            }
            if s.size == 0 || s.start_bit + s.size > m.size * 8 || s.size > 32 {
                return Err(format!("{}.{}: signal outside the frame or > 32 bit", m.name, s.name));
            }
            let bits = ((1u128 << s.size) - 1) as u64;
            if used & (bits << s.start_bit) != 0 {
                return Err(format!("{}.{}: overlaps another signal", m.name, s.name));
            }
            used |= bits << s.start_bit;
            let sn = snake(&s.name);
            let field = sn.strip_prefix(&format!("{prefix}_")).unwrap_or(&sn).to_string();
            let signed = s.value_type == ValueType::Signed;
            let values: Vec<(i64, String)> = dbc
                .value_descriptions_for_signal(m.id, &s.name)
                .map(|v| v.iter().map(|d| (d.id, d.description.clone())).collect())
                .unwrap_or_default();
            let integer = s.factor == 1.0 && s.offset == 0.0 && !signed;
            let kind = if !values.is_empty() {
                if !integer || s.size > 8 {
                    return Err(format!("{}.{}: enums must be raw u8", m.name, s.name));
                }
                Kind::Enum
            } else if integer && s.size == 1 {
                Kind::Bool
            } else if integer {
                Kind::Uint(if s.size <= 8 {
                    8
                } else if s.size <= 16 {
                    16
                } else {
                    32
                })
            } else {
                // f32 carries 24 bits exactly; wider raw values would lose steps.
                if s.size > 24 {
                    return Err(format!("{}.{}: scaled signals must be <= 24 bit", m.name, s.name));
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
            let doc = dbc.signal_comment(m.id, &s.name).unwrap_or("").to_string();
            sigs.push(Sig {
                dbc_name: s.name.clone(),
                field,
                doc,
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
            });
        }
        if sigs.len() > 32 {
            return Err(format!("{}: more than 32 signals", m.name));
        }
        if e2e {
            let ok_crc = sigs.iter().any(|s| s.field == "crc" && s.start == 0 && s.size == 8);
            let ok_ctr = sigs.iter().any(|s| s.field == "counter" && s.start == 8 && s.size == 4);
            if !(ok_crc && ok_ctr) {
                return Err(format!("{}: E2EProtected needs *Crc at 0|8 and *Counter at 8|4", m.name));
            }
        }
        let from_host = m.transmitter.as_deref() == Some("HOST");
        let doc = dbc.message_comment(m.id).unwrap_or("").to_string();
        msgs.push((m, id, cycle, e2e, from_host, sigs, doc));
    }

    for (m, id, cycle, e2e, from_host, sigs, doc) in &msgs {
        let name = &m.name;
        // Enums from value tables.
        for s in sigs.iter().filter(|s| s.kind == Kind::Enum) {
            writeln!(o, "/// Values of signal `{}` (DBC value table).", s.dbc_name).unwrap();
            writeln!(o, "#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]").unwrap();
            writeln!(o, "#[repr(u8)]\npub enum {} {{", s.dbc_name).unwrap();
            for (i, (v, n)) in s.values.iter().enumerate() {
                if i == 0 {
                    writeln!(o, "    #[default]").unwrap();
                }
                writeln!(o, "    /// DBC value {v} `{n}`.\n    {n} = {v},").unwrap();
            }
            writeln!(o, "}}\nimpl {} {{", s.dbc_name).unwrap();
            writeln!(o, "    /// Maps a raw value; `None` for values the DBC does not define.").unwrap();
            writeln!(o, "    pub const fn from_raw(raw: u8) -> Option<Self> {{\n        match raw {{")
                .unwrap();
            for (v, n) in &s.values {
                writeln!(o, "            {v} => Some(Self::{n}),").unwrap();
            }
            writeln!(o, "            _ => None,\n        }}\n    }}").unwrap();
            writeln!(o, "    /// The DBC's name of this value.").unwrap();
            writeln!(o, "    pub const fn name(self) -> &'static str {{\n        match self {{").unwrap();
            for (_, n) in &s.values {
                writeln!(o, "            Self::{n} => {n:?},").unwrap();
            }
            writeln!(o, "        }}\n    }}\n}}").unwrap();
        }

        // Signal metadata.
        let up = upper(name);
        writeln!(o, "/// Signal layouts of `{name}`, in DBC order.").unwrap();
        writeln!(o, "pub static {up}_SIGNALS: [SignalInfo; {}] = [", sigs.len()).unwrap();
        for s in sigs {
            writeln!(
                o,
                "    SignalInfo {{ name: {:?}, field: {:?}, start: {}, size: {}, signed: {}, factor: {}, offset: {}, min: {}, max: {}, unit: {:?} }},",
                s.dbc_name, s.field, s.start, s.size, s.signed, lit(s.factor), lit(s.offset), lit(s.min), lit(s.max), s.unit
            )
            .unwrap();
        }
        writeln!(o, "];").unwrap();

        // Struct.
        writeln!(o, "/// `{name}` (ID 0x{id:03X}, {} bytes, every {cycle} ms).", m.size).unwrap();
        if !doc.is_empty() {
            writeln!(o, "///\n#[doc = {doc:?}]").unwrap();
        }
        writeln!(o, "#[derive(Debug, Clone, Copy, PartialEq, Default)]\npub struct {name} {{").unwrap();
        for s in sigs {
            let mut d = format!("`{}`", s.dbc_name);
            if !s.unit.is_empty() {
                write!(d, " [{}]", s.unit).unwrap();
            }
            if s.kind == Kind::Float {
                write!(d, ", resolution {}, range {}..={}", s.factor, s.min, s.max).unwrap();
            }
            if !s.doc.is_empty() {
                write!(d, ": {}", s.doc).unwrap();
            }
            writeln!(o, "    #[doc = {d:?}]\n    pub {}: {},", s.field, s.rust_type()).unwrap();
        }
        writeln!(o, "}}").unwrap();

        // Encode / decode.
        writeln!(o, "impl CanMessage for {name} {{").unwrap();
        writeln!(o, "    const NAME: &'static str = {name:?};").unwrap();
        writeln!(o, "    const ID: u16 = 0x{id:03X};").unwrap();
        writeln!(o, "    const LEN: u8 = {};", m.size).unwrap();
        writeln!(o, "    const PERIOD_MS: u32 = {cycle};").unwrap();
        writeln!(o, "    const E2E: bool = {e2e};").unwrap();
        writeln!(o, "    const FROM_HOST: bool = {from_host};").unwrap();
        writeln!(o, "    const SIGNALS: &'static [SignalInfo] = &{up}_SIGNALS;").unwrap();
        writeln!(o, "    fn encode_checked(&self) -> (Frame, Clamped) {{").unwrap();
        writeln!(o, "        let mut data = [0u8; 8];\n        let mut clamped = 0u32;").unwrap();
        for (i, s) in sigs.iter().enumerate() {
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
                Kind::Enum => format!("let (r, c) = int_to_raw(self.{f} as u32, {});", s.raw_max),
            };
            writeln!(o, "        {{\n            {raw}").unwrap();
            writeln!(o, "            set_bits(&mut data, {}, {}, r);", s.start, s.size).unwrap();
            writeln!(o, "            if c {{ clamped |= 1 << {i}; }}\n        }}").unwrap();
        }
        writeln!(o, "        (Frame {{ id: Self::ID, len: Self::LEN, data }}, Clamped(clamped))\n    }}")
            .unwrap();
        writeln!(o, "    fn decode(frame: &Frame) -> Result<Self, DecodeError> {{").unwrap();
        writeln!(o, "        let data = check_frame(frame, Self::ID, Self::LEN)?;").unwrap();
        writeln!(o, "        Ok(Self {{").unwrap();
        for s in sigs {
            let get = if s.signed {
                format!("get_signed(data, {}, {})", s.start, s.size)
            } else {
                format!("get_bits(data, {}, {})", s.start, s.size)
            };
            let expr = match s.kind {
                Kind::Float if s.signed => format!(
                    "raw_to_phys({get}, {}, {})",
                    lit(s.factor),
                    lit(s.offset)
                ),
                Kind::Float => format!(
                    "raw_to_phys({get} as i32, {}, {})",
                    lit(s.factor),
                    lit(s.offset)
                ),
                Kind::Bool => format!("{get} != 0"),
                Kind::Uint(w) => format!("{get} as u{w}"),
                Kind::Enum => format!(
                    "match {}::from_raw({get} as u8) {{ Some(v) => v, None => return Err(DecodeError::InvalidValue {{ id: Self::ID, signal: {:?} }}) }}",
                    s.dbc_name, s.dbc_name
                ),
            };
            writeln!(o, "            {}: {expr},", s.field).unwrap();
        }
        writeln!(o, "        }})\n    }}").unwrap();
        writeln!(o, "    fn for_each_signal(&self, mut f: impl FnMut(&'static SignalInfo, SignalValue)) {{")
            .unwrap();
        for (i, s) in sigs.iter().enumerate() {
            let v = match s.kind {
                Kind::Float => format!("SignalValue::Float(self.{})", s.field),
                Kind::Bool => format!("SignalValue::Bool(self.{})", s.field),
                Kind::Uint(_) => format!("SignalValue::Uint(u32::from(self.{}))", s.field),
                Kind::Enum => {
                    format!("SignalValue::Enum {{ raw: self.{0} as u8, name: self.{0}.name() }}", s.field)
                }
            };
            writeln!(o, "        f(&{up}_SIGNALS[{i}], {v});").unwrap();
        }
        writeln!(o, "    }}\n}}").unwrap();
    }

    // The enum over all messages.
    writeln!(o, "/// Any message of the DBC.").unwrap();
    writeln!(o, "#[derive(Debug, Clone, Copy, PartialEq)]\npub enum Msg {{").unwrap();
    for (m, ..) in &msgs {
        writeln!(o, "    #[allow(missing_docs)]\n    {0}({0}),", m.name).unwrap();
    }
    writeln!(o, "}}\nimpl Msg {{").unwrap();
    writeln!(o, "    /// Message name as in the DBC.\n    pub fn name(&self) -> &'static str {{\n        match self {{").unwrap();
    for (m, ..) in &msgs {
        writeln!(o, "            Self::{0}(_) => {0}::NAME,", m.name).unwrap();
    }
    writeln!(o, "        }}\n    }}").unwrap();
    writeln!(o, "    /// Encodes the contained message (see [`CanMessage::encode_checked`]).\n    pub fn encode_checked(&self) -> (Frame, Clamped) {{\n        match self {{").unwrap();
    for (m, ..) in &msgs {
        writeln!(o, "            Self::{}(m) => m.encode_checked(),", m.name).unwrap();
    }
    writeln!(o, "        }}\n    }}").unwrap();
    writeln!(o, "    /// Encodes the contained message.\n    pub fn encode(&self) -> Frame {{\n        self.encode_checked().0\n    }}").unwrap();
    writeln!(o, "    /// Visits every signal with its DBC layout and value.\n    pub fn for_each_signal(&self, f: impl FnMut(&'static SignalInfo, SignalValue)) {{\n        match self {{").unwrap();
    for (m, ..) in &msgs {
        writeln!(o, "            Self::{}(m) => m.for_each_signal(f),", m.name).unwrap();
    }
    writeln!(o, "        }}\n    }}\n}}").unwrap();
    writeln!(o, "/// Decodes any frame of the DBC by its ID.").unwrap();
    writeln!(o, "pub fn decode_any(frame: &Frame) -> Result<Msg, DecodeError> {{\n    match frame.id {{")
        .unwrap();
    for (m, ..) in &msgs {
        writeln!(o, "        {0}::ID => {0}::decode(frame).map(Msg::{0}),", m.name).unwrap();
    }
    writeln!(o, "        id => Err(DecodeError::UnknownId(id)),\n    }}\n}}").unwrap();

    writeln!(o, "/// Every message of the DBC, in DBC order.").unwrap();
    writeln!(o, "pub static MESSAGES: [MessageInfo; {}] = [", msgs.len()).unwrap();
    for (m, ..) in &msgs {
        writeln!(o, "    {}::INFO,", m.name).unwrap();
    }
    writeln!(o, "];").unwrap();
    Ok(o)
}
