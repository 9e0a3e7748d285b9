//! The scenario file contract: strict parsing with `file:line` errors naming the key, the
//! documented defaults, the overrides reaching the plant and the daemon parameters, and the
//! vehicle-only loader the MAVLink SITL uses.

use depthhold::control::Target;
use depthhold::params::key;
use depthhold_vehicle::plant::{Model, RollTorque};
use depthhold_vehicle::scenario::{Scenario, ScenarioError, VehicleSetup};
use std::path::Path;

const FILE: &str = "test-scenario.toml";

fn parse(text: &str) -> Result<Scenario, ScenarioError> {
    Scenario::parse(text, Path::new(FILE))
}

/// The error text, asserted to name the file, the line and every fragment.
fn error_at(text: &str, line: usize, fragments: &[&str]) -> String {
    let e = parse(text)
        .expect_err("the scenario must be refused")
        .to_string();
    assert!(
        e.starts_with(&format!("{FILE}:{line}:")),
        "expected {FILE}:{line}: …, got: {e}"
    );
    for f in fragments {
        assert!(e.contains(f), "{e:?} does not mention {f:?}");
    }
    e
}

#[test]
fn an_unknown_key_is_named_with_its_line() {
    error_at("duration_s = 10.0\nseeed = 3\n", 2, &["seeed"]);
    error_at(
        "duration_s = 10.0\n[plant]\nbuoyancy_n = 1.0\nfin_maxx_deg = 3\n",
        4,
        &["fin_maxx_deg"],
    );
    error_at(
        "duration_s = 10.0\n[sensors]\ndepth_noise_m = 0.01\ndepth_nosie_m = 0.1\n",
        4,
        &["depth_nosie_m"],
    );
    error_at(
        "duration_s = 10.0\n[plant]\ninitial = { depth_m = 3.0, speed = 1.0 }\n",
        3,
        &["speed"],
    );
}

#[test]
fn an_unknown_coefficient_is_named_with_its_line() {
    let e = error_at(
        "duration_s = 10.0\n[plant.set]\nM_uw = 20.0\nM_qq = -3.0\n",
        4,
        &["M_qq"],
    );
    assert!(e.contains("unknown model coefficient"), "{e}");
    error_at(
        "duration_s = 10.0\n\n[plant.scale]\nM_uwx = 1.3\n",
        4,
        &["M_uwx"],
    );
}

#[test]
fn a_value_of_the_wrong_type_is_named_with_its_line() {
    error_at("name = \"x\"\nduration_s = \"long\"\n", 2, &["duration_s"]);
    error_at(
        "duration_s = 10.0\n[plant.set]\nM_uw = \"big\"\n",
        3,
        &["M_uw", "number"],
    );
    error_at(
        "duration_s = 10.0\n[set]\nDH_K1 = true\n",
        3,
        &["DH_K1", "number"],
    );
    error_at(
        "duration_s = 10.0\n[reference]\nkind = \"hold\"\ndepth_m = [1, 2]\n",
        4,
        &["depth_m"],
    );
}

#[test]
fn daemon_parameters_are_checked_by_name_range_and_line() {
    error_at(
        "duration_s = 1\n[set]\nDH_KK = 1.0\n",
        3,
        &["DH_KK", "no such"],
    );
    error_at(
        "duration_s = 1\n[set]\nDH_K1 = 1e9\n",
        3,
        &["DH_K1", "range"],
    );
    error_at(
        "duration_s = 1\n[set]\nDH_STATE = 1\n",
        3,
        &["DH_STATE", "read-only"],
    );
    let e = parse("duration_s = 1\nparams = [\"/nonexistent/x.parm\"]\n")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("/nonexistent/x.parm") && e.contains(":2:"),
        "{e}"
    );
}

#[test]
fn values_outside_their_rules_are_refused() {
    error_at("duration_s = -5.0\n", 1, &["duration_s", "positive"]);
    error_at(
        "duration_s = 10.0\nscore_from_s = 20.0\n",
        2,
        &["score_from_s"],
    );
    error_at("duration_s = 10.0\nseed = -1\n", 2, &["seed"]);
    error_at(
        "duration_s = 10.0\n[plant]\nroll_torque = \"sideways\"\n",
        3,
        &["roll_torque"],
    );
    error_at(
        "duration_s = 10.0\n[plant]\nmodel = \"nautilus\"\n",
        3,
        &["nautilus", "remus100"],
    );
    error_at("duration_s = 10.0\n[plant.set]\nW = -1.0\n", 3, &["W"]);
    error_at(
        "duration_s = 10.0\n[sensors]\npressure_dropout = 1.5\n",
        2,
        &["pressure_dropout", "probability"],
    );
    // A rate beyond any vehicle's would fly for hours: refused, not a hang.
    error_at(
        "duration_s = 10.0\ncontrol_rate_hz = 1e9\n",
        2,
        &["control_rate_hz", "1000 Hz"],
    );
    error_at(
        "duration_s = 10.0\n[plant]\nphysics_rate_hz = 1e7\n",
        3,
        &["physics_rate_hz", "10000 Hz"],
    );
    error_at(
        "duration_s = 10.0\n[sensors]\npressure_rate_hz = 5e6\n",
        2,
        &["pressure_rate_hz", "1000 Hz"],
    );
}

#[test]
fn reference_keys_must_fit_the_kind() {
    error_at(
        "duration_s = 1\n[reference]\nkind = \"hold\"\ndepth_m = 5.0\namplitude_m = 2.0\n",
        5,
        &["amplitude_m", "does not apply"],
    );
    error_at(
        "duration_s = 1\n[reference]\nkind = \"sine\"\ndepth_m = 5.0\n",
        2,
        &["amplitude_m", "required"],
    );
    error_at(
        "duration_s = 1\n[reference]\nkind = \"spiral\"\n",
        3,
        &["spiral"],
    );
    error_at(
        "duration_s = 1\n[reference]\nkind = \"hold\"\ndepth_m = -3.0\n",
        2,
        &["above the surface"],
    );
    let s = parse(
        "duration_s = 1\n[reference]\nkind = \"waypoints\"\npoints = [[0, 0], [10, 5], [30, 5]]\n",
    )
    .unwrap();
    assert_eq!(
        s.control.reference.unwrap().target,
        Target::Waypoints(vec![(0.0, 0.0), (10.0, 5.0), (30.0, 5.0)])
    );
}

#[test]
fn omitted_keys_take_the_documented_defaults() {
    let s = Scenario::parse("duration_s = 60\n", Path::new("sitl/scenarios/plain.toml")).unwrap();
    assert_eq!(s.name, "plain");
    assert_eq!((s.duration_s, s.score_from_s, s.seed()), (60.0, 0.0, 0));
    let v = &s.vehicle;
    assert_eq!(v.model.name(), "remus100");
    // At rest at the surface, the plant's default.
    let surface = depthhold_vehicle::plant::InitialState::at_surface(&Model::remus100(), 0.0);
    assert_eq!(v.initial, surface);
    assert_eq!(v.plant.stern.max, 15f64.to_radians());
    assert_eq!(v.plant.roll_torque, RollTorque::Propeller);
    assert!(v.pitch_disturbance.is_none() && v.dvl);
    assert_eq!(v.environment.buoyancy_offset_n, 0.0);
    // The daemon's defaults, with the estimator told the sensor's surface pressure.
    let p = &s.control.params;
    assert_eq!(
        p.get(key::DH_K3),
        depthhold::params::ParamStore::daemon().get(key::DH_K3)
    );
    assert_eq!(p.get(key::DH_SURF_PRESS), 1013.25);
    assert!((p.get(key::DH_SPEC_GRAV) - 1.0307).abs() < 1e-4);
    assert_eq!(s.control.rate_hz(), 50.0);
    assert_eq!(
        s.control.reference().target,
        Target::Hold {
            depth: f64::from(p.get(key::DH_DEPTH))
        }
    );
}

const FULL: &str = r#"
name = "full"
duration_s = 100.0
score_from_s = 20.0
seed = 7
control_rate_hz = 100.0
[set]
DH_K3 = 55.0
DH_LAW = 1
[plant]
model = "remus100-consistent"
buoyancy_n = 7.0
initial = { depth_m = 12.0, u_mps = 1.5, pitch_deg = 5.0, heading_deg = 90.0 }
fin_max_deg = 20.0
fin_rate_dps = 0.0
fin_lag_s = 0.0
roll_torque = "off"
[plant.set]
M_uw = 20.0
[plant.scale]
M_qabsq = 0.5
[disturbance]
pitch_moment = { offset_nm = 3.0, uniform_nm = 4.0 }
current_ned_mps = [0.3, 0.0, 0.05]
moment_noise_std_nm = [0.0, 0.5, 0.0]
[sensors]
depth_noise_m = 0.05
surface_hpa = 1000.0
dvl = false
pressure_delay_s = 0.1
pressure_rate_hz = 10.0
attitude_dropout = 0.1
[reference]
kind = "sine"
raw = true
depth_m = 10.0
amplitude_m = 5.0
omega_rad_s = 0.1
"#;

#[test]
fn every_section_reaches_the_plant_sensors_and_daemon() {
    let s = parse(FULL).unwrap();
    assert_eq!(
        (s.name.as_str(), s.seed(), s.score_from_s),
        ("full", 7, 20.0)
    );
    assert_eq!(s.control.rate_hz(), 100.0);
    let v = &s.vehicle;
    assert_eq!(v.model.name(), "remus100-consistent");
    assert_eq!(v.model.get("M_uw").unwrap(), 20.0);
    assert_eq!(v.model.get("M_qabsq").unwrap(), -94.0);
    assert_eq!(v.environment.buoyancy_offset_n, 7.0);
    assert_eq!(v.environment.current_ned_m_s.x, 0.3);
    assert_eq!(v.environment.moment_noise_std_nm.y, 0.5);
    let d = v.pitch_disturbance.unwrap();
    assert_eq!((d.offset_nm, d.uniform_nm), (3.0, 4.0));
    assert_eq!(v.initial.position_ned.z, 12.0);
    assert_eq!(v.initial.nu[0], 1.5);
    let e = depthhold_vehicle::plant::Euler::from_quaternion(&v.initial.attitude);
    assert!((e.pitch.to_degrees() - 5.0).abs() < 1e-9 && (e.yaw.to_degrees() - 90.0).abs() < 1e-9);
    assert_eq!(v.plant.stern.max, 20f64.to_radians());
    assert!(v.plant.stern.rate_limit.is_none() && v.plant.stern.time_constant_s == 0.0);
    assert_eq!(v.plant.roll_torque, RollTorque::Off);
    assert_eq!((v.plant.seed, v.sensors.seed), (7, 7));
    assert_eq!(v.sensors.pressure.noise_std_m, 0.05);
    assert_eq!(v.sensors.pressure.timing.delay_s, 0.1);
    assert_eq!(v.sensor_rates.pressure_hz, Some(10.0));
    assert!(!v.dvl);
    let p = &s.control.params;
    assert_eq!((p.get(key::DH_K3), p.get_int(key::DH_LAW)), (55.0, 1));
    assert_eq!(p.get(key::DH_SURF_PRESS), 1000.0);
    let r = s.control.reference.unwrap();
    assert!(r.raw);
    assert_eq!(
        r.target,
        Target::Sine {
            mean: 10.0,
            amplitude: 5.0,
            omega: 0.1
        }
    );
    // A new seed re-seeds every stream.
    let mut again = parse(FULL).unwrap();
    again.set_seed(9);
    assert_eq!(
        (again.vehicle.plant.seed, again.vehicle.sensors.seed),
        (9, 9)
    );
}

#[test]
fn the_vehicle_loader_skips_the_daemon_parameter_files() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("v.toml");
    std::fs::write(
        &path,
        "duration_s = 5\nparams = [\"missing.parm\"]\n[plant]\nbuoyancy_n = 2.0\n",
    )
    .unwrap();
    let v = VehicleSetup::load(&path).unwrap();
    assert_eq!(v.environment.buoyancy_offset_n, 2.0);
    assert!(v.build_plant().is_ok() && v.build_sensors().is_ok());
    // The full loader needs them.
    let e = Scenario::load(&path).unwrap_err().to_string();
    assert!(e.contains("missing.parm"), "{e}");
    // Unknown keys are refused by both.
    std::fs::write(&path, "duration_s = 5\n[plant]\nbuoyancy = 2.0\n").unwrap();
    let e = VehicleSetup::load(&path).unwrap_err().to_string();
    assert!(e.contains(":3:") && e.contains("buoyancy"), "{e}");
}

#[test]
fn parameter_files_load_relative_to_the_scenario() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("p")).unwrap();
    std::fs::write(dir.path().join("p/g.parm"), "DH_K1 2\nDH_K2 8\n").unwrap();
    let path = dir.path().join("s.toml");
    std::fs::write(
        &path,
        "duration_s = 5\nparams = [\"p/g.parm\"]\n[set]\nDH_K2 = 6\n",
    )
    .unwrap();
    let s = Scenario::load(&path).unwrap();
    assert_eq!(s.control.params.get(key::DH_K1), 2.0);
    assert_eq!(
        s.control.params.get(key::DH_K2),
        6.0,
        "[set] is applied after the files"
    );
    assert_eq!(s.control.param_files, vec![dir.path().join("p/g.parm")]);
}

/// `docs/scenarios.md` shows the format twice, a short file and every key with its default:
/// both parse as they are printed, so a key renamed or removed here fails the test until the
/// document follows.
#[test]
fn the_documented_formats_parse() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let doc = std::fs::read_to_string(root.join("../docs/scenarios.md")).unwrap();
    let blocks: Vec<&str> = doc
        .split("```toml\n")
        .skip(1)
        .map(|b| b.split("```").next().unwrap())
        .collect();
    assert_eq!(blocks.len(), 2, "the short file and the full one");
    for block in blocks {
        // As if the file sat beside the shipped ones (its `params` paths are relative to it).
        let s = Scenario::parse(block, &root.join("scenarios/documented.toml"));
        assert!(s.is_ok(), "docs/scenarios.md: {}", s.unwrap_err());
    }
}
