//! The vehicle's parameters over the PARAM protocol: a set is echoed with the new value, a
//! refused one with the old, a list carries every parameter once with ArduPilot's banner, and
//! SIM_BUOYANCY set over MAVLink changes how the vehicle trims with fins and propeller held.
//! A read is answered to the one that asked only, a change announced to everyone, as ArduPilot
//! answers on the requesting channel.

use crate::serve_support::{Client, sitl_at};
use depthhold::link::dialect::{
    self as apm, MavCmd, MavMessage, MavResult, MavSeverity, PARAM_REQUEST_LIST_DATA,
};
use depthhold::link::messages::field_text;
use depthhold_vehicle::autopilot::params::SITL_DEFS;
use std::collections::BTreeSet;

#[test]
fn a_set_is_echoed_and_a_refused_value_echoes_the_old_one() {
    let sitl = sitl_at(3.0, 20.0);
    let mut gcs = Client::gcs(sitl.local_addr());
    assert_eq!(gcs.param_set("SIM_BUOYANCY", 4.0), 4.0);
    assert_eq!(sitl.param("SIM_BUOYANCY").unwrap(), Some(4.0));
    // Outside its range (−1000 .. 1000 N): the old value comes back, with the reason.
    assert_eq!(gcs.param_set("SIM_BUOYANCY", 5000.0), 4.0);
    // Read-only: the same, with a STATUSTEXT naming it.
    let ground = sitl
        .param("BARO2_GND_PRESS")
        .unwrap()
        .expect("the water sensor's zero");
    gcs.send(&MavMessage::PARAM_SET(apm::PARAM_SET_DATA {
        param_value: 1.0,
        target_system: 1,
        target_component: 1,
        param_id: mavlink::types::CharArray::from("BARO2_GND_PRESS"),
        param_type: apm::MavParamType::MAV_PARAM_TYPE_REAL32,
    }));
    let mut echoed = None;
    let mut warned = false;
    while echoed.is_none() || !warned {
        let d = gcs.next(crate::serve_support::LIMIT).expect("an answer");
        match &d.msg {
            MavMessage::PARAM_VALUE(v) if field_text(&v.param_id) == "BARO2_GND_PRESS" => {
                echoed = Some(v.param_value);
            }
            MavMessage::STATUSTEXT(t) if field_text(&t.text).contains("BARO2_GND_PRESS") => {
                assert_eq!(t.severity, MavSeverity::MAV_SEVERITY_WARNING);
                warned = true;
            }
            _ => {}
        }
    }
    assert_eq!(echoed, Some(ground));
    // Zeroed where the hull floats (~0.1 m under the surface), as ArduSub zeroes at boot.
    assert!(
        ground > 101_325.0 && ground < 101_325.0 + 3000.0,
        "{ground} Pa"
    );
    // A read by name gives the current value.
    gcs.send(&MavMessage::PARAM_REQUEST_READ(
        apm::PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: 1,
            target_component: 1,
            param_id: mavlink::types::CharArray::from("SIM_FIN_MAX"),
        },
    ));
    assert_eq!(gcs.param_value("SIM_FIN_MAX"), 15.0);
}

fn read(client: &mut Client, name: &str) {
    client.send(&MavMessage::PARAM_REQUEST_READ(
        apm::PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: 1,
            target_component: 1,
            param_id: mavlink::types::CharArray::from(name),
        },
    ));
}

/// Every PARAM_VALUE of `name` that reaches `client` within a second of wall time.
fn values_seen(client: &mut Client, name: &str) -> usize {
    let end = std::time::Instant::now() + std::time::Duration::from_secs(1);
    let mut n = 0;
    while let Some(d) = client.next(end.saturating_duration_since(std::time::Instant::now())) {
        if matches!(&d.msg, MavMessage::PARAM_VALUE(v) if field_text(&v.param_id) == name) {
            n += 1;
        }
    }
    n
}

#[test]
fn a_read_is_answered_to_the_asker_and_a_change_to_everyone() {
    let sitl = sitl_at(3.0, 20.0);
    let mut gcs = Client::gcs(sitl.local_addr());
    let mut companion = Client::new(sitl.local_addr(), 1, 192);
    gcs.heartbeat();
    companion.heartbeat();
    companion.wait_vehicle_ms(200);
    gcs.drain();
    companion.drain();
    // The companion polls a parameter five times: only it hears the answers.
    for _ in 0..5 {
        read(&mut companion, "BARO2_GND_PRESS");
    }
    assert_eq!(values_seen(&mut companion, "BARO2_GND_PRESS"), 5);
    assert_eq!(
        values_seen(&mut gcs, "BARO2_GND_PRESS"),
        0,
        "not the ground station"
    );
    // A change made by the ground station reaches the companion too. The companion read
    // nothing for a second of ×20 telemetry: its socket's buffer is full, and would drop the
    // answer (a loaded machine showed it), so it is emptied first.
    companion.drain();
    gcs.param_set_send("SIM_BUOYANCY", 2.0);
    assert_eq!(values_seen(&mut companion, "SIM_BUOYANCY"), 1);
}

#[test]
fn a_list_carries_every_parameter_once_after_the_banner() {
    let sitl = sitl_at(3.0, 20.0);
    let mut gcs = Client::gcs(sitl.local_addr());
    gcs.send(&MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
        target_system: 1,
        target_component: 0,
    }));
    let mut indices = BTreeSet::new();
    let mut banner = false;
    while indices.len() < SITL_DEFS.len() {
        let d = gcs.next(crate::serve_support::LIMIT).expect("the list");
        match &d.msg {
            MavMessage::STATUSTEXT(t) if field_text(&t.text).starts_with("ArduSub V") => {
                assert!(indices.is_empty(), "the banner comes first");
                banner = true;
            }
            MavMessage::PARAM_VALUE(v) if d.header.component_id == 1 => {
                assert_eq!(usize::from(v.param_count), SITL_DEFS.len());
                let name = field_text(&v.param_id).into_owned();
                assert_eq!(SITL_DEFS[usize::from(v.param_index)].name, name);
                assert!(indices.insert(v.param_index), "{name} twice");
            }
            _ => {}
        }
    }
    assert!(banner);
}

/// Depth (m, from GLOBAL_POSITION_INT) after `seconds` of vehicle time from now.
fn depth_after(c: &mut Client, seconds: u32) -> f64 {
    let t = c.vehicle_ms();
    c.wait_vehicle_ms(t + seconds * 1000);
    c.drain();
    c.wait_for("GLOBAL_POSITION_INT", |d| match &d.msg {
        MavMessage::GLOBAL_POSITION_INT(g) => Some(-f64::from(g.relative_alt) / 1000.0),
        _ => None,
    })
}

#[test]
fn sim_buoyancy_changes_the_trim_with_fins_and_propeller_held() {
    let sitl = sitl_at(10.0, 40.0);
    let mut gcs = Client::gcs(sitl.local_addr());
    for channel in [9.0, 10.0, 11.0] {
        let held = [channel, 1500.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        assert_eq!(
            gcs.command(MavCmd::MAV_CMD_DO_SET_SERVO, held),
            MavResult::MAV_RESULT_ACCEPTED
        );
    }
    let start = depth_after(&mut gcs, 0);
    let neutral = depth_after(&mut gcs, 20);
    assert!(
        (neutral - start).abs() < 0.05,
        "neutral: {start} → {neutral} m"
    );

    assert_eq!(gcs.param_set("SIM_BUOYANCY", 10.0), 10.0);
    let light = depth_after(&mut gcs, 20);
    assert!(light < neutral - 1.0, "10 N light: {neutral} → {light} m");

    assert_eq!(gcs.param_set("SIM_BUOYANCY", -10.0), -10.0);
    let start_heavy = depth_after(&mut gcs, 0);
    let heavy = depth_after(&mut gcs, 20);
    assert!(
        heavy > start_heavy + 1.0,
        "10 N heavy: {start_heavy} → {heavy} m"
    );
    let truth = sitl.true_state().plant.depth();
    assert!(truth > heavy - 0.5, "the truth agrees: {truth} vs {heavy}");
}
