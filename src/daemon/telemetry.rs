//! What the daemon reads from the autopilot's telemetry: ATTITUDE, the depth source chosen by
//! DH_DEPTH_SRC, and LOCAL_POSITION_NED's velocity, turned into samples in SI units (the
//! conversions of docs/reference/ardusub-mavlink.md §1.3). Pure decoding: no state, no clock. Which message
//! ids to ask for at the control rate is decided here too, so the request and the decoding
//! cannot disagree.

use crate::estimate::Attitude;
use mavlink::MessageData;
#[allow(deprecated)]
use mavlink::dialects::ardupilotmega::MavDataStream;
use mavlink::dialects::ardupilotmega::{self as apm, MavMessage};

/// Where depth comes from (DH_DEPTH_SRC).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DepthSource {
    /// 0: SCALED_PRESSURE2.press_abs (the external water barometer on ArduSub).
    Pressure2,
    /// 1: SCALED_PRESSURE.press_abs.
    Pressure1,
    /// 2: SCALED_PRESSURE3.press_abs.
    Pressure3,
    /// 3: GLOBAL_POSITION_INT.relative_alt (mm, up): depth = −relative_alt / 1000.
    RelativeAlt,
    /// 4: VFR_HUD.alt (m, up, no timestamp): depth = −alt.
    VfrHud,
}

impl DepthSource {
    pub fn from_param(value: i32) -> Self {
        match value {
            1 => Self::Pressure1,
            2 => Self::Pressure3,
            3 => Self::RelativeAlt,
            4 => Self::VfrHud,
            _ => Self::Pressure2,
        }
    }

    /// The message that carries it.
    pub fn message_id(self) -> u32 {
        match self {
            Self::Pressure2 => apm::SCALED_PRESSURE2_DATA::ID,
            Self::Pressure1 => apm::SCALED_PRESSURE_DATA::ID,
            Self::Pressure3 => apm::SCALED_PRESSURE3_DATA::ID,
            Self::RelativeAlt => apm::GLOBAL_POSITION_INT_DATA::ID,
            Self::VfrHud => apm::VFR_HUD_DATA::ID,
        }
    }

    /// A pressure (needs the surface calibration) rather than a depth.
    pub fn is_pressure(self) -> bool {
        self.baro_instance().is_some()
    }

    /// The autopilot's barometer (1-based, as in BAROn_GND_PRESS) a pressure source reads.
    pub fn baro_instance(self) -> Option<u8> {
        match self {
            Self::Pressure1 => Some(1),
            Self::Pressure2 => Some(2),
            Self::Pressure3 => Some(3),
            Self::RelativeAlt | Self::VfrHud => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Pressure2 => "SCALED_PRESSURE2",
            Self::Pressure1 => "SCALED_PRESSURE",
            Self::Pressure3 => "SCALED_PRESSURE3",
            Self::RelativeAlt => "GLOBAL_POSITION_INT",
            Self::VfrHud => "VFR_HUD",
        }
    }
}

/// One telemetry sample. `ms` is the autopilot's `time_boot_ms`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Sample {
    Attitude {
        ms: u32,
        attitude: Attitude,
    },
    /// Absolute water pressure (hPa).
    Pressure {
        ms: u32,
        hpa: f64,
    },
    /// Depth (m, down); `ms` is `None` for VFR_HUD, which carries no time.
    Depth {
        ms: Option<u32>,
        z: f64,
    },
    /// Velocity over ground, NED (m/s).
    VelocityNed {
        ms: u32,
        v: [f64; 3],
    },
    /// The autopilot's own depth (GLOBAL_POSITION_INT.relative_alt, m down) when it is not
    /// the depth source: what the ground station shows, to align the zero to.
    AutopilotDepth {
        ms: u32,
        z: f64,
    },
    /// A downward range (m, along the beam): DISTANCE_SENSOR with orientation
    /// MAV_SENSOR_ROTATION_PITCH_270 and its distance inside [min_distance, max_distance).
    Range {
        ms: u32,
        m: f64,
    },
}

/// The rate DISTANCE_SENSOR is asked for in altitude hold (Hz): a sonar's or a DVL's own
/// rate, not the control rate (a held reading sent again would look like a new one).
pub const RANGE_HZ: f64 = 10.0;
/// DISTANCE_SENSOR's message id.
pub const RANGE_ID: u32 = apm::DISTANCE_SENSOR_DATA::ID;

/// A DISTANCE_SENSOR's range (m) when it looks down and holds a reading: ArduPilot sends its
/// distance clamped to the limits when out of range, so a distance at `max_distance` (or past
/// it), below `min_distance` or at 0 is no reading.
fn downward_range(d: &apm::DISTANCE_SENSOR_DATA) -> Option<f64> {
    let down = d.orientation == apm::MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_270;
    let inside = d.current_distance > 0
        && d.current_distance >= d.min_distance
        && (d.max_distance == 0 || d.current_distance < d.max_distance);
    (down && inside).then(|| f64::from(d.current_distance) / 100.0)
}

/// The sample in `msg`, if it is one the daemon uses with this depth source.
pub fn decode(msg: &MavMessage, depth: DepthSource) -> Option<Sample> {
    match (msg, depth) {
        (MavMessage::ATTITUDE(a), _) => Some(Sample::Attitude {
            ms: a.time_boot_ms,
            attitude: Attitude {
                roll: f64::from(a.roll),
                pitch: f64::from(a.pitch),
                yaw: f64::from(a.yaw),
                p: f64::from(a.rollspeed),
                q: f64::from(a.pitchspeed),
                r: f64::from(a.yawspeed),
            },
        }),
        (MavMessage::SCALED_PRESSURE2(p), DepthSource::Pressure2) => Some(Sample::Pressure {
            ms: p.time_boot_ms,
            hpa: f64::from(p.press_abs),
        }),
        (MavMessage::SCALED_PRESSURE(p), DepthSource::Pressure1) => Some(Sample::Pressure {
            ms: p.time_boot_ms,
            hpa: f64::from(p.press_abs),
        }),
        (MavMessage::SCALED_PRESSURE3(p), DepthSource::Pressure3) => Some(Sample::Pressure {
            ms: p.time_boot_ms,
            hpa: f64::from(p.press_abs),
        }),
        (MavMessage::GLOBAL_POSITION_INT(g), DepthSource::RelativeAlt) => Some(Sample::Depth {
            ms: Some(g.time_boot_ms),
            z: -f64::from(g.relative_alt) / 1000.0,
        }),
        (MavMessage::GLOBAL_POSITION_INT(g), _) => Some(Sample::AutopilotDepth {
            ms: g.time_boot_ms,
            z: -f64::from(g.relative_alt) / 1000.0,
        }),
        (MavMessage::VFR_HUD(v), DepthSource::VfrHud) => Some(Sample::Depth {
            ms: None,
            z: -f64::from(v.alt),
        }),
        (MavMessage::LOCAL_POSITION_NED(l), _) => Some(Sample::VelocityNed {
            ms: l.time_boot_ms,
            v: [f64::from(l.vx), f64::from(l.vy), f64::from(l.vz)],
        }),
        (MavMessage::DISTANCE_SENSOR(d), _) => downward_range(d).map(|m| Sample::Range {
            ms: d.time_boot_ms,
            m,
        }),
        _ => None,
    }
}

/// The speed over ground (a DVL-aided EKF's velocity): LOCAL_POSITION_NED.
pub const SPEED_ID: u32 = apm::LOCAL_POSITION_NED_DATA::ID;

/// The messages asked for at the control rate: ATTITUDE, the depth source, LOCAL_POSITION_NED
/// (deduplicated: GLOBAL_POSITION_INT and LOCAL_POSITION_NED are different ids). The
/// autopilot's own depth (GLOBAL_POSITION_INT), which the zero is aligned to, is not asked
/// for: its default rate is plenty, and the rate of a link shared with a ground station is
/// the ground station's to choose.
pub fn wanted_messages(depth: DepthSource) -> Vec<u32> {
    let mut ids = vec![
        apm::ATTITUDE_DATA::ID,
        depth.message_id(),
        apm::LOCAL_POSITION_NED_DATA::ID,
    ];
    ids.dedup();
    ids
}

/// The REQUEST_DATA_STREAM group that carries a message on ArduPilot (docs/reference/ardusub-mavlink.md §1.5),
/// for the fallback when SET_MESSAGE_INTERVAL is refused.
#[allow(deprecated)]
pub fn stream_of(message_id: u32) -> MavDataStream {
    match message_id {
        apm::ATTITUDE_DATA::ID => MavDataStream::MAV_DATA_STREAM_EXTRA1,
        apm::VFR_HUD_DATA::ID => MavDataStream::MAV_DATA_STREAM_EXTRA2,
        apm::DISTANCE_SENSOR_DATA::ID => MavDataStream::MAV_DATA_STREAM_EXTRA3,
        apm::GLOBAL_POSITION_INT_DATA::ID | apm::LOCAL_POSITION_NED_DATA::ID => {
            MavDataStream::MAV_DATA_STREAM_POSITION
        }
        _ => MavDataStream::MAV_DATA_STREAM_RAW_SENSORS,
    }
}

/// A message's name by id, for logs.
pub fn message_name(id: u32) -> &'static str {
    use mavlink::Message as _;
    MavMessage::default_message_from_id(id).map_or("message", |m| m.message_name())
}

#[cfg(test)]
#[allow(deprecated)]
mod tests {
    use super::*;

    #[test]
    fn depth_sources_convert_with_the_right_sign_and_unit() {
        let g = MavMessage::GLOBAL_POSITION_INT(apm::GLOBAL_POSITION_INT_DATA {
            time_boot_ms: 1500,
            relative_alt: -10_250,
            ..apm::GLOBAL_POSITION_INT_DATA::DEFAULT
        });
        assert_eq!(
            decode(&g, DepthSource::RelativeAlt),
            Some(Sample::Depth {
                ms: Some(1500),
                z: 10.25
            })
        );
        // Not the selected source: the autopilot's own depth, to align the zero to.
        assert_eq!(
            decode(&g, DepthSource::Pressure2),
            Some(Sample::AutopilotDepth { ms: 1500, z: 10.25 })
        );
        let v = MavMessage::VFR_HUD(apm::VFR_HUD_DATA {
            alt: -3.5,
            ..apm::VFR_HUD_DATA::DEFAULT
        });
        assert_eq!(
            decode(&v, DepthSource::VfrHud),
            Some(Sample::Depth { ms: None, z: 3.5 })
        );
        let p = MavMessage::SCALED_PRESSURE2(apm::SCALED_PRESSURE2_DATA {
            time_boot_ms: 7,
            press_abs: 2000.5,
            ..apm::SCALED_PRESSURE2_DATA::DEFAULT
        });
        assert_eq!(
            decode(&p, DepthSource::Pressure2),
            Some(Sample::Pressure { ms: 7, hpa: 2000.5 })
        );
        assert_eq!(decode(&p, DepthSource::Pressure1), None);
    }

    #[test]
    fn attitude_and_velocity_are_always_read() {
        let a = MavMessage::ATTITUDE(apm::ATTITUDE_DATA {
            time_boot_ms: 20,
            pitch: 0.25,
            pitchspeed: -0.5,
            ..apm::ATTITUDE_DATA::DEFAULT
        });
        let Some(Sample::Attitude { ms, attitude }) = decode(&a, DepthSource::VfrHud) else {
            panic!()
        };
        assert_eq!((ms, attitude.pitch, attitude.q), (20, 0.25, -0.5));
        let l = MavMessage::LOCAL_POSITION_NED(apm::LOCAL_POSITION_NED_DATA {
            time_boot_ms: 30,
            vx: 1.5,
            vz: 0.25,
            ..apm::LOCAL_POSITION_NED_DATA::DEFAULT
        });
        assert_eq!(
            decode(&l, DepthSource::Pressure2),
            Some(Sample::VelocityNed {
                ms: 30,
                v: [1.5, 0.0, 0.25]
            })
        );
    }

    #[test]
    fn wanted_messages_and_their_fallback_streams() {
        assert_eq!(wanted_messages(DepthSource::Pressure2), vec![30, 137, 32]);
        assert_eq!(wanted_messages(DepthSource::RelativeAlt), vec![30, 33, 32]);
        assert_eq!(stream_of(30), MavDataStream::MAV_DATA_STREAM_EXTRA1);
        assert_eq!(stream_of(137), MavDataStream::MAV_DATA_STREAM_RAW_SENSORS);
        assert_eq!(stream_of(33), MavDataStream::MAV_DATA_STREAM_POSITION);
        assert_eq!(stream_of(74), MavDataStream::MAV_DATA_STREAM_EXTRA2);
        for v in 0..=4 {
            assert_eq!(
                DepthSource::from_param(v).message_id(),
                wanted_messages(DepthSource::from_param(v))[1]
            );
        }
    }
}
