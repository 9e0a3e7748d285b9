//! What the caller chooses about a plant run besides the vehicle's hydrodynamics: the actuator
//! command of a step (fins and propeller, thrust or shaft speed), the physics rate, actuator
//! limits and dynamics, the source of the propeller's roll torque, and the plant's seed.
//! Plain data with validation; owns no dynamics.

use super::ActuatorLimits;

/// How the propeller is commanded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Propulsion {
    /// Thrust (N), clamped to the propeller's limits.
    Thrust(f64),
    /// Shaft speed n (rad/s); thrust T = X_nabsn·n|n| (docs/reference/auv-model.md §2.6), then clamped.
    ShaftSpeed(f64),
}

/// One actuator command, held for the duration of a `step`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorCommand {
    /// Stern plane δs (rad); > 0 pitches the nose down.
    pub stern_rad: f64,
    /// Rudder δr (rad); > 0 gives a negative yaw moment.
    pub rudder_rad: f64,
    pub propulsion: Propulsion,
}

impl ActuatorCommand {
    /// Fins at `stern_rad` and `rudder_rad`, propeller at `thrust_n`.
    pub fn thrust(stern_rad: f64, rudder_rad: f64, thrust_n: f64) -> Self {
        Self {
            stern_rad,
            rudder_rad,
            propulsion: Propulsion::Thrust(thrust_n),
        }
    }

    /// Fins neutral, propeller stopped.
    pub fn neutral() -> Self {
        Self::thrust(0.0, 0.0, 0.0)
    }
}

/// Where the propeller's roll reaction torque comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RollTorque {
    /// No roll torque.
    Off,
    /// Prestero's constant K_prop whatever the thrust (his simulation's choice).
    Constant,
    /// Q = K_nabsn·n|n| with n|n| = T/X_nabsn: proportional to the actual thrust, zero with the
    /// propeller stopped (−0.551 N m at 3.86 N).
    Propeller,
}

/// The fastest physics rate a plant accepts (Hz): an RK4 step of 0.1 ms. Beyond it a second of
/// vehicle time costs minutes, and a mistyped rate would look like a hang.
pub const MAX_PHYSICS_RATE_HZ: f64 = 10_000.0;

/// Everything about a plant run that is not the vehicle's hydrodynamics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantConfig {
    /// Physics rate (Hz): the largest RK4 sub-step is 1/rate.
    pub physics_rate_hz: f64,
    pub stern: ActuatorLimits,
    pub rudder: ActuatorLimits,
    /// Propeller thrust limits (N; min < 0 allows astern) and dynamics.
    pub thrust: ActuatorLimits,
    pub roll_torque: RollTorque,
    /// Interval (s) between white-noise moment draws (each held for the interval).
    pub moment_noise_interval_s: f64,
    /// Seed of the plant's own random draws (white-noise moments).
    pub seed: u64,
}

impl Default for PlantConfig {
    /// 50 Hz physics (one RK4 step per control tick at DH_RATE_HZ 50; the regression numbers
    /// of docs/reference/auv-model.md §5.2 hold at it, sitl/tests/validation.rs); fins ±15°, 60°/s, 0.1 s lag;
    /// thrust 0…12 N, instant; roll torque from the propeller; noise moments drawn at 100 Hz;
    /// seed 0.
    fn default() -> Self {
        let fin = ActuatorLimits::fin(15f64.to_radians(), Some(60f64.to_radians()), 0.1);
        Self {
            physics_rate_hz: 50.0,
            stern: fin,
            rudder: fin,
            thrust: ActuatorLimits {
                min: 0.0,
                max: 12.0,
                rate_limit: None,
                time_constant_s: 0.0,
            },
            roll_torque: RollTorque::Propeller,
            moment_noise_interval_s: 0.01,
            seed: 0,
        }
    }
}

impl PlantConfig {
    /// Fins and propeller that act at once within ±`fin_limit_rad` (the conditions of the
    /// regression numbers in docs/reference/auv-model.md §5.2), with no propeller roll torque.
    pub fn instant_actuators(fin_limit_rad: f64) -> Self {
        let fin = ActuatorLimits::fin(fin_limit_rad, None, 0.0);
        Self {
            stern: fin,
            rudder: fin,
            roll_torque: RollTorque::Off,
            ..Self::default()
        }
    }

    pub(crate) fn problem(&self) -> Option<String> {
        if !(self.physics_rate_hz.is_finite()
            && self.physics_rate_hz > 0.0
            && self.physics_rate_hz <= MAX_PHYSICS_RATE_HZ)
        {
            return Some(format!(
                "physics_rate_hz must be a positive number up to {MAX_PHYSICS_RATE_HZ}"
            ));
        }
        if !(self.moment_noise_interval_s.is_finite() && self.moment_noise_interval_s > 0.0) {
            return Some("moment_noise_interval_s must be a positive number".into());
        }
        for (name, limits) in [
            ("stern", &self.stern),
            ("rudder", &self.rudder),
            ("thrust", &self.thrust),
        ] {
            if let Some(rule) = limits.problem() {
                return Some(format!("{name}: {rule}"));
            }
        }
        None
    }
}
