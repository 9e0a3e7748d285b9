//! The fault matrix: each SITL fault (`SIM_*`, vehicle time) against the daemon holding 10 m,
//! with the reaction the daemon defines for it and the figures the README's Reliability table
//! quotes (printed). At ×10: at ×20 the 0.5 s telemetry timeout is 25 ms of wall time, which a
//! scheduling stall on a loaded machine exceeds now and then. The telemetry stall, the depth
//! limit and the pitch limit are `daemon_failsafe.rs`; the SITL restarted on the same port is
//! `daemon_reconnect.rs`.

use crate::daemon_support::{CsvRow, Rig, serial};
use depthhold_vehicle::serve::TrueState;
use std::time::Duration;

const STERN: usize = 8;
const WAIT: Duration = crate::daemon_support::ENGAGE_WAIT;

/// Engaged and settled at 10 m at ×10, the daemon with `extra` parameters.
fn holding(extra: &[(&str, f32)]) -> Rig {
    crate::daemon_support::holding_at(10.0, extra)
}

fn worst_error(trace: &[TrueState]) -> f64 {
    trace
        .iter()
        .map(|s| (s.plant.depth() - 10.0).abs())
        .fold(0.0, f64::max)
}

/// Whether the daemon's STATUSTEXTs (chunks joined) say `what`.
fn said(rig: &Rig, what: &str) -> bool {
    rig.all_texts().replace(" DH: ", " ").contains(what)
}

fn report(line: &str) {
    crate::daemon_support::report(&format!("fault matrix: {line}"));
}

/// Stop the daemon; its CSV rows from vehicle time `from` to the stop. Not its shutdown's: from
/// the stop on it ticks with its outputs neutral (the plane no longer answers, so the
/// stern-plane check latches there, rightly).
fn stop_rows_from(rig: &mut Rig, from: f64) -> Vec<CsvRow> {
    let stop = rig.sim_time();
    let rows = rig.stop_daemon();
    rows.into_iter()
        .filter(|r| (from..=stop).contains(&r.t))
        .collect()
}

/// A sensor fault that makes the data stale: FAILSAFE with the fins neutral while it lasts,
/// ENGAGED again DH_FS_RECOVER after it ends. Returns (seconds to FAILSAFE, seconds from the
/// fault's end to ENGAGED, the worst depth error).
fn stale_and_back(rig: &mut Rig, set: &[(&str, f32)], length: f64) -> (f64, f64, f64) {
    let t0 = rig.sim_time();
    for (name, value) in set {
        rig.sitl.set_param(name, *value).unwrap();
    }
    let mut trace = Vec::new();
    let mut failsafe_at = None;
    let mut engaged_at = None;
    while rig.sim_time() < t0 + length + 10.0 {
        let t = rig.sim_time();
        trace.extend(rig.record_until(t + 0.05));
        let now = rig.sim_time() - t0;
        if failsafe_at.is_none() && rig.state() == 2 {
            failsafe_at = Some(now);
        }
        if let Some(at) = failsafe_at
            && now < length
        {
            let s = rig.truth().servo_pwm;
            // The fins go neutral (a command or two may still be on their way).
            if now > at + 0.3 {
                assert_eq!(
                    s[STERN], 1500,
                    "stern plane neutral in FAILSAFE at {now:.2} s"
                );
            }
        }
        if failsafe_at.is_some() && engaged_at.is_none() && now > length && rig.state() == 1 {
            engaged_at = Some(now - length);
        }
    }
    let failsafe_at = failsafe_at.expect("FAILSAFE during the fault");
    let back = engaged_at.expect("ENGAGED again after the fault");
    (failsafe_at, back, worst_error(&trace))
}

#[test]
fn a_lasting_depth_glitch_is_rejected_and_the_fins_go_neutral_meanwhile() {
    let _one = serial();
    let mut rig = holding(&[]);
    rig.sitl.set_param("SIM_GLITCH_S", 1.0).unwrap();
    rig.sitl.set_param("SIM_DEPTH_GLITCH", 5.0).unwrap();
    let t = rig.sim_time();
    let trace = rig.record_until(t + 10.0);
    assert_eq!(
        rig.sitl.param("SIM_DEPTH_GLITCH").unwrap(),
        Some(0.0),
        "over"
    );
    let worst = worst_error(&trace);
    let during = stop_rows_from(&mut rig, t);
    let glitches = during.last().unwrap().glitches;
    let failsafe = during.iter().filter(|r| r.state == 2).count();
    report(&format!(
        "depth +5 m for 1 s: worst error {:.1} cm, {glitches} samples rejected, FAILSAFE {:.2} s",
        100.0 * worst,
        failsafe as f64 / 50.0
    ));
    // Every glitched sample is rejected (a level is followed only after DH_EST_JUMP, 1.5 s);
    // the depth ages past DH_FS_TIMEOUT meanwhile, so the fins go neutral until
    // DH_FS_RECOVER after the glitch.
    assert!(
        glitches >= 45,
        "{glitches} samples rejected of a 1 s glitch at 50 Hz"
    );
    assert!(failsafe > 0 && failsafe < 150, "{failsafe} FAILSAFE ticks");
    assert_eq!(during.last().unwrap().state, 1, "ENGAGED again");
    assert!(worst < 0.05, "the glitch moved the vehicle {worst:.3} m");
}

/// A stale-data fault on a fresh hold: `what` for the report, the SITL parameters, the
/// fault's length (s), the most the daemon may take to go neutral (s) and the text it says.
struct Stale<'a> {
    what: &'a str,
    set: &'a [(&'a str, f32)],
    length: f64,
    within: f64,
    text: Option<&'a str>,
}

fn goes_stale_and_resumes(f: &Stale) {
    let _one = serial();
    let mut rig = holding(&[]);
    let (to_failsafe, back, worst) = stale_and_back(&mut rig, f.set, f.length);
    report(&format!(
        "{}: FAILSAFE after {to_failsafe:.2} s, ENGAGED {back:.2} s after, worst error {:.1} cm",
        f.what,
        100.0 * worst
    ));
    assert!(
        to_failsafe < f.within,
        "{}: FAILSAFE after {to_failsafe:.2} s",
        f.what
    );
    assert!(back >= 0.9, "DH_FS_RECOVER 1 s: back after {back:.2} s");
    if let Some(text) = f.text {
        // Asserted by the core's unit test (a datagram to the ground station may be lost).
        report(&format!("told \"{text}\": {}", said(&rig, text)));
    }
    // Neutral fins for the fault's length: the vehicle drifts (reported), it is not driven.
    assert!(worst < 1.0, "{}: {worst:.3} m", f.what);
}

#[test]
fn a_frozen_pressure_sensor_is_stale_and_the_hold_resumes() {
    goes_stale_and_resumes(&Stale {
        what: "pressure frozen 5 s",
        set: &[("SIM_BARO_FAULT_S", 5.0), ("SIM_BARO_FAULT", 1.0)],
        length: 5.0,
        within: 1.5,
        text: Some("depth has not changed"),
    });
}

#[test]
fn a_nan_pressure_is_stale_and_the_hold_resumes() {
    goes_stale_and_resumes(&Stale {
        what: "pressure NaN 3 s",
        set: &[("SIM_BARO_FAULT_S", 3.0), ("SIM_BARO_FAULT", 2.0)],
        length: 3.0,
        within: 1.0,
        text: None,
    });
}

#[test]
fn an_absent_pressure_is_stale_and_the_hold_resumes() {
    goes_stale_and_resumes(&Stale {
        what: "pressure absent 3 s",
        set: &[("SIM_BARO_FAULT_S", 3.0), ("SIM_BARO_FAULT", 3.0)],
        length: 3.0,
        within: 1.0,
        text: None,
    });
}

#[test]
fn a_frozen_attitude_is_stale_and_the_hold_resumes() {
    goes_stale_and_resumes(&Stale {
        what: "attitude frozen 2 s",
        set: &[("SIM_ATT_FREEZE", 2.0)],
        length: 2.0,
        within: 1.5,
        text: Some("attitude has not changed"),
    });
}

#[test]
fn thirty_percent_loss_both_ways_holds_without_a_failsafe() {
    let _one = serial();
    let mut rig = holding(&[]);
    rig.sitl.set_param("SIM_PKT_LOSS", 30.0).unwrap();
    rig.sitl.set_param("SIM_PKT_LOSS_IN", 30.0).unwrap();
    let t = rig.sim_time();
    let trace = rig.record_until(t + 60.0);
    let worst = worst_error(&trace[trace.len() / 6..]);
    let rms = crate::daemon_support::rms(trace.iter().map(|s| s.plant.depth() - 10.0));
    let not_engaged = stop_rows_from(&mut rig, t)
        .iter()
        .filter(|r| r.state != 1)
        .count();
    report(&format!(
        "30 % loss both ways, 60 s: RMS {:.2} cm, worst {:.2} cm, {not_engaged} ticks not ENGAGED",
        100.0 * rms,
        100.0 * worst
    ));
    assert!(worst < 0.02, "{worst:.3} m");
    assert_eq!(not_engaged, 0, "a false failsafe");
}

/// A 60 s hold under 200 ± 50 ms latency at `rate_hz` with DH_LAG_S `lag`: RMS and worst
/// error of the last two thirds, and the loop delay the daemon said it measured (ms). At ×5,
/// not ×10: 250 ms of latency leave 250 ms of DH_FS_TIMEOUT, which a 25 ms stall of a loaded
/// machine at ×10 used up once in CI (a telemetry failsafe, 50 ticks not ENGAGED).
fn hold_with_latency(rate_hz: f32, lag: f32) -> (f64, f64, Option<f64>) {
    let mut rig =
        crate::daemon_support::holding_at(5.0, &[("DH_RATE_HZ", rate_hz), ("DH_LAG_S", lag)]);
    rig.sitl.set_param("SIM_LATENCY_MS", 200.0).unwrap();
    rig.sitl.set_param("SIM_LATENCY_JIT", 50.0).unwrap();
    let t = rig.sim_time();
    let trace = rig.record_until(t + 60.0);
    let settled = &trace[trace.len() / 3..];
    let rms = crate::daemon_support::rms(settled.iter().map(|s| s.plant.depth() - 10.0));
    let texts = rig.all_texts();
    let measured = texts
        .rsplit("loop delay ")
        .next()
        .filter(|_| texts.contains("loop delay "))
        .and_then(|rest| rest.split(" ms").next())
        .and_then(|ms| ms.trim().parse().ok());
    let not_engaged = stop_rows_from(&mut rig, t)
        .iter()
        .filter(|r| r.state != 1)
        .count();
    assert_eq!(
        not_engaged, 0,
        "{rate_hz} Hz: a failsafe under 200 ms latency"
    );
    (rms, worst_error(settled), measured)
}

#[test]
fn the_predictor_on_a_quick_link_holds_as_well_as_none() {
    let _one = serial();
    let hold = |lag: f32| {
        let mut rig = holding(&[("DH_LAG_S", lag)]);
        let t = rig.sim_time();
        let trace = rig.record_until(t + 40.0);
        let rms = crate::daemon_support::rms(trace.iter().map(|s| s.plant.depth() - 10.0));
        (rms, worst_error(&trace), rig.all_texts())
    };
    let (rms0, worst0, _) = hold(0.0);
    let (rms, worst, texts) = hold(-1.0);
    let said = texts
        .split("loop delay ")
        .nth(1)
        .and_then(|r| r.split(" ms").next());
    report(&format!(
        "no added latency, 40 s: DH_LAG_S 0 RMS {:.2} cm worst {:.2} cm; -1 (measured {said:?} ms) RMS {:.2} cm worst {:.2} cm",
        100.0 * rms0,
        100.0 * worst0,
        100.0 * rms,
        100.0 * worst
    ));
    assert!(said.is_some(), "the delay is measured: {texts}");
    assert!(worst < 0.02, "{worst:.3} m");
}

#[test]
fn two_hundred_ms_latency_with_jitter_holds_at_50_and_10_hz() {
    let _one = serial();
    for rate in [50.0, 10.0] {
        let (rms0, worst0, said0) = hold_with_latency(rate, 0.0);
        let (rms, worst, said) = hold_with_latency(rate, -1.0);
        report(&format!(
            "200 +/- 50 ms latency, {rate} Hz: no prediction RMS {:.2} cm worst {:.2} cm; \
             DH_LAG_S -1 (measured {said:?} ms) RMS {:.2} cm worst {:.2} cm",
            100.0 * rms0,
            100.0 * worst0,
            100.0 * rms,
            100.0 * worst
        ));
        assert_eq!(said0, None, "no TIMESYNC without DH_LAG_S -1");
        let said = said.expect("the measured loop delay is logged");
        // The telemetry's 200 ± 50 ms, the commands' way and the daemon's own time (×5:
        // a millisecond of the machine's is five of the vehicle's).
        assert!((180.0..400.0).contains(&said), "measured {said} ms");
        assert!(worst < 0.05, "{rate} Hz with the predictor: {worst:.3} m");
        assert!(
            worst < worst0,
            "{rate} Hz: the predictor {worst:.3} m, none {worst0:.3} m"
        );
        // Without the predictor it holds, worse (measured up to 8 cm at 10 Hz).
        assert!(worst0 < 0.15, "{rate} Hz without: {worst0:.3} m");
    }
}

#[test]
fn duplicated_and_reordered_datagrams_never_run_a_tick_backwards() {
    let _one = serial();
    let mut rig = holding(&[]);
    rig.sitl.set_param("SIM_PKT_DUP", 20.0).unwrap();
    rig.sitl.set_param("SIM_PKT_REORDER", 20.0).unwrap();
    let t = rig.sim_time();
    let trace = rig.record_until(t + 30.0);
    let worst = worst_error(&trace);
    let during = stop_rows_from(&mut rig, t);
    assert!(
        during.windows(2).all(|w| w[1].t > w[0].t),
        "a tick ran backwards or twice"
    );
    let not_engaged = during.iter().filter(|r| r.state != 1).count();
    let ticks_per_s = during.len() as f64 / 30.0;
    report(&format!(
        "20 % duplicated + 20 % reordered, 30 s: worst {:.2} cm, {ticks_per_s:.1} ticks/s, {not_engaged} not ENGAGED",
        100.0 * worst
    ));
    assert!(!said(&rig, "rebooted"), "{:?}", rig.texts);
    assert_eq!(
        not_engaged,
        0,
        "{:?} {}",
        during
            .iter()
            .filter(|r| r.state != 1)
            .map(|r| (r.t, r.state))
            .collect::<Vec<_>>(),
        rig.all_texts()
    );
    // An overtaken ATTITUDE (it closes a tick) is older than its stream's newest: dropped,
    // its tick not run. 20 % reordered: ~40 ticks a second.
    assert!(ticks_per_s > 35.0, "{ticks_per_s} ticks/s");
    assert!(worst < 0.02, "{worst:.3} m");
}

#[test]
fn an_autopilot_reboot_mid_hold_commands_nothing_until_re_armed() {
    let _one = serial();
    let mut rig = holding(&[]);
    rig.sitl.set_param("SIM_REBOOT", 2.0).unwrap();
    let t = rig.sim_time();
    rig.wait_until("IDLE after the reboot", WAIT, |r| r.state() == 0);
    let idle_after = rig.sim_time() - t;
    // Disarmed after its boot: nothing moves the stern plane for 10 s.
    let t_idle = rig.sim_time();
    let idle = rig.record_until(t_idle + 10.0);
    assert_eq!(rig.state(), 0);
    assert!(!rig.truth().armed, "the autopilot boots disarmed");
    // Nothing but neutral reaches the stern output (the daemon neutralises once on leaving
    // FAILSAFE; the rebooted autopilot outputs its trim).
    let stern: std::collections::BTreeSet<u16> = idle.iter().map(|s| s.servo_pwm[STERN]).collect();
    assert!(
        stern.iter().all(|&p| p == 1500 || p == 0),
        "the stern output moved while IDLE: {stern:?}"
    );
    rig.arm(true);
    rig.wait_until("ENGAGED after re-arming", WAIT, |r| r.state() == 1);
    let t_armed = rig.sim_time();
    let trace = rig.record_until(t_armed + 20.0);
    let worst = worst_error(&trace[trace.len() / 2..]);
    let rows = rig.stop_daemon();
    // IDLE never commands (a row's PWM is 0 when nothing was sent).
    let commanded_while_idle = rows.iter().filter(|r| r.state == 0 && r.pwm_s != 0).count();
    report(&format!(
        "autopilot reboot (2 s boot): IDLE {idle_after:.2} s after, {commanded_while_idle} commands while IDLE, stern output {stern:?} meanwhile, holding again within {:.2} cm",
        100.0 * worst
    ));
    assert_eq!(commanded_while_idle, 0);
    assert!(worst < 0.05, "{worst:.3} m");
}

#[test]
fn a_stern_plane_jammed_at_five_degrees_latches_a_failsafe_that_rises_on_buoyancy() {
    let _one = serial();
    let mut rig = holding(&[]);
    // Trimmed slightly positive as a vehicle is (DSTO's B − W = 3.34 N, docs/reference/auv-model.md §2.5):
    // with fins that do not answer, its buoyancy is the way up.
    rig.sitl.set_param("SIM_BUOYANCY", 3.34).unwrap();
    let now = rig.sim_time();
    rig.record_until(now + 30.0);
    assert_eq!(rig.state(), 1);
    rig.sitl.set_param("SIM_FIN_JAM_DEG", 5.0).unwrap();
    rig.sitl.set_param("SIM_FIN_STUCK", 2.0).unwrap();
    let t = rig.sim_time();
    let mut trace = Vec::new();
    let mut latched_at = None;
    while rig.sim_time() < t + 60.0 && latched_at.is_none() {
        let now = rig.sim_time();
        trace.extend(rig.record_until(now + 0.1));
        if rig.state() == 2 {
            latched_at = Some(rig.sim_time() - t);
        }
    }
    let latched_at = latched_at.expect("a FAILSAFE within 60 s of the jam");
    let worst = worst_error(&trace);
    // Latched: it stays (surfacing) while armed and enabled.
    let now = rig.sim_time();
    let after = rig.record_until(now + 60.0);
    assert_eq!(rig.state(), 2, "latched");
    let z_latch = trace.last().map_or(f64::NAN, |s| s.plant.depth());
    let z_end = after.last().map_or(f64::NAN, |s| s.plant.depth());
    let z_max = after
        .iter()
        .map(|s| s.plant.depth())
        .fold(z_latch, f64::max);
    let pitch_end = after
        .last()
        .map_or(f64::NAN, |s| s.plant.pitch().to_degrees());
    report(&format!(
        "stern plane jammed at +5 deg, after the latch: depth {z_latch:.2} m at the latch, deepest {z_max:.2} m, {z_end:.2} m 60 s later, pitch {pitch_end:.1} deg"
    ));
    let why = if said(&rig, "DH_FS_FIN_S") {
        "the stern plane does not answer (DH_FS_FIN_S)"
    } else if said(&rig, "DH_FS_TRACK") {
        "off its reference (DH_FS_TRACK)"
    } else if said(&rig, "DH_DEPTH_MAX") {
        "DH_DEPTH_MAX"
    } else if said(&rig, "DH_FS_PITCH") {
        "DH_FS_PITCH"
    } else {
        "(the STATUSTEXT was not received)"
    };
    report(&format!(
        "stern plane jammed at +5 deg: FAILSAFE latched after {latched_at:.1} s ({why}), depth off by {worst:.2} m by then"
    ));
    assert!(latched_at < 5.0, "{latched_at:.1} s");
    assert!(said(&rig, "DH_FS_FIN_S"), "{}", rig.all_texts());
    // The share of the plane's moment the daemon's pitch model found missing: a jam, most.
    let missing = depthhold_testkit::moment_missing(&rig.all_texts())
        .unwrap_or_else(|| panic!("no share said: {}", rig.all_texts()));
    report(&format!(
        "stern plane jammed at +5 deg: {missing:.0} % of its moment missing on the pitch model"
    ));
    assert!(missing > 50.0, "{missing} %");
    // Coasting a few metres along the jam while the propeller winds down (measured 3.0 m;
    // with the propeller on it was 43 m in 60 s), then rising on buoyancy.
    assert!(
        z_max < z_latch + 5.0,
        "deepest {z_max:.2} m after {z_latch:.2} m"
    );
    assert!(
        z_end < z_latch - 2.0,
        "{z_end:.2} m 60 s after {z_latch:.2} m"
    );
}
