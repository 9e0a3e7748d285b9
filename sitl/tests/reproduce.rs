//! `depthhold-sitl reproduce` as a user runs it: `--quick` writes the report and every file
//! it promises, a worst draw's scenario file replays the run the report lists, and the
//! Monte-Carlo results do not depend on `--jobs`.

use depthhold_sitl::scenario::Scenario;
use depthhold_sitl::sim;
use depthhold_sitl::study::{self, QUICK_DRAWS, WORST, montecarlo};
use std::process::Command;

#[test]
fn quick_writes_the_report_and_every_file_it_promises() {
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
    // Every figure and file the report links exists and is what it says.
    let links: Vec<&str> = report
        .split("](")
        .skip(1)
        .filter_map(|s| s.split(')').next())
        .collect();
    let pngs: Vec<&&str> = links.iter().filter(|l| l.ends_with(".png")).collect();
    let tomls: Vec<&&str> = links.iter().filter(|l| l.ends_with(".toml")).collect();
    assert_eq!(pngs.len(), 3, "{links:?}");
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
    // Each law has a row per reference in the summary, one in the failure breakdown and one
    // per worst draw.
    for law in ["backstepping", "linearized", "pid"] {
        let rows = report
            .lines()
            .filter(|l| l.starts_with(&format!("| {law} | ")))
            .count();
        assert_eq!(rows, 3 + 1 + WORST, "{law}");
    }
    assert!(report.contains(&format!("{QUICK_DRAWS} perturbed vehicles")));
}

#[test]
fn the_results_do_not_depend_on_the_number_of_jobs() {
    let one = study::montecarlo(3, 1).unwrap();
    let two = study::montecarlo(3, 2).unwrap();
    assert_eq!(one.len(), 3 * 3 * 3);
    assert_eq!(one, two);
    // And a run is its scenario: flying a draw's file gives the outcome recorded.
    let o = &one[4];
    let draw = montecarlo::Draw::new(
        study::SEED,
        o.draw,
        depthhold_sitl::plant::Coefficients::KEYS,
    );
    let again = montecarlo::fly(study::SEED, &draw, o.reference, o.law).unwrap();
    assert_eq!(&again, o);
}
