//! The control tick as the daemon and the simulator run it: estimator, reference, law and outputs
//! together.

use super::*;
use crate::estimate::Attitude;
use crate::params::key;

fn feed(p: &mut Pilot, t: f64, z: f64, pitch: f64) {
    p.estimator_mut().on_depth(t, z);
    p.estimator_mut().on_attitude(
        t,
        Attitude {
            pitch,
            ..Attitude::default()
        },
    );
}

#[test]
fn idle_and_stateless_ticks_are_neutral() {
    let params = ParamStore::daemon();
    let mut p = Pilot::new(&params).unwrap();
    assert_eq!(p.tick(0.0).commands, Commands::NEUTRAL);
    assert!(p.engage(0.0).is_err(), "engaged without a state");
    feed(&mut p, 0.0, 5.0, 0.0);
    let t = p.tick(0.0);
    assert_eq!(t.commands, Commands::NEUTRAL);
    assert!(t.depth.fault.is_some());
}

/// DH_ALT_FLOOR 1: a seafloor 2 m under a vehicle asked for 15 m stops the reference at
/// DH_ALT_MIN (1.5 m) over it, and says so once, though the range comes and goes (every
/// other second it is lost: the last floor is kept); DH_ALT_FLOOR 0 ignores the ranges.
#[test]
fn depth_holds_floor_cuts_the_depth_asked_and_says_so_once() {
    for floor_on in [true, false] {
        let mut params = ParamStore::daemon();
        params.set(key::DH_DEPTH, 15.0).unwrap();
        params
            .set(key::DH_ALT_FLOOR, f32::from(u8::from(floor_on)))
            .unwrap();
        let mut p = Pilot::new(&params).unwrap();
        feed(&mut p, 0.0, 10.0, 0.0);
        p.engage(0.0).unwrap();
        let mut told = Vec::new();
        let mut deepest = 0.0f64;
        for i in 1..3000 {
            let t = i as f64 * 0.02;
            feed(&mut p, t, 10.0, 0.0);
            let lost = (i / 50) % 2 == 1;
            if i % 5 == 0 && !lost {
                p.estimator_mut().on_range(t, 2.0);
            }
            deepest = deepest.max(p.tick(t).reference.z);
            told.extend(p.take_floor_news());
        }
        if floor_on {
            assert_eq!(told.len(), 1, "{told:?}");
            assert!(
                told[0].contains("10.5 m") && told[0].contains("15.0 m"),
                "{told:?}"
            );
            assert!((deepest - 10.5).abs() < 1e-3, "{deepest}");
        } else {
            assert!(told.is_empty(), "{told:?}");
            assert!((deepest - 15.0).abs() < 1e-3, "{deepest}");
        }
    }
}

#[test]
fn engaging_starts_the_reference_at_the_measured_depth() {
    let mut params = ParamStore::daemon();
    params.set(key::DH_DEPTH, 10.0).unwrap();
    let mut p = Pilot::new(&params).unwrap();
    feed(&mut p, 1.0, 3.0, 0.0);
    p.engage(1.0).unwrap();
    let t = p.tick(1.0);
    assert!(
        (t.reference.z - 3.0).abs() < 1e-9,
        "z_d = {}",
        t.reference.z
    );
    assert!(t.depth.x1.abs() < 1e-9);
    assert!(t.depth.fault.is_none() && t.commands.thrust > 0.0);
}

#[test]
fn a_new_depth_parameter_restarts_the_reference_from_the_measured_state() {
    let mut params = ParamStore::daemon();
    params.set(key::DH_DEPTH, 10.0).unwrap();
    let mut p = Pilot::new(&params).unwrap();
    feed(&mut p, 0.0, 4.0, 0.0);
    p.engage(0.0).unwrap();
    for i in 1..100 {
        let t = i as f64 * 0.02;
        feed(&mut p, t, 4.0, 0.0);
        p.tick(t);
    }
    params.set(key::DH_DEPTH, 2.0).unwrap();
    p.set_params(2.0, &params).unwrap();
    let t = p.tick(2.0);
    assert!(
        (t.reference.z - 4.0).abs() < 0.02,
        "z_d = {}",
        t.reference.z
    );
    // It heads for the new set-point (up).
    let later = (1..200)
        .map(|i| p.tick(2.0 + i as f64 * 0.02))
        .last()
        .unwrap();
    assert!(later.reference.z < 4.0 && later.reference.z_dot < 0.0);
}

#[test]
fn surfacing_pitches_the_nose_up_and_runs_the_propeller() {
    let params = ParamStore::daemon();
    let mut p = Pilot::new(&params).unwrap();
    // Nose down 20°: full nose-up fin (negative δs), propeller at DH_SURF_THR.
    feed(&mut p, 0.0, 30.0, -20f64.to_radians());
    let c = p.surfacing(0.0, true);
    assert!(c.stern < 0.0, "stern {}", c.stern);
    assert!(
        (c.stern + 15f64.to_radians()).abs() < 1e-9,
        "clipped at the fin limit"
    );
    assert_eq!(c.thrust, 5.0);
    assert_eq!(c.rudder, 0.0);
    // At the surfacing pitch and still: neutral fin.
    feed(&mut p, 0.1, 30.0, 15f64.to_radians());
    assert!(p.surfacing(0.1, true).stern.abs() < 1e-9);
    // Too nose-up: nose-down fin.
    feed(&mut p, 0.2, 30.0, 40f64.to_radians());
    assert!(p.surfacing(0.2, true).stern > 0.0);
    // Blind: fins neutral, propeller on.
    let c = p.surfacing(0.3, false);
    assert_eq!((c.stern, c.thrust), (0.0, 5.0));
}

#[test]
fn the_reference_waits_at_the_present_depth_until_the_vehicle_is_up_to_speed() {
    let mut params = ParamStore::daemon();
    params.set(key::DH_DEPTH, 10.0).unwrap();
    let mut p = Pilot::new(&params).unwrap();
    let dvl = |p: &mut Pilot, t: f64, u: f64| {
        p.estimator_mut().on_velocity_ned(t, [u, 0.0, 0.0]);
    };
    feed(&mut p, 0.0, 4.0, 0.0);
    dvl(&mut p, 0.0, 0.0);
    p.engage(0.0).unwrap();
    // Slow (0.5 m/s < 0.8 · 1.54): the reference is the present depth, level, while the
    // vehicle sinks less than GATE_BAND from where the gate closed, then that band's edge;
    // the adaptation is frozen.
    let mut closed = None;
    for i in 1..1500 {
        let t = f64::from(i) * 0.02;
        feed(&mut p, t, 4.0 + 0.001 * f64::from(i), 0.0);
        dvl(&mut p, t, 0.5);
        let k = p.tick(t);
        assert!(k.speed_gated && p.speed_gated());
        let z0 = *closed.get_or_insert(k.state.unwrap().z);
        let want = k.state.unwrap().z.min(z0 + GATE_BAND);
        assert!(
            (k.reference.z - want).abs() < 1e-9 && k.reference.z_dot == 0.0,
            "{k:?}"
        );
        assert!(p.depth_controller().adaptation_frozen());
    }
    // Up to speed: it heads for 10 m from where the vehicle is.
    let mut last = None;
    for i in 1500..1750 {
        let t = f64::from(i) * 0.02;
        feed(&mut p, t, 4.1, 0.0);
        dvl(&mut p, t, 1.5);
        last = Some(p.tick(t));
    }
    let k = last.unwrap();
    assert!(!k.speed_gated && k.reference.z > 4.2 && k.reference.z_dot > 0.0);
    assert!(!p.depth_controller().adaptation_frozen());
    // Without a DVL or a surge model the speed is the nominal u0: never gated.
    let mut p = Pilot::new(&params).unwrap();
    feed(&mut p, 0.0, 4.0, 0.0);
    p.engage(0.0).unwrap();
    feed(&mut p, 0.02, 4.0, 0.0);
    assert!(!p.tick(0.02).speed_gated);
}

#[test]
fn the_speed_gate_has_hysteresis_and_reads_the_water_speed_of_the_surge_model() {
    let mut params = ParamStore::daemon();
    params.set(key::DH_DEPTH, 10.0).unwrap();
    let gate = 0.8 * 1.54;
    let fly = |p: &mut Pilot, from: i32, to: i32, u: &dyn Fn(i32) -> f64| {
        let mut gated = Vec::new();
        for i in from..to {
            let t = f64::from(i) * 0.02;
            feed(p, t, 10.0, 0.0);
            p.estimator_mut().on_velocity_ned(t, [u(i), 0.0, 0.0]);
            gated.push(p.tick(t).speed_gated);
        }
        gated
    };
    let mut p = Pilot::new(&params).unwrap();
    feed(&mut p, 0.0, 10.0, 0.0);
    p.engage(0.0).unwrap();
    // A speed dithering 2 cm/s about the gate: it closes once and stays closed (reopening
    // needs 5 % of DH_U0 more).
    let gated = fly(&mut p, 1, 500, &|i| {
        gate + if i % 2 == 0 { 0.02 } else { -0.02 }
    });
    let switches = gated.windows(2).filter(|w| w[0] != w[1]).count();
    assert!(switches <= 1, "{switches} switches");
    assert!(gated.last() == Some(&true));
    // Above gate + 5 % of u0 it reopens.
    assert!(
        !fly(&mut p, 500, 510, &|_| gate + 0.06 * 1.54)
            .last()
            .unwrap()
    );
    // Slow over ground in a head current, but the propeller's thrust keeps the surge model
    // at cruise speed through the water: not gated.
    let mut p = Pilot::new(&params).unwrap();
    let cruise = 1.62 * 1.54 * 1.54; // -X_u|u| u0^2 (N)
    feed(&mut p, -600.0, 10.0, 0.0);
    p.estimator_mut().on_velocity_ned(-600.0, [1.2, 0.0, 0.0]);
    p.estimator_mut().on_thrust(-600.0, cruise);
    feed(&mut p, 0.0, 10.0, 0.0);
    p.engage(0.0).unwrap();
    p.estimator_mut().on_thrust(0.0, cruise);
    let model = p.estimator().measured_water_speed(0.0).unwrap();
    assert!((model - 1.54).abs() < 0.01, "surge model {model} m/s");
    assert!(!fly(&mut p, 1, 100, &|_| 1.0).iter().any(|&g| g));
    // But the model is believed only GATE_CURRENT above the DVL: at 0.5 m/s over ground
    // (a vehicle coasting after the daemon commanded nothing) it closes.
    assert!(fly(&mut p, 100, 200, &|_| 0.5).iter().all(|&g| g));
    // Engaged at cruise speed (the DVL's 1.54 m/s) with the propeller at cruise thrust, then
    // slowed over ground below the gate by a head current in the first seconds (a light
    // vehicle's first pitch-down): the surge model starts from the DVL's speed, not from rest,
    // so the gate stays open — from rest it read the DVL alone and held the reference level.
    let mut p = Pilot::new(&params).unwrap();
    feed(&mut p, 0.0, 10.0, 0.0);
    p.estimator_mut().on_velocity_ned(0.0, [1.45, 0.0, 0.0]);
    p.engage(0.0).unwrap();
    p.estimator_mut().on_thrust(0.0, cruise);
    let seeded = p.estimator().measured_water_speed(0.0).unwrap();
    assert!((seeded - 1.45).abs() < 1e-9, "seeded at {seeded} m/s");
    assert!(!fly(&mut p, 1, 500, &|_| gate - 0.05).iter().any(|&g| g));
    // Thrust first commanded with no DVL reading (the model starts at DH_U0, which says
    // nothing of a vehicle still getting up to speed), the DVL arriving while it is slow: the
    // DVL alone counts, and the gate closes.
    let mut p = Pilot::new(&params).unwrap();
    feed(&mut p, 0.0, 10.0, 0.0);
    p.estimator_mut().on_thrust(0.0, cruise);
    p.engage(0.0).unwrap();
    assert_eq!(p.estimator().measured_water_speed(0.0), None);
    assert!(fly(&mut p, 1, 100, &|_| 0.9).iter().all(|&g| g));
}

/// An autopilot reboot forgets the water-speed model: it starts again from the DVL when the
/// daemon next commands the propeller, on the new vehicle clock.
#[test]
fn after_an_autopilot_reboot_the_water_speed_starts_again_from_the_dvl() {
    let params = ParamStore::daemon();
    let mut p = Pilot::new(&params).unwrap();
    feed(&mut p, 100.0, 10.0, 0.0);
    p.estimator_mut().on_velocity_ned(100.0, [1.54, 0.0, 0.0]);
    p.estimator_mut().on_thrust(100.0, 3.84);
    assert!(p.estimator().measured_water_speed(100.0).is_some());
    p.reboot();
    assert_eq!(p.estimator().water_speed(0.5), None);
    // The vehicle coasted to 0.9 m/s; the new clock starts near 0.
    feed(&mut p, 1.0, 10.0, 0.0);
    p.estimator_mut().on_velocity_ned(1.0, [0.9, 0.0, 0.0]);
    p.estimator_mut().on_thrust(1.0, 3.84);
    let u = p.estimator().measured_water_speed(1.0).unwrap();
    assert!((u - 0.9).abs() < 1e-9, "{u}");
    assert!(
        p.estimator().water_speed(6.0).unwrap() > u,
        "the model runs on the new clock"
    );
}

#[test]
fn a_gain_change_keeps_the_adaptation() {
    let mut params = ParamStore::daemon();
    let mut p = Pilot::new(&params).unwrap();
    feed(&mut p, 0.0, 5.0, 0.05);
    p.engage(0.0).unwrap();
    for i in 1..50 {
        let t = i as f64 * 0.02;
        feed(&mut p, t, 5.0 + 0.01 * t, 0.05);
        p.tick(t);
    }
    let before = *p.depth_controller().theta_hat();
    params.set(key::DH_K3, 30.0).unwrap();
    p.set_params(1.0, &params).unwrap();
    assert_eq!(p.depth_controller().theta_hat(), &before);
    assert!(p.is_engaged());
}
