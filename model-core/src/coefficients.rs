//! Constants of the equations, computed once from a validated [`Params`] in the model's float.

use crate::params::Params;
use crate::real::Real;

/// Everything the derivative needs that does not change during a run.
#[derive(Clone, Copy, Debug)]
pub struct Coefficients<T> {
    pub m: T,
    pub inv_m: T,
    pub m_t: T,
    /// Gantry plus trolley, the mass the gantry drives move.
    pub m_gt: T,
    pub g: T,
    /// Load torque factors c = r/(j η): trolley, gantry, hoist.
    pub c: [T; 3],
    /// rpm per m/s: trolley, gantry, hoist (hoist positive when hoisting, i.e. for −l̇).
    pub kappa: [T; 3],
    /// Characteristic slopes k [N·m/rpm]: trolley, gantry, hoist.
    pub k: [T; 3],
    pub torque_max: [T; 3],
    pub torque_brake: [T; 3],
    /// 1 / D_i of the drive rows (D + u wᵀ): trolley I2κ2 + c_t m_t, gantry I3κ3 + c_g(m_g+m_t), hoist I1κ1.
    pub inv_d: [T; 3],
    /// Running resistance coefficients c2 (trolley), c3 (gantry).
    pub c_run: [T; 2],
    /// Own-weight running resistance at the motor: c_t c2 m_t g, c_g c3 (m_g + m_t) g [N·m].
    pub friction: [T; 2],
    /// Wind: factor·area for payload X, payload Y, trolley X, gantry Y.
    pub wind_px: T,
    pub wind_py: T,
    pub wind_t: T,
    pub wind_g: T,
    pub inv_eps: T,
    pub lock_speed: T,
    /// Equivalent rotor masses I κ / c (trolley, gantry, hoist), for energy checks.
    pub rotor_mass: [T; 3],
}

impl<T: Real> Coefficients<T> {
    /// Assumes `p` passed [`Params::validate`] (the model checks that before calling).
    pub fn new(p: &Params) -> Self {
        let f = T::from_f64;
        let drives = [&p.trolley, &p.gantry, &p.hoist];
        let c = drives.map(|d| d.load_factor());
        let kappa = drives.map(|d| d.kappa());
        let inertia = drives.map(|d| d.inertia());
        let m_t = p.structure.trolley_mass;
        let m_gt = p.structure.gantry_mass + m_t;
        let d =
            [inertia[0] * kappa[0] + c[0] * m_t, inertia[1] * kappa[1] + c[1] * m_gt, inertia[2] * kappa[2]];
        let w = p.environment.wind_factor;
        let pl = &p.payload;
        Coefficients {
            m: f(pl.mass()),
            inv_m: f(1.0 / pl.mass()),
            m_t: f(m_t),
            m_gt: f(m_gt),
            g: f(p.environment.g),
            c: c.map(f),
            kappa: kappa.map(f),
            k: drives.map(|d| f(d.k)),
            torque_max: drives.map(|d| f(d.torque_limit())),
            torque_brake: drives.map(|d| f(d.brake_torque())),
            inv_d: d.map(|d| f(1.0 / d)),
            c_run: [f(p.trolley_resistance.coefficient()), f(p.gantry_resistance.coefficient())],
            friction: [
                f(c[0] * p.trolley_resistance.coefficient() * m_t * p.environment.g),
                f(c[1] * p.gantry_resistance.coefficient() * m_gt * p.environment.g),
            ],
            wind_px: f(w * pl.length * pl.height),
            wind_py: f(w * pl.width * pl.height),
            wind_t: f(w * p.structure.trolley_area),
            wind_g: f(w * p.structure.gantry_area),
            inv_eps: f(1.0 / p.environment.sign_eps),
            lock_speed: f(p.environment.brake_lock_speed),
            rotor_mass: [0, 1, 2].map(|i| f(inertia[i] * kappa[i] / c[i])),
        }
    }
}
