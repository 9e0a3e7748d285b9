//! The telemetry messages of the simulated ArduSub, built from one instant of the world. Units
//! and meanings follow docs/reference/ardusub-mavlink.md §1.3: SCALED_PRESSURE is the hull's air barometer,
//! SCALED_PRESSURE2 the water-pressure sensor (noise, delay, dropout as configured, plus the
//! depth-glitch fault), GLOBAL_POSITION_INT the true position (`relative_alt` = −depth mm
//! below the water sensor's zero, BARO2_GND_PRESS, as ArduSub reports depth from where it
//! zeroed: the ground truth tests use), LOCAL_POSITION_NED the DVL dead-reckoned position and DVL velocity,
//! VFR_HUD the baro altitude ArduSub computes (9800 Pa/m × BARO_SPEC_GRAV), DISTANCE_SENSOR the
//! downward rangefinder as ArduPilot's `GCS_MAVLINK::send_distance_sensor` sends it (only while
//! the sensor has data, out of range included; see [`distance_sensor`]). Every timestamp is
//! simulated time. Pure functions.

use super::modes::Autopilot;
use super::params::{CHANNELS, IDX};
use super::streams::Stream;
use super::world::World;
use depthhold::link::dialect::{
    self as apm, MavAutopilot, MavMessage, MavProtocolCapability, MavSysStatusSensor, MavType,
};
use depthhold::link::messages::heartbeat;
use depthhold::params::ParamStore;
use std::f64::consts::TAU;

/// Where the simulated vehicle's origin (NED 0, 0, 0) lies: the home BlueOS's SITL uses
/// (`--home -27.563,-48.459,0.0,270.0`), sea level.
pub const HOME_LAT_DEG: f64 = -27.563;
pub const HOME_LON_DEG: f64 = -48.459;
/// Mean Earth radius (m) for the small-offset position conversion.
const EARTH_RADIUS_M: f64 = 6_371_000.0;
/// ArduSub's fixed water column constant (Pa per metre at specific gravity 1).
const PA_PER_METRE: f64 = 9800.0;
/// Hull air temperature (cdegC) of SCALED_PRESSURE.
const HULL_TEMPERATURE_CDEG: i16 = 2500;
/// Battery voltage (mV) SYS_STATUS reports: a full 4S pack.
const BATTERY_MV: u16 = 16_000;

/// The version AUTOPILOT_VERSION reports: ArduSub 4.7.0-dev (FIRMWARE_VERSION_TYPE_DEV = 0).
const FLIGHT_SW_VERSION: u32 = (4 << 24) | (7 << 16);

/// What one instant of the vehicle looks like.
#[derive(Debug, Clone, Copy)]
pub struct Instant<'a> {
    pub time_us: u64,
    pub world: &'a World,
    pub autopilot: &'a Autopilot,
    pub servo_pwm: &'a [u16; CHANNELS],
    pub radio_in: &'a [u16; CHANNELS],
    pub params: &'a ParamStore,
    /// SYSTEM_TIME's Unix time at boot (µs).
    pub unix_boot_us: u64,
    /// Extra depth (m) on this instant's water-pressure sample (the glitch fault).
    pub depth_glitch_m: f64,
}

impl Instant<'_> {
    fn time_boot_ms(&self) -> u32 {
        (self.time_us / 1000) as u32
    }

    fn param(&self, index: usize) -> f64 {
        f64::from(self.params.values()[index])
    }

    /// This instant's water pressure (hPa) with the glitch, `None` when the sample was lost.
    pub fn water_pressure_hpa(&self) -> Option<f64> {
        self.world
            .readings()
            .pressure_hpa
            .map(|p| p + self.depth_glitch_m * self.world.hpa_per_metre())
    }

    /// ArduSub's baro altitude (m, negative under water) from the water sensor.
    fn baro_altitude_m(&self) -> f64 {
        let pressure_pa = 100.0
            * self
                .water_pressure_hpa()
                .unwrap_or_else(|| self.world.pressure_hpa());
        let ground_pa = self.param(IDX.baro2_ground);
        (ground_pa - pressure_pa) / (PA_PER_METRE * self.param(IDX.spec_grav))
    }
}

/// The message of `stream` at this instant; `None` when its sensor sample was lost (or the
/// DVL is switched off, for LOCAL_POSITION_NED).
pub fn build(stream: Stream, at: &Instant) -> Option<MavMessage> {
    Some(match stream {
        Stream::Heartbeat => heartbeat(
            MavType::MAV_TYPE_SUBMARINE,
            MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            at.autopilot.base_mode(),
            at.autopilot.mode.number(),
            at.autopilot.system_status(),
        ),
        Stream::SysStatus => sys_status(),
        Stream::SystemTime => MavMessage::SYSTEM_TIME(apm::SYSTEM_TIME_DATA {
            time_unix_usec: at.unix_boot_us + at.time_us,
            time_boot_ms: at.time_boot_ms(),
        }),
        Stream::ServoOutputRaw => servo_output_raw(at),
        Stream::RcChannels => rc_channels(at),
        Stream::ScaledPressure => MavMessage::SCALED_PRESSURE(apm::SCALED_PRESSURE_DATA {
            time_boot_ms: at.time_boot_ms(),
            press_abs: at.world.surface_hpa() as f32,
            press_diff: 0.0,
            temperature: HULL_TEMPERATURE_CDEG,
            temperature_press_diff: 0,
        }),
        Stream::ScaledPressure2 => MavMessage::SCALED_PRESSURE2(apm::SCALED_PRESSURE2_DATA {
            time_boot_ms: at.time_boot_ms(),
            press_abs: at.water_pressure_hpa()? as f32,
            press_diff: 0.0,
            temperature: (at.param(IDX.water_temp) * 100.0).round() as i16,
            temperature_press_diff: 0,
        }),
        Stream::GlobalPositionInt => global_position_int(at),
        Stream::LocalPositionNed => {
            if at.params.values()[IDX.dvl_enable] == 0.0 {
                return None;
            }
            let p = at.world.dvl_position_ned();
            let v = at.world.dvl_velocity_ned();
            MavMessage::LOCAL_POSITION_NED(apm::LOCAL_POSITION_NED_DATA {
                time_boot_ms: at.time_boot_ms(),
                x: p.x as f32,
                y: p.y as f32,
                z: p.z as f32,
                vx: v.x as f32,
                vy: v.y as f32,
                vz: v.z as f32,
            })
        }
        Stream::VfrHud => vfr_hud(at),
        Stream::DistanceSensor => distance_sensor(at)?,
        Stream::Attitude => {
            let r = at.world.readings();
            let (a, g) = (r.attitude?, r.gyro_rad_s?);
            MavMessage::ATTITUDE(apm::ATTITUDE_DATA {
                time_boot_ms: at.time_boot_ms(),
                roll: a.roll as f32,
                pitch: a.pitch as f32,
                yaw: a.yaw as f32,
                rollspeed: g.x as f32,
                pitchspeed: g.y as f32,
                yawspeed: g.z as f32,
            })
        }
    })
}

fn sys_status() -> MavMessage {
    let sensors = MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_GYRO
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_ACCEL
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_3D_MAG
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
        | MavSysStatusSensor::MAV_SYS_STATUS_AHRS
        | MavSysStatusSensor::MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS;
    MavMessage::SYS_STATUS(apm::SYS_STATUS_DATA {
        onboard_control_sensors_present: sensors,
        onboard_control_sensors_enabled: sensors,
        onboard_control_sensors_health: sensors,
        load: 0,
        voltage_battery: BATTERY_MV,
        current_battery: -1,
        battery_remaining: -1,
        ..apm::SYS_STATUS_DATA::DEFAULT
    })
}

fn servo_output_raw(at: &Instant) -> MavMessage {
    let s = at.servo_pwm;
    MavMessage::SERVO_OUTPUT_RAW(apm::SERVO_OUTPUT_RAW_DATA {
        time_usec: at.time_us as u32,
        servo1_raw: s[0],
        servo2_raw: s[1],
        servo3_raw: s[2],
        servo4_raw: s[3],
        servo5_raw: s[4],
        servo6_raw: s[5],
        servo7_raw: s[6],
        servo8_raw: s[7],
        port: 0,
        servo9_raw: s[8],
        servo10_raw: s[9],
        servo11_raw: s[10],
        servo12_raw: s[11],
        servo13_raw: s[12],
        servo14_raw: s[13],
        servo15_raw: s[14],
        servo16_raw: s[15],
    })
}

fn rc_channels(at: &Instant) -> MavMessage {
    let r = at.radio_in;
    let count = r.iter().rposition(|&v| v != 0).map_or(0, |i| i + 1);
    MavMessage::RC_CHANNELS(apm::RC_CHANNELS_DATA {
        time_boot_ms: at.time_boot_ms(),
        chan1_raw: r[0],
        chan2_raw: r[1],
        chan3_raw: r[2],
        chan4_raw: r[3],
        chan5_raw: r[4],
        chan6_raw: r[5],
        chan7_raw: r[6],
        chan8_raw: r[7],
        chan9_raw: r[8],
        chan10_raw: r[9],
        chan11_raw: r[10],
        chan12_raw: r[11],
        chan13_raw: r[12],
        chan14_raw: r[13],
        chan15_raw: r[14],
        chan16_raw: r[15],
        chan17_raw: 0,
        chan18_raw: 0,
        chancount: count as u8,
        rssi: 0,
    })
}

/// Heading 0..360° of a yaw angle (rad).
fn heading_deg(yaw: f64) -> f64 {
    yaw.rem_euclid(TAU).to_degrees()
}

/// A value in the range of `i16` (saturating), for the cm/s velocity fields.
fn saturating_i16(v: f64) -> i16 {
    v.round().clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
}

fn global_position_int(at: &Instant) -> MavMessage {
    let s = at.world.state();
    let p = s.position_ned;
    let v = s.velocity_ned();
    let lat = HOME_LAT_DEG + (p.x / EARTH_RADIUS_M).to_degrees();
    let lon =
        HOME_LON_DEG + (p.y / (EARTH_RADIUS_M * HOME_LAT_DEG.to_radians().cos())).to_degrees();
    // Depth below the water sensor's zero (BARO2_GND_PRESS), noise-free.
    let zero_hpa = f64::from(at.params.values()[IDX.baro2_ground]) / 100.0;
    let zero = (zero_hpa - at.world.surface_hpa()) / at.world.hpa_per_metre();
    let alt_mm = (-(p.z - zero) * 1000.0).round() as i32;
    let hdg = (heading_deg(s.euler().yaw) * 100.0).round() as u32 % 36_000;
    MavMessage::GLOBAL_POSITION_INT(apm::GLOBAL_POSITION_INT_DATA {
        time_boot_ms: at.time_boot_ms(),
        lat: (lat * 1e7).round() as i32,
        lon: (lon * 1e7).round() as i32,
        alt: alt_mm,
        relative_alt: alt_mm,
        vx: saturating_i16(v.x * 100.0),
        vy: saturating_i16(v.y * 100.0),
        vz: saturating_i16(v.z * 100.0),
        hdg: hdg as u16,
    })
}

fn vfr_hud(at: &Instant) -> MavMessage {
    let s = at.world.state();
    let v = s.velocity_ned();
    let through_water = v - at.world.current_ned(at.params);
    MavMessage::VFR_HUD(apm::VFR_HUD_DATA {
        airspeed: through_water.norm() as f32,
        groundspeed: v.xy().norm() as f32,
        alt: at.baro_altitude_m() as f32,
        climb: -v.z as f32,
        heading: heading_deg(s.euler().yaw).round() as i16 % 360,
        // A Sub's throttle is its vertical thrust, 50 % = none: the SITL has no vertical
        // thrusters, so it never leaves neutral.
        throttle: 50,
    })
}

/// Centimetres of `m` metres as DISTANCE_SENSOR carries them: ArduPilot's
/// `MIN(metres * 100, 65535)` into a u16 (below 0 reads 0).
fn centimetres(m: f64) -> u16 {
    (m * 100.0).clamp(0.0, 65_535.0) as u16
}

/// DISTANCE_SENSOR of the downward rangefinder, as ArduPilot's
/// `GCS_MAVLINK::send_distance_sensor` (libraries/GCS_MAVLink/GCS_Common.cpp) sends it: nothing
/// while the backend has no data (`has_data()` false: NoData, NotConnected — no seafloor in
/// view, a lost sample, SIM_RNG_FAIL), but a message for a reading out of range high or low
/// (`has_data()` is true for OutOfRangeLow/High) carrying the distance measured, beyond
/// max_distance or below min_distance, for the receiver to judge. Covariance 0 (ArduPilot's
/// "unknown"), no field of view or quaternion, signal_quality 0 (ArduPilot's
/// SIGNAL_QUALITY_UNKNOWN, which the analog and SITL backends report), id 0 (the instance),
/// orientation PITCH_270 (downward), type ULTRASOUND (an echo sounder: what the analog
/// backend ArduSub's SITL configures reports).
fn distance_sensor(at: &Instant) -> Option<MavMessage> {
    let config = at.world.rangefinder()?;
    let range = at.world.readings().range?;
    Some(MavMessage::DISTANCE_SENSOR(apm::DISTANCE_SENSOR_DATA {
        time_boot_ms: at.time_boot_ms(),
        min_distance: centimetres(config.min_m),
        max_distance: centimetres(config.max_m),
        current_distance: centimetres(range.distance_m),
        mavtype: apm::MavDistanceSensor::MAV_DISTANCE_SENSOR_ULTRASOUND,
        id: 0,
        orientation: apm::MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_270,
        covariance: 0,
        horizontal_fov: 0.0,
        vertical_fov: 0.0,
        quaternion: [0.0; 4],
        signal_quality: 0,
    }))
}

/// ArduPilot's protocol capabilities, as far as the SITL implements them: PARAM_FLOAT (the
/// C-cast parameter encoding ArduPilot still advertises), COMMAND_INT and MAVLINK2. FTP,
/// missions, fences and the attitude/position target interfaces are not offered: the SITL
/// does not serve them. (PARAM_FLOAT is deprecated in MAVLink; ArduPilot still sends it.)
#[allow(deprecated)]
pub fn capabilities() -> MavProtocolCapability {
    MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2
}

/// AUTOPILOT_VERSION (REQUEST_MESSAGE 148, REQUEST_AUTOPILOT_CAPABILITIES).
pub fn autopilot_version() -> MavMessage {
    let mut custom = [0u8; 8];
    custom.copy_from_slice(b"dhsitl00");
    MavMessage::AUTOPILOT_VERSION(apm::AUTOPILOT_VERSION_DATA {
        capabilities: capabilities(),
        uid: 0x4448_5349_544c_0001,
        flight_sw_version: FLIGHT_SW_VERSION,
        middleware_sw_version: 0,
        os_sw_version: 0,
        board_version: 0,
        vendor_id: 0,
        product_id: 0,
        flight_custom_version: custom,
        middleware_custom_version: [0; 8],
        os_custom_version: [0; 8],
        uid2: [0; 18],
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autopilot::params::sitl_store;
    use crate::autopilot::world::WorldConfig;
    use crate::plant::ActuatorCommand;
    use crate::sensors::SensorConfig;

    fn world(depth: f64) -> World {
        let mut c = WorldConfig::remus100().at_depth(depth);
        c.sensors = SensorConfig::ideal(&c.model);
        World::new(&c).unwrap()
    }

    fn at<'a>(
        w: &'a World,
        a: &'a Autopilot,
        pwm: &'a [u16; CHANNELS],
        p: &'a ParamStore,
    ) -> Instant<'a> {
        Instant {
            time_us: 12_345_678,
            world: w,
            autopilot: a,
            servo_pwm: pwm,
            radio_in: &[0; CHANNELS],
            params: p,
            unix_boot_us: 1_700_000_000_000_000,
            depth_glitch_m: 0.0,
        }
    }

    #[test]
    fn depth_messages_agree_with_the_truth() {
        let w = world(7.5);
        let a = Autopilot::default();
        let p = sitl_store();
        let pwm = [0; CHANNELS];
        let i = at(&w, &a, &pwm, &p);
        let Some(MavMessage::GLOBAL_POSITION_INT(g)) = build(Stream::GlobalPositionInt, &i) else {
            panic!()
        };
        assert_eq!(
            (g.relative_alt, g.alt, g.time_boot_ms),
            (-7500, -7500, 12_345)
        );
        let Some(MavMessage::SCALED_PRESSURE2(s)) = build(Stream::ScaledPressure2, &i) else {
            panic!()
        };
        let expect = 1013.25 + 1030.0 * 9.80665 * 7.5 / 100.0;
        assert!(
            (f64::from(s.press_abs) - expect).abs() < 0.01,
            "{}",
            s.press_abs
        );
        let Some(MavMessage::VFR_HUD(h)) = build(Stream::VfrHud, &i) else {
            panic!()
        };
        // ArduSub divides by 9800 Pa/m: with BARO_SPEC_GRAV 1 it reads ~3 % deep in sea water.
        let baro = -(expect * 100.0 - 101_325.0) / 9800.0;
        assert!((f64::from(h.alt) - baro).abs() < 0.01, "{}", h.alt);
        assert_eq!(h.throttle, 50);
        let Some(MavMessage::SCALED_PRESSURE(air)) = build(Stream::ScaledPressure, &i) else {
            panic!()
        };
        assert!((air.press_abs - 1013.25).abs() < 1e-3);
    }

    #[test]
    fn glitch_and_specific_gravity() {
        let w = world(10.0);
        let a = Autopilot::default();
        let mut p = sitl_store();
        p.set("BARO_SPEC_GRAV", 1.0307).unwrap();
        let pwm = [0; CHANNELS];
        let mut i = at(&w, &a, &pwm, &p);
        let Some(MavMessage::VFR_HUD(h)) = build(Stream::VfrHud, &i) else {
            panic!()
        };
        assert!((h.alt + 10.0).abs() < 0.01, "{}", h.alt);
        i.depth_glitch_m = 5.0;
        let Some(MavMessage::SCALED_PRESSURE2(s)) = build(Stream::ScaledPressure2, &i) else {
            panic!()
        };
        let expect = 1013.25 + 1030.0 * 9.80665 * 15.0 / 100.0;
        assert!((f64::from(s.press_abs) - expect).abs() < 0.01);
    }

    #[test]
    fn servo_output_raw_carries_all_sixteen() {
        let w = world(1.0);
        let a = Autopilot::default();
        let p = sitl_store();
        let mut pwm = [0; CHANNELS];
        for (i, v) in pwm.iter_mut().enumerate() {
            *v = 1000 + i as u16;
        }
        let Some(MavMessage::SERVO_OUTPUT_RAW(s)) =
            build(Stream::ServoOutputRaw, &at(&w, &a, &pwm, &p))
        else {
            panic!()
        };
        assert_eq!(
            (s.servo1_raw, s.servo9_raw, s.servo16_raw),
            (1000, 1008, 1015)
        );
        assert_eq!(s.time_usec, 12_345_678);
    }

    #[test]
    fn local_position_follows_the_dvl_and_can_be_switched_off() {
        let mut w = world(3.0);
        let mut p = sitl_store();
        for _ in 0..100 {
            w.step(0.005, ActuatorCommand::thrust(0.0, 0.0, 10.0), &p)
                .unwrap();
        }
        let a = Autopilot::default();
        let pwm = [0; CHANNELS];
        let Some(MavMessage::LOCAL_POSITION_NED(l)) =
            build(Stream::LocalPositionNed, &at(&w, &a, &pwm, &p))
        else {
            panic!()
        };
        assert!((f64::from(l.z) - 3.0).abs() < 0.01);
        assert!(l.vx > 0.0);
        p.set("SIM_DVL_ENABLE", 0.0).unwrap();
        assert!(build(Stream::LocalPositionNed, &at(&w, &a, &pwm, &p)).is_none());
    }

    #[test]
    fn heartbeat_is_a_submarine_on_ardupilot() {
        let w = world(1.0);
        let a = Autopilot::default();
        let p = sitl_store();
        let pwm = [0; CHANNELS];
        let Some(MavMessage::HEARTBEAT(h)) = build(Stream::Heartbeat, &at(&w, &a, &pwm, &p)) else {
            panic!()
        };
        assert_eq!(h.mavtype, MavType::MAV_TYPE_SUBMARINE);
        assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA);
        assert_eq!(h.custom_mode, 19);
    }
}
