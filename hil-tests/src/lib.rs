//! Host side of the cab controller: the SITL runner's model jobs, their CSV formats, and
//! (with the firmware) the emulated cab.

pub mod csv;
pub mod kinematics;
pub mod runs;
