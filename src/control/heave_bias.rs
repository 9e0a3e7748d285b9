//! The heave-bias estimate d̂ of step 1's model `ż = −u0 sin θ + d` (beyond the paper; the
//! algebra is in `stabilising.rs`) and its update law with the practical modifications:
//! projection onto `|d̂| ≤ DH_DBIAS_MAX`, no wind-up, and the daemon's freeze. Owns d̂ only;
//! the law that uses it lives in `backstepping.rs`, its derivatives in `stabilising.rs`.
//!
//! Update over a step `h` (explicit; γ_z h is small at any sane rate):
//! `d̂⁺ = clamp(d̂ + h γ_z σ(x1), −d_max, d_max)`, skipped (d̂ held) when
//! 1. β of (14') is at the pitch clip: step 1 no longer shapes ẋ1 and Remark 3 holds α1 still;
//! 2. the fin is saturated and the change would push the unsaturated stern command further
//!    past the limit: d̂ enters δs through α1, `∂α1/∂d̂ = 1/(u0 cos α1) > 0`, and
//!    `∂δs/∂α1 = (1 + k2 k3)/(F_s u0²)` at the static gain, so a change Δd̂ moves the command
//!    the way of `Δd̂ · sgn(F_s u0²)`;
//! 3. d̂ is at its bound and σ(x1) pushes outward;
//! 4. the adaptation is frozen (stale telemetry), or γ_z = 0 (the paper's law: d̂ stays 0).
//!
//! The analytic derivatives of steps 1–2 take `d̂̇ = g σ(x1)` with the gain of rules 1, 3 and 4
//! only ([`gain`](HeaveBias::gain) with no fin direction): rule 2 holds the integration but not
//! the derivatives, because switching d̂̇ off and on with the saturation would move the command
//! by `k3 γ_z σ / (u0 c1 F_s u0²)` each time the saturation toggles, which makes it chatter on
//! and off the limit tick by tick. While the fin is saturated the command is the limit either
//! way. Rule 3 toggles where σ(x1) changes sign, rule 1 where α1's derivatives are 0 anyway
//! (Remark 3), so neither makes the command jump.

/// Gains and bound of the heave-bias update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeaveBiasConfig {
    /// γ_z of `d̂̇ = γ_z σ(x1)` (1/s²); 0 = no heave-bias estimate (the paper's law).
    pub gamma: f64,
    /// Bound of |d̂| (m/s); 0 = d̂ held at 0.
    pub max: f64,
}

impl HeaveBiasConfig {
    /// No estimate: the paper's step 1.
    pub const OFF: Self = Self {
        gamma: 0.0,
        max: 0.0,
    };
}

/// d̂ and its update.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct HeaveBias {
    pub(crate) cfg: HeaveBiasConfig,
    d_hat: f64,
    frozen: bool,
}

impl HeaveBias {
    pub(crate) fn new(cfg: HeaveBiasConfig) -> Self {
        Self {
            cfg,
            d_hat: 0.0,
            frozen: false,
        }
    }

    pub(crate) fn d_hat(&self) -> f64 {
        self.d_hat
    }

    /// Overwrite d̂ (restoring a logged estimate); it is clamped to the bound.
    pub(crate) fn set_d_hat(&mut self, d_hat: f64) {
        self.d_hat = if d_hat.is_finite() { d_hat } else { 0.0 };
        self.project();
    }

    /// A changed bound applies at once.
    pub(crate) fn set_config(&mut self, cfg: HeaveBiasConfig) {
        self.cfg = cfg;
        self.project();
    }

    pub(crate) fn reset(&mut self) {
        self.d_hat = 0.0;
    }

    pub(crate) fn freeze(&mut self, frozen: bool) {
        self.frozen = frozen;
    }

    /// The gain of `d̂̇ = g σ(x1)` in force for this σ(x1) and these conditions: γ_z when d̂
    /// moves, 0 when it is held (rules 1–4 of the module comment). `fin_direction` is the sign
    /// of the unsaturated stern command beyond the fin limit (0 when not saturated) and
    /// `authority` is `F_s u0²`.
    pub(crate) fn gain(
        &self,
        sigma_x1: f64,
        clipped: bool,
        fin_direction: f64,
        authority: f64,
    ) -> f64 {
        let gamma = self.cfg.gamma;
        let enabled = gamma > 0.0 && self.cfg.max > 0.0; // false for NaN too
        if self.frozen || clipped || !enabled {
            return 0.0;
        }
        let rate = gamma * sigma_x1;
        // 2: pushing a saturated fin further.
        if fin_direction != 0.0 && rate * authority.signum() * fin_direction > 0.0 {
            return 0.0;
        }
        // 3: at the bound, pushing outward.
        if (self.d_hat >= self.cfg.max && rate > 0.0) || (self.d_hat <= -self.cfg.max && rate < 0.0)
        {
            return 0.0;
        }
        gamma
    }

    /// Integrate `d̂̇ = gain σ(x1)` over `h` seconds, with the gain [`gain`](Self::gain) gave.
    pub(crate) fn update(&mut self, h: f64, gain: f64, sigma_x1: f64) {
        if h <= 0.0 || gain == 0.0 || !sigma_x1.is_finite() {
            return;
        }
        self.d_hat += h * gain * sigma_x1;
        self.project();
    }

    fn project(&mut self) {
        let m = self.cfg.max.max(0.0);
        self.d_hat = self.d_hat.clamp(-m, m);
    }
}
