//! The scenario's world and sensors: the seafloor, the rangefinder, the timed faults and the
//! sensor suite, each from its section of the file with its range checks.

use super::*;

impl Ctx<'_> {
    /// `[bathymetry]`: every key the kind takes and none it does not, each finite.
    pub(super) fn bathymetry(
        &self,
        b: &Spanned<BathymetryRepr>,
    ) -> Result<Bathymetry, ScenarioError> {
        let r = b.get_ref();
        let kind = r.kind.get_ref().as_str();
        let fields: [(&str, &Option<Spanned<f64>>); 7] = [
            ("depth_m", &r.depth_m),
            ("at_m", &r.at_m),
            ("slope", &r.slope),
            ("end_m", &r.end_m),
            ("step_m", &r.step_m),
            ("amplitude_m", &r.amplitude_m),
            ("wavelength_m", &r.wavelength_m),
        ];
        let wanted: &[&str] = match kind {
            "flat" => &["depth_m"],
            "slope" => &["depth_m", "at_m", "slope"],
            "step" => &["depth_m", "at_m", "step_m"],
            "ripple" => &["depth_m", "amplitude_m", "wavelength_m"],
            other => {
                return Err(self.value(
                    r.kind.span(),
                    "bathymetry.kind",
                    format!("{other:?} is not one of \"flat\", \"slope\", \"step\", \"ripple\""),
                ));
            }
        };
        let optional = |name: &str| kind == "slope" && name == "end_m";
        for (name, value) in &fields {
            let expected = wanted.contains(name);
            match value {
                _ if optional(name) => {}
                Some(v) if !expected => {
                    return Err(self.value(
                        v.span(),
                        &format!("bathymetry.{name}"),
                        format!(
                            "does not apply to kind = \"{kind}\" (it takes {}{}, and heading_deg)",
                            wanted.join(", "),
                            if kind == "slope" { ", end_m" } else { "" }
                        ),
                    ));
                }
                None if expected => {
                    return Err(self.value(
                        b.span(),
                        &format!("bathymetry.{name}"),
                        format!("is required for kind = \"{kind}\""),
                    ));
                }
                _ => {}
            }
        }
        let get = |v: &Option<Spanned<f64>>, key: &str| -> Result<f64, ScenarioError> {
            match v {
                Some(v) => self.finite(&format!("bathymetry.{key}"), v),
                None => Ok(0.0),
            }
        };
        let depth_m = get(&r.depth_m, "depth_m")?;
        let profile = match kind {
            "flat" => Profile::Flat,
            "slope" => Profile::Slope {
                at_m: get(&r.at_m, "at_m")?,
                slope: get(&r.slope, "slope")?,
                end_m: match &r.end_m {
                    Some(v) => Some(self.finite("bathymetry.end_m", v)?),
                    None => None,
                },
            },
            "step" => Profile::Step {
                at_m: get(&r.at_m, "at_m")?,
                step_m: get(&r.step_m, "step_m")?,
            },
            _ => Profile::Ripple {
                amplitude_m: get(&r.amplitude_m, "amplitude_m")?,
                wavelength_m: get(&r.wavelength_m, "wavelength_m")?,
            },
        };
        let heading_deg = get(&r.heading_deg, "heading_deg")?;
        let bathymetry = Bathymetry {
            depth_m,
            heading_rad: heading_deg.to_radians(),
            profile,
        };
        bathymetry.validate().map_err(|e| {
            let span = fields
                .iter()
                .find(|(name, _)| *name == e.key)
                .and_then(|(_, v)| v.as_ref().map(Spanned::span))
                .unwrap_or_else(|| b.span());
            self.value(span, &format!("bathymetry.{}", e.key), e.rule)
        })?;
        Ok(bathymetry)
    }

    /// `[rangefinder]`: the defaults of [`RangefinderConfig`] where a key is absent; fitted
    /// when the table is there or the scenario has a seafloor, unless `enabled = false`.
    pub(super) fn rangefinder(
        &self,
        r: Option<&Spanned<RangefinderRepr>>,
        seafloor: bool,
    ) -> Result<Option<RangefinderConfig>, ScenarioError> {
        let Some(r) = r else {
            return Ok(seafloor.then(RangefinderConfig::default));
        };
        let rr = r.get_ref();
        if rr.enabled.as_ref().is_some_and(|e| !*e.get_ref()) {
            return Ok(None);
        }
        let mut c = RangefinderConfig::default();
        let probability = |key: &str, v: &Spanned<f64>| {
            let x = *v.get_ref();
            if (0.0..=1.0).contains(&x) {
                Ok(x)
            } else {
                Err(self.value(v.span(), key, format!("{x} must be a probability in 0…1")))
            }
        };
        if let Some(v) = &rr.max_m {
            c.max_m = self.positive("rangefinder.max_m", v)?;
        }
        if let Some(v) = &rr.min_m {
            c.min_m = self.non_negative("rangefinder.min_m", v)?;
        }
        if c.min_m >= c.max_m {
            let span = rr
                .min_m
                .as_ref()
                .or(rr.max_m.as_ref())
                .map_or_else(|| r.span(), Spanned::span);
            return Err(self.value(
                span,
                "rangefinder.min_m",
                format!("{} must be below max_m ({})", c.min_m, c.max_m),
            ));
        }
        if let Some(v) = &rr.noise_m {
            c.noise_m = self.non_negative("rangefinder.noise_m", v)?;
        }
        if let Some(v) = &rr.latency_s {
            c.latency_s = self.non_negative("rangefinder.latency_s", v)?;
        }
        if let Some(v) = &rr.rate_hz {
            c.rate_hz = self.rate("rangefinder.rate_hz", v, MAX_SENSOR_RATE_HZ)?;
        }
        if let Some(v) = &rr.dropout {
            c.dropout = probability("rangefinder.dropout", v)?;
        }
        if let Some(v) = &rr.outlier_rate {
            c.outlier_rate = probability("rangefinder.outlier_rate", v)?;
        }
        if let Some(v) = &rr.outlier_m {
            c.outlier_m = self.non_negative("rangefinder.outlier_m", v)?;
        }
        Ok(Some(c))
    }

    /// `[[faults]]`, in time order (names and values are checked against the SITL's table
    /// where a SITL is set up: this module does not know it).
    pub(super) fn faults(&self, r: &[FaultRepr]) -> Result<Vec<TimedSet>, ScenarioError> {
        let mut out = Vec::new();
        for f in r {
            let at_s = self.non_negative("faults.at_s", &f.at_s)?;
            for (key, value) in &f.set {
                let name = key.get_ref().clone();
                let value = self.number(&format!("faults.set.{name}"), value)?;
                let at = self.at(Some(key.span()));
                out.push(TimedSet {
                    at_s,
                    name,
                    value,
                    at,
                });
            }
        }
        out.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        Ok(out)
    }

    pub(super) fn sensors(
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
            Some(x) if !(x.is_finite() && x > 0.0 && x <= MAX_SENSOR_RATE_HZ) => Err(fail(
                key,
                format!("{x} must be a positive number up to {MAX_SENSOR_RATE_HZ} Hz"),
            )),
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
}
