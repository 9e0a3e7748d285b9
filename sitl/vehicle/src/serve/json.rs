//! ArduPilot's JSON physics protocol (`libraries/SITL/SIM_JSON.cpp`; docs/reference/ardupilot-json.md), the
//! physics side, sans I/O: parse a binary servo packet, step the REMUS plant by the frames it
//! advances, and format the sensor reply ArduPilot's parser reads.
//!
//! - Servo packet, little-endian: u16 magic 18458, u16 frame_rate, u32 frame_count, u16 pwm[16]
//!   (40 bytes); magic 29569 carries 32 channels (72 bytes). Anything else: no reply.
//! - Lockstep: each packet advances the plant by (frame_count − last)/frame_rate; the first
//!   packet by one frame; a repeat of the last frame (ArduPilot resends after 1 s of silence)
//!   is answered again without stepping; a frame_count that goes back is a restarted SITL and
//!   resets the world to its initial state and time 0 (or, with `keep_on_restart`, leaves the
//!   vehicle where it is, its time running on: an autopilot rebooting at sea). A gap is
//!   stepped in full up to one second of frames.
//! - Reply: `\n` + one compact JSON object + `\n`. ArduPilot's parser is `strstr`, then a skip
//!   of 2 characters, then `sscanf("[%f, %f, %f]")`, so there is no space after `:` anywhere.
//!   Fields: timestamp (s, physics time), imu.gyro (rad/s, body), imu.accel_body (specific
//!   force, m/s², body: level at rest [0, 0, −g]), position (NED m), velocity (NED m/s),
//!   quaternion (w, x, y, z, body to NED) and attitude (roll, pitch, yaw rad): both, for old
//!   and new parsers. With a rangefinder fitted, also `rng_1` (m): the distance it measured
//!   (ArduPilot's SITL rangefinder backend, RNGFND1_TYPE 100, classes it against its own
//!   RNGFND1_MIN/MAX), or −1 when it has none (a lost sample, no seafloor in view,
//!   SIM_RNG_FAIL): `AP_RangeFinder_SITL` takes a negative distance as NoData, and SIM_JSON
//!   keeps the last `rng_1` it read while the key is absent, so "none" has to be sent. Without
//!   a rangefinder the key is left out and the reply is as it always was.
//! - PWM → surfaces with the SITL's channel map (SIM_FIN_S_CH, SIM_FIN_R_CH, SIM_PROP_CH);
//!   0 = no pulse = fin neutral, propeller off.

use crate::autopilot::actuation::SurfaceMap;
use crate::autopilot::world::{World, WorldConfig, WorldError};
use crate::plant::PlantState;
use depthhold::params::{ParamError, ParamStore};
use std::fmt::Write;

/// Magic of a 16-channel servo packet.
pub const MAGIC_16: u16 = 18458;
/// Magic of a 32-channel servo packet (SERVO_32_ENABLE).
pub const MAGIC_32: u16 = 29569;

/// One servo packet.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServoPacket {
    pub frame_rate: u16,
    pub frame_count: u32,
    /// 16 or 32 PWM values (µs; 0 = no pulse), output 1 first.
    pub pwm: Vec<u16>,
}

/// Why a datagram is not a servo packet.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PacketError {
    #[error("servo packet of {0} bytes: expected 40 (magic 18458) or 72 (magic 29569)")]
    Length(usize),
    #[error("servo packet magic {0}: expected 18458 or 29569")]
    Magic(u16),
    #[error("servo packet of {len} bytes with magic {magic}: the length does not match the magic")]
    Mismatch { magic: u16, len: usize },
    #[error("servo packet frame_rate 0: no frame length")]
    FrameRate,
}

fn u16_at(b: &[u8], i: usize) -> u16 {
    u16::from_le_bytes([b[i], b[i + 1]])
}

/// Parse a servo packet.
pub fn parse_servo_packet(bytes: &[u8]) -> Result<ServoPacket, PacketError> {
    if bytes.len() < 2 {
        return Err(PacketError::Length(bytes.len()));
    }
    let magic = u16_at(bytes, 0);
    let channels = match magic {
        MAGIC_16 => 16,
        MAGIC_32 => 32,
        m => return Err(PacketError::Magic(m)),
    };
    let expected = 8 + 2 * channels;
    if bytes.len() != expected {
        return Err(if bytes.len() == 40 || bytes.len() == 72 {
            PacketError::Mismatch {
                magic,
                len: bytes.len(),
            }
        } else {
            PacketError::Length(bytes.len())
        });
    }
    let frame_rate = u16_at(bytes, 2);
    if frame_rate == 0 {
        return Err(PacketError::FrameRate);
    }
    let frame_count = u32::from_le_bytes([bytes[4], bytes[5], bytes[6], bytes[7]]);
    let pwm = (0..channels).map(|i| u16_at(bytes, 8 + 2 * i)).collect();
    Ok(ServoPacket {
        frame_rate,
        frame_count,
        pwm,
    })
}

/// A number for the reply: finite (a non-finite value would not parse), shortest form.
fn num(out: &mut String, v: f64) {
    let v = if v.is_finite() { v } else { 0.0 };
    let _ = write!(out, "{v}");
}

fn vector(out: &mut String, key: &str, values: &[f64]) {
    let _ = write!(out, "\"{key}\":[");
    for (i, v) in values.iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        num(out, *v);
    }
    out.push(']');
}

/// `rng_1`'s value when the rangefinder has no reading (ArduPilot's "nothing connected").
pub const RNG_NONE: f64 = -1.0;

/// The reply for the plant at `time_s`: `\n{...}\n`, compact.
pub fn format_reply(time_s: f64, state: &PlantState) -> String {
    format_reply_with_range(time_s, state, None)
}

/// [`format_reply`] with `"rng_1":range_m` appended when `range_m` is `Some` (use
/// [`RNG_NONE`] for a rangefinder without a reading).
pub fn format_reply_with_range(time_s: f64, state: &PlantState, range_m: Option<f64>) -> String {
    let mut out = String::with_capacity(320);
    out.push_str("\n{\"timestamp\":");
    num(&mut out, time_s);
    out.push_str(",\"imu\":{");
    let g = state.rates_body();
    vector(&mut out, "gyro", &[g.x, g.y, g.z]);
    out.push(',');
    let a = state.specific_force_body;
    vector(&mut out, "accel_body", &[a.x, a.y, a.z]);
    out.push_str("},");
    let p = state.position_ned;
    vector(&mut out, "position", &[p.x, p.y, p.z]);
    out.push(',');
    let q = state.attitude.quaternion();
    vector(&mut out, "quaternion", &[q.w, q.i, q.j, q.k]);
    out.push(',');
    let e = state.euler();
    vector(&mut out, "attitude", &[e.roll, e.pitch, e.yaw]);
    out.push(',');
    let v = state.velocity_ned();
    vector(&mut out, "velocity", &[v.x, v.y, v.z]);
    if let Some(r) = range_m {
        out.push_str(",\"rng_1\":");
        num(&mut out, r);
    }
    out.push_str("}\n");
    out
}

/// The physics backend of one ArduPilot SITL.
#[derive(Debug, Clone)]
pub struct JsonBackend {
    config: WorldConfig,
    world: World,
    params: ParamStore,
    last_frame: Option<u32>,
    resets: u64,
    keep_on_restart: bool,
    /// Pulses of the last packet on the stern, rudder and propeller outputs.
    pulses: [u16; 3],
}

impl JsonBackend {
    /// A backend for `config` with the SITL table's values `params` (the SIM_ channel map).
    pub fn new(config: WorldConfig, params: ParamStore) -> Result<Self, WorldError> {
        let mut world = World::new(&config)?;
        fin_fault(&mut world, &params, true);
        Ok(Self {
            world,
            config,
            params,
            last_frame: None,
            resets: 0,
            keep_on_restart: false,
            pulses: [0; 3],
        })
    }

    /// The world (true state, time).
    pub fn world(&self) -> &World {
        &self.world
    }

    /// A restarted SITL keeps the world (`true`) or resets it (the default).
    pub fn keep_on_restart(&mut self, keep: bool) {
        self.keep_on_restart = keep;
    }

    /// Times a restarted SITL reset the world.
    pub fn resets(&self) -> u64 {
        self.resets
    }

    /// The SITL parameters in force (the SIM_ channel map, the world's SIM_ values).
    pub fn params(&self) -> &ParamStore {
        &self.params
    }

    /// Change one SITL parameter (validated; on `Err` nothing changes). SIM_FIN_STUCK and
    /// SIM_FIN_JAM_DEG act on the stern plane at once.
    pub fn set_param(&mut self, name: &str, value: f32) -> Result<(), ParamError> {
        self.params.set(name, value)?;
        if name == "SIM_FIN_STUCK" || name == "SIM_FIN_JAM_DEG" {
            fin_fault(&mut self.world, &self.params, name == "SIM_FIN_STUCK");
        }
        Ok(())
    }

    /// Pulses (µs) of the last servo packet on the stern, rudder and propeller outputs.
    pub fn surface_pulses(&self) -> [u16; 3] {
        self.pulses
    }

    /// Handle one datagram: the reply to send back, or `None` (not a servo packet).
    pub fn handle(&mut self, datagram: &[u8]) -> Option<String> {
        let packet = parse_servo_packet(datagram).ok()?;
        self.step(&packet).ok()?;
        Some(format_reply_with_range(
            self.world.time(),
            self.world.state(),
            self.rng_1(),
        ))
    }

    /// The `rng_1` to send: `None` without a rangefinder, the distance it measured (out of
    /// range included), or [`RNG_NONE`].
    pub fn rng_1(&self) -> Option<f64> {
        self.world.rangefinder()?;
        Some(
            self.world
                .readings()
                .range
                .map_or(RNG_NONE, |r| r.distance_m),
        )
    }

    /// Advance the world by the frames `packet` moves on.
    pub fn step(&mut self, packet: &ServoPacket) -> Result<(), WorldError> {
        let frames = match self.last_frame {
            None => 1,
            Some(last) if packet.frame_count == last => 0,
            Some(last) if packet.frame_count < last => {
                if !self.keep_on_restart {
                    self.world = World::new(&self.config)?;
                    fin_fault(&mut self.world, &self.params, true);
                }
                self.resets += 1;
                1
            }
            Some(last) => (packet.frame_count - last).min(u32::from(packet.frame_rate)),
        };
        self.last_frame = Some(packet.frame_count);
        if frames == 0 {
            return Ok(());
        }
        let map = SurfaceMap::from_params(&self.params);
        self.pulses = map.pulses(&packet.pwm);
        let command = map.command(&packet.pwm);
        let dt = f64::from(frames) / f64::from(packet.frame_rate);
        self.world.step(dt, command, &self.params)
    }
}

/// The SITL table's SIM_FIN_STUCK / SIM_FIN_JAM_DEG applied to `world`.
fn fin_fault(world: &mut World, params: &ParamStore, mode_changed: bool) {
    world.apply_fin_fault(
        params.get("SIM_FIN_STUCK"),
        params.get("SIM_FIN_JAM_DEG"),
        mode_changed,
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autopilot::params::sitl_store;

    fn packet(magic: u16, rate: u16, count: u32, pwm: &[u16]) -> Vec<u8> {
        let mut b = Vec::new();
        b.extend_from_slice(&magic.to_le_bytes());
        b.extend_from_slice(&rate.to_le_bytes());
        b.extend_from_slice(&count.to_le_bytes());
        for p in pwm {
            b.extend_from_slice(&p.to_le_bytes());
        }
        b
    }

    #[test]
    fn packets_parse_and_bad_ones_are_refused() {
        let p = parse_servo_packet(&packet(MAGIC_16, 1200, 7, &[1500; 16])).unwrap();
        assert_eq!((p.frame_rate, p.frame_count, p.pwm.len()), (1200, 7, 16));
        let p = parse_servo_packet(&packet(MAGIC_32, 400, 1, &[1100; 32])).unwrap();
        assert_eq!(p.pwm.len(), 32);
        assert_eq!(
            parse_servo_packet(&packet(1234, 1200, 0, &[0; 16])),
            Err(PacketError::Magic(1234))
        );
        assert!(parse_servo_packet(&packet(MAGIC_16, 1200, 0, &[0; 15])).is_err());
        assert!(parse_servo_packet(&packet(MAGIC_32, 1200, 0, &[0; 16])).is_err());
        assert_eq!(
            parse_servo_packet(&packet(MAGIC_16, 0, 0, &[0; 16])),
            Err(PacketError::FrameRate)
        );
        assert!(parse_servo_packet(&[]).is_err());
        assert!(parse_servo_packet(&[0x1a]).is_err());
    }

    #[test]
    fn the_reply_is_compact_and_framed_by_newlines() {
        let b = JsonBackend::new(WorldConfig::remus100().at_depth(2.0), sitl_store()).unwrap();
        let r = format_reply(0.5, b.world().state());
        assert!(r.starts_with("\n{\"timestamp\":0.5,"), "{r}");
        assert!(r.ends_with("}\n"));
        assert!(!r.contains(": ") && !r.contains(", "), "compact: {r}");
        let json: serde_json::Value = serde_json::from_str(r.trim()).unwrap();
        assert_eq!(json["position"][2], 2.0);
        assert_eq!(json["quaternion"][0], 1.0);
    }

    #[test]
    fn lockstep_frames_duplicates_and_resets() {
        let mut b = JsonBackend::new(WorldConfig::remus100().at_depth(2.0), sitl_store()).unwrap();
        let t = |b: &JsonBackend| b.world().time();
        b.handle(&packet(MAGIC_16, 1000, 0, &[0; 16])).unwrap();
        assert!((t(&b) - 0.001).abs() < 1e-12);
        b.handle(&packet(MAGIC_16, 1000, 0, &[0; 16])).unwrap();
        assert!(
            (t(&b) - 0.001).abs() < 1e-12,
            "a resent frame does not step"
        );
        b.handle(&packet(MAGIC_16, 1000, 10, &[0; 16])).unwrap();
        assert!((t(&b) - 0.011).abs() < 1e-12, "a gap of 10 frames steps 10");
        b.handle(&packet(MAGIC_16, 1000, 0, &[0; 16])).unwrap();
        assert!((t(&b) - 0.001).abs() < 1e-12, "frame 0 again: a new run");
        assert_eq!(b.resets(), 1);
        // Kept: a restarted SITL finds the vehicle where it was, time running on.
        let mut k = JsonBackend::new(WorldConfig::remus100().at_depth(2.0), sitl_store()).unwrap();
        k.keep_on_restart(true);
        for n in [1u32, 2, 400] {
            k.handle(&packet(MAGIC_16, 1000, n, &[0; 16])).unwrap();
        }
        let before = t(&k);
        k.handle(&packet(MAGIC_16, 1000, 0, &[0; 16])).unwrap();
        assert_eq!(k.resets(), 1);
        assert!(t(&k) > before, "time runs on: {} after {before}", t(&k));
        assert!(b.handle(b"garbage").is_none());
    }
}
