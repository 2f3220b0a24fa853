//! Digital lines shared between a pin object the Controller owns and the harness.

use core::convert::Infallible;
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

/// A GPIO pin on a [`Line`], usable as input or output.
#[derive(Clone, Debug)]
pub struct Pin(pub Line);

impl embedded_hal::digital::ErrorType for Pin {
    type Error = Infallible;
}

impl embedded_hal::digital::InputPin for Pin {
    fn is_high(&mut self) -> Result<bool, Infallible> {
        Ok(self.0.get())
    }
    fn is_low(&mut self) -> Result<bool, Infallible> {
        Ok(!self.0.get())
    }
}

impl embedded_hal::digital::OutputPin for Pin {
    fn set_low(&mut self) -> Result<(), Infallible> {
        self.0.set(false);
        Ok(())
    }
    fn set_high(&mut self) -> Result<(), Infallible> {
        self.0.set(true);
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
