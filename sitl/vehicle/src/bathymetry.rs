//! The seafloor under the simulated vehicle: a depth profile along one track direction (flat,
//! a slope, a step or ripples), as a scenario's `[bathymetry]` table describes it. Owns the
//! profile and its validation; knows nothing of sensors, files or time. The rangefinder
//! (`sensors.rs`) and the world (`vehicle/world.rs`) ask it for the depth under a position.
//!
//! "Along track" is s = north·cos ψ + east·sin ψ for the profile's heading ψ (0 = north): the
//! seafloor changes along s only, so it is the same everywhere across the track.

use std::f64::consts::TAU;

/// What the seafloor does along track.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Profile {
    /// The same depth everywhere.
    Flat,
    /// `depth_m` up to `at_m` along track, then `slope` metres of depth per metre of track
    /// (negative: the bottom rises — shoaling) up to `end_m` (`None`: for ever), flat after
    /// it. Never clamped: a steep or long slope can reach the surface or beyond.
    Slope {
        at_m: f64,
        slope: f64,
        end_m: Option<f64>,
    },
    /// `depth_m` before `at_m` along track, `depth_m − step_m` from it on (positive `step_m`:
    /// the bottom gets shallower).
    Step { at_m: f64, step_m: f64 },
    /// `depth_m + amplitude_m · sin(2π s / wavelength_m)`.
    Ripple { amplitude_m: f64, wavelength_m: f64 },
}

/// A seafloor profile (depths in metres, positive down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bathymetry {
    /// Depth of the seafloor where the profile starts (m, > 0).
    pub depth_m: f64,
    /// Direction of the track (rad from north, clockwise).
    pub heading_rad: f64,
    pub profile: Profile,
}

/// Why a seafloor profile is unusable: the key and the rule it broke.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{key}: {rule}")]
pub struct BathymetryError {
    pub key: &'static str,
    pub rule: String,
}

impl Bathymetry {
    /// A flat seafloor at `depth_m`.
    pub fn flat(depth_m: f64) -> Self {
        Self {
            depth_m,
            heading_rad: 0.0,
            profile: Profile::Flat,
        }
    }

    /// The same profile along another track direction (degrees from north).
    pub fn with_heading_deg(mut self, heading_deg: f64) -> Self {
        self.heading_rad = heading_deg.to_radians();
        self
    }

    /// Check every value: finite, `depth_m` > 0, a ripple's wavelength > 0.
    pub fn validate(&self) -> Result<(), BathymetryError> {
        let fail = |key, rule: &str| {
            Err(BathymetryError {
                key,
                rule: rule.to_string(),
            })
        };
        if !(self.depth_m.is_finite() && self.depth_m > 0.0) {
            return fail("depth_m", "must be a positive number of metres");
        }
        if !self.heading_rad.is_finite() {
            return fail("heading_deg", "must be a finite number of degrees");
        }
        match self.profile {
            Profile::Flat => Ok(()),
            Profile::Slope { at_m, slope, end_m } => {
                if !at_m.is_finite() {
                    fail("at_m", "must be a finite number of metres")
                } else if !slope.is_finite() {
                    fail("slope", "must be a finite number (metres per metre)")
                } else if end_m.is_some_and(|e| !(e.is_finite() && e >= at_m)) {
                    fail("end_m", "must be a finite number of metres, at least at_m")
                } else {
                    Ok(())
                }
            }
            Profile::Step { at_m, step_m } => {
                if !at_m.is_finite() {
                    fail("at_m", "must be a finite number of metres")
                } else if !step_m.is_finite() {
                    fail("step_m", "must be a finite number of metres")
                } else {
                    Ok(())
                }
            }
            Profile::Ripple {
                amplitude_m,
                wavelength_m,
            } => {
                if !amplitude_m.is_finite() {
                    fail("amplitude_m", "must be a finite number of metres")
                } else if !(wavelength_m.is_finite() && wavelength_m > 0.0) {
                    fail("wavelength_m", "must be a positive number of metres")
                } else {
                    Ok(())
                }
            }
        }
    }

    /// Distance along track (m) of a point `north_m`, `east_m` from the origin.
    pub fn along_track(&self, north_m: f64, east_m: f64) -> f64 {
        north_m * self.heading_rad.cos() + east_m * self.heading_rad.sin()
    }

    /// Depth of the seafloor (m, positive down) under `north_m`, `east_m`.
    pub fn depth_at(&self, north_m: f64, east_m: f64) -> f64 {
        let s = self.along_track(north_m, east_m);
        match self.profile {
            Profile::Flat => self.depth_m,
            Profile::Slope { at_m, slope, end_m } => {
                let s = end_m.map_or(s, |end| s.min(end));
                self.depth_m + slope * (s - at_m).max(0.0)
            }
            Profile::Step { at_m, step_m } => {
                if s >= at_m {
                    self.depth_m - step_m
                } else {
                    self.depth_m
                }
            }
            Profile::Ripple {
                amplitude_m,
                wavelength_m,
            } => self.depth_m + amplitude_m * (TAU * s / wavelength_m).sin(),
        }
    }
}
