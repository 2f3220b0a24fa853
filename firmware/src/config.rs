//! What a [`Controller`](crate::Controller) is built from.

use crate::levers::AxisConfig;
use crate::spreader::{Bay, DEFAULT_TOLERANCE};
use model_core::{Axes, Params, State};

/// The crane, its levers and where it starts.
#[derive(Clone, Copy, Debug)]
pub struct Config {
    /// The crane (model-core parameter set); [`Limits`](crate::Limits) are derived from it.
    pub params: Params,
    /// Lever calibrations.
    pub levers: Axes<AxisConfig>,
    /// Model state at power-on.
    pub initial: State<f32>,
    /// Seed of the gust generator.
    pub wind_seed: u64,
    /// Motion needs the host heartbeat (false for a cab without a host).
    pub require_host: bool,
    /// Supports the payload can land on and the targets of the moves.
    pub bay: Bay,
    /// A container is on the spreader at power-on.
    pub loaded: bool,
    /// Twistlocks lock only within this distance of the target in x and in y \[m\].
    pub align_tolerance: f32,
    /// The first state cycle's `CtrlStateSeq`, different at every power-up (the board takes
    /// it from the chip's random number generator): a heartbeat echoes the sequence, so a
    /// recording from an earlier power-up never matches it.
    pub link_nonce: u16,
}

impl Config {
    /// The default crane, trolley at x = 0, gantry at y = 50 m, rope 20 m, default levers.
    pub fn default_crane() -> Self {
        Config {
            params: Params::default_crane(),
            levers: Axes::splat(AxisConfig::default()),
            initial: State::at_rest(0.0, 50.0, 20.0),
            wind_seed: 1,
            require_host: true,
            bay: Bay::empty(),
            loaded: true,
            align_tolerance: DEFAULT_TOLERANCE,
            link_nonce: 0,
        }
    }
}
