//! The peer baseline (DH_LAW = 2): a cascaded depth → pitch → stern-plane PID in the structure
//! of Fossen's REMUS 100 `depthHeadingAutopilot` (docs/reference/auv-model.md §3.2), the law a user would pick
//! instead of backstepping. Owns its two integrators and rate-limit state; pure.
//!
//! In our signs (δs > 0 noses down, θ nose up, z down):
//! ```text
//! θ_ff = −arcsin(sat_s(ż_d/u0))                       feed-forward of the reference's rate
//! θ_d  = rate_limit(sat_θmax(θ_ff + K_pz (z − z_d) + I_z))      I_z = ∫ (K_pz/T_z)(z − z_d) dt
//! δs   = slew_limit(sat_δmax(K_pθ ssa(θ − θ_d) + K_dθ q + I_θ + K_w w))   I_θ = ∫ K_iθ ssa(θ − θ_d) dt
//! ```
//! Fossen writes `θ_d = K_pz[(z − z_d) + (1/T_z)∫(z − z_d)]` and
//! `δs = −K_pθ ssa(θ − θ_d) − K_dθ q − K_iθ∫ssa(θ − θ_d) − K_w w` for his fin convention (δs > 0
//! noses up); ours is the opposite. Instead of his 0.02 rad/s depth-command filter, the
//! reference generator shapes z_d, and its ż_d feeds the pitch command forward.
//!
//! Anti-wind-up (AC_PID style): while the loop's output is limited, its integrator may only
//! shrink in magnitude. The depth integrator counts as limited while the pitch command is
//! clipped or the fin is saturated. Integrators are stored in output units (rad), so a change
//! of K_iθ or T_z in flight moves the output by nothing, and a change of K_pθ by ΔK_pθ · e_θ.

use super::{
    DepthOutput, Fault, MIN_COS_ATTITUDE, Measurement, RefSample, StepClock, check_core,
    check_reference, rate_limit, wrap_pi,
};
use crate::params::ParamStore;
use crate::params::{Key, key};

/// Gains and limits of the cascade, SI and radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidConfig {
    /// K_pz (rad/m).
    pub kpz: f64,
    /// T_z (s); 0 = no depth integral.
    pub tiz: f64,
    /// K_pθ.
    pub kpt: f64,
    /// K_dθ (s).
    pub kdt: f64,
    /// K_iθ (1/s).
    pub kit: f64,
    /// K_w (s/m).
    pub kw: f64,
    /// Nominal speed u0 (m/s) of the feed-forward.
    pub u0: f64,
    /// Pitch-command limit (rad).
    pub pitch_max: f64,
    /// Pitch-command rate limit (rad/s); infinite = none.
    pub pitch_rate_max: f64,
    /// Stern-plane limit (rad).
    pub fin_max: f64,
    /// Stern-plane slew limit (rad/s); infinite = none.
    pub stern_slew_max: f64,
}

impl PidConfig {
    pub fn from_params(p: &ParamStore) -> Self {
        let g = |n: Key| f64::from(p.get(n));
        let slew = g(key::DH_PID_SSLEW);
        Self {
            kpz: g(key::DH_PID_KPZ),
            tiz: g(key::DH_PID_TIZ),
            kpt: g(key::DH_PID_KPT),
            kdt: g(key::DH_PID_KDT),
            kit: g(key::DH_PID_KIT),
            kw: g(key::DH_PID_KW),
            u0: g(key::DH_U0),
            pitch_max: g(key::DH_PITCH_MAX).to_radians(),
            pitch_rate_max: g(key::DH_PID_TRATE).to_radians(),
            fin_max: g(key::DH_FIN_MAX).to_radians(),
            stern_slew_max: if slew > 0.0 {
                slew.to_radians()
            } else {
                f64::INFINITY
            },
        }
    }
}

/// The cascaded PID with its state.
#[derive(Debug, Clone)]
pub struct Pid {
    cfg: PidConfig,
    clock: StepClock,
    /// I_z: the depth integral, rad of pitch command.
    depth_int: f64,
    /// I_θ: the pitch integral, rad of stern plane.
    pitch_int: f64,
    /// Last pitch command (rate limiter state); `None` before the first step.
    theta_cmd: Option<f64>,
    /// Last stern command (slew limiter state).
    stern: Option<f64>,
    /// Whether each loop's output was limited at the last step (the AC_PID limit flag).
    depth_limited: bool,
    pitch_limited: bool,
}

/// AC_PID's rule: while limited, an integrator step is taken only if it shrinks |I|.
fn integrate(i: f64, step: f64, limited: bool, bound: f64) -> f64 {
    if !limited || (i > 0.0 && step < 0.0) || (i < 0.0 && step > 0.0) {
        (i + step).clamp(-bound, bound)
    } else {
        i
    }
}

impl Pid {
    pub fn new(cfg: PidConfig) -> Self {
        Self {
            cfg,
            clock: StepClock::default(),
            depth_int: 0.0,
            pitch_int: 0.0,
            theta_cmd: None,
            stern: None,
            depth_limited: false,
            pitch_limited: false,
        }
    }

    pub fn from_params(p: &ParamStore) -> Self {
        Self::new(PidConfig::from_params(p))
    }

    /// New gains take effect at the next step; integrators and limiter state are kept.
    pub fn set_config(&mut self, cfg: PidConfig) {
        self.cfg = cfg;
    }

    pub fn set_params(&mut self, p: &ParamStore) {
        self.set_config(PidConfig::from_params(p));
    }

    pub fn config(&self) -> &PidConfig {
        &self.cfg
    }

    /// The integrators `(I_z, I_θ)` in rad of pitch command and rad of stern plane.
    pub fn integrators(&self) -> (f64, f64) {
        (self.depth_int, self.pitch_int)
    }

    /// Zero the integrators and limiter state (engage, reboot, law switch).
    pub fn reset(&mut self) {
        *self = Self::new(self.cfg);
    }

    pub fn step(&mut self, t: f64, meas: &Measurement, reference: &RefSample) -> DepthOutput {
        if !t.is_finite() {
            return DepthOutput::safe(Fault::NonFiniteTime);
        }
        let h = self.clock.advance(t);
        match self.compute(h, meas, reference) {
            Ok(out) => out,
            Err(fault) => DepthOutput::safe(fault),
        }
    }

    fn compute(
        &mut self,
        h: f64,
        meas: &Measurement,
        reference: &RefSample,
    ) -> Result<DepthOutput, Fault> {
        check_core(meas)?;
        check_reference(reference)?;
        let c = self.cfg;
        let uses_w = c.kw != 0.0;
        if uses_w {
            if !meas.w.is_finite() {
                return Err(Fault::NonFiniteMeasurement("w"));
            }
            let ctcp = meas.theta.cos() * meas.phi.cos();
            if !ctcp.is_finite() {
                return Err(Fault::NonFiniteMeasurement("phi"));
            }
            if ctcp.abs() < MIN_COS_ATTITUDE {
                return Err(Fault::AttitudeSingular {
                    cos_theta_cos_phi: ctcp,
                });
            }
        }
        let w = if uses_w { meas.w } else { 0.0 };

        // Outer loop: depth → pitch command.
        let ez = meas.z - reference.z;
        if c.tiz > 0.0 {
            let step = c.kpz / c.tiz * ez * h;
            self.depth_int = integrate(self.depth_int, step, self.depth_limited, c.pitch_max);
        } else {
            self.depth_int = 0.0;
        }
        let s = c.pitch_max.sin();
        let theta_ff = -(reference.z_dot / c.u0).clamp(-s, s).asin();
        let theta_unl = theta_ff + c.kpz * ez + self.depth_int;
        let theta_lim = theta_unl.clamp(-c.pitch_max, c.pitch_max);
        let prev_theta = self
            .theta_cmd
            .unwrap_or(meas.theta.clamp(-c.pitch_max, c.pitch_max));
        let theta_d = rate_limit(prev_theta, theta_lim, c.pitch_rate_max, h);
        let q_cmd = if h > 0.0 {
            (theta_d - prev_theta) / h
        } else {
            0.0
        };

        // Inner loop: pitch → stern plane.
        let e_theta = wrap_pi(meas.theta - theta_d);
        self.pitch_int = integrate(
            self.pitch_int,
            c.kit * e_theta * h,
            self.pitch_limited,
            c.fin_max,
        );
        let stern_unl = c.kpt * e_theta + c.kdt * meas.q + self.pitch_int + c.kw * w;
        if !stern_unl.is_finite() {
            return Err(Fault::NonFiniteMeasurement("state (command overflowed)"));
        }
        let stern_lim = stern_unl.clamp(-c.fin_max, c.fin_max);
        let stern = match self.stern {
            Some(prev) => rate_limit(prev, stern_lim, c.stern_slew_max, h),
            None => stern_lim,
        };
        let saturated = stern != stern_unl;

        self.theta_cmd = Some(theta_d);
        self.stern = Some(stern);
        self.pitch_limited = saturated;
        self.depth_limited = theta_d != theta_unl || saturated;
        Ok(DepthOutput {
            stern,
            theta_cmd: theta_d,
            q_cmd,
            x1: ez,
            x2: e_theta,
            x3: meas.q - q_cmd,
            saturated,
            adaptive_moment: 0.0,
            fault: None,
        })
    }
}
