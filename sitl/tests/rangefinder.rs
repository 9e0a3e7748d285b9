//! The seafloor and the downward rangefinder as a user of the SITL sees them: the bathymetry
//! kinds along track, the range over a flat bottom, out of range and tilted, its latency,
//! outliers and the SIM_RNG_BAD / SIM_RNG_FAIL faults, the `[bathymetry]` / `[rangefinder]`
//! scenario keys (and bad ones refused by name), DISTANCE_SENSOR on the MAVLink face and
//! `rng_1` in the JSON physics reply.

use crate::serve_support::Client;
use depthhold::link::dialect::{MavDistanceSensor, MavMessage, MavResult, MavSensorOrientation};
use depthhold_vehicle::autopilot::params::sitl_store;
use depthhold_vehicle::autopilot::world::{World, WorldConfig};
use depthhold_vehicle::bathymetry::{Bathymetry, Profile};
use depthhold_vehicle::plant::{ActuatorCommand, Euler, InitialState, Model, Plant, PlantConfig};
use depthhold_vehicle::scenario::Scenario;
use depthhold_vehicle::sensors::{RangeStatus, RangefinderConfig, SensorConfig, Sensors};
use depthhold_vehicle::serve::{JsonBackend, Sitl, SitlConfig};
use std::path::Path;

fn plant_at(depth: f64, attitude: Euler) -> Plant {
    let initial = InitialState::at_depth(depth, 0.0).with_attitude(attitude);
    Plant::new(Model::remus100(), PlantConfig::default(), initial).unwrap()
}

/// Ideal sensors (no noise anywhere) with a rangefinder `rf` over `bathymetry`.
fn sensors(rf: RangefinderConfig, bathymetry: Option<Bathymetry>) -> Sensors {
    let mut c = SensorConfig::ideal(&Model::remus100());
    c.rangefinder = Some(rf);
    Sensors::new(c).unwrap().with_bathymetry(bathymetry)
}

fn exact() -> RangefinderConfig {
    RangefinderConfig {
        noise_m: 0.0,
        ..RangefinderConfig::default()
    }
}

#[test]
fn bathymetry_kinds_give_the_depth_along_track() {
    let flat = Bathymetry::flat(20.0);
    assert_eq!(flat.depth_at(1e4, -3e3), 20.0);

    let slope = Bathymetry {
        depth_m: 20.0,
        heading_rad: 0.0,
        profile: Profile::Slope {
            at_m: 100.0,
            slope: -0.1,
            end_m: None,
        },
    };
    assert_eq!(slope.depth_at(50.0, 0.0), 20.0);
    assert!((slope.depth_at(150.0, 0.0) - 15.0).abs() < 1e-12);
    assert!(
        (slope.depth_at(150.0, 40.0) - 15.0).abs() < 1e-12,
        "across track"
    );
    assert!(
        (slope.depth_at(400.0, 0.0) + 10.0).abs() < 1e-12,
        "never clamped"
    );
    let ended = Bathymetry {
        profile: Profile::Slope {
            at_m: 100.0,
            slope: -0.1,
            end_m: Some(220.0),
        },
        ..slope
    };
    assert!((ended.depth_at(400.0, 0.0) - 8.0).abs() < 1e-12);

    let step = Bathymetry {
        depth_m: 20.0,
        heading_rad: 0.0,
        profile: Profile::Step {
            at_m: 150.0,
            step_m: 2.0,
        },
    };
    assert_eq!(step.depth_at(149.9, 0.0), 20.0);
    assert_eq!(step.depth_at(150.0, 0.0), 18.0);

    let ripple = Bathymetry {
        depth_m: 20.0,
        heading_rad: 0.0,
        profile: Profile::Ripple {
            amplitude_m: 1.5,
            wavelength_m: 40.0,
        },
    }
    .with_heading_deg(90.0);
    assert!(
        (ripple.depth_at(0.0, 10.0) - 21.5).abs() < 1e-9,
        "a quarter wave east"
    );
    assert!(
        (ripple.depth_at(10.0, 0.0) - 20.0).abs() < 1e-9,
        "north is across track"
    );
    assert!((ripple.along_track(3.0, 4.0) - 4.0).abs() < 1e-12);

    assert!(Bathymetry::flat(0.0).validate().is_err());
    let bad = Bathymetry {
        profile: Profile::Ripple {
            amplitude_m: 1.0,
            wavelength_m: 0.0,
        },
        ..Bathymetry::flat(10.0)
    };
    assert_eq!(bad.validate().unwrap_err().key, "wavelength_m");
}

#[test]
fn over_a_flat_bottom_the_range_is_the_altitude_within_noise() {
    let plant = plant_at(12.0, Euler::default());
    let mut s = sensors(RangefinderConfig::default(), Some(Bathymetry::flat(20.0)));
    let mut sum = 0.0;
    let mut sum2 = 0.0;
    let n = 2000;
    for k in 0..n {
        let r = s.sample(f64::from(k) * 0.1, plant.state()).unwrap();
        let e = r.range_m.expect("a reading every sample") - 8.0;
        sum += e;
        sum2 += e * e;
    }
    let mean = sum / f64::from(n);
    let std = (sum2 / f64::from(n) - mean * mean).sqrt();
    assert!(mean.abs() < 0.003, "mean error {mean}");
    assert!((std - 0.02).abs() < 0.003, "noise {std}");
}

#[test]
fn nothing_beyond_max_range_or_without_a_seafloor() {
    let plant = plant_at(10.0, Euler::default());
    let mut far = sensors(exact(), Some(Bathymetry::flat(50.0)));
    let r = far.sample(0.0, plant.state()).unwrap();
    assert_eq!(r.range_m, None, "40 m is beyond 30 m");
    let raw = r.range.expect("out of range high still measures");
    assert_eq!(raw.status, RangeStatus::OutOfRangeHigh);
    assert!((raw.distance_m - 40.0).abs() < 1e-9);

    let mut none = sensors(exact(), None);
    let r = none.sample(0.0, plant.state()).unwrap();
    assert_eq!((r.range_m, r.range), (None, None));

    let mut close = sensors(exact(), Some(Bathymetry::flat(10.1)));
    let r = close.sample(0.0, plant.state()).unwrap();
    assert_eq!(r.range_m, None);
    assert_eq!(r.range.unwrap().status, RangeStatus::OutOfRangeLow);

    let mut without = Sensors::new(SensorConfig::ideal(&Model::remus100()))
        .unwrap()
        .with_bathymetry(Some(Bathymetry::flat(20.0)));
    assert_eq!(without.sample(0.0, plant.state()).unwrap().range, None);
}

#[test]
fn a_tilted_beam_reads_longer_by_one_over_cos() {
    let pitch = 30f64.to_radians();
    let roll = 10f64.to_radians();
    let plant = plant_at(10.0, Euler::new(roll, pitch, 0.0));
    let mut s = sensors(exact(), Some(Bathymetry::flat(20.0)));
    let r = s.sample(0.0, plant.state()).unwrap().range_m.unwrap();
    let want = 10.0 / (pitch.cos() * roll.cos());
    assert!((r - want).abs() < 1e-9, "{r} vs {want}");
    let steep = plant_at(10.0, Euler::new(0.0, 85f64.to_radians(), 0.0));
    let mut s = sensors(exact(), Some(Bathymetry::flat(20.0)));
    assert_eq!(s.sample(0.0, steep.state()).unwrap().range, None);
}

#[test]
fn latency_delays_the_reading() {
    let plant = plant_at(10.0, Euler::default());
    let rf = RangefinderConfig {
        latency_s: 0.3,
        rate_hz: 100.0,
        ..exact()
    };
    let mut s = sensors(rf, Some(Bathymetry::flat(20.0)));
    let mut state = *plant.state();
    let mut first_new = None;
    for k in 0..300 {
        let t = f64::from(k) * 0.01;
        if t >= 1.0 {
            state.position_ned.z = 12.0;
        }
        let r = s.sample(t, &state).unwrap();
        if k < 30 {
            assert_eq!(r.range_m, None, "nothing {t} s into a 0.3 s latency");
        }
        if first_new.is_none() && r.range_m.is_some_and(|m| (m - 8.0).abs() < 1e-9) {
            first_new = Some(t);
        }
    }
    let t = first_new.expect("the new range shows");
    assert!((t - 1.3).abs() < 0.011, "the climb shows at {t} s");
}

#[test]
fn outliers_come_at_about_their_rate_both_long_and_short() {
    let plant = plant_at(10.0, Euler::default());
    let rf = RangefinderConfig {
        outlier_rate: 0.1,
        outlier_m: 5.0,
        ..exact()
    };
    let mut s = sensors(rf, Some(Bathymetry::flat(20.0)));
    let (mut long, mut short) = (0, 0);
    let n = 10_000;
    for k in 0..n {
        let r = s.sample(f64::from(k) * 0.1, plant.state()).unwrap();
        let m = r.range_m.expect("outliers look like good readings");
        assert!((0.3..=30.0).contains(&m));
        if m > 10.0 + 1e-9 {
            long += 1;
        } else if m < 10.0 - 1e-9 {
            short += 1;
        }
    }
    let rate = f64::from(long + short) / f64::from(n);
    assert!((rate - 0.1).abs() < 0.01, "outlier rate {rate}");
    assert!(long > 400 && short > 400, "{long} long, {short} short");
}

#[test]
fn a_rangefinder_leaves_every_other_reading_bit_for_bit() {
    let plant = plant_at(10.0, Euler::new(0.02, 0.05, 0.3));
    let model = Model::remus100();
    let mut plain = Sensors::new(SensorConfig::for_model(&model)).unwrap();
    let mut c = SensorConfig::for_model(&model);
    c.rangefinder = Some(RangefinderConfig {
        outlier_rate: 0.2,
        dropout: 0.1,
        ..RangefinderConfig::default()
    });
    let mut with = Sensors::new(c)
        .unwrap()
        .with_bathymetry(Some(Bathymetry::flat(25.0)));
    for k in 0..500 {
        let t = f64::from(k) * 0.02;
        let a = plain.sample(t, plant.state()).unwrap();
        let mut b = with.sample(t, plant.state()).unwrap();
        assert!(b.range.is_some() || k > 0);
        b.set_range(None);
        assert_eq!(a, b, "sample {k}");
    }
}

#[test]
fn sim_rng_bad_and_sim_rng_fail_act_on_the_reading() {
    let mut c = WorldConfig::remus100().at_depth(10.0);
    c.sensors = SensorConfig::ideal(&c.model);
    c.sensors.rangefinder = Some(exact());
    c.bathymetry = Some(Bathymetry::flat(18.0));
    let mut w = World::new(&c).unwrap();
    let mut store = sitl_store();
    let step = |w: &mut World, store: &depthhold::params::ParamStore| {
        for _ in 0..40 {
            w.step(0.005, ActuatorCommand::neutral(), store).unwrap();
        }
    };
    step(&mut w, &store);
    assert!((w.altitude().unwrap() - 8.0).abs() < 0.01);
    assert_eq!(w.seafloor_depth(), Some(18.0));
    let good = w.readings().range_m.unwrap();
    assert!((good - w.altitude().unwrap()).abs() < 0.01);

    store.set("SIM_RNG_BAD", 3.0).unwrap();
    step(&mut w, &store);
    assert!((w.readings().range_m.unwrap() - good - 3.0).abs() < 0.01);
    store.set("SIM_RNG_BAD", 30.0).unwrap();
    step(&mut w, &store);
    assert_eq!(w.readings().range_m, None);
    assert_eq!(
        w.readings().range.unwrap().status,
        RangeStatus::OutOfRangeHigh
    );
    store.set("SIM_RNG_BAD", 0.0).unwrap();
    store.set("SIM_RNG_FAIL", 1.0).unwrap();
    step(&mut w, &store);
    assert_eq!((w.readings().range_m, w.readings().range), (None, None));
    store.set("SIM_RNG_FAIL", 0.0).unwrap();
    step(&mut w, &store);
    assert!((w.readings().range_m.unwrap() - good).abs() < 0.01);
}

const BASE: &str = "duration_s = 60\n[plant]\ninitial = { depth_m = 15.0, u_mps = 1.5 }\n";

fn parse(extra: &str) -> Result<Scenario, String> {
    Scenario::parse(
        &format!("{BASE}{extra}"),
        Path::new("sitl/scenarios/test.toml"),
    )
    .map_err(|e| e.to_string())
}

#[test]
fn scenario_bathymetry_and_rangefinder_keys() {
    let s = parse("[bathymetry]\nkind = \"slope\"\ndepth_m = 20.0\nat_m = 100.0\nslope = -0.1\n")
        .unwrap();
    let b = s.vehicle.bathymetry.expect("a seafloor");
    assert_eq!(b.depth_at(200.0, 0.0), 10.0);
    let rf = s
        .vehicle
        .sensors
        .rangefinder
        .clone()
        .expect("fitted by default");
    assert_eq!(rf, RangefinderConfig::default());
    let plant = s.vehicle.build_plant().unwrap();
    assert_eq!(s.vehicle.altitude(plant.state()), Some(5.0));
    let mut sensors = s.vehicle.build_sensors().unwrap();
    let r = sensors.sample(0.0, plant.state()).unwrap();
    assert!((r.range_m.unwrap() - 5.0).abs() < 0.1);

    let s = parse("[rangefinder]\nmax_m = 50.0\nrate_hz = 5.0\noutlier_rate = 0.01\n").unwrap();
    let rf = s.vehicle.sensors.rangefinder.unwrap();
    assert_eq!((rf.max_m, rf.rate_hz, rf.outlier_rate), (50.0, 5.0, 0.01));
    assert!(s.vehicle.bathymetry.is_none());

    let s =
        parse("[bathymetry]\nkind = \"flat\"\ndepth_m = 20.0\n[rangefinder]\nenabled = false\n")
            .unwrap();
    assert!(s.vehicle.sensors.rangefinder.is_none());
    assert!(parse("").unwrap().vehicle.bathymetry.is_none());
    assert!(parse("").unwrap().vehicle.sensors.rangefinder.is_none());
}

#[test]
fn bad_bathymetry_is_refused_by_name() {
    let cases = [
        (
            "[bathymetry]\nkind = \"canyon\"\ndepth_m = 20.0\n",
            "bathymetry.kind",
        ),
        (
            "[bathymetry]\nkind = \"flat\"\ndepth_m = -5.0\n",
            "bathymetry.depth_m",
        ),
        ("[bathymetry]\nkind = \"flat\"\n", "bathymetry.depth_m"),
        (
            "[bathymetry]\nkind = \"ripple\"\ndepth_m = 20.0\namplitude_m = 1.0\nwavelength_m = 0.0\n",
            "bathymetry.wavelength_m",
        ),
        (
            "[bathymetry]\nkind = \"slope\"\ndepth_m = 20.0\nat_m = 1.0\nslope = nan\n",
            "bathymetry.slope",
        ),
        (
            "[bathymetry]\nkind = \"slope\"\ndepth_m = 20.0\nat_m = 1.0\nslope = 0.1\nstep_m = 2.0\n",
            "bathymetry.step_m",
        ),
        (
            "[bathymetry]\nkind = \"flat\"\ndepth_m = 20.0\ndepth = 3.0\n",
            "depth",
        ),
        ("[rangefinder]\nmin_m = 40.0\n", "rangefinder.min_m"),
        ("[rangefinder]\ndropout = 1.5\n", "rangefinder.dropout"),
        ("[rangefinder]\nrate_hz = 0.0\n", "rangefinder.rate_hz"),
    ];
    for (text, key) in cases {
        let e = parse(text).expect_err(text);
        assert!(e.contains(key), "{text:?}: {e}");
        assert!(e.contains("test.toml:"), "names the file and line: {e}");
    }
}

#[test]
fn the_shipped_altitude_scenarios_load() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let slope = Scenario::load(&dir.join("altitude-slope.toml")).unwrap();
    let b = slope.vehicle.bathymetry.unwrap();
    assert_eq!(b.depth_at(0.0, 0.0), 20.0);
    assert!((b.depth_at(375.0, 0.0) - 8.0).abs() < 1e-9);
    let step = Scenario::load(&dir.join("altitude-step.toml")).unwrap();
    let b = step.vehicle.bathymetry.unwrap();
    assert_eq!(
        (b.depth_at(149.0, 0.0), b.depth_at(151.0, 0.0)),
        (20.0, 18.0)
    );
    assert!(step.vehicle.sensors.rangefinder.is_some());
}

fn world_over(seafloor_m: f64, depth: f64) -> WorldConfig {
    let mut world = WorldConfig::remus100().at_depth(depth);
    world.sensors = SensorConfig::ideal(&world.model);
    world.sensors.rangefinder = Some(exact());
    world.bathymetry = Some(Bathymetry::flat(seafloor_m));
    world
}

#[test]
fn distance_sensor_is_streamed_downward_in_centimetres() {
    let sitl = Sitl::spawn(SitlConfig {
        speedup: 20.0,
        world: world_over(25.0, 10.0),
        ..SitlConfig::default()
    })
    .unwrap();
    let mut gcs = Client::gcs(sitl.local_addr());
    let d = gcs.wait_for("DISTANCE_SENSOR", |d| match &d.msg {
        MavMessage::DISTANCE_SENSOR(s) => Some(s.clone()),
        _ => None,
    });
    assert_eq!(
        d.orientation,
        MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_270
    );
    assert_eq!(d.orientation as u8, 25);
    assert_eq!((d.min_distance, d.max_distance), (30, 3000));
    assert!(
        d.current_distance.abs_diff(1500) <= 1,
        "{}",
        d.current_distance
    );
    assert_eq!(d.mavtype, MavDistanceSensor::MAV_DISTANCE_SENSOR_ULTRASOUND);
    assert_eq!((d.id, d.covariance, d.signal_quality), (0, 0, 0));

    // Asked for 10 Hz, as the daemon does.
    assert_eq!(
        gcs.set_interval(132, 100_000.0),
        MavResult::MAV_RESULT_ACCEPTED
    );
    gcs.vehicle_ms();
    let start = gcs.vehicle_ms();
    let mut count = 0;
    let mut now = start;
    while now < start + 3000 {
        let d = gcs.next(crate::serve_support::LIMIT).expect("telemetry");
        match &d.msg {
            MavMessage::ATTITUDE(a) => now = a.time_boot_ms,
            MavMessage::DISTANCE_SENSOR(_) => count += 1,
            _ => {}
        }
    }
    assert!((29..=31).contains(&count), "{count} in 3 s at 10 Hz");

    // A lost rangefinder sends nothing.
    gcs.param_set("SIM_RNG_FAIL", 1.0);
    gcs.sync();
    gcs.drain();
    let start = gcs.vehicle_ms();
    let mut now = start;
    while now < start + 1000 {
        let d = gcs.next(crate::serve_support::LIMIT).expect("telemetry");
        match &d.msg {
            MavMessage::ATTITUDE(a) => now = a.time_boot_ms,
            MavMessage::DISTANCE_SENSOR(_) => panic!("DISTANCE_SENSOR from a failed sensor"),
            _ => {}
        }
    }
}

#[test]
fn without_a_rangefinder_no_distance_sensor_is_sent() {
    let mut world = WorldConfig::remus100().at_depth(5.0);
    world.sensors = SensorConfig::ideal(&world.model);
    let sitl = Sitl::spawn(SitlConfig {
        speedup: 20.0,
        world,
        ..SitlConfig::default()
    })
    .unwrap();
    let mut gcs = Client::gcs(sitl.local_addr());
    let start = gcs.vehicle_ms();
    let mut now = start;
    while now < start + 2000 {
        let d = gcs.next(crate::serve_support::LIMIT).expect("telemetry");
        match &d.msg {
            MavMessage::ATTITUDE(a) => now = a.time_boot_ms,
            MavMessage::DISTANCE_SENSOR(_) => panic!("DISTANCE_SENSOR without a rangefinder"),
            _ => {}
        }
    }
}

fn servo_packet(count: u32) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(&18458u16.to_le_bytes());
    b.extend_from_slice(&1200u16.to_le_bytes());
    b.extend_from_slice(&count.to_le_bytes());
    for _ in 0..16 {
        b.extend_from_slice(&1500u16.to_le_bytes());
    }
    b
}

fn rng_1(reply: &str) -> Option<f64> {
    let json: serde_json::Value = serde_json::from_str(reply.trim()).unwrap();
    json.get("rng_1").map(|v| v.as_f64().unwrap())
}

#[test]
fn json_physics_replies_carry_rng_1() {
    let mut b = JsonBackend::new(world_over(20.0, 2.0), sitl_store()).unwrap();
    let reply = b.handle(&servo_packet(0)).unwrap();
    assert!(reply.contains(",\"rng_1\":"), "{reply}");
    assert!((rng_1(&reply).unwrap() - 18.0).abs() < 0.01, "{reply}");

    b.set_param("SIM_RNG_FAIL", 1.0).unwrap();
    let reply = b.handle(&servo_packet(1)).unwrap();
    assert_eq!(rng_1(&reply), Some(-1.0), "no reading is -1: {reply}");

    let mut plain = JsonBackend::new(WorldConfig::remus100().at_depth(2.0), sitl_store()).unwrap();
    let reply = plain.handle(&servo_packet(0)).unwrap();
    assert!(!reply.contains("rng_1"), "{reply}");
}
