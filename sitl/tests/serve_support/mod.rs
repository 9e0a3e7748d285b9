//! A MAVLink client for the SITL tests, built on `depthhold::link` (the mavlink crate's
//! ardupilotmega dialect): its own UDP socket on 127.0.0.1:0, its own identity and sequence,
//! and helpers that wait for a message with a wall-clock limit (never a sleep that stands in
//! for vehicle time: times are read from the vehicle's `time_boot_ms`).

use depthhold::link::dialect::{self as apm, MavCmd, MavMessage, MavResult, MavState};
use depthhold::link::frame::{Decoded, FrameEncoder, decode_datagram};
use depthhold::link::messages::{command_long, companion_heartbeat, field_text, header};
use depthhold_vehicle::autopilot::world::WorldConfig;
use depthhold_vehicle::serve::{Sitl, SitlConfig, SitlHandle};
use mavlink::types::CharArray;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

/// Wall-clock limit of any wait: generous, a correct SITL answers in milliseconds.
pub const LIMIT: Duration = Duration::from_secs(20);

/// A SITL on a free loopback port with ideal sensors (noise-free, so assertions are exact),
/// starting at rest at `depth` m.
pub fn sitl_at(depth: f64, speedup: f64) -> SitlHandle {
    let mut world = WorldConfig::remus100().at_depth(depth);
    world.sensors = depthhold_vehicle::sensors::SensorConfig::ideal(&world.model);
    Sitl::spawn(SitlConfig {
        speedup,
        world,
        ..SitlConfig::default()
    })
    .expect("SITL starts")
}

pub struct Client {
    pub socket: UdpSocket,
    pub sitl: SocketAddr,
    pub sysid: u8,
    pub compid: u8,
    encoder: FrameEncoder,
    buf: Vec<u8>,
    /// Frames received but not consumed yet.
    queue: std::collections::VecDeque<Decoded>,
}

impl Client {
    /// A client of the SITL at `sitl` speaking as (`sysid`, `compid`); it announces itself
    /// with a HEARTBEAT so the SITL knows it.
    pub fn new(sitl: SocketAddr, sysid: u8, compid: u8) -> Self {
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        socket
            .set_read_timeout(Some(Duration::from_millis(20)))
            .unwrap();
        let mut c = Self {
            socket,
            sitl,
            sysid,
            compid,
            encoder: FrameEncoder::default(),
            buf: vec![0; 65_536],
            queue: Default::default(),
        };
        c.heartbeat();
        c
    }

    /// A ground station: sysid 255, compid 190.
    pub fn gcs(sitl: SocketAddr) -> Self {
        Self::new(sitl, 255, 190)
    }

    pub fn send(&mut self, msg: &MavMessage) {
        let bytes = self
            .encoder
            .encode(&header(self.sysid, self.compid), msg)
            .unwrap();
        self.socket.send_to(&bytes, self.sitl).unwrap();
    }

    pub fn send_raw(&self, bytes: &[u8]) {
        self.socket.send_to(bytes, self.sitl).unwrap();
    }

    pub fn heartbeat(&mut self) {
        self.send(&companion_heartbeat(MavState::MAV_STATE_ACTIVE));
    }

    /// The next frame, waiting at most `limit`.
    pub fn next(&mut self, limit: Duration) -> Option<Decoded> {
        let end = Instant::now() + limit;
        loop {
            if let Some(d) = self.queue.pop_front() {
                return Some(d);
            }
            if Instant::now() >= end {
                return None;
            }
            if let Ok((n, _)) = self.socket.recv_from(&mut self.buf) {
                self.queue.extend(decode_datagram(&self.buf[..n]));
            }
        }
    }

    /// Wait for the first frame `f` accepts; other frames are consumed. Panics after LIMIT.
    pub fn wait_for<T>(&mut self, what: &str, mut f: impl FnMut(&Decoded) -> Option<T>) -> T {
        let end = Instant::now() + LIMIT;
        let mut seen = std::collections::BTreeMap::<&'static str, usize>::new();
        while Instant::now() < end {
            if let Some(d) = self.next(Duration::from_millis(50)) {
                if let Some(v) = f(&d) {
                    return v;
                }
                *seen
                    .entry(mavlink::Message::message_name(&d.msg))
                    .or_default() += 1;
            }
        }
        panic!("no {what} within {LIMIT:?}; received meanwhile: {seen:?}");
    }

    /// Drop every frame received so far.
    pub fn drain(&mut self) {
        self.queue.clear();
        self.socket.set_nonblocking(true).unwrap();
        while self.socket.recv_from(&mut self.buf).is_ok() {}
        self.socket.set_nonblocking(false).unwrap();
    }

    /// The vehicle's time (ms) of its next ATTITUDE.
    pub fn vehicle_ms(&mut self) -> u32 {
        self.wait_for("ATTITUDE", |d| match &d.msg {
            MavMessage::ATTITUDE(a) => Some(a.time_boot_ms),
            _ => None,
        })
    }

    /// Wait until the vehicle's clock reaches `ms` (from its ATTITUDE stream).
    pub fn wait_vehicle_ms(&mut self, ms: u32) {
        while self.vehicle_ms() < ms {}
    }

    /// Send a COMMAND_LONG to the vehicle and return its ack's result.
    pub fn command(&mut self, cmd: MavCmd, params: [f32; 7]) -> MavResult {
        self.send(&command_long(1, 1, cmd, params));
        let (sysid, compid) = (self.sysid, self.compid);
        self.wait_for("COMMAND_ACK", |d| match &d.msg {
            MavMessage::COMMAND_ACK(a) if a.command == cmd => {
                assert_eq!(
                    (a.target_system, a.target_component),
                    (sysid, compid),
                    "the ack is addressed to the requester"
                );
                Some(a.result)
            }
            _ => None,
        })
    }

    /// Send a PARAM_SET to the vehicle without waiting.
    pub fn param_set_send(&mut self, name: &str, value: f32) {
        self.send(&MavMessage::PARAM_SET(apm::PARAM_SET_DATA {
            param_value: value,
            target_system: 1,
            target_component: 1,
            param_id: CharArray::from(name),
            param_type: apm::MavParamType::MAV_PARAM_TYPE_REAL32,
        }));
    }

    /// PARAM_SET on the vehicle; returns the echoed PARAM_VALUE's value.
    pub fn param_set(&mut self, name: &str, value: f32) -> f32 {
        self.param_set_send(name, value);
        self.param_value(name)
    }

    /// The next PARAM_VALUE of `name`.
    pub fn param_value(&mut self, name: &str) -> f32 {
        self.wait_for("PARAM_VALUE", |d| match &d.msg {
            MavMessage::PARAM_VALUE(v) if field_text(&v.param_id) == name => Some(v.param_value),
            _ => None,
        })
    }

    /// Return once the vehicle has handled every datagram this client sent before: it answers
    /// in order, so the PARAM_VALUE of a PARAM_REQUEST_READ comes after all of them.
    pub fn sync(&mut self) {
        self.send(&MavMessage::PARAM_REQUEST_READ(
            apm::PARAM_REQUEST_READ_DATA {
                param_index: -1,
                target_system: 1,
                target_component: 1,
                param_id: CharArray::from("SERVO9_TRIM"),
            },
        ));
        self.param_value("SERVO9_TRIM");
    }

    /// MAV_CMD_SET_MESSAGE_INTERVAL for message `id` at `interval_us`.
    pub fn set_interval(&mut self, id: u32, interval_us: f32) -> MavResult {
        self.command(
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            [id as f32, interval_us, 0.0, 0.0, 0.0, 0.0, 0.0],
        )
    }
}

/// A SERVO_OUTPUT_RAW's 16 outputs.
pub fn servo_outputs(s: &apm::SERVO_OUTPUT_RAW_DATA) -> [u16; 16] {
    [
        s.servo1_raw,
        s.servo2_raw,
        s.servo3_raw,
        s.servo4_raw,
        s.servo5_raw,
        s.servo6_raw,
        s.servo7_raw,
        s.servo8_raw,
        s.servo9_raw,
        s.servo10_raw,
        s.servo11_raw,
        s.servo12_raw,
        s.servo13_raw,
        s.servo14_raw,
        s.servo15_raw,
        s.servo16_raw,
    ]
}
