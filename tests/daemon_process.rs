//! The real `depthhold` binary as a child process against a scripted vehicle on loopback: a
//! SIGKILL between the fsync and the rename of a
//! parameter save leaves the complete old file; a bad parameter file stops the start with
//! `file:line: reason`; `depthhold params check` accepts a MAVProxy `param save` file.

use crate::support::*;
use depthhold::params::key;
use depthhold::params::{ParamStore, file};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn spawn_daemon(url: &str, dir: &std::path::Path, env: &[(&str, String)]) -> Child {
    let mut c = Command::new(daemon_bin());
    c.args(["run", "--connect", url, "--params"])
        .arg(dir.join("dh.parm"))
        .arg("--log")
        .arg(dir.join("logs"))
        .env("RUST_LOG", "info")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    for (k, v) in env {
        c.env(k, v);
    }
    c.spawn().expect("start depthhold")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_kill_between_fsync_and_rename_leaves_the_old_file_complete() {
    let dir = tempdir();
    let params = dir.path().join("dh.parm");
    let old = "# the operator's file\nDH_K1 2\nDH_K3 50\n";
    std::fs::write(&params, old).unwrap();
    let marker = dir.path().join("paused");
    let v = FakeVehicle::start().await;
    let mut child = spawn_daemon(
        &v.url(),
        dir.path(),
        &[(
            "DEPTHHOLD_TEST_PAUSE_BEFORE_RENAME",
            marker.display().to_string(),
        )],
    );
    let m = v.mark();
    v.wait_for("the daemon to speak", |s| s.peer.is_some())
        .await;
    v.wait_msg("adoption", m, |m| match m {
        depthhold::link::dialect::MavMessage::COMMAND_LONG(_) => Some(()),
        _ => None,
    })
    .await;
    v.send_as_gcs(param_set("DH_K1", 3.0));
    let deadline = Instant::now() + LIMIT;
    while !marker.exists() {
        assert!(
            Instant::now() < deadline,
            "the save never reached the rename"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    child.kill().unwrap(); // SIGKILL: no clean-up of any kind
    let _ = child.wait();
    assert_eq!(read(&params), old, "the old file, complete");
    let mut s = ParamStore::daemon();
    file::load(&params, &mut s).unwrap();
    assert_eq!((s.get(key::DH_K1), s.get(key::DH_K3)), (2.0, 50.0));
    // The new content was complete and synced beside it: only the rename was missing.
    let tmp: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| e.file_name().to_string_lossy().starts_with(".dh.parm.tmp"))
        .collect();
    assert_eq!(tmp.len(), 1);
    let mut t = ParamStore::daemon();
    file::load(&tmp[0].path(), &mut t).unwrap();
    assert_eq!(t.get(key::DH_K1), 3.0);
}

#[test]
fn a_bad_parameter_file_stops_the_start() {
    let dir = tempdir();
    std::fs::write(dir.path().join("dh.parm"), "DH_K1 1\nDH_K2 4\nDH_LAW 7\n").unwrap();
    let out = Command::new(daemon_bin())
        .args(["run", "--connect", "udpout:127.0.0.1:9", "--params"])
        .arg(dir.path().join("dh.parm"))
        .arg("--log")
        .arg(dir.path().join("logs"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("dh.parm:3:") && err.contains("DH_LAW"),
        "{err}"
    );
}

#[test]
fn params_check_accepts_a_mavproxy_save_and_names_a_bad_line() {
    let dir = tempdir();
    let good = dir.path().join("good.parm");
    std::fs::write(&good, mavproxy_format(&ParamStore::daemon())).unwrap();
    let out = Command::new(daemon_bin())
        .args(["params", "check"])
        .arg(&good)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bad = dir.path().join("bad.parm");
    std::fs::write(&bad, "DH_K1            1.000000\nDH_K2            x\n").unwrap();
    let out = Command::new(daemon_bin())
        .args(["params", "check"])
        .arg(&bad)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad.parm:2:"));
}
