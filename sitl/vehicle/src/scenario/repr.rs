//! The scenario file's shape as serde reads it: every table and key, with the spans that put
//! `file:line` in errors. Owns no defaults and no validation (`build.rs` does both).

use serde::Deserialize;
use std::collections::BTreeMap;
use toml::Spanned;

pub(super) type Overrides = BTreeMap<Spanned<String>, Spanned<toml::Value>>;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct FileRepr {
    pub(super) name: Option<Spanned<String>>,
    pub(super) description: Option<String>,
    pub(super) duration_s: Spanned<f64>,
    pub(super) score_from_s: Option<Spanned<f64>>,
    pub(super) seed: Option<Spanned<i64>>,
    pub(super) control_rate_hz: Option<Spanned<f64>>,
    #[serde(default)]
    pub(super) params: Vec<Spanned<String>>,
    #[serde(default)]
    pub(super) set: Overrides,
    #[serde(default)]
    pub(super) plant: PlantRepr,
    #[serde(default)]
    pub(super) disturbance: DisturbanceRepr,
    #[serde(default)]
    pub(super) sensors: SensorsRepr,
    pub(super) reference: Option<Spanned<ReferenceRepr>>,
    #[serde(default)]
    pub(super) faults: Vec<FaultRepr>,
    pub(super) bathymetry: Option<Spanned<BathymetryRepr>>,
    pub(super) rangefinder: Option<Spanned<RangefinderRepr>>,
}

/// `[bathymetry]`: the seafloor profile.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct BathymetryRepr {
    pub(super) kind: Spanned<String>,
    pub(super) depth_m: Option<Spanned<f64>>,
    pub(super) heading_deg: Option<Spanned<f64>>,
    pub(super) at_m: Option<Spanned<f64>>,
    pub(super) slope: Option<Spanned<f64>>,
    pub(super) end_m: Option<Spanned<f64>>,
    pub(super) step_m: Option<Spanned<f64>>,
    pub(super) amplitude_m: Option<Spanned<f64>>,
    pub(super) wavelength_m: Option<Spanned<f64>>,
}

/// `[rangefinder]`: the downward rangefinder.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RangefinderRepr {
    pub(super) enabled: Option<Spanned<bool>>,
    pub(super) max_m: Option<Spanned<f64>>,
    pub(super) min_m: Option<Spanned<f64>>,
    pub(super) noise_m: Option<Spanned<f64>>,
    pub(super) latency_s: Option<Spanned<f64>>,
    pub(super) rate_hz: Option<Spanned<f64>>,
    pub(super) dropout: Option<Spanned<f64>>,
    pub(super) outlier_rate: Option<Spanned<f64>>,
    pub(super) outlier_m: Option<Spanned<f64>>,
}

/// `[[faults]]`: SITL parameters set at a vehicle time.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct FaultRepr {
    pub(super) at_s: Spanned<f64>,
    pub(super) set: Overrides,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct PlantRepr {
    pub(super) model: Option<Spanned<String>>,
    pub(super) buoyancy_n: Option<Spanned<f64>>,
    pub(super) initial: Option<Spanned<InitialRepr>>,
    pub(super) fin_max_deg: Option<Spanned<f64>>,
    pub(super) fin_rate_dps: Option<Spanned<f64>>,
    pub(super) fin_lag_s: Option<Spanned<f64>>,
    pub(super) thrust_max_n: Option<Spanned<f64>>,
    pub(super) physics_rate_hz: Option<Spanned<f64>>,
    pub(super) roll_torque: Option<Spanned<String>>,
    #[serde(default)]
    pub(super) set: Overrides,
    #[serde(default)]
    pub(super) scale: Overrides,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct InitialRepr {
    pub(super) depth_m: Option<f64>,
    #[serde(default)]
    pub(super) u_mps: f64,
    #[serde(default)]
    pub(super) w_mps: f64,
    #[serde(default)]
    pub(super) q_dps: f64,
    #[serde(default)]
    pub(super) pitch_deg: f64,
    #[serde(default)]
    pub(super) roll_deg: f64,
    #[serde(default)]
    pub(super) heading_deg: f64,
    #[serde(default)]
    pub(super) thrust_n: f64,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct DisturbanceRepr {
    pub(super) pitch_moment: Option<Spanned<PitchMomentRepr>>,
    pub(super) current_ned_mps: Option<Spanned<[f64; 3]>>,
    pub(super) moment_noise_std_nm: Option<Spanned<[f64; 3]>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct PitchMomentRepr {
    #[serde(default)]
    pub(super) offset_nm: f64,
    #[serde(default)]
    pub(super) uniform_nm: f64,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub(super) struct SensorsRepr {
    pub(super) depth_noise_m: Option<f64>,
    pub(super) depth_resolution_m: Option<f64>,
    pub(super) surface_hpa: Option<f64>,
    pub(super) attitude_noise_deg: Option<f64>,
    pub(super) gyro_noise_dps: Option<f64>,
    pub(super) dvl_noise_mps: Option<f64>,
    pub(super) dvl: Option<bool>,
    pub(super) pressure_delay_s: Option<f64>,
    pub(super) attitude_delay_s: Option<f64>,
    pub(super) dvl_delay_s: Option<f64>,
    pub(super) pressure_dropout: Option<f64>,
    pub(super) attitude_dropout: Option<f64>,
    pub(super) dvl_dropout: Option<f64>,
    pub(super) outages_s: Option<Vec<[f64; 2]>>,
    pub(super) pressure_rate_hz: Option<f64>,
    pub(super) attitude_rate_hz: Option<f64>,
    pub(super) dvl_rate_hz: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ReferenceRepr {
    pub(super) kind: Spanned<String>,
    #[serde(default)]
    pub(super) raw: bool,
    pub(super) depth_m: Option<Spanned<f64>>,
    pub(super) amplitude_m: Option<Spanned<f64>>,
    pub(super) omega_rad_s: Option<Spanned<f64>>,
    pub(super) from_m: Option<Spanned<f64>>,
    pub(super) to_m: Option<Spanned<f64>>,
    pub(super) rate_mps: Option<Spanned<f64>>,
    pub(super) points: Option<Spanned<Vec<[f64; 2]>>>,
}
