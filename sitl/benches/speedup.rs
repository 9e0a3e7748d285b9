//! Does a sped-up SITL measure what real time would? The same step (from rest at 10 m, hold
//! 12 m for 40 simulated seconds) flown by the daemon through the bundled SITL at ×1 and at
//! ×50, the RMS tracking error of each (the true depth against the daemon's own reference)
//! and their ratio printed, with what the machine gave: the speed-up the SITL achieved and
//! the longest wall gap between two of the daemon's ticks. A comparison of speeds is about
//! the machine as much as the code, so it is a bench, not a test (a loaded CI gave ratios of
//! 1.48–1.52 with 11 ms gaps, against 1.02–1.09 with the usual 0.6 ms).
//!
//! `cargo bench -p depthhold-sitl --bench speedup` (about 2 minutes: the ×1 flight is 50 s).

// The integration tests' rigs, of which this uses a part (and not all they re-export).
#![allow(dead_code, unused_imports)]

#[path = "../tests/daemon_support/mod.rs"]
mod daemon_support;
#[path = "../tests/serve_support/mod.rs"]
mod serve_support;

use daemon_support::{Rig, SURFACE_HPA, rms};
use std::time::Duration;

/// One flight at `speedup`: RMS tracking error (m), longest wall gap between ticks (s), and
/// the speed-up the SITL achieved.
fn step_run(speedup: f64) -> (f64, f64, f64) {
    let mut rig = Rig::start(
        10.0,
        speedup,
        &[("DH_DEPTH", 12.0), ("DH_SURF_PRESS", SURFACE_HPA)],
    );
    rig.arm(true);
    rig.wait_until("ENGAGED", Duration::from_secs(10), |r| r.state() == 1);
    let t0 = rig.sim_time();
    let trace = rig.record_until(t0 + 40.0);
    let achieved = rig.sitl.achieved_speedup();
    let rows = rig.stop_daemon();
    let gap = rows
        .windows(2)
        .filter(|w| w[0].state == 1)
        .map(|w| w[1].wall - w[0].wall)
        .fold(0.0, f64::max);
    // The reference at each true sample's time is the last tick's z_d.
    let mut k = 0;
    let errors = trace.iter().filter_map(|s| {
        while k + 1 < rows.len() && rows[k + 1].t <= s.time_s {
            k += 1;
        }
        let r = rows.get(k)?;
        (r.state == 1 && (s.time_s - r.t).abs() < 0.1).then(|| s.plant.depth() - r.z_d)
    });
    (rms(errors), gap, achieved)
}

fn main() {
    // `cargo bench` passes `--bench`; nothing else is read.
    let (slow, slow_gap, _) = step_run(1.0);
    println!(
        "x1:  RMS {:.2} cm, longest wall gap between ticks {:.1} ms",
        100.0 * slow,
        1e3 * slow_gap
    );
    for _ in 0..3 {
        let (fast, gap, achieved) = step_run(50.0);
        println!(
            "x50: RMS {:.2} cm (ratio to x1 {:.2}), SITL at x{achieved:.1}, longest wall gap {:.1} ms",
            100.0 * fast,
            fast / slow,
            1e3 * gap
        );
    }
}
