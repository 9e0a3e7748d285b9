//! The daemon's parameters as a ground station reaches them on the vehicle: through the
//! SITL's ArduPilot routing. A list request for the whole system gets the daemon's table
//! (component 192) beside the autopilot's; a set is echoed and persisted; a set breaking a
//! cross-parameter rule is refused with the old value and a STATUSTEXT saying why.

use crate::daemon_support::{Rig, serial};
use depthhold::link::dialect::{self as apm, MavMessage};
use depthhold::link::messages::{DAEMON_COMPID, field_text};
use depthhold::params::key;
use depthhold::params::{ParamStore, file};
use std::collections::BTreeSet;
use std::time::{Duration, Instant};

#[test]
fn list_set_and_refuse_through_the_vehicle() {
    let _one = serial();
    let mut rig = Rig::start(0.0, 5.0, &[]);
    let n = ParamStore::daemon().len();
    rig.gcs.send(&MavMessage::PARAM_REQUEST_LIST(
        apm::PARAM_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 0,
        },
    ));
    let mut ours = BTreeSet::new();
    let mut autopilot = 0;
    let end = Instant::now() + Duration::from_secs(20);
    while ours.len() < n {
        assert!(
            Instant::now() < end,
            "{} of {n} daemon parameters listed",
            ours.len()
        );
        if let Some(d) = rig.gcs.next(Duration::from_millis(50))
            && let MavMessage::PARAM_VALUE(v) = &d.msg
        {
            if d.header.component_id == DAEMON_COMPID {
                assert_eq!(usize::from(v.param_count), n);
                assert!(field_text(&v.param_id).starts_with("DH_"));
                ours.insert(v.param_index);
            } else {
                autopilot += 1;
            }
        }
    }
    assert_eq!(ours.iter().copied().max(), Some((n - 1) as u16));
    assert!(autopilot > 0, "the autopilot answered the same request");

    assert_eq!(rig.set_daemon_param("DH_K1", 1.5), 1.5);
    // DH_ALT_MIN must stay below DH_ALT (5 m).
    assert_eq!(
        rig.set_daemon_param("DH_ALT_MIN", 10.0),
        1.5,
        "refused: the old value"
    );
    let why = rig.wait_text("DH_ALT_MIN");
    assert!(why.contains("DH_ALT"), "{why}");
    let path = rig.dir.path().join("depthhold.parm");
    rig.stop_daemon();
    let mut saved = ParamStore::daemon();
    file::load(&path, &mut saved).unwrap();
    assert_eq!(
        (saved.get(key::DH_K1), saved.get(key::DH_ALT_MIN)),
        (1.5, 1.5)
    );
}
