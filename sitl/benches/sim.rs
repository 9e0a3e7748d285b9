//! Speed of the offline simulator: one 600 s closed-loop run of realistic trajectory 2, and of
//! the realistic 0 → 10 m dive (the one `benches/peer-remus100.sh` flies beside the peer) —
//! the daemon's Pilot at 50 Hz, the plant at 50 Hz, all sensors, the record of every tick.
//! The target is "well under a second" (real-time factor above 1000). Run with
//! `cargo bench -p depthhold-sitl --bench sim`.

use depthhold::params::key;
use depthhold_sitl::sim;
use depthhold_vehicle::scenario::Scenario;
use std::path::Path;

fn main() {
    divan::main();
}

fn scenario() -> Scenario {
    scenario_named("realistic-traj2")
}

fn scenario_named(name: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenarios/{name}.toml"));
    let mut s = Scenario::load(&path).expect("scenario");
    s.duration_s = 600.0;
    s
}

#[divan::bench(sample_count = 10)]
fn run_600_s_backstepping() -> f64 {
    let s = scenario();
    sim::run(divan::black_box(&s)).expect("run").metrics.rms_m
}

#[divan::bench(sample_count = 10)]
fn run_600_s_pid() -> f64 {
    let s = scenario();
    let mut params = s.control.params.clone();
    params.set(key::DH_LAW, 2.0).expect("law");
    sim::run_with(divan::black_box(&s), &params)
        .expect("run")
        .metrics
        .rms_m
}

/// The 600 s dive, timed alone: the scenario is read outside the timed run, so the
/// figure is the closed loop and its record (what `sim --json` reports as `wall_s`) plus the
/// metrics. 20 000× real time is 30 ms.
#[divan::bench(sample_count = 30)]
fn run_600_s_dive(bencher: divan::Bencher) {
    bencher
        .with_inputs(|| scenario_named("realistic-dive"))
        .bench_local_refs(|s| sim::run(divan::black_box(s)).expect("run").metrics.rms_m);
}

/// The record of the 600 s dive written as CSV (30 000 rows, 9.5 MB) to a sink: the part of
/// `depthhold-sitl sim`'s process after the flight that the file format costs.
#[divan::bench(sample_count = 20)]
fn write_600_s_dive_csv(bencher: divan::Bencher) {
    let run = sim::run(&scenario_named("realistic-dive")).expect("run");
    bencher.bench_local(|| {
        let mut out = std::io::sink();
        sim::write_csv(&mut out, divan::black_box(&run.rows)).expect("write");
    });
}

/// The 600 s dive with its CSV formatted and written (to a sink) on another thread while it
/// flies, as `depthhold-sitl sim` does: against `run_600_s_dive`, what the CSV adds to the
/// flight.
#[divan::bench(sample_count = 30)]
fn run_600_s_dive_with_csv(bencher: divan::Bencher) {
    bencher
        .with_inputs(|| scenario_named("realistic-dive"))
        .bench_local_refs(|s| {
            let run =
                sim::run_with_csv(divan::black_box(s), &s.control.params, &mut std::io::sink())
                    .expect("run");
            run.metrics.rms_m
        });
}

/// The 600 s dive's six-panel PNG (1400 × 1860 px), drawn and encoded to a file: what the
/// plot adds to `depthhold-sitl sim` (drawn beside the CSV's writing).
#[divan::bench(sample_count = 20)]
fn plot_600_s_dive(bencher: divan::Bencher) {
    let run = sim::run(&scenario_named("realistic-dive")).expect("run");
    let dir = tempfile::tempdir().expect("temp dir");
    let png = dir.path().join("dive.png");
    bencher.bench_local(|| sim::plot_run(divan::black_box(&run), &png).expect("plot"));
}
