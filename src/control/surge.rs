//! The surge (forward-speed) loop of the paper's Sec. 4.1: (37)–(39) with the drag model as
//! the known `f_u`. Owns only its gains; memoryless and pure.
//!
//! ```text
//! u̇ = f_u + τ_u / m_u,   f_u = X_u|u| u|u| / m_u                                      (37)
//! τ_u = m_u [−f_u − k_u (u − u0)]                                                    (39)
//! ```
//! On REMUS m_u = m − X_u̇ = 31.41 kg, X_u|u| = −1.62 kg/m (auv-model.md §5.3); the paper's
//! ASUM numbers are 1/0.048 = 20.8 (it prints 20.665). The thrust is clamped to
//! `0 ..= DH_THR_MAX` (the propeller does not reverse). With a non-finite speed the loop gives
//! the trim thrust at u0 (`−X_u|u| u0²`) and a fault: it keeps the vehicle moving, and so keeps
//! fin authority, until the supervisor decides otherwise.

use super::{Fault, Measurement};
use crate::params::ParamStore;

/// Gains of (39).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurgeConfig {
    /// m_u = m − X_u̇ (kg).
    pub mu: f64,
    /// X_u|u| (kg/m), negative.
    pub xuu: f64,
    /// k_u (1/s).
    pub ku: f64,
    /// u0 (m/s).
    pub u0: f64,
    /// Thrust limit (N).
    pub thrust_max: f64,
}

impl SurgeConfig {
    pub fn from_params(p: &ParamStore) -> Self {
        let g = |n: &str| f64::from(p.get(n));
        Self {
            mu: g("DH_MU"),
            xuu: g("DH_XUU"),
            ku: g("DH_KU"),
            u0: g("DH_U0"),
            thrust_max: g("DH_THR_MAX"),
        }
    }
}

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

/// The surge law (39).
#[derive(Debug, Clone)]
pub struct SurgeController {
    cfg: SurgeConfig,
}

impl SurgeController {
    pub fn new(cfg: SurgeConfig) -> Self {
        Self { cfg }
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

    /// Thrust for the measured speed `meas.u`.
    pub fn step(&self, meas: &Measurement) -> SurgeOutput {
        let c = &self.cfg;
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
        let tau = c.mu * (-f_u - c.ku * error); // (39)
        let thrust = clamp(tau);
        SurgeOutput {
            thrust,
            error,
            saturated: thrust != tau,
            fault: None,
        }
    }
}
