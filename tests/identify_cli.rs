//! `depthhold identify` as a user runs it: a tick CSV in, the fit printed, a `.parm` out that
//! loads; a missing file, a log that excites nothing and an option out of range are refused
//! with the reason and a failing exit status, and write nothing.

use depthhold::daemon::tick_csv::header;
use depthhold::params::ParamStore;
use depthhold::params::key;
use std::path::Path;
use std::process::Command;

/// A tick CSV of a pitch model m_q q̇ = Θ_uq u q + Θ_s sin θ + F_s u² δs under the stern relay
/// of DH_IDENT's first phase (or a steady hold), every other column 0.
fn write_log(path: &Path, relay: bool) {
    let (mq, theta_uq, theta_s, fs, u, dt): (f64, f64, f64, f64, f64, f64) =
        (50_000.0, -25_000.0, -3257.0, -3000.0, 1.5, 0.02);
    let columns: Vec<&str> = header().split(',').collect();
    let mut text = format!("{}\n", header());
    let (mut pitch, mut q, mut way) = (0.0f64, 0.0f64, 1.0f64);
    for k in 0..6000 {
        if way > 0.0 && pitch >= 8f64.to_radians() {
            way = -1.0;
        } else if way < 0.0 && pitch <= -8f64.to_radians() {
            way = 1.0;
        }
        let stern = if relay {
            way * 10f64.to_radians() * fs.signum()
        } else {
            0.0
        };
        let t = k as f64 * dt;
        let field = |c: &str| match c {
            "t" => format!("{t:.3}"),
            "state" => "ENGAGED".into(),
            "z" => "10.0".into(),
            "pitch_deg" => format!("{:.5}", pitch.to_degrees()),
            "q_dps" => format!("{:.5}", q.to_degrees()),
            "u" => format!("{u}"),
            "w" => format!("{:.5}", 0.01 * (0.3 * t).sin()),
            "stern_deg" => format!("{:.5}", stern.to_degrees()),
            "thrust_n" => "100".into(),
            "ident" => "1".into(),
            "fault" => String::new(),
            _ => "0".into(),
        };
        let row: Vec<String> = columns.iter().map(|c| field(c)).collect();
        text.push_str(&row.join(","));
        text.push('\n');
        let q_dot = (theta_uq * u * q + theta_s * pitch.sin() + fs * u * u * stern) / mq;
        pitch += q * dt;
        q += q_dot * dt;
    }
    std::fs::write(path, text).unwrap();
}

fn identify(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(crate::support::daemon_bin())
        .arg("identify")
        .args(args)
        .output()
        .expect("depthhold runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_relay_log_is_fitted_into_a_parm_that_loads_and_bad_input_is_refused() {
    let dir = crate::support::tempdir();
    let log = dir.path().join("run.csv");
    let parm = dir.path().join("vehicle.parm");
    let (log_s, parm_s) = (log.to_str().unwrap(), parm.to_str().unwrap());
    write_log(&log, true);
    let (ok, stdout, stderr) = identify(&[
        log_s,
        "--restoring",
        "3257",
        "--fin-lag",
        "0",
        "--out",
        parm_s,
    ]);
    assert!(ok, "{stdout}{stderr}");
    assert!(
        stdout.contains("DH_MQ") && stdout.contains("condition number"),
        "{stdout}"
    );
    let mut store = ParamStore::daemon();
    depthhold::params::file::load(&parm, &mut store).expect("the written .parm loads");
    let mq = f64::from(store.get(key::DH_MQ));
    assert!((mq / 50_000.0 - 1.0).abs() < 0.15, "m_q {mq}");

    // Refused, with the reason, exit status 1, nothing written.
    let other = dir.path().join("other.parm");
    let other_s = other.to_str().unwrap();
    let missing = dir.path().join("missing.csv");
    let (ok, _, stderr) = identify(&[
        missing.to_str().unwrap(),
        "--restoring",
        "3257",
        "--out",
        other_s,
    ]);
    assert!(!ok && stderr.contains("missing.csv"), "{stderr}");
    let (ok, _, stderr) = identify(&[log_s, "--out", other_s]);
    assert!(!ok && stderr.contains("--restoring"), "no scale: {stderr}");
    let (ok, _, stderr) = identify(&[
        log_s,
        "--restoring",
        "3257",
        "--window",
        "0",
        "--out",
        other_s,
    ]);
    assert!(!ok && stderr.contains("--window"), "{stderr}");
    let hold = dir.path().join("hold.csv");
    write_log(&hold, false);
    let (ok, _, stderr) = identify(&[
        hold.to_str().unwrap(),
        "--restoring",
        "3257",
        "--out",
        other_s,
    ]);
    assert!(
        !ok && stderr.contains("pitch:"),
        "a hold excites nothing: {stderr}"
    );
    std::fs::write(&hold, "t,z\n1,2\n").unwrap();
    let (ok, _, stderr) = identify(&[
        hold.to_str().unwrap(),
        "--restoring",
        "3257",
        "--out",
        other_s,
    ]);
    assert!(!ok && stderr.contains("column `state` missing"), "{stderr}");
    assert!(!other.exists());
}
