//! Decoded values outside their DBC range. The ranges are the DBC's `[min|max]` as the
//! protocol crate gives them ([`SignalInfo`]); nothing here repeats a limit.
//!
//! A frame can carry raw values beyond that range (a 12-bit lever signal reaches ±2.047
//! where the DBC says −1…1). Such a value is a sender fault: `decode` marks it, the mirror
//! counts it and clamps it to the range before it reaches the visual PC.

use protocol::{decode_any, Msg, SignalInfo, SignalValue};

/// The value lies outside `[min, max]` by more than half a resolution step (values that
/// round into the range are in range). Flags and enums are never out of range.
pub fn outside(info: &SignalInfo, v: SignalValue) -> bool {
    let x = match v {
        SignalValue::Float(_) | SignalValue::Uint(_) => v.as_f64(),
        SignalValue::Bool(_) | SignalValue::Enum { .. } => return false,
    };
    let tol = info.factor.abs() / 2.0;
    !(x >= info.min - tol && x <= info.max + tol)
}

/// The signals of `msg` outside their range, in DBC order.
pub fn violations(msg: &Msg) -> Vec<(&'static SignalInfo, SignalValue)> {
    let mut out = Vec::new();
    msg.for_each_signal(|info, v| {
        if outside(info, v) {
            out.push((info, v));
        }
    });
    out
}

/// `Msg.field = value outside the DBC range min..=max`.
pub fn describe(msg: &Msg, info: &SignalInfo, v: SignalValue) -> String {
    // As many decimals as the signal's resolution has.
    let decimals = (-info.factor.abs().log10()).ceil().clamp(0.0, 9.0) as usize;
    let value = format!("{:.decimals$}", v.as_f64());
    format!("{}.{} = {value} outside the DBC range {}..={}", msg.name(), info.field, info.min, info.max)
}

/// `msg` with every value saturated into its range: the protocol's encoder saturates to
/// the DBC range, so a round trip through it clamps.
pub fn clamp(msg: &Msg) -> Msg {
    decode_any(&msg.encode()).unwrap_or(*msg)
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::{CanMessage, LeverEcho};

    #[test]
    fn lever_beyond_its_range_is_found_and_clamped_by_the_dbc_limits() {
        let mut f = LeverEcho { hoist: 0.5, trolley: 1.0, ..Default::default() }.encode();
        assert!(violations(&decode_any(&f).unwrap()).is_empty(), "1.0 is the top of the range, not beyond");
        f.data[0] = 0xF8; // hoist raw 0x7F8 = 2040 -> 2.04
        f.data[1] = (f.data[1] & 0xF0) | 0x07;
        let m = decode_any(&f).unwrap();
        let v = violations(&m);
        assert_eq!(v.len(), 1);
        assert_eq!(v[0].0.field, "hoist");
        assert_eq!(describe(&m, v[0].0, v[0].1), "LeverEcho.hoist = 2.040 outside the DBC range -1..=1");
        let Msg::LeverEcho(c) = clamp(&m) else { panic!("clamp keeps the message type") };
        assert_eq!((c.hoist, c.trolley), (1.0, 1.0));
        assert!(violations(&clamp(&m)).is_empty());
    }
}
