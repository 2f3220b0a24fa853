//! Fault flags: what the model reports instead of returning NaN/Inf or diverging, and the
//! envelope whose edges raise them.

/// The largest |φ|, |θ| the model accepts \[rad\].
pub const ANGLE_GUARD: f64 = 1.2;
/// The shortest rope the model accepts \[m\].
pub const ROPE_GUARD: f64 = 1.0;

/// A set of model faults (bit flags). Empty means healthy.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Faults(pub u8);

impl Faults {
    pub const NONE: Faults = Faults(0);
    /// Rope length below the 1 m guard.
    pub const ROPE_TOO_SHORT: Faults = Faults(1 << 0);
    /// |φ| or |θ| at or above the 1.2 rad guard.
    pub const ANGLE_OUT_OF_RANGE: Faults = Faults(1 << 1);
    /// The drive system matrix is (numerically) singular.
    pub const SINGULAR: Faults = Faults(1 << 2);
    /// An input (drive command, prescribed trajectory, wind) was NaN or infinite.
    pub const NON_FINITE_INPUT: Faults = Faults(1 << 3);
    /// The state became NaN or infinite (the step was rejected).
    pub const NON_FINITE_STATE: Faults = Faults(1 << 4);
    /// The parameter set given at construction did not validate.
    pub const BAD_PARAMS: Faults = Faults(1 << 5);

    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }
    pub const fn contains(self, other: Faults) -> bool {
        self.0 & other.0 == other.0 && other.0 != 0
    }
    pub const fn union(self, other: Faults) -> Faults {
        Faults(self.0 | other.0)
    }
}

impl core::ops::BitOr for Faults {
    type Output = Faults;
    fn bitor(self, rhs: Faults) -> Faults {
        self.union(rhs)
    }
}

impl core::ops::BitOrAssign for Faults {
    fn bitor_assign(&mut self, rhs: Faults) {
        *self = self.union(rhs);
    }
}

impl Faults {
    /// Each flag with its name, in bit order.
    pub const NAMED: [(Faults, &'static str); 6] = [
        (Faults::ROPE_TOO_SHORT, "rope too short"),
        (Faults::ANGLE_OUT_OF_RANGE, "swing angle out of range"),
        (Faults::SINGULAR, "singular drive system"),
        (Faults::NON_FINITE_INPUT, "non-finite input"),
        (Faults::NON_FINITE_STATE, "non-finite state"),
        (Faults::BAD_PARAMS, "invalid parameters"),
    ];
}

impl core::fmt::Display for Faults {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if self.is_empty() {
            return f.write_str("no fault");
        }
        let mut first = true;
        for (flag, name) in Faults::NAMED {
            if self.contains(flag) {
                if !first {
                    f.write_str(", ")?;
                }
                f.write_str(name)?;
                first = false;
            }
        }
        Ok(())
    }
}
