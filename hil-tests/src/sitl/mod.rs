//! The SITL runner: the rig, the scripted trainee and expert, the cycle, scenario and drill
//! files, recording (CSV, candump, the records database), the f64 shadow.

pub mod compare;
pub mod cycle;
pub mod drill;
pub mod expert;
pub mod fleet;
pub mod job;
pub mod operator;
pub mod record;
pub mod rig;
pub mod scenario;
pub mod serve;
pub mod serve_events;
