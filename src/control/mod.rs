//! The control core: the depth laws (Li & Lee's adaptive backstepping, its linearised variant,
//! a cascaded PID peer baseline), the depth reference generator, and the surge and heading
//! loops of the paper's Sec. 4.1, and the predictor that carries the state over the loop's delay.
//!
//! Owns pure math only. Nothing here touches a socket, a file, a thread or the wall clock, and
//! no step allocates: every law is `step(&mut self, t, …)` with `t` in seconds of *vehicle*
//! time; the step length is the difference of successive `t` (first call: 0; a `t` that does
//! not advance integrates nothing). Imports nothing of the crate but `params`.
//!
//! Conventions (docs/architecture.md, stated once here for the whole module): NED earth frame, body x
//! forward, y starboard, z down; depth `z` positive down (m); pitch `θ` nose-up positive;
//! `δs > 0` gives a nose-down moment, so the law's `F_s` is signed (negative on REMUS);
//! `δr > 0` gives a negative yaw moment. Radians inside; parameters typed in degrees are
//! converted once, when a configuration is read from the `ParamStore`.

mod adaptation;
pub mod altitude;
pub mod backstepping;
mod controller;
mod dive_fit;
mod dive_speed;
pub mod excitation;
mod fin_speed;
pub mod heading;
mod heave_bias;
pub mod pid;
pub mod predictor;
pub mod reference;
pub mod regressor;
pub mod stabilising;
pub mod surge;

#[cfg(test)]
mod tests;

pub use adaptation::AdaptationConfig;
pub use backstepping::{Backstepping, BacksteppingConfig, Variant, scheduled_gamma_z};
pub use controller::{DepthController, Law, SWITCH_BLEND_TAU};
pub use dive_speed::DiveSpeedConfig;
pub use excitation::{Excitation, ExcitationConfig};
pub use heading::{HeadingConfig, HeadingController, HeadingOutput};
pub use heave_bias::HeaveBiasConfig;
pub use pid::{Pid, PidConfig};
pub use reference::{LemmaLimits, RefError, RefLimits, ReferenceGenerator, Target};
pub use regressor::{N_PHI, Regressor};
pub use surge::{SurgeConfig, SurgeController, SurgeOutput};

use std::fmt;

/// What the laws see of the vehicle: SI units, NED, radians. `u_dot`, `w_dot` and `v` are 0
/// when unknown (the daemon has no source for them; see [`regressor`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Measurement {
    /// Depth, m, positive down.
    pub z: f64,
    /// Depth rate, m/s, positive when diving.
    pub z_dot: f64,
    /// Pitch, rad, nose up positive.
    pub theta: f64,
    /// Roll, rad.
    pub phi: f64,
    /// Heading (yaw), rad, clockwise from north.
    pub psi: f64,
    /// Body roll rate, rad/s.
    pub p: f64,
    /// Body pitch rate, rad/s.
    pub q: f64,
    /// Body yaw rate, rad/s.
    pub r: f64,
    /// Surge speed, m/s: a DVL's (over ground), else the surge model's or the nominal u0.
    pub u: f64,
    /// Sway speed, m/s (0 when unknown).
    pub v: f64,
    /// Heave speed, m/s (kinematic estimate or DVL).
    pub w: f64,
    /// Surge acceleration, m/s² (0 when unknown).
    pub u_dot: f64,
    /// Heave acceleration, m/s² (0 when unknown).
    pub w_dot: f64,
    /// Surge speed through the water, m/s, from the surge model (the propeller's thrust
    /// against the hull's drag); 0 when unknown. Step 1's dive speed (`backstepping.rs`).
    pub u_water: f64,
}

/// One sample of the depth reference: `z_d` and its first three time derivatives.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RefSample {
    pub z: f64,
    pub z_dot: f64,
    pub z_ddot: f64,
    pub z_dddot: f64,
}

/// What a depth law returns for one step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DepthOutput {
    /// Stern-plane command, rad, after the fin limit (`δs > 0` noses down).
    pub stern: f64,
    /// Pitch command, rad (α1 of (14) for backstepping).
    pub theta_cmd: f64,
    /// Pitch-rate command, rad/s (α2 of (24) for backstepping).
    pub q_cmd: f64,
    /// Depth error z − z_d, m (10).
    pub x1: f64,
    /// Pitch error θ − θ_cmd, rad (10).
    pub x2: f64,
    /// Pitch-rate error q − q_cmd, rad/s (10).
    pub x3: f64,
    /// The law's command was clipped by the fin limit (or slew limit for the PID), or the
    /// backstepping law put the plane at its stop against a pitch past its limit.
    pub saturated: bool,
    /// ΦᵀΘ̂ after this step's update (N m): the pitch moment the adaptation attributes to the
    /// modelled terms of (36). 0 for the PID and in the safe output.
    pub adaptive_moment: f64,
    /// Set when the inputs make the law meaningless; then `stern` is 0 (neutral) and
    /// adaptation and integrators did not move.
    pub fault: Option<Fault>,
}

impl DepthOutput {
    /// The defined safe output: neutral fin, no command, the reason.
    pub fn safe(fault: Fault) -> Self {
        Self {
            fault: Some(fault),
            ..Self::default()
        }
    }
}

/// Why a law refused to compute a command this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    /// The step time `t` is NaN or infinite.
    NonFiniteTime,
    /// A measurement the law uses is NaN or infinite (the field is named).
    NonFiniteMeasurement(&'static str),
    /// A reference sample is NaN or infinite (the field is named).
    NonFiniteReference(&'static str),
    /// Surge speed at or below [`MIN_SPEED`]: the fins have no authority and the law divides
    /// by the speed.
    TooSlow { u: f64 },
    /// `|cos θ cos φ|` below [`MIN_COS_ATTITUDE`] while a heave-speed term is in use: the
    /// kinematic estimate `w = (ż + u sin θ − v cos θ sin φ)/(cos θ cos φ)` is meaningless.
    AttitudeSingular { cos_theta_cos_phi: f64 },
    /// `|F_s u0²|` (or `|b_r u0²|` for the rudder) below [`MIN_AUTHORITY`]: no fin authority to divide by.
    NoFinAuthority { authority: f64 },
    /// The pilot is not engaged: nothing is commanded.
    NotEngaged,
    /// No depth or attitude has been received yet.
    NoState,
}

/// Surge speed at or below which the laws give their safe output (m/s).
pub const MIN_SPEED: f64 = 0.1;
/// Smallest `|cos θ cos φ|` at which a kinematic heave-speed estimate is trusted.
pub const MIN_COS_ATTITUDE: f64 = 0.02;
/// Smallest `|F_s u0²|` (N m/rad) or `|b_r u0²|` (1/(s² rad)) a law divides by.
pub const MIN_AUTHORITY: f64 = 1e-6;

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NonFiniteTime => write!(f, "time is not a finite number"),
            Self::NonFiniteMeasurement(field) => {
                write!(f, "measurement {field} is not a finite number")
            }
            Self::NonFiniteReference(field) => {
                write!(f, "reference {field} is not a finite number")
            }
            Self::TooSlow { u } => write!(
                f,
                "surge speed {u:.3} m/s is at or below {MIN_SPEED} m/s: no fin authority"
            ),
            Self::AttitudeSingular { cos_theta_cos_phi } => write!(
                f,
                "|cos(pitch) cos(roll)| = {:.4} is below {MIN_COS_ATTITUDE}: heave speed cannot be estimated",
                cos_theta_cos_phi.abs()
            ),
            Self::NoFinAuthority { authority } => write!(
                f,
                "fin authority {authority:e} is too small to divide by (check DH_FS, DH_BR, DH_U0)"
            ),
            Self::NotEngaged => f.write_str("not engaged"),
            Self::NoState => f.write_str("no depth and attitude received yet"),
        }
    }
}

impl std::error::Error for Fault {}

/// The first non-finite field of a reference sample, if any.
pub(crate) fn check_reference(r: &RefSample) -> Result<(), Fault> {
    let fields = [
        ("z", r.z),
        ("z_dot", r.z_dot),
        ("z_ddot", r.z_ddot),
        ("z_dddot", r.z_dddot),
    ];
    for (name, v) in fields {
        if !v.is_finite() {
            return Err(Fault::NonFiniteReference(name));
        }
    }
    Ok(())
}

/// Check the fields every depth law uses (z, θ, q, u) and the speed floor.
pub(crate) fn check_core(m: &Measurement) -> Result<(), Fault> {
    for (name, v) in [("z", m.z), ("theta", m.theta), ("q", m.q), ("u", m.u)] {
        if !v.is_finite() {
            return Err(Fault::NonFiniteMeasurement(name));
        }
    }
    if m.u <= MIN_SPEED {
        return Err(Fault::TooSlow { u: m.u });
    }
    Ok(())
}

/// Step length from successive vehicle times: 0 on the first call, on a `t` that does not
/// advance, and on a `t` that goes back (an autopilot reboot; the caller resets). Long gaps
/// are integrated as at most [`MAX_STEP`] seconds, so a telemetry outage cannot kick the
/// integrators.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct StepClock {
    last: Option<f64>,
}

/// Longest interval a single step integrates (s).
pub const MAX_STEP: f64 = 0.5;

impl StepClock {
    /// Advance to `t` and return the interval to integrate.
    pub(crate) fn advance(&mut self, t: f64) -> f64 {
        let dt = match self.last {
            Some(last) if t > last => (t - last).min(MAX_STEP),
            _ => 0.0,
        };
        self.last = Some(t);
        dt
    }

    pub(crate) fn reset(&mut self) {
        self.last = None;
    }
}

/// Move from `prev` toward `target` by at most `rate · h` (an infinite rate: straight there).
#[inline]
pub(crate) fn rate_limit(prev: f64, target: f64, rate: f64, h: f64) -> f64 {
    if rate.is_finite() {
        let d = (rate * h).max(0.0);
        prev + (target - prev).clamp(-d, d)
    } else {
        target
    }
}

/// Smallest signed angle (wraps to `(-π, π]`).
#[inline]
pub fn wrap_pi(a: f64) -> f64 {
    let w = a.rem_euclid(std::f64::consts::TAU);
    if w > std::f64::consts::PI {
        w - std::f64::consts::TAU
    } else {
        w
    }
}
