//! Scenario files (`sitl/scenarios/*.toml`): one file = one experiment — the vehicle (plant
//! model and overrides, actuators, initial state, environment, sensors) and the controller
//! (daemon parameter files and overrides, control rate, depth reference), plus duration,
//! scoring window and seed. Owns the file format, its defaults and its validation; builds
//! nothing that runs (the offline sim and the MAVLink SITL build their plant and sensors
//! from a [`VehicleSetup`]). Reads only the scenario file and the files it names.
//!
//! The parts are separate: [`VehicleSetup`] (what the simulated vehicle is and what the world
//! does to it — all a MAVLink SITL needs, see [`VehicleSetup::load`]) and [`ControlSetup`]
//! (the daemon's parameters and the reference the offline sim flies).
//!
//! The format, every key with its default, is documented in `docs/scenarios.md` (keep the two
//! together: a key added here gets its line there). Strict: an unknown key, a value of the
//! wrong type, a coefficient the model does not have, a daemon parameter that does not exist
//! or is out of range, or a key that does not apply to the reference kind is an error
//! `file:line: …` naming the key — never silently ignored.
//!
//! Estimator calibration: unless `[set]` names them, DH_SURF_PRESS is set to the sensor's
//! `surface_hpa` (so a run that starts at depth does not calibrate the surface there) and
//! DH_SPEC_GRAV to the model's water (ρ g / 9800 Pa/m), after the parameter files.

use crate::bathymetry::Bathymetry;
use crate::plant::{
    Environment, InitialState, Model, ModelError, Origin, Plant, PlantConfig, PlantError,
};
use crate::sensors::{SensorConfig, SensorError, Sensors};
use depthhold::control::Target;
use depthhold::params::file::FileError;
use depthhold::params::key;
use depthhold::params::{ParamError, ParamStore};
use std::fmt;
use std::path::{Path, PathBuf};

mod build;
mod repr;

use build::Ctx;

/// The paper's pitch disturbance `offset − uniform·rand()` (N m), drawn every control tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PitchDisturbance {
    pub offset_nm: f64,
    pub uniform_nm: f64,
}

/// Sample rates of the sensors (Hz); `None` = every control tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorRates {
    pub pressure_hz: Option<f64>,
    pub attitude_hz: Option<f64>,
    pub dvl_hz: Option<f64>,
}

/// The simulated vehicle and its world: everything a MAVLink SITL needs from a scenario.
#[derive(Debug, Clone)]
pub struct VehicleSetup {
    /// The plant model with `[plant.set]` and `[plant.scale]` applied.
    pub model: Model,
    /// Physics rate, actuators, roll torque; `seed` is the scenario seed.
    pub plant: PlantConfig,
    pub initial: InitialState,
    /// Constant conditions: buoyancy offset, current, white-noise moment levels.
    pub environment: Environment,
    /// The paper's random pitch moment, if any (added to `environment` each control tick).
    pub pitch_disturbance: Option<PitchDisturbance>,
    /// Sensor noise, delays, dropouts; `seed` is the scenario seed; the DVL reports NED.
    pub sensors: SensorConfig,
    pub sensor_rates: SensorRates,
    /// Whether a DVL velocity is fed to the daemon's estimator.
    pub dvl: bool,
    /// The scenario seed (plant, sensors and disturbance draw from their own streams of it).
    pub seed: u64,
    /// `[[faults]]`: SITL parameters (`SIM_*`) to set at vehicle times, in time order.
    pub faults: Vec<TimedSet>,
    /// `[bathymetry]`: the seafloor; `None` for none. The rangefinder, if fitted, is
    /// `sensors.rangefinder`.
    pub bathymetry: Option<Bathymetry>,
}

/// A SITL parameter set at a vehicle time (a scenario's `[[faults]]` entry).
#[derive(Debug, Clone, PartialEq)]
pub struct TimedSet {
    pub at_s: f64,
    pub name: String,
    pub value: f64,
    /// Where the file says so.
    pub at: Origin,
}

impl VehicleSetup {
    /// Read only the vehicle parts of a scenario file (the daemon parameter files it names are
    /// not read; the whole file is still checked for syntax and unknown keys).
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = read(path)?;
        let ctx = Ctx::new(path, &text);
        let repr = ctx.parse_repr()?;
        ctx.vehicle(&repr)
    }

    /// The same setup with another seed.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.set_seed(seed);
        self
    }

    pub fn set_seed(&mut self, seed: u64) {
        self.seed = seed;
        self.plant.seed = seed;
        self.sensors.seed = seed;
    }

    /// A plant in its initial state.
    pub fn build_plant(&self) -> Result<Plant, PlantError> {
        Plant::new(self.model.clone(), self.plant, self.initial)
    }

    /// The sensors, the rangefinder (if fitted) over the scenario's seafloor.
    pub fn build_sensors(&self) -> Result<Sensors, SensorError> {
        Ok(Sensors::new(self.sensors.clone())?.with_bathymetry(self.bathymetry))
    }

    /// Depth of the seafloor (m) under `state`, `None` without a seafloor.
    pub fn seafloor_depth(&self, state: &crate::plant::PlantState) -> Option<f64> {
        let p = state.position_ned;
        self.bathymetry.map(|b| b.depth_at(p.x, p.y))
    }

    /// Height of `state` above the seafloor (m): seafloor depth − vehicle depth.
    pub fn altitude(&self, state: &crate::plant::PlantState) -> Option<f64> {
        self.seafloor_depth(state).map(|d| d - state.depth())
    }

    /// The seeded generator of the pitch disturbance, if the scenario has one.
    pub fn build_disturbance(&self) -> Option<crate::plant::Disturbance> {
        self.pitch_disturbance
            .map(|d| crate::plant::Disturbance::new(d.offset_nm, d.uniform_nm, self.seed))
    }
}

/// The depth reference a scenario flies.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceSpec {
    pub target: Target,
    /// The target's own signal without limits (`ReferenceGenerator::set_raw`).
    pub raw: bool,
}

/// The controller side: the daemon's parameters, the control rate and the reference.
#[derive(Debug, Clone)]
pub struct ControlSetup {
    /// Defaults, then the parameter files in order, then the estimator calibration, then `[set]`.
    pub params: ParamStore,
    pub param_files: Vec<PathBuf>,
    /// `None`: DH_RATE_HZ.
    pub control_rate_hz: Option<f64>,
    /// `None`: the daemon's own set-point (DH_DEPTH, DH_TRAJ*).
    pub reference: Option<ReferenceSpec>,
}

impl ControlSetup {
    /// The control rate in force (Hz).
    pub fn rate_hz(&self) -> f64 {
        self.control_rate_hz
            .unwrap_or_else(|| f64::from(self.params.get(key::DH_RATE_HZ)))
    }

    /// The reference in force: the scenario's, or the one the parameters define.
    pub fn reference(&self) -> ReferenceSpec {
        self.reference.clone().unwrap_or_else(|| ReferenceSpec {
            target: Target::from_params(&self.params),
            raw: false,
        })
    }
}

/// One experiment.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub name: String,
    pub description: String,
    /// The file it was read from.
    pub path: PathBuf,
    pub duration_s: f64,
    pub score_from_s: f64,
    pub vehicle: VehicleSetup,
    pub control: ControlSetup,
}

impl Scenario {
    /// Read and check a scenario file and the parameter files it names.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = read(path)?;
        Self::parse(&text, path)
    }

    /// Parse scenario text; `path` names it in errors and anchors its relative paths.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ScenarioError> {
        let ctx = Ctx::new(path, text);
        let repr = ctx.parse_repr()?;
        let vehicle = ctx.vehicle(&repr)?;
        let control = ctx.control(&repr, &vehicle)?;
        let duration_s = ctx.positive("duration_s", &repr.duration_s)?;
        let score_from_s = match &repr.score_from_s {
            Some(s) => {
                let v = *s.get_ref();
                if !(v.is_finite() && v >= 0.0 && v < duration_s) {
                    return Err(ctx.value(
                        s.span(),
                        "score_from_s",
                        format!("{v} must be at least 0 and less than duration_s ({duration_s})"),
                    ));
                }
                v
            }
            None => 0.0,
        };
        let name = match &repr.name {
            Some(n) => {
                let v = n.get_ref().trim();
                if v.is_empty() || v.contains(['/', '\\']) {
                    return Err(ctx.value(
                        n.span(),
                        "name",
                        "must be a non-empty file-name-safe string (it names the output files)"
                            .into(),
                    ));
                }
                v.to_string()
            }
            None => path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "scenario".into()),
        };
        Ok(Self {
            name,
            description: repr.description.clone().unwrap_or_default(),
            path: path.to_path_buf(),
            duration_s,
            score_from_s,
            vehicle,
            control,
        })
    }

    pub fn seed(&self) -> u64 {
        self.vehicle.seed
    }

    pub fn set_seed(&mut self, seed: u64) {
        self.vehicle.set_seed(seed);
    }
}

/// Why a scenario could not be loaded. Displays as `file:line: key: reason` where known.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("cannot read scenario {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{at}{message}")]
    Syntax { at: Origin, message: String },
    #[error("{at}{key}: {rule}")]
    Value {
        at: Origin,
        key: String,
        rule: String,
    },
    #[error("{at}parameter {source}")]
    Param { at: Origin, source: ParamError },
    #[error("{at}parameter file: {source}")]
    ParamFile { at: Origin, source: FileError },
    #[error("{0}")]
    Model(#[from] ModelError),
}

fn read(path: &Path) -> Result<String, ScenarioError> {
    depthhold::params::file::read_text(path).map_err(|source| ScenarioError::Io {
        path: path.to_path_buf(),
        source,
    })
}

impl fmt::Display for ReferenceSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.target {
            Target::Hold { depth } => write!(f, "hold {depth} m")?,
            Target::Sine {
                mean,
                amplitude,
                omega,
            } => write!(f, "{mean} + {amplitude} sin({omega} t) m")?,
            Target::Ramp { from, to, rate } => write!(f, "ramp {from} -> {to} m at {rate} m/s")?,
            Target::Waypoints(p) => write!(f, "{} waypoints", p.len())?,
        }
        if self.raw {
            f.write_str(" (raw)")?;
        }
        Ok(())
    }
}
