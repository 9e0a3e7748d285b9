//! Altitude hold (DH_MODE 1) in the offline simulator: the daemon's Pilot following the
//! seafloor of `sitl/scenarios/altitude-slope.toml` (1:10) and `altitude-step.toml` (2 m)
//! from the downward rangefinder, with the backstepping law and the PID; what a noisy sonar
//! (outliers, dropouts, latency) does to it; and what it does on a slope steeper than the
//! reference may climb; and DH_ALT_MIN as depth hold's floor. The figures go to stderr.

use crate::daemon_support::report;
use depthhold::control::Law;
use depthhold::params::key;
use depthhold_sitl::sim::{self, SimRun};
use depthhold_vehicle::scenario::Scenario;
use std::path::{Path, PathBuf};

fn path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenarios/{name}.toml"))
}

/// A shipped scenario with `edit` applied to its text (same directory, so its params load).
fn scenario(name: &str, edit: impl Fn(String) -> String) -> Scenario {
    let p = path(name);
    let text = edit(std::fs::read_to_string(&p).unwrap());
    Scenario::parse(&text, &p).unwrap_or_else(|e| panic!("{e}"))
}

fn fly(s: &Scenario, law: Law) -> SimRun {
    let mut params = s.control.params.clone();
    params.set(key::DH_LAW, law.param_value() as f32).unwrap();
    sim::run_with(s, &params).unwrap_or_else(|e| panic!("{}: {e}", s.name))
}

fn figures(what: &str, run: &SimRun) -> String {
    let m = &run.metrics;
    format!(
        "altitude: {what}, {}: altitude RMS {:.1} cm (max {:.1} cm), lowest {:.2} m, shaped reference tracked to {:.2} cm",
        sim::law_name(run.law),
        100.0 * m.rms_m,
        100.0 * m.max_abs_err_m,
        m.min_alt_m.unwrap_or(f64::NAN),
        100.0 * m.rms_track_m
    )
}

/// The first time from `t0` after which the altitude error stays within `band` (m).
fn settled_after(run: &SimRun, t0: f64, band: f64) -> f64 {
    let last_out = run
        .rows
        .iter()
        .filter(|r| r.t >= t0 && r.error().abs() > band)
        .map(|r| r.t)
        .fold(t0, f64::max);
    last_out - t0
}

#[test]
fn over_a_1_in_10_slope_and_a_2_m_step_both_laws_keep_their_altitude() {
    let slope = scenario("altitude-slope", |t| t);
    let step = scenario("altitude-step", |t| t);
    for law in [Law::Backstepping, Law::Pid] {
        let run = fly(&slope, law);
        report(&figures("1:10 slope", &run));
        let m = &run.metrics;
        assert!(!m.diverged);
        // The bottom rises 0.15 m/s; the reference follows it under DH_DZ_ACC and
        // DH_DZ_JERK, so the altitude lags by some decimetres while the climb starts.
        assert!(m.rms_m < 0.3, "{}", figures("slope", &run));
        assert!(m.min_alt_m.unwrap() > 4.3, "{}", figures("slope", &run));
        let run = fly(&step, law);
        report(&figures("2 m step", &run));
        let m = &run.metrics;
        // The step takes 2 m of altitude at once (3 m left): the floor is not reached, and
        // the hold is back within 10 cm of 5 m 15 s after it.
        assert!(m.min_alt_m.unwrap() > 2.8, "{}", figures("step", &run));
        let t_step = run
            .rows
            .iter()
            .find(|r| r.error() > 1.0)
            .map(|r| r.t)
            .expect("the step shows");
        let settle = settled_after(&run, t_step, 0.1);
        report(&format!(
            "altitude: 2 m step, {}: within 10 cm again {settle:.1} s after it",
            sim::law_name(law)
        ));
        assert!(settle < 15.0, "{settle} s");
    }
    // The law's share: the backstepping law tracks the shaped reference closer than the PID.
    let (b, p) = (fly(&step, Law::Backstepping), fly(&step, Law::Pid));
    assert!(
        b.metrics.rms_track_m < p.metrics.rms_track_m,
        "{} vs {}",
        b.metrics.rms_track_m,
        p.metrics.rms_track_m
    );
}

#[test]
fn a_sonar_with_outliers_dropouts_and_latency_does_not_drive_it_into_the_bottom() {
    // 5 % of the readings off by up to ±8 m, 10 % lost, 0.3 s late (the delays SURFTRAK
    // users report).
    let noisy = scenario("altitude-step", |t| {
        t.replace(
            "[rangefinder]",
            "[rangefinder]\noutlier_rate = 0.05\noutlier_m = 8.0\ndropout = 0.1\nlatency_s = 0.3",
        )
    });
    let clean = fly(&scenario("altitude-step", |t| t), Law::Backstepping);
    for law in [Law::Backstepping, Law::Pid] {
        let run = fly(&noisy, law);
        report(&figures("2 m step, noisy sonar", &run));
        let m = &run.metrics;
        assert!(m.min_alt_m.unwrap() > 2.8, "{}", figures("noisy", &run));
        assert!(
            m.rms_m < 1.3 * clean.metrics.rms_m,
            "{} vs clean {}",
            figures("noisy", &run),
            clean.metrics.rms_m
        );
    }
}

#[test]
fn a_slope_steeper_than_the_reference_may_climb_is_not_followed() {
    // The reference climbs at DH_DZ_MAX at most (0.5 m/s on REMUS): a 1:4 slope at 1.5 m/s
    // rises 0.375 m/s and is followed; a 1:2 one rises 0.75 m/s and is not — the floor
    // (DH_ALT_MIN) asks for more climb than the limit gives, and the vehicle reaches the
    // bottom. A downward beam cannot see the slope ahead: on such ground, fly higher.
    let steep = |slope: f64, end: f64| {
        scenario("altitude-slope", move |t| {
            t.replace("slope = -0.1", &format!("slope = {slope}"))
                .replace("end_m = 220.0", &format!("end_m = {end}"))
        })
    };
    let climbable = fly(&steep(-0.25, 148.0), Law::Backstepping);
    report(&figures("1:4 slope", &climbable));
    assert!(climbable.metrics.min_alt_m.unwrap() > 3.0);
    let too_steep = fly(&steep(-0.5, 124.0), Law::Backstepping);
    report(&figures("1:2 slope", &too_steep));
    assert!(too_steep.metrics.min_alt_m.unwrap() < 0.5);
    let climb = too_steep
        .rows
        .windows(2)
        .map(|w| -(w[1].z_d - w[0].z_d) / (w[1].t - w[0].t))
        .fold(0.0, f64::max);
    assert!(climb <= 0.5 + 1e-6, "reference climbed at {climb} m/s");
}

/// Depth hold (DH_MODE 0) at 15 m over the shoaling seafloor, the rangefinder on and
/// DH_ALT_FLOOR 1: DH_ALT_MIN is a floor there too — the reference climbs to stay 1.5 m over
/// the bottom and holds 6.5 m over the 8 m shelf, the vehicle never nearer it than 1 m (1.23 m
/// measured: the reference climbs with the slope at its limits, a little behind it). With
/// DH_ALT_FLOOR 0 (the default) it flies on at 15 m through the seafloor (the plant has no
/// bottom to stop it), as depth hold did before.
#[test]
fn in_depth_hold_dh_alt_min_is_a_floor_over_the_seafloor() {
    let s = scenario("altitude-slope", |t| {
        t.replace(
            "DH_MODE = 1",
            "DH_MODE = 0\nDH_DEPTH = 15\nDH_ALT_FLOOR = 1",
        )
    });
    let run = fly(&s, Law::Backstepping);
    let lowest = run.metrics.min_alt_m.unwrap();
    report(&format!(
        "altitude: depth hold at 15 m over the 1:10 slope, DH_ALT_MIN 1.5: lowest {lowest:.2} m"
    ));
    assert!(lowest > 1.0, "{lowest:.2} m over the seafloor");
    let last = run.rows.last().unwrap();
    assert!(
        (last.z - 6.5).abs() < 0.1,
        "over the shelf at {:.2} m",
        last.z
    );
    let mut off = s.control.params.clone();
    off.set(key::DH_ALT_FLOOR, 0.0).unwrap();
    let run = sim::run_with(&s, &off).unwrap();
    assert!(
        run.metrics.min_alt_m.unwrap() < 0.0,
        "no floor: through the bottom"
    );
    assert!((run.rows.last().unwrap().z - 15.0).abs() < 0.1);
}
