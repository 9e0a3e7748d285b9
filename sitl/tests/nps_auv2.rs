//! The NPS AUV II plant (`sitl/models/nps-auv2.toml`, Healey & Lienard's form) against an
//! independent re-implementation of the same equations (`sitl/tests/data/nps_auv2_check.py`,
//! numpy, written from docs/reference/auv-model.md §4 and MSS `npsauv.m`; it reproduces MSS's derivative to
//! 4·10⁻¹⁶ on three states of MSS's own output). No published trim, step or turning numbers
//! for this vehicle were found (README "Other vehicles"), so these are the comparison: the
//! steady speed, the mass matrix, the linearised longitudinal and lateral eigenvalues, a trim
//! with 500 N of buoyancy, a +5° stern-plane step and 10° / 20° turning circles. Conditions of
//! the reference numbers: fins instant, shaft speed held, no current, RK4 at 100 Hz.

use depthhold_vehicle::plant::{
    ActuatorCommand, ActuatorLimits, Environment, Euler, Hull, InitialState, InputVar, Model,
    Plant, PlantConfig, PlantState, Propulsion, StateVar, linearise, trim_level_flight,
};
use nalgebra::{Complex, DMatrix, Vector3, Vector6};
use std::path::Path;

const DEEP: f64 = 100.0;
const STEP: f64 = 0.01;
const RPM_1500: f64 = 1500.0 / 60.0 * std::f64::consts::TAU;
/// η = 1 at 1500 rpm: u = 0.012 n.
const U_SS: f64 = 0.012 * RPM_1500;

fn nps() -> Model {
    Model::builtin("nps-auv2").expect("built in")
}

fn plant(initial: InitialState) -> Plant {
    Plant::new(
        nps(),
        PlantConfig {
            physics_rate_hz: 100.0,
            thrust: ActuatorLimits {
                min: 0.0,
                max: 1000.0,
                rate_limit: None,
                time_constant_s: 0.0,
            },
            ..PlantConfig::instant_actuators(30f64.to_radians())
        },
        initial,
    )
    .expect("valid plant")
}

fn close(what: &str, got: f64, expected: f64, tolerance: f64) {
    eprintln!("{what}: got {got:.6}, expected {expected} (±{tolerance})");
    assert!(
        (got - expected).abs() <= tolerance,
        "{what}: got {got}, expected {expected} ± {tolerance}"
    );
}

fn eigenvalues(a: &DMatrix<f64>) -> Vec<Complex<f64>> {
    let mut values: Vec<_> = a.clone().complex_eigenvalues().iter().copied().collect();
    values.sort_by(|x, y| y.re.total_cmp(&x.re).then(y.im.total_cmp(&x.im)));
    values
}

fn level(plant: &Plant, speed: f64) -> PlantState {
    let mut s = *plant.state();
    s.position_ned = Vector3::new(0.0, 0.0, DEEP);
    s.attitude = Euler::default().to_quaternion();
    s.nu = Vector6::new(speed, 0.0, 0.0, 0.0, 0.0, 0.0);
    s.thrust_n = plant.model().shaft_thrust(RPM_1500);
    s
}

#[test]
fn the_shipped_file_is_the_built_in_model_in_the_healey_lienard_form() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("models");
    let from_disk = Model::by_name("nps-auv2", &dir).expect("load");
    assert_eq!(from_disk, nps());
    let model = nps();
    let Hull::HealeyLienard(h) = model.hull() else {
        panic!("nps-auv2 must be the healey-lienard form");
    };
    assert_eq!(nps().hull().form(), "healey-lienard");
    assert_eq!(h.L, 5.3);
    // A Prestero key is not one of this form's, and the error lists the form's own keys.
    let mut model = nps();
    let error = model
        .set("M_uuds", -1.0)
        .expect_err("not a key of the form");
    let text = error.to_string();
    assert!(text.contains("M_uuds") && text.contains("M_ds"), "{text}");
    assert!(model.set("M_ds", -0.05).is_ok());
    assert!(
        model.set("Cd0", -1.0).is_err(),
        "a drag coefficient must be positive"
    );
    // A file with an unknown form is refused, naming the line.
    let text = "[model]\nname = \"x\"\nform = \"fossen\"\n[coefficients]\n";
    let error = Model::parse(text, "x.toml").expect_err("unknown form");
    assert!(error.to_string().starts_with("x.toml:3:"), "{error}");
}

#[test]
fn mass_matrix_and_the_pitch_numbers_of_section_4() {
    let m = nps().mass_matrix();
    // m_q = I_y − ½ρL⁵ M_q̇ = 13 587 + 36 435 (docs/reference/auv-model.md §4).
    close("m_q (kg m²)", m[(4, 4)], 50_022.3, 0.1);
    close("M11 (kg)", m[(0, 0)], 5443.43 + 76_299.5 * 7.6e-3, 0.1);
    close("M33 (kg)", m[(2, 2)], 5443.43 + 76_299.5 * 0.24, 0.5);
    // The products of inertia couple roll, pitch and yaw; the matrix is symmetric.
    assert!((m - m.transpose()).abs().max() < 1e-9);
    assert_eq!(m[(3, 4)], 13.58);
    // The dimensional stern-plane moment per u² (the law's F_s): ½ρL³ M_δs.
    let model = nps();
    let plant = plant(InitialState::at_depth(DEEP, U_SS));
    let at = level(&plant, U_SS);
    let lin = linearise(
        &plant,
        &at,
        &Environment::calm(),
        &[StateVar::Q],
        &[InputVar::Stern],
    );
    let f_s = lin.b[(0, 0)] * m[(4, 4)] / (U_SS * U_SS);
    eprintln!("{}: F_s ≈ {f_s:.1} kg/rad", model.name());
    // Through the whole mass matrix (the heave coupling Z_q̇, M_ẇ) the reference's ∂q̇/∂δs.
    close("∂q̇/∂δs (1/s²)", lin.b[(0, 0)], -0.215006, 2e-5);
}

#[test]
fn at_fifteen_hundred_rpm_it_holds_the_speed_of_eta_one() {
    let mut plant = plant(InitialState::at_depth(DEEP, U_SS));
    let command = ActuatorCommand {
        stern_rad: 0.0,
        rudder_rad: 0.0,
        propulsion: Propulsion::ShaftSpeed(RPM_1500),
    };
    for _ in 0..2000 {
        plant
            .step(STEP, &command, &Environment::calm())
            .expect("step");
    }
    let s = plant.state();
    close("u after 20 s (m/s)", s.nu[0], 1.88496, 1e-5);
    close("depth change (m)", s.depth() - DEEP, 0.0, 1e-6);
    close("pitch (deg)", s.euler().pitch.to_degrees(), 0.0, 1e-6);
}

#[test]
fn linearised_eigenvalues_match_the_independent_computation() {
    let plant = plant(InitialState::at_depth(DEEP, U_SS));
    let at = level(&plant, U_SS);
    use StateVar::*;
    let longitudinal = linearise(&plant, &at, &Environment::calm(), &[U, W, Q, Pitch], &[]);
    let values = eigenvalues(&longitudinal.a);
    eprintln!("longitudinal eigenvalues: {values:?}");
    // Reference: −0.675917 ± 0.152548j, −0.0467922, −0.0346908 — every one stable (the
    // metacentric height z_g = 6.1 cm and the fin-stabilised hull, unlike REMUS's). With
    // MSS's sign of the rigid-body heave term m u q: −0.660511 ± 0.563748j, −0.0346885,
    // −0.0297950.
    let expected = [(-0.0346908, 0.0), (-0.0467922, 0.0), (-0.675917, 0.152548)];
    for (re, im) in expected {
        let found = values
            .iter()
            .find(|v| (v.re - re).abs() < 2e-4 && (v.im.abs() - im).abs() < 2e-4);
        assert!(found.is_some(), "no eigenvalue {re} ± {im}j in {values:?}");
    }
    let lateral = linearise(&plant, &at, &Environment::calm(), &[V, P, R, Roll], &[]);
    let values = eigenvalues(&lateral.a);
    eprintln!("lateral eigenvalues: {values:?}");
    for re in [-0.195471, -0.515310, -0.699290, -1.47833] {
        assert!(
            values
                .iter()
                .any(|v| (v.re - re).abs() < 2e-4 && v.im.abs() < 2e-4),
            "no eigenvalue {re} in {values:?}"
        );
    }
}

#[test]
fn trim_with_five_hundred_newtons_of_buoyancy() {
    let plant = plant(InitialState::at_depth(DEEP, U_SS));
    let light = Environment {
        buoyancy_offset_n: 500.0,
        ..Environment::calm()
    };
    let trim = trim_level_flight(&plant, U_SS, DEEP, &light).expect("trim");
    close("trim w (m/s)", trim.w_m_s, -0.040212, 2e-6);
    close("trim θ (deg)", trim.pitch_rad.to_degrees(), -1.22211, 5e-5);
    close("trim δs (deg)", trim.stern_rad.to_degrees(), -2.61177, 5e-5);
    let rpm_trim = 1520.73 / 60.0 * std::f64::consts::TAU;
    let thrust = plant.model().shaft_thrust(rpm_trim);
    close("trim thrust (N)", trim.thrust_n, thrust, 0.01);
}

#[test]
fn a_five_degree_stern_plane_step_dives_as_the_reference_does() {
    let mut plant = plant(InitialState::at_depth(DEEP, U_SS));
    let command = ActuatorCommand {
        stern_rad: 5f64.to_radians(),
        rudder_rad: 0.0,
        propulsion: Propulsion::ShaftSpeed(RPM_1500),
    };
    let mut pitch = Vec::new();
    for step in 1..=1000 {
        plant
            .step(STEP, &command, &Environment::calm())
            .expect("step");
        if step % 100 == 0 {
            pitch.push(plant.state().euler().pitch.to_degrees());
        }
    }
    let s = plant.state();
    // Reference (the same equations): θ(1, 3, 5 s) −0.412636°, −2.35642°, −4.52160°,
    // z(10 s) 1.30913 m, u(10 s) 1.86229 m/s. MSS's cross-flow moment instead: −4.52282° and
    // 1.30965 m (0.03 %); MSS's rigid-body signs as well: −3.77446° and 1.22844 m.
    close("θ(1 s) (deg)", pitch[0], -0.412636, 2e-4);
    close("θ(3 s) (deg)", pitch[2], -2.35642, 5e-4);
    close("θ(5 s) (deg)", pitch[4], -4.52160, 1e-3);
    close("z(10 s) (m)", s.depth() - DEEP, 1.30913, 5e-4);
    close("u(10 s) (m/s)", s.nu[0], 1.86229, 5e-5);
}

#[test]
fn turning_circles_at_ten_and_twenty_degrees_of_rudder() {
    // Reference after 200 s (stern plane 0): r −3.13863 / −4.48914 °/s, speed 1.64563 /
    // 1.31867 m/s, 2U/|r| 60.08 / 33.66 m (the 180° heading change 60.21 / 33.46 m across),
    // roll 1.992 / 3.480°, 10.85 / 15.47 m deeper (the hull sinks nose-down in a turn).
    for (rudder_deg, r_dps, speed, roll_deg, sink_m) in [
        (10.0, -3.13863, 1.64563, 1.99156, 10.8516),
        (20.0, -4.48914, 1.31867, 3.47982, 15.4732),
    ] {
        let mut plant = plant(InitialState::at_depth(DEEP, U_SS));
        let command = ActuatorCommand {
            stern_rad: 0.0,
            rudder_rad: f64::to_radians(rudder_deg),
            propulsion: Propulsion::ShaftSpeed(RPM_1500),
        };
        for _ in 0..20_000 {
            plant
                .step(STEP, &command, &Environment::calm())
                .expect("step");
        }
        let s = plant.state();
        let u = s.nu.fixed_rows::<3>(0).norm();
        let r = s.nu[5].to_degrees();
        let what = format!("δr {rudder_deg}°");
        close(&format!("{what}: r (°/s)"), r, r_dps, 2e-3);
        close(&format!("{what}: speed (m/s)"), u, speed, 1e-4);
        close(
            &format!("{what}: diameter 2U/|r| (m)"),
            2.0 * u / r.to_radians().abs(),
            2.0 * speed / r_dps.to_radians().abs(),
            0.05,
        );
        close(
            &format!("{what}: roll (°)"),
            s.euler().roll.to_degrees(),
            roll_deg,
            5e-3,
        );
        close(&format!("{what}: sink (m)"), s.depth() - DEEP, sink_m, 0.02);
    }
}

fn scenario(name: &str) -> depthhold_vehicle::scenario::Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenarios/{name}.toml"));
    depthhold_vehicle::scenario::Scenario::load(&path).expect("scenario")
}

#[test]
fn the_daemons_law_holds_the_nps_auv2_with_its_own_parameters_and_not_with_remus_ones() {
    use depthhold_sitl::sim;
    // params/nps-auv2.parm on the dive, the 500 N buoyancy and trajectory 2 (10 + 5 sin 0.1 t).
    let dive = sim::run(&scenario("nps-auv2-dive")).expect("run").metrics;
    let light = sim::run(&scenario("nps-auv2-buoyancy"))
        .expect("run")
        .metrics;
    let sine_scenario = scenario("nps-auv2-sine");
    let sine = sim::run(&sine_scenario).expect("run").metrics;
    eprintln!(
        "nps-auv2: dive RMS {:.2} cm (overshoot {:.1} %), 500 N light RMS {:.2} cm (steady {:+.2} cm), \
         sine RMS {:.2} cm (max pitch {:.1}°, fins saturated {:.1} %)",
        dive.rms_m * 100.0,
        dive.overshoot_pct.unwrap_or(0.0),
        light.rms_m * 100.0,
        light.steady_err_m * 100.0,
        sine.rms_m * 100.0,
        sine.max_pitch_deg,
        sine.fin_sat_pct
    );
    for m in [&dive, &light, &sine] {
        assert!(!m.diverged);
    }
    assert!(dive.rms_m < 0.02 && dive.overshoot_pct.unwrap_or(0.0) < 5.0);
    assert!(light.rms_m < 0.02 && light.steady_err_m.abs() < 0.01);
    assert!(sine.rms_m < 0.05 && sine.fin_sat_pct < 10.0);

    // The same vehicle under REMUS's parameters (params/remus100.parm over the daemon's
    // defaults: m_q, F_s, thrust limit and Θ0 of a 30 kg vehicle) cannot follow the sine.
    let mut remus = depthhold::params::ParamStore::daemon();
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../params/remus100.parm");
    depthhold::params::file::load(&file, &mut remus).expect("remus100.parm");
    for key in ["DH_SURF_PRESS", "DH_SPEC_GRAV"] {
        let value = sine_scenario.control.params.get(key);
        remus.set(key, value).expect("calibration");
    }
    let wrong = sim::run_with(&sine_scenario, &remus).expect("run").metrics;
    eprintln!(
        "nps-auv2 sine under REMUS's parameters: RMS {:.1} cm",
        wrong.rms_m * 100.0
    );
    assert!(
        wrong.rms_m > 10.0 * sine.rms_m,
        "{} vs {}",
        wrong.rms_m,
        sine.rms_m
    );
}

/// Kicked (docs/control-law.md, "The envelope"): 32 starts of the NPS AUV II in a 10 m hold —
/// pitch ±5, ±9°, pitch rate ±3, ±6°/s, 0.4 m off either way, at 1.45 m/s — on its own
/// parameters, scored from 150 s. With the robust gain DH_CQ at 3000 N m, more than the stern
/// plane's whole moment, 17 of them cycled, the plane banging between its ±20° (RMS 10.45 cm
/// median, fins saturated 83 %); at the file's 1500 N m every start settles, as the PID peer's do.
#[test]
fn every_kicked_start_of_the_nps_auv2_settles_without_a_pitch_cycle() {
    use depthhold::control::Law;
    use depthhold::params::key;
    use depthhold_sitl::sim;
    let base = scenario("nps-auv2-kicked");
    let mut worst: (f64, f64, String) = (0.0, 0.0, String::new());
    for pitch in [-9.0_f64, -5.0, 5.0, 9.0] {
        for q in [-6.0_f64, -3.0, 3.0, 6.0] {
            for depth in [9.6, 10.4] {
                let mut s = base.clone();
                let thrust = s.vehicle.initial.thrust_n;
                s.vehicle.initial = InitialState::at_depth(depth, 1.45).with_attitude(Euler::new(
                    0.0,
                    pitch.to_radians(),
                    0.0,
                ));
                s.vehicle.initial.nu[4] = q.to_radians();
                s.vehicle.initial.thrust_n = thrust;
                let name = format!("pitch {pitch}°, q {q}°/s, {depth} m");
                let m = sim::run(&s).expect("run").metrics;
                let mut pid = s.control.params.clone();
                pid.set(key::DH_LAW, Law::Pid.param_value() as f32).unwrap();
                let peer = sim::run_with(&s, &pid).expect("run").metrics;
                assert!(
                    !m.diverged && m.rms_m < 0.01 && m.fin_sat_pct < 5.0,
                    "{name}: RMS {:.2} cm, fins saturated {:.1} % (the PID peer {:.2} cm)",
                    100.0 * m.rms_m,
                    m.fin_sat_pct,
                    100.0 * peer.rms_m
                );
                if m.rms_m > worst.0 {
                    worst = (m.rms_m, peer.rms_m, name);
                }
            }
        }
    }
    eprintln!(
        "nps-auv2 kicked starts: worst RMS {:.2} cm ({}; the PID peer {:.2} cm)",
        100.0 * worst.0,
        worst.2,
        100.0 * worst.1
    );
}
