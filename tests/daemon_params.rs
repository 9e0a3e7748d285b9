//! The daemon's parameters over MAVLink and on disk, end to end over loopback UDP with a
//! scripted vehicle in front of it (as a ground station reaches it through the autopilot's
//! routing): list, read by name and index, set (echoed, persisted), refused (old value and a
//! STATUSTEXT, file untouched), `--no-save`, reload at the next start, strict loading, and a
//! MAVProxy `param save` file loading unchanged. The daemon runs in-process (`run::spawn`).

use crate::support::*;
use depthhold::daemon::run::{self, RunOptions};
use depthhold::link::dialect::{self as apm, MavMessage};
use depthhold::link::messages::{self, DAEMON_COMPID};
use depthhold::params::key;
use depthhold::params::{ParamStore, file};
use std::path::Path;

fn options(v: &FakeVehicle, params: &Path, logs: &Path) -> RunOptions {
    RunOptions {
        params_path: params.to_path_buf(),
        log_dir: logs.to_path_buf(),
        ..RunOptions::new(v.url().parse().unwrap())
    }
}

async fn adopted(v: &FakeVehicle) {
    // The daemon speaks as the autopilot's sysid once it adopted it.
    v.wait_for("the daemon's heartbeat as 1/192", |s| {
        s.received.iter().any(|(h, m)| {
            matches!(m, MavMessage::HEARTBEAT(_))
                && h.system_id == 1
                && h.component_id == DAEMON_COMPID
        }) && s
            .received
            .iter()
            .any(|(_, m)| matches!(m, MavMessage::COMMAND_LONG(_)))
    })
    .await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn list_read_set_refuse_persist_and_reload() {
    let dir = tempdir();
    let params = dir.path().join("dh.parm");
    let logs = dir.path().join("logs");
    let v = FakeVehicle::start().await;
    let d = run::spawn(options(&v, &params, &logs)).unwrap();
    adopted(&v).await;
    // A missing file was created with the defaults.
    let mut back = ParamStore::daemon();
    file::load(&params, &mut back).unwrap();
    assert_eq!(back.values(), ParamStore::daemon().values());
    let n = ParamStore::daemon().len();

    // List: every parameter once, indices 0..N-1, count N.
    let m = v.mark();
    v.send_as_gcs(MavMessage::PARAM_REQUEST_LIST(
        apm::PARAM_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 0,
        },
    ));
    v.wait_for("the whole list", |s| {
        s.received[m..]
            .iter()
            .filter(|(_, m)| matches!(m, MavMessage::PARAM_VALUE(_)))
            .count()
            >= n
    })
    .await;
    let mut idx: Vec<(u16, u16)> = v.received_since(m, |m| match m {
        MavMessage::PARAM_VALUE(p) => Some((p.param_index, p.param_count)),
        _ => None,
    });
    idx.sort_unstable();
    idx.dedup();
    assert_eq!(idx.len(), n);
    assert!(
        idx.iter()
            .enumerate()
            .all(|(i, &(k, c))| usize::from(k) == i && usize::from(c) == n)
    );

    // Read by name and by index.
    let m = v.mark();
    v.send_as_gcs(MavMessage::PARAM_REQUEST_READ(
        apm::PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: 1,
            target_component: DAEMON_COMPID,
            param_id: messages::param_id("DH_K3").unwrap(),
        },
    ));
    let (value, index, _) = v.wait_msg("DH_K3 by name", m, value_of("DH_K3")).await;
    let defaults = ParamStore::daemon();
    assert_eq!((value, index), (defaults.get(key::DH_K3), 2));
    let m = v.mark();
    v.send_as_gcs(MavMessage::PARAM_REQUEST_READ(
        apm::PARAM_REQUEST_READ_DATA {
            param_index: 0,
            target_system: 1,
            target_component: DAEMON_COMPID,
            param_id: mavlink::types::CharArray::new([0; 16]),
        },
    ));
    let (value, _, _) = v.wait_msg("index 0", m, value_of("DH_K1")).await;
    assert_eq!(value, defaults.get(key::DH_K1));

    // Set: echoed and written to the file.
    let m = v.mark();
    v.send_as_gcs(param_set("DH_K1", 1.25));
    let (value, _, _) = v.wait_msg("DH_K1 echo", m, value_of("DH_K1")).await;
    assert_eq!(value, 1.25);
    let deadline = std::time::Instant::now() + LIMIT;
    loop {
        let mut s = ParamStore::daemon();
        if file::load(&params, &mut s).is_ok() && s.get(key::DH_K1) == 1.25 {
            break;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "DH_K1 never reached the file"
        );
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    }

    // Refused: out of range → the old value and a STATUSTEXT naming the rule; file untouched.
    let before = read(&params);
    let m = v.mark();
    v.send_as_gcs(param_set("DH_K1", 1.0e6));
    let (value, _, _) = v.wait_msg("DH_K1 refusal echo", m, value_of("DH_K1")).await;
    assert_eq!(value, 1.25, "the unchanged value");
    v.wait_msg("a refusal text", m, statustext).await;
    tokio::time::sleep(std::time::Duration::from_millis(100)).await;
    let text = v.received_since(m, statustext).join(" ");
    assert!(text.contains("DH_K1") && text.contains("range"), "{text}");
    // The read-only state cannot be written.
    let m = v.mark();
    v.send_as_gcs(param_set("DH_STATE", 1.0));
    let text = v.wait_msg("read-only refusal", m, statustext).await;
    assert!(text.contains("read-only"), "{text}");
    tokio::time::sleep(std::time::Duration::from_millis(200)).await;
    assert_eq!(read(&params), before, "a refused set touched the file");

    d.join().unwrap();

    // Reload: the next start serves the saved value.
    let v = FakeVehicle::start().await;
    let d = run::spawn(options(&v, &params, &logs)).unwrap();
    adopted(&v).await;
    let m = v.mark();
    v.send_as_gcs(MavMessage::PARAM_REQUEST_READ(
        apm::PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: 1,
            target_component: 0,
            param_id: messages::param_id("DH_K1").unwrap(),
        },
    ));
    let (value, _, _) = v
        .wait_msg("DH_K1 after restart", m, value_of("DH_K1"))
        .await;
    assert_eq!(value, 1.25);
    d.join().unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn no_save_keeps_changes_in_memory_only() {
    let dir = tempdir();
    let params = dir.path().join("dh.parm");
    std::fs::write(&params, "DH_K1 2\n").unwrap();
    let v = FakeVehicle::start().await;
    let d = run::spawn(RunOptions {
        save: false,
        ..options(&v, &params, &dir.path().join("logs"))
    })
    .unwrap();
    adopted(&v).await;
    let m = v.mark();
    v.send_as_gcs(param_set("DH_K1", 3.0));
    let (value, _, _) = v.wait_msg("echo", m, value_of("DH_K1")).await;
    assert_eq!(value, 3.0);
    tokio::time::sleep(std::time::Duration::from_millis(300)).await;
    d.join().unwrap();
    assert_eq!(read(&params), "DH_K1 2\n");
}

#[test]
fn a_bad_file_stops_the_start_with_file_and_line() {
    let dir = tempdir();
    let params = dir.path().join("bad.parm");
    std::fs::write(&params, "DH_K1 1.5\n# comment\nDH_K2 1e9\n").unwrap();
    let opts = RunOptions {
        params_path: params.clone(),
        log_dir: dir.path().join("logs"),
        ..RunOptions::new("udpout:127.0.0.1:9".parse().unwrap())
    };
    let e = run::spawn(opts).err().expect("must not start").to_string();
    assert!(e.contains("bad.parm:3:") && e.contains("DH_K2"), "{e}");
    let opts = RunOptions {
        params_path: {
            std::fs::write(&params, "DH_KK 1\n").unwrap();
            params.clone()
        },
        log_dir: dir.path().join("logs"),
        ..RunOptions::new("udpout:127.0.0.1:9".parse().unwrap())
    };
    let e = run::spawn(opts).err().expect("unknown name").to_string();
    assert!(
        e.contains("bad.parm:1:") && e.contains("no such parameter"),
        "{e}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_mavproxy_param_save_file_loads_unchanged() {
    let dir = tempdir();
    let params = dir.path().join("saved.parm");
    let mut store = ParamStore::daemon();
    store.set(key::DH_K3, 55.5).unwrap();
    store.set(key::DH_LAW, 2.0).unwrap();
    store.set(key::DH_SRV_S_SCALE, 1234.5).unwrap();
    std::fs::write(&params, mavproxy_format(&store)).unwrap();
    let mut back = ParamStore::daemon();
    file::load(&params, &mut back).unwrap();
    assert_eq!(back.values(), store.values());
    let v = FakeVehicle::start().await;
    let d = run::spawn(options(&v, &params, &dir.path().join("logs"))).unwrap();
    adopted(&v).await;
    let m = v.mark();
    v.send_as_gcs(MavMessage::PARAM_REQUEST_READ(
        apm::PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: 1,
            target_component: DAEMON_COMPID,
            param_id: messages::param_id("DH_K3").unwrap(),
        },
    ));
    let (value, _, _) = v.wait_msg("DH_K3", m, value_of("DH_K3")).await;
    assert_eq!(value, 55.5);
    d.join().unwrap();
}
