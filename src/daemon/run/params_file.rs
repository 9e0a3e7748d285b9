//! The parameter file's policy at start: created with the defaults when missing, stale temporary
//! files of killed runs removed, any bad line a refusal to start with `file:line: reason`.

use super::*;

/// Load the parameter file: a missing file is created with the defaults (when `create`);
/// any bad line stops the start with `file:line: reason`.
pub fn load_params(path: &Path, create: bool) -> Result<ParamStore, FileError> {
    let mut store = ParamStore::daemon();
    if create {
        let stale = file::remove_stale_temps(path);
        if stale > 0 {
            info!(stale, "removed temporary parameter files of killed runs");
        }
    }
    if path.exists() {
        file::load(path, &mut store)?;
        info!(path = %path.display(), "parameters loaded");
    } else if create {
        save_params_now(path, &store)?;
        info!(path = %path.display(), "parameter file created with the defaults");
    } else {
        info!(path = %path.display(), "no parameter file; defaults in memory (--no-save)");
    }
    Ok(store)
}
