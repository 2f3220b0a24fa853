//! The right-hand side: payload rows, drive rows and their closed-form solve (MODEL.md §2–5).

use crate::coefficients::Coefficients;
use crate::faults::Faults;
pub use crate::faults::{ANGLE_GUARD, ROPE_GUARD};
use crate::real::Real;
use crate::state::{idx, trig_of};
use nalgebra::SVector;

/// One drive row as evaluated in a stage: array order (trolley, gantry, hoist) = (ẍ, ÿ, l̈).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Row<T> {
    Motor {
        n0: T,
    },
    Brake,
    /// a_i given (0 for locked).
    Fixed {
        acc: T,
    },
}

/// The derivative and what falls out of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Eval<T: Real> {
    pub ds: SVector<T, 10>,
    /// Rope tension T \[N\].
    pub tension: T,
    /// Motor (or brake) torque, positive sense of each motor: trolley, gantry, hoist [N·m].
    pub torque: [T; 3],
    /// Motor speeds: trolley, gantry, hoist \[rpm\].
    pub speed_rpm: [T; 3],
    /// Horizontal wind forces on the payload \[N\].
    pub wind_force: [T; 2],
}

/// A drive row's motor (or brake) torque, its load torque at zero acceleration with the rope
/// at tension `t` (friction, wind, rope), and the tension's factor u_i (MODEL.md §5).
/// `i`: 0 trolley, 1 gantry, 2 hoist; `vel` its velocity (ẋ, ẏ, l̇), `lean` sinφ resp.
/// cosφ sinθ, `f_w` the wind force on the trolley resp. gantry. Shared with the elastic rope.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn drive_terms<T: Real>(
    c: &Coefficients<T>,
    i: usize,
    row: Row<T>,
    vel: T,
    speed: T,
    cpct: T,
    lean: T,
    t: T,
    f_w: T,
) -> (T, T, T) {
    // sg of the mechanism's speed in its motor's positive sense.
    let (sg, load, u) = if i < 2 {
        let sg = (vel * c.inv_eps).tanh();
        let s = c.c_run[i] * sg * cpct - lean;
        (sg, c.friction[i] * sg + c.c[i] * (s * t - f_w), -(c.c[i] * s))
    } else {
        (-(vel * c.inv_eps).tanh(), c.c[2] * t, c.c[2])
    };
    let torque = match row {
        Row::Motor { n0 } => {
            let tm = c.torque_max[i];
            (c.k[i] * (n0 - speed)).clamp_to(-tm, tm)
        }
        _ => -(c.torque_brake[i] * sg),
    };
    (torque, load, u)
}

/// Evaluates ṡ at `s`. Errors on the guards (l, φ, θ) and a singular system.
/// Inlined into the RK4 step: on the M4F a call and its spills cost more than the body.
#[inline(always)]
pub fn derivative<T: Real>(
    c: &Coefficients<T>,
    s: &SVector<T, 10>,
    rows: &[Row<T>; 3],
    wind: [T; 2],
) -> Result<Eval<T>, Faults> {
    derivative_with(c, s, None, rows, wind)
}

/// As [`derivative`], with (sinφ, cosφ, sinθ, cosθ) of `s` when already known (the step's
/// first stage is at the state whose payload position the controller asked for).
#[inline(always)]
pub(crate) fn derivative_with<T: Real>(
    c: &Coefficients<T>,
    s: &SVector<T, 10>,
    trig: Option<[T; 4]>,
    rows: &[Row<T>; 3],
    wind: [T; 2],
) -> Result<Eval<T>, Faults> {
    let xd = s[idx::XD];
    let yd = s[idx::YD];
    let l = s[idx::L];
    let ld = s[idx::LD];
    let phi = s[idx::PHI];
    let pd = s[idx::PHID];
    let th = s[idx::THETA];
    let td = s[idx::THETAD];

    // Negated comparisons so that NaN fails them too.
    if !(l >= T::from_f64(ROPE_GUARD)) {
        return Err(Faults::ROPE_TOO_SHORT);
    }
    let guard = T::from_f64(ANGLE_GUARD);
    if !(phi.abs() < guard && th.abs() < guard) {
        return Err(Faults::ANGLE_OUT_OF_RANGE);
    }

    let [sp, cp, st, ct] = match trig {
        Some(t) => t,
        None => trig_of(phi, th),
    };
    let g = c.g;
    let m = c.m;
    let cpct = cp * ct;
    let cpst = cp * st;

    // Wind relative to the moving bodies (MODEL.md §4).
    let vpx = xd + ld * sp + l * cp * pd;
    let vpy = yd + ld * cpst - l * sp * st * pd + l * cpct * td;
    let rx = wind[0] - vpx;
    let ry = wind[1] - vpy;
    let fx = c.wind_px * rx * rx.abs();
    let fy = c.wind_py * ry * ry.abs();
    let rt = wind[0] - xd;
    let rg = wind[1] - yd;
    let f_wt = c.wind_t * rt * rt.abs();
    let f_wg = c.wind_g * rg * rg.abs();

    let l_pd = l * pd;
    let l_td2 = l * td * td;
    let t0 = m * (g * cpct + l_pd * pd + cp * cp * l_td2) + fx * sp + fy * cpst;

    // Drive rows: D + u wᵀ with w = m (sinφ, cosφ sinθ, 1). A fixed (locked or
    // prescribed) row is just a_i = acc: its resistance and load terms are not needed.
    let speed = [c.kappa[0] * xd, c.kappa[1] * yd, -(c.kappa[2] * ld)];
    let mut z = [T::ZERO; 3];
    let mut q = [T::ZERO; 3];
    let mut torque = [T::ZERO; 3];
    let vel = [xd, yd, ld];
    let lean = [sp, cpst, T::ZERO];
    let f_w = [f_wt, f_wg, T::ZERO];
    for i in 0..3 {
        let row = rows[i];
        if let Row::Fixed { acc } = row {
            z[i] = acc;
            continue;
        }
        let (t, load, u) = drive_terms(c, i, row, vel[i], speed[i], cpct, lean[i], t0, f_w[i]);
        torque[i] = t;
        // The hoist motor's positive sense (hoisting) is −l̇.
        let zt = (t - load) * c.inv_d[i];
        z[i] = if i == 2 { -zt } else { zt };
        q[i] = u * c.inv_d[i];
    }
    let w = [m * sp, m * cpst, m];
    let wz = w[0] * z[0] + w[1] * z[1] + w[2] * z[2];
    let den = T::ONE + w[0] * q[0] + w[1] * q[1] + w[2] * q[2];
    if !(den.abs() > T::from_f64(1e-6)) {
        return Err(Faults::SINGULAR);
    }
    // Sherman–Morrison: wᵀa = wᵀz / (1 + wᵀq), a = z − q·wᵀa.
    let wa = wz / den;
    let a = [z[0] - q[0] * wa, z[1] - q[1] * wa, z[2] - q[2] * wa];
    let tension = t0 - wa;

    let inv_m = c.inv_m;
    let rhs_phi = -(T::TWO * ld * pd) - l_td2 * sp * cp - g * sp * ct + (fx * cp - fy * sp * st) * inv_m;
    let rhs_th = -(T::TWO * ld * cp * td) + T::TWO * sp * l_pd * td - g * st + fy * ct * inv_m;
    let inv_l = T::ONE / l;
    let phidd = (rhs_phi - cp * a[0] + sp * st * a[1]) * inv_l;
    let thdd = (rhs_th - ct * a[1]) * inv_l / cp;

    let ds = SVector::<T, 10>::from([xd, a[0], yd, a[1], ld, a[2], pd, phidd, td, thdd]);
    Ok(Eval { ds, tension, torque, speed_rpm: speed, wind_force: [fx, fy] })
}
