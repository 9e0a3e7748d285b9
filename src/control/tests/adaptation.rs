//! The practical modifications of (30): no wind-up while the fin is saturated, and the
//! projection ball around Θ0.

use super::design_model::{DesignModel, paper_config};
use crate::control::backstepping::Backstepping;
use crate::control::regressor::{Regressor, dot};
use crate::control::{Measurement, RefSample};
use crate::params::key;

fn stuck_measurement() -> Measurement {
    // Deep, pitching up: x3 large, the command far beyond a 15° fin.
    Measurement {
        z: 14.0,
        theta: 0.3,
        q: 0.2,
        u: 1.6,
        ..Measurement::default()
    }
}

#[test]
fn adaptation_does_not_deepen_fin_saturation() {
    let model = DesignModel::paper();
    let mut cfg = paper_config(&model);
    cfg.fin_max = 15f64.to_radians();
    cfg.adaptation.gamma = 5.0;
    cfg.adaptation.theta0 = model.theta_true.map(|v| 0.5 * v);
    let mut law = Backstepping::new(cfg);
    let m = stuck_measurement();
    let r = RefSample {
        z: 10.0,
        ..RefSample::default()
    };
    let phi = Regressor::new(cfg.phi_mask).evaluate(&m).unwrap();
    let authority = cfg.fs * cfg.u0 * cfg.u0;
    let first = law.step(0.0, &m, &r);
    assert!(first.saturated, "premise: the fin must be saturated");
    let side = first.stern.signum();
    // The plain law (30) would push further into the limit: −Φᵀ(x3 Φ)/authority has that sign.
    let plain = -first.x3 * dot(&phi, &phi) / authority;
    assert!(plain * side > 0.0, "premise: unmodified (30) would wind up");
    let start = *law.theta_hat();
    for k in 1..500 {
        let out = law.step(k as f64 * 0.01, &m, &r);
        assert!(out.saturated);
    }
    let moved: [f64; 13] = std::array::from_fn(|n| law.theta_hat()[n] - start[n]);
    let push = -dot(&phi, &moved) / authority;
    assert!(
        push * side <= 1e-12,
        "Θ̂ moved the unsaturated command {push} rad further into the limit"
    );
}

#[test]
fn projection_keeps_theta_hat_in_the_ball() {
    let model = DesignModel::paper();
    let mut cfg = paper_config(&model);
    cfg.adaptation.gamma = 100.0;
    cfg.adaptation.radius = 1.5;
    let theta0 = cfg.adaptation.theta0;
    let mut law = Backstepping::new(cfg);
    let m = stuck_measurement();
    let r = RefSample {
        z: 10.0,
        ..RefSample::default()
    };
    for k in 0..2000 {
        law.step(k as f64 * 0.01, &m, &r);
        let d: f64 = law
            .theta_hat()
            .iter()
            .zip(&theta0)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        assert!(d <= 1.5 + 1e-9, "|Θ̂ − Θ0| = {d}");
    }
    let d: f64 = law
        .theta_hat()
        .iter()
        .zip(&theta0)
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        .sqrt();
    assert!(
        d > 1.4,
        "premise: the estimate should have reached the ball's edge ({d})"
    );
}

/// A long gap in vehicle time is integrated as at most `MAX_STEP`, and a time that goes back
/// integrates nothing.
#[test]
fn time_gaps_do_not_kick_the_adaptation() {
    let model = DesignModel::paper();
    let mut cfg = paper_config(&model);
    cfg.adaptation.gamma = 1.0;
    let mut a = Backstepping::new(cfg);
    let mut b = Backstepping::new(cfg);
    let m = Measurement {
        z: 10.05,
        q: 0.01,
        u: 1.6,
        ..Measurement::default()
    };
    let r = RefSample {
        z: 10.0,
        ..RefSample::default()
    };
    a.step(0.0, &m, &r);
    a.step(1000.0, &m, &r);
    b.step(0.0, &m, &r);
    b.step(crate::control::MAX_STEP, &m, &r);
    assert_eq!(a.theta_hat(), b.theta_hat());
    let held = *a.theta_hat();
    a.step(10.0, &m, &r);
    assert_eq!(a.theta_hat(), &held, "a time going back integrated");
}

/// A vehicle's model loaded one parameter at a time, as a `.parm` over MAVLink arrives
/// (`depthhold identify` writes DH_MQ and DH_FS before the DH_TH0_*): the new m_q resets Θ̂
/// to the prior in force then, and the priors that follow carry it along, so Θ̂ ends on the
/// new prior, not on the old vehicle's.
#[test]
fn theta_hat_follows_a_prior_loaded_after_the_pitch_model() {
    use crate::params::ParamStore;
    let mut p = ParamStore::daemon();
    let mut law =
        Backstepping::new(crate::control::backstepping::BacksteppingConfig::from_params(&p));
    // Adapted away from REMUS's prior.
    let mut adapted = *law.theta_hat();
    adapted[0] += 0.25;
    law.set_theta_hat(adapted);
    for (name, value) in [
        ("DH_MQ", 50022.0),
        ("DH_FS", -3128.0),
        ("DH_TH0_SINT", -1629.0),
        ("DH_TH0_UQ", -13749.0),
    ] {
        p.set(name, value).unwrap();
        law.set_params(&p);
    }
    let want = crate::control::backstepping::BacksteppingConfig::from_params(&p)
        .adaptation
        .theta0;
    assert_eq!(law.theta_hat(), &want);
    // Within one vehicle, a prior retuned keeps what was adapted relative to it.
    let mut adapted = want;
    adapted[3] += 7.0;
    law.set_theta_hat(adapted);
    p.set(key::DH_TH0_SINT, -1700.0).unwrap();
    law.set_params(&p);
    let now = crate::control::backstepping::BacksteppingConfig::from_params(&p)
        .adaptation
        .theta0;
    for n in 0..now.len() {
        assert!(
            (law.theta_hat()[n] - (now[n] + adapted[n] - want[n])).abs() < 1e-9,
            "{n}"
        );
    }
}
