//! The outputs: PWM mapping, sending on change and at the keep-alive, ACK matching and refusals, the three modes' messages.

use super::*;

fn cfg() -> OutputConfig {
    OutputConfig::from_params(&ParamStore::daemon())
}

fn servo_of(m: &MavMessage) -> (u8, u16) {
    let MavMessage::COMMAND_LONG(c) = m else {
        panic!("{m:?}")
    };
    assert_eq!(c.command, MavCmd::MAV_CMD_DO_SET_SERVO);
    (c.param1 as u8, c.param2 as u16)
}

#[test]
fn defaults_match_the_simulators_channel_map() {
    let c = cfg();
    assert_eq!(c.channels, [9, 10, 11]);
    // ±15° ↔ 1100..1900 µs; +δs (nose down) above trim.
    let full = 15f64.to_radians();
    let p = c.pwm(&Commands {
        stern: full,
        rudder: -full,
        thrust: 12.0,
    });
    assert_eq!(p, [1900, 1100, 1900]);
    assert_eq!(c.neutral(), [1500, 1500, 1500]);
    // 6 N: 1500 + 400·6/12.
    assert_eq!(
        c.pwm(&Commands {
            thrust: 6.0,
            ..Commands::NEUTRAL
        })[2],
        1700
    );
}

#[test]
fn reverse_and_clamp() {
    let mut p = ParamStore::daemon();
    p.set(key::DH_SRV_S_REV, 1.0).unwrap();
    p.set(key::DH_SRV_S_TRIM, 1520.0).unwrap();
    let c = OutputConfig::from_params(&p);
    let pwm = c.pwm(&Commands {
        stern: 0.1,
        rudder: 10.0,
        thrust: f64::NAN,
    });
    assert_eq!(pwm[0], (1520.0 - 152.79f64).round() as u16);
    assert_eq!(pwm[1], PWM_MAX as u16);
    assert_eq!(pwm[2], 1500, "a non-finite thrust is zero thrust");
}

#[test]
fn sends_on_change_and_at_the_keepalive_only() {
    let mut o = Outputs::new(cfg());
    let mut out = Vec::new();
    assert_eq!(o.drive(0.0, (1, 1), [1510, 1500, 1600], false, &mut out), 3);
    assert_eq!(servo_of(&out[0]), (9, 1510));
    assert_eq!(servo_of(&out[2]), (11, 1600));
    out.clear();
    // Stern moved, the others did not.
    assert_eq!(
        o.drive(0.02, (1, 1), [1512, 1500, 1600], false, &mut out),
        1
    );
    assert_eq!(servo_of(&out[0]), (9, 1512));
    out.clear();
    assert_eq!(o.drive(0.5, (1, 1), [1512, 1500, 1600], false, &mut out), 0);
    // 1 s after each was last sent: all resent.
    assert_eq!(
        o.drive(1.03, (1, 1), [1512, 1500, 1600], false, &mut out),
        3
    );
    out.clear();
    assert_eq!(
        o.drive(1.04, (1, 1), [1512, 1500, 1600], true, &mut out),
        3,
        "forced"
    );
    assert!(o.needs_neutral());
    out.clear();
    o.drive(1.05, (1, 1), o.config().neutral(), false, &mut out);
    assert!(!o.needs_neutral());
    // On a SITL at x10 the keep-alive is 1 s of its time: 0.1 s of wall time.
    o.set_pace(10.0);
    out.clear();
    assert_eq!(
        o.drive(1.1, (1, 1), o.config().neutral(), false, &mut out),
        0
    );
    assert_eq!(
        o.drive(1.16, (1, 1), o.config().neutral(), false, &mut out),
        3
    );
}

#[test]
fn a_channel_refused_three_times_in_a_row_is_dropped() {
    let mut o = Outputs::new(cfg());
    let mut out = Vec::new();
    let refused = MavResult::MAV_RESULT_FAILED;
    let ok = MavResult::MAV_RESULT_ACCEPTED;
    for k in 0..3 {
        let w = k as f64 * 0.02;
        o.drive(w, (1, 1), [1500 + k, 1500 + k, 1500 + k], false, &mut out);
        assert_eq!(o.on_ack(w + 0.001, ok), None);
        let r = o.on_ack(w + 0.001, refused);
        assert_eq!(o.on_ack(w + 0.001, ok), None);
        if k < 2 {
            assert_eq!(r, None);
        } else {
            let r = r.expect("refused after three");
            assert_eq!((r.role, r.channel), (Role::Rudder, 10));
            assert_eq!(r.by, RefusedBy::Ack(refused));
        }
    }
    assert!(o.is_refused(Role::Rudder));
    out.clear();
    assert_eq!(o.drive(0.1, (1, 1), [1600, 1600, 1600], false, &mut out), 2);
    assert!(out.iter().all(|m| servo_of(m).0 != 10));
}

#[test]
fn a_lost_ack_does_not_shift_the_matching_for_long() {
    let mut o = Outputs::new(cfg());
    let mut out = Vec::new();
    let ok = MavResult::MAV_RESULT_ACCEPTED;
    let no = MavResult::MAV_RESULT_FAILED;
    // Rudder always refused; in tick 0 the stern's ACK is lost.
    for k in 0..10u16 {
        let w = f64::from(k) * 0.1;
        o.drive(w, (1, 1), [1500 + k, 1500 + k, 1500 + k], false, &mut out);
        if k == 0 {
            o.on_ack(w + 0.001, no);
            o.on_ack(w + 0.001, ok);
        } else if !o.is_refused(Role::Rudder) {
            o.on_ack(w + 0.001, ok);
            o.on_ack(w + 0.001, no);
            o.on_ack(w + 0.001, ok);
        }
    }
    assert!(o.is_refused(Role::Rudder));
    assert!(!o.is_refused(Role::Stern) && !o.is_refused(Role::Prop));
}

#[test]
fn the_autopilots_own_words_refuse_at_once() {
    let mut o = Outputs::new(cfg());
    assert_eq!(
        channel_in_use("ServoRelayEvent: Channel 11 is already in use"),
        Some(11)
    );
    assert_eq!(channel_in_use("Channel 3 ok"), None);
    assert_eq!(
        o.on_autopilot_text("ServoRelayEvent: Channel 4 is already in use"),
        None
    );
    let r = o
        .on_autopilot_text("ServoRelayEvent: Channel 11 is already in use")
        .unwrap();
    assert_eq!((r.role, r.by), (Role::Prop, RefusedBy::Text));
    assert_eq!(
        o.on_autopilot_text("ServoRelayEvent: Channel 11 is already in use"),
        None
    );
}

#[test]
fn rc_override_sets_our_channels_and_leaves_the_rest() {
    let mut p = ParamStore::daemon();
    p.set(key::DH_OUT_MODE, 1.0).unwrap();
    p.set(key::DH_SRV_S_CH, 5.0).unwrap();
    p.set(key::DH_SRV_R_CH, 13.0).unwrap();
    p.set(key::DH_SRV_T_CH, 0.0).unwrap();
    let mut o = Outputs::new(OutputConfig::from_params(&p));
    let mut out = Vec::new();
    assert_eq!(o.drive(0.0, (1, 1), [1600, 1400, 1700], false, &mut out), 1);
    let MavMessage::RC_CHANNELS_OVERRIDE(rc) = &out[0] else {
        panic!()
    };
    assert_eq!((rc.chan5_raw, rc.chan13_raw), (1600, 1400));
    assert_eq!((rc.chan1_raw, rc.chan8_raw), (u16::MAX, u16::MAX));
    assert_eq!((rc.chan9_raw, rc.chan16_raw, rc.chan17_raw), (0, 0, 0));
    // Refreshed at every call, changed or not (the override lapses in vehicle time).
    assert_eq!(
        o.drive(0.01, (1, 1), [1600, 1400, 1700], false, &mut out),
        1
    );
    assert_eq!(
        o.drive(0.02, (1, 1), [1601, 1400, 1700], false, &mut out),
        1
    );
}

#[test]
fn the_script_gets_one_message_per_tick_with_pwm_and_outputs() {
    let mut p = ParamStore::daemon();
    p.set(key::DH_OUT_MODE, 2.0).unwrap();
    p.set(key::DH_SRV_R_CH, 0.0).unwrap();
    let mut o = Outputs::new(OutputConfig::from_params(&p));
    let mut out = Vec::new();
    for (i, wall) in [0.0, 0.02, 0.04].into_iter().enumerate() {
        assert_eq!(
            o.drive(wall, (1, 1), [1650, 1500, 1600], false, &mut out),
            1
        );
        assert_eq!(out.len(), i + 1, "every call, changed or not");
    }
    let MavMessage::SET_ACTUATOR_CONTROL_TARGET(a) = &out[0] else {
        panic!("{:?}", out[0])
    };
    assert_eq!(
        (a.group_mlx, a.target_system, a.target_component),
        (SCRIPT_GROUP, 1, 1)
    );
    assert_eq!(a.controls[..6], [1650.0, 1500.0, 1600.0, 9.0, 0.0, 11.0]);
    assert!(a.controls[6].is_nan() && a.controls[7].is_nan());
    assert_eq!(o.in_flight(), 0, "no ACK is awaited");
    assert!(o.needs_neutral());
    // Back to DO_SET_SERVO: the script is told neutral first.
    out.clear();
    let servo = OutputConfig::from_params(&ParamStore::daemon());
    o.set_config(servo, 0.06, (1, 1), &mut out);
    let MavMessage::SET_ACTUATOR_CONTROL_TARGET(a) = &out[0] else {
        panic!("{:?}", out[0])
    };
    assert_eq!(a.controls[..3], [1500.0, 1500.0, 1500.0]);
}

#[test]
fn a_moved_channel_is_neutralised_on_its_old_number() {
    let mut o = Outputs::new(cfg());
    let mut out = Vec::new();
    o.drive(0.0, (1, 1), [1700, 1500, 1600], false, &mut out);
    out.clear();
    let mut p = ParamStore::daemon();
    p.set(key::DH_SRV_S_CH, 12.0).unwrap();
    o.set_config(OutputConfig::from_params(&p), 0.1, (1, 1), &mut out);
    assert_eq!(out.len(), 1);
    assert_eq!(servo_of(&out[0]), (9, 1500));
    out.clear();
    o.drive(0.12, (1, 1), [1700, 1500, 1600], false, &mut out);
    assert_eq!(servo_of(&out[0]), (12, 1700));
}
