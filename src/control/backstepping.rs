//! Li & Lee's adaptive backstepping depth law (the paper's law, DH_LAW = 0) and the linearised
//! "existing method" (44)–(46) (DH_LAW = 1), which shares step 3. Owns step 3 — the stern
//! command (29) with boundary layer and fin limit — and Θ̂ through [`Adaptation`]; steps 1–2
//! are in `stabilising.rs`, Φ in `regressor.rs`. Pure: no I/O, no clock, no allocation.
//!
//! ```text
//! x1 = z − z_d,  x2 = θ − α1,  x3 = q − α2                                         (10)
//! δs = [m_q α̇2 − x2 − k3 x3 − ΦᵀΘ̂ − c_q sat(x3/ε)] / (F_s u0²)                     (29)
//! dΘ̂/dt = Γ (x3 Φ − σ (Θ̂ − Θ0))                                                   (30)
//! ```
//! `F_s` is signed (negative on REMUS, where δs > 0 noses down); ε = 0 gives the paper's
//! sgn(x3). The command is clipped to ±fin_max afterwards. The law uses the nominal `u0`
//! (the speed the surge loop holds) in (14), (24) and (29), as the paper does; the measured
//! `u` feeds Φ (the `u q` term) and the speed floor of the safe output.
//!
//! Order within a step: errors and Φ from the measurement; the unsaturated command with the
//! current Θ̂ decides whether the fin is saturated; Θ̂ is integrated over the elapsed interval
//! with that information (anti-wind-up); the command is recomputed with the new Θ̂.

use super::adaptation::{Adaptation, AdaptationConfig};
use super::regressor::{N_PHI, Regressor, dot};
use super::stabilising::{StabilisingConfig, StabilisingInput};
use super::{
    DepthOutput, Fault, MIN_AUTHORITY, Measurement, RefSample, StepClock, check_core,
    check_reference,
};
use crate::params::ParamStore;

/// Which design model steps 1 and 2 use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variant {
    /// The paper's law on `ż = −u0 sin θ` (14), (24).
    Sin,
    /// The linearised existing method on `ż = −u0 θ` (44)–(46).
    Linearised,
}

/// Everything the law needs, in SI and radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BacksteppingConfig {
    pub variant: Variant,
    pub k1: f64,
    pub k2: f64,
    /// k3 (N m s/rad).
    pub k3: f64,
    /// c_q, bound of the unstructured uncertainty (N m).
    pub cq: f64,
    /// Boundary layer ε of sat(x3/ε) (rad/s); 0 = sgn.
    pub eps: f64,
    /// m_q > 0 (kg m²).
    pub mq: f64,
    /// Signed F_s (kg/rad).
    pub fs: f64,
    /// Nominal speed u0 (m/s).
    pub u0: f64,
    /// Pitch-command limit (rad).
    pub pitch_max: f64,
    /// Stern-plane limit (rad); `f64::INFINITY` for none.
    pub fin_max: f64,
    /// L of the bounded cross term (m); 0 = unbounded.
    pub x1_bound: f64,
    /// Bits of the regressor terms in use.
    pub phi_mask: u32,
    pub adaptation: AdaptationConfig,
}

/// Θ0 parameter names in the order of (36).
pub const THETA0_PARAMS: [&str; N_PHI] = [
    "DH_TH0_UDOT",
    "DH_TH0_WDOT",
    "DH_TH0_UQ",
    "DH_TH0_VP",
    "DH_TH0_VR",
    "DH_TH0_W",
    "DH_TH0_WABSW",
    "DH_TH0_WQ",
    "DH_TH0_Q",
    "DH_TH0_QABSQ",
    "DH_TH0_RP",
    "DH_TH0_SINT",
    "DH_TH0_CTCP",
];

impl BacksteppingConfig {
    /// Read the law's parameters (DH_LAW = 1 selects the linearised variant; any other value
    /// the paper's law).
    pub fn from_params(p: &ParamStore) -> Self {
        let g = |n: &str| f64::from(p.get(n));
        let mut theta0 = [0.0; N_PHI];
        for (t, name) in theta0.iter_mut().zip(THETA0_PARAMS) {
            *t = g(name);
        }
        Self {
            variant: if p.get_int("DH_LAW") == 1 {
                Variant::Linearised
            } else {
                Variant::Sin
            },
            k1: g("DH_K1"),
            k2: g("DH_K2"),
            k3: g("DH_K3"),
            cq: g("DH_CQ"),
            eps: g("DH_BL_EPS"),
            mq: g("DH_MQ"),
            fs: g("DH_FS"),
            u0: g("DH_U0"),
            pitch_max: g("DH_PITCH_MAX").to_radians(),
            fin_max: g("DH_FIN_MAX").to_radians(),
            x1_bound: g("DH_X1_BOUND"),
            phi_mask: p.get_int("DH_PHI_MASK").max(0) as u32,
            adaptation: AdaptationConfig {
                gamma: g("DH_GAMMA"),
                sigma: g("DH_SIGMA"),
                theta0,
                radius: g("DH_TH_RADIUS"),
            },
        }
    }

    fn stabilising(&self) -> StabilisingConfig {
        StabilisingConfig {
            k1: self.k1,
            k2: self.k2,
            u0: self.u0,
            pitch_max: self.pitch_max,
            x1_bound: self.x1_bound,
            linearised: self.variant == Variant::Linearised,
        }
    }
}

/// The adaptive backstepping law (either variant) with its estimate Θ̂.
#[derive(Debug, Clone)]
pub struct Backstepping {
    cfg: BacksteppingConfig,
    steps: StabilisingConfig,
    regressor: Regressor,
    adaptation: Adaptation,
    clock: StepClock,
}

impl Backstepping {
    /// A law at rest with Θ̂ = Θ0.
    pub fn new(cfg: BacksteppingConfig) -> Self {
        Self {
            steps: cfg.stabilising(),
            regressor: Regressor::new(cfg.phi_mask),
            adaptation: Adaptation::new(cfg.adaptation),
            clock: StepClock::default(),
            cfg,
        }
    }

    pub fn from_params(p: &ParamStore) -> Self {
        Self::new(BacksteppingConfig::from_params(p))
    }

    /// Change gains, limits, variant or Θ0 in flight; Θ̂ and the clock are kept, so the next
    /// output differs from the old one only by what the new values imply.
    pub fn set_config(&mut self, cfg: BacksteppingConfig) {
        self.cfg = cfg;
        self.steps = cfg.stabilising();
        self.regressor = Regressor::new(cfg.phi_mask);
        self.adaptation.cfg = cfg.adaptation;
    }

    pub fn set_params(&mut self, p: &ParamStore) {
        self.set_config(BacksteppingConfig::from_params(p));
    }

    pub fn config(&self) -> &BacksteppingConfig {
        &self.cfg
    }

    /// The current estimate Θ̂, in the order of (36).
    pub fn theta_hat(&self) -> &[f64; N_PHI] {
        self.adaptation.theta_hat()
    }

    /// Overwrite Θ̂ (restoring a logged estimate); it is projected onto the ball.
    pub fn set_theta_hat(&mut self, theta: [f64; N_PHI]) {
        self.adaptation.set_theta_hat(theta);
    }

    /// Θ̂ back to Θ0.
    pub fn reset_adaptation(&mut self) {
        self.adaptation.reset_to_prior();
    }

    /// Stop (true) or resume (false) the adaptation; the law keeps running on the held Θ̂.
    pub fn freeze_adaptation(&mut self, frozen: bool) {
        self.adaptation.freeze(frozen);
    }

    pub fn adaptation_frozen(&self) -> bool {
        self.adaptation.frozen()
    }

    /// Forget the time base (an autopilot reboot); Θ̂ is kept.
    pub fn reset(&mut self) {
        self.clock.reset();
    }

    /// One control step at vehicle time `t`.
    pub fn step(&mut self, t: f64, meas: &Measurement, reference: &RefSample) -> DepthOutput {
        if !t.is_finite() {
            return DepthOutput::safe(Fault::NonFiniteTime);
        }
        // An interval spent in a fault is not integrated afterwards.
        let h = self.clock.advance(t);
        match self.compute(h, meas, reference) {
            Ok(out) => out,
            Err(fault) => DepthOutput::safe(fault),
        }
    }

    #[inline]
    fn compute(
        &mut self,
        h: f64,
        meas: &Measurement,
        reference: &RefSample,
    ) -> Result<DepthOutput, Fault> {
        check_core(meas)?;
        check_reference(reference)?;
        let c = &self.cfg;
        let authority = c.fs * c.u0 * c.u0; // F_s u0²
        if authority.is_nan() || authority.abs() < MIN_AUTHORITY {
            return Err(Fault::NoFinAuthority { authority });
        }
        let phi = self.regressor.evaluate(meas)?;

        // Steps 1 and 2: (14), (24) and their derivatives.
        let x1 = meas.z - reference.z; // (10)
        let s = self.steps.evaluate(&StabilisingInput {
            x1,
            z_d_dot: reference.z_dot,
            z_d_ddot: reference.z_ddot,
            z_d_dddot: reference.z_dddot,
            theta: meas.theta,
            q: meas.q,
        });
        let x2 = s.x2;
        let x3 = meas.q - s.alpha2; // (10)

        // Step 3: (29) without the ΦᵀΘ̂ term, which is added per Θ̂.
        let layer = if c.eps > 0.0 {
            (x3 / c.eps).clamp(-1.0, 1.0)
        } else if x3 > 0.0 {
            1.0
        } else if x3 < 0.0 {
            -1.0
        } else {
            0.0
        };
        let base = c.mq * s.alpha2_dot - x2 - c.k3 * x3 - c.cq * layer;
        let command = |theta_hat: &[f64; N_PHI]| (base - dot(&phi, theta_hat)) / authority; // (29)

        let before = command(self.adaptation.theta_hat());
        if !before.is_finite() {
            return Err(Fault::NonFiniteMeasurement("state (command overflowed)"));
        }
        let fin_direction = if before > c.fin_max {
            1.0
        } else if before < -c.fin_max {
            -1.0
        } else {
            0.0
        };
        // (30) with σ-modification, anti-wind-up and projection.
        self.adaptation
            .update(h, x3, &phi, fin_direction, authority);
        let raw = command(self.adaptation.theta_hat());
        if !raw.is_finite() {
            return Err(Fault::NonFiniteMeasurement("state (command overflowed)"));
        }
        let stern = raw.clamp(-c.fin_max, c.fin_max);
        Ok(DepthOutput {
            stern,
            theta_cmd: s.alpha1,
            q_cmd: s.alpha2,
            x1,
            x2,
            x3,
            saturated: raw.abs() > c.fin_max,
            fault: None,
        })
    }
}
