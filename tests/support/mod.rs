//! The rigs of this package's integration tests: the shared ones come from
//! `depthhold-testkit` (the scripted autopilot, `report`); what only these tests use is here.

pub use depthhold_testkit::autopilot::{FakeVehicle, param_set, statustext, value_of};
pub use depthhold_testkit::{LIMIT, report};
use std::path::{Path, PathBuf};

/// The `depthhold` binary of this build (the one `cargo test` built for these tests).
pub fn daemon_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_depthhold"))
}

/// A temporary directory for one test.
pub fn tempdir() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

/// A file in MAVProxy's `param save` format (`%-16.16s %f`) holding `store`'s values,
/// read-only ones included (MAVProxy saves everything it fetched).
pub fn mavproxy_format(store: &depthhold::params::ParamStore) -> String {
    let mut s = String::new();
    for (d, v) in store.defs().iter().zip(store.values()) {
        let name: String = d.name.chars().take(16).collect();
        s.push_str(&format!("{name:<16} {v:.6}\n"));
    }
    s
}

pub fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_default()
}
