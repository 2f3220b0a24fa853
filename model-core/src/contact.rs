//! Landing contact (docs/CONTACT.md): the bay layout of support boxes, what lies under the
//! payload's footprint, and the elastic-rope model of a payload standing on or hanging just
//! above a support.
//!
//! Away from supports the rigid-rope model of MODEL.md runs. When the payload's bottom
//! reaches a support the model switches to 12 states — the drives `(x, ẋ, y, ẏ, l, l̇)` and the
//! payload's position and velocity — with a rope of stiffness E·A/l that only pulls
//! (T = max(0, m g + k (d − l) + c (ḋ − l̇)), so `l` keeps meaning the rope length under the
//! hanging load and the switch is continuous), a unilateral spring–damper support and a
//! stick–slip friction spring capped at μN. It switches back once the payload hangs
//! `release_height` above every support.

use crate::coefficients::{Coefficients, ContactCoefficients};
use crate::dynamics::{drive_terms, Row};
use crate::faults::Faults;
use crate::real::Real;
use nalgebra::SVector;

/// Supports a layout can hold.
pub const MAX_SUPPORTS: usize = 24;

/// A box something can be set down on: footprint `[x0, x1] × [y0, y1]` and top height \[m\].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Support<T> {
    pub x: [T; 2],
    pub y: [T; 2],
    pub top: T,
    /// A container the spreader can lock onto and lift (otherwise ground, chassis, hatch).
    pub container: bool,
}

impl<T: Real> Support<T> {
    /// Footprint centre (x, y).
    pub fn centre(&self) -> [T; 2] {
        [(self.x[0] + self.x[1]) * T::HALF, (self.y[0] + self.y[1]) * T::HALF]
    }
    fn is_valid(&self) -> bool {
        let finite = self.x[0].is_finite()
            && self.x[1].is_finite()
            && self.y[0].is_finite()
            && self.y[1].is_finite()
            && self.top.is_finite();
        finite && self.x[0] < self.x[1] && self.y[0] < self.y[1]
    }
}

/// Why a layout change was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LayoutError {
    /// Already [`MAX_SUPPORTS`] boxes.
    Full,
    /// A bound is not finite, or an extent is empty (x0 ≥ x1 or y0 ≥ y1).
    Invalid,
}

impl core::fmt::Display for LayoutError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            LayoutError::Full => "the layout is full",
            LayoutError::Invalid => "a support box must be finite with x0 < x1 and y0 < y1",
        })
    }
}

/// The support boxes of a bay, in insertion order (indices stay put until a removal).
#[derive(Clone, Copy, Debug)]
pub struct Layout<T> {
    boxes: [Support<T>; MAX_SUPPORTS],
    len: usize,
    max_top: T,
}

/// What lies under (and around) a footprint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Probe<T> {
    /// The highest overlapping support whose top is at most the bottom + margin: index, top.
    pub support: Option<(usize, T)>,
    /// An overlapping support's top is above the bottom + margin: the payload is in its side.
    pub collision: bool,
}

impl<T: Real> Default for Layout<T> {
    fn default() -> Self {
        Self::empty()
    }
}

impl<T: Real> Layout<T> {
    /// No supports: the payload never lands.
    pub fn empty() -> Self {
        let z = Support { x: [T::ZERO; 2], y: [T::ZERO; 2], top: T::ZERO, container: false };
        Layout { boxes: [z; MAX_SUPPORTS], len: 0, max_top: T::from_f64(-1e9) }
    }
    /// Adds a support; its index.
    pub fn push(&mut self, s: Support<T>) -> Result<usize, LayoutError> {
        if !s.is_valid() {
            return Err(LayoutError::Invalid);
        }
        let slot = self.boxes.get_mut(self.len).ok_or(LayoutError::Full)?;
        *slot = s;
        self.len += 1;
        self.max_top = self.max_top.max(s.top);
        Ok(self.len - 1)
    }
    /// Removes support `i`; later indices move down by one.
    pub fn remove(&mut self, i: usize) -> Option<Support<T>> {
        if i >= self.len {
            return None;
        }
        let s = self.boxes[i];
        self.boxes.copy_within(i + 1..self.len, i);
        self.len -= 1;
        self.max_top = self.supports().iter().fold(T::from_f64(-1e9), |m, b| m.max(b.top));
        Some(s)
    }
    pub fn supports(&self) -> &[Support<T>] {
        self.boxes.get(..self.len).unwrap_or(&[])
    }
    pub fn len(&self) -> usize {
        self.len
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// The highest top of all supports (−1e9 when empty).
    pub fn max_top(&self) -> T {
        self.max_top
    }

    /// Supports overlapping the footprint centred at `(px, py)` with half extents `half`,
    /// classified against the footprint's `bottom` height.
    pub fn probe(&self, px: T, py: T, half: [T; 2], bottom: T, margin: T) -> Probe<T> {
        let mut support: Option<(usize, T)> = None;
        let mut collision = false;
        for (i, b) in self.supports().iter().enumerate() {
            let overlap = px - half[0] < b.x[1]
                && px + half[0] > b.x[0]
                && py - half[1] < b.y[1]
                && py + half[1] > b.y[0];
            if !overlap {
                continue;
            }
            if b.top <= bottom + margin {
                if support.is_none_or(|(_, t)| b.top > t) {
                    support = Some((i, b.top));
                }
            } else {
                collision = true;
            }
        }
        Probe { support, collision }
    }
}

/// Index names of the elastic model's 12 states.
pub mod zdx {
    pub const X: usize = 0;
    pub const XD: usize = 1;
    pub const Y: usize = 2;
    pub const YD: usize = 3;
    pub const L: usize = 4;
    pub const LD: usize = 5;
    /// Payload position (x, y, z) and velocity.
    pub const P: usize = 6;
    pub const V: usize = 9;
}

/// The support under the payload during one step: its top and the friction anchor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Ground<T> {
    pub top: Option<T>,
    pub anchor: [T; 2],
}

/// The elastic model's derivative and its forces.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ElasticEval<T: Real> {
    pub dz: SVector<T, 12>,
    pub tension: T,
    /// Support normal force [N] and friction force (x, y) [N].
    pub normal: T,
    pub friction: [T; 2],
    pub torque: [T; 3],
    pub speed_rpm: [T; 3],
    pub wind_force: [T; 2],
}

/// Rope geometry from the suspension point to the payload.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Geometry<T> {
    /// Distance d and unit vector e = (P − S)/d = (sinφ, cosφ sinθ, −cosφ cosθ).
    pub d: T,
    pub e: [T; 3],
    /// ḋ and the payload velocity relative to the suspension point.
    pub dd: T,
    pub rel: [T; 3],
}

/// The geometry of state `z`; errors on the rope and angle guards of the rigid model.
pub fn geometry<T: Real>(c: &ContactCoefficients<T>, z: &SVector<T, 12>) -> Result<Geometry<T>, Faults> {
    let h = c.h;
    let r = [z[zdx::P] - z[zdx::X], z[zdx::P + 1] - z[zdx::Y], z[zdx::P + 2] - h];
    let d = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
    if !(d >= c.rope_guard) {
        return Err(Faults::ROPE_TOO_SHORT);
    }
    let inv = T::ONE / d;
    let e = [r[0] * inv, r[1] * inv, r[2] * inv];
    // The payload must hang below the suspension point within the rigid model's angle range
    // (cosφ cosθ > cos 1.2): −e_z is that product.
    if !(-e[2] > c.min_cos2) {
        return Err(Faults::ANGLE_OUT_OF_RANGE);
    }
    let rel = [z[zdx::V] - z[zdx::XD], z[zdx::V + 1] - z[zdx::YD], z[zdx::V + 2]];
    let dd = e[0] * rel[0] + e[1] * rel[1] + e[2] * rel[2];
    Ok(Geometry { d, e, dd, rel })
}

impl<T: Real> Geometry<T> {
    /// The rigid model's (φ, φ̇, θ, θ̇) of this geometry.
    pub fn angles(&self) -> [T; 4] {
        let [ex, ey, ez] = self.e;
        let cp = (ey * ey + ez * ez).sqrt();
        let phi = ex.atan2(cp);
        let theta = ey.atan2(-ez);
        let (st, ct) = (ey / cp, -ez / cp);
        let t = [self.rel[0] - self.dd * ex, self.rel[1] - self.dd * ey, self.rel[2] - self.dd * ez];
        let inv = T::ONE / (self.d * cp);
        [phi, t[0] * inv, theta, (ct * t[1] + st * t[2]) * inv]
    }
}

/// Rope tension of the elastic model: a rope that only pulls.
#[inline]
pub(crate) fn rope_tension<T: Real>(c: &Coefficients<T>, l: T, ld: T, g: &Geometry<T>) -> T {
    let inv_l = T::ONE / l;
    let k = c.contact.rope_ea * inv_l;
    let damp = c.contact.rope_c * inv_l.sqrt();
    (c.m * c.g + k * (g.d - l) + damp * (g.dd - ld)).max(T::ZERO)
}

/// Support normal force and friction on the payload of state `z`.
pub(crate) fn support_forces<T: Real>(
    c: &Coefficients<T>,
    z: &SVector<T, 12>,
    ground: &Ground<T>,
) -> (T, [T; 2]) {
    let cc = &c.contact;
    let Some(top) = ground.top else {
        return (T::ZERO, [T::ZERO; 2]);
    };
    let pen = top - (z[zdx::P + 2] - cc.bottom);
    if !(pen > T::ZERO) {
        return (T::ZERO, [T::ZERO; 2]);
    }
    let n = (cc.k_support * pen - cc.c_support * z[zdx::V + 2]).max(T::ZERO);
    let mut f = [
        -(cc.k_support * (z[zdx::P] - ground.anchor[0]) + cc.c_support * z[zdx::V]),
        -(cc.k_support * (z[zdx::P + 1] - ground.anchor[1]) + cc.c_support * z[zdx::V + 1]),
    ];
    let cap = cc.friction * n;
    let mag = (f[0] * f[0] + f[1] * f[1]).sqrt();
    if mag > cap {
        let s = if mag > T::ZERO { cap / mag } else { T::ZERO };
        f = [f[0] * s, f[1] * s];
    }
    (n, f)
}

/// ż of the elastic model (drive rows as in MODEL.md §5 with the tension known).
/// Inlined into the step like the rigid derivative: a call and its copies cost more on the M4F.
#[inline(always)]
pub(crate) fn elastic_derivative<T: Real>(
    c: &Coefficients<T>,
    z: &SVector<T, 12>,
    rows: &[Row<T>; 3],
    wind: [T; 2],
    ground: &Ground<T>,
) -> Result<ElasticEval<T>, Faults> {
    let (xd, yd, l, ld) = (z[zdx::XD], z[zdx::YD], z[zdx::L], z[zdx::LD]);
    if !(l >= c.contact.rope_guard) {
        return Err(Faults::ROPE_TOO_SHORT);
    }
    let geo = geometry(&c.contact, z)?;
    let tension = rope_tension(c, l, ld, &geo);
    let (normal, friction) = support_forces(c, z, ground);

    let v = [z[zdx::V], z[zdx::V + 1]];
    let rx = wind[0] - v[0];
    let ry = wind[1] - v[1];
    let fx = c.wind_px * rx * rx.abs();
    let fy = c.wind_py * ry * ry.abs();
    let rt = wind[0] - xd;
    let rg = wind[1] - yd;
    let f_wt = c.wind_t * rt * rt.abs();
    let f_wg = c.wind_g * rg * rg.abs();

    // The rope pulls the payload towards the suspension point (−T e) and the trolley
    // towards the payload: sinφ = e_x, cosφ sinθ = e_y, cosφ cosθ = −e_z.
    let [ex, ey, ez] = geo.e;
    let cpct = -ez;
    let speed = [c.kappa[0] * xd, c.kappa[1] * yd, -(c.kappa[2] * ld)];
    let vel = [xd, yd, ld];
    let lean = [ex, ey, T::ZERO];
    let f_w = [f_wt, f_wg, T::ZERO];
    // The same rows as the rigid derivative's loop, with the tension known. Not shared with
    // it: a common function cost the rigid RK4 step instructions it does not have to spare.
    let mut a = [T::ZERO; 3];
    let mut torque = [T::ZERO; 3];
    for i in 0..3 {
        let row = rows[i];
        if let Row::Fixed { acc } = row {
            a[i] = acc;
            continue;
        }
        let (t, load, _) = drive_terms(c, i, row, vel[i], speed[i], cpct, lean[i], tension, f_w[i]);
        torque[i] = t;
        let at = (t - load) * c.inv_d[i];
        a[i] = if i == 2 { -at } else { at };
    }
    let inv_m = c.inv_m;
    let acc = [
        (fx + friction[0] - tension * ex) * inv_m,
        (fy + friction[1] - tension * ey) * inv_m,
        (normal - tension * ez) * inv_m - c.g,
    ];
    let dz = SVector::<T, 12>::from([
        xd,
        a[0],
        yd,
        a[1],
        ld,
        a[2],
        z[zdx::V],
        z[zdx::V + 1],
        z[zdx::V + 2],
        acc[0],
        acc[1],
        acc[2],
    ]);
    Ok(ElasticEval { dz, tension, normal, friction, torque, speed_rpm: speed, wind_force: [fx, fy] })
}

/// Contact as of the last step, for the controller, the scorer and the visual PC.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact<T> {
    /// The elastic-rope model is running (the payload is on or near a support).
    pub elastic: bool,
    /// The support carries the payload (normal force > 0).
    pub landed: bool,
    /// Index of the support under the footprint (the one it stands on when landed).
    pub support: Option<usize>,
    /// Payload bottom minus that support's top \[m\] (negative: penetration).
    pub clearance: Option<T>,
    pub normal_force: T,
    /// The rope carries no tension.
    pub slack: bool,
    /// Touched down and not 10 mm clear since: `landed` without the support spring's
    /// micro-bounces (for indicator lights and scoring).
    pub down: bool,
    /// The footprint is in the side of a support higher than its bottom.
    pub collision: bool,
    /// Downward payload speed at the last touch-down [m/s] and touch-downs so far.
    pub touchdown_speed: T,
    pub touchdowns: u32,
}

impl<T: Real> Default for Contact<T> {
    fn default() -> Self {
        Contact {
            elastic: false,
            landed: false,
            support: None,
            clearance: None,
            normal_force: T::ZERO,
            slack: false,
            down: false,
            collision: false,
            touchdown_speed: T::ZERO,
            touchdowns: 0,
        }
    }
}

/// Why the spreader could not take or leave a container.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LoadError {
    /// The spreader is not standing on a support.
    NotLanded,
    /// It stands on something that is not a container.
    NotAContainer,
    /// A container is already on (attach) or none is (detach).
    AlreadyLoaded,
    NotLoaded,
    /// The layout has no room for the set-down container.
    LayoutFull,
}

impl core::fmt::Display for LoadError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            LoadError::NotLanded => "the spreader is not landed",
            LoadError::NotAContainer => "the spreader is not on a container",
            LoadError::AlreadyLoaded => "a container is already on the spreader",
            LoadError::NotLoaded => "no container is on the spreader",
            LoadError::LayoutFull => "no room in the layout for the container",
        })
    }
}
