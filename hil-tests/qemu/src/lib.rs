//! The on-target run under QEMU's `mps2-an386` (Cortex-M4F), shared by the MCU bins and the
//! host test that checks them.
//!
//! The bins print, over semihosting, the state bits at every [`PRINT_EVERY`]th tick and the
//! instruction counts; `tests/qemu.rs` runs them under `qemu-system-arm -icount shift=0`,
//! computes the same run on the host and compares bit for bit, then compares the whole output
//! with `expected/*.txt`.
#![cfg_attr(target_os = "none", no_std)]

use model_core::{presets, Inputs, Model};

/// Ticks the model run takes (10 s at 1 kHz).
pub const TICKS: u64 = 10_000;
/// A state line is printed at every tick that is a multiple of this, tick 0 included.
pub const PRINT_EVERY: u64 = 100;
/// Cortex-M4F instructions one f32 RK4 step may take (mean and worst case).
pub const RK4_STEP_BUDGET: u32 = 2_000;
/// Stack bytes the model run may use (its high-water mark): the model and its RK4 stages.
pub const MODEL_STACK_LIMIT: u64 = 6 * 1024;

/// The line the bins print for a state at `tick`: the tick and the ten f32 bit patterns.
pub fn state_line(tick: u64, state: &[f32; 10]) -> StateLine {
    StateLine { tick, bits: state.map(f32::to_bits) }
}

/// A state line (see [`state_line`]); `Display` is the printed form, shared by target and host.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StateLine {
    pub tick: u64,
    pub bits: [u32; 10],
}

impl core::fmt::Display for StateLine {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "tick {}", self.tick)?;
        for b in self.bits {
            write!(f, " {b:08x}")?;
        }
        Ok(())
    }
}

/// The model run of the `model` bin: MODEL.md's paper case in f32.
pub fn paper_case_model() -> (Model<f32>, Inputs<f32>) {
    let (p, s, i) = presets::paper_case::<f32>();
    match Model::new(p, s) {
        Ok(m) => (m, i),
        // The default crane is validated by model-core's tests; reaching this is a build bug.
        Err(e) => panic!("paper case parameters rejected: {e:?}"),
    }
}

pub mod emu;

#[cfg(target_os = "none")]
pub mod target;
