//! `depthhold-sitl demo` as a user runs it (the binary, its exit status, its files): a short
//! demo holds depth and exits 0 with `demo.csv` and `demo.png` written and the fins neutral;
//! one whose fins are limited to 1° (set by PARAM_SET like any other parameter) cannot make the
//! dive and exits 1; `--law pid` is set on the daemon by the ground station and saved, and an
//! unknown law is refused.

use std::path::Path;
use std::process::Command;

/// One demo at a time, and none beside another daemon test (the lock they all take, now that
/// they share one test binary): each runs a SITL and a daemon flat out at x20, where a 25 ms
/// stall of a busy machine is half a second of stale telemetry — a failsafe that is right in
/// vehicle time and spoils the demo's score (seen once beside two busy loops and the pytest
/// lanes, when this test kept a lock of its own).
fn demo(out: &Path, extra: &[&str]) -> (bool, String) {
    let _one = crate::daemon_support::serial();
    let output = Command::new(env!("CARGO_BIN_EXE_depthhold-sitl"))
        .args(["demo", "--duration", "90", "--speedup", "20", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .expect("the demo runs");
    let text = String::from_utf8_lossy(&output.stdout).into_owned()
        + &String::from_utf8_lossy(&output.stderr);
    (output.status.success(), text)
}

#[test]
fn a_short_demo_holds_depth_and_writes_its_files() {
    let dir = tempfile::tempdir().unwrap();
    let (ok, text) = demo(dir.path(), &[]);
    assert!(ok, "the demo failed:\n{text}");
    assert!(text.contains("HELD: RMS"), "{text}");
    assert!(
        text.contains("fins neutral after disarming and shutdown"),
        "{text}"
    );
    // Not a terminal: plain status lines, none rewritten in place.
    assert!(!text.contains('\r'));
    assert!(text.contains("daemon: DH: ENGAGED"), "{text}");

    let csv = std::fs::read_to_string(dir.path().join("demo.csv")).unwrap();
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let (t, phase, depth, error) = (col("t_s"), col("phase"), col("depth_m"), col("error_m"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    // 90 simulated seconds sampled every 50 ms (and the shutdown after). The demo samples
    // when it runs, every 2.5 ms of wall time at ×20: a loaded machine skips some (1673 of
    // 1800 seen once), so the bound asks for most of them, not all.
    assert!(rows.len() > 1500, "{} rows", rows.len());
    let num = |r: &Vec<&str>, i: usize| r[i].parse::<f64>().unwrap();
    let last = rows.last().unwrap();
    assert!(num(last, t) >= 90.0);
    // It dived from the surface to 10 m and followed the sine after settling.
    assert!(num(&rows[0], depth).abs() < 0.05);
    assert!(rows.iter().any(|r| r[phase] == "sine"), "the sine started");
    let late: Vec<f64> = rows
        .iter()
        // Until the ground station disarms at the end (the vehicle drifts after that).
        .filter(|r| r[phase] == "sine" && (70.0..=90.0).contains(&num(r, t)))
        .map(|r| num(r, error))
        .collect();
    assert!(late.len() > 300);
    let worst = late.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    assert!(worst < 0.10, "|error| on the sine up to {worst:.3} m");
    // The daemon's own reference was joined in.
    assert!(rows.iter().any(|r| r[col("reference_m")] != "NaN"));

    let png = std::fs::read(dir.path().join("demo.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let width = u32::from_be_bytes(png[16..20].try_into().unwrap());
    let height = u32::from_be_bytes(png[20..24].try_into().unwrap());
    assert_eq!((width, height), (1400, 1260));
    assert!(
        png.len() > 50_000,
        "a plot with content ({} bytes)",
        png.len()
    );
    // The daemon's parameter file holds what the ground station set.
    let parm = std::fs::read_to_string(dir.path().join("demo-daemon/depthhold.parm")).unwrap();
    assert!(parm.lines().any(
        |l| l.split_whitespace().collect::<Vec<_>>() == ["DH_TRAJ", "1"]
            || l.starts_with("DH_TRAJ ") && l.trim_end().ends_with(" 1")
    ));
}

#[test]
fn a_demo_that_cannot_hold_exits_with_failure() {
    let dir = tempfile::tempdir().unwrap();
    let (ok, text) = demo(dir.path(), &["--set", "DH_FIN_MAX=1"]);
    assert!(!ok, "1° fins held depth?\n{text}");
    assert!(text.contains("NOT HELD"), "{text}");
    assert!(text.contains("DH_FIN_MAX = 1 (PARAM_SET"), "{text}");
    // It still wrote its record and ended neutral.
    assert!(dir.path().join("demo.csv").is_file());
    assert!(dir.path().join("demo.png").is_file());
    assert!(text.contains("fins neutral"), "{text}");
}

#[test]
fn the_law_is_chosen_by_the_ground_station_and_kept_by_the_daemon() {
    let dir = tempfile::tempdir().unwrap();
    let (ok, text) = demo(dir.path(), &["--law", "pid"]);
    assert!(ok, "the PID demo failed:\n{text}");
    assert!(text.contains("DH_LAW = 2 (PARAM_SET"), "{text}");
    let parm = std::fs::read_to_string(dir.path().join("demo-daemon/depthhold.parm")).unwrap();
    assert!(
        parm.lines()
            .any(|l| l.split_whitespace().collect::<Vec<_>>() == ["DH_LAW", "2"]),
        "{parm}"
    );
    let (ok, text) = demo(dir.path(), &["--law", "fuzzy"]);
    assert!(!ok, "an unknown law was accepted:\n{text}");
}
