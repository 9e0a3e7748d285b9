//! The paper's Figs 3–7 redrawn from one preset's runs, laid out like the paper's: Fig 3 the
//! linearised law's depth error and Fig 4 the sin-law's on trajectories 1–3 (panels a–c),
//! Fig 5 the sin-law's pitch, Fig 6 the path in the diving plane on trajectory 3 for each law,
//! Fig 7 the sin-law's stern plane with its limit. Owns the layout only; the page is the
//! simulator's (`crate::sim::plot`).

use super::paper::{LAWS, PaperRuns, TRAJECTORIES};
use crate::sim::plot::{BLUE_, GREY, Line, ORANGE, Panel, PlotError, RED_, draw_page, line};
use crate::sim::{Row, SimRun, law_name};
use depthhold::control::Law;
use std::path::{Path, PathBuf};

/// The figure numbers, in order.
pub const FIGURES: [u32; 5] = [3, 4, 5, 6, 7];

/// What (47) gives each trajectory.
fn trajectory_label(trajectory: usize) -> &'static str {
    match trajectory {
        1 => "desired trajectory 1: z_d = 10",
        2 => "desired trajectory 2: z_d = 10 + 5 sin 0.1t",
        _ => "desired trajectory 3: z_d = 10 + 5 sin 0.3t",
    }
}

fn letter(k: usize) -> char {
    (b'a' + k as u8) as char
}

fn series(run: &SimRun, f: impl Fn(&Row) -> f64) -> Vec<(f64, f64)> {
    run.rows.iter().map(|r| (r.t, f(r))).collect()
}

/// The file of figure `n` of `runs`' preset under `out`.
pub fn path(out: &Path, runs: &PaperRuns, n: u32) -> PathBuf {
    out.join(format!("{}-fig{n}.png", runs.preset.key()))
}

/// Draw Figs 3–7 of `runs` under `out`; the files written, in [`FIGURES`] order.
pub fn draw(runs: &PaperRuns, out: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let t1 = runs
        .runs
        .iter()
        .flatten()
        .filter_map(|r| r.rows.last())
        .map(|r| r.t)
        .fold(0.0, f64::max);
    let subtitle = format!(
        "REMUS 100, {}; e = true depth − z_d (the paper's x1)",
        runs.preset.label()
    );
    let per_trajectory = |law: Law, f: fn(&Row) -> f64| -> Vec<Vec<(f64, f64)>> {
        TRAJECTORIES
            .iter()
            .map(|t| series(runs.run(*t, law), f))
            .collect()
    };
    let mut written = Vec::new();

    // Figs 3 and 4: the depth error of each law.
    for (n, law) in [(3, Law::Linearised), (4, Law::Backstepping)] {
        let data = per_trajectory(law, Row::error);
        let panels: Vec<Panel<'_>> = data
            .iter()
            .enumerate()
            .map(|(k, points)| {
                time_panel(
                    k,
                    runs.run(k + 1, law),
                    "e (m)",
                    vec![line("", BLUE_, 2, false, points)],
                )
            })
            .collect();
        let file = path(out, runs, n);
        let title = format!("Fig {n}. Tracking error, {} law", law_name(law));
        draw_page(&file, &title, &subtitle, &panels, t1)?;
        written.push(file);
    }

    // Fig 5: the sin-law's pitch.
    let pitch = per_trajectory(Law::Backstepping, |r| r.theta.to_degrees());
    let panels: Vec<Panel<'_>> = pitch
        .iter()
        .enumerate()
        .map(|(k, points)| {
            time_panel(
                k,
                runs.run(k + 1, Law::Backstepping),
                "pitch θ (°)",
                vec![line("", BLUE_, 2, false, points)],
            )
        })
        .collect();
    let file = path(out, runs, 5);
    draw_page(
        &file,
        "Fig 5. Pitch angle, backstepping (sin-law)",
        &subtitle,
        &panels,
        t1,
    )?;
    written.push(file);

    // Fig 6: the path in the diving plane on trajectory 3, each law.
    let paths: Vec<[Vec<(f64, f64)>; 2]> = LAWS
        .iter()
        .map(|law| {
            let run = runs.run(3, *law);
            [
                run.rows.iter().map(|r| (r.x, r.z)).collect(),
                run.rows.iter().map(|r| (r.x, r.z_target)).collect(),
            ]
        })
        .collect();
    let x_max = paths
        .iter()
        .flat_map(|p| p[0].iter())
        .map(|p| p.0)
        .filter(|x| x.is_finite())
        .fold(1.0, f64::max);
    let panels: Vec<Panel<'_>> = LAWS
        .iter()
        .zip(&paths)
        .enumerate()
        .map(|(k, (law, [vehicle, wanted]))| Panel {
            title: format!(
                "({}) {} law, {}",
                letter(k),
                law_name(*law),
                trajectory_label(3)
            ),
            y_desc: "depth (m)",
            lines: vec![
                line("vehicle", BLUE_, 2, false, vehicle),
                line("z_d at the vehicle's x", GREY, 1, true, wanted),
            ],
            depth_axis: true,
            x: Some(("north x (m)", 0.0, x_max)),
        })
        .collect();
    let file = path(out, runs, 6);
    draw_page(
        &file,
        "Fig 6. Motion in the diving plane, trajectory 3",
        &subtitle,
        &panels,
        t1,
    )?;
    written.push(file);

    // Fig 7: the sin-law's stern plane, with the plant's limit.
    let stern = per_trajectory(Law::Backstepping, |r| r.stern_cmd.to_degrees());
    let limits: Vec<[Vec<(f64, f64)>; 2]> = TRAJECTORIES
        .iter()
        .map(|t| {
            let limit = runs.run(*t, Law::Backstepping).fin_max_rad.to_degrees();
            [
                vec![(0.0, limit), (t1, limit)],
                vec![(0.0, -limit), (t1, -limit)],
            ]
        })
        .collect();
    let panels: Vec<Panel<'_>> = stern
        .iter()
        .zip(&limits)
        .enumerate()
        .map(|(k, (points, [hi, lo]))| {
            time_panel(
                k,
                runs.run(k + 1, Law::Backstepping),
                "stern plane δs (°)",
                vec![
                    line("command", ORANGE, 1, false, points),
                    line("limit", RED_, 1, true, hi),
                    line("", RED_, 1, true, lo),
                ],
            )
        })
        .collect();
    let file = path(out, runs, 7);
    draw_page(
        &file,
        "Fig 7. Control input (stern plane), backstepping (sin-law)",
        &subtitle,
        &panels,
        t1,
    )?;
    written.push(file);
    Ok(written)
}

/// Panel (a), (b) or (c) of a time figure: trajectory `k + 1`, its RMS in the title.
fn time_panel<'a>(k: usize, run: &SimRun, y_desc: &'a str, lines: Vec<Line<'a>>) -> Panel<'a> {
    Panel {
        title: format!(
            "({}) {} — RMS {:.1} cm from {:.0} s, max |pitch| {:.0}°{}",
            letter(k),
            trajectory_label(k + 1),
            100.0 * run.metrics.rms_m,
            run.score_from_s,
            run.metrics.max_pitch_deg,
            if run.metrics.diverged {
                ", DIVERGED"
            } else {
                ""
            }
        ),
        y_desc,
        lines,
        depth_axis: false,
        x: None,
    }
}
