//! Engaging and disengaging, set-points, gain and speed changes, shutdown.

use super::*;
use crate::params::key;

#[test]
fn idle_sends_no_commands_and_engaging_drives_every_tick() {
    let mut r = Rig::new(&[("DH_ENABLE", 0.0), ("DH_DEPTH", 5.0)]);
    r.boot();
    r.heartbeat(true);
    r.steps(100, 5.0, 0.0);
    assert!(
        servos(&r.take_sent()).is_empty(),
        "DH_ENABLE = 0: no commands at all"
    );
    assert_eq!(r.core.state(), State::Idle);
    r.set_param("DH_ENABLE", 1.0);
    r.step(5.0, 0.0);
    assert_eq!(r.core.state(), State::Engaged);
    assert!(r.texts().iter().any(|t| t.starts_with("ENGAGED")));
    assert!(
        statustexts(&r.sent)
            .iter()
            .any(|t| t.starts_with("DH: ENGAGED"))
    );
    assert_eq!(r.states.last(), Some(&1.0));
    r.take_sent();
    // Holding 5 m, the vehicle pitching a little: the stern plane works both ways.
    r.rows.clear();
    for k in 0..100 {
        let phase = f64::from(k) * 0.05;
        r.step(5.0 + 0.02 * phase.sin(), 0.01 * phase.cos());
    }
    let sent = r.take_sent();
    let stern: Vec<u16> = servos(&sent)
        .iter()
        .filter(|(c, _)| *c == 9)
        .map(|(_, p)| *p)
        .collect();
    // Every tick whose stern PWM changed sent it.
    let changes = r
        .rows
        .windows(2)
        .filter(|w| w[0].pwm[0] != w[1].pwm[0])
        .count();
    assert!(changes > 20, "{changes} changes");
    assert!(
        stern.len() >= changes,
        "{} commands for {changes} changes",
        stern.len()
    );
    assert!(
        stern.len() <= changes + 3,
        "and little more: {}",
        stern.len()
    );
    assert!(stern.iter().any(|&p| p > 1500) && stern.iter().any(|&p| p < 1500));
    let prop = last_pwm(&sent, 11).unwrap();
    assert!(prop > 1500, "propeller on: {prop}");
    assert!(sent.iter().filter(|o| o.from_tick).count() >= stern.len());
}

#[test]
fn disarming_sends_neutral_a_few_times_then_nothing() {
    let mut r = Rig::new(&[]);
    r.boot();
    r.heartbeat(true);
    r.steps(100, 5.0, 0.0);
    r.take_sent();
    r.heartbeat(false);
    r.steps(100, 5.0, 0.0);
    let cmds = servos(&r.take_sent());
    assert_eq!(r.core.state(), State::Idle);
    assert_eq!(cmds.len(), 3 * usize::from(NEUTRAL_REPEATS));
    assert!(cmds.iter().all(|(_, p)| *p == 1500));
    r.steps(100, 5.0, 0.0);
    assert!(servos(&r.take_sent()).is_empty());
}

#[test]
fn set_points_become_dh_depth_and_too_deep_is_refused() {
    let mut r = Rig::new(&[("DH_DEPTH_MAX", 30.0)]);
    r.boot();
    let local = |z: f32, tc: u8| {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(apm::SET_POSITION_TARGET_LOCAL_NED_DATA {
            z,
            target_system: 1,
            target_component: tc,
            coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
            type_mask: PositionTargetTypemask::empty(),
            ..apm::SET_POSITION_TARGET_LOCAL_NED_DATA::DEFAULT
        })
    };
    r.msg_from(messages::header(255, 190), local(20.0, DAEMON_COMPID));
    assert_eq!(r.depth_cmds, vec![20.0]);
    r.step(0.0, 0.0);
    assert_eq!(
        r.core.params().get(key::DH_DEPTH),
        20.0,
        "applied at the next tick"
    );
    r.msg_from(messages::header(255, 190), local(40.0, DAEMON_COMPID));
    assert_eq!(r.depth_cmds, vec![20.0]);
    assert!(statustexts(&r.sent).iter().any(|t| t.contains("refused")));
    r.msg_from(messages::header(255, 190), local(15.0, 1));
    assert_eq!(r.depth_cmds, vec![20.0], "aimed at the autopilot, not us");
}

#[test]
fn shutdown_neutralises_only_what_was_commanded() {
    let mut r = Rig::new(&[]);
    r.boot();
    let mut out = Out::default();
    assert!(!r.core.shutdown(r.wall, &mut out), "nothing commanded yet");
    r.heartbeat(true);
    r.steps(50, 5.0, 0.0);
    assert!(r.core.shutdown(r.wall, &mut out));
    let cmds = servos(&out.send);
    assert_eq!(cmds, vec![(9, 1500), (10, 1500), (11, 1500)]);
}

#[test]
fn a_gain_change_is_applied_at_the_next_tick() {
    let mut r = Rig::new(&[]);
    r.boot();
    r.heartbeat(true);
    r.steps(100, 5.0, 0.02);
    let before = r.rows.last().unwrap().stern;
    let k3 = r.core.params().get(key::DH_K3);
    r.set_param("DH_K3", 80.0);
    assert_eq!(
        r.core.params().get(key::DH_K3),
        k3,
        "queued, not yet applied"
    );
    r.step(5.0, 0.02);
    assert_eq!(r.core.params().get(key::DH_K3), 80.0);
    let after = r.rows.last().unwrap().stern;
    assert!(after.is_finite() && before.is_finite());
    assert_eq!(r.core.state(), State::Engaged);
}

/// DH_U0 set alone to 0.9 m/s in flight: taken (Lemma 1's limits follow it), and the operator
/// is told once that the reference now dives slower than DH_DZ_MAX, with the numbers, and the
/// rate in force comes as DH_DZEFF; back at 1.54 m/s, told that DH_DZ_MAX is in force again.
#[test]
fn a_slower_speed_lowers_the_dive_rate_in_force_and_says_so_once() {
    let mut r = Rig::new(&[]);
    r.boot();
    r.heartbeat(true);
    r.steps(50, 5.0, 0.0);
    r.take_sent();
    let dzeff = |sent: &[Outgoing]| -> Vec<f32> {
        sent.iter()
            .filter_map(|o| match &o.msg {
                MavMessage::NAMED_VALUE_FLOAT(v) if field_text(&v.name) == "DH_DZEFF" => {
                    Some(v.value)
                }
                _ => None,
            })
            .collect()
    };
    r.set_param("DH_U0", 0.9);
    r.steps(5, 5.0, 0.0);
    r.set_param("DH_K1", 0.5); // another change: nothing more said
    r.steps(5, 5.0, 0.0);
    let sent = r.take_sent();
    let said: Vec<String> = r
        .texts()
        .into_iter()
        .filter(|t| t.contains("reference dives"))
        .collect();
    assert_eq!(said.len(), 1, "{said:?}");
    assert!(
        said[0].contains("at 0.9 m/s")
            && said[0].contains("0.218")
            && said[0].contains("DH_DZ_MAX 0.5"),
        "{said:?}"
    );
    assert_eq!(dzeff(&sent).len(), 1);
    assert!(
        (dzeff(&sent)[0] - 0.218).abs() < 0.001,
        "{:?}",
        dzeff(&sent)
    );
    assert_eq!(r.core.state(), State::Engaged);
    r.set_param("DH_U0", 1.54);
    r.steps(5, 5.0, 0.0);
    let sent = r.take_sent();
    assert!(
        r.texts()
            .iter()
            .any(|t| t.contains("at DH_DZ_MAX 0.5 m/s again"))
    );
    assert_eq!(dzeff(&sent), vec![0.5]);
}

/// Started with DH_U0 0.9 in its parameter file, the daemon says at its first tick that the
/// reference dives slower than DH_DZ_MAX, once.
#[test]
fn a_slow_speed_in_the_parameter_file_is_said_at_the_first_tick() {
    let mut r = Rig::new(&[("DH_U0", 0.9)]);
    r.boot();
    r.heartbeat(true);
    r.steps(50, 5.0, 0.0);
    let said: Vec<String> = r
        .texts()
        .into_iter()
        .filter(|t| t.contains("reference dives at most"))
        .collect();
    assert_eq!(said.len(), 1, "{said:?}");
    assert!(
        said[0].contains("at 0.9 m/s") && said[0].contains("0.218"),
        "{said:?}"
    );
}
