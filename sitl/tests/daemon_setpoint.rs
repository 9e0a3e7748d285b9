//! Depth set-points from the ground station through the vehicle: a
//! SET_POSITION_TARGET_GLOBAL_INT (relative altitude −12 m) aimed at the daemon becomes
//! DH_DEPTH = 12 (echoed as PARAM_VALUE, like a PARAM_SET) and the vehicle goes there; one
//! deeper than DH_DEPTH_MAX is refused with a STATUSTEXT and changes nothing.

use crate::daemon_support::{Rig, SURFACE_HPA, serial};
#[allow(deprecated)]
use depthhold::link::dialect::MavFrame;
use depthhold::link::dialect::{self as apm, MavMessage, PositionTargetTypemask};
use depthhold::link::messages::{DAEMON_COMPID, field_text};
use depthhold::params::key;
use std::time::Duration;

fn set_point(alt: f32) -> MavMessage {
    MavMessage::SET_POSITION_TARGET_GLOBAL_INT(apm::SET_POSITION_TARGET_GLOBAL_INT_DATA {
        alt,
        coordinate_frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
        type_mask: PositionTargetTypemask::POSITION_TARGET_TYPEMASK_X_IGNORE
            | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_Y_IGNORE,
        target_system: 1,
        target_component: DAEMON_COMPID,
        ..apm::SET_POSITION_TARGET_GLOBAL_INT_DATA::DEFAULT
    })
}

#[test]
fn a_set_point_from_the_ground_station_becomes_dh_depth_and_is_flown() {
    let _one = serial();
    let mut rig = Rig::start(
        10.0,
        20.0,
        &[
            ("DH_DEPTH", 10.0),
            ("DH_SURF_PRESS", SURFACE_HPA),
            ("DH_DEPTH_MAX", 30.0),
        ],
    );
    rig.arm(true);
    rig.wait_until("ENGAGED", Duration::from_secs(20), |r| r.state() == 1);
    rig.gcs.send(&set_point(-12.0));
    let echoed = rig.gcs.wait_for("DH_DEPTH echoed", |d| match &d.msg {
        MavMessage::PARAM_VALUE(v)
            if d.header.component_id == DAEMON_COMPID && field_text(&v.param_id) == "DH_DEPTH" =>
        {
            Some(v.param_value)
        }
        _ => None,
    });
    assert_eq!(echoed, 12.0);
    let t = rig.sim_time();
    let trace = rig.record_until(t + 60.0);
    let end = trace.last().unwrap().plant.depth();
    assert!((end - 12.0).abs() < 0.1, "at {end:.2} m, asked for 12");

    rig.gcs.send(&set_point(-40.0));
    let why = rig.wait_text("refused");
    assert!(
        why.contains("DH_DEPTH_MAX") || rig.all_texts().contains("DH_DEPTH_MAX"),
        "{why}"
    );
    let t = rig.sim_time();
    let trace = rig.record_until(t + 20.0);
    let end = trace.last().unwrap().plant.depth();
    assert!((end - 12.0).abs() < 0.1, "still at 12 m: {end:.2}");
    let path = rig.dir.path().join("depthhold.parm");
    rig.stop_daemon();
    let mut saved = depthhold::params::ParamStore::daemon();
    depthhold::params::file::load(&path, &mut saved).unwrap();
    assert_eq!(
        saved.get(key::DH_DEPTH),
        12.0,
        "the accepted set-point was persisted"
    );
}
