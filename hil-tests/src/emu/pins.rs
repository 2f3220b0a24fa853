//! Digital lines shared between a pin object the Controller owns and the harness.

use core::convert::Infallible;
use firmware::testing::Level;
use std::cell::Cell;
use std::rc::Rc;

/// One digital line: a shared level, so the harness can flip an input (or read an output)
/// while the Controller owns the pin.
#[derive(Clone, Debug, Default)]
pub struct Line(Rc<Cell<bool>>);

impl Line {
    /// A line at `level`.
    pub fn new(level: bool) -> Line {
        Line(Rc::new(Cell::new(level)))
    }
    /// Sets the level (inputs: what the cab's wiring presents).
    pub fn set(&self, level: bool) {
        self.0.set(level);
    }
    /// The level (outputs: what the Controller drives).
    pub fn get(&self) -> bool {
        self.0.get()
    }
}

/// The Controller's GPIO pins: `firmware::testing`'s pin on a [`Line`].
pub use firmware::testing::Pin;

/// A pin on a line never fails: a read or write always reaches the shared level.
impl Level for Line {
    type Error = Infallible;
    fn get(&self) -> Result<bool, Infallible> {
        Ok(self.0.get())
    }
    fn set(&mut self, high: bool) -> Result<(), Infallible> {
        self.0.set(high);
        Ok(())
    }
}

/// The cab's operator inputs: e-stop loop (normally closed: high = healthy), reset button,
/// control-on key, twistlock lock and unlock buttons.
#[derive(Clone, Debug)]
pub struct CabInputs {
    /// E-stop loop closed.
    pub estop_closed: Line,
    /// Reset button pressed.
    pub reset: Line,
    /// Key switch on.
    pub key: Line,
    /// Twistlock buttons pressed.
    pub lock: Line,
    pub unlock: Line,
}

impl Default for CabInputs {
    /// Loop closed, reset released, key on.
    fn default() -> Self {
        CabInputs {
            estop_closed: Line::new(true),
            reset: Line::new(false),
            key: Line::new(true),
            lock: Line::new(false),
            unlock: Line::new(false),
        }
    }
}
