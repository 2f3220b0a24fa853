//! The integrator: fixed-step classical RK4 over integer ticks, mode logic, guards.

use crate::axes::Axes;
use crate::coefficients::Coefficients;
use crate::contact::{
    elastic_derivative, geometry, rope_tension, support_forces, zdx, Contact, ElasticEval, Ground, Layout,
    LoadError, Support,
};
use crate::dynamics::{derivative, derivative_with, Eval, Row};
use crate::faults::Faults;
use crate::inputs::{Inputs, Mode};
use crate::params::{ParamError, Params};
use crate::real::Real;
use crate::state::{idx, State};
use core::cell::Cell;
use nalgebra::SVector;

/// What a mechanism is doing in the current step (a braking one may have locked).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Effective {
    Motor,
    Braking,
    #[default]
    Locked,
    Prescribed,
}

/// Outputs of one evaluation: at the state the step started from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outputs<T: Real> {
    /// Rope tension \[N\].
    pub tension: T,
    /// Motor torques, each in its motor's positive sense [N·m].
    pub torque: Axes<T>,
    /// Motor speeds \[rpm\] (hoist positive hoisting).
    pub rpm: Axes<T>,
    /// Accelerations (ẍ, ÿ, l̈, φ̈, θ̈).
    pub acc: [T; 5],
    /// Wind force on the payload (X, Y) \[N\].
    pub wind_force: [T; 2],
    /// Mode each mechanism was in.
    pub modes: Axes<Effective>,
}

/// The crane model stepping at a fixed dt.
#[derive(Clone, Debug)]
pub struct Model<T: Real> {
    params: Params,
    coeffs: Coefficients<T>,
    state: State<T>,
    comp: SVector<T, 10>,
    dt: T,
    dt_s: f64,
    tick: u64,
    locked_by_brake: [bool; 3],
    faults: Faults,
    /// The state is finite. Checked where a state comes in from outside; a step's result
    /// is checked before it is kept, so the tick path need not test the old state again.
    state_finite: bool,
    layout: Layout<T>,
    phase: Phase<T>,
    contact: Contact<T>,
    /// The payload has been clear of supports since its last touch-down (micro-bounces of
    /// the support spring are not new touch-downs).
    airborne: bool,
    /// Payload position and velocity of the current state, computed on first use: the
    /// controller asks several times a tick, the model-only step never.
    kin: Cell<Option<([T; 3], [T; 3])>>,
    /// (sinφ, cosφ, sinθ, cosθ) of the current state, kept by the hanging kinematics for
    /// the next step's first stage.
    trig: TrigCache<T>,
}

/// The kinematics' sin/cos, reused by the next step's first stage. On the host this spares
/// the first stage's sin/cos (docs/PERFORMANCE.md has the gain). On the
/// Cortex-M4F the cached path costs the model-only RK4 step more instructions than it
/// saves (its worst case would pass the 2 000 budget), so there it holds nothing and
/// occupies no RAM. The values are the same either way (the same kernel on the same
/// angles): host and target stay bit-identical.
#[derive(Clone, Debug, Default)]
struct TrigCache<T: Real> {
    #[cfg(not(target_os = "none"))]
    cell: Cell<Option<[T; 4]>>,
    _t: core::marker::PhantomData<T>,
}

impl<T: Real> TrigCache<T> {
    #[inline(always)]
    fn get(&self) -> Option<[T; 4]> {
        #[cfg(not(target_os = "none"))]
        return self.cell.get();
        #[cfg(target_os = "none")]
        None
    }
    #[inline(always)]
    fn set(&self, _trig: Option<[T; 4]>) {
        #[cfg(not(target_os = "none"))]
        self.cell.set(_trig);
    }
}

/// Clearance that makes the payload airborne again [m].
const AIRBORNE: f64 = 0.01;

/// Which model the payload is in (docs/CONTACT.md).
#[derive(Clone, Copy, Debug)]
enum Phase<T: Real> {
    /// Rigid rope, MODEL.md.
    Hanging,
    /// Elastic rope and support contact: the 12 states, their summation remainders, the
    /// friction anchor and the angle rates of the previous step (for φ̈, θ̈).
    Elastic { z: SVector<T, 12>, comp: SVector<T, 12>, anchor: [T; 2], rates: [T; 2] },
}

/// Default step: 1 ms, the controller's tick.
pub const DT: f64 = 1e-3;

impl<T: Real> Model<T> {
    /// A model of `params` (validated) starting at `initial`, stepping 1 ms.
    pub fn new(params: Params, initial: State<T>) -> Result<Self, ParamError> {
        Self::with_step(params, initial, DT)
    }

    /// As [`Model::new`] with step `dt` seconds (tests of convergence use other steps).
    pub fn with_step(params: Params, initial: State<T>, dt: f64) -> Result<Self, ParamError> {
        params.validate()?;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(ParamError { field: "dt", problem: crate::params::Problem::NotPositive, value: dt });
        }
        Ok(Model {
            params,
            coeffs: Coefficients::new(&params),
            state: initial,
            comp: SVector::from_element(T::ZERO),
            dt: T::from_f64(dt),
            dt_s: dt,
            tick: 0,
            locked_by_brake: [false; 3],
            faults: Faults::NONE,
            state_finite: initial.is_finite(),
            layout: Layout::empty(),
            phase: Phase::Hanging,
            contact: Contact::default(),
            airborne: true,
            kin: Cell::new(None),
            trig: TrigCache::default(),
        })
    }

    pub fn params(&self) -> &Params {
        &self.params
    }
    pub fn coefficients(&self) -> &Coefficients<T> {
        &self.coeffs
    }
    pub fn state(&self) -> &State<T> {
        &self.state
    }
    /// Replaces the state (e.g. a scenario start), payload hanging on a taut rope; clears the
    /// summation remainders and the contact.
    pub fn set_state(&mut self, s: State<T>) {
        self.state = s;
        self.state_finite = s.is_finite();
        self.comp = SVector::from_element(T::ZERO);
        self.phase = Phase::Hanging;
        self.contact = Contact::default();
        self.airborne = true;
        self.forget_kinematics();
    }
    /// The supports the payload can land on (none by default).
    pub fn layout(&self) -> &Layout<T> {
        &self.layout
    }
    /// Replaces the supports; takes effect from the next step.
    pub fn set_layout(&mut self, layout: Layout<T>) {
        self.layout = layout;
    }
    /// Contact as of the last step.
    pub fn contact(&self) -> &Contact<T> {
        &self.contact
    }
    /// A container hangs on the spreader.
    pub fn loaded(&self) -> bool {
        self.coeffs.loaded
    }
    /// Payload velocity in the ground frame.
    pub fn payload_velocity(&self) -> [T; 3] {
        self.kinematics().1
    }

    fn kinematics(&self) -> ([T; 3], [T; 3]) {
        if let Some(k) = self.kin.get() {
            return k;
        }
        let k = match &self.phase {
            Phase::Elastic { z, .. } => {
                ([z[zdx::P], z[zdx::P + 1], z[zdx::P + 2]], [z[zdx::V], z[zdx::V + 1], z[zdx::V + 2]])
            }
            Phase::Hanging => {
                let trig = self.state.trig();
                self.trig.set(Some(trig));
                self.state.payload_kinematics(self.coeffs.contact.h, trig)
            }
        };
        self.kin.set(Some(k));
        k
    }

    /// The state changed: its kinematics and sin/cos are computed again when asked for.
    fn forget_kinematics(&self) {
        self.kin.set(None);
        self.trig.set(None);
    }

    /// Sets whether a container hangs on the spreader, for a scenario's start (the
    /// twistlocks are [`Model::attach`] and [`Model::detach`]).
    pub fn set_load(&mut self, loaded: bool) {
        if loaded != self.coeffs.loaded {
            self.change_load(loaded);
        }
    }

    /// Twistlocks locked on the container the landed spreader stands on: the container
    /// leaves the layout and becomes part of the payload.
    pub fn attach(&mut self) -> Result<Support<T>, LoadError> {
        if self.coeffs.loaded {
            return Err(LoadError::AlreadyLoaded);
        }
        let i = match (self.contact.landed, self.contact.support) {
            (true, Some(i)) => i,
            _ => return Err(LoadError::NotLanded),
        };
        match self.layout.supports().get(i) {
            Some(b) if b.container => {}
            _ => return Err(LoadError::NotAContainer),
        }
        let b = self.layout.remove(i).ok_or(LoadError::NotAContainer)?;
        self.change_load(true);
        self.contact.support = None;
        Ok(b)
    }

    /// Twistlocks opened with the landed container: it stays where it stands, as a support
    /// of the layout; the payload is the empty spreader again.
    pub fn detach(&mut self) -> Result<Support<T>, LoadError> {
        if !self.coeffs.loaded {
            return Err(LoadError::NotLoaded);
        }
        if !self.contact.landed {
            return Err(LoadError::NotLanded);
        }
        let p = self.payload_position();
        let [hx, hy] = self.coeffs.contact.half;
        let b = Support {
            x: [p[0] - hx, p[0] + hx],
            y: [p[1] - hy, p[1] + hy],
            top: p[2] - T::from_f64(self.params.contact.spreader_height),
            container: true,
        };
        let i = self.layout.push(b).map_err(|_| LoadError::LayoutFull)?;
        self.change_load(false);
        self.contact.support = Some(i);
        Ok(b)
    }

    /// New mass and geometry, keeping the rope's unstretched length: l (the length under the
    /// hanging load) becomes l (1 − m g/EA) / (1 − m' g/EA).
    fn change_load(&mut self, loaded: bool) {
        let old = self.coeffs.m.to_f64();
        self.coeffs = Coefficients::for_load(&self.params, loaded);
        let new = self.coeffs.m.to_f64();
        let g_ea = self.params.environment.g / self.params.contact.rope_ea;
        let f = T::from_f64((1.0 - old * g_ea) / (1.0 - new * g_ea));
        self.forget_kinematics();
        self.state.0[idx::L] *= f;
        self.comp[idx::L] = T::ZERO;
        if let Phase::Elastic { z, comp, .. } = &mut self.phase {
            z[zdx::L] *= f;
            comp[zdx::L] = T::ZERO;
        }
    }
    /// Steps taken so far.
    pub fn tick(&self) -> u64 {
        self.tick
    }
    /// Simulated time tick·dt \[s\], computed from the integer count.
    pub fn time(&self) -> f64 {
        self.tick as f64 * self.dt_s
    }
    /// Faults seen since the last [`Model::clear_faults`].
    pub fn faults(&self) -> Faults {
        self.faults
    }
    pub fn clear_faults(&mut self) {
        self.faults = Faults::NONE;
    }
    /// The payload point (the rope's end at the spreader) in the ground frame.
    pub fn payload_position(&self) -> [T; 3] {
        self.kinematics().0
    }

    /// Outputs at the current state under `inputs`, without stepping.
    pub fn evaluate(&self, inputs: &Inputs<T>) -> Result<Outputs<T>, Faults> {
        if !inputs.is_finite() {
            return Err(Faults::NON_FINITE_INPUT);
        }
        if !self.state_finite {
            return Err(Faults::NON_FINITE_STATE);
        }
        let mut s = self.state;
        let mut locked = self.locked_by_brake;
        let (rows, _, _, modes) = self.rows(inputs, &mut s, &mut locked);
        if let Phase::Elastic { z, anchor, .. } = self.phase {
            let z = with_drive_velocities(z, &s);
            let ground = Ground { top: self.contact.support.and_then(|i| self.top(i)), anchor };
            let e = elastic_derivative(&self.coeffs, &z, &rows, inputs.wind, &ground)?;
            return Ok(elastic_outputs(&e, modes, [T::ZERO; 2]));
        }
        let e = derivative(&self.coeffs, &s.0, &rows, inputs.wind)?;
        Ok(outputs(&e, modes))
    }

    /// One RK4 step of dt under `inputs` (held over the step). On a fault the state is
    /// left as it was, the fault is latched and returned.
    pub fn step(&mut self, inputs: &Inputs<T>) -> Result<Outputs<T>, Faults> {
        match self.try_step(inputs) {
            Ok(o) => Ok(o),
            Err(f) => {
                self.faults |= f;
                Err(f)
            }
        }
    }

    fn try_step(&mut self, inputs: &Inputs<T>) -> Result<Outputs<T>, Faults> {
        if !inputs.is_finite() {
            return Err(Faults::NON_FINITE_INPUT);
        }
        if !self.state_finite {
            return Err(Faults::NON_FINITE_STATE);
        }
        let mut s0 = self.state;
        let mut locked = self.locked_by_brake;
        let (rows0, rows_mid, rows1, modes) = self.rows(inputs, &mut s0, &mut locked);
        if let Phase::Elastic { z, comp, anchor, rates } = self.phase {
            let rows = [rows0, rows_mid, rows1];
            return self.elastic_step(
                inputs,
                with_drive_velocities(z, &s0),
                comp,
                anchor,
                rates,
                rows,
                modes,
                locked,
            );
        }
        let c = &self.coeffs;
        let w = inputs.wind;
        let h = self.dt;
        let h2 = h * T::HALF;

        let k1 = derivative_with(c, &s0.0, self.trig.get(), &rows0, w)?;
        let k2 = derivative(c, &(s0.0 + k1.ds * h2), &rows_mid, w)?;
        let k3 = derivative(c, &(s0.0 + k2.ds * h2), &rows_mid, w)?;
        let k4 = derivative(c, &(s0.0 + k3.ds * h), &rows1, w)?;
        let inc = (k1.ds + (k2.ds + k3.ds) * T::TWO + k4.ds) * (h / T::from_f64(6.0));

        // Compensated (Kahan) summation of every state: in f32 the increments are 1e-4 to
        // 1e-6 of the states (φ̇ ≈ 0.05 rad/s gains ~3e-5 per 1 ms step), so plain addition
        // loses up to 5e-5 of each increment to rounding, a swing-frequency error of ~1e-5.
        let y = inc - self.comp;
        let next = s0.0 + y;
        let comp = (next - s0.0) - y;
        let mut next = State(next);
        let mut comp = comp;
        self.apply_prescribed(inputs, &mut next, &mut comp);
        if !next.is_finite() {
            return Err(Faults::NON_FINITE_STATE);
        }
        self.state = next;
        self.comp = comp;
        self.locked_by_brake = locked;
        self.tick += 1;
        self.forget_kinematics();
        // Cheap test on the hot path; the probe itself stays out of line.
        let slack = k1.tension < T::ZERO;
        if slack || !self.layout.is_empty() {
            self.probe_hanging(slack);
        }
        Ok(outputs(&k1, modes))
    }

    fn top(&self, i: usize) -> Option<T> {
        self.layout.supports().get(i).map(|b| b.top)
    }

    /// After a rigid step: what is under the payload. A touch-down, or a rope that would
    /// have to push (`slack`: the drum decelerates the load faster than gravity), starts the
    /// elastic model.
    #[inline(never)]
    fn probe_hanging(&mut self, slack: bool) {
        let cc = self.coeffs.contact;
        let (p, v) = self.kinematics();
        let bottom = p[2] - cc.bottom;
        let mut touch = None;
        if bottom > self.layout.max_top() + cc.release_height {
            // Far above everything: nothing to report.
            let c = self.contact;
            self.contact = Contact {
                touchdowns: c.touchdowns,
                touchdown_speed: c.touchdown_speed,
                ..Contact::default()
            };
            self.airborne = true;
        } else {
            let probe = self.layout.probe(p[0], p[1], cc.half, bottom, cc.collision_margin);
            let c = &mut self.contact;
            c.collision = probe.collision;
            c.support = probe.support.map(|(i, _)| i);
            c.clearance = probe.support.map(|(_, top)| bottom - top);
            c.slack = false;
            c.landed = false;
            c.normal_force = T::ZERO;
            if c.clearance.is_none_or(|cl| cl > T::from_f64(AIRBORNE)) {
                self.airborne = true;
            }
            c.down = !self.airborne;
            touch = probe.support.map(|(_, top)| top).filter(|top| bottom <= *top);
        }
        if touch.is_none() && !slack {
            return;
        }
        let top = touch.unwrap_or(bottom);
        let mut z = SVector::<T, 12>::from_element(T::ZERO);
        for k in 0..6 {
            z[k] = self.state.0[k];
        }
        // A state that starts more than 5 mm inside a support (not a landing from above
        // within a step) is put onto its top rather than launched by the contact spring.
        let pz = if top - bottom > T::from_f64(0.005) { top + cc.bottom } else { p[2] };
        for (k, val) in [p[0], p[1], pz, v[0], v[1], v[2]].into_iter().enumerate() {
            z[zdx::P + k] = val;
        }
        let c = &mut self.contact;
        if touch.is_some() && self.airborne {
            c.touchdowns += 1;
            c.touchdown_speed = -v[2];
            self.airborne = false;
        }
        c.down = !self.airborne;
        c.elastic = true;
        let rates = [self.state.phid(), self.state.thetad()];
        self.phase = Phase::Elastic { z, comp: SVector::from_element(T::ZERO), anchor: [p[0], p[1]], rates };
    }

    /// One RK4 step of the elastic model (docs/CONTACT.md).
    #[allow(clippy::too_many_arguments)]
    fn elastic_step(
        &mut self,
        inputs: &Inputs<T>,
        z0: SVector<T, 12>,
        comp: SVector<T, 12>,
        mut anchor: [T; 2],
        rates: [T; 2],
        rows: [[Row<T>; 3]; 3],
        modes: Axes<Effective>,
        locked: [bool; 3],
    ) -> Result<Outputs<T>, Faults> {
        let c = &self.coeffs;
        let cc = &c.contact;
        let w = inputs.wind;
        let h = self.dt;
        let h2 = h * T::HALF;
        let ground = Ground { top: self.contact.support.and_then(|i| self.top(i)), anchor };
        let [r0, rm, r1] = rows;
        let k1 = elastic_derivative(c, &z0, &r0, w, &ground)?;
        let k2 = elastic_derivative(c, &(z0 + k1.dz * h2), &rm, w, &ground)?;
        let k3 = elastic_derivative(c, &(z0 + k2.dz * h2), &rm, w, &ground)?;
        let k4 = elastic_derivative(c, &(z0 + k3.dz * h), &r1, w, &ground)?;
        let inc = (k1.dz + (k2.dz + k3.dz) * T::TWO + k4.dz) * (h / T::from_f64(6.0));
        let y = inc - comp;
        let mut z = z0 + y;
        let mut comp = (z - z0) - y;
        set_prescribed(inputs, z.as_mut_slice(), comp.as_mut_slice());
        if !z.iter().all(|v| v.is_finite()) {
            return Err(Faults::NON_FINITE_STATE);
        }
        let geo = geometry(cc, &z)?;
        let [phi, phid, theta, thetad] = geo.angles();

        // What is under the payload now, the forces there, and the friction anchor.
        let bottom = z[zdx::P + 2] - cc.bottom;
        let probe = self.layout.probe(z[zdx::P], z[zdx::P + 1], cc.half, bottom, cc.collision_margin);
        let top = probe.support.map(|(_, t)| t);
        let (normal, _) = support_forces(c, &z, &Ground { top, anchor });
        let landed = normal > T::ZERO;
        if landed {
            // Slipping: the anchor follows so that the friction spring sits at μN.
            let d = [z[zdx::P] - anchor[0], z[zdx::P + 1] - anchor[1]];
            let stretch = (d[0] * d[0] + d[1] * d[1]).sqrt() * cc.k_support;
            let cap = cc.friction * normal;
            if stretch > cap && stretch > T::ZERO {
                let s = T::ONE - cap / stretch;
                anchor = [anchor[0] + d[0] * s, anchor[1] + d[1] * s];
            }
        } else {
            anchor = [z[zdx::P], z[zdx::P + 1]];
        }
        let tension = rope_tension(c, z[zdx::L], z[zdx::LD], &geo);

        let contact = &mut self.contact;
        if landed && !contact.landed && self.airborne {
            contact.touchdowns += 1;
            contact.touchdown_speed = -z0[zdx::V + 2];
            self.airborne = false;
        }
        if top.is_none_or(|t| bottom - t > T::from_f64(AIRBORNE)) {
            self.airborne = true;
        }
        contact.down = !self.airborne;
        contact.elastic = true;
        contact.landed = landed;
        contact.support = probe.support.map(|(i, _)| i);
        contact.clearance = top.map(|t| bottom - t);
        contact.normal_force = normal;
        contact.slack = !(tension > T::ZERO);
        contact.collision = probe.collision;

        let mut s = State(SVector::from_element(T::ZERO));
        for k in 0..6 {
            s.0[k] = z[k];
        }
        s.0[idx::PHI] = phi;
        s.0[idx::PHID] = phid;
        s.0[idx::THETA] = theta;
        s.0[idx::THETAD] = thetad;
        let inv_h = T::ONE / h;
        let acc = [(phid - rates[0]) * inv_h, (thetad - rates[1]) * inv_h];

        // Back to the rigid rope once clear of supports with the rope carrying the load.
        let released = !landed
            && tension > c.m * c.g * T::HALF
            && contact.clearance.is_none_or(|c| c > cc.release_height);
        if released {
            // Back to the rigid rope: its length is the distance now.
            s.0[idx::L] = geo.d;
            s.0[idx::LD] = geo.dd;
            contact.elastic = false;
            self.phase = Phase::Hanging;
            self.comp = SVector::from_element(T::ZERO);
        } else {
            self.phase = Phase::Elastic { z, comp, anchor, rates: [phid, thetad] };
        }
        self.state = s;
        self.locked_by_brake = locked;
        self.tick += 1;
        self.forget_kinematics();
        Ok(elastic_outputs(&k1, modes, acc))
    }

    /// The rows for the step's start, middle and end, with locked velocities zeroed in `s`.
    #[allow(clippy::type_complexity)]
    fn rows(
        &self,
        inputs: &Inputs<T>,
        s: &mut State<T>,
        locked: &mut [bool; 3],
    ) -> ([Row<T>; 3], [Row<T>; 3], [Row<T>; 3], Axes<Effective>) {
        // Array order (trolley, gantry, hoist) as the drive rows.
        let modes = [&inputs.trolley, &inputs.gantry, &inputs.hoist];
        let vel_idx = [idx::XD, idx::YD, idx::LD];
        let sense = [T::ONE, T::ONE, -T::ONE];
        let lock_speed = self.coeffs.lock_speed;
        let fixed0 = Row::Fixed { acc: T::ZERO };
        let mut r0 = [fixed0; 3];
        let mut rm = [fixed0; 3];
        let mut r1 = [fixed0; 3];
        let mut eff = [Effective::Locked; 3];
        for i in 0..3 {
            let (a, b, e) = match *modes[i] {
                Mode::Motor { n0 } => {
                    locked[i] = false;
                    (Row::Motor { n0 }, Row::Motor { n0 }, Effective::Motor)
                }
                Mode::Braking => {
                    let v = sense[i] * s.0.get(vel_idx[i]).copied().unwrap_or(T::ZERO);
                    if locked[i] || v.abs() < lock_speed {
                        locked[i] = true;
                        zero(s, vel_idx[i]);
                        (fixed0, fixed0, Effective::Locked)
                    } else {
                        (Row::Brake, Row::Brake, Effective::Braking)
                    }
                }
                Mode::Locked => {
                    locked[i] = false;
                    zero(s, vel_idx[i]);
                    (fixed0, fixed0, Effective::Locked)
                }
                Mode::Prescribed(p) => {
                    locked[i] = false;
                    r0[i] = Row::Fixed { acc: p.acc_start };
                    rm[i] = Row::Fixed { acc: (p.acc_start + p.acc_end) * T::HALF };
                    r1[i] = Row::Fixed { acc: p.acc_end };
                    eff[i] = Effective::Prescribed;
                    continue;
                }
            };
            r0[i] = a;
            rm[i] = b;
            r1[i] = b;
            eff[i] = e;
        }
        (r0, rm, r1, Axes::from_state_order(eff))
    }

    fn apply_prescribed(&self, inputs: &Inputs<T>, s: &mut State<T>, comp: &mut SVector<T, 10>) {
        set_prescribed(inputs, s.0.as_mut_slice(), comp.as_mut_slice());
    }
}

/// Puts the prescribed mechanisms at their end-of-step position and velocity (indices of the
/// drive states, the same in the rigid and the elastic state vectors).
fn set_prescribed<T: Real>(inputs: &Inputs<T>, s: &mut [T], comp: &mut [T]) {
    for (m, pos, vel) in [
        (&inputs.trolley, idx::X, idx::XD),
        (&inputs.gantry, idx::Y, idx::YD),
        (&inputs.hoist, idx::L, idx::LD),
    ] {
        if let Mode::Prescribed(p) = m {
            for (i, v) in [(pos, p.pos_end), (vel, p.vel_end)] {
                if let (Some(s), Some(c)) = (s.get_mut(i), comp.get_mut(i)) {
                    *s = v;
                    *c = T::ZERO;
                }
            }
        }
    }
}

/// Zeroes state `k` (checked: no panic path for an index the compiler cannot see through).
fn zero<T: Real>(s: &mut State<T>, k: usize) {
    if let Some(v) = s.0.get_mut(k) {
        *v = T::ZERO;
    }
}

/// `z` with the drive velocities of `s` (where the mode logic zeroed locked ones).
fn with_drive_velocities<T: Real>(mut z: SVector<T, 12>, s: &State<T>) -> SVector<T, 12> {
    for k in [zdx::XD, zdx::YD, zdx::LD] {
        z[k] = s.0[k];
    }
    z
}

/// Outputs of the elastic model; φ̈, θ̈ are the difference of the geometric rates over the step.
fn elastic_outputs<T: Real>(e: &ElasticEval<T>, modes: Axes<Effective>, ang: [T; 2]) -> Outputs<T> {
    let acc = [e.dz[zdx::XD], e.dz[zdx::YD], e.dz[zdx::LD], ang[0], ang[1]];
    assemble(e.tension, e.torque, e.speed_rpm, acc, e.wind_force, modes)
}

fn outputs<T: Real>(e: &Eval<T>, modes: Axes<Effective>) -> Outputs<T> {
    let acc = [e.ds[idx::XD], e.ds[idx::YD], e.ds[idx::LD], e.ds[idx::PHID], e.ds[idx::THETAD]];
    assemble(e.tension, e.torque, e.speed_rpm, acc, e.wind_force, modes)
}

/// Outputs from the drive rows' state-vector order (trolley, gantry, hoist) into [`Axes`].
fn assemble<T: Real>(
    tension: T,
    torque: [T; 3],
    rpm: [T; 3],
    acc: [T; 5],
    wind_force: [T; 2],
    modes: Axes<Effective>,
) -> Outputs<T> {
    Outputs {
        tension,
        torque: Axes::from_state_order(torque),
        rpm: Axes::from_state_order(rpm),
        acc,
        wind_force,
        modes,
    }
}
