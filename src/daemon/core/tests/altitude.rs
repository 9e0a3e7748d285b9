//! Altitude hold and the depth-hold floor over the seafloor.

use super::*;

/// A downward DISTANCE_SENSOR reading (m) at the script's present time, as ArduSub sends it.
fn range(r: &mut Rig, m: f64) {
    r.msg(MavMessage::DISTANCE_SENSOR(apm::DISTANCE_SENSOR_DATA {
        time_boot_ms: r.ms,
        min_distance: 20,
        max_distance: 3000,
        current_distance: (m * 100.0).round().clamp(0.0, 3000.0) as u16,
        orientation: apm::MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_270,
        ..apm::DISTANCE_SENSOR_DATA::DEFAULT
    }));
}

/// The goal of a row is `kind` at `depth` (to a centimetre).
fn goal_is(row: &TickRow, kind: fn(f64) -> AltitudeGoal, depth: f64) -> bool {
    match (row.altitude, kind(0.0)) {
        (Some(AltitudeGoal::Track { depth: d }), AltitudeGoal::Track { .. })
        | (Some(AltitudeGoal::PullUp { depth: d }), AltitudeGoal::PullUp { .. }) => {
            (d - depth).abs() < 0.01
        }
        _ => false,
    }
}

fn track(depth: f64) -> AltitudeGoal {
    AltitudeGoal::Track { depth }
}

fn pull_up(depth: f64) -> AltitudeGoal {
    AltitudeGoal::PullUp { depth }
}

/// Whether DISTANCE_SENSOR (132) was asked for at the sensor's 10 Hz since the last look.
fn asked_for_ranges(r: &mut Rig) -> bool {
    r.take_sent().iter().any(|o| {
        matches!(&o.msg, MavMessage::COMMAND_LONG(c)
            if c.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL
                && c.param1 == 132.0 && c.param2 == 100_000.0)
    })
}

/// `n` ticks at depth `z`, level, a range every fifth (10 Hz) from `range_m` (`None`: none).
fn steps_ranged(r: &mut Rig, n: usize, z: f64, range_m: Option<f64>) {
    for k in 0..n {
        r.step(z, 0.0);
        if let (0, Some(m)) = (k % 5, range_m) {
            range(r, m);
        }
    }
}

/// Depth hold with DH_ALT_FLOOR 1: DISTANCE_SENSOR is asked for as in altitude hold, and a
/// seafloor 2 m under the vehicle asked for 15 m stops the reference 1.5 m over it, told once.
#[test]
fn depth_holds_floor_asks_for_ranges_and_tells_the_ground_station_once() {
    let mut r = Rig::new(&[
        ("DH_DEPTH", 15.0),
        ("DH_ALT_FLOOR", 1.0),
        ("DH_ALT_MIN", 1.5),
        ("DH_FS_TRACK", 0.0),
        ("DH_SPD_GATE", 0.0),
    ]);
    r.boot();
    r.steps(100, 10.0, 0.0);
    assert!(asked_for_ranges(&mut r), "DISTANCE_SENSOR at 10 Hz");
    r.heartbeat(true);
    steps_ranged(&mut r, 1500, 10.0, Some(2.0));
    assert_eq!(r.core.state(), State::Engaged);
    let told: Vec<String> = r
        .texts()
        .into_iter()
        .filter(|t| t.contains("DH_ALT_FLOOR"))
        .collect();
    assert_eq!(told.len(), 1, "{told:?}");
    assert!(
        told[0].contains("10.5 m") && told[0].contains("15.0 m"),
        "{told:?}"
    );
}

#[test]
fn altitude_hold_chases_the_seafloor_ignores_a_run_of_long_readings_and_fails_safe_without_range() {
    let mut r = Rig::new(&[
        ("DH_MODE", 1.0),
        ("DH_ALT", 5.0),
        ("DH_ALT_MIN", 1.5),
        ("DH_FS_TRACK", 0.0),
        ("DH_ALT_TAU", 0.5),
        // The script's vehicle does not speed up: no speed gate.
        ("DH_SPD_GATE", 0.0),
    ]);
    r.boot();
    // Disarmed at 10 m until the depth has settled there, then the sonar streaming.
    r.steps(100, 10.0, 0.0);
    steps_ranged(&mut r, 50, 10.0, Some(10.0));
    r.msg(messages::command_ack(
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        MavResult::MAV_RESULT_ACCEPTED,
    ));
    // DISTANCE_SENSOR is asked for at the sensor's 10 Hz, not the control rate.
    assert!(asked_for_ranges(&mut r), "DISTANCE_SENSOR at 10 Hz");
    r.heartbeat(true);
    // 10 m deep over a seafloor at 20 m: the reference heads for 15 m.
    steps_ranged(&mut r, 100, 10.0, Some(10.0));
    assert_eq!(r.core.state(), State::Engaged);
    let last = *r.rows.last().unwrap();
    assert!(goal_is(&last, track, 15.0), "{:?}", last.altitude);
    assert!((last.seafloor - 20.0).abs() < 0.01, "{}", last.seafloor);
    assert!(
        last.z_d > 10.0 && last.z_d_dot > 0.0,
        "{} {}",
        last.z_d,
        last.z_d_dot
    );
    // Two seconds of readings 15 m long (a multipath run, shorter than DH_ALT_CONFIRM): the
    // seafloor estimate does not move and the goal stays.
    steps_ranged(&mut r, 100, 10.0, Some(25.0));
    let last = *r.rows.last().unwrap();
    assert!(goal_is(&last, track, 15.0), "{:?}", last.altitude);
    // Below DH_ALT_MIN (two readings at 1 m): pull up to 1.5 m over that bottom.
    steps_ranged(&mut r, 10, 10.0, Some(1.0));
    let last = *r.rows.last().unwrap();
    assert!(goal_is(&last, pull_up, 9.5), "{:?}", last.altitude);
    // The range stops: the hold keeps its last goal for DH_FS_TIMEOUT, then fails safe,
    // fins neutral, saying why.
    steps_ranged(&mut r, 40, 10.0, None);
    assert_eq!(r.core.state(), State::Failsafe(Failsafe::RangeLost));
    assert!(
        r.texts()
            .iter()
            .any(|t| t.contains("FAILSAFE: no range for 0.5 s")),
        "{:?}",
        r.texts()
    );
    // Until then it kept a goal (the last readings' own); the failsafe's rows say lost.
    let pulled = r
        .rows
        .iter()
        .rposition(|row| goal_is(row, pull_up, 9.5))
        .unwrap();
    let failsafe = pulled
        + r.rows[pulled..]
            .iter()
            .position(|row| row.state == State::Failsafe(Failsafe::RangeLost))
            .unwrap();
    assert!(
        r.rows[failsafe - 20..failsafe].iter().all(
            |row| row.state == State::Engaged && row.altitude.and_then(|g| g.depth()).is_some()
        )
    );
    assert_eq!(r.rows[failsafe].altitude, Some(AltitudeGoal::Lost));
    // Ranges again: it recovers after DH_FS_RECOVER, restarting at the measured depth.
    steps_ranged(&mut r, 200, 10.0, Some(10.0));
    assert_eq!(r.core.state(), State::Engaged);
    let back = r
        .rows
        .iter()
        .rev()
        .take_while(|row| row.state == State::Engaged)
        .last()
        .copied()
        .unwrap();
    assert!((back.z_d - 10.0).abs() < 0.01, "restarts at {}", back.z_d);
}

#[test]
fn rearming_in_altitude_mode_starts_at_the_present_depth_with_a_fresh_range() {
    let mut r = Rig::new(&[("DH_MODE", 1.0), ("DH_FS_TRACK", 0.0)]);
    r.boot();
    r.steps(100, 10.0, 0.0);
    r.heartbeat(true);
    steps_ranged(&mut r, 100, 10.0, Some(10.0));
    assert_eq!(r.core.state(), State::Engaged);
    // Disarmed for a minute while the vehicle drifts up to 4 m with no range; re-armed there
    // over a bottom now 6 m below it: the hold starts at 4 m and chases 5 m, not the 15 m of
    // the seafloor it saw before.
    r.heartbeat(false);
    steps_ranged(&mut r, 3000, 4.0, None);
    assert_eq!(r.core.state(), State::Idle);
    // The sonar sees the bottom again before the arming, as it streams while disarmed.
    steps_ranged(&mut r, 10, 4.0, Some(6.0));
    r.heartbeat(true);
    steps_ranged(&mut r, 50, 4.0, Some(6.0));
    let rows: Vec<_> = r.rows.iter().rev().take(45).collect();
    assert!(rows.iter().all(|row| row.state == State::Engaged));
    assert!(
        rows.iter().all(|row| row.z_d < 4.3),
        "{:?}",
        rows.iter().map(|row| row.z_d).collect::<Vec<_>>()
    );
    assert!(goal_is(rows[0], track, 5.0), "{:?}", rows[0].altitude);
}
