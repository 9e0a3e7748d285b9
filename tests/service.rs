//! The daemon as a systemd service: `packaging/depthhold.service` passes `systemd-analyze
//! verify` (warnings count as failures) and holds the restart and hardening settings, and the
//! real binary speaks the notification protocol the unit's `Type=notify` and `WatchdogSec=`
//! rely on — READY=1, WATCHDOG=1 at half the period while it runs, STOPPING=1 on SIGTERM.

use crate::support::{LIMIT, daemon_bin, report, tempdir};
use std::os::unix::net::UnixDatagram;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn unit_text() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/packaging/depthhold.service"
    ))
    .expect("packaging/depthhold.service")
}

#[test]
fn the_unit_verifies_and_is_hardened() {
    let unit = unit_text();
    for line in [
        "Type=notify",
        "Restart=on-failure",
        "NoNewPrivileges=yes",
        "ProtectSystem=strict",
        "ReadWritePaths=/var/lib/depthhold /var/log/depthhold",
        "StateDirectory=depthhold",
        "ExecStart=/usr/local/bin/depthhold run ",
    ] {
        assert!(
            unit.lines().any(|l| l.starts_with(line)),
            "{line} missing from the unit"
        );
    }
    let watchdog = unit
        .lines()
        .find_map(|l| l.strip_prefix("WatchdogSec="))
        .and_then(|v| v.parse::<u64>().ok())
        .expect("WatchdogSec= in seconds");
    assert!((2..=30).contains(&watchdog), "WatchdogSec={watchdog}");
    let Ok(version) = Command::new("systemd-analyze").arg("--version").output() else {
        report(
            "SKIPPED: systemd-analyze is not installed (Debian: the systemd package); the unit \
             was checked for its keys only",
        );
        return;
    };
    assert!(version.status.success());
    // The unit as installed, with ExecStart pointing at this build (verify checks it exists).
    let dir = tempdir();
    let path = dir.path().join("depthhold.service");
    let local = unit.replace(
        "/usr/local/bin/depthhold",
        &daemon_bin().display().to_string(),
    );
    std::fs::write(&path, local).unwrap();
    let out = Command::new("systemd-analyze")
        .arg("verify")
        .arg(&path)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let about_ours: Vec<&str> = stderr.lines().filter(|l| l.contains("depthhold")).collect();
    assert!(
        out.status.success() && about_ours.is_empty(),
        "systemd-analyze verify: {stderr}"
    );
}

#[test]
fn the_daemon_notifies_ready_pings_the_watchdog_and_says_stopping() {
    let dir = tempdir();
    let socket_path = dir.path().join("notify");
    let manager = UnixDatagram::bind(&socket_path).unwrap();
    manager
        .set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    // Nothing listens on the autopilot's port: the control loop runs on its timer alone.
    let mut child = Command::new(daemon_bin())
        .args([
            "run",
            "--connect",
            "udpout:127.0.0.1:9",
            "--no-save",
            "--log",
        ])
        .arg(dir.path().join("logs"))
        .arg("--params")
        .arg(dir.path().join("dh.parm"))
        .env("NOTIFY_SOCKET", &socket_path)
        .env("WATCHDOG_USEC", "1000000")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut got: Vec<(Instant, String)> = Vec::new();
    let mut buf = [0u8; 256];
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(3) {
        if let Ok(n) = manager.recv(&mut buf) {
            got.push((
                Instant::now(),
                String::from_utf8_lossy(&buf[..n]).into_owned(),
            ));
        }
    }
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    let deadline = Instant::now() + LIMIT;
    let mut stopping = false;
    while Instant::now() < deadline && !stopping {
        if let Ok(n) = manager.recv(&mut buf) {
            stopping = &buf[..n] == b"STOPPING=1";
        }
    }
    let status = child.wait().unwrap();
    let texts: Vec<&str> = got.iter().map(|(_, t)| t.as_str()).collect();
    assert_eq!(texts.first(), Some(&"READY=1"), "{texts:?}");
    let pings: Vec<Instant> = got
        .iter()
        .filter(|(_, t)| t == "WATCHDOG=1")
        .map(|(at, _)| *at)
        .collect();
    // 3 s at one ping per 0.5 s (half of 1 s): the loop wakes for them even with no
    // telemetry at all. The contract is systemd's: no gap as long as the watchdog period.
    assert!(pings.len() >= 4, "{} pings: {texts:?}", pings.len());
    let worst = pings
        .windows(2)
        .map(|w| w[1] - w[0])
        .max()
        .unwrap_or_default();
    assert!(
        worst < Duration::from_secs(1),
        "a gap of {worst:?} between pings: systemd would restart a live daemon"
    );
    assert!(stopping, "no STOPPING=1 on SIGTERM");
    assert!(status.success(), "{status:?}");
}
