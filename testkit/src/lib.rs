//! What the packages' integration tests, benches and fuzz harnesses share — one place for
//! each rig, so that no package keeps its own copy:
//!
//! - [`autopilot`]: a scripted ArduSub stand-in on loopback UDP (the daemon's process and
//!   parameter tests);
//! - [`fuzz`]: the daemon's fuzz entry points (`fuzz/` runs them under cargo-afl) and
//!   [`fuzz::replay_corpus`], which the tests use to replay the corpora on stable Rust;
//! - [`daemon_bin`]: the `depthhold` binary a test runs as a child process;
//! - [`ardusub_heartbeat`], [`report`], [`rms`], [`SURFACE_HPA`], [`LIMIT`].
//!
//! It depends on the daemon's library only (not on the simulated vehicle nor the lab), so that
//! the daemon's own tests can use it and `cargo tree -p depthhold` stays free of the lab's
//! plotting and batch crates. The lab's two fuzz entry points (a scenario flown by the
//! offline simulator, the JSON-physics backend) live in `depthhold_sitl::fuzzing` for that
//! reason.

pub mod autopilot;
pub mod fuzz;

use depthhold::link::dialect::{MavAutopilot, MavMessage, MavModeFlag, MavState, MavType};
use depthhold::link::messages;
use std::path::PathBuf;
use std::time::Duration;

/// The wall-clock bound of every wait on a peer: a daemon or a vehicle that never answers
/// fails the test instead of hanging it. Generous (a loaded machine is slow, not silent).
pub const LIMIT: Duration = Duration::from_secs(20);

/// The standard atmosphere at the surface (hPa): the surface pressure of the scripted
/// autopilot and of the SITL, and what tests that start under water give the daemon as
/// DH_SURF_PRESS, as an operator would after a dive-start.
pub const SURFACE_HPA: f64 = 1013.25;

/// ArduSub's HEARTBEAT: a submarine of the ArduPilot autopilot in custom mode 19 (ArduSub's
/// MANUAL), armed or not, in `state`.
pub fn ardusub_heartbeat(armed: bool, state: MavState) -> MavMessage {
    messages::heartbeat(
        MavType::MAV_TYPE_SUBMARINE,
        MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        if armed {
            MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED
        } else {
            MavModeFlag::empty()
        },
        19,
        state,
    )
}

/// A line for the CI log even from a passing test: straight to the process's stderr, which
/// the test harness does not capture (it captures `eprintln!`). For measured figures, counts
/// and skips.
pub fn report(line: &str) {
    use std::io::Write as _;
    let _ = writeln!(std::io::stderr(), "{line}");
}

/// Root mean square (0 for no values).
pub fn rms(v: impl IntoIterator<Item = f64>) -> f64 {
    let (s, n) = v
        .into_iter()
        .fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    (s / n.max(1) as f64).sqrt()
}

/// The share (%) of the stern plane's moment that the fin check's STATUSTEXT says is missing
/// ("… 97 % of its moment missing …"), in `texts`: the daemon's STATUSTEXTs joined by spaces,
/// with or without each chunk's "DH: " prefix.
pub fn moment_missing(texts: &str) -> Option<f64> {
    let texts = texts.replace("DH: ", "");
    let before = texts.split(" % of its moment missing").next()?;
    if before.len() == texts.len() {
        return None;
    }
    before.rsplit(' ').next()?.parse().ok()
}

/// The `depthhold` binary, for the tests of the packages other than the daemon's (which use
/// `env!("CARGO_BIN_EXE_depthhold")`): `DEPTHHOLD_BIN` when set (`tests/run` points it at the
/// one that `cargo test --workspace` builds before it runs any test), else this build
/// profile's, built first (`cargo build` is a no-op when it is up to date: another package's
/// tests do not build the daemon's binary by themselves, and an old one must not be run).
pub fn daemon_bin() -> PathBuf {
    if let Some(bin) = std::env::var_os("DEPTHHOLD_BIN") {
        let bin = PathBuf::from(bin);
        assert!(bin.exists(), "DEPTHHOLD_BIN={} missing", bin.display());
        return bin;
    }
    let exe = std::env::current_exe().expect("the test's own path");
    // target/<profile>/deps/<test> → target/<profile>/depthhold
    let profile_dir = exe
        .parent()
        .and_then(|d| d.parent())
        .expect("a test binary under target/<profile>/deps")
        .to_path_buf();
    let bin = profile_dir.join("depthhold");
    let release = profile_dir.file_name().is_some_and(|n| n == "release");
    let mut cmd = std::process::Command::new(env!("CARGO"));
    cmd.args([
        "build",
        "-j1",
        "-q",
        "-p",
        "depthhold",
        "--bin",
        "depthhold",
    ]);
    if release {
        cmd.arg("--release");
    }
    let target_dir = profile_dir.parent().expect("target dir");
    cmd.env("CARGO_TARGET_DIR", target_dir)
        .current_dir(env!("CARGO_MANIFEST_DIR"));
    let status = cmd.status().expect("run cargo build");
    assert!(status.success(), "cargo build of depthhold failed");
    assert!(bin.exists(), "{} missing", bin.display());
    bin
}
