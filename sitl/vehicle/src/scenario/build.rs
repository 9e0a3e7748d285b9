//! Building a [`Scenario`]'s parts from the file's shape: the defaults, the range checks and
//! the `file:line: key: reason` errors. Owns the rules of the format; reads only the parameter
//! and model files the scenario names.

mod control;
mod world;

use super::repr::{
    BathymetryRepr, FaultRepr, FileRepr, PlantRepr, RangefinderRepr, ReferenceRepr, SensorsRepr,
};
use super::{
    ControlSetup, PitchDisturbance, ReferenceSpec, ScenarioError, SensorRates, TimedSet,
    VehicleSetup,
};
use crate::bathymetry::{Bathymetry, Profile};
use crate::plant::{
    ActuatorLimits, Environment, InitialState, MAX_PHYSICS_RATE_HZ, Model, Origin, PlantConfig,
    RollTorque,
};
use crate::sensors::{Dropout, DvlFrame, RangefinderConfig, SensorConfig, Sensors, Timing};
use depthhold::control::Target;
use depthhold::params::file as parm_file;
use depthhold::params::{ParamError, ParamStore};
use nalgebra::Vector3;
use std::ops::Range;
use std::path::Path;
use toml::Spanned;

/// The fastest control loop a scenario flies (Hz; the daemon's DH_RATE_HZ stops at 400).
const MAX_CONTROL_RATE_HZ: f64 = 1000.0;
/// The fastest sensor stream a scenario asks for (Hz).
const MAX_SENSOR_RATE_HZ: f64 = 1000.0;
/// The file being read: its path and text, for `file:line` in errors.
pub(super) struct Ctx<'a> {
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
    pub(super) fn new(path: &'a Path, text: &'a str) -> Self {
        Self { path, text }
    }

    fn at(&self, span: Option<Range<usize>>) -> Origin {
        Origin {
            file: self.path.display().to_string(),
            line: span.map(|s| line_of(self.text, s.start)),
        }
    }

    pub(super) fn value(&self, span: Range<usize>, key: &str, rule: String) -> ScenarioError {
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

    pub(super) fn parse_repr(&self) -> Result<FileRepr, ScenarioError> {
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

    pub(super) fn positive(&self, key: &str, v: &Spanned<f64>) -> Result<f64, ScenarioError> {
        let x = *v.get_ref();
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(self.value(v.span(), key, format!("{x} must be a positive number")))
        }
    }

    /// A rate (Hz): positive and at most `max` (a mistyped 1e9 would fly for hours).
    pub(super) fn rate(&self, key: &str, v: &Spanned<f64>, max: f64) -> Result<f64, ScenarioError> {
        let x = self.positive(key, v)?;
        if x <= max {
            Ok(x)
        } else {
            Err(self.value(
                v.span(),
                key,
                format!("{x} is above the {max} Hz this accepts"),
            ))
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

    pub(super) fn vehicle(&self, repr: &FileRepr) -> Result<VehicleSetup, ScenarioError> {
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
            plant.physics_rate_hz = self.rate("plant.physics_rate_hz", v, MAX_PHYSICS_RATE_HZ)?;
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

        let (mut sensors, sensor_rates, dvl) = self.sensors(&repr.sensors, &model, seed)?;
        let bathymetry = match &repr.bathymetry {
            Some(b) => Some(self.bathymetry(b)?),
            None => None,
        };
        sensors.rangefinder = self.rangefinder(repr.rangefinder.as_ref(), bathymetry.is_some())?;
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
            faults: self.faults(&repr.faults)?,
            bathymetry,
        })
    }
}
