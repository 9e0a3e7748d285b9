//! The yaw loops of the paper's Sec. 4.1: the yaw-rate law (40)–(41) with the known quadratic
//! yaw damping as `f_r`, and a heading hold on top that commands the yaw rate. Owns the held
//! heading; pure.
//!
//! ```text
//! ṙ = f_r + b_r u0² δr,   f_r = N_r|r|' r|r|                                          (40)
//! r_cmd = sat(k_ψ ssa(ψ_d − ψ), r_max)                     (heading hold, beyond the paper)
//! δr = [−f_r − k_r (r − r_cmd)] / (b_r u0²)                                         (41)
//! ```
//! (41) is the paper's law with `r` replaced by the rate error; with r_cmd = 0 it is (41) as
//! printed. On REMUS `b_r = N_uuδr/(I_zz − N_ṙ) = −0.738` (δr > 0 gives a negative yaw moment,
//! docs/reference/auv-model.md §5.3) and `N_r|r|' = −94/8.33`. The rudder is clipped to DH_FIN_MAX.

use super::{Fault, MIN_AUTHORITY, MIN_SPEED, Measurement, wrap_pi};
use crate::params::ParamStore;
use crate::params::{Key, key};

/// Gains of (41) and of the heading hold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingConfig {
    /// b_r (1/(m² rad)), signed.
    pub br: f64,
    /// N_r|r| / (I_zz − N_ṙ) (1/rad), the known yaw damping of f_r.
    pub nrr: f64,
    /// k_r (1/s) in force at u0 ([`scheduled_kr`]).
    pub kr: f64,
    /// k_ψ (1/s).
    pub kpsi: f64,
    /// Yaw-rate command limit (rad/s).
    pub yaw_rate_max: f64,
    /// u0 (m/s).
    pub u0: f64,
    /// Rudder limit (rad).
    pub fin_max: f64,
    /// Heading set-point (rad); `None` = hold the heading at engagement.
    pub heading: Option<f64>,
}

impl HeadingConfig {
    pub fn from_params(p: &ParamStore) -> Self {
        let g = |n: Key| f64::from(p.get(n));
        let hdg = g(key::DH_HDG);
        Self {
            br: g(key::DH_BR),
            nrr: g(key::DH_NRR),
            kr: scheduled_kr(g(key::DH_KR), g(key::DH_U0), g(key::DH_KR_SPD)),
            kpsi: g(key::DH_KPSI),
            yaw_rate_max: g(key::DH_YAWR_MAX).to_radians(),
            u0: g(key::DH_U0),
            fin_max: g(key::DH_FIN_MAX).to_radians(),
            heading: (hdg >= 0.0).then(|| wrap_pi(hdg.to_radians())),
        }
    }
}

/// The yaw-rate gain in force at `u0`: `k_r u0/u_t` for DH_KR `k_r` tuned at DH_KR_SPD `u_t`
/// (`u_t` 0: `k_r` at every speed). The hull's sway-yaw dynamics the law leaves out (the Munk
/// moment `N_uv u v`, the lift of the fins `N_ur u r`) are a force per mass that goes with u, so
/// their rates do; a rate loop of fixed bandwidth that is fast enough at the tuning speed is
/// overtaken by them faster (REMUS at 2.2 m/s with k_r 2: the rudder cycled ±5–14° with 0.1–0.2 s
/// of fin lag or ×0.7 of rudder); slower, a gain stiff enough for 2.2 m/s would be needlessly
/// noisy (the rudder's share of the rate sensor's noise, `k_r/(b_r u0²)`, grows as 1/u0² with a
/// fixed k_r, as 1/u0 with this one; at 0.8 m/s k_r is 2.1/s, about the 2/s fixed before).
pub fn scheduled_kr(kr: f64, u0: f64, tuned_at: f64) -> f64 {
    if tuned_at > 0.0 {
        kr * u0 / tuned_at
    } else {
        kr
    }
}

/// One step of the yaw loops.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct HeadingOutput {
    /// Rudder command (rad), after the fin limit (δr > 0 gives a negative yaw moment).
    pub rudder: f64,
    /// Yaw-rate command of the heading hold (rad/s).
    pub r_cmd: f64,
    /// Heading error ssa(ψ_d − ψ) (rad); 0 with no heading to hold.
    pub heading_error: f64,
    /// The rudder command of (41) was clipped.
    pub saturated: bool,
    pub fault: Option<Fault>,
}

/// Heading hold over the yaw-rate law (41).
#[derive(Debug, Clone)]
pub struct HeadingController {
    cfg: HeadingConfig,
    /// The heading captured at engagement (used when the config has none).
    held: Option<f64>,
}

impl HeadingController {
    pub fn new(cfg: HeadingConfig) -> Self {
        Self { cfg, held: None }
    }

    pub fn from_params(p: &ParamStore) -> Self {
        Self::new(HeadingConfig::from_params(p))
    }

    /// New gains or set-point; the heading held since engagement is kept.
    pub fn set_params(&mut self, p: &ParamStore) {
        self.cfg = HeadingConfig::from_params(p);
    }

    pub fn set_config(&mut self, cfg: HeadingConfig) {
        self.cfg = cfg;
    }

    pub fn config(&self) -> &HeadingConfig {
        &self.cfg
    }

    /// Capture the measured heading as the one to hold (when DH_HDG = −1). A non-finite
    /// heading leaves only the yaw-rate loop (r_cmd = 0).
    pub fn engage(&mut self, psi: f64) {
        self.held = psi.is_finite().then(|| wrap_pi(psi));
    }

    /// Forget the held heading.
    pub fn disengage(&mut self) {
        self.held = None;
    }

    /// The heading being held (rad), if any.
    pub fn heading(&self) -> Option<f64> {
        self.cfg.heading.or(self.held)
    }

    pub fn step(&self, meas: &Measurement) -> HeadingOutput {
        let c = &self.cfg;
        for (name, v) in [("r", meas.r), ("u", meas.u)] {
            if !v.is_finite() {
                return HeadingOutput::safe(Fault::NonFiniteMeasurement(name));
            }
        }
        if meas.u <= MIN_SPEED {
            return HeadingOutput::safe(Fault::TooSlow { u: meas.u });
        }
        let authority = c.br * c.u0 * c.u0; // b_r u0²
        if authority.is_nan() || authority.abs() < MIN_AUTHORITY {
            return HeadingOutput::safe(Fault::NoFinAuthority { authority });
        }
        let (r_cmd, heading_error) = match self.heading() {
            Some(psi_d) => {
                if !meas.psi.is_finite() {
                    return HeadingOutput::safe(Fault::NonFiniteMeasurement("psi"));
                }
                let e = wrap_pi(psi_d - meas.psi);
                ((c.kpsi * e).clamp(-c.yaw_rate_max, c.yaw_rate_max), e)
            }
            None => (0.0, 0.0),
        };
        let r = meas.r;
        let f_r = c.nrr * r * r.abs(); // (40)
        let raw = (-f_r - c.kr * (r - r_cmd)) / authority; // (41)
        let rudder = raw.clamp(-c.fin_max, c.fin_max);
        HeadingOutput {
            rudder,
            r_cmd,
            heading_error,
            saturated: rudder != raw,
            fault: None,
        }
    }
}

impl HeadingOutput {
    pub fn safe(fault: Fault) -> Self {
        Self {
            fault: Some(fault),
            ..Self::default()
        }
    }
}
