//! The paper's experiment (Li & Lee 2005, §4.3): trajectories 1–3 of (47) flown by the
//! linearised law (44)–(46) and the sin-law on REMUS 100, in the paper preset and in the
//! realistic one; V3 of (33) along the sin-law's paper-preset runs. Owns the twelve runs and
//! the Lyapunov measure; the verdicts on the paper's claims are `claims`', the figures
//! `figures`', the words the report's.

use crate::sim::{SimRun, law_name};
use depthhold::control::backstepping::BacksteppingConfig;
use depthhold::control::{Law, N_PHI};
use depthhold::params::ParamStore;
use depthhold::params::key;
use std::path::PathBuf;

/// The two presets of docs/architecture.md: the paper's experiment on REMUS, and REMUS as it would fly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Preset {
    Paper,
    Realistic,
}

impl Preset {
    pub const ALL: [Self; 2] = [Self::Paper, Self::Realistic];

    pub fn key(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::Realistic => "realistic",
        }
    }

    pub fn label(self) -> &'static str {
        match self {
            Self::Paper => "paper preset (±60° ideal fins, the paper's gains, raw trajectory)",
            Self::Realistic => {
                "realistic preset (±15° fins with lag and slew, noisy sensors, the daemon's defaults)"
            }
        }
    }
}

/// The laws compared, in the paper's order: Fig 3 is the linearised law, Fig 4 the sin-law.
pub const LAWS: [Law; 2] = [Law::Linearised, Law::Backstepping];
/// The trajectories of (47).
pub const TRAJECTORIES: [usize; 3] = [1, 2, 3];

/// The shipped scenario of a preset and trajectory, e.g. `sitl/scenarios/paper-traj3.toml`.
pub fn scenario_path(preset: Preset, trajectory: usize) -> PathBuf {
    super::scenario_file(&format!("{}-traj{trajectory}", preset.key()))
}

/// One preset's six runs: `runs[trajectory − 1][law]` in [`LAWS`] order.
pub struct PaperRuns {
    pub preset: Preset,
    pub runs: Vec<[SimRun; 2]>,
    /// The preset's daemon parameters (trajectory 1's scenario).
    pub params: ParamStore,
}

impl PaperRuns {
    pub fn run(&self, trajectory: usize, law: Law) -> &SimRun {
        let k = LAWS.iter().position(|l| *l == law).unwrap_or(0);
        &self.runs[trajectory - 1][k]
    }
}

/// Fly trajectories 1–3 with both laws on `preset`'s shipped scenarios, at their seed, with
/// the overrides on their parameters.
pub fn fly(
    preset: Preset,
    overrides: &super::overrides::Overrides,
) -> Result<PaperRuns, super::StudyError> {
    let mut runs = Vec::new();
    let mut params = ParamStore::daemon();
    for trajectory in TRAJECTORIES {
        let scenario = super::load(&scenario_path(preset, trajectory), overrides)?;
        if trajectory == 1 {
            params = scenario.control.params.clone();
        }
        let fly_law = |law: Law| {
            let mut params = scenario.control.params.clone();
            let _ = params.set(key::DH_LAW, law.param_value() as f32);
            let name = format!("{}-traj{trajectory} {}", preset.key(), law_name(law));
            super::fly(&scenario, &params, &name)
        };
        runs.push([fly_law(LAWS[0])?, fly_law(LAWS[1])?]);
    }
    Ok(PaperRuns {
        preset,
        runs,
        params,
    })
}

/// V3 of (33) along a run of the sin-law, tick by tick.
#[derive(Debug, Clone, PartialEq)]
pub struct Lyapunov {
    /// Share of ticks (after the first second) at which V3 rose (%).
    pub rises_pct: f64,
    /// V3 at the first engaged tick, its largest value from the scoring window's start, and
    /// its value at the end.
    pub v_start: f64,
    pub v_max_scored: f64,
    pub v_end: f64,
    /// The largest tracking part ½x1² + ½x2² + ½ m_q x3² from the scoring window's start.
    pub error_part_max_scored: f64,
}

/// Θ of the paper preset: its Θ0 (the DH_TH0_* defaults) is half of REMUS's true Θ
/// (params/paper.parm, docs/reference/auv-model.md §5.4).
pub fn theta_true(params: &ParamStore) -> [f64; N_PHI] {
    BacksteppingConfig::from_params(params)
        .adaptation
        .theta0
        .map(|v| 2.0 * v)
}

/// `V3 = ½x1² + ½x2² + ½ m_q x3² + ½ Θ̃ᵀΘ̃` (33) (Γ = I) along `run`, with the law's own x1,
/// x2, x3 and Θ̂ of each tick.
pub fn lyapunov(run: &SimRun, m_q: f64, theta: &[f64; N_PHI]) -> Lyapunov {
    let rows = || {
        run.rows
            .iter()
            .filter(|r| r.x1.is_finite() && r.x2.is_finite() && r.x3.is_finite())
    };
    let error_part = |r: &crate::sim::Row| 0.5 * (r.x1 * r.x1 + r.x2 * r.x2 + m_q * r.x3 * r.x3);
    let v: Vec<(f64, f64)> = rows()
        .map(|r| {
            let tilde: f64 = r
                .theta_hat
                .iter()
                .zip(theta)
                .map(|(h, t)| (t - h) * (t - h))
                .sum();
            (r.t, error_part(r) + 0.5 * tilde)
        })
        .collect();
    let start = v.first().map_or(0.0, |p| p.0) + 1.0;
    let steps: Vec<bool> = v
        .windows(2)
        .filter(|w| w[0].0 >= start)
        .map(|w| w[1].1 > w[0].1 * (1.0 + 1e-12))
        .collect();
    Lyapunov {
        rises_pct: 100.0 * steps.iter().filter(|r| **r).count() as f64 / steps.len().max(1) as f64,
        v_start: v.first().map_or(f64::NAN, |p| p.1),
        v_max_scored: v
            .iter()
            .filter(|p| p.0 >= run.score_from_s)
            .map(|p| p.1)
            .fold(f64::NAN, f64::max),
        v_end: v.last().map_or(f64::NAN, |p| p.1),
        error_part_max_scored: rows()
            .filter(|r| r.t >= run.score_from_s)
            .map(error_part)
            .fold(f64::NAN, f64::max),
    }
}
