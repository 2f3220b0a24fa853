//! One value per mechanism: [`Axes`], the one axis order of the crate and of the firmware
//! (hoist, trolley, gantry, as MODEL.md §3 numbers them).

/// The three mechanisms (MODEL.md §3 numbering: 1 hoist, 2 trolley, 3 gantry).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mechanism {
    Hoist,
    Trolley,
    Gantry,
}

impl Mechanism {
    /// Every mechanism, in the axis order.
    pub const ALL: [Mechanism; 3] = [Mechanism::Hoist, Mechanism::Trolley, Mechanism::Gantry];

    /// The position in [`Mechanism::ALL`] (and in [`Axes::into_array`]).
    pub const fn index(self) -> usize {
        match self {
            Mechanism::Hoist => 0,
            Mechanism::Trolley => 1,
            Mechanism::Gantry => 2,
        }
    }
}

/// A value for each of the three mechanisms.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Axes<T> {
    pub hoist: T,
    pub trolley: T,
    pub gantry: T,
}

impl<T> Axes<T> {
    pub const fn new(hoist: T, trolley: T, gantry: T) -> Self {
        Axes { hoist, trolley, gantry }
    }
    /// The same value on every axis.
    pub fn splat(v: T) -> Self
    where
        T: Copy,
    {
        Axes { hoist: v, trolley: v, gantry: v }
    }
    /// From the state vector's order of the drive coordinates (x, y, l: trolley, gantry, hoist).
    pub fn from_state_order([trolley, gantry, hoist]: [T; 3]) -> Self {
        Axes { hoist, trolley, gantry }
    }
    /// `f` applied to each axis, in the order hoist, trolley, gantry.
    pub fn map<U>(self, mut f: impl FnMut(T) -> U) -> Axes<U> {
        let hoist = f(self.hoist);
        let trolley = f(self.trolley);
        let gantry = f(self.gantry);
        Axes { hoist, trolley, gantry }
    }
    /// Pairs each axis with the same axis of `o`.
    pub fn zip<U>(self, o: Axes<U>) -> Axes<(T, U)> {
        Axes {
            hoist: (self.hoist, o.hoist),
            trolley: (self.trolley, o.trolley),
            gantry: (self.gantry, o.gantry),
        }
    }
    pub fn each_ref(&self) -> Axes<&T> {
        Axes { hoist: &self.hoist, trolley: &self.trolley, gantry: &self.gantry }
    }
    pub fn each_mut(&mut self) -> Axes<&mut T> {
        Axes { hoist: &mut self.hoist, trolley: &mut self.trolley, gantry: &mut self.gantry }
    }
    /// The value of mechanism `m`.
    pub fn get(&self, m: Mechanism) -> &T {
        match m {
            Mechanism::Hoist => &self.hoist,
            Mechanism::Trolley => &self.trolley,
            Mechanism::Gantry => &self.gantry,
        }
    }
    pub fn get_mut(&mut self, m: Mechanism) -> &mut T {
        match m {
            Mechanism::Hoist => &mut self.hoist,
            Mechanism::Trolley => &mut self.trolley,
            Mechanism::Gantry => &mut self.gantry,
        }
    }
    /// `[hoist, trolley, gantry]`.
    pub fn into_array(self) -> [T; 3] {
        [self.hoist, self.trolley, self.gantry]
    }
    /// From `[hoist, trolley, gantry]`.
    pub fn from_array([hoist, trolley, gantry]: [T; 3]) -> Self {
        Axes { hoist, trolley, gantry }
    }
    /// Iterates hoist, trolley, gantry.
    pub fn iter(&self) -> core::array::IntoIter<&T, 3> {
        self.each_ref().into_array().into_iter()
    }
    /// True if `f` holds on any axis (every axis is evaluated).
    pub fn any(&self, mut f: impl FnMut(&T) -> bool) -> bool {
        let (h, t, g) = (f(&self.hoist), f(&self.trolley), f(&self.gantry));
        h || t || g
    }
    /// True if `f` holds on every axis (every axis is evaluated).
    pub fn all(&self, mut f: impl FnMut(&T) -> bool) -> bool {
        let (h, t, g) = (f(&self.hoist), f(&self.trolley), f(&self.gantry));
        h && t && g
    }
}

impl<T> core::ops::Index<Mechanism> for Axes<T> {
    type Output = T;
    fn index(&self, m: Mechanism) -> &T {
        self.get(m)
    }
}

impl<T> core::ops::IndexMut<Mechanism> for Axes<T> {
    fn index_mut(&mut self, m: Mechanism) -> &mut T {
        self.get_mut(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_is_hoist_trolley_gantry_everywhere() {
        let a = Axes::new(1, 2, 3);
        assert_eq!(a.into_array(), [1, 2, 3]);
        assert_eq!(Axes::from_array([1, 2, 3]), a);
        assert_eq!(Axes::from_state_order([2, 3, 1]), a, "state order is x (trolley), y (gantry), l (hoist)");
        assert_eq!(a[Mechanism::Hoist], 1);
        assert_eq!(a[Mechanism::Gantry], 3);
        let mut it = a.iter();
        assert_eq!((it.next(), it.next(), it.next(), it.next()), (Some(&1), Some(&2), Some(&3), None));
    }

    #[test]
    fn map_zip_and_predicates() {
        let mut seen = 0;
        let a = Axes::new(1, 2, 3).map(|v| {
            seen = seen * 10 + v;
            v * 10
        });
        assert_eq!(seen, 123, "map visits in axis order");
        assert_eq!(a, Axes::new(10, 20, 30));
        assert_eq!(a.zip(Axes::from_array(Mechanism::ALL)).gantry, (30, Mechanism::Gantry));
        assert_eq!(Mechanism::ALL.map(|m| a[m]), a.into_array());
        assert_eq!(Mechanism::ALL.map(Mechanism::index), [0, 1, 2]);
        assert!(a.any(|v| *v == 20) && !a.any(|v| *v == 5));
        assert!(a.all(|v| *v >= 10) && !a.all(|v| *v > 10));
        let mut b = Axes::splat(0);
        b[Mechanism::Trolley] = 7;
        *b.each_mut().hoist = 1;
        assert_eq!(b, Axes::new(1, 7, 0));
    }
}
