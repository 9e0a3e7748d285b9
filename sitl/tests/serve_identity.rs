//! What a MAVLink client sees when it meets the SITL: an ArduSub autopilot (sysid 1, compid 1,
//! SUBMARINE on ARDUPILOTMEGA) that boots disarmed in MANUAL, arms and changes mode the way
//! ArduSub answers, reports ArduPilot's capabilities, and refuses a baro calibration armed.

use crate::serve_support::{Client, sitl_at};
use depthhold::link::dialect::{
    self as apm, MavAutopilot, MavCmd, MavMessage, MavModeFlag, MavProtocolCapability, MavResult,
    MavState, MavType,
};

fn heartbeat(c: &mut Client) -> apm::HEARTBEAT_DATA {
    c.wait_for("vehicle HEARTBEAT", |d| match &d.msg {
        MavMessage::HEARTBEAT(h) if (d.header.system_id, d.header.component_id) == (1, 1) => {
            Some(h.clone())
        }
        _ => None,
    })
}

#[test]
fn heartbeat_identity_is_ardusub_disarmed_in_manual() {
    let sitl = sitl_at(2.0, 20.0);
    let mut gcs = Client::gcs(sitl.local_addr());
    let h = heartbeat(&mut gcs);
    assert_eq!(h.mavtype, MavType::MAV_TYPE_SUBMARINE);
    assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA);
    assert_eq!(h.custom_mode, 19, "MANUAL");
    assert_eq!(
        h.base_mode.bits(),
        1 | 16 | 64,
        "custom, stabilize, manual input; disarmed"
    );
    assert_eq!(h.system_status, MavState::MAV_STATE_STANDBY);
    assert_eq!(h.mavlink_version, 3);
}

#[test]
fn heartbeats_come_at_one_hertz_of_vehicle_time() {
    let sitl = sitl_at(2.0, 20.0);
    let mut gcs = Client::gcs(sitl.local_addr());
    let mut times = Vec::new();
    let mut last_ms = 0;
    while times.len() < 6 {
        let d = gcs.next(crate::serve_support::LIMIT).expect("telemetry");
        match &d.msg {
            MavMessage::ATTITUDE(a) => last_ms = a.time_boot_ms,
            MavMessage::HEARTBEAT(_) if d.header.component_id == 1 => times.push(last_ms),
            _ => {}
        }
    }
    for w in times.windows(2).skip(1) {
        let gap = w[1] - w[0];
        assert!(
            (900..=1100).contains(&gap),
            "heartbeat gap {gap} ms: {times:?}"
        );
    }
}

#[test]
fn arming_and_modes_as_ardusub_answers_them() {
    let sitl = sitl_at(2.0, 20.0);
    let mut gcs = Client::gcs(sitl.local_addr());
    let arm = |p1| [p1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert_eq!(
        gcs.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm(1.0)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let h = gcs.wait_for("armed HEARTBEAT", |d| match &d.msg {
        MavMessage::HEARTBEAT(h)
            if d.header.component_id == 1
                && h.base_mode
                    .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED) =>
        {
            Some(h.clone())
        }
        _ => None,
    });
    assert_eq!(h.system_status, MavState::MAV_STATE_ACTIVE);
    assert!(sitl.true_state().armed);
    assert_eq!(
        gcs.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm(3.0)),
        MavResult::MAV_RESULT_UNSUPPORTED
    );

    // DO_SET_MODE to ALT_HOLD (2), then SET_MODE to POSHOLD (16): GUIDED_ENABLED appears.
    let mode = |n: f32| [1.0, n, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert_eq!(
        gcs.command(MavCmd::MAV_CMD_DO_SET_MODE, mode(2.0)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    #[allow(deprecated)]
    let set_mode = MavMessage::SET_MODE(apm::SET_MODE_DATA {
        custom_mode: 16,
        target_system: 1,
        base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    });
    gcs.send(&set_mode);
    let ack = gcs.wait_for("SET_MODE ack", |d| match &d.msg {
        MavMessage::COMMAND_ACK(a) if a.command == MavCmd::MAV_CMD_DO_SET_MODE => Some(a.result),
        _ => None,
    });
    assert_eq!(ack, MavResult::MAV_RESULT_ACCEPTED);
    let h = gcs.wait_for("POSHOLD HEARTBEAT", |d| match &d.msg {
        MavMessage::HEARTBEAT(h) if d.header.component_id == 1 && h.custom_mode == 16 => {
            Some(h.clone())
        }
        _ => None,
    });
    assert_eq!(h.base_mode.bits(), 1 | 8 | 16 | 64 | 128);
    // Not a mode, no rangefinder for SURFTRAK, and no custom flag.
    assert_eq!(
        gcs.command(MavCmd::MAV_CMD_DO_SET_MODE, mode(6.0)),
        MavResult::MAV_RESULT_FAILED
    );
    assert_eq!(
        gcs.command(MavCmd::MAV_CMD_DO_SET_MODE, mode(21.0)),
        MavResult::MAV_RESULT_FAILED
    );
    assert_eq!(
        gcs.command(MavCmd::MAV_CMD_DO_SET_MODE, [0.0, 19.0, 0., 0., 0., 0., 0.]),
        MavResult::MAV_RESULT_DENIED
    );
    assert_eq!(sitl.true_state().mode.number(), 16);

    // Calibration is preflight only.
    let baro = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0];
    assert_eq!(
        gcs.command(MavCmd::MAV_CMD_PREFLIGHT_CALIBRATION, baro),
        MavResult::MAV_RESULT_TEMPORARILY_REJECTED
    );
    assert_eq!(
        gcs.command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm(0.0)),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        gcs.command(MavCmd::MAV_CMD_PREFLIGHT_CALIBRATION, baro),
        MavResult::MAV_RESULT_ACCEPTED
    );
    // Calibrated at 2 m: the water sensor's ground pressure is now the pressure there.
    let ground = sitl.param("BARO2_GND_PRESS").unwrap().unwrap();
    let at_2m = 101_325.0 + 1030.0 * 9.80665 * 2.0;
    assert!((f64::from(ground) - at_2m).abs() < 5.0, "{ground}");
    assert_eq!(
        gcs.command(MavCmd::MAV_CMD_NAV_LOITER_TIME, [0.0; 7]),
        MavResult::MAV_RESULT_UNSUPPORTED
    );
}

#[test]
fn autopilot_version_carries_ardupilots_capabilities_both_ways_of_asking() {
    let sitl = sitl_at(2.0, 20.0);
    let mut gcs = Client::gcs(sitl.local_addr());
    let request = [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert_eq!(
        gcs.command(MavCmd::MAV_CMD_REQUEST_MESSAGE, request),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let v = gcs.wait_for("AUTOPILOT_VERSION", |d| match &d.msg {
        MavMessage::AUTOPILOT_VERSION(v) => Some(v.clone()),
        _ => None,
    });
    #[allow(deprecated)]
    let float = MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT;
    assert!(v.capabilities.contains(float));
    assert!(
        v.capabilities
            .contains(MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2)
    );
    assert!(
        !v.capabilities
            .contains(MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_FTP)
    );
    assert_eq!(v.flight_sw_version >> 16, (4 << 8) | 7, "4.7");

    // The same through COMMAND_INT, and an unknown message id fails.
    gcs.send(&MavMessage::COMMAND_INT(apm::COMMAND_INT_DATA {
        param1: 148.0,
        command: MavCmd::MAV_CMD_REQUEST_MESSAGE,
        target_system: 1,
        target_component: 1,
        ..apm::COMMAND_INT_DATA::DEFAULT
    }));
    gcs.wait_for("AUTOPILOT_VERSION again", |d| {
        matches!(d.msg, MavMessage::AUTOPILOT_VERSION(_)).then_some(())
    });
    assert_eq!(
        gcs.command(
            MavCmd::MAV_CMD_REQUEST_MESSAGE,
            [9999.0, 0., 0., 0., 0., 0., 0.]
        ),
        MavResult::MAV_RESULT_FAILED
    );
}
