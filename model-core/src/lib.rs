//! Dynamics of a quayside container crane's trolley, hoist and gantry with a spherical
//! pendulum payload on a variable-length rope (docs/MODEL.md), for a 1 kHz controller.
//!
//! `no_std`, no allocation, no panics on any input; generic over [`Real`] (`f32` on the
//! Cortex-M4F, `f64` as the reference). Faults are flags, never NaN.
#![cfg_attr(not(feature = "std"), no_std)]
// Guards are written `!(x < limit)` on purpose: NaN fails them.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod axes;
pub mod coefficients;
pub mod contact;
pub mod dynamics;
pub mod faults;
pub mod inputs;
pub mod model;
pub mod params;
pub mod presets;
pub mod real;
pub mod state;
pub mod vibration;
pub mod wind;

pub use axes::{Axes, Mechanism};
pub use coefficients::Coefficients;
pub use contact::{Contact, Layout, LayoutError, LoadError, Support, MAX_SUPPORTS};
pub use faults::Faults;
pub use inputs::{Inputs, Mode, Prescribed};
pub use model::{Effective, Model, Outputs, DT};
pub use params::{ParamError, Params};
pub use real::Real;
pub use state::State;
pub use vibration::{Vibration, VibrationInput, VibrationParams};
pub use wind::{GustParams, Gusts, Rng, Wind};
