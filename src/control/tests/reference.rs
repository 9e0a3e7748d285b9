//! The reference generator: limits, derivative consistency, steps reached, start at the
//! measured state, refusal of a configuration that breaks Lemma 1.

use crate::control::RefSample;
use crate::control::reference::{RefError, RefLimits, ReferenceGenerator, Target};
use crate::params::ParamStore;
use crate::params::key;

fn limits() -> RefLimits {
    RefLimits::from_params(&ParamStore::daemon())
}

/// Run at `dt` for `duration`, returning every sample.
fn record(g: &mut ReferenceGenerator, t0: f64, dt: f64, duration: f64) -> Vec<(f64, RefSample)> {
    let n = (duration / dt).round() as usize;
    (0..=n)
        .map(|k| {
            let t = t0 + k as f64 * dt;
            (t, g.step(t))
        })
        .collect()
}

fn assert_limits(samples: &[(f64, RefSample)], l: &RefLimits) {
    // The rate limit holds to the sub-step discretisation, J h².
    let tol_v = l.jerk_max * 0.005 * 0.005 + 1e-12;
    for (t, s) in samples {
        assert!(s.z_dot.abs() <= l.dz_max + tol_v, "t {t}: rate {}", s.z_dot);
        assert!(
            s.z_ddot.abs() <= l.acc_max + 1e-12,
            "t {t}: acc {}",
            s.z_ddot
        );
        assert!(
            s.z_dddot.abs() <= l.jerk_max + 1e-12,
            "t {t}: jerk {}",
            s.z_dddot
        );
    }
}

/// Finite differences of each output agree with the next derivative (trapezoid rule over a
/// step: exact for the piecewise-cubic z_d up to the jerk changes, which are bounded by J).
fn assert_consistent(samples: &[(f64, RefSample)], l: &RefLimits) {
    for w in samples.windows(2) {
        let ((t0, a), (t1, b)) = (w[0], w[1]);
        let h = t1 - t0;
        let dz = b.z - a.z - h * (a.z_dot + b.z_dot) / 2.0;
        let dv = b.z_dot - a.z_dot - h * (a.z_ddot + b.z_ddot) / 2.0;
        let da = b.z_ddot - a.z_ddot - h * (a.z_dddot + b.z_dddot) / 2.0;
        // Trapezoid error on a cubic is h³/12 · |z⃛| ≤ h³ J / 12, plus jerk switching.
        assert!(
            dz.abs() <= h * h * h * l.jerk_max + 1e-12,
            "t {t0}: z vs ż off by {dz}"
        );
        assert!(
            dv.abs() <= h * h * l.jerk_max + 1e-12,
            "t {t0}: ż vs z̈ off by {dv}"
        );
        assert!(
            da.abs() <= h * l.jerk_max + 1e-12,
            "t {t0}: z̈ vs z⃛ off by {da}"
        );
    }
}

#[test]
fn step_is_reached_within_limits_with_consistent_derivatives() {
    let l = limits();
    for (from, to) in [(5.0, 25.0), (30.0, 2.0), (10.0, 10.3)] {
        let mut g = ReferenceGenerator::new(l, Target::Hold { depth: from }).unwrap();
        g.set_target(0.0, Target::Hold { depth: to }, from, 0.0)
            .unwrap();
        let samples = record(&mut g, 0.0, 0.02, 200.0);
        assert_limits(&samples, &l);
        assert_consistent(&samples, &l);
        let last = samples.last().unwrap().1;
        assert!(
            (last.z - to).abs() < 1e-3,
            "{from} -> {to}: ended at {}",
            last.z
        );
        assert!(last.z_dot.abs() < 1e-4 && last.z_ddot.abs() < 1e-4);
        let span = (to - from).abs();
        let overshoot = samples
            .iter()
            .map(|(_, s)| (s.z - to) * (to - from).signum())
            .fold(0.0, f64::max);
        assert!(
            overshoot <= 0.01 * span + 1e-3,
            "{from} -> {to}: overshoot {overshoot} m"
        );
        // A 20 m step at 0.5 m/s cannot take much longer than the rate limit implies.
        if span > 10.0 {
            let arrival = samples
                .iter()
                .find(|(_, s)| (s.z - to).abs() < 0.01 * span)
                .unwrap()
                .0;
            assert!(
                arrival
                    < span / l.dz_max + 2.0 * l.dz_max / l.acc_max + 3.0 * l.acc_max / l.jerk_max,
                "{from} -> {to}: reached only at {arrival} s"
            );
        }
    }
}

#[test]
fn starts_at_the_measured_depth_and_rate() {
    let l = limits();
    let mut g = ReferenceGenerator::new(l, Target::Hold { depth: 10.0 }).unwrap();
    g.engage(3.0, 4.2, 0.3).unwrap();
    let s = g.step(3.0);
    assert_eq!((s.z, s.z_dot, s.z_ddot), (4.2, 0.3, 0.0));
    let later = record(&mut g, 3.0, 0.02, 100.0);
    assert_limits(&later, &l);
    assert_consistent(&later, &l);
    // A set-point change mid-flight restarts at the measurement again.
    g.set_target(103.0, Target::Hold { depth: 2.0 }, 9.7, -0.1)
        .unwrap();
    let s = g.step(103.0);
    assert_eq!((s.z, s.z_dot), (9.7, -0.1));
    let after = record(&mut g, 103.0, 0.02, 100.0);
    assert_consistent(&after, &l);
    assert!((after.last().unwrap().1.z - 2.0).abs() < 1e-3);
}

/// A floor (depth hold's DH_ALT_MIN over the seafloor) stops the follower above a deeper
/// target within its limits, lifts it when the floor rises over it, and lets it go on to the
/// target once gone; a sine below it is cut at the floor.
#[test]
fn a_floor_stops_the_reference_above_a_deeper_target_within_its_limits() {
    let l = limits();
    let mut g = ReferenceGenerator::new(l, Target::Hold { depth: 20.0 }).unwrap();
    g.engage(0.0, 10.0, 0.0).unwrap();
    g.set_deepest(Some(14.0));
    let held = record(&mut g, 0.0, 0.02, 100.0);
    assert_limits(&held, &l);
    assert_consistent(&held, &l);
    assert!(held.iter().all(|(_, s)| s.z <= 14.0 + 1e-3));
    assert!((held.last().unwrap().1.z - 14.0).abs() < 1e-3);
    g.set_deepest(Some(12.0));
    let lifted = record(&mut g, 100.0, 0.02, 60.0);
    assert_limits(&lifted, &l);
    assert!((lifted.last().unwrap().1.z - 12.0).abs() < 1e-3);
    g.set_deepest(None);
    let free = record(&mut g, 160.0, 0.02, 100.0);
    assert_consistent(&free, &l);
    assert!((free.last().unwrap().1.z - 20.0).abs() < 1e-3);

    let sine = Target::Sine {
        mean: 10.0,
        amplitude: 1.0,
        omega: 0.1,
    };
    let mut g = ReferenceGenerator::new(l, sine).unwrap();
    g.engage(0.0, 10.0, 0.0).unwrap();
    g.set_deepest(Some(10.5));
    let cut = record(&mut g, 0.0, 0.02, 120.0);
    assert_limits(&cut, &l);
    let deepest = cut.iter().map(|(_, s)| s.z).fold(0.0, f64::max);
    assert!(deepest <= 10.5 + 1e-3, "{deepest}");
    assert!(
        cut.iter().any(|(_, s)| s.z < 9.2),
        "above the floor the sine is flown"
    );
}

#[test]
fn never_starts_above_the_surface_nor_climbing_out_of_the_water() {
    let l = limits();
    let mut g = ReferenceGenerator::new(l, Target::Hold { depth: 5.0 }).unwrap();
    // Awash, a noisy depth of -0.25 m rising at 1.3 m/s: the reference starts at 0, at rest.
    g.engage(0.0, -0.25, -1.3).unwrap();
    let s = g.step(0.0);
    assert_eq!((s.z, s.z_dot), (0.0, 0.0));
    let samples = record(&mut g, 0.0, 0.02, 100.0);
    assert!(samples.iter().all(|(_, s)| s.z >= 0.0));
    assert!((samples.last().unwrap().1.z - 5.0).abs() < 1e-3);
    // Half a metre down and climbing at 0.5 m/s: the climb is cut to what can still stop
    // before the surface, and the reference never leaves the water.
    g.set_target(100.0, Target::Hold { depth: 0.0 }, 0.5, -0.5)
        .unwrap();
    let s = g.step(100.0);
    assert!(s.z_dot > -0.5 && s.z_dot < -0.1, "{}", s.z_dot);
    let samples = record(&mut g, 100.0, 0.02, 100.0);
    assert!(
        samples.iter().all(|(_, s)| s.z > -1e-9),
        "above the surface"
    );
    // Deeper, the measured rate is taken as it is (a bumpless start).
    g.engage(300.0, 8.0, -0.3).unwrap();
    assert_eq!(g.step(300.0).z_dot, -0.3);
}

#[test]
fn a_fast_measured_rate_is_brought_within_the_limit() {
    let l = limits();
    let mut g = ReferenceGenerator::new(l, Target::Hold { depth: 10.0 }).unwrap();
    g.engage(0.0, 8.0, 1.0).unwrap(); // diving at twice DH_DZ_MAX
    let samples = record(&mut g, 0.0, 0.02, 150.0);
    assert_consistent(&samples, &l);
    let settled = samples
        .iter()
        .find(|(_, s)| s.z_dot.abs() <= l.dz_max)
        .unwrap()
        .0;
    assert!(
        settled < 10.0,
        "rate stayed above the limit until {settled} s"
    );
    assert!((samples.last().unwrap().1.z - 10.0).abs() < 1e-3);
}

#[test]
fn sine_is_followed_within_limits_and_raw_mode_is_exact() {
    let l = limits();
    let sine = Target::Sine {
        mean: 10.0,
        amplitude: 2.0,
        omega: 0.1,
    };
    let mut g = ReferenceGenerator::new(l, Target::Hold { depth: 10.0 }).unwrap();
    g.set_target(0.0, sine.clone(), 7.0, 0.0).unwrap();
    let samples = record(&mut g, 0.0, 0.02, 300.0);
    assert_limits(&samples, &l);
    assert_consistent(&samples, &l);
    let tail_err = samples
        .iter()
        .filter(|(t, _)| *t > 150.0)
        .map(|(t, s)| (s.z - sine.sample(*t).z).abs())
        .fold(0.0, f64::max);
    assert!(
        tail_err < 0.02,
        "follower lags the feasible sine by {tail_err} m"
    );

    // Raw mode: the paper's 10 + 5 sin(0.3 t) exactly, limits bypassed.
    let mut raw = ReferenceGenerator::new(l, Target::Hold { depth: 10.0 }).unwrap();
    let paper3 = Target::Sine {
        mean: 10.0,
        amplitude: 5.0,
        omega: 0.3,
    };
    raw.set_target(0.0, paper3, 10.0, 1.5).unwrap();
    raw.set_raw(true);
    for k in 0..1000 {
        let t = k as f64 * 0.01;
        let s = raw.step(t);
        assert!((s.z - (10.0 + 5.0 * (0.3 * t).sin())).abs() < 1e-12);
        assert!((s.z_dot - 1.5 * (0.3 * t).cos()).abs() < 1e-12);
        assert!((s.z_dddot + 5.0 * 0.027 * (0.3 * t).cos()).abs() < 1e-12);
    }
}

#[test]
fn ramp_and_waypoints_are_followed() {
    let l = limits();
    let mut g = ReferenceGenerator::new(l, Target::Hold { depth: 0.0 }).unwrap();
    let ramp = Target::Ramp {
        from: 2.0,
        to: 12.0,
        rate: 0.2,
    };
    g.set_target(0.0, ramp, 2.0, 0.0).unwrap();
    let samples = record(&mut g, 0.0, 0.02, 120.0);
    assert_limits(&samples, &l);
    assert_consistent(&samples, &l);
    let mid = samples.iter().find(|(t, _)| *t >= 25.0).unwrap().1;
    assert!(
        (mid.z - 7.0).abs() < 0.2 && (mid.z_dot - 0.2).abs() < 1e-3,
        "{mid:?}"
    );
    assert!((samples.last().unwrap().1.z - 12.0).abs() < 1e-3);

    let wp = Target::Waypoints(vec![(0.0, 5.0), (40.0, 15.0), (80.0, 15.0), (120.0, 8.0)]);
    g.set_target(200.0, wp, 5.0, 0.0).unwrap();
    let samples = record(&mut g, 200.0, 0.02, 200.0);
    assert_limits(&samples, &l);
    assert_consistent(&samples, &l);
    let at = |t: f64| samples.iter().find(|(s, _)| *s >= t).unwrap().1.z;
    assert!((at(270.0) - 15.0).abs() < 0.05, "{}", at(270.0));
    assert!((at(399.0) - 8.0).abs() < 1e-3, "{}", at(399.0));
}

#[test]
fn a_known_end_is_braked_for_not_run_through() {
    // A ramp down and one up, and waypoints whose last leg climbs: the follower comes to rest
    // on the end depth without passing it, within the limits and consistent, and still
    // keeps the ramp's pace in the middle.
    let l = limits();
    for (from, to) in [(2.0, 20.0), (20.0, 4.0)] {
        let mut g = ReferenceGenerator::new(l, Target::Hold { depth: 0.0 }).unwrap();
        let ramp = Target::Ramp {
            from,
            to,
            rate: 0.25,
        };
        g.set_target(0.0, ramp, from, 0.0).unwrap();
        let samples = record(&mut g, 0.0, 0.02, 120.0);
        assert_limits(&samples, &l);
        assert_consistent(&samples, &l);
        let sign: f64 = if to > from { 1.0 } else { -1.0 };
        let past = samples
            .iter()
            .map(|(_, s)| sign * (s.z - to))
            .fold(f64::MIN, f64::max);
        assert!(past <= 1e-9, "{from} -> {to}: {past} m past the end");
        // The linear law's last approach may reverse by a fraction of a millimetre a second.
        let back = samples
            .iter()
            .map(|(_, s)| -sign * s.z_dot)
            .fold(f64::MIN, f64::max);
        assert!(back < 1e-3, "{from} -> {to}: it turned back at {back} m/s");
        let mid = samples.iter().find(|(t, _)| *t >= 30.0).unwrap().1;
        assert!((mid.z - (from + sign * 7.5)).abs() < 0.2, "{mid:?}");
        let end = samples.last().unwrap().1;
        assert!(
            (end.z - to).abs() < 1e-6 && end.z_dot.abs() < 1e-6,
            "{end:?}"
        );
    }
    // Waypoints: down to 15 m and back up to 8 m; the middle corner is not the end.
    let mut g = ReferenceGenerator::new(l, Target::Hold { depth: 0.0 }).unwrap();
    let wp = Target::Waypoints(vec![(0.0, 5.0), (40.0, 15.0), (80.0, 15.0), (120.0, 8.0)]);
    g.set_target(0.0, wp, 5.0, 0.0).unwrap();
    let samples = record(&mut g, 0.0, 0.02, 200.0);
    assert_limits(&samples, &l);
    let last_leg = samples.iter().filter(|(t, _)| *t >= 80.0);
    let lowest = last_leg.map(|(_, s)| s.z).fold(f64::MAX, f64::min);
    assert!(lowest >= 8.0 - 1e-9, "climbed to {lowest} m, above the end");
    let at = |t: f64| samples.iter().find(|(s, _)| *s >= t).unwrap().1.z;
    assert!((at(70.0) - 15.0).abs() < 0.05, "{}", at(70.0));
}

#[test]
fn refuses_a_rate_limit_the_pitch_limit_cannot_fly_and_bad_targets() {
    let mut l = limits();
    l.dz_max = l.u0 * l.pitch_max.sin() * 1.001;
    let e = ReferenceGenerator::new(l, Target::Hold { depth: 5.0 }).unwrap_err();
    assert!(matches!(e, RefError::RateAbovePitchLimit { .. }), "{e}");
    assert!(e.to_string().contains("dive-rate limit"), "{e}");
    let mut g = ReferenceGenerator::new(limits(), Target::Hold { depth: 5.0 }).unwrap();
    assert!(g.set_limits(l).is_err());
    assert_eq!(g.limits(), &limits(), "a refused config changed the limits");
    for bad in [
        Target::Hold { depth: -1.0 },
        Target::Hold { depth: f64::NAN },
        Target::Sine {
            mean: 3.0,
            amplitude: 5.0,
            omega: 0.1,
        },
        Target::Ramp {
            from: 1.0,
            to: 5.0,
            rate: 0.0,
        },
        Target::Waypoints(vec![]),
        Target::Waypoints(vec![(0.0, 1.0), (0.0, 2.0)]),
    ] {
        assert!(
            g.set_target(0.0, bad.clone(), 5.0, 0.0).is_err(),
            "{bad:?} accepted"
        );
    }
    assert_eq!(g.target(), &Target::Hold { depth: 5.0 });
    let mut zero = limits();
    zero.jerk_max = 0.0;
    assert!(matches!(
        ReferenceGenerator::new(zero, Target::Hold { depth: 5.0 }),
        Err(RefError::NonPositive { .. })
    ));
}

#[test]
fn time_that_does_not_advance_does_not_move_the_reference() {
    let mut g = ReferenceGenerator::new(limits(), Target::Hold { depth: 20.0 }).unwrap();
    g.engage(0.0, 5.0, 0.0).unwrap();
    let a = g.step(10.0);
    assert_eq!(g.step(10.0), a);
    assert_eq!(g.step(9.0), a);
    assert_eq!(g.step(f64::NAN), a);
}

#[test]
fn a_held_depth_is_reached_exactly_and_then_costs_no_sub_steps() {
    let l = limits();
    let mut g = ReferenceGenerator::new(l, Target::Hold { depth: 10.0 }).unwrap();
    g.engage(0.0, 0.2, 0.0).unwrap();
    let samples = record(&mut g, 0.0, 0.02, 120.0);
    assert_limits(&samples, &l);
    assert_consistent(&samples, &l);
    // Without the snap the follower stalls 4e-14 m off with a rate of −6e-14 m/s (below
    // the resolution of p + h v at 10 m): a state of motion that never ends.
    let (_, last) = samples.last().unwrap();
    assert_eq!(
        (last.z, last.z_dot, last.z_ddot, last.z_dddot),
        (10.0, 0.0, 0.0, 0.0)
    );
    // A new set-point leaves rest at once.
    g.set_target(120.0, Target::Hold { depth: 12.0 }, 10.0, 0.0)
        .unwrap();
    let moving = record(&mut g, 120.0, 0.02, 2.0);
    assert!(moving.last().unwrap().1.z > 10.01);
}

#[test]
fn the_speed_alone_changes_in_any_order_and_the_dive_rate_in_force_follows_it() {
    use crate::control::LemmaLimits;
    let mut s = ParamStore::daemon();
    // DH_U0 0.9 alone (refused before until DH_DZ_MAX was lowered first) is taken, and a
    // dive-rate ceiling above the pitch limit too: DH_DZ_MAX is a ceiling.
    s.set(key::DH_U0, 0.9).unwrap();
    s.set(key::DH_DZ_MAX, 2.0).unwrap();
    s.set(key::DH_U0, 0.3).unwrap();
    s.set(key::DH_U0, 2.2).unwrap();
    let at = |u0: f32| {
        let mut p = ParamStore::daemon();
        p.set(key::DH_U0, u0).unwrap();
        (LemmaLimits::from_params(&p), RefLimits::from_params(&p))
    };
    // At the tuning speed the operator's 0.5 m/s and 0.25 m/s are in force.
    let (lemma, limits) = at(1.54);
    assert_eq!((limits.dz_max, lemma.bias_max), (0.5, 0.25));
    // Slower, Lemma 1 lowers the rate: |ż_d| + |d̂| stays below u0 sin θ_max, and the
    // reference generator accepts what it is given.
    for u0 in [0.3f32, 0.5, 0.8, 0.9, 1.0, 1.2, 2.2] {
        let (lemma, limits) = at(u0);
        let room = f64::from(u0) * 30f64.to_radians().sin();
        assert!(limits.dz_max + lemma.bias_max < room, "{u0}: {lemma:?}");
        assert!(
            limits.dz_max > 0.0 && limits.dz_max <= 0.5,
            "{u0}: {lemma:?}"
        );
        limits.validate().unwrap();
    }
    // 0.9 m/s: 0.45 m/s of room; d̂'s bound is at most half of it (0.225 of 0.25), and
    // the rate 97 % of the rest.
    let (lemma, limits) = at(0.9);
    assert!((lemma.bias_max - 0.225).abs() < 1e-6, "{lemma:?}");
    assert!((limits.dz_max - 0.97 * 0.225).abs() < 1e-6, "{limits:?}");
}
