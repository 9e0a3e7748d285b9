//! Cost of one control period of the simulated ArduSub (`Vehicle::step`: servo outputs, the
//! plant, the sensors, due telemetry) and of one JSON-physics frame. `serve --speedup 50` runs
//! 10 000 vehicle steps per wall second, so one must cost well under 100 µs. Run with
//! `cargo bench -p depthhold-vehicle --bench vehicle`.

use depthhold_vehicle::autopilot::Vehicle;
use depthhold_vehicle::autopilot::params::sitl_store;
use depthhold_vehicle::autopilot::world::WorldConfig;
use depthhold_vehicle::serve::JsonBackend;
use divan::Bencher;

fn main() {
    divan::main();
}

#[divan::bench]
fn vehicle_step_5ms(bencher: Bencher) {
    let world = WorldConfig::remus100().at_depth(10.0);
    let mut vehicle = Vehicle::new(&world, sitl_store(), 0).expect("vehicle");
    let mut out = Vec::new();
    bencher.bench_local(|| {
        vehicle.step(&mut out).expect("step");
        out.clear();
    });
}

#[divan::bench]
fn json_frame_1200hz(bencher: Bencher) {
    let world = WorldConfig::remus100().at_depth(2.0);
    let mut backend = JsonBackend::new(world, sitl_store()).expect("backend");
    let mut packet = vec![0x1a, 0x48, 0xb0, 0x04, 0, 0, 0, 0];
    packet.extend(std::iter::repeat_n([0xdc, 0x05], 16).flatten());
    let mut frame = 0u32;
    bencher.bench_local(|| {
        packet[4..8].copy_from_slice(&frame.to_le_bytes());
        frame += 1;
        divan::black_box(backend.handle(&packet));
    });
}
