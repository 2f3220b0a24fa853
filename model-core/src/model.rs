//! The integrator: fixed-step classical RK4 over integer ticks, mode logic, guards.

use crate::coefficients::Coefficients;
use crate::dynamics::{derivative, Eval, Row};
use crate::faults::Faults;
use crate::inputs::{Inputs, Mode};
use crate::params::{ParamError, Params};
use crate::real::Real;
use crate::state::{idx, State};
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
    /// Rope tension [N].
    pub tension: T,
    /// Motor torques, each in its motor's positive sense [N·m]: hoist, trolley, gantry.
    pub torque_hoist: T,
    pub torque_trolley: T,
    pub torque_gantry: T,
    /// Motor speeds [rpm]: hoist (positive hoisting), trolley, gantry.
    pub rpm_hoist: T,
    pub rpm_trolley: T,
    pub rpm_gantry: T,
    /// Accelerations (ẍ, ÿ, l̈, φ̈, θ̈).
    pub acc: [T; 5],
    /// Wind force on the payload (X, Y) [N].
    pub wind_force: [T; 2],
    /// Mode each mechanism was in: hoist, trolley, gantry.
    pub modes: [Effective; 3],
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
    /// Replaces the state (e.g. a scenario start); clears the summation remainders.
    pub fn set_state(&mut self, s: State<T>) {
        self.state = s;
        self.state_finite = s.is_finite();
        self.comp = SVector::from_element(T::ZERO);
    }
    /// Steps taken so far.
    pub fn tick(&self) -> u64 {
        self.tick
    }
    /// Simulated time tick·dt [s], computed from the integer count.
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
    /// Payload centre in the ground frame.
    pub fn payload_position(&self) -> [T; 3] {
        self.state.payload_position(T::from_f64(self.params.structure.suspension_height))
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
        let c = &self.coeffs;
        let w = inputs.wind;
        let h = self.dt;
        let h2 = h * T::HALF;

        let k1 = derivative(c, &s0.0, &rows0, w)?;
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
        Ok(outputs(&k1, modes))
    }

    /// The rows for the step's start, middle and end, with locked velocities zeroed in `s`.
    #[allow(clippy::type_complexity)]
    fn rows(
        &self,
        inputs: &Inputs<T>,
        s: &mut State<T>,
        locked: &mut [bool; 3],
    ) -> ([Row<T>; 3], [Row<T>; 3], [Row<T>; 3], [Effective; 3]) {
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
                    let v = sense[i] * s.0[vel_idx[i]];
                    if locked[i] || v.abs() < lock_speed {
                        locked[i] = true;
                        s.0[vel_idx[i]] = T::ZERO;
                        (fixed0, fixed0, Effective::Locked)
                    } else {
                        (Row::Brake, Row::Brake, Effective::Braking)
                    }
                }
                Mode::Locked => {
                    locked[i] = false;
                    s.0[vel_idx[i]] = T::ZERO;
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
        // Report in API order (hoist, trolley, gantry).
        (r0, rm, r1, [eff[2], eff[0], eff[1]])
    }

    fn apply_prescribed(&self, inputs: &Inputs<T>, s: &mut State<T>, comp: &mut SVector<T, 10>) {
        let set = |s: &mut State<T>, comp: &mut SVector<T, 10>, m: &Mode<T>, pos: usize, vel: usize| {
            if let Mode::Prescribed(p) = m {
                s.0[pos] = p.pos_end;
                s.0[vel] = p.vel_end;
                comp[pos] = T::ZERO;
                comp[vel] = T::ZERO;
            }
        };
        set(s, comp, &inputs.trolley, idx::X, idx::XD);
        set(s, comp, &inputs.gantry, idx::Y, idx::YD);
        set(s, comp, &inputs.hoist, idx::L, idx::LD);
    }
}

fn outputs<T: Real>(e: &Eval<T>, modes: [Effective; 3]) -> Outputs<T> {
    Outputs {
        tension: e.tension,
        torque_hoist: e.torque[2],
        torque_trolley: e.torque[0],
        torque_gantry: e.torque[1],
        rpm_hoist: e.speed_rpm[2],
        rpm_trolley: e.speed_rpm[0],
        rpm_gantry: e.speed_rpm[1],
        acc: [e.ds[idx::XD], e.ds[idx::YD], e.ds[idx::LD], e.ds[idx::PHID], e.ds[idx::THETAD]],
        wind_force: e.wind_force,
        modes,
    }
}
