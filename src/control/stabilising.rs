//! Steps 1 and 2 of the backstepping design: the stabilising functions α1 (pitch command)
//! and α2 (pitch-rate command) with their analytic time derivatives (Remark 4), for the
//! paper's law (sin θ model (6)) and the linearised "existing method" (44)–(46). Pure
//! functions of the current errors and reference; no state, no adaptation (`backstepping.rs`
//! owns step 3).
//!
//! Sin law, with `s = sin θ_max` and the bounded cross term `σ(x1) = L tanh(x1/L)`
//! (control-law.md, "Checked numerically"; `L = 0` means `σ(x1) = x1`, the paper):
//! ```text
//! β   = (k1 x1 − ż_d)/u0                      α1 = arcsin(sat_s(β))                 (14)
//! ẋ1  = −ż_d − u0 sin θ    ẍ1 = −z̈_d − u0 q cos θ        (model-based, Remark 4)
//! β̇   = (k1 ẋ1 − z̈_d)/u0   β̈ = (k1 ẍ1 − z⃛_d)/u0
//! α̇1  = β̇/√(1−β²)          α̈1 = β̈/√(1−β²) + β β̇²/(1−β²)^{3/2}   (0 at/beyond the clip, Remark 3)
//! c1  = √(1 − sat_s(β)²)   ċ1 = −sat_s(β) α̇1
//! α2  = α̇1 + u0 σ(x1) c1 − k2 x2                                                   (24)
//! α̇2  = α̈1 + u0 (σ̇ c1 + σ ċ1) − k2 ẋ2,   ẋ2 = q − α̇1,   σ̇ = ẋ1 / cosh²(x1/L)
//! ```
//! Linearised law: `α1 = sat_θmax(β)` (45) in radians, `c1 = 1`, its own model
//! `ẋ1 = −ż_d − u0 θ`, `ẍ1 = −z̈_d − u0 q`, `α̇1 = β̇`, `α̈1 = β̈`,
//! `α2 = α̇1 + u0 σ(x1) − k2 x2` (46).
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
}

impl StabilisingConfig {
    /// Evaluate steps 1 and 2.
    #[inline]
    pub fn evaluate(&self, i: &StabilisingInput) -> Stabilising {
        let u0 = self.u0;
        let x1 = i.x1;
        let beta = (self.k1 * x1 - i.z_d_dot) / u0; // (14)
        let (x1_dot, x1_ddot) = if self.linearised {
            (-i.z_d_dot - u0 * i.theta, -i.z_d_ddot - u0 * i.q)
        } else {
            let (sin, cos) = i.theta.sin_cos();
            (-i.z_d_dot - u0 * sin, -i.z_d_ddot - u0 * i.q * cos)
        };
        let beta_dot = (self.k1 * x1_dot - i.z_d_ddot) / u0;
        let beta_ddot = (self.k1 * x1_ddot - i.z_d_dddot) / u0;

        let (alpha1, alpha1_dot, alpha1_ddot, c1, c1_dot, clipped);
        if self.linearised {
            // (45), clipped to the pitch limit in radians.
            let lim = self.pitch_max;
            clipped = beta.abs() >= lim;
            alpha1 = beta.clamp(-lim, lim);
            (alpha1_dot, alpha1_ddot) = if clipped {
                (0.0, 0.0)
            } else {
                (beta_dot, beta_ddot)
            };
            (c1, c1_dot) = (1.0, 0.0);
        } else {
            // (14), (15) with the clip at s = sin θ_max.
            let s = self.pitch_max.sin().min(1.0);
            let sb = beta.clamp(-s, s);
            let one_minus = 1.0 - sb * sb;
            clipped = beta.abs() >= s || one_minus < CLIP_MARGIN;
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

        // The bounded cross term σ(x1) = L tanh(x1/L) and σ̇.
        let (sig, sig_dot) = if self.x1_bound > 0.0 {
            let l = self.x1_bound;
            let th = (x1 / l).tanh();
            // 1/cosh² = 1 − tanh²
            (l * th, x1_dot * (1.0 - th * th))
        } else {
            (x1, x1_dot)
        };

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
        }
    }
}
