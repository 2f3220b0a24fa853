//! Fault flags: what the model reports instead of returning NaN/Inf or diverging.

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
