//! The dive speed fitted to the depth rate (beyond the paper, DH_DIVE_FIT): step 1's model
//! `ż = −u_e sin θ + d` read as a regression of the measured depth rate on the pitch's sine,
//! over an exponentially weighted window. Owns the window's statistics only; the law that
//! uses the fit is `backstepping.rs` ([`Backstepping::dive_speed_at`](super::Backstepping)).
//!
//! Why: what the pitch moves the vehicle up or down by is the speed through the water less
//! the angle of attack's share, and neither the nominal DH_U0 nor the surge model's water
//! speed knows it well away from the tuning point — in a head current the water speed is the
//! DVL's speed plus the current (up to 1.6 × DH_U0 on the Monte-Carlo's slow draws), and the
//! surge model's is off by the drag it does not know (up to 16 % on its ×0.7–1.3 drags). The
//! depth rate and the pitch measure the product itself. With the window's means `s̄`, `ż̄`,
//! its variance `V = var(sin θ)` and covariance `C = cov(−sin θ, ż)`, the constant d falls out
//! with the means and
//! ```text
//! û = (C + ρ u_p) / (V + ρ)          ρ = FIT_PRIOR_VAR,  u_p the prior (DH_U0 or the model's)
//! ```
//! is the least-squares slope with a prior: where the pitch hardly moves (a hold: V ≈ 10⁻⁵)
//! û is the prior, and along a sine, a ramp or a dive (V ≈ 10⁻³–10⁻²) the slope the vehicle
//! flies. Nothing is learned near the surface, where the hull does not dive at its pitch,
//! nor while the law's estimates are frozen (the speed gate, identification).

/// The prior's weight in the fit, as a variance of sin θ: (sin 2°)²/2, a sine of 2° of pitch
/// weighs as much as the prior.
pub const FIT_PRIOR_VAR: f64 = 6.1e-4;
/// Samples shallower than this (m) are not fitted: the surface's band.
pub const FIT_MIN_DEPTH: f64 = 0.5;
/// Samples at a pitch rate faster than this (rad/s, 2°/s), and for [`FIT_QUIET_S`] after it,
/// are not fitted: while the pitch turns, and for about the heave's time constant
/// `(m − Z_ẇ)/(−Z_uw u)` ≈ 1.5 s after, the heave lags it (the hull's angle of attack builds
/// up), and a slope taken then is the transient's, not the speed's. Without the gate the
/// Monte-Carlo's ramps had 23 feasible runs over 5 cm (17 without the fit); without the
/// quiet second altitude-step's climb tracked its shaped reference to 2.17 cm (1.72 without
/// the fit, 1.67 with both).
pub const FIT_MAX_RATE: f64 = 0.035;
/// Seconds the pitch rate must have stayed under [`FIT_MAX_RATE`] before a sample is fitted.
pub const FIT_QUIET_S: f64 = 1.0;

/// The exponentially weighted means, variance and covariance of sin θ and ż.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct DiveFit {
    /// Seconds since the pitch rate was last over [`FIT_MAX_RATE`].
    quiet: f64,
    started: bool,
    mean_s: f64,
    mean_z: f64,
    var_s: f64,
    cov: f64,
}

impl DiveFit {
    /// Take in one sample over `h` seconds with the window's time constant `tau` (s).
    pub(crate) fn observe(
        &mut self,
        h: f64,
        tau: f64,
        sin_theta: f64,
        q: f64,
        z_dot: f64,
        depth: f64,
    ) {
        if q.abs() <= FIT_MAX_RATE {
            if h > 0.0 {
                self.quiet += h;
            }
        } else {
            self.quiet = 0.0;
        }
        // False for NaN too.
        let usable = h > 0.0
            && self.quiet >= FIT_QUIET_S
            && tau > 0.0
            && depth >= FIT_MIN_DEPTH
            && sin_theta.is_finite()
            && z_dot.is_finite();
        if !usable {
            return;
        }
        if !self.started {
            *self = Self {
                quiet: self.quiet,
                started: true,
                mean_s: sin_theta,
                mean_z: z_dot,
                var_s: 0.0,
                cov: 0.0,
            };
            return;
        }
        let a = (h / (tau + h)).min(1.0);
        let ds = sin_theta - self.mean_s;
        let dz = z_dot - self.mean_z;
        self.mean_s += a * ds;
        self.mean_z += a * dz;
        self.var_s = (1.0 - a) * (self.var_s + a * ds * ds);
        self.cov = (1.0 - a) * (self.cov - a * ds * dz);
    }

    /// The fitted dive speed with `prior` as the prior; the prior itself before any sample.
    pub(crate) fn speed(&self, prior: f64) -> f64 {
        let u = (self.cov + FIT_PRIOR_VAR * prior) / (self.var_s + FIT_PRIOR_VAR);
        if u.is_finite() { u } else { prior }
    }

    pub(crate) fn reset(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fly(fit: &mut DiveFit, u: f64, d: f64, amplitude: f64, seconds: f64) {
        let h = 0.02;
        for k in 0..(seconds / h) as usize {
            let s = amplitude * (0.3 * k as f64 * h).sin();
            fit.observe(h, 20.0, s, 0.0, -u * s + d, 10.0);
        }
    }

    #[test]
    fn a_pitch_that_moves_gives_the_slope_and_a_still_one_the_prior() {
        let mut fit = DiveFit::default();
        assert_eq!(fit.speed(1.0), 1.0, "no sample: the prior");
        fly(&mut fit, 1.3, 0.05, 0.0, 60.0);
        assert_eq!(
            fit.speed(1.0),
            1.0,
            "a level hold says nothing of the speed"
        );
        fly(&mut fit, 1.3, 0.05, 0.15, 120.0);
        let u = fit.speed(1.0);
        assert!((u - 1.3).abs() < 0.05, "a sine of 8.6 deg: {u}");
        // The window forgets: the vehicle slows to 0.8 m/s.
        fly(&mut fit, 0.8, -0.02, 0.15, 120.0);
        let u = fit.speed(1.0);
        assert!((u - 0.8).abs() < 0.05, "after the speed change: {u}");
    }

    #[test]
    fn the_surface_a_turning_pitch_and_bad_samples_are_not_fitted() {
        let mut fit = DiveFit::default();
        for k in 0..1000 {
            let s = 0.2 * (0.3 * k as f64 * 0.02).sin();
            fit.observe(0.02, 20.0, s, 0.0, 0.0, 0.1);
            fit.observe(0.02, 20.0, f64::NAN, 0.0, 1.0, 5.0);
            fit.observe(0.02, 20.0, s, 0.0, f64::INFINITY, 5.0);
            fit.observe(f64::NAN, 20.0, s, 0.0, 1.0, 5.0);
            fit.observe(0.02, 20.0, s, 2.0 * FIT_MAX_RATE, 1.0, 5.0);
        }
        assert_eq!(fit.speed(0.9), 0.9);
        assert!(!fit.started);
    }

    #[test]
    fn after_the_pitch_turned_the_fit_waits_a_quiet_second() {
        let mut fit = DiveFit::default();
        fit.observe(0.02, 20.0, 0.1, 2.0 * FIT_MAX_RATE, -0.1, 5.0);
        for _ in 0..45 {
            fit.observe(0.02, 20.0, 0.1, 0.0, -0.1, 5.0);
        }
        assert!(!fit.started, "0.9 s after the turn");
        for _ in 0..10 {
            fit.observe(0.02, 20.0, 0.1, 0.0, -0.1, 5.0);
        }
        assert!(fit.started, "1.1 s after it");
    }
}
