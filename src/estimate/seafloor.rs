//! The seafloor under the vehicle, from a downward rangefinder (DISTANCE_SENSOR
//! MAV_SENSOR_ROTATION_PITCH_270, a DVL's altitude): each reading becomes a seafloor depth,
//! depth + range cos θ cos φ (the beam along the body's z axis over a locally flat bottom),
//! and a low-pass of those (DH_ALT_TAU) is the estimate the altitude hold flies by.
//!
//! Readings off the estimate by more than DH_ALT_GATE are judged by the side they err on.
//! One that puts the bottom *shallower* is believed as soon as a second one in a row agrees
//! ([`SHALLOW_READINGS`]): a single spike is ignored, a real rise of the bottom is taken
//! within two readings, and erring that way only pulls the vehicle up. One that puts it
//! deeper — a multipath echo, a run of glitches, the edge of a drop-off — is held back until
//! such readings have persisted DH_ALT_CONFIRM: a run of long readings shorter than that
//! never moves the estimate down, so it cannot drive the vehicle into the bottom. The newest readings themselves are kept for the minimum-altitude
//! floor ([`Seafloor::closest_recent`]), which does not wait for the filter.
//! Pure: vehicle time and the vehicle's depth and attitude are passed in.

use crate::control::altitude::SeafloorView;
use crate::params::key;

/// Readings in a row that must say the vehicle is below the floor before it pulls up.
pub const FLOOR_READINGS: usize = 2;
/// Readings in a row beyond the gate on the shallow side before the bottom is believed
/// to have risen.
pub const SHALLOW_READINGS: usize = 2;
/// Below this cos θ cos φ the beam is too far from the vertical to give a seafloor depth.
pub const MIN_COS: f64 = 0.5;
/// After this long without a reading (s) the estimate is no evidence of the bottom now: the
/// next reading starts it afresh (a sonar silent while the vehicle drifted, disarmed).
pub const STALE_S: f64 = 5.0;

/// DH_ALT_TAU, DH_ALT_GATE, DH_ALT_CONFIRM.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeafloorConfig {
    /// Time constant of the low-pass (s); 0 = each accepted reading is the estimate.
    pub tau: f64,
    /// Deeper than the estimate by more than this (m): an outlier until confirmed.
    pub gate: f64,
    /// How long deeper readings must persist to be believed (s).
    pub confirm: f64,
}

impl SeafloorConfig {
    pub fn from_params(p: &crate::params::ParamStore) -> Self {
        Self {
            tau: f64::from(p.get(key::DH_ALT_TAU)),
            gate: f64::from(p.get(key::DH_ALT_GATE)),
            confirm: f64::from(p.get(key::DH_ALT_CONFIRM)),
        }
    }
}

/// What became of a reading.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RangeOutcome {
    /// Moved the estimate.
    Accepted,
    /// Deeper than the gate allows, not yet confirmed.
    Held,
    /// Not a reading: not finite, not positive, the beam too tilted, time going back, or no
    /// depth yet.
    Ignored,
}

/// The estimator's state.
#[derive(Debug, Clone, PartialEq)]
pub struct Seafloor {
    cfg: SeafloorConfig,
    /// The estimate (m, positive down) and the time of the last reading that moved it.
    estimate: Option<(f64, f64)>,
    /// Since when readings have been deeper than the gate, without a break.
    deep_since: Option<f64>,
    /// Readings in a row shallower than the gate.
    shallow_run: usize,
    /// The newest readings: (time, seafloor depth, altitude along the vertical).
    recent: [Option<(f64, f64, f64)>; FLOOR_READINGS],
}

impl Seafloor {
    pub fn new(cfg: SeafloorConfig) -> Self {
        Self {
            cfg,
            estimate: None,
            deep_since: None,
            shallow_run: 0,
            recent: [None; FLOOR_READINGS],
        }
    }

    pub fn set_config(&mut self, cfg: SeafloorConfig) {
        self.cfg = cfg;
    }

    /// Forget everything (a reading from before is no evidence of the bottom now).
    pub fn reset(&mut self) {
        *self = Self::new(self.cfg);
    }

    /// A range (m, along the beam) at vehicle time `t`, the vehicle at depth `z` with pitch
    /// and roll (rad).
    pub fn on_range(&mut self, t: f64, range: f64, z: f64, pitch: f64, roll: f64) -> RangeOutcome {
        let c = pitch.cos() * roll.cos();
        if ![t, range, z, c].iter().all(|v| v.is_finite()) || range <= 0.0 || c < MIN_COS {
            return RangeOutcome::Ignored;
        }
        if self.recent[0].is_some_and(|(t0, _, _)| t < t0) {
            return RangeOutcome::Ignored;
        }
        if self.recent[0].is_some_and(|(t0, _, _)| t - t0 > STALE_S) {
            self.reset();
        }
        let altitude = range * c;
        let floor = z + altitude;
        self.recent.rotate_right(1);
        self.recent[0] = Some((t, floor, altitude));
        let Some((estimate, t_last)) = self.estimate else {
            self.estimate = Some((floor, t));
            return RangeOutcome::Accepted;
        };
        let off = floor - estimate;
        if off > self.cfg.gate {
            self.shallow_run = 0;
            let since = *self.deep_since.get_or_insert(t);
            if t - since < self.cfg.confirm {
                return RangeOutcome::Held;
            }
        } else if off < -self.cfg.gate {
            self.deep_since = None;
            self.shallow_run += 1;
            if self.shallow_run < SHALLOW_READINGS {
                return RangeOutcome::Held;
            }
        } else {
            self.deep_since = None;
            self.shallow_run = 0;
        }
        let a = if self.cfg.tau > 0.0 {
            1.0 - (-(t - t_last).max(0.0) / self.cfg.tau).exp()
        } else {
            1.0
        };
        self.estimate = Some((estimate + a * (floor - estimate), t));
        RangeOutcome::Accepted
    }

    /// The estimated seafloor depth (m) and the time of the last reading that moved it.
    pub fn estimate(&self) -> Option<(f64, f64)> {
        self.estimate
    }

    /// The time of the newest reading, accepted or held.
    pub fn last_reading(&self) -> Option<f64> {
        self.recent[0].map(|(t, _, _)| t)
    }

    /// The shallowest seafloor depth of the newest [`FLOOR_READINGS`] readings when each of
    /// them is no older than `max_age` at `now` and says the altitude is below `alt_min`.
    pub fn closest_recent(&self, now: f64, max_age: f64, alt_min: f64) -> Option<f64> {
        let mut closest = f64::INFINITY;
        for r in &self.recent {
            let (t, floor, altitude) = (*r)?;
            if now - t > max_age || altitude >= alt_min {
                return None;
            }
            closest = closest.min(floor);
        }
        Some(closest)
    }
}

impl SeafloorView for Seafloor {
    fn estimate(&self) -> Option<(f64, f64)> {
        Self::estimate(self)
    }
    fn last_reading(&self) -> Option<f64> {
        Self::last_reading(self)
    }
    fn closest_recent(&self, now: f64, max_age: f64, alt_min: f64) -> Option<f64> {
        Self::closest_recent(self, now, max_age, alt_min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn floor() -> Seafloor {
        Seafloor::new(SeafloorConfig {
            tau: 0.0,
            gate: 1.0,
            confirm: 3.0,
        })
    }

    #[test]
    fn a_reading_is_a_seafloor_depth_along_the_vertical() {
        let mut s = floor();
        let pitch = 20f64.to_radians();
        assert_eq!(
            s.on_range(0.0, 5.0, 10.0, pitch, 0.0),
            RangeOutcome::Accepted
        );
        let (z, _) = s.estimate().unwrap();
        assert!((z - (10.0 + 5.0 * pitch.cos())).abs() < 1e-12, "{z}");
    }

    #[test]
    fn a_run_of_long_readings_shorter_than_confirm_never_moves_the_estimate_down() {
        let mut s = floor();
        s.on_range(0.0, 5.0, 10.0, 0.0, 0.0);
        for k in 1..29 {
            let t = f64::from(k) * 0.1;
            assert_eq!(s.on_range(t, 25.0, 10.0, 0.0, 0.0), RangeOutcome::Held);
        }
        assert_eq!(s.estimate().unwrap().0, 15.0);
        // A good reading ends the run; a new run starts its own clock.
        assert_eq!(s.on_range(3.0, 5.0, 10.0, 0.0, 0.0), RangeOutcome::Accepted);
        assert_eq!(s.on_range(3.1, 25.0, 10.0, 0.0, 0.0), RangeOutcome::Held);
        // Persisting past DH_ALT_CONFIRM, it is the bottom (a drop-off).
        for k in 32..=61 {
            s.on_range(f64::from(k) * 0.1, 25.0, 10.0, 0.0, 0.0);
        }
        assert_eq!(s.estimate().unwrap().0, 35.0);
    }

    #[test]
    fn a_shallower_bottom_is_believed_at_the_second_reading_and_so_is_the_floor() {
        let mut s = floor();
        s.on_range(0.0, 5.0, 10.0, 0.0, 0.0);
        // One short spike: ignored.
        assert_eq!(s.on_range(0.1, 1.0, 10.0, 0.0, 0.0), RangeOutcome::Held);
        assert_eq!(s.closest_recent(0.1, 0.5, 1.5), None, "one reading");
        assert_eq!(s.on_range(0.2, 5.0, 10.0, 0.0, 0.0), RangeOutcome::Accepted);
        assert_eq!(s.estimate().unwrap().0, 15.0);
        // Two: the bottom rose.
        s.on_range(0.3, 1.0, 10.0, 0.0, 0.0);
        assert_eq!(s.on_range(0.4, 1.2, 10.0, 0.0, 0.0), RangeOutcome::Accepted);
        assert_eq!(s.estimate().unwrap().0, 11.2);
        assert_eq!(s.closest_recent(0.4, 0.5, 1.5), Some(11.0));
        assert_eq!(s.closest_recent(1.5, 0.5, 1.5), None, "too old");
    }

    #[test]
    fn nonsense_is_ignored_and_changes_nothing() {
        let mut s = floor();
        s.on_range(1.0, 5.0, 10.0, 0.0, 0.0);
        let before = s.clone();
        for (t, r, z, p) in [
            (2.0, f64::NAN, 10.0, 0.0),
            (2.0, -1.0, 10.0, 0.0),
            (2.0, 0.0, 10.0, 0.0),
            (2.0, 5.0, f64::INFINITY, 0.0),
            (2.0, 5.0, 10.0, 1.2),
            (0.5, 5.0, 10.0, 0.0),
        ] {
            assert_eq!(s.on_range(t, r, z, p, 0.0), RangeOutcome::Ignored);
        }
        assert_eq!(s, before);
    }

    #[test]
    fn after_a_silence_the_next_reading_starts_the_estimate_afresh() {
        let mut s = floor();
        s.on_range(0.0, 5.0, 10.0, 0.0, 0.0);
        // Six seconds without a reading, the vehicle 10 m shallower over a deeper bottom:
        // not an outlier to be held for DH_ALT_CONFIRM, the bottom now.
        assert_eq!(s.on_range(6.0, 20.0, 0.0, 0.0, 0.0), RangeOutcome::Accepted);
        assert_eq!(s.estimate().unwrap().0, 20.0);
    }

    #[test]
    fn the_low_pass_follows_with_its_time_constant() {
        let mut s = Seafloor::new(SeafloorConfig {
            tau: 1.0,
            gate: 1.0,
            confirm: 3.0,
        });
        s.on_range(0.0, 5.0, 10.0, 0.0, 0.0);
        s.on_range(1.0, 4.0, 10.0, 0.0, 0.0);
        let (z, _) = s.estimate().unwrap();
        assert!((z - (15.0 - (1.0 - (-1f64).exp()))).abs() < 1e-12, "{z}");
    }
}

#[cfg(test)]
mod altitude_tests {
    //! The altitude laws of `control::altitude` on this estimator.
    use super::{Seafloor, SeafloorConfig};
    use crate::control::altitude::{AltitudeConfig, AltitudeGoal, floor, goal, range_lost};

    const CFG: AltitudeConfig = AltitudeConfig {
        alt: 5.0,
        alt_min: 1.5,
        timeout: 0.5,
    };

    fn seafloor() -> Seafloor {
        Seafloor::new(SeafloorConfig {
            tau: 0.0,
            gate: 1.0,
            confirm: 3.0,
        })
    }

    #[test]
    fn tracks_the_seafloor_minus_the_altitude_then_is_lost() {
        let mut s = seafloor();
        assert_eq!(goal(&CFG, &s, 0.0), AltitudeGoal::Lost);
        assert!(range_lost(&CFG, &s, 0.0));
        s.on_range(1.0, 8.0, 12.0, 0.0, 0.0);
        assert_eq!(goal(&CFG, &s, 1.2), AltitudeGoal::Track { depth: 15.0 });
        assert!(!range_lost(&CFG, &s, 1.5));
        assert_eq!(goal(&CFG, &s, 1.6), AltitudeGoal::Lost);
        assert!(range_lost(&CFG, &s, 1.6));
    }

    #[test]
    fn depth_holds_floor_is_dh_alt_min_over_a_fresh_seafloor() {
        let mut s = seafloor();
        assert_eq!(floor(&CFG, &s, 0.0), None, "no range: no floor");
        s.on_range(0.0, 5.0, 10.0, 0.0, 0.0);
        assert_eq!(floor(&CFG, &s, 0.2), Some(13.5));
        s.on_range(0.1, 1.0, 14.0, 0.0, 0.0);
        s.on_range(0.2, 1.2, 14.0, 0.0, 0.0);
        assert_eq!(
            floor(&CFG, &s, 0.3),
            Some(13.5),
            "the closer of estimate and readings"
        );
        assert_eq!(floor(&CFG, &s, 1.0), None, "the range lost");
        let off = AltitudeConfig {
            alt_min: 0.0,
            ..CFG
        };
        s.on_range(1.1, 5.0, 10.0, 0.0, 0.0);
        assert_eq!(floor(&off, &s, 1.2), None, "DH_ALT_MIN 0");
    }

    #[test]
    fn below_the_floor_it_pulls_up_over_the_estimate() {
        let mut s = seafloor();
        s.on_range(0.0, 5.0, 10.0, 0.0, 0.0);
        s.on_range(0.1, 1.0, 14.0, 0.0, 0.0);
        s.on_range(0.2, 1.2, 14.0, 0.0, 0.0);
        assert_eq!(goal(&CFG, &s, 0.2), AltitudeGoal::PullUp { depth: 13.5 });
    }

    #[test]
    fn no_goal_above_the_surface() {
        let mut s = seafloor();
        s.on_range(0.0, 3.0, 0.5, 0.0, 0.0);
        assert_eq!(goal(&CFG, &s, 0.0), AltitudeGoal::Track { depth: 0.0 });
    }
}
