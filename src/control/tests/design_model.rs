//! The design model (6)/(9) as a small RK4 simulator for the tests:
//! `ż = −u0 sin θ + d` (or `−u0 θ + d`), `θ̇ = q`, `m_q q̇ = ΦᵀΘ + F_s u0² δs + Δ`, with a known
//! Θ and a constant depth-rate bias d (0 = the paper's model).

use crate::control::regressor::{N_PHI, Regressor, dot};
use crate::control::{Measurement, RefSample};

/// Regressor bits of the 3-term Φ the tests use: q, q|q|, sin θ.
pub const MASK_3: u32 = (1 << 8) | (1 << 9) | (1 << 11);

#[derive(Debug, Clone)]
pub struct DesignModel {
    pub mq: f64,
    pub fs: f64,
    pub u0: f64,
    pub theta_true: [f64; N_PHI],
    pub regressor: Regressor,
    /// Use the linearised kinematics `ż = −u0 θ`.
    pub linear: bool,
    /// Constant depth-rate bias d of `ż = −κ u0 sin θ + d` (m/s).
    pub bias: f64,
    /// κ of `ż = −κ u0 sin θ + d`: the share of u0 the pitch dives at (1: the paper's model).
    pub dive_factor: f64,
    pub z: f64,
    pub theta: f64,
    pub q: f64,
}

impl DesignModel {
    /// The paper's numbers (m_q = 3.495, F_s = 6.541, u0 = 1.6) with a known 3-term Θ.
    pub fn paper() -> Self {
        let mut theta_true = [0.0; N_PHI];
        theta_true[8] = -2.0; // q
        theta_true[9] = -10.0; // q|q|
        theta_true[11] = -5.86; // sin θ
        Self {
            mq: 3.495,
            fs: 6.541,
            u0: 1.6,
            theta_true,
            regressor: Regressor::new(MASK_3),
            linear: false,
            bias: 0.0,
            dive_factor: 1.0,
            z: 0.0,
            theta: 0.0,
            q: 0.0,
        }
    }

    /// REMUS-like numbers with our sign convention (F_s < 0).
    pub fn remus() -> Self {
        let mut m = Self::paper();
        m.mq = 8.33;
        m.fs = -6.15;
        m.u0 = 1.54;
        m.theta_true[8] = -3.08; // linear pitch damping M_uq u0
        m.theta_true[9] = -188.0;
        m
    }

    pub fn at(mut self, z: f64, theta: f64, q: f64) -> Self {
        self.z = z;
        self.theta = theta;
        self.q = q;
        self
    }

    pub fn z_dot_of(&self, theta: f64) -> f64 {
        let u = self.dive_factor * self.u0;
        let pitch_part = if self.linear {
            -u * theta
        } else {
            -u * theta.sin()
        };
        pitch_part + self.bias
    }

    pub fn with_bias(mut self, bias: f64) -> Self {
        self.bias = bias;
        self
    }

    fn meas_of(&self, z: f64, theta: f64, q: f64) -> Measurement {
        Measurement {
            z,
            z_dot: self.z_dot_of(theta),
            theta,
            q,
            u: self.u0,
            w: 0.0,
            ..Measurement::default()
        }
    }

    pub fn measurement(&self) -> Measurement {
        self.meas_of(self.z, self.theta, self.q)
    }

    fn deriv(&self, s: [f64; 3], stern: f64, delta: f64) -> [f64; 3] {
        let m = self.meas_of(s[0], s[1], s[2]);
        let phi = self
            .regressor
            .evaluate(&m)
            .expect("design-model state is finite");
        let q_dot =
            (dot(&phi, &self.theta_true) + self.fs * self.u0 * self.u0 * stern + delta) / self.mq;
        [self.z_dot_of(s[1]), s[2], q_dot]
    }

    /// Advance by `h` with the fin and disturbance held (RK4).
    pub fn advance(&mut self, h: f64, stern: f64, delta: f64) {
        let s0 = [self.z, self.theta, self.q];
        let add =
            |a: [f64; 3], b: [f64; 3], k: f64| [a[0] + k * b[0], a[1] + k * b[1], a[2] + k * b[2]];
        let k1 = self.deriv(s0, stern, delta);
        let k2 = self.deriv(add(s0, k1, h / 2.0), stern, delta);
        let k3 = self.deriv(add(s0, k2, h / 2.0), stern, delta);
        let k4 = self.deriv(add(s0, k3, h), stern, delta);
        let mut s = s0;
        for i in 0..3 {
            s[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        [self.z, self.theta, self.q] = s;
    }
}

/// The paper's trajectories (47) with analytic derivatives.
pub fn trajectory(n: u32, t: f64) -> RefSample {
    let (a, w) = match n {
        1 => (0.0, 0.0),
        2 => (5.0, 0.1),
        _ => (5.0, 0.3),
    };
    let (s, c) = (w * t).sin_cos();
    RefSample {
        z: 10.0 + a * s,
        z_dot: a * w * c,
        z_ddot: -a * w * w * s,
        z_dddot: -a * w * w * w * c,
    }
}

/// A small deterministic generator for disturbances in tests (xorshift64*), uniform in [0, 1).
pub struct Noise(u64);

impl Noise {
    pub fn new(seed: u64) -> Self {
        Self(seed.max(1))
    }

    pub fn next(&mut self) -> f64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        (x.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
}

use crate::control::backstepping::{Backstepping, BacksteppingConfig, Variant};
use crate::control::{AdaptationConfig, DepthOutput, DiveSpeedConfig, HeaveBiasConfig};

/// The paper's gains (k1, k2, k3) = (2, 8, 120) on `model`, no pitch limit, no fin limit,
/// no bounded cross term, Θ̂ fixed at the true Θ.
pub fn paper_config(model: &DesignModel) -> BacksteppingConfig {
    BacksteppingConfig {
        variant: Variant::Sin,
        k1: 2.0,
        k2: 8.0,
        k3: 120.0,
        cq: 0.0,
        eps: 0.05,
        mq: model.mq,
        fs: model.fs,
        u0: model.u0,
        pitch_max: std::f64::consts::FRAC_PI_2,
        fin_max: f64::INFINITY,
        x1_bound: 0.0,
        phi_mask: model.regressor.mask(),
        adaptation: AdaptationConfig {
            gamma: 0.0,
            sigma: 0.0,
            theta0: model.theta_true,
            radius: 0.0,
        },
        heave_bias: HeaveBiasConfig::OFF,
        dive_speed: DiveSpeedConfig {
            gamma: 0.0,
            fit_tau: 0.0,
        },
        k_alpha: 0.0,
        water_dive: false,
        fin_tau: 0.0,
    }
}

/// Adaptation on (Γ = 1, σ = 0) from Θ0 = 0.5 Θ (the paper's prior).
pub fn adaptive(mut cfg: BacksteppingConfig, model: &DesignModel) -> BacksteppingConfig {
    cfg.adaptation.gamma = 1.0;
    cfg.adaptation.theta0 = model.theta_true.map(|v| 0.5 * v);
    cfg
}

/// Close the loop for `duration` s at step `dt`, calling `each` after every law step
/// (before the plant moves). `delta(t)` is the unstructured disturbance Δ.
pub fn run(
    law: &mut Backstepping,
    model: &mut DesignModel,
    reference: impl Fn(f64) -> RefSample,
    mut delta: impl FnMut(f64) -> f64,
    dt: f64,
    duration: f64,
    mut each: impl FnMut(f64, &DepthOutput, &DesignModel, &Backstepping),
) {
    let n = (duration / dt).round() as usize;
    for k in 0..=n {
        let t = k as f64 * dt;
        let out = law.step(t, &model.measurement(), &reference(t));
        assert!(out.fault.is_none(), "fault at t = {t}: {:?}", out.fault);
        each(t, &out, model, law);
        model.advance(dt, out.stern, delta(t));
    }
}

/// With the heave-bias estimate on (γ_z = `gamma_z`, bound `max`).
pub fn heave_bias(mut cfg: BacksteppingConfig, gamma_z: f64, max: f64) -> BacksteppingConfig {
    cfg.heave_bias = HeaveBiasConfig {
        gamma: gamma_z,
        max,
    };
    cfg
}

/// V3 of (32) with Γ: ½x1² + ½x2² + ½ m_q x3² + ½ Θ̃ᵀΘ̃ / Γ (Θ̃ term only when adapting),
/// plus d̃²/(2γ_z) with d̃ = d − d̂ when the heave bias adapts.
pub fn v3(out: &DepthOutput, model: &DesignModel, law: &Backstepping) -> f64 {
    let cfg = law.config();
    let mut v = 0.5 * out.x1 * out.x1 + 0.5 * out.x2 * out.x2 + 0.5 * model.mq * out.x3 * out.x3;
    if cfg.adaptation.gamma > 0.0 {
        let tilde: f64 = model
            .theta_true
            .iter()
            .zip(law.theta_hat())
            .map(|(a, b)| (a - b) * (a - b))
            .sum();
        v += 0.5 * tilde / cfg.adaptation.gamma;
    }
    if cfg.heave_bias.gamma > 0.0 {
        let d_tilde = model.bias - law.d_hat();
        v += 0.5 * d_tilde * d_tilde / cfg.heave_bias.gamma;
    }
    v
}
