//! `depthhold-sitl reproduce` as a user runs it: `--quick` writes the report and every file
//! it promises, a worst draw's scenario file replays the run the report lists, and the
//! Monte-Carlo results do not depend on `--jobs`.

use depthhold_sitl::sim;
use depthhold_sitl::study::overrides::Overrides;
use depthhold_sitl::study::{self, QUICK_DRAWS, WORST, montecarlo};
use depthhold_vehicle::scenario::Scenario;
use std::path::Path;
use std::process::Command;

#[test]
fn quick_writes_the_report_and_every_file_it_promises() {
    // A batch on every core: not beside a daemon test flying against the wall clock.
    let _one = crate::daemon_support::serial();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("reproduction");
    let status = Command::new(env!("CARGO_BIN_EXE_depthhold-sitl"))
        .args(["reproduce", "--quick", "--jobs", "2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let report = std::fs::read_to_string(dir.path().join("reproduction.md")).unwrap();
    assert!(report.contains("`--quick` run"), "{report}");
    // The linearised loop of every draw: none of those that can fly level and settle unstable.
    let spread = report
        .lines()
        .find(|l| l.starts_with("| the trim solver lets fly level ("))
        .unwrap_or_else(|| panic!("no linearised-loop table in {report}"));
    let cell = |n: usize| spread.split('|').nth(n).map(str::trim).unwrap_or("");
    assert!(cell(2).parse::<usize>().is_ok_and(|n| n > 0), "{spread}");
    assert_eq!(cell(3), "0", "{spread}");
    // Every figure and file the report links exists and is what it says.
    let links: Vec<&str> = report
        .split("](")
        .skip(1)
        .filter_map(|s| s.split(')').next())
        .collect();
    let pngs: Vec<&&str> = links.iter().filter(|l| l.ends_with(".png")).collect();
    let tomls: Vec<&&str> = links.iter().filter(|l| l.ends_with(".toml")).collect();
    // Three Monte-Carlo CDFs, Figs 3–7 for each preset, a trajectory-3 map per preset (one
    // speed in a quick run).
    assert_eq!(pngs.len(), 3 + 2 * 5 + 2, "{links:?}");
    for preset in ["paper", "realistic"] {
        for n in 3..=7 {
            let fig = format!("reproduction/{preset}-fig{n}.png");
            assert!(pngs.iter().any(|p| ***p == fig), "{fig} in {pngs:?}");
        }
    }
    assert_eq!(tomls.len(), 3 * WORST, "{links:?}");
    for png in pngs {
        let bytes = std::fs::read(dir.path().join(png)).unwrap();
        assert!(
            bytes.starts_with(b"\x89PNG\r\n\x1a\n") && bytes.len() > 10_000,
            "{png}"
        );
    }
    for toml in &tomls {
        Scenario::load(&dir.path().join(toml)).unwrap_or_else(|e| panic!("{toml}: {e}"));
    }
    // The worst PID run replays to the RMS its row shows.
    let first = tomls.iter().find(|t| t.contains("pid-1.toml")).unwrap();
    let row = report.lines().find(|l| l.contains(*first)).unwrap();
    let cell = row.split('|').nth(5).unwrap().trim();
    let run = sim::run(&Scenario::load(&dir.path().join(first)).unwrap()).unwrap();
    let replayed = format!("{:.1} cm", 100.0 * run.metrics.rms_m);
    assert!(
        cell.starts_with(&replayed),
        "replayed {replayed}, the report shows {cell}"
    );
    // Each law has a row per reference in the summary, in the trim solver's classes and in the
    // feasible draws' summary, one in the failure breakdown and one per worst draw.
    for law in ["backstepping", "linearized", "pid"] {
        let rows = report
            .lines()
            .filter(|l| l.starts_with(&format!("| {law} | ")))
            .count();
        assert_eq!(rows, 3 + 3 + 3 + 1 + WORST, "{law}");
    }
    assert!(report.contains(&format!("{QUICK_DRAWS} perturbed vehicles")));
    // The claims table: six claims, each with a measured cell and a verdict.
    let claims = report
        .split("## The paper's claims")
        .nth(1)
        .expect("a claims section");
    let rows: Vec<&str> = claims
        .lines()
        .filter(|l| l.starts_with("| ") && l.ends_with("** |"))
        .collect();
    assert_eq!(rows.len(), 6, "{claims}");
    assert!(rows.iter().any(|r| r.contains("V̇3")));
    // The map: a CSV line per run (2 × 2 × 1 points × 2 laws × 2 presets), each a verdict.
    let csv = std::fs::read_to_string(out.join("trajmap.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(lines.len(), 16, "{csv}");
    assert!(lines.iter().all(|l| {
        let v = l.rsplit(',').next().unwrap();
        ["held", "failed", "looped", "diverged"].contains(&v)
    }));
    assert!(report.contains("## Trajectory 3, mapped"));
}

#[test]
fn a_map_point_is_its_scenario_and_trajectory_3_as_printed_loops() {
    use depthhold::control::Law;
    use study::paper::Preset;
    use study::trajmap::{Case, Verdict};
    // Trajectory 3 as printed (A 5 m, ω 0.3) on the paper preset: beyond REMUS at 1.54 m/s;
    // a tenth of its amplitude is flown to within centimetres by both laws.
    let case = |amplitude, law| Case {
        preset: Preset::Paper,
        u0: 1.54,
        amplitude,
        omega: 0.3,
        law,
    };
    for law in [Law::Linearised, Law::Backstepping] {
        let printed = case(5.0, law).fly(&Overrides::none()).unwrap();
        assert!(
            !printed.verdict.holds() && printed.max_pitch_deg > 85.0,
            "{printed:?}"
        );
        let small = case(0.5, law).fly(&Overrides::none()).unwrap();
        assert_eq!(small.verdict, Verdict::Held, "{small:?}");
        assert!(small.rms_m < 0.05, "{small:?}");
        // The cell's scenario text is what was flown.
        let text = case(0.5, law).scenario_text(&depthhold::params::ParamStore::daemon());
        let s = Scenario::parse(
            &text,
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/map.toml"),
        )
        .unwrap();
        let run = sim::run(&s).unwrap();
        assert_eq!(run.metrics.rms_m, small.rms_m);
    }
}

#[test]
fn the_results_do_not_depend_on_the_number_of_jobs() {
    // A batch on every core: not beside a daemon test flying against the wall clock.
    let _one = crate::daemon_support::serial();
    let one = study::montecarlo(3, 1, &Overrides::none()).unwrap();
    let two = study::montecarlo(3, 2, &Overrides::none()).unwrap();
    assert_eq!(one.len(), 3 * 3 * 3);
    assert_eq!(one, two);
    // And a run is its scenario: flying a draw's file gives the outcome recorded.
    let o = &one[4];
    let draw = montecarlo::Draw::new(
        study::SEED,
        o.draw,
        depthhold_vehicle::plant::Coefficients::KEYS,
    );
    let again =
        montecarlo::fly(study::SEED, &draw, o.reference, o.law, &Overrides::none()).unwrap();
    assert_eq!(&again, o);
}

#[test]
fn a_parameter_set_on_the_command_line_reaches_the_runs_and_the_files_that_replay_them() {
    let draw = montecarlo::Draw::new(study::SEED, 3, depthhold_vehicle::plant::Coefficients::KEYS);
    let (reference, law) = (
        montecarlo::Reference::Sine,
        depthhold::control::Law::Backstepping,
    );
    let set = Overrides::parse(&["DH_K1=0.8".to_string()]).unwrap();
    let own = montecarlo::fly(study::SEED, &draw, reference, law, &Overrides::none()).unwrap();
    let tuned = montecarlo::fly(study::SEED, &draw, reference, law, &set).unwrap();
    assert_ne!(own.rms_m, tuned.rms_m, "DH_K1 0.8 flew as the default");
    // The worst draws' files carry the setting: the file replays the run.
    let text = montecarlo::scenario_text(study::SEED, &draw, reference, law).unwrap();
    let file = set.merged_into(&text);
    assert!(file.contains("DH_K1 = 0.8"), "{file}");
    let s = Scenario::parse(&file, Path::new("montecarlo.toml")).unwrap();
    assert_eq!(sim::run(&s).unwrap().metrics.rms_m, tuned.rms_m);

    // Refused before anything is flown or written, with the reason: `reproduce`'s own refusals,
    // and the parse of a spec that `sim` shares.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/realistic-dive.toml");
    let reproduce = ["reproduce", "--quick"];
    let sim = ["sim", "--no-plot", scenario.to_str().unwrap()];
    for (command, spec, reason) in [
        (
            &reproduce[..],
            "DH_LAW=1",
            "DH_LAW is the study's own variable",
        ),
        (&reproduce[..], "DH_STATE=1", "DH_STATE is read-only"),
        (
            &reproduce[..],
            "DH_NOPE=1",
            "DH_NOPE is not a daemon parameter",
        ),
        (&reproduce[..], "DH_K1=-1", "DH_K1"),
        (&sim[..], "DH_K1", "expected NAME=VALUE"),
        (&sim[..], "DH_K1=nan", "\"nan\" is not a number"),
        (&sim[..], "DH_NOPE=1", "DH_NOPE is not a daemon parameter"),
    ] {
        let run = Command::new(env!("CARGO_BIN_EXE_depthhold-sitl"))
            .args(command)
            .args(["--set", spec, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(
            !run.status.success() && err.contains(reason),
            "{spec}: {err}"
        );
        assert!(!out.exists() && !dir.path().join("r.md").exists());
    }
}
