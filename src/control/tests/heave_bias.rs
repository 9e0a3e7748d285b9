//! The heave-bias estimate d̂ of step 1 on the design model with a constant depth-rate bias d
//! (`ż = −u0 sin θ + d`): the paper's law keeps a depth offset, the estimate removes it; the
//! step-1 algebra of `stabilising.rs`; what the composite function does; the practical
//! modifications (bound, anti-wind-up, freeze, reset).

use super::design_model::{DesignModel, heave_bias, paper_config, run, trajectory, v3};
use crate::control::backstepping::{Backstepping, Variant};
use crate::control::stabilising::{StabilisingConfig, StabilisingInput};
use crate::control::{DepthOutput, Measurement, RefSample};

const DT: f64 = 1e-3;
/// The trim of the +7 N buoyancy case: θ ≈ −2.5° with w ≈ −0.067 m/s (docs/reference/auv-model.md §5.2).
const BUOYANCY_TRIM_BIAS: f64 = -0.067;

/// Fly `traj` from rest at the reference (x1 = 0, level, q = 0) with a bias `d`; return the
/// last x1 and d̂.
fn hold(traj: u32, d: f64, gamma_z: f64, variant: Variant, duration: f64) -> (f64, f64) {
    let r = trajectory(traj, 0.0);
    let mut model = DesignModel::paper().with_bias(d).at(r.z, 0.0, 0.0);
    model.linear = variant == Variant::Linearised;
    let mut cfg = heave_bias(paper_config(&model), gamma_z, 0.3);
    cfg.variant = variant;
    let mut law = Backstepping::new(cfg);
    let mut last = (f64::NAN, f64::NAN);
    run(
        &mut law,
        &mut model,
        |t| trajectory(traj, t),
        |_| 0.0,
        DT,
        duration,
        |_, out, _, law| last = (out.x1, law.d_hat()),
    );
    last
}

/// The paper's law (γ_z = 0) settles off the reference under a constant ż bias — shallow for
/// the buoyancy trim's upward bias, deep for a downward one — and d̂ stays 0.
#[test]
fn the_papers_law_keeps_a_depth_offset_under_a_heave_bias() {
    for d in [BUOYANCY_TRIM_BIAS, 0.05] {
        let (x1, d_hat) = hold(1, d, 0.0, Variant::Sin, 100.0);
        assert_eq!(d_hat, 0.0);
        assert!(
            x1.abs() > 0.01 && x1.signum() == d.signum(),
            "d = {d}: x1 = {x1} m"
        );
    }
}

/// With γ_z > 0 the same runs end on the reference with d̂ = d, for both design models, on the
/// hold and the sine, for an upward and a downward bias.
#[test]
fn the_heave_bias_estimate_removes_the_offset_and_converges_to_the_bias() {
    for variant in [Variant::Sin, Variant::Linearised] {
        for traj in [1, 2] {
            for d in [BUOYANCY_TRIM_BIAS, 0.05] {
                let (x1, d_hat) = hold(traj, d, 0.2, variant, 150.0);
                assert!(
                    x1.abs() < 1e-4,
                    "{variant:?}, trajectory {traj}, d = {d}: x1 = {x1} m"
                );
                assert!(
                    (d_hat - d).abs() < 1e-4,
                    "{variant:?}, trajectory {traj}, d = {d}: d̂ = {d_hat}"
                );
            }
        }
    }
}

/// Step 1 alone (x2 = 0: the vehicle flies θ = α1 exactly, ż = −u0 sin α1 + d) with the law's
/// own α1, σ(x1) and d̂̇: `V1' = V1 + d̃²/(2γ_z)` falls at exactly `k1 σ(x1) x1` — the cross
/// term σ d̃ cancels — for the paper's x1 and the bounded σ, either sign of d.
#[test]
fn step_1_composite_falls_at_k1_sigma_x1() {
    for (x1_bound, d, x1_0) in [
        (0.0, BUOYANCY_TRIM_BIAS, 0.3),
        (0.5, 0.1, -0.4),
        (3.0, -0.2, 0.4),
    ] {
        let (gamma_z, dt) = (0.5, 1e-3);
        let cfg = StabilisingConfig {
            k1: 1.5,
            k2: 3.0,
            u0: 1.54,
            pitch_max: 30f64.to_radians(),
            x1_bound,
            linearised: false,
        };
        let v1 = |x1: f64, d_hat: f64| {
            let lncosh = if x1_bound > 0.0 {
                x1_bound * x1_bound * (x1 / x1_bound).cosh().ln()
            } else {
                0.5 * x1 * x1
            };
            lncosh + (d - d_hat).powi(2) / (2.0 * gamma_z)
        };
        // (ẋ1, d̂̇) from the law at a state; the reference holds still.
        let field = |x1: f64, d_hat: f64| {
            let s = cfg.evaluate(&StabilisingInput {
                x1,
                d_hat,
                d_hat_gain: gamma_z,
                ..StabilisingInput::default()
            });
            assert!(!s.clipped, "the test's premise: β inside the clip");
            ([-cfg.u0 * s.alpha1.sin() + d, s.d_hat_dot], s.sigma_x1)
        };
        let (mut x1, mut d_hat) = (x1_0, 0.0);
        let v_start = v1(x1, d_hat);
        let mut integral = 0.0; // ∫ −k1 σ x1 dt, trapezoid
        for _ in 0..20_000 {
            let (k1, sig) = field(x1, d_hat);
            let (k2, _) = field(x1 + 0.5 * dt * k1[0], d_hat + 0.5 * dt * k1[1]);
            let (k3, _) = field(x1 + 0.5 * dt * k2[0], d_hat + 0.5 * dt * k2[1]);
            let (k4, _) = field(x1 + dt * k3[0], d_hat + dt * k3[1]);
            let nx = x1 + dt / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]);
            let nd = d_hat + dt / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]);
            let rise = v1(nx, nd) - v1(x1, d_hat);
            assert!(
                rise <= 1e-15,
                "L = {x1_bound}, d = {d}: V1' rose by {rise:e}"
            );
            integral -= cfg.k1 * 0.5 * dt * (sig * x1 + field(nx, nd).1 * nx);
            (x1, d_hat) = (nx, nd);
        }
        let change = v1(x1, d_hat) - v_start;
        assert!(
            (change - integral).abs() < 1e-6 * v_start,
            "L = {x1_bound}, d = {d}: V1' fell by {change:e}, ∫ −k1 σ x1 = {integral:e}"
        );
        assert!(x1.abs() < 1e-4 && (d_hat - d).abs() < 1e-4, "{x1} {d_hat}");
    }
}

/// Certainty equivalence: with the bias known (d̂ = d held, γ_z = 0) the law is the paper's law
/// on the biased model, and the paper's V3 never increases, as without a bias.
#[test]
fn with_the_bias_known_the_papers_v3_never_increases() {
    for traj in [1, 2] {
        let d = BUOYANCY_TRIM_BIAS;
        let r = trajectory(traj, 0.0);
        let mut model = DesignModel::paper().with_bias(d).at(r.z + 0.2, 0.05, 0.0);
        let mut law = Backstepping::new(heave_bias(paper_config(&model), 0.0, 0.3));
        law.set_d_hat(d);
        let mut prev: Option<f64> = None;
        let mut worst = f64::NEG_INFINITY;
        let mut last_x1 = f64::NAN;
        run(
            &mut law,
            &mut model,
            |t| trajectory(traj, t),
            |_| 0.0,
            DT,
            60.0,
            |_, out, m, law| {
                let v = v3(out, m, law);
                if let Some(p) = prev {
                    worst = worst.max(v - p);
                }
                prev = Some(v);
                last_x1 = out.x1;
            },
        );
        assert!(worst <= 1e-10, "trajectory {traj}: V3 rose by {worst:e}");
        assert!(last_x1.abs() < 1e-3, "trajectory {traj}: x1 = {last_x1}");
    }
}

/// What the model-based derivatives cost. The law's α̇1 uses d̂ where the plant has d, so steps
/// 2 and 3 see a term in d̃ that the update d̂̇ = γ_z σ(x1) does not cancel: from rest on the
/// reference with d̂ = 0, `V3 + d̃²/(2γ_z)` rises for a while before it falls (a monotone
/// composite would need tuning functions, see `stabilising.rs`). It stays bounded and the loop
/// still converges.
#[test]
fn the_full_composite_rises_during_the_bias_transient_and_the_loop_converges() {
    for (d, gamma_z) in [(BUOYANCY_TRIM_BIAS, 0.1), (0.1, 1.0)] {
        let r = trajectory(1, 0.0);
        let mut model = DesignModel::paper().with_bias(d).at(r.z, 0.0, 0.0);
        let mut law = Backstepping::new(heave_bias(paper_config(&model), gamma_z, 0.3));
        let (mut v0, mut v_max) = (f64::NAN, f64::NEG_INFINITY);
        let mut last = (f64::NAN, f64::NAN, f64::NAN);
        run(
            &mut law,
            &mut model,
            |t| trajectory(1, t),
            |_| 0.0,
            DT,
            200.0,
            |t, out, m, law| {
                let v = v3(out, m, law);
                if t == 0.0 {
                    v0 = v;
                }
                v_max = v_max.max(v);
                last = (out.x1, law.d_hat(), v);
            },
        );
        let rise = v_max / v0 - 1.0;
        assert!(
            rise > 1e-3 && rise < 0.6,
            "d = {d}, γ_z = {gamma_z}: V3' peaked at {rise:.4} above its start"
        );
        assert!(last.0.abs() < 1e-4 && (last.1 - d).abs() < 1e-4, "{last:?}");
        assert!(last.2 < 1e-6 * v0, "V3' ended at {} of {v0}", last.2);
    }
}

/// |d̂| never leaves ±DH_DBIAS_MAX; a bias beyond it leaves the remainder as an offset.
#[test]
fn the_estimate_is_projected_onto_its_bound() {
    let r = trajectory(1, 0.0);
    let mut model = DesignModel::paper().with_bias(0.3).at(r.z, 0.0, 0.0);
    let mut law = Backstepping::new(heave_bias(paper_config(&model), 0.5, 0.1));
    let mut max_abs: f64 = 0.0;
    let mut last_x1 = 0.0;
    run(
        &mut law,
        &mut model,
        |t| trajectory(1, t),
        |_| 0.0,
        DT,
        100.0,
        |_, out, _, law| {
            max_abs = max_abs.max(law.d_hat().abs());
            last_x1 = out.x1;
        },
    );
    assert!(max_abs <= 0.1, "|d̂| reached {max_abs}");
    assert_eq!(law.d_hat(), 0.1);
    assert!(
        last_x1 > 0.01,
        "x1 = {last_x1}: the unmodelled 0.2 m/s shows"
    );
    // A smaller bound clamps at once.
    let mut cfg = *law.config();
    cfg.heave_bias.max = 0.05;
    law.set_config(cfg);
    assert_eq!(law.d_hat(), 0.05);
}

fn meas(z: f64) -> Measurement {
    Measurement {
        z,
        theta: 0.0,
        q: 0.0,
        u: 1.6,
        ..Measurement::default()
    }
}

const HOLD: RefSample = RefSample {
    z: 10.0,
    z_dot: 0.0,
    z_ddot: 0.0,
    z_dddot: 0.0,
};

/// A law stepped `n` times at 50 Hz from `t0` at depth `z`.
fn steps(law: &mut Backstepping, t0: f64, z: f64, n: usize) -> f64 {
    let mut stern = 0.0;
    for k in 0..n {
        let out = law.step(t0 + k as f64 * 0.02, &meas(z), &HOLD);
        assert!(out.fault.is_none());
        stern = out.stern;
    }
    stern
}

fn biased_law(fin_max_deg: f64) -> Backstepping {
    let model = DesignModel::paper();
    let mut cfg = heave_bias(paper_config(&model), 0.5, 0.3);
    cfg.fin_max = fin_max_deg.to_radians();
    Backstepping::new(cfg)
}

/// Shallow of the reference (x1 < 0) d̂ goes negative (nose down, dive back); deep, positive.
#[test]
fn the_estimate_moves_the_way_that_closes_the_depth_error() {
    let mut law = biased_law(60.0);
    steps(&mut law, 0.0, 9.995, 50);
    assert!(law.d_hat() < 0.0, "{}", law.d_hat());
    let mut law = biased_law(60.0);
    steps(&mut law, 0.0, 10.005, 50);
    assert!(law.d_hat() > 0.0, "{}", law.d_hat());
}

/// While the fin is saturated, d̂ does not move in the direction that would push the command
/// further past the limit; in the other direction it still moves.
#[test]
fn no_wind_up_while_the_fin_is_saturated() {
    // Shallow: d̂ wants to fall, which asks for more nose down — δs < 0 on the paper's model,
    // whose F_s > 0. Pinned on the negative limit by a pitch far nose-up, d̂ must hold.
    let mut law = biased_law(1.0);
    let pitched = Measurement {
        z: 9.95,
        theta: 0.4,
        ..meas(9.95)
    };
    for k in 0..50 {
        let out = law.step(k as f64 * 0.02, &pitched, &HOLD);
        assert!(out.saturated && out.stern < 0.0, "{out:?}");
    }
    assert_eq!(law.d_hat(), 0.0, "d̂ wound up against the saturated fin");
    // Deep with the same saturation: d̂ rises, which relieves the fin.
    let mut law = biased_law(1.0);
    let deep = Measurement {
        z: 10.05,
        ..pitched
    };
    for k in 0..50 {
        let out = law.step(k as f64 * 0.02, &deep, &HOLD);
        assert!(out.saturated && out.stern < 0.0, "{out:?}");
    }
    assert!(law.d_hat() > 0.0);
}

/// The daemon's freeze holds d̂ with Θ̂; a reset (reboot, re-engage) keeps it; resetting the
/// adaptation returns it to 0.
#[test]
fn freeze_reset_and_reset_adaptation() {
    let mut law = biased_law(60.0);
    steps(&mut law, 0.0, 9.995, 50);
    let held = law.d_hat();
    assert!(held < 0.0);
    law.freeze_adaptation(true);
    steps(&mut law, 1.0, 9.995, 50);
    assert_eq!(law.d_hat(), held);
    law.freeze_adaptation(false);
    law.reset();
    assert_eq!(law.d_hat(), held);
    steps(&mut law, 0.0, 9.995, 50);
    assert!(law.d_hat() < held);
    law.reset_adaptation();
    assert_eq!(law.d_hat(), 0.0);
}

/// Holding d̂ against a saturated fin must not make the command chatter. With the daemon's
/// defaults (but gains (1, 4, 40) and no command filter) on REMUS numbers, a raw 1 m depth step
/// drives the fin onto its ±15° limit and off again; the largest tick-to-tick change of the
/// command is no bigger than the paper's law's (γ_z = 0) on the same step. (Switching d̂̇ out
/// of the derivatives while the fin is held made it 4× bigger.)
#[test]
fn the_saturation_hold_does_not_make_the_command_jump() {
    use crate::control::DepthController;
    use crate::params::ParamStore;
    let fly = |gamma_z: f32| {
        let mut p = ParamStore::daemon();
        for (name, value) in [
            ("DH_K1", 1.0),
            ("DH_K2", 4.0),
            ("DH_K3", 40.0),
            ("DH_FIN_TAU", 0.0),
            ("DH_GAMMA_Z", gamma_z),
        ] {
            p.set(name, value).unwrap();
        }
        let mut ctl = DepthController::new(&p);
        let mut model = DesignModel::remus().at(5.0, 0.0, 0.0);
        let step = RefSample {
            z: 6.0,
            ..RefSample::default()
        };
        let (mut saturated, mut biggest, mut prev) = (0, 0.0f64, None::<f64>);
        for k in 0..1500 {
            let out = ctl.step(k as f64 * 0.02, &model.measurement(), &step);
            assert!(out.fault.is_none());
            saturated += usize::from(out.saturated);
            if let Some(p) = prev {
                biggest = biggest.max((out.stern - p).abs());
            }
            prev = Some(out.stern);
            model.advance(0.02, out.stern, 0.0);
        }
        assert!(saturated > 10, "the fin never saturated: vacuous");
        biggest
    };
    let (paper, biased) = (fly(0.0), fly(0.4));
    assert!(
        biased <= 1.2 * paper,
        "the command jumped {biased} rad in one tick (the paper's law: {paper})"
    );
}

/// The paper's trajectory 2 (10 + 5 sin 0.1 t) flown for `seconds` at [`DT`], no disturbance.
fn fly_sine(
    law: &mut Backstepping,
    model: &mut DesignModel,
    seconds: f64,
    each: impl FnMut(f64, &DepthOutput, &DesignModel, &Backstepping),
) {
    run(law, model, |t| trajectory(2, t), |_| 0.0, DT, seconds, each);
}

/// Fly the paper's trajectory 2 (10 + 5 sin 0.1 t) on a design model whose pitch dives at
/// `factor` × u0, with the dive-speed gain `gamma_u`; the RMS of x1 over the last 100 s of
/// 300 and the last κ̂.
fn sine_at_dive_factor(factor: f64, gamma_u: f64, frozen: bool) -> (f64, f64) {
    let (rms, k, _) = sine_at_dive_factor_fitted(factor, gamma_u, 0.0, frozen);
    (rms, k)
}

/// [`sine_at_dive_factor`] with the dive speed fitted over `fit_tau` seconds (DH_DIVE_FIT),
/// and the law's last dive speed.
fn sine_at_dive_factor_fitted(
    factor: f64,
    gamma_u: f64,
    fit_tau: f64,
    frozen: bool,
) -> (f64, f64, f64) {
    let r = trajectory(2, 0.0);
    let mut model = DesignModel::paper().at(r.z, 0.0, 0.0);
    model.dive_factor = factor;
    let mut cfg = paper_config(&model);
    cfg.dive_speed.gamma = gamma_u;
    cfg.dive_speed.fit_tau = fit_tau;
    let mut law = Backstepping::new(cfg);
    law.freeze_adaptation(frozen);
    let (mut sum, mut n) = (0.0, 0.0);
    let mut last = Measurement::default();
    fly_sine(&mut law, &mut model, 300.0, |t, out, m, _| {
        if t >= 200.0 {
            sum += out.x1 * out.x1;
            n += 1.0;
        }
        last = m.measurement();
    });
    (
        (sum / n).sqrt(),
        law.dive_speed_factor(),
        law.dive_speed_at(&last),
    )
}

/// A vehicle whose pitch dives at 85 % of u0 (its angle of attack, a slower speed over
/// ground): the paper's law tracks the sine with an error that the dive-speed estimate
/// removes — κ̂ goes to 0.85 — while held (frozen) it stays at 1 and changes nothing.
#[test]
fn the_dive_speed_estimate_learns_the_speed_the_pitch_dives_at() {
    let (plain, k_plain) = sine_at_dive_factor(0.85, 0.0, false);
    let (learned, k) = sine_at_dive_factor(0.85, 1.0, false);
    let (frozen, k_frozen) = sine_at_dive_factor(0.85, 1.0, true);
    assert_eq!((k_plain, k_frozen), (1.0, 1.0));
    assert_eq!(plain, frozen, "a frozen estimate is no estimate");
    assert!((k - 0.85).abs() < 0.02, "κ̂ = {k}");
    assert!(
        learned < plain / 5.0,
        "x1 RMS {learned} m learned, {plain} m without"
    );
    // On the paper's own model (κ = 1) it stays where it is.
    let (_, k_one) = sine_at_dive_factor(1.0, 1.0, false);
    assert!((k_one - 1.0).abs() < 0.005, "κ̂ = {k_one}");
}

/// The dive speed fitted to the depth rate (DH_DIVE_FIT): on vehicles whose pitch dives at
/// 0.7 and 1.4 × u0 (a slow propeller, a head current) the fit finds the speed within 3 % and
/// the sine's error falls to a fifth or less; on the paper's own model it changes nothing that
/// matters, and frozen (the speed gate) it is the prior.
#[test]
fn the_fitted_dive_speed_is_the_speed_the_pitch_dives_at() {
    let u0 = paper_config(&DesignModel::paper()).u0;
    for factor in [0.7, 1.4] {
        let (plain, _) = sine_at_dive_factor(factor, 0.0, false);
        let (fitted, _, speed) = sine_at_dive_factor_fitted(factor, 0.0, 20.0, false);
        assert!(
            (speed / (factor * u0) - 1.0).abs() < 0.03,
            "at {factor} u0: fitted {speed} m/s"
        );
        assert!(
            fitted < plain / 5.0,
            "at {factor} u0: x1 RMS {fitted} m fitted, {plain} m without"
        );
        let (frozen, _, prior) = sine_at_dive_factor_fitted(factor, 0.0, 20.0, true);
        assert_eq!((frozen, prior), (plain, u0), "a frozen fit is the prior");
    }
    let (plain, _) = sine_at_dive_factor(1.0, 0.0, false);
    let (fitted, _, speed) = sine_at_dive_factor_fitted(1.0, 0.0, 20.0, false);
    assert!((speed / u0 - 1.0).abs() < 0.01, "fitted {speed} m/s");
    assert!(
        fitted <= plain + 0.002,
        "x1 RMS {fitted} m fitted, {plain} m without"
    );
}

/// What the fit learned is a speed's: new gains keep it, a new DH_U0 starts it from its prior
/// (the new speed), and so does the fit switched off and on again.
#[test]
fn a_new_speed_or_the_fit_switched_on_again_starts_the_fit_from_its_prior() {
    let r = trajectory(2, 0.0);
    let mut model = DesignModel::paper().at(r.z, 0.0, 0.0);
    model.dive_factor = 1.4;
    let mut cfg = paper_config(&model);
    cfg.dive_speed.fit_tau = 20.0;
    let u0 = cfg.u0;
    let learned = |law: &Backstepping, m: &Measurement| {
        (law.dive_speed_at(m) / (1.4 * u0) - 1.0).abs() < 0.03
    };
    let mut law = Backstepping::new(cfg);
    fly_sine(&mut law, &mut model, 200.0, |_, _, _, _| {});
    let m = model.measurement();
    assert!(learned(&law, &m), "{}", law.dive_speed_at(&m));
    let mut law_gains = law.clone();
    law_gains.set_config(crate::control::BacksteppingConfig {
        k1: 1.1 * cfg.k1,
        ..cfg
    });
    assert!(learned(&law_gains, &m), "new gains keep the fit");
    let mut law_slower = law.clone();
    law_slower.set_config(crate::control::BacksteppingConfig {
        u0: 0.8 * u0,
        ..cfg
    });
    assert_eq!(
        law_slower.dive_speed_at(&m),
        0.8 * u0,
        "a new DH_U0: its prior"
    );
    let mut off = cfg;
    off.dive_speed.fit_tau = 0.0;
    law.set_config(off);
    assert_eq!(law.dive_speed_at(&m), u0, "off: DH_U0");
    law.set_config(cfg);
    assert_eq!(
        law.dive_speed_at(&m),
        u0,
        "on again: the prior, not the old fit"
    );
}

/// Step 1's dive speed: `(1 − DH_KALPHA/u²) u` with u the water speed when DH_UW_DIVE asks for it and
/// the pilot knows it, or u0 otherwise, within 0.5–1.5 u0; off (the paper's configuration), u0
/// exactly.
#[test]
fn the_dive_speed_is_the_water_speed_less_the_angle_of_attack_share() {
    let model = DesignModel::paper().at(10.0, 0.0, 0.0);
    let cfg = paper_config(&model);
    let u0 = cfg.u0;
    let at = |u_water: f64| Measurement {
        u_water,
        ..meas(10.0)
    };
    let paper = Backstepping::new(cfg);
    for water in [0.0, 1.84, f64::NAN] {
        assert_eq!(paper.dive_speed_at(&at(water)), u0, "the paper's law");
    }
    let law = Backstepping::new(crate::control::BacksteppingConfig {
        k_alpha: 0.14,
        water_dive: true,
        ..cfg
    });
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
    assert!(close(law.dive_speed_at(&at(1.84)), 1.84 - 0.14 / 1.84));
    for unknown in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(close(law.dive_speed_at(&at(unknown)), u0 - 0.14 / u0));
    }
    assert!(close(law.dive_speed_at(&at(10.0 * u0)), 1.5 * u0));
    assert!(close(law.dive_speed_at(&at(0.05)), 0.5 * u0));
    // k_α alone: the share of u0.
    let share = Backstepping::new(crate::control::BacksteppingConfig {
        k_alpha: 0.14,
        ..cfg
    });
    assert!(close(share.dive_speed_at(&at(1.84)), u0 - 0.14 / u0));
    // A u0 no parameter allows does not panic the clamp.
    for odd in [-1.0, f64::NAN] {
        let law = Backstepping::new(crate::control::BacksteppingConfig {
            u0: odd,
            k_alpha: 0.14,
            water_dive: true,
            ..cfg
        });
        let _ = law.dive_speed_at(&at(1.0));
    }
}
