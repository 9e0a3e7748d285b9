//! `depthhold identify`: the pitch, surge and yaw models the daemon's laws use, fitted to a
//! recorded run (the daemon's tick CSV; best one flown with DH_IDENT, whose phases it uses
//! one fit each), with confidence intervals, the fit's residual and a `.parm` to load.
//!
//! - Pitch: m_q q̇ = Θ_uq u q + Θ_uw u w + Θ_q|q| q|q| + Θ_sinθ sin θ + Θ_ctcp cos θ cos φ
//!   plus F_s u² δs — the regressor terms a daemon log can feed and a pitch manoeuvre
//!   excites (w q and r p stay 0 in the `.parm`, for the adaptation). The Munk moment is
//!   fitted as u w (the speed wanders ±5 % in the relay, with the pitch: fitted as w, REMUS's
//!   m_q came out 25 % higher) and written as the law's w term, DH_TH0_W = Θ_uw ū at the
//!   phase's mean speed ū. Least squares on q̇
//!   from a non-causal smoothing derivative — q through a Gaussian kernel, differentiated
//!   exactly, its width a tenth of the stern relay's half-period ([`window_for`]: REMUS
//!   0.41 s, the slower NPS AUV II 1.0–1.5 s) — against the regressors through the same kernel (exact on a
//!   noise-free log, relay corners included), δs the logged command, from the tick after it
//!   was sent, through the fin's first-order lag and slew limit. Instrumented: the even
//!   samples' regressors are the odd samples' instruments and the other way round
//!   ([`fit::instrumented`]) — with plain least squares a DVL's 1 cm/s of heave-speed noise
//!   shrank REMUS's Munk term, the sin θ term took its share, and m_q came out 50 % high.
//!   From q̇ alone only the ratios Θ/m_q and F_s/m_q are
//!   determined (scaling m_q, Θ and F_s together fits the data as well), so one more
//!   quantity is asked for: the hydrostatic restoring moment z_g W − z_b B (`--restoring`,
//!   N m — an inclining test, or the vehicle's BG times its weight), which is −Θ_sinθ; or
//!   m_q itself (`--mq`). The law needs only the ratios, so an error in that quantity
//!   scales every value alike and leaves the hold as it is once the gains k3, c_q and Γ
//!   scale with it — which the written `.parm` does, from the parameters it is given
//!   (`--params`).
//! - Surge: u̇ = (X_u|u| u|u| + T) / m_u, on the logged thrust; the speed must be measured
//!   (a DVL), else the fit returns the daemon's own surge model.
//! - Yaw: ṙ = N_r|r|' r|r| + b_r u² δr + c, the heading loop's model (DH_NRR, DH_BR).
//!
//! A fit whose regressors, scaled to unit norm, have a condition number over
//! [`CONDITION_MAX`] is refused, naming the regressor that is not excited and what to fly.
//!
//! This module owns the orchestration (`identify`: which phase feeds which fit) and the result
//! types; `log` reads the CSV, `smoothing` sizes the kernel, `rows` builds each fit's rows and
//! instruments, `fit` solves them, `models` holds the three fits, `render` the report and the
//! `.parm`.

pub mod fit;
pub mod log;
mod models;
mod render;
mod rows;
mod smoothing;

use crate::params::ParamStore;
use fit::{Fit, FitError};
use log::Sample;
use models::{fit_pitch, fit_surge, fit_yaw};
pub use render::{render_parm, report};
use smoothing::relay_half_period;
pub use smoothing::window_for;

/// The largest condition number of the scaled regressors a fit is trusted with.
pub const CONDITION_MAX: f64 = 1000.0;
/// Width of the smoothing kernel, twice its standard deviation (s), when the log holds no
/// stern relay to scale it by ([`window_for`]).
pub const DEFAULT_WINDOW_S: f64 = 0.5;
/// The kernel's width per second of the stern relay's half-period, and its bounds (s).
const WINDOW_PER_HALF_PERIOD: f64 = 0.1;
const WINDOW_RANGE_S: (f64, f64) = (0.2, 2.0);
/// Fewest samples of each half (even, odd) under a row's kernel.
const MIN_HALF_SAMPLES: usize = 3;
/// A row every this many seconds: the kernel spans more, so the rows share their samples'
/// noise, and the fit's intervals are widened by √(window / spacing) for it.
pub const FIT_SPACING_S: f64 = 0.1;

/// What the fit needs besides the log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// z_g W − z_b B (N m): the restoring moment per sin θ.
    pub restoring_nm: Option<f64>,
    /// m_q (kg m²), when known instead.
    pub mq: Option<f64>,
    /// The fins' first-order lag (s) between the command logged and the fin.
    pub fin_lag_s: f64,
    /// The fins' slew limit (rad/s); 0 = none.
    pub fin_rate: f64,
    /// Width of the smoothing kernel, twice its standard deviation (s); `None`: from the
    /// log ([`window_for`]).
    pub window_s: Option<f64>,
}

impl Options {
    /// Every option in its range: a kernel of some width, lags and rates not negative, a
    /// scale that is a positive number.
    fn check(&self) -> Result<(), IdentError> {
        let bad = |what, value, rule| Err(IdentError::BadOption { what, value, rule });
        if let Some(w) = self.window_s
            && !(w.is_finite() && w >= 0.06)
        {
            return bad(
                "--window",
                w,
                "must be at least 0.06 s (three ticks at 50 Hz)",
            );
        }
        if !(self.fin_lag_s.is_finite() && self.fin_lag_s >= 0.0) {
            return bad("--fin-lag", self.fin_lag_s, "must be 0 s or more");
        }
        if !(self.fin_rate.is_finite() && self.fin_rate >= 0.0) {
            return bad("--fin-rate", self.fin_rate, "must be 0 (no limit) or more");
        }
        for (what, v) in [("--restoring", self.restoring_nm), ("--mq", self.mq)] {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0)
            {
                return bad(what, v, "must be a positive number");
            }
        }
        Ok(())
    }

    /// The kernel's width (s) once [`identify`] has chosen it.
    fn window(&self) -> f64 {
        self.window_s.unwrap_or(DEFAULT_WINDOW_S)
    }
}

impl Default for Options {
    fn default() -> Self {
        Self {
            restoring_nm: None,
            mq: None,
            fin_lag_s: 0.1,
            fin_rate: 0.0,
            window_s: None,
        }
    }
}

/// Why nothing was identified.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IdentError {
    #[error("the log has no engaged ticks with a full state")]
    NoData,
    #[error("{what} = {value}: {rule}")]
    BadOption {
        what: &'static str,
        value: f64,
        rule: &'static str,
    },
    #[error(
        "give the restoring moment (--restoring N_M, z_g W - z_b B) or m_q (--mq): from q̇ alone only ratios to m_q are determined"
    )]
    NoScale,
    #[error("{model}: {source}")]
    Fit {
        model: &'static str,
        source: FitError,
    },
    #[error(
        "{model}: the log does not excite `{term}` apart from the rest (condition number {condition:.0} > {max}): {fly}"
    )]
    NotExcited {
        model: &'static str,
        term: &'static str,
        condition: f64,
        max: f64,
        fly: &'static str,
    },
    #[error(
        "pitch: the fit finds no restoring moment (sin θ coefficient {per_mq:+.4} 1/s², should be < 0): fly larger pitch angles (DH_IDENT_PITCH) or give --mq"
    )]
    NoRestoring { per_mq: f64 },
    #[error(
        "surge: the fit finds thrust slowing the vehicle (1/m_u = {per_mu:+.3e}): is the speed measured (a DVL)?"
    )]
    Surge { per_mu: f64 },
}

/// One identified value with its 95 % interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Value {
    pub name: &'static str,
    pub value: f64,
    pub ci95: f64,
    pub unit: &'static str,
}

/// The result of one model's fit.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelFit {
    pub model: &'static str,
    pub values: Vec<Value>,
    pub fit: Fit,
}

/// Everything identified from one log.
#[derive(Debug, Clone, PartialEq)]
pub struct Identified {
    pub pitch: ModelFit,
    pub surge: Option<ModelFit>,
    pub yaw: Option<ModelFit>,
    /// Why a model was not fitted (no samples of its phase, or not excited).
    pub skipped: Vec<String>,
    /// The smoothing kernel's width (s), whether it was given (`--window`) rather than
    /// chosen, and the stern relay's median half-period (s), if the log held one.
    pub window_s: f64,
    pub window_given: bool,
    pub relay_half_period_s: Option<f64>,
}

impl Identified {
    /// The value of `name` (a daemon parameter), if identified.
    pub fn get(&self, name: &str) -> Option<f64> {
        [Some(&self.pitch), self.surge.as_ref(), self.yaw.as_ref()]
            .into_iter()
            .flatten()
            .flat_map(|m| m.values.iter())
            .find(|v| v.name == name)
            .map(|v| v.value)
    }
}

/// Fit the models to `samples` (engaged ticks in time order).
pub fn identify(samples: &[Sample], opts: &Options) -> Result<Identified, IdentError> {
    opts.check()?;
    if samples.is_empty() {
        return Err(IdentError::NoData);
    }
    if opts.restoring_nm.is_none() && opts.mq.is_none() {
        return Err(IdentError::NoScale);
    }
    let phased = samples.iter().any(|s| s.ident > 0);
    let of_phase = |n: u8| -> Vec<Sample> {
        samples
            .iter()
            .copied()
            .filter(|s| !phased || s.ident == n)
            .collect()
    };
    let window_given = opts.window_s.is_some();
    let relay_half_period_s = phased.then(|| relay_half_period(&of_phase(1))).flatten();
    let opts = &Options {
        window_s: Some(
            opts.window_s
                .unwrap_or_else(|| window_for(relay_half_period_s)),
        ),
        ..*opts
    };
    let pitch = fit_pitch(&of_phase(1), opts)?;
    let mut skipped = Vec::new();
    let mut optional = |r: Result<ModelFit, IdentError>| match r {
        Ok(m) => Some(m),
        Err(e) => {
            skipped.push(e.to_string());
            None
        }
    };
    let surge = optional(fit_surge(&of_phase(3), opts));
    let yaw = optional(fit_yaw(&of_phase(2), opts));
    Ok(Identified {
        pitch,
        surge,
        yaw,
        skipped,
        window_s: opts.window(),
        window_given,
        relay_half_period_s,
    })
}

#[cfg(test)]
mod tests;
