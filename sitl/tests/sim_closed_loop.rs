//! The offline simulator as a user runs it: every shipped scenario loads, a seed names a run
//! byte for byte, and the closed loop (the daemon's Pilot and estimator on the REMUS plant)
//! does what the presets promise — and, where the paper's claims do not carry over to REMUS,
//! what it really does.

use depthhold::control::Law;
use depthhold::params::{Key, key};
use depthhold_sitl::sim::{self, SimRun};
use depthhold_sitl::study::overrides::Overrides;
use depthhold_vehicle::scenario::Scenario;
use std::path::{Path, PathBuf};

fn scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

fn load(name: &str) -> Scenario {
    let path = scenarios_dir().join(format!("{name}.toml"));
    Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn fly(scenario: &Scenario, law: Law) -> SimRun {
    let mut params = scenario.control.params.clone();
    params.set(key::DH_LAW, law.param_value() as f32).unwrap();
    sim::run_with(scenario, &params).unwrap_or_else(|e| panic!("{}: {e}", scenario.name))
}

fn csv_bytes(run: &SimRun) -> Vec<u8> {
    let mut out = Vec::new();
    sim::write_csv(&mut out, &run.rows).unwrap();
    out
}

#[test]
fn a_run_longer_than_its_record_can_hold_is_refused_by_name_before_it_flies() {
    let mut s = load("realistic-dive");
    s.duration_s = 1e9; // 32 years at 50 Hz: 1.5e13 bytes of record
    let err = sim::run(&s).expect_err("refused").to_string();
    assert!(
        err.contains("control ticks") && err.contains("a day at 50 Hz"),
        "{err}"
    );
    s.duration_s = f64::INFINITY;
    assert!(sim::run(&s).is_err());
}

#[test]
fn every_shipped_scenario_loads() {
    let mut names = Vec::new();
    for entry in std::fs::read_dir(scenarios_dir()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let s = Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
            assert!(s.duration_s > s.score_from_s, "{}", path.display());
            names.push(s.name);
        }
    }
    for wanted in [
        "paper-traj1",
        "paper-traj2",
        "paper-traj3",
        "realistic-traj1",
        "realistic-traj2",
        "realistic-traj3",
        "realistic-dive",
        "realistic-buoyancy",
        "realistic-current",
        "realistic-mismatch",
        "realistic-ramp",
    ] {
        assert!(names.iter().any(|n| n == wanted), "{wanted} is not shipped");
    }
}

#[test]
fn the_same_seed_gives_the_same_csv_bytes_and_another_seed_does_not() {
    let mut s = load("realistic-traj1");
    s.duration_s = 40.0;
    s.score_from_s = 10.0;
    let a = csv_bytes(&sim::run(&s).unwrap());
    let b = csv_bytes(&sim::run(&s).unwrap());
    assert!(a == b, "two runs with seed {} differ", s.seed());
    assert!(a.starts_with(sim::CSV_HEADER.as_bytes()));
    s.set_seed(s.seed() + 1);
    let c = csv_bytes(&sim::run(&s).unwrap());
    assert!(a != c, "a new seed changed nothing");
}

#[test]
fn realistic_trajectory_2_is_tracked_within_5_cm() {
    let s = load("realistic-traj2");
    let run = fly(&s, Law::Backstepping);
    let m = &run.metrics;
    assert!(!m.diverged);
    assert!(m.rms_m < 0.05, "RMS {} m", m.rms_m);
    // The docs/reference/auv-model.md §7.2 anchor with gains (1, 4, 40) is 2.3 cm; the tuned preset beats it.
    assert!(
        m.rms_m < 0.023,
        "RMS {} m does not beat the 2.3 cm anchor",
        m.rms_m
    );
    assert!(m.max_pitch_deg < 30.0 && m.fin_sat_pct < 10.0, "{m:?}");
}

#[test]
fn realistic_dive_reaches_and_holds_10_m() {
    let s = load("realistic-dive");
    let run = fly(&s, Law::Backstepping);
    let m = &run.metrics;
    let settle = m.settle_s.expect("it settles");
    // Anchors (docs/reference/auv-model.md §7.2, gains (1, 4, 40)): 7.2 % overshoot, 25.7 s to settle.
    assert!(settle < 25.7, "settles at {settle} s");
    assert!(m.overshoot_pct.unwrap() < 7.2, "{m:?}");
    assert!(
        m.final_err_m.abs() < 0.02 && m.max_abs_err_m < 0.05,
        "{m:?}"
    );
    let last = run.rows.last().unwrap();
    assert!((last.z - 10.0).abs() < 0.02, "ends at {} m", last.z);
}

#[test]
fn a_ramp_is_flown_to_its_end_without_running_through_the_corner() {
    // 2 → 20 m at 0.25 m/s in a current: chasing the ramp through its corner put the
    // reference 0.43 m and the vehicle 0.40 m past 20 m (RMS 7.0 cm against the ramp from
    // 30 s); braking for the known end keeps both within a centimetre or two of it.
    let s = load("realistic-ramp");
    let run = fly(&s, Law::Backstepping);
    let deepest = |f: fn(&sim::Row) -> f64| run.rows.iter().map(f).fold(f64::MIN, f64::max);
    let (z_max, z_d_max) = (deepest(|r| r.z), deepest(|r| r.z_d));
    assert!(z_d_max <= 20.0 + 1e-9, "the reference went to {z_d_max} m");
    assert!(z_max < 20.03, "the vehicle went to {z_max} m");
    let m = &run.metrics;
    assert!(m.rms_m < 0.02 && m.max_abs_err_m < 0.10, "{m:?}");
    let last = run.rows.last().unwrap();
    assert!((last.z - 20.0).abs() < 0.02, "ends at {} m", last.z);
}

/// The previous preset's failure mode: on the mismatch case (fins 30 % weaker, Munk moment 30 %
/// stronger, pitch damping 30 % weaker than the law believes) the lowest-RMS gains fell into a
/// fin-saturated limit cycle with some seeds, and so did the PID peer with K_dtheta 3 s (84 and
/// 87 cm RMS on seeds 2 and 3). The tuned preset and the retuned peer hold on every seed.
#[test]
fn realistic_mismatch_never_limit_cycles_on_seeds_1_to_5() {
    let mut s = load("realistic-mismatch");
    for seed in 1..=5 {
        s.set_seed(seed);
        let m = fly(&s, Law::Backstepping).metrics;
        assert!(
            !m.diverged && m.fin_sat_pct < 2.0 && m.rms_m < 0.023 && m.max_pitch_deg < 30.0,
            "seed {seed}: {m:?}"
        );
        let m = fly(&s, Law::Pid).metrics;
        assert!(
            !m.diverged && m.fin_sat_pct < 2.0 && m.rms_m < 0.03 && m.max_pitch_deg < 30.0,
            "PID, seed {seed}: {m:?}"
        );
    }
}

/// Sensor noise (0.1° attitude, 0.005 rad/s gyro) reaches the stern plane through the gains.
/// Holding 10 m in still water after the dive, the tuned preset's command wanders by under
/// 1.5° (standard deviation; the previous preset: 2.8°) and its tick-to-tick rate is a fraction
/// of the previous preset's 178°/s RMS, so a servo is not worn by noise.
#[test]
fn the_stern_plane_is_not_worked_by_sensor_noise() {
    let s = load("realistic-dive");
    let m = fly(&s, Law::Backstepping).metrics;
    assert!(m.fin_std_deg < 1.5, "stern command std {}°", m.fin_std_deg);
    assert!(
        m.fin_rate_rms_dps < 80.0,
        "stern command rate RMS {}°/s",
        m.fin_rate_rms_dps
    );
}

/// The +7 N case. The PID's depth integral removes the offset; so does the backstepping law's
/// heave-bias estimate d̂ (step 1's `ż = −u0 sin θ + d`): holding depth against the buoyancy
/// needs a nose-down trim (−2.5°) with an upward heave speed w ≈ −0.067 m/s, which d̂ learns.
/// Without it (DH_GAMMA_Z = 0, the paper's step 1) the law reads that trim as a dive and settles
/// several cm shallow, since Θ̂ adapts pitch moments only.
#[test]
fn the_buoyancy_offset_is_removed_by_the_pid_and_by_backstepping() {
    let s = load("realistic-buoyancy");
    let pid = fly(&s, Law::Pid);
    assert!(
        pid.metrics.steady_err_m.abs() < 0.01,
        "PID steady error {} m",
        pid.metrics.steady_err_m
    );
    let bs = fly(&s, Law::Backstepping);
    let e = bs.metrics.steady_err_m;
    assert!(!bs.metrics.diverged && bs.metrics.fin_sat_pct < 10.0);
    assert!(e.abs() < 0.01, "backstepping steady error {e} m");
    let d_hat = bs.rows.last().unwrap().d_hat;
    assert!(
        (-0.09..-0.04).contains(&d_hat),
        "d̂ = {d_hat} m/s, not the trim's upward heave"
    );
    let mut paper_step_1 = s.control.params.clone();
    paper_step_1.set(key::DH_GAMMA_Z, 0.0).unwrap();
    let e = sim::run_with(&s, &paper_step_1)
        .unwrap()
        .metrics
        .steady_err_m;
    assert!(e < -0.03, "without d̂ the offset is gone too: {e} m");
}

/// On the paper preset (±60° fins, the paper's gains, its raw trajectories) both laws track
/// trajectory 2 within a few cm and the sin law does better; trajectory 3 is infeasible for
/// REMUS at 1.54 m/s (|ż_d| = 1.5 m/s needs |θ| ≈ 77°) and both laws lose it — the linearised
/// law is not worse there, because neither can fly it (see the report).
#[test]
fn paper_preset_trajectory_2_tracks_and_trajectory_3_defeats_both_laws() {
    let s = load("paper-traj2");
    let sin = fly(&s, Law::Backstepping);
    let lin = fly(&s, Law::Linearised);
    assert!(sin.metrics.rms_m < 0.05 && lin.metrics.rms_m < 0.05);
    assert!(
        sin.metrics.rms_m < lin.metrics.rms_m,
        "sin {} lin {}",
        sin.metrics.rms_m,
        lin.metrics.rms_m
    );
    let s = load("paper-traj3");
    for law in [Law::Backstepping, Law::Linearised] {
        let m = fly(&s, law).metrics;
        assert!(
            m.rms_m > 2.0,
            "{law:?} tracked an infeasible trajectory: {m:?}"
        );
        assert!(
            m.max_pitch_deg > 80.0 && m.fin_sat_pct > 50.0,
            "{law:?}: {m:?}"
        );
    }
}

#[test]
fn the_json_line_parses_and_has_every_key() {
    let out_dir = tempfile::tempdir().unwrap();
    let scenario = scenarios_dir().join("realistic-traj1.toml");
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_depthhold-sitl"))
        .args([
            "sim",
            scenario.to_str().unwrap(),
            "--json",
            "--seed",
            "3",
            "--set",
            "DH_K3=35",
        ])
        .arg("--out")
        .arg(out_dir.path())
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let stdout = String::from_utf8(output.stdout).unwrap();
    let last = stdout.lines().last().unwrap();
    let v: serde_json::Value = serde_json::from_str(last).unwrap();
    for key in [
        "rms_m",
        "max_abs_err_m",
        "final_err_m",
        "overshoot_pct",
        "settle_s",
        "max_pitch_deg",
        "fin_sat_pct",
        "diverged",
        "sim_s",
        "wall_s",
        "steady_err_m",
        "fin_std_deg",
        "fin_rate_rms_dps",
        "law",
        "seed",
    ] {
        assert!(v.get(key).is_some(), "{key} missing from {last}");
    }
    assert_eq!(v["seed"], 3);
    assert_eq!(v["law"], "backstepping");
    assert!(v["rms_m"].as_f64().unwrap() < 0.05);
    let csv = std::fs::read_to_string(out_dir.path().join("realistic-traj1.csv")).unwrap();
    assert!(
        csv.lines()
            .next()
            .unwrap()
            .ends_with(",d_hat_mps,x_m,seafloor_m")
    );
    let png = std::fs::read(out_dir.path().join("realistic-traj1.png")).unwrap();
    assert!(
        png.starts_with(b"\x89PNG") && png.len() > 50_000,
        "not a real plot"
    );
}

#[test]
fn bad_command_lines_are_refused_with_the_reason() {
    let scenario = scenarios_dir().join("realistic-traj1.toml");
    let run = |extra: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_depthhold-sitl"))
            .args([
                "sim",
                scenario.to_str().unwrap(),
                "--no-plot",
                "--out",
                "/nonexistent-dir-x/y",
            ])
            .args(extra)
            .output()
            .unwrap()
    };
    let o = run(&["--set", "DH_NOPE=1"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("DH_NOPE"));
    let o = run(&["--law", "fuzzy"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("fuzzy"));
}

/// Below the speed the preset was tuned at, with only DH_U0 changed: the adaptive law holds
/// within 3 cm (holds) / 5 cm (sines) and no worse than the PID peer. Before the heave-bias
/// gain followed the speed and the cross term was bounded at 0.1 m, the 1.0 m/s sine
/// limit-cycled at 45 cm with the fin saturated 64 % of the time (the PID: 1.6 cm); with the
/// gain fixed and the old 0.5 m bound it still does, and either cure alone ends the cycle.
#[test]
fn a_slower_vehicle_holds_with_only_its_speed_changed() {
    for (name, bound) in [
        ("realistic-slow-step", 0.03),
        ("realistic-slow-sine", 0.05),
        ("realistic-slow-current", 0.05),
    ] {
        let s = load(name);
        let ours = fly(&s, Law::Backstepping).metrics;
        let pid = fly(&s, Law::Pid).metrics;
        assert!(!ours.diverged && ours.rms_m < bound, "{name}: {ours:?}");
        assert!(
            ours.rms_m <= 1.0 * pid.rms_m.max(0.005),
            "{name}: {:.2} cm against the PID's {:.2} cm",
            100.0 * ours.rms_m,
            100.0 * pid.rms_m
        );
    }
    let s = load("realistic-slow-sine");
    let with = |changes: &[(Key, f32)]| {
        let mut p = s.control.params.clone();
        for &(k, v) in changes {
            p.set(k, v).unwrap();
        }
        sim::run_with(&s, &p).unwrap().metrics
    };
    let before = with(&[(key::DH_GZ_SPD, 0.0), (key::DH_X1_BOUND, 0.5)]);
    assert!(
        before.rms_m > 0.2 && before.fin_sat_pct > 30.0,
        "the fixed gain with the 0.5 m bound no longer limit-cycles: {before:?}"
    );
    for (cure, change) in [
        ("the 0.1 m bound (gain fixed)", (key::DH_GZ_SPD, 0.0)),
        ("the scheduled gain (bound 0.5 m)", (key::DH_X1_BOUND, 0.5)),
    ] {
        let m = with(&[change]);
        assert!(
            m.rms_m < 0.05 && m.fin_sat_pct < 10.0,
            "{cure} alone: {m:?}"
        );
    }
}

/// A weak propeller against a head current: slow over ground, at speed through the water. The
/// speed gate reads the water speed too, so the step is flown; held at the measured depth as
/// before, the vehicle stayed at 5 m. The gate closed for good (DH_SPD_GATE 1: "as fast as
/// DH_U0", at 3 m/s) keeps the vehicle within GATE_BAND (1 m) of the depth it closed at.
#[test]
fn a_weak_propeller_in_a_head_current_still_flies_the_step() {
    let s = load("realistic-weak-propeller");
    let run = fly(&s, Law::Backstepping);
    assert!(run.metrics.rms_m < 0.03, "{:?}", run.metrics);
    let ground = run.rows.last().unwrap().u;
    assert!(
        ground < 0.8 * 1.54,
        "{ground} m/s over ground: not under the gate"
    );
    let mut closed = s.control.params.clone();
    closed.set(key::DH_SPD_GATE, 1.0).unwrap();
    closed.set(key::DH_U0, 3.0).unwrap();
    let run = sim::run_with(&s, &closed).unwrap();
    let drift = run
        .rows
        .iter()
        .filter(|r| r.t >= 1.0)
        .map(|r| (r.z_d - 5.0).abs().max((r.z - 5.0).abs() - 0.1))
        .fold(0.0, f64::max);
    assert!(drift <= 1.0 + 1e-9, "{drift} m from where the gate closed");
}

/// A heavy vehicle engaged at rest at the surface gets up to speed under the speed gate,
/// level, and then dives and holds; it never pitches past the pitch limit (it used to stall at
/// 42° at the surface, holding there at 0.46 m/s).
#[test]
fn a_heavy_vehicle_engaged_at_rest_gets_up_to_speed_and_dives() {
    let s = load("realistic-heavy-start");
    let m = fly(&s, Law::Backstepping).metrics;
    assert!(m.rms_m < 0.03 && m.max_pitch_deg < 33.0, "{m:?}");
}

/// A light vehicle diving from the surface: the pitch stays within DH_PITCH_MAX + 3°.
#[test]
fn a_light_vehicle_dives_without_passing_the_pitch_limit() {
    let s = load("realistic-light-dive");
    let limit = f64::from(s.control.params.get(key::DH_PITCH_MAX));
    let m = fly(&s, Law::Backstepping).metrics;
    assert!(m.rms_m < 0.03 && m.max_pitch_deg <= limit + 3.0, "{m:?}");
}

/// A heavy vehicle flown too slowly for its stern plane: it leaves its depth whatever the law;
/// with DH_SPD_AUTO the daemon raises the speed (within DH_U_MAX) until the plane trims at
/// 60 % of its travel, and holds.
#[test]
fn dh_spd_auto_raises_the_speed_of_a_vehicle_its_fins_cannot_carry() {
    let s = load("realistic-slow-heavy");
    let plain = fly(&s, Law::Backstepping);
    assert!(plain.metrics.rms_m > 1.0, "{:?}", plain.metrics);
    let mut auto = s.control.params.clone();
    auto.set(key::DH_SPD_AUTO, 1.0).unwrap();
    let run = sim::run_with(&s, &auto).unwrap();
    let u = run.rows.last().unwrap().u;
    let u_max = f64::from(auto.get(key::DH_U_MAX));
    assert!(run.metrics.rms_m < 0.03, "{:?}", run.metrics);
    assert!(u > 1.2 && u <= u_max, "flying {u} m/s");
}

/// Light hulls that float and that DH_SPD_AUTO speeds up until their plane pitches them under
/// (Monte-Carlo draws 144 and 279, their coefficients perturbed): each breaks free of the
/// surface, dives and holds, its pitch within DH_PITCH_MAX + 3°. Before (29) counted the plane
/// at the speed flown, the barrier's brake at a share of the plane and the plane moved toward
/// its stop against a pitch past the limit: 33.4° and 33.5°.
#[test]
fn light_hulls_sped_up_by_dh_spd_auto_break_free_of_the_surface_within_the_pitch_limit() {
    use depthhold_sitl::study::SEED;
    use depthhold_sitl::study::montecarlo::{Draw, FAIL_RMS_M, Reference, scenario};
    for index in [144, 279] {
        let draw = Draw::new(SEED, index, depthhold_vehicle::plant::Coefficients::KEYS);
        let none = Overrides::none();
        let s = scenario(SEED, &draw, Reference::Dive, Law::Backstepping, &none).unwrap();
        let mut p = s.control.params.clone();
        let limit = f64::from(p.get(key::DH_PITCH_MAX));
        let plain = sim::run_with(&s, &p).unwrap().metrics;
        assert!(plain.rms_m > 1.0, "draw {index} dives without: {plain:?}");
        p.set(key::DH_SPD_AUTO, 1.0).unwrap();
        let m = sim::run_with(&s, &p).unwrap().metrics;
        assert!(
            !m.diverged && m.rms_m < FAIL_RMS_M && m.max_pitch_deg <= limit + 3.0,
            "draw {index}: {m:?}"
        );
    }
}

/// The rudder's slow swing from `t0` on: the peak-to-peak of its 1 s running mean (rad), so
/// sensor noise, which the fins' lag already smooths, does not count; a limit cycle does.
fn rudder_swing(run: &SimRun, t0: f64) -> f64 {
    let rudder: Vec<f64> = run
        .rows
        .iter()
        .filter(|r| r.t >= t0)
        .map(|r| r.rudder)
        .collect();
    let n = 50; // 1 s of 50 Hz ticks
    let means = rudder.windows(n).map(|w| w.iter().sum::<f64>() / n as f64);
    let (lo, hi) = means.fold((f64::MAX, f64::MIN), |(lo, hi), m| (lo.min(m), hi.max(m)));
    hi - lo
}

/// Above the tuning speed with a slow, weak rudder (2.2 m/s, 0.2 s of fin lag, 70 % of its
/// lift): the heading settles without a limit cycle and the depth holds. With the yaw-rate gain
/// fixed (DH_KR_SPD 0, the 2/s of before) the rudder swung ±5 deg at 9 s, and it still does.
#[test]
fn a_slow_weak_rudder_at_speed_settles_without_a_limit_cycle() {
    let s = load("realistic-fast-weak-rudder");
    let run = fly(&s, Law::Backstepping);
    let swing = rudder_swing(&run, 100.0).to_degrees();
    assert!(swing < 2.0, "the rudder swings {swing:.2} deg peak to peak");
    assert!(run.metrics.rms_m < 0.01, "{:?}", run.metrics);
    let mut fixed = s.control.params.clone();
    fixed.set(key::DH_KR, 2.0).unwrap();
    fixed.set(key::DH_KR_SPD, 0.0).unwrap();
    let run = sim::run_with(&s, &fixed).unwrap();
    let swing = rudder_swing(&run, 100.0).to_degrees();
    assert!(
        swing > 5.0,
        "the fixed gain no longer cycles: {swing:.2} deg"
    );
}

/// A 90 deg turn at 2.2 m/s, 10 m deep: the depth stays within 6 cm of the hold through it
/// (9.1 cm with the yaw-rate gain fixed at 2/s, which saturated the rudder) and the rudder is
/// settled once the turn is done.
#[test]
fn a_turn_at_speed_leaves_the_depth_hold_alone() {
    let s = load("realistic-fast-turn");
    let run = fly(&s, Law::Backstepping);
    let worst = run
        .rows
        .iter()
        .filter(|r| r.t >= 5.0)
        .map(|r| (r.z - r.z_d).abs())
        .fold(0.0, f64::max);
    assert!(worst < 0.06, "{:.2} cm off in the turn", 100.0 * worst);
    let swing = rudder_swing(&run, 40.0).to_degrees();
    assert!(
        swing < 2.0,
        "the rudder swings {swing:.2} deg after the turn"
    );
}

/// The cross term bounded at what the stern plane can brake (DH_X1_BOUND 0.1 m): Monte-Carlo
/// draw 89 (a 1.6 N heavy REMUS at 1.17 m/s, its coefficients perturbed) on the 2 → 30 m ramp
/// at 0.3 m/s. At the old 0.5 m the cross term asked more pitch rate than the plane could stop,
/// and the vehicle cycled ±30° in pitch (72 cm RMS, the plane at its limit 63 % of the time).
#[test]
fn a_perturbed_vehicle_follows_the_ramp_without_a_pitch_cycle() {
    use depthhold_sitl::study::SEED;
    use depthhold_sitl::study::montecarlo::{Draw, Reference, scenario};
    let draw = Draw::new(SEED, 89, depthhold_vehicle::plant::Coefficients::KEYS);
    let none = Overrides::none();
    let s = scenario(SEED, &draw, Reference::Ramp, Law::Backstepping, &none).unwrap();
    let with = |bound: f32| {
        let mut p = s.control.params.clone();
        p.set(key::DH_X1_BOUND, bound).unwrap();
        sim::run_with(&s, &p).unwrap().metrics
    };
    let now = with(0.1);
    assert!(
        now.rms_m < 0.1 && now.fin_sat_pct < 20.0 && now.max_pitch_deg < 30.0,
        "{now:?}"
    );
    let before = with(0.5);
    assert!(
        before.rms_m > 0.5 && before.fin_sat_pct > 40.0,
        "{before:?}"
    );
}

/// Step 1's dive speed on the shipped vehicle, against DH_U0 (DH_DIVE_FIT 0): through the
/// water (DH_KALPHA, DH_UW_DIVE, the fit off; off in the preset, see docs/control-law.md: the
/// shipped vehicle's surge model is its own) and fitted to the depth rate (the preset, on).
/// Either follows the sine in a 0.3 m/s head current and the sine in still water closer — the
/// water speed and the angle of attack's share are the depth rate a constant d̂ had to chase.
#[test]
fn step_1_at_the_water_speed_or_fitted_follows_the_sines_closer() {
    for (name, at_most) in [("realistic-current", 0.65), ("realistic-traj2", 0.7)] {
        let s = load(name);
        let mut p = s.control.params.clone();
        p.set(key::DH_DIVE_FIT, 0.0).unwrap();
        let plain = sim::run_with(&s, &p).unwrap().metrics;
        p.set(key::DH_KALPHA, 0.14).unwrap();
        p.set(key::DH_UW_DIVE, 1.0).unwrap();
        let water = sim::run_with(&s, &p).unwrap().metrics;
        let fitted = sim::run_with(&s, &s.control.params).unwrap().metrics;
        for (how, m) in [("at the water speed", &water), ("fitted", &fitted)] {
            assert!(
                !m.diverged && m.rms_m < at_most * plain.rms_m,
                "{name}: {:.2} cm {how}, {:.2} cm at DH_U0",
                100.0 * m.rms_m,
                100.0 * plain.rms_m
            );
        }
    }
}
