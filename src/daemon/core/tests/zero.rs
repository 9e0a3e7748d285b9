//! The depth zero: calibration, the autopilot's ground pressure, reboots.

use super::*;

#[test]
fn a_reboot_restarts_the_estimator_and_keeps_the_adaptation() {
    let mut r = Rig::new(&[]);
    r.boot();
    r.heartbeat(true);
    for k in 0..300 {
        r.step(5.0 + 0.002 * f64::from(k), 0.02);
    }
    let theta = *r.core.pilot().depth_controller().theta_hat();
    r.take_sent();
    // The autopilot reboots: silent while it boots, then its clock and counter restart.
    r.silence(3.5);
    r.ms = 100;
    r.seq = 0;
    r.step(5.6, 0.0);
    assert!(r.texts().iter().any(|t| t.contains("rebooted")));
    assert_eq!(r.core.state(), State::Failsafe(Failsafe::Stale));
    assert_eq!(*r.core.pilot().depth_controller().theta_hat(), theta);
    let asked = r
        .take_sent()
        .iter()
        .filter(|o| matches!(&o.msg, MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL))
        .count();
    assert_eq!(
        asked, 1,
        "the rebooted autopilot is asked for telemetry again"
    );
    r.steps(60, 5.6, 0.0);
    assert_eq!(r.core.state(), State::Engaged);
}

#[test]
fn calibration_waits_for_a_disarmed_vehicle() {
    // An autopilot without BAROn_GND_PRESS: the daemon calibrates on its own, at the
    // surface only.
    let mut r = Rig::new(&[]);
    r.baro = None;
    r.heartbeat(true);
    r.steps(250, 3.0, 0.0);
    assert!(r.core.pilot().estimator().surface_hpa().is_none());
    assert!(
        r.texts()
            .iter()
            .any(|t| t.contains("did not tell its BARO2_GND_PRESS"))
    );
    assert!(r.texts().iter().any(|t| t.contains("DH_SURF_PRESS")));
    assert_eq!(
        r.core.state(),
        State::Failsafe(Failsafe::Stale),
        "armed without depth"
    );
    // With DH_SURF_PRESS set, depth is known at once.
    let mut r = Rig::new(&[("DH_SURF_PRESS", SURFACE_HPA as f32)]);
    r.heartbeat(true);
    r.steps(5, 3.0, 0.0);
    // Armed before any telemetry came: a failsafe, left after DH_FS_RECOVER of good data.
    assert_eq!(r.core.state(), State::Failsafe(Failsafe::Stale));
    r.steps(50, 3.0, 0.0);
    assert_eq!(r.core.state(), State::Engaged);
    let z = r.rows.last().unwrap().z;
    assert!((z - 3.0).abs() < 0.01, "z = {z}");
}

#[test]
fn the_autopilots_zero_holds_a_vehicle_armed_before_any_calibration() {
    // ArduSub calibrated at boot, 10 cm lower than the surface pressure the script starts
    // from, in water of specific gravity 1.024 (not DH_SPEC_GRAV's 1.0307); it is armed
    // before the daemon has seen one pressure sample.
    let mut r = Rig::new(&[]);
    let lower_pa = SURFACE_HPA * 100.0 + 0.1 * PA_PER_M_FRESH * 1.024;
    r.baro = Some((lower_pa as f32, 1.024));
    r.heartbeat(true);
    r.steps(100, 3.0, 0.0);
    assert_eq!(r.core.state(), State::Engaged);
    let texts = r.texts();
    assert!(
        texts
            .iter()
            .any(|t| t.contains("calibrated: 1023.29 hPa by the autopilot (BARO2_GND_PRESS)")),
        "{texts:?}"
    );
    assert!(
        texts
            .iter()
            .any(|t| t.contains("BARO_SPEC_GRAV 1.024 is used")),
        "{texts:?}"
    );
    assert_eq!(
        texts.iter().filter(|t| t.contains("calibrated")).count(),
        1,
        "{texts:?}"
    );
    // The script's pressure is for 3 m at DH_SPEC_GRAV from 1013.25 hPa: in the autopilot's
    // terms that is 3 * 1.0307 / 1.024 - 0.1 m.
    let expect = 3.0 * 1.0307 / 1.024 - 0.1;
    let z = r.rows.last().unwrap().z;
    assert!((z - expect).abs() < 0.005, "z = {z}, expected {expect}");
    // The autopilot re-zeroes 5 cm higher: the depth follows within a second of vehicle time,
    // without a glitch.
    let higher_pa = lower_pa - 0.05 * PA_PER_M_FRESH * 1.024;
    r.baro = Some((higher_pa as f32, 1.024));
    r.steps(60, 3.0, 0.0);
    let z = r.rows.last().unwrap().z;
    assert!((z - (expect + 0.05)).abs() < 0.005, "z = {z}");
    assert_eq!(r.rows.last().unwrap().glitches, 0);
    assert!(r.texts().iter().any(|t| t.contains("re-zeroed")));
}

/// The autopilot reboots at 10 m and, as ArduSub does, calibrates its depth sensor where it
/// is: its BARO2_GND_PRESS is now the pressure at 10 m. The daemon keeps the zero it had
/// (its depth stays 10 m, not 0), says so once, and does not let ArduSub's own depth
/// (GLOBAL_POSITION_INT, now 10 m shallower) pull it along.
#[test]
fn an_autopilot_that_zeroes_underwater_after_a_reboot_does_not_move_the_depth() {
    let mut r = Rig::new(&[]);
    r.baro = Some(((SURFACE_HPA * 100.0) as f32, 1.0307));
    r.heartbeat(true);
    r.steps(150, 10.0, 0.0);
    let z = r.rows.last().unwrap().z;
    assert!((z - 10.0).abs() < 0.01, "z = {z}");
    // The reboot: silence, the clock and counter start again, and its zero is 10 m down.
    r.silence(3.5);
    r.ms = 100;
    r.seq = 0;
    let deep_pa = SURFACE_HPA * 100.0 + 10.0 * PA_PER_M_FRESH * 1.0307;
    r.baro = Some((deep_pa as f32, 1.0307));
    r.heartbeat(false);
    for i in 0..200 {
        r.step(10.0, 0.0);
        if i % 10 == 0 {
            // ArduSub's own depth from its new zero: about 0 m.
            let gpi = MavMessage::GLOBAL_POSITION_INT(
                mavlink::dialects::ardupilotmega::GLOBAL_POSITION_INT_DATA {
                    time_boot_ms: r.ms,
                    relative_alt: 0,
                    alt: 0,
                    ..Default::default()
                },
            );
            r.msg(gpi);
        }
    }
    let z = r.rows.last().unwrap().z;
    assert!(
        (z - 10.0).abs() < 0.02,
        "the depth followed the moved zero: z = {z}"
    );
    let texts = r.texts();
    let said: Vec<_> = texts
        .iter()
        .filter(|t| t.contains("zeroed its depth 10.0 m down"))
        .collect();
    assert_eq!(said.len(), 1, "{texts:?}");
    // ArduSub tells a new BARO_SPEC_GRAV (its ground pressure unchanged): the kept zero goes
    // with the new specific gravity, not the refused one.
    r.baro = Some((deep_pa as f32, 1.024));
    r.steps(100, 10.0, 0.0);
    let expect = 10.0 * 1.0307 / 1.024;
    let z = r.rows.last().unwrap().z;
    assert!((z - expect).abs() < 0.02, "z = {z}, expected {expect}");
    // Rising a little, ArduSub re-zeroes a little shallower (still 9.9 m down): kept, and
    // nothing said again.
    let shallower_pa = deep_pa - 0.1 * PA_PER_M_FRESH * 1.0307;
    r.baro = Some((shallower_pa as f32, 1.024));
    r.steps(100, 10.0, 0.0);
    let z = r.rows.last().unwrap().z;
    assert!((z - expect).abs() < 0.02, "z = {z}, expected {expect}");
    let again = r
        .texts()
        .iter()
        .filter(|t| t.contains("zeroed its depth"))
        .count();
    assert_eq!(again, 1, "said once, not at every re-zero");
    r.baro = Some((deep_pa as f32, 1.0307));
    r.steps(60, 10.0, 0.0);
    // Back at the surface the autopilot re-zeroes a few centimetres off: that is followed.
    let near_pa = SURFACE_HPA * 100.0 - 0.03 * PA_PER_M_FRESH * 1.0307;
    r.baro = Some((near_pa as f32, 1.0307));
    r.steps(60, 10.0, 0.0);
    let z = r.rows.last().unwrap().z;
    assert!((z - 10.03).abs() < 0.01, "z = {z}");
}
