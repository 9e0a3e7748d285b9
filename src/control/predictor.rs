//! The loop-delay predictor (DH_LAG_S): the measured state carried forward over the time from
//! a telemetry sample to the instant the fins act on the command computed from it — a Smith
//! predictor on the law's own pitch model. Owns only that integration; the pilot keeps the
//! commands still in flight and calls it.
//!
//! Over the delay the vehicle is driven by the stern commands already sent (each acts a delay
//! after its own sample), not by the one being computed, so the integration uses those:
//! `m_q q̇ = ΦᵀΘ̂ + F_s u² δs` — the pitch equation the law adapts (the third of (6), with
//! (36); docs/control-law.md, "The design model") — with `θ̇ = q cos φ − r sin φ` (4) and
//! `ż = −u sin θ + w cos θ cos φ`, u, w and the rates of the other axes held. A constant-rate extrapolation (θ + q·lag) without the commands in
//! flight was measured worse than none: it answers the same error twice.

use super::{Measurement, N_PHI, Regressor};

/// The pitch model the prediction integrates: the law's m_q, F_s, Θ̂ and regressor.
#[derive(Debug, Clone, Copy)]
pub struct PitchModel<'a> {
    pub mq: f64,
    pub fs: f64,
    pub theta_hat: &'a [f64; N_PHI],
    pub regressor: Regressor,
}

impl PitchModel<'_> {
    /// The moment of the regressor at `m`, `ΦᵀΘ̂` (N m); `None` when the regressor cannot be
    /// evaluated on `m` or the result is not finite.
    pub fn moment(&self, m: &Measurement) -> Option<f64> {
        let phi = self.regressor.evaluate(m).ok()?;
        let moment: f64 = phi.iter().zip(self.theta_hat).map(|(a, b)| a * b).sum();
        moment.is_finite().then_some(moment)
    }

    /// The pitch acceleration the model gives at `m` with the stern plane at `fin` (rad), at
    /// the measured speed: `q̇ = (ΦᵀΘ̂ + F_s u² δs) / m_q`. `None` when m_q is not positive,
    /// the regressor cannot be evaluated on `m`, or the result is not finite.
    pub fn q_dot(&self, m: &Measurement, fin: f64) -> Option<f64> {
        if self.mq <= 0.0 {
            return None;
        }
        Some((self.moment(m)? + self.fs * m.u * m.u * fin) / self.mq).filter(|q| q.is_finite())
    }
}

/// Longest integration step (s).
const STEP: f64 = 0.01;

/// `m` carried `lag` seconds forward; `fin(s)` is the stern plane acting `s` seconds after
/// the sample (0 ≤ s < lag). A lag of 0, or a model the regressor cannot evaluate on a
/// predicted state, returns the state as far as it got (the measurement itself at worst).
pub fn predict(
    m: &Measurement,
    model: &PitchModel,
    lag: f64,
    fin: impl Fn(f64) -> f64,
) -> Measurement {
    let usable = lag > 0.0 && model.mq > 0.0;
    if !usable {
        return *m;
    }
    let steps = (lag / STEP).ceil().min(1000.0) as usize;
    let h = lag / steps as f64;
    let (sf, cf) = m.phi.sin_cos();
    let mut x = *m;
    for k in 0..steps {
        let Some(q_dot) = model.q_dot(&x, fin(k as f64 * h)) else {
            return x;
        };
        let theta_dot = x.q * cf - x.r * sf;
        // Midpoint in θ and q for the depth rate; Euler in q.
        let theta_mid = x.theta + 0.5 * h * theta_dot;
        let next_q = x.q + h * q_dot;
        let next_theta = x.theta + h * (0.5 * (x.q + next_q) * cf - x.r * sf);
        let z_dot =
            -x.u * theta_mid.sin() + x.v * theta_mid.cos() * sf + x.w * theta_mid.cos() * cf;
        if !(next_q.is_finite() && next_theta.is_finite() && z_dot.is_finite()) {
            return x;
        }
        x.z += h * z_dot;
        x.z_dot = z_dot;
        x.q = next_q;
        x.theta = next_theta;
    }
    // The depth rate at the end instant.
    let (st, ct) = x.theta.sin_cos();
    x.z_dot = -x.u * st + x.v * ct * sf + x.w * ct * cf;
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    fn level(q: f64) -> Measurement {
        Measurement {
            z: 10.0,
            u: 1.5,
            q,
            ..Measurement::default()
        }
    }

    /// m_q 10, F_s −5 and no regressor term: only the fins turn the pitch.
    fn fins_only(theta: &[f64; N_PHI]) -> PitchModel<'_> {
        PitchModel {
            mq: MQ,
            fs: FS,
            theta_hat: theta,
            regressor: Regressor::new(0),
        }
    }

    const MQ: f64 = 10.0;
    const FS: f64 = -5.0;

    #[test]
    fn no_lag_is_the_measurement_itself() {
        let theta = [0.0; N_PHI];
        let model = fins_only(&theta);
        assert_eq!(predict(&level(0.1), &model, 0.0, |_| 0.3), level(0.1));
    }

    #[test]
    fn the_fins_in_flight_turn_the_pitch_and_the_depth_follows() {
        // No moment but the fins': m_q q̇ = F_s u² δs, a constant δs over 0.4 s.
        let theta = [0.0; N_PHI];
        let (mq, fs, u, ds) = (MQ, FS, 1.5, 0.1);
        let model = fins_only(&theta);
        let p = predict(&level(0.0), &model, 0.4, |_| ds);
        let q_dot = fs * u * u * ds / mq;
        assert!((p.q - q_dot * 0.4).abs() < 1e-9, "q {}", p.q);
        assert!((p.theta - 0.5 * q_dot * 0.16).abs() < 1e-6, "θ {}", p.theta);
        // Nose down (θ < 0) while moving forward: deeper, by u ∫θ = u q̇ lag³/6.
        let dz = -u * q_dot * 0.4f64.powi(3) / 6.0;
        assert!(
            dz > 0.0 && ((p.z - 10.0) - dz).abs() < 1e-3 * dz,
            "z {} vs {dz}",
            p.z - 10.0
        );
        assert!(p.z_dot > 0.0, "diving: {}", p.z_dot);
    }

    #[test]
    fn a_command_reversed_in_flight_cancels_its_own_turn() {
        let theta = [0.0; N_PHI];
        let model = fins_only(&theta);
        let p = predict(
            &level(0.0),
            &model,
            0.4,
            |s| if s < 0.2 { 0.1 } else { -0.1 },
        );
        assert!(p.q.abs() < 1e-9, "q {}", p.q);
    }
}
