//! The SITL runner: the rig, the scripted trainee, the cycle, scenario files, recording.

pub mod compare;
pub mod cycle;
pub mod drill;
pub mod expert;
pub mod job;
pub mod operator;
pub mod rig;
pub mod scenario;
