//! The identification against synthetic logs of known models: each fit, its refusals, the rendered report and .parm.

use super::models::pitch_row;
use super::rows::rows;
use super::*;
use crate::params::key;

/// 120 s at 50 Hz of a pitch model m_q q̇ = Θ_uq u q + Θ_s sin θ + F_s u² δs under a
/// stern relay switched at ±8°, u = 1.5 m/s, the fin instant (`fin_lag_s` 0).
fn relay_log(mq: f64, theta_uq: f64, theta_s: f64, fs: f64) -> Vec<Sample> {
    let (u, dt) = (1.5, 0.02);
    let (mut pitch, mut q, mut way) = (0.0f64, 0.0f64, 1.0f64);
    let mut out = Vec::new();
    for k in 0..6000 {
        if way > 0.0 && pitch >= 8f64.to_radians() {
            way = -1.0;
        } else if way < 0.0 && pitch <= -8f64.to_radians() {
            way = 1.0;
        }
        let stern = way * 10f64.to_radians() * fs.signum();
        out.push(Sample {
            t: k as f64 * dt,
            z: 10.0,
            pitch,
            roll: 0.0,
            q,
            p: 0.0,
            r: 0.0,
            u,
            w: 0.01 * (0.3 * k as f64 * dt).sin(),
            stern,
            rudder: 0.0,
            thrust: 100.0,
            ident: 1,
        });
        // The command acts from its tick on (as the fit assumes).
        let q_dot = (theta_uq * u * q + theta_s * pitch.sin() + fs * u * u * stern) / mq;
        pitch += q * dt;
        q += q_dot * dt;
    }
    out
}

#[test]
fn the_smoothing_window_is_a_tenth_of_the_relay_half_period_unless_given() {
    let log = relay_log(50_000.0, -25_000.0, -3257.0, -3000.0);
    // The half-period the relay flew, from its own switches.
    let switches: Vec<f64> = log
        .windows(2)
        .filter(|w| w[0].stern != w[1].stern)
        .map(|w| w[1].t)
        .collect();
    let mut halves: Vec<f64> = switches.windows(2).map(|w| w[1] - w[0]).collect();
    halves.sort_by(f64::total_cmp);
    let half = halves[halves.len() / 2];
    assert!(halves.len() > 3 && half > 2.0, "{halves:?}");
    let opts = Options {
        restoring_nm: Some(3257.0),
        fin_lag_s: 0.0,
        ..Options::default()
    };
    let id = identify(&log, &opts).expect("identified");
    assert!((id.relay_half_period_s.unwrap() - half).abs() < 1e-9);
    assert!((id.window_s - (0.1 * half).clamp(0.2, 2.0)).abs() < 1e-9);
    assert!(report(&id).contains("a tenth of the stern relay's half-period"));
    // Given, it is kept; a log without the manoeuvre's phases has no relay to go by.
    let given = Options {
        window_s: Some(0.3),
        ..opts
    };
    assert_eq!(identify(&log, &given).unwrap().window_s, 0.3);
    let unmarked: Vec<Sample> = log.iter().map(|s| Sample { ident: 0, ..*s }).collect();
    let id = identify(&unmarked, &opts).expect("identified");
    assert_eq!(
        (id.window_s, id.relay_half_period_s),
        (DEFAULT_WINDOW_S, None)
    );
    assert_eq!(window_for(Some(60.0)), 2.0);
    assert_eq!(window_for(Some(0.5)), 0.2);
}

#[test]
fn a_relay_log_of_a_known_model_gives_it_back_and_a_hold_is_refused() {
    let (mq, fs) = (50_000.0, -3000.0);
    let log = relay_log(mq, -25_000.0, -3257.0, fs);
    let opts = Options {
        restoring_nm: Some(3257.0),
        fin_lag_s: 0.0,
        ..Options::default()
    };
    let id = identify(&log, &opts).expect("identified");
    let got = |n| id.get(n).unwrap();
    // Within 15 %: the log is an Euler integration whose fin holds over each tick, the
    // fit's quadrature centres each sample, and m_q carries the sin θ coefficient's
    // error; the ratio the law needs, F_s / m_q, is closer.
    for (name, truth) in [("DH_MQ", mq), ("DH_FS", fs), ("DH_TH0_UQ", -25_000.0)] {
        assert!(
            (got(name) / truth - 1.0).abs() < 0.15,
            "{name}: {}",
            report(&id)
        );
    }
    let ratio = got("DH_FS") / got("DH_MQ");
    assert!((ratio / (fs / mq) - 1.0).abs() < 0.05, "{}", report(&id));
    // Without a scale there is nothing to say.
    let none = Options {
        restoring_nm: None,
        ..opts
    };
    assert_eq!(identify(&log, &none), Err(IdentError::NoScale));
    // Options out of range are refused by name, before anything is fitted.
    for (bad, name) in [
        (
            Options {
                window_s: Some(0.0),
                ..opts
            },
            "--window",
        ),
        (
            Options {
                fin_lag_s: f64::NAN,
                ..opts
            },
            "--fin-lag",
        ),
        (
            Options {
                restoring_nm: Some(-1.0),
                ..opts
            },
            "--restoring",
        ),
        (
            Options {
                mq: Some(0.0),
                ..opts
            },
            "--mq",
        ),
    ] {
        let e = identify(&log, &bad).expect_err(name);
        assert!(e.to_string().starts_with(name), "{e}");
    }
    // A steady hold excites nothing: refused, with what to fly.
    let hold: Vec<Sample> = log
        .iter()
        .map(|s| Sample {
            pitch: 0.01,
            q: 0.0,
            stern: 0.02,
            ..*s
        })
        .collect();
    let e = identify(&hold, &opts).expect_err("nothing excited");
    assert!(
        matches!(e, IdentError::Fit { .. } | IdentError::NotExcited { .. }),
        "{e}"
    );
    assert!(e.to_string().starts_with("pitch: "), "{e}");
    // The written .parm scales the gains with the new m_q and loads.
    let mut current = ParamStore::daemon();
    let text = render_parm(&id, Some(&current), "test");
    assert!(text.contains("DH_K3"));
    crate::params::file::load_str(std::path::Path::new("t.parm"), &text, &mut current)
        .expect("loads");
    let ratio = f64::from(current.get(key::DH_MQ)) / 8.33;
    assert!((f64::from(current.get(key::DH_K3)) / (15.0 * ratio) - 1.0).abs() < 1e-4);
    // The robust gain, scaled with m_q (0.5 × 6 000 = 3 000 N m), would ask more than this
    // weak plane's whole moment: written at 60 % of it.
    let defaults = ParamStore::daemon();
    let (u0, fin) = (
        f64::from(defaults.get(key::DH_U0)),
        f64::from(defaults.get(key::DH_FIN_MAX)).to_radians(),
    );
    let moment = got("DH_FS").abs() * u0 * u0 * fin;
    let cq = f64::from(current.get(key::DH_CQ));
    assert!(
        0.5 * ratio > moment && (cq / (0.6 * moment) - 1.0).abs() < 1e-3,
        "DH_CQ {cq} against the plane's {moment} N m"
    );
    assert!(text.contains("DH_CQ") && text.contains("of the stern plane's moment"));
    // The pitch damping goes in at its interval's upper end: never more cancelled than
    // the fit allows the vehicle to have.
    assert!(text.contains("written at its interval's upper end"));
    let written = |value: f64, ci95: f64| {
        let mut id = id.clone();
        for v in id.pitch.values.iter_mut().filter(|v| v.name == "DH_TH0_UQ") {
            (v.value, v.ci95) = (value, ci95);
        }
        let mut p = ParamStore::daemon();
        let text = render_parm(&id, None, "test");
        crate::params::file::load_str(std::path::Path::new("t.parm"), &text, &mut p)
            .expect("loads");
        f64::from(p.get(key::DH_TH0_UQ))
    };
    assert!((written(-100.0, 20.0) + 80.0).abs() < 1e-4);
    // Continuous past the 50 % of the other terms; an anti-damping, an interval that
    // holds 0 and one that is not a number are written as 0.
    assert!((written(-100.0, 60.0) + 40.0).abs() < 1e-4);
    assert_eq!(written(-100.0, 150.0), 0.0);
    assert_eq!(written(50.0, 10.0), 0.0);
    assert_eq!(written(-100.0, f64::NAN), 0.0);
}

/// 60 s at 50 Hz of REMUS 100's coupled heave and pitch (Prestero's coefficients of
/// sitl/models/remus100.toml at u = 1.5 m/s, its mass matrix, fins through a 0.1 s lag and
/// 60°/s), flown by the stern relay of DH_IDENT (±10° switched at ±8° of the measured
/// pitch), logged with white sensor noise of standard deviations `noise` (pitch, q, w).
/// The command logged at a tick acts from that tick on.
fn remus_relay_log(seconds: f64, noise: [f64; 3], seed: u64) -> Vec<Sample> {
    let (u, m, iyy) = (1.5, 30.48, 3.45);
    // [[m − Z_ẇ, −Z_q̇], [−M_ẇ, I_yy − M_q̇]]⁻¹, second row.
    let (a, b, c, d) = (m + 35.5, 1.93, 1.93, iyy + 4.88);
    let det = a * d - b * c;
    let (to_z, to_m) = (-c / det, a / det);
    let mut state = seed;
    let mut gauss = |sd: f64| {
        // Twelve uniforms less six: near enough to a unit normal for sensor noise.
        let mut sum = -6.0;
        for _ in 0..12 {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            sum += (state >> 11) as f64 / (1u64 << 53) as f64;
        }
        sd * sum
    };
    let (mut w, mut q, mut pitch, mut fin) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let (limit, ds, h) = (8f64.to_radians(), 10f64.to_radians(), 0.002);
    let [pitch_sd, q_sd, w_sd] = noise;
    let mut command = ds;
    let mut out = Vec::new();
    for k in 0..(seconds * 50.0) as usize {
        let measured = pitch + gauss(pitch_sd);
        if measured > limit {
            command = ds; // nose down
        } else if measured < -limit {
            command = -ds;
        }
        out.push(Sample {
            t: k as f64 * 0.02,
            z: 10.0,
            pitch: measured,
            roll: 0.0,
            q: q + gauss(q_sd),
            p: 0.0,
            r: 0.0,
            u,
            w: w + gauss(w_sd),
            stern: command,
            rudder: 0.0,
            thrust: 10.0,
            ident: 1,
        });
        for _ in 0..10 {
            let slew = 60f64.to_radians() * h;
            fin += ((1.0 - (-h / 0.1f64).exp()) * (command - fin)).clamp(-slew, slew);
            let moment = 3.18 * w * w.abs() - 188.0 * q * q.abs() + 24.0 * u * w
                - 2.0 * u * q
                - 6.15 * u * u * fin
                - 5.86 * pitch.sin();
            let force = -131.0 * w * w.abs()
                - 0.632 * q * q.abs()
                - 28.6 * u * w
                - 5.22 * u * q
                - 9.64 * u * u * fin
                + m * u * q;
            let (w_dot, q_dot) = ((d * force - b * moment) / det, to_z * force + to_m * moment);
            w += w_dot * h;
            q += q_dot * h;
            pitch += q * h;
        }
    }
    out
}

#[test]
fn remus_pitch_model_from_a_relay_log_within_ten_percent_and_noise_does_not_bias_it() {
    let opts = Options {
        restoring_nm: Some(5.86),
        fin_rate: 60f64.to_radians(),
        ..Options::default()
    };
    // With the sensors of a real ArduSub (what `depthhold-sitl serve` gives: pitch 0.01°,
    // q 0.004°/s, w 0.23 cm/s), one 60 s relay. Prestero's m_q = I_yy − M_q̇ = 8.33 and
    // M_uuδs = −6.15 (through the heave coupling the pitch sees 8.27 and −5.87); eight
    // seeds gave 7.76-8.03 and -5.75..-5.92.
    let quiet = [0.01f64.to_radians(), 0.004f64.to_radians(), 0.0023];
    let id = identify(&remus_relay_log(60.0, quiet, 1), &opts).expect("identified");
    let got = |n| id.get(n).unwrap();
    for (name, truth) in [("DH_MQ", 8.33), ("DH_FS", -6.15)] {
        assert!(
            (got(name) / truth - 1.0).abs() < 0.1,
            "{name}: {}",
            report(&id)
        );
    }
    // The Munk moment M_uw u (36 kg m/s) and the quadratic damping M_q|q| (−188).
    assert!(
        (got("DH_TH0_W") / 36.0 - 1.0).abs() < 0.2,
        "{}",
        report(&id)
    );
    assert!(
        (got("DH_TH0_QABSQ") / -188.0 - 1.0).abs() < 0.2,
        "{}",
        report(&id)
    );
    // The SITL scenarios' default sensors (pitch 0.1°, q 0.005 rad/s, the DVL's w 1 cm/s):
    // plain least squares on the same rows shrinks the w and q terms, sin θ takes their
    // share, and m_q comes out 1.7-2.1 times too high (five seeds); the instruments stay
    // near (eight seeds: 6.3-8.7, within their intervals: the noise, not a bias).
    let noisy = remus_relay_log(60.0, [0.1f64.to_radians(), 0.005, 0.01], 1);
    let id = identify(&noisy, &opts).expect("identified");
    let same = Options {
        window_s: Some(id.window_s),
        ..opts
    };
    let r = rows(&noisy, &same, |s| s.q, pitch_row);
    let plain = fit::fit(&r.x, &r.y).expect("fit");
    let mq_plain = -5.86 / plain.beta[3];
    let mq = id.get("DH_MQ").unwrap();
    assert!(mq_plain > 1.5 * 8.33, "plain least squares: m_q {mq_plain}");
    assert!((mq / 8.33 - 1.0).abs() < 0.25, "{}", report(&id));
}
