//! Adoption of the autopilot, the telemetry asked and trimmed, heartbeats, reports and their
//! pacing, slow streams, a serial line's budget.

use super::*;

#[test]
fn adopts_the_autopilot_and_asks_for_telemetry_one_message_at_a_time() {
    let mut r = Rig::new(&[]);
    r.timers_until(0.0);
    let hb: Vec<_> = r
        .take_sent()
        .into_iter()
        .filter(|o| matches!(o.msg, MavMessage::HEARTBEAT(_)))
        .collect();
    assert_eq!(hb.len(), 1, "a heartbeat before any autopilot is heard");
    r.msg_from(
        messages::header(255, 190),
        messages::heartbeat(
            MavType::MAV_TYPE_GCS,
            MavAutopilot::MAV_AUTOPILOT_INVALID,
            MavModeFlag::empty(),
            0,
            MavState::MAV_STATE_ACTIVE,
        ),
    );
    assert!(r.take_sent().is_empty(), "a GCS is not adopted");
    r.heartbeat(false);
    assert_eq!(r.core.identity().sysid(), 1);
    let mut asked = Vec::new();
    for _ in 0..4 {
        let sent = r.take_sent();
        for o in &sent {
            if let MavMessage::COMMAND_LONG(c) = &o.msg {
                assert_eq!(c.command, MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL);
                asked.push((c.param1 as u32, c.param2));
            }
        }
        let commands = sent
            .iter()
            .filter(|o| matches!(o.msg, MavMessage::COMMAND_LONG(_)))
            .count();
        assert!(commands <= 1, "one request outstanding at a time");
        r.msg(messages::command_ack(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            MavResult::MAV_RESULT_ACCEPTED,
        ));
    }
    assert_eq!(asked, vec![(30, 20_000.0), (137, 20_000.0), (32, 20_000.0)]);
}

#[test]
fn dh_tlm_trim_stops_what_the_daemon_does_not_read_and_gives_it_back() {
    const SYS_STATUS: u32 = 1;
    const VIBRATION: u32 = 241;
    let dropped = |r: &mut Rig, h: MavHeader, id: u32| {
        r.core.on_dropped(r.wall, &h, id, false, &mut r.out);
        r.collect();
    };
    let ack = |r: &mut Rig| {
        r.msg(messages::command_ack(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            MavResult::MAV_RESULT_ACCEPTED,
        ));
    };
    // Off (the default): nothing is stopped.
    let mut r = Rig::new(&[]);
    r.boot();
    r.take_sent();
    dropped(&mut r, ap(), SYS_STATUS);
    assert!(intervals(&r.take_sent()).is_empty());

    let mut r = Rig::new(&[("DH_TLM_TRIM", 1.0)]);
    r.boot();
    r.take_sent();
    dropped(&mut r, ap(), SYS_STATUS);
    dropped(&mut r, ap(), SYS_STATUS);
    // Another sender's messages are not the autopilot's to stop.
    dropped(&mut r, messages::header(255, 190), VIBRATION);
    assert_eq!(intervals(&r.take_sent()), vec![(SYS_STATUS, -1.0)]);
    ack(&mut r);
    dropped(&mut r, ap(), VIBRATION);
    assert_eq!(intervals(&r.take_sent()), vec![(VIBRATION, -1.0)]);
    ack(&mut r);
    assert!(
        r.texts()
            .iter()
            .any(|t| t.contains("VIBRATION") && t.contains("stopped")),
        "{:?}",
        r.texts()
    );
    // The autopilot reboots: asked for its telemetry, and to stop the same again.
    r.heartbeat(false);
    r.silence(3.5);
    r.ms = 100;
    r.seq = 0;
    r.heartbeat(false);
    r.step(0.0, 0.0);
    let mut asked = intervals(&r.take_sent());
    for _ in 0..6 {
        ack(&mut r);
        asked.extend(intervals(&r.take_sent()));
    }
    assert_eq!(
        asked,
        vec![
            (30, 20_000.0),
            (137, 20_000.0),
            (32, 20_000.0),
            (SYS_STATUS, -1.0),
            (VIBRATION, -1.0)
        ]
    );
    // With signing on, an unsigned frame in the autopilot's name stops nothing; a signed one does.
    r.core.set_signing(true);
    dropped(&mut r, ap(), 30_000);
    assert!(
        intervals(&r.take_sent()).is_empty(),
        "unsigned, not the autopilot's"
    );
    r.core.on_dropped(r.wall, &ap(), 242, true, &mut r.out);
    r.collect();
    assert_eq!(intervals(&r.take_sent()), vec![(242, -1.0)]);
    r.core.set_signing(false);
    ack(&mut r);
    // Turned off: every stopped kind back at the autopilot's default rate.
    r.set_param("DH_TLM_TRIM", 0.0);
    r.step(0.0, 0.0);
    let mut asked = intervals(&r.take_sent());
    for _ in 0..2 {
        ack(&mut r);
        asked.extend(intervals(&r.take_sent()));
    }
    assert_eq!(asked, vec![(SYS_STATUS, 0.0), (VIBRATION, 0.0), (242, 0.0)]);
}

#[test]
fn heartbeat_at_one_hertz_reports_the_state() {
    let mut r = Rig::new(&[]);
    r.boot();
    r.heartbeat(true);
    r.steps(150, 5.0, 0.0);
    let status: Vec<MavState> = r
        .take_sent()
        .iter()
        .filter_map(|o| match &o.msg {
            MavMessage::HEARTBEAT(h) => {
                assert_eq!(h.mavtype, MavType::MAV_TYPE_ONBOARD_CONTROLLER);
                assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_INVALID);
                Some(h.system_status)
            }
            _ => None,
        })
        .collect();
    assert!(
        (3..=4).contains(&status.len()),
        "{} heartbeats in 3 s",
        status.len()
    );
    assert_eq!(*status.last().unwrap(), MavState::MAV_STATE_ACTIVE);
    r.silence(1.5);
    let last = r
        .take_sent()
        .iter()
        .rev()
        .find_map(|o| match &o.msg {
            MavMessage::HEARTBEAT(h) => Some(h.system_status),
            _ => None,
        })
        .unwrap();
    assert_eq!(
        last,
        MavState::MAV_STATE_CRITICAL,
        "stale telemetry is a failsafe"
    );
}

#[test]
fn named_values_at_ten_hertz_of_wall_time() {
    let mut r = Rig::new(&[]);
    r.boot();
    r.heartbeat(true);
    r.take_sent();
    r.steps(100, 5.0, 0.0);
    let names: Vec<String> = r
        .sent
        .iter()
        .filter_map(|o| match &o.msg {
            MavMessage::NAMED_VALUE_FLOAT(n) => Some(messages::field_text(&n.name).into_owned()),
            _ => None,
        })
        .collect();
    let zd = names.iter().filter(|n| *n == "DH_ZD").count();
    assert!((19..=21).contains(&zd), "{zd} DH_ZD in 2 s");
    for n in ["DH_ZERR", "DH_DS", "DH_THD", "DH_STATE"] {
        assert!(names.iter().any(|m| m == n), "{n}");
    }
}

#[test]
fn while_ticks_run_the_reports_go_with_them_and_the_timer_sleeps() {
    let mut r = Rig::new(&[]);
    r.boot();
    r.heartbeat(true);
    r.steps(100, 5.0, 0.0);
    // After each tick the timer's next duty is never the next report (they go with the
    // ticks): it is the HEARTBEAT, a time-out, ...
    for _ in 0..50 {
        r.step(5.0, 0.0);
        let next = r.core.next_timer(r.wall);
        assert!(
            next != r.core.next_nv || next == r.core.next_heartbeat,
            "the timer wakes for a report {:.3} s after a tick",
            next - r.wall
        );
    }
    // Without ticks the timer sends them (DH_STATE in failsafe, for the ground station).
    r.take_sent();
    r.silence(2.0);
    let states = r
        .sent
        .iter()
        .filter(|o| {
            matches!(&o.msg, MavMessage::NAMED_VALUE_FLOAT(n)
                if messages::field_text(&n.name) == "DH_STATE")
        })
        .count();
    assert!(
        states >= 10,
        "{states} DH_STATE reports in 2 s without ticks"
    );
}

#[test]
fn a_slow_stream_is_reported() {
    let mut r = Rig::new(&[]);
    r.boot();
    r.notices.clear();
    // ATTITUDE at 10 Hz only.
    for k in 0..70 {
        if k % 10 == 0 {
            r.heartbeat(false);
        }
        r.ms += 100;
        r.timers_until(r.wall + 0.1);
        let ms = r.ms;
        r.msg(MavMessage::ATTITUDE(apm::ATTITUDE_DATA {
            time_boot_ms: ms,
            ..apm::ATTITUDE_DATA::DEFAULT
        }));
    }
    let said = r
        .texts()
        .iter()
        .find_map(|t| {
            t.strip_prefix("ATTITUDE arrives at ")
                .and_then(|rest| rest.split(' ').next())
                .and_then(|hz| hz.parse::<f64>().ok())
        })
        .expect("a warning about ATTITUDE");
    assert!(said < 25.0, "{said} Hz");
}

/// On a serial line (`--connect serial:…:BAUD`) the traffic is fitted to the baud and said:
/// at 57 600 the default traffic fits as asked, LOCAL_POSITION_NED at 10 Hz and what the
/// daemon does not read stopped (DH_TLM_TRIM −1 is on for a serial port, a link of its own);
/// signed at 57 600 it does not, and the telemetry is asked at the rate that fits, told with
/// what to set. On a network link nothing changes.
#[test]
fn a_serial_line_gets_the_traffic_that_fits_and_is_told_so() {
    const SYS_STATUS: u32 = 1;
    let rig = |baud: Option<u32>, signed: bool| {
        // The scripted autopilot does not sign: its telemetry taken all the same.
        let mut r = Rig::new(&[("DH_OUT_MODE", 2.0), ("DH_SIGN_TLM", 1.0)]);
        r.core.set_line(baud);
        r.core.set_signing(signed);
        r.boot();
        let mut asked = intervals(&r.take_sent());
        for _ in 0..4 {
            r.msg(messages::command_ack(
                MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                MavResult::MAV_RESULT_ACCEPTED,
            ));
            asked.extend(intervals(&r.take_sent()));
        }
        (r, asked)
    };
    let (mut r, asked) = rig(Some(57_600), false);
    assert_eq!(
        asked,
        vec![(30, 20_000.0), (137, 20_000.0), (32, 100_000.0)]
    );
    let said = r.texts().join(" | ");
    assert!(
        said.contains("serial 57600 baud carries 5760 B/s each way"),
        "{said}"
    );
    assert!(!said.contains("once fitted"), "{said}");
    r.core
        .on_dropped(r.wall, &ap(), SYS_STATUS, false, &mut r.out);
    r.collect();
    assert_eq!(
        intervals(&r.take_sent()),
        vec![(SYS_STATUS, -1.0)],
        "trimmed"
    );

    let (r, asked) = rig(Some(57_600), true);
    let said = r.texts().join(" | ");
    let hz = 1e6 / f64::from(asked[0].1);
    assert!((30.0..50.0).contains(&hz), "{asked:?}");
    assert_eq!(asked[1].1, asked[0].1, "the depth at the same rate");
    assert!(
        said.contains("once fitted") && said.contains("not DH_RATE_HZ 50"),
        "{said}"
    );

    let (mut r, asked) = rig(None, false);
    assert_eq!(asked, vec![(30, 20_000.0), (137, 20_000.0), (32, 20_000.0)]);
    assert!(!r.texts().join(" ").contains("baud"));
    r.core
        .on_dropped(r.wall, &ap(), SYS_STATUS, false, &mut r.out);
    r.collect();
    assert!(intervals(&r.take_sent()).is_empty(), "not trimmed on UDP");
}
