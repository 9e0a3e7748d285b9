//! Altitude hold (DH_MODE 1) through the bundled SITL over MAVLink: the daemon reads the
//! SITL's DISTANCE_SENSOR (downward, `sitl/scenarios/altitude-step.toml`: 5 m over a 20 m
//! seafloor with a 2 m step up 150 m along track) and holds 5 m above the bottom, as a user
//! runs it. The cases users of altitude modes report as failures, each checked on the true
//! state: a run of bad (long) readings, a lost range, a disarm and re-arm.

use crate::daemon_support::{Rig, SURFACE_HPA, report, serial};
use depthhold_vehicle::scenario::Scenario;
use depthhold_vehicle::serve::{Sitl, SitlConfig, TrueState};
use std::path::{Path, PathBuf};
use std::time::Duration;

fn scenario_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/altitude-step.toml")
}

fn start(extra: &[(&str, f32)]) -> (Rig, Scenario) {
    let sitl = Sitl::spawn(SitlConfig {
        listen: std::net::SocketAddr::from(([127, 0, 0, 1], 0)),
        speedup: 10.0,
        scenario: Some(scenario_path()),
        seed: Some(2),
        ..SitlConfig::default()
    })
    .expect("SITL starts");
    let mut params = vec![
        ("DH_MODE", 1.0),
        ("DH_ALT", 5.0),
        ("DH_DEPTH", 15.0),
        ("DH_SURF_PRESS", SURFACE_HPA),
    ];
    params.extend_from_slice(extra);
    let dir = tempfile::tempdir().unwrap();
    let daemon = depthhold::daemon::run::spawn(crate::daemon_support::daemon_options(
        sitl.local_addr(),
        dir.path(),
        &params,
    ))
    .expect("daemon starts");
    let scenario = Scenario::load(&scenario_path()).expect("scenario");
    (Rig::from_parts(sitl, daemon, dir), scenario)
}

/// The true altitude (m) of each sample.
fn altitudes(s: &Scenario, trace: &[TrueState]) -> Vec<(f64, f64)> {
    trace
        .iter()
        .filter_map(|x| Some((x.time_s, s.vehicle.altitude(&x.plant)?)))
        .collect()
}

fn lowest(a: &[(f64, f64)]) -> f64 {
    a.iter().map(|x| x.1).fold(f64::INFINITY, f64::min)
}

#[test]
fn through_the_sitl_it_climbs_the_step_and_rides_out_a_run_of_long_readings() {
    let _one = serial();
    let (mut rig, s) = start(&[]);
    rig.arm(true);
    rig.wait_until("ENGAGED", crate::daemon_support::ENGAGE_WAIT, |r| {
        r.state() == 1
    });
    let t0 = rig.sim_time();
    let settled = altitudes(&s, &rig.record_until(t0 + 40.0));
    let before = crate::daemon_support::rms(
        settled
            .iter()
            .filter(|x| x.0 > t0 + 20.0)
            .map(|x| x.1 - 5.0),
    );
    // Two seconds of readings 10 m too long (a multipath echo, a sonar glitch run): the
    // daemon must not dive for a bottom it believes 10 m deeper.
    rig.sitl.set_param("SIM_RNG_BAD", 10.0).unwrap();
    let t1 = rig.sim_time();
    let mut glitch = altitudes(&s, &rig.record_until(t1 + 2.0));
    rig.sitl.set_param("SIM_RNG_BAD", 0.0).unwrap();
    glitch.extend(altitudes(&s, &rig.record_until(t1 + 12.0)));
    let deepest_dive = glitch.iter().map(|x| 5.0 - x.1).fold(f64::MIN, f64::max);
    // On over the 2 m step (150 m along track at 1.5 m/s: about 100 s in).
    let t2 = rig.sim_time();
    let step = altitudes(&s, &rig.record_until(t0 + 140.0));
    let after =
        crate::daemon_support::rms(step.iter().filter(|x| x.0 > t0 + 125.0).map(|x| x.1 - 5.0));
    let low = lowest(&step);
    report(&format!(
        "altitude through the SITL at x10: RMS {:.1} cm before the step, {:.1} cm after it; \
         lowest {low:.2} m over the step; a 2 s run of readings 10 m long moved it {:.1} cm",
        100.0 * before,
        100.0 * after,
        100.0 * deepest_dive
    ));
    assert_eq!(rig.state(), 1, "{}", rig.all_texts());
    assert!(before < 0.10, "{before}");
    assert!(
        deepest_dive < 0.15,
        "dived {deepest_dive} m on bad readings"
    );
    assert!(low > 2.5 && t2 < t0 + 100.0, "lowest {low} m");
    assert!(after < 0.10, "{after}");
}

#[test]
fn a_lost_range_fails_safe_and_a_rearm_does_not_dive_to_the_seafloor() {
    let _one = serial();
    let (mut rig, s) = start(&[]);
    rig.arm(true);
    rig.wait_until("ENGAGED", crate::daemon_support::ENGAGE_WAIT, |r| {
        r.state() == 1
    });
    let t0 = rig.sim_time();
    rig.record_until(t0 + 20.0);
    // The sonar stops: FAILSAFE within DH_FS_TIMEOUT (0.5 s) and a little, saying why.
    rig.sitl.set_param("SIM_RNG_FAIL", 1.0).unwrap();
    let t1 = rig.sim_time();
    rig.wait_until("FAILSAFE", Duration::from_secs(5), |r| r.state() == 2);
    let took = rig.sim_time() - t1;
    rig.wait_text("FAILSAFE: no range for");
    // Back: ENGAGED again after DH_FS_RECOVER, holding where it is, then its altitude.
    rig.sitl.set_param("SIM_RNG_FAIL", 0.0).unwrap();
    rig.wait_until("ENGAGED again", Duration::from_secs(10), |r| r.state() == 1);
    let t2 = rig.sim_time();
    let back = altitudes(&s, &rig.record_until(t2 + 20.0));
    // Disarmed for 20 s with the sonar silent (the vehicle drifts up on its buoyancy), then
    // re-armed: the hold starts where the vehicle is and never goes below the floor.
    rig.arm(false);
    rig.sitl.set_param("SIM_RNG_FAIL", 1.0).unwrap();
    let t3 = rig.sim_time();
    rig.record_until(t3 + 20.0);
    let z_rearm = rig.truth().plant.depth();
    rig.sitl.set_param("SIM_RNG_FAIL", 0.0).unwrap();
    rig.arm(true);
    rig.wait_until(
        "ENGAGED after re-arming",
        crate::daemon_support::ENGAGE_WAIT,
        |r| r.state() == 1,
    );
    let t4 = rig.sim_time();
    let trace = rig.record_until(t4 + 30.0);
    let rearmed = altitudes(&s, &trace);
    let deepest = trace
        .iter()
        .map(|x| x.plant.depth())
        .fold(z_rearm, f64::max);
    report(&format!(
        "altitude through the SITL: range lost -> FAILSAFE after {took:.2} s; back, lowest {:.2} m; \
         re-armed at {z_rearm:.2} m, lowest {:.2} m, deepest {deepest:.2} m, altitude {:.2} m after 30 s",
        lowest(&back),
        lowest(&rearmed),
        rearmed.last().map_or(f64::NAN, |x| x.1)
    ));
    assert!(took < 1.5, "{took}");
    assert!(lowest(&back) > 4.0);
    assert!(lowest(&rearmed) > 4.0, "{}", lowest(&rearmed));
    assert!(
        (rearmed.last().unwrap().1 - 5.0).abs() < 0.3,
        "{:?}",
        rearmed.last()
    );
}
