//! A plant model: its coefficients with unit and source, loaded from a model file (see
//! `sitl/models/remus100.toml` for the shape) or built in, and changed by named overrides
//! (`set`, `scale`) that scenario files use. Every change is validated: an unknown key, a
//! non-finite or out-of-range value, or a mass matrix that is not positive definite is an
//! error naming the key. Owns no dynamics; reads a file only when `load`/`by_name` is called.

use super::coefficients::{Coefficients, Rule};
use super::model_file;
use nalgebra::Matrix6;
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

const REMUS100: &str = include_str!("../../models/remus100.toml");
const REMUS100_CONSISTENT: &str = include_str!("../../models/remus100-consistent.toml");

/// The models compiled into the binary: (name, file text).
pub const BUILTIN_MODELS: &[(&str, &str)] = &[
    ("remus100", REMUS100),
    ("remus100-consistent", REMUS100_CONSISTENT),
];

/// Where a value came from: a file and, when known, a line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Origin {
    pub file: String,
    pub line: Option<usize>,
}

impl fmt::Display for Origin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{line}: ", self.file),
            None => write!(f, "{}: ", self.file),
        }
    }
}

/// Renders an optional origin as a `file:line: ` prefix (empty for an override from code).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct At(pub Option<Origin>);

impl fmt::Display for At {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.0 {
            Some(origin) => origin.fmt(f),
            None => Ok(()),
        }
    }
}

/// Why a model could not be loaded or changed.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("cannot read model file {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{at}{message}")]
    Syntax { at: At, message: String },
    #[error("{at}unknown model coefficient `{key}` (known keys: {known})", known = Coefficients::KEYS.join(", "))]
    UnknownKey { at: At, key: String },
    #[error("{at}coefficient `{key}`: {rule}")]
    Entry { at: At, key: String, rule: String },
    #[error("{at}coefficient `{key}` is missing (every key of the model must be given)")]
    MissingKey { at: At, key: String },
    #[error("{at}coefficient `{key}` = {value}: {rule}")]
    BadValue {
        at: At,
        key: String,
        value: f64,
        rule: String,
    },
    #[error("{at}mass matrix {rule}")]
    MassMatrix { at: At, rule: String },
    #[error("model name {name:?} must be letters, digits, `-` or `_`")]
    BadName { name: String },
    #[error("no model {name:?}: {path} does not exist")]
    UnknownModel { name: String, path: PathBuf },
}

/// Unit and source of one coefficient, as the model file states them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CoefficientInfo {
    pub unit: String,
    pub source: String,
}

/// A complete, validated plant model.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    name: String,
    description: String,
    coefficients: Coefficients,
    info: BTreeMap<String, CoefficientInfo>,
}

impl Model {
    /// Load a model file.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        let text = depthhold::params::file::read_text(path).map_err(|source| ModelError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parse model-file text; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Self, ModelError> {
        let parsed = model_file::parse(text, file)?;
        let model = Self {
            name: parsed.name,
            description: parsed.description,
            coefficients: parsed.coefficients,
            info: parsed.info,
        };
        model.check_mass_matrix(At(Some(Origin {
            file: file.to_string(),
            line: None,
        })))?;
        Ok(model)
    }

    /// Load `<models_dir>/<name>.toml`.
    pub fn by_name(name: &str, models_dir: &Path) -> Result<Self, ModelError> {
        if name.is_empty()
            || !name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
        {
            return Err(ModelError::BadName {
                name: name.to_string(),
            });
        }
        let path = models_dir.join(format!("{name}.toml"));
        if !path.is_file() {
            return Err(ModelError::UnknownModel {
                name: name.to_string(),
                path,
            });
        }
        Self::load(&path)
    }

    /// A model compiled into the binary (`remus100`, `remus100-consistent`), usable from any
    /// working directory.
    pub fn builtin(name: &str) -> Option<Self> {
        BUILTIN_MODELS
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(n, text)| {
                Self::parse(text, &format!("<builtin {n}>"))
                    .unwrap_or_else(|e| panic!("built-in model {n} is invalid: {e}"))
            })
    }

    /// The default plant: Prestero's REMUS 100, Table B.1, neutral buoyancy.
    pub fn remus100() -> Self {
        Self::builtin("remus100").unwrap_or_else(|| unreachable!("remus100 is built in"))
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn description(&self) -> &str {
        &self.description
    }

    /// All coefficients (read-only: change them through `set`/`scale`, which validate).
    pub fn coefficients(&self) -> &Coefficients {
        &self.coefficients
    }

    /// The value of `key`.
    pub fn get(&self, key: &str) -> Result<f64, ModelError> {
        self.coefficients
            .get(key)
            .ok_or_else(|| ModelError::UnknownKey {
                at: At(None),
                key: key.to_string(),
            })
    }

    /// Unit and source of `key` as the model file gives them.
    pub fn info(&self, key: &str) -> Option<&CoefficientInfo> {
        self.info.get(key)
    }

    /// Set `key` to `value`. On error the model is unchanged.
    pub fn set(&mut self, key: &str, value: f64) -> Result<(), ModelError> {
        self.set_at(key, value, None)
    }

    /// Multiply `key` by `factor`. On error the model is unchanged.
    pub fn scale(&mut self, key: &str, factor: f64) -> Result<(), ModelError> {
        self.scale_at(key, factor, None)
    }

    /// `set`, with the scenario file and line that asked for it named in any error.
    pub fn set_at(
        &mut self,
        key: &str,
        value: f64,
        origin: Option<Origin>,
    ) -> Result<(), ModelError> {
        let at = At(origin);
        let rule = Coefficients::rule(key).ok_or_else(|| ModelError::UnknownKey {
            at: at.clone(),
            key: key.to_string(),
        })?;
        rule.check(value).map_err(|rule| ModelError::BadValue {
            at: at.clone(),
            key: key.to_string(),
            value,
            rule: rule.to_string(),
        })?;
        let mut changed = self.coefficients;
        if let Some(slot) = changed.slot(key) {
            *slot = value;
        }
        let candidate = Self {
            coefficients: changed,
            ..self.clone()
        };
        candidate.check_mass_matrix(at)?;
        self.coefficients = changed;
        Ok(())
    }

    /// `scale`, with the scenario file and line that asked for it named in any error.
    pub fn scale_at(
        &mut self,
        key: &str,
        factor: f64,
        origin: Option<Origin>,
    ) -> Result<(), ModelError> {
        if !factor.is_finite() {
            return Err(ModelError::BadValue {
                at: At(origin),
                key: key.to_string(),
                value: factor,
                rule: "scale factor must be a finite number".to_string(),
            });
        }
        let current = self
            .coefficients
            .get(key)
            .ok_or_else(|| ModelError::UnknownKey {
                at: At(origin.clone()),
                key: key.to_string(),
            })?;
        self.set_at(key, current * factor, origin)
    }

    /// Rigid-body mass m = W/g (kg).
    pub fn mass(&self) -> f64 {
        self.coefficients.W / self.coefficients.g
    }

    /// Prestero's constant mass matrix M (rigid body plus added mass, about the CB), rows
    /// X Y Z K M N, columns u̇ v̇ ẇ ṗ q̇ ṙ (auv-model.md §2.3).
    pub fn mass_matrix(&self) -> Matrix6<f64> {
        let k = &self.coefficients;
        let m = self.mass();
        #[rustfmt::skip]
        let mass = Matrix6::new(
            m - k.X_udot, 0.0, 0.0, 0.0, m * k.zg, -m * k.yg,
            0.0, m - k.Y_vdot, 0.0, -m * k.zg, 0.0, m * k.xg - k.Y_rdot,
            0.0, 0.0, m - k.Z_wdot, m * k.yg, -m * k.xg - k.Z_qdot, 0.0,
            0.0, -m * k.zg, m * k.yg, k.Ixx - k.K_pdot, 0.0, 0.0,
            m * k.zg, 0.0, -m * k.xg - k.M_wdot, 0.0, k.Iyy - k.M_qdot, 0.0,
            -m * k.yg, m * k.xg - k.N_vdot, 0.0, 0.0, 0.0, k.Izz - k.N_rdot,
        );
        mass
    }

    /// The added-mass matrix M_A (positive definite for a real hull): M_A = M − M_RB.
    pub fn added_mass_matrix(&self) -> Matrix6<f64> {
        let k = &self.coefficients;
        let mut added = Matrix6::zeros();
        added[(0, 0)] = -k.X_udot;
        added[(1, 1)] = -k.Y_vdot;
        added[(1, 5)] = -k.Y_rdot;
        added[(2, 2)] = -k.Z_wdot;
        added[(2, 4)] = -k.Z_qdot;
        added[(3, 3)] = -k.K_pdot;
        added[(4, 2)] = -k.M_wdot;
        added[(4, 4)] = -k.M_qdot;
        added[(5, 1)] = -k.N_vdot;
        added[(5, 5)] = -k.N_rdot;
        added
    }

    /// The kinetic energy ½νᵀMν must be positive for every ν: the symmetric part of M must be
    /// positive definite, else ν̇ = M⁻¹F is meaningless.
    fn check_mass_matrix(&self, at: At) -> Result<(), ModelError> {
        let mass = self.mass_matrix();
        let symmetric = (mass + mass.transpose()) * 0.5;
        if symmetric.cholesky().is_none() || mass.lu().try_inverse().is_none() {
            return Err(ModelError::MassMatrix {
                at,
                rule: format!(
                    "must be positive definite (check W, g, inertias and the *dot added-mass terms): {mass:.4}"
                ),
            });
        }
        Ok(())
    }
}

/// Rule check used by the file parser.
pub(crate) fn check_value(key: &str, value: f64) -> Result<(), String> {
    Coefficients::rule(key)
        .unwrap_or(Rule::Finite)
        .check(value)
        .map_err(str::to_string)
}
