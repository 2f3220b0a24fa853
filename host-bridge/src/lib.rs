//! Host bridge logic: candump logs, the state mirror and its UDP datagram, instructor
//! commands, decode tables, move-score tables and plots, trainee records, and the checks of every input. `main.rs` only wires these to the command line.
#![deny(missing_docs)]

pub mod bridge;
pub mod can;
pub mod candump;
pub mod centre;
pub mod files;
pub mod instructor;
pub mod playback;
pub mod plot;
pub mod range;
pub mod records;
pub mod scores;
pub mod station;
pub mod table;
pub mod wbv;
