//! The daemon's work per control tick without the sockets: `Core::on_message` for the three
//! telemetry messages of one 50 Hz tick (SCALED_PRESSURE2, LOCAL_POSITION_NED, then the
//! ATTITUDE that closes the tick), engaged and holding, and the frame encode + decode of one
//! DO_SET_SERVO. The end-to-end numbers over loopback (latency, CPU, memory) come from
//! `depthhold-sitl bench`. Run: `cargo bench -j1 --bench daemon`.

use depthhold::daemon::core::{Core, Out};
use depthhold::link::dialect::{
    self as apm, MavAutopilot, MavCmd, MavMessage, MavModeFlag, MavState, MavType,
};
use depthhold::link::frame::{FrameEncoder, decode_datagram};
use depthhold::link::messages::{self, DAEMON_COMPID, header};
use depthhold::params::ParamStore;
use depthhold::params::key;
use divan::{Bencher, black_box};

fn main() {
    divan::main();
}

struct Feed {
    core: Core,
    out: Out,
    ms: u32,
    wall: f64,
}

impl Feed {
    fn new() -> Self {
        let mut p = ParamStore::daemon();
        p.set(key::DH_ENABLE, 1.0).unwrap();
        p.set(key::DH_DEPTH, 10.0).unwrap();
        p.set(key::DH_SURF_PRESS, 1013.25).unwrap();
        let (core, _) = Core::new(p, DAEMON_COMPID).unwrap();
        let mut f = Self {
            core,
            out: Out::default(),
            ms: 0,
            wall: 0.0,
        };
        let hb = messages::heartbeat(
            MavType::MAV_TYPE_SUBMARINE,
            MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
            19,
            MavState::MAV_STATE_ACTIVE,
        );
        f.core.on_message(0.0, &header(1, 1), &hb, &mut f.out);
        for _ in 0..200 {
            f.tick();
        }
        f
    }

    /// One tick's telemetry; returns the messages to send.
    fn tick(&mut self) -> usize {
        self.ms += 20;
        self.wall += 0.02;
        let k = f64::from(self.ms) * 1e-3;
        let z = 10.0 + 0.02 * (0.7 * k).sin();
        let pitch = 0.01 * (0.5 * k).cos();
        let h = header(1, 1);
        let msgs = [
            MavMessage::SCALED_PRESSURE2(apm::SCALED_PRESSURE2_DATA {
                time_boot_ms: self.ms,
                press_abs: (1013.25 + z * 9800.0 * 1.0307 / 100.0) as f32,
                ..apm::SCALED_PRESSURE2_DATA::DEFAULT
            }),
            MavMessage::LOCAL_POSITION_NED(apm::LOCAL_POSITION_NED_DATA {
                time_boot_ms: self.ms,
                vx: 1.54,
                vz: 0.01,
                ..apm::LOCAL_POSITION_NED_DATA::DEFAULT
            }),
            MavMessage::ATTITUDE(apm::ATTITUDE_DATA {
                time_boot_ms: self.ms,
                pitch: pitch as f32,
                pitchspeed: (-0.005 * (0.5 * k).sin()) as f32,
                ..apm::ATTITUDE_DATA::DEFAULT
            }),
        ];
        let mut n = 0;
        for m in &msgs {
            self.out.clear();
            self.core.on_message(self.wall, &h, m, &mut self.out);
            n += self.out.send.len();
        }
        n
    }
}

#[divan::bench]
fn one_tick_of_telemetry(bencher: Bencher) {
    let mut f = Feed::new();
    bencher.bench_local(|| black_box(f.tick()));
}

#[divan::bench]
fn timer(bencher: Bencher) {
    let mut f = Feed::new();
    bencher.bench_local(|| {
        f.wall += 0.001;
        f.out.clear();
        f.core.on_timer(black_box(f.wall), &mut f.out);
    });
}

#[divan::bench]
fn encode_and_decode_a_servo_command(bencher: Bencher) {
    let mut enc = FrameEncoder::default();
    let cmd = messages::command_long(
        1,
        1,
        MavCmd::MAV_CMD_DO_SET_SERVO,
        [9.0, 1523.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    );
    bencher.bench_local(|| {
        let bytes = enc
            .encode(&header(1, DAEMON_COMPID), black_box(&cmd))
            .unwrap();
        decode_datagram(black_box(&bytes)).len()
    });
}

/// A hostile 64 KB datagram of start bytes (each a candidate frame whose checksum fails): the
/// decoder's worst case, linear in the datagram.
#[divan::bench]
fn decode_a_64_kb_datagram_of_start_bytes(bencher: Bencher) {
    let dgram = vec![0xFDu8; 65_507];
    bencher.bench_local(|| decode_datagram(black_box(&dgram)).len());
}
