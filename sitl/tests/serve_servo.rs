//! Driving the fins the two ways a companion can on ArduSub: MAV_CMD_DO_SET_SERVO on a free
//! output (accepted, shown in SERVO_OUTPUT_RAW's servo9..16, the fin moves, it holds armed or
//! not; refused on a thruster output with ArduPilot's STATUSTEXT), and RC_CHANNELS_OVERRIDE
//! through an RCINn output (heard only from the GCS sysid, lapsing after RC_OVERRIDE_TIME);
//! and the one message per tick of DH_OUT_MODE 2, taken as depthhold-watchdog.lua takes it on
//! ArduSub (overrides that lapse to SERVOn_TRIM).

use crate::serve_support::{Client, servo_outputs, sitl_at};
use depthhold::link::dialect::{MavCmd, MavMessage, MavResult, RC_CHANNELS_OVERRIDE_DATA};
use depthhold::link::messages::field_text;

const SERVO_OUTPUT_RAW: u32 = 36;

#[test]
fn the_scripts_message_drives_the_outputs_until_it_lapses_to_trim() {
    use depthhold::daemon::outputs::SCRIPT_GROUP;
    use depthhold::link::dialect::SET_ACTUATOR_CONTROL_TARGET_DATA;
    let sitl = sitl_at(5.0, 20.0);
    let mut companion = Client::new(sitl.local_addr(), 1, 192);
    companion.heartbeat();
    let mut gcs = Client::gcs(sitl.local_addr());
    assert_eq!(
        gcs.set_interval(SERVO_OUTPUT_RAW, 20_000.0),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let target = |group_mlx| {
        MavMessage::SET_ACTUATOR_CONTROL_TARGET(SET_ACTUATOR_CONTROL_TARGET_DATA {
            time_usec: 0,
            controls: [1700.0, 1450.0, 1600.0, 9.0, 10.0, 11.0, f32::NAN, f32::NAN],
            group_mlx,
            target_system: 1,
            target_component: 1,
        })
    };
    // Another group is somebody else's normalised controls: ignored.
    companion.send(&target(0));
    companion.sync();
    gcs.drain();
    assert_eq!(&outputs(&mut gcs)[8..11], &[0, 0, 0]);
    companion.send(&target(SCRIPT_GROUP));
    companion.sync();
    gcs.drain();
    assert_eq!(&outputs(&mut gcs)[8..11], &[1700, 1450, 1600]);
    // A NaN or an impossible pulse moves nothing: the last good command stands.
    companion.send(&MavMessage::SET_ACTUATOR_CONTROL_TARGET(
        SET_ACTUATOR_CONTROL_TARGET_DATA {
            time_usec: 0,
            controls: [f32::NAN, 5000.0, -1.0, 9.0, 10.0, 11.0, 0.0, 0.0],
            group_mlx: SCRIPT_GROUP,
            target_system: 1,
            target_component: 1,
        },
    ));
    companion.sync();
    gcs.drain();
    assert_eq!(&outputs(&mut gcs)[8..11], &[1700, 1450, 1600]);
    // Silence: 1.5 s of vehicle time later the outputs are at SERVOn_TRIM.
    let t = gcs.vehicle_ms();
    gcs.wait_vehicle_ms(t + 1_200);
    assert_eq!(outputs(&mut gcs)[8], 1700, "still held");
    gcs.wait_vehicle_ms(t + 1_700);
    gcs.drain();
    assert_eq!(&outputs(&mut gcs)[8..11], &[1500, 1500, 1500]);
}

fn set_servo(c: &mut Client, channel: u16, pwm: u16) -> MavResult {
    c.command(
        MavCmd::MAV_CMD_DO_SET_SERVO,
        [f32::from(channel), f32::from(pwm), 0.0, 0.0, 0.0, 0.0, 0.0],
    )
}

/// The next SERVO_OUTPUT_RAW's outputs.
fn outputs(c: &mut Client) -> [u16; 16] {
    c.wait_for("SERVO_OUTPUT_RAW", |d| match &d.msg {
        MavMessage::SERVO_OUTPUT_RAW(s) => Some(servo_outputs(s)),
        _ => None,
    })
}

#[test]
fn do_set_servo_moves_the_stern_plane_and_holds() {
    let sitl = sitl_at(5.0, 20.0);
    let mut gcs = Client::gcs(sitl.local_addr());
    assert_eq!(
        gcs.set_interval(SERVO_OUTPUT_RAW, 50_000.0),
        MavResult::MAV_RESULT_ACCEPTED
    );
    let before = outputs(&mut gcs);
    assert_eq!(&before[..8], &[1500; 8], "thrusters at neutral");
    assert_eq!(before[8], 0, "a free output has no pulse until commanded");

    // Stern plane (output 9) to 1700 µs: half of +15°, nose down. Disarmed: it still moves.
    assert_eq!(set_servo(&mut gcs, 9, 1700), MavResult::MAV_RESULT_ACCEPTED);
    gcs.drain();
    assert_eq!(outputs(&mut gcs)[8], 1700);
    let t = gcs.vehicle_ms();
    gcs.wait_vehicle_ms(t + 2_000);
    let fin = sitl.true_state().plant.stern_rad;
    assert!(
        (fin - 7.5f64.to_radians()).abs() < 1e-3,
        "stern plane {fin} rad"
    );

    // It holds: no timeout, across arming.
    gcs.command(
        MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
        [1.0, 0., 0., 0., 0., 0., 0.],
    );
    let t = gcs.vehicle_ms();
    gcs.wait_vehicle_ms(t + 10_000);
    assert_eq!(outputs(&mut gcs)[8], 1700);
    assert_eq!(sitl.true_state().servo_pwm[8], 1700);

    // A raw value beyond 1900 is shown raw; the fin stops at full travel.
    assert_eq!(set_servo(&mut gcs, 9, 1950), MavResult::MAV_RESULT_ACCEPTED);
    let t = gcs.vehicle_ms();
    gcs.wait_vehicle_ms(t + 2_000);
    assert!((sitl.true_state().plant.stern_rad - 15f64.to_radians()).abs() < 1e-3);
    assert_eq!(outputs(&mut gcs)[8], 1950);
}

#[test]
fn do_set_servo_is_refused_on_a_thruster_and_on_no_output() {
    let sitl = sitl_at(5.0, 20.0);
    let mut gcs = Client::gcs(sitl.local_addr());
    // ArduPilot's text comes first, then the ack.
    gcs.send(&depthhold::link::messages::command_long(
        1,
        1,
        MavCmd::MAV_CMD_DO_SET_SERVO,
        [3.0, 1800.0, 0., 0., 0., 0., 0.],
    ));
    let text = gcs.wait_for("STATUSTEXT", |d| match &d.msg {
        MavMessage::STATUSTEXT(s) => Some(field_text(&s.text).into_owned()),
        _ => None,
    });
    let ack = gcs.wait_for("COMMAND_ACK", |d| match &d.msg {
        MavMessage::COMMAND_ACK(a) if a.command == MavCmd::MAV_CMD_DO_SET_SERVO => Some(a.result),
        _ => None,
    });
    assert_eq!(ack, MavResult::MAV_RESULT_FAILED);
    assert_eq!(text, "ServoRelayEvent: Channel 3 is already in use");
    assert_eq!(
        outputs(&mut gcs)[2],
        1500,
        "the thruster output is untouched"
    );
    assert_eq!(set_servo(&mut gcs, 0, 1500), MavResult::MAV_RESULT_FAILED);
    assert_eq!(set_servo(&mut gcs, 17, 1500), MavResult::MAV_RESULT_FAILED);
    // Give output 10 a function (Lights1): refused there too; back to 0: accepted.
    assert_eq!(gcs.param_set("SERVO10_FUNCTION", 181.0), 181.0);
    assert_eq!(set_servo(&mut gcs, 10, 1600), MavResult::MAV_RESULT_FAILED);
    assert_eq!(gcs.param_set("SERVO10_FUNCTION", 0.0), 0.0);
    assert_eq!(
        set_servo(&mut gcs, 10, 1600),
        MavResult::MAV_RESULT_ACCEPTED
    );
}

fn override_ch12(c: &mut Client, pwm: u16) {
    c.send(&MavMessage::RC_CHANNELS_OVERRIDE(
        RC_CHANNELS_OVERRIDE_DATA {
            chan1_raw: u16::MAX,
            chan2_raw: u16::MAX,
            chan3_raw: u16::MAX,
            chan4_raw: u16::MAX,
            chan5_raw: u16::MAX,
            chan6_raw: u16::MAX,
            chan7_raw: u16::MAX,
            chan8_raw: u16::MAX,
            target_system: 1,
            target_component: 1,
            chan12_raw: pwm,
            ..RC_CHANNELS_OVERRIDE_DATA::DEFAULT
        },
    ));
}

#[test]
fn rc_override_drives_an_rcin_output_only_from_the_gcs_and_lapses() {
    let sitl = sitl_at(5.0, 20.0);
    let mut gcs = Client::gcs(sitl.local_addr());
    let mut companion = Client::new(sitl.local_addr(), 1, 192);
    assert_eq!(
        gcs.set_interval(SERVO_OUTPUT_RAW, 50_000.0),
        MavResult::MAV_RESULT_ACCEPTED
    );
    // Output 9 follows RC input 12.
    assert_eq!(gcs.param_set("SERVO9_FUNCTION", 62.0), 62.0);

    // From sysid 1 (not MAV_GCS_SYSID): ignored.
    override_ch12(&mut companion, 1900);
    companion.sync();
    let t = gcs.vehicle_ms();
    gcs.wait_vehicle_ms(t + 500);
    gcs.drain();
    assert_eq!(outputs(&mut gcs)[8], 0);
    assert_eq!(sitl.true_state().plant.stern_rad, 0.0);

    // From 255: followed, and the fin moves (1300 µs: half travel the other way).
    override_ch12(&mut gcs, 1300);
    gcs.sync();
    let t0 = gcs.vehicle_ms();
    gcs.drain();
    assert_eq!(outputs(&mut gcs)[8], 1300);
    gcs.wait_vehicle_ms(t0 + 1_500);
    let fin = sitl.true_state().plant.stern_rad;
    assert!((fin + 7.5f64.to_radians()).abs() < 1e-3, "{fin}");

    // Not refreshed: it lapses RC_OVERRIDE_TIME (3 s) after it was set, to no pulse.
    let lapsed_ms = gcs.wait_for("the output to fall back", |d| match &d.msg {
        MavMessage::SERVO_OUTPUT_RAW(s) if s.servo9_raw == 0 => Some(s.time_usec / 1000),
        _ => None,
    });
    let held_for = lapsed_ms.saturating_sub(t0);
    assert!(
        (2_800..=3_200).contains(&held_for),
        "lapsed after {held_for} ms"
    );
    let t = gcs.vehicle_ms();
    gcs.wait_vehicle_ms(t + 1_500);
    assert!(
        sitl.true_state().plant.stern_rad.abs() < 1e-3,
        "neutral after the lapse"
    );

    // Refreshed faster than the timeout it stays; 65534 on channel 12 releases it at once.
    for _ in 0..8 {
        override_ch12(&mut gcs, 1600);
        let t = gcs.vehicle_ms();
        gcs.wait_vehicle_ms(t + 1_000);
    }
    gcs.drain();
    assert_eq!(outputs(&mut gcs)[8], 1600);
    override_ch12(&mut gcs, 0xFFFE);
    gcs.wait_for("release", |d| match &d.msg {
        MavMessage::SERVO_OUTPUT_RAW(s) if s.servo9_raw == 0 => Some(()),
        _ => None,
    });
}
