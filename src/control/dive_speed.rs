//! The dive speed û of step 1's model `ż = −u_e sin θ + d` (beyond the paper): the speed at
//! which the pitch actually moves the vehicle up or down, as a factor `κ̂ = û/u0` of the nominal
//! speed, and its update law with the practical modifications (projection onto
//! [`FACTOR_MIN`]..[`FACTOR_MAX`], no wind-up, the daemon's freeze). Owns κ̂ and the fit of
//! the dive speed to the depth rate (`dive_fit.rs`, DH_DIVE_FIT: its statistics, fed and held
//! with κ̂'s freeze); the law that uses it is `backstepping.rs`, which runs steps 1–2
//! (`stabilising.rs`) at u0 = û. With
//! DH_KALPHA or DH_UW_DIVE κ̂ multiplies `(1 − K/u²) u` instead of u0
//! (`Backstepping::dive_speed_at`); its update still divides by u0, and it is off there (tuned
//! with neither).
//!
//! Why: the heave bias d̂ of `heave_bias.rs` is a constant. Along a sine the depth rate the
//! pitch does not explain is mostly proportional to sin θ — the angle of attack a pitched hull
//! flies at, and a speed over ground that is not DH_U0 (a current, a slow propeller): on
//! realistic-traj2 d̂ follows 0.105 sin θ, which explains 96 % of its variance; in
//! realistic-current −0.17 sin θ. A constant d̂ can only follow that with a fast integral,
//! and a fast integral is a lightly damped depth loop. The factor is that term's own estimate.
//!
//! With `ũ = u_e − û` and β = (k1 x1 − ż_d + d̂)/û inside the clip,
//! `ẋ1 = −k1 x1 + d̃ − ũ sin θ − û (sin θ − sin α1)`, and with
//! `V1'' = V1 + d̃²/(2γ_z) + ũ²/(2γ_u)` the update
//! ```text
//! dû/dt = −γ_u σ(x1) sin θ          (κ̂ = û/u0, γ_u = DH_GAMMA_U; 0 = û ≡ u0)
//! ```
//! cancels the cross term `−σ ũ sin θ` as d̂'s update cancels `σ d̃`: certainty equivalence, the
//! same argument and the same caveat (`stabilising.rs`). Steps 1–2 take û as held (û̇ is not in
//! their derivatives: it is γ_u σ sin θ, small and slow, as Θ̂̇ is not in step 3's).
//!
//! Held (not integrated) when β is at the pitch clip, when the fin is saturated and the change
//! would push the stern command further past its limit (a change Δû moves β by −β Δû/û, so
//! the command the way of `−β Δû · sgn(F_s u0²)`), at a bound pushing outward, or frozen.

use super::dive_fit::{DiveFit, FitSample};

/// Lower bound of κ̂ = û/u0.
pub const FACTOR_MIN: f64 = 0.5;
/// Upper bound of κ̂ = û/u0.
pub const FACTOR_MAX: f64 = 1.5;

/// Gain of the dive-speed update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiveSpeedConfig {
    /// γ_u of `û̇ = −γ_u σ(x1) sin θ` (1/s²); 0 = û ≡ u0 (the paper's step 1).
    pub gamma: f64,
    /// Window of the dive speed fitted to the depth rate (s, DH_DIVE_FIT; `dive_fit.rs`);
    /// 0 = no fit.
    pub fit_tau: f64,
}

/// κ̂ and its update.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct DiveSpeed {
    pub(crate) cfg: DiveSpeedConfig,
    factor: f64,
    fit: DiveFit,
    frozen: bool,
}

impl DiveSpeed {
    pub(crate) fn new(cfg: DiveSpeedConfig) -> Self {
        Self {
            cfg,
            factor: 1.0,
            fit: DiveFit::default(),
            frozen: false,
        }
    }

    /// κ̂ = û/u0.
    pub(crate) fn factor(&self) -> f64 {
        self.factor
    }

    /// Overwrite κ̂ (restoring a logged estimate); projected onto its bounds, 1 if not finite.
    pub(crate) fn set_factor(&mut self, factor: f64) {
        self.factor = if factor.is_finite() {
            factor.clamp(FACTOR_MIN, FACTOR_MAX)
        } else {
            1.0
        };
    }

    pub(crate) fn reset(&mut self) {
        self.factor = 1.0;
        self.fit.reset();
    }

    /// One tick's sample for the fit (`dive_fit.rs`) over `h` seconds; while frozen nothing
    /// is fitted and the next samples wait the fit's quiet second.
    pub(crate) fn observe(&mut self, h: f64, sample: &FitSample) {
        if self.cfg.fit_tau > 0.0 {
            if self.frozen {
                self.fit.interrupt();
            } else {
                self.fit.observe(h, self.cfg.fit_tau, sample);
            }
        }
    }

    /// The samples stopped (the law re-engaged): the next wait the fit's quiet second.
    pub(crate) fn interrupt(&mut self) {
        self.fit.interrupt();
    }

    /// Forget what was fitted (a new DH_U0, the fit switched on again).
    pub(crate) fn reset_fit(&mut self) {
        self.fit.reset();
    }

    /// The fitted dive speed with `prior` as its prior; `None` without a fit (DH_DIVE_FIT 0).
    pub(crate) fn fitted(&self, prior: f64) -> Option<f64> {
        (self.cfg.fit_tau > 0.0).then(|| self.fit.speed(prior))
    }

    pub(crate) fn freeze(&mut self, frozen: bool) {
        self.frozen = frozen;
    }

    /// Integrate `û̇ = −γ_u σ(x1) sin θ` over `h` seconds at nominal speed `u0`, with β of
    /// (14') and whether it is clipped, `fin_direction` the sign of the unsaturated stern
    /// command beyond the fin limit (0 when not saturated) and `authority` = F_s u0².
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn update(
        &mut self,
        h: f64,
        u0: f64,
        sigma_x1: f64,
        sin_theta: f64,
        beta: f64,
        clipped: bool,
        fin_direction: f64,
        authority: f64,
    ) {
        let gamma = self.cfg.gamma;
        // False for NaN too.
        let enabled = gamma > 0.0 && u0 > 0.0 && h > 0.0;
        if self.frozen || clipped || !enabled {
            return;
        }
        let rate = -gamma * sigma_x1 * sin_theta; // dû/dt
        if !rate.is_finite() || rate == 0.0 {
            return;
        }
        // Pushing a saturated fin further: Δû moves the command as −β Δû sgn(F_s u0²).
        if fin_direction != 0.0 && -beta * rate * authority.signum() * fin_direction > 0.0 {
            return;
        }
        if (self.factor >= FACTOR_MAX && rate > 0.0) || (self.factor <= FACTOR_MIN && rate < 0.0) {
            return;
        }
        self.factor = (self.factor + h * rate / u0).clamp(FACTOR_MIN, FACTOR_MAX);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(s: f64, u: f64) -> FitSample {
        FitSample {
            sin_theta: s,
            q: 0.0,
            z_dot: -u * s,
            depth: 10.0,
            ref_rate: 0.3,
            z_dot_max: 5.0,
        }
    }

    /// Frozen (the speed gate, identification) the fitted speed is held exactly, whatever the
    /// vehicle does meanwhile; without a window there is no fit.
    #[test]
    fn frozen_the_fitted_speed_is_held_and_without_a_window_there_is_none() {
        let cfg = DiveSpeedConfig {
            gamma: 0.0,
            fit_tau: 20.0,
        };
        let mut d = DiveSpeed::new(cfg);
        for k in 0..6000 {
            d.observe(0.02, &sample(0.15 * (0.3 * k as f64 * 0.02).sin(), 1.3));
        }
        let learned = d.fitted(1.0).unwrap();
        assert!((learned - 1.3).abs() < 0.05, "{learned}");
        d.freeze(true);
        for k in 0..3000 {
            d.observe(0.02, &sample(0.2 * (0.5 * k as f64 * 0.02).sin(), 0.7));
        }
        assert_eq!(d.fitted(1.0), Some(learned));
        d.freeze(false);
        d.observe(0.02, &sample(0.2, 0.7));
        assert_eq!(
            d.fitted(1.0),
            Some(learned),
            "the quiet second after the freeze"
        );
        d.reset();
        assert_eq!(d.fitted(1.0), Some(1.0), "reset: the prior");
        let off = DiveSpeed::new(DiveSpeedConfig {
            fit_tau: 0.0,
            ..cfg
        });
        assert_eq!(off.fitted(1.0), None);
    }
}
