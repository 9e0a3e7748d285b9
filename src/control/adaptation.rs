//! The parameter estimate Θ̂ of the backstepping law and its update law (30) with the
//! practical modifications of docs/control-law.md (step 3): σ-modification, a ball projection around Θ0,
//! and no wind-up while the fin is saturated. Owns Θ̂ only; the law that uses it lives in
//! `backstepping.rs`.
//!
//! Update over a step `h` (Γ scalar):
//! `dΘ̂/dt = Γ (x3 Φ − σ (Θ̂ − Θ0))`  — (30) with σ-modification (minus sign: the OCR's plus
//! is the destabilising form, docs/control-law.md, "Step 3"). The leakage term is integrated implicitly,
//! `Θ̂⁺ = (Θ̂ + hΓ(x3 Φ + σ Θ0)) / (1 + hΓσ)`, which is stable for any `h`, then:
//! 1. anti-wind-up: if the fin is saturated and the change would push the unsaturated
//!    command of (29) further past the limit, the change's component along Φ (the only part
//!    that moves `ΦᵀΘ̂`) is removed;
//! 2. projection: `Θ̂⁺` is pulled back onto the ball `|Θ̂ − Θ0| ≤ R` (R = 0: no bound).

use super::regressor::{N_PHI, dot};

/// Gains of the update law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptationConfig {
    /// Γ (scalar; 0 = no adaptation).
    pub gamma: f64,
    /// σ of the σ-modification (1/s).
    pub sigma: f64,
    /// Prior and σ-modification centre Θ0; Θ̂ starts here.
    pub theta0: [f64; N_PHI],
    /// Radius R of the projection ball around Θ0; 0 = unbounded.
    pub radius: f64,
}

/// Θ̂ and its update.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Adaptation {
    pub(crate) cfg: AdaptationConfig,
    theta_hat: [f64; N_PHI],
    frozen: bool,
}

impl Adaptation {
    pub(crate) fn new(cfg: AdaptationConfig) -> Self {
        Self {
            theta_hat: cfg.theta0,
            cfg,
            frozen: false,
        }
    }

    pub(crate) fn theta_hat(&self) -> &[f64; N_PHI] {
        &self.theta_hat
    }

    pub(crate) fn set_theta_hat(&mut self, theta: [f64; N_PHI]) {
        self.theta_hat = theta;
        self.project();
    }

    /// New gains and prior. A prior that moves carries Θ̂ with it: what was adapted away from
    /// the old prior is kept relative to the new one. Parameters arrive one at a time (a
    /// `.parm` loaded over MAVLink, `depthhold identify`'s file: DH_MQ and DH_FS first, which
    /// reset Θ̂ to the prior then in force, the DH_TH0_* after): without this Θ̂ stayed at the
    /// old vehicle's prior while the new one only moved the σ-modification's centre.
    pub(crate) fn set_config(&mut self, cfg: AdaptationConfig) {
        for ((th, new), old) in self
            .theta_hat
            .iter_mut()
            .zip(&cfg.theta0)
            .zip(&self.cfg.theta0)
        {
            *th += new - old;
        }
        self.cfg = cfg;
        self.project();
    }

    pub(crate) fn reset_to_prior(&mut self) {
        self.theta_hat = self.cfg.theta0;
    }

    pub(crate) fn freeze(&mut self, frozen: bool) {
        self.frozen = frozen;
    }

    pub(crate) fn frozen(&self) -> bool {
        self.frozen
    }

    /// Integrate (30) over `h` seconds. `fin_direction` is the sign of the unsaturated stern
    /// command when it is beyond the fin limit (0 when not saturated), and `authority` is
    /// `F_s u0²`: the unsaturated command moves by `−Φᵀ ΔΘ̂ / authority`.
    pub(crate) fn update(
        &mut self,
        h: f64,
        x3: f64,
        phi: &[f64; N_PHI],
        fin_direction: f64,
        authority: f64,
    ) {
        let AdaptationConfig {
            gamma,
            sigma,
            theta0,
            radius,
        } = self.cfg;
        if self.frozen || h <= 0.0 || gamma <= 0.0 {
            return;
        }
        // (30) with σ-modification, leakage implicit.
        let hg = h * gamma;
        let den = 1.0 + hg * sigma;
        let mut delta = [0.0; N_PHI];
        for (((d, th), p), t0) in delta.iter_mut().zip(&self.theta_hat).zip(phi).zip(&theta0) {
            *d = (th + hg * (x3 * p + sigma * t0)) / den - th;
        }
        if fin_direction != 0.0 {
            let push = -dot(phi, &delta) / authority;
            let phi2 = dot(phi, phi);
            if push * fin_direction > 0.0 && phi2 > 0.0 {
                let along = dot(phi, &delta) / phi2;
                for (d, p) in delta.iter_mut().zip(phi) {
                    *d -= along * p;
                }
            }
        }
        for (th, d) in self.theta_hat.iter_mut().zip(&delta) {
            *th += d;
        }
        if radius > 0.0 {
            self.project();
        }
    }

    /// Pull Θ̂ back onto the ball of radius R around Θ0.
    fn project(&mut self) {
        let r = self.cfg.radius;
        if r <= 0.0 {
            return;
        }
        let c = &self.cfg.theta0;
        let d2: f64 = self
            .theta_hat
            .iter()
            .zip(c)
            .map(|(a, b)| (a - b) * (a - b))
            .sum();
        if d2 > r * r {
            let scale = r / d2.sqrt();
            for (th, c) in self.theta_hat.iter_mut().zip(c) {
                *th = c + (*th - c) * scale;
            }
        }
    }
}
