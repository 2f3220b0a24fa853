//! Scenario files (TOML).

use super::cycle::CycleSetup;
use std::path::Path;

/// Loads a scenario file.
pub fn load(path: &Path) -> Result<CycleSetup, String> {
    Err(format!("{}: scenario files are not supported yet", path.display()))
}
