//! The crane-cab controller: lever processing, crane interlocks and drive references, brakes,
//! one model-core f32 RK4 step per 1 ms tick, the seat-cylinder command stage, the safety
//! state machine and the CAN link to the host bridge.
//!
//! `no_std`, no allocation, no panics on any input. The logic never touches a register: it is
//! generic over the traits of [`io`], so the same [`Controller`] runs on the STM32F407 board
//! (`src/bin/board.rs`) and in hil-tests against emulated hardware.
//!
//! | module | concept |
//! |---|---|
//! | [`board_adapters`] | the board's ADC scaling, CAN frame conversion, cycle-counter clock, RX queue (no registers) |
//! | [`io`] | hardware traits: lever ADC, cylinder feedback, watchdog, clock; the [`io::Board`] bundle |
//! | [`limits`] | the one table of ratings and limits, derived from model-core's parameters |
//! | [`levers`] | calibration, deadband, curve, notches, wire-break/short detection, slew |
//! | [`drives`] | speed references, ramps, n0 with hoist load compensation, brake sequencing |
//! | [`assists`] | sway control, target positioning and soft landing, as the instructor switches them |
//! | `envelope` (inside the crate) | the one safety envelope every demand passes last: end zones, permits, the stop window |
//! | `zero_interlock` (inside the crate) | per axis: after an automatic stop, motion only from the lever back at zero |
//! | [`zones`] | slowdown zones, stop limits and final limits at every travel end |
//! | `interlocks` (inside the crate) | overload and wind supervision |
//! | `safety` (inside the crate) | the state machine ([`CtrlMode`]), e-stop debounce, latched faults, reset |
//! | [`cueing`] | the vertical washout: the default cue from the cab vibration model |
//! | [`cylinder`] | the cue seam and the cylinder command limiter with neutral return |
//! | [`link`] | CAN: state broadcast, host heartbeat, instructor commands, bounded queues |
//! | [`spreader`] | twistlock buttons, the bay's targets, lock only landed and aligned, unlock only landed |
//! | [`scoring`] | per-move score of picks and places: cycle time, swing, landing speed, alignment, attempts, collisions |
//! | [`schedule`] | the 10 ms slot table: which tick does which periodic work |
//! | [`config`] | what a controller is built from: the crane, levers, bay, start state |
//! | [`snapshot`] | the [`Snapshot`] of a tick, and the broadcast frames made from it |
//! | [`controller`] | [`Controller::tick`] as its stages in order |
#![no_std]
#![forbid(unsafe_code)]
// Tests may index and unwrap; the library itself may not (checked by the non-test lint run).
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic, clippy::indexing_slicing)
)]
#![warn(missing_docs)]

pub mod assists;
pub mod board_adapters;
pub mod config;
pub mod controller;
pub mod cueing;
pub mod cylinder;
pub mod drives;
pub(crate) mod envelope;
pub(crate) mod interlocks;
pub mod io;
pub mod levers;
pub mod limits;
pub mod link;
pub(crate) mod safety;
pub mod schedule;
pub mod scoring;
pub mod snapshot;
pub mod spreader;
#[cfg(feature = "testing")]
pub mod testing;
pub(crate) mod zero_interlock;
pub mod zones;

pub use config::Config;
pub use controller::Controller;
pub use io::{Board, Io};
pub use limits::Limits;
pub use model_core::{Axes, Mechanism};
pub use protocol::CtrlMode;
pub use snapshot::Snapshot;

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

/// Controller tick period [s]; the model steps exactly this (model-core's `DT`).
pub const TICK_S: f32 = model_core::DT as f32;
/// Controller ticks per second.
pub const TICKS_PER_S: u32 = 1000;
