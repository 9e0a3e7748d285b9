//! One controller step of each depth law and one reference-generator step, at the daemon's
//! defaults (REMUS 100, ±15° fins, 50 Hz). Run: `cargo bench -j1 --bench control`.

use depthhold::control::{
    DepthController, Law, Measurement, RefSample, ReferenceGenerator, Target,
};
use depthhold::params::ParamStore;
use depthhold::params::key;
use divan::{Bencher, black_box};

fn main() {
    divan::main();
}

const DT: f64 = 0.02;

fn measurement(k: usize) -> Measurement {
    let s = (k as f64 * 0.01).sin();
    Measurement {
        z: 5.2 + 0.1 * s,
        z_dot: 0.05 * s,
        theta: 0.05 * s,
        phi: 0.01,
        psi: 0.3,
        p: 0.001,
        q: 0.02 * s,
        r: 0.002,
        u: 1.54,
        w: 0.01 * s,
        ..Measurement::default()
    }
}

fn reference() -> RefSample {
    RefSample {
        z: 5.0,
        z_dot: 0.1,
        z_ddot: 0.01,
        z_dddot: 0.001,
    }
}

fn bench_law(bencher: Bencher, law: Law) {
    bench_law_with(bencher, law, &[]);
}

fn bench_law_with(bencher: Bencher, law: Law, changes: &[(depthhold::params::Key, f32)]) {
    let mut params = ParamStore::daemon();
    params
        .set(key::DH_LAW, law.param_value() as f32)
        .expect("valid law");
    for &(k, v) in changes {
        params.set(k, v).expect("valid value");
    }
    let mut ctl = DepthController::new(&params);
    let meas: Vec<Measurement> = (0..1024)
        .map(|k| Measurement {
            u_water: 1.7 + 0.01 * (k as f64 * 0.01).cos(),
            ..measurement(k)
        })
        .collect();
    let reference = reference();
    let mut k = 0usize;
    bencher.bench_local(|| {
        k += 1;
        let m = &meas[k & 1023];
        ctl.step(
            black_box(k as f64 * DT),
            black_box(m),
            black_box(&reference),
        )
    });
}

#[divan::bench(sample_count = 200, sample_size = 1000)]
fn backstepping_step(bencher: Bencher) {
    bench_law(bencher, Law::Backstepping);
}

/// The same with step 1 at the dive speed through the water (DH_KALPHA, DH_UW_DIVE).
#[divan::bench(sample_count = 200, sample_size = 1000)]
fn backstepping_step_water_dive(bencher: Bencher) {
    bench_law_with(
        bencher,
        Law::Backstepping,
        &[(key::DH_KALPHA, 0.14), (key::DH_UW_DIVE, 1.0)],
    );
}

/// The same without the dive speed's fit to the depth rate (DH_DIVE_FIT 0): what the fit,
/// on by default, adds to a step.
#[divan::bench(sample_count = 200, sample_size = 1000)]
fn backstepping_step_no_dive_fit(bencher: Bencher) {
    bench_law_with(bencher, Law::Backstepping, &[(key::DH_DIVE_FIT, 0.0)]);
}

#[divan::bench(sample_count = 200, sample_size = 1000)]
fn linearised_step(bencher: Bencher) {
    bench_law(bencher, Law::Linearised);
}

#[divan::bench(sample_count = 200, sample_size = 1000)]
fn pid_step(bencher: Bencher) {
    bench_law(bencher, Law::Pid);
}

/// A reference step while the follower is moving (a far set-point: the time-optimal rule
/// runs on every sub-step, four per 20 ms step).
#[divan::bench(sample_count = 200, sample_size = 1000)]
fn reference_step_moving(bencher: Bencher) {
    bench_reference(bencher, 5000.0);
}

/// A reference step once the follower has settled on its set-point (the linear terminal law).
#[divan::bench(sample_count = 200, sample_size = 1000)]
fn reference_step_settled(bencher: Bencher) {
    bench_reference(bencher, 5.0);
}

fn bench_reference(bencher: Bencher, depth: f64) {
    let params = ParamStore::daemon();
    let mut generator = ReferenceGenerator::from_params(&params).expect("default limits");
    generator
        .set_target(0.0, Target::Hold { depth }, 5.0, 0.0)
        .expect("valid target");
    let mut k = 0usize;
    bencher.bench_local(|| {
        k += 1;
        generator.step(black_box(k as f64 * DT))
    });
}
