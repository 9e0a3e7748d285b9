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
/// Samples are fitted only while the reference moves at least this fast (m/s): its motion is
/// what moves the pitch independently of the disturbances. In a hold the pitch moves only to
/// answer a change of the unexplained depth rate d (a buoyancy step, a current): ż stays near
/// 0 while sin θ moves, and the slope taken then would be d's, not the speed's.
pub const FIT_MIN_REF_RATE: f64 = 0.05;

/// One tick's sample for the fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FitSample {
    pub sin_theta: f64,
    /// Pitch rate (rad/s).
    pub q: f64,
    /// Measured depth rate (m/s, positive down).
    pub z_dot: f64,
    /// Depth (m).
    pub depth: f64,
    /// The reference's depth rate ż_d (m/s).
    pub ref_rate: f64,
    /// Depth rates beyond this (m/s) are not a vehicle's: not fitted.
    pub z_dot_max: f64,
}

/// The exponentially weighted means of sin θ and ż and their scatter and cross-scatter (the
/// weighted sums of squares about the means, not divided by the weight: they fade with it).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct DiveFit {
    /// Seconds since the pitch rate was last over [`FIT_MAX_RATE`] (or the fit was
    /// interrupted), counted up to [`FIT_QUIET_S`].
    quiet: f64,
    /// The samples' weight: 0 before the first, 1 while they come, fading while the
    /// reference is still (so the means of an old flight do not pair with new samples).
    weight: f64,
    mean_s: f64,
    mean_z: f64,
    var_s: f64,
    cov: f64,
}

impl DiveFit {
    /// Take in one sample over `h` seconds with the window's time constant `tau` (s). While
    /// the reference is still (|ż_d| < [`FIT_MIN_REF_RATE`]) nothing is fitted and what was
    /// fitted fades over the window, so a long hold comes back to the prior.
    pub(crate) fn observe(&mut self, h: f64, tau: f64, x: &FitSample) {
        let advances = h > 0.0 && tau > 0.0; // false for NaN
        if !advances {
            return;
        }
        if x.q.abs() <= FIT_MAX_RATE {
            self.quiet = (self.quiet + h).min(FIT_QUIET_S);
        } else {
            self.quiet = 0.0;
        }
        let a = (h / (tau + h)).min(1.0);
        let moving = x.ref_rate.abs() >= FIT_MIN_REF_RATE; // false for NaN
        if !moving {
            self.weight *= 1.0 - a;
            self.var_s *= 1.0 - a;
            self.cov *= 1.0 - a;
            return;
        }
        let usable = self.quiet >= FIT_QUIET_S
            && x.depth >= FIT_MIN_DEPTH
            && x.sin_theta.is_finite()
            && x.z_dot.abs() <= x.z_dot_max;
        if !usable {
            return;
        }
        if self.weight <= 0.0 {
            *self = Self {
                weight: 1.0,
                mean_s: x.sin_theta,
                mean_z: x.z_dot,
                var_s: 0.0,
                cov: 0.0,
                ..*self
            };
            return;
        }
        // The old samples' weight W fades to (1 − a) W and the new one weighs a: the means
        // move by a/W' of the difference, the scatter gains (1 − a) W a/W' of its square.
        let weight = (1.0 - a) * self.weight + a;
        let (ds, dz) = (x.sin_theta - self.mean_s, x.z_dot - self.mean_z);
        let gain = a / weight;
        let share = (1.0 - a) * self.weight * gain;
        let next = Self {
            weight,
            mean_s: self.mean_s + gain * ds,
            mean_z: self.mean_z + gain * dz,
            var_s: (1.0 - a) * self.var_s + share * ds * ds,
            cov: (1.0 - a) * self.cov - share * ds * dz,
            ..*self
        };
        if next.mean_s.is_finite()
            && next.mean_z.is_finite()
            && next.var_s.is_finite()
            && next.cov.is_finite()
        {
            *self = next;
        }
    }

    /// The fitted dive speed with `prior` as the prior; the prior itself before any sample.
    pub(crate) fn speed(&self, prior: f64) -> f64 {
        if self.weight <= 0.0 {
            return prior;
        }
        let u = (self.cov + FIT_PRIOR_VAR * prior) / (self.var_s + FIT_PRIOR_VAR);
        if u.is_finite() { u } else { prior }
    }

    /// The samples stopped (frozen, re-engaged): the next are fitted after a quiet second.
    pub(crate) fn interrupt(&mut self) {
        self.quiet = 0.0;
    }

    pub(crate) fn reset(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: f64 = 0.02;

    fn sample(s: f64, z_dot: f64) -> FitSample {
        FitSample {
            sin_theta: s,
            q: 0.0,
            z_dot,
            depth: 10.0,
            ref_rate: 0.3,
            z_dot_max: 5.0,
        }
    }

    /// `seconds` of a vehicle diving at `u` with unexplained rate `d`, its pitch's sine
    /// `amplitude` sin(0.3 t), the reference moving.
    fn fly(fit: &mut DiveFit, u: f64, d: f64, amplitude: f64, seconds: f64) {
        for k in 0..(seconds / H) as usize {
            let s = amplitude * (0.3 * k as f64 * H).sin();
            fit.observe(H, 20.0, &sample(s, -u * s + d));
        }
    }

    #[test]
    fn a_pitch_that_moves_gives_the_slope_and_a_still_one_the_prior() {
        let mut fit = DiveFit::default();
        // Priors whose (rho p)/rho is not p in floating point too.
        for prior in [0.11, 0.41, 0.7, 0.82, 1.0, 1.54] {
            assert_eq!(fit.speed(prior), prior, "no sample: the prior");
        }
        fly(&mut fit, 1.3, 0.05, 0.0, 60.0);
        assert_eq!(
            fit.speed(1.0),
            1.0,
            "a level flight says nothing of the speed"
        );
        fly(&mut fit, 1.3, 0.05, 0.15, 120.0);
        let u = fit.speed(1.0);
        assert!((u - 1.3).abs() < 0.05, "a sine of 8.6 deg: {u}");
        // The window forgets: the vehicle slows to 0.8 m/s.
        fly(&mut fit, 0.8, -0.02, 0.15, 120.0);
        let u = fit.speed(1.0);
        assert!((u - 0.8).abs() < 0.05, "after the speed change: {u}");
    }

    /// Each gate alone keeps a learned fit as it is: the surface, a turning pitch, a pitch or
    /// depth rate that is not a number or not a vehicle's, a step that does not advance.
    #[test]
    fn the_surface_a_turning_pitch_and_bad_samples_are_not_fitted() {
        let mut learned = DiveFit::default();
        fly(&mut learned, 1.2, 0.0, 0.15, 60.0);
        let bad = [
            FitSample {
                depth: 0.1,
                ..sample(0.3, 1.0)
            },
            FitSample {
                sin_theta: f64::NAN,
                ..sample(0.3, 1.0)
            },
            sample(0.3, f64::INFINITY),
            sample(0.3, f64::NAN),
            sample(0.3, 1e6),
        ];
        for x in bad {
            let mut fit = learned;
            for _ in 0..100 {
                fit.observe(H, 20.0, &x);
            }
            assert_eq!(fit.speed(1.0), learned.speed(1.0), "{x:?}");
            assert_eq!(
                (fit.mean_s, fit.var_s),
                (learned.mean_s, learned.var_s),
                "{x:?}"
            );
        }
        for h in [0.0, -1.0, f64::NAN] {
            let mut fit = learned;
            fit.observe(h, 20.0, &sample(0.3, 1.0));
            assert_eq!(fit, learned, "h = {h}");
        }
        let mut fit = learned;
        fit.observe(
            H,
            20.0,
            &FitSample {
                q: 2.0 * FIT_MAX_RATE,
                ..sample(0.3, 1.0)
            },
        );
        assert_eq!(fit.var_s, learned.var_s, "a turning pitch");
    }

    #[test]
    fn after_the_pitch_turned_or_an_interruption_the_fit_waits_a_quiet_second() {
        for turn in [true, false] {
            let mut fit = DiveFit::default();
            // A quiet second and more first, the reference still (nothing fitted).
            for _ in 0..100 {
                fit.observe(
                    H,
                    20.0,
                    &FitSample {
                        ref_rate: 0.0,
                        ..sample(0.1, -0.1)
                    },
                );
            }
            if turn {
                fit.observe(
                    H,
                    20.0,
                    &FitSample {
                        q: 2.0 * FIT_MAX_RATE,
                        ..sample(0.1, -0.1)
                    },
                );
            } else {
                fit.interrupt();
            }
            for _ in 0..45 {
                fit.observe(H, 20.0, &sample(0.1, -0.1));
            }
            assert_eq!(fit.weight, 0.0, "0.9 s after (turned: {turn})");
            for _ in 0..10 {
                fit.observe(H, 20.0, &sample(0.1, -0.1));
            }
            assert!(fit.weight > 0.0, "1.1 s after (turned: {turn})");
        }
    }

    /// A hold (the reference still) fits nothing, and what was fitted fades to the prior: a
    /// buoyancy step re-trims the pitch with the depth rate near 0, a slope that is not the
    /// speed's.
    #[test]
    fn a_hold_fits_nothing_and_comes_back_to_the_prior() {
        let mut fit = DiveFit::default();
        fly(&mut fit, 1.4, 0.0, 0.15, 120.0);
        assert!((fit.speed(1.0) - 1.4).abs() < 0.05);
        // Held: the pitch re-trims by 2 deg against a new d, the depth rate stays 0.
        for k in 0..(200.0 / H) as usize {
            let s = if k * 2 < (200.0 / H) as usize {
                0.0
            } else {
                0.035
            };
            fit.observe(
                H,
                20.0,
                &FitSample {
                    ref_rate: 0.0,
                    ..sample(s, 0.0)
                },
            );
        }
        let u = fit.speed(1.0);
        assert!((u - 1.0).abs() < 0.01, "after 200 s of hold: {u}");
    }

    /// The means of a flight before a long hold do not pair with the samples after it: a dive,
    /// 200 s of hold in which d changes by 0.05 m/s, a climb at a steady pitch — the climb
    /// alone says nothing of the speed, and the fit is its prior (the old means at full
    /// weight had paired the dive with the climb through d's change: 0.93 m/s).
    #[test]
    fn a_long_hold_starts_the_means_again() {
        let mut fit = DiveFit::default();
        for _ in 0..(60.0 / H) as usize {
            fit.observe(H, 20.0, &sample(-0.3, 0.3));
        }
        for _ in 0..(200.0 / H) as usize {
            fit.observe(
                H,
                20.0,
                &FitSample {
                    ref_rate: 0.0,
                    ..sample(0.05, 0.0)
                },
            );
        }
        for _ in 0..(60.0 / H) as usize {
            fit.observe(H, 20.0, &sample(0.35, -0.35 + 0.05));
        }
        let u = fit.speed(1.0);
        assert!((u - 1.0).abs() < 0.01, "{u}");
    }
}
