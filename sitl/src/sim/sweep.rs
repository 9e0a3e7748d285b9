//! Parameter sweeps: every combination of a grid of daemon-parameter values flown on one
//! scenario and seed, and the results sorted by a metric. This is how the realistic preset
//! was tuned (`params/remus100.parm`). Owns the grid and the ordering; the runs are `run_with`.

use super::{Metrics, SimError, run_with};
use depthhold::params::ParamStore;
use depthhold_vehicle::scenario::Scenario;

/// One axis of a grid: a parameter and its values.
#[derive(Debug, Clone, PartialEq)]
pub struct GridAxis {
    pub name: String,
    pub values: Vec<f32>,
}

/// Parse `NAME=v1,v2,…` (the parameter must exist).
pub fn parse_grid(spec: &str, params: &ParamStore) -> Result<GridAxis, String> {
    let (name, list) = spec
        .split_once('=')
        .ok_or_else(|| format!("--grid {spec:?}: expected NAME=v1,v2,…"))?;
    let name = name.trim();
    if params.index_of(name).is_none() {
        return Err(format!("--grid {spec:?}: {name} is not a daemon parameter"));
    }
    let values = list
        .split(',')
        .map(|v| {
            v.trim()
                .parse::<f32>()
                .map_err(|_| format!("--grid {spec:?}: {v:?} is not a number"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    if values.is_empty() {
        return Err(format!("--grid {spec:?}: no values"));
    }
    Ok(GridAxis {
        name: name.to_string(),
        values,
    })
}

/// One grid point and what it gave (`Err`: the combination was refused by the parameter rules).
#[derive(Debug, Clone)]
pub struct SweepResult {
    pub values: Vec<(String, f32)>,
    pub outcome: Result<Metrics, String>,
}

/// The metric to sort by, smaller first; diverged and refused points go last. `settle_s` null
/// counts as infinite; `overshoot_pct` null as 0.
pub fn sort_key(m: &Metrics, key: &str) -> f64 {
    if m.diverged {
        return f64::INFINITY;
    }
    let v = match key {
        "rms_m" => m.rms_m,
        "max_abs_err_m" => m.max_abs_err_m,
        "final_err_m" => m.final_err_m.abs(),
        "steady_err_m" => m.steady_err_m.abs(),
        "overshoot_pct" => m.overshoot_pct.unwrap_or(0.0),
        "settle_s" => m.settle_s.unwrap_or(f64::INFINITY),
        "max_pitch_deg" => m.max_pitch_deg,
        "fin_sat_pct" => m.fin_sat_pct,
        "fin_std_deg" => m.fin_std_deg,
        "fin_rate_rms_dps" => m.fin_rate_rms_dps,
        _ => m.rms_m,
    };
    if v.is_nan() { f64::INFINITY } else { v }
}

/// The metric names `sort_key` knows.
pub const SORT_KEYS: &[&str] = &[
    "rms_m",
    "max_abs_err_m",
    "final_err_m",
    "steady_err_m",
    "overshoot_pct",
    "settle_s",
    "max_pitch_deg",
    "fin_sat_pct",
    "fin_std_deg",
    "fin_rate_rms_dps",
];

/// Fly every combination of `axes` on `scenario` (with `base` parameters), sorted by `key`.
pub fn sweep(
    scenario: &Scenario,
    base: &ParamStore,
    axes: &[GridAxis],
    key: &str,
) -> Result<Vec<SweepResult>, SimError> {
    let mut results = Vec::new();
    let total: usize = axes.iter().map(|a| a.values.len()).product();
    for n in 0..total {
        let mut rest = n;
        let mut values = Vec::with_capacity(axes.len());
        for axis in axes {
            values.push((axis.name.clone(), axis.values[rest % axis.values.len()]));
            rest /= axis.values.len();
        }
        let mut params = base.clone();
        let list: Vec<(usize, f32)> = values
            .iter()
            .map(|(name, v)| (params.index_of(name).expect("checked by parse_grid"), *v))
            .collect();
        let set = params.set_all(&list).map_err(|e| e.to_string());
        let outcome = match set {
            Ok(()) => match run_with(scenario, &params) {
                Ok(r) => Ok(r.metrics),
                Err(SimError::Pilot(e)) => Err(e.to_string()),
                Err(e) => return Err(e),
            },
            Err(e) => Err(e),
        };
        results.push(SweepResult { values, outcome });
    }
    results.sort_by(|a, b| {
        let k = |r: &SweepResult| {
            r.outcome
                .as_ref()
                .map_or(f64::INFINITY, |m| sort_key(m, key))
        };
        k(a).total_cmp(&k(b))
    });
    Ok(results)
}
