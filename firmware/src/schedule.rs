//! The 10 ms slot table: which tick of each broadcast period does which periodic work.
//!
//! Every tick steps the model. Within each 10 ms period (`now % 10`):
//!
//! | slot | work |
//! |---|---|
//! | 0 | latch the state cycle; gust update ([`WIND_DIVIDER`]) |
//! | 1 ..= [`CYCLE_SPREAD_TICKS`] | encode [`FRAMES_PER_TICK`] latched frames |
//! | [`GANTRY_ASSIST_PHASE`] | (the last encoding tick, two short frames) the gantry's assists |
//! | [`ASSIST_PHASE`] | no frame: the trolley's assists and soft landing |
//! | [`QUIET_PHASE`] | no frame: the cab vibration model's coefficient update (every [`VIBRATION_EVERY`]) |
//! | [`SCORE_PHASE`] | twistlocks and the move score ([`SCORE_DIVIDER`]) |
//! | [`GUST_DRAW_PHASE`] | the next gust update's random numbers (slot 0 only filters them) |
//!
//! Spreading the periodic work over the period bounds the worst tick's time.

use protocol::{CanMessage, CtrlStatus, CtrlTiming, SpreaderState};

/// The broadcast period \[ticks\]: `CtrlStatus`'s DBC period.
pub const PERIOD: u32 = CtrlStatus::PERIOD_MS;
/// Model steps between gust updates (the gust filter runs at 100 Hz).
pub const WIND_DIVIDER: u64 = 10;
/// Frames of one 10 ms state cycle (`protocol::STATE_CYCLE`, from the DBC).
pub const STATE_FRAMES: u8 = protocol::StateCycle::LEN as u8;
/// Latched broadcast frames encoded per tick (the tick's CAN share of its time budget).
pub const FRAMES_PER_TICK: u8 = 2;
/// Ticks from a cycle's latch to its last frame queued (encoding starts the tick after the
/// latch), the timing and spreader frames included.
pub const CYCLE_SPREAD_TICKS: u32 = (STATE_FRAMES as u32 + 2).div_ceil(FRAMES_PER_TICK as u32);
/// The tick of each period that updates the trolley's assists and soft landing: the first
/// after the encoding ticks.
pub const ASSIST_PHASE: u32 = CYCLE_SPREAD_TICKS + 1;
/// The tick that updates the gantry's assists: the last encoding tick,
/// whose frames (timing, spreader) are the cheapest.
pub const GANTRY_ASSIST_PHASE: u32 = CYCLE_SPREAD_TICKS;
/// A tick of each broadcast period that neither latches nor encodes a frame.
pub const QUIET_PHASE: u32 = CYCLE_SPREAD_TICKS + 2;
/// Ticks between move-score samples (100 Hz).
pub const SCORE_DIVIDER: u32 = 10;
/// The tick of each score period: one after the quiet tick, which encodes no frame either.
pub const SCORE_PHASE: u32 = QUIET_PHASE + 1;
/// The last tick of each period: draws the random numbers of the next period's gust update,
/// which would otherwise add 24 generator steps to slot 0 (the latch).
pub const GUST_DRAW_PHASE: u32 = PERIOD - 1;
/// Ticks between the cab vibration model's coefficient updates (an exp and a sin/cos; the
/// trolley moves ≤ 28 mm in between), at [`QUIET_PHASE`].
pub const VIBRATION_EVERY: u32 = 2 * PERIOD;
/// Ticks of the window over which the longest tick time is reported.
pub const TICK_TIME_WINDOW: u64 = 100;

const _: () = assert!(
    ASSIST_PHASE < QUIET_PHASE
        && QUIET_PHASE < PERIOD
        && SCORE_PHASE < GUST_DRAW_PHASE
        && SCORE_PHASE < SCORE_DIVIDER
        && SCORE_DIVIDER == PERIOD
        && FRAMES_PER_TICK > 0
        && protocol::StateCycle::LEN < 32
        && CtrlTiming::PERIOD_MS % PERIOD == 0
        && SpreaderState::PERIOD_MS % PERIOD == 0
        && VIBRATION_EVERY.is_multiple_of(PERIOD)
);

/// The tick `now` is slot `phase` of a period of `period` ticks.
pub fn at(now: u64, period: u32, phase: u32) -> bool {
    now % u64::from(period) == u64::from(phase)
}
