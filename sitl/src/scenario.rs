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
//! Strict: an unknown key, a value of the wrong type, a coefficient the model does not have,
//! a daemon parameter that does not exist or is out of range, or a key that does not apply to
//! the reference kind is an error `file:line: …` naming the key — never silently ignored.
//!
//! ```toml
//! name = "li-lee-traj2"          # default: the file name without .toml
//! description = "…"              # free text, optional
//! duration_s = 150.0             # required, > 0
//! score_from_s = 30.0            # metrics window start; default 0
//! seed = 1                       # plant, sensor and disturbance noise; default 0
//! control_rate_hz = 50.0         # default: DH_RATE_HZ of the daemon parameters
//! params = ["../../params/paper.parm"]   # daemon .parm files, relative to this file, in order
//! [set]                          # daemon parameter overrides, applied last
//! DH_K3 = 120.0
//! [plant]
//! model = "remus100"             # a built-in model (sitl/models/<name>.toml) or a path to a
//!                                # model file relative to this file; default remus100
//! buoyancy_n = 0.0               # B − W (N); default 0 (neutral)
//! initial = { depth_m = 10.0, u_mps = 1.54, pitch_deg = 0.0 }
//!     # also w_mps, q_dps, roll_deg, heading_deg, thrust_n (all default 0); depth_m defaults
//!     # to the floating depth. `initial` omitted: at rest, level, at the surface.
//! fin_max_deg = 15.0             # stern plane and rudder travel; default 15
//! fin_rate_dps = 60.0            # fin slew limit, 0 = none; default 60
//! fin_lag_s = 0.1                # fin first-order lag, 0 = instant; default 0.1
//! thrust_max_n = 12.0            # propeller limit (ahead only); default 12
//! physics_rate_hz = 50.0         # largest RK4 step 1/rate; default 50
//! roll_torque = "propeller"      # "propeller" | "constant" | "off"; default "propeller"
//! [plant.set]                    # absolute coefficient overrides (names as in the model file)
//! [plant.scale]                  # multiplicative coefficient overrides (applied after set)
//! [disturbance]
//! pitch_moment = { offset_nm = 3.0, uniform_nm = 4.0 }  # d = offset − uniform·rand(), a new
//!                                # draw every control tick (Li & Lee: Δ = 3 − 4 rand); default none
//! current_ned_mps = [0.0, 0.0, 0.0]      # constant current; default none
//! moment_noise_std_nm = [0.0, 0.0, 0.0]  # white-noise moments K, M, N; default none
//! [sensors]                      # defaults: sensors::SensorConfig::default()
//! depth_noise_m = 0.02           # pressure noise as metres of water; default 0.02
//! depth_resolution_m = 0.002     # default 0.002
//! surface_hpa = 1013.25          # air pressure at the surface; default 1013.25
//! attitude_noise_deg = 0.1       # default 0.1
//! gyro_noise_dps = 0.286         # default 0.005 rad/s
//! dvl_noise_mps = 0.01           # default 0.01
//! dvl = true                     # a DVL feeds the estimator its speed; default true
//! pressure_delay_s = 0.06        # age of a reading; default 0.06 (ArduSub's barometer), also
//!                                # attitude_delay_s (attitude and gyro), dvl_delay_s (default 0)
//! pressure_dropout = 0.0         # probability a sample is lost; also attitude_, dvl_dropout
//! outages_s = [[20.0, 21.0]]     # every sensor silent in these windows (not with *_dropout)
//! pressure_rate_hz = 10.0        # sample rates; default: every control tick (also attitude_,
//!                                # dvl_rate_hz)
//! [reference]                    # omitted: the daemon's own DH_DEPTH / DH_TRAJ* set-point
//! kind = "sine"                  # "hold" | "sine" | "ramp" | "waypoints"
//! raw = false                    # true: the target's own signal, no limits (the paper)
//! depth_m = 10.0                 # hold: the set-point; sine: the mean
//! amplitude_m = 5.0              # sine
//! omega_rad_s = 0.1              # sine
//! # ramp: from_m, to_m, rate_mps      waypoints: points = [[t_s, depth_m], ...]
//! ```
//!
//! Estimator calibration: unless `[set]` names them, DH_SURF_PRESS is set to the sensor's
//! `surface_hpa` (so a run that starts at depth does not calibrate the surface there) and
//! DH_SPEC_GRAV to the model's water (ρ g / 9800 Pa/m), after the parameter files.

use crate::plant::{
    ActuatorLimits, Environment, InitialState, Model, ModelError, Origin, Plant, PlantConfig,
    PlantError, RollTorque,
};
use crate::sensors::{Dropout, DvlFrame, SensorConfig, SensorError, Sensors, Timing};
use depthhold::control::Target;
use depthhold::params::file::{self as parm_file, FileError};
use depthhold::params::{ParamError, ParamStore};
use nalgebra::Vector3;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};
use toml::Spanned;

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

    pub fn build_sensors(&self) -> Result<Sensors, SensorError> {
        Sensors::new(self.sensors.clone())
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
            .unwrap_or_else(|| f64::from(self.params.get("DH_RATE_HZ")))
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
    std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
        path: path.to_path_buf(),
        source,
    })
}

// --- the file's shape -------------------------------------------------------------------

type Overrides = BTreeMap<Spanned<String>, Spanned<toml::Value>>;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileRepr {
    name: Option<Spanned<String>>,
    description: Option<String>,
    duration_s: Spanned<f64>,
    score_from_s: Option<Spanned<f64>>,
    seed: Option<Spanned<i64>>,
    control_rate_hz: Option<Spanned<f64>>,
    #[serde(default)]
    params: Vec<Spanned<String>>,
    #[serde(default)]
    set: Overrides,
    #[serde(default)]
    plant: PlantRepr,
    #[serde(default)]
    disturbance: DisturbanceRepr,
    #[serde(default)]
    sensors: SensorsRepr,
    reference: Option<Spanned<ReferenceRepr>>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct PlantRepr {
    model: Option<Spanned<String>>,
    buoyancy_n: Option<Spanned<f64>>,
    initial: Option<Spanned<InitialRepr>>,
    fin_max_deg: Option<Spanned<f64>>,
    fin_rate_dps: Option<Spanned<f64>>,
    fin_lag_s: Option<Spanned<f64>>,
    thrust_max_n: Option<Spanned<f64>>,
    physics_rate_hz: Option<Spanned<f64>>,
    roll_torque: Option<Spanned<String>>,
    #[serde(default)]
    set: Overrides,
    #[serde(default)]
    scale: Overrides,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct InitialRepr {
    depth_m: Option<f64>,
    #[serde(default)]
    u_mps: f64,
    #[serde(default)]
    w_mps: f64,
    #[serde(default)]
    q_dps: f64,
    #[serde(default)]
    pitch_deg: f64,
    #[serde(default)]
    roll_deg: f64,
    #[serde(default)]
    heading_deg: f64,
    #[serde(default)]
    thrust_n: f64,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct DisturbanceRepr {
    pitch_moment: Option<Spanned<PitchMomentRepr>>,
    current_ned_mps: Option<Spanned<[f64; 3]>>,
    moment_noise_std_nm: Option<Spanned<[f64; 3]>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PitchMomentRepr {
    #[serde(default)]
    offset_nm: f64,
    #[serde(default)]
    uniform_nm: f64,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct SensorsRepr {
    depth_noise_m: Option<f64>,
    depth_resolution_m: Option<f64>,
    surface_hpa: Option<f64>,
    attitude_noise_deg: Option<f64>,
    gyro_noise_dps: Option<f64>,
    dvl_noise_mps: Option<f64>,
    dvl: Option<bool>,
    pressure_delay_s: Option<f64>,
    attitude_delay_s: Option<f64>,
    dvl_delay_s: Option<f64>,
    pressure_dropout: Option<f64>,
    attitude_dropout: Option<f64>,
    dvl_dropout: Option<f64>,
    outages_s: Option<Vec<[f64; 2]>>,
    pressure_rate_hz: Option<f64>,
    attitude_rate_hz: Option<f64>,
    dvl_rate_hz: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ReferenceRepr {
    kind: Spanned<String>,
    #[serde(default)]
    raw: bool,
    depth_m: Option<Spanned<f64>>,
    amplitude_m: Option<Spanned<f64>>,
    omega_rad_s: Option<Spanned<f64>>,
    from_m: Option<Spanned<f64>>,
    to_m: Option<Spanned<f64>>,
    rate_mps: Option<Spanned<f64>>,
    points: Option<Spanned<Vec<[f64; 2]>>>,
}

// --- building ---------------------------------------------------------------------------

/// The file being read: its path and text, for `file:line` in errors.
struct Ctx<'a> {
    path: &'a Path,
    text: &'a str,
}

/// 1-based line of byte offset `offset` in `text`.
fn line_of(text: &str, offset: usize) -> usize {
    let end = offset.min(text.len());
    1 + text.as_bytes()[..end]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}

impl<'a> Ctx<'a> {
    fn new(path: &'a Path, text: &'a str) -> Self {
        Self { path, text }
    }

    fn at(&self, span: Option<Range<usize>>) -> Origin {
        Origin {
            file: self.path.display().to_string(),
            line: span.map(|s| line_of(self.text, s.start)),
        }
    }

    fn value(&self, span: Range<usize>, key: &str, rule: String) -> ScenarioError {
        ScenarioError::Value {
            at: self.at(Some(span)),
            key: key.to_string(),
            rule,
        }
    }

    /// The line of the header `[section]`, for errors about a whole section.
    fn section(&self, header: &str) -> Origin {
        let span = self.text.find(header).map(|s| s..s + header.len());
        self.at(span)
    }

    fn parse_repr(&self) -> Result<FileRepr, ScenarioError> {
        toml::from_str(self.text).map_err(|e| {
            let message = e.message().trim().to_string();
            let message = match e.span().and_then(|s| self.key_before(s.start)) {
                Some(key) if !message.contains(&key) => format!("{key}: {message}"),
                _ => message,
            };
            ScenarioError::Syntax {
                at: self.at(e.span()),
                message,
            }
        })
    }

    /// The dotted key whose value starts at `offset` (`[table]` header + the key before the
    /// nearest `=` on that line), so a type error names the key even where toml does not.
    fn key_before(&self, offset: usize) -> Option<String> {
        let offset = offset.min(self.text.len());
        let line_start = self.text[..offset].rfind('\n').map_or(0, |i| i + 1);
        let head = &self.text[line_start..offset];
        let eq = head.rfind('=')?;
        let key: String = head[..eq]
            .trim_end()
            .chars()
            .rev()
            .take_while(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
            .collect::<Vec<_>>()
            .into_iter()
            .rev()
            .collect();
        if key.is_empty() {
            return None;
        }
        let table = self.text[..line_start]
            .lines()
            .rev()
            .map(str::trim)
            .find(|l| l.starts_with('[') && l.ends_with(']'))
            .map(|l| l.trim_matches(|c| c == '[' || c == ']').trim().to_string());
        Some(match table {
            Some(t) => format!("{t}.{key}"),
            None => key,
        })
    }

    fn positive(&self, key: &str, v: &Spanned<f64>) -> Result<f64, ScenarioError> {
        let x = *v.get_ref();
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(self.value(v.span(), key, format!("{x} must be a positive number")))
        }
    }

    fn non_negative(&self, key: &str, v: &Spanned<f64>) -> Result<f64, ScenarioError> {
        let x = *v.get_ref();
        if x.is_finite() && x >= 0.0 {
            Ok(x)
        } else {
            Err(self.value(v.span(), key, format!("{x} must be 0 or a positive number")))
        }
    }

    fn finite(&self, key: &str, v: &Spanned<f64>) -> Result<f64, ScenarioError> {
        let x = *v.get_ref();
        if x.is_finite() {
            Ok(x)
        } else {
            Err(self.value(v.span(), key, format!("{x} must be a finite number")))
        }
    }

    fn number(&self, key: &str, v: &Spanned<toml::Value>) -> Result<f64, ScenarioError> {
        match v.get_ref() {
            toml::Value::Float(x) if x.is_finite() => Ok(*x),
            toml::Value::Integer(i) => Ok(*i as f64),
            toml::Value::Float(x) => {
                Err(self.value(v.span(), key, format!("{x} must be a finite number")))
            }
            other => Err(self.value(
                v.span(),
                key,
                format!("must be a number, found a {}", other.type_str()),
            )),
        }
    }

    fn seed(&self, repr: &FileRepr) -> Result<u64, ScenarioError> {
        match &repr.seed {
            Some(s) => u64::try_from(*s.get_ref()).map_err(|_| {
                self.value(s.span(), "seed", "must be 0 or a positive integer".into())
            }),
            None => Ok(0),
        }
    }

    fn model(&self, plant: &PlantRepr) -> Result<Model, ScenarioError> {
        let Some(name) = &plant.model else {
            return Ok(Model::remus100());
        };
        let n = name.get_ref().as_str();
        if let Some(m) = Model::builtin(n) {
            return Ok(m);
        }
        if n.ends_with(".toml") || n.contains('/') {
            let base = self.path.parent().unwrap_or(Path::new("."));
            return Ok(Model::load(&base.join(n))?);
        }
        let known: Vec<&str> = crate::plant::BUILTIN_MODELS.iter().map(|m| m.0).collect();
        Err(self.value(
            name.span(),
            "plant.model",
            format!(
                "no model {n:?}: built in are {}; a model file is given by a path ending in .toml",
                known.join(", ")
            ),
        ))
    }

    fn vehicle(&self, repr: &FileRepr) -> Result<VehicleSetup, ScenarioError> {
        let seed = self.seed(repr)?;
        let p = &repr.plant;
        let mut model = self.model(p)?;
        for (key, value) in &p.set {
            let k = key.get_ref();
            let v = self.number(&format!("plant.set.{k}"), value)?;
            model.set_at(k, v, Some(self.at(Some(key.span()))))?;
        }
        for (key, value) in &p.scale {
            let k = key.get_ref();
            let v = self.number(&format!("plant.scale.{k}"), value)?;
            model.scale_at(k, v, Some(self.at(Some(key.span()))))?;
        }

        let mut plant = PlantConfig {
            seed,
            ..PlantConfig::default()
        };
        if let Some(v) = &p.physics_rate_hz {
            plant.physics_rate_hz = self.positive("plant.physics_rate_hz", v)?;
        }
        let fin_max = match &p.fin_max_deg {
            Some(v) => {
                let deg = self.positive("plant.fin_max_deg", v)?;
                if deg > 90.0 {
                    return Err(self.value(
                        v.span(),
                        "plant.fin_max_deg",
                        format!("{deg} must not exceed 90 degrees"),
                    ));
                }
                deg.to_radians()
            }
            None => plant.stern.max,
        };
        let rate = match &p.fin_rate_dps {
            Some(v) => {
                let r = self.non_negative("plant.fin_rate_dps", v)?;
                (r > 0.0).then(|| r.to_radians())
            }
            None => plant.stern.rate_limit,
        };
        let lag = match &p.fin_lag_s {
            Some(v) => self.non_negative("plant.fin_lag_s", v)?,
            None => plant.stern.time_constant_s,
        };
        let fin = ActuatorLimits::fin(fin_max, rate, lag);
        plant.stern = fin;
        plant.rudder = fin;
        if let Some(v) = &p.thrust_max_n {
            plant.thrust.max = self.positive("plant.thrust_max_n", v)?;
        }
        if let Some(v) = &p.roll_torque {
            plant.roll_torque = match v.get_ref().as_str() {
                "propeller" => RollTorque::Propeller,
                "constant" => RollTorque::Constant,
                "off" => RollTorque::Off,
                other => {
                    return Err(self.value(
                        v.span(),
                        "plant.roll_torque",
                        format!("{other:?} is not one of \"propeller\", \"constant\", \"off\""),
                    ));
                }
            };
        }

        let buoyancy = match &p.buoyancy_n {
            Some(v) => self.finite("plant.buoyancy_n", v)?,
            None => 0.0,
        };
        let initial = match &p.initial {
            None => InitialState::at_surface(&model, buoyancy),
            Some(s) => {
                let i = s.get_ref();
                let values = [
                    i.depth_m.unwrap_or(0.0),
                    i.u_mps,
                    i.w_mps,
                    i.q_dps,
                    i.pitch_deg,
                    i.roll_deg,
                    i.heading_deg,
                    i.thrust_n,
                ];
                if values.iter().any(|v| !v.is_finite()) {
                    return Err(self.value(
                        s.span(),
                        "plant.initial",
                        "every value must be a finite number".into(),
                    ));
                }
                if i.pitch_deg.abs() >= 90.0 {
                    return Err(self.value(
                        s.span(),
                        "plant.initial.pitch_deg",
                        format!("{} must lie strictly between -90 and 90", i.pitch_deg),
                    ));
                }
                let depth = i
                    .depth_m
                    .unwrap_or_else(|| InitialState::at_surface(&model, buoyancy).position_ned.z);
                let mut start =
                    InitialState::at_depth(depth, i.u_mps).with_attitude(crate::plant::Euler::new(
                        i.roll_deg.to_radians(),
                        i.pitch_deg.to_radians(),
                        i.heading_deg.to_radians(),
                    ));
                start.nu[2] = i.w_mps;
                start.nu[4] = i.q_dps.to_radians();
                start.thrust_n = i.thrust_n;
                start
            }
        };

        let d = &repr.disturbance;
        let mut environment = Environment {
            buoyancy_offset_n: buoyancy,
            ..Environment::calm()
        };
        if let Some(c) = &d.current_ned_mps {
            if c.get_ref().iter().any(|v| !v.is_finite()) {
                return Err(self.value(
                    c.span(),
                    "disturbance.current_ned_mps",
                    "every component must be a finite number".into(),
                ));
            }
            environment.current_ned_m_s = Vector3::from(*c.get_ref());
        }
        if let Some(n) = &d.moment_noise_std_nm {
            if n.get_ref().iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
                return Err(self.value(
                    n.span(),
                    "disturbance.moment_noise_std_nm",
                    "every component must be 0 or a positive number".into(),
                ));
            }
            environment.moment_noise_std_nm = Vector3::from(*n.get_ref());
        }
        let pitch_disturbance = match &d.pitch_moment {
            Some(m) => {
                let r = m.get_ref();
                if !(r.offset_nm.is_finite() && r.uniform_nm.is_finite()) {
                    return Err(self.value(
                        m.span(),
                        "disturbance.pitch_moment",
                        "offset_nm and uniform_nm must be finite numbers".into(),
                    ));
                }
                Some(PitchDisturbance {
                    offset_nm: r.offset_nm,
                    uniform_nm: r.uniform_nm,
                })
            }
            None => None,
        };

        let (sensors, sensor_rates, dvl) = self.sensors(&repr.sensors, &model, seed)?;
        Ok(VehicleSetup {
            model,
            plant,
            initial,
            environment,
            pitch_disturbance,
            sensors,
            sensor_rates,
            dvl,
            seed,
        })
    }

    fn sensors(
        &self,
        r: &SensorsRepr,
        model: &Model,
        seed: u64,
    ) -> Result<(SensorConfig, SensorRates, bool), ScenarioError> {
        let at = self.section("[sensors]");
        let fail = |key: &str, rule: String| ScenarioError::Value {
            at: at.clone(),
            key: format!("sensors.{key}"),
            rule,
        };
        let mut c = SensorConfig::for_model(model);
        c.seed = seed;
        c.dvl_frame = DvlFrame::Ned;
        let non_negative = |key: &str, v: Option<f64>| -> Result<Option<f64>, ScenarioError> {
            match v {
                Some(x) if !(x.is_finite() && x >= 0.0) => {
                    Err(fail(key, format!("{x} must be 0 or a positive number")))
                }
                other => Ok(other),
            }
        };
        if let Some(v) = non_negative("depth_noise_m", r.depth_noise_m)? {
            c.pressure.noise_std_m = v;
        }
        if let Some(v) = non_negative("depth_resolution_m", r.depth_resolution_m)? {
            c.pressure.resolution_m = v;
        }
        if let Some(v) = r.surface_hpa {
            if !(v.is_finite() && v > 0.0 && v <= 2000.0) {
                return Err(fail(
                    "surface_hpa",
                    format!("{v} must lie in (0, 2000] hPa"),
                ));
            }
            c.pressure.surface_hpa = v;
        }
        if let Some(v) = non_negative("attitude_noise_deg", r.attitude_noise_deg)? {
            c.attitude.noise_std = v.to_radians();
        }
        if let Some(v) = non_negative("gyro_noise_dps", r.gyro_noise_dps)? {
            c.gyro.noise_std = v.to_radians();
        }
        if let Some(v) = non_negative("dvl_noise_mps", r.dvl_noise_mps)? {
            c.dvl.noise_std = v;
        }
        let outages = match &r.outages_s {
            Some(w) => {
                if w.iter()
                    .any(|[a, b]| !(a.is_finite() && b.is_finite() && a <= b))
                {
                    return Err(fail(
                        "outages_s",
                        "each window is [start_s, end_s] with start ≤ end".into(),
                    ));
                }
                Some(w.iter().map(|[a, b]| (*a, *b)).collect::<Vec<_>>())
            }
            None => None,
        };
        let timing = |name: &str, delay: Option<f64>, p: Option<f64>, default: f64| {
            let delay_s = non_negative(&format!("{name}_delay_s"), delay)?.unwrap_or(default);
            let dropout = match (p, &outages) {
                (Some(_), Some(_)) => {
                    return Err(fail(
                        &format!("{name}_dropout"),
                        "cannot be combined with outages_s".into(),
                    ));
                }
                (Some(p), None) if (0.0..=1.0).contains(&p) => Dropout::Probability(p),
                (Some(p), None) => {
                    return Err(fail(
                        &format!("{name}_dropout"),
                        format!("{p} must be a probability in 0…1"),
                    ));
                }
                (None, Some(w)) => Dropout::Intervals(w.clone()),
                (None, None) => Dropout::Never,
            };
            Ok::<_, ScenarioError>(Timing { delay_s, dropout })
        };
        let defaults = (
            c.pressure.timing.delay_s,
            c.attitude.timing.delay_s,
            c.dvl.timing.delay_s,
        );
        c.pressure.timing = timing(
            "pressure",
            r.pressure_delay_s,
            r.pressure_dropout,
            defaults.0,
        )?;
        c.attitude.timing = timing(
            "attitude",
            r.attitude_delay_s,
            r.attitude_dropout,
            defaults.1,
        )?;
        c.gyro.timing = c.attitude.timing.clone();
        c.dvl.timing = timing("dvl", r.dvl_delay_s, r.dvl_dropout, defaults.2)?;
        c.accel.timing = Timing {
            delay_s: 0.0,
            dropout: outages.clone().map_or(Dropout::Never, Dropout::Intervals),
        };
        let rate = |key: &str, v: Option<f64>| match v {
            Some(x) if !(x.is_finite() && x > 0.0) => {
                Err(fail(key, format!("{x} must be a positive number")))
            }
            other => Ok(other),
        };
        let rates = SensorRates {
            pressure_hz: rate("pressure_rate_hz", r.pressure_rate_hz)?,
            attitude_hz: rate("attitude_rate_hz", r.attitude_rate_hz)?,
            dvl_hz: rate("dvl_rate_hz", r.dvl_rate_hz)?,
        };
        Sensors::new(c.clone()).map_err(|e| ScenarioError::Value {
            at: at.clone(),
            key: "sensors".into(),
            rule: e.to_string(),
        })?;
        Ok((c, rates, r.dvl.unwrap_or(true)))
    }

    fn control(
        &self,
        repr: &FileRepr,
        vehicle: &VehicleSetup,
    ) -> Result<ControlSetup, ScenarioError> {
        let mut params = ParamStore::daemon();
        let base = self.path.parent().unwrap_or(Path::new("."));
        let mut files = Vec::new();
        for f in &repr.params {
            let path = base.join(f.get_ref());
            parm_file::load(&path, &mut params).map_err(|source| ScenarioError::ParamFile {
                at: self.at(Some(f.span())),
                source,
            })?;
            files.push(path);
        }
        // The estimator gets the sensor's surface pressure and the model's water.
        let named = |n: &str| repr.set.keys().any(|k| k.get_ref() == n);
        let p = &vehicle.sensors.pressure;
        let mut auto = Vec::new();
        if !named("DH_SURF_PRESS") {
            auto.push(("DH_SURF_PRESS", p.surface_hpa));
        }
        if !named("DH_SPEC_GRAV") {
            auto.push((
                "DH_SPEC_GRAV",
                p.rho * p.g / depthhold::estimate::PA_PER_M_FRESH,
            ));
        }
        for (name, value) in auto {
            params
                .set(name, value as f32)
                .map_err(|source| ScenarioError::Param {
                    at: self.section("[sensors]"),
                    source,
                })?;
        }
        let mut values = Vec::new();
        for (key, value) in &repr.set {
            let name = key.get_ref();
            let at = self.at(Some(key.span()));
            let v = self.number(&format!("set.{name}"), value)?;
            let index = params.index_of(name).ok_or_else(|| ScenarioError::Param {
                at: at.clone(),
                source: ParamError::Unknown { name: name.clone() },
            })?;
            let def = params.def(index).expect("index from index_of");
            if def.read_only {
                return Err(ScenarioError::Param {
                    at,
                    source: ParamError::ReadOnly { name: def.name },
                });
            }
            ParamStore::validate(def, v as f32)
                .map_err(|source| ScenarioError::Param { at, source })?;
            values.push((index, v as f32));
        }
        params
            .set_all(&values)
            .map_err(|source| ScenarioError::Param {
                at: self.section("[set]"),
                source,
            })?;

        let control_rate_hz = match &repr.control_rate_hz {
            Some(v) => Some(self.positive("control_rate_hz", v)?),
            None => None,
        };
        let reference = match &repr.reference {
            Some(r) => Some(self.reference(r)?),
            None => None,
        };
        Ok(ControlSetup {
            params,
            param_files: files,
            control_rate_hz,
            reference,
        })
    }

    fn reference(&self, r: &Spanned<ReferenceRepr>) -> Result<ReferenceSpec, ScenarioError> {
        let rr = r.get_ref();
        let kind = rr.kind.get_ref().as_str();
        let fields: [(&str, bool, Option<Range<usize>>); 7] = [
            (
                "depth_m",
                rr.depth_m.is_some(),
                rr.depth_m.as_ref().map(Spanned::span),
            ),
            (
                "amplitude_m",
                rr.amplitude_m.is_some(),
                rr.amplitude_m.as_ref().map(Spanned::span),
            ),
            (
                "omega_rad_s",
                rr.omega_rad_s.is_some(),
                rr.omega_rad_s.as_ref().map(Spanned::span),
            ),
            (
                "from_m",
                rr.from_m.is_some(),
                rr.from_m.as_ref().map(Spanned::span),
            ),
            (
                "to_m",
                rr.to_m.is_some(),
                rr.to_m.as_ref().map(Spanned::span),
            ),
            (
                "rate_mps",
                rr.rate_mps.is_some(),
                rr.rate_mps.as_ref().map(Spanned::span),
            ),
            (
                "points",
                rr.points.is_some(),
                rr.points.as_ref().map(Spanned::span),
            ),
        ];
        let wanted: &[&str] = match kind {
            "hold" => &["depth_m"],
            "sine" => &["depth_m", "amplitude_m", "omega_rad_s"],
            "ramp" => &["from_m", "to_m", "rate_mps"],
            "waypoints" => &["points"],
            other => {
                return Err(self.value(
                    rr.kind.span(),
                    "reference.kind",
                    format!("{other:?} is not one of \"hold\", \"sine\", \"ramp\", \"waypoints\""),
                ));
            }
        };
        for (name, present, span) in &fields {
            let expected = wanted.contains(name);
            if *present && !expected {
                return Err(self.value(
                    span.clone().unwrap_or_else(|| r.span()),
                    &format!("reference.{name}"),
                    format!(
                        "does not apply to kind = \"{kind}\" (it takes {})",
                        wanted.join(", ")
                    ),
                ));
            }
            if !*present && expected {
                return Err(self.value(
                    r.span(),
                    &format!("reference.{name}"),
                    format!("is required for kind = \"{kind}\""),
                ));
            }
        }
        let get = |v: &Option<Spanned<f64>>, key: &str| -> Result<f64, ScenarioError> {
            let v = v.as_ref().expect("presence checked above");
            self.finite(&format!("reference.{key}"), v)
        };
        let target = match kind {
            "hold" => Target::Hold {
                depth: get(&rr.depth_m, "depth_m")?,
            },
            "sine" => Target::Sine {
                mean: get(&rr.depth_m, "depth_m")?,
                amplitude: get(&rr.amplitude_m, "amplitude_m")?,
                omega: get(&rr.omega_rad_s, "omega_rad_s")?,
            },
            "ramp" => Target::Ramp {
                from: get(&rr.from_m, "from_m")?,
                to: get(&rr.to_m, "to_m")?,
                rate: get(&rr.rate_mps, "rate_mps")?,
            },
            _ => {
                let points = rr.points.as_ref().expect("presence checked above");
                Target::Waypoints(points.get_ref().iter().map(|[t, z]| (*t, *z)).collect())
            }
        };
        target
            .validate()
            .map_err(|e| self.value(r.span(), "reference", e.to_string()))?;
        Ok(ReferenceSpec {
            target,
            raw: rr.raw,
        })
    }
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
