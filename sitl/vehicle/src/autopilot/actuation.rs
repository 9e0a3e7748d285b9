//! The simulated hardware between the servo outputs and the plant: which output drives which
//! surface (SIM_FIN_S_CH, SIM_FIN_R_CH, SIM_PROP_CH) and how a pulse width becomes a fin angle
//! or a thrust. Shared by `serve` (outputs of the simulated ArduSub) and `json-physics`
//! (outputs of a real one). Pure functions.
//!
//! - Fins: PWM 1100…1900 ↔ −SIM_FIN_MAX…+SIM_FIN_MAX, linear, 1500 neutral, clamped at the
//!   ends; PWM > 1500 gives δ > 0, i.e. the stern plane pitches the nose down (docs/architecture.md).
//! - Propeller: 1500 no thrust, 1900 SIM_PROP_MAX ahead, linear in thrust; below 1500 astern,
//!   1100 full astern; clamped at ±SIM_PROP_MAX.
//! - Only a pulse strictly between 1000 and 2000 µs is a command, the rule of ArduPilot's own
//!   submarine SITL (`SIM_Submarine`): 0 (no pulse: an output with nothing on it) and the
//!   1000 µs ArduPilot puts on unconfigured outputs at boot are no signal — fin neutral,
//!   propeller off. Output 0 in the map means "not connected".

use super::params::IDX;
use crate::plant::ActuatorCommand;
use depthhold::params::ParamStore;

/// Neutral pulse width (µs).
pub const PWM_NEUTRAL: f64 = 1500.0;
/// Pulse width change (µs) from neutral to full travel.
pub const PWM_HALF_RANGE: f64 = 400.0;
/// Full travel −1…+1 of a pulse, or `None` for no signal (not strictly within 1000…2000 µs).
pub fn normalised(pwm: u16) -> Option<f64> {
    (pwm > 1000 && pwm < 2000)
        .then(|| ((f64::from(pwm) - PWM_NEUTRAL) / PWM_HALF_RANGE).clamp(-1.0, 1.0))
}

/// Which output drives which surface, and their scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceMap {
    /// 1-based output numbers; 0 = not connected.
    pub stern_channel: usize,
    pub rudder_channel: usize,
    pub prop_channel: usize,
    /// Fin deflection at full travel (rad).
    pub fin_max_rad: f64,
    /// Thrust at full travel (N).
    pub prop_max_n: f64,
}

impl SurfaceMap {
    /// The map the SIM_ parameters describe.
    pub fn from_params(store: &ParamStore) -> Self {
        let v = store.values();
        let channel = |i: usize| v[i].max(0.0) as usize;
        Self {
            stern_channel: channel(IDX.fin_s_ch),
            rudder_channel: channel(IDX.fin_r_ch),
            prop_channel: channel(IDX.prop_ch),
            fin_max_rad: f64::from(v[IDX.fin_max]).to_radians(),
            prop_max_n: f64::from(v[IDX.prop_max]),
        }
    }

    /// The pulse on output `channel` (1-based) of `pwm`; 0 when not connected or absent.
    fn pulse(pwm: &[u16], channel: usize) -> u16 {
        channel
            .checked_sub(1)
            .and_then(|i| pwm.get(i))
            .copied()
            .unwrap_or(0)
    }

    /// The pulses on the stern, rudder and propeller outputs of `pwm` (0 where absent).
    pub fn pulses(&self, pwm: &[u16]) -> [u16; 3] {
        [self.stern_channel, self.rudder_channel, self.prop_channel].map(|c| Self::pulse(pwm, c))
    }

    /// Fin angle (rad) a pulse commands.
    pub fn fin_angle(&self, pwm: u16) -> f64 {
        normalised(pwm).map_or(0.0, |x| x * self.fin_max_rad)
    }

    /// Thrust (N) a pulse commands.
    pub fn thrust(&self, pwm: u16) -> f64 {
        normalised(pwm).map_or(0.0, |x| x * self.prop_max_n)
    }

    /// The actuator command of a set of outputs (`pwm[i]` is output i+1; at most 32).
    pub fn command(&self, pwm: &[u16]) -> ActuatorCommand {
        ActuatorCommand::thrust(
            self.fin_angle(Self::pulse(pwm, self.stern_channel)),
            self.fin_angle(Self::pulse(pwm, self.rudder_channel)),
            self.thrust(Self::pulse(pwm, self.prop_channel)),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autopilot::params::{CHANNELS, sitl_store};
    use crate::plant::Propulsion;

    fn map() -> SurfaceMap {
        SurfaceMap::from_params(&sitl_store())
    }

    #[test]
    fn fin_scale_and_sign() {
        let m = map();
        let max = 15f64.to_radians();
        assert_eq!(m.fin_angle(1500), 0.0);
        assert!(
            (m.fin_angle(1900) - max).abs() < 1e-12,
            "PWM > 1500: nose down, δ > 0"
        );
        assert!((m.fin_angle(1100) + max).abs() < 1e-12);
        assert!((m.fin_angle(1700) - max / 2.0).abs() < 1e-12);
        assert!((m.fin_angle(1950) - max).abs() < 1e-12, "clamped");
        assert!((m.fin_angle(1001) + max).abs() < 1e-12, "clamped");
        assert_eq!(m.fin_angle(0), 0.0, "no pulse: neutral");
        assert_eq!(
            m.fin_angle(1000),
            0.0,
            "ArduPilot's boot value of an idle output"
        );
        assert_eq!(m.fin_angle(2000), 0.0);
        assert_eq!(m.fin_angle(65535), 0.0);
    }

    #[test]
    fn propeller_scale() {
        let m = map();
        assert_eq!(m.thrust(1500), 0.0);
        assert!((m.thrust(1900) - 12.0).abs() < 1e-12);
        assert!((m.thrust(1600) - 3.0).abs() < 1e-12, "linear in thrust");
        assert!((m.thrust(1300) + 6.0).abs() < 1e-12, "astern below 1500");
        assert_eq!(m.thrust(0), 0.0);
    }

    #[test]
    fn the_channel_map_picks_the_outputs() {
        let mut store = sitl_store();
        let mut pwm = [1500u16; CHANNELS];
        pwm[8] = 1900; // output 9: stern plane
        pwm[9] = 1100; // output 10: rudder
        pwm[10] = 1700; // output 11: propeller
        let c = map().command(&pwm);
        assert!((c.stern_rad - 15f64.to_radians()).abs() < 1e-12);
        assert!((c.rudder_rad + 15f64.to_radians()).abs() < 1e-12);
        assert_eq!(c.propulsion, Propulsion::Thrust(6.0));
        store.set("SIM_FIN_S_CH", 0.0).unwrap();
        store.set("SIM_PROP_CH", 16.0).unwrap();
        let c = SurfaceMap::from_params(&store).command(&pwm);
        assert_eq!(c.stern_rad, 0.0, "not connected");
        assert_eq!(c.propulsion, Propulsion::Thrust(0.0));
    }
}
