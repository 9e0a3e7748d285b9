//! The scenario's controller: the daemon's parameter files and overrides, the control rate and
//! the depth reference, each checked against the daemon's own rules.

use super::*;
use depthhold::params::key;

impl Ctx<'_> {
    pub(in crate::scenario) fn control(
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
        if !named(key::DH_SURF_PRESS.name()) {
            auto.push((key::DH_SURF_PRESS.name(), p.surface_hpa));
        }
        if !named(key::DH_SPEC_GRAV.name()) {
            auto.push((
                key::DH_SPEC_GRAV.name(),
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
            Some(v) => Some(self.rate("control_rate_hz", v, MAX_CONTROL_RATE_HZ)?),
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

    pub(super) fn reference(
        &self,
        r: &Spanned<ReferenceRepr>,
    ) -> Result<ReferenceSpec, ScenarioError> {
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
