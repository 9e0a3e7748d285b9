//! A plant model: its form (Prestero's REMUS equations or Healey & Lienard's NPS AUV II
//! ones) and that form's coefficients with unit and source, loaded from a model file (see
//! `sitl/models/remus100.toml` for the shape) or built in, and changed by named overrides
//! (`set`, `scale`) that scenario files use. Every change is validated: an unknown key, a
//! non-finite or out-of-range value, or a mass matrix that is not positive definite is an
//! error naming the key. Owns no dynamics; reads a file only when `load`/`by_name` is called.

use super::coefficients::Coefficients;
pub use super::hull::Hull;
pub use super::model_error::{At, CoefficientInfo, ModelError, Origin};
use super::model_file;
use nalgebra::Matrix6;
use std::collections::BTreeMap;
use std::path::Path;

const REMUS100: &str = include_str!("../../../models/remus100.toml");
const REMUS100_CONSISTENT: &str = include_str!("../../../models/remus100-consistent.toml");
const NPS_AUV2: &str = include_str!("../../../models/nps-auv2.toml");

/// The models compiled into the binary: (name, file text).
pub const BUILTIN_MODELS: &[(&str, &str)] = &[
    ("remus100", REMUS100),
    ("remus100-consistent", REMUS100_CONSISTENT),
    ("nps-auv2", NPS_AUV2),
];

/// A complete, validated plant model.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    name: String,
    description: String,
    hull: Hull,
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
            hull: parsed.hull,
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

    /// A model compiled into the binary (`remus100`, `remus100-consistent`, `nps-auv2`),
    /// usable from any working directory.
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

    /// The form and its coefficients (read-only: change them through `set`/`scale`, which
    /// validate).
    pub fn hull(&self) -> &Hull {
        &self.hull
    }

    /// Prestero's coefficients, for a model of that form.
    pub fn prestero(&self) -> Option<&Coefficients> {
        match &self.hull {
            Hull::Prestero(k) => Some(k),
            Hull::HealeyLienard(_) => None,
        }
    }

    /// Every key of the model's form.
    pub fn keys(&self) -> &'static [&'static str] {
        self.hull.keys()
    }

    /// The value of `key`.
    pub fn get(&self, key: &str) -> Result<f64, ModelError> {
        self.hull
            .get(key)
            .ok_or_else(|| self.hull.unknown(At(None), key))
    }

    /// The value of a key every form has (W, B, g, rho, d, xg … zb, Ixx, Iyy, Izz).
    fn common(&self, key: &str) -> f64 {
        self.hull
            .get(key)
            .unwrap_or_else(|| unreachable!("every form has {key}"))
    }

    /// Weight W (N).
    pub fn weight(&self) -> f64 {
        self.common("W")
    }

    /// Buoyancy B of the fully submerged hull (N).
    pub fn buoyancy(&self) -> f64 {
        self.common("B")
    }

    /// Gravitational acceleration (m/s²).
    pub fn gravity(&self) -> f64 {
        self.common("g")
    }

    /// Water density (kg/m³).
    pub fn rho(&self) -> f64 {
        self.common("rho")
    }

    /// Hull diameter (m) of the free-surface model.
    pub fn diameter(&self) -> f64 {
        self.common("d")
    }

    /// Hull length (m) of the free-surface model.
    pub fn length(&self) -> f64 {
        self.common("L")
    }

    /// The axial drag coefficient X_u|u| (kg/m): the thrust that holds speed u is −X_u|u| u².
    pub fn axial_drag(&self) -> f64 {
        match &self.hull {
            Hull::Prestero(k) => k.X_uabsu,
            Hull::HealeyLienard(h) => h.axial_drag(),
        }
    }

    /// Propeller thrust (N) at shaft speed `n` (rad/s).
    pub fn shaft_thrust(&self, n: f64) -> f64 {
        match &self.hull {
            Hull::Prestero(k) => k.X_nabsn * n * n.abs(),
            Hull::HealeyLienard(h) => h.shaft_thrust(n),
        }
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
        let rule = self
            .hull
            .check(key, value)
            .ok_or_else(|| self.hull.unknown(at.clone(), key))?;
        rule.map_err(|rule| ModelError::BadValue {
            at: at.clone(),
            key: key.to_string(),
            value,
            rule: rule.to_string(),
        })?;
        let mut changed = self.hull;
        if let Some(slot) = changed.slot(key) {
            *slot = value;
        }
        let candidate = Self {
            hull: changed,
            ..self.clone()
        };
        candidate.check_mass_matrix(at)?;
        self.hull = changed;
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
            .hull
            .get(key)
            .ok_or_else(|| self.hull.unknown(At(origin.clone()), key))?;
        self.set_at(key, current * factor, origin)
    }

    /// Rigid-body mass m = W/g (kg).
    pub fn mass(&self) -> f64 {
        self.weight() / self.gravity()
    }

    /// The constant mass matrix M (rigid body plus added mass, about the CB), rows
    /// X Y Z K M N, columns u̇ v̇ ẇ ṗ q̇ ṙ: Prestero's (docs/reference/auv-model.md §2.3) or M_RB + M_A of
    /// the Healey–Lienard form.
    pub fn mass_matrix(&self) -> Matrix6<f64> {
        let k = match &self.hull {
            Hull::Prestero(k) => k,
            Hull::HealeyLienard(h) => return h.mass_matrix(),
        };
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
        let k = match &self.hull {
            Hull::Prestero(k) => k,
            Hull::HealeyLienard(h) => return h.added_mass_matrix(),
        };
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
