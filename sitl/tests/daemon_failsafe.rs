//! The daemon's failsafes on the simulated vehicle, each with its parameter: a telemetry stall
//! (SIM_TLM_STALL) puts fins and propeller neutral DH_FS_TIMEOUT into it (the watchdog counts
//! wall time at the measured speed-up) — and the hold resumes
//! after DH_FS_RECOVER of fresh data; a depth glitch (SIM_DEPTH_GLITCH) is rejected by the
//! estimator's gate and the hold carries on; DH_DEPTH_MAX and DH_FS_PITCH latch FAILSAFE with
//! the surfacing command until DH_ENABLE is toggled.

use crate::daemon_support::{Rig, serial};
use depthhold::daemon::clock::PACE_WINDOW;
use std::time::{Duration, Instant};

const STERN: usize = 8;
const PROP: usize = 10;
const WAIT: Duration = crate::daemon_support::ENGAGE_WAIT;

/// Engaged and settled at 10 m, at ×20.
fn holding(extra: &[(&str, f32)]) -> Rig {
    holding_at(20.0, extra)
}

/// Holding 10 m at `speedup`.
fn holding_at(speedup: f64, extra: &[(&str, f32)]) -> Rig {
    crate::daemon_support::holding_at(speedup, extra)
}

fn neutral(r: &Rig) -> bool {
    let s = r.truth().servo_pwm;
    s[STERN] == 1500 && s[9] == 1500 && s[PROP] == 1500
}

#[test]
fn a_telemetry_stall_goes_neutral_and_the_hold_resumes() {
    let _one = serial();
    let started = Instant::now();
    let mut rig = holding(&[]);
    // The pace of vehicle time is measured over PACE_WINDOW of wall time from the first
    // ATTITUDE and counts as real time (1) until then, so the watchdog would wait 0.5 s of wall
    // time — longer than the whole stall below. Hold on until the pace is surely known.
    while started.elapsed().as_secs_f64() < 2.0 * PACE_WINDOW + 0.5 {
        let t = rig.sim_time();
        rig.record_until(t + 1.0);
    }
    // 3 simulated seconds = 0.15 s of wall time: the watchdog counts wall time at the
    // measured pace of vehicle time (×20), so it goes neutral DH_FS_TIMEOUT (0.5 s simulated,
    // 25 ms wall) after the last message, while the stall still lasts.
    let t = rig.sim_time();
    rig.sitl.set_param("SIM_TLM_STALL", 3.0).unwrap();
    rig.wait_until("neutral outputs", WAIT, neutral);
    let after = rig.sim_time() - t;
    assert!(
        (0.45..1.5).contains(&after),
        "neutral {after:.2} s into the stall (DH_FS_TIMEOUT 0.5 s)"
    );
    rig.wait_until("FAILSAFE after the short stall", WAIT, |r| r.state() == 2);
    let t_back = rig.sim_time();
    rig.wait_until("ENGAGED again", WAIT, |r| r.state() == 1);
    let held = rig.sim_time() - t_back;
    assert!(
        held >= 0.9,
        "neutral for only {held:.2} s of fresh data (DH_FS_RECOVER 1 s)"
    );
    rig.wait_until("the stern plane working again", WAIT, |r| {
        r.truth().servo_pwm[STERN] != 1500
    });

    // 60 simulated seconds = 3 s of wall time: the watchdog goes neutral while it lasts.
    let t = rig.sim_time();
    rig.sitl.set_param("SIM_TLM_STALL", 60.0).unwrap();
    rig.wait_until("FAILSAFE during the long stall", WAIT, |r| r.state() == 2);
    rig.wait_until("neutral outputs during the stall", WAIT, neutral);
    assert!(
        rig.sim_time() < t + 60.0,
        "neutral only at {:.1} s, after the stall",
        rig.sim_time() - t
    );
    rig.wait_text("FAILSAFE: telemetry older");
    rig.wait_until("ENGAGED after the long stall", WAIT, |r| r.state() == 1);
    assert!(rig.sim_time() >= t + 61.0);
    let t = rig.sim_time();
    let trace = rig.record_until(t + 40.0);
    let last = trace.last().unwrap().plant.depth();
    assert!((last - 10.0).abs() < 0.3, "back at {last:.2} m");
}

#[test]
fn a_depth_glitch_is_rejected_and_the_hold_carries_on() {
    let _one = serial();
    // At ×10: this test asserts that no failsafe happens, and at ×20 the 0.5 s telemetry
    // timeout is 25 ms of wall time, which a scheduling stall on two cores exceeds now and
    // then (seen: 60 ms between three daemon ticks, "telemetry older than 0.5 s").
    let mut rig = holding_at(10.0, &[]);
    let before = rig.truth().plant.depth();
    let mut trace = Vec::new();
    for _ in 0..5 {
        rig.sitl.set_param("SIM_DEPTH_GLITCH", 5.0).unwrap();
        let t = rig.sim_time();
        trace.extend(rig.record_until(t + 2.0));
        assert_eq!(rig.state(), 1, "a single bad sample is no failsafe");
    }
    let worst = trace
        .iter()
        .map(|s| (s.plant.depth() - before).abs())
        .fold(0.0, f64::max);
    assert!(worst < 0.1, "the glitches moved the vehicle {worst:.3} m");
    let rows = rig.stop_daemon();
    let glitches = rows.last().unwrap().glitches;
    assert!(glitches >= 5, "{glitches} samples rejected of 5 glitches");
    assert!(rows.iter().rev().take(500).all(|r| r.state == 1));
}

#[test]
fn the_depth_limit_latches_and_surfaces_until_enable_is_toggled() {
    let _one = serial();
    let mut rig = holding(&[("DH_DEPTH_MAX", 11.0)]);
    // A down-welling current stronger than the vehicle can climb against.
    rig.sitl.set_param("SIM_CURRENT_D", 1.0).unwrap();
    rig.wait_until("the depth limit", Duration::from_secs(30), |r| {
        r.state() == 2
    });
    let deepest = rig.truth().plant.depth();
    assert!(deepest > 10.9, "latched at {deepest:.2} m");
    rig.wait_text("DH_DEPTH_MAX");
    // Surfacing: stern plane to rise (below trim), propeller on.
    rig.wait_until("the surfacing command", WAIT, |r| {
        let s = r.truth().servo_pwm;
        s[STERN] < 1500 && s[PROP] > 1500
    });
    rig.sitl.set_param("SIM_CURRENT_D", 0.0).unwrap();
    rig.wait_until("rising above the limit", Duration::from_secs(30), |r| {
        r.truth().plant.depth() < 10.0
    });
    let t = rig.sim_time();
    let trace = rig.record_until(t + 10.0);
    assert_eq!(rig.state(), 2, "still latched above the limit");
    assert!(
        trace.last().unwrap().plant.depth() < trace.first().unwrap().plant.depth(),
        "still surfacing"
    );
    // DH_ENABLE 0: IDLE, neutral; 1: engaged again, back to 10 m.
    assert_eq!(rig.set_daemon_param("DH_ENABLE", 0.0), 0.0);
    rig.wait_until("IDLE", WAIT, |r| r.state() == 0);
    rig.wait_until("neutral", WAIT, neutral);
    assert_eq!(rig.set_daemon_param("DH_ENABLE", 1.0), 1.0);
    rig.wait_until("ENGAGED", WAIT, |r| r.state() == 1);
    let t = rig.sim_time();
    let trace = rig.record_until(t + 60.0);
    let last = trace.last().unwrap().plant.depth();
    assert!((last - 10.0).abs() < 0.2, "back at {last:.2} m");
}

#[test]
fn the_pitch_limit_latches() {
    let _one = serial();
    let mut rig = holding(&[("DH_FS_PITCH", 10.0)]);
    // A 10 m step dives at DH_DZ_MAX 0.5 m/s: about 19° nose down at 1.54 m/s.
    assert_eq!(rig.set_daemon_param("DH_DEPTH", 20.0), 20.0);
    // The steepest true pitch until the latch is seen: the vehicle has begun to pitch back up
    // by the time DH_STATE reaches this test.
    let mut steepest = 0.0f64;
    rig.wait_until("the pitch limit", Duration::from_secs(30), |r| {
        steepest = steepest.min(r.truth().plant.euler().pitch.to_degrees());
        r.state() == 2
    });
    assert!(
        steepest < -9.0,
        "latched with the pitch at {steepest:.1} deg at most"
    );
    rig.wait_text("DH_FS_PITCH");
    let t = rig.sim_time();
    let trace = rig.record_until(t + 30.0);
    assert_eq!(rig.state(), 2, "latched");
    let end = trace.last().unwrap();
    assert!(end.servo_pwm[PROP] > 1500, "propeller on while surfacing");
    let p = end.plant.euler().pitch.to_degrees();
    assert!(p > 0.0, "nose up while surfacing: {p:.1} deg");
}
