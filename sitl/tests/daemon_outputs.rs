//! How the daemon drives the fins on the simulated ArduSub: an output the autopilot will not
//! move by DO_SET_SERVO (its SERVOn_FUNCTION is taken) is reported and no longer commanded
//! while the others carry on; with DH_OUT_MODE 1 the daemon reads MAV_GCS_SYSID from the
//! autopilot and says when its RC_CHANNELS_OVERRIDE will be ignored, and holds depth through
//! RCIN outputs when its system id is the GCS's.

use crate::daemon_support::{Rig, SURFACE_HPA, daemon_options, serial, sitl};
use depthhold::daemon::run;
use std::time::Duration;

const WAIT: Duration = Duration::from_secs(20);

#[test]
fn a_refused_output_is_reported_and_no_longer_commanded() {
    let _one = serial();
    let sitl = sitl(10.0, 20.0, None);
    // Output 10 (the rudder's) is the lights: DO_SET_SERVO on it is refused.
    sitl.set_param("SERVO10_FUNCTION", 181.0).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let daemon = run::spawn(daemon_options(
        sitl.local_addr(),
        dir.path(),
        &[("DH_DEPTH", 10.0), ("DH_SURF_PRESS", SURFACE_HPA)],
    ))
    .unwrap();
    let mut rig = Rig::from_parts(sitl, daemon, dir);
    rig.arm(true);
    rig.wait_until("ENGAGED", WAIT, |r| r.state() == 1);
    let text = rig.wait_text("servo 10");
    assert!(text.contains("rudder"), "{text}");
    let t = rig.sim_time();
    let refusals = |r: &Rig| {
        r.autopilot_texts
            .iter()
            .filter(|t| t.contains("Channel 10 is already in use"))
            .count()
    };
    let before = refusals(&rig);
    assert!(before >= 1, "the autopilot said why");
    let trace = rig.record_until(t + 20.0);
    assert_eq!(refusals(&rig), before, "commanded again after the refusal");
    // The stern plane still works, the lights were never touched, the hold goes on.
    let sterns: std::collections::BTreeSet<u16> = trace.iter().map(|s| s.servo_pwm[8]).collect();
    assert!(sterns.len() > 10, "the stern plane moves");
    let depth = trace.last().unwrap().plant.depth();
    assert!((depth - 10.0).abs() < 0.2, "at {depth:.2} m");
    assert_eq!(rig.state(), 1);
}

/// DH_OUT_MODE 1 on outputs 12..14 following RC inputs 12..14.
fn override_rig(gcs_sysid: f32) -> Rig {
    // At x10: the daemon's 0.5 s telemetry timeout is 50 ms of wall time (25 ms at x20, which a
    // busy two-core machine sometimes misses, putting the propeller at neutral mid-test).
    let sitl = sitl(10.0, 10.0, None);
    for (out, rcin) in [(12, 62.0), (13, 63.0), (14, 64.0)] {
        sitl.set_param(&format!("SERVO{out}_FUNCTION"), rcin)
            .unwrap();
    }
    sitl.set_param("MAV_GCS_SYSID", gcs_sysid).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let daemon = run::spawn(daemon_options(
        sitl.local_addr(),
        dir.path(),
        &[
            ("DH_DEPTH", 10.0),
            ("DH_SURF_PRESS", SURFACE_HPA),
            ("DH_OUT_MODE", 1.0),
            ("DH_SRV_S_CH", 12.0),
            ("DH_SRV_R_CH", 13.0),
            ("DH_SRV_T_CH", 14.0),
        ],
    ))
    .unwrap();
    Rig::from_parts(sitl, daemon, dir)
}

#[test]
fn rc_override_from_a_sysid_that_is_not_the_gcs_is_called_out() {
    let _one = serial();
    let mut rig = override_rig(255.0);
    rig.wait_text("not a GCS sysid");
    let said = rig.all_texts();
    assert!(said.contains("RC_CHANNELS_OVERRIDE ignored"), "{said}");
    rig.arm(true);
    rig.wait_until("ENGAGED", WAIT, |r| r.state() == 1);
    let t = rig.sim_time();
    let trace = rig.record_until(t + 5.0);
    assert!(
        trace.iter().all(|s| s.servo_pwm[11] == 0),
        "the autopilot ignored the overrides"
    );
}

#[test]
fn rc_override_from_the_gcs_sysid_holds_depth() {
    let _one = serial();
    let mut rig = override_rig(1.0);
    rig.arm(true);
    rig.wait_until("ENGAGED", WAIT, |r| r.state() == 1);
    rig.wait_until("the stern plane overridden", WAIT, |r| {
        r.truth().servo_pwm[11] != 0
    });
    let t = rig.sim_time();
    let trace = rig.record_until(t + 30.0);
    let props: Vec<u16> = trace.iter().map(|s| s.servo_pwm[13]).collect();
    assert!(
        props.iter().skip(10).all(|&p| p > 1500),
        "propeller on: {:?}",
        &props[..40.min(props.len())]
    );
    let depth = trace.last().unwrap().plant.depth();
    assert!((depth - 10.0).abs() < 0.2, "at {depth:.2} m");
    assert!(
        !rig.texts.iter().any(|t| t.contains("not a GCS sysid")),
        "{:?}",
        rig.texts
    );
}
