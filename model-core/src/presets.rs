//! Named cases: the paper case of MODEL.md §7.

use crate::inputs::{Inputs, Mode};
use crate::params::Params;
use crate::real::Real;
use crate::state::State;

/// Duration of the paper case \[s\].
pub const PAPER_CASE_SECONDS: f64 = 30.0;

/// MODEL.md §7: at rest, x = y = 0, l = 20 m; hoist and gantry locked; trolley motor with
/// n02 = 1480 rpm as a step from t = 0; steady wind 20 m/s along X and Y; no gusts.
pub fn paper_case<T: Real>() -> (Params, State<T>, Inputs<T>) {
    let p = Params::default_crane();
    let s = State::at_rest(T::ZERO, T::ZERO, T::from_f64(20.0));
    let i = Inputs {
        hoist: Mode::Locked,
        trolley: Mode::Motor { n0: T::from_f64(p.trolley.n0_max) },
        gantry: Mode::Locked,
        wind: [T::from_f64(20.0), T::from_f64(20.0)],
    };
    (p, s, i)
}
