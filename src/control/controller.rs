//! The depth controller the daemon and the offline simulator drive: all three laws, built and
//! re-configured from the `ParamStore`, selected by DH_LAW, switched bumplessly. Owns the law
//! selection and the switch blend; the laws own their own state.
//!
//! Bumpless switch: at the first step after a change of law the new law's command `δ_new` is
//! offset by `δ_last − δ_new` (the old law's last stern command), and that offset decays as
//! `exp(−(t − t_switch)/τ)` with τ = [`SWITCH_BLEND_TAU`]. A PID that takes over starts from
//! reset integrators with its pitch command at the measured pitch. Both backstepping variants
//! share one Θ̂, which survives every switch.

use super::backstepping::{Backstepping, BacksteppingConfig, Variant};
use super::pid::{Pid, PidConfig};
use super::regressor::N_PHI;
use super::{DepthOutput, Measurement, RefSample};
use crate::params::ParamStore;
use crate::params::key;

/// Time constant of the output blend after a law switch (s).
pub const SWITCH_BLEND_TAU: f64 = 1.0;

/// The depth law in use (DH_LAW).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Law {
    /// 0: Li & Lee's adaptive backstepping (sin θ model).
    Backstepping,
    /// 1: the linearised backstepping (44)–(46).
    Linearised,
    /// 2: the cascaded PID peer baseline.
    Pid,
}

impl Law {
    /// From the DH_LAW value (anything unknown is the paper's law; the table refuses it anyway).
    pub fn from_param(value: i32) -> Self {
        match value {
            1 => Self::Linearised,
            2 => Self::Pid,
            _ => Self::Backstepping,
        }
    }

    pub fn param_value(self) -> i32 {
        match self {
            Self::Backstepping => 0,
            Self::Linearised => 1,
            Self::Pid => 2,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Blend {
    /// Stern offset at the switch (rad); `None` until the first step after it.
    offset: Option<f64>,
    /// The old law's last command.
    from: f64,
    t_switch: Option<f64>,
}

/// All three depth laws behind one `step`.
#[derive(Debug, Clone)]
pub struct DepthController {
    law: Law,
    backstepping: Backstepping,
    pid: Pid,
    blend: Option<Blend>,
    last: Option<DepthOutput>,
}

impl DepthController {
    pub fn new(p: &ParamStore) -> Self {
        Self {
            law: Law::from_param(p.get_int(key::DH_LAW)),
            backstepping: Backstepping::from_params(p),
            pid: Pid::from_params(p),
            blend: None,
            last: None,
        }
    }

    /// Re-read every gain and limit; the state (Θ̂, integrators, time base) is kept, so the
    /// next output differs only by what the new values imply. A change of DH_LAW switches
    /// bumplessly.
    pub fn set_params(&mut self, p: &ParamStore) {
        self.backstepping.set_params(p);
        self.pid.set_params(p);
        self.set_law(Law::from_param(p.get_int(key::DH_LAW)));
    }

    /// Switch law (bumpless). The backstepping variant follows the law.
    pub fn set_law(&mut self, law: Law) {
        let mut cfg: BacksteppingConfig = *self.backstepping.config();
        cfg.variant = if law == Law::Linearised {
            Variant::Linearised
        } else {
            Variant::Sin
        };
        self.backstepping.set_config(cfg);
        if law == self.law {
            return;
        }
        if law == Law::Pid {
            self.pid.reset();
        }
        if let Some(last) = self.last.filter(|o| o.fault.is_none()) {
            self.blend = Some(Blend {
                offset: None,
                from: last.stern,
                t_switch: None,
            });
        }
        self.law = law;
    }

    pub fn law(&self) -> Law {
        self.law
    }

    /// One step of the selected law at vehicle time `t`.
    pub fn step(&mut self, t: f64, meas: &Measurement, reference: &RefSample) -> DepthOutput {
        let mut out = match self.law {
            Law::Backstepping | Law::Linearised => self.backstepping.step(t, meas, reference),
            Law::Pid => self.pid.step(t, meas, reference),
        };
        if out.fault.is_some() {
            self.blend = None;
        } else if let Some(b) = self.blend.as_mut() {
            let fin_max = match self.law {
                Law::Pid => self.pid.config().fin_max,
                _ => self.backstepping.config().fin_max,
            };
            let t0 = *b.t_switch.get_or_insert(t);
            let offset = *b.offset.get_or_insert(b.from - out.stern);
            let weight = (-(t - t0).max(0.0) / SWITCH_BLEND_TAU).exp();
            out.stern = (out.stern + offset * weight).clamp(-fin_max, fin_max);
            if weight < 1e-3 {
                self.blend = None;
            }
        }
        self.last = Some(out);
        out
    }

    /// Θ̂ in the order of (36), for logging.
    pub fn theta_hat(&self) -> &[f64; N_PHI] {
        self.backstepping.theta_hat()
    }

    /// How far Θ̂ has moved from its prior Θ0: |Θ̂ − Θ0| / |Θ0| (the adaptation's work; 0 at
    /// the prior), for logging.
    pub fn theta_deviation(&self) -> f64 {
        let prior = &self.backstepping.config().adaptation.theta0;
        let (mut num, mut den) = (0.0, 0.0);
        for (t, p) in self.backstepping.theta_hat().iter().zip(prior) {
            num += (t - p) * (t - p);
            den += p * p;
        }
        if den > 0.0 {
            (num / den).sqrt()
        } else {
            num.sqrt()
        }
    }

    /// The backstepping law's heave-bias estimate d̂ (m/s), for logging.
    pub fn d_hat(&self) -> f64 {
        self.backstepping.d_hat()
    }

    /// Freeze (true) or resume (false) the adaptation of Θ̂ and d̂ (the daemon freezes it on
    /// stale telemetry).
    pub fn freeze_adaptation(&mut self, frozen: bool) {
        self.backstepping.freeze_adaptation(frozen);
    }

    pub fn adaptation_frozen(&self) -> bool {
        self.backstepping.adaptation_frozen()
    }

    /// Reset the non-adaptive state — time bases, PID integrators, limiters, blend — and keep
    /// Θ̂ and d̂ (an autopilot reboot, a re-engage).
    pub fn reset(&mut self) {
        self.backstepping.reset();
        self.pid.reset();
        self.blend = None;
        self.last = None;
    }

    /// Θ̂ back to Θ0, d̂ back to 0.
    pub fn reset_adaptation(&mut self) {
        self.backstepping.reset_adaptation();
    }

    pub fn backstepping(&self) -> &Backstepping {
        &self.backstepping
    }

    pub fn pid(&self) -> &Pid {
        &self.pid
    }

    /// The backstepping configuration currently in force.
    pub fn backstepping_config(&self) -> &BacksteppingConfig {
        self.backstepping.config()
    }

    /// The speed (m/s) the backstepping law's (29) counts the stern plane at
    /// ([`Backstepping::fin_speed`]): DH_U0, or the speed measured while the vehicle changes
    /// to a new one.
    pub fn fin_speed(&self) -> f64 {
        self.backstepping.fin_speed()
    }

    /// The PID configuration currently in force.
    pub fn pid_config(&self) -> &PidConfig {
        self.pid.config()
    }
}
