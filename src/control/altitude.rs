//! Altitude hold (DH_MODE 1): the depth the reference chases, from what the seafloor estimate
//! (`estimate::seafloor`, which implements [`SeafloorView`]) says. Three answers, in this order:
//! 1. **Pull up** — the newest readings all say the vehicle is below DH_ALT_MIN: the goal is
//!    the depth at DH_ALT_MIN over the shallowest of them, whatever the estimate says.
//! 2. **Track** — a reading within DH_FS_TIMEOUT: the estimated seafloor depth − DH_ALT.
//! 3. **Lost** — none: the reference keeps its last goal (it holds the last depth it was
//!    sent to); the supervisor turns this into FAILSAFE once it has lasted DH_FS_TIMEOUT.
//!
//! In depth hold (DH_MODE 0) with a rangefinder, DH_ALT_MIN is a floor too ([`floor`]): the
//! reference goes no deeper than DH_ALT_MIN above the seafloor while a range is fresh.
//!
//! The reference generator turns the goal into z_d with smooth ż_d, z̈_d, z⃛_d under
//! DH_DZ_MAX, DH_DZ_ACC and DH_DZ_JERK: a step in the bottom is climbed at DH_DZ_MAX at most.
//! No goal is above the surface. Pure: time and the seafloor are passed in.

use crate::params::key;

/// What the altitude laws read of a seafloor estimate (the estimator's `Seafloor` provides it;
/// `control` imports nothing of the estimator).
pub trait SeafloorView {
    /// The estimated seafloor depth (m) and the time of the last reading that moved it.
    fn estimate(&self) -> Option<(f64, f64)>;
    /// The time of the newest reading, accepted or held.
    fn last_reading(&self) -> Option<f64>;
    /// The shallowest seafloor depth of the newest readings when each of them is no older
    /// than `max_age` at `now` and says the altitude is below `alt_min`.
    fn closest_recent(&self, now: f64, max_age: f64, alt_min: f64) -> Option<f64>;
}

/// DH_ALT, DH_ALT_MIN and DH_FS_TIMEOUT.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AltitudeConfig {
    /// Altitude held (m).
    pub alt: f64,
    /// The floor (m); 0 = off.
    pub alt_min: f64,
    /// A range older than this is lost (s).
    pub timeout: f64,
}

impl AltitudeConfig {
    pub fn from_params(p: &crate::params::ParamStore) -> Self {
        Self {
            alt: f64::from(p.get(key::DH_ALT)),
            alt_min: f64::from(p.get(key::DH_ALT_MIN)),
            timeout: f64::from(p.get(key::DH_FS_TIMEOUT)),
        }
    }
}

/// Where the altitude hold sends the reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AltitudeGoal {
    /// The estimated seafloor depth − DH_ALT (m).
    Track { depth: f64 },
    /// Below the floor: the depth at DH_ALT_MIN over the closest recent reading (m).
    PullUp { depth: f64 },
    /// No range within DH_FS_TIMEOUT.
    Lost,
}

impl AltitudeGoal {
    /// The depth to chase, if any.
    pub fn depth(&self) -> Option<f64> {
        match *self {
            Self::Track { depth } | Self::PullUp { depth } => Some(depth),
            Self::Lost => None,
        }
    }
}

/// The goal at vehicle time `now`.
pub fn goal(cfg: &AltitudeConfig, seafloor: &impl SeafloorView, now: f64) -> AltitudeGoal {
    if cfg.alt_min > 0.0
        && let Some(closest) = seafloor.closest_recent(now, cfg.timeout, cfg.alt_min)
    {
        return AltitudeGoal::PullUp {
            depth: (closest - cfg.alt_min).max(0.0),
        };
    }
    match (seafloor.estimate(), seafloor.last_reading()) {
        (Some((floor, _)), Some(t)) if now - t <= cfg.timeout => AltitudeGoal::Track {
            depth: (floor - cfg.alt).max(0.0),
        },
        _ => AltitudeGoal::Lost,
    }
}

/// Depth hold's floor at `now`: the deepest the reference may go, DH_ALT_MIN above the
/// seafloor — the estimate's, or the closest of the newest readings when they all say the
/// vehicle is below DH_ALT_MIN — while a reading is within DH_FS_TIMEOUT. `None`: DH_ALT_MIN 0,
/// or no fresh range (the depth target alone).
pub fn floor(cfg: &AltitudeConfig, seafloor: &impl SeafloorView, now: f64) -> Option<f64> {
    if cfg.alt_min <= 0.0 || range_lost(cfg, seafloor, now) {
        return None;
    }
    let estimate = seafloor.estimate().map(|(z, _)| z);
    let closest = seafloor.closest_recent(now, cfg.timeout, cfg.alt_min);
    let bottom = match (estimate, closest) {
        (Some(a), Some(b)) => a.min(b),
        (a, b) => a.or(b)?,
    };
    Some((bottom - cfg.alt_min).max(0.0))
}

/// Whether the range has been lost for DH_FS_TIMEOUT at `now` (never received counts).
pub fn range_lost(cfg: &AltitudeConfig, seafloor: &impl SeafloorView, now: f64) -> bool {
    seafloor
        .last_reading()
        .is_none_or(|t| now - t > cfg.timeout)
}
