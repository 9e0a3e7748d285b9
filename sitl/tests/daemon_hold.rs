//! The daemon holding depth on the simulated REMUS 100: dive from the surface to 10 m and hold
//! it for 120 simulated seconds (|error| < 10 cm from 60 s on, from the SITL's true depth);
//! live re-tuning and a law switch over MAVLink without a jump in the fin command; the NPS AUV
//! II with its own parameter file. (×1 against ×50 is a bench: `sitl/benches/speedup.rs`.)

use crate::daemon_support::{Rig, SURFACE_HPA, rms, serial};
use std::time::Duration;

#[test]
fn dives_from_the_surface_and_holds_ten_metres() {
    let _one = serial();
    let mut rig = Rig::start(0.0, 25.0, &[("DH_DEPTH", 10.0)]);
    // Disarmed at the surface the daemon calibrates the surface pressure (0.5 s of samples;
    // without it there is no depth and it would not engage), then it is armed. Depth is
    // measured from where the sensor was zeroed: the hull floats with its origin this deep
    // (ArduSub's own calibration at boot has the same reference).
    let t_boot = rig.sim_time();
    rig.wait_until("2 s at the surface", Duration::from_secs(10), |r| {
        r.sim_time() > t_boot + 2.0
    });
    let zero = rig.truth().plant.depth();
    assert!((0.0..0.3).contains(&zero), "floating at {zero} m");
    rig.arm(true);
    let t0 = rig.sim_time();
    rig.wait_until("ENGAGED", Duration::from_secs(10), |r| r.state() == 1);
    let trace = rig.record_until(t0 + 120.0);
    assert_eq!(rig.state(), 1, "still engaged");
    let late: Vec<f64> = trace
        .iter()
        .filter(|s| s.time_s >= t0 + 60.0)
        .map(|s| s.plant.depth() - zero - 10.0)
        .collect();
    assert!(late.len() > 100, "{} samples", late.len());
    let worst = late.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    assert!(worst < 0.10, "|depth error| after 60 s up to {worst:.3} m");
    // It really dived (it started floating at the surface).
    assert!(trace.first().unwrap().plant.depth() < 1.0);
    let rows = rig.stop_daemon();
    assert!(rows.iter().any(|r| r.state == 1));
}

#[test]
fn retuning_and_switching_laws_in_flight_do_not_kick_the_fin() {
    let _one = serial();
    // ×10: at ×20 the failsafe's 0.5 s is 25 ms of wall time, which a loaded 2-core machine
    // can stall the SITL or the daemon for.
    let mut rig = Rig::start(
        10.0,
        10.0,
        &[("DH_DEPTH", 10.0), ("DH_SURF_PRESS", SURFACE_HPA)],
    );
    rig.arm(true);
    rig.wait_until("ENGAGED", Duration::from_secs(10), |r| r.state() == 1);
    let t0 = rig.sim_time();
    rig.record_until(t0 + 40.0);
    let t_gain = rig.sim_time();
    assert_eq!(rig.set_daemon_param("DH_K3", 60.0), 60.0);
    rig.record_until(t_gain + 20.0);
    let t_law = rig.sim_time();
    assert_eq!(rig.set_daemon_param("DH_LAW", 2.0), 2.0);
    let after = rig.record_until(t_law + 30.0);
    let rows = rig.stop_daemon();
    let left = rows.iter().find(|r| r.t >= t0 && r.state != 1);
    assert!(
        left.is_none(),
        "stayed engaged from {t0:.2} s; left at {left:?}"
    );
    // The largest tick-to-tick change of the stern command around each change, against the
    // largest in the quiet 10 s before it.
    let step = |from: f64, to: f64| {
        rows.windows(2)
            .filter(|w| w[0].t >= from && w[1].t <= to)
            .map(|w| (w[1].stern_deg - w[0].stern_deg).abs())
            .fold(0.0f64, f64::max)
    };
    for (name, t) in [("DH_K3", t_gain), ("DH_LAW", t_law)] {
        let quiet = step(t - 10.0, t - 0.5);
        let around = step(t - 0.5, t + 2.0);
        assert!(
            around <= quiet.max(0.2) * 3.0 + 0.5,
            "{name}: the fin moved {around:.2} deg in one tick around the change (quiet: {quiet:.2})"
        );
    }
    // The PID holds too.
    let late = after.iter().filter(|s| s.time_s > t_law + 15.0);
    let worst = late
        .map(|s| (s.plant.depth() - 10.0).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 0.3,
        "PID after the switch: |error| up to {worst:.2} m"
    );
}

#[test]
fn holds_the_nps_auv2_through_the_sitl_with_its_own_parameter_file() {
    use depthhold_vehicle::serve::{Sitl, SitlConfig};
    use std::path::Path;
    let _one = serial();
    // The bundled SITL serving `sitl/scenarios/nps-auv2-buoyancy.toml` (the 5.4 t NPS AUV II,
    // 500 N light, at 10 m and 1.5 m/s); the daemon with `params/nps-auv2.parm`, as a user
    // would run both. ×10.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let sitl = Sitl::spawn(SitlConfig {
        listen: std::net::SocketAddr::from(([127, 0, 0, 1], 0)),
        speedup: 10.0,
        scenario: Some(root.join("scenarios/nps-auv2-buoyancy.toml")),
        seed: Some(7),
        ..SitlConfig::default()
    })
    .expect("SITL starts");
    let text = std::fs::read_to_string(root.join("../params/nps-auv2.parm")).unwrap();
    let assignments = depthhold::params::file::parse(&text).expect("nps-auv2.parm");
    let mut params: Vec<(&str, f32)> = assignments
        .iter()
        .map(|a| (a.name.as_str(), a.value))
        .collect();
    params.extend([("DH_DEPTH", 10.0), ("DH_SURF_PRESS", SURFACE_HPA)]);
    let dir = tempfile::tempdir().unwrap();
    let daemon = depthhold::daemon::run::spawn(crate::daemon_support::daemon_options(
        sitl.local_addr(),
        dir.path(),
        &params,
    ))
    .expect("daemon starts");
    let mut rig = Rig::from_parts(sitl, daemon, dir);
    rig.arm(true);
    rig.wait_until("ENGAGED", crate::daemon_support::ENGAGE_WAIT, |r| {
        r.state() == 1
    });
    let t0 = rig.sim_time();
    let trace = rig.record_until(t0 + 150.0);
    assert_eq!(rig.state(), 1, "still engaged");
    let late: Vec<f64> = trace
        .iter()
        .filter(|s| s.time_s >= t0 + 60.0)
        .map(|s| s.plant.depth() - 10.0)
        .collect();
    let worst = late.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    let (hold_rms, speed) = (rms(late.iter().copied()), rig.truth().plant.nu[0]);
    crate::daemon_support::report(&format!(
        "NPS AUV II through the SITL at ×10, 500 N light: RMS {:.2} cm, worst {:.2} cm, u {speed:.2} m/s",
        hold_rms * 100.0,
        worst * 100.0
    ));
    assert!(late.len() > 100, "{} samples", late.len());
    assert!(worst < 0.10, "|depth error| after 60 s up to {worst:.3} m");
    assert!((1.3..1.7).contains(&speed), "cruising at {speed} m/s");
    rig.stop_daemon();
}
