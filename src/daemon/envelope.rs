//! The stern plane's authority at the speed flown (beyond the paper): the fins' moment grows
//! with u², so a vehicle out of trim (heavy, light, a pitch moment) that the hold carries at
//! cruise speed can need more than the whole travel when flown slower, and then sinks or
//! climbs away however good the law. Owns the check and what `DH_SPD_AUTO` does about it; the
//! pilot feeds it the hold's smoothed stern command (its trim) and applies the speed it asks
//! for. Pure: vehicle time is passed in.
//!
//! Once the hold has flown a speed for [`SETTLE_S`], a trim beyond [`SHORT_SHARE`] of the
//! travel is a shortfall: the operator is told once, in numbers — the speed at which the same
//! moment takes [`TARGET_SHARE`] of the travel, `u √(|δ̄| / (0.6 δ_max))` — and with
//! `DH_SPD_AUTO 1` the speed flown is raised to it, at most `DH_U_MAX`, and judged again after
//! it settles. The raised speed lasts until the hold disengages or a parameter changes.

use crate::params::ParamStore;
use crate::params::key;

/// How long a speed is flown before its trim is judged (s): two of the trim's time constants.
pub const SETTLE_S: f64 = 20.0;
/// A trim beyond this share of the stern plane's travel is a shortfall.
pub const SHORT_SHARE: f64 = 0.8;
/// The speed asked for brings the trim to this share of the travel.
pub const TARGET_SHARE: f64 = 0.6;

/// DH_SPD_AUTO, DH_U_MAX and the stern plane's travel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvelopeConfig {
    /// DH_SPD_AUTO 1: raise the speed to regain authority.
    pub auto: bool,
    /// DH_U_MAX (m/s): the fastest the hold may raise it to.
    pub u_max: f64,
    /// DH_FIN_MAX (rad).
    pub fin_max: f64,
}

impl EnvelopeConfig {
    pub fn from_params(p: &ParamStore) -> Self {
        Self {
            auto: p.get_int(key::DH_SPD_AUTO) == 1,
            u_max: f64::from(p.get(key::DH_U_MAX)),
            fin_max: f64::from(p.get(key::DH_FIN_MAX)).to_radians(),
        }
    }
}

/// A shortfall found: what to tell the operator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shortfall {
    /// The speed flown (m/s).
    pub speed: f64,
    /// The hold's stern trim (rad) and the travel (rad).
    pub trim: f64,
    pub limit: f64,
    /// The speed at which the trim would be TARGET_SHARE of the travel (m/s).
    pub needed: f64,
    /// DH_SPD_AUTO: the speed now flown (m/s).
    pub raised_to: Option<f64>,
}

impl Shortfall {
    /// The STATUSTEXT.
    pub fn text(&self, u_max: f64) -> String {
        let mut t = format!(
            "at {:.2} m/s the stern plane trims at {:.1} deg of its {:.0}: raise DH_U0 to {:.2} m/s or trim the vehicle",
            self.speed,
            self.trim.to_degrees().abs(),
            self.limit.to_degrees(),
            self.needed,
        );
        if let Some(u) = self.raised_to {
            t.push_str(&format!(
                "; flying {u:.2} m/s (DH_SPD_AUTO, DH_U_MAX {u_max})"
            ));
        }
        t
    }
}

/// The check's state.
#[derive(Debug, Clone, PartialEq)]
pub struct Envelope {
    pub cfg: EnvelopeConfig,
    /// When the present speed started being flown (`None`: not engaged).
    since: Option<f64>,
    /// The speed DH_SPD_AUTO raised to (`None`: DH_U0).
    raised: Option<f64>,
    told: bool,
}

impl Envelope {
    pub fn new(cfg: EnvelopeConfig) -> Self {
        Self {
            cfg,
            since: None,
            raised: None,
            told: false,
        }
    }

    /// The hold engaged (or its parameters changed) at `t`: DH_U0 again, judged afresh.
    pub fn start(&mut self, t: f64) {
        self.since = Some(t);
        self.raised = None;
        self.told = false;
    }

    /// Disengaged: nothing is judged.
    pub fn stop(&mut self) {
        self.since = None;
        self.raised = None;
    }

    /// The speed DH_SPD_AUTO raised the hold to, if it did.
    pub fn raised(&self) -> Option<f64> {
        self.raised
    }

    /// One tick at `t`: flying `speed` with the hold's stern trim `trim` (rad).
    pub fn step(&mut self, t: f64, speed: f64, trim: f64) -> Option<Shortfall> {
        let since = self.since?;
        let limit = self.cfg.fin_max;
        // NaN anywhere: no judgement.
        let judged =
            t - since >= SETTLE_S && trim.abs() > SHORT_SHARE * limit && speed > 0.0 && limit > 0.0;
        if !judged {
            return None;
        }
        let needed = speed * (trim.abs() / (TARGET_SHARE * limit)).sqrt();
        let raised_to =
            (self.cfg.auto && speed < self.cfg.u_max).then(|| needed.min(self.cfg.u_max));
        if let Some(u) = raised_to {
            self.raised = Some(u);
            self.since = Some(t);
        } else if self.told {
            return None;
        }
        self.told = true;
        Some(Shortfall {
            speed,
            trim,
            limit,
            needed,
            raised_to,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(auto: bool) -> EnvelopeConfig {
        EnvelopeConfig {
            auto,
            u_max: 2.0,
            fin_max: 15f64.to_radians(),
        }
    }

    #[test]
    fn a_trim_near_the_limit_is_told_once_after_the_speed_settles() {
        let mut e = Envelope::new(cfg(false));
        let trim = 14f64.to_radians();
        assert_eq!(e.step(30.0, 1.0, trim), None, "not engaged");
        e.start(0.0);
        assert_eq!(e.step(10.0, 1.0, trim), None, "still settling");
        let s = e.step(25.0, 1.0, trim).expect("a shortfall");
        // 14° of 15 at 1 m/s: 60 % of the travel at 1 × √(14 / 9) = 1.247 m/s.
        assert!((s.needed - (14.0f64 / 9.0).sqrt()).abs() < 1e-9, "{s:?}");
        assert_eq!(s.raised_to, None);
        let text = s.text(2.0);
        assert!(
            text.contains("at 1.00 m/s the stern plane trims at 14.0 deg of its 15")
                && text.contains("raise DH_U0 to 1.25 m/s"),
            "{text}"
        );
        assert_eq!(e.step(26.0, 1.0, trim), None, "told once");
        // Within 80 % of the travel: nothing.
        let mut e = Envelope::new(cfg(false));
        e.start(0.0);
        assert_eq!(e.step(25.0, 1.0, 11f64.to_radians()), None);
    }

    #[test]
    fn dh_spd_auto_raises_the_speed_within_dh_u_max_and_judges_it_again() {
        let mut e = Envelope::new(cfg(true));
        e.start(0.0);
        let s = e.step(25.0, 1.0, 14.5f64.to_radians()).unwrap();
        assert_eq!(s.raised_to, Some(s.needed));
        assert_eq!(e.raised(), Some(s.needed));
        assert!(s.text(2.0).contains("DH_SPD_AUTO"));
        // The new speed settles before it is judged; still short there: raised again, to
        // DH_U_MAX at most.
        assert_eq!(e.step(30.0, s.needed, 15f64.to_radians()), None);
        let s2 = e.step(46.0, s.needed, 15f64.to_radians()).unwrap();
        assert!(s2.raised_to.unwrap() > s.needed && s2.raised_to.unwrap() <= 2.0);
        // At DH_U_MAX it only tells.
        let mut e = Envelope::new(cfg(true));
        e.start(0.0);
        let s = e.step(25.0, 2.0, 15f64.to_radians()).unwrap();
        assert_eq!(s.raised_to, None);
        e.stop();
        assert_eq!(e.raised(), None);
        assert_eq!(e.step(60.0, 2.0, 15f64.to_radians()), None, "disengaged");
    }
}
