//! The commands the simulated ArduSub answers, from COMMAND_LONG and COMMAND_INT alike (recent
//! ArduPilot converts one into the other), each with the COMMAND_ACK result ArduPilot gives
//! and the ack addressed to the requester (docs/reference/ardusub-mavlink.md §1.6, §2.1, §3.2, §7):
//! COMPONENT_ARM_DISARM, DO_SET_MODE (and the SET_MODE message), DO_SET_SERVO,
//! SET_MESSAGE_INTERVAL, GET_MESSAGE_INTERVAL, REQUEST_MESSAGE, REQUEST_AUTOPILOT_CAPABILITIES
//! and PREFLIGHT_CALIBRATION. Anything else is MAV_RESULT_UNSUPPORTED. Owns no I/O.

// REQUEST_DATA_STREAM, SET_MODE and their enums are deprecated in MAVLink, and ArduSub still
// serves them (so do QGC and MAVProxy): the SITL must too.
#![allow(deprecated)]

use super::modes::Mode;
use super::params::IDX;
use super::servos::ServoRefusal;
use super::streams::{Interval, Stream};
use super::{Vehicle, telemetry};
use depthhold::link::MavHeader;
use depthhold::link::dialect::{
    self as apm, MavCmd, MavMessage, MavModeFlag, MavResult, MavSeverity, SET_MODE_DATA,
};
use depthhold::link::messages::sender_system;

/// AUTOPILOT_VERSION's message id.
const AUTOPILOT_VERSION_ID: u32 = 148;

/// What to send after the ack.
enum Then {
    Nothing,
    AutopilotVersion,
    Once(Stream),
    Interval(Stream),
}

/// A float parameter as a whole number, if it is one within `u32`.
fn whole(p: f32) -> Option<u32> {
    (p.is_finite() && p >= 0.0 && p.fract() == 0.0 && p <= u32::MAX as f32).then_some(p as u32)
}

impl Vehicle {
    /// Handle a command with its seven parameters; queue its ack and what follows.
    pub(super) fn command(&mut self, from: &MavHeader, command: MavCmd, p: [f32; 7]) {
        let (result, then) = match command {
            MavCmd::MAV_CMD_COMPONENT_ARM_DISARM => (self.arm_disarm(p[0]), Then::Nothing),
            MavCmd::MAV_CMD_DO_SET_MODE => {
                let base = MavModeFlag::from_bits_truncate(p[0].clamp(0.0, 255.0) as u8);
                (self.set_mode(base, whole(p[1])), Then::Nothing)
            }
            MavCmd::MAV_CMD_DO_SET_SERVO => (self.do_set_servo(p[0], p[1]), Then::Nothing),
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => self.set_message_interval(p[0], p[1]),
            MavCmd::MAV_CMD_GET_MESSAGE_INTERVAL => {
                match whole(p[0]).and_then(Stream::from_message_id) {
                    Some(s) => (MavResult::MAV_RESULT_ACCEPTED, Then::Interval(s)),
                    None => (MavResult::MAV_RESULT_FAILED, Then::Nothing),
                }
            }
            MavCmd::MAV_CMD_REQUEST_MESSAGE => match whole(p[0]) {
                Some(AUTOPILOT_VERSION_ID) => {
                    (MavResult::MAV_RESULT_ACCEPTED, Then::AutopilotVersion)
                }
                id => match id.and_then(Stream::from_message_id) {
                    Some(s) => (MavResult::MAV_RESULT_ACCEPTED, Then::Once(s)),
                    None => (MavResult::MAV_RESULT_FAILED, Then::Nothing),
                },
            },
            MavCmd::MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES => {
                if p[0] == 1.0 {
                    (MavResult::MAV_RESULT_ACCEPTED, Then::AutopilotVersion)
                } else {
                    (MavResult::MAV_RESULT_FAILED, Then::Nothing)
                }
            }
            MavCmd::MAV_CMD_PREFLIGHT_CALIBRATION => {
                (self.preflight_calibration(&p), Then::Nothing)
            }
            _ => (MavResult::MAV_RESULT_UNSUPPORTED, Then::Nothing),
        };
        self.ack(from, command, result);
        match then {
            Then::Nothing => {}
            Then::AutopilotVersion => self.reply([telemetry::autopilot_version()]),
            Then::Once(s) => self.send_once(s),
            Then::Interval(s) => {
                let interval_us = self
                    .schedule
                    .interval_us(s)
                    .map_or(-1, |us| i32::try_from(us).unwrap_or(i32::MAX));
                self.reply([MavMessage::MESSAGE_INTERVAL(apm::MESSAGE_INTERVAL_DATA {
                    interval_us,
                    message_id: s.message_id() as u16,
                })]);
            }
        }
    }

    fn ack(&mut self, from: &MavHeader, command: MavCmd, result: MavResult) {
        self.reply([MavMessage::COMMAND_ACK(apm::COMMAND_ACK_DATA {
            command,
            result,
            target_system: sender_system(from).unwrap_or(0),
            target_component: from.component_id,
            ..apm::COMMAND_ACK_DATA::DEFAULT
        })]);
    }

    /// SET_MODE (message 11): answered with a COMMAND_ACK for MAV_CMD_DO_SET_MODE, as
    /// ArduPilot does.
    pub(super) fn set_mode_message(&mut self, from: &MavHeader, m: &SET_MODE_DATA) {
        let result = self.set_mode(m.base_mode, Some(m.custom_mode));
        self.ack(from, MavCmd::MAV_CMD_DO_SET_MODE, result);
    }

    /// ArduPilot's `_set_mode_common`: only custom modes; an unknown or unavailable mode
    /// FAILED, no custom-mode flag DENIED.
    fn set_mode(&mut self, base: MavModeFlag, custom: Option<u32>) -> MavResult {
        if !base.contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED) {
            return MavResult::MAV_RESULT_DENIED;
        }
        match custom.and_then(Mode::from_number).filter(|m| m.available()) {
            Some(mode) => {
                self.autopilot.mode = mode;
                MavResult::MAV_RESULT_ACCEPTED
            }
            None => MavResult::MAV_RESULT_FAILED,
        }
    }

    /// param1 1 arms, 0 disarms (either is ACCEPTED when already so), anything else is
    /// UNSUPPORTED. The SITL's arming checks always pass.
    fn arm_disarm(&mut self, param1: f32) -> MavResult {
        if param1 == 1.0 {
            self.autopilot.armed = true;
            MavResult::MAV_RESULT_ACCEPTED
        } else if param1 == 0.0 {
            self.autopilot.armed = false;
            MavResult::MAV_RESULT_ACCEPTED
        } else {
            MavResult::MAV_RESULT_UNSUPPORTED
        }
    }

    fn do_set_servo(&mut self, channel: f32, pwm: f32) -> MavResult {
        let channel = if channel.is_finite() {
            channel.round().clamp(0.0, 255.0) as usize
        } else {
            0
        };
        let pwm = if pwm.is_finite() {
            pwm.round().clamp(0.0, f32::from(u16::MAX)) as u16
        } else {
            0
        };
        let function = channel
            .checked_sub(1)
            .and_then(|i| IDX.servo_function.get(i))
            .map_or(0, |&i| self.param(i) as i32);
        match self.servos.set_servo(channel, pwm, function) {
            Ok(()) => {
                self.update_outputs();
                MavResult::MAV_RESULT_ACCEPTED
            }
            Err(ServoRefusal::NoChannel) => MavResult::MAV_RESULT_FAILED,
            Err(ServoRefusal::InUse) => {
                self.text(
                    MavSeverity::MAV_SEVERITY_INFO,
                    &format!("ServoRelayEvent: Channel {channel} is already in use"),
                );
                MavResult::MAV_RESULT_FAILED
            }
        }
    }

    fn set_message_interval(&mut self, id: f32, interval_us: f32) -> (MavResult, Then) {
        let Some(stream) = whole(id).and_then(Stream::from_message_id) else {
            return (MavResult::MAV_RESULT_FAILED, Then::Nothing);
        };
        match Interval::from_param(interval_us) {
            Some(interval) => {
                self.schedule.set(stream, interval, self.time_us);
                (MavResult::MAV_RESULT_ACCEPTED, Then::Nothing)
            }
            None => (MavResult::MAV_RESULT_DENIED, Then::Nothing),
        }
    }

    /// Refused while armed (TEMPORARILY_REJECTED, ArduPilot's "*preflight*" rule). The ground
    /// pressure (param3 = 1) becomes the water sensor's current reading, as ArduSub's
    /// `calibrate()` does wherever the vehicle is; a gyro calibration (param1 = 1) is a
    /// no-op that succeeds. Other calibrations are UNSUPPORTED.
    fn preflight_calibration(&mut self, p: &[f32; 7]) -> MavResult {
        if self.autopilot.armed {
            return MavResult::MAV_RESULT_TEMPORARILY_REJECTED;
        }
        if p[2] == 1.0 {
            self.text(MavSeverity::MAV_SEVERITY_INFO, "Calibrating barometer");
            let water_pa = self.world.pressure_hpa() * 100.0;
            let air_pa = self.world.surface_hpa() * 100.0;
            self.set_internal(IDX.baro2_ground, water_pa as f32);
            self.set_internal(IDX.baro1_ground, air_pa as f32);
            self.text(
                MavSeverity::MAV_SEVERITY_INFO,
                "Barometer calibration complete",
            );
            return MavResult::MAV_RESULT_ACCEPTED;
        }
        if p[0] == 1.0 {
            return MavResult::MAV_RESULT_ACCEPTED;
        }
        MavResult::MAV_RESULT_UNSUPPORTED
    }
}
