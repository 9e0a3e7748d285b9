//! The Monte-Carlo robustness study: perturbed REMUS 100s flown by each law on three
//! references, all drawn from one seed with the same draws for every law. Owns the
//! perturbation, the scenario text of a draw (which is also the replay file of a worst draw),
//! the verdict of a run and the statistics; the runs themselves are `sim::run`.
//!
//! One draw perturbs, independently:
//! - every hydrodynamic coefficient of the model (added mass, damping, lift, fins — not the
//!   propeller's nor the rigid body's) by a factor from U(0.7, 1.3);
//! - the buoyancy, B − W from U(−10, +10) N;
//! - a horizontal current of U(0, 0.5) m/s in a direction from U(0, 360°);
//! - the paper's pitch-moment disturbance, 3 − 4 rand() N m drawn every tick (Li & Lee 2005,
//!   §4.2), scaled by k from U(0, 1) and of either sign: (−k, 3k] or (−3k, k] N m;
//! - the fin lag, U(0, 0.2) s;
//! - the cruise speed, U(0.8, 2.2) m/s — the whole envelope: DH_U0 alone (the surge loop holds
//!   it, the law designs with it, and the daemon lowers the dive rate and d̂'s bound it has in
//!   force where Lemma 1 needs it for a slow vehicle);
//! - the seed of the sensor noise.
//!
//! The sine and the ramp start from the draw's level trim at their first depth (w, pitch,
//! thrust; `feasibility`'s trim), the dive from rest at the surface. Each draw on each
//! reference is labelled by the trim solver (`feasibility::Class`) before it is flown.
//!
//! A run **fails** when it diverged (|e| passed 20 m or the state was not finite), looped
//! (|pitch| reached [`LOOP_PITCH_DEG`]: Euler pitch cannot read past 90°, a loop's top), or its
//! RMS error exceeds [`FAIL_RMS_M`] against the reference as given and, unless the daemon's rate
//! limit allows that reference, against the shaped one too (what the rate limits let the
//! vehicle fly): flying the reference as given within the bound is more than was asked.

use super::StudyError;
use super::feasibility::{self, Class, Feasibility};
use super::overrides::Overrides;
use crate::sim::law_name;
use depthhold::control::{Law, RefLimits, ReferenceGenerator};
use depthhold_vehicle::plant::trim_level_flight;
use depthhold_vehicle::rng::Rng;
use depthhold_vehicle::scenario::Scenario;
use std::fmt::Write as _;
use std::path::Path;

/// RMS error (m) above which a run counts as failed.
pub const FAIL_RMS_M: f64 = 0.5;
/// |pitch| (°) at which a run counts as looped.
pub const LOOP_PITCH_DEG: f64 = 85.0;
/// The cruise speeds drawn from (m/s): the envelope the law is built for.
pub const SPEEDS: (f64, f64) = (0.8, 2.2);
/// Coefficients of the model that are not the hull's hydrodynamics: left as they are.
const NOT_HYDRODYNAMIC: [&str; 4] = ["X_prop", "X_nabsn", "K_prop", "K_nabsn"];
/// The laws, in the order of every table.
pub const LAWS: [Law; 3] = [Law::Backstepping, Law::Linearised, Law::Pid];

/// The three references of the study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Reference {
    /// 0 → 10 m from the surface (realistic-dive).
    Dive,
    /// 10 + 5 sin(0.1 t) (realistic-traj2).
    Sine,
    /// 2 → 30 m at 0.3 m/s.
    Ramp,
}

impl Reference {
    pub const ALL: [Self; 3] = [Self::Dive, Self::Sine, Self::Ramp];

    /// Short name, for files.
    pub fn key(self) -> &'static str {
        match self {
            Self::Dive => "dive",
            Self::Sine => "sine",
            Self::Ramp => "ramp",
        }
    }

    /// What it is, for tables.
    pub fn label(self) -> &'static str {
        match self {
            Self::Dive => "0 → 10 m dive from the surface",
            Self::Sine => "10 + 5 sin(0.1 t)",
            Self::Ramp => "ramp 2 → 30 m at 0.3 m/s",
        }
    }

    /// The rate it asks (m/s; the dive's is the limit in force) and whether it climbs too.
    fn rate(self, scenario: &Scenario) -> (f64, bool) {
        match self {
            Self::Dive => (feasibility::dive_rate_in_force(scenario), false),
            Self::Sine => (0.5, true),
            Self::Ramp => (0.3, false),
        }
    }

    /// Duration, scoring start, initial depth (None: afloat at the surface) and the
    /// `[reference]` table.
    fn setup(self) -> (f64, f64, Option<f64>, &'static str) {
        match self {
            Self::Dive => (200.0, 60.0, None, "kind = \"hold\"\ndepth_m = 10.0\n"),
            Self::Sine => (
                200.0,
                60.0,
                Some(10.0),
                "kind = \"sine\"\ndepth_m = 10.0\namplitude_m = 5.0\nomega_rad_s = 0.1\n",
            ),
            Self::Ramp => (
                150.0,
                30.0,
                Some(2.0),
                "kind = \"ramp\"\nfrom_m = 2.0\nto_m = 30.0\nrate_mps = 0.3\n",
            ),
        }
    }
}

/// A force or moment derivative (`X_…` to `N_…`) that is not the propeller's.
fn is_hydrodynamic(name: &str) -> bool {
    let b = name.as_bytes();
    b.len() > 2 && b"XYZKMN".contains(&b[0]) && b[1] == b'_' && !NOT_HYDRODYNAMIC.contains(&name)
}

/// One perturbed vehicle and world.
#[derive(Debug, Clone, PartialEq)]
pub struct Draw {
    pub index: usize,
    /// Factor of each hydrodynamic coefficient, in the model's order.
    pub scale: Vec<(String, f64)>,
    pub buoyancy_n: f64,
    pub current_ned_mps: [f64; 2],
    pub pitch_offset_nm: f64,
    pub pitch_uniform_nm: f64,
    pub fin_lag_s: f64,
    pub u0_mps: f64,
    pub noise_seed: u64,
}

impl Draw {
    /// Draw `index` of the study named by `seed` (independent of every other draw).
    pub fn new(seed: u64, index: usize, coefficients: &[&str]) -> Self {
        let mut rng = Rng::stream(seed, index as u64);
        let scale = coefficients
            .iter()
            .filter(|name| is_hydrodynamic(name))
            .map(|name| (name.to_string(), rng.uniform_range(0.7, 1.3)))
            .collect();
        let buoyancy_n = rng.uniform_range(-10.0, 10.0);
        let speed = rng.uniform_range(0.0, 0.5);
        let heading = rng.uniform_range(0.0, std::f64::consts::TAU);
        let k = rng.uniform();
        // k (3 − 4 rand) or −k (3 − 4 rand), written as offset − uniform·rand.
        let pitch_offset_nm = if rng.chance(0.5) { 3.0 * k } else { k };
        let pitch_uniform_nm = 4.0 * k;
        let fin_lag_s = rng.uniform_range(0.0, 0.2);
        let u0_mps = rng.uniform_range(SPEEDS.0, SPEEDS.1);
        let noise_seed = rng.next_u64() >> 11;
        Self {
            index,
            scale,
            buoyancy_n,
            current_ned_mps: [speed * heading.cos(), speed * heading.sin()],
            pitch_offset_nm,
            pitch_uniform_nm,
            fin_lag_s,
            u0_mps,
            noise_seed,
        }
    }

    /// The scenario file of this draw flown by `law` on `reference`, from `start` (at rest
    /// level when `None`): the daemon's defaults (the realistic preset) with the draw's
    /// overrides. Numbers are written in Rust's shortest round-trip form, so the file replays
    /// the run exactly.
    fn text_from(
        &self,
        seed: u64,
        reference: Reference,
        law: Law,
        start: Option<&Start>,
    ) -> String {
        let (duration, score_from, depth, table) = reference.setup();
        let mut t = String::new();
        let name = format!("mc-{}-{}-{}", law_name(law), reference.key(), self.index);
        let _ = writeln!(
            t,
            "# Monte-Carlo draw {} of seed {seed}: {} flown by {} (written by `depthhold-sitl reproduce`).",
            self.index,
            reference.label(),
            law_name(law)
        );
        let _ = writeln!(t, "name = \"{name}\"");
        let _ = writeln!(
            t,
            "duration_s = {duration:?}\nscore_from_s = {score_from:?}"
        );
        let _ = writeln!(t, "seed = {}\n", self.noise_seed);
        let _ = writeln!(t, "[set]\nDH_LAW = {}", law.param_value());
        let _ = writeln!(t, "DH_U0 = {:?}\n", f64::from(self.u0_mps as f32));
        let _ = writeln!(t, "[plant]\nbuoyancy_n = {:?}", self.buoyancy_n);
        let _ = writeln!(t, "fin_lag_s = {:?}", self.fin_lag_s);
        let initial = match (depth, start) {
            (Some(d), Some(s)) => format!(
                "{{ depth_m = {d:?}, u_mps = {:?}, w_mps = {:?}, pitch_deg = {:?}, thrust_n = {:?} }}",
                self.u0_mps, s.w_mps, s.pitch_deg, s.thrust_n
            ),
            (Some(d), None) => format!("{{ depth_m = {d:?}, u_mps = {:?} }}", self.u0_mps),
            (None, _) => format!("{{ u_mps = {:?} }}", self.u0_mps),
        };
        let _ = writeln!(t, "initial = {initial}\n\n[plant.scale]");
        for (name, factor) in &self.scale {
            let _ = writeln!(t, "{name} = {factor:?}");
        }
        let [north, east] = self.current_ned_mps;
        let _ = writeln!(
            t,
            "\n[disturbance]\ncurrent_ned_mps = [{north:?}, {east:?}, 0.0]"
        );
        let _ = writeln!(
            t,
            "pitch_moment = {{ offset_nm = {:?}, uniform_nm = {:?} }}\n",
            self.pitch_offset_nm, self.pitch_uniform_nm
        );
        let _ = write!(t, "[reference]\n{table}");
        t
    }
}

/// Where a run starts: the level trim at its first depth.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Start {
    w_mps: f64,
    pitch_deg: f64,
    thrust_n: f64,
}

/// The scenario file of `draw` flown by `law` on `reference` (the worst draws' replay files):
/// the sine and the ramp from the draw's level trim at their first depth, when there is one
/// with the nose within 45° (beyond the fins' travel too: the attitude it asks is where the
/// draw starts); else at rest, level.
pub fn scenario_text(
    seed: u64,
    draw: &Draw,
    reference: Reference,
    law: Law,
) -> Result<String, StudyError> {
    let at_rest = draw.text_from(seed, reference, law, None);
    let (_, _, depth, _) = reference.setup();
    let Some(depth) = depth else {
        return Ok(at_rest);
    };
    let s = super::parse(
        &at_rest,
        anchor(),
        &run_name(draw, reference),
        &Overrides::none(),
    )?;
    let v = &s.vehicle;
    let trim = depthhold_vehicle::plant::Plant::new(v.model.clone(), v.plant, v.initial)
        .ok()
        .and_then(|plant| {
            let calm = depthhold_vehicle::plant::Environment {
                current_ned_m_s: nalgebra::Vector3::zeros(),
                moment_noise_std_nm: nalgebra::Vector3::zeros(),
                ..v.environment
            };
            // At the water speed the surge loop's ground speed leaves (the vehicle heads north).
            let water = draw.u0_mps - draw.current_ned_mps[0];
            trim_level_flight(&plant, water, depth, &calm).ok()
        })
        // A trim at a crawl can converge on a nonsense branch (the nose past the vertical).
        .filter(|t| t.pitch_rad.abs() < 45f64.to_radians());
    Ok(match trim {
        Some(t) => draw.text_from(
            seed,
            reference,
            law,
            Some(&Start {
                w_mps: t.w_m_s,
                pitch_deg: t.pitch_rad.to_degrees(),
                thrust_n: t.thrust_n,
            }),
        ),
        None => at_rest,
    })
}

/// The file generated scenarios are parsed as (their parameter files are named from there).
fn anchor() -> &'static Path {
    Path::new("montecarlo.toml")
}

/// What one run of one law on one draw and reference came to.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub draw: usize,
    pub reference: Reference,
    pub law: Law,
    pub rms_m: f64,
    pub max_abs_err_m: f64,
    pub max_pitch_deg: f64,
    pub diverged: bool,
    /// RMS error against the shaped reference (m).
    pub rms_shaped_m: f64,
    /// What the trim solver said of the draw on this reference.
    pub feasibility: Feasibility,
}

impl Outcome {
    pub fn class(&self) -> Class {
        self.feasibility.class
    }

    pub fn looped(&self) -> bool {
        self.max_pitch_deg >= LOOP_PITCH_DEG
    }

    /// Failed: diverged, looped, or more than [`FAIL_RMS_M`] RMS off the reference as given
    /// where the daemon's rate limit lets it be flown as given, and otherwise off both it and
    /// the shaped reference (the reference generator's at DH_U0's limits, which the rate limits
    /// let the vehicle fly): a run that flies the reference as given within the bound has done
    /// more than was asked of it (a daemon that raised its speed, `DH_SPD_AUTO`, flies the
    /// faster reference and is ahead of the shaped one). A score that could not be made (NaN)
    /// fails.
    pub fn failed(&self) -> bool {
        let over = |rms: f64| rms.is_nan() || rms > FAIL_RMS_M;
        self.broke_down()
            || (over(self.rms_m)
                && (self.feasibility.within_rate_limit() || over(self.rms_shaped_m)))
    }

    /// Failed against the reference as given (a sine faster than a slow vehicle may dive
    /// fails here for every law, however well the shaped one is flown).
    pub fn failed_as_given(&self) -> bool {
        self.broke_down() || self.rms_m.is_nan() || self.rms_m > FAIL_RMS_M
    }

    fn broke_down(&self) -> bool {
        self.diverged || self.looped()
    }

    /// The error that ranks runs: infinite for a run that diverged.
    pub fn severity(&self) -> f64 {
        if self.diverged {
            f64::INFINITY
        } else {
            self.rms_m
        }
    }
}

/// The scenario of `draw` on `reference` flown by `law`, as its file would load.
pub fn scenario(
    seed: u64,
    draw: &Draw,
    reference: Reference,
    law: Law,
    overrides: &Overrides,
) -> Result<Scenario, StudyError> {
    super::parse(
        &scenario_text(seed, draw, reference, law)?,
        anchor(),
        &run_name(draw, reference),
        overrides,
    )
}

fn run_name(draw: &Draw, reference: Reference) -> String {
    format!("draw {} ({})", draw.index, reference.key())
}

/// Fly one draw on one reference with one law.
pub fn fly(
    seed: u64,
    draw: &Draw,
    reference: Reference,
    law: Law,
    overrides: &Overrides,
) -> Result<Outcome, StudyError> {
    let s = scenario(seed, draw, reference, law, overrides)?;
    let (rate, climbs) = reference.rate(&s);
    let feasibility = feasibility::judge(&s, rate, climbs);
    let run = super::fly(&s, &s.control.params, &run_name(draw, reference))?;
    let rms_shaped_m = shaped_rms(&s, &run);
    let m = &run.metrics;
    Ok(Outcome {
        draw: draw.index,
        reference,
        law,
        rms_m: m.rms_m,
        max_abs_err_m: m.max_abs_err_m,
        max_pitch_deg: m.max_pitch_deg,
        diverged: m.diverged,
        rms_shaped_m,
        feasibility,
    })
}

/// The run's RMS error (m) over its scoring window against the reference generator alone: the
/// target shaped by the rate limits in force, started from the vehicle's first depth at rest
/// as the daemon engages. Not the run's own z_d, which stays where the speed gate held it: a
/// vehicle stalled at the surface would track a reference stalled with it.
fn shaped_rms(s: &Scenario, run: &crate::sim::SimRun) -> f64 {
    let Some(first) = run.rows.first() else {
        return f64::NAN;
    };
    let limits = RefLimits::from_params(&s.control.params);
    let Ok(mut shaped) = ReferenceGenerator::new(limits, run.reference.target.clone()) else {
        return f64::NAN;
    };
    if shaped.engage(first.t, first.z.max(0.0), 0.0).is_err() {
        return f64::NAN;
    }
    let (mut sum, mut n) = (0.0, 0usize);
    for r in &run.rows {
        let z = shaped.step(r.t).z;
        if r.t >= s.score_from_s {
            sum += (r.z - z).powi(2);
            n += 1;
        }
    }
    if n == 0 {
        f64::NAN
    } else {
        (sum / n as f64).sqrt()
    }
}

/// Every run as one CSV line under [`CSV_HEADER`]: the outcome and the draw's perturbation
/// (the coefficient factors are left out: the draw's scenario file has them).
pub const CSV_HEADER: &str = "draw,reference,law,rms_m,max_abs_err_m,max_pitch_deg,diverged,looped,failed,failed_as_given,rms_shaped_m,feasibility,stern_level_deg,stern_worst_deg,pitch_at_rate_deg,buoyancy_n,current_mps,current_from_deg,pitch_offset_nm,pitch_uniform_nm,fin_lag_s,u0_mps";

pub fn csv_line(o: &Outcome, d: &Draw) -> String {
    let [north, east] = d.current_ned_mps;
    let f = &o.feasibility;
    format!(
        "{},{},{},{:.5},{:.5},{:.2},{},{},{},{},{:.5},{},{:.2},{:.2},{:.2},{:.3},{:.3},{:.1},{:.3},{:.3},{:.3},{:.4}",
        o.draw,
        o.reference.key(),
        law_name(o.law),
        o.rms_m,
        o.max_abs_err_m,
        o.max_pitch_deg,
        u8::from(o.diverged),
        u8::from(o.looped()),
        u8::from(o.failed()),
        u8::from(o.failed_as_given()),
        o.rms_shaped_m,
        f.class.key(),
        f.stern_level_deg,
        f.stern_worst_deg,
        f.pitch_at_rate_deg,
        d.buoyancy_n,
        north.hypot(east),
        east.atan2(north).to_degrees().rem_euclid(360.0),
        d.pitch_offset_nm,
        d.pitch_uniform_nm,
        d.fin_lag_s,
        d.u0_mps
    )
}

/// The `p`-quantile (0 < p ≤ 1) of `values` by nearest rank; NaN when empty. Infinite values
/// (diverged runs) sort last.
pub fn quantile(values: &[f64], p: f64) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let rank = ((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// One law on one reference, summed up.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    pub law: Law,
    pub reference: Reference,
    pub runs: usize,
    pub diverged: usize,
    pub looped: usize,
    pub failed: usize,
    pub failed_as_given: usize,
    pub rms_median_m: f64,
    pub rms_p95_m: f64,
    pub max_median_m: f64,
    pub max_p95_m: f64,
}

/// The summary of each law on each reference, laws outermost, in [`LAWS`] and
/// [`Reference::ALL`] order.
pub fn summarise(outcomes: &[Outcome]) -> Vec<Summary> {
    let mut out = Vec::new();
    for law in LAWS {
        for reference in Reference::ALL {
            let runs: Vec<&Outcome> = outcomes
                .iter()
                .filter(|o| o.law == law && o.reference == reference)
                .collect();
            let rms: Vec<f64> = runs.iter().map(|o| o.severity()).collect();
            let max: Vec<f64> = runs
                .iter()
                .map(|o| {
                    if o.diverged {
                        f64::INFINITY
                    } else {
                        o.max_abs_err_m
                    }
                })
                .collect();
            out.push(Summary {
                law,
                reference,
                runs: runs.len(),
                diverged: runs.iter().filter(|o| o.diverged).count(),
                looped: runs.iter().filter(|o| o.looped()).count(),
                failed: runs.iter().filter(|o| o.failed()).count(),
                failed_as_given: runs.iter().filter(|o| o.failed_as_given()).count(),
                rms_median_m: quantile(&rms, 0.5),
                rms_p95_m: quantile(&rms, 0.95),
                max_median_m: quantile(&max, 0.5),
                max_p95_m: quantile(&max, 0.95),
            });
        }
    }
    out
}

/// The `n` worst runs of `law` over every reference: the diverged first, then by RMS error,
/// then by maximum error; ties by draw and reference, so the choice is the same every time.
pub fn worst(outcomes: &[Outcome], law: Law, n: usize) -> Vec<Outcome> {
    let mut runs: Vec<Outcome> = outcomes.iter().filter(|o| o.law == law).cloned().collect();
    runs.sort_by(|a, b| {
        b.severity()
            .total_cmp(&a.severity())
            .then(b.max_abs_err_m.total_cmp(&a.max_abs_err_m))
            .then(a.draw.cmp(&b.draw))
            .then(a.reference.cmp(&b.reference))
    });
    runs.truncate(n);
    runs
}

#[cfg(test)]
mod tests {
    use super::*;

    const NAMES: [&str; 8] = [
        "W", "X_uabsu", "X_prop", "Z_wdot", "M_uuds", "K_nabsn", "xg", "M_qabsq",
    ];

    #[test]
    fn a_draw_is_fixed_by_its_seed_and_index_and_perturbs_only_the_hull() {
        let a = Draw::new(7, 3, &NAMES);
        assert_eq!(a, Draw::new(7, 3, &NAMES));
        assert_ne!(a, Draw::new(7, 4, &NAMES));
        assert_ne!(a, Draw::new(8, 3, &NAMES));
        let names: Vec<&str> = a.scale.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["X_uabsu", "Z_wdot", "M_uuds", "M_qabsq"]);
        for k in 0..200 {
            let d = Draw::new(1, k, &NAMES);
            assert!(d.scale.iter().all(|(_, f)| (0.7..1.3).contains(f)));
            assert!((-10.0..10.0).contains(&d.buoyancy_n));
            let [n, e] = d.current_ned_mps;
            assert!(n.hypot(e) < 0.5);
            assert!((0.0..0.2).contains(&d.fin_lag_s));
            assert!((SPEEDS.0..SPEEDS.1).contains(&d.u0_mps));
        }
    }

    #[test]
    fn quantiles_by_nearest_rank_with_divergence_last() {
        let v = [3.0, 1.0, f64::INFINITY, 2.0];
        assert_eq!(quantile(&v, 0.5), 2.0);
        assert_eq!(quantile(&v, 0.95), f64::INFINITY);
        assert_eq!(quantile(&[5.0], 0.01), 5.0);
        assert!(quantile(&[], 0.5).is_nan());
    }

    #[test]
    fn failures_and_the_worst_are_ranked_by_what_went_wrong() {
        let run = |draw, rms_m, max_pitch_deg, diverged| Outcome {
            draw,
            reference: Reference::Sine,
            law: Law::Pid,
            rms_m,
            max_abs_err_m: 2.0 * rms_m,
            max_pitch_deg,
            diverged,
            rms_shaped_m: rms_m,
            feasibility: Feasibility {
                class: Class::Feasible,
                stern_level_deg: 0.0,
                stern_worst_deg: 0.0,
                pitch_at_rate_deg: 0.0,
                rate_mps: 0.5,
                limit_mps: 0.5,
            },
        };
        let runs = [
            run(0, 0.01, 10.0, false),
            run(1, 0.6, 10.0, false),
            run(2, 0.02, 88.0, false),
            run(3, 0.3, 40.0, true),
        ];
        let failed: Vec<bool> = runs.iter().map(Outcome::failed).collect();
        assert_eq!(failed, [false, true, true, true]);
        // A reference beyond the rate limit: scored against the shaped one, unless the run
        // flew the reference as given within the bound anyway (ahead of the shaped one).
        let beyond = |rms_m, rms_shaped_m| {
            let mut o = run(4, rms_m, 10.0, false);
            o.rms_shaped_m = rms_shaped_m;
            o.feasibility.limit_mps = 0.3;
            o.failed()
        };
        assert!(!beyond(1.2, 0.04), "held the shaped reference");
        assert!(beyond(1.2, 0.6), "off both");
        assert!(!beyond(0.04, 1.3), "flew the reference as given");
        assert!(beyond(f64::NAN, f64::NAN), "no score");
        let order: Vec<usize> = worst(&runs, Law::Pid, 3).iter().map(|o| o.draw).collect();
        assert_eq!(order, [3, 1, 2]);
        let s = &summarise(&runs)[6 + 1];
        assert_eq!((s.law, s.reference), (Law::Pid, Reference::Sine));
        assert_eq!((s.runs, s.diverged, s.looped, s.failed), (4, 1, 1, 3));
    }
}
