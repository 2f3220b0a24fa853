//! The f32 Controller against an f64 model run on the same drive references.
//!
//! The Controller does not expose the exact `model_core::Inputs` it stepped with, so they
//! are rebuilt from the Snapshot: a mechanism whose brake is open was in motor mode with the
//! drive's n0, otherwise braking; the wind is the velocity given to the model. This is exact
//! for the Controller as written (drives.rs returns `Motor { n0 }` iff the brake is open),
//! except while frozen (no step at all), which the comparison rejects. The bay (supports)
//! is the Controller's; its twistlock actions are mirrored: when the snapshot shows the
//! container locked on (or off), the shadow attaches (or detaches) after the same step.

use firmware::Snapshot;
use model_core::{Inputs, Mode, Model, Params, State};

/// The model inputs of the step the Controller just took, widened to f64.
pub fn inputs_of(s: &Snapshot) -> Inputs<f64> {
    let modes =
        s.brake_open
            .zip(s.n0)
            .map(|(open, n0)| if open { Mode::Motor { n0: f64::from(n0) } } else { Mode::Braking });
    Inputs::new(modes, [f64::from(s.wind[0]), f64::from(s.wind[1])])
}

/// Largest differences seen so far.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Divergence {
    /// Positions x, y, l \[m\].
    pub pos: f64,
    /// Angles φ, θ \[rad\].
    pub angle: f64,
    /// Tick of the largest position difference.
    pub pos_tick: u64,
    /// Tick of the largest angle difference.
    pub angle_tick: u64,
    /// Steps compared.
    pub steps: u64,
}

/// The f64 shadow model.
pub struct Shadow {
    model: Model<f64>,
    /// Differences.
    pub div: Divergence,
    /// Steps the f64 model refused (a fault the f32 one did not have, or vice versa), and
    /// twistlock actions it could not mirror.
    pub faults: u64,
}

/// The f32 layout widened to f64.
fn widen(l: &model_core::Layout<f32>) -> model_core::Layout<f64> {
    let mut out = model_core::Layout::empty();
    for b in l.supports() {
        let w = |v: [f32; 2]| v.map(f64::from);
        // Same count and validity as the source layout: cannot fail.
        let _ = out.push(model_core::Support {
            x: w(b.x),
            y: w(b.y),
            top: f64::from(b.top),
            container: b.container,
        });
    }
    out
}

impl Shadow {
    /// A shadow of a Controller with these parameters and initial state.
    pub fn new(params: Params, initial: &State<f32>) -> Result<Shadow, model_core::ParamError> {
        let a = initial.to_array().map(f64::from);
        Ok(Shadow { model: Model::new(params, State::from_array(a))?, div: Divergence::default(), faults: 0 })
    }

    /// A shadow of a Controller built from `cfg`, with its bay and initial load.
    pub fn for_config(cfg: &firmware::Config) -> Result<Shadow, model_core::ParamError> {
        let mut s = Shadow::new(cfg.params, &cfg.initial)?;
        s.model.set_layout(widen(&cfg.bay.layout));
        s.model.set_load(cfg.loaded);
        Ok(s)
    }

    /// Steps with the Controller's last inputs and compares the states.
    pub fn follow(&mut self, s: &Snapshot) {
        if s.frozen {
            return;
        }
        if self.model.step(&inputs_of(s)).is_err() {
            self.faults += 1;
        }
        if s.spreader.locked != self.model.loaded() {
            let r = if s.spreader.locked {
                self.model.attach().map(|_| ())
            } else {
                self.model.detach().map(|_| ())
            };
            if r.is_err() {
                self.faults += 1;
            }
        }
        let a = self.model.state().to_array();
        let b = s.model.to_array().map(f64::from);
        let d = &mut self.div;
        d.steps += 1;
        for i in [0, 2, 4] {
            let e = (a[i] - b[i]).abs();
            if e > d.pos {
                d.pos = e;
                d.pos_tick = s.tick;
            }
        }
        for i in [6, 8] {
            let e = (a[i] - b[i]).abs();
            if e > d.angle {
                d.angle = e;
                d.angle_tick = s.tick;
            }
        }
    }
}
