//! Telemetry streams as a client measures them in vehicle time: ArduSub's default rates, a
//! rate set with MAV_CMD_SET_MESSAGE_INTERVAL, stopped with −1 and restored with 0, groups via
//! REQUEST_DATA_STREAM, the depth messages before ATTITUDE in one instant, and depth that
//! agrees with the truth.

// REQUEST_DATA_STREAM is deprecated in MAVLink and still served by ArduSub.
#![allow(deprecated)]

use crate::serve_support::{Client, sitl_at};
use depthhold::link::dialect::{MavDataStream, MavMessage, MavResult, REQUEST_DATA_STREAM_DATA};
use std::collections::BTreeMap;

const ATTITUDE: u32 = 30;
const SCALED_PRESSURE2: u32 = 137;
const GLOBAL_POSITION_INT: u32 = 33;

/// Count each message id over `window_ms` of vehicle time (from ATTITUDE's clock), starting
/// at the ATTITUDE after the next: the very first one goes out at the first physics step, off
/// the streams' grid (a window from it would take in one grid point too many).
fn count_over(c: &mut Client, window_ms: u32) -> BTreeMap<u32, usize> {
    c.vehicle_ms();
    let start = c.vehicle_ms();
    let mut counts = BTreeMap::new();
    let mut now = start;
    while now < start + window_ms {
        let d = c.next(crate::serve_support::LIMIT).expect("telemetry");
        if d.header.component_id != 1 {
            continue;
        }
        if let MavMessage::ATTITUDE(a) = &d.msg {
            now = a.time_boot_ms;
            if now >= start + window_ms {
                break;
            }
        }
        *counts
            .entry(mavlink::Message::message_id(&d.msg))
            .or_default() += 1;
    }
    counts
}

#[test]
fn default_rates_are_ardusubs() {
    let sitl = sitl_at(3.0, 20.0);
    let mut gcs = Client::gcs(sitl.local_addr());
    let n = count_over(&mut gcs, 10_000);
    let rate = |id: u32| n.get(&id).copied().unwrap_or(0) as f64 / 10.0;
    let expect = [
        (0, 1.0),   // HEARTBEAT
        (1, 2.0),   // SYS_STATUS (EXT_STAT)
        (2, 3.0),   // SYSTEM_TIME (EXTRA3)
        (29, 2.0),  // SCALED_PRESSURE (RAW_SENS)
        (137, 2.0), // SCALED_PRESSURE2 (RAW_SENS)
        (33, 3.0),  // GLOBAL_POSITION_INT (POSITION)
        (32, 3.0),  // LOCAL_POSITION_NED (POSITION)
        (30, 10.0), // ATTITUDE (EXTRA1)
        (74, 10.0), // VFR_HUD (EXTRA2)
        (36, 2.0),  // SERVO_OUTPUT_RAW (RC_CHAN)
        (65, 2.0),  // RC_CHANNELS (RC_CHAN)
    ];
    for (id, hz) in expect {
        assert!(
            (rate(id) - hz).abs() <= 0.15,
            "message {id}: {} Hz, expected {hz}",
            rate(id)
        );
    }
}

#[test]
fn set_message_interval_changes_the_measured_rate() {
    let sitl = sitl_at(3.0, 20.0);
    let mut gcs = Client::gcs(sitl.local_addr());
    assert_eq!(
        gcs.set_interval(ATTITUDE, 20_000.0),
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        gcs.set_interval(SCALED_PRESSURE2, 40_000.0),
        MavResult::MAV_RESULT_ACCEPTED
    );
    gcs.vehicle_ms();
    let n = count_over(&mut gcs, 5_000);
    assert!(
        (249..=251).contains(&n[&ATTITUDE]),
        "ATTITUDE {:?} in 5 s at 50 Hz",
        n[&ATTITUDE]
    );
    assert!(
        (124..=126).contains(&n[&SCALED_PRESSURE2]),
        "SCALED_PRESSURE2 {} in 5 s at 25 Hz",
        n[&SCALED_PRESSURE2]
    );
    // −1 stops it, 0 restores the default (2 Hz); an id the vehicle does not stream fails.
    assert_eq!(
        gcs.set_interval(SCALED_PRESSURE2, -1.0),
        MavResult::MAV_RESULT_ACCEPTED
    );
    gcs.vehicle_ms();
    let n = count_over(&mut gcs, 2_000);
    assert_eq!(n.get(&SCALED_PRESSURE2), None);
    assert_eq!(
        gcs.set_interval(SCALED_PRESSURE2, 0.0),
        MavResult::MAV_RESULT_ACCEPTED
    );
    gcs.vehicle_ms();
    let n = count_over(&mut gcs, 4_000);
    assert!(
        (7..=9).contains(&n[&SCALED_PRESSURE2]),
        "{:?}",
        n.get(&SCALED_PRESSURE2)
    );
    assert_eq!(gcs.set_interval(245, 1000.0), MavResult::MAV_RESULT_FAILED);
    assert_eq!(
        gcs.set_interval(ATTITUDE, -7.0),
        MavResult::MAV_RESULT_DENIED
    );
}

#[test]
fn request_data_stream_sets_a_group_for_every_client() {
    let sitl = sitl_at(3.0, 20.0);
    let mut gcs = Client::gcs(sitl.local_addr());
    let mut other = Client::new(sitl.local_addr(), 254, 1);
    gcs.send(&MavMessage::REQUEST_DATA_STREAM(REQUEST_DATA_STREAM_DATA {
        req_message_rate: 20,
        target_system: 1,
        target_component: 1,
        req_stream_id: MavDataStream::MAV_DATA_STREAM_POSITION,
        start_stop: 1,
    }));
    gcs.vehicle_ms();
    other.drain();
    let n = count_over(&mut other, 3_000);
    assert!((59..=61).contains(&n[&GLOBAL_POSITION_INT]), "{n:?}");
    assert!(
        (59..=61).contains(&n[&32]),
        "LOCAL_POSITION_NED {:?}",
        n.get(&32)
    );
    gcs.send(&MavMessage::REQUEST_DATA_STREAM(REQUEST_DATA_STREAM_DATA {
        req_message_rate: 0,
        target_system: 1,
        target_component: 1,
        req_stream_id: MavDataStream::MAV_DATA_STREAM_ALL,
        start_stop: 0,
    }));
    // Everything in a group is off; HEARTBEAT is in none and goes on. Let what was in flight
    // arrive (two heartbeats), then listen for three more.
    let heartbeats = |c: &mut Client, n: usize, seen: &mut BTreeMap<u32, usize>| {
        let mut beats = 0;
        while beats < n {
            let d = c
                .next(crate::serve_support::LIMIT)
                .expect("heartbeats go on");
            let id = mavlink::Message::message_id(&d.msg);
            beats += usize::from(id == 0 && d.header.component_id == 1);
            *seen.entry(id).or_default() += 1;
        }
    };
    gcs.drain();
    heartbeats(&mut gcs, 2, &mut BTreeMap::new());
    let mut seen = BTreeMap::<u32, usize>::new();
    heartbeats(&mut gcs, 3, &mut seen);
    assert!(seen.contains_key(&0), "{seen:?}");
    for id in [1, 2, 29, 30, 32, 33, 36, 65, 74, 137] {
        assert!(!seen.contains_key(&id), "message {id} still sent: {seen:?}");
    }
}

#[test]
fn depth_comes_before_attitude_in_one_instant_and_matches_the_truth() {
    let sitl = sitl_at(6.0, 20.0);
    let mut gcs = Client::gcs(sitl.local_addr());
    for id in [ATTITUDE, SCALED_PRESSURE2, GLOBAL_POSITION_INT] {
        assert_eq!(
            gcs.set_interval(id, 20_000.0),
            MavResult::MAV_RESULT_ACCEPTED
        );
    }
    gcs.vehicle_ms();
    let mut last_depth_ms = None;
    let mut checked = 0;
    while checked < 100 {
        let d = gcs.next(crate::serve_support::LIMIT).expect("telemetry");
        match &d.msg {
            MavMessage::SCALED_PRESSURE2(p) => {
                last_depth_ms = Some(p.time_boot_ms);
                let depth = (f64::from(p.press_abs) - 1013.25) * 100.0 / (1030.0 * 9.80665);
                assert!((depth - 6.0).abs() < 0.05, "{depth}");
            }
            MavMessage::GLOBAL_POSITION_INT(g) => {
                // Depth below the water sensor's zero, where the hull floats (as ArduSub).
                let zero_pa = sitl.param("BARO2_GND_PRESS").unwrap().unwrap();
                let zero = (f64::from(zero_pa) - 101_325.0) / (1030.0 * 9.80665);
                let expect = (-(6.0 - zero) * 1000.0).round() as i32;
                assert!((g.relative_alt - expect).abs() < 50, "{}", g.relative_alt);
                assert_eq!(g.relative_alt, g.alt);
            }
            MavMessage::ATTITUDE(a) => {
                if let Some(ms) = last_depth_ms {
                    assert_eq!(ms, a.time_boot_ms, "the depth of this instant came first");
                    checked += 1;
                }
            }
            _ => {}
        }
    }
}
