//! The sensors as a consumer of their readings sees them: pressure that converts back to depth,
//! noise of the stated size, quantisation, delay, dropout, the accelerometer's specific force,
//! DVL axes, and refused configurations.

use depthhold_vehicle::plant::{
    ActuatorCommand, Environment, Euler, InitialState, Model, Plant, PlantConfig,
};
use depthhold_vehicle::sensors::{
    Dropout, DvlFrame, STANDARD_GRAVITY, SensorConfig, SensorError, Sensors,
};
use nalgebra::Vector3;

fn plant_at(depth: f64, speed: f64) -> Plant {
    Plant::new(
        Model::remus100(),
        PlantConfig::instant_actuators(0.26),
        InitialState::at_depth(depth, speed),
    )
    .expect("plant")
}

fn depth_of(hpa: f64) -> f64 {
    (hpa - 1013.25) * 100.0 / (1030.0 * STANDARD_GRAVITY)
}

#[test]
fn ideal_pressure_is_surface_plus_rho_g_z() {
    let model = Model::remus100();
    let mut sensors = Sensors::new(SensorConfig::ideal(&model)).expect("sensors");
    let plant = plant_at(10.0, 0.0);
    let r = sensors.sample(0.0, plant.state()).expect("sample");
    let expected = 1013.25 + 1030.0 * 9.80665 * 10.0 / 100.0;
    assert!((r.pressure_hpa.expect("pressure") - expected).abs() < 1e-9);
    assert!((sensors.pressure_at_depth(10.0) - expected).abs() < 1e-9);
    // Above the water the gauge reads the air.
    let above = plant_at(-0.3, 0.0);
    assert_eq!(
        sensors
            .sample(0.1, above.state())
            .expect("sample")
            .pressure_hpa,
        Some(1013.25)
    );
}

#[test]
fn pressure_noise_is_two_centimetres_and_quantised_to_two_millimetres() {
    let mut sensors = Sensors::new(SensorConfig::for_model(&Model::remus100())).expect("sensors");
    let plant = plant_at(20.0, 0.0);
    let n = 20_000;
    let (mut sum, mut sum2) = (0.0, 0.0);
    let mut counted = 0;
    for i in 0..n {
        let t = f64::from(i) * 0.01;
        let Some(hpa) = sensors
            .sample(t, plant.state())
            .expect("sample")
            .pressure_hpa
        else {
            // Nothing old enough yet: the reading shows a sample 60 ms old.
            assert!(
                t < depthhold_vehicle::sensors::PRESSURE_DELAY_S,
                "a dropout at {t} s"
            );
            continue;
        };
        counted += 1;
        let depth = depth_of(hpa);
        let steps = depth / 0.002;
        assert!(
            (steps - steps.round()).abs() < 1e-6,
            "not quantised: {depth}"
        );
        sum += depth - 20.0;
        sum2 += (depth - 20.0) * (depth - 20.0);
    }
    let mean = sum / f64::from(counted);
    let std = (sum2 / f64::from(counted) - mean * mean).sqrt();
    assert!(mean.abs() < 0.001, "bias {mean}");
    assert!((std - 0.02).abs() < 0.001, "std {std}");
}

#[test]
fn ardusubs_pressure_noise_is_as_large_and_as_slow_as_measured_on_it() {
    // SensorConfig::ardusub: 1.15 cm, correlation time 0.09 s (80 % kept after 20 ms).
    let model = Model::remus100();
    let mut config = SensorConfig::ardusub(&model);
    config.pressure.timing.delay_s = 0.0;
    let mut sensors = Sensors::new(config).expect("sensors");
    let plant = plant_at(5.0, 0.0);
    let depths: Vec<f64> = (0..50_000)
        .map(|i| {
            let hpa = sensors.sample(f64::from(i) * 0.02, plant.state()).unwrap();
            depth_of(hpa.pressure_hpa.unwrap()) - 5.0
        })
        .collect();
    let n = depths.len() as f64;
    let mean = depths.iter().sum::<f64>() / n;
    let var = depths.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / n;
    let lag1 = depths
        .windows(2)
        .map(|w| (w[0] - mean) * (w[1] - mean))
        .sum::<f64>()
        / (n - 1.0)
        / var;
    assert!((var.sqrt() - 0.0115).abs() < 0.001, "std {}", var.sqrt());
    assert!(
        (lag1 - (-0.02f64 / 0.09).exp()).abs() < 0.02,
        "lag-1 correlation {lag1}"
    );
}

#[test]
fn a_delayed_sensor_shows_the_state_of_delay_seconds_ago() {
    let model = Model::remus100();
    let mut config = SensorConfig::ideal(&model);
    config.pressure.timing.delay_s = 0.5;
    let mut delayed = Sensors::new(config).expect("sensors");
    let mut prompt = Sensors::new(SensorConfig::ideal(&model)).expect("sensors");
    let mut plant = plant_at(5.0, 1.54);
    let command = ActuatorCommand::thrust(0.1, 0.0, 3.86); // diving
    let mut history = Vec::new();
    // Steps of 1/64 s (sub-steps of 1/256 s) keep every time exact in binary: 0.5 s is 32 steps.
    for i in 0..300 {
        plant
            .step(1.0 / 64.0, &command, &Environment::calm())
            .expect("step");
        let t = plant.time();
        let now = prompt
            .sample(t, plant.state())
            .expect("sample")
            .pressure_hpa;
        let late = delayed
            .sample(t, plant.state())
            .expect("sample")
            .pressure_hpa;
        history.push(now);
        if i < 32 {
            assert_eq!(late, None, "nothing is 0.5 s old yet at t = {t}");
        } else {
            assert_eq!(late, history[i - 32], "at t = {t}");
        }
    }
    assert!(history[299] > history[0], "the vehicle dived");
}

#[test]
fn dropout_by_probability_and_by_interval() {
    let model = Model::remus100();
    let mut config = SensorConfig::ideal(&model);
    config.gyro.timing.dropout = Dropout::Probability(0.25);
    config.dvl.timing.dropout = Dropout::Intervals(vec![(2.0, 3.0), (5.0, 5.5)]);
    let mut sensors = Sensors::new(config).expect("sensors");
    let plant = plant_at(10.0, 1.54);
    let mut lost_gyro = 0;
    for i in 0..8000 {
        let t = f64::from(i) * 0.001;
        let r = sensors.sample(t, plant.state()).expect("sample");
        lost_gyro += usize::from(r.gyro_rad_s.is_none());
        let in_window = (2.0..3.0).contains(&t) || (5.0..5.5).contains(&t);
        assert_eq!(r.velocity_m_s.is_none(), in_window, "DVL at t = {t}");
        assert!(r.pressure_hpa.is_some() && r.attitude.is_some());
    }
    let fraction = lost_gyro as f64 / 8000.0;
    assert!((fraction - 0.25).abs() < 0.02, "lost {fraction}");
}

#[test]
fn accelerometer_reads_specific_force() {
    let model = Model::remus100();
    let g = model.gravity();
    let mut sensors = Sensors::new(SensorConfig::ideal(&model)).expect("sensors");
    // At rest, level and floating: [0, 0, −g].
    let plant = Plant::new(
        model.clone(),
        PlantConfig::default(),
        InitialState::at_surface(&model, 0.0),
    )
    .expect("plant");
    let f = sensors
        .sample(0.0, plant.state())
        .expect("sample")
        .specific_force_m_s2
        .expect("accel");
    assert!((f - Vector3::new(0.0, 0.0, -g)).norm() < 1e-9, "{f}");
    // At rest but pitched 30° nose-up (held for one instant): gravity seen in body axes.
    let tilted = InitialState::at_depth(10.0, 0.0).with_attitude(Euler::new(
        0.0,
        std::f64::consts::FRAC_PI_6,
        0.0,
    ));
    let plant = Plant::new(model.clone(), PlantConfig::default(), tilted).expect("plant");
    let s = plant.state();
    let gravity_body = s.attitude.inverse() * Vector3::new(0.0, 0.0, g);
    let expected = Vector3::new(s.nu_dot[0], s.nu_dot[1], s.nu_dot[2]) - gravity_body;
    assert!((s.specific_force_body - expected).norm() < 1e-12);
    assert!(
        s.specific_force_body.x > 4.0,
        "nose-up: +x reads about g·sin 30°"
    );
    // Accelerating ahead under thrust from rest: the x reading is u̇.
    let mut plant = plant_at(10.0, 0.0);
    plant
        .step(
            0.01,
            &ActuatorCommand::thrust(0.0, 0.0, 10.0),
            &Environment::calm(),
        )
        .expect("step");
    let s = plant.state();
    assert!((s.specific_force_body.x - s.nu_dot[0]).abs() < 1e-3);
    assert!(s.nu_dot[0] > 0.3);
}

#[test]
fn dvl_reports_in_body_or_ned_axes() {
    let model = Model::remus100();
    let heading = Euler::new(0.0, 0.0, std::f64::consts::FRAC_PI_2); // east
    let plant = Plant::new(
        model.clone(),
        PlantConfig::default(),
        InitialState::at_depth(10.0, 1.5).with_attitude(heading),
    )
    .expect("plant");
    let mut body = Sensors::new(SensorConfig::ideal(&model)).expect("sensors");
    let mut ned_config = SensorConfig::ideal(&model);
    ned_config.dvl_frame = DvlFrame::Ned;
    let mut ned = Sensors::new(ned_config).expect("sensors");
    let vb = body
        .sample(0.0, plant.state())
        .expect("s")
        .velocity_m_s
        .expect("dvl");
    let vn = ned
        .sample(0.0, plant.state())
        .expect("s")
        .velocity_m_s
        .expect("dvl");
    assert!((vb - Vector3::new(1.5, 0.0, 0.0)).norm() < 1e-12);
    assert!((vn - Vector3::new(0.0, 1.5, 0.0)).norm() < 1e-12);
}

#[test]
fn attitude_and_gyro_noise_have_the_configured_size() {
    let model = Model::remus100();
    let mut config = SensorConfig::ideal(&model);
    config.attitude.noise_std = 0.01;
    config.gyro.noise_std = 0.002;
    config.gyro.bias = Vector3::new(0.0, 0.001, 0.0);
    let mut sensors = Sensors::new(config).expect("sensors");
    let plant = plant_at(10.0, 0.0);
    let n = 20_000;
    let (mut pitch2, mut q_sum, mut q2) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let r = sensors.sample(f64::from(i), plant.state()).expect("sample");
        let pitch = r.attitude.expect("att").pitch;
        let q = r.gyro_rad_s.expect("gyro").y;
        pitch2 += pitch * pitch;
        q_sum += q;
        q2 += (q - 0.001) * (q - 0.001);
    }
    let n = f64::from(n);
    assert!(((pitch2 / n).sqrt() - 0.01).abs() < 0.0005);
    assert!((q_sum / n - 0.001).abs() < 0.0001, "gyro bias");
    assert!(((q2 / n).sqrt() - 0.002).abs() < 0.0001);
}

#[test]
fn bad_sensor_configurations_are_refused_with_the_sensor_named() {
    let model = Model::remus100();
    let mut config = SensorConfig::for_model(&model);
    config.gyro.noise_std = -1.0;
    assert!(matches!(
        Sensors::new(config),
        Err(SensorError::Config { sensor: "gyro", .. })
    ));
    let mut config = SensorConfig::for_model(&model);
    config.dvl.timing.dropout = Dropout::Probability(1.5);
    assert!(matches!(
        Sensors::new(config),
        Err(SensorError::Config { sensor: "dvl", .. })
    ));
    let mut config = SensorConfig::for_model(&model);
    config.pressure.timing.delay_s = f64::NAN;
    let err = Sensors::new(config).expect_err("delay");
    assert!(err.to_string().contains("pressure"));
    let mut sensors = Sensors::new(SensorConfig::for_model(&model)).expect("sensors");
    let plant = plant_at(1.0, 0.0);
    assert!(sensors.sample(f64::NAN, plant.state()).is_err());
}

#[test]
fn without_an_accelerometer_every_other_reading_is_the_same() {
    // The offline simulator reads no accelerometer and its plant computes no accelerations:
    // the flight and every other sensor's noise must not change.
    let model = Model::remus100();
    let fly = |accelerations: bool| {
        let mut plant = plant_at(10.0, 1.54);
        plant.set_accelerations(accelerations);
        let mut sensors = Sensors::new(SensorConfig::for_model(&model)).expect("sensors");
        sensors.set_accelerometer(accelerations);
        let command = ActuatorCommand::thrust(3f64.to_radians(), 0.0, 3.86);
        let mut out = Vec::new();
        for k in 0..500 {
            plant
                .step(0.02, &command, &Environment::calm())
                .expect("step");
            out.push((
                *plant.state(),
                sensors
                    .sample(0.02 * f64::from(k), plant.state())
                    .expect("sample"),
            ));
        }
        out
    };
    let (with, without) = (fly(true), fly(false));
    for ((s1, r1), (s2, r2)) in with.iter().zip(&without) {
        assert_eq!(s1.position_ned, s2.position_ned);
        assert_eq!(s1.nu, s2.nu);
        assert_eq!(s1.submerged_fraction, s2.submerged_fraction);
        assert_eq!(
            (r1.pressure_hpa, r1.attitude, r1.gyro_rad_s, r1.velocity_m_s),
            (r2.pressure_hpa, r2.attitude, r2.gyro_rad_s, r2.velocity_m_s)
        );
        assert!(r1.specific_force_m_s2.is_some() && r2.specific_force_m_s2.is_none());
        assert!(s1.nu_dot.iter().all(|v| v.is_finite()) && s2.nu_dot.iter().all(|v| v.is_nan()));
    }
}
