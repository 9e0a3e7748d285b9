//! The 13-term pitch regressor Φ of (36) and its term mask. Owns only the map from a
//! [`Measurement`] to Φ; knows nothing of gains or adaptation.
//!
//! Order (36): `[u̇, ẇ, u q, v p, v r, w, w|w|, w q, q, q|q|, r p, sin θ, cos θ cos φ]`;
//! bit `n` of `DH_PHI_MASK` switches term `n` (names in
//! [`PHI_TERMS`](crate::params::table::PHI_TERMS)). A masked-off term is exactly 0 and its
//! input is never read, so an unknown input (NaN) behind a cleared bit does no harm.
//!
//! What the daemon can feed (telemetry of an ArduSub vehicle: θ, φ, ψ, p, q, r from ATTITUDE;
//! z and ż from pressure; u from a DVL or the nominal DH_U0; w from the kinematics
//! `ż = −u sin θ + v cos θ sin φ + w cos θ cos φ` with v = 0): the terms u q, w, w|w|, w q,
//! q, q|q|, r p, sin θ and cos θ cos φ — the default mask
//! [`PHI_MASK_DAEMON`](crate::params::table::PHI_MASK_DAEMON). It cannot feed u̇ and ẇ
//! (differentiating noisy speeds) nor v p and v r (no sway sensor), so those bits are cleared.
//! The offline simulator knows the true state and may set all 13.
//!
//! The "w" term is `w` itself, so its Θ absorbs the speed: Prestero's Munk moment `M_uw u w`
//! gives Θ_w = M_uw u0 (docs/reference/auv-model.md §5.4).

use super::{Fault, MIN_COS_ATTITUDE, Measurement};

/// Number of regressor terms of (36).
pub const N_PHI: usize = 13;

/// Bit masks of the terms that read each uncertain input.
const W_TERMS: u32 = (1 << 5) | (1 << 6) | (1 << 7);
const ALL_TERMS: u32 = (1 << N_PHI) - 1;

/// The regressor with its mask.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Regressor {
    mask: u32,
}

impl Regressor {
    /// A regressor using the terms whose bits are set in `mask` (bits above 12 are ignored).
    pub fn new(mask: u32) -> Self {
        Self {
            mask: mask & ALL_TERMS,
        }
    }

    pub fn mask(&self) -> u32 {
        self.mask
    }

    /// Whether term `n` is in use.
    pub fn uses(&self, n: usize) -> bool {
        n < N_PHI && self.mask & (1 << n) != 0
    }

    /// Φ of (36) for a measurement, masked. Fails on a non-finite input of a term in use, and
    /// when a heave-speed term is in use at an attitude where `w` cannot be estimated.
    #[inline]
    pub fn evaluate(&self, m: &Measurement) -> Result<[f64; N_PHI], Fault> {
        self.evaluate_with(m, m.theta.sin_cos())
    }

    /// [`Self::evaluate`] with `(sin θ, cos θ)` of `m.theta` already computed by the caller.
    #[inline]
    pub fn evaluate_with(
        &self,
        m: &Measurement,
        (sin_theta, cos_theta): (f64, f64),
    ) -> Result<[f64; N_PHI], Fault> {
        let mut phi = [0.0; N_PHI];
        if self.mask == 0 {
            return Ok(phi);
        }
        let ctcp = if self.mask & (W_TERMS | (1 << 12)) != 0 {
            cos_theta * m.phi.cos()
        } else {
            0.0
        };
        if self.mask & W_TERMS != 0 {
            let c = ctcp;
            if !c.is_finite() {
                return Err(Fault::NonFiniteMeasurement("phi"));
            }
            if c.abs() < MIN_COS_ATTITUDE {
                return Err(Fault::AttitudeSingular {
                    cos_theta_cos_phi: c,
                });
            }
        }
        let on = |n: usize| self.mask & (1 << n) != 0;
        // (36), in the paper's order.
        if on(0) {
            phi[0] = m.u_dot;
        }
        if on(1) {
            phi[1] = m.w_dot;
        }
        if on(2) {
            phi[2] = m.u * m.q;
        }
        if on(3) {
            phi[3] = m.v * m.p;
        }
        if on(4) {
            phi[4] = m.v * m.r;
        }
        if on(5) {
            phi[5] = m.w;
        }
        if on(6) {
            phi[6] = m.w * m.w.abs();
        }
        if on(7) {
            phi[7] = m.w * m.q;
        }
        if on(8) {
            phi[8] = m.q;
        }
        if on(9) {
            phi[9] = m.q * m.q.abs();
        }
        if on(10) {
            phi[10] = m.r * m.p;
        }
        if on(11) {
            phi[11] = sin_theta;
        }
        if on(12) {
            phi[12] = ctcp;
        }
        for (n, v) in phi.iter().enumerate() {
            if !v.is_finite() {
                return Err(Fault::NonFiniteMeasurement(INPUT_OF_TERM[n]));
            }
        }
        Ok(phi)
    }
}

/// The measurement field a non-finite term most likely came from (for the fault message).
const INPUT_OF_TERM: [&str; N_PHI] = [
    "u_dot",
    "w_dot",
    "u or q",
    "v or p",
    "v or r",
    "w",
    "w",
    "w or q",
    "q",
    "q",
    "r or p",
    "theta",
    "theta or phi",
];

/// `ΦᵀΘ̂`.
#[inline]
pub fn dot(a: &[f64; N_PHI], b: &[f64; N_PHI]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
