//! The 16 servo outputs and their SERVOn_FUNCTION, as ArduPilot's SRV_Channel treats the
//! functions the SITL simulates (`AP_ServoRelayEvents::do_set_servo`, `SRV_Channel::calc_pwm`;
//! docs/reference/ardusub-mavlink.md §2.1):
//! - 0 Disabled: shows the last MAV_CMD_DO_SET_SERVO value (0, no pulse, until one arrives);
//!   it holds forever, armed or not.
//! - 1 RCPassThru and 51..66 RCIN1..16: follow RC input (channel n, or input f − 50). After a
//!   DO_SET_SERVO they show its value until the RC input moves by more than the dead zone
//!   (RCn_DZ, 0 here), as `ignore_small_rcin_changes` does.
//! - 33..40 Motor1..8: the thrusters at neutral, 1500 µs (no pilot input is simulated).
//! - anything else: the channel's SERVOn_TRIM (the SITL does not simulate that function).
//!
//! DO_SET_SERVO is accepted only on outputs whose function is 0, 1 or 51..66; the value is
//! written raw (not clamped to SERVOn_MIN/MAX).
//!
//! An override (`SRV_Channels:set_output_pwm_chan_timeout` of a Lua script: the vehicle
//! takes depthhold's DH_OUT_MODE 2 messages as `scripts/depthhold-watchdog.lua` does) shows
//! its value until it lapses, then the output shows what it would without it; an output of
//! function 0 first overridden starts from SERVOn_TRIM, as the script sets it. Owns no I/O.

use super::params::CHANNELS;

/// SERVOn_FUNCTION codes the SITL knows.
pub mod function {
    pub const DISABLED: i32 = 0;
    pub const RC_PASS_THRU: i32 = 1;
    pub const MOTOR1: i32 = 33;
    pub const MOTOR8: i32 = 40;
    pub const RCIN1: i32 = 51;
    pub const RCIN16: i32 = 66;
}

/// Neutral thruster PWM.
pub const MOTOR_NEUTRAL_PWM: u16 = 1500;

/// RCn_DZ: an RC input change larger than this ends a DO_SET_SERVO hold on a passthrough.
const RC_DEAD_ZONE: u16 = 0;

/// Why a DO_SET_SERVO was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ServoRefusal {
    /// No such output.
    NoChannel,
    /// The output has a function (ArduPilot: "ServoRelayEvent: Channel %d is already in use").
    InUse,
}

/// The RC input channel an output follows under `function`, if it is a passthrough.
fn passthrough_source(channel: usize, function: i32) -> Option<usize> {
    match function {
        function::RC_PASS_THRU => Some(channel),
        f @ function::RCIN1..=function::RCIN16 => usize::try_from(f - function::RCIN1 + 1).ok(),
        _ => None,
    }
}

/// Whether DO_SET_SERVO may write an output with this function.
pub fn accepts_set_servo(function: i32) -> bool {
    function == function::DISABLED || passthrough_source(1, function).is_some()
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Output {
    /// The value shown (µs; 0 = no pulse).
    pwm: u16,
    /// A DO_SET_SERVO value holds a passthrough output until the RC input moves.
    holding: bool,
    /// RC input when the passthrough last followed it.
    previous_radio_in: u16,
    /// An override: its value and when it lapses (µs of vehicle time).
    overridden: Option<(u16, u64)>,
}

/// The servo outputs.
#[derive(Debug, Clone, Default)]
pub struct ServoOutputs {
    outputs: [Output; CHANNELS],
}

impl ServoOutputs {
    /// Output `channel` (1-based), or the refusal for a channel that does not exist.
    fn output_mut(&mut self, channel: usize) -> Result<&mut Output, ServoRefusal> {
        channel
            .checked_sub(1)
            .and_then(|i| self.outputs.get_mut(i))
            .ok_or(ServoRefusal::NoChannel)
    }

    /// MAV_CMD_DO_SET_SERVO: output `channel` (1-based) to `pwm` µs, given its function.
    pub fn set_servo(
        &mut self,
        channel: usize,
        pwm: u16,
        function: i32,
    ) -> Result<(), ServoRefusal> {
        let out = self.output_mut(channel)?;
        if !accepts_set_servo(function) {
            return Err(ServoRefusal::InUse);
        }
        out.pwm = pwm;
        out.holding = true;
        Ok(())
    }

    /// Override output `channel` (1-based) with `pwm` until vehicle time `until_us`; an
    /// output of function 0 overridden for the first time is set to `trim` beneath it.
    pub fn set_override(
        &mut self,
        channel: usize,
        pwm: u16,
        until_us: u64,
        function: i32,
        trim: u16,
    ) -> Result<(), ServoRefusal> {
        let out = self.output_mut(channel)?;
        if function == function::DISABLED && out.overridden.is_none() && out.pwm == 0 {
            out.pwm = trim;
        }
        out.overridden = Some((pwm, until_us));
        Ok(())
    }

    /// Recompute every output at vehicle time `now_us` from its function (`functions[i]`
    /// of output i+1), the RC inputs, the trims and the overrides in force; returns the PWM
    /// of each output.
    pub fn update(
        &mut self,
        now_us: u64,
        functions: &[i32; CHANNELS],
        trims: &[u16; CHANNELS],
        radio_in: &[u16; CHANNELS],
    ) -> [u16; CHANNELS] {
        let mut pwm = [0; CHANNELS];
        for (i, out) in self.outputs.iter_mut().enumerate() {
            if out.overridden.is_some_and(|(_, until)| now_us >= until) {
                out.overridden = None;
            }
            let f = functions[i];
            if let Some(source) = passthrough_source(i + 1, f) {
                let input = radio_in[source - 1];
                if !out.holding {
                    out.pwm = input;
                    out.previous_radio_in = input;
                } else if input.abs_diff(out.previous_radio_in) > RC_DEAD_ZONE {
                    out.pwm = input;
                    out.previous_radio_in = input;
                    out.holding = false;
                }
            } else if (function::MOTOR1..=function::MOTOR8).contains(&f) {
                out.pwm = MOTOR_NEUTRAL_PWM;
                out.holding = false;
            } else if f != function::DISABLED {
                out.pwm = trims[i];
                out.holding = false;
            }
            pwm[i] = out.overridden.map_or(out.pwm, |(p, _)| p);
        }
        pwm
    }

    /// The PWM each output shows now.
    pub fn pwm(&self) -> [u16; CHANNELS] {
        let mut out = [0; CHANNELS];
        for (o, s) in out.iter_mut().zip(&self.outputs) {
            *o = s.overridden.map_or(s.pwm, |(p, _)| p);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn functions() -> [i32; CHANNELS] {
        let mut f = [0; CHANNELS];
        for (i, v) in f.iter_mut().enumerate().take(8) {
            *v = 33 + i as i32;
        }
        f
    }

    const TRIMS: [u16; CHANNELS] = [1500; CHANNELS];

    #[test]
    fn set_servo_only_on_free_and_passthrough_outputs() {
        let mut s = ServoOutputs::default();
        let mut f = functions();
        assert_eq!(s.set_servo(3, 1700, f[2]), Err(ServoRefusal::InUse));
        assert_eq!(s.set_servo(0, 1700, 0), Err(ServoRefusal::NoChannel));
        assert_eq!(s.set_servo(17, 1700, 0), Err(ServoRefusal::NoChannel));
        assert_eq!(s.set_servo(9, 1700, f[8]), Ok(()));
        f[9] = 1;
        assert_eq!(s.set_servo(10, 1700, f[9]), Ok(()));
        f[10] = 62; // RCIN12
        assert_eq!(s.set_servo(11, 1700, f[10]), Ok(()));
        f[11] = 181; // Lights1
        assert_eq!(s.set_servo(12, 1700, f[11]), Err(ServoRefusal::InUse));
    }

    #[test]
    fn disabled_output_holds_the_commanded_value() {
        let mut s = ServoOutputs::default();
        let f = functions();
        let pwm = s.update(0, &f, &TRIMS, &[0; CHANNELS]);
        assert_eq!(&pwm[..8], &[1500; 8]);
        assert_eq!(pwm[8], 0, "no pulse until commanded");
        s.set_servo(9, 1900, f[8]).unwrap();
        for _ in 0..10 {
            assert_eq!(s.update(0, &f, &TRIMS, &[1234; CHANNELS])[8], 1900);
        }
    }

    #[test]
    fn passthrough_follows_rc_and_a_set_servo_holds_until_rc_moves() {
        let mut s = ServoOutputs::default();
        let mut f = functions();
        f[8] = 62; // output 9 follows RC input 12
        let mut rc = [0u16; CHANNELS];
        rc[11] = 1600;
        assert_eq!(s.update(0, &f, &TRIMS, &rc)[8], 1600);
        s.set_servo(9, 1300, f[8]).unwrap();
        assert_eq!(
            s.update(0, &f, &TRIMS, &rc)[8],
            1300,
            "RC unchanged: the command holds"
        );
        rc[11] = 1601;
        assert_eq!(
            s.update(0, &f, &TRIMS, &rc)[8],
            1601,
            "RC moved: it follows again"
        );
        rc[11] = 0;
        assert_eq!(
            s.update(0, &f, &TRIMS, &rc)[8],
            0,
            "override lapsed: no pulse"
        );
        // RCPassThru follows its own channel number.
        f[9] = 1;
        rc[9] = 1450;
        assert_eq!(s.update(0, &f, &TRIMS, &rc)[9], 1450);
    }

    #[test]
    fn other_functions_show_trim_and_motors_neutral() {
        let mut s = ServoOutputs::default();
        let mut f = functions();
        f[12] = 181;
        let mut trims = TRIMS;
        trims[12] = 1100;
        let pwm = s.update(0, &f, &trims, &[0; CHANNELS]);
        assert_eq!(pwm[12], 1100);
        assert_eq!(pwm[0], MOTOR_NEUTRAL_PWM);
        assert_eq!(s.pwm(), pwm);
    }
}
