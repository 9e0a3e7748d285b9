//! Soak: the real `depthhold` binary, a child process, holds on the in-process SITL for a long
//! stretch of vehicle time — a hold of 10 m and the sine 10 + 2 sin(0.1 t) — and nothing drifts:
//! the truth's tracking RMS over the last 10 minutes is within 10 % of the first 10 minutes'
//! (from a minute after engaging; the truth against the reference interpolated between ticks;
//! the stale stretch after a stall of the machine and the settling that follows, which grows
//! with the stall, not scored, and counted), the daemon's resident memory grows by less than
//! 1 MB between
//! them. The logs' growth per vehicle hour is reported (what `--log-max-mb` must hold; its rule
//! is tested in `log_budget`).
//!
//! `DEPTHHOLD_SOAK_S` sets the vehicle seconds (default 1 300 in CI, 22 minutes; the issue's
//! soak is 7 200), `DEPTHHOLD_SOAK_SPEEDUP` the SITL's speed-up (default 20: at ×50 a 10 ms stall of a loaded machine is half a second of stale fins, and the hold measured the machine — 0.73 → 1.83 cm once).

use crate::daemon_support::report;
use crate::daemon_support::{SURFACE_HPA, read_csv, rms, serial, sitl, spawn_daemon_process};
use crate::serve_support::Client;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

/// The scoring windows (vehicle s): 10 minutes, the first from a minute after engaging.
const WINDOW_S: f64 = 600.0;
const SETTLE_S: f64 = 60.0;
/// A daemon tick this long (wall s) after the one before is a stall of the machine: at ×20,
/// 20 ms is 0.4 vehicle s of stale fins. (A quiet machine: none or a few an hour; one core
/// busy: ~9 in 22 minutes, 99.9 % of gaps under 12 ms.)
const STALL_WALL_S: f64 = 0.020;
/// Not scored after a stall: the stale stretch itself (the wall gap × the speed-up: the
/// daemon then skips the telemetry buffered meanwhile that is older than DH_FS_TIMEOUT and
/// commands from the newest) and the settling that follows, which grows with it. Measured by stopping
/// the daemon (SIGSTOP) at ×20: 33 ms stopped → 1.0 cm, settled (< 1 cm) in 2 s; 64 ms → 3.5–
/// 7.7 cm, 6–9 s; 104 ms → 13–23 cm, 13–17 s; 205 ms → 56–84 cm, 21–22 s (4 s of fins frozen
/// at a hold's small deflections pitch REMUS away). Hence the stale stretch, then 5 s plus
/// 8 s per stale second (104 ms stopped: 23.7 s from the stall's start).
const STALL_SCORE_S: f64 = 5.0;
const STALL_SCORE_PER_STALE_S: f64 = 8.0;

fn env_f64(name: &str, default: f64) -> f64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn rss_kb(child: &Child) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{}/status", child.id())).unwrap();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .expect("VmRSS")
}

fn dir_bytes(dir: &Path) -> u64 {
    std::fs::read_dir(dir)
        .map(|d| {
            d.flatten()
                .filter_map(|e| e.metadata().ok())
                .map(|m| m.len())
                .sum()
        })
        .unwrap_or(0)
}

fn tick_csv(dir: &Path) -> PathBuf {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .find(|p| {
            let n = p.file_name().unwrap().to_string_lossy();
            n.starts_with("depthhold-") && n.ends_with(".csv") && !n.contains("latency")
        })
        .expect("the daemon's tick CSV")
}

struct Soak {
    first_rms: f64,
    last_rms: f64,
    /// Daemon stalls in the first and the last window (their aftermath not scored).
    stalls: (usize, usize),
    /// The share of each window scored (the rest followed a stall).
    scored: (f64, f64),
    rss_first_kb: u64,
    rss_last_kb: u64,
    log_mb_per_h: f64,
}

fn soak(name: &str, extra: &str) -> Soak {
    let vehicle_s = env_f64("DEPTHHOLD_SOAK_S", 1300.0).max(2.0 * WINDOW_S + SETTLE_S);
    let speedup = env_f64("DEPTHHOLD_SOAK_SPEEDUP", 20.0);
    let sitl = sitl(10.0, speedup, None);
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path().join("logs");
    let mut child = spawn_daemon_process(
        sitl.local_addr(),
        dir.path(),
        &format!("DH_ENABLE 1\nDH_DEPTH 10\nDH_SURF_PRESS {SURFACE_HPA}\n{extra}"),
    );
    let mut gcs = Client::gcs(sitl.local_addr());
    crate::daemon_support::arm(&mut gcs, true);
    let t0 = sitl.true_state().time_s;
    let first_end = t0 + SETTLE_S + WINDOW_S;
    let t_end = t0 + vehicle_s;
    let wall_limit = Instant::now() + Duration::from_secs_f64(3.0 * vehicle_s / speedup + 60.0);
    let mut truth: Vec<(f64, f64)> = Vec::new();
    let (mut rss_first, mut log_first) = (None, (0.0, 0));
    let mut last_beat = Instant::now();
    loop {
        let s = sitl.true_state();
        if truth.last().is_none_or(|&(t, _)| s.time_s > t) {
            truth.push((s.time_s, s.plant.depth()));
        }
        if rss_first.is_none() && s.time_s >= first_end {
            rss_first = Some(rss_kb(&child));
            log_first = (s.time_s, dir_bytes(&logs));
        }
        if s.time_s >= t_end {
            break;
        }
        assert!(
            Instant::now() < wall_limit,
            "{name}: the SITL reached only {:.0} of {vehicle_s} s",
            s.time_s - t0
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "{name}: the daemon exited"
        );
        if last_beat.elapsed() > Duration::from_millis(200) {
            gcs.heartbeat();
            last_beat = Instant::now();
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let rss_last = rss_kb(&child);
    let log_last = (sitl.true_state().time_s, dir_bytes(&logs));
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    let end = Instant::now() + Duration::from_secs(10);
    while child.try_wait().unwrap().is_none() {
        assert!(Instant::now() < end, "{name}: no exit after SIGTERM");
        std::thread::sleep(Duration::from_millis(10));
    }
    let rows = read_csv(&tick_csv(&logs));
    // The truth's error against the daemon's reference at that time: z_d interpolated between
    // the two ticks around it (the last tick's z_d alone would add the reference's motion since
    // that tick — up to 4 mm on the sine at 50 Hz — and measure the sampling phase).
    let mut k = 0;
    let errors: Vec<(f64, f64)> = truth
        .iter()
        .filter_map(|&(t, z)| {
            while k + 1 < rows.len() && rows[k + 1].t <= t {
                k += 1;
            }
            let (a, b) = (rows.get(k)?, rows.get(k + 1)?);
            let engaged = a.state == 1 && b.state == 1 && a.t <= t && b.t - a.t < 0.1;
            let z_d = a.z_d + (b.z_d - a.z_d) * (t - a.t) / (b.t - a.t);
            engaged.then_some((t, z - z_d))
        })
        .collect();
    assert!(
        errors.len() > 1000,
        "{name}: {} engaged samples",
        errors.len()
    );
    // A loaded machine that stalls the daemon's process (a tick's wall gap over STALL_WALL_S)
    // leaves the fins stale for the stall × the speed-up: what follows measures the machine.
    // The stale stretch and the settling after each stall (STALL_SCORE_S and
    // STALL_SCORE_PER_STALE_S) are left out of both windows, and counted.
    let stalls: Vec<(f64, f64)> = rows
        .windows(2)
        .filter(|w| w[1].wall - w[0].wall > STALL_WALL_S)
        .map(|w| {
            let stale = (w[1].wall - w[0].wall) * speedup;
            (
                w[0].t,
                w[0].t + stale * (1.0 + STALL_SCORE_PER_STALE_S) + STALL_SCORE_S,
            )
        })
        .collect();
    let stalled = |t: f64| stalls.iter().any(|s| (s.0..s.1).contains(&t));
    let scored = |from: f64, to: f64| {
        errors
            .iter()
            .filter(move |(t, _)| (from..to).contains(t) && !stalled(*t))
            .map(|&(_, e)| e)
    };
    let window = |from: f64, to: f64| rms(scored(from, to));
    let minutes: Vec<String> = (0..)
        .map(|m| errors[0].0 + 60.0 * m as f64)
        .take_while(|&from| from < errors.last().unwrap().0)
        .map(|from| format!("{:.2}", 100.0 * window(from, from + 60.0)))
        .collect();
    report(&format!(
        "soak {name}: RMS per minute, stalls not scored (cm): {}",
        minutes.join(" ")
    ));
    let stalls_in =
        |from: f64, to: f64| stalls.iter().filter(|s| (from..to).contains(&s.0)).count();
    // The share of a window's samples that were scored.
    let share = |from: f64, to: f64| {
        let all = errors
            .iter()
            .filter(|(t, _)| (from..to).contains(t))
            .count();
        scored(from, to).count() as f64 / all.max(1) as f64
    };
    let t_engaged = errors[0].0;
    let t_last = errors.last().unwrap().0;
    let (mb, hours) = (
        (log_last.1 - log_first.1) as f64 / 1e6,
        (log_last.0 - log_first.0) / 3600.0,
    );
    let first = (t_engaged + SETTLE_S, t_engaged + SETTLE_S + WINDOW_S);
    let last = (t_last - WINDOW_S, t_last + 1.0);
    Soak {
        first_rms: window(first.0, first.1),
        last_rms: window(last.0, last.1),
        stalls: (stalls_in(first.0, first.1), stalls_in(last.0, last.1)),
        scored: (share(first.0, first.1), share(last.0, last.1)),
        rss_first_kb: rss_first.expect("the first window ended"),
        rss_last_kb: rss_last,
        log_mb_per_h: mb / hours.max(1e-9),
    }
}

fn check(name: &str, s: &Soak) {
    let vehicle_s = env_f64("DEPTHHOLD_SOAK_S", 1300.0);
    report(&format!(
        "soak {name} ({vehicle_s:.0} s of vehicle time): RMS first 10 min {:.2} cm, last 10 min {:.2} cm (ratio {:.3}; machine stalls: {} / {}, {:.0} % / {:.0} % of the windows scored); RSS {} -> {} kB; logs {:.1} MB per vehicle hour",
        100.0 * s.first_rms,
        100.0 * s.last_rms,
        s.last_rms / s.first_rms,
        s.stalls.0,
        s.stalls.1,
        100.0 * s.scored.0,
        100.0 * s.scored.1,
        s.rss_first_kb,
        s.rss_last_kb,
        s.log_mb_per_h
    ));
    // A machine so loaded that most of a window followed a stall measured nothing.
    assert!(
        s.scored.0 >= 0.5 && s.scored.1 >= 0.5,
        "{name}: only {:.0} % / {:.0} % of the windows scored (the machine stalled the daemon {} / {} times)",
        100.0 * s.scored.0,
        100.0 * s.scored.1,
        s.stalls.0,
        s.stalls.1
    );
    assert!(
        s.first_rms.is_finite() && s.last_rms.is_finite(),
        "{name}: no error samples"
    );
    // No worse at the end than at the start, within 10 %. (Better is no drift: at RMS of a
    // few millimetres a 10-minute window's RMS varies by ~5 % by chance alone, and the first
    // window still holds some adaptation.)
    assert!(
        s.last_rms / s.first_rms <= 1.10,
        "{name}: RMS {:.3} cm in the last 10 min against {:.3} cm in the first",
        100.0 * s.last_rms,
        100.0 * s.first_rms
    );
    assert!(
        s.rss_last_kb < s.rss_first_kb + 1024,
        "{name}: RSS grew {} -> {} kB",
        s.rss_first_kb,
        s.rss_last_kb
    );
}

#[test]
fn a_long_hold_does_not_drift_leak_or_fill_the_disk() {
    let _one = serial();
    let s = soak("hold 10 m", "");
    check("hold 10 m", &s);
}

#[test]
fn a_long_sine_does_not_drift_leak_or_fill_the_disk() {
    let _one = serial();
    let s = soak(
        "sine 10 + 2 sin 0.1 t",
        "DH_TRAJ 1\nDH_TRAJ_AMP 2\nDH_TRAJ_OMG 0.1\n",
    );
    check("sine 10 + 2 sin 0.1 t", &s);
}
