//! The surfacing command of a latched failsafe (DH_SURF_*): what the pilot flies once the
//! supervisor has given up on the hold. Pure: the attitude is passed in.

use super::Commands;
use crate::estimate::Attitude;
use crate::params::ParamStore;
use crate::params::{Key, key};

/// The surfacing command of a latched failsafe (DH_SURF_*): a PD on pitch toward a nose-up
/// attitude with the stern plane, the propeller at a fixed thrust, the rudder neutral.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacingConfig {
    /// Pitch to hold (rad, nose up positive).
    pub pitch: f64,
    /// Stern plane per radian of pitch error.
    pub kp: f64,
    /// Stern plane per rad/s of pitch rate (s).
    pub kd: f64,
    /// Propeller thrust (N).
    pub thrust: f64,
    /// Fin limit (rad).
    pub fin_max: f64,
}

impl SurfacingConfig {
    pub fn from_params(p: &ParamStore) -> Self {
        let g = |n: Key| f64::from(p.get(n));
        Self {
            pitch: g(key::DH_SURF_PITCH).to_radians(),
            kp: g(key::DH_SURF_KP),
            kd: g(key::DH_SURF_KD),
            thrust: g(key::DH_SURF_THR).clamp(0.0, g(key::DH_THR_MAX)),
            fin_max: g(key::DH_FIN_MAX).to_radians(),
        }
    }

    /// `δs = kp (θ − θ_surf) + kd q`, clipped: below the surfacing pitch δs < 0, the nose-up
    /// moment (δs > 0 pitches the nose down). Without an attitude (stale telemetry) the fins
    /// stay neutral and only the propeller works: a blind deflection could loop the vehicle.
    pub fn command(&self, attitude: Option<&Attitude>) -> Commands {
        let stern = match attitude {
            Some(a) if a.pitch.is_finite() && a.q.is_finite() => (self.kp * (a.pitch - self.pitch)
                + self.kd * a.q)
                .clamp(-self.fin_max, self.fin_max),
            _ => 0.0,
        };
        Commands {
            stern,
            rudder: 0.0,
            thrust: self.thrust,
        }
    }
}
