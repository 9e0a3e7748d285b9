//! The plant's interface as its callers (offline sim, MAVLink SITL, JSON backend) use it:
//! actuator limits and dynamics visible in the state, propeller modes, environment inputs,
//! seeded noise moments, time keeping, and refusal of bad requests.

use depthhold_vehicle::plant::{
    ActuatorCommand, ActuatorLimits, Environment, InitialState, Model, Plant, PlantConfig,
    PlantError, Propulsion, RollTorque,
};
use nalgebra::Vector3;

fn plant(config: PlantConfig, initial: InitialState) -> Plant {
    Plant::new(Model::remus100(), config, initial).expect("plant")
}

fn deep() -> InitialState {
    InitialState::at_depth(30.0, 1.54)
}

#[test]
fn fins_obey_position_and_rate_limits_and_lag() {
    let mut p = plant(PlantConfig::default(), deep());
    let command = ActuatorCommand::thrust(10f64.to_radians(), -1.0, 3.86);
    p.step(0.1, &command, &Environment::calm()).expect("step");
    let s = p.state();
    assert!(
        s.stern_rad > 0.0 && s.stern_rad <= 6f64.to_radians() + 1e-12,
        "60°/s cap"
    );
    assert!(s.rudder_rad >= -6f64.to_radians() - 1e-12);
    for _ in 0..20 {
        p.step(0.1, &command, &Environment::calm()).expect("step");
    }
    let s = p.state();
    assert!(
        (s.stern_rad - 10f64.to_radians()).abs() < 1e-3,
        "lag settles on the command"
    );
    assert!(
        (s.rudder_rad + 15f64.to_radians()).abs() < 1e-6,
        "±15° limit"
    );
    assert!(s.rudder_rad >= -15f64.to_radians());
    assert!((p.time() - 2.1).abs() < 1e-12);
}

#[test]
fn thrust_is_clamped_and_astern_only_when_allowed() {
    let mut p = plant(PlantConfig::default(), deep());
    p.step(
        0.01,
        &ActuatorCommand::thrust(0.0, 0.0, 20.0),
        &Environment::calm(),
    )
    .expect("step");
    assert_eq!(p.state().thrust_n, 12.0);
    p.step(
        0.01,
        &ActuatorCommand::thrust(0.0, 0.0, -5.0),
        &Environment::calm(),
    )
    .expect("step");
    assert_eq!(p.state().thrust_n, 0.0);
    let astern = PlantConfig {
        thrust: ActuatorLimits {
            min: -6.0,
            ..PlantConfig::default().thrust
        },
        ..PlantConfig::default()
    };
    let mut p = plant(astern, deep());
    p.step(
        0.01,
        &ActuatorCommand::thrust(0.0, 0.0, -5.0),
        &Environment::calm(),
    )
    .expect("step");
    assert_eq!(p.state().thrust_n, -5.0);
}

#[test]
fn shaft_speed_maps_to_thrust_and_torque() {
    let mut p = plant(PlantConfig::default(), deep());
    let n = 1500.0 * std::f64::consts::TAU / 60.0;
    let command = ActuatorCommand {
        stern_rad: 0.0,
        rudder_rad: 0.0,
        propulsion: Propulsion::ShaftSpeed(n),
    };
    p.step(0.01, &command, &Environment::calm()).expect("step");
    let s = p.state();
    // §2.6: 1500 rpm → 3.87 N and −0.553 N m.
    assert!((s.thrust_n - 3.873).abs() < 0.001, "{}", s.thrust_n);
    assert!(
        (s.prop_torque_nm + 0.5532).abs() < 0.0005,
        "{}",
        s.prop_torque_nm
    );
}

#[test]
fn roll_torque_modes() {
    let torque = |mode: RollTorque, thrust: f64| {
        let config = PlantConfig {
            roll_torque: mode,
            ..PlantConfig::default()
        };
        let mut p = plant(config, deep());
        p.step(
            0.01,
            &ActuatorCommand::thrust(0.0, 0.0, thrust),
            &Environment::calm(),
        )
        .expect("step");
        p.state().prop_torque_nm
    };
    assert_eq!(torque(RollTorque::Off, 3.86), 0.0);
    assert_eq!(torque(RollTorque::Constant, 0.0), -0.543);
    assert_eq!(torque(RollTorque::Propeller, 0.0), 0.0);
    assert!((torque(RollTorque::Propeller, 3.86) + 0.551).abs() < 0.001);
}

#[test]
fn environment_inputs_act_on_the_hull() {
    let rest = InitialState::at_depth(30.0, 0.0);
    let calm = Environment::calm();
    // An external pitch moment of 1 N m accelerates q at about 1/(I_yy − M_q̇) = 0.12 rad/s².
    let mut p = plant(PlantConfig::default(), rest);
    p.step(
        0.0,
        &ActuatorCommand::neutral(),
        &calm.with_pitch_moment(1.0),
    )
    .expect("step");
    let q_dot = p.state().nu_dot[4];
    assert!((q_dot - 1.0 / 8.33).abs() < 0.002, "q̇ = {q_dot}");
    // Extra buoyancy lifts a hull at rest.
    let mut p = plant(PlantConfig::default(), rest);
    let floating = Environment {
        buoyancy_offset_n: 7.0,
        ..calm
    };
    for _ in 0..100 {
        p.step(0.01, &ActuatorCommand::neutral(), &floating)
            .expect("step");
    }
    assert!(p.state().depth() < 30.0 - 0.01);
}

#[test]
fn noise_moments_are_seeded() {
    let run = |seed: u64, std: f64| {
        let config = PlantConfig {
            seed,
            ..PlantConfig::default()
        };
        let mut p = plant(config, deep());
        let environment = Environment {
            moment_noise_std_nm: Vector3::new(0.0, std, 0.0),
            ..Environment::calm()
        };
        for _ in 0..500 {
            p.step(0.01, &ActuatorCommand::thrust(0.0, 0.0, 3.86), &environment)
                .expect("step");
        }
        *p.state()
    };
    assert_eq!(run(1, 0.5), run(1, 0.5));
    assert_ne!(run(1, 0.5).nu, run(2, 0.5).nu);
    assert_ne!(run(1, 0.5).nu, run(1, 0.0).nu);
    assert_eq!(run(1, 0.0), run(2, 0.0), "no noise, no difference");
}

#[test]
fn bad_requests_are_refused_and_change_nothing() {
    let bad = PlantConfig {
        physics_rate_hz: 0.0,
        ..PlantConfig::default()
    };
    assert!(matches!(
        Plant::new(Model::remus100(), bad, deep()),
        Err(PlantError::Config(_))
    ));
    let bad = PlantConfig {
        stern: ActuatorLimits::fin(0.2, Some(-1.0), 0.1),
        ..PlantConfig::default()
    };
    let err = Plant::new(Model::remus100(), bad, deep()).expect_err("rate");
    assert!(err.to_string().contains("stern"), "{err}");

    let mut p = plant(PlantConfig::default(), deep());
    let before = *p.state();
    let go = ActuatorCommand::thrust(0.0, 0.0, 3.86);
    assert!(matches!(
        p.step(f64::NAN, &go, &Environment::calm()),
        Err(PlantError::BadStep(_))
    ));
    assert!(p.step(-0.01, &go, &Environment::calm()).is_err());
    let nan = ActuatorCommand::thrust(f64::NAN, 0.0, 3.86);
    assert!(matches!(
        p.step(0.01, &nan, &Environment::calm()),
        Err(PlantError::BadCommand(_))
    ));
    let wild = Environment {
        current_ned_m_s: Vector3::new(f64::INFINITY, 0.0, 0.0),
        ..Environment::calm()
    };
    assert!(p.step(0.01, &go, &wild).is_err());
    assert_eq!(*p.state(), before);
    assert_eq!(p.time(), 0.0);

    let mut broken = before;
    broken.nu[2] = f64::NAN;
    assert!(matches!(p.set_state(&broken), Err(PlantError::BadState(_))));
}

#[test]
fn set_state_places_the_vehicle() {
    let mut p = plant(PlantConfig::default(), deep());
    let mut s = *p.state();
    s.position_ned = Vector3::new(5.0, -3.0, 12.0);
    s.nu[0] = 1.0;
    s.stern_rad = 1.0; // beyond the ±15° travel: clamped
    p.set_state(&s).expect("set");
    let now = p.state();
    assert_eq!(now.position_ned, Vector3::new(5.0, -3.0, 12.0));
    assert_eq!(now.nu[0], 1.0);
    assert!((now.stern_rad - 15f64.to_radians()).abs() < 1e-12);
    assert!(now.nu_dot.iter().all(|v| v.is_finite()));
}
