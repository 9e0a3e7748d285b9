//! The loop delay measured with TIMESYNC, and the identification manoeuvre.

use super::*;

/// The TIMESYNC requests the daemon sent: (ts1, target system, target component).
fn timesync_requests(sent: &[Outgoing]) -> Vec<(i64, u8, u8)> {
    sent.iter()
        .filter_map(|o| match &o.msg {
            MavMessage::TIMESYNC(t) if t.tc1 == 0 => {
                Some((t.ts1, t.target_system, t.target_component))
            }
            _ => None,
        })
        .collect()
}

#[test]
fn a_measured_loop_delay_is_asked_with_timesync_and_predicted_over() {
    let mut r = Rig::new(&[]);
    r.boot();
    r.heartbeat(true);
    r.steps(50, 10.0, 0.0);
    assert!(
        timesync_requests(&r.take_sent()).is_empty(),
        "DH_LAG_S 0: no TIMESYNC"
    );

    r.set_param("DH_LAG_S", -1.0);
    let mut request = None;
    for _ in 0..50 {
        r.step(10.0, 0.0);
        if let Some(&q) = timesync_requests(&r.take_sent()).first() {
            request = Some((q, r.ms));
            break;
        }
    }
    let ((ts1, sys, comp), sample_ms) = request.expect("a TIMESYNC request with the commands");
    assert_eq!((sys, comp), (1, 1), "addressed to the autopilot");
    let reply = |tc1_ms: u32, ts1| {
        MavMessage::TIMESYNC(apm::TIMESYNC_DATA {
            tc1: i64::from(tc1_ms) * 1_000_000,
            ts1,
            target_system: 1,
            target_component: DAEMON_COMPID,
        })
    };
    // Another system's answer, or one to another request, is not ours.
    r.msg_from(messages::header(7, 1), reply(sample_ms + 180, ts1));
    r.msg(reply(sample_ms + 180, ts1 + 1));
    assert_eq!(r.core.pilot().lead(), 0.0);
    // The autopilot read it 180 ms after the sample its tick ran on.
    r.msg(reply(sample_ms + 180, ts1));
    assert!(
        (r.core.pilot().lead() - 0.18).abs() < 1e-9,
        "{}",
        r.core.pilot().lead()
    );
    assert!(
        r.texts().iter().any(|t| t.contains("loop delay 180 ms")),
        "{:?}",
        r.texts()
    );
    // Still holding with the predictor on.
    r.steps(50, 10.0, 0.0);
    assert_eq!(r.core.state(), State::Engaged);
    // A fixed DH_LAG_S wins over the measurement.
    r.set_param("DH_LAG_S", 0.05);
    r.step(10.0, 0.0);
    assert!((r.core.pilot().lead() - 0.05).abs() < 1e-6);
}

#[test]
fn the_identification_manoeuvre_is_refused_shallow_and_aborted_by_a_failsafe() {
    // At 2 m (DH_IDENT_BAND 3 would reach the surface): refused, the reason said, DH_IDENT
    // back to 0, nothing else changes.
    let mut r = Rig::new(&[("DH_FS_FIN_S", 0.0)]);
    r.boot();
    r.heartbeat(true);
    r.steps(100, 2.0, 0.0);
    assert_eq!(r.core.state(), State::Engaged);
    r.set_param("DH_IDENT", 1.0);
    r.steps(5, 2.0, 0.0);
    assert!(
        r.texts()
            .iter()
            .any(|t| t.contains("identification refused") && t.contains("needs at least 3.50 m")),
        "{:?}",
        r.texts()
    );
    assert_eq!(r.ident_cmds, vec![0.0]);
    assert!(r.rows.iter().all(|row| row.ident == 0));
    assert_eq!(r.core.state(), State::Engaged);

    // At 10 m it flies: the stern relay takes the plane (a full DH_IDENT_DS about trim) and
    // the rows say phase 1; stale telemetry latches the failsafe, which aborts it.
    let mut r = Rig::new(&[("DH_FS_FIN_S", 0.0), ("DH_FIN_MAX", 20.0)]);
    r.boot();
    r.heartbeat(true);
    r.steps(200, 10.0, 0.0);
    assert_eq!(r.core.state(), State::Engaged);
    r.set_param("DH_IDENT", 1.0);
    r.steps(50, 10.0, 0.0);
    assert!(
        r.texts()
            .iter()
            .any(|t| t.contains("identification: stern"))
    );
    let flying: Vec<_> = r.rows.iter().filter(|row| row.ident == 1).collect();
    assert!(flying.len() > 40, "{} rows in phase 1", flying.len());
    // The pitch stays level in this script, so the relay keeps driving nose up: F_s < 0,
    // so the stern plane is 10° below its trim.
    let last = flying.last().unwrap();
    assert!(
        last.stern < -9f64.to_radians(),
        "stern {}",
        last.stern.to_degrees()
    );
    assert!(r.ident_cmds.is_empty());
    r.silence(1.0);
    assert_eq!(r.core.state(), State::Failsafe(Failsafe::Stale));
    assert!(
        r.texts()
            .iter()
            .any(|t| t.contains("identification aborted")),
        "{:?}",
        r.texts()
    );
    assert_eq!(r.ident_cmds, vec![0.0]);
    assert!(!r.core.pilot().is_identifying());
}

#[test]
fn a_daemon_started_with_dh_ident_one_sets_it_back_to_zero_and_flies_nothing() {
    // The parameter file of a daemon stopped mid-manoeuvre.
    let mut r = Rig::new(&[("DH_IDENT", 1.0), ("DH_FS_FIN_S", 0.0)]);
    r.boot();
    r.heartbeat(true);
    r.steps(200, 10.0, 0.0);
    assert_eq!(r.ident_cmds, vec![0.0]);
    assert!(
        r.texts()
            .iter()
            .any(|t| t.contains("DH_IDENT was 1 at start")),
        "{:?}",
        r.texts()
    );
    assert!(r.rows.iter().all(|row| row.ident == 0));
    // Set again, it flies.
    r.set_param("DH_IDENT", 1.0);
    r.steps(10, 10.0, 0.0);
    assert!(r.rows.iter().rev().take(5).all(|row| row.ident == 1));
}
