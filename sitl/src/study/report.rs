//! The report `docs/reproduction.md`: its text around the numbers the studies measured, as
//! Markdown that reads on GitHub. Owns the wording and the tables; measures only the ramp's end
//! (two runs of the shipped `realistic-ramp` scenario).

use super::ReproduceError;
use super::claims;
use super::feasibility::{Class, MARGIN_DEG, SURFACE_CLEAR_M, SURFACE_TRIAL_S};
use super::figures::{self, FIGURES};
use super::montecarlo::{Draw, FAIL_RMS_M, LAWS, LOOP_PITCH_DEG, Outcome, Reference, summarise};
use super::paper::{PaperRuns, Preset, TRAJECTORIES};
use super::spread::{self, DrawModes};
use super::trajmap::{self, Cell, Grid, LARGE_PITCH_DEG, MapSummary};
use crate::sim::{self, law_name};
use depthhold::control::Target;
use depthhold::params::key;
use depthhold_vehicle::scenario::{ReferenceSpec, Scenario};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// What the report is made of.
pub(super) struct Inputs<'a> {
    pub out: &'a Path,
    pub report: &'a Path,
    pub quick: bool,
    /// Daemon parameters every run took after its own (`--set`).
    pub overrides: &'a super::overrides::Overrides,
    pub draws: usize,
    pub outcomes: &'a [Outcome],
    pub worst: &'a [(PathBuf, Outcome)],
    /// The draw of each outcome's `draw` index.
    pub draws_of: &'a [Draw],
    pub ramp: &'a RampEnd,
    /// The linearised loop of each draw.
    pub spread: &'a [DrawModes],
    /// The paper's experiment, one per preset.
    pub paper: &'a [PaperRuns],
    pub grid: &'a Grid,
    pub cells: &'a [Cell],
    /// The heat maps: preset, u0, file.
    pub maps: &'a [(Preset, f64, PathBuf)],
}

/// One run's numbers at a ramp's end.
pub(super) struct EndRun {
    pub rms_m: f64,
    pub max_abs_err_m: f64,
    /// How far past the end depth the reference and the vehicle went (m).
    pub reference_past_m: f64,
    pub vehicle_past_m: f64,
}

/// The shipped ramp (2 → 20 m at 0.25 m/s in a current) against a plain step to its end.
pub(super) struct RampEnd {
    pub ramp: EndRun,
    pub step: EndRun,
}

impl RampEnd {
    pub fn measure(overrides: &super::overrides::Overrides) -> Result<Self, ReproduceError> {
        let path = super::scenario_file("realistic-ramp");
        let ramp = super::load(&path, overrides)?;
        let mut step = ramp.clone();
        step.control.reference = Some(ReferenceSpec {
            target: Target::Hold { depth: 20.0 },
            raw: false,
        });
        // The step's own DH_DZ_MAX, then the overrides after it, as every run takes them.
        let mut params = step.control.params.clone();
        let _ = params.set(key::DH_DZ_MAX, 0.25);
        overrides
            .apply(&mut params)
            .map_err(|source| super::StudyError::Override {
                run: "realistic-ramp step".to_string(),
                source,
            })?;
        let fly = |s: &Scenario, p| super::fly(s, p, "realistic-ramp");
        let end = |run: sim::SimRun| {
            let past =
                |f: fn(&sim::Row) -> f64| run.rows.iter().map(|r| f(r) - 20.0).fold(0.0, f64::max);
            EndRun {
                rms_m: run.metrics.rms_m,
                max_abs_err_m: run.metrics.max_abs_err_m,
                reference_past_m: past(|r| r.z_d),
                vehicle_past_m: past(|r| r.z),
            }
        };
        Ok(Self {
            ramp: end(fly(&ramp, &ramp.control.params)?),
            step: end(fly(&step, &params)?),
        })
    }
}

fn cm(m: f64) -> String {
    if m.is_finite() {
        format!("{:.1}", 100.0 * m)
    } else {
        "∞".into()
    }
}

fn pct(n: usize, of: usize) -> String {
    format!("{:.1} %", 100.0 * n as f64 / of.max(1) as f64)
}

/// The commit the report was generated at, if git can tell.
fn commit() -> String {
    std::process::Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map_or_else(
            || "unknown".into(),
            |o| String::from_utf8_lossy(&o.stdout).trim().to_string(),
        )
}

/// A path as the report links it: relative to the report's directory.
fn link(report: &Path, file: &Path) -> String {
    let base = report.parent().unwrap_or(Path::new(""));
    file.strip_prefix(base)
        .unwrap_or(file)
        .display()
        .to_string()
}

/// Failure rates by the trim solver's class of each draw on each reference: what the hull and
/// its fins could do at all, against what each law made of it.
fn by_class(t: &mut String, i: &Inputs<'_>) {
    let _ = writeln!(
        t,
        "Each draw on each reference is labelled, before it is flown, by the plant's trim \
         solver at the draw's speed through the water, with its buoyancy and the mean of its \
         pitch moment: **infeasible level** (no level trim within the ±15° stern plane or the \
         thrust), **not under at full dive plane** (the dive, which starts afloat: from there at \
         the water speed, the stern plane held at full dive and the propeller holding that speed, \
         the floating hull is not {SURFACE_CLEAR_M} m down within {SURFACE_TRIAL_S} s — \
         a floating hull resists being pitched under, and a light, slow one's stern plane may not \
         overcome it; a trial, not a bound: a law may still take it under), **infeasible at the reference's rate** (the sine's 0.5 m/s down and up, the \
         ramp's 0.3 m/s, the dive at the rate limit the daemon has in force at that speed: the \
         stern plane cannot hold that steady dive, or its pitch is beyond DH_PITCH_MAX), \
         **margin under {MARGIN_DEG}°** (feasible with less than that of stern plane, or of pitch under DH_PITCH_MAX, to spare), and \
         **feasible**. Failed runs of each class (failed / runs):\n"
    );
    let head: Vec<&str> = Class::ALL.iter().map(|c| c.label()).collect();
    let _ = writeln!(t, "| law | reference | {} |", head.join(" | "));
    let _ = writeln!(t, "|---|---|{}", "---:|".repeat(Class::ALL.len()));
    for law in LAWS {
        for reference in Reference::ALL {
            let cells: Vec<String> = Class::ALL
                .iter()
                .map(|&class| {
                    let runs: Vec<&Outcome> = i
                        .outcomes
                        .iter()
                        .filter(|o| o.law == law && o.reference == reference && o.class() == class)
                        .collect();
                    let failed = runs.iter().filter(|o| o.failed()).count();
                    if runs.is_empty() {
                        "—".to_string()
                    } else {
                        format!("{failed} / {}", runs.len())
                    }
                })
                .collect();
            let _ = writeln!(
                t,
                "| {} | {} | {} |",
                law_name(law),
                reference.label(),
                cells.join(" | ")
            );
        }
    }
    let _ = writeln!(t);
}

/// Failure rates of the feasible draws by the two perturbations they depend on most: the
/// buoyancy to be carried and the cruise speed (every reference pooled).
fn breakdown(t: &mut String, i: &Inputs<'_>) {
    type Band = (&'static str, fn(&Draw) -> bool);
    let buoyancy: [Band; 4] = [
        ("\\|B − W\\| < 3 N", |d| d.buoyancy_n.abs() < 3.0),
        ("3–6 N", |d| (3.0..6.0).contains(&d.buoyancy_n.abs())),
        ("6–8 N", |d| (6.0..8.0).contains(&d.buoyancy_n.abs())),
        ("8–10 N", |d| d.buoyancy_n.abs() >= 8.0),
    ];
    let speed: [Band; 4] = [
        ("u0 < 1.1 m/s", |d| d.u0_mps < 1.1),
        ("1.1–1.5 m/s", |d| (1.1..1.5).contains(&d.u0_mps)),
        ("1.5–1.9 m/s", |d| (1.5..1.9).contains(&d.u0_mps)),
        ("≥ 1.9 m/s", |d| d.u0_mps >= 1.9),
    ];
    let _ = writeln!(
        t,
        "The feasible draws' failures by buoyancy and speed (failed share of the feasible \
         runs, the three references pooled):\n"
    );
    let bands: Vec<&Band> = buoyancy.iter().chain(speed.iter()).collect();
    let head: Vec<&str> = bands.iter().map(|(name, _)| *name).collect();
    let _ = writeln!(t, "| law | {} |", head.join(" | "));
    let _ = writeln!(t, "|---|{}", "---:|".repeat(bands.len()));
    for law in LAWS {
        let cells: Vec<String> = bands
            .iter()
            .map(|(_, inside)| {
                let runs: Vec<&Outcome> = i
                    .outcomes
                    .iter()
                    .filter(|o| {
                        o.law == law && o.class() == Class::Feasible && inside(&i.draws_of[o.draw])
                    })
                    .collect();
                let failed = runs.iter().filter(|o| o.failed()).count();
                format!("{} ({})", pct(failed, runs.len()), runs.len())
            })
            .collect();
        let _ = writeln!(t, "| {} | {} |", law_name(law), cells.join(" | "));
    }
    let _ = writeln!(t);
}

/// The stern plane a run's draw needs, as the worst-runs table shows it.
fn stern_needed(o: &Outcome) -> String {
    let f = &o.feasibility;
    if f.stern_worst_deg.is_finite() {
        format!("stern {:.1}°", f.stern_worst_deg)
    } else if f.stern_level_deg.is_finite() {
        format!("stern {:.1}° level", f.stern_level_deg.abs())
    } else {
        "no trim".into()
    }
}

/// The summary table of `outcomes`.
fn summary_table(t: &mut String, outcomes: &[Outcome]) {
    let _ = writeln!(
        t,
        "| law | reference | failed | failed as given | diverged | looped | shaped RMS median | shaped RMS p95 | RMS p95 as given | max median | max p95 |"
    );
    let _ = writeln!(t, "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for s in summarise(outcomes) {
        let shaped: Vec<f64> = outcomes
            .iter()
            .filter(|o| o.law == s.law && o.reference == s.reference)
            .map(|o| {
                if o.diverged {
                    f64::INFINITY
                } else {
                    o.rms_shaped_m
                }
            })
            .collect();
        let _ = writeln!(
            t,
            "| {} | {} | {} | {} | {} | {} | {} cm | {} cm | {} cm | {} cm | {} cm |",
            law_name(s.law),
            s.reference.label(),
            pct(s.failed, s.runs),
            pct(s.failed_as_given, s.runs),
            s.diverged,
            s.looped,
            cm(super::montecarlo::quantile(&shaped, 0.5)),
            cm(super::montecarlo::quantile(&shaped, 0.95)),
            cm(s.rms_p95_m),
            cm(s.max_median_m),
            cm(s.max_p95_m)
        );
    }
    let _ = writeln!(t);
}

pub(super) fn render(i: &Inputs<'_>) -> String {
    let mut t = String::new();
    let dir = link(i.report, i.out);
    let _ = writeln!(t, "# Reproduction: depthhold's laws on REMUS 100\n");
    let _ = writeln!(
        t,
        "Every figure, table and file of this report is written by one command, \
         `depthhold-sitl reproduce{}{}` (here at commit `{}`), from fixed seeds: run again it \
         writes the same numbers and the same figures, whatever `--jobs` is.{}{}\n",
        if i.quick { " --quick" } else { "" },
        i.overrides.flags(),
        commit(),
        if i.quick {
            " **This is a `--quick` run: a reduced set, not the published numbers.**"
        } else {
            ""
        },
        if i.overrides.is_empty() {
            String::new()
        } else {
            format!(
                " **Every run took {} after its own parameters (`--set`): not the shipped \
                 defaults' numbers.**",
                i.overrides.describe()
            )
        }
    );
    paper_section(&mut t, i);
    map_section(&mut t, i);
    let _ = writeln!(t, "## Monte-Carlo robustness\n");
    let _ = writeln!(
        t,
        "{} perturbed vehicles, each flown by the three laws on the three references \
         ({} runs), all drawn from seed {} with the same draws for every law. Each vehicle is \
         a REMUS 100 (the realistic preset: ±15° fins, 60°/s, noisy sensors, the daemon's \
         defaults) with, independently:\n",
        i.draws,
        i.outcomes.len(),
        super::SEED
    );
    for line in [
        "every hydrodynamic coefficient (added mass, damping, lift, fins) scaled by U(0.7, 1.3);",
        "B − W from U(−10, +10) N;",
        "a horizontal current of U(0, 0.5) m/s from a direction U(0, 360°);",
        "the paper's pitch moment 3 − 4 rand() N m drawn every tick (its §4.2), scaled by \
         U(0, 1) and of either sign;",
        "a fin lag of U(0, 0.2) s;",
        "a cruise speed of U(0.8, 2.2) m/s, the whole envelope, held by the surge loop and \
         given to the daemon as DH_U0 alone (it lowers the dive rate and d̂'s bound it has in \
         force where Lemma 1 needs it for a slow vehicle);",
        "its own sensor-noise seed.",
    ] {
        let _ = writeln!(t, "- {line}");
    }
    let _ = writeln!(
        t,
        "\nThe sine and the ramp start from the draw's level trim at their first depth (its \
         heave, pitch and thrust), the dive from rest at the surface. A run **fails** when it \
         diverged (|error| past 20 m, or a state not finite), looped (|pitch| reached \
         {LOOP_PITCH_DEG}°) or its RMS error exceeds {FAIL_RMS_M} m against the reference as \
         given and — unless the dive-rate limit the daemon has in force at the draw's speed lets \
         it be flown as given — against the *shaped* reference too (the reference generator's \
         alone at DH_U0's limits, started where the vehicle was: the one the rate limits in \
         force let it fly; a sine faster than a slow vehicle may dive fails as given for every \
         law, however well it flies the shaped one, and a run that flies the reference as given \
         within the bound, ahead of the shaped one, has done more than was asked); *failed as given* scores every run against the reference as \
         given. Error = true depth − reference, over each reference's scoring \
         window (the dive and the sine from 60 s, the ramp from 30 s). A diverged run counts \
         as an infinite error in the percentiles.\n"
    );
    summary_table(&mut t, i.outcomes);
    by_class(&mut t, i);
    let feasible: Vec<Outcome> = i
        .outcomes
        .iter()
        .filter(|o| o.class() == Class::Feasible)
        .cloned()
        .collect();
    let _ = writeln!(
        t,
        "The feasible runs alone ({} of {}):\n",
        feasible.len(),
        i.outcomes.len()
    );
    summary_table(&mut t, &feasible);
    breakdown(&mut t, i);
    for reference in Reference::ALL {
        let _ = writeln!(
            t,
            "![Monte-Carlo CDFs of the feasible draws, {}]({dir}/montecarlo-{}.png)\n",
            reference.label(),
            reference.key()
        );
    }
    let _ = writeln!(
        t,
        "The {} worst runs of each law (the diverged first, then by RMS error), as scenario \
         files that `depthhold-sitl sim FILE` replays exactly:\n",
        super::WORST
    );
    let _ = writeln!(
        t,
        "| law | file | reference | draw | RMS | max | max \\|pitch\\| | trim solver |"
    );
    let _ = writeln!(t, "|---|---|---|---:|---:|---:|---:|---|");
    for law in LAWS {
        for (path, o) in i.worst.iter().filter(|(_, o)| o.law == law) {
            let name = link(i.report, path);
            let _ = writeln!(
                t,
                "| {} | [{name}]({name}) | {} | {} | {} cm{} | {} cm | {:.0}° | {} ({}) |",
                law_name(law),
                o.reference.label(),
                o.draw,
                cm(o.rms_m),
                if o.diverged { " (diverged)" } else { "" },
                cm(o.max_abs_err_m),
                o.max_pitch_deg,
                o.class().label(),
                stern_needed(o)
            );
        }
    }

    spread_section(&mut t, i.spread);

    let r = i.ramp;
    let _ = writeln!(t, "\n## A ramp's end\n");
    let _ = writeln!(
        t,
        "A ramp has a known end, and the reference generator brakes for it as it does for a \
         new DH_DEPTH. `sitl/scenarios/realistic-ramp.toml` (2 → 20 m at 0.25 m/s against a \
         0.3 m/s current, error from 30 s), and a plain step to 20 m with DH_DZ_MAX 0.25 from \
         the same start:\n"
    );
    let _ = writeln!(
        t,
        "| run | RMS against the ramp | max \\|error\\| | reference past 20 m | vehicle past 20 m |"
    );
    let _ = writeln!(t, "|---|---:|---:|---:|---:|");
    let _ = writeln!(
        t,
        "| ramp | {} cm | {} cm | {} cm | {} cm |",
        cm(r.ramp.rms_m),
        cm(r.ramp.max_abs_err_m),
        cm(r.ramp.reference_past_m),
        cm(r.ramp.vehicle_past_m)
    );
    // A step's error against its own target is the descent itself: only its end is compared.
    let _ = writeln!(
        t,
        "| step, DH_DZ_MAX 0.25 | — | — | {} cm | {} cm |",
        cm(r.step.reference_past_m),
        cm(r.step.vehicle_past_m)
    );
    let _ = writeln!(
        t,
        "\nBefore the generator knew a ramp's end it chased the ramp through the corner: on the \
         same scenario the reference went 43 cm and the vehicle 40 cm past 20 m (RMS 7.0 cm, \
         max 44 cm; measured at the commit before the change)."
    );
    t
}

fn spread_section(t: &mut String, spread: &[DrawModes]) {
    let _ = writeln!(t, "\n## The linearised loop over the draws\n");
    let _ = writeln!(
        t,
        "Each draw held level at {} m, settled for 600 s from its level trim and linearised \
         over one control tick (`sitl/src/study/spread.rs`; the plant, the fin's lag and \
         travel, the backstepping law with Θ̂ and d̂, the surge loop; not the sensors nor the \
         draw's pitch moment). A linearisation counts only where the settling flight ended with \
         the plane inside its travel and the depth within {} cm; ended at a limit, off the \
         depth or faulted, the loop did not settle (an unstable loop ends there). ζ is the \
         least damped oscillating mode's under {} rad/s.\n",
        spread::DEPTH_M,
        100.0 * spread::SETTLED_M,
        spread::OMEGA_MAX
    );
    let _ = writeln!(
        t,
        "| draws | analysed (settled) | unstable | did not settle | no operating point or eigenvalues | ζ median | ζ least | ζ ≥ 0.7 |"
    );
    let _ = writeln!(t, "|---|---:|---:|---:|---:|---:|---:|---:|");
    for (name, keep) in [
        (
            "the trim solver lets fly level",
            &[Class::Marginal, Class::Feasible][..],
        ),
        ("all", &Class::ALL[..]),
    ] {
        let s = spread::summarise(spread, keep);
        let _ = writeln!(
            t,
            "| {name} ({}) | {} | {} | {} | {} | {:.2} | {:.3} | {} of {} |",
            s.draws,
            s.settled,
            s.unstable,
            s.not_settled,
            s.failed,
            s.zeta_median,
            s.zeta_min,
            s.zeta_at_least_07,
            s.zeta_counted
        );
    }
}

fn paper_section(t: &mut String, i: &Inputs<'_>) {
    let _ = writeln!(t, "## The paper's experiment on REMUS 100 (Figs 3–7)\n");
    let _ = writeln!(
        t,
        "Li & Lee (2005) §4.3 fly the linearised law (44)–(46) and their sin-law on the three \
         trajectories of (47) and show the depth error (Figs 3, 4), the pitch (Fig 5), the path \
         in the diving plane (Fig 6) and the stern plane (Fig 7). The same runs on REMUS 100 \
         (the ASUM model they used is not published), from the shipped scenarios \
         `sitl/scenarios/{{paper,realistic}}-traj{{1,2,3}}.toml` at their seed, in the paper \
         preset and in the realistic one. RMS error from 30 s:\n"
    );
    let _ = writeln!(
        t,
        "| preset | trajectory | linearised RMS | sin-law RMS | sin-law max \\|pitch\\| | sin-law fin at limit |"
    );
    let _ = writeln!(t, "|---|---|---:|---:|---:|---:|");
    for runs in i.paper {
        for traj in TRAJECTORIES {
            let lin = &runs.run(traj, depthhold::control::Law::Linearised).metrics;
            let bs = &runs
                .run(traj, depthhold::control::Law::Backstepping)
                .metrics;
            let _ = writeln!(
                t,
                "| {} | {traj} | {} cm{} | {} cm{} | {:.1}° | {:.1} % |",
                runs.preset.key(),
                cm(lin.rms_m),
                if lin.diverged { " (diverged)" } else { "" },
                cm(bs.rms_m),
                if bs.diverged { " (diverged)" } else { "" },
                bs.max_pitch_deg,
                bs.fin_sat_pct
            );
        }
    }
    let _ = writeln!(t);
    for runs in i.paper {
        let _ = writeln!(t, "### {}\n", runs.preset.label());
        for n in FIGURES {
            let file = link(i.report, &figures::path(i.out, runs, n));
            let _ = writeln!(t, "![Fig {n}, {} preset]({file})\n", runs.preset.key());
        }
    }

    let summary = trajmap::summarise(i.cells, Preset::Paper);
    let paper_runs = i.paper.iter().find(|r| r.preset == Preset::Paper);
    if let Some(runs) = paper_runs {
        let _ = writeln!(t, "## The paper's claims\n");
        let _ = writeln!(
            t,
            "Each claim of §4.3, the paper's evidence, what the paper preset measured here (and, \
             for trajectory 3, the map of the next section), and the verdict the numbers give:\n"
        );
        let _ = writeln!(t, "| claim | paper's evidence | measured | verdict |");
        let _ = writeln!(t, "|---|---|---|---|");
        for c in claims::claims(runs, &summary) {
            let _ = writeln!(
                t,
                "| {} | {} | {} | **{}** |",
                c.claim.replace('|', "\\|"),
                c.paper,
                c.measured.replace('|', "\\|"),
                c.verdict
            );
        }
        let _ = writeln!(t);
    }
}

fn map_section(t: &mut String, i: &Inputs<'_>) {
    let g = i.grid;
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let _ = writeln!(t, "## Trajectory 3, mapped\n");
    let _ = writeln!(
        t,
        "Trajectory 3 as printed asks REMUS for 1.5 m/s of dive rate at 1.54 m/s: neither law \
         can follow it, so its failure says nothing about large pitch. The question behind it \
         — does the sin-law stay stable at large pitch where the linearised law does not? — is \
         asked here over z_d = 10 + A sin(ω t) with A ∈ {{{}}} m, ω ∈ {{{}}} rad/s and u0 ∈ \
         {{{}}} m/s ({} runs), both laws, both presets, the paper's pitch moment. A run \
         **holds** when it neither loops (|pitch| ≥ {LOOP_PITCH_DEG}°) nor diverges (|e| past \
         20 m, or |e| over the last third of the window more than twice that over the first \
         and over 1 m) and its RMS error against the sine is at most {FAIL_RMS_M} m. The \
         trajectory asks for |ż_d| up to A ω; the black line on each map is A ω = u0 sin θmax \
         (θmax 90° for the paper's law, DH_PITCH_MAX for the realistic preset, whose reference \
         generator also caps the rate at DH_DZ_MAX). Every run is a line of \
         [trajmap.csv]({}/trajmap.csv).\n",
        list(&g.amplitudes),
        list(&g.omegas),
        list(&g.speeds),
        i.cells.len(),
        link(i.report, i.out)
    );
    let _ = writeln!(
        t,
        "| preset | grid points | both hold | both fail | only the sin-law holds | only the linearised holds | both hold, sin-law ≥ 1.25× better | both hold, linearised ≥ 1.25× better | both hold at pitch ≥ {LARGE_PITCH_DEG}°: ratio median / max |"
    );
    let _ = writeln!(t, "|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for preset in Preset::ALL {
        let s = trajmap::summarise(i.cells, preset);
        let _ = writeln!(
            t,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} points: {:.2} / {:.2} |",
            preset.key(),
            s.cells,
            s.both_hold,
            s.both_fail,
            s.only_sin,
            s.only_lin,
            s.sin_better,
            s.lin_better,
            s.large_pitch,
            s.large_pitch_median_ratio,
            s.large_pitch_max_ratio
        );
    }
    let _ = writeln!(t);
    let _ = writeln!(t, "{}\n", map_conclusion(i.cells));
    for (preset, u0, path) in i.maps {
        let _ = writeln!(
            t,
            "![trajectory-3 map, {} preset, u0 {u0} m/s]({})\n",
            preset.key(),
            link(i.report, path)
        );
    }
}

/// The answer in words, from the counts.
fn map_conclusion(cells: &[Cell]) -> String {
    let mut out = String::new();
    for preset in Preset::ALL {
        let s = trajmap::summarise(cells, preset);
        let _ = write!(out, "{}", preset_conclusion(preset, &s));
    }
    out
}

/// "1 point", "3 points".
fn points(n: usize) -> String {
    if n == 1 {
        "1 point".into()
    } else {
        format!("{n} points")
    }
}

fn preset_conclusion(preset: Preset, s: &MapSummary) -> String {
    let parted = s.only_sin + s.only_lin;
    let head = if s.only_sin > s.only_lin {
        format!(
            "- **{}: the claim holds in a band.** Only the sin-law holds at {} of {} ({}: {}); \
             only the linearised law at {}.",
            preset.key(),
            s.only_sin,
            points(s.cells),
            pct(s.only_sin, s.cells),
            s.band,
            points(s.only_lin)
        )
    } else if parted == 0 {
        format!(
            "- **{}: no region where only the sin-law holds.** The laws hold or fail together at \
             every one of the {}.",
            preset.key(),
            points(s.cells)
        )
    } else {
        format!(
            "- **{}: no region where only the sin-law holds.** The laws hold or fail together at \
             {} of {}; they part at {}: the sin-law alone at {} ({}), the linearised law alone \
             at {} ({}) — single points at the edge of what the vehicle can fly, not a region.",
            preset.key(),
            s.cells - parted,
            points(s.cells),
            points(parted),
            points(s.only_sin),
            s.band,
            points(s.only_lin),
            s.lin_band
        )
    };
    format!(
        "{head} Where both hold, the sin-law tracks ≥ 1.25× better at {} and the linearised law \
         at {}{}; at pitch ≥ {LARGE_PITCH_DEG}° ({}) the linearised law's RMS is {:.2}× the \
         sin-law's at the median and up to {:.2}×.\n",
        points(s.sin_better),
        points(s.lin_better),
        if s.lin_better > 0 {
            format!(" ({})", s.lin_better_band)
        } else {
            String::new()
        },
        points(s.large_pitch),
        s.large_pitch_median_ratio,
        s.large_pitch_max_ratio
    )
}
