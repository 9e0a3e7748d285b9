//! Closed-loop properties of the backstepping law on its design model (6)/(9).

use super::design_model::{DesignModel, Noise, adaptive, paper_config, run, trajectory, v3};
use crate::control::backstepping::{Backstepping, Variant};
use crate::control::stabilising::{StabilisingConfig, StabilisingInput};
use crate::control::{Measurement, RefSample};

const DT: f64 = 1e-3;

/// Start near the reference: small x1, level-ish pitch near α1, so β stays inside the clip.
fn start(traj: u32) -> DesignModel {
    let r = trajectory(traj, 0.0);
    DesignModel::paper().at(r.z + 0.2, 0.05, 0.0)
}

fn lyapunov_run(traj: u32, adapt: bool) {
    let mut model = start(traj);
    let mut cfg = paper_config(&model);
    if adapt {
        cfg = adaptive(cfg, &model);
    }
    let mut law = Backstepping::new(cfg);
    let mut prev: Option<f64> = None;
    let mut worst_rise = f64::NEG_INFINITY;
    let mut max_beta_inside = true;
    let mut last_x1 = f64::NAN;
    run(
        &mut law,
        &mut model,
        |t| trajectory(traj, t),
        |_| 0.0,
        DT,
        60.0,
        |t, out, model, law| {
            let v = v3(out, model, law);
            if let Some(p) = prev {
                worst_rise = worst_rise.max(v - p);
            }
            prev = Some(v);
            let beta = (2.0 * out.x1 - trajectory(traj, t).z_dot) / model.u0;
            max_beta_inside &= beta.abs() < 1.0;
            last_x1 = out.x1;
        },
    );
    assert!(
        max_beta_inside,
        "beta left the clip; the test's premise failed"
    );
    assert!(
        worst_rise <= 1e-10,
        "trajectory {traj}, adapt {adapt}: V3 rose by {worst_rise:e} in one step"
    );
    assert!(
        last_x1.abs() < 1e-3,
        "trajectory {traj}, adapt {adapt}: x1 = {last_x1} after 60 s"
    );
}

#[test]
fn v3_never_increases_and_x1_converges_trajectory_1() {
    lyapunov_run(1, false);
}

#[test]
fn v3_never_increases_and_x1_converges_trajectory_2() {
    lyapunov_run(2, false);
}

#[test]
fn v3_never_increases_with_adaptation_trajectory_1() {
    lyapunov_run(1, true);
}

#[test]
fn v3_never_increases_with_adaptation_trajectory_2() {
    lyapunov_run(2, true);
}

/// θ_max = 30°, L = 0.5 m: an 8 m raw step keeps |θ| under 40° and converges.
fn raw_step(adapt: bool) {
    let mut model = DesignModel::paper().at(2.0, 0.0, 0.0);
    let mut cfg = paper_config(&model);
    cfg.pitch_max = 30f64.to_radians();
    cfg.x1_bound = 0.5;
    if adapt {
        cfg = adaptive(cfg, &model);
        cfg.adaptation.radius = 0.0;
    }
    let mut law = Backstepping::new(cfg);
    let mut max_theta: f64 = 0.0;
    let mut last = (0.0, 0.0);
    let step = RefSample {
        z: 10.0,
        ..RefSample::default()
    };
    run(
        &mut law,
        &mut model,
        |_| step,
        |_| 0.0,
        DT,
        80.0,
        |_, out, m, _| {
            max_theta = max_theta.max(m.theta.abs());
            last = (out.x1, m.theta);
        },
    );
    assert!(
        max_theta < 40f64.to_radians(),
        "adapt {adapt}: pitch reached {:.1} deg",
        max_theta.to_degrees()
    );
    assert!(
        last.0.abs() < 1e-3,
        "adapt {adapt}: x1 = {} at the end",
        last.0
    );
    assert!(
        last.1.abs() < 1e-3,
        "adapt {adapt}: pitch {} at the end",
        last.1
    );
}

#[test]
fn raw_8m_step_with_pitch_limit_and_bounded_cross_term() {
    raw_step(false);
}

#[test]
fn raw_8m_step_with_pitch_limit_and_bounded_cross_term_adaptive() {
    raw_step(true);
}

/// Lemma 1: with x2 = 0 (θ = α1) and |β| ≥ 1, x1 still shrinks, for the paper's clip and for
/// a pitch limit, with |ż_d| < u0 s.
#[test]
fn lemma_1_x1_decreases_when_beta_is_clipped() {
    for (pitch_max, zd_dot_amp) in [(90f64, 1.2), (30.0, 0.6)] {
        let cfg = StabilisingConfig {
            k1: 2.0,
            k2: 8.0,
            u0: 1.6,
            pitch_max: pitch_max.to_radians(),
            x1_bound: 0.0,
            linearised: false,
        };
        for x1_0 in [-20.0, -3.0, 3.0, 20.0] {
            let (mut z, dt) = (x1_0, 1e-2);
            let mut prev = f64::INFINITY;
            let mut clipped_steps = 0;
            for k in 0..30_000 {
                let t = k as f64 * dt;
                let (zd, zd_dot) = (
                    zd_dot_amp * (0.5 * t).sin() / 0.5,
                    zd_dot_amp * (0.5 * t).cos(),
                );
                let x1 = z - zd;
                let s = cfg.evaluate(&StabilisingInput {
                    x1,
                    z_d_dot: zd_dot,
                    theta: 0.0,
                    ..StabilisingInput::default()
                });
                if s.beta.abs() >= cfg.pitch_max.sin() {
                    clipped_steps += 1;
                    assert!(
                        x1.abs() < prev,
                        "θmax {pitch_max}, x1(0) {x1_0}: |x1| rose to {} at t = {t}",
                        x1.abs()
                    );
                }
                prev = x1.abs();
                // x2 = 0: the vehicle flies θ = α1 exactly, ż = −u0 sin α1.
                z += dt * (-cfg.u0 * s.alpha1.sin());
                let _ = zd;
            }
            assert!(clipped_steps > 10, "the clip was never reached");
            assert!(
                prev < 1e-2,
                "θmax {pitch_max}, x1(0) {x1_0}: x1 ended at {prev}"
            );
        }
    }
}

/// σ-modification keeps Θ̂ bounded on a non-exciting reference (a constant depth) under a
/// bounded random disturbance, over 10 000 s, within the bound the σ term implies.
#[test]
fn sigma_modification_keeps_theta_hat_bounded() {
    let mut model = DesignModel::paper().at(10.0, 0.0, 0.0);
    let mut cfg = adaptive(paper_config(&model), &model);
    cfg.adaptation.sigma = 3.0;
    cfg.adaptation.radius = 0.0; // no projection: σ alone
    cfg.cq = 0.5;
    let theta0 = cfg.adaptation.theta0;
    let mut law = Backstepping::new(cfg);
    let mut noise = Noise::new(7);
    let mut max_dev: f64 = 0.0;
    let mut max_drive: f64 = 0.0;
    let dt = 0.01;
    run(
        &mut law,
        &mut model,
        |_| trajectory(1, 0.0),
        |_| 3.0 - 4.0 * noise.next(), // the paper's Δ = 3 − 4 rand()
        dt,
        10_000.0,
        |_, out, m, law| {
            let meas = m.measurement();
            let phi = m.regressor.evaluate(&meas).unwrap();
            let drive = phi.iter().map(|p| (out.x3 * p).powi(2)).sum::<f64>().sqrt();
            max_drive = max_drive.max(drive);
            let dev = law
                .theta_hat()
                .iter()
                .zip(&theta0)
                .map(|(a, b)| (a - b) * (a - b))
                .sum::<f64>()
                .sqrt();
            max_dev = max_dev.max(dev);
            assert!(dev.is_finite());
        },
    );
    // |Θ̂ − Θ0| ≤ max|x3 Φ| / σ (plus the start distance, here 0).
    assert!(
        max_dev <= max_drive / 3.0 * 1.01 + 1e-9,
        "|Θ̂ − Θ0| reached {max_dev}, above the σ bound {}",
        max_drive / 3.0
    );
    assert!(max_dev < 1.0, "Θ̂ wandered {max_dev} from Θ0");
}

fn stern_of(variant: Variant, theta: f64, x1: f64, z_dot_d: f64) -> f64 {
    let model = DesignModel::paper();
    let mut cfg = paper_config(&model);
    cfg.variant = variant;
    let mut law = Backstepping::new(cfg);
    let meas = Measurement {
        z: 10.0 + x1,
        theta,
        q: 0.01,
        u: model.u0,
        ..Measurement::default()
    };
    let r = RefSample {
        z: 10.0,
        z_dot: z_dot_d,
        ..RefSample::default()
    };
    let out = law.step(0.0, &meas, &r);
    assert!(out.fault.is_none());
    out.stern
}

/// Small pitch: the two laws agree to a few percent; large pitch: they differ materially.
#[test]
fn linearised_law_matches_for_small_pitch_and_differs_at_large_pitch() {
    let small_sin = stern_of(Variant::Sin, 0.02, 0.05, 0.02);
    let small_lin = stern_of(Variant::Linearised, 0.02, 0.05, 0.02);
    assert!(
        (small_sin - small_lin).abs() <= 0.02 * small_sin.abs(),
        "small pitch: {small_sin} vs {small_lin}"
    );
    let big_sin = stern_of(Variant::Sin, 0.9, 0.3, -1.2);
    let big_lin = stern_of(Variant::Linearised, 0.9, 0.3, -1.2);
    assert!(
        (big_sin - big_lin).abs() > 0.2 * big_sin.abs().max(big_lin.abs()),
        "large pitch: {big_sin} vs {big_lin}"
    );
}

/// On trajectory 2 (|θ| ≲ 20°) both laws track alike in closed loop, as the paper reports.
#[test]
fn linearised_and_sin_laws_track_trajectory_2_alike() {
    let mut worst = [0.0f64; 2];
    for (n, variant) in [Variant::Sin, Variant::Linearised].into_iter().enumerate() {
        let mut model = start(2);
        let mut cfg = paper_config(&model);
        cfg.variant = variant;
        let mut law = Backstepping::new(cfg);
        run(
            &mut law,
            &mut model,
            |t| trajectory(2, t),
            |_| 0.0,
            2e-3,
            60.0,
            |t, out, _, _| {
                if t > 20.0 {
                    worst[n] = worst[n].max(out.x1.abs());
                }
            },
        );
    }
    assert!(worst[0] < 1e-3, "sin law: |x1| up to {}", worst[0]);
    assert!(worst[1] < 0.05, "linearised law: |x1| up to {}", worst[1]);
}
