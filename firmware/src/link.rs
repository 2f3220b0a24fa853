//! The CAN link to the host bridge, through `protocol`'s frames.
//!
//! Out: the state broadcast at the DBC's rates (every `PERIOD_MS` of each message), latched at
//! the period's first tick and encoded a few frames per tick (see [`Link::broadcast`]), queued
//! in a bounded queue that sends by priority (lowest identifier first, as the bus arbitrates),
//! so `CtrlStatus` goes out first whenever it can win the bus; when the queue is full the
//! oldest frame is dropped and counted, the tick never waits. A new `CtrlStatus` replaces one
//! still waiting (no status older than one cycle is sent). After a bus-off a new state cycle
//! supersedes the frames of earlier ones still waiting: they are dropped from the queue and
//! taken back out of the CAN controller's mailboxes.
//!
//! In: the host heartbeat and instructor commands, both checked by `protocol::RxGuard` (CRC,
//! counter). A heartbeat counts only if it echoes the `CtrlStateSeq` of one of the cab's
//! recent cycles (as many as fit in the heartbeat timeout): the sequence starts at a per-boot nonce
//! (`Config::link_nonce`), so a recorded heartbeat, replayed or looped, is a lost host. A
//! heartbeat missing for the timeout means the host is lost. Instructor commands are taken
//! only from a live host, and a reset only on an edge that host sent after it was back.

use crate::schedule::{FRAMES_PER_TICK, STATE_FRAMES};
use heapless::{Deque, Vec};
pub use protocol::{in_state_cycle, StateCycle};
use protocol::{CanMessage, CtrlStatus, CtrlTiming, Frame, InstructorCmd, RxError, RxGuard, SpreaderState};

/// Transmit queue depth: two 10 ms broadcast cycles (the state cycle's frames, the timing and
/// the spreader frame) and the move scores that may wait, so one cycle may wait behind a busy
/// bus without losses.
pub const TX_QUEUE: usize = 2 * (StateCycle::LEN + 2) + SCORE_QUEUE;
/// Most frames taken from the CAN controller per tick (bounds the tick's time).
pub const RX_PER_TICK: usize = 16;
/// Alarms about dropped or rejected frames stay on this long after the last event \[ticks\].
pub const EVENT_ALARM_TICKS: u64 = 1000;

/// Link counters (saturating).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LinkCounters {
    /// Frames queued for transmission.
    pub tx_queued: u32,
    /// Frames dropped: from a full transmit queue, or superseded by a newer state cycle.
    pub tx_dropped: u32,
    /// Of those, state-cycle frames superseded (in the queue or a mailbox) by a newer cycle.
    pub tx_superseded: u32,
    /// Frames the CAN controller reported an error for.
    pub tx_errors: u32,
    /// Host frames accepted.
    pub rx_ok: u32,
    /// Host frames rejected (CRC, counter, length, undefined values).
    pub rx_rejected: u32,
    /// Frames with IDs not for the cab (other nodes, our own broadcast echoed).
    pub rx_ignored: u32,
    /// Heartbeats seen while host-loss injection was on.
    pub rx_injected_loss: u32,
    /// Heartbeats refused for a status echo that is not one of the cab's recent cycles
    /// (recorded, replayed, or from a host that does not hear the cab).
    pub rx_stale_echo: u32,
    /// Instructor commands refused because the host was not live.
    pub rx_without_host: u32,
    /// Times the host was declared lost.
    pub host_losses: u32,
    /// Receive errors reported by the CAN controller.
    pub rx_errors: u32,
}

/// The link state.
#[derive(Clone, Debug)]
pub struct Link {
    /// In arrival order; sent by priority ([`Link::pop`]).
    tx: Vec<Frame, TX_QUEUE>,
    hb: HostRx,
    cmd_guard: HostRx,
    /// The last heartbeat counted for the host's presence (none while a host loss is injected).
    last_hb: Option<u64>,
    host_ok: bool,
    /// The last live heartbeat, injected loss or not: commands are taken from a live host.
    last_live: Option<u64>,
    live: bool,
    /// After a host loss the first heartbeat only re-syncs the counter: the host counts as
    /// back once a second one advances it (a replayed or stuck frame never does).
    hb_resynced: bool,
    timeout: u64,
    /// A heartbeat must echo one of this many latest cycles.
    echo_window: u16,
    instructor: Option<InstructorCmd>,
    reset_prev: bool,
    reset_edge: bool,
    seq: u16,
    /// A state cycle has been latched (so `seq - 1` was sent, or is on its way).
    latched_any: bool,
    latched: StateCycle,
    /// Index of the next latched state frame to encode ([`STATE_FRAMES`]: none pending).
    next: u8,
    timing: Option<CtrlTiming>,
    spreader: Option<SpreaderState>,
    /// Move scores waiting for the frame's minimum interval, and when the last one went.
    scores: Deque<Frame, SCORE_QUEUE>,
    last_score: Option<u64>,
    last_drop: Option<u64>,
    last_reject: Option<u64>,
    /// Frames were still waiting when the last cycle was latched.
    backlog: bool,
    /// A new `CtrlStatus` was queued: an older one still in a mailbox is stale.
    status_renewed: bool,
    /// Counters.
    pub counters: LinkCounters,
}

impl Link {
    /// A link with heartbeat timeout `timeout_ticks` whose first state cycle is `nonce`; the
    /// host counts as lost until its first live heartbeat.
    pub fn new(timeout_ticks: u32, nonce: u16) -> Self {
        // A host echoes a status some 10-20 ms old; one older than the timeout is no proof.
        let window = timeout_ticks / CtrlStatus::PERIOD_MS;
        Link {
            tx: Vec::new(),
            hb: HostRx::new(RxGuard::for_msg::<protocol::HostHeartbeat>()),
            cmd_guard: HostRx::new(RxGuard::for_msg::<InstructorCmd>()),
            last_hb: None,
            host_ok: false,
            last_live: None,
            live: false,
            hb_resynced: false,
            timeout: u64::from(timeout_ticks),
            echo_window: u16::try_from(window).unwrap_or(u16::MAX).max(1),
            instructor: None,
            reset_prev: false,
            reset_edge: false,
            seq: nonce,
            latched_any: false,
            latched: StateCycle::default(),
            next: STATE_FRAMES,
            timing: None,
            spreader: None,
            scores: Deque::new(),
            last_score: None,
            last_drop: None,
            last_reject: None,
            backlog: false,
            status_renewed: false,
            counters: LinkCounters::default(),
        }
    }

    /// Handles one received frame at tick `now`. `ignore_heartbeat` injects a host loss: the
    /// heartbeats still prove the host live (its commands count) but not present.
    pub fn receive(&mut self, f: &Frame, now: u64, ignore_heartbeat: bool) {
        let live = self.is_live(now);
        let c = &mut self.counters;
        match f.id {
            protocol::HostHeartbeat::ID => {
                let hb = if self.hb.sealed(f) { protocol::HostHeartbeat::decode(f).ok() } else { None };
                let stale = hb.is_some_and(|hb| {
                    !echo_is_recent(self.latched_any, self.seq, self.echo_window, hb.status_echo)
                });
                let c = &mut self.counters;
                if stale {
                    // Before the counter: a stale frame must not move it on.
                    c.rx_stale_echo = c.rx_stale_echo.saturating_add(1);
                    self.last_reject = Some(now);
                    return;
                }
                if hb.is_some() && self.hb.advances(f) {
                    c.rx_ok = c.rx_ok.saturating_add(1);
                    self.last_live = Some(now);
                    if ignore_heartbeat {
                        c.rx_injected_loss = c.rx_injected_loss.saturating_add(1);
                    } else if self.hb_resynced {
                        self.hb_resynced = false;
                    } else {
                        self.last_hb = Some(now);
                        self.host_ok = true;
                    }
                } else {
                    c.rx_rejected = c.rx_rejected.saturating_add(1);
                    self.last_reject = Some(now);
                }
            }
            InstructorCmd::ID => match InstructorCmd::decode(f) {
                Ok(_) if !live => {
                    c.rx_without_host = c.rx_without_host.saturating_add(1);
                    self.last_reject = Some(now);
                }
                Ok(cmd) if self.cmd_guard.sealed(f) && self.cmd_guard.advances(f) => {
                    c.rx_ok = c.rx_ok.saturating_add(1);
                    // A reset only from a host that is present again (re-synchronised).
                    if cmd.reset && !self.reset_prev && self.host_ok {
                        self.reset_edge = true;
                    }
                    self.reset_prev = cmd.reset;
                    self.instructor = Some(cmd);
                }
                _ => {
                    c.rx_rejected = c.rx_rejected.saturating_add(1);
                    self.last_reject = Some(now);
                }
            },
            _ => c.rx_ignored = c.rx_ignored.saturating_add(1),
        }
    }

    /// Counts a frame the link cannot take at all (extended id, remote, over-long); counted
    /// here because the controller's counters are copied from the link's each tick.
    pub fn ignored(&mut self) {
        self.counters.rx_ignored = self.counters.rx_ignored.saturating_add(1);
    }

    /// A live heartbeat arrived within the timeout.
    fn is_live(&self, now: u64) -> bool {
        self.last_live.is_some_and(|t| now.saturating_sub(t) <= self.timeout)
    }

    /// Checks the heartbeat timeout at tick `now`; returns whether the host is present.
    pub fn supervise(&mut self, now: u64) -> bool {
        let live = self.is_live(now);
        if self.live && !live {
            // The host may come back with any counter value, but must advance it; a reset
            // needs an edge it sends once back: a level it held, or a replayed frame, is none.
            self.cmd_guard.resync();
            self.reset_prev = true;
            self.reset_edge = false;
        }
        self.live = live;
        let fresh = self.last_hb.is_some_and(|t| now.saturating_sub(t) <= self.timeout);
        if self.host_ok && !fresh {
            self.host_ok = false;
            self.counters.host_losses = self.counters.host_losses.saturating_add(1);
            self.hb.resync();
            self.hb_resynced = true;
        }
        self.host_ok
    }

    /// The last accepted instructor command.
    pub fn instructor(&self) -> Option<&InstructorCmd> {
        self.instructor.as_ref()
    }
    /// Takes the instructor's reset request (rising edge of `InstructorReset`).
    pub fn take_reset(&mut self) -> bool {
        core::mem::take(&mut self.reset_edge)
    }

    /// Queues a frame; a full queue drops its oldest frame (counted), never blocks.
    pub fn enqueue(&mut self, f: Frame, now: u64) {
        if self.tx.is_full() {
            self.tx.remove(0);
            self.counters.tx_dropped = self.counters.tx_dropped.saturating_add(1);
            self.last_drop = Some(now);
        }
        // Cannot fail: there is room now.
        let _ = self.tx.push(f);
        self.counters.tx_queued = self.counters.tx_queued.saturating_add(1);
    }
    /// The frame to send next and its place in the queue: the lowest identifier, the oldest
    /// of equals (the order the bus itself picks, so a busy bus delays the least important
    /// frames). It stays queued until [`Link::take`]n: a frame the CAN controller refused
    /// keeps its place.
    pub fn next_tx(&self) -> Option<(usize, Frame)> {
        let mut best: Option<(usize, Frame)> = None;
        for (i, f) in self.tx.iter().enumerate() {
            if best.is_none_or(|(_, b)| f.id < b.id) {
                best = Some((i, *f));
            }
        }
        best
    }
    /// Takes the frame at `place` ([`Link::next_tx`]) off the queue: it was sent.
    pub fn take(&mut self, place: usize) {
        if place < self.tx.len() {
            self.tx.remove(place);
        }
    }
    /// The next frame to send, off the queue.
    pub fn pop(&mut self) -> Option<Frame> {
        let (i, f) = self.next_tx()?;
        self.take(i);
        Some(f)
    }
    /// Puts a frame the CAN controller handed back (a mailbox it replaced) back, as the
    /// oldest of its identifier.
    pub fn unpop(&mut self, f: Frame) {
        if self.tx.insert(0, f).is_err() {
            self.counters.tx_dropped = self.counters.tx_dropped.saturating_add(1);
        }
    }
    /// Frames waiting.
    pub fn queued(&self) -> usize {
        self.tx.len()
    }
    /// Broadcast cycles so far (the `CtrlStateSeq` of the next cycle).
    pub fn seq(&self) -> u16 {
        self.seq
    }
    /// A frame was dropped within the last [`EVENT_ALARM_TICKS`].
    pub fn recent_drop(&self, now: u64) -> bool {
        self.last_drop.is_some_and(|t| now.saturating_sub(t) < EVENT_ALARM_TICKS)
    }
    /// A host frame was rejected within the last [`EVENT_ALARM_TICKS`].
    pub fn recent_reject(&self, now: u64) -> bool {
        self.last_reject.is_some_and(|t| now.saturating_sub(t) < EVENT_ALARM_TICKS)
    }

    /// The broadcast at tick `now`: at the first tick of each message's DBC period the values
    /// of `s` are latched (one snapshot: the frames of a state cycle carry the same `Cycle`,
    /// the low bits of the same `CtrlStateSeq`, and values from the same tick); from the next
    /// tick on, every tick encodes and queues up to [`FRAMES_PER_TICK`] latched frames, in the
    /// order `CtrlStatus`, the seven state frames, `CtrlTiming`, `SpreaderState`. Spreading
    /// the encoding bounds the worst tick's time (the latch tick also steps the gusts, see
    /// `WIND_DIVIDER`); the last frame of a cycle is queued [`crate::schedule::CYCLE_SPREAD_TICKS`] ticks
    /// after the latch, well inside the 10 ms period (see `crate::schedule`).
    pub fn broadcast(&mut self, now: u64, s: &impl Broadcast) {
        if !self.scores.is_empty() {
            self.release_score(now);
        }
        let due = |period: u32| period > 0 && now.is_multiple_of(u64::from(period));
        let latch = due(CtrlStatus::PERIOD_MS);
        if latch {
            // Never the case at these rates (asserted in `schedule`): frames still
            // pending go out before the next cycle is latched.
            while self.encode_one(now) {}
            self.backlog = !self.tx.is_empty();
            self.latched = s.state_cycle(self.seq);
            self.next = 0;
            self.seq = self.seq.wrapping_add(1);
            self.latched_any = true;
        }
        if due(SpreaderState::PERIOD_MS) {
            self.spreader = Some(s.spreader_state());
        }
        if due(CtrlTiming::PERIOD_MS) {
            self.timing = Some(s.timing(now));
        }
        if !latch {
            for _ in 0..FRAMES_PER_TICK {
                if !self.encode_one(now) {
                    break;
                }
            }
        }
    }

    /// Drops the frames of earlier state cycles still queued (after a bus-off: a cycle merely
    /// late on a busy bus still goes out whole, but for its status, see [`Link::pop`]).
    pub fn supersede(&mut self, now: u64) {
        let before = self.tx.len();
        self.tx.retain(|f| !in_state_cycle(f.id));
        self.count_superseded((before - self.tx.len()) as u32, now);
    }

    /// A new `CtrlStatus` was queued since the last call (once): one still waiting in a
    /// mailbox is older and is withdrawn ([`crate::io::TxAbort`]).
    pub fn take_status_renewed(&mut self) -> bool {
        core::mem::take(&mut self.status_renewed)
    }

    /// Frames were waiting when the last cycle was latched (once): after a bus-off the
    /// Controller supersedes them and withdraws those still in the mailboxes
    /// ([`crate::io::TxAbort`]).
    pub fn take_backlog(&mut self) -> bool {
        core::mem::take(&mut self.backlog)
    }

    /// Counts `n` superseded state-cycle frames as dropped.
    pub fn count_superseded(&mut self, n: u32, now: u64) {
        if n == 0 {
            return;
        }
        let c = &mut self.counters;
        c.tx_dropped = c.tx_dropped.saturating_add(n);
        c.tx_superseded = c.tx_superseded.saturating_add(n);
        self.last_drop = Some(now);
    }

    /// Encodes and queues the next latched frame; false if none is pending.
    fn encode_one(&mut self, now: u64) -> bool {
        if self.next < STATE_FRAMES {
            self.encode_next(now);
        } else if let Some(t) = self.timing.take() {
            self.enqueue(t.encode(), now);
        } else if let Some(t) = self.spreader.take() {
            self.enqueue(t.encode(), now);
        } else {
            return false;
        }
        true
    }

    /// Queues the score of a move that just ended: an event frame, sent once, at most one
    /// per `MoveScore::PERIOD_MS` (its DBC minimum interval). Scores of moves closer together
    /// wait (up to [`SCORE_QUEUE`]; beyond that the oldest is dropped and counted).
    pub fn send_score(&mut self, now: u64, s: &crate::scoring::MoveScore) {
        if self.scores.is_full() {
            let _ = self.scores.pop_front();
            self.counters.tx_dropped = self.counters.tx_dropped.saturating_add(1);
            self.last_drop = Some(now);
        }
        // Cannot fail: there is room now.
        let _ = self.scores.push_back(s.encode());
        self.release_score(now);
    }

    /// Queues a waiting move score once its minimum interval has passed (called by
    /// [`Link::broadcast`] every tick).
    pub fn release_score(&mut self, now: u64) {
        let period = u64::from(protocol::MoveScore::PERIOD_MS);
        if self.last_score.is_some_and(|t| now.saturating_sub(t) < period) {
            return;
        }
        if let Some(f) = self.scores.pop_front() {
            self.last_score = Some(now);
            self.enqueue(f, now);
        }
    }

    /// Encodes and queues the next latched state frame of the cycle.
    fn encode_next(&mut self, now: u64) {
        let Some(f) = self.latched.encode(usize::from(self.next)) else {
            self.next = STATE_FRAMES;
            return;
        };
        if self.next == 0 {
            // The status of an earlier cycle still queued is stale now.
            let before = self.tx.len();
            self.tx.retain(|q| q.id != CtrlStatus::ID);
            self.count_superseded((before - self.tx.len()) as u32, now);
            self.status_renewed = true;
        }
        self.next = self.next.saturating_add(1);
        self.enqueue(f, now);
    }
}

/// `echo` is the `CtrlStateSeq` of one of the last `window` cycles latched (`seq` is the
/// next cycle's).
fn echo_is_recent(latched_any: bool, seq: u16, window: u16, echo: u16) -> bool {
    latched_any && seq.wrapping_sub(1).wrapping_sub(echo) < window
}

/// `CtrlStatus`: the frame a newer status supersedes wherever it waits.
pub fn is_status(id: u16) -> bool {
    id == CtrlStatus::ID
}

/// Move scores that can wait for the `MoveScore` minimum interval.
pub const SCORE_QUEUE: usize = 4;

/// `SpreaderTarget` when no target is active (all moves done, or a bay without targets).
pub const NO_TARGET: u8 = 255;

/// What the broadcast reads of the controller's state.
pub trait Broadcast {
    /// The frames of state cycle `seq` (latched at the cycle's first tick).
    fn state_cycle(&self, seq: u16) -> StateCycle;
    /// The spreader frame.
    fn spreader_state(&self) -> SpreaderState;
    /// The timing frame at tick `now`.
    fn timing(&self, now: u64) -> CtrlTiming;
}

/// Most frames a host counter may skip (lost on the bus) and still count as advancing.
pub const MAX_COUNTER_SKIP: u8 = 3;

/// A host → cab frame stream: the guard's CRC and length checks, and a counter that must
/// advance from the last accepted frame by 1 ..= 1 + [`MAX_COUNTER_SKIP`]. Repeats and
/// replays of older frames (alternating counters too) are rejected.
#[derive(Clone, Debug)]
struct HostRx {
    guard: RxGuard,
    last: Option<u8>,
}

impl HostRx {
    fn new(guard: RxGuard) -> Self {
        HostRx { guard, last: None }
    }
    /// The guard's CRC and length checks (the counter is [`HostRx::advances`]'s).
    fn sealed(&mut self, f: &Frame) -> bool {
        matches!(self.guard.check(f), Ok(()) | Err(RxError::SkippedCounter { .. } | RxError::RepeatedCounter))
    }
    /// The counter advances from the last accepted frame's (then it is the last accepted).
    fn advances(&mut self, f: &Frame) -> bool {
        let ctr = protocol::frame_counter(f);
        let fresh =
            self.last.is_none_or(|l| (1..=1 + MAX_COUNTER_SKIP).contains(&(ctr.wrapping_sub(l) & 0x0F)));
        if fresh {
            self.last = Some(ctr);
        }
        fresh
    }
    /// The next frame may carry any counter.
    fn resync(&mut self) {
        self.guard.resync();
        self.last = None;
    }
}
