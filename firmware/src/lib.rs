//! The crane-cab controller: lever processing, crane interlocks and drive references, brakes,
//! one model-core f32 RK4 step per 1 ms tick, the seat-cylinder command stage, the safety
//! state machine and the CAN link to the host bridge.
//!
//! `no_std`, no allocation, no panics on any input. The logic never touches a register: it is
//! generic over the traits of [`io`], so the same [`Controller`] runs on the STM32F407 board
//! (`src/bin/board.rs`) and in hil-tests against emulated hardware.
//!
//! | module | concept | outside the crate |
//! |---|---|---|
//! | [`io`] | hardware traits: lever ADC, cylinder feedback, watchdog, clock; the [`io::Board`] bundle | the module |
//! | [`board_adapters`] | the board's ADC scaling, CAN frame conversion, cycle-counter clock, RX queue (no registers) | the module |
//! | `testing` (feature `testing`) | plain fakes of the [`io`] traits for tests | the module |
//! | `config` | what a controller is built from: the crane, levers, bay, start state | [`Config`] |
//! | `controller` | [`Controller::tick`] as its stages in order | [`Controller`] |
//! | `snapshot` | the [`Snapshot`] of a tick, and the broadcast frames made from it | [`Snapshot`] |
//! | `limits` | the one table of ratings and limits, derived from model-core's parameters | [`Limits`], [`CylinderLimits`] |
//! | `levers` | calibration, deadband, curve, notches, wire-break/short detection, slew | [`AxisConfig`], [`Axis`] |
//! | `drives` | speed references, ramps, n0 with hoist load compensation, brake sequencing | [`Brake`] |
//! | `assists` | sway control, target positioning and soft landing, as the instructor switches them | [`AssistSet`] |
//! | `envelope` | the one safety envelope every demand passes last: end zones, permits, the stop window | |
//! | `zero_interlock` | per axis: after an automatic stop, motion only from the lever back at zero | |
//! | `zones` | slowdown zones, stop limits and final limits at every travel end | [`Zone`] |
//! | `interlocks` | overload and wind supervision | |
//! | `safety` | the state machine ([`CtrlMode`]), e-stop debounce, latched faults, reset | |
//! | `cueing` | the vertical washout: the default cue from the cab vibration model | [`Washout`], [`WashoutParams`] |
//! | `cylinder` | the cue seam and the cylinder command limiter with neutral return | [`Cue`], [`CueInput`], [`Cylinder`], [`CylInputs`], [`CylMode`], [`Limiter`] |
//! | `link` | CAN: state broadcast, host heartbeat, instructor commands, bounded queues | [`Link`], [`in_state_cycle`], its queue sizes |
//! | `spreader` | twistlock buttons, the bay's targets, lock only landed and aligned, unlock only landed | [`Bay`], [`BayError`], [`Spreader`], [`Event`], [`Refusal`] |
//! | `scoring` | per-move score of picks and places: cycle time, swing, landing speed, alignment, attempts, collisions | [`MoveScore`] |
//! | `schedule` | the 10 ms slot table: which tick does which periodic work | [`PERIOD`] and the cycle's frame counts |
#![no_std]
#![forbid(unsafe_code)]
// Tests may index and unwrap; the library itself may not (checked by the non-test lint run).
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)
)]
#![warn(missing_docs)]

pub mod io;
pub use io::{Board, Io};
pub mod board_adapters;
#[cfg(feature = "testing")]
pub mod testing;

mod config;
pub use config::Config;
mod controller;
pub use controller::Controller;
mod snapshot;
pub use snapshot::Snapshot;
mod limits;
pub use limits::{CylinderLimits, Limits};
mod levers;
pub use levers::{Axis, AxisConfig};
mod drives;
pub use drives::Brake;
mod assists;
pub use assists::AssistSet;
mod envelope;
mod zero_interlock;
mod zones;
pub use zones::Zone;
mod interlocks;
mod safety;
pub use protocol::CtrlMode;
mod cueing;
pub use cueing::{Washout, WashoutParams};
mod cylinder;
pub use cylinder::{Cue, CueInput, CylInputs, CylMode, Cylinder, Limiter};
mod link;
pub use link::{
    in_state_cycle, Link, EVENT_ALARM_TICKS, MAX_COUNTER_SKIP, RX_PER_TICK, SCORE_QUEUE, TX_QUEUE,
};
mod spreader;
pub use spreader::{Bay, BayError, Event, Refusal, Spreader};
mod scoring;
pub use scoring::MoveScore;
mod schedule;
pub use schedule::{CYCLE_SPREAD_TICKS, FRAMES_PER_TICK, PERIOD, STATE_FRAMES};

pub use model_core::{Axes, Mechanism};

/// `f32::clamp` without its panic: `clamp` asserts `lo <= hi`, a panic path the compiler
/// keeps wherever the bounds are not constants. Same result for ordered bounds (NaN stays
/// NaN); with `lo > hi` it returns one of them instead of panicking.
pub(crate) trait Limit {
    fn limit(self, lo: f32, hi: f32) -> f32;
}

impl Limit for f32 {
    #[inline]
    fn limit(self, lo: f32, hi: f32) -> f32 {
        if self < lo {
            lo
        } else if self > hi {
            hi
        } else {
            self
        }
    }
}

/// Controller tick period \[s\]; the model steps exactly this (model-core's `DT`).
pub const TICK_S: f32 = model_core::DT as f32;
/// Controller ticks per second.
pub const TICKS_PER_S: u32 = 1000;
