//! The stern-command low-pass (DH_FIN_TAU): a first-order response to the law's command, the
//! first command passed through, neutral after a fault, saturation judged on the law's own
//! command, and τ = 0 as no filter at all.

use super::design_model::{DesignModel, paper_config};
use crate::control::backstepping::{Backstepping, BacksteppingConfig};
use crate::control::{Measurement, RefSample};

const HOLD: RefSample = RefSample {
    z: 10.0,
    z_dot: 0.0,
    z_ddot: 0.0,
    z_dddot: 0.0,
};

fn meas(z: f64) -> Measurement {
    Measurement {
        z,
        u: 1.6,
        ..Measurement::default()
    }
}

fn config(fin_tau: f64) -> BacksteppingConfig {
    let mut cfg = paper_config(&DesignModel::paper());
    cfg.fin_tau = fin_tau;
    cfg.fin_max = 60f64.to_radians();
    cfg
}

/// The same inputs through the unfiltered law give the target δ; the filtered law moves toward
/// it by h/(τ + h) of the gap each tick.
#[test]
fn the_filter_is_a_first_order_lag_on_the_command() {
    let (tau, h) = (0.05, 0.02);
    let mut raw = Backstepping::new(config(0.0));
    let mut filtered = Backstepping::new(config(tau));
    // First tick: passes through.
    let a = raw.step(0.0, &meas(10.0), &HOLD).stern;
    let b = filtered.step(0.0, &meas(10.0), &HOLD).stern;
    assert_eq!(a, b);
    // A depth step: the law's command jumps, the filtered one follows exponentially.
    let mut prev = b;
    for k in 1..40 {
        let t = k as f64 * h;
        let target = raw.step(t, &meas(10.01), &HOLD).stern;
        let out = filtered.step(t, &meas(10.01), &HOLD).stern;
        let expected = prev + h / (tau + h) * (target - prev);
        assert!(
            (out - expected).abs() < 1e-12,
            "t = {t}: {out} vs {expected}"
        );
        prev = out;
    }
    let target = raw.step(0.8, &meas(10.01), &HOLD).stern;
    assert!(
        (prev - target).abs() < 0.01 * target.abs(),
        "{prev} vs {target}"
    );
}

/// After a fault (neutral fin) the filter resumes from neutral, not from the old command; a
/// reset lets the next command through.
#[test]
fn after_a_fault_the_filter_starts_from_neutral() {
    let tau = 0.1;
    let mut law = Backstepping::new(config(tau));
    for k in 0..20 {
        law.step(k as f64 * 0.02, &meas(10.01), &HOLD);
    }
    let slow = Measurement {
        u: 0.05,
        ..meas(10.01)
    };
    let out = law.step(0.4, &slow, &HOLD);
    assert!(out.fault.is_some() && out.stern == 0.0);
    let mut reference = Backstepping::new(config(0.0));
    reference.set_theta_hat(*law.theta_hat());
    let target = reference.step(0.42, &meas(10.01), &HOLD).stern;
    let next = law.step(0.42, &meas(10.01), &HOLD).stern;
    let expected = 0.02 / (tau + 0.02) * target;
    assert!(
        (next - expected).abs() < 1e-3 * target.abs(),
        "{next} vs {expected}"
    );
    law.reset();
    let first = law.step(0.0, &meas(10.01), &HOLD).stern;
    let mut fresh = Backstepping::new(config(0.0));
    fresh.set_theta_hat(*law.theta_hat());
    assert_eq!(first, fresh.step(0.0, &meas(10.01), &HOLD).stern);
}

/// The saturation flag (and so the anti-wind-up) reads the law's command, which a slow filter
/// would otherwise hide for several ticks.
#[test]
fn saturation_is_judged_on_the_laws_command() {
    let mut cfg = config(0.5);
    cfg.fin_max = 5f64.to_radians();
    let mut law = Backstepping::new(cfg);
    law.step(0.0, &meas(10.0), &HOLD);
    let out = law.step(0.02, &meas(10.5), &HOLD);
    assert!(out.saturated);
    assert!(out.stern.abs() < 5f64.to_radians());
}
