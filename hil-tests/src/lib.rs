//! Host side of the cab controller: the SITL runner's model jobs, their CSV formats, the
//! emulated cab hardware and the whole-Controller SITL.

pub mod cpu;
pub mod csv;
pub mod emu;
pub mod envelope;
pub use host_bridge::files;
pub mod kinematics;
pub mod runs;
pub mod seat;
pub mod sitl;
