//! Twistlocks and targets: the lock and unlock buttons on the lever handle, the bay's targets
//! in order, and the rules — lock only landed and within the alignment tolerance of the active
//! target, unlock only landed. Refusals are counted and reported, never silent.

use crate::safety::Debounce;
use model_core::{Layout, LoadError, Model, Support};

/// Targets a bay can list: a 10-minute drill shuttling one box is about ten moves.
pub const MAX_TARGETS: usize = 16;
/// Alignment tolerance in x and y when none is configured [m].
pub const DEFAULT_TOLERANCE: f32 = 0.03;

/// The supports the payload can land on and the ordered spreader targets (centres where the
/// spreader must land for each move: a container to pick, then a slot to place it, ...).
#[derive(Clone, Copy, Debug)]
pub struct Bay {
    /// Supports given to the model.
    pub layout: Layout<f32>,
    targets: [[f32; 2]; MAX_TARGETS],
    len: usize,
}

/// A bay that could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BayError {
    /// More than [`model_core::MAX_SUPPORTS`] supports or `MAX_TARGETS` targets.
    Full,
    /// A non-finite target or an invalid support box.
    Invalid,
}

impl Default for Bay {
    fn default() -> Self {
        Self::empty()
    }
}

impl Bay {
    /// No supports, no targets: nothing to land on (the model hangs as in MODEL.md).
    pub fn empty() -> Self {
        Bay { layout: Layout::empty(), targets: [[0.0; 2]; MAX_TARGETS], len: 0 }
    }
    /// Adds a support box.
    pub fn push_support(&mut self, s: Support<f32>) -> Result<usize, BayError> {
        self.layout.push(s).map_err(|e| match e {
            model_core::LayoutError::Full => BayError::Full,
            model_core::LayoutError::Invalid => BayError::Invalid,
        })
    }
    /// Appends a target centre (x, y) \[m\].
    pub fn push_target(&mut self, centre: [f32; 2]) -> Result<(), BayError> {
        if !(centre[0].is_finite() && centre[1].is_finite()) {
            return Err(BayError::Invalid);
        }
        let slot = self.targets.get_mut(self.len).ok_or(BayError::Full)?;
        *slot = centre;
        self.len += 1;
        Ok(())
    }
    /// The targets in order.
    pub fn targets(&self) -> &[[f32; 2]] {
        self.targets.get(..self.len).unwrap_or(&[])
    }
}

/// Why a lock or unlock request was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refusal {
    /// The spreader is not standing on anything.
    NotLanded,
    /// Outside the alignment tolerance of the active target (or no target is active).
    Misaligned,
    /// Landed and aligned, but not on a container.
    NotAContainer,
    /// Lock while locked.
    AlreadyLocked,
    /// Unlock while unlocked.
    NotLocked,
    /// No room in the layout for the set-down container.
    LayoutFull,
}

/// What happened at the twistlocks this tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Event {
    /// The container is locked on and part of the payload.
    Locked,
    /// The container was set down and left in the layout.
    Unlocked,
    /// A lock request was refused.
    LockRefused(Refusal),
    /// An unlock request was refused.
    UnlockRefused(Refusal),
}

/// Spreader state for the visual PC's indicator lights and the scorer.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Status {
    /// The payload stands on a support.
    pub landed: bool,
    /// Landed within the tolerance of the active target.
    pub aligned: bool,
    /// Twistlocks locked: a container is on the spreader.
    pub locked: bool,
    /// In the side of a support.
    pub collision: bool,
    /// Lock requests refused since power-on (wrapping, as the frame carries them).
    pub lock_refused: u8,
    /// Unlock requests refused since power-on (wrapping).
    pub unlock_refused: u8,
    /// Spreader centre minus the active target's centre (x, y) [m].
    pub align_err: Option<[f32; 2]>,
    /// The alignment error of the last completed lock or unlock, against its target.
    pub done_align_err: Option<[f32; 2]>,
    /// Index of the active target (the next move's), `None` when all are done.
    pub target: Option<u8>,
    /// This tick's event.
    pub event: Option<Event>,
}

/// The twistlock logic.
#[derive(Clone, Debug)]
pub struct Spreader {
    tolerance: f32,
    targets: [[f32; 2]; MAX_TARGETS],
    n_targets: usize,
    next: usize,
    lock: Debounce,
    unlock: Debounce,
    status: Status,
}

impl Spreader {
    /// Targets of `bay`, alignment tolerance `tolerance` \[m\] in x and y, button debounce in
    /// samples (calls of [`Spreader::update`]).
    pub fn new(bay: &Bay, tolerance: f32, debounce_ticks: u32, locked: bool) -> Self {
        let mut targets = [[0.0; 2]; MAX_TARGETS];
        for (d, s) in targets.iter_mut().zip(bay.targets()) {
            *d = *s;
        }
        let tolerance = if tolerance.is_finite() && tolerance > 0.0 { tolerance } else { DEFAULT_TOLERANCE };
        Spreader {
            tolerance,
            targets,
            n_targets: bay.targets().len(),
            next: 0,
            lock: Debounce::new(false, debounce_ticks),
            unlock: Debounce::new(false, debounce_ticks),
            status: Status { locked, target: first_target(bay), ..Status::default() },
        }
    }

    /// The latest status.
    pub fn status(&self) -> &Status {
        &self.status
    }

    /// The active target's centre (x, y) \[m\], `None` when all are done.
    pub fn active_target(&self) -> Option<[f32; 2]> {
        if self.next < self.n_targets {
            self.targets.get(self.next).copied()
        } else {
            None
        }
    }

    /// One tick: the raw button levels, the model after its step. A lock or unlock acts on
    /// the model (the container joins or leaves the payload).
    pub fn update(&mut self, model: &mut Model<f32>, lock_raw: bool, unlock_raw: bool) -> Status {
        let lock_was = self.lock.get();
        let unlock_was = self.unlock.get();
        let lock_edge = self.lock.update(lock_raw) && !lock_was;
        let unlock_edge = self.unlock.update(unlock_raw) && !unlock_was;
        let contact = *model.contact();
        let p = model.payload_position();
        let err = self.active_target().map(|t| [p[0] - t[0], p[1] - t[1]]);
        let within = err.is_some_and(|e| e[0].abs() <= self.tolerance && e[1].abs() <= self.tolerance);
        let landed = contact.landed;
        let mut event = None;
        let s = &mut self.status;
        s.locked = model.loaded();
        if lock_edge {
            let refusal = if s.locked {
                Some(Refusal::AlreadyLocked)
            } else if !landed {
                Some(Refusal::NotLanded)
            } else if !within {
                Some(Refusal::Misaligned)
            } else {
                match model.attach() {
                    Ok(_) => None,
                    Err(LoadError::NotLanded) => Some(Refusal::NotLanded),
                    Err(_) => Some(Refusal::NotAContainer),
                }
            };
            event = Some(match refusal {
                None => Event::Locked,
                Some(r) => {
                    s.lock_refused = s.lock_refused.wrapping_add(1);
                    Event::LockRefused(r)
                }
            });
        } else if unlock_edge {
            let refusal = if !s.locked {
                Some(Refusal::NotLocked)
            } else if !landed {
                Some(Refusal::NotLanded)
            } else {
                match model.detach() {
                    Ok(_) => None,
                    Err(LoadError::LayoutFull) => Some(Refusal::LayoutFull),
                    Err(_) => Some(Refusal::NotLanded),
                }
            };
            event = Some(match refusal {
                None => Event::Unlocked,
                Some(r) => {
                    s.unlock_refused = s.unlock_refused.wrapping_add(1);
                    Event::UnlockRefused(r)
                }
            });
        }
        // A completed lock or unlock is a completed move: the next target becomes active.
        if matches!(event, Some(Event::Locked | Event::Unlocked)) {
            self.next = self.next.saturating_add(1);
            s.done_align_err = err;
        }
        s.locked = model.loaded();
        s.landed = landed;
        s.aligned = landed && within;
        s.collision = contact.collision;
        s.align_err = err;
        s.target = if self.next < self.n_targets { u8::try_from(self.next).ok() } else { None };
        s.event = event;
        *s
    }
}

fn first_target(bay: &Bay) -> Option<u8> {
    if bay.targets().is_empty() {
        None
    } else {
        Some(0)
    }
}
