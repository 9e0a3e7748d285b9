//! Trajectory 3 mapped: z_d = 10 + A sin(ω t) over a grid of amplitude A, frequency ω and
//! cruise speed u0, flown by the linearised law and the sin-law on both presets, to find where
//! (if anywhere) the paper's claim — the sin-law stays stable at large pitch where the
//! linearised law does not — is true on REMUS 100. Owns the grid, the scenario of a cell, the
//! verdict of a run (held, failed, looped, diverged) and the summary of the comparison; the
//! heat maps are `heatmap`'s.
//!
//! A run **holds** when it neither diverged nor looped and its RMS error against the sine
//! itself is at most [`FAIL_RMS_M`] — the Monte-Carlo study's line. It **loops** when |pitch|
//! reaches [`LOOP_PITCH_DEG`], and **diverges** when the simulator stopped it (|e| > 20 m,
//! or a state not finite) or its error grows without bound: the largest |e| over the last
//! third of the scoring window more than twice that over its first third, and over 1 m.

use super::montecarlo::{FAIL_RMS_M, LOOP_PITCH_DEG};
use super::paper::{LAWS, Preset};
use crate::sim::{SimRun, law_name};
use depthhold::control::Law;
use depthhold::params::key;
use std::fmt::Write as _;

/// The grid (full and `--quick`).
pub const AMPLITUDES_M: [f64; 10] = [0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0];
pub const OMEGAS_RAD_S: [f64; 10] = [0.02, 0.03, 0.05, 0.075, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4];
pub const SPEEDS_MPS: [f64; 3] = [1.0, 1.54, 2.0];
pub const QUICK_AMPLITUDES_M: [f64; 2] = [1.0, 5.0];
pub const QUICK_OMEGAS_RAD_S: [f64; 2] = [0.1, 0.3];
pub const QUICK_SPEEDS_MPS: [f64; 1] = [1.54];
/// The mean depth of the sine (m), and when scoring starts (s).
const MEAN_M: f64 = 10.0;
const SCORE_FROM_S: f64 = 30.0;
/// The initial pitch of a paper-preset run is clipped here (°): the start must not be a loop.
const MAX_START_PITCH_DEG: f64 = 80.0;

/// The axes of one map.
#[derive(Debug, Clone)]
pub struct Grid {
    pub amplitudes: Vec<f64>,
    pub omegas: Vec<f64>,
    pub speeds: Vec<f64>,
}

impl Grid {
    pub fn new(quick: bool) -> Self {
        if quick {
            Self {
                amplitudes: QUICK_AMPLITUDES_M.to_vec(),
                omegas: QUICK_OMEGAS_RAD_S.to_vec(),
                speeds: QUICK_SPEEDS_MPS.to_vec(),
            }
        } else {
            Self {
                amplitudes: AMPLITUDES_M.to_vec(),
                omegas: OMEGAS_RAD_S.to_vec(),
                speeds: SPEEDS_MPS.to_vec(),
            }
        }
    }

    /// Every case, presets outermost, then u0, A, ω, law.
    pub fn cases(&self) -> Vec<Case> {
        let mut out = Vec::new();
        for preset in Preset::ALL {
            for &u0 in &self.speeds {
                for &amplitude in &self.amplitudes {
                    for &omega in &self.omegas {
                        for law in LAWS {
                            out.push(Case {
                                preset,
                                u0,
                                amplitude,
                                omega,
                                law,
                            });
                        }
                    }
                }
            }
        }
        out
    }
}

/// One run of the map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Case {
    pub preset: Preset,
    pub u0: f64,
    pub amplitude: f64,
    pub omega: f64,
    pub law: Law,
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    Held,
    /// Bounded, but the RMS error is over the line.
    Failed,
    Looped,
    Diverged,
}

impl Verdict {
    pub fn holds(self) -> bool {
        self == Self::Held
    }

    /// Neither looped nor diverged.
    pub fn stable(self) -> bool {
        matches!(self, Self::Held | Self::Failed)
    }

    pub fn key(self) -> &'static str {
        match self {
            Self::Held => "held",
            Self::Failed => "failed",
            Self::Looped => "looped",
            Self::Diverged => "diverged",
        }
    }
}

/// What one case came to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    pub case: Case,
    pub rms_m: f64,
    pub max_pitch_deg: f64,
    pub fin_sat_pct: f64,
    pub verdict: Verdict,
}

impl Case {
    /// The pitch limit of the case's preset (°) under the daemon parameters `base` (the
    /// defaults, or those with `reproduce --set`'s overrides): the paper's law has none but the
    /// arcsin's.
    pub fn pitch_max_deg(&self, base: &depthhold::params::ParamStore) -> f64 {
        match self.preset {
            Preset::Paper => 90.0,
            Preset::Realistic => f64::from(base.get(key::DH_PITCH_MAX)),
        }
    }

    /// The case as a scenario file: the preset's trajectory-3 scenario with this sine and
    /// speed (DH_U0 and the plant's initial surge), anchored in `sitl/scenarios/`; the
    /// realistic preset's DH_DZ_MAX within the limits of `base` (see [`Self::pitch_max_deg`]).
    pub fn scenario_text(&self, base: &depthhold::params::ParamStore) -> String {
        let (a, w, u0) = (self.amplitude, self.omega, self.u0);
        let period = std::f64::consts::TAU / w;
        let duration = SCORE_FROM_S + (2.0 * period).clamp(120.0, 360.0);
        let mut t = String::new();
        let _ = writeln!(
            t,
            "# Trajectory-3 map: z_d = {MEAN_M} + {a} sin({w} t) at u0 = {u0} m/s, {}, {} \
             (written by `depthhold-sitl reproduce`).",
            self.preset.key(),
            law_name(self.law)
        );
        let _ = writeln!(
            t,
            "name = \"map-{}-{}-u{u0}-a{a}-w{w}\"",
            self.preset.key(),
            law_name(self.law)
        );
        let _ = writeln!(
            t,
            "duration_s = {duration:?}\nscore_from_s = {SCORE_FROM_S:?}\nseed = 1"
        );
        match self.preset {
            Preset::Paper => {
                // On the trajectory at t = 0: −u0 sin θ = ż_d(0) = A ω.
                let pitch = -(a * w / u0)
                    .min(MAX_START_PITCH_DEG.to_radians().sin())
                    .asin()
                    .to_degrees();
                let _ = writeln!(t, "params = [\"../../params/paper.parm\"]\n");
                let _ = writeln!(
                    t,
                    "[set]\nDH_LAW = {}\nDH_U0 = {u0:?}\n",
                    self.law.param_value()
                );
                let _ = writeln!(
                    t,
                    "[plant]\nmodel = \"remus100\"\ninitial = {{ depth_m = {MEAN_M:?}, u_mps = \
                     {u0:?}, pitch_deg = {pitch:?} }}\nfin_max_deg = 60.0\nfin_rate_dps = 0.0\n\
                     fin_lag_s = 0.0\n"
                );
            }
            Preset::Realistic => {
                let dz = f64::from(base.get(key::DH_DZ_MAX)).min(
                    u0 * self.pitch_max_deg(base).to_radians().sin()
                        - f64::from(base.get(key::DH_DBIAS_MAX))
                        - 0.02,
                );
                let _ = writeln!(t, "params = [\"../../params/remus100.parm\"]\n");
                let _ = writeln!(
                    t,
                    "[set]\nDH_LAW = {}\nDH_U0 = {u0:?}\nDH_DZ_MAX = {:?}\n",
                    self.law.param_value(),
                    f64::from(dz as f32)
                );
                let _ = writeln!(
                    t,
                    "[plant]\ninitial = {{ depth_m = {MEAN_M:?}, u_mps = {u0:?} }}\n"
                );
            }
        }
        let _ = writeln!(
            t,
            "[disturbance]\npitch_moment = {{ offset_nm = 3.0, uniform_nm = 4.0 }}\n"
        );
        let _ = write!(
            t,
            "[reference]\nkind = \"sine\"\ndepth_m = {MEAN_M:?}\namplitude_m = {a:?}\n\
             omega_rad_s = {w:?}\n{}",
            if self.preset == Preset::Paper {
                "raw = true\n"
            } else {
                ""
            }
        );
        t
    }

    /// Fly the case, with the overrides on its parameters.
    pub fn fly(&self, overrides: &super::overrides::Overrides) -> Result<Cell, super::StudyError> {
        let name = format!(
            "map {} {} u0 {} A {} ω {}",
            self.preset.key(),
            law_name(self.law),
            self.u0,
            self.amplitude,
            self.omega
        );
        let scenario = super::parse(
            &self.scenario_text(&overrides.on_defaults()),
            &super::scenario_file("map"),
            &name,
            overrides,
        )?;
        let run = super::fly(&scenario, &scenario.control.params, &name)?;
        Ok(Cell {
            case: *self,
            rms_m: run.metrics.rms_m,
            max_pitch_deg: run.metrics.max_pitch_deg,
            fin_sat_pct: run.metrics.fin_sat_pct,
            verdict: verdict(&run),
        })
    }
}

/// Whether the error grows without bound: the largest |e| over the last third of the scoring
/// window more than twice that over the first third, and over 1 m.
fn grows(run: &SimRun) -> bool {
    let scored: Vec<f64> = run
        .rows
        .iter()
        .filter(|r| r.t >= run.score_from_s)
        .map(|r| r.error().abs())
        .collect();
    let third = scored.len() / 3;
    if third == 0 {
        return false;
    }
    let max = |s: &[f64]| s.iter().copied().fold(0.0, f64::max);
    let (early, late) = (max(&scored[..third]), max(&scored[scored.len() - third..]));
    late > 1.0 && late > 2.0 * early
}

/// The verdict of one run.
pub fn verdict(run: &SimRun) -> Verdict {
    let m = &run.metrics;
    if m.diverged || !m.rms_m.is_finite() || grows(run) {
        Verdict::Diverged
    } else if m.max_pitch_deg >= LOOP_PITCH_DEG {
        Verdict::Looped
    } else if m.rms_m > FAIL_RMS_M {
        Verdict::Failed
    } else {
        Verdict::Held
    }
}

pub const CSV_HEADER: &str =
    "preset,u0_mps,amplitude_m,omega_rad_s,law,rms_m,max_pitch_deg,fin_sat_pct,verdict";

pub fn csv_line(c: &Cell) -> String {
    let k = &c.case;
    format!(
        "{},{},{},{},{},{:.5},{:.2},{:.2},{}",
        k.preset.key(),
        k.u0,
        k.amplitude,
        k.omega,
        law_name(k.law),
        c.rms_m,
        c.max_pitch_deg,
        c.fin_sat_pct,
        c.verdict.key()
    )
}

/// The two laws' cells at one point of the grid, linearised first.
pub fn pairs(cells: &[Cell]) -> Vec<(Cell, Cell)> {
    cells
        .chunks_exact(2)
        .filter(|p| p[0].case.law == LAWS[0] && p[1].case.law == LAWS[1])
        .map(|p| (p[0], p[1]))
        .collect()
}

/// The comparison on one preset, over every u0.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MapSummary {
    /// Points of the grid.
    pub cells: usize,
    pub both_hold: usize,
    pub both_fail: usize,
    /// The sin-law holds and the linearised law does not (the paper's claim), and the reverse.
    pub only_sin: usize,
    pub only_lin: usize,
    /// Both hold and one law's RMS is at most 0.8 of the other's.
    pub sin_better: usize,
    pub lin_better: usize,
    /// Where both hold with the sin-law's pitch at or past [`LARGE_PITCH_DEG`]: how many
    /// points, and the median and largest RMS ratio linearised / sin-law there.
    pub large_pitch: usize,
    pub large_pitch_median_ratio: f64,
    pub large_pitch_max_ratio: f64,
    /// Where the points that only the sin-law holds are, in words (u0, A ω / u0, pitch), and
    /// those only the linearised law holds.
    pub band: String,
    pub lin_band: String,
    /// Where the linearised law tracks better, in words.
    pub lin_better_band: String,
}

/// The pitch (°) from which a point counts as large-pitch.
pub const LARGE_PITCH_DEG: f64 = 30.0;
/// One law is better than the other where its RMS is at most this share of the other's.
pub const BETTER: f64 = 0.8;

/// Where `points` lie, in words.
fn band(points: &[Cell]) -> String {
    if points.is_empty() {
        return "none".into();
    }
    let ratio = |c: &Cell| c.case.amplitude * c.case.omega / c.case.u0;
    let (lo, hi) = points
        .iter()
        .map(ratio)
        .fold((f64::INFINITY, 0.0f64), |(a, b), r| (a.min(r), b.max(r)));
    let pitch = points.iter().map(|c| c.max_pitch_deg).fold(0.0, f64::max);
    let mut speeds: Vec<String> = points.iter().map(|c| format!("{}", c.case.u0)).collect();
    speeds.dedup();
    let span = if hi - lo < 5e-3 {
        format!("A ω / u0 = {lo:.2}")
    } else {
        format!("A ω / u0 {lo:.2}–{hi:.2}")
    };
    format!(
        "{span}, pitch up to {pitch:.0}°, u0 {} m/s",
        speeds.join(", ")
    )
}

/// Sum up `preset`'s points.
pub fn summarise(cells: &[Cell], preset: Preset) -> MapSummary {
    let mut s = MapSummary::default();
    let (mut claim, mut reverse, mut large) = (Vec::new(), Vec::new(), Vec::new());
    let mut lin_better = Vec::new();
    for (lin, sin) in pairs(cells)
        .into_iter()
        .filter(|(l, _)| l.case.preset == preset)
    {
        s.cells += 1;
        match (lin.verdict.holds(), sin.verdict.holds()) {
            (true, true) => {
                s.both_hold += 1;
                let ratio = lin.rms_m / sin.rms_m;
                s.sin_better += usize::from(ratio >= 1.0 / BETTER);
                if ratio <= BETTER {
                    s.lin_better += 1;
                    lin_better.push(lin);
                }
                if sin.max_pitch_deg >= LARGE_PITCH_DEG {
                    large.push(ratio);
                }
            }
            (false, false) => s.both_fail += 1,
            (false, true) => {
                s.only_sin += 1;
                claim.push(sin);
            }
            (true, false) => {
                s.only_lin += 1;
                reverse.push(lin);
            }
        }
    }
    s.large_pitch = large.len();
    s.large_pitch_median_ratio = super::montecarlo::quantile(&large, 0.5);
    s.large_pitch_max_ratio = large.iter().copied().fold(f64::NAN, f64::max);
    s.band = band(&claim);
    s.lin_band = band(&reverse);
    s.lin_better_band = band(&lin_better);
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use depthhold::params::ParamStore;

    fn cell(amplitude: f64, law: Law, rms_m: f64, verdict: Verdict) -> Cell {
        Cell {
            case: Case {
                preset: Preset::Paper,
                u0: 1.54,
                amplitude,
                omega: 0.1,
                law,
            },
            rms_m,
            max_pitch_deg: 40.0,
            fin_sat_pct: 0.0,
            verdict,
        }
    }

    #[test]
    fn the_summary_counts_where_the_laws_part() {
        let (lin, sin) = (Law::Linearised, Law::Backstepping);
        let cells = [
            cell(1.0, lin, 0.02, Verdict::Held),
            cell(1.0, sin, 0.01, Verdict::Held),
            cell(2.0, lin, 3.0, Verdict::Looped),
            cell(2.0, sin, 0.2, Verdict::Held),
            cell(3.0, lin, 0.3, Verdict::Held),
            cell(3.0, sin, 0.9, Verdict::Failed),
            cell(4.0, lin, 9.0, Verdict::Diverged),
            cell(4.0, sin, 9.0, Verdict::Looped),
        ];
        let s = summarise(&cells, Preset::Paper);
        assert_eq!(
            (s.cells, s.both_hold, s.both_fail, s.only_sin, s.only_lin),
            (4, 1, 1, 1, 1)
        );
        assert_eq!((s.sin_better, s.lin_better, s.large_pitch), (1, 0, 1));
        assert_eq!(s.large_pitch_median_ratio, 2.0);
        assert!(s.band.contains("A ω / u0 = 0.13"), "{}", s.band);
        assert_eq!(summarise(&cells, Preset::Realistic).cells, 0);
    }

    #[test]
    fn a_cell_scenario_starts_on_the_trajectory_and_caps_a_slow_reference() {
        let paper = Case {
            preset: Preset::Paper,
            u0: 1.0,
            amplitude: 5.0,
            omega: 0.1,
            law: Law::Backstepping,
        };
        let pitch = |c: &Case| -> f64 {
            let text = c.scenario_text(&ParamStore::daemon());
            let tail = text.split("pitch_deg = ").nth(1).expect("a start pitch");
            tail.split(' ').next().unwrap().parse().unwrap()
        };
        // −u0 sin θ = A ω = 0.5: θ = −30°.
        assert!((pitch(&paper) + 30.0).abs() < 1e-9, "{}", pitch(&paper));
        assert!(
            paper
                .scenario_text(&ParamStore::daemon())
                .contains("raw = true")
        );
        let fast = Case {
            amplitude: 8.0,
            omega: 0.4,
            ..paper
        };
        assert!((pitch(&fast) + MAX_START_PITCH_DEG).abs() < 1e-9);
        let slow = Case {
            preset: Preset::Realistic,
            ..paper
        };
        // DH_DZ_MAX + DH_DBIAS_MAX below u0 sin 30° = 0.5 m/s (Lemma 1).
        assert!(
            slow.scenario_text(&ParamStore::daemon())
                .contains("DH_DZ_MAX = 0.23"),
            "{}",
            slow.scenario_text(&ParamStore::daemon())
        );
    }
}
