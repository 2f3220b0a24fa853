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
    /// A container hangs on the spreader (the mass and windage above include it).
    pub loaded: bool,
    /// Landing contact (docs/CONTACT.md).
    pub contact: ContactCoefficients<T>,
}

/// Constants of the landing contact for the current load.
#[derive(Clone, Copy, Debug)]
pub struct ContactCoefficients<T> {
    /// Suspension point height H \[m\].
    pub h: T,
    /// Rope axial stiffness E·A \[N\] (k = E·A / l).
    pub rope_ea: T,
    /// Rope damping 2ζ√(E·A·m): the damping coefficient is this times √(1/l) [N·s/m].
    pub rope_c: T,
    /// Support stiffness m ω² [N/m] and damping 2ζ m ω [N·s/m], normal and tangential.
    pub k_support: T,
    pub c_support: T,
    pub friction: T,
    pub release_height: T,
    pub collision_margin: T,
    /// Payload point down to the bottom of what hangs on the rope \[m\].
    pub bottom: T,
    /// Half extents of the footprint along X (width) and Y (length) \[m\].
    pub half: [T; 2],
    /// The rigid model's guards in the elastic one: cos²(1.2 rad) (cosφ cosθ must exceed it)
    /// and the shortest rope \[m\]. Kept here: libm's f64 cos is software on the M4F.
    pub min_cos2: T,
    pub rope_guard: T,
}

impl<T: Real> Coefficients<T> {
    /// Assumes `p` passed [`Params::validate`] (the model checks that before calling).
    /// The payload is the spreader with a container on it.
    pub fn new(p: &Params) -> Self {
        Self::for_load(p, true)
    }

    /// As [`Coefficients::new`] with or without the container on the spreader: the empty
    /// spreader's mass is `spreader_mass` and its windage is its frame (length × height).
    pub fn for_load(p: &Params, loaded: bool) -> Self {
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
        let ct = &p.contact;
        let (mass, height) =
            if loaded { (pl.mass(), pl.height) } else { (pl.spreader_mass, ct.spreader_height) };
        let bottom = ct.spreader_height + if loaded { pl.height } else { 0.0 };
        let wn = ct.support_frequency;
        Coefficients {
            m: f(mass),
            inv_m: f(1.0 / mass),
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
            wind_px: f(w * pl.length * height),
            wind_py: f(w * pl.width * height),
            wind_t: f(w * p.structure.trolley_area),
            wind_g: f(w * p.structure.gantry_area),
            inv_eps: f(1.0 / p.environment.sign_eps),
            lock_speed: f(p.environment.brake_lock_speed),
            rotor_mass: [0, 1, 2].map(|i| f(inertia[i] * kappa[i] / c[i])),
            loaded,
            contact: ContactCoefficients {
                h: f(p.structure.suspension_height),
                rope_ea: f(ct.rope_ea),
                rope_c: f(2.0 * ct.rope_damping * libm::sqrt(ct.rope_ea * mass)),
                k_support: f(mass * wn * wn),
                c_support: f(2.0 * ct.support_damping * mass * wn),
                friction: f(ct.friction),
                release_height: f(ct.release_height),
                collision_margin: f(ct.collision_margin),
                bottom: f(bottom),
                half: [f(0.5 * pl.width), f(0.5 * pl.length)],
                min_cos2: f(libm::cos(crate::faults::ANGLE_GUARD) * libm::cos(crate::faults::ANGLE_GUARD)),
                rope_guard: f(crate::faults::ROPE_GUARD),
            },
        }
    }
}
