//! The MAVLink 2 signing clock across restarts: where under `--log` the last timestamp used is
//! kept, how often it is saved (the writer task saves it), and the first timestamp a restart
//! may sign with. Only the file's name and the arithmetic: the link signs, the writer writes.

use crate::link::signing::TICKS_PER_S;
use std::path::Path;
use tracing::warn;

/// Where, under `--log`, the last signing timestamp is kept across restarts.
pub const FILE: &str = "signing-timestamp";
/// How often (wall seconds) the signing timestamp is saved.
pub const SAVE_EVERY: f64 = 10.0;
/// The link id of our signatures (one link).
pub const LINK_ID: u8 = 0;

/// The first timestamp to sign with: past the saved one by more than could have been used
/// since it was saved (timestamps run with the clock, and it is saved every
/// [`SAVE_EVERY`]), so a restart never signs with a used one even when the
/// computer's clock went back. A missing or unreadable file gives 0 (the clock rules).
pub fn floor(path: &Path) -> u64 {
    let saved = std::fs::read_to_string(path)
        .ok()
        .and_then(|t| t.trim().parse::<u64>().ok());
    match saved {
        Some(ts) => ts.saturating_add((3.0 * SAVE_EVERY) as u64 * TICKS_PER_S),
        None => {
            if path.exists() {
                warn!(path = %path.display(), "signing timestamp unreadable: starting from the clock");
            }
            0
        }
    }
}
