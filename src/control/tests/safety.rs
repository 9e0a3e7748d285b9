//! Safe outputs, the PID baseline (anti-wind-up, closed loop), bumpless law switches, live
//! gain changes, and the surge and heading loops.

use super::design_model::DesignModel;
use crate::control::{
    DepthController, DepthOutput, Fault, HeadingConfig, HeadingController, Law, Measurement, Pid,
    PidConfig, RefSample, ReferenceGenerator, SurgeController, Target,
};
use crate::params::ParamStore;
use crate::params::key;

fn level(z: f64) -> Measurement {
    Measurement {
        z,
        u: 1.54,
        ..Measurement::default()
    }
}

fn hold(z: f64) -> RefSample {
    RefSample {
        z,
        ..RefSample::default()
    }
}

fn assert_safe(out: &DepthOutput, what: &str) {
    assert!(out.fault.is_some(), "{what}: no fault reported");
    assert_eq!(out.stern, 0.0, "{what}: fin not neutral");
    for v in [out.stern, out.theta_cmd, out.q_cmd, out.x1, out.x2, out.x3] {
        assert!(v.is_finite(), "{what}: NaN in the safe output");
    }
    assert!(!out.fault.unwrap().to_string().is_empty());
}

#[test]
fn meaningless_inputs_give_neutral_fin_frozen_adaptation_and_a_reason() {
    for law in [0, 1, 2] {
        let mut p = ParamStore::daemon();
        p.set(key::DH_LAW, law as f32).unwrap();
        p.set(key::DH_GAMMA, 50.0).unwrap();
        let mut ctl = DepthController::new(&p);
        let good = Measurement {
            z: 6.0,
            q: 0.05,
            w: 0.02,
            ..level(6.0)
        };
        ctl.step(0.0, &good, &hold(5.0));
        let theta_hat = *ctl.theta_hat();
        let cases: Vec<(&str, Measurement, RefSample, f64)> = vec![
            ("slow", Measurement { u: 0.1, ..good }, hold(5.0), 0.1),
            ("stopped", Measurement { u: 0.0, ..good }, hold(5.0), 0.2),
            (
                "NaN depth",
                Measurement {
                    z: f64::NAN,
                    ..good
                },
                hold(5.0),
                0.3,
            ),
            (
                "inf pitch",
                Measurement {
                    theta: f64::INFINITY,
                    ..good
                },
                hold(5.0),
                0.4,
            ),
            (
                "NaN q",
                Measurement {
                    q: f64::NAN,
                    ..good
                },
                hold(5.0),
                0.5,
            ),
            (
                "NaN w",
                Measurement {
                    w: f64::NAN,
                    ..good
                },
                hold(5.0),
                0.6,
            ),
            (
                "vertical",
                Measurement {
                    theta: 1.5700,
                    ..good
                },
                hold(5.0),
                0.7,
            ),
            ("NaN reference", good, hold(f64::NAN), 0.8),
            (
                "inf reference rate",
                good,
                RefSample {
                    z_dot: f64::INFINITY,
                    ..hold(5.0)
                },
                0.9,
            ),
            ("NaN time", good, hold(5.0), f64::NAN),
        ];
        for (what, m, r, t) in cases {
            let out = ctl.step(t, &m, &r);
            assert_safe(&out, &format!("law {law}, {what}"));
            assert_eq!(ctl.theta_hat(), &theta_hat, "law {law}, {what}: Θ̂ moved");
        }
        // And it recovers on good input.
        let out = ctl.step(1.0, &good, &hold(5.0));
        assert!(
            out.fault.is_none() && out.stern != 0.0,
            "law {law}: {out:?}"
        );
    }
    // No fin authority (F_s = 0).
    let mut p = ParamStore::daemon();
    p.set(key::DH_FS, 0.0).unwrap();
    let mut ctl = DepthController::new(&p);
    let out = ctl.step(0.0, &level(6.0), &hold(5.0));
    assert_safe(&out, "F_s = 0");
    assert!(matches!(out.fault, Some(Fault::NoFinAuthority { .. })));
}

#[test]
fn a_heave_term_needs_an_attitude_where_w_can_be_estimated() {
    let mut p = ParamStore::daemon();
    let mut ctl = DepthController::new(&p);
    let m = Measurement {
        theta: 89.5f64.to_radians(),
        ..level(6.0)
    };
    let out = ctl.step(0.0, &m, &hold(5.0));
    assert!(
        matches!(out.fault, Some(Fault::AttitudeSingular { .. })),
        "{out:?}"
    );
    // Without the w terms the same attitude is flown.
    let mask = crate::params::table::PHI_MASK_DAEMON & !((1 << 5) | (1 << 6) | (1 << 7));
    p.set(key::DH_PHI_MASK, mask as f32).unwrap();
    ctl.set_params(&p);
    assert!(ctl.step(0.1, &m, &hold(5.0)).fault.is_none());
}

fn pid_cfg() -> PidConfig {
    PidConfig::from_params(&ParamStore::daemon())
}

/// Held in saturation for 100 s, the pitch integrator never grows; when the error reverses
/// the fin leaves the limit at once instead of unwinding a huge integral.
#[test]
fn pid_integrators_do_not_wind_up_in_saturation() {
    let cfg = pid_cfg();
    let mut pid = Pid::new(cfg);
    // Far too shallow and pitched up: the fin sits at +limit (nose down).
    let stuck = Measurement {
        theta: 0.4,
        ..level(2.0)
    };
    let mut first_sat = None;
    for k in 0..5000 {
        let out = pid.step(k as f64 * 0.02, &stuck, &hold(10.0));
        if out.saturated && first_sat.is_none() {
            first_sat = Some(pid.integrators());
        }
        if let Some((iz0, it0)) = first_sat {
            let (iz, it) = pid.integrators();
            assert!(iz.abs() <= iz0.abs() + 1e-12 && it.abs() <= it0.abs() + 1e-12);
        }
    }
    let (_, it) = pid.integrators();
    assert!(it.abs() < 0.05, "pitch integrator wound up to {it}");
    // The error reverses: nose down and deep. The fin leaves +limit within one second.
    let reversed = Measurement {
        theta: -0.4,
        ..level(10.5)
    };
    let mut left = None;
    for k in 0..100 {
        let t = 100.0 + k as f64 * 0.02;
        let out = pid.step(t, &reversed, &hold(10.0));
        if out.stern < cfg.fin_max * 0.5 {
            left = Some(t - 100.0);
            break;
        }
    }
    assert!(left.is_some_and(|s| s < 1.0), "stayed saturated: {left:?}");
}

/// The PID baseline, honestly tuned, holds depth on the REMUS design model: a 10 m step
/// through the reference generator settles with little overshoot and no offset.
#[test]
fn pid_baseline_holds_depth_on_the_design_model() {
    let p = ParamStore::daemon();
    let mut pid = Pid::from_params(&p);
    let mut model = DesignModel::remus().at(5.0, 0.0, 0.0);
    let mut reference = ReferenceGenerator::from_params(&p).unwrap();
    reference
        .set_target(0.0, Target::Hold { depth: 15.0 }, 5.0, 0.0)
        .unwrap();
    let dt = 0.02;
    let mut max_z: f64 = 0.0;
    let mut z_end = 0.0;
    for k in 0..15_000 {
        let t = k as f64 * dt;
        let r = reference.step(t);
        let out = pid.step(t, &model.measurement(), &r);
        assert!(out.fault.is_none());
        model.advance(dt, out.stern, 0.0);
        max_z = max_z.max(model.z);
        z_end = model.z;
    }
    assert!(max_z < 15.0 + 0.5, "overshoot to {max_z}");
    assert!((z_end - 15.0).abs() < 0.05, "ended at {z_end}");
}

/// Switching law mid-flight (during a depth change, where the laws disagree): the fin
/// command is continuous at the switch, although the new law alone would have jumped, and
/// afterwards it moves no faster than the blend and the new law imply.
#[test]
fn law_switches_are_bumpless() {
    for (from, to) in [(0, 2), (2, 0), (0, 1), (1, 2), (2, 1)] {
        let mut p = ParamStore::daemon();
        // Gains under which the laws disagree at the switch, so there is a bump to remove
        // (with the tuned defaults the PID and backstepping commands nearly coincide here).
        for (name, value) in [
            ("DH_K1", 1.0),
            ("DH_K2", 4.0),
            ("DH_K3", 40.0),
            ("DH_PID_KPZ", 0.1),
            ("DH_PID_TIZ", 100.0),
            ("DH_PID_KPT", 5.0),
            ("DH_PID_KDT", 2.0),
        ] {
            p.set(name, value).unwrap();
        }
        p.set(key::DH_LAW, from as f32).unwrap();
        let mut ctl = DepthController::new(&p);
        let mut model = DesignModel::remus().at(5.0, 0.0, 0.0);
        let r = hold(6.0);
        let dt = 0.02;
        let switch = 60;
        let mut last = 0.0;
        let mut biggest_jump: f64 = 0.0;
        let mut bump = 0.0;
        for k in 0..1000 {
            let t = k as f64 * dt;
            let m = model.measurement();
            if k == switch {
                p.set(key::DH_LAW, to as f32).unwrap();
                // What the new law alone would command now.
                let mut alone = ctl.clone();
                alone.set_params(&p);
                alone.reset();
                bump = (alone.step(t, &m, &r).stern - last).abs();
                ctl.set_params(&p);
                assert_eq!(ctl.law(), Law::from_param(to));
            }
            let out = ctl.step(t, &m, &r);
            assert!(out.fault.is_none());
            if k == switch {
                assert!(
                    (out.stern - last).abs() < 1e-9,
                    "{from} -> {to}: fin jumped {} rad at the switch",
                    (out.stern - last).abs()
                );
            } else if k > switch {
                biggest_jump = biggest_jump.max((out.stern - last).abs());
            }
            last = out.stern;
            model.advance(dt, out.stern, 0.0);
        }
        if from != 2 && to != 2 {
            continue; // the two backstepping variants agree at small pitch: nothing to blend
        }
        assert!(
            bump > 0.03,
            "{from} -> {to}: no bump to remove ({bump}); test is vacuous"
        );
        assert!(
            biggest_jump < 0.5 * bump,
            "{from} -> {to}: fin moved {biggest_jump} rad in one step after the switch (bump {bump})"
        );
    }
}

/// A gain changed in flight moves the next command by exactly what the new gain implies.
#[test]
fn live_gain_change_has_no_jump_beyond_the_gain() {
    // Backstepping: after a k3 change, at the same instant and state, the command moves by
    // −Δk3 x3 / (F_s u0²) and nothing else.
    let mut p = ParamStore::daemon();
    // The stern-command low-pass holds its output when no time passes; this test reads the law.
    p.set(key::DH_FIN_TAU, 0.0).unwrap();
    let mut ctl = DepthController::new(&p);
    let m = Measurement {
        q: 0.002,
        theta: 0.001,
        ..level(5.0)
    };
    let r = hold(5.0);
    for k in 0..50 {
        ctl.step(k as f64 * 0.02, &m, &r);
    }
    let t = 49.0 * 0.02;
    let before = ctl.step(t, &m, &r);
    assert!(!before.saturated && before.x3 != 0.0, "{before:?}");
    let k3_before = f64::from(p.get(key::DH_K3));
    p.set(key::DH_K3, 50.0).unwrap();
    ctl.set_params(&p);
    let after = ctl.step(t, &m, &r);
    let c = ctl.backstepping_config();
    let implied = -(50.0 - k3_before) * before.x3 / (c.fs * c.u0 * c.u0);
    assert!(
        (after.stern - before.stern - implied).abs() < 1e-12,
        "moved {} instead of {implied}",
        after.stern - before.stern
    );

    // PID: a K_iθ change moves nothing (integrator in output units); a K_pθ change moves the
    // command by ΔK_pθ · e_θ.
    let mut p = ParamStore::daemon();
    p.set(key::DH_LAW, 2.0).unwrap();
    let mut ctl = DepthController::new(&p);
    for k in 0..50 {
        ctl.step(k as f64 * 0.02, &m, &r);
    }
    let before = ctl.step(t, &m, &r);
    p.set(key::DH_PID_KIT, 3.0).unwrap();
    ctl.set_params(&p);
    let same = ctl.step(t, &m, &r);
    assert!(
        (same.stern - before.stern).abs() < 1e-12,
        "K_i change kicked the fin"
    );
    let kpt_before = f64::from(p.get(key::DH_PID_KPT));
    p.set(key::DH_PID_KPT, kpt_before as f32 + 1.0).unwrap();
    ctl.set_params(&p);
    let after = ctl.step(t, &m, &r);
    let implied = 1.0 * before.x2;
    assert!((after.stern - before.stern - implied).abs() < 1e-9);
}

#[test]
fn freeze_and_reset_keep_or_restore_theta_hat() {
    let mut p = ParamStore::daemon();
    p.set(key::DH_GAMMA, 20.0).unwrap();
    let mut ctl = DepthController::new(&p);
    let theta0 = *ctl.theta_hat();
    let m = Measurement {
        q: 0.05,
        theta: 0.1,
        ..level(5.5)
    };
    for k in 0..100 {
        ctl.step(k as f64 * 0.02, &m, &hold(5.0));
    }
    let adapted = *ctl.theta_hat();
    assert_ne!(adapted, theta0, "no adaptation happened");
    ctl.freeze_adaptation(true);
    for k in 100..200 {
        ctl.step(k as f64 * 0.02, &m, &hold(5.0));
    }
    assert_eq!(ctl.theta_hat(), &adapted, "frozen adaptation moved");
    ctl.freeze_adaptation(false);
    ctl.reset();
    assert_eq!(ctl.theta_hat(), &adapted, "reset lost Θ̂");
    // After a reset the first step integrates nothing, even across a time jump back.
    ctl.step(1.0, &m, &hold(5.0));
    assert_eq!(ctl.theta_hat(), &adapted);
    ctl.reset_adaptation();
    assert_eq!(ctl.theta_hat(), &theta0);
}

#[test]
fn surge_law_holds_speed_and_clamps_thrust() {
    let mut p = ParamStore::daemon();
    p.set(key::DH_KU_I, 0.0).unwrap();
    let mut surge = SurgeController::from_params(&p);
    let c = *surge.config();
    // At u0 the thrust is the drag −X_u|u| u0².
    let at = surge.step(
        0.0,
        &Measurement {
            u: c.u0,
            ..Measurement::default()
        },
    );
    assert!((at.thrust + c.xuu * c.u0 * c.u0).abs() < 1e-9 && !at.saturated);
    // Closed loop on u̇ = f_u + τ/m_u from rest: reaches u0, thrust within 0..max.
    let mut u = 0.3;
    for k in 0..3000 {
        let out = surge.step(
            f64::from(k) * 0.02,
            &Measurement {
                u,
                ..Measurement::default()
            },
        );
        assert!((0.0..=c.thrust_max).contains(&out.thrust));
        u += 0.02 * (c.xuu * u * u.abs() / c.mu + out.thrust / c.mu);
    }
    assert!((u - c.u0).abs() < 1e-3, "u = {u}");
    let fast = surge.step(
        60.0,
        &Measurement {
            u: 3.0,
            ..Measurement::default()
        },
    );
    assert_eq!(fast.thrust, 0.0);
    let bad = surge.step(
        60.02,
        &Measurement {
            u: f64::NAN,
            ..Measurement::default()
        },
    );
    assert!(bad.fault.is_some() && bad.thrust.is_finite());
}

/// The surge speed over `seconds` on a hull with `drag` × the model's drag and `thrust_scale` ×
/// the propeller's thrust, from `u`; returns the final speed and the fastest speed seen.
fn fly_surge(
    surge: &mut SurgeController,
    drag: f64,
    thrust_scale: f64,
    u: f64,
    seconds: f64,
) -> (f64, f64) {
    let c = *surge.config();
    let (mut u, mut peak) = (u, u);
    let t0 = 0.0;
    let ticks = (seconds * 50.0) as i32;
    for k in 0..ticks {
        let out = surge.step(
            t0 + f64::from(k) * 0.02,
            &Measurement {
                u,
                ..Measurement::default()
            },
        );
        u += 0.02 * (drag * c.xuu * u * u.abs() / c.mu + thrust_scale * out.thrust / c.mu);
        peak = peak.max(u);
    }
    (u, peak)
}

#[test]
fn the_surge_integral_removes_the_speed_a_heavier_drag_takes_and_does_not_wind_up() {
    let mut p = ParamStore::daemon();
    p.set(key::DH_KU_I, 0.1).unwrap();
    let u0 = f64::from(p.get(key::DH_U0));
    // 40 % more drag than the model: (39) alone settles short of u0; with the integral, at u0.
    let mut plain = p.clone();
    plain.set(key::DH_KU_I, 0.0).unwrap();
    let (short, _) = fly_surge(
        &mut SurgeController::from_params(&plain),
        1.4,
        1.0,
        u0,
        200.0,
    );
    assert!(u0 - short > 0.05, "(39) alone: {short} m/s");
    let mut pi = SurgeController::from_params(&p);
    let (held, _) = fly_surge(&mut pi, 1.4, 1.0, u0, 200.0);
    assert!(
        (held - u0).abs() < 0.005,
        "with the integral: {held} m/s for {u0}"
    );
    // A propeller that cannot reach u0 (15 % of its thrust) for 300 s: the thrust is at its
    // limit and the integral does not grow past what the propeller's range needs, so when
    // the full thrust comes back the speed does not overshoot u0 by more than 4 % (without the band and the bound: 14 %).
    let mut pi = SurgeController::from_params(&p);
    let (slow, _) = fly_surge(&mut pi, 1.0, 0.15, u0, 300.0);
    assert!(slow < 0.9 * u0, "{slow}");
    let c = *pi.config();
    assert!(pi.integral().abs() <= 0.5 * c.thrust_max / (c.mu * c.ki) + 1e-12);
    let mut resumed = pi.clone();
    resumed.reset();
    resumed.set_integral(pi.integral());
    let (back, peak) = fly_surge(&mut resumed, 1.0, 1.0, slow, 200.0);
    assert!((back - u0).abs() < 0.01, "{back}");
    assert!(peak < 1.04 * u0, "overshoot to {peak} m/s for {u0}");
}

#[test]
fn heading_hold_turns_the_right_way_and_settles() {
    let p = ParamStore::daemon();
    let mut heading = HeadingController::from_params(&p);
    let c = *heading.config();
    heading.engage(0.0);
    // Yaw model ṙ = f_r + b_r u0² δr; start 40° off the held heading.
    let (mut psi, mut r) = (-40f64.to_radians(), 0.0f64);
    let first = heading.step(&Measurement {
        psi,
        r,
        u: c.u0,
        ..Measurement::default()
    });
    assert!(first.r_cmd > 0.0, "should turn to starboard");
    assert!(first.rudder < 0.0, "δr < 0 gives a positive yaw moment");
    assert!(first.rudder.abs() <= c.fin_max);
    for _ in 0..3000 {
        let out = heading.step(&Measurement {
            psi,
            r,
            u: c.u0,
            ..Measurement::default()
        });
        assert!(out.r_cmd.abs() <= c.yaw_rate_max + 1e-12);
        let r_dot = c.nrr * r * r.abs() + c.br * c.u0 * c.u0 * out.rudder;
        r += 0.01 * r_dot;
        psi += 0.01 * r;
    }
    assert!(psi.abs() < 1e-3 && r.abs() < 1e-3, "psi {psi}, r {r}");
    let slow = heading.step(&Measurement {
        u: 0.05,
        ..Measurement::default()
    });
    assert!(slow.fault.is_some() && slow.rudder == 0.0);
}

/// DH_KR is the yaw-rate gain at DH_KR_SPD and goes with DH_U0 (0: fixed).
#[test]
fn the_yaw_rate_gain_goes_with_the_speed_it_is_flown_at() {
    let mut p = ParamStore::daemon();
    assert_eq!(HeadingConfig::from_params(&p).kr, 4.0, "DH_KR at DH_KR_SPD");
    p.set(key::DH_U0, 0.77).unwrap();
    assert!((HeadingConfig::from_params(&p).kr - 2.0).abs() < 1e-6);
    p.set(key::DH_KR_SPD, 0.0).unwrap();
    assert_eq!(HeadingConfig::from_params(&p).kr, 4.0, "0: fixed");
}

/// The pitch barrier: at the pitch limit plus its margin the pitch-rate command never turns
/// the nose further that way, however far the depth error asks; slow, the nose-up limit is
/// lower (stall protection), nose-down it is not.
#[test]
fn the_pitch_rate_command_stops_the_pitch_at_its_limit_and_lower_when_slow() {
    use crate::control::backstepping::{Backstepping, PITCH_MARGIN};
    let p = ParamStore::daemon();
    let u0 = f64::from(p.get(key::DH_U0));
    let limit = f64::from(p.get(key::DH_PITCH_MAX)).to_radians();
    let q_cmd = |theta: f64, u: f64, z: f64| {
        let mut law = Backstepping::from_params(&p);
        let m = Measurement {
            z,
            theta,
            u,
            ..Measurement::default()
        };
        law.step(0.0, &m, &hold(10.0)).q_cmd
    };
    // 8 m too deep: the law wants the nose up; at the limit + margin it asks for no more.
    assert!(q_cmd(0.0, u0, 18.0) > 0.0);
    assert!(q_cmd(limit + PITCH_MARGIN, u0, 18.0) <= 1e-12);
    assert!(q_cmd(limit + 2.0 * PITCH_MARGIN, u0, 18.0) < 0.0);
    // 8 m too shallow, nose down: the same below −limit.
    assert!(q_cmd(-(limit + PITCH_MARGIN), u0, 2.0) >= -1e-12);
    // At 30 % of u0 the nose-up limit is asin(sin 30° × 0.3/0.7) ≈ 12.4° (+ the margin):
    // already nose up 15°, it pitches down; nose down 15° it may still pitch down further.
    assert!(q_cmd(15f64.to_radians(), 0.3 * u0, 18.0) < 0.0);
    assert!(q_cmd(-15f64.to_radians(), 0.3 * u0, 2.0) < 0.0);
}

/// The pitch barrier's brake: turning toward the nose-down limit at or beyond the rate the plane
/// can still stop from there, the pitch-rate command is at most that rate; slower, it is
/// between that and the barrier's λ bound, continuous in the pitch rate; the same pitch held
/// still (q = 0) keeps the command the barrier's λ allows — a bound that held there would
/// move the loop's equilibrium off the pitch command.
#[test]
fn the_pitch_rate_command_is_one_the_plane_can_brake_before_the_limit() {
    use crate::control::backstepping::{BRAKE_DELAY_S, BRAKE_SHARE, Backstepping, PITCH_MARGIN};
    let p = ParamStore::daemon();
    let u0 = f64::from(p.get(key::DH_U0));
    let limit = f64::from(p.get(key::DH_PITCH_MAX)).to_radians();
    let law = Backstepping::from_params(&p);
    let c = *law.config();
    let theta = -(limit - 5f64.to_radians());
    let q_cmd = |q: f64| {
        let mut law = law.clone();
        let m = Measurement {
            z: 2.0,
            theta,
            q,
            u: u0,
            ..Measurement::default()
        };
        law.step(0.0, &m, &hold(10.0)).q_cmd
    };
    // 8 m too shallow, 5° short of the limit: still the law wants the nose further down.
    let still = q_cmd(0.0);
    assert!(still < 0.0);
    let brake = BRAKE_SHARE * c.fs.abs() * u0 * u0 * c.fin_max / c.mq;
    let left = 5f64.to_radians() + PITCH_MARGIN;
    let t = BRAKE_DELAY_S;
    let stoppable = brake * ((t * t + 2.0 * left / brake).sqrt() - t);
    // Already turning down at twice that: the command is the stoppable rate.
    let fast = q_cmd(-2.0 * stoppable);
    assert!((fast + stoppable).abs() < 1e-9, "{fast} for {stoppable}");
    assert!(
        still < -stoppable,
        "held still the command is not the brake's: {still}"
    );
    // Half as fast: between the two, and no jump where the brake is all on.
    let half = q_cmd(-0.5 * stoppable);
    assert!(
        still <= half && half < -stoppable,
        "{still} {half} {stoppable}"
    );
    let (below, above) = (q_cmd(-0.999 * stoppable), q_cmd(-1.001 * stoppable));
    // (a jump would be the λ bound less the stoppable rate, twice the stoppable rate here)
    assert!((below - above).abs() < 0.01 * stoppable, "{below} {above}");
}

/// Past the pitch limit and still turning away from level, the stern command moves toward the
/// plane's stop against the pitch — all of the way 2° past, turning at the rate the whole plane
/// takes away in 50 ms or faster — and
/// continuously: nothing at the limit itself nor for a pitch that does not turn away, and the
/// law's own command for one that turns back. Nose down and nose up (REMUS: F_s < 0, δs > 0
/// noses down).
#[test]
fn past_its_limit_and_turning_away_the_pitch_gets_the_plane_against_it() {
    use crate::control::backstepping::{Backstepping, STOP_PAST, TURN_S};
    let p = ParamStore::daemon();
    let u0 = f64::from(p.get(key::DH_U0));
    let limit = f64::from(p.get(key::DH_PITCH_MAX)).to_radians();
    let fin_max = f64::from(p.get(key::DH_FIN_MAX)).to_radians();
    let law = Backstepping::from_params(&p);
    let c = *law.config();
    let turn_rate = TURN_S * c.fs.abs() * u0 * u0 * c.fin_max / c.mq;
    let step = |theta: f64, q: f64, z: f64| {
        let m = Measurement {
            z,
            theta,
            q,
            u: u0,
            ..Measurement::default()
        };
        let out = law.clone().step(0.0, &m, &hold(10.0));
        assert!(out.fault.is_none(), "{out:?}");
        out
    };
    // 8 m too shallow (the law wants the nose further down), STOP_PAST past the nose-down
    // limit and still pitching down at that rate: the plane at its nose-up stop.
    let far = -(limit + STOP_PAST) - 1e-9;
    let out = step(far, -1.001 * turn_rate, 2.0);
    assert!(out.saturated && out.stern == -fin_max, "{out:?}");
    assert_eq!(step(far - 0.01, -10.0 * turn_rate, 2.0).stern, -fin_max);
    // Turning back: the law's own command, not the stop; and no jump as the turn stops.
    let back = step(far, 0.5 * turn_rate, 2.0);
    assert!(back.stern > -fin_max + 0.01, "{back:?}");
    let (still, barely) = (step(far, 0.0, 2.0), step(far, -1e-7, 2.0));
    assert!(
        (still.stern - barely.stern).abs() < 1e-4,
        "{still:?} {barely:?}"
    );
    // Between: half STOP_PAST past at half that rate, a quarter of the way to the stop.
    let m = Measurement {
        z: 2.0,
        theta: -(limit + 0.5 * STOP_PAST),
        q: -0.5 * turn_rate,
        u: u0,
        ..Measurement::default()
    };
    let (stop, share) = law.toward_the_stop(&m, &law.pitch_edge(&m));
    assert!(
        stop == -fin_max && (share - 0.25).abs() < 1e-9,
        "{stop} {share}"
    );
    // With F_s > 0 (δs > 0 noses up) the stops swap.
    let mut mirrored = c;
    mirrored.fs = -c.fs;
    let mirrored = Backstepping::new(mirrored);
    let m = Measurement {
        theta: far,
        q: -1.001 * turn_rate,
        ..m
    };
    assert_eq!(
        mirrored.toward_the_stop(&m, &mirrored.pitch_edge(&m)),
        (fin_max, 1.0)
    );
    // Nose up: 8 m too deep, STOP_PAST past, pitching up; turning back, the law's.
    let up = step(limit + STOP_PAST + 1e-9, 1.001 * turn_rate, 18.0);
    assert!(up.saturated && up.stern == fin_max, "{up:?}");
    let own = step(limit + STOP_PAST, -0.5 * turn_rate, 18.0);
    assert!(own.stern < fin_max - 0.01, "{own:?}");
}

/// A new DH_U0 is flown only once the surge loop has got the vehicle there. Until then (29)
/// counts the stern plane's authority at the speed measured, between the old and the new: a
/// vehicle still at 1.0 m/s when 2.0 is asked gets (2/1)² the command of a law that takes it
/// for 2.0 already, at 1.5 m/s (2/1.5)², and once it is there the same command — after that the
/// law is at u0 whatever the speed measured.
#[test]
fn a_new_speed_counts_the_plane_at_the_speed_flown_until_the_vehicle_gets_there() {
    use crate::control::backstepping::Backstepping;
    let mut p = ParamStore::daemon();
    p.set(key::DH_U0, 1.0).unwrap();
    let mut changed = Backstepping::from_params(&p);
    p.set(key::DH_U0, 2.0).unwrap();
    changed.set_params(&p);
    let fresh = Backstepping::from_params(&p);
    // 2 cm too deep: a command well inside the plane's travel.
    let at = |u: f64| Measurement {
        z: 10.02,
        u,
        ..Measurement::default()
    };
    let first = |law: &Backstepping, u: f64| law.clone().step(0.0, &at(u), &hold(10.0));
    for (u, ratio) in [(1.0, 4.0), (0.8, 4.0), (1.5, (2.0f64 / 1.5).powi(2))] {
        let (a, b) = (first(&changed, u), first(&fresh, u));
        assert!(!a.saturated && b.stern.abs() > 1e-4, "{a:?} {b:?}");
        assert!(
            (a.stern / b.stern - ratio).abs() < 1e-6 * ratio,
            "at {u} m/s: {} against {}",
            a.stern,
            b.stern
        );
    }
    // A new engagement (reset) ends the change: the plane at u0 again.
    let mut reset = changed.clone();
    reset.reset();
    assert_eq!(first(&reset, 1.0).stern, first(&fresh, 1.0).stern);
    // There (within 2 %): the same law from then on, even measured slower again.
    let mut fresh = fresh;
    for (k, u) in [1.97, 1.5, 1.2].into_iter().enumerate() {
        let t = 0.02 * k as f64;
        let (a, b) = (
            changed.step(t, &at(u), &hold(10.0)),
            fresh.step(t, &at(u), &hold(10.0)),
        );
        assert_eq!(a.stern, b.stern, "at {u} m/s after reaching 1.97");
    }
}

/// At the pitch clip the outer loops no longer steer the pitch, and what steps 2–3 leave —
/// a moment the design model does not know, the cross term of (24) — stands the pitch past
/// DH_PITCH_MAX for good. The pitch limit's integral pulls α1's clip in until the pitch is at
/// the limit (both variants), lets it out again once the command leaves the clip, and a limit
/// lowered in flight below the trim starts it again (the clip never leaves (0, π/2]).
#[test]
fn a_moment_the_law_does_not_know_does_not_hold_the_pitch_past_its_limit() {
    use super::design_model::{paper_config, run};
    use crate::control::backstepping::{Backstepping, LIMIT_TRIM_MAX, Variant};
    let limit = 30f64.to_radians();
    let past = |theta: f64| (-theta - limit).to_degrees();
    for variant in [Variant::Sin, Variant::Linearised] {
        for moment in [0.0, -3.0] {
            let mut model = DesignModel::remus().at(10.0, 0.0, 0.0);
            model.linear = variant == Variant::Linearised;
            let mut cfg = paper_config(&model);
            (cfg.k1, cfg.k2, cfg.k3, cfg.cq, cfg.eps) = (0.4, 3.0, 15.0, 0.5, 0.1);
            (cfg.pitch_max, cfg.fin_max, cfg.x1_bound) = (limit, 15f64.to_radians(), 0.1);
            cfg.variant = variant;
            let mut law = Backstepping::new(cfg);
            // `moment` N m nose down that the law does not know; 190 m too shallow: α1 at the
            // clip, −30°.
            let mut late = 0.0f64;
            run(
                &mut law,
                &mut model,
                |_| hold(200.0),
                |_| moment,
                0.02,
                60.0,
                |t, out, m, _| {
                    assert!(!out.saturated || t < 5.0, "fin saturated at {t}");
                    if t >= 50.0 {
                        late = late.min(m.theta);
                    }
                },
            );
            let what = format!("{variant:?}, {moment} N m");
            assert!(
                past(late).abs() < 0.2,
                "{what}: settled {:.2}° past",
                past(late)
            );
            let trim = law.limit_trim();
            // What the integral took out: the pitch would have stood that far past the clip.
            let least: f64 = if moment == 0.0 { 1.0 } else { 3.0 };
            assert!(
                trim > least.to_radians() && trim < LIMIT_TRIM_MAX,
                "{what}: trim {:.2}°",
                trim.to_degrees()
            );
            // The limit lowered in flight below the trim: a fresh start, no panic, a clip
            // inside the new limit.
            let mut lowered = law.clone();
            let mut small = *lowered.config();
            small.pitch_max = 0.5 * trim;
            lowered.set_config(small);
            assert_eq!(lowered.limit_trim(), 0.0);
            let out = lowered.step(60.02, &model.measurement(), &hold(200.0));
            assert!(out.fault.is_none() && out.theta_cmd.abs() <= small.pitch_max + 1e-12);
            // Asked to hold where it is: the trim fades (off the clip, or at the nose-up clip on
            // the way back with the pitch inside the limit).
            let here = model.z;
            for k in 1..=1500 {
                let t = 60.0 + f64::from(k) * 0.02;
                let out = law.step(t, &model.measurement(), &hold(here));
                model.advance(0.02, out.stern, moment);
            }
            assert!(
                law.limit_trim() < 0.01 * trim,
                "{what}: {}",
                law.limit_trim()
            );
        }
    }
}
