//! Cost of the simulation's hot paths: one 20 ms plant step (a control tick at DH_RATE_HZ 50:
//! one RK4 step at the default 50 Hz) in cruise, and one sampling of every sensor. Run with `cargo bench -p depthhold-vehicle --bench plant`.

use depthhold_vehicle::plant::{
    ActuatorCommand, Environment, InitialState, Model, Plant, PlantConfig,
};
use depthhold_vehicle::sensors::{SensorConfig, Sensors};
use divan::Bencher;

fn main() {
    divan::main();
}

fn cruising_plant() -> Plant {
    Plant::new(
        Model::remus100(),
        PlantConfig::default(),
        InitialState::at_depth(10.0, 1.54),
    )
    .expect("plant")
}

#[divan::bench]
fn plant_step_20ms(bencher: Bencher) {
    let mut plant = cruising_plant();
    let command = ActuatorCommand::thrust(0.01, 0.0, 3.86);
    let environment = Environment::calm();
    bencher.bench_local(|| {
        plant
            .step(divan::black_box(0.02), &command, &environment)
            .expect("step");
        // Keep the open-loop-unstable vehicle in cruise so every iteration costs the same.
        if plant.time() > 5.0 {
            plant = cruising_plant();
        }
    });
}

#[divan::bench]
fn sensors_sample(bencher: Bencher) {
    let model = Model::remus100();
    let plant = cruising_plant();
    let mut sensors = Sensors::new(SensorConfig::for_model(&model)).expect("sensors");
    let mut t = 0.0;
    bencher.bench_local(|| {
        t += 0.01;
        sensors
            .sample(t, divan::black_box(plant.state()))
            .expect("sample")
    });
}
