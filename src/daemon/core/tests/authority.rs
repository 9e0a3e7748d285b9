//! Who may change the hold, second sources, signing, refused outputs, duplicated and reordered
//! datagrams.

use super::*;
use crate::params::key;

#[test]
fn only_the_gcs_and_the_vehicle_may_change_the_hold() {
    let mut r = Rig::new(&[]);
    r.boot();
    let global = |depth: f32| {
        MavMessage::SET_POSITION_TARGET_GLOBAL_INT(apm::SET_POSITION_TARGET_GLOBAL_INT_DATA {
            alt: -depth,
            target_system: 1,
            target_component: DAEMON_COMPID,
            coordinate_frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
            type_mask: PositionTargetTypemask::empty(),
            ..apm::SET_POSITION_TARGET_GLOBAL_INT_DATA::DEFAULT
        })
    };
    let command = MavMessage::COMMAND_LONG(apm::COMMAND_LONG_DATA {
        target_system: 1,
        target_component: DAEMON_COMPID,
        command: MavCmd::MAV_CMD_DO_REPOSITION,
        ..apm::COMMAND_LONG_DATA::DEFAULT
    });
    let acks = |sent: &[Outgoing]| -> Vec<(MavResult, u8)> {
        sent.iter()
            .filter_map(|o| match &o.msg {
                MavMessage::COMMAND_ACK(a) => Some((a.result, a.target_system)),
                _ => None,
            })
            .collect()
    };
    // A stranger (sysid 42): nothing changes, told once.
    for _ in 0..3 {
        r.msg_from(messages::header(42, 190), global(40.0));
    }
    r.msg_from(messages::header(42, 190), command.clone());
    assert!(r.depth_cmds.is_empty(), "{:?}", r.depth_cmds);
    let told: Vec<String> = statustexts(&r.sent)
        .into_iter()
        .filter(|t| t.contains("42/190"))
        .collect();
    assert_eq!(told.len(), 1, "told once: {told:?}");
    assert_eq!(acks(&r.sent), vec![(MavResult::MAV_RESULT_DENIED, 42)]);
    assert_eq!(r.core.refused_changes(), 4);
    r.take_sent();
    // The ground station and the vehicle's own components may.
    r.msg_from(messages::header(255, 190), global(12.0));
    r.msg(global(14.0));
    r.msg_from(messages::header(255, 190), command);
    assert_eq!(r.depth_cmds, vec![12.0, 14.0]);
    assert_eq!(
        acks(&r.sent),
        vec![(MavResult::MAV_RESULT_UNSUPPORTED, 255)]
    );
    // DH_SYSID_ENFORCE 0 (from the ground station) opens it, as ArduSub ships.
    r.store.set(key::DH_SYSID_ENFORCE, 0.0).unwrap();
    r.core.queue_params(r.store.clone());
    r.step(0.0, 0.0);
    r.msg_from(messages::header(42, 190), global(16.0));
    assert_eq!(r.depth_cmds, vec![12.0, 14.0, 16.0]);
}

#[test]
fn a_second_source_posing_as_the_autopilot_is_never_fused() {
    let mut r = Rig::new(&[]);
    r.boot();
    r.heartbeat(true);
    r.steps(250, 10.0, 0.0);
    assert_eq!(r.core.state(), State::Engaged);
    let glitches = r.rows.last().unwrap().glitches;
    let sg = f64::from(r.store.get(key::DH_SPEC_GRAV));
    let mut guess = 7u8;
    for k in 0..500u32 {
        r.step(10.0, 0.0);
        // Same sysid/compid, 3 m shallower, its own counter and its own clock (booted 30 s
        // after the autopilot): what arrives through a router from another program.
        let mut h = ap();
        guess = guess.wrapping_mul(73).wrapping_add(41);
        h.sequence = guess;
        let fake = MavMessage::SCALED_PRESSURE2(apm::SCALED_PRESSURE2_DATA {
            time_boot_ms: r.ms.saturating_sub(30_000) + k % 3,
            press_abs: (SURFACE_HPA + 7.0 * PA_PER_M_FRESH * sg / 100.0) as f32,
            temperature: 1500,
            ..apm::SCALED_PRESSURE2_DATA::DEFAULT
        });
        r.msg_from(h, fake);
    }
    assert_eq!(r.core.impostor_frames(), 500);
    let z = r.rows.last().unwrap().z;
    assert!((z - 10.0).abs() < 0.01, "depth {z}");
    assert_eq!(
        r.rows.last().unwrap().glitches,
        glitches,
        "none reached the estimator"
    );
    let told: Vec<String> = r
        .texts()
        .into_iter()
        .filter(|t| t.contains("second source"))
        .collect();
    assert_eq!(told.len(), 1, "{told:?}");
    assert_eq!(r.core.state(), State::Engaged);
}

#[test]
fn with_signing_only_signed_telemetry_and_changes_count() {
    let mut r = Rig::new(&[]);
    r.core.set_signing(true);
    // Unsigned: the autopilot is not even adopted, and it is said.
    r.heartbeat(false);
    r.steps(10, 0.0, 0.0);
    assert!(r.core.identity().autopilot().is_none());
    assert!(
        r.texts()
            .iter()
            .any(|t| t.contains("unsigned frame(s) of the autopilot"))
    );
    // DH_SIGN_TLM 1: the same frames are used.
    r.set_param("DH_SIGN_TLM", 1.0);
    r.core.on_timer(r.wall + 0.03, &mut r.out);
    r.collect();
    r.boot();
    assert!(r.core.identity().autopilot().is_some());
    // A change still needs a signature, even from the ground station.
    let set = MavMessage::SET_POSITION_TARGET_LOCAL_NED(apm::SET_POSITION_TARGET_LOCAL_NED_DATA {
        z: 20.0,
        target_system: 1,
        target_component: DAEMON_COMPID,
        coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
        type_mask: PositionTargetTypemask::empty(),
        ..apm::SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
    });
    let gcs = messages::header(255, 190);
    r.core
        .on_signed_message(r.wall, &gcs, &set, false, &mut r.out);
    r.collect();
    assert!(r.depth_cmds.is_empty());
    r.core
        .on_signed_message(r.wall, &gcs, &set, true, &mut r.out);
    r.collect();
    assert_eq!(r.depth_cmds, vec![20.0]);
}

#[test]
fn a_refused_channel_is_reported_and_dropped() {
    // Keep-alive at every tick, so each tick sends all three channels.
    let mut r = Rig::new(&[("DH_SRV_KEEP_HZ", 50.0)]);
    r.boot();
    r.heartbeat(true);
    for _ in 0..20 {
        r.step(5.0, 0.0);
        let n = servos(&r.sent).len();
        r.take_sent();
        // The rudder (second command of a tick) is refused.
        for k in 0..n {
            let result = if k == 1 && n == 3 {
                MavResult::MAV_RESULT_FAILED
            } else {
                MavResult::MAV_RESULT_ACCEPTED
            };
            r.msg(messages::command_ack(MavCmd::MAV_CMD_DO_SET_SERVO, result));
        }
    }
    assert!(
        r.core
            .outputs()
            .is_refused(crate::daemon::outputs::Role::Rudder)
    );
    // A refusal addressed to another requester (a GCS's own DO_SET_SERVO) is not ours.
    r.step(5.0, 0.0);
    let before = r.core.outputs().in_flight();
    assert!(before > 0);
    r.msg(MavMessage::COMMAND_ACK(apm::COMMAND_ACK_DATA {
        command: MavCmd::MAV_CMD_DO_SET_SERVO,
        result: MavResult::MAV_RESULT_FAILED,
        target_system: 255,
        target_component: 190,
        ..apm::COMMAND_ACK_DATA::DEFAULT
    }));
    assert_eq!(r.core.outputs().in_flight(), before);
    assert!(
        r.texts().iter().any(|t| t.contains("servo 10")),
        "{:?}",
        r.texts()
    );
    r.take_sent();
    r.steps(100, 5.0, 0.0);
    assert!(servos(&r.sent).iter().all(|(c, _)| *c != 10));
}

#[test]
fn duplicated_and_reordered_datagrams_change_nothing() {
    // The same hold twice: once clean, once with every datagram of a step delivered twice
    // and, every 7th step, the step before delivered again after it (overtaken on the way).
    let fly = |dirty: bool| {
        let mut r = Rig::new(&[]);
        r.boot();
        r.heartbeat(true);
        let mut previous = Vec::new();
        for k in 0..400 {
            let z = 5.0 + 0.3 * (0.05 * f64::from(k)).sin();
            let pitch = 0.02 * (0.03 * f64::from(k)).cos();
            let from = r.delivered.len();
            r.step(z, pitch);
            if !dirty {
                continue;
            }
            let frames = r.delivered[from..].to_vec();
            for (h, m) in &frames {
                r.msg_from(*h, m.clone());
            }
            if k % 7 == 3 {
                for (h, m) in std::mem::take(&mut previous) {
                    r.msg_from(h, m);
                }
            }
            previous = frames;
        }
        r
    };
    let clean = fly(false);
    let dirty = fly(true);
    assert_eq!(clean.core.dropped_samples(), 0);
    // Most are dropped by their sequence number (provenance); a run of overtaken frames in
    // sequence among themselves gets through it, and their streams' clocks drop them.
    assert!(dirty.core.dropped_samples() > 0);
    assert!(!dirty.texts().iter().any(|t| t.contains("rebooted")));
    assert_eq!(dirty.core.state(), State::Engaged);
    assert!(
        dirty.rows.windows(2).all(|w| w[1].t > w[0].t),
        "a tick ran backwards"
    );
    // (NaN before engagement: compared bit for bit.)
    let commands = |r: &Rig| -> Vec<(u64, u64)> {
        r.rows
            .iter()
            .map(|x| (x.t.to_bits(), x.stern.to_bits()))
            .collect()
    };
    assert_eq!(
        commands(&clean),
        commands(&dirty),
        "a repeated sample changed a command"
    );
    assert_eq!(
        clean.core.pilot().depth_controller().theta_hat(),
        dirty.core.pilot().depth_controller().theta_hat()
    );
}
