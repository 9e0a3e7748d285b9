//! The surge (forward-speed) loop of the paper's Sec. 4.1: (37)–(39) with the drag model as
//! the known `f_u`, and (beyond the paper) integral action. Owns its gains and the integral;
//! pure (vehicle time is passed in).
//!
//! ```text
//! u̇ = f_u + τ_u / m_u,   f_u = X_u|u| u|u| / m_u                                      (37)
//! τ_u = m_u [−f_u − k_u (u − u0) − k_i ∫(u − u0) dt]                                 (39')
//! ```
//! (39) alone leaves the speed short wherever the drag model is (a current, a fouled hull, a
//! weaker propeller: 10–20 % slow against a 0.3 m/s current), and the depth law's authority goes
//! with u². The integral (DH_KU_I = k_i; 0 = the paper's (39)) removes that. Anti-wind-up
//! (conditional integration): the integral learns only within [`INTEGRAL_BAND`] of u0 and not
//! while the thrust is clamped the way the error pushes it, and, as ArduPilot's AC_PID bounds
//! its I term, its share of the command stays within half the propeller's range.
//! On REMUS m_u = m − X_u̇ = 31.41 kg, X_u|u| = −1.62 kg/m (docs/reference/auv-model.md §5.3); the paper's
//! ASUM numbers are 1/0.048 = 20.8 (it prints 20.665). The thrust is clamped to
//! `0 ..= DH_THR_MAX` (the propeller does not reverse). With a non-finite speed the loop gives
//! the trim thrust at u0 (`−X_u|u| u0²`) and a fault: it keeps the vehicle moving, and so keeps
//! fin authority, until the supervisor decides otherwise.

use super::{Fault, Measurement, StepClock};
use crate::params::ParamStore;
use crate::params::{Key, key};

/// Gains of (39).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurgeConfig {
    /// m_u = m − X_u̇ (kg).
    pub mu: f64,
    /// X_u|u| (kg/m), negative.
    pub xuu: f64,
    /// k_u (1/s).
    pub ku: f64,
    /// k_i of the integral (1/s²); 0 = none.
    pub ki: f64,
    /// u0 (m/s).
    pub u0: f64,
    /// Thrust limit (N).
    pub thrust_max: f64,
}

impl SurgeConfig {
    pub fn from_params(p: &ParamStore) -> Self {
        let g = |n: Key| f64::from(p.get(n));
        Self {
            mu: g(key::DH_MU),
            xuu: g(key::DH_XUU),
            ku: g(key::DH_KU),
            ki: g(key::DH_KU_I),
            u0: g(key::DH_U0),
            thrust_max: g(key::DH_THR_MAX),
        }
    }
}

/// The integral learns only while |u − u0| is within this share of u0.
pub const INTEGRAL_BAND: f64 = 0.1;

/// One step of the surge loop.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SurgeOutput {
    /// Propeller thrust command (N), in `0 ..= thrust_max`.
    pub thrust: f64,
    /// Speed error u − u0 (m/s).
    pub error: f64,
    /// The command of (39) was clamped.
    pub saturated: bool,
    pub fault: Option<Fault>,
}

/// The surge law (39') with its integral.
#[derive(Debug, Clone)]
pub struct SurgeController {
    cfg: SurgeConfig,
    /// ∫(u − u0) dt (m).
    integral: f64,
    clock: StepClock,
}

impl SurgeController {
    pub fn new(cfg: SurgeConfig) -> Self {
        Self {
            cfg,
            integral: 0.0,
            clock: StepClock::default(),
        }
    }

    /// ∫(u − u0) dt (m).
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// Overwrite the integral (a linearisation perturbs it); a non-finite value is 0.
    pub fn set_integral(&mut self, integral: f64) {
        self.integral = if integral.is_finite() { integral } else { 0.0 };
    }

    /// Forget the integral and the time base (disengaged, or an autopilot reboot).
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.clock.reset();
    }

    pub fn from_params(p: &ParamStore) -> Self {
        Self::new(SurgeConfig::from_params(p))
    }

    pub fn set_params(&mut self, p: &ParamStore) {
        self.cfg = SurgeConfig::from_params(p);
    }

    pub fn set_config(&mut self, cfg: SurgeConfig) {
        self.cfg = cfg;
    }

    pub fn config(&self) -> &SurgeConfig {
        &self.cfg
    }

    /// Thrust at vehicle time `t` for the measured speed `meas.u`.
    pub fn step(&mut self, t: f64, meas: &Measurement) -> SurgeOutput {
        let h = if t.is_finite() {
            self.clock.advance(t)
        } else {
            0.0
        };
        let c = self.cfg;
        let clamp = |tau: f64| tau.clamp(0.0, c.thrust_max);
        if !meas.u.is_finite() {
            let trim = -c.xuu * c.u0 * c.u0;
            return SurgeOutput {
                thrust: clamp(trim),
                error: 0.0,
                saturated: trim != clamp(trim),
                fault: Some(Fault::NonFiniteMeasurement("u")),
            };
        }
        let u = meas.u;
        let f_u = c.xuu * u * u.abs() / c.mu; // (37)
        let error = u - c.u0;
        let command = |integral: f64| c.mu * (-f_u - c.ku * error - c.ki * integral); // (39')
        if c.ki > 0.0 && h > 0.0 {
            let tau = command(self.integral);
            // Conditional integration: only near u0 (accelerating from rest, or a propeller
            // that cannot make the speed, is not an offset to learn), and not while the thrust
            // is clamped the way the error pushes it.
            let near = error.abs() <= INTEGRAL_BAND * c.u0;
            let winding = (tau > c.thrust_max && error < 0.0) || (tau < 0.0 && error > 0.0);
            if near && !winding {
                // The integral's share of the command within half the propeller's range.
                let bound = 0.5 * c.thrust_max / (c.mu * c.ki);
                self.integral = (self.integral + h * error).clamp(-bound, bound);
            }
        } else if c.ki <= 0.0 {
            self.integral = 0.0;
        }
        let tau = command(self.integral);
        let thrust = clamp(tau);
        SurgeOutput {
            thrust,
            error,
            saturated: thrust != tau,
            fault: None,
        }
    }
}
