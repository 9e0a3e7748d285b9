//! Steps 1 and 2 of the backstepping design: the stabilising functions α1 (pitch command)
//! and α2 (pitch-rate command) with their analytic time derivatives (Remark 4), for the
//! paper's law (sin θ model (6)) and the linearised "existing method" (44)–(46). Pure
//! functions of the current errors, the reference and the heave-bias estimate `d̂`; no state,
//! no adaptation (`backstepping.rs` owns step 3, `heave_bias.rs` owns `d̂` and its update).
//!
//! Sin law, with `s = sin θ_max`, the bounded cross term `σ(x1) = L tanh(x1/L)`
//! (docs/control-law.md, "Checked numerically"; `L = 0` means `σ(x1) = x1`, the paper) and the
//! heave-bias estimate `d̂` of the model `ż = −u0 sin θ + d` (beyond the paper, see below;
//! `d̂ ≡ 0`, `γ_z = 0` is the paper's law exactly):
//! ```text
//! β   = (k1 x1 − ż_d + d̂)/u0                  α1 = arcsin(sat_s(β))               (14), (14')
//! ẋ1  = −ż_d − u0 sin θ + d̂                    (model-based, Remark 4)
//! d̂̇   = g σ(x1)                 (g = γ_z; 0 while d̂ is frozen or held at its bound)
//! ẍ1  = −z̈_d − u0 q cos θ + d̂̇
//! σ̇   = ẋ1 / cosh²(x1/L)   (ẋ1 for L = 0)      d̂̈ = g σ̇
//! β̇   = (k1 ẋ1 − z̈_d + d̂̇)/u0   β̈ = (k1 ẍ1 − z⃛_d + d̂̈)/u0
//! α̇1  = β̇/√(1−β²)          α̈1 = β̈/√(1−β²) + β β̇²/(1−β²)^{3/2}   (0 at/beyond the clip, Remark 3)
//! c1  = √(1 − sat_s(β)²)   ċ1 = −sat_s(β) α̇1
//! α2  = α̇1 + u0 σ(x1) c1 − k2 x2                                                   (24)
//! α̇2  = α̈1 + u0 (σ̇ c1 + σ ċ1) − k2 ẋ2,   ẋ2 = q − α̇1
//! ```
//! Linearised law: `α1 = sat_θmax(β)` (45) in radians, `c1 = 1`, its own model
//! `ż = −u0 θ + d`: `ẋ1 = −ż_d − u0 θ + d̂`, `ẍ1 = −z̈_d − u0 q + d̂̇`, `α̇1 = β̇`, `α̈1 = β̈`,
//! `α2 = α̇1 + u0 σ(x1) − k2 x2` (46).
//!
//! **Heave-bias adaptation (beyond the paper).** Step 1's model `ż = −u0 sin θ` has no room for
//! a depth rate that the pitch does not explain: `w cos θ cos φ` of a trim against a buoyancy
//! offset, `(u − u0) sin θ`, a vertical current. Holding depth against +7 N needs θ ≈ −2.5°
//! with w ≈ −0.067 m/s, which the model reads as a dive, so the paper's law settles a few cm
//! shallow, and Θ̂ (pitch moments) cannot see it. With `ż = −u0 sin θ + d`, d unknown and
//! slowly varying, and `d̃ = d − d̂`, inside the clip (14') gives
//! `ẋ1 = −u0 sin θ + d − ż_d = −k1 x1 + d̃ − u0 (sin θ − sin α1)`. Take
//! `V1' = V1 + d̃²/(2γ_z)` with `V1 = L² ln cosh(x1/L)` (so `V̇1 = σ(x1) ẋ1`); for constant d,
//! `d̃̇ = −d̂̇`, and
//! ```text
//! V̇1' = σ (−k1 x1 + d̃ − u0 (sin θ − sin α1)) − d̃ d̂̇/γ_z
//!      = −k1 σ x1 − u0 σ (sin θ − sin α1)          with d̂̇ = γ_z σ(x1)
//! ```
//! the cross term `σ d̃` cancels; the remainder is the paper's step 1 (`−k1 σ x1 ≤ 0`, and the
//! `sin θ − sin α1` term is what step 2's `u0 σ c1` answers). The derivatives stay analytic
//! and model-based (Remark 4), with d̂ in the model and `d̂̇ = γ_z σ(x1)` (hence the d̂̇, d̂̈
//! terms above). That is certainty equivalence, and it has a price the algebra shows: the law's
//! α̇1 uses d̂ where the plant has d, so it differs from the true one by `k1 d̃ / (u0 c1)` (and
//! α̇2 by what follows from it). Steps 2 and 3 therefore see terms linear in d̃ that the update
//! does not cancel, and the composite `V3 + d̃²/(2γ_z)` is **not** a Lyapunov function of the
//! closed loop: on the design model with a constant d (the paper's numbers and gains), from
//! rest on the reference with d̂ = 0, it rises (by 4 % of its start with γ_z = 0.1, 44 % with
//! γ_z = 1) before it falls. Cancelling those terms would take Krstić's tuning functions
//! (`d̂̇ = γ_z (σ − x2 ∂α1/∂x1 − m_q x3 ∂α2/∂x1)` and matching terms in α2 and (29)), which feed
//! the gyro noise in x3 into d̂ with the weight `m_q ∂α2/∂x1 ≈ m_q (k1 k2/u0 + u0)` (tens on
//! REMUS); not done. What holds: with d̂ = d the law is the paper's law on
//! the biased model (V3 falls); the only equilibrium has `d̂̇ = 0`, so x1 = 0, and then the
//! rest conditions give `k2 x2 = −k1 d̃ / (u0 c1)` with `x2 = arcsin(d/u0) − arcsin(d̂/u0)` of the
//! sign of d̃, so d̃ = 0; x1 → 0 and d̂ → d on the design model. `tests/heave_bias.rs` checks
//! each statement.
//!
//! Near `|β| → 1` with `s = 1` (no pitch limit) `1/√(1−β²)` is unbounded; inside
//! [`CLIP_MARGIN`] of the clip the derivatives are taken as at the clip (Remark 3's convention),
//! so the output stays finite.

/// Gains and limits of steps 1 and 2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StabilisingConfig {
    /// k1 (1/s).
    pub k1: f64,
    /// k2 (1/s).
    pub k2: f64,
    /// Nominal speed u0 (m/s), > 0.
    pub u0: f64,
    /// Pitch-command limit θ_max (rad), in (0, π/2].
    pub pitch_max: f64,
    /// L of σ(x1) = L tanh(x1/L) (m); 0 = the paper's unbounded x1.
    pub x1_bound: f64,
    /// Which design model: the paper's sin θ or the linearised θ.
    pub linearised: bool,
}

/// `1 − sat(β)²` below this is treated as at the clip (`s = 1` only).
pub const CLIP_MARGIN: f64 = 1e-9;

/// The reference and errors that steps 1 and 2 read.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StabilisingInput {
    /// x1 = z − z_d (m).
    pub x1: f64,
    pub z_d_dot: f64,
    pub z_d_ddot: f64,
    pub z_d_dddot: f64,
    /// Measured pitch θ (rad).
    pub theta: f64,
    /// Measured pitch rate q (rad/s).
    pub q: f64,
    /// Heave-bias estimate d̂ of the model `ż = −u0 sin θ + d` (m/s); 0 = the paper's model.
    pub d_hat: f64,
    /// Gain g of `d̂̇ = g σ(x1)` the derivatives assume (1/s²): γ_z while d̂ adapts, 0 while it
    /// is frozen or held at its bound (so the derivatives are those of the held d̂).
    pub d_hat_gain: f64,
}

/// α1, α2 and their derivatives for one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Stabilising {
    pub beta: f64,
    /// β reached the clip (derivatives of α1 are 0 there, Remark 3).
    pub clipped: bool,
    pub alpha1: f64,
    pub alpha1_dot: f64,
    pub alpha1_ddot: f64,
    /// x2 = θ − α1.
    pub x2: f64,
    pub alpha2: f64,
    pub alpha2_dot: f64,
    /// σ(x1) of the bounded cross term (= x1 when L = 0).
    pub sigma_x1: f64,
    /// d̂̇ = g σ(x1), the heave-bias rate these derivatives assume (m/s²).
    pub d_hat_dot: f64,
}

impl Stabilising {
    /// x3 = q − α2 of (10) for the measured pitch rate q.
    #[inline]
    pub fn x3_of(&self, q: f64) -> f64 {
        q - self.alpha2
    }
}

/// The transcendental functions one evaluation needs, which depend on the instant's pitch and
/// depth error only: a caller that evaluates the same instant several times (with another d̂)
/// computes them once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InstantTerms {
    sin_theta: f64,
    cos_theta: f64,
    sin_pitch_max: f64,
    /// tanh(x1/L) of σ(x1) (unused when L = 0).
    tanh_x1: f64,
}

impl InstantTerms {
    /// (sin θ, cos θ) of the instant's pitch.
    pub fn sin_cos_theta(&self) -> (f64, f64) {
        (self.sin_theta, self.cos_theta)
    }
}

impl StabilisingConfig {
    /// The terms of pitch `theta` and depth error `x1` under this configuration.
    pub fn terms(&self, theta: f64, x1: f64) -> InstantTerms {
        self.terms_given(self.sin_pitch_max(), theta, x1)
    }

    /// sin θ_max (at most 1), which [`Self::terms`] needs: a caller that steps the same
    /// configuration many times computes it once and passes it to [`Self::terms_given`].
    pub fn sin_pitch_max(&self) -> f64 {
        self.pitch_max.sin().min(1.0)
    }

    /// [`Self::terms`] with `sin_pitch_max` = [`Self::sin_pitch_max`] given.
    #[inline]
    pub fn terms_given(&self, sin_pitch_max: f64, theta: f64, x1: f64) -> InstantTerms {
        let (sin_theta, cos_theta) = theta.sin_cos();
        InstantTerms {
            sin_theta,
            cos_theta,
            sin_pitch_max,
            tanh_x1: if self.x1_bound > 0.0 {
                (x1 / self.x1_bound).tanh()
            } else {
                0.0
            },
        }
    }

    /// Evaluate steps 1 and 2.
    #[inline]
    pub fn evaluate(&self, i: &StabilisingInput) -> Stabilising {
        self.evaluate_with(i, &self.terms(i.theta, i.x1))
    }

    /// σ(x1) and whether β reaches the clip — all that the heave-bias gain depends on — without
    /// the rest of the evaluation (`terms` = `self.terms(i.theta, i.x1)`).
    #[inline]
    pub fn sigma_and_clip(&self, i: &StabilisingInput, terms: &InstantTerms) -> (f64, bool) {
        (
            self.sigma(i.x1, terms),
            self.is_clipped(self.beta(i), terms),
        )
    }

    /// β of (14), (14').
    #[inline]
    fn beta(&self, i: &StabilisingInput) -> f64 {
        (self.k1 * i.x1 - i.z_d_dot + i.d_hat) / self.u0
    }

    /// The bounded cross term σ(x1) = L tanh(x1/L) (x1 itself for L = 0).
    #[inline]
    fn sigma(&self, x1: f64, terms: &InstantTerms) -> f64 {
        if self.x1_bound > 0.0 {
            self.x1_bound * terms.tanh_x1
        } else {
            x1
        }
    }

    /// β at or beyond the clip of (45) (θ_max in radians) or of (14) (s = sin θ_max; within
    /// [`CLIP_MARGIN`] of it counts).
    #[inline]
    fn is_clipped(&self, beta: f64, terms: &InstantTerms) -> bool {
        if self.linearised {
            beta.abs() >= self.pitch_max
        } else {
            let s = terms.sin_pitch_max;
            let sb = beta.clamp(-s, s);
            beta.abs() >= s || 1.0 - sb * sb < CLIP_MARGIN
        }
    }

    /// Evaluate steps 1 and 2 with `terms` = `self.terms(i.theta, i.x1)`.
    #[inline]
    pub fn evaluate_with(&self, i: &StabilisingInput, terms: &InstantTerms) -> Stabilising {
        let u0 = self.u0;
        let x1 = i.x1;
        let beta = self.beta(i); // (14), (14')
        let x1_dot = if self.linearised {
            -i.z_d_dot - u0 * i.theta + i.d_hat
        } else {
            -i.z_d_dot - u0 * terms.sin_theta + i.d_hat
        };
        // The bounded cross term σ(x1) and σ̇ (1/cosh² = 1 − tanh²).
        let sig = self.sigma(x1, terms);
        let sig_dot = if self.x1_bound > 0.0 {
            x1_dot * (1.0 - terms.tanh_x1 * terms.tanh_x1)
        } else {
            x1_dot
        };
        // The heave-bias estimate's own motion: d̂̇ = g σ(x1), d̂̈ = g σ̇.
        let (d_hat_dot, d_hat_ddot) = (i.d_hat_gain * sig, i.d_hat_gain * sig_dot);
        let x1_ddot = if self.linearised {
            -i.z_d_ddot - u0 * i.q + d_hat_dot
        } else {
            -i.z_d_ddot - u0 * i.q * terms.cos_theta + d_hat_dot
        };
        let beta_dot = (self.k1 * x1_dot - i.z_d_ddot + d_hat_dot) / u0;
        let beta_ddot = (self.k1 * x1_ddot - i.z_d_dddot + d_hat_ddot) / u0;

        let (alpha1, alpha1_dot, alpha1_ddot, c1, c1_dot, clipped);
        if self.linearised {
            // (45), clipped to the pitch limit in radians.
            let lim = self.pitch_max;
            clipped = self.is_clipped(beta, terms);
            alpha1 = beta.clamp(-lim, lim);
            (alpha1_dot, alpha1_ddot) = if clipped {
                (0.0, 0.0)
            } else {
                (beta_dot, beta_ddot)
            };
            (c1, c1_dot) = (1.0, 0.0);
        } else {
            // (14), (15) with the clip at s = sin θ_max.
            let s = terms.sin_pitch_max;
            let sb = beta.clamp(-s, s);
            let one_minus = 1.0 - sb * sb;
            clipped = self.is_clipped(beta, terms);
            alpha1 = sb.asin();
            c1 = one_minus.max(0.0).sqrt();
            if clipped {
                (alpha1_dot, alpha1_ddot, c1_dot) = (0.0, 0.0, 0.0);
            } else {
                alpha1_dot = beta_dot / c1;
                alpha1_ddot = beta_ddot / c1 + beta * beta_dot * beta_dot / (one_minus * c1);
                c1_dot = -sb * alpha1_dot;
            }
        }

        let x2 = i.theta - alpha1;
        let x2_dot = i.q - alpha1_dot;
        let alpha2 = alpha1_dot + u0 * sig * c1 - self.k2 * x2; // (24) / (46)
        let alpha2_dot = alpha1_ddot + u0 * (sig_dot * c1 + sig * c1_dot) - self.k2 * x2_dot;
        Stabilising {
            beta,
            clipped,
            alpha1,
            alpha1_dot,
            alpha1_ddot,
            x2,
            alpha2,
            alpha2_dot,
            sigma_x1: sig,
            d_hat_dot,
        }
    }
}
